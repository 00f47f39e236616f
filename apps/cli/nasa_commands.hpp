// `krbms calibrate` and `krbms inspect`: NASA RW .mat files (issue 5).
// main.cpp registers them as one command group (add_nasa_group).
#pragma once
#include <string>

#include "krbms/study/rw_data.hpp"

namespace CLI {
class App;
}

/// `--csv-columns` and `--current-sign`, the CSV input flags of inspect,
/// calibrate, validate and extract (docs/nasa.md "CSV input").
struct CsvFlags {
  std::string columns, sign = "auto";
  bool sign_given = false;
  /// Adds both options to `cmd`.
  void add_to(CLI::App* cmd);
  /// The reader limits with the CSV format; throws UsageError on a bad spec.
  krbms::nasa::ReaderLimits limits() const;
};

/// Adds the `calibrate` and `inspect` subcommands to `app`.
void add_nasa_commands(CLI::App& app);

/// Runs the NASA subcommand that was parsed and returns its exit code, or -1
/// when neither was given. Throws krbms::InputError / UsageError (main maps
/// them to exit codes 3 / 2).
int dispatch_nasa_commands();
