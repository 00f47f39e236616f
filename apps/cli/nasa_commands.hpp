// `krbms calibrate` and `krbms inspect`: NASA RW .mat files (issue 5).
// main.cpp registers them as one command group (add_nasa_group).
#pragma once

namespace CLI {
class App;
}

/// Adds the `calibrate` and `inspect` subcommands to `app`.
void add_nasa_commands(CLI::App& app);

/// Runs the NASA subcommand that was parsed and returns its exit code, or -1
/// when neither was given. Throws krbms::InputError / UsageError (main maps
/// them to exit codes 3 / 2).
int dispatch_nasa_commands();
