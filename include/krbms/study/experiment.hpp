// What every experiment of the paper (spec §8) shares: its settings, its
// grids, and the K-R-vs-K-only contrast row most of them report. Each
// experiment has its own header (crosscell.hpp, sweeps.hpp, ablation.hpp,
// residual.hpp, robustness.hpp, gating.hpp) and returns a typed result;
// report/experiment_tables formats it, io/experiment_json serializes it.
#pragma once
#include <functional>
#include <string>
#include <vector>

#include "krbms/study/grid.hpp"

namespace krbms {

struct ExperimentSettings {
  std::vector<CellParams> cells;       ///< default: the four built-in cells
  std::uint64_t trials = 20;
  std::uint64_t base_seed = 0;
  unsigned threads = 0;
  MethodParams<double> params{};       ///< MPC as tuned by the main grid
  std::string scenario_set = kPaperScenarioSet;  ///< the built-in S1, S3, S5 of this set (A11)
  double horizon_s = 0;                ///< 0: each scenario's own horizon
  /// Run these methods too in every grid of every experiment (e.g. oracle,
  /// ekf, kof): their rows are in runs.csv, summary.csv and tests.csv; the
  /// experiment's own table keeps the paper's methods.
  std::vector<std::string> extra_methods;
  /// The robustness experiment's trials per row (0: `trials`); krbms
  /// reproduce runs it reduced (docs/near-oracle.md).
  std::uint64_t robustness_trials = 0;
  /// Makes a progress callback for a label (may return an empty one).
  std::function<Progress(const std::string&)> progress;
  /// Earlier complete grids (krbms reproduce: the main grid, then the parts
  /// of the experiments already run): a charge an experiment would repeat
  /// exactly is taken from them (run_grid with RunReuse; bit-identical results).
  RunReuse reuse;
};

/// One grid of an experiment (most have one; crosscell has one per split).
struct ExperimentPart {
  std::string name;  ///< "" for the single part, "split1".. for crosscell
  GridConfig grid;
  std::vector<RunRecord> runs;
};

/// What every experiment's result has; each result struct derives from it
/// and adds its typed rows.
struct ExperimentOutput {
  std::string name;   ///< its folder and the CLI subcommand ("mismatch")
  std::string title;
  std::vector<ExperimentPart> parts;
};

/// Method a against method b in one (cell, scenario) of a part: the paired
/// tests' means on overshoot and t80, and a's mean correction |R|.
struct Contrast {
  std::string cell, scenario;
  double ov_a_mV, ov_b_mV, ov_diff_mV, ov_p;  ///< diff = a − b, paired t-test p
  double t80_a_s, t80_b_s, t80_p;
  double mean_abs_r_a, max_abs_r_a;            ///< method a's |R| [A], mean over trials
};

/// Variant of a scenario: `mutate` changes the fields and the id gets a
/// suffix ("S5-m50"), so its noise seeds are its own. A mutation that leaves
/// every field as it was (a sweep's level at the base scenario's own value:
/// noise x1, no drift, S5's SOH, S1's ambient) gives the base scenario
/// itself, id included: the same charges and seeds as the main grid's.
Scenario scenario_variant(const Scenario& base, const std::string& suffix, const std::function<void(Scenario&)>& mutate);

/// The paired test of `a` vs `b` for one (cell, scenario, metric) in a part;
/// nullptr when absent.
const TestRow* find_test(const std::vector<TestRow>& tests, const std::string& cell, const std::string& scenario,
                         const std::string& a, const std::string& b, const std::string& metric);

}  // namespace krbms
