// krbms bench in a build configured -DKRBMS_CLI_BENCH=OFF (the sanitized
// build of `make test`, cmake/core.cmake): the command is there, and says why
// it does nothing.
#include "core_commands_internal.hpp"

namespace krbms::cli_core {

int run_bench(const BenchOptions&) {
  throw UsageError("bench: this krbms was built without it (-DKRBMS_CLI_BENCH=OFF, as in the sanitized build, where "
                   "timings mean nothing); use a Release build");
}

}  // namespace krbms::cli_core
