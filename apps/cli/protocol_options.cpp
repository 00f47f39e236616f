#include "protocol_options.hpp"

#include <iostream>
#include <memory>

#include "krbms/io/atomic_file.hpp"
#include "krbms/report/protocol_records.hpp"

namespace krbms::cli {

void ProtocolOptions::add_to(CLI::App* app) {
  auto* t = app->add_option("--protocol", text,
                            "charge protocol, steps separated by ';' (PyBaMM phrasing: \"Charge at 1C until 4.2 V; "
                            "Hold at 4.2 V until C/20; Rest for 10 minutes\"; docs/protocols.md)");
  auto* f = app->add_option("--protocol-file", file, "charge protocol file, one step a line, '#' comments");
  t->excludes(f);
  app->add_option("--sign", sign,
                  "current sign of drive-cycle CSVs read and of the protocol trace written: krbms (charge "
                  "positive, default) or pybamm (discharge positive)");
}

std::shared_ptr<const Protocol> ProtocolOptions::load() const {
  if (!given() && !sign.empty())
    throw UsageError("--sign applies to a protocol's drive cycles and trace: give --protocol or --protocol-file "
                     "(the trace of a charge without a protocol is in krbms's sign, charge positive)");
  if (!given()) return nullptr;
  ProtocolParseOptions opt;
  opt.drive_sign = sign_convention();
  opt.name_by_line = !file.empty();
  if (!text.empty()) return std::make_shared<const Protocol>(parse_protocol(text, "--protocol", opt));
  const auto slash = file.find_last_of('/');
  if (slash != std::string::npos) opt.base_dir = file.substr(0, slash == 0 ? 1 : slash);
  const std::string content = read_regular_file(file, 16ull << 20, "protocol file");
  return std::make_shared<const Protocol>(parse_protocol(content, file, opt));
}

int run_protocol_simulate(const SimRequest& req, const ProtocolOptions& p, const std::string& trace_path, bool json,
                          const Selection& sel) {
  const std::shared_ptr<const Protocol> protocol = p.load();
  const SignConvention sign = p.sign_convention();
  // The trace streams to its file as the protocol runs (checked before it starts).
  std::unique_ptr<ProtocolTraceFileWriter> trace;
  if (!trace_path.empty()) trace = std::make_unique<ProtocolTraceFileWriter>(trace_path, sign);
  const ProtocolResult r = run_protocol(req, *protocol, trace.get());
  if (trace) trace->commit();
  if (json) {
    nlohmann::json j = protocol_json(r);
    j["cell"] = req.cell.name;
    j["scenario"] = req.scenario.id;
    if (const std::string set = sel.cell.stated_cell_set(); !set.empty()) j["cell_set"] = set;
    if (const std::string set = sel.scenario.stated_scenario_set(); !set.empty()) j["scenario_set"] = set;
    std::cout << j.dump() << "\n";
  } else {
    std::cout << "ran: " << sel.ran_text(req, "") << "\n" << protocol_table(r);
  }
  return 0;
}

}  // namespace krbms::cli
