#include "krbms/report/protocol_report.hpp"

#include <fmt/format.h>

namespace krbms {

namespace {

std::string paper_label(const std::string& method) { return method == "cccv" ? "CC-CV" : method == "konly" ? "K-only" : method; }

}  // namespace

std::string protocol_study_md(const ProtocolStudy& s, std::uint64_t trials) {
  std::string o;
  o += "Candidate readings of the stop rule and metric window, CC-CV and K-only on the four cells, " +
       std::to_string(trials) + " trial(s) each (`krbms protocol-study`). RMSE error: RMS over the 24 model-only "
       "rows of Table 3 of (twin - paper) / paper. Ends rising: charges that ended above 4.20 V with their true "
       "voltage still rising over their last step (cut off before their peak).\n\n";
  o += "| candidate | rule | CC-CV largest mean OV [mV] (paper 0.0) | RMSE error | ends rising |\n";
  o += "|---|---|---:|---:|---:|\n";
  for (std::size_t k = 0; k < s.scores.size(); ++k) {
    const auto& sc = s.scores[k];
    std::string rule;
    for (const auto& c : protocol_candidates())
      if (c.name == sc.candidate) rule = c.description;
    o += "| " + sc.candidate + " | " + rule + " | " + fmt::format("{:.2f}", sc.cccv_ov_max_mv) + " | " +
         fmt::format("{:.0f} %", 100.0 * sc.rmse_rel_rms) + " | " + std::to_string(sc.ended_rising) + " |\n";
  }
  o += "\nMeans over the four cells (RMSE: the range of the per-cell means), twin / paper:\n\n";
  o += "| candidate | scenario | method | t80 [s] | OV [mV] | RMSE [mV] (cells) |\n";
  o += "|---|---|---|---:|---:|---:|\n";
  for (const auto& r : s.rows)
    o += fmt::format("| {} | {} | {} | {:.0f} / {:.0f} | {:.1f} / {:.1f} | {:.1f} ({:.0f}-{:.0f}) / {:.1f} |\n", r.candidate,
                     r.scenario, paper_label(r.method), r.t80_s, r.paper_t80_s, r.ov_mv, r.paper_ov_mv, r.rmse_mv,
                     r.rmse_min_mv, r.rmse_max_mv, r.paper_rmse_mv);
  return o;
}

}  // namespace krbms
