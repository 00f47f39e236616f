// The paper's published main grid (Table 3: mean +- std over 20 trials of
// t80, OV and RMSE per cell, scenario and method), as data: the report sets
// the twin beside it and `krbms fit-paper` fits the unpublished cell values
// to its model-only rows. Source: Pasupuleti 2026 (CC BY 4.0), Table 3, as
// copied in ../shared/spec/paper-results.md.
#pragma once
#include <string>
#include <vector>

#include "krbms/sim/simulate.hpp"

namespace krbms {

struct PaperStat {
  double mean = 0, std = 0;
};

/// One row of Table 3 for one cell.
struct PaperRow {
  std::string scenario, method, cell;  ///< "S1", "cccv" (krbms's method name), "RW9"
  PaperStat t80_s, ov_mv, rmse_mv;
};

/// Every row of Table 3: S1, S3, S5 x CC-CV, MPC, K-only, K-R x RW9, RW3, RW20, RW13 (48 rows).
const std::vector<PaperRow>& paper_table3();
/// One row of Table 3 beside the twin's mean and sample std over trials.
struct PaperComparison {
  PaperRow paper;
  PaperStat t80_s, ov_mv, rmse_mv;  ///< the twin's
  std::size_t trials = 0;           ///< 0: the twin has no such runs
  bool fitted = false;              ///< a row the cell set was fitted to (else a prediction)
};
/// Every Table 3 row with the twin's statistics from `runs` (cell, scenario
/// and method matched by name). `fitted_cells`: the cells are the paper-fit
/// set, whose fit used the model-only rows.
std::vector<PaperComparison> compare_with_paper(const std::vector<RunRecord>& runs, bool fitted_cells);

/// How many of Table 3's numbers the twin reproduces (issue 31): a twin mean
/// is within tolerance of the paper's when |twin - paper| <= 1 % of it for
/// t80, max(3 mV, 20 %) for OV, max(5 mV, 10 %) for RMSE.
struct PaperTolerance {
  double t80_rel = 0.01;
  double ov_abs_mv = 3.0, ov_rel = 0.20;
  double rmse_abs_mv = 5.0, rmse_rel = 0.10;
};
struct PaperNumber {
  std::string scenario, method, cell, metric;  ///< metric: "t80", "OV" or "RMSE"
  bool fitted = false;
  double paper = 0, twin = 0, tolerance = 0;
  bool within = false;
};
struct PaperAgreement {
  std::vector<PaperNumber> numbers;  ///< every number of the rows the twin has, in row order (t80, OV, RMSE)
  std::size_t within = 0, fitted = 0, fitted_within = 0, predicted = 0, predicted_within = 0;
};
PaperAgreement paper_agreement(const std::vector<PaperComparison>& rows, const PaperTolerance& tol = {});

/// The effect sizes behind claims C1-C3 (K-R minus K-only, means over the
/// cells the twin ran), in the paper's Table 3 and in the twin (issue 31 item
/// 4: how each effect size compares with the paper's).
struct PaperEffect {
  std::string claim, scenario, metric;  ///< metric: "ov_mV" or "t80_s"
  double paper_diff = 0, paper_base = 0;  ///< mean K-R - K-only, mean K-only
  double twin_diff = 0, twin_base = 0;
  std::size_t cells = 0;
};
std::vector<PaperEffect> paper_effects(const std::vector<PaperComparison>& rows);

/// Rows fixed by plant and belief alone (no learning, no tuning): CC-CV and
/// K-only. The others (MPC, K-R) are predictions of a twin fitted to these.
bool paper_row_is_model_only(const std::string& method);

}  // namespace krbms
