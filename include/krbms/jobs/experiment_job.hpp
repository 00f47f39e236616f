// The experiment job (krbms <experiment> --out DIR): one of the paper's
// further experiments (study/experiments) on its own, with the MPC tuned on
// held-out seeds as krbms reproduce tunes it for the same cells and seed.
#pragma once
#include <atomic>
#include <cstdint>
#include <string>
#include <vector>

#include "krbms/jobs/job.hpp"
#include "krbms/jobs/mpc_tuning.hpp"
#include "krbms/study/experiments.hpp"

namespace krbms {

struct ExperimentRequest {
  std::string name;                         ///< one of experiment_names()
  std::vector<CellParams> cells;            ///< empty: the four built-in cells
  std::uint64_t trials = 20;
  std::uint64_t base_seed = 0;
  unsigned threads = 0;
  std::vector<std::string> extra_methods;   ///< checked: known methods or aliases
  double horizon_s = 0;                     ///< 0: each scenario's own horizon
  std::string scenario_set = kPaperScenarioSet;  ///< the built-in scenarios (A11); also the MPC tuning's
  std::string cell_set = "paper-fit";            ///< the built-in cells when `cells` is empty (A40)
  MethodParams<double> params{};
  MpcTuningPolicy mpc{};
};

struct ExperimentJobResult {
  ExperimentResult result;
  MpcTuning mpc_tuning;
};

/// Runs the experiment. The MPC: choose_mpc on the request's cells and base
/// seed, as krbms reproduce does, so the experiment's files equal those of
/// reproduce's <name>/ folder for the same cells, trials, seed and held-out
/// trials (tested). Progress: kStageMpcTuning, then the experiment's own
/// stage labels. `cancel` is checked between the stages.
ExperimentJobResult run_experiment_job(const ExperimentRequest& request, const StageProgress& progress = {},
                                       const std::atomic<bool>* cancel = nullptr);

}  // namespace krbms
