#include "krbms/jobs/grid_job.hpp"

namespace krbms {

GridConfig grid_config(const GridRequest& request) {
  GridConfig cfg;
  cfg.cells = request.cells;
  cfg.scenarios = request.scenarios;
  cfg.methods = request.methods;
  cfg.trials = request.trials;
  cfg.base_seed = request.base_seed;
  cfg.threads = request.threads;
  cfg.shard_index = request.shard.index;
  cfg.shard_count = request.shard.count;
  cfg.params = request.params;
  cfg.compare = request.compare;
  cfg.protocol = request.protocol;
  validate(cfg);
  return cfg;
}

GridResult run_grid_job(const GridRequest& request, const StageProgress& progress, const std::atomic<bool>* cancel) {
  GridResult r;
  r.config = grid_config(request);
  r.mpc_tuning = choose_mpc(r.config.cells, r.config.base_seed, r.config.threads, runs_mpc(r.config.methods),
                            request.mpc, r.config.params, progress);
  throw_if_cancelled(cancel, "interrupted");
  try {
    r.runs = run_grid(r.config, stage_progress(progress, kStageGrid), cancel);
  } catch (const InputError&) {
    throw_if_cancelled(cancel, "interrupted");  // run_grid's own "interrupted", as Cancelled
    throw;
  }
  throw_if_cancelled(cancel, "interrupted");
  return r;
}

}  // namespace krbms
