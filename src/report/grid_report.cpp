#include "krbms/report/grid_report.hpp"

#include <filesystem>
#include <fmt/format.h>
#include <map>
#include <set>

#include "krbms/io/json_number.hpp"
#include "krbms/sim/error.hpp"
#include "krbms/io/atomic_file.hpp"
#include "krbms/io/schema_json.hpp"
#include "krbms/io/toml_io.hpp"
#include "krbms/report/records.hpp"

namespace krbms {

namespace {



nlohmann::json scenario_json(const Scenario& s) { return schema::to_json(s); }

const nlohmann::json& field(const nlohmann::json& j, const char* key, const std::string& where) {
  if (!j.is_object() || !j.contains(key)) throw InputError(where + ": missing field '" + key + "'");
  return j.at(key);
}

std::string pm(const Summary& s, int digits) {
  if (!std::isfinite(s.mean)) return "n/a";
  if (!std::isfinite(s.std)) return fmt::format("{:.{}f}", s.mean, digits);
  return fmt::format("{:.{}f} ± {:.{}f}", s.mean, digits, s.std, digits);
}


}  // namespace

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
    cfg.trials = field(j, "trials", where).get<std::uint64_t>();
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
    r.trial = field(j, "trial", where).get<std::uint64_t>();
    r.seed = field(j, "seed", where).get<std::uint64_t>();
    auto num = [&](const char* k) {
      const auto& v = field(j, k, where);
      if (!v.is_number()) throw InputError(where + ": field '" + k + "' must be a number");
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
    r.refits = static_cast<std::uint32_t>(num("refits"));
    r.refit_failures = static_cast<std::uint32_t>(num("refit_failures"));
    r.bad_inputs = static_cast<std::uint32_t>(num("bad_inputs"));
    r.steps = static_cast<std::uint32_t>(num("steps"));
    r.invalid_current_steps = static_cast<std::uint32_t>(num("invalid_current_steps"));
  } catch (const nlohmann::json::exception& e) {
    throw InputError(where + ": malformed run record: " + e.what());
  }
  return r;
}

std::string summary_csv(const std::vector<SummaryRow>& rows) {
  std::string out = "cell,scenario,method,metric,n,mean,std,ci95_lo,ci95_hi,min,max\n";
  for (const auto& r : rows)
    out += fmt::format("{},{},{},{},{},{},{},{},{},{},{}\n", r.cell, r.scenario, r.method, r.metric, r.s.n,
                       csv_number(r.s.mean), csv_number(r.s.std), csv_number(r.s.ci95_lo), csv_number(r.s.ci95_hi),
                       csv_number(r.s.min), csv_number(r.s.max));
  return out;
}

std::string tests_csv(const std::vector<TestRow>& rows) {
  std::string out = "cell,scenario,method_a,method_b,metric,n,mean_a,mean_b,mean_diff,sd_diff,t,p,cohen_d,rel_change_pct\n";
  for (const auto& r : rows)
    out += fmt::format("{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n", r.cell, r.scenario, r.method_a, r.method_b,
                       r.metric, r.t.n, csv_number(r.t.mean_a), csv_number(r.t.mean_b), csv_number(r.t.mean_diff),
                       csv_number(r.t.sd_diff), csv_number(r.t.t), csv_number(r.t.p), csv_number(r.t.cohen_d),
                       csv_number(r.t.rel_change_pct));
  return out;
}

std::string grid_table_md(const GridConfig& cfg, const std::vector<SummaryRow>& summary,
                          const std::vector<TestRow>& tests, const MpcTuning& tu) {
  std::map<std::tuple<std::string, std::string, std::string, std::string>, Summary> s;
  for (const auto& r : summary) s[{r.cell, r.scenario, r.method, r.metric}] = r.s;
  std::string out = fmt::format("# Main grid: {} trials per (cell, scenario, method), mean ± std\n\n", cfg.trials);
  if (tu.tuned)
    out += fmt::format(
        "MPC tuned on held-out seeds (S1, {} trials per cell): gain {}, rate limit {} A/s "
        "(S1 OV {:.2f} mV, t80 {:.0f} s vs CC-CV {:.0f} s{}).\n\n",
        tu.heldout_trials, tu.gain, tu.rate_limit_a_per_s, tu.s1_ov_mv, tu.s1_t80_s, tu.cccv_t80_s,
        tu.feasible ? "" : "; no candidate met t80 <= CC-CV, the fastest was taken");
  for (const auto& sc : cfg.scenarios) {
    out += fmt::format("## {}{}\n\n| method |", sc.id, sc.name.empty() ? "" : " (" + sc.name + ")");
    std::string rule = "|---|";
    for (const auto& c : cfg.cells) {
      out += fmt::format(" {} t80 [s] | {} OV [mV] | {} RMSE [mV] |", c.name, c.name, c.name);
      rule += "---:|---:|---:|";
    }
    out += "\n" + rule + "\n";
    for (const auto& m : cfg.methods) {
      out += "| " + method_info(m).label + " |";
      for (const auto& c : cfg.cells) {
        auto get = [&](const char* metric) {
          auto it = s.find({c.name, sc.id, m, metric});
          return it == s.end() ? Summary{} : it->second;
        };
        out += " " + pm(get("t80_s"), 0) + " | " + pm(get("ov_mV"), 1) + " | " + pm(get("rmse_mV"), 1) + " |";
      }
      out += "\n";
    }
    out += "\n";
  }
  for (const char* other : {"konly", "mpc"}) {
    bool any = false;
    std::string block = fmt::format("## Paired tests: K-R vs {} (difference K-R − {}, shared noise)\n\n",
                                    method_info(other).label, method_info(other).label);
    block += "| cell | scenario | metric | mean diff | t | p | Cohen's d | change [%] |\n|---|---|---|---:|---:|---:|---:|---:|\n";
    for (const auto& t : tests) {
      if (t.method_a != "kr" || t.method_b != other) continue;
      if (t.metric != "t80_s" && t.metric != "ov_mV" && t.metric != "rmse_mV") continue;
      any = true;
      block += fmt::format("| {} | {} | {} | {:.2f} | {:.2f} | {} | {:.2f} | {:.1f} |\n", t.cell, t.scenario,
                           t.metric, t.t.mean_diff, t.t.t, format_p(t.t.p), t.t.cohen_d, t.t.rel_change_pct);
    }
    if (any) out += block + "\n";
  }
  return out;
}

void write_grid_outputs(const std::string& dir, const nlohmann::json& config, const GridConfig& cfg,
                        const std::vector<RunRecord>& runs, const MpcTuning& tuning) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec || !std::filesystem::is_directory(dir)) throw InputError(dir + ": cannot create output folder (" + ec.message() + ")");
  const auto summary = summarize_runs(runs, cfg);
  const auto tests = paired_tests(runs, cfg);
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
  const std::string base = dir + "/";
  write_file_atomic(base + "runs.csv", runs_csv(runs));
  write_file_atomic(base + "summary.csv", summary_csv(summary));
  write_file_atomic(base + "tests.csv", tests_csv(tests));
  write_file_atomic(base + "table.md", grid_table_md(cfg, summary, tests, tuning));
  write_file_atomic(base + "grid.json", j.dump(1) + "\n");
}

void merge_grids(const std::vector<std::string>& shard_dirs, const std::string& out_dir) {
  if (shard_dirs.empty()) throw UsageError("merge: no shard folders given");
  nlohmann::json config0;
  GridConfig cfg;
  std::size_t shard_count = 0;
  std::set<std::size_t> seen_shards;
  std::map<std::tuple<std::string, std::string, std::string, std::uint64_t>, RunRecord> runs;
  for (const auto& d : shard_dirs) {
    const std::string path = d + "/grid.json";
    nlohmann::json j;
    try {
      j = nlohmann::json::parse(read_text_file(path));
    } catch (const nlohmann::json::parse_error& e) {
      throw InputError(path + ": not valid JSON: " + e.what());
    }
    if (!j.is_object() || j.value("version", "") != kGridFormatVersion)
      throw InputError(path + ": not a krbms grid file (field 'version' must be \"" + kGridFormatVersion + "\")");
    nlohmann::json c = field(j, "config", path);
    const nlohmann::json shard = field(c, "shard", path + ": config");
    std::size_t idx = 0, cnt = 0;
    try {
      idx = shard.at("index").get<std::size_t>();
      cnt = shard.at("count").get<std::size_t>();
    } catch (const nlohmann::json::exception&) {
      throw InputError(path + ": config.shard must have integer 'index' and 'count'");
    }
    c.erase("shard");
    if (config0.is_null()) {
      config0 = c;
      cfg = grid_config_from_json(c, path + ": config");
      shard_count = cnt;
    } else if (c != config0) {
      throw InputError(path + ": configuration differs from " + shard_dirs.front() + "/grid.json (not shards of one grid)");
    } else if (cnt != shard_count) {
      throw InputError(path + ": shard count " + std::to_string(cnt) + " differs from " + std::to_string(shard_count));
    }
    if (!seen_shards.insert(idx).second) throw InputError(path + ": shard " + std::to_string(idx) + " given twice");
    for (const auto& r : field(j, "runs", path)) {
      RunRecord rec = run_from_json(r, path);
      const auto key = std::make_tuple(rec.cell, rec.scenario, rec.method, rec.trial);
      if (!runs.emplace(key, rec).second)
        throw InputError(path + ": run " + rec.cell + "/" + rec.scenario + "/" + rec.method + "/" +
                         std::to_string(rec.trial) + " appears in two shards");
    }
  }
  if (seen_shards.size() != shard_count)
    throw InputError("merge: " + std::to_string(seen_shards.size()) + " of " + std::to_string(shard_count) +
                     " shards given");
  // Reorder as a single run enumerates the tasks.
  std::vector<RunRecord> ordered;
  for (const GridTask& t : grid_tasks(cfg, false)) {
    const auto it = runs.find({cfg.cells[t.cell].name, cfg.scenarios[t.scenario].id, cfg.methods[t.method], t.trial});
    if (it == runs.end())
      throw InputError("merge: run " + cfg.cells[t.cell].name + "/" + cfg.scenarios[t.scenario].id + "/" +
                       cfg.methods[t.method] + "/" + std::to_string(t.trial) + " is missing from every shard");
    ordered.push_back(it->second);
  }
  if (ordered.size() != runs.size()) throw InputError("merge: shards hold runs that are not part of the grid");
  config0["shard"] = {{"index", 0}, {"count", 1}};
  // Rebuild the tuning record for the table from the config.
  MpcTuning tu;
  const auto& t = config0.at("mpc_tuning");
  tu.tuned = t.at("tuned").get<bool>();
  tu.gain = t.at("gain").get<double>();
  tu.rate_limit_a_per_s = t.at("rate_limit_a_per_s").get<double>();
  tu.feasible = t.at("feasible").get<bool>();
  tu.s1_ov_mv = t.at("s1_ov_mV").get<double>();
  tu.s1_t80_s = t.at("s1_t80_s").get<double>();
  tu.cccv_t80_s = t.at("cccv_t80_s").get<double>();
  tu.heldout_trials = t.at("heldout_trials").get<std::uint64_t>();
  write_grid_outputs(out_dir, config0, cfg, ordered, tu);
}

}  // namespace krbms
