#include "krbms/report/grid_report.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fmt/format.h>
#include <map>
#include <set>

#include "krbms/io/grid_json.hpp"
#include "krbms/sim/error.hpp"
#include "krbms/io/atomic_file.hpp"
#include "krbms/io/mat_table.hpp"
#include "krbms/io/toml_io.hpp"
#include "krbms/report/records.hpp"

namespace krbms {

namespace {



std::string pm(const Summary& s, int digits) {
  if (!std::isfinite(s.mean)) return "n/a";
  if (!std::isfinite(s.std)) return fmt::format("{:.{}f}", s.mean, digits);
  return fmt::format("{:.{}f} ± {:.{}f}", s.mean, digits, s.std, digits);
}


}  // namespace

std::string summary_csv(const std::vector<SummaryRow>& rows) {
  std::string out = "cell,scenario,method,metric,n,mean,std,ci95_lo,ci95_hi,min,max\n";
  for (const auto& r : rows)
    out += fmt::format("{},{},{},{},{},{},{},{},{},{},{}\n", csv_text(r.cell), csv_text(r.scenario), csv_text(r.method), r.metric, r.s.n,
                       csv_number(r.s.mean), csv_number(r.s.std), csv_number(r.s.ci95_lo), csv_number(r.s.ci95_hi),
                       csv_number(r.s.min), csv_number(r.s.max));
  return out;
}

std::string tests_csv(const std::vector<TestRow>& rows) {
  std::string out = "cell,scenario,method_a,method_b,metric,n,mean_a,mean_b,mean_diff,sd_diff,t,p,cohen_d,rel_change_pct\n";
  for (const auto& r : rows)
    out += fmt::format("{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n", csv_text(r.cell), csv_text(r.scenario), r.method_a, r.method_b,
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
  // What ran and what the columns mean (issue 30 items 4 and 6).
  out += fmt::format("Base seed {} (every charge's sensor-noise seed is in runs.csv). {}.\n\n", cfg.base_seed, kMetricsLegend);
  for (const auto& sc : cfg.scenarios) {
    out += fmt::format("## {}{}\n\n| method |", md_text(sc.id), sc.name.empty() ? "" : " (" + md_text(sc.name) + ")");
    std::string rule = "|---|";
    for (const auto& c : cfg.cells) {
      const std::string n = md_text(c.name);
      out += fmt::format(" {} t80 [s] | {} OV [mV] | {} RMSE [mV] |", n, n, n);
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
  // K-R against K-only and the MPC (the paper's tests), then every --compare
  // pair (tests.csv has them all), each once.
  std::vector<std::pair<std::string, std::string>> pairs = {{"kr", "konly"}, {"kr", "mpc"}};
  for (const auto& p : cfg.compare)
    if (std::find(pairs.begin(), pairs.end(), p) == pairs.end()) pairs.push_back(p);
  for (const auto& [a, b] : pairs) {
    bool any = false;
    const std::string la = method_info(a).label, lb = method_info(b).label;
    std::string block = fmt::format("## Paired tests: {} vs {} (difference {} − {}, shared noise)\n\n", la, lb, la, lb);
    block += "| cell | scenario | metric | mean diff | t | p | Cohen's d | change [%] |\n|---|---|---|---:|---:|---:|---:|---:|\n";
    for (const auto& t : tests) {
      if (t.method_a != a || t.method_b != b) continue;
      if (t.metric != "t80_s" && t.metric != "ov_mV" && t.metric != "rmse_mV") continue;
      any = true;
      block += fmt::format("| {} | {} | {} | {:.2f} | {:.2f} | {} | {:.2f} | {:.1f} |\n", md_text(t.cell), md_text(t.scenario),
                           t.metric, t.t.mean_diff, t.t.t, format_p(t.t.p), t.t.cohen_d, t.t.rel_change_pct);
    }
    if (any) out += block + "\n";
  }
  return out;
}

void write_grid_outputs(const std::string& dir, const nlohmann::json& config, const GridConfig& cfg,
                        const std::vector<RunRecord>& runs, const MpcTuning& tuning) {
  check_output_path(dir, "output folder");
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec || !std::filesystem::is_directory(dir)) throw InputError(dir + ": cannot create output folder (" + ec.message() + ")");
  const auto summary = summarize_runs(runs, cfg);
  const auto tests = paired_tests(runs, cfg);
  const std::string base = dir + "/";
  // Every target checked first: a refused one (an input, a device) leaves the others untouched (issue 19).
  for (const char* name : {"runs.csv", "runs.mat", "summary.csv", "tests.csv", "table.md", "grid.json"}) check_output_file(base + name);
  write_runs_csv(base + "runs.csv", runs);  // both streamed, one run at a time (issue 25 item 7)
  if (mat_export_built()) write_runs_mat(base + "runs.mat", runs);  // the same runs for MATLAB (struct runs)
  write_file_atomic(base + "summary.csv", summary_csv(summary));
  write_file_atomic(base + "tests.csv", tests_csv(tests));
  write_file_atomic(base + "table.md", grid_table_md(cfg, summary, tests, tuning));
  write_grid_json(base + "grid.json", config, runs, summary, tests);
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
    const GridFile f = read_grid_file(path);
    const nlohmann::json& c = f.config;
    const std::size_t idx = f.shard_index, cnt = f.shard_count;
    if (config0.is_null()) {
      config0 = c;
      cfg = f.grid;
      shard_count = cnt;
    } else if (c != config0) {
      throw InputError(path + ": configuration differs from " + shard_dirs.front() + "/grid.json (not shards of one grid)");
    } else if (cnt != shard_count) {
      throw InputError(path + ": shard count " + std::to_string(cnt) + " differs from " + std::to_string(shard_count));
    }
    if (!seen_shards.insert(idx).second) throw InputError(path + ": shard " + std::to_string(idx) + " given twice");
    for (const RunRecord& rec : f.runs) {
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
  const MpcTuning tu = mpc_tuning_from_json(config0);
  write_grid_outputs(out_dir, config0, cfg, ordered, tu);
}

}  // namespace krbms
