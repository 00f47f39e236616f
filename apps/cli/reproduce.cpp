// krbms reproduce: the main grid, every experiment, the figures and the
// report with the claim verdicts (jobs/reproduce), built under a temporary
// folder name and put in place at the end; SIGINT/SIGTERM stop it (exit 130)
// leaving the output folder as it was.
#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <string>

#include "commands.hpp"
#include "krbms/jobs/parse.hpp"
#include "krbms/jobs/reproduce.hpp"

namespace krbms::cli {

namespace {

struct ReproduceCommand {
  ReproduceOptions rep;
  std::string only;
  bool no_figures = false;
  CLI::Option* robustness_trials = nullptr;
  CLI::Option* compare_trials = nullptr;
};

/// issue 25: a subset's trials above the main grid's were silently cut to
/// them; given explicitly, they are refused (their defaults, 3 and 5, still
/// follow a smaller --trials or --quick, as documented).
void check_subset_trials(const CLI::Option* opt, std::uint64_t value, std::uint64_t trials, const char* what) {
  if (opt && opt->count() > 0 && value > trials)
    throw UsageError(opt->get_name() + " " + std::to_string(value) + " is more than the main grid's " +
                     std::to_string(trials) + " trials (" + what +
                     " runs at most as many); give at most " + std::to_string(trials) +
                     " (or raise --trials; --quick runs 3)");
}

int run_reproduce(ReproduceCommand& o) {
  ReproduceOptions rep = o.rep;
  const std::uint64_t trials = rep.quick ? std::min(rep.trials, kQuickTrials) : rep.trials;
  check_subset_trials(o.robustness_trials, rep.robustness_trials, trials, "the robustness experiment");
  check_subset_trials(o.compare_trials, rep.compare_trials, trials, "the run on the other cell set");
  rep.only = split_list(o.only);
  rep.figures = !o.no_figures;
  rep.progress = progress_bars();  // installs the SIGINT/SIGTERM handler
  rep.cancel = catch_interrupts();
  const ReproduceResult r = reproduce(rep);
  std::printf("wrote %s/report.md (%zu figures) in %.1f s\n\n", rep.out_dir.c_str(), r.figures.size(), r.seconds);
  for (const auto& c : r.claims) std::printf("  %-4s %-14s %s\n", c.id.c_str(), c.verdict.c_str(), c.claim.c_str());
  return 0;
}

}  // namespace

void add_reproduce_command(CLI::App& app, Commands& commands) {
  auto o = std::make_shared<ReproduceCommand>();
  ReproduceOptions& rep = o->rep;
  auto* repro = app.add_subcommand("reproduce", "main grid + every experiment + figures + report with claim verdicts");
  repro->add_option("--out", rep.out_dir, "output folder (default results)");
  repro->add_option("--trials", rep.trials, "trials per (cell, scenario, method)")->check(CLI::PositiveNumber);
  repro->add_option("--seed", rep.base_seed, "base seed")->check(CLI::NonNegativeNumber);
  repro->add_option("--threads", rep.threads, "worker threads (0: all cores)")->check(CLI::NonNegativeNumber);
  add_scenario_set_option(repro, rep.scenario_set);
  add_cell_set_option(repro, rep.cell_set);
  repro->add_flag("!--no-compare-cell-sets", rep.compare_cell_sets,
                  "skip the second run on the other cell set (the report's verdict comparison)");
  o->compare_trials = repro->add_option("--compare-trials", rep.compare_trials, "trials of that second run (default 5; at most --trials)")
      ->check(between(std::uint64_t{1}, std::uint64_t{10000}));
  o->robustness_trials = repro->add_option("--robustness-trials", rep.robustness_trials,
                    "trials per row of the robustness experiment (default 3; at most --trials; krbms robustness runs 20)")
      ->check(between(std::uint64_t{1}, std::uint64_t{10000}));
  repro->add_option("--only", o->only, "experiments to run, comma-separated (the main grid always runs)");
  repro->add_flag("--quick", rep.quick, "3 trials: a fast look");
  repro->add_flag("--no-figures", o->no_figures, "skip gnuplot");
  add_quiet_flag(repro);
  commands.push_back({repro, [o] { return run_reproduce(*o); }});
}

}  // namespace krbms::cli
