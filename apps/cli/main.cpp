// krbms command-line tool: a thin layer over the library. Parses flags,
// calls the library, hands records to reporters, maps errors to exit codes
// (0 ok, 2 usage, 3 bad input file or value).
#include <CLI/CLI.hpp>
#include <algorithm>
#include <cmath>
#include <memory>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <optional>
#include <string>
#include <vector>

#include "krbms/report/experiment_report.hpp"
#include "krbms/report/experiment_tables.hpp"
#include "krbms/sim/error.hpp"
#include "krbms/sim/methods.hpp"
#include "krbms/sim/simulate.hpp"
#include "krbms/io/atomic_file.hpp"
#include "krbms/io/toml_io.hpp"
#include "krbms/sim/builtin_cells.hpp"
#include "krbms/report/grid_report.hpp"
#include "krbms/jobs/reproduce.hpp"
#include "krbms/report/records.hpp"
#include "schema_cli.hpp"

#include <atomic>
#include <chrono>
#include <csignal>
#include <unistd.h>

namespace {

using namespace krbms;

/// Cell and scenario selection shared by the subcommands.
struct Selection {
  std::string cell = "RW9";
  std::string cell_file;
  std::string scenario = "S5";
  std::string scenario_file;
  cli::SchemaOptions<Scenario> overrides{"override: ", false};  // validated with the scenario (exit 3)

  void add_to(CLI::App* app) {
    app->add_option("--cell", cell, "built-in cell (RW9, RW3, RW20, RW13)");
    app->add_option("--cell-file", cell_file, "cell TOML file (overrides --cell)");
    app->add_option("--scenario", scenario, "built-in scenario (S1, S3, S5)");
    app->add_option("--scenario-file", scenario_file, "scenario TOML file (overrides --scenario)");
    overrides.add_to(app, {{"--ambient-c", "t_amb_c", "alias of --t-amb-c"}, {"--drift", "r0_drift_frac", "alias of --r0-drift-frac"}});
  }
  CellParams load_cell() const { return cell_file.empty() ? builtin_cell(cell) : load_cell_toml(cell_file); }
  Scenario load_scenario() const {
    Scenario s = scenario_file.empty() ? builtin_scenario(scenario) : load_scenario_toml(scenario_file);
    overrides.apply(s);
    validate(s, "command line");
    return s;
  }
};

/// Method parameter overrides shared by the subcommands: every schema field
/// (ranges checked at parse time) and the older spellings.
struct Tuning {
  cli::SchemaOptions<MethodParams<double>> options{"", true};
  void add_to(CLI::App* app) {
    options.add_to(app, {{"--lambda", "kr_lambda", "alias of --kr-lambda"},
                         {"--mpc-rate", "mpc_rate_limit_a_per_s", "alias of --mpc-rate-limit-a-per-s"},
                         {"--cccv-gain", "cccv_gain_a_per_v", "alias of --cccv-gain-a-per-v"},
                         {"--kr-raw-ik", "kr_saturate_ik_first",
                          "K-R: add R to the unsaturated I_K (the other reading of spec 5.4; = --kr-saturate-ik-first=false)",
                          "false"}});
  }
  MethodParams<double> params() const { return options.applied({}); }
  /// Either MPC setting given: the grid does not tune the MPC.
  bool mpc_given() const { return options.given("mpc_gain") || options.given("mpc_rate_limit_a_per_s"); }
};

std::atomic<bool> g_interrupted{false};
extern "C" void on_sigint(int) { g_interrupted.store(true); }

/// A progress bar on stderr when it is a terminal; nothing otherwise.
Progress progress_bar(const std::string& label) {
  if (!::isatty(STDERR_FILENO)) return {};
  const auto start = std::chrono::steady_clock::now();
  return [label, start](std::size_t done, std::size_t total) {
    const double el = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    const double rate = el > 0 ? done / el : 0.0;
    const double eta = rate > 0 ? (total - done) / rate : 0.0;
    const int width = 30;
    const int fill = total ? static_cast<int>(width * done / total) : width;
    std::fprintf(stderr, "\r%-10s [%s%s] %zu/%zu  %.0f/s  ETA %.1fs ", label.c_str(), std::string(fill, '#').c_str(),
                 std::string(width - fill, ' ').c_str(), done, total, rate, eta);
    if (done == total) std::fprintf(stderr, "\n");
    std::fflush(stderr);
  };
}

std::vector<std::string> split_csv(const std::string& s) {
  std::vector<std::string> out;
  std::string cur;
  for (char c : s) {
    if (c == ',') { if (!cur.empty()) out.push_back(cur); cur.clear(); }
    else cur += c;
  }
  if (!cur.empty()) out.push_back(cur);
  return out;
}

int cmd_list() {
  std::printf("cells:\n");
  for (const auto& n : builtin_cell_names()) {
    const CellParams c = builtin_cell(n);
    std::printf("  %-5s Q_fresh %.3f Ah  R0 %.4f Ohm  SOH range %.2f-%.2f  OCV(0.5) %.3f V\n", n.c_str(), c.q_fresh_ah,
                c.r0_ohm, c.soh_min, c.soh_max, ocv_at(c.ocv, 0.5));
  }
  std::printf("scenarios:\n");
  for (const auto& s : builtin_scenarios())
    std::printf("  %-3s %-11s ambient %4.1f C  SOH %.2f  mismatch %2.0f %%  CC %.1f C  SOC0 %.2f  window %.0f s\n",
                s.id.c_str(), s.name.c_str(), s.t_amb_c, s.soh, s.mismatch * 100, s.c_rate, s.soc0, s.horizon_s);
  std::printf("methods:\n");
  for (const auto& m : methods()) std::printf("  %-12s %-12s %s\n", m.name.c_str(), m.label.c_str(), m.description.c_str());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"krbms: lithium-ion charging control under model mismatch (K-R, Pasupuleti 2026)"};
  app.require_subcommand(1);
  app.set_version_flag("--version", std::string("krbms 0.1.0"));

  auto* list = app.add_subcommand("list", "show the built-in cells, scenarios and methods");

  Selection sim_sel;
  std::string sim_method = "kr", trace_path;
  std::optional<std::uint64_t> seed;
  std::uint64_t base_seed = 0, trial = 0;
  bool sim_json = false, sim_float = false;
  auto* sim = app.add_subcommand("simulate", "run one charge and print its metrics");
  sim_sel.add_to(sim);
  Tuning sim_tune;
  sim_tune.add_to(sim);
  sim->add_option("--method", sim_method, "cccv, mpc, konly, kr, kr_linear, kr_no_cross, kr_no_soh");
  sim->add_option("--seed", seed, "sensor-noise seed (the seed column of runs.csv); default: from --base-seed/--trial")
      ->check(CLI::NonNegativeNumber);
  sim->add_option("--base-seed", base_seed, "base seed of the trial schedule")->check(CLI::NonNegativeNumber);
  sim->add_option("--trial", trial, "trial index of the schedule")->check(CLI::NonNegativeNumber);
  sim->add_option("--trace", trace_path, "write the per-step trace to this CSV file");
  sim->add_flag("--json", sim_json, "print one JSON object instead of a table");
  sim->add_flag("--float", sim_float, "run the controller in single precision");

  Selection cmp_sel;
  std::uint64_t cmp_seed = 0;
  std::vector<std::string> cmp_methods = main_grid_methods();
  auto* cmp = app.add_subcommand("compare", "charge one cell side by side with several methods (same noise)");
  cmp_sel.add_to(cmp);
  Tuning cmp_tune;
  cmp_tune.add_to(cmp);
  cmp->add_option("--base-seed", cmp_seed, "base seed of the trial schedule (trial 0)")->check(CLI::NonNegativeNumber);
  cmp->add_option("--methods", cmp_methods, "methods to compare")->delimiter(',');

  std::string grid_cells = "RW9,RW3,RW20,RW13", grid_scen = "S1,S3,S5", grid_methods = "cccv,mpc,konly,kr", grid_out;
  std::vector<std::string> grid_cell_files, grid_compare;
  std::uint64_t grid_trials = 20, grid_seed = 0, grid_heldout = 3;
  unsigned grid_threads = 0;
  std::string grid_shard;
  bool grid_no_tune = false;
  auto* grid = app.add_subcommand("grid", "Monte-Carlo grid: cells x scenarios x methods x trials, paired tests");
  grid->add_option("--cells", grid_cells, "built-in cells, comma-separated");
  grid->add_option("--cell-file", grid_cell_files, "cell TOML files (added to --cells)");
  grid->add_option("--scenarios", grid_scen, "built-in scenarios, comma-separated");
  grid->add_option("--methods", grid_methods, "methods, comma-separated");
  grid->add_option("--trials", grid_trials, "trials per (cell, scenario, method)")->check(CLI::PositiveNumber);
  grid->add_option("--seed", grid_seed, "base seed of the trial schedule")->check(CLI::NonNegativeNumber);
  grid->add_option("--threads", grid_threads, "worker threads (0: all cores)")->check(CLI::NonNegativeNumber);
  grid->add_option("--shard", grid_shard, "run only shard i of N (i/N, 0-based); combine with krbms merge");
  grid->add_option("--compare", grid_compare, "extra paired test A:B (repeatable)");
  grid->add_option("--heldout-trials", grid_heldout, "held-out trials per cell for the MPC tuning")->check(CLI::PositiveNumber);
  grid->add_flag("--no-tune", grid_no_tune, "skip the MPC tuning; use --mpc-gain/--mpc-rate or the defaults");
  grid->add_option("--out", grid_out, "output folder")->required();
  Tuning grid_tune;
  grid_tune.add_to(grid);

  ReproduceOptions rep;
  std::string rep_only;
  bool rep_no_figures = false;
  auto* repro = app.add_subcommand("reproduce", "main grid + every experiment + figures + report with claim verdicts");
  repro->add_option("--out", rep.out_dir, "output folder (default results)");
  repro->add_option("--trials", rep.trials, "trials per (cell, scenario, method)")->check(CLI::PositiveNumber);
  repro->add_option("--seed", rep.base_seed, "base seed")->check(CLI::NonNegativeNumber);
  repro->add_option("--threads", rep.threads, "worker threads (0: all cores)")->check(CLI::NonNegativeNumber);
  repro->add_option("--only", rep_only, "experiments to run, comma-separated (the main grid always runs)");
  repro->add_flag("--quick", rep.quick, "3 trials: a fast look");
  repro->add_flag("--no-figures", rep_no_figures, "skip gnuplot");

  // One subcommand per experiment: krbms <experiment> --out DIR.
  struct ExpCmd {
    CLI::App* app;
    std::string name, out;
    std::uint64_t trials = 20, seed = 0;
    unsigned threads = 0;
    std::vector<std::string> cell_files;
    std::string extra_methods;
  };
  std::vector<std::unique_ptr<ExpCmd>> exp_cmds;
  for (const auto& name : experiment_names()) {
    auto e = std::make_unique<ExpCmd>();
    e->name = name;
    e->app = app.add_subcommand(name, "experiment '" + name + "' (see docs and krbms reproduce)");
    e->app->add_option("--out", e->out, "output folder")->required();
    e->app->add_option("--trials", e->trials, "trials")->check(CLI::PositiveNumber);
    e->app->add_option("--seed", e->seed, "base seed")->check(CLI::NonNegativeNumber);
    e->app->add_option("--threads", e->threads, "worker threads (0: all cores)");
    e->app->add_option("--cell-file", e->cell_files, "cell TOML files (replace the built-in cells)");
    e->app->add_option("--extra-methods", e->extra_methods,
                       "also run these methods in every grid of the experiment, comma-separated (e.g. oracle,ekf,kof)");
    exp_cmds.push_back(std::move(e));
  }

  std::vector<std::string> merge_in;
  std::string merge_out;
  auto* merge = app.add_subcommand("merge", "combine grid shard folders into the files a single run writes");
  merge->add_option("shards", merge_in, "shard output folders")->required();
  merge->add_option("--out", merge_out, "output folder")->required();

  void add_nasa_commands(CLI::App&);  // calibrate, inspect: apps/cli/nasa_commands.cpp
  extern int dispatch_nasa_commands();
  add_nasa_commands(app);
  void krbms_add_core_commands(CLI::App&);  // bench, firmware-trace: apps/cli/core_commands.cpp
  krbms_add_core_commands(app);
  void krbms_add_fault_commands(CLI::App&);  // faults, fault-run: apps/cli/fault_commands.cpp
  krbms_add_fault_commands(app);

  std::uint64_t tek_trials = 2, tek_seed = 0;
  unsigned tek_threads = 0;
  std::string tek_out;
  auto* tune_ekf_cmd = app.add_subcommand(
      "tune-ekf", "choose the EKF baseline's process noise on held-out seeds (the values behind its defaults)");
  tune_ekf_cmd->add_option("--heldout-trials", tek_trials, "held-out trials per (cell, scenario)")
      ->check(CLI::Range(std::uint64_t{1}, std::uint64_t{1000}));
  tune_ekf_cmd->add_option("--seed", tek_seed, "evaluation base seed (the held-out seeds derive from it)");
  tune_ekf_cmd->add_option("--threads", tek_threads, "worker threads (0: all cores)");
  tune_ekf_cmd->add_option("--out", tek_out, "also write the candidates as JSON to this file");

  std::string export_name, export_out;
  auto* cell_cmd = app.add_subcommand("cell", "print a built-in cell as a TOML file (a template for --cell-file)");
  cell_cmd->add_option("name", export_name, "built-in cell")->required();
  cell_cmd->add_option("--out", export_out, "write to this file instead of stdout");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? 0 : static_cast<int>(ExitCode::kUsage);
  }

  try {
    if (list->parsed()) return cmd_list();
    if (const int rc = dispatch_nasa_commands(); rc >= 0) return rc;
    int krbms_run_core_commands(const CLI::App&);
    if (const int rc = krbms_run_core_commands(app); rc >= 0) return rc;
    if (tune_ekf_cmd->parsed()) {
      std::vector<CellParams> cells;
      for (const auto& n : builtin_cell_names()) cells.push_back(builtin_cell(n));
      const EkfTuning tu = tune_ekf(cells, tek_seed, tek_trials, tek_threads, progress_bar("EKF tuning"));
      std::printf("EKF tuning on held-out seeds (base %llu, %llu trial(s) per cell x scenario); CC-CV mean t80 %.1f s\n",
                  static_cast<unsigned long long>(tu.heldout_base_seed), static_cast<unsigned long long>(tek_trials),
                  tu.cccv_t80_s);
      std::printf("%10s %10s %10s %12s %10s\n", "q_soc", "q_v_V", "q_r0_frac", "mean OV mV", "t80 s");
      for (const auto& c : tu.candidates)
        std::printf("%10.0e %10.0e %10.0e %12.2f %10.1f%s\n", c.q_soc, c.q_v_volt, c.q_r0_frac, c.ov_mv, c.t80_s,
                    c.q_soc == tu.q_soc && c.q_v_volt == tu.q_v_volt && c.q_r0_frac == tu.q_r0_frac ? "  <- chosen" : "");
      const EkfConfig<double> def{};
      const bool same = def.q_soc == tu.q_soc && def.q_v_volt == tu.q_v_volt && def.q_r0_frac == tu.q_r0_frac;
      std::printf("chosen: q_soc %g, q_v_volt %g, q_r0_frac %g (%s); the built-in defaults are %s\n", tu.q_soc,
                  tu.q_v_volt, tu.q_r0_frac, tu.feasible ? "t80 within CC-CV's" : "no candidate within CC-CV's t80",
                  same ? "these values" : "DIFFERENT");
      if (!tek_out.empty()) {
        nlohmann::ordered_json j;
        j["heldout_base_seed"] = tu.heldout_base_seed;
        j["heldout_trials"] = tek_trials;
        j["cccv_t80_s"] = tu.cccv_t80_s;
        j["chosen"] = {{"q_soc", tu.q_soc}, {"q_v_volt", tu.q_v_volt}, {"q_r0_frac", tu.q_r0_frac},
                       {"ov_mV", tu.ov_mv}, {"t80_s", tu.t80_s}, {"feasible", tu.feasible}, {"defaults_match", same}};
        j["candidates"] = nlohmann::ordered_json::array();
        for (const auto& c : tu.candidates)
          j["candidates"].push_back({{"q_soc", c.q_soc}, {"q_v_volt", c.q_v_volt}, {"q_r0_frac", c.q_r0_frac},
                                     {"ov_mV", c.ov_mv}, {"t80_s", c.t80_s}});
        write_file_atomic(tek_out, j.dump(1) + "\n");
      }
      return 0;
    }
    int krbms_run_fault_commands(const CLI::App&);
    if (const int rc = krbms_run_fault_commands(app); rc >= 0) return rc;
    if (cell_cmd->parsed()) {
      const std::string text = cell_to_toml(builtin_cell(export_name));
      if (export_out.empty()) std::fwrite(text.data(), 1, text.size(), stdout);
      else write_file_atomic(export_out, text);
      return 0;
    }
    if (sim->parsed()) {
      SimRequest req;
      req.cell = sim_sel.load_cell();
      req.scenario = sim_sel.load_scenario();
      req.method = sim_method;
      req.base_seed = base_seed;
      req.trial = trial;
      req.noise_seed = seed;
      req.scalar = sim_float ? Scalar::kFloat : Scalar::kDouble;
      req.params = sim_tune.params();
      req.record_trace = !trace_path.empty();
      const SimResult res = simulate(req);
      if (!trace_path.empty()) write_file_atomic(trace_path, trace_csv(res.trace));
      if (sim_json) std::cout << run_json(res.record).dump() << "\n";
      else std::cout << runs_table({res.record});
      return 0;
    }
    if (grid->parsed()) {
      GridConfig cfg;
      for (const auto& c : split_csv(grid_cells)) cfg.cells.push_back(builtin_cell(c));
      for (const auto& f : grid_cell_files) cfg.cells.push_back(load_cell_toml(f));
      for (const auto& sc : split_csv(grid_scen)) cfg.scenarios.push_back(builtin_scenario(sc));
      cfg.methods = split_csv(grid_methods);
      cfg.trials = grid_trials;
      cfg.base_seed = grid_seed;
      cfg.threads = grid_threads;
      cfg.params = grid_tune.params();
      if (!grid_shard.empty()) {
        const auto slash = grid_shard.find('/');
        try {
          if (slash == std::string::npos) throw std::invalid_argument("no slash");
          size_t used = 0;
          cfg.shard_index = std::stoul(grid_shard.substr(0, slash), &used);
          if (used != slash) throw std::invalid_argument("index");
          cfg.shard_count = std::stoul(grid_shard.substr(slash + 1), &used);
          if (used != grid_shard.size() - slash - 1) throw std::invalid_argument("count");
        } catch (const std::exception&) {
          throw UsageError("--shard '" + grid_shard + "': expected i/N with 0 <= i < N");
        }
      }
      for (const auto& c : grid_compare) {
        const auto colon = c.find(':');
        if (colon == std::string::npos) throw UsageError("--compare '" + c + "': expected A:B");
        cfg.compare.emplace_back(c.substr(0, colon), c.substr(colon + 1));
      }
      validate(cfg);
      std::signal(SIGINT, on_sigint);
      MpcTuning tu;
      const bool has_mpc = std::find(cfg.methods.begin(), cfg.methods.end(), "mpc") != cfg.methods.end();
      if (has_mpc && !grid_no_tune && !grid_tune.mpc_given()) {
        tu = tune_mpc(cfg.cells, cfg.base_seed, grid_heldout, cfg.threads, progress_bar("MPC tuning"));
        cfg.params.mpc.gain = tu.gain;
        cfg.params.mpc.rate_limit_a_per_s = tu.rate_limit_a_per_s;
      } else {
        tu.gain = cfg.params.mpc.gain;
        tu.rate_limit_a_per_s = cfg.params.mpc.rate_limit_a_per_s;
      }
      if (g_interrupted) throw InputError("interrupted: nothing written");
      const auto runs = run_grid(cfg, progress_bar("grid"), &g_interrupted);
      if (g_interrupted) throw InputError("interrupted: nothing written");
      write_grid_outputs(grid_out, grid_config_json(cfg, tu), cfg, runs, tu);
      if (cfg.shard_count == 1) {
        std::cout << read_text_file(grid_out + "/table.md");
      } else {
        std::cout << "shard " << cfg.shard_index << "/" << cfg.shard_count << ": " << runs.size()
                  << " runs written to " << grid_out << " (combine with krbms merge)\n";
      }
      return 0;
    }
    if (repro->parsed()) {
      rep.only = split_csv(rep_only);
      rep.figures = !rep_no_figures;
      rep.progress = [](const std::string& label) { return progress_bar(label); };
      const ReproduceResult r = reproduce(rep);
      std::printf("wrote %s/report.md (%zu figures) in %.1f s\n\n", rep.out_dir.c_str(), r.figures.size(), r.seconds);
      for (const auto& c : r.claims) std::printf("  %-4s %-14s %s\n", c.id.c_str(), c.verdict.c_str(), c.claim.c_str());
      return 0;
    }
    for (const auto& e : exp_cmds) {
      if (!e->app->parsed()) continue;
      ExperimentSettings es;
      if (e->cell_files.empty()) {
        for (const auto& n : builtin_cell_names()) es.cells.push_back(builtin_cell(n));
      } else {
        for (const auto& f : e->cell_files) es.cells.push_back(load_cell_toml(f));
      }
      es.trials = e->trials;
      es.base_seed = e->seed;
      es.threads = e->threads;
      for (const auto& m : split_csv(e->extra_methods)) es.extra_methods.push_back(method_info(m).name);
      es.progress = [](const std::string& label) { return progress_bar(label); };
      MpcTuning tu;
      tu.gain = es.params.mpc.gain;
      tu.rate_limit_a_per_s = es.params.mpc.rate_limit_a_per_s;
      const ExperimentResult out = run_experiment(e->name, es);
      write_experiment(e->out, out, tu);
      std::cout << "# " << output_of(out).title << "\n\n" << experiment_table_md(out);
      return 0;
    }
    if (merge->parsed()) {
      merge_grids(merge_in, merge_out);
      std::cout << read_text_file(merge_out + "/table.md");
      return 0;
    }
    if (cmp->parsed()) {
      const CellParams cell = cmp_sel.load_cell();
      const Scenario sc = cmp_sel.load_scenario();
      std::vector<RunRecord> runs;
      for (const auto& m : cmp_methods) {
        SimRequest req;
        req.cell = cell;
        req.scenario = sc;
        req.method = m;
        req.base_seed = cmp_seed;
        req.params = cmp_tune.params();
        runs.push_back(simulate(req).record);
      }
      std::cout << "Cell " << cell.name << ", scenario " << sc.id << " (" << sc.name << "): ambient " << sc.t_amb_c
                << " C, SOH " << sc.soh << ", mismatch " << sc.mismatch * 100 << " %, CC " << sc.c_rate
                << " C, SOC " << sc.soc0 << " -> window " << sc.horizon_s << " s; trial 0, same sensor noise for every method\n\n";
      std::cout << runs_table(runs);
      return 0;
    }
  } catch (const UsageError& e) {
    std::fprintf(stderr, "krbms: %s\n", e.what());
    return static_cast<int>(ExitCode::kUsage);
  } catch (const InputError& e) {
    std::fprintf(stderr, "krbms: %s\n", e.what());
    return static_cast<int>(ExitCode::kBadInput);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "krbms: internal error: %s\n", e.what());
    return static_cast<int>(ExitCode::kInternal);
  }
  return 0;
}
