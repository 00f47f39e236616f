#include "krbms/jobs/experiment_job.hpp"

#include <algorithm>

#include "krbms/jobs/parse.hpp"
#include "krbms/sim/builtin_cells.hpp"

namespace krbms {

ExperimentJobResult run_experiment_job(const ExperimentRequest& request, const StageProgress& progress,
                                       const std::atomic<bool>* cancel) {
  const auto& names = experiment_names();
  if (std::find(names.begin(), names.end(), request.name) == names.end())
    run_experiment(request.name, ExperimentSettings{});  // throws the UsageError listing the names
  ExperimentSettings es;
  if (request.cells.empty()) {
    for (const auto& n : builtin_cell_names()) es.cells.push_back(builtin_cell(n, request.cell_set));
  } else {
    es.cells = request.cells;
  }
  es.trials = request.trials;
  es.base_seed = request.base_seed;
  es.threads = request.threads;
  es.extra_methods = checked_methods(request.extra_methods);
  es.horizon_s = request.horizon_s;
  es.scenario_set = request.scenario_set;
  es.params = request.params;
  es.progress = progress;
  ExperimentJobResult r;
  // Tuned whether or not this experiment runs the MPC (nearoracle does, the
  // others only with --extra-methods mpc), as krbms reproduce tunes it before
  // every experiment: grid.json records the values, so the files are the same.
  MpcTuningPolicy policy = request.mpc;
  policy.scenario_set = request.scenario_set;
  r.mpc_tuning = choose_mpc(es.cells, es.base_seed, es.threads, true, policy, es.params, progress);
  throw_if_cancelled(cancel, "interrupted");
  r.result = run_experiment(request.name, es);
  throw_if_cancelled(cancel, "interrupted");
  return r;
}

}  // namespace krbms
