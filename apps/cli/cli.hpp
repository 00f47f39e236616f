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
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <functional>
#include <sstream>
#include <type_traits>
#include <string>
#include <vector>

#include "krbms/jobs/job.hpp"
#include "krbms/sim/text.hpp"
#include "krbms/sim/scenario.hpp"
#include "krbms/sim/methods.hpp"
#include "krbms/sim/builtin_cells.hpp"
#include "schema_cli.hpp"

namespace krbms {
struct SimRequest;
}

namespace krbms::cli {

/// One subcommand: its CLI11 app and what runs when it was parsed.
struct Command {
  CLI::App* app = nullptr;
  std::function<int()> run;
};
using Commands = std::vector<Command>;

/// Exit code of a run stopped by SIGINT or SIGTERM: 128 + SIGINT, what a
/// shell reports for a command killed by Ctrl-C.
inline constexpr int kExitInterrupted = 130;

/// Runs `fn` and maps its exceptions to exit codes (printing "krbms: ..." on
/// stderr): UsageError 2, InputError 3, any other exception 4; Cancelled, or
/// any exception once SIGINT/SIGTERM arrived, 130 ("krbms: interrupted ...").
int run_mapped(const std::function<int()>& fn);

/// The command line, for clip_args (main() calls it first).
void remember_args(int argc, char** argv);
/// `message` with every command-line argument longer than kMaxQuotedChars
/// that it quotes cut as clip_input cuts it (issue 25): the net under the
/// messages krbms and CLI11 write about a flag's value. An argument that
/// could be a path (<= 4096 bytes, components <= 255) is left whole: messages
/// name files in full.
std::string clip_args(std::string message);

/// Installs (once) the SIGINT and SIGTERM handler of a long command and
/// returns the flag it sets. The handler only sets the flag (the job stops at
/// its next check and its results folder is removed, jobs/results_folder.hpp);
/// it is reset on entry (SA_RESETHAND), so a second Ctrl-C kills at once.
const std::atomic<bool>* catch_interrupts();

/// --quiet on a long command: no progress on stderr (errors still are).
void add_quiet_flag(CLI::App* app);

/// A number in [lo, hi] (an integer when T is): shown in the type column as
/// "in [1, 10000]" (harden_options), refused as "must be an integer in
/// [1, 10000], not 0" (CLI::Range prints "Value 0 not in range 0.000000 to ...").
template <class T>
CLI::Validator between(T lo, T hi) {
  const bool integer = std::is_integral_v<T>;
  auto text = [](T v) {
    std::ostringstream o;
    o << v;
    return o.str();
  };
  const std::string range = "[" + text(lo) + ", " + text(hi) + "]";
  return CLI::Validator(
      [lo, hi, integer, range](std::string& v) -> std::string {
        char* end = nullptr;
        const double x = std::strtod(v.c_str(), &end);
        const bool ok = !v.empty() && *end == '\0' && x >= static_cast<double>(lo) && x <= static_cast<double>(hi) &&
                        (!integer || (x == std::floor(x) && v.find_first_not_of("+-0123456789") == std::string::npos));
        return ok ? std::string() : std::string("must be ") + (integer ? "an integer" : "a number") + " in " + range + ", not " + clip_input(v);
      },
      "in " + range, "between");
}

/// The methods a command takes, from the method registry (sim/methods.hpp),
/// for its help: every method but kr_frozen (only crosscell trains its
/// weights), an alias shown with what it names ("recommended (= kad)");
/// `c_api_only`: the firmware core's (firmware-trace), kr_frozen included.
std::string method_names_help(bool c_api_only = false);

/// --scenario-set: which built-in S1, S3, S5 (sim/scenario.hpp, A11).
CLI::Option* add_scenario_set_option(CLI::App* app, std::string& set);
/// --cell-set: which built-in RW9, RW3, RW20, RW13 (sim/builtin_cells.hpp, A40).
CLI::Option* add_cell_set_option(CLI::App* app, std::string& set);

/// One cell, as every command that takes one chooses it: a built-in cell
/// (--cell, of --cell-set) or a cell TOML file (--cell-file).
struct CellChoice {
  std::string cell = "RW9";
  std::string cell_file;
  std::string cell_set = kPaperFitCellSet;

  /// --cell, --cell-file and --cell-set.
  void add_to(CLI::App* app, const std::string& file_help = "cell TOML file (overrides --cell)");
  CellParams load() const;
  /// The cell set when it is not obvious: a built-in cell of a set other than
  /// the default (paper-fit); "" otherwise (a file, or the default).
  std::string stated_cell_set() const;
  /// --cell or --cell-file was given (the cell command's NAME sets `cell` itself).
  bool given() const { return (cell_opt_ && cell_opt_->count() > 0) || (file_opt_ && file_opt_->count() > 0); }

 private:
  const CLI::Option* cell_opt_ = nullptr;
  const CLI::Option* file_opt_ = nullptr;
};

/// One scenario, as every command that takes one chooses it: a built-in
/// scenario (--scenario, of --scenario-set) or a scenario TOML file
/// (--scenario-file), with every scenario field of the schema as an
/// override (--t-amb-c, --soh, ...; the older --ambient-c, --drift).
struct ScenarioChoice {
  std::string scenario = "S5";
  std::string scenario_file;
  std::string scenario_set = kPaperScenarioSet;
  SchemaOptions<Scenario> overrides{"override: ", false};  // validated with the scenario (exit 3)

  /// --scenario, --scenario-set, --scenario-file and the overrides.
  void add_to(CLI::App* app);
  Scenario load() const;
  /// The scenario set when it is not obvious: a built-in scenario of a set
  /// other than the default (paper); "" otherwise.
  std::string stated_scenario_set() const;
  /// --scenario or --scenario-file was given.
  bool given() const { return (id_opt_ && id_opt_->count() > 0) || (file_opt_ && file_opt_->count() > 0); }

 private:
  const CLI::Option* id_opt_ = nullptr;
  const CLI::Option* file_opt_ = nullptr;
};

/// Cell and scenario selection shared by the subcommands that run one charge
/// (simulate, compare, fault-run, firmware-trace): the same flags in each.
struct Selection {
  CellChoice cell;
  ScenarioChoice scenario;

  void add_to(CLI::App* app);
  CellParams load_cell() const { return cell.load(); }
  Scenario load_scenario() const { return scenario.load(); }
  /// What a charge of `req` (its cell and scenario loaded from this selection)
  /// runs, for a command's text output (issue 30 item 4): "cell RW9 (paper-fit
  /// set; the default), scenario S5 aged (paper set; the default): SOC0 0.10,
  /// ambient 25.0 C, SOH 0.80, mismatch 35 %; sensor-noise seed N (trial 0 of
  /// base seed 0)"; `method` (when not empty) after the scenario.
  std::string ran_text(const SimRequest& req, const std::string& method) const;
};

/// The cells and scenarios of a campaign (grid, faults): --cells and
/// --scenarios (comma-separated built-in names, of --cell-set and
/// --scenario-set), --cell-file and --scenario-file (repeatable). Files alone
/// replace the built-in list; with the list flag they are added to it.
struct CampaignSelection {
  std::string cells = "RW9,RW3,RW20,RW13";
  std::string scenarios = "S1,S3,S5";
  std::vector<std::string> cell_files, scenario_files;
  std::string cell_set = kPaperFitCellSet;
  std::string scenario_set = kPaperScenarioSet;
  /// Overrides of every scenario's fields (with_overrides in add_to); their
  /// ranges are checked at parse time (a usage error naming the flag).
  SchemaOptions<Scenario> overrides{"override of every scenario: ", true};

  void add_to(CLI::App* app, bool with_overrides);
  std::vector<CellParams> load_cells() const;
  /// Validated (a file's scenario with the file's name; overridden ones as
  /// "command line").
  std::vector<Scenario> load_scenarios() const;
  /// Any scenario field was overridden on the command line.
  bool overridden() const;
  /// The built-in lists are used (not replaced by files alone).
  bool uses_builtin_cells() const { return cell_files.empty() || cells_given_->count() > 0; }
  bool uses_builtin_scenarios() const { return scenario_files.empty() || scenarios_given_->count() > 0; }

 private:
  const CLI::Option* cells_given_ = nullptr;
  const CLI::Option* scenarios_given_ = nullptr;
  bool with_overrides_ = false;
};

/// Method parameter overrides shared by the subcommands: every schema field
/// (ranges checked at parse time) and the older spellings of the schema's
/// alias table.
struct Tuning {
  SchemaOptions<MethodParams<double>> options{"", true, true};
  void add_to(CLI::App* app);
  MethodParams<double> params() const { return options.applied({}); }
  /// Either MPC setting given: the jobs do not tune the MPC.
  bool mpc_given() const { return options.given("mpc_gain") || options.given("mpc_rate_limit_a_per_s"); }
};

/// Progress of one stage on stderr: a bar redrawn in place when stderr is a
/// terminal; otherwise plain lines "krbms: <label> 1200/4800 (25 %), 3.1 s
/// elapsed, ETA 9.4 s", one when the stage starts, then at most one every
/// 5 s, and one when it ends. Nothing with --quiet.
Progress progress_bar(const std::string& label);
/// The progress of a long command's stages (jobs/job.hpp stage names shown as
/// "MPC tuning", "EKF tuning"; other labels as they are), cancellable: it
/// installs the SIGINT/SIGTERM handler (catch_interrupts) and every stage
/// throws Cancelled once it fired (jobs/job.hpp cancellable).
StageProgress progress_bars();

/// Hostile-input checks added to every subcommand's options by name, after
/// the option's own checks (the count limits before them, issue 19): no option takes an
/// empty value or a NaN / Inf; --out, --out-dir, --trace and --plot are not
/// the filesystem root; --seed, --base-seed and --trial are integers in
/// [0, 2^64); --trials and --heldout-trials are within include/krbms/sim/limits.hpp.
/// Also the help's defaults (issue 30 item 3): every option whose variable
/// holds a value before parsing gets "(default: <value>)" at the end of its
/// help text, unless the text already names its default.
void harden_options(CLI::App& app);

/// The four built-in cells, in builtin_cell_names() order.
std::vector<CellParams> builtin_cells();

}  // namespace krbms::cli
