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
#include "krbms/sim/methods.hpp"
#include "krbms/sim/scenario.hpp"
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

/// Issue 31: one reading of the paper's open protocol choices, applied to the
/// built-in paper scenarios S1, S3, S5: where the believed ECM is taken (A10)
/// and, per scenario, a fixed metric window (stop rule `horizon`, every
/// method simulated and measured over the same window; 0: the scenario's own
/// stop rule, A11). The default is krbms's reading.
/// The scenarios a reading's windows belong to, in PaperReading::window_s order.
inline constexpr const char* kReadingScenarios[3] = {"S1", "S3", "S5"};

struct PaperReading {
  std::string name = "soc";
  BeliefReference belief = BeliefReference::kFreshReference;
  std::array<double, 3> window_s{0.0, 0.0, 0.0};  ///< S1, S3, S5 [s]; 0: the stop rule of the scenario set
};
/// `s` under reading `r` (a scenario other than S1, S3, S5 only gets the belief).
Scenario apply_reading(Scenario s, const PaperReading& r);
/// "belief fresh_reference; windows S1 to 80 % SOC, S3 3800 s, ..." (for tables).
std::string describe_reading(const PaperReading& r);
/// The declared family of readings `krbms paper-readings` compares (57):
/// every belief convention (fresh, aged, true) under each of 19 window sets:
/// the stop rule (w0-0-0); S3 alone capped at 3 800 s (w0-3800-0); 3 800 s
/// everywhere; and S1 in {3400, 3800, 4400, 5000} x S5 in {1700, 1900, 2100,
/// 2400} s with S3 at 3 800 s. Named as parse_reading reads them.
std::vector<PaperReading> paper_reading_family();
/// "aged/w3800-3800-2100": BELIEF (fresh, aged, true) / w + the S1, S3, S5
/// windows in whole seconds (0: the stop rule; else 60 to 86 400 s). A reading
/// named `text`, or one with an empty name when `text` is not of that form.
PaperReading parse_reading(const std::string& text);

struct PaperFitOptions {
  std::uint64_t trials = 20;   ///< trials per row at every evaluation (common random numbers)
  std::uint64_t base_seed = 0x464954;  ///< "FIT": the fit's own seeds, not the evaluation grid's
  unsigned threads = 0;
  int max_evaluations = 400;
  double xtol_rel = 1e-4;      ///< on the log-parameters
  /// > 0: a global stage first, NLopt's CRS2 with local mutation (seeded by
  /// base_seed, so deterministic) over the whole box, then BOBYQA from its best.
  int global_evaluations = 0;
  PaperReading reading{};      ///< the protocol reading the rows are simulated under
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
/// S3 CC-CV's t80 is used only under a reading with a fixed S3 window (the
/// 3 800 s is that window, A11).
std::vector<PaperFitTarget> paper_fit_targets(const std::string& cell, const PaperReading& reading = {});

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
/// `params`: the methods' parameters (the defaults unless given).
std::vector<PaperFitTarget> twin_rows(const CellParams& cell, const std::vector<PaperFitTarget>& rows,
                                      const PaperFitOptions& opt, const MethodParams<double>& params = {});

/// Issue 31: K-R's ridge lambda (A5, on the fixed feature scales of A6)
/// inferred from the t80 column of Table 3's K-R rows, the way the protocol
/// was inferred from K-only's: the R step's shrinkage sets how far below
/// I_max K-R charges in the fresh cell (S1), while S3 and S5 sit at -R_max
/// for any lambda tried. A one-dimensional search on a log grid (every grid
/// value evaluated: the profile is the identifiability statement), common
/// random numbers, the cost sum ((twin - paper) / max(paper std, 10 s))^2
/// over the rows, as fit-paper weighs t80.
struct PaperLambdaGrid {
  double log10_lo = -1.0, log10_hi = 4.0, log10_step = 0.1;
};
struct PaperLambdaFit {
  PaperFitOptions options;
  PaperLambdaGrid grid;
  std::vector<double> lambdas, costs;       ///< the profile, every grid value
  std::vector<std::size_t> rows_within;     ///< per grid value: rows whose t80 is within 1 % of the paper's
  std::size_t best = 0;                     ///< index of the lowest cost (the first on a tie)
  double lambda = 0;                        ///< lambdas[best]
  /// The grid values next to the best with every row within 1 % (a
  /// contiguous run; NaN when the best itself is not such a value).
  double within_lo = 0, within_hi = 0;
  std::vector<std::string> cells;           ///< per row
  std::vector<PaperFitTarget> rows;         ///< the paper's (K-R) rows
  std::vector<PaperFitTarget> twin;         ///< the twin's at the best lambda
};
/// `rows[k]` are the rows of `cells[k]` (paper_lambda_targets, or made up by a round-trip test).
PaperLambdaFit fit_lambda_to_rows(const std::vector<CellParams>& cells, const std::vector<std::vector<PaperFitTarget>>& rows,
                                  const PaperFitOptions& opt, const PaperLambdaGrid& grid = {});
/// Table 3's K-R rows of one cell, t80 only (their OV and RMSE are predictions).
std::vector<PaperFitTarget> paper_lambda_targets(const std::string& cell);

/// Every cell of `cells` fitted to its Table 3 rows.
PaperFit fit_paper(const std::vector<CellParams>& cells, const PaperFitOptions& opt, const Progress& progress = {});

}  // namespace krbms
