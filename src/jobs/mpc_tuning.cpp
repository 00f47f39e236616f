#include "krbms/jobs/mpc_tuning.hpp"

#include <algorithm>

namespace krbms {

bool runs_mpc(const std::vector<std::string>& methods) {
  return std::find(methods.begin(), methods.end(), "mpc") != methods.end();
}

MpcTuning choose_mpc(const std::vector<CellParams>& cells, std::uint64_t base_seed, unsigned threads, bool mpc_runs,
                     const MpcTuningPolicy& policy, MethodParams<double>& params, const StageProgress& progress) {
  MpcTuning tu;
  if (mpc_runs && policy.tune && !policy.user_override) {
    tu = tune_mpc(cells, builtin_scenario("S1", policy.scenario_set), base_seed, policy.heldout_trials, threads, stage_progress(progress, kStageMpcTuning));
    params.mpc.gain = tu.gain;
    params.mpc.rate_limit_a_per_s = tu.rate_limit_a_per_s;
  } else {
    tu.gain = params.mpc.gain;
    tu.rate_limit_a_per_s = params.mpc.rate_limit_a_per_s;
  }
  return tu;
}

}  // namespace krbms
