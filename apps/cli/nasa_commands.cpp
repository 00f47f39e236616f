#include "nasa_commands.hpp"

#include <CLI/CLI.hpp>
#include <iostream>
#include <string>

#include "krbms/report/calibration_report.hpp"
#include "krbms/sim/error.hpp"
#include "krbms/study/calibrate.hpp"
#include "krbms/io/atomic_file.hpp"
#include "krbms/io/toml_io.hpp"

namespace {

struct NasaCli {
  CLI::App* calibrate = nullptr;
  CLI::App* inspect = nullptr;
  std::string cal_file, cal_out, cal_plot, cal_method = "rc", cal_name;
  bool cal_json = false;
  std::string insp_file;
  bool insp_json = false;
};

NasaCli& state() {
  static NasaCli s;
  return s;
}

int run_calibrate(NasaCli& c) {
  krbms::CalibrationOptions opt;
  opt.ocv_method = krbms::parse_ocv_method(c.cal_method);
  opt.cell_name = c.cal_name;
  const krbms::CalibrationResult r = krbms::calibrate_nasa_file(c.cal_file, opt);
  const std::string toml = krbms::calibrated_cell_toml(r);
  krbms::parse_cell_toml(toml, c.cal_out);  // what --cell-file will read: fail here, not later
  // The figures before the TOML, so that a --plot that fails leaves nothing written (issue 19).
  krbms::check_output_file(c.cal_out);
  if (!c.cal_plot.empty()) krbms::write_calibration_plots(r, c.cal_plot);
  krbms::write_file_atomic(c.cal_out, toml);
  if (c.cal_json) {
    nlohmann::json j = krbms::calibration_json(r);
    j["out"] = c.cal_out;
    if (!c.cal_plot.empty()) j["plots"] = {c.cal_plot + "/ocv.png", c.cal_plot + "/soh.png"};
    std::cout << j.dump() << "\n";
  } else {
    std::cout << krbms::calibration_summary(r);
    std::cout << "wrote " << c.cal_out;
    if (!c.cal_plot.empty()) std::cout << "; figures " << c.cal_plot << "/ocv.png, " << c.cal_plot << "/soh.png";
    std::cout << "\n";
  }
  return 0;
}

int run_inspect(NasaCli& c) {
  const krbms::FileSummary s = krbms::inspect_nasa_file(c.insp_file);
  if (c.insp_json) std::cout << krbms::inspect_json(s).dump() << "\n";
  else std::cout << krbms::inspect_report(s);
  return 0;
}

}  // namespace

void add_nasa_commands(CLI::App& app) {
  NasaCli& c = state();
  c.calibrate = app.add_subcommand("calibrate", "calibrate a cell from a NASA RW .mat file (spec 6) into a cell TOML");
  c.calibrate->add_option("file", c.cal_file, "NASA Randomized Battery Usage .mat file (MAT level 5 or 7.3)")->required();
  c.calibrate->add_option("--out", c.cal_out, "cell TOML to write (read it with --cell-file)")->required();
  c.calibrate->add_option("--plot", c.cal_plot, "folder for the OCV and SOH figures (gnuplot, PNG)");
  c.calibrate->add_option("--ocv-method", c.cal_method,
                          "rc: ohmic + fitted RC overpotential removed (default); paper: ohmic drop only")
      ->check(CLI::IsMember({"rc", "paper"}));
  c.calibrate->add_option("--name", c.cal_name, "cell name in the TOML (default: the file name)");
  c.calibrate->add_flag("--json", c.cal_json, "print one JSON object instead of the summary");
  c.inspect = app.add_subcommand("inspect", "list the steps of a NASA RW .mat file by type and comment");
  c.inspect->add_option("file", c.insp_file, "NASA Randomized Battery Usage .mat file")->required();
  c.inspect->add_flag("--json", c.insp_json, "print one JSON object instead of the tables");
}

int dispatch_nasa_commands() {
  NasaCli& c = state();
  if (c.calibrate && c.calibrate->parsed()) return run_calibrate(c);
  if (c.inspect && c.inspect->parsed()) return run_inspect(c);
  return -1;
}
