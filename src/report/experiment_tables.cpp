#include "krbms/report/experiment_tables.hpp"

#include <algorithm>
#include <fmt/format.h>
#include <fmt/ranges.h>
#include <map>
#include <tuple>

#include "krbms/sim/methods.hpp"
#include "krbms/sim/text.hpp"

namespace krbms {

std::string table_md(const SweepResult& r) {
  std::string s = fmt::format("| cell | scenario | {} | OV K-only [mV] | OV K-R [mV] | K-R − K-only [mV] | p | "
                              "t80 K-only [s] | t80 K-R [s] | mean abs R [A] |\n|---|---|---:|---:|---:|---:|---:|---:|---:|---:|\n",
                              r.field_label);
  for (const auto& c : r.rows)
    s += fmt::format("| {} | {} | {} | {:.1f} | {:.1f} | {:.1f} | {} | {:.0f} | {:.0f} | {:.3f} |\n", md_text(c.cell),
                     md_text(c.base_scenario), c.level, c.ov_b_mV, c.ov_a_mV, c.ov_diff_mV, format_p(c.ov_p), c.t80_b_s,
                     c.t80_a_s, c.mean_abs_r_a);
  return s;
}

std::string table_md(const CrosscellResult& r) {
  std::string s = "| split | test cell | scenario | pairs | OV online [mV] | OV frozen [mV] | frozen − online [mV] | p | "
                  "refits frozen |\n|---|---|---|---:|---:|---:|---:|---:|---:|\n";
  for (const auto& sp : r.splits)
    for (const auto& c : sp.rows)
      s += fmt::format("| {}→{} | {} | {} | {} | {:.1f} | {:.1f} | {:.1f} | {} | {:.0f} |\n",
                       md_text(sp.train[0] + "+" + sp.train[1]), md_text(sp.test[0] + "+" + sp.test[1]), md_text(c.cell),
                       md_text(c.scenario), sp.pairs,
                       c.ov_b_mV, c.ov_a_mV, c.ov_diff_mV, format_p(c.ov_p), c.frozen_refits);
  return s;
}

std::string table_md(const ResidualResult& r) {
  std::string s = "| cell | scenario | lag-1 ACF | lag-60 ACF | white-noise band ±1.96/√N | lags outside band (of 60) |\n"
                  "|---|---|---:|---:|---:|---:|\n";
  for (const auto& row : r.rows)
    s += fmt::format("| {} | {} | {:.3f} | {:.3f} | {:.4f} | {} |\n", md_text(row.cell), md_text(row.scenario), row.acf[1],
                     row.acf[kResidualMaxLag], row.band, row.lags_outside_band);
  return s;
}

std::string table_md(const AblationResult& r) {
  std::string s = "| cell | scenario |";
  for (const auto& m : kAblationMethods) s += " OV " + method_info(m.name).label + " [mV] |";
  for (const auto& m : kAblationMethods) s += " t80 " + method_info(m.name).label + " [s] |";
  s += "\n|---|---|";
  for (std::size_t k = 0; k < 2 * kAblationMethods.size(); ++k) s += "---:|";
  s += "\n";
  for (const auto& row : r.rows) {
    s += "| " + md_text(row.cell) + " | " + md_text(row.scenario) + " |";
    for (const auto& m : kAblationMethods) s += fmt::format(" {:.1f} |", row.ov_mV.*m.value);
    for (const auto& m : kAblationMethods) s += fmt::format(" {:.0f} |", row.t80_s.*m.value);
    s += "\n";
  }
  return s;
}

std::string robustness_class_table_md(const RobustnessResult& r) {
  const std::string rec = method_info(kRecommendedMethod).label;
  std::string s = "| mismatch | method | mean OV [mV] | p95 OV [mV] | worst row p95 OV [mV] | t80 / oracle | "
                  "worst row t80 / oracle | rows meeting the goal | runaway charges | − " + rec + " OV [mV] (p) | − " + rec +
                  " t80/oracle (p) |\n"
                  "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n";
  for (const auto& c : r.classes) {
    const bool self = c.method == kRecommendedMethod;
    s += fmt::format("| {} | {} | {:.1f} | {:.1f} | {:.1f} | {:.4f} | {:.4f} | {} / {} | {} | {} | {} |\n", md_text(c.mismatch),
                     md_text(method_info(c.method).label), c.mean_ov_mV, c.p95_ov_mV, c.worst_p95_ov_mV,
                     c.mean_t80_over_oracle, c.worst_t80_over_oracle, c.rows_goal_met, c.rows, c.runaway_charges,
                     self ? std::string("—") : fmt::format("{:+.1f} ({})", c.ov_vs_recommended.mean_diff, format_p(c.ov_vs_recommended.p)),
                     self ? std::string("—")
                          : fmt::format("{:+.4f} ({})", c.t80_vs_recommended.mean_diff, format_p(c.t80_vs_recommended.p)));
  }
  return s;
}

std::string robustness_verdicts_md(const RobustnessResult& r) {
  std::string s = "| mismatch | residual learning vs re-identification | verdict |\n|---|---|---|\n";
  for (const auto& v : r.verdicts) s += "| " + md_text(v.mismatch) + " | " + md_text(v.text) + " | " + v.winner + " |\n";
  return s;
}

std::string robustness_goal_table_md(const RobustnessResult& r, bool misses_only) {
  // One line per (cell, scenario, class): the near-oracle methods side by side.
  // The recommended controller first, then K-DO (recommended before it) and the EKF.
  const char* cols[] = {kRecommendedMethod, "kdo", "ekf"};
  std::string s = "| cell | scenario | mismatch |";
  for (const char* c : cols) s += " p95 OV " + method_info(c).label + " [mV] |";
  for (const char* c : cols) s += " t80/oracle " + method_info(c).label + " |";
  for (const char* c : cols) s += " goal " + method_info(c).label + " |";
  s += "\n|---|---|---|---:|---:|---:|---:|---:|---:|---|---|---|\n";
  std::map<std::tuple<std::string, std::string, std::string>, std::map<std::string, const RobustnessRow*>> by;
  std::vector<std::tuple<std::string, std::string, std::string>> order;
  for (const auto& row : r.rows) {
    const auto k = std::make_tuple(row.cell, row.scenario, row.mismatch);
    if (!by.count(k)) order.push_back(k);
    by[k][row.method] = &row;
  }
  std::size_t shown = 0;
  for (const auto& k : order) {
    const auto& m = by.at(k);
    if (!std::all_of(std::begin(cols), std::end(cols), [&](const char* c) { return m.count(c) > 0; })) continue;
    if (misses_only && m.at(kRecommendedMethod)->goal_met) continue;
    ++shown;
    s += "| " + md_text(std::get<0>(k)) + " | " + md_text(std::get<1>(k)) + " | " + md_text(std::get<2>(k)) + " |";
    for (const char* c : cols) s += fmt::format(" {:.1f} |", m.at(c)->p95_ov_mV);
    for (const char* c : cols) s += fmt::format(" {:.4f} |", m.at(c)->t80_over_oracle);
    for (const char* c : cols) s += m.at(c)->goal_met ? " yes |" : " **no** |";
    s += "\n";
  }
  if (misses_only && shown == 0) return method_info(kRecommendedMethod).label + " meets the goal in every row.\n";
  return s;
}

std::string recommended_summary_md(const RobustnessResult& r) {
  std::size_t rows = 0, met = 0;
  double worst_ov = 0, worst_t80 = 0;
  std::string misses;
  for (const auto& row : r.rows) {
    if (row.method != kRecommendedMethod) continue;
    ++rows;
    worst_ov = std::max(worst_ov, row.p95_ov_mV);
    worst_t80 = std::max(worst_t80, row.t80_over_oracle);
    if (row.goal_met) ++met;
    else
      misses += fmt::format("{}{} {} {} (p95 OV {:.1f} mV, t80/oracle {:.4f})", misses.empty() ? "" : "; ", md_text(row.cell),
                            md_text(row.scenario), md_text(row.mismatch), row.p95_ov_mV, row.t80_over_oracle);
  }
  return fmt::format(
      "**Recommended controller: {}** (`--method recommended`; docs/near-oracle.md). It meets the near-oracle goal "
      "(p95 OV <= {:.0f} mV on the true voltage, 10 mV more under a voltage sensor reading 10 mV low; t80 <= {:.2f} x "
      "the causal oracle's) in {} of {} (cell, scenario, mismatch) "
      "rows of the robustness experiment ({} trials per row{}); worst row p95 OV {:.1f} mV, worst t80/oracle {:.4f}. {}\n",
      method_info(kRecommendedMethod).label, kGoalP95OvMv, kGoalT80Ratio, met, rows, r.trials, r.reduced ? ", reduced: `krbms robustness` runs 20" : "", worst_ov,
      worst_t80, misses.empty() ? std::string("It misses none.") : "It misses: " + misses + ".");
}

std::string table_md(const RobustnessResult& r) {
  std::string s = fmt::format(
      "{} trials per row{}. Goal: p95 OV <= {:.0f} mV on the true voltage (plus a class's stated allowance: 10 mV "
      "in vbias-10mV, where no controller that regulates on the voltage sensor can see the bias) and t80 <= {:.2f} x "
      "the causal oracle's (the oracle held to the voltage sensor: the oracle itself in every class without a "
      "voltage sensor bias; A47).\n\n",
      r.trials, r.reduced ? " (reduced: `krbms robustness --out DIR` runs the full table)" : "", kGoalP95OvMv,
      kGoalT80Ratio);
  s += recommended_summary_md(r) + "\n";
  s += "### Per mismatch class (every cell, scenario and trial of the class)\n\n" + robustness_class_table_md(r);
  s += "\n### The paper's argument: residual learning vs re-identification\n\n" + robustness_verdicts_md(r);
  s += "\n### Near-oracle goal per cell, scenario and mismatch\n\n" + robustness_goal_table_md(r, false);
  return s;
}

std::string table_md(const GatingResult& r) {
  const GateCandidate& ch = r.gate_tuning.chosen;
  std::string s = fmt::format("Tuned gate (on {} with held-out seeds): theta = {:.0f} mV, tau = {:.0f} mV, SOH_th = {:.2f}.\n\n",
                              fmt::join(r.gate_tuning.tuning_cells, ", "), 1e3 * ch.theta_v, 1e3 * ch.tau_v, ch.soh_th);
  s += "| cell | scenario | OV K-only | OV K-R | OV gated | OV tuned gate [mV] | t80 K-only | t80 K-R | t80 gated | "
       "t80 tuned [s] | gated − K-only OV [mV] (p) | tuned − K-only OV [mV] (p) |\n"
       "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n";
  for (const auto& row : r.rows)
    s += fmt::format(
        "| {} | {} | {:.1f} | {:.1f} | {:.1f} | {:.1f} | {:.0f} | {:.0f} | {:.0f} | {:.0f} | {:+.1f} ({}) | {:+.1f} ({}) |\n",
        md_text(row.cell), md_text(row.scenario), row.ov_konly_mV, row.ov_kr_mV, row.gated.ov_mV, row.tuned.ov_mV, row.t80_konly_s,
        row.t80_kr_s, row.gated.t80_s, row.tuned.t80_s, row.gated.vs_konly_ov_diff_mV, format_p(row.gated.vs_konly_ov_p),
        row.tuned.vs_konly_ov_diff_mV, format_p(row.tuned.vs_konly_ov_p));
  return s;
}

std::string experiment_table_md(const ExperimentResult& r) {
  return std::visit([](const auto& x) { return table_md(x); }, r);
}

}  // namespace krbms
