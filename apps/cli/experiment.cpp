// krbms <experiment> --out DIR: one subcommand per experiment of the paper
// (jobs/experiment_job), with the MPC tuned on held-out seeds and written as
// krbms reproduce writes it: the same files as reproduce's <experiment>/
// folder for the same trials and seed.
#include <algorithm>
#include <cstdint>
#include <iostream>
#include <memory>

#include "commands.hpp"
#include "krbms/io/toml_io.hpp"
#include "krbms/jobs/experiment_job.hpp"
#include "krbms/jobs/parse.hpp"
#include "krbms/jobs/reproduce.hpp"
#include "krbms/jobs/results_folder.hpp"
#include "krbms/report/experiment_report.hpp"
#include "krbms/report/experiment_tables.hpp"
#include "krbms/sim/error.hpp"
#include "krbms/study/residual.hpp"

namespace krbms::cli {

namespace {

struct ExperimentOptions {
  std::string name, out;
  std::uint64_t trials = 20, seed = 0, heldout = 3;
  unsigned threads = 0;
  bool no_tune = false;
  bool quick = false;
  std::vector<std::string> cell_files;
  std::string extra_methods;
  std::string scenario_set = kPaperScenarioSet;
  std::string cell_set = "paper-fit";
  CLI::Option* trials_option = nullptr;
};

int run_experiment_command(const ExperimentOptions& o) {
  // issue 25: residual traces the first kResidualTracedTrials trials; more were cut silently.
  if (o.name == "residual" && o.trials_option && o.trials_option->count() > 0 && o.trials > kResidualTracedTrials)
    throw UsageError("residual: --trials " + std::to_string(o.trials) + " is more than the " +
                     std::to_string(kResidualTracedTrials) +
                     " trials the experiment traces per cell and scenario (the mean autocorrelation of eK over "
                     "them); give --trials 1 to " + std::to_string(kResidualTracedTrials));
  ExperimentRequest req;
  req.name = o.name;
  for (const auto& f : o.cell_files) req.cells.push_back(load_cell_toml(f));
  req.trials = o.quick ? std::min(o.trials, kQuickTrials) : o.trials;
  req.base_seed = o.seed;
  req.threads = o.threads;
  req.extra_methods = split_list(o.extra_methods);
  req.mpc.tune = !o.no_tune;  // tuned as krbms reproduce tunes it
  req.mpc.heldout_trials = o.quick ? std::min(o.heldout, kQuickHeldoutTrials) : o.heldout;
  req.scenario_set = o.scenario_set;
  req.cell_set = o.cell_set;
  ResultsFolder folder(o.out, "--out");  // built under a temporary name (jobs/results_folder.hpp)
  const StageProgress progress = progress_bars();  // SIGINT/SIGTERM stop it: exit 130
  const ExperimentJobResult r = run_experiment_job(req, progress, catch_interrupts());
  write_experiment(folder.path(), r.result, r.mpc_tuning);
  folder.commit();
  std::cout << "# " << output_of(r.result).title << "\n\n" << experiment_table_md(r.result);
  return 0;
}

}  // namespace

void add_experiment_commands(CLI::App& app, Commands& commands) {
  for (const auto& name : experiment_names()) {
    auto o = std::make_shared<ExperimentOptions>();
    o->name = name;
    auto* e = app.add_subcommand(name, "experiment '" + name + "' (see docs and krbms reproduce)");
    e->add_option("--out", o->out, "output folder")->required();
    o->trials_option = e->add_option("--trials", o->trials,
                                     name == "residual" ? "trials (residual traces the first 5: at most 5)" : "trials")
                           ->check(CLI::PositiveNumber);
    e->add_option("--seed", o->seed, "base seed")->check(CLI::NonNegativeNumber);
    e->add_option("--threads", o->threads, "worker threads (0: all cores)");
    e->add_option("--cell-file", o->cell_files, "cell TOML files (replace the built-in cells)");
    e->add_option("--extra-methods", o->extra_methods,
                  "also run these methods in every grid of the experiment, comma-separated (e.g. oracle,ekf,kof)");
    e->add_option("--heldout-trials", o->heldout, "held-out trials per cell for the MPC tuning")
        ->check(CLI::PositiveNumber);
    e->add_flag("--no-tune", o->no_tune, "skip the MPC tuning; run the MPC at its defaults");
    e->add_flag("--quick", o->quick,
                "at most " + std::to_string(kQuickTrials) + " trials and " + std::to_string(kQuickHeldoutTrials) +
                    " held-out trials for the MPC tuning, as krbms reproduce --quick runs it" +
                    (name == "robustness" ? "; reproduce runs robustness at " +
                                                std::to_string(ReproduceOptions{}.robustness_trials) +
                                                " trials per row, whose rows --trials " +
                                                std::to_string(ReproduceOptions{}.robustness_trials) + " gives"
                                          : std::string()));
    add_quiet_flag(e);
    add_scenario_set_option(e, o->scenario_set);
    add_cell_set_option(e, o->cell_set);
    commands.push_back({e, [o] { return run_experiment_command(*o); }});
  }
}

}  // namespace krbms::cli
