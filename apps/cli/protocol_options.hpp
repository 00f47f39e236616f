// --protocol, --protocol-file and --sign of `krbms simulate` and `krbms
// grid` (docs/protocols.md), kept in one file so the commands' own files
// change by a line each.
#pragma once
#include <memory>
#include <string>

#include "cli.hpp"
#include "krbms/sim/protocol.hpp"

namespace krbms::cli {

struct ProtocolOptions {
  std::string text, file, sign;  ///< sign "": krbms's
  void add_to(CLI::App* app);
  bool given() const { return !text.empty() || !file.empty(); }
  /// A protocol, or --sign (which load() refuses without one).
  bool wanted() const { return given() || !sign.empty(); }
  SignConvention sign_convention() const {
    return sign.empty() ? SignConvention::kKrbms : parse_sign_convention(sign, "--sign");
  }
  /// The parsed protocol (InputError quoting the word that failed); null when
  /// not given; UsageError for --sign without a protocol.
  std::shared_ptr<const Protocol> load() const;
};

/// krbms simulate --protocol: runs it on the request's cell, scenario, seed
/// and parameters; prints the steps (a table, or JSON), writes the trace.
/// Both name the cell and scenario it ran, from `sel` (issue 30 item 4).
int run_protocol_simulate(const SimRequest& req, const ProtocolOptions& p, const std::string& trace_path, bool json,
                          const Selection& sel);

}  // namespace krbms::cli
