// `krbms faults` (the robustness campaign) and `krbms fault-run` (one charge
// of it, replayed exactly) (issue 8, docs/safety.md).
//
// main.cpp registers them as one command group (add_*_group).
#pragma once

namespace CLI {
class App;
}

/// Adds the subcommands to the application (before parsing).
void krbms_add_fault_commands(CLI::App& app);
/// After parsing: runs the parsed subcommand and returns its exit code, or -1
/// when neither was given. Throws krbms::UsageError / InputError.
int krbms_run_fault_commands(const CLI::App& app);
