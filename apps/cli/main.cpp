// krbms command-line tool: registers the subcommands (one file each,
// apps/cli/<name>.cpp; commands.hpp lists them) and runs the parsed one.
// Each subcommand parses its flags, builds a job request (jobs/), calls the
// job and hands the records to reporters; exit codes: 0 ok, 2 usage, 3 bad
// input file or value, 4 internal error, 130 interrupted (SIGINT, SIGTERM).
#include <CLI/CLI.hpp>
#include <csignal>
#include <cstdio>
#include <set>
#include <string>
#include <vector>

#include "commands.hpp"
#include "core_commands.hpp"
#include "fault_commands.hpp"
#include "krbms/sim/error.hpp"
#include "krbms/study/experiments.hpp"
#include "nasa_commands.hpp"

namespace krbms::cli {

// The command groups with their own add/dispatch pair: each subcommand of the
// group runs the group's dispatcher, which runs the parsed one.
void add_nasa_group(CLI::App& app, Commands& commands) {
  add_nasa_commands(app);
  for (const char* name : {"calibrate", "inspect", "extract"})
    commands.push_back({app.get_subcommand(name), [] { return dispatch_nasa_commands(); }});
}

void add_core_group(CLI::App& app, Commands& commands) {
  krbms_add_core_commands(app);
  for (const char* name : {"bench", "firmware-trace"})
    commands.push_back({app.get_subcommand(name), [&app] { return krbms_run_core_commands(app); }});
}

void add_fault_group(CLI::App& app, Commands& commands) {
  krbms_add_fault_commands(app);
  for (const char* name : {"faults", "fault-run"})
    commands.push_back({app.get_subcommand(name), [&app] { return krbms_run_fault_commands(app); }});
}

namespace {

/// The subcommands, by the function that registers them. Each registration
/// builds its commands' options (with the scenario and method schemas, a
/// few thousand each), and all of them together cost 75 000 heap
/// allocations at every start: 0.1 s of a sanitized build's 0.16 s. So a
/// command line naming a command registers that command's group alone;
/// `krbms --help`, a bare `krbms` and an unknown word register all of them.
struct Group {
  void (*add)(CLI::App&, Commands&);
  std::vector<std::string> names;  ///< the subcommands it registers, in its order
};

const std::vector<Group>& groups() {
  static const std::vector<Group> g = {
      {add_list_command, {"list"}},
      {add_simulate_command, {"simulate"}},
      {add_compare_command, {"compare"}},
      {add_grid_command, {"grid"}},
      {add_reproduce_command, {"reproduce"}},
      {add_experiment_commands, krbms::experiment_names()},
      {add_merge_command, {"merge"}},
      {add_nasa_group, {"calibrate", "inspect", "extract"}},
      {add_core_group, {"bench", "firmware-trace"}},
      {add_fault_group, {"faults", "fault-run"}},
      {add_tune_ekf_command, {"tune-ekf"}},
      {add_cell_command, {"cell"}},
      {add_validate_command, {"validate"}},
      {add_protocol_study_command, {"protocol-study"}},
      {add_fit_paper_command, {"fit-paper"}},
      {add_paper_readings_command, {"paper-readings"}},
  };
  return g;
}

/// Registers the group of `word` when one has it, else every group; then
/// checks that the table above names exactly what was registered (a command
/// missing from it would only be reachable through the full registration).
/// Returns false (after a message) on a mismatch.
bool register_commands(CLI::App& app, Commands& commands, const char* word) {
  const Group* only = nullptr;
  for (const Group& g : groups())
    for (const std::string& n : g.names)
      if (word && n == word) only = &g;
  std::vector<std::string> want;
  for (const Group& g : groups()) {
    if (only && &g != only) continue;
    g.add(app, commands);
    want.insert(want.end(), g.names.begin(), g.names.end());
  }
  std::vector<std::string> have;
  for (const CLI::App* s : app.get_subcommands([](CLI::App*) { return true; })) have.push_back(s->get_name());
  if (have == want) return true;
  std::string h, w;
  for (const auto& n : have) h += " " + n;
  for (const auto& n : want) w += " " + n;
  std::fprintf(stderr, "krbms: internal error: the command table (apps/cli/main.cpp groups) names%s, registered%s\n",
               w.c_str(), h.c_str());
  return false;
}

}  // namespace

}  // namespace krbms::cli

int main(int argc, char** argv) {
  using namespace krbms::cli;
  // Past a file-size limit (ulimit -f) a write then fails with EFBIG, which
  // the atomic writer turns into exit 3 with the temporary removed, instead
  // of SIGXFSZ killing the process and leaving it behind (issue 25 item 8).
  std::signal(SIGXFSZ, SIG_IGN);
  CLI::App app{"krbms: lithium-ion charging control under model mismatch (K-R, Pasupuleti 2026)"};
  app.require_subcommand(1);
  app.set_version_flag("--version", std::string("krbms 0.1.0"));

  Commands commands;
  if (!register_commands(app, commands, argc > 1 ? argv[1] : nullptr)) return static_cast<int>(krbms::ExitCode::kInternal);
  harden_options(app);
  remember_args(argc, argv);

  // An unknown first word is named (CLI11 would only say a subcommand is required).
  if (argc > 1 && argv[1][0] != '-' && !app.get_subcommands([&](CLI::App* s) { return s->check_name(argv[1]); }).size()) {
    std::string known;
    for (const CLI::App* s : app.get_subcommands([](CLI::App*) { return true; })) known += (known.empty() ? "" : ", ") + s->get_name();
    std::fprintf(stderr, "krbms: unknown command %s (commands: %s; krbms --help)\n", krbms::quote_input(argv[1]).c_str(),
                 known.c_str());
    return static_cast<int>(krbms::ExitCode::kUsage);
  }
  // CLI11's own errors ("The following argument was not expected: --bogus")
  // in krbms's form: "krbms: <message> (krbms <command> --help)"; --help and
  // --version print as CLI11 prints them.
  app.failure_message([](const CLI::App* top, const CLI::Error& e) {
    std::string cmd = "krbms";
    for (const CLI::App* a = top;;) {
      const auto parsed = a->get_subcommands([](const CLI::App* s) { return s->parsed(); });
      if (parsed.empty()) break;
      a = parsed.front();
      cmd += " " + a->get_name();
    }
    return "krbms: " + clip_args(e.what()) + " (" + cmd + " --help)\n";
  });
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? 0 : static_cast<int>(krbms::ExitCode::kUsage);
  }
  for (const Command& c : commands)
    if (c.app->parsed()) return run_mapped(c.run);
  return 0;
}
