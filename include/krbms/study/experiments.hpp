// The paper's further experiments (spec §8), each a function of settings
// returning records; reporters and the reproduce command format them.
#pragma once
#include <functional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "krbms/study/grid.hpp"

namespace krbms {

struct ExperimentSettings {
  std::vector<CellParams> cells;       ///< default: the four built-in cells
  std::uint64_t trials = 20;
  std::uint64_t base_seed = 0;
  unsigned threads = 0;
  MethodParams<double> params{};       ///< MPC as tuned by the main grid
  double horizon_s = 0;                ///< 0: each scenario's own window
  /// Run these methods too in every grid of every experiment (e.g. oracle,
  /// ekf, kof): their rows are in runs.csv, summary.csv and tests.csv; the
  /// experiment's own table keeps the paper's methods.
  std::vector<std::string> extra_methods;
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

struct ExperimentOutput {
  std::string name;
  std::string title;
  std::vector<ExperimentPart> parts;
  nlohmann::json extra = nlohmann::json::object();  ///< experiment-specific numbers
  std::string table_md;                              ///< the experiment's tables
};

/// crosscell, mismatch, noise, drift, ablation, residual, sohsweep, tempsweep.
const std::vector<std::string>& experiment_names();
/// Throws UsageError for an unknown name.
ExperimentOutput run_experiment(const std::string& name, const ExperimentSettings& s);

/// Variant of a scenario: `mutate` changes the fields and the id gets a
/// suffix ("S5-m50"), so its noise seeds are its own. A mutation that leaves
/// every field as it was (a sweep's level at the base scenario's own value:
/// noise x1, no drift, S5's SOH, S1's ambient) gives the base scenario
/// itself, id included: the same charges and seeds as the main grid's.
Scenario scenario_variant(const Scenario& base, const std::string& suffix, const std::function<void(Scenario&)>& mutate);

/// Offline ridge fit of the reservoir read-out on pooled samples (the frozen
/// cross-cell weights): lambda scaled by N / window so each sample is
/// regularized as online. Returns 16 weights; throws InputError on failure.
std::vector<double> fit_offline_weights(const std::vector<TrainingSample>& samples, const KrConfig<double>& cfg);

/// The paired test of `a` vs `b` for one (cell, scenario, metric) in a part;
/// nullptr when absent.
const TestRow* find_test(const std::vector<TestRow>& tests, const std::string& cell, const std::string& scenario,
                         const std::string& a, const std::string& b, const std::string& metric);

}  // namespace krbms
