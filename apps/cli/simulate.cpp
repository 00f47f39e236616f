// krbms simulate: one charge, its metrics as a table or JSON, its trace as CSV.
#include <cstdint>
#include <iostream>
#include <memory>
#include <optional>

#include "commands.hpp"
#include "protocol_options.hpp"
#include "krbms/io/atomic_file.hpp"
#include "krbms/jobs/charge_jobs.hpp"
#include "krbms/report/records.hpp"

namespace krbms::cli {

namespace {

struct SimulateOptions {
  Selection sel;
  Tuning tune;
  std::string method = "kr", trace_path;
  std::optional<std::uint64_t> seed;
  std::uint64_t base_seed = 0, trial = 0;
  bool json = false, use_float = false;
  ProtocolOptions protocol;
};

int run_simulate(const SimulateOptions& o) {
  SimRequest req;
  req.cell = o.sel.load_cell();
  req.scenario = o.sel.load_scenario();
  req.method = o.method;
  req.base_seed = o.base_seed;
  req.trial = o.trial;
  req.noise_seed = o.seed;
  req.scalar = o.use_float ? Scalar::kFloat : Scalar::kDouble;
  req.params = o.tune.params();
  req.record_trace = !o.trace_path.empty();
  if (o.protocol.wanted()) return run_protocol_simulate(req, o.protocol, o.trace_path, o.json, o.sel);
  // The trace streams to its file as the charge runs (checked before it starts).
  std::unique_ptr<TraceFileWriter> trace;
  if (req.record_trace) req.trace_sink = (trace = std::make_unique<TraceFileWriter>(o.trace_path)).get();
  const SimResult res = run_simulate_job(req);
  if (trace) trace->commit();
  if (o.json) {
    nlohmann::json j = run_json(res.record);
    // The sets, when not the defaults (as fault-run's record; the default output is as before).
    if (const std::string set = o.sel.cell.stated_cell_set(); !set.empty()) j["cell_set"] = set;
    if (const std::string set = o.sel.scenario.stated_scenario_set(); !set.empty()) j["scenario_set"] = set;
    std::cout << j.dump() << "\n";
  } else {
    std::cout << "ran: " << o.sel.ran_text(req, req.method) << "\n" << runs_table({res.record});
  }
  return 0;
}

}  // namespace

void add_simulate_command(CLI::App& app, Commands& commands) {
  auto o = std::make_shared<SimulateOptions>();
  auto* sim = app.add_subcommand("simulate", "run one charge and print its metrics (without flags: cell " + o->sel.cell.cell +
                                                  " of the " + o->sel.cell.cell_set + " set, scenario " +
                                                  o->sel.scenario.scenario + " of the " + o->sel.scenario.scenario_set +
                                                  " set, method " + o->method + ", trial 0 of base seed 0)");
  o->sel.add_to(sim);
  o->tune.add_to(sim);
  o->protocol.add_to(sim);
  sim->add_option("--method", o->method, "controller: " + method_names_help());
  sim->add_option("--seed", o->seed, "sensor-noise seed (the seed column of runs.csv); default: from --base-seed/--trial")
      ->check(CLI::NonNegativeNumber);
  sim->add_option("--base-seed", o->base_seed, "base seed of the trial schedule")->check(CLI::NonNegativeNumber);
  sim->add_option("--trial", o->trial, "trial index of the schedule")->check(CLI::NonNegativeNumber);
  sim->add_option("--trace", o->trace_path, "write the per-step trace (truth, readings, output, the controller's internal estimates and flags) to this file: MAT (struct trace) when it ends in .mat, else CSV");
  sim->add_flag("--json", o->json, "print one JSON object instead of a table");
  sim->add_flag("--float", o->use_float, "run the controller in single precision");
  commands.push_back({sim, [o] { return run_simulate(*o); }});
}

}  // namespace krbms::cli
