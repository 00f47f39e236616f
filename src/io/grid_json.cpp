#include "krbms/io/grid_json.hpp"

#include <cmath>

#include "krbms/io/atomic_file.hpp"
#include "krbms/io/json_number.hpp"
#include "krbms/io/schema_json.hpp"
#include "krbms/io/toml_io.hpp"
#include "krbms/sim/error.hpp"
#include "krbms/sim/text.hpp"
#include "krbms/sim/limits.hpp"
#include "krbms/sim/methods.hpp"

namespace krbms {

namespace {

nlohmann::json scenario_json(const Scenario& s) { return schema::to_json(s); }

const nlohmann::json& field(const nlohmann::json& j, const char* key, const std::string& where) {
  if (!j.is_object() || !j.contains(key)) throw InputError(where + ": missing field " + quote_input(key));
  return j.at(key);
}

/// A non-negative integer field: 1e30, 0.5, -1 and "3" are refused (issue 19).
std::uint64_t uint_field(const nlohmann::json& j, const char* key, const std::string& where) {
  const nlohmann::json& v = field(j, key, where);
  if (!v.is_number_unsigned() && !(v.is_number_integer() && v.get<std::int64_t>() >= 0))
    throw InputError(where + ": field " + quote_input(key) + " = " + clip_input(v.dump()) + ": must be an integer in [0, 2^64)");
  return v.get<std::uint64_t>();
}

/// A count of a run record (steps, refits, ...; a 32-bit field): an integer
/// in [0, 2^32), or a whole number so written in files before issue 18
/// (720.0). issue 25: "steps": -1 was cast to 4294967295, 1e30 to garbage.
std::uint32_t count_field(const nlohmann::json& j, const char* key, const std::string& where) {
  const nlohmann::json& v = field(j, key, where);
  constexpr double kMax = 4294967295.0;
  if (v.is_number_unsigned() && v.get<std::uint64_t>() <= 4294967295u) return static_cast<std::uint32_t>(v.get<std::uint64_t>());
  if (v.is_number_float()) {
    const double x = v.get<double>();
    if (x >= 0.0 && x <= kMax && x == std::floor(x)) return static_cast<std::uint32_t>(x);
  }
  throw InputError(where + ": field " + quote_input(key) + " = " + clip_input(v.dump()) +
                   ": must be an integer in [0, 4294967295]");
}

}  // namespace

nlohmann::json run_json(const RunRecord& r) {
  nlohmann::json j;
  j["cell"] = r.cell;
  j["scenario"] = r.scenario;
  j["method"] = r.method;
  j["trial"] = r.trial;
  j["seed"] = r.seed;
  for (const auto& m : metric_names()) j[m] = metric_value(r, m);
  // Counts as JSON integers, flags as booleans (issue 18: "refits": 720, not 720.0).
  j["reached_80"] = r.reached_80;
  j["ended_rising"] = r.ended_rising;
  j["refits"] = r.refits;
  j["refit_failures"] = r.refit_failures;
  j["bad_inputs"] = r.bad_inputs;
  j["steps"] = r.steps;
  j["invalid_current_steps"] = r.invalid_current_steps;
  return j;
}

nlohmann::json grid_config_json(const GridConfig& cfg, const MpcTuning& tu) {
  nlohmann::json j;
  j["cells"] = nlohmann::json::array();
  for (const auto& c : cfg.cells) j["cells"].push_back({{"name", c.name}, {"toml", cell_to_toml(c)}});
  j["scenarios"] = nlohmann::json::array();
  for (const auto& s : cfg.scenarios) j["scenarios"].push_back(scenario_json(s));
  j["methods"] = cfg.methods;
  j["trials"] = cfg.trials;
  j["base_seed"] = cfg.base_seed;
  j["seed_schedule"] =
      "seed = trial_seed(base_seed, cell, scenario, trial): SplitMix64 chain over base_seed, FNV-1a(cell), "
      "FNV-1a(scenario), trial; the method never enters (include/krbms/base/rng.hpp)";
  j["shard"] = {{"index", cfg.shard_index}, {"count", cfg.shard_count}};
  // Every method parameter, by its schema name (include/krbms/sim/schema.hpp).
  j["params"] = schema::to_json(cfg.params);
  nlohmann::json cmp = nlohmann::json::array();
  for (const auto& [a, b] : cfg.compare) cmp.push_back({a, b});
  j["compare"] = cmp;
  if (cfg.protocol) j["protocol"] = cfg.protocol->text();  // grid --protocol
  nlohmann::json t = {{"tuned", tu.tuned},
                      {"gain", tu.gain},
                      {"rate_limit_a_per_s", tu.rate_limit_a_per_s},
                      {"feasible", tu.feasible},
                      {"s1_ov_mV", tu.s1_ov_mv},
                      {"s1_t80_s", tu.s1_t80_s},
                      {"cccv_t80_s", tu.cccv_t80_s},
                      {"heldout_base_seed", tu.heldout_base_seed},
                      {"heldout_trials", tu.heldout_trials}};
  t["candidates"] = nlohmann::json::array();
  for (const auto& c : tu.candidates)
    t["candidates"].push_back({{"gain", c.gain}, {"rate_limit_a_per_s", c.rate}, {"s1_ov_mV", c.ov_mv}, {"s1_t80_s", c.t80_s}});
  j["mpc_tuning"] = t;
  return j;
}

GridConfig grid_config_from_json(const nlohmann::json& j, const std::string& where) {
  GridConfig cfg;
  try {
    for (const auto& c : field(j, "cells", where)) {
      CellParams cp;
      cp.name = field(c, "name", where + ": cells").get<std::string>();
      cfg.cells.push_back(cp);
    }
    for (const auto& s : field(j, "scenarios", where)) {
      Scenario sc;
      field(s, "id", where + ": scenarios");
      field(s, "name", where + ": scenarios");
      schema::from_json(s, sc, where + ": scenarios");
      cfg.scenarios.push_back(sc);
    }
    cfg.methods = field(j, "methods", where).get<std::vector<std::string>>();
    cfg.trials = uint_field(j, "trials", where);
    if (j.contains("base_seed")) cfg.base_seed = uint_field(j, "base_seed", where);  // table.md states it
    for (const auto& p : field(j, "compare", where))
      cfg.compare.emplace_back(p.at(0).get<std::string>(), p.at(1).get<std::string>());
  } catch (const nlohmann::json::exception& e) {
    throw InputError(where + ": malformed config: " + e.what());
  }
  for (const auto& m : cfg.methods) method_info(m);
  return cfg;
}

RunRecord run_from_json(const nlohmann::json& j, const std::string& where) {
  RunRecord r;
  try {
    r.cell = field(j, "cell", where).get<std::string>();
    r.scenario = field(j, "scenario", where).get<std::string>();
    r.method = field(j, "method", where).get<std::string>();
    r.trial = uint_field(j, "trial", where);
    r.seed = uint_field(j, "seed", where);
    auto num = [&](const char* k) {
      const auto& v = field(j, k, where);
      if (!v.is_number()) throw InputError(where + ": field " + quote_input(k) + " must be a number");
      return v.get<double>();
    };
    r.t80_s = num("t80_s");
    r.reached_80 = field(j, "reached_80", where).get<bool>();
    r.ov_mv = num("ov_mV");
    r.rmse_mv = num("rmse_mV");
    r.throughput_ah = num("throughput_ah");
    r.final_soc = num("final_soc");
    r.peak_temp_c = num("peak_temp_c");
    r.time_above_s = num("time_above_s");
    r.mean_abs_r_a = num("mean_abs_r_a");
    r.max_abs_r_a = num("max_abs_r_a");
    r.end_s = num("end_s");
    r.peak_to_end_s = num("peak_to_end_s");
    const auto& rising = field(j, "ended_rising", where);  // a number in files before issue 18
    r.ended_rising = rising.is_boolean() ? rising.get<bool>() : num("ended_rising") != 0.0;
    r.refits = count_field(j, "refits", where);
    r.refit_failures = count_field(j, "refit_failures", where);
    r.bad_inputs = count_field(j, "bad_inputs", where);
    r.steps = count_field(j, "steps", where);
    r.invalid_current_steps = count_field(j, "invalid_current_steps", where);
  } catch (const nlohmann::json::exception& e) {
    throw InputError(where + ": malformed run record: " + e.what());
  }
  return r;
}

MpcTuning mpc_tuning_from_json(const nlohmann::json& config) {
  MpcTuning tu;
  const std::string where = "config.mpc_tuning";
  try {
    const auto& t = config.at("mpc_tuning");
    tu.tuned = t.at("tuned").get<bool>();
    tu.gain = t.at("gain").get<double>();
    tu.rate_limit_a_per_s = t.at("rate_limit_a_per_s").get<double>();
    tu.feasible = t.at("feasible").get<bool>();
    tu.s1_ov_mv = t.at("s1_ov_mV").get<double>();
    tu.s1_t80_s = t.at("s1_t80_s").get<double>();
    tu.cccv_t80_s = t.at("cccv_t80_s").get<double>();
    tu.heldout_trials = uint_field(t, "heldout_trials", where);  // issue 25: -1 was read as 2^64 - 1
  } catch (const nlohmann::json::exception& e) {
    throw InputError(where + ": malformed: " + std::string(e.what()));
  }
  return tu;
}

std::string grid_json_text(const nlohmann::json& config, const std::vector<RunRecord>& runs,
                           const std::vector<SummaryRow>& summary, const std::vector<TestRow>& tests) {
  nlohmann::json j;
  j["version"] = kGridFormatVersion;
  j["config"] = config;
  j["runs"] = nlohmann::json::array();
  for (const auto& r : runs) j["runs"].push_back(run_json(r));
  j["summary"] = nlohmann::json::array();
  for (const auto& r : summary)
    j["summary"].push_back({{"cell", r.cell}, {"scenario", r.scenario}, {"method", r.method}, {"metric", r.metric},
                            {"n", r.s.n}, {"mean", json_number(r.s.mean)}, {"std", json_number(r.s.std)},
                            {"ci95_lo", json_number(r.s.ci95_lo)}, {"ci95_hi", json_number(r.s.ci95_hi)},
                            {"min", json_number(r.s.min)}, {"max", json_number(r.s.max)}});
  j["tests"] = nlohmann::json::array();
  for (const auto& r : tests)
    j["tests"].push_back({{"cell", r.cell}, {"scenario", r.scenario}, {"method_a", r.method_a},
                          {"method_b", r.method_b}, {"metric", r.metric}, {"n", r.t.n},
                          {"mean_a", json_number(r.t.mean_a)}, {"mean_b", json_number(r.t.mean_b)},
                          {"mean_diff", json_number(r.t.mean_diff)}, {"sd_diff", json_number(r.t.sd_diff)},
                          {"t", json_number(r.t.t)}, {"p", json_number(r.t.p)},
                          {"cohen_d", json_number(r.t.cohen_d)},
                          {"rel_change_pct", json_number(r.t.rel_change_pct)}});
  return j.dump(1) + "\n";
}

namespace {
/// `v` as j.dump(1) prints it at nesting depth `depth`: each line after the
/// first indented `depth` more (a dump holds no raw newline but between lines).
std::string json_at_depth(const nlohmann::json& v, int depth) {
  std::string d = v.dump(1);
  std::string out;
  out.reserve(d.size() + d.size() / 8);
  for (const char c : d) {
    out += c;
    if (c == '\n') out.append(static_cast<std::size_t>(depth), ' ');
  }
  return out;
}

/// An array member of the top-level object, element by element.
template <class Rows, class ToJson>
void write_json_array(AtomicFile& out, const char* key, const Rows& rows, const ToJson& to_json, bool last) {
  out.write(std::string(" \"") + key + "\": ");
  if (rows.empty()) {
    out.write(last ? "[]\n" : "[],\n");
    return;
  }
  out.write("[\n");
  std::string buf;
  for (std::size_t k = 0; k < rows.size(); ++k) {
    buf += "  " + json_at_depth(to_json(rows[k]), 2) + (k + 1 < rows.size() ? ",\n" : "\n");
    if (buf.size() >= (1u << 16)) {
      out.write(buf);
      buf.clear();
    }
  }
  out.write(buf + (last ? " ]\n" : " ],\n"));
}

nlohmann::json grid_summary_json(const SummaryRow& r) {
  return {{"cell", r.cell}, {"scenario", r.scenario}, {"method", r.method}, {"metric", r.metric},
          {"n", r.s.n}, {"mean", json_number(r.s.mean)}, {"std", json_number(r.s.std)},
          {"ci95_lo", json_number(r.s.ci95_lo)}, {"ci95_hi", json_number(r.s.ci95_hi)},
          {"min", json_number(r.s.min)}, {"max", json_number(r.s.max)}};
}

nlohmann::json grid_test_json(const TestRow& r) {
  return {{"cell", r.cell}, {"scenario", r.scenario}, {"method_a", r.method_a},
          {"method_b", r.method_b}, {"metric", r.metric}, {"n", r.t.n},
          {"mean_a", json_number(r.t.mean_a)}, {"mean_b", json_number(r.t.mean_b)},
          {"mean_diff", json_number(r.t.mean_diff)}, {"sd_diff", json_number(r.t.sd_diff)},
          {"t", json_number(r.t.t)}, {"p", json_number(r.t.p)},
          {"cohen_d", json_number(r.t.cohen_d)},
          {"rel_change_pct", json_number(r.t.rel_change_pct)}};
}
}  // namespace

void write_grid_json(const std::string& path, const nlohmann::json& config, const std::vector<RunRecord>& runs,
                     const std::vector<SummaryRow>& summary, const std::vector<TestRow>& tests) {
  AtomicFile out(path);
  // The members in nlohmann::json's order (its objects sort their keys).
  out.write("{\n \"config\": " + json_at_depth(config, 1) + ",\n");
  write_json_array(out, "runs", runs, run_json, false);
  write_json_array(out, "summary", summary, grid_summary_json, false);
  write_json_array(out, "tests", tests, grid_test_json, false);
  out.write(" \"version\": " + nlohmann::json(kGridFormatVersion).dump() + "\n}\n");
  out.commit();
}

GridFile read_grid_file(const std::string& path) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(read_text_file(path, limits::kMaxJsonBytes));
  } catch (const nlohmann::json::parse_error& e) {
    throw InputError(path + ": not valid JSON: " + e.what());
  }
  if (!j.is_object() || !j.contains("version") || !j["version"].is_string() ||
      j["version"].get<std::string>() != kGridFormatVersion)
    throw InputError(path + ": not a krbms grid file (field 'version' must be \"" + kGridFormatVersion + "\")");
  GridFile f;
  f.config = field(j, "config", path);
  const nlohmann::json shard = field(f.config, "shard", path + ": config");
  try {
    f.shard_index = uint_field(shard, "index", path + ": config.shard");
    f.shard_count = uint_field(shard, "count", path + ": config.shard");
  } catch (const nlohmann::json::exception&) {
    throw InputError(path + ": config.shard must have integer 'index' and 'count'");
  }
  f.config.erase("shard");
  f.grid = grid_config_from_json(f.config, path + ": config");
  try {
    (void)mpc_tuning_from_json(f.config);  // what merge writes back: checked here, where the file is known
  } catch (const InputError& e) {
    throw InputError(path + ": " + e.what());
  }
  try {
    for (const auto& r : field(j, "runs", path)) f.runs.push_back(run_from_json(r, path));
  } catch (const nlohmann::json::exception& e) {
    throw InputError(path + ": runs: " + e.what());
  }
  return f;
}

}  // namespace krbms
