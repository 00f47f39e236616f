// A twin fitted to the paper's model-only rows (issue 15 item 5): the
// paper's twin has values it does not publish -- R0, R1, C1, R2, C2 per cell
// and m*cp. CC-CV's and K-only's rows of Table 3 depend only on the plant and
// the (mismatched) belief, not on any learning or tuning, so these values
// are fitted per cell to those rows (t80, OV, RMSE in S1, S3, S5) by NLopt's
// BOBYQA (bounded, derivative-free: the objective is a Monte-Carlo mean over
// charges), with common random numbers (the same trial seeds at every
// evaluation, so the objective is deterministic). K-R and MPC rows, and every
// other experiment, are then predictions.
#pragma once
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "krbms/sim/cell.hpp"
#include "krbms/study/grid.hpp"

namespace krbms {

/// The fitted values, in this order: R0, R1, tau1 = R1 C1, R2, tau2 = R2 C2, m*cp.
inline constexpr int kPaperFitParams = 6;
extern const std::array<const char*, kPaperFitParams> kPaperFitNames;  ///< "r0_ohm", "r1_ohm", "tau1_s", ...

struct PaperFitTarget {
  std::string scenario, method;  ///< a model-only row of one cell
  double t80_s, ov_mv, rmse_mv;  ///< the paper's means
  double t80_sd, ov_sd, rmse_sd; ///< the paper's std (weights: max(std, floor))
  bool use_t80 = true;           ///< false: no reading reproduces it (S3 CC-CV, A11)
};

struct PaperFitOptions {
  std::uint64_t trials = 20;   ///< trials per row at every evaluation (common random numbers)
  std::uint64_t base_seed = 0x464954;  ///< "FIT": the fit's own seeds, not the evaluation grid's
  unsigned threads = 0;
  int max_evaluations = 400;
  double xtol_rel = 1e-4;      ///< on the log-parameters
};

struct PaperFitCell {
  std::string cell;
  std::array<double, kPaperFitParams> value{};      ///< fitted
  std::array<double, kPaperFitParams> rel_sigma{};  ///< 1-sigma relative uncertainty (Jacobian, log space)
  std::array<double, kPaperFitParams> lower{}, upper{};  ///< the bounds
  std::array<double, kPaperFitParams> start{};      ///< the start (the literature cell)
  double cost = 0;                                  ///< sum of squared weighted residuals at the optimum
  int evaluations = 0;
  std::size_t residuals = 0;
  std::vector<std::string> at_bound;                ///< parameters that ended on a bound
};

struct PaperFit {
  PaperFitOptions options;
  std::vector<PaperFitCell> cells;
};

/// The model-only rows of Table 3 for one cell.
std::vector<PaperFitTarget> paper_fit_targets(const std::string& cell);

/// `cell` with the fitted values put in (C = tau / R, cp = m*cp / mass).
CellParams apply_paper_fit(CellParams cell, const std::array<double, kPaperFitParams>& v);
/// The six values of a cell (the start of a fit).
std::array<double, kPaperFitParams> paper_fit_values(const CellParams& cell);

/// Fits one cell to `targets` from `start` (the values of `cell` when not given).
PaperFitCell fit_cell_to_rows(const CellParams& cell, const std::vector<PaperFitTarget>& targets,
                              const PaperFitOptions& opt,
                              const std::array<double, kPaperFitParams>* start = nullptr);

/// The twin's mean t80, OV and RMSE of `targets`' rows for `cell` (the
/// fit's model; also how a round-trip test makes its synthetic rows).
std::vector<PaperFitTarget> twin_rows(const CellParams& cell, const std::vector<PaperFitTarget>& rows,
                                      const PaperFitOptions& opt);

/// Every cell of `cells` fitted to its Table 3 rows.
PaperFit fit_paper(const std::vector<CellParams>& cells, const PaperFitOptions& opt, const Progress& progress = {});

}  // namespace krbms
