#include "krbms/report/records.hpp"

#include <cstdio>
#include <fmt/format.h>

#include "krbms/sim/methods.hpp"

namespace krbms {


std::vector<std::string> run_columns() {
  std::vector<std::string> c = {"cell", "scenario", "method", "trial", "seed"};
  for (const auto& m : metric_names()) c.push_back(m);
  return c;
}

std::string runs_csv(const std::vector<RunRecord>& runs) {
  std::string out;
  const auto cols = run_columns();
  for (size_t k = 0; k < cols.size(); ++k) out += (k ? "," : "") + cols[k];
  out += "\n";
  for (const auto& r : runs) {
    out += csv_text(r.cell) + "," + csv_text(r.scenario) + "," + csv_text(r.method) + "," + std::to_string(r.trial) + "," +
           std::to_string(r.seed);
    for (const auto& m : metric_names()) out += "," + exact_number(metric_value(r, m));
    out += "\n";
  }
  return out;
}

std::string trace_csv(const std::vector<TraceRow>& trace) {
  std::string out = "time_s,v_true_V,v_meas_V,current_A,i_k_A,r_A,ek_V,soc_true,soc_obs,temp_C\n";
  for (const auto& t : trace)
    out += fmt::format("{},{:.6f},{:.6f},{:.6f},{:.6f},{:.6f},{:.6f},{:.6f},{:.6f},{:.4f}\n", t.time_s,
                       t.v_true_volt, t.v_meas_volt, t.current_a, t.i_k_a, t.r_a, t.ek_v, t.soc_true, t.soc_obs,
                       t.temp_c);
  return out;
}

std::string runs_table(const std::vector<RunRecord>& runs) {
  std::string out = fmt::format("{:<6} {:<4} {:<12} {:>9} {:>9} {:>9} {:>8} {:>8} {:>10} {:>7}\n", "cell", "scen",
                                "method", "t80 [s]", "OV [mV]", "RMSE[mV]", "Ah", "Tpk[C]", "t>4.2V[s]", "refits");
  for (const auto& r : runs) {
    const std::string t80 = r.reached_80 ? fmt::format("{:.0f}", r.t80_s) : fmt::format(">{:.0f}", r.t80_s);
    out += fmt::format("{:<6} {:<4} {:<12} {:>9} {:>9.1f} {:>9.1f} {:>8.3f} {:>8.2f} {:>10.0f} {:>7}\n", r.cell,
                       r.scenario, method_info(r.method).label, t80, r.ov_mv, r.rmse_mv, r.throughput_ah,
                       r.peak_temp_c, r.time_above_s, r.refits);
  }
  return out;
}

}  // namespace krbms
