// What the subcommands of the krbms CLI share: the registry main() dispatches
// over, the cell/scenario selection and method-parameter flags (from the
// schema, schema_cli.hpp), progress bars and the exit-code mapping.
//
// Each subcommand is one file apps/cli/<name>.cpp with an add_<name>_command
// function: it adds its flags to the application and registers what runs
// when it was parsed -- parse flags, build the job request (jobs/), call the
// job, hand the records to reporters (report/), return the exit code.
#pragma once
#include <CLI/CLI.hpp>
#include <functional>
#include <string>
#include <vector>

#include "krbms/jobs/job.hpp"
#include "krbms/sim/scenario.hpp"
#include "krbms/sim/methods.hpp"
#include "schema_cli.hpp"

namespace krbms::cli {

/// One subcommand: its CLI11 app and what runs when it was parsed.
struct Command {
  CLI::App* app = nullptr;
  std::function<int()> run;
};
using Commands = std::vector<Command>;

/// Runs `fn` and maps its exceptions to exit codes (printing "krbms: ..." on
/// stderr): UsageError 2, InputError 3 (Cancelled: "interrupted: nothing
/// written"), any other exception 4.
int run_mapped(const std::function<int()>& fn);

/// --scenario-set: which built-in S1, S3, S5 (sim/scenario.hpp, A11).
CLI::Option* add_scenario_set_option(CLI::App* app, std::string& set);
/// --cell-set: which built-in RW9, RW3, RW20, RW13 (sim/builtin_cells.hpp, A40).
CLI::Option* add_cell_set_option(CLI::App* app, std::string& set);

/// Cell and scenario selection shared by the subcommands.
struct Selection {
  std::string cell = "RW9";
  std::string cell_file;
  std::string scenario = "S5";
  std::string scenario_set = kPaperScenarioSet;
  std::string cell_set = "paper-fit";
  std::string scenario_file;
  SchemaOptions<Scenario> overrides{"override: ", false};  // validated with the scenario (exit 3)

  void add_to(CLI::App* app);
  CellParams load_cell() const;
  Scenario load_scenario() const;
};

/// Method parameter overrides shared by the subcommands: every schema field
/// (ranges checked at parse time) and the older spellings.
struct Tuning {
  SchemaOptions<MethodParams<double>> options{"", true};
  void add_to(CLI::App* app);
  MethodParams<double> params() const { return options.applied({}); }
  /// Either MPC setting given: the jobs do not tune the MPC.
  bool mpc_given() const { return options.given("mpc_gain") || options.given("mpc_rate_limit_a_per_s"); }
};

/// A progress bar on stderr when it is a terminal; nothing otherwise.
Progress progress_bar(const std::string& label);
/// Progress bars for the stages of a job (jobs/job.hpp stage names shown as
/// "MPC tuning", "EKF tuning"; other labels as they are).
StageProgress progress_bars();

/// Hostile-input checks added to every subcommand's options by name, after
/// the option's own checks (the count limits before them, issue 19): no option takes an
/// empty value or a NaN / Inf; --out, --out-dir, --trace and --plot are not
/// the filesystem root; --seed, --base-seed and --trial are integers in
/// [0, 2^64); --trials and --heldout-trials are within include/krbms/sim/limits.hpp.
void harden_options(CLI::App& app);

/// The four built-in cells, in builtin_cell_names() order.
std::vector<CellParams> builtin_cells();

}  // namespace krbms::cli
