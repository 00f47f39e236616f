// Errors of the host layers (sim and above, and the front ends).
// The controller core (include/krbms/control) never throws; it reports
// problems with status codes instead.
#pragma once
#include <stdexcept>
#include <string>

namespace krbms {

/// Process exit codes used by the CLI (documented in the README).
enum class ExitCode : int { kOk = 0, kUsage = 2, kBadInput = 3, kInternal = 4 };

/// A parameter, file or value that is not acceptable. The message always names
/// the offending field (and the file when there is one) and the value.
class InputError : public std::runtime_error {
 public:
  explicit InputError(const std::string& what) : std::runtime_error(what) {}
};

/// A command-line usage problem (unknown name, bad flag combination).
class UsageError : public std::runtime_error {
 public:
  explicit UsageError(const std::string& what) : std::runtime_error(what) {}
};

}  // namespace krbms
