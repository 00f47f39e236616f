// The firmware-core subcommands of the CLI (issue 7):
//   krbms bench [--json] [--quick]           the performance record
//   krbms firmware-trace --out-dir DIR ...   parameters + exact sensor readings
//                                            of one charge, for examples/firmware
//
// main.cpp registers them as one command group (add_*_group).
#pragma once

namespace CLI {
class App;
}

/// Adds the subcommands to the application (before parsing).
void krbms_add_core_commands(CLI::App& app);
/// After parsing: runs the parsed core subcommand and returns its exit code,
/// or -1 when none of them was given. Throws krbms::UsageError / InputError.
int krbms_run_core_commands(const CLI::App& app);
