#include "krbms/study/experiments.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Dense>
#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <fmt/format.h>
#include <fmt/ranges.h>
#include <map>

#include "krbms/sim/error.hpp"
#include "krbms/sim/builtin_cells.hpp"
#include "krbms/sim/text.hpp"
#include "krbms/base/rng.hpp"
#include "krbms/study/stats.hpp"

namespace krbms {

namespace {

std::vector<Scenario> paper_scenarios(const ExperimentSettings& s) {
  std::vector<Scenario> v;
  for (const auto& sc : builtin_scenarios()) {
    Scenario x = sc;
    if (s.horizon_s > 0) x.horizon_s = s.horizon_s;
    v.push_back(x);
  }
  return v;
}

std::vector<CellParams> pick_cells(const ExperimentSettings& s, const std::vector<std::string>& names) {
  std::vector<CellParams> out;
  for (const auto& c : s.cells)
    for (const auto& n : names)
      if (c.name == n) out.push_back(c);
  return out.empty() ? s.cells : out;  // custom cells: use them all
}

ExperimentPart run_part(const std::string& part, const ExperimentSettings& s, std::vector<CellParams> cells,
                        std::vector<Scenario> scenarios, std::vector<std::string> methods,
                        const MethodParams<double>& params, const std::string& label) {
  ExperimentPart p;
  p.name = part;
  p.grid.cells = std::move(cells);
  p.grid.scenarios = std::move(scenarios);
  for (const auto& m : s.extra_methods)
    if (std::find(methods.begin(), methods.end(), m) == methods.end()) methods.push_back(m);
  p.grid.methods = std::move(methods);
  p.grid.trials = s.trials;
  p.grid.base_seed = s.base_seed;
  p.grid.threads = s.threads;
  p.grid.params = params;
  p.runs = run_grid(p.grid, s.reuse, s.progress ? s.progress(label) : Progress{});
  return p;
}

double mean_metric(const std::vector<RunRecord>& runs, const std::string& cell, const std::string& scen,
                   const std::string& method, const std::string& metric) {
  double sum = 0;
  int n = 0;
  for (const auto& r : runs)
    if (r.cell == cell && r.scenario == scen && r.method == method) {
      sum += metric_value(r, metric);
      ++n;
    }
  return n ? sum / n : std::nan("");
}

std::string pfmt(double p) { return format_p(p); }

nlohmann::json num(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }

/// K-R vs K-only rows for every (cell, scenario variant) of a part.
struct Contrast {
  std::string cell, scenario;
  double ov_a, ov_b, diff, p, t80_a, t80_b, t80_p, mean_abs_r, max_abs_r;
};
std::vector<Contrast> contrasts(const ExperimentPart& part, const std::string& a, const std::string& b) {
  const auto tests = paired_tests(part.runs, part.grid);
  std::vector<Contrast> out;
  for (const auto& c : part.grid.cells)
    for (const auto& sc : part.grid.scenarios) {
      const TestRow* ov = find_test(tests, c.name, sc.id, a, b, "ov_mV");
      const TestRow* t80 = find_test(tests, c.name, sc.id, a, b, "t80_s");
      if (!ov || !t80) continue;
      out.push_back({c.name, sc.id, ov->t.mean_a, ov->t.mean_b, ov->t.mean_diff, ov->t.p, t80->t.mean_a, t80->t.mean_b,
                     t80->t.p, mean_metric(part.runs, c.name, sc.id, a, "mean_abs_r_a"),
                     mean_metric(part.runs, c.name, sc.id, a, "max_abs_r_a")});
    }
  return out;
}

nlohmann::json contrast_json(const Contrast& c) {
  return {{"cell", c.cell},       {"scenario", c.scenario}, {"ov_a_mV", num(c.ov_a)}, {"ov_b_mV", num(c.ov_b)},
          {"ov_diff_mV", num(c.diff)}, {"ov_p", num(c.p)},   {"t80_a_s", num(c.t80_a)}, {"t80_b_s", num(c.t80_b)},
          {"t80_p", num(c.t80_p)}, {"mean_abs_r_a", num(c.mean_abs_r)}, {"max_abs_r_a", num(c.max_abs_r)}};
}

// ---------------------------------------------------------------- sweeps --

struct Level {
  std::string suffix;
  double value;
};

/// A sweep over one scenario field for K-R vs K-only.
ExperimentOutput sweep(const std::string& name, const std::string& title, const ExperimentSettings& s,
                       const std::vector<CellParams>& cells, const std::vector<Scenario>& bases,
                       const std::vector<Level>& levels, const std::string& field_label,
                       const std::function<void(Scenario&, double)>& set,
                       std::vector<std::string> methods = {"konly", "kr"}) {
  ExperimentOutput out;
  out.name = name;
  out.title = title;
  std::vector<Scenario> variants;
  std::map<std::string, std::pair<std::string, double>> meta;  // id -> (base, level)
  for (const auto& b : bases)
    for (const auto& l : levels) {
      Scenario v = scenario_variant(b, l.suffix, [&](Scenario& x) { set(x, l.value); });
      meta[v.id] = {b.id, l.value};
      variants.push_back(v);
    }
  out.parts.push_back(run_part("", s, cells, variants, std::move(methods), s.params, name));
  const auto rows = contrasts(out.parts[0], "kr", "konly");
  out.table_md = fmt::format("| cell | scenario | {} | OV K-only [mV] | OV K-R [mV] | K-R − K-only [mV] | p | "
                             "t80 K-only [s] | t80 K-R [s] | mean abs R [A] |\n|---|---|---:|---:|---:|---:|---:|---:|---:|---:|\n",
                             field_label);
  out.extra["levels"] = nlohmann::json::array();
  for (const auto& c : rows) {
    const auto& [b, level] = meta[c.scenario];
    out.table_md += fmt::format("| {} | {} | {} | {:.1f} | {:.1f} | {:.1f} | {} | {:.0f} | {:.0f} | {:.3f} |\n", c.cell,
                                b, level, c.ov_b, c.ov_a, c.diff, pfmt(c.p), c.t80_b, c.t80_a, c.mean_abs_r);
    nlohmann::json j = contrast_json(c);
    j["base_scenario"] = b;
    j["level"] = level;
    out.extra["levels"].push_back(j);
  }
  out.extra["field"] = field_label;
  return out;
}

// ------------------------------------------------------------- crosscell --

/// One part from two runs over the same cells, scenarios and trials: a's
/// methods with b's inserted at position `at`, rows in grid_tasks order.
/// `params` labels the merged grid (each side ran with its own).
ExperimentPart merge_methods(const std::string& name, const ExperimentPart& a, const ExperimentPart& b, std::size_t at,
                             const MethodParams<double>& params) {
  ExperimentPart m;
  m.name = name;
  m.grid = a.grid;
  m.grid.params = params;
  m.grid.methods.insert(m.grid.methods.begin() + static_cast<std::ptrdiff_t>(at), b.grid.methods.begin(),
                        b.grid.methods.end());
  const std::size_t na = a.grid.methods.size(), nb = b.grid.methods.size(), nt = a.grid.trials;
  for (std::size_t c = 0; c < a.grid.cells.size(); ++c)
    for (std::size_t sc = 0; sc < a.grid.scenarios.size(); ++sc)
      for (std::size_t q = 0; q < na + nb; ++q) {
        const bool from_b = q >= at && q < at + nb;
        const ExperimentPart& src = from_b ? b : a;
        const std::size_t n_src = from_b ? nb : na, q_src = from_b ? q - at : (q < at ? q : q - nb);
        const std::size_t first = ((c * a.grid.scenarios.size() + sc) * n_src + q_src) * nt;
        m.runs.insert(m.runs.end(), src.runs.begin() + static_cast<std::ptrdiff_t>(first),
                      src.runs.begin() + static_cast<std::ptrdiff_t>(first + nt));
      }
  return m;
}

ExperimentOutput crosscell(const ExperimentSettings& s) {
  ExperimentOutput out;
  out.name = "crosscell";
  out.title = "Cross-cell validation: offline read-out trained on two cells, frozen, run on two unseen cells";
  const std::vector<std::pair<std::vector<std::string>, std::vector<std::string>>> splits = {
      {{"RW9", "RW3"}, {"RW20", "RW13"}}, {{"RW20", "RW13"}, {"RW9", "RW3"}}, {{"RW9", "RW20"}, {"RW3", "RW13"}}};
  const auto scen = paper_scenarios(s);
  // Training charges use their own seed stream, disjoint from the evaluation seeds.
  std::uint64_t x = s.base_seed ^ 0x545241494EULL;  // "TRAIN"
  const std::uint64_t train_seed = splitmix64(x);
  out.table_md = "| split | test cell | scenario | pairs | OV online [mV] | OV frozen [mV] | frozen − online [mV] | p | "
                 "refits frozen |\n|---|---|---|---:|---:|---:|---:|---:|---:|\n";
  out.extra["splits"] = nlohmann::json::array();
  int k = 0;
  for (const auto& [train, test] : splits) {
    ++k;
    std::vector<CellParams> train_cells, test_cells;
    for (const auto& n : train) train_cells.push_back(builtin_cell(n));
    for (const auto& n : test) test_cells.push_back(builtin_cell(n));
    // Collect the (feature, target) pairs of online K-R on the training cells, all scenarios.
    std::vector<std::vector<TrainingSample>> per_job(train_cells.size() * scen.size());
    parallel_for(per_job.size(), s.threads, [&](std::size_t j) {
      SimRequest req;
      req.cell = train_cells[j / scen.size()];
      req.scenario = scen[j % scen.size()];
      req.method = "kr";
      req.base_seed = train_seed;
      req.params = s.params;
      req.sample_sink = &per_job[j];
      simulate(req);
    });
    std::vector<TrainingSample> pooled;
    for (auto& v : per_job) pooled.insert(pooled.end(), v.begin(), v.end());
    const std::vector<double> w = fit_offline_weights(pooled, s.params.kr);
    MethodParams<double> p = s.params;
    p.frozen_w2 = w;
    // Only kr_frozen reads the frozen weights: online K-R (and any extra
    // method) runs with the experiment's own parameters, so in krbms
    // reproduce its charges are the main grid's, taken from there.
    const std::string label = "crosscell " + std::to_string(k) + "/3";
    const ExperimentPart online = run_part("", s, test_cells, scen, {"kr"}, s.params, label + " online");
    ExperimentSettings alone = s;
    alone.extra_methods.clear();
    const ExperimentPart frozen = run_part("", alone, test_cells, scen, {"kr_frozen"}, p, label);
    ExperimentPart part = merge_methods("split" + std::to_string(k), online, frozen, 1, p);
    part.grid.compare = {{"kr_frozen", "kr"}};  // frozen - online
    const auto rows = contrasts(part, "kr_frozen", "kr");
    nlohmann::json sj = {{"split", k}, {"train", train}, {"test", test}, {"pairs", pooled.size()}, {"weights", w}};
    sj["rows"] = nlohmann::json::array();
    for (const auto& c : rows) {
      double refits = 0;
      for (const auto& r : part.runs)
        if (r.cell == c.cell && r.scenario == c.scenario && r.method == "kr_frozen") refits += r.refits;
      out.table_md += fmt::format("| {}→{} | {} | {} | {} | {:.1f} | {:.1f} | {:.1f} | {} | {:.0f} |\n",
                                  train[0] + "+" + train[1], test[0] + "+" + test[1], c.cell, c.scenario,
                                  pooled.size(), c.ov_b, c.ov_a, c.diff, pfmt(c.p), refits);
      nlohmann::json j = contrast_json(c);
      j["frozen_refits"] = refits;
      sj["rows"].push_back(j);
    }
    out.extra["splits"].push_back(sj);
    out.parts.push_back(std::move(part));
  }
  return out;
}

// -------------------------------------------------------------- residual --

ExperimentOutput residual(const ExperimentSettings& s) {
  ExperimentOutput out;
  out.name = "residual";
  out.title = "Residual structure: autocorrelation of eK (K-R), lags 1..60";
  const auto scen = paper_scenarios(s);
  constexpr std::size_t kMaxLag = 60;
  const std::uint64_t traced = std::min<std::uint64_t>(s.trials, 5);
  struct Job { std::size_t cell, scen; std::uint64_t trial; };
  std::vector<Job> jobs;
  for (std::size_t c = 0; c < s.cells.size(); ++c)
    for (std::size_t k = 0; k < scen.size(); ++k)
      for (std::uint64_t t = 0; t < traced; ++t) jobs.push_back({c, k, t});
  std::vector<std::vector<double>> acfs(jobs.size());
  std::vector<std::size_t> lengths(jobs.size());
  ExperimentPart part;
  part.grid.cells = s.cells;
  part.grid.scenarios = scen;
  part.grid.methods = {"kr"};
  part.grid.trials = traced;
  part.grid.base_seed = s.base_seed;
  part.grid.params = s.params;  // what the charges below run with
  part.runs.resize(jobs.size());
  parallel_for(jobs.size(), s.threads, [&](std::size_t j) {
    SimRequest req;
    req.cell = s.cells[jobs[j].cell];
    req.scenario = scen[jobs[j].scen];
    req.method = "kr";
    req.trial = jobs[j].trial;
    req.base_seed = s.base_seed;
    req.params = s.params;
    req.record_trace = true;
    const SimResult r = simulate(req);
    std::vector<double> ek;
    for (const auto& row : r.trace) ek.push_back(row.ek_v);
    acfs[j] = autocorrelation(ek, kMaxLag);
    lengths[j] = ek.size();
    part.runs[j] = r.record;
  }, s.progress ? s.progress("residual") : Progress{});
  out.table_md = "| cell | scenario | lag-1 ACF | lag-60 ACF | white-noise band ±1.96/√N | lags outside band (of 60) |\n"
                 "|---|---|---:|---:|---:|---:|\n";
  out.extra["rows"] = nlohmann::json::array();
  for (std::size_t c = 0; c < s.cells.size(); ++c)
    for (std::size_t k = 0; k < scen.size(); ++k) {
      std::vector<double> mean(kMaxLag + 1, 0.0);
      std::size_t n = 0, count = 0;
      for (std::size_t j = 0; j < jobs.size(); ++j)
        if (jobs[j].cell == c && jobs[j].scen == k) {
          for (std::size_t l = 0; l <= kMaxLag; ++l) mean[l] += acfs[j][l];
          n = lengths[j];
          ++count;
        }
      for (auto& v : mean) v /= static_cast<double>(count);
      const double band = white_noise_band(n);
      int outside = 0;
      for (std::size_t l = 1; l <= kMaxLag; ++l) outside += std::fabs(mean[l]) > band;
      out.table_md += fmt::format("| {} | {} | {:.3f} | {:.3f} | {:.4f} | {} |\n", s.cells[c].name, scen[k].id, mean[1],
                                  mean[kMaxLag], band, outside);
      out.extra["rows"].push_back({{"cell", s.cells[c].name}, {"scenario", scen[k].id}, {"acf", mean},
                                   {"band", band}, {"n", n}, {"trials", count}, {"lags_outside_band", outside}});
    }
  out.parts.push_back(std::move(part));
  return out;
}

// -------------------------------------------------------------- ablation --

ExperimentOutput ablation(const ExperimentSettings& s) {
  ExperimentOutput out;
  out.name = "ablation";
  out.title = "Ablation: K-only, KR_no_cross, KR_no_SOH, KR_linear, KR_full";
  const std::vector<std::string> methods = {"konly", "kr_no_cross", "kr_no_soh", "kr_linear", "kr"};
  out.parts.push_back(run_part("", s, s.cells, paper_scenarios(s), methods, s.params, "ablation"));
  const ExperimentPart& part = out.parts[0];
  out.table_md = "| cell | scenario |";
  for (const auto& m : methods) out.table_md += " OV " + method_info(m).label + " [mV] |";
  for (const auto& m : methods) out.table_md += " t80 " + method_info(m).label + " [s] |";
  out.table_md += "\n|---|---|";
  for (std::size_t k = 0; k < 2 * methods.size(); ++k) out.table_md += "---:|";
  out.table_md += "\n";
  out.extra["rows"] = nlohmann::json::array();
  const auto tests = paired_tests(part.runs, part.grid);
  for (const auto& c : part.grid.cells)
    for (const auto& sc : part.grid.scenarios) {
      out.table_md += "| " + c.name + " | " + sc.id + " |";
      nlohmann::json j = {{"cell", c.name}, {"scenario", sc.id}};
      for (const auto& m : methods) {
        const double ov = mean_metric(part.runs, c.name, sc.id, m, "ov_mV");
        out.table_md += fmt::format(" {:.1f} |", ov);
        j["ov_mV"][m] = num(ov);
      }
      for (const auto& m : methods) {
        const double t80 = mean_metric(part.runs, c.name, sc.id, m, "t80_s");
        out.table_md += fmt::format(" {:.0f} |", t80);
        j["t80_s"][m] = num(t80);
      }
      if (const TestRow* t = find_test(tests, c.name, sc.id, "kr", "kr_linear", "ov_mV")) {
        j["kr_vs_linear_ov_diff_mV"] = num(t->t.mean_diff);
        j["kr_vs_linear_ov_p"] = num(t->t.p);
      }
      if (const TestRow* t = find_test(tests, c.name, sc.id, "kr", "kr_linear", "t80_s")) {
        j["kr_vs_linear_t80_diff_s"] = num(t->t.mean_diff);
      }
      out.table_md += "\n";
      out.extra["rows"].push_back(j);
    }
  return out;
}

// ------------------------------------------------------------ nearoracle --

double p95(std::vector<double> v) { return quantile_nearest_rank(std::move(v), 0.95); }

ExperimentOutput nearoracle(const ExperimentSettings& s) {
  ExperimentOutput out;
  out.name = "nearoracle";
  out.title = "Beyond the paper: the oracle bound, K-OF and the EKF baseline, clean, under 4x noise and +30 % R_int drift";
  std::vector<Scenario> scen;
  for (const auto& b : paper_scenarios(s)) {
    scen.push_back(b);
    scen.push_back(scenario_variant(b, "n4", [](Scenario& x) { x.noise_scale = 4.0; }));
    scen.push_back(scenario_variant(b, "d30", [](Scenario& x) { x.r0_drift_frac = 0.30; }));
  }
  const std::vector<std::string> methods = {"oracle", "mpc", "kr", "ekf", "kof"};
  out.parts.push_back(run_part("", s, s.cells, scen, methods, s.params, "nearoracle"));
  ExperimentPart& part = out.parts[0];
  part.grid.compare = {{"kof", "kr"}, {"kof", "mpc"}, {"kof", "ekf"}, {"ekf", "kr"}, {"ekf", "mpc"}};
  const auto tests = paired_tests(part.runs, part.grid);
  out.table_md = "| cell | scenario | p95 OV oracle | p95 OV MPC | p95 OV K-R | p95 OV EKF | p95 OV K-OF [mV] | "
                 "t80 K-OF / oracle | t80 EKF / oracle | K-OF − K-R OV [mV] (p) | K-OF − MPC OV [mV] (p) | "
                 "K-OF − MPC t80 [s] (p) | K-OF − EKF OV [mV] (p) | goal met K-OF | goal met EKF |\n"
                 "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|---|\n";
  out.extra["rows"] = nlohmann::json::array();
  for (const auto& c : part.grid.cells)
    for (const auto& sc : part.grid.scenarios) {
      std::map<std::string, std::vector<double>> ov, t80;
      for (const auto& r : part.runs)
        if (r.cell == c.name && r.scenario == sc.id) {
          ov[r.method].push_back(r.ov_mv);
          t80[r.method].push_back(r.t80_s);
        }
      auto mean = [](const std::vector<double>& v) { return summarize(v).mean; };
      auto test = [&](const char* a, const char* b, const char* metric) {
        return find_test(tests, c.name, sc.id, a, b, metric);
      };
      // "At least as good": not worse by more than a practical tolerance
      // (0.5 mV OV, 1 s t80) at p < 0.05 on either metric.
      auto not_worse = [](const TestRow* t, double tol) {
        return t && (t->t.mean_diff <= tol || !(t->t.p < 0.05));
      };
      auto goal = [&](const char* m) {
        const double ratio = mean(t80[m]) / mean(t80["oracle"]);
        return p95(ov[m]) <= 5.0 && ratio <= 1.03 && not_worse(test(m, "kr", "ov_mV"), 0.5) &&
               not_worse(test(m, "kr", "t80_s"), 1.0) && not_worse(test(m, "mpc", "ov_mV"), 0.5) &&
               not_worse(test(m, "mpc", "t80_s"), 1.0);
      };
      auto diff = [](const TestRow* t) { return t ? t->t.mean_diff : std::nan(""); };
      auto pv = [](const TestRow* t) { return pfmt(t ? t->t.p : std::nan("")); };
      const double ratio = mean(t80["kof"]) / mean(t80["oracle"]);
      const double ratio_ekf = mean(t80["ekf"]) / mean(t80["oracle"]);
      const bool goal_kof = goal("kof"), goal_ekf = goal("ekf");
      out.table_md += fmt::format(
          "| {} | {} | {:.1f} | {:.1f} | {:.1f} | {:.1f} | {:.1f} | {:.4f} | {:.4f} | {:+.1f} ({}) | {:+.1f} ({}) | "
          "{:+.1f} ({}) | {:+.1f} ({}) | {} | {} |\n",
          c.name, sc.id, p95(ov["oracle"]), p95(ov["mpc"]), p95(ov["kr"]), p95(ov["ekf"]), p95(ov["kof"]), ratio,
          ratio_ekf, diff(test("kof", "kr", "ov_mV")), pv(test("kof", "kr", "ov_mV")), diff(test("kof", "mpc", "ov_mV")),
          pv(test("kof", "mpc", "ov_mV")), diff(test("kof", "mpc", "t80_s")), pv(test("kof", "mpc", "t80_s")),
          diff(test("kof", "ekf", "ov_mV")), pv(test("kof", "ekf", "ov_mV")), goal_kof ? "yes" : "**no**",
          goal_ekf ? "yes" : "**no**");
      nlohmann::json p95s, t80s;
      for (const auto& m : methods) {
        p95s[m] = num(p95(ov[m]));
        t80s[m] = num(mean(t80[m]));
      }
      out.extra["rows"].push_back({{"cell", c.name}, {"scenario", sc.id}, {"p95_ov_mV", p95s}, {"mean_t80_s", t80s},
                                   {"t80_ratio_kof_oracle", num(ratio)}, {"t80_ratio_ekf_oracle", num(ratio_ekf)},
                                   {"goal_met", goal_kof}, {"goal_met_ekf", goal_ekf}});
    }
  return out;
}

// ---------------------------------------------------------------- gating --

/// The gate's theta_eK, tau and SOH_th by grid search on held-out seeds and
/// on tuning cells (RW9, RW20 when present): the candidate must keep the
/// fresh-cell S1 t80 within 1 % of K-only's (the regression the gate is for);
/// among those, the lowest mean OV over S3 and S5 (the shared tuning rule,
/// tuning_improves). tau_SOH stays 0.01 (A23).
nlohmann::json tune_gate(const ExperimentSettings& s, const std::vector<CellParams>& cells, KrConfig<double>& best) {
  static const double kTheta[] = {0.002, 0.005, 0.010, 0.020};
  static const double kTau[] = {0.001, 0.002, 0.005};
  static const double kSohTh[] = {0.90, 0.95, 1.00, 1.05};
  constexpr int nq = 4 * 3 * 4;
  std::uint64_t x = s.base_seed ^ 0x47415445484F4CULL;  // "GATEHOL": disjoint from every other seed stream
  const std::uint64_t heldout = splitmix64(x);
  const std::uint64_t trials = std::min<std::uint64_t>(2, s.trials);
  auto cand = [](int q) { return std::array<double, 3>{kTheta[q / 12], kTau[(q / 4) % 3], kSohTh[q % 4]}; };
  const CandidateRuns runs = run_candidates(
      cells, paper_scenarios(s), trials, heldout, s.params, "konly", "kr_gated", nq,
      [&](int q, MethodParams<double>& p) {
        const auto c = cand(q);
        p.kr.gate_theta_v = c[0];
        p.kr.gate_tau_v = c[1];
        p.kr.gate_soh_th = c[2];
      },
      s.threads);
  // S1 t80 and the mean S3/S5 OV over the same rows.
  auto s1_t80_and_ov = [](const std::vector<RunRecord>& rr) {
    double t = 0, o = 0, n_t = 0, n_o = 0;
    for (const auto& r : rr)
      if (r.scenario == "S1") t += r.t80_s, n_t += 1;
      else o += r.ov_mv, n_o += 1;
    return std::pair<double, double>{t / std::max(1.0, n_t), o / std::max(1.0, n_o)};
  };
  const double ref_s1 = s1_t80_and_ov(runs.reference).first;
  nlohmann::json cands = nlohmann::json::array();
  int pick = 0;
  bool pick_ok = false;
  double pick_t = 0, pick_o = 0;
  for (int q = 0; q < nq; ++q) {
    const auto [t, o] = s1_t80_and_ov(runs.candidates[static_cast<std::size_t>(q)]);
    const bool ok = t <= 1.01 * ref_s1;
    const auto c = cand(q);
    cands.push_back({{"theta_v", c[0]}, {"tau_v", c[1]}, {"soh_th", c[2]}, {"s1_t80_s", t}, {"s3_s5_ov_mV", o}, {"feasible", ok}});
    if (q == 0 || tuning_improves(pick_ok, pick_o, pick_t, ok, o, t)) {
      pick = q;
      pick_ok = ok;
      pick_t = t;
      pick_o = o;
    }
  }
  const auto c = cand(pick);
  best.gate_theta_v = c[0];
  best.gate_tau_v = c[1];
  best.gate_soh_th = c[2];
  std::vector<std::string> names;
  for (const auto& cl : cells) names.push_back(cl.name);
  return {{"heldout_base_seed", heldout}, {"heldout_trials", trials}, {"tuning_cells", names},
          {"konly_s1_t80_s", ref_s1}, {"chosen", cands[static_cast<std::size_t>(pick)]}, {"candidates", cands}};
}

ExperimentOutput gating(const ExperimentSettings& s) {
  ExperimentOutput out;
  out.name = "gating";
  out.title = "Gating (spec 5.6): the paper's gate (theta = 10 mV, SOH_th = 0.95) and the gate tuned on held-out "
              "seeds and cells";
  const auto scen = paper_scenarios(s);
  std::vector<CellParams> tune_cells = pick_cells(s, {"RW9", "RW20"});
  if (tune_cells.empty()) tune_cells = {s.cells.front()};
  MethodParams<double> tuned = s.params;
  out.extra["gate_tuning"] = tune_gate(s, tune_cells, tuned.kr);
  out.parts.push_back(run_part("", s, s.cells, scen, {"konly", "kr", "kr_gated"}, s.params, "gating"));
  out.parts.push_back(run_part("tuned", s, s.cells, scen, {"kr_gated"}, tuned, "gating (tuned gate)"));
  const ExperimentPart& part = out.parts[0];
  const ExperimentPart& tpart = out.parts[1];
  const auto& ch = out.extra["gate_tuning"]["chosen"];
  out.table_md = fmt::format("Tuned gate (on {} with held-out seeds): theta = {:.0f} mV, tau = {:.0f} mV, SOH_th = {:.2f}.\n\n",
                             fmt::join(out.extra["gate_tuning"]["tuning_cells"].get<std::vector<std::string>>(), ", "),
                             1e3 * ch["theta_v"].get<double>(), 1e3 * ch["tau_v"].get<double>(), ch["soh_th"].get<double>());
  out.table_md += "| cell | scenario | OV K-only | OV K-R | OV gated | OV tuned gate [mV] | t80 K-only | t80 K-R | t80 gated | "
                  "t80 tuned [s] | gated − K-only OV [mV] (p) | tuned − K-only OV [mV] (p) |\n"
                  "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n";
  out.extra["rows"] = nlohmann::json::array();
  auto series = [](const std::vector<RunRecord>& runs, const std::string& cell, const std::string& sc, const char* m,
                   bool ov) {
    std::vector<double> v;  // runs are in trial order
    for (const auto& r : runs)
      if (r.cell == cell && r.scenario == sc && r.method == m) v.push_back(ov ? r.ov_mv : r.t80_s);
    return v;
  };
  for (const auto& c : part.grid.cells)
    for (const auto& sc : part.grid.scenarios) {
      auto m = [&](const char* method, const char* metric) { return mean_metric(part.runs, c.name, sc.id, method, metric); };
      auto mt = [&](const char* metric) { return mean_metric(tpart.runs, c.name, sc.id, "kr_gated", metric); };
      const auto ko = series(part.runs, c.name, sc.id, "konly", true), kt = series(part.runs, c.name, sc.id, "konly", false);
      const PairedTest g = paired_t_test(series(part.runs, c.name, sc.id, "kr_gated", true), ko);
      const PairedTest gt = paired_t_test(series(part.runs, c.name, sc.id, "kr_gated", false), kt);
      const PairedTest u = paired_t_test(series(tpart.runs, c.name, sc.id, "kr_gated", true), ko);
      const PairedTest ut = paired_t_test(series(tpart.runs, c.name, sc.id, "kr_gated", false), kt);
      out.table_md += fmt::format(
          "| {} | {} | {:.1f} | {:.1f} | {:.1f} | {:.1f} | {:.0f} | {:.0f} | {:.0f} | {:.0f} | {:+.1f} ({}) | {:+.1f} ({}) |\n",
          c.name, sc.id, m("konly", "ov_mV"), m("kr", "ov_mV"), m("kr_gated", "ov_mV"), mt("ov_mV"), m("konly", "t80_s"),
          m("kr", "t80_s"), m("kr_gated", "t80_s"), mt("t80_s"), g.mean_diff, pfmt(g.p), u.mean_diff, pfmt(u.p));
      out.extra["rows"].push_back({{"cell", c.name}, {"scenario", sc.id},
                                   {"ov_konly_mV", num(m("konly", "ov_mV"))}, {"ov_kr_mV", num(m("kr", "ov_mV"))},
                                   {"ov_gated_mV", num(m("kr_gated", "ov_mV"))}, {"ov_tuned_mV", num(mt("ov_mV"))},
                                   {"t80_konly_s", num(m("konly", "t80_s"))}, {"t80_kr_s", num(m("kr", "t80_s"))},
                                   {"t80_gated_s", num(m("kr_gated", "t80_s"))}, {"t80_tuned_s", num(mt("t80_s"))},
                                   {"gated_vs_konly_ov_diff_mV", num(g.mean_diff)}, {"gated_vs_konly_ov_p", num(g.p)},
                                   {"gated_vs_konly_t80_diff_s", num(gt.mean_diff)}, {"gated_vs_konly_t80_p", num(gt.p)},
                                   {"tuned_vs_konly_ov_diff_mV", num(u.mean_diff)}, {"tuned_vs_konly_ov_p", num(u.p)},
                                   {"tuned_vs_konly_t80_diff_s", num(ut.mean_diff)}, {"tuned_vs_konly_t80_p", num(ut.p)}});
    }
  return out;
}

}  // namespace

Scenario scenario_variant(const Scenario& base, const std::string& suffix, const std::function<void(Scenario&)>& mutate) {
  Scenario v = base;
  mutate(v);
  if (identical(v, base)) return base;  // the base level of a sweep is the scenario itself, seeds and all
  v.id = base.id + "-" + suffix;
  validate(v, "scenario " + v.id);
  return v;
}

std::vector<double> fit_offline_weights(const std::vector<TrainingSample>& samples, const KrConfig<double>& cfg) {
  using Kr = KrController<double, KrHead::kReservoir>;
  if (samples.empty()) throw InputError("offline fit: no training samples");
  // The reservoir depends only on its seed: build one controller to read it.
  EcmModel<double> m;
  m.r0_ohm = m.r1_ohm = m.r2_ohm = m.c1_farad = m.c2_farad = m.q_ah = 1.0;
  const double xs[2] = {0.0, 1.0}, ys[2] = {3.0, 4.2};
  m.ocv.assign(xs, ys, 2);
  ChargeContext<double> ctx;
  ctx.i_max_amp = 1.0;
  const Kr probe(m, ctx, cfg);
  Eigen::Matrix<double, Kr::kN, Kr::kN> g = Eigen::Matrix<double, Kr::kN, Kr::kN>::Zero();
  Eigen::Matrix<double, Kr::kN, 1> b = Eigen::Matrix<double, Kr::kN, 1>::Zero();
  for (const auto& s : samples) {
    Kr::Features f;
    for (int k = 0; k < Kr::kF; ++k) f[k] = s.f[static_cast<std::size_t>(k)];
    const Kr::Hidden h = probe.phi(f);
    g.noalias() += h * h.transpose();
    b += h * s.y;
  }
  const double lambda = cfg.lambda * static_cast<double>(samples.size()) / static_cast<double>(cfg.window);
  g.diagonal().array() += lambda;
  const Eigen::LLT<Eigen::Matrix<double, Kr::kN, Kr::kN>> llt(g);
  if (llt.info() != Eigen::Success) throw InputError("offline fit: the normal equations are not positive definite");
  const Eigen::Matrix<double, Kr::kN, 1> w = llt.solve(b);
  if (!w.allFinite()) throw InputError("offline fit: non-finite weights");
  return std::vector<double>(w.data(), w.data() + Kr::kN);
}

const std::vector<std::string>& experiment_names() {
  static const std::vector<std::string> n = {"crosscell", "mismatch", "noise",    "drift",
                                             "ablation",  "residual", "sohsweep", "tempsweep", "gating",
                                             "nearoracle"};
  return n;
}

ExperimentOutput run_experiment(const std::string& name, const ExperimentSettings& s) {
  if (s.cells.empty()) throw UsageError("experiment " + name + ": no cells");
  const auto scen = paper_scenarios(s);
  if (name == "crosscell") return crosscell(s);
  if (name == "mismatch")
    return sweep("mismatch", "Mismatch severity: believed resistances 10, 25, 50 % low (RW9, RW20)", s,
                 pick_cells(s, {"RW9", "RW20"}), scen, {{"m10", 0.10}, {"m25", 0.25}, {"m50", 0.50}}, "mismatch",
                 [](Scenario& x, double v) { x.mismatch = v; });
  if (name == "noise")
    return sweep("noise", "Noise robustness: every sensor sigma x1, x2, x4", s, s.cells, scen,
                 {{"n1", 1.0}, {"n2", 2.0}, {"n4", 4.0}}, "noise scale", [](Scenario& x, double v) { x.noise_scale = v; });
  if (name == "drift")
    return sweep("drift", "Mid-charge drift: plant R_int ramps to +30 % over the charge, controller fixed", s, s.cells,
                 scen, {{"d0", 0.0}, {"d30", 0.30}}, "R_int drift", [](Scenario& x, double v) { x.r0_drift_frac = v; });
  if (name == "ablation") return ablation(s);
  if (name == "nearoracle") return nearoracle(s);
  if (name == "gating") return gating(s);
  if (name == "residual") return residual(s);
  if (name == "sohsweep") {
    std::vector<Level> lv;
    for (int k = 0; k <= 6; ++k) {
      const double soh = (100 - 5 * k) / 100.0;  // the decimal levels exactly as written (0.80 is S5's SOH)
      lv.push_back({fmt::format("soh{:.2f}", soh), soh});
    }
    Scenario base = builtin_scenario("S5");
    if (s.horizon_s > 0) base.horizon_s = s.horizon_s;
    return sweep("sohsweep", "SOH sweep 1.00 -> 0.70 (S5 conditions: 25 degC, 35 % mismatch, 1 C)", s, s.cells, {base},
                 lv, "SOH", [](Scenario& x, double v) { x.soh = v; });
  }
  if (name == "tempsweep") {
    std::vector<Level> lv;
    for (int t = 5; t <= 45; t += 10) lv.push_back({fmt::format("t{}", t), static_cast<double>(t)});
    Scenario base = builtin_scenario("S1");
    if (s.horizon_s > 0) base.horizon_s = s.horizon_s;
    return sweep("tempsweep", "Ambient sweep 5 -> 45 degC (S1 conditions: fresh, 15 % mismatch, 1 C)", s, s.cells,
                 {base}, lv, "ambient [degC]", [](Scenario& x, double v) { x.t_amb_c = v; });
  }
  std::string known;
  for (const auto& n : experiment_names()) known += (known.empty() ? "" : ", ") + n;
  throw UsageError("unknown experiment '" + name + "' (experiments: " + known + ")");
}

const TestRow* find_test(const std::vector<TestRow>& tests, const std::string& cell, const std::string& scenario,
                         const std::string& a, const std::string& b, const std::string& metric) {
  for (const auto& t : tests) {
    if (t.cell != cell || t.scenario != scenario || t.metric != metric) continue;
    if (t.method_a == a && t.method_b == b) return &t;
  }
  return nullptr;
}

}  // namespace krbms
