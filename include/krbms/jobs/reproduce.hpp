// `krbms reproduce`: the main grid, every experiment, the figures, and a
// report whose claim verdicts are computed from the data (study/claims).
#pragma once
#include <atomic>
#include <functional>
#include <string>
#include <vector>

#include "krbms/jobs/job.hpp"
#include "krbms/sim/builtin_cells.hpp"

#include "krbms/report/reproduce_report.hpp"
#include "krbms/study/claims.hpp"
#include "krbms/study/experiments.hpp"

namespace krbms {

/// --quick of reproduce and of every experiment command: at most this many
/// trials, and this many held-out trials for the MPC tuning.
inline constexpr std::uint64_t kQuickTrials = 3;
inline constexpr std::uint64_t kQuickHeldoutTrials = 2;

struct ReproduceOptions {
  std::string out_dir = "results";
  std::uint64_t trials = 20;
  std::uint64_t base_seed = 0;
  unsigned threads = 0;
  std::vector<std::string> only;  ///< experiments to run (empty: all); the main grid always runs
  bool quick = false;             ///< kQuickTrials trials, kQuickHeldoutTrials held-out trials for the MPC tuning
  bool figures = true;
  std::string scenario_set = kPaperScenarioSet;  ///< S1, S3, S5 of this set (A11)
  std::string cell_set = kPaperFitCellSet;       ///< the four built-in cells of this set (A40)
  /// Also run the main grid and the experiments (no faults, no figures) on
  /// the other cell set, into OUT/cells_<set>/, and set its claim verdicts
  /// beside these in the report.
  bool compare_cell_sets = true;
  std::uint64_t compare_trials = 5;  ///< trials of that second run (at most `trials`), to keep reproduce within ~10 s
  double horizon_s = 0;           ///< 0: the scenarios' own horizon (tests use short ones)
  std::uint64_t heldout_trials = 3;  ///< MPC tuning
  /// Trials per row of the robustness experiment (at most `trials`): reduced
  /// to keep reproduce within ~10 s; `krbms robustness` runs 20.
  std::uint64_t robustness_trials = 3;
  std::function<Progress(const std::string&)> progress;
  /// When it turns true the run stops (Cancelled) at the next progress report
  /// of any stage, and the output folder is left as it was.
  const std::atomic<bool>* cancel = nullptr;
};

struct ReproduceResult {
  std::vector<Claim> claims;
  std::vector<std::string> figures;  ///< paths relative to out_dir
  double seconds = 0;
};

/// Writes everything under a temporary folder and puts it in place as
/// out_dir at the end (jobs/results_folder.hpp: a new folder is renamed, an
/// existing one gets the run's entries replaced, its other entries kept).
ReproduceResult reproduce(const ReproduceOptions& opt);

}  // namespace krbms
