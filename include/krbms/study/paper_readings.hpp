// Issue 31: which reading of the paper's open protocol choices reproduces
// its Table 3. For each reading of a declared family (study/fit_paper
// PaperReading: the belief convention and the metric window per scenario)
// the same identification is run from scratch, with declared training and
// prediction sets:
//   training  -- the CC-CV and K-only rows of every cell (the six plant
//                values per cell, fit-paper) and the t80 of the K-R rows
//                (the ridge lambda, fit-paper --fit-lambda);
//   tuning    -- the MPC's gain and rate limit by the paper's rule (spec
//                section 5.2) on held-out seeds, under the reading's S1;
//   prediction-- K-R's OV and RMSE and every MPC number.
// Then the main grid under the reading, and the count of the 144 numbers
// within issue 31's tolerances (paper_agreement).
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "krbms/study/fit_paper.hpp"
#include "krbms/study/grid.hpp"
#include "krbms/study/paper_results.hpp"

namespace krbms {

struct PaperReadingsOptions {
  std::vector<std::string> cells{"RW9", "RW3", "RW20", "RW13"};
  std::string start_cell_set = "literature";  ///< the built-in set whose values every plant fit starts from
  std::uint64_t trials = 20;            ///< evaluation trials per (cell, scenario, method)
  std::uint64_t base_seed = 0;          ///< the evaluation grid's base seed
  std::uint64_t mpc_heldout_trials = 3; ///< the MPC tuning's held-out trials per cell
  PaperFitOptions fit{};                ///< the plant fit (and the lambda fit's trials and seed); fit.reading is set per reading
  PaperLambdaGrid lambda_grid{0.0, 3.0, 0.25};
  unsigned threads = 0;
};

struct PaperReadingResult {
  PaperReading reading;
  std::vector<PaperFitCell> cells;      ///< the plant fit per cell
  double fit_cost = 0;                  ///< the plant fit's cost, summed over the cells
  double lambda = 0;                    ///< the lambda fitted to the K-R t80 rows
  MpcTuning mpc;                        ///< the MPC as tuned under this reading
  std::vector<PaperComparison> rows;    ///< Table 3 beside the twin under this reading
  PaperAgreement agreement;
};

/// Throws UsageError for no readings, no cells or zero trials.
std::vector<PaperReadingResult> compare_paper_readings(const std::vector<PaperReading>& readings,
                                                       const PaperReadingsOptions& opt, const Progress& progress = {});

/// Numbers within tolerance of `a` whose method is `method` ("cccv", "konly", "kr", "mpc"), and their count.
std::pair<std::size_t, std::size_t> agreement_of_method(const PaperAgreement& a, const std::string& method);

}  // namespace krbms
