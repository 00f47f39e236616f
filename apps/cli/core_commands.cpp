// krbms bench and krbms firmware-trace (see core_commands.hpp): the
// subcommands and the parts both use.
#include "core_commands.hpp"

#include <CLI/CLI.hpp>

#include "cli.hpp"
#include "core_commands_internal.hpp"
#include "krbms/control/kr.hpp"

namespace krbms::cli_core {

Replay replay_charge(const SimRequest& request) {
  Replay r;
  r.req = request;
  r.req.record_trace = true;
  r.req.readings_sink = &r.readings;  // what simulate()'s own loop fed the controller: one loop, no copy of it
  r.sim = simulate(r.req);
  r.req.readings_sink = nullptr;
  return r;
}

std::vector<double> learned_weights(const Replay& r) {
  KrController<double, KrHead::kReservoir> c(believed_model(r.req.cell, r.req.scenario),
                                             method_charge_context(r.req.cell, r.req.scenario, r.req.method),
                                             controller_params(r.req).kr);
  for (const auto& m : r.readings) c.step(m);
  std::vector<double> w;
  for (int k = 0; k < c.kN; ++k) w.push_back(c.weights()[k]);
  return w;
}

std::string g17(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

}  // namespace krbms::cli_core

namespace {
krbms::cli_core::BenchOptions g_bench;
krbms::cli_core::TraceOptions g_trace;
krbms::cli::Selection g_trace_sel;  // firmware-trace: simulate's cell and scenario flags
krbms::cli::Tuning g_trace_tune;    // and its method parameters

int run_trace_command() {
  krbms::cli_core::TraceOptions& t = g_trace;
  t.cell = g_trace_sel.load_cell();
  t.scenario = g_trace_sel.load_scenario();
  t.params = g_trace_tune.params();
  t.stated_cell_set = g_trace_sel.cell.stated_cell_set();
  t.stated_scenario_set = g_trace_sel.scenario.stated_scenario_set();
  return krbms::cli_core::run_firmware_trace(t);
}
}  // namespace


void krbms_add_core_commands(CLI::App& app) {
  krbms::cli_core::BenchOptions& b = g_bench;
  b.cmd = app.add_subcommand("bench", "time every controller step, ridge refits, the plant, whole charges, the grid");
  b.cmd->add_flag("--json", b.json, "print one JSON object");
  b.cmd->add_flag("--quick", b.quick, "fewer repetitions and a 2-trial grid (a few seconds)");
  b.cmd->add_option("--threads", b.threads, "grid threads (0: all cores)");
  b.cmd->add_option("--cpu", b.cpu,
                    "pin the single-thread measurements to this logical CPU (on a shared VM the two vCPUs can differ "
                    "by a third in speed; the grid still uses every CPU)")
      ->check(CLI::NonNegativeNumber);

  krbms::cli_core::TraceOptions& t = g_trace;
  t.cmd = app.add_subcommand("firmware-trace",
                             "write the believed-model parameters, the exact sensor readings and the C++ controller's "
                             "currents of one charge, for examples/firmware");
  g_trace_sel.add_to(t.cmd);  // as simulate's
  g_trace_tune.add_to(t.cmd);
  t.cmd->add_option("--method", t.method, "controller, one of the C API's: " + krbms::cli::method_names_help(true));
  t.cmd->add_option("--seed", t.seed, "sensor-noise seed; default: from --base-seed/--trial")->check(CLI::NonNegativeNumber);
  t.cmd->add_option("--base-seed", t.base_seed, "base seed of the trial schedule")->check(CLI::NonNegativeNumber);
  t.cmd->add_option("--trial", t.trial, "trial index")->check(CLI::NonNegativeNumber);
  t.cmd->add_flag("--float", t.use_float, "single-precision controller");
  t.cmd->add_option("--out-dir", t.out_dir, "output folder (created if missing)")->required();
}

int krbms_run_core_commands(const CLI::App& app) {
  if (!g_bench.cmd || g_bench.cmd->get_parent() != &app) return -1;  // added to another app
  if (g_bench.cmd->parsed()) return krbms::cli_core::run_bench(g_bench);
  if (g_trace.cmd->parsed()) return run_trace_command();
  return -1;
}

