// krbms grid: the Monte-Carlo grid (jobs/grid_job) written as runs.csv,
// summary.csv, tests.csv, table.md and grid.json; SIGINT/SIGTERM stop it
// (exit 130) with nothing written (jobs/results_folder.hpp).
#include <cstdint>
#include <iostream>
#include <memory>

#include "commands.hpp"
#include "grid_mpi.hpp"
#include "protocol_options.hpp"
#include "krbms/io/atomic_file.hpp"
#include "krbms/io/toml_io.hpp"
#include "krbms/jobs/grid_job.hpp"
#include "krbms/jobs/parse.hpp"
#include "krbms/jobs/sweep.hpp"
#include "krbms/sim/error.hpp"
#include "krbms/jobs/results_folder.hpp"
#include "krbms/report/grid_report.hpp"
#include "krbms/sim/builtin_cells.hpp"

namespace krbms::cli {

namespace {

struct GridOptions {
  CampaignSelection sel;  // --cells, --cell-file, --scenarios, --scenario-file, --cell-set, --scenario-set
  std::string methods = "cccv,mpc,konly,kr", out;
  std::vector<std::string> compare, sweeps;
  std::uint64_t trials = 20, seed = 0, heldout = 3;
  unsigned threads = 0;
  std::string shard;
  bool no_tune = false, mpi = false;
  Tuning tune;
  ProtocolOptions protocol;
};

GridRequest grid_request(const GridOptions& o) {
  GridRequest req;
  // Files alone replace the built-in list; with the list flag they are added to it.
  req.cells = o.sel.load_cells();
  // Each --sweep level a variant of every scenario (after the overrides).
  std::vector<ScenarioSweep> sweeps;
  for (const auto& s : o.sweeps) {
    sweeps.push_back(parse_sweep(s, "--sweep"));
    if (o.sel.overrides.given(sweeps.back().field))
      throw UsageError("--sweep " + sweeps.back().field + " and its override " + flag_of(sweeps.back().field) +
                       " were both given: give one");
  }
  req.scenarios = sweep_scenarios(o.sel.load_scenarios(), sweeps, "--sweep");
  req.methods = split_list(o.methods);
  req.trials = o.trials;
  req.base_seed = o.seed;
  req.threads = o.threads;
  req.params = o.tune.params();
  if (!o.shard.empty()) req.shard = parse_shard(o.shard, "--shard");
  for (const auto& c : o.compare) req.compare.push_back(parse_compare(c, "--compare"));
  req.mpc.tune = !o.no_tune;
  req.mpc.user_override = o.tune.mpc_given();
  req.mpc.heldout_trials = o.heldout;
  req.mpc.scenario_set = o.sel.scenario_set;
  req.protocol = o.protocol.load();
  return req;
}

int write_grid(const GridOptions& o, const GridResult& r, ResultsFolder& folder);

int run_grid_command(const GridOptions& o) {
  const GridRequest req = grid_request(o);
  grid_config(req);  // usage errors before the signal handler and any charge
  const StageProgress progress = progress_bars();  // installs the SIGINT/SIGTERM handler
  if (o.mpi)  // only rank 0 writes, so only it builds the results folder (after the charges)
    return run_grid_mpi(req, progress, catch_interrupts(), [&o](const GridResult& r) {
      ResultsFolder folder(o.out, "--out");
      return write_grid(o, r, folder);
    });
  ResultsFolder folder(o.out, "--out");
  return write_grid(o, run_grid_job(req, progress, catch_interrupts()), folder);
}

int write_grid(const GridOptions& o, const GridResult& r, ResultsFolder& folder) {
  write_grid_outputs(folder.path(), grid_config_json(r.config, r.mpc_tuning), r.config, r.runs, r.mpc_tuning);
  folder.commit();
  if (r.config.shard_count == 1) {
    std::cout << read_text_file(o.out + "/table.md");
  } else {
    std::cout << "shard " << r.config.shard_index << "/" << r.config.shard_count << ": " << r.runs.size()
              << " runs written to " << o.out << " (combine with krbms merge)\n";
  }
  return 0;
}

}  // namespace

void add_grid_command(CLI::App& app, Commands& commands) {
  auto o = std::make_shared<GridOptions>();
  auto* grid = app.add_subcommand("grid", "Monte-Carlo grid: cells x scenarios x methods x trials, paired tests");
  o->sel.add_to(grid, true);  // every scenario field as an override of every scenario, as faults'
  grid->add_option("--methods", o->methods, "methods, comma-separated: " + method_names_help());
  grid->add_option("--trials", o->trials, "trials per (cell, scenario, method)")->check(CLI::PositiveNumber);
  grid->add_option("--seed", o->seed, "base seed of the trial schedule")->check(CLI::NonNegativeNumber);
  grid->add_option("--threads", o->threads, "worker threads (0: all cores)")->check(CLI::NonNegativeNumber);
  grid->add_option("--shard", o->shard, "run only shard i of N (i/N, 0-based); combine with krbms merge");
  grid->add_option("--compare", o->compare,
                   "extra paired test A:B (repeatable), in tests.csv and table.md (difference A - B on shared noise)");
  grid->add_option("--sweep", o->sweeps,
                   "FIELD=v1,v2,...: every scenario at each value of a scenario field (any field of the schema, "
                   "e.g. t_amb_c=0,5,10 or stop=soc,taper; each value range-checked), a variant named "
                   "<id>-FIELD=value; repeatable: every combination");
  grid->add_option("--heldout-trials", o->heldout, "held-out trials per cell for the MPC tuning")
      ->check(CLI::PositiveNumber);
  grid->add_flag("--mpi", o->mpi,
                 "run as one rank of an MPI job (mpirun -n N krbms grid ... --mpi): rank r runs shard r/N, rank 0 "
                 "writes the merged result, byte-identical to one process (docs/cluster.md)");
  grid->add_flag("--no-tune", o->no_tune,
                 "skip the MPC tuning (done on held-out seeds unless --mpc-gain or --mpc-rate-limit-a-per-s is given); "
                 "the MPC runs at those flags or their defaults");
  grid->add_option("--out", o->out, "output folder")->required();
  add_quiet_flag(grid);
  o->tune.add_to(grid);
  o->protocol.add_to(grid);
  commands.push_back({grid, [o] { return run_grid_command(*o); }});
}

}  // namespace krbms::cli
