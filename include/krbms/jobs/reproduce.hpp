// `krbms reproduce`: the main grid, every experiment, the figures, and a
// report whose claim verdicts are computed from the data.
#pragma once
#include <functional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "krbms/study/experiments.hpp"

namespace krbms {

struct ReproduceOptions {
  std::string out_dir = "results";
  std::uint64_t trials = 20;
  std::uint64_t base_seed = 0;
  unsigned threads = 0;
  std::vector<std::string> only;  ///< experiments to run (empty: all); the main grid always runs
  bool quick = false;             ///< 3 trials, 2 held-out trials for the MPC tuning
  bool figures = true;
  double horizon_s = 0;           ///< 0: the scenarios' own window (tests use short ones)
  std::uint64_t heldout_trials = 3;  ///< MPC tuning
  std::function<Progress(const std::string&)> progress;
};

/// One verdict of spec §9: "supported", "not supported", "mixed" or "not tested".
struct Claim {
  std::string id, claim, verdict, evidence;
  nlohmann::json data;  ///< the numbers behind the verdict (table rows)
};

struct ReproduceResult {
  std::vector<Claim> claims;
  std::vector<std::string> figures;  ///< paths relative to out_dir
  double seconds = 0;
};

ReproduceResult reproduce(const ReproduceOptions& opt);

/// The verdicts from the main grid's paired tests and the experiments'
/// outputs (missing experiments give "not tested"). Pure: no I/O.
std::vector<Claim> evaluate_claims(const GridConfig& grid, const std::vector<RunRecord>& grid_runs,
                                   const std::vector<ExperimentOutput>& experiments);

/// The headline table of the report and README: per scenario, every method's
/// mean and p95 OV and t80 relative to the oracle, with paired tests against
/// K-R and MPC pooled over cells (needs "oracle", "kr" and "mpc" in `runs`).
std::string headline_md(const std::vector<RunRecord>& runs);

}  // namespace krbms
