// The Monte-Carlo engine (spec §3, §7): tasks (cell, scenario, method,
// trial), run on a thread pool, results stored by task index so the output
// is bit-identical for any thread count and completion order.
#pragma once
#include <atomic>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "krbms/sim/protocol.hpp"
#include "krbms/sim/simulate.hpp"
#include "krbms/study/parallel.hpp"
#include "krbms/study/stats.hpp"

namespace krbms {

struct GridTask {
  std::size_t index;  ///< position in the full (unsharded) enumeration
  std::size_t cell, scenario, method;
  std::uint64_t trial;
};

struct MpcTuning {
  bool tuned = false;        ///< false: the values were given, not searched
  double gain = 0, rate_limit_a_per_s = 0;
  double s1_ov_mv = 0, s1_t80_s = 0, cccv_t80_s = 0;
  bool feasible = false;     ///< t80 <= CC-CV's t80 was met
  std::uint64_t heldout_base_seed = 0;
  std::uint64_t heldout_trials = 0;
  struct Candidate { double gain, rate, ov_mv, t80_s; };
  std::vector<Candidate> candidates;
};

/// The EKF baseline's process-noise tuning (issue 6, OPEN A39).
struct EkfTuning {
  double q_soc = 0, q_v_volt = 0, q_r0_frac = 0;
  double ov_mv = 0, t80_s = 0, cccv_t80_s = 0;  ///< means over the held-out charges
  bool feasible = false;                         ///< mean t80 <= CC-CV's mean t80
  std::uint64_t heldout_base_seed = 0;
  std::uint64_t heldout_trials = 0;
  struct Candidate { double q_soc, q_v_volt, q_r0_frac, ov_mv, t80_s; };
  std::vector<Candidate> candidates;
};

struct GridConfig {
  std::vector<CellParams> cells;
  std::vector<Scenario> scenarios;
  std::vector<std::string> methods;
  std::uint64_t trials = 20;
  std::uint64_t base_seed = 0;
  unsigned threads = 0;               ///< 0: all cores
  std::size_t shard_index = 0, shard_count = 1;
  MethodParams<double> params{};
  std::vector<std::pair<std::string, std::string>> compare;  ///< extra A:B pairs for tests.csv
  /// SimRequest::end_at_plant_limit for every charge (krbms robustness).
  bool end_at_plant_limit = false;
  /// When set, every charge runs this protocol with the grid's method in its
  /// one controller step, whose record is the grid's (docs/protocols.md).
  std::shared_ptr<const Protocol> protocol;
};

/// Progress: (done, total), called from the calling thread only.

/// Throws UsageError / InputError for an empty or invalid configuration.
void validate(const GridConfig& cfg);
/// All tasks of the full grid in the documented order: cell, scenario,
/// method, trial (outer to inner); then the shard's slice (index % count == shard).
std::vector<GridTask> grid_tasks(const GridConfig& cfg, bool shard_only = true);

/// Runs every task of the shard. `cancel` (optional) stops early: the
/// function then throws InputError("interrupted").
std::vector<RunRecord> run_grid(const GridConfig& cfg, const Progress& progress = {},
                                const std::atomic<bool>* cancel = nullptr);

/// The records of earlier, complete (unsharded) grids, which a later grid
/// may take instead of simulating the same charge again (krbms reproduce: the
/// experiments that repeat charges of the main grid or of an earlier
/// experiment).
struct RunReuse {
  const GridConfig* cfg = nullptr;
  const std::vector<RunRecord>* runs = nullptr;  ///< run_grid(*cfg), in grid_tasks order
  /// Further earlier grids and their runs, searched in order after the first.
  std::vector<std::pair<const GridConfig*, const std::vector<RunRecord>*>> more;
};

/// run_grid, except that a task whose charge an earlier grid already ran --
/// the identical cell (every field), scenario (every field), method, trial,
/// base seed and method parameters (every field) -- takes that record instead
/// of re-simulating it. The simulation is deterministic, so the result is
/// bit-identical to run_grid's (tested). Without a usable `reuse` this is
/// run_grid.
std::vector<RunRecord> run_grid(const GridConfig& cfg, const RunReuse& reuse, const Progress& progress = {},
                                const std::atomic<bool>* cancel = nullptr);

/// Trajectories recorded while a grid runs: the charges `want` selects keep
/// their trace in rows[task index] (recording a trace does not change the
/// record). A selected charge is always simulated, never reused.
struct GridTraces {
  std::function<bool(const GridTask&)> want;
  std::map<std::size_t, std::vector<TraceRow>> rows;
};
std::vector<RunRecord> run_grid(const GridConfig& cfg, const RunReuse& reuse, const Progress& progress,
                                const std::atomic<bool>* cancel, GridTraces* traces);

/// Runs the charges reqs[k] in parallel and hands each result to done(k, r)
/// (called from a worker thread; it must write only its own slot). Charges
/// with the same noise seed -- the methods of one trial -- are dispatched
/// together and share one NoiseTape, drawn by the first of them to start and
/// freed when the last one ends, so the normals of a trial are drawn once.
/// Every result is bit-identical to simulate(reqs[k]) alone, whatever the
/// thread count. Throws the first charge's exception; `cancel` as run_grid.
void run_charges(std::vector<SimRequest> reqs, unsigned threads,
                 const std::function<void(std::size_t, SimResult&&)>& done, const Progress& progress = {},
                 const std::atomic<bool>* cancel = nullptr);
/// The same for `count` charges whose requests `request(k)` makes (called
/// twice a charge, from any thread: it must be a pure function of k), so the
/// requests are never all held: memory is a few words a charge.
void run_charges(std::size_t count, const std::function<SimRequest(std::size_t)>& request, unsigned threads,
                 const std::function<void(std::size_t, SimResult&&)>& done, const Progress& progress = {},
                 const std::atomic<bool>* cancel = nullptr);

/// The runs of a tuning search on held-out seeds: for every (cell, scenario,
/// trial) on `heldout_base_seed`, the `reference` method and each of `n`
/// candidates of `method`, whose parameters `set(q, params)` writes over
/// `base`. Both are in (cell, scenario, trial) order, the same rows.
struct CandidateRuns {
  std::vector<RunRecord> reference;
  std::vector<std::vector<RunRecord>> candidates;  ///< [q][row]
};
CandidateRuns run_candidates(const std::vector<CellParams>& cells, const std::vector<Scenario>& scenarios,
                             std::uint64_t trials, std::uint64_t heldout_base_seed, const MethodParams<double>& base,
                             const std::string& reference, const std::string& method, int n,
                             const std::function<void(int, MethodParams<double>&)>& set, unsigned threads,
                             const Progress& progress = {});

/// The tuning rule shared by the searches: a feasible candidate (t80 within
/// its reference) beats an infeasible one; then lower OV; then lower t80
/// (ties: the first in the grid). Infeasible candidates compare by t80.
bool tuning_improves(bool best_feasible, double best_ov, double best_t80, bool feasible, double ov, double t80);

/// The paper's MPC tuning (spec §5.2): grid search of gain x rate limit on
/// held-out seeds (a base seed derived from, and disjoint from, the
/// evaluation seeds), minimizing mean S1 overshoot over the cells subject to
/// mean t80 <= CC-CV's mean t80 on the same seeds.
MpcTuning tune_mpc(const std::vector<CellParams>& cells, const Scenario& s1, std::uint64_t base_seed,
                   std::uint64_t heldout_trials, unsigned threads, const Progress& progress = {});

/// The EKF's process noise (q_SOC x q_V x q_R0) by grid search on held-out
/// seeds (a base seed derived from, and disjoint from, the evaluation seeds
/// and from the MPC tuning's), over every cell and S1, S3, S5: minimizes
/// the mean overshoot subject to mean t80 <= CC-CV's mean t80 on the same
/// seeds (the MPC rule of spec §5.2 over all three scenarios). The
/// measurement noise is the sensor model's and is not tuned.
EkfTuning tune_ekf(const std::vector<CellParams>& cells, const std::vector<Scenario>& scenarios,
                   std::uint64_t base_seed, std::uint64_t heldout_trials, unsigned threads,
                   const Progress& progress = {});

/// One (cell, scenario, method, metric) summary row.
struct SummaryRow {
  std::string cell, scenario, method, metric;
  Summary s;
};
/// One paired test row: A vs B per (cell, scenario, metric).
struct TestRow {
  std::string cell, scenario, method_a, method_b, metric;
  PairedTest t;
};

/// Metrics summarized in summary.csv and tested in tests.csv.
const std::vector<std::string>& summary_metrics();
const std::vector<std::string>& tested_metrics();

std::vector<SummaryRow> summarize_runs(const std::vector<RunRecord>& runs, const GridConfig& cfg);
/// K-R vs every other method in the grid, plus cfg.compare pairs; pairs are
/// matched on trial (shared noise).
std::vector<TestRow> paired_tests(const std::vector<RunRecord>& runs, const GridConfig& cfg);

}  // namespace krbms
