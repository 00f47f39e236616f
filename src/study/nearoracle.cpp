#include "krbms/study/nearoracle.hpp"

#include <cmath>
#include <map>

#include "experiment_support.hpp"
#include "krbms/study/stats.hpp"

namespace krbms {

namespace {

double p95(std::vector<double> v) { return quantile_nearest_rank(std::move(v), 0.95); }

/// One (cell, scenario) of the part: per-method p95 OV and mean t80, the
/// K-OF contrasts and whether K-OF and the EKF meet the goal.
NearOracleRow nearoracle_row(const ExperimentPart& part, const std::vector<TestRow>& tests, const std::string& cell,
                             const std::string& scenario) {
  std::map<std::string, std::vector<double>> ov, t80;
  for (const auto& r : part.runs)
    if (r.cell == cell && r.scenario == scenario) {
      ov[r.method].push_back(r.ov_mv);
      t80[r.method].push_back(r.t80_s);
    }
  auto mean = [](const std::vector<double>& v) { return summarize(v).mean; };
  auto test = [&](const char* a, const char* b, const char* metric) {
    return find_test(tests, cell, scenario, a, b, metric);
  };
  // "At least as good": not worse by more than a practical tolerance
  // (0.5 mV OV, 1 s t80) at p < 0.05 on either metric.
  auto not_worse = [](const TestRow* t, double tol) { return t && (t->t.mean_diff <= tol || !(t->t.p < 0.05)); };
  auto goal = [&](const char* m) {
    const double ratio = mean(t80[m]) / mean(t80["oracle"]);
    return p95(ov[m]) <= 5.0 && ratio <= 1.03 && not_worse(test(m, "kr", "ov_mV"), 0.5) &&
           not_worse(test(m, "kr", "t80_s"), 1.0) && not_worse(test(m, "mpc", "ov_mV"), 0.5) &&
           not_worse(test(m, "mpc", "t80_s"), 1.0);
  };
  auto diff = [](const TestRow* t) { return t ? t->t.mean_diff : std::nan(""); };
  auto pv = [](const TestRow* t) { return t ? t->t.p : std::nan(""); };
  NearOracleRow row;
  row.cell = cell;
  row.scenario = scenario;
  row.t80_ratio_kof_oracle = mean(t80["kof"]) / mean(t80["oracle"]);
  row.t80_ratio_ekf_oracle = mean(t80["ekf"]) / mean(t80["oracle"]);
  row.goal_met = goal("kof");
  row.goal_met_ekf = goal("ekf");
  row.kof_vs_kr_ov_diff_mV = diff(test("kof", "kr", "ov_mV"));
  row.kof_vs_kr_ov_p = pv(test("kof", "kr", "ov_mV"));
  row.kof_vs_mpc_ov_diff_mV = diff(test("kof", "mpc", "ov_mV"));
  row.kof_vs_mpc_ov_p = pv(test("kof", "mpc", "ov_mV"));
  row.kof_vs_mpc_t80_diff_s = diff(test("kof", "mpc", "t80_s"));
  row.kof_vs_mpc_t80_p = pv(test("kof", "mpc", "t80_s"));
  row.kof_vs_ekf_ov_diff_mV = diff(test("kof", "ekf", "ov_mV"));
  row.kof_vs_ekf_ov_p = pv(test("kof", "ekf", "ov_mV"));
  const std::pair<const char*, double NearOracleValues::*> methods[] = {{"oracle", &NearOracleValues::oracle},
                                                                        {"mpc", &NearOracleValues::mpc},
                                                                        {"kr", &NearOracleValues::kr},
                                                                        {"ekf", &NearOracleValues::ekf},
                                                                        {"kof", &NearOracleValues::kof}};
  for (const auto& [m, member] : methods) {
    row.p95_ov_mV.*member = p95(ov[m]);
    row.mean_t80_s.*member = mean(t80[m]);
  }
  return row;
}

}  // namespace

NearOracleResult run_nearoracle(const ExperimentSettings& s) {
  detail::require_cells(s, "nearoracle");
  NearOracleResult out;
  out.name = "nearoracle";
  out.title = "Beyond the paper: the oracle bound, K-OF and the EKF baseline, clean, under 4x noise and +30 % R_int drift";
  std::vector<Scenario> scen;
  for (const auto& b : detail::paper_scenarios(s)) {
    scen.push_back(b);
    scen.push_back(scenario_variant(b, "n4", [](Scenario& x) { x.noise_scale = 4.0; }));
    scen.push_back(scenario_variant(b, "d30", [](Scenario& x) { x.r0_drift_frac = 0.30; }));
  }
  const std::vector<std::string> methods = {"oracle", "mpc", "kr", "ekf", "kof"};
  out.parts.push_back(detail::run_part("", s, s.cells, scen, methods, s.params, "nearoracle"));
  ExperimentPart& part = out.parts[0];
  part.grid.compare = {{"kof", "kr"}, {"kof", "mpc"}, {"kof", "ekf"}, {"ekf", "kr"}, {"ekf", "mpc"}};
  const auto tests = paired_tests(part.runs, part.grid);
  for (const auto& c : part.grid.cells)
    for (const auto& sc : part.grid.scenarios) out.rows.push_back(nearoracle_row(part, tests, c.name, sc.id));
  return out;
}

}  // namespace krbms
