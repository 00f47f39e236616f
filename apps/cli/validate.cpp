// krbms validate FILE --cell-file CELL.toml: the calibrated twin driven by a
// NASA RW file's measured current over held-out steps, against the measured
// voltage (issue 16; report/calibration_report.hpp, study/twin_validation.hpp).
#include <iostream>
#include <memory>

#include "commands.hpp"
#include "nasa_commands.hpp"
#include "krbms/io/toml_io.hpp"
#include "krbms/report/calibration_report.hpp"
#include "krbms/sim/builtin_cells.hpp"
#include "krbms/sim/error.hpp"

namespace krbms::cli {

namespace {

struct ValidateOptions {
  std::string file, plot;
  CellChoice cell;  // --cell, --cell-file, --cell-set, as simulate's (no default cell here)
  std::size_t from_step = 0, to_step = 0;
  double soh = 0.0;
  bool json = false;
  CsvFlags csv;
};

int run_validate(const ValidateOptions& o) {
  if (o.cell.cell_file.empty() == o.cell.cell.empty())
    throw UsageError("validate: give exactly one of --cell-file and --cell");
  const CellParams cell = o.cell.load();
  // The cell's name, and its set when that is not obvious (a built-in cell of the literature set).
  const std::string set = o.cell.stated_cell_set();
  const std::string shown = set.empty() ? cell.name : cell.name + " (" + set + " cell set)";
  ValidationOptions opt;
  opt.from_step = o.from_step;
  opt.to_step = o.to_step;
  opt.soh = o.soh;
  ValidationResult r;
  try {
    r = validate_nasa_file(o.file, cell, opt, o.csv.limits());
  } catch (const InputError& e) {  // the twin's own messages name the step, not the file
    const std::string msg = e.what();
    if (msg.rfind(o.file, 0) == 0) throw;
    throw InputError(o.file + ": " + msg);
  }
  if (!o.plot.empty()) write_validation_plot(r, o.plot, "twin " + shown + " vs " + o.file);
  if (o.json) {
    nlohmann::json j = validation_json(r, o.file, cell.name);
    if (!set.empty()) j["cell_set"] = set;
    if (!o.plot.empty()) j["plot"] = o.plot + "/validation.png";
    std::cout << j.dump() << "\n";
  } else {
    std::cout << validation_summary(r, o.file, shown);
    if (!o.plot.empty()) std::cout << "figure " << o.plot << "/validation.png\n";
  }
  return 0;
}

}  // namespace

void add_validate_command(CLI::App& app, Commands& commands) {
  auto o = std::make_shared<ValidateOptions>();
  auto* cmd = app.add_subcommand("validate",
                                 "drive a calibrated twin with a NASA RW file's measured current and compare its voltage");
  cmd->add_option("file", o->file, "NASA Randomized Battery Usage .mat file, or a .csv time series")->required();
  o->cell.cell.clear();  // exactly one of --cell and --cell-file
  o->cell.add_to(cmd, "cell TOML file, e.g. from krbms calibrate (instead of --cell)");
  cmd->add_option("--from-step", o->from_step, "first step of the window (1-based; the step before it must be a rest)")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--to-step", o->to_step, "last step of the window (default: the default window, or the end of the file)")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--soh", o->soh, "plant SOH (default: capacity of the last reference discharge before the window / q_fresh)")
      ->check(between(0.05, 1.2));
  cmd->add_option("--plot", o->plot, "folder for validation.png (measured vs simulated voltage, error below)");
  cmd->add_flag("--json", o->json, "print one JSON object");
  o->csv.add_to(cmd);
  commands.push_back({cmd, [o] { return run_validate(*o); }});
}

}  // namespace krbms::cli
