// The EKF tuning job (krbms tune-ekf): the process noise of the EKF
// baseline chosen on held-out seeds (study/grid tune_ekf, OPEN A39).
#pragma once
#include <cstdint>
#include <vector>

#include "krbms/jobs/job.hpp"
#include "krbms/study/grid.hpp"

namespace krbms {

struct TuneEkfRequest {
  std::vector<CellParams> cells;        ///< empty: the four built-in cells
  std::uint64_t base_seed = 0;          ///< the evaluation base seed; held-out seeds derive from it
  std::uint64_t heldout_trials = 2;     ///< per (cell, scenario)
  std::string scenario_set = kPaperScenarioSet;  ///< the search runs on this set's S1, S3, S5
  unsigned threads = 0;
};

struct TuneEkfResult {
  EkfTuning tuning;
  bool defaults_match = false;          ///< the chosen values are EkfConfig's defaults
};

/// Progress: stage kStageEkfTuning.
TuneEkfResult run_tune_ekf_job(const TuneEkfRequest& request, const StageProgress& progress = {});

}  // namespace krbms
