// The grid job (krbms grid, krbms.grid()): cells x scenarios x methods x
// trials on one base seed, optionally one shard of it, with the MPC tuned
// by the one rule of jobs/mpc_tuning.
#pragma once
#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "krbms/jobs/job.hpp"
#include "krbms/jobs/mpc_tuning.hpp"
#include "krbms/jobs/parse.hpp"
#include "krbms/study/grid.hpp"

namespace krbms {

struct GridRequest {
  std::vector<CellParams> cells;
  std::vector<Scenario> scenarios;
  std::vector<std::string> methods;      ///< as given (aliases kept: the runs carry these names)
  std::uint64_t trials = 20;
  std::uint64_t base_seed = 0;
  unsigned threads = 0;                  ///< 0: all cores
  Shard shard{};
  std::vector<ComparePair> compare;      ///< extra paired tests A:B
  MethodParams<double> params{};         ///< the MPC's gain and rate limit as the policy decides
  MpcTuningPolicy mpc{};
  std::shared_ptr<const Protocol> protocol;  ///< grid --protocol (study/grid.hpp GridConfig::protocol)
};

struct GridResult {
  GridConfig config;                     ///< as run: params hold the MPC values used
  MpcTuning mpc_tuning;
  std::vector<RunRecord> runs;           ///< the shard's runs, in grid_tasks order
};

/// The grid's configuration before the MPC tuning (validated: UsageError /
/// InputError as validate(GridConfig)).
GridConfig grid_config(const GridRequest& request);

/// Validates, tunes the MPC (see choose_mpc), runs the grid. Progress:
/// stages kStageMpcTuning, kStageGrid. `cancel`: Cancelled("interrupted")
/// (no partial result).
GridResult run_grid_job(const GridRequest& request, const StageProgress& progress = {},
                        const std::atomic<bool>* cancel = nullptr);

}  // namespace krbms
