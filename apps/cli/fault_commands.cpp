#include "fault_commands.hpp"

#include "cli.hpp"
#include "krbms/jobs/results_folder.hpp"

#include <CLI/CLI.hpp>
#include <cstdio>
#include <iostream>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "krbms/sim/limits.hpp"
#include "krbms/report/fault_report.hpp"
#include "krbms/sim/error.hpp"
#include "krbms/sim/limits.hpp"
#include "krbms/study/fault_campaign.hpp"
#include "krbms/io/atomic_file.hpp"
#include "krbms/io/fault_toml.hpp"
#include "krbms/io/toml_io.hpp"
#include "krbms/jobs/parse.hpp"
#include "krbms/sim/builtin_cells.hpp"
#include "krbms/report/records.hpp"

namespace {

using namespace krbms;

struct FaultCli {
  CLI::App* faults = nullptr;
  CLI::App* run = nullptr;
  // krbms faults
  std::string out, methods, classes, supervisor_file;
  cli::CampaignSelection sel;  // --cells, --cell-file, --scenarios, --scenario-file, the sets, the overrides
  cli::Tuning tune;            // every method parameter, as simulate's
  bool quick = false;
  std::optional<std::uint64_t> trials, fuzz_sequences;
  std::optional<int> fuzz_steps;
  std::uint64_t seed = 0;
  unsigned threads = 0;
  // krbms fault-run
  cli::Selection r_sel;  // --cell, --cell-file, --cell-set, --scenario, --scenario-file, --scenario-set, the overrides
  cli::Tuning r_tune;
  std::string r_method = "kr", r_fault = "none", r_fault_file, r_supervisor_file, r_trace;
  std::uint64_t r_trial = 0, r_seed = 0;
  bool r_supervised = false, r_json = false;
};

FaultCli& fault_cli() {
  static FaultCli s;
  return s;
}

int run_campaign(FaultCli& c) {
  FaultsConfig cfg = default_faults_config(c.quick);
  cfg.cells = c.sel.load_cells();
  cfg.scenarios = c.sel.load_scenarios();
  if (c.sel.uses_builtin_cells()) cfg.cell_set = c.sel.cell_set;
  if (c.sel.uses_builtin_scenarios()) cfg.scenario_set = c.sel.scenario_set;
  if (!c.methods.empty()) cfg.methods = split_list(c.methods);
  if (!c.classes.empty()) cfg.faults = split_list(c.classes);
  if (c.trials) cfg.trials = *c.trials;
  if (c.fuzz_sequences) cfg.fuzz_sequences = *c.fuzz_sequences;
  if (c.fuzz_steps) cfg.fuzz_steps = *c.fuzz_steps;
  cfg.base_seed = c.seed;
  cfg.threads = c.threads;
  cfg.params = c.tune.params();
  if (!c.supervisor_file.empty()) cfg.supervisor = load_supervisor_toml(c.supervisor_file);
  validate(cfg);  // every input checked before the first charge
  ResultsFolder folder(c.out, "--out");  // built under a temporary name (jobs/results_folder.hpp)
  const StageProgress progress = cli::progress_bars();  // SIGINT/SIGTERM stop it: exit 130
  const FaultsResult r = run_faults(cfg, progress, cli::catch_interrupts());
  write_faults(folder.path(), r);
  folder.commit();
  std::cout << read_text_file(c.out + "/table.md");
  std::cout << "\nwrote " << c.out << "/faults.json, runs.csv, summary.csv, fuzz.csv, table.md (" << r.runs.size()
            << " charges, " << r.fuzz.size() << " fuzz groups) in " << static_cast<int>(r.seconds + 0.5) << " s\n";
  return 0;
}

int run_one(FaultCli& c) {
  const CellParams cell = c.r_sel.load_cell();
  const Scenario sc = c.r_sel.load_scenario();
  std::optional<SupervisorOverrides> ov;
  if (!c.r_supervisor_file.empty()) ov = load_supervisor_toml(c.r_supervisor_file);
  const bool supervised = c.r_supervised || ov.has_value();
  const std::string cls = c.r_fault_file.empty() ? c.r_fault : "file";
  SimRequest req = fault_run_request(cell, sc, c.r_method, c.r_fault_file.empty() ? c.r_fault : "none", supervised,
                                     c.r_trial, c.r_seed, c.r_tune.params(), ov);
  if (!c.r_fault_file.empty()) {
    req.faults = load_fault_plan_toml(c.r_fault_file);
    req.fault_seed = fault_seed_of(trial_seed(c.r_seed, cell.name, sc.id, c.r_trial), "file");
  }
  req.record_trace = !c.r_trace.empty();
  // The trace streams to its file as the charge runs (checked before it starts).
  std::unique_ptr<TraceFileWriter> trace;
  if (req.record_trace) req.trace_sink = (trace = std::make_unique<TraceFileWriter>(c.r_trace)).get();
  const SimResult res = simulate(req);
  if (trace) trace->commit();
  const FaultRunRecord rec = fault_run_record(req, res, cls);
  nlohmann::json j = fault_run_json(rec);
  // Which built-in sets, when not the defaults (a campaign's faults.json says so in its config).
  if (const std::string set = c.r_sel.cell.stated_cell_set(); !set.empty()) j["cell_set"] = set;
  if (const std::string set = c.r_sel.scenario.stated_scenario_set(); !set.empty()) j["scenario_set"] = set;
  // Every fault of the plan with the steps it was active (issue 30 item 7:
  // fault_* above are the first one's), and when the charge ended.
  j["faults"] = fault_plan_json(rec);
  j["end_s"] = rec.run.end_s;
  if (c.r_json) {
    std::cout << j.dump() << "\n";
    return 0;
  }
  const bool several = rec.plan.faults.size() > 1;
  for (const char* k : {"cell", "cell_set", "scenario", "scenario_set", "method", "fault", "supervised", "trial",
                        "seed", "fault_kind", "fault_channel", "fault_onset_s", "fault_duration_s", "fault_magnitude",
                        "fault_active_steps", "end_s", "ov_mV", "peak_v_volt", "peak_temp_c", "time_above_limit_s", "t80_s",
                        "fault_detected", "false_trip", "detect_time_s", "detect_delay_s", "tripped",
                        "nonfinite_current_steps", "out_of_range_current_steps"}) {
    const std::string key = k;
    const bool first_fault_key = key == "fault_kind" || key == "fault_channel" || key == "fault_onset_s" ||
                                 key == "fault_duration_s" || key == "fault_magnitude";
    if (several && first_fault_key) continue;  // the first fault's: one line per fault below instead
    if (!j.contains(k)) continue;
    std::printf("%-28s %s\n", k, j[k].dump().c_str());
    if (several && key == "fault_active_steps")
      for (std::size_t n = 0; n < j["faults"].size(); ++n) {
        const nlohmann::json& f = j["faults"][n];
        std::printf("%-28s %s\n", ("fault " + std::to_string(n + 1)).c_str(), f.dump().c_str());
      }
  }
  return 0;
}

}  // namespace

void krbms_add_fault_commands(CLI::App& app) {
  FaultCli& c = fault_cli();
  c.faults = app.add_subcommand(
      "faults", "robustness campaign: every controller x fault class x trials, with and without the safety "
                "supervisor, plus open-loop fuzzing (docs/safety.md)");
  auto* f = c.faults;
  f->add_option("--out", c.out, "output folder (faults.json, runs.csv, summary.csv, fuzz.csv, table.md)")->required();
  f->add_flag("--quick", c.quick, "1 trial per cell and scenario, 2000 fuzz sequences per group: a fast look");
  f->add_option("--trials", c.trials, "trials per (cell, scenario): x 12 = charges per controller, class and mode (default 20)")
      ;  // bounds: the trials limit (cli.cpp harden_options)
  f->add_option("--seed", c.seed, "base seed (the main grid's schedule)");
  f->add_option("--threads", c.threads, "worker threads (0: all cores)")->check(cli::between(0u, static_cast<unsigned>(limits::kMaxThreads)));
  c.sel.add_to(f, true);  // as grid's, with every scenario field as an override (--horizon-s, --soh, ...)
  const FaultsConfig defaults = default_faults_config(false);
  f->add_option("--methods", c.methods,
                "controllers, comma-separated: " + cli::method_names_help() + " (default " + join_list(defaults.methods) + ")");
  f->add_option("--faults", c.classes,
                "fault classes, comma-separated: " + join_list(fault_class_names()) + " (default: all; docs/safety.md)");
  f->add_option("--fuzz-sequences", c.fuzz_sequences, "open-loop fuzz sequences per (method, scalar, mode); 0 skips (default 100000)")
      ->check(cli::between(std::uint64_t{0}, limits::kMaxFuzzSequences));
  f->add_option("--fuzz-steps", c.fuzz_steps, "steps per fuzz sequence (default 64)")
      ->check(cli::between(1, limits::kMaxFuzzSteps));
  f->add_option("--supervisor-file", c.supervisor_file, "TOML overrides of the supervisor settings");
  cli::add_quiet_flag(f);
  c.tune.add_to(f);  // the method parameters, ranges from the schema (--mpc-gain, --mpc-rate, --kr-lambda, ...)

  c.run = app.add_subcommand("fault-run", "one charge of the fault campaign, replayed exactly (or with a fault file)");
  auto* r = c.run;
  c.r_sel.add_to(r);  // as simulate's
  r->add_option("--method", c.r_method, "controller: " + cli::method_names_help());
  r->add_option("--fault", c.r_fault, "fault class of the campaign: " + join_list(fault_class_names()));
  r->add_option("--fault-file", c.r_fault_file, "TOML fault file instead of a class");
  r->add_option("--trial", c.r_trial, "trial index (the main grid's schedule)");
  r->add_option("--base-seed", c.r_seed, "base seed");
  r->add_flag("--supervised", c.r_supervised, "run inside the safety supervisor");
  r->add_option("--supervisor-file", c.r_supervisor_file, "TOML overrides of the supervisor settings (implies --supervised)");
  r->add_option("--trace", c.r_trace, "write the per-step trace to this file: MAT when it ends in .mat, else CSV");
  c.r_tune.add_to(r);
  r->add_flag("--json", c.r_json, "print one JSON object");
}

int krbms_run_fault_commands(const CLI::App&) {
  FaultCli& c = fault_cli();
  if (c.faults && c.faults->parsed()) return run_campaign(c);
  if (c.run && c.run->parsed()) return run_one(c);
  return -1;
}
