// The paper's Table 3 beside the twin (study/paper_results): a Markdown table
// with every row, a short version for the README, and the scatter figures.
#pragma once
#include <string>
#include <vector>

#include "krbms/report/experiment_figures.hpp"
#include "krbms/study/paper_readings.hpp"
#include "krbms/study/paper_results.hpp"

namespace krbms {

/// Every row: paper t80 / OV / RMSE, twin mean +- std, difference, fitted or predicted.
std::string paper_compare_md(const std::vector<PaperComparison>& rows);
/// Per (scenario, method), the means over the four cells: paper vs twin.
std::string paper_compare_short_md(const std::vector<PaperComparison>& rows);
/// The count of Table 3 numbers within tolerance (paper_agreement), then
/// every miss, grouped by scenario, method and metric, with its known reason.
std::string paper_agreement_md(const PaperAgreement& a);
/// The readings compared by compare_paper_readings: per reading its fit, lambda,
/// MPC tuning and the numbers within tolerance by method, then the best
/// reading's misses (paper_agreement_md).
std::string paper_readings_md(const std::vector<PaperReadingResult>& results, const PaperReadingsOptions& opt);
/// C1-C3's effect sizes, paper vs twin (paper_effects), as a table.
std::string paper_effects_md(const std::vector<PaperEffect>& effects);
/// paper_vs_twin_ov and paper_vs_twin_t80: one marker per cell x scenario x
/// method, by method, with the identity line.
std::vector<Figure> paper_compare_figures(const std::vector<PaperComparison>& rows);

}  // namespace krbms
