#include "krbms/report/experiment_tables.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>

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

std::string table_md(const NearOracleResult& r) {
  std::string s = "| cell | scenario | p95 OV oracle | p95 OV MPC | p95 OV K-R | p95 OV EKF | p95 OV K-OF [mV] | "
                  "t80 K-OF / oracle | t80 EKF / oracle | K-OF − K-R OV [mV] (p) | K-OF − MPC OV [mV] (p) | "
                  "K-OF − MPC t80 [s] (p) | K-OF − EKF OV [mV] (p) | goal met K-OF | goal met EKF |\n"
                  "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|---|\n";
  for (const auto& row : r.rows) {
    const NearOracleValues& p95 = row.p95_ov_mV;
    s += fmt::format(
        "| {} | {} | {:.1f} | {:.1f} | {:.1f} | {:.1f} | {:.1f} | {:.4f} | {:.4f} | {:+.1f} ({}) | {:+.1f} ({}) | "
        "{:+.1f} ({}) | {:+.1f} ({}) | {} | {} |\n",
        md_text(row.cell), md_text(row.scenario), p95.oracle, p95.mpc, p95.kr, p95.ekf, p95.kof, row.t80_ratio_kof_oracle,
        row.t80_ratio_ekf_oracle, row.kof_vs_kr_ov_diff_mV, format_p(row.kof_vs_kr_ov_p), row.kof_vs_mpc_ov_diff_mV,
        format_p(row.kof_vs_mpc_ov_p), row.kof_vs_mpc_t80_diff_s, format_p(row.kof_vs_mpc_t80_p),
        row.kof_vs_ekf_ov_diff_mV, format_p(row.kof_vs_ekf_ov_p), row.goal_met ? "yes" : "**no**",
        row.goal_met_ekf ? "yes" : "**no**");
  }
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
