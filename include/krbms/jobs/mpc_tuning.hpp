// The one rule for the MPC's gain and rate limit in a job: the paper tunes
// them on held-out seeds (spec §5.2, study/grid tune_mpc) -- unless the job
// runs no MPC, the caller turned the tuning off, or the user gave either
// value, which then is used as given.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "krbms/sim/methods.hpp"
#include "krbms/jobs/job.hpp"
#include "krbms/study/grid.hpp"

namespace krbms {

struct MpcTuningPolicy {
  bool tune = true;                   ///< false: --no-tune, tune_mpc=False
  bool user_override = false;         ///< mpc_gain or mpc_rate_limit_a_per_s was given
  std::uint64_t heldout_trials = 3;   ///< held-out trials per cell of the search
  std::string scenario_set = kPaperScenarioSet;  ///< the search runs on this set's S1
};

/// True when `methods` has the MPC.
bool runs_mpc(const std::vector<std::string>& methods);

/// Tunes the MPC on `cells` (held-out seeds derived from `base_seed`) when
/// `runs_mpc` and the policy asks for it, and writes the chosen gain and rate
/// limit into `params`; otherwise leaves `params` alone. Returns what
/// grid.json records: the search (tuned = true) or the values used
/// (tuned = false). Progress: stage kStageMpcTuning.
MpcTuning choose_mpc(const std::vector<CellParams>& cells, std::uint64_t base_seed, unsigned threads, bool runs_mpc,
                     const MpcTuningPolicy& policy, MethodParams<double>& params, const StageProgress& progress = {});

}  // namespace krbms
