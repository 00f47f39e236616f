#include "krbms/study/gating.hpp"

#include <algorithm>
#include <array>

#include "experiment_support.hpp"
#include "krbms/base/rng.hpp"
#include "krbms/study/stats.hpp"

namespace krbms {

namespace {

/// The gate's theta_eK, tau and SOH_th by grid search on held-out seeds and
/// on tuning cells (RW9, RW20 when present): the candidate must keep the
/// fresh-cell S1 t80 within 1 % of K-only's (the regression the gate is for);
/// among those, the lowest mean OV over S3 and S5 (the shared tuning rule,
/// tuning_improves). tau_SOH stays 0.01 (A23).
GateTuning tune_gate(const ExperimentSettings& s, const std::vector<CellParams>& cells, KrConfig<double>& best) {
  static const double kTheta[] = {0.002, 0.005, 0.010, 0.020};
  static const double kTau[] = {0.001, 0.002, 0.005};
  static const double kSohTh[] = {0.90, 0.95, 1.00, 1.05};
  constexpr int nq = 4 * 3 * 4;
  std::uint64_t x = s.base_seed ^ 0x47415445484F4CULL;  // "GATEHOL": disjoint from every other seed stream
  const std::uint64_t heldout = splitmix64(x);
  const std::uint64_t trials = std::min<std::uint64_t>(2, s.trials);
  auto cand = [](int q) { return std::array<double, 3>{kTheta[q / 12], kTau[(q / 4) % 3], kSohTh[q % 4]}; };
  const CandidateRuns runs = run_candidates(
      cells, detail::paper_scenarios(s), trials, heldout, s.params, "konly", "kr_gated", nq,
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
  GateTuning out;
  out.heldout_base_seed = heldout;
  out.heldout_trials = trials;
  for (const auto& cl : cells) out.tuning_cells.push_back(cl.name);
  out.konly_s1_t80_s = s1_t80_and_ov(runs.reference).first;
  int pick = 0;
  bool pick_ok = false;
  double pick_t = 0, pick_o = 0;
  for (int q = 0; q < nq; ++q) {
    const auto [t, o] = s1_t80_and_ov(runs.candidates[static_cast<std::size_t>(q)]);
    const bool ok = t <= 1.01 * out.konly_s1_t80_s;
    const auto c = cand(q);
    out.candidates.push_back({c[0], c[1], c[2], t, o, ok});
    if (q == 0 || tuning_improves(pick_ok, pick_o, pick_t, ok, o, t)) {
      pick = q;
      pick_ok = ok;
      pick_t = t;
      pick_o = o;
    }
  }
  out.chosen = out.candidates[static_cast<std::size_t>(pick)];
  best.gate_theta_v = out.chosen.theta_v;
  best.gate_tau_v = out.chosen.tau_v;
  best.gate_soh_th = out.chosen.soh_th;
  return out;
}

/// The trials' OV (ov) or t80 of one method, in trial order.
std::vector<double> series(const std::vector<RunRecord>& runs, const std::string& cell, const std::string& sc,
                           const char* m, bool ov) {
  std::vector<double> v;  // runs are in trial order
  for (const auto& r : runs)
    if (r.cell == cell && r.scenario == sc && r.method == m) v.push_back(ov ? r.ov_mv : r.t80_s);
  return v;
}

/// kr_gated of `runs` against K-only of `konly_runs` in one (cell, scenario).
GateArm gate_arm(const std::vector<RunRecord>& runs, const std::vector<RunRecord>& konly_runs, const std::string& cell,
                 const std::string& sc) {
  const auto ko = series(konly_runs, cell, sc, "konly", true), kt = series(konly_runs, cell, sc, "konly", false);
  const PairedTest g = paired_t_test(series(runs, cell, sc, "kr_gated", true), ko);
  const PairedTest gt = paired_t_test(series(runs, cell, sc, "kr_gated", false), kt);
  GateArm a;
  a.ov_mV = detail::mean_metric(runs, cell, sc, "kr_gated", "ov_mV");
  a.t80_s = detail::mean_metric(runs, cell, sc, "kr_gated", "t80_s");
  a.vs_konly_ov_diff_mV = g.mean_diff;
  a.vs_konly_ov_p = g.p;
  a.vs_konly_t80_diff_s = gt.mean_diff;
  a.vs_konly_t80_p = gt.p;
  return a;
}

}  // namespace

GatingResult run_gating(const ExperimentSettings& s) {
  detail::require_cells(s, "gating");
  GatingResult out;
  out.name = "gating";
  out.title = "Gating (spec 5.6): the paper's gate (theta = 10 mV, SOH_th = 0.95) and the gate tuned on held-out "
              "seeds and cells";
  const auto scen = detail::paper_scenarios(s);
  std::vector<CellParams> tune_cells = detail::pick_cells(s, {"RW9", "RW20"});
  if (tune_cells.empty()) tune_cells = {s.cells.front()};
  MethodParams<double> tuned = s.params;
  out.gate_tuning = tune_gate(s, tune_cells, tuned.kr);
  out.parts.push_back(detail::run_part("", s, s.cells, scen, {"konly", "kr", "kr_gated"}, s.params, "gating"));
  out.parts.push_back(detail::run_part("tuned", s, s.cells, scen, {"kr_gated"}, tuned, "gating (tuned gate)"));
  const ExperimentPart& part = out.parts[0];
  const ExperimentPart& tpart = out.parts[1];
  for (const auto& c : part.grid.cells)
    for (const auto& sc : part.grid.scenarios) {
      GatingRow row;
      row.cell = c.name;
      row.scenario = sc.id;
      row.ov_konly_mV = detail::mean_metric(part.runs, c.name, sc.id, "konly", "ov_mV");
      row.ov_kr_mV = detail::mean_metric(part.runs, c.name, sc.id, "kr", "ov_mV");
      row.t80_konly_s = detail::mean_metric(part.runs, c.name, sc.id, "konly", "t80_s");
      row.t80_kr_s = detail::mean_metric(part.runs, c.name, sc.id, "kr", "t80_s");
      row.gated = gate_arm(part.runs, part.runs, c.name, sc.id);
      row.tuned = gate_arm(tpart.runs, part.runs, c.name, sc.id);
      out.rows.push_back(row);
    }
  return out;
}

}  // namespace krbms
