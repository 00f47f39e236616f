#include "nasa_commands.hpp"

#include <CLI/CLI.hpp>
#include <filesystem>
#include <iostream>
#include <string>

#include "krbms/report/calibration_report.hpp"
#include "krbms/sim/error.hpp"
#include "krbms/sim/text.hpp"
#include "krbms/study/calibrate.hpp"
#include "krbms/io/atomic_file.hpp"
#include "krbms/io/nasa_csv.hpp"
#include "krbms/io/nasa_mat.hpp"
#include "krbms/io/nasa_mat_writer.hpp"
#include "krbms/io/toml_io.hpp"

void CsvFlags::add_to(CLI::App* cmd) {
  cmd->add_option("--csv-columns", columns,
                  "CSV input: KEY=NAME,... naming the header's columns (keys time, relative_time, voltage, current, "
                  "temperature, step, type, comment, date); unnamed keys are found by their aliases (time, time_s, t; "
                  "voltage, voltage_v, v; current, current_a, i; temperature, temperature_c, temp; step, step_number; "
                  "type, step_type; comment; date), case-insensitively, a unit suffix such as ' [V]' ignored");
  cmd->add_option("--current-sign", sign,
                  "CSV input: auto (default; as stored, the sign detected per step type as for a MAT file), "
                  "charge-positive, or discharge-positive (negated on reading); required when the CSV has no type "
                  "column (types then come from the current's sign, |I| <= 10 mA a rest); overrides a "
                  "'# current_sign:' line of the file")
      ->check(CLI::IsMember({"auto", "charge-positive", "discharge-positive"}))
      ->each([this](const std::string&) { sign_given = true; });
}

krbms::nasa::ReaderLimits CsvFlags::limits() const {
  krbms::nasa::ReaderLimits l;
  krbms::nasa::parse_csv_columns(columns, l.csv);
  l.csv.sign = krbms::nasa::parse_current_sign(sign);
  l.csv.sign_given = sign_given;
  return l;
}

namespace {

struct NasaCli {
  CLI::App* calibrate = nullptr;
  CLI::App* inspect = nullptr;
  CLI::App* extract = nullptr;
  std::string ext_file, ext_out;
  std::size_t ext_from = 1, ext_to = 0;
  std::string cal_file, cal_out, cal_plot, cal_method = "auto", cal_name, cal_cxx;
  bool cal_json = false;
  std::string cal_fit_steps;
  std::size_t cal_from = 0, cal_to = 0;
  bool cal_fit_hyst = false;
  bool cal_fit_diff = false;
  std::size_t cal_fit_soc_points = 0;
  std::string insp_file;
  bool insp_json = false;
  CsvFlags cal_csv, insp_csv, ext_csv;
  double cal_q_ah = 0.0;
  std::size_t cal_fit_to = 0;
};

NasaCli& nasa_cli() {
  static NasaCli s;
  return s;
}

/// "A-B[,C-D...]" -> {(A, B), ...}; UsageError naming the flag otherwise.
std::vector<std::pair<std::size_t, std::size_t>> parse_step_ranges(const std::string& text) {
  std::vector<std::pair<std::size_t, std::size_t>> out;
  if (text.empty()) return out;
  std::size_t pos = 0;
  while (pos <= text.size()) {
    const std::size_t end = std::min(text.find(',', pos), text.size());
    const std::string item = text.substr(pos, end - pos);
    const std::size_t dash = item.find('-');
    auto number = [&](const std::string& t) -> std::size_t {
      if (t.empty() || t.size() > 9 || t.find_first_not_of("0123456789") != std::string::npos)
        throw krbms::UsageError("--fit-steps: " + krbms::quote_input(item) + " is not FIRST-LAST (step numbers, e.g. 311-574)");
      return static_cast<std::size_t>(std::stoul(t));
    };
    if (dash == std::string::npos) number("");
    const std::size_t a = number(item.substr(0, dash)), b = number(item.substr(dash + 1));
    if (a < 2 || b < a)
      throw krbms::UsageError("--fit-steps: " + krbms::quote_input(item) +
                              ": needs 2 <= FIRST <= LAST (the step before FIRST is the rest the SOC is read from)");
    if (out.size() >= 64) throw krbms::UsageError("--fit-steps: at most 64 windows");
    out.emplace_back(a, b);
    pos = end + 1;
  }
  return out;
}

int run_calibrate(NasaCli& c) {
  krbms::CalibrationOptions opt;
  opt.ocv_method = krbms::parse_ocv_method(c.cal_method);
  opt.cell_name = c.cal_name;
  opt.fit_random_walk_days = c.cal_fit_steps == "random-walk";
  if (!opt.fit_random_walk_days) opt.fit_windows = parse_step_ranges(c.cal_fit_steps);
  if (c.cal_from || c.cal_to) {  // one declared window, spelled as validate spells its window
    if (!c.cal_from || !c.cal_to) throw krbms::UsageError("calibrate: --from-step and --to-step go together (one fit window)");
    if (c.cal_from < 2 || c.cal_to < c.cal_from)
      throw krbms::UsageError("calibrate: --from-step " + std::to_string(c.cal_from) + " --to-step " + std::to_string(c.cal_to) +
                              ": needs 2 <= FIRST <= LAST (the step before FIRST is the rest the SOC is read from)");
    opt.fit_windows.emplace_back(c.cal_from, c.cal_to);
  }
  if ((c.cal_fit_hyst || c.cal_fit_diff || c.cal_fit_soc_points) && opt.fit_windows.empty() && !opt.fit_random_walk_days)
    throw krbms::UsageError(
        "--fit-hysteresis, --fit-diffusion and --fit-soc-points need --fit-steps (the windows they are fitted on)");
  if (c.cal_fit_soc_points == 1) throw krbms::UsageError("--fit-soc-points: a table needs 2 to 64 points, not 1");
  opt.structure.hysteresis = c.cal_fit_hyst;
  opt.structure.diffusion = c.cal_fit_diff;
  for (std::size_t k = 0; k < c.cal_fit_soc_points; ++k)
    opt.structure.soc_points.push_back(static_cast<double>(k) / static_cast<double>(c.cal_fit_soc_points - 1));
  opt.limits = c.cal_csv.limits();
  opt.q_ah = c.cal_q_ah;
  opt.fit_to_step = c.cal_fit_to;
  const krbms::CalibrationResult r = krbms::calibrate_nasa_file(c.cal_file, opt);
  const std::string toml = krbms::calibrated_cell_toml(r);
  krbms::parse_cell_toml(toml, c.cal_out);  // what --cell-file will read: fail here, not later
  // The figures before the TOML, so that a --plot that fails leaves nothing written (issue 19).
  krbms::check_output_file(c.cal_out);
  krbms::write_file_atomic(c.cal_out, toml);
  if (!c.cal_cxx.empty()) {
    std::string cmd = "krbms calibrate " + std::filesystem::path(c.cal_file).filename().string();
    if (!c.cal_name.empty()) cmd += " --name " + c.cal_name;
    if (c.cal_method != "auto") cmd += " --ocv-method " + c.cal_method;
    if (!c.cal_fit_steps.empty()) cmd += " --fit-steps " + c.cal_fit_steps;
    if (c.cal_from) cmd += " --from-step " + std::to_string(c.cal_from) + " --to-step " + std::to_string(c.cal_to);
    if (c.cal_fit_hyst) cmd += " --fit-hysteresis";
    if (c.cal_fit_diff) cmd += " --fit-diffusion";
    if (c.cal_fit_soc_points) cmd += " --fit-soc-points " + std::to_string(c.cal_fit_soc_points);
    krbms::write_file_atomic(c.cal_cxx, krbms::cell_cxx(krbms::parse_cell_toml(toml, c.cal_out), cmd + " --cxx-out ..."));
  }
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
  krbms::CalibrationOptions opt;
  opt.limits = c.insp_csv.limits();
  const krbms::FileSummary s = krbms::inspect_nasa_file(c.insp_file, opt);
  if (c.insp_json) std::cout << krbms::inspect_json(s).dump() << "\n";
  else std::cout << krbms::inspect_report(s);
  return 0;
}

/// Steps from..to of a file, renumbered from 1 only when from > 1 (the step
/// numbers of an extract from step 1 are those of the source), written as a
/// zlib-compressed MAT level 5 file with libmatio, or as CSV when --out ends
/// in .csv (io/nasa_csv.hpp).
int run_extract(NasaCli& c) {
  if (c.ext_to != 0 && c.ext_to < c.ext_from) throw krbms::UsageError("extract: --to-step is before --from-step");
  krbms::nasa::StepReader reader(c.ext_file, c.ext_csv.limits());
  krbms::check_output_file(c.ext_out);  // refused before any work: the input (now recorded), a device, a folder
  krbms::nasa::RwFile out;
  krbms::nasa::Step s;
  while (reader.next(s)) {
    if (s.number < c.ext_from) continue;
    if (c.ext_to != 0 && s.number > c.ext_to) break;
    out.steps.push_back(s);
  }
  if (out.steps.empty()) throw krbms::InputError(c.ext_file + ": no step in data.step(" + std::to_string(c.ext_from) + "..)");
  out.procedure = reader.info().procedure;
  out.description = reader.info().description + " [krbms extract: data.step(" + std::to_string(out.steps.front().number) + ".." +
                    std::to_string(out.steps.back().number) + ") of " + std::filesystem::path(c.ext_file).filename().string() + "]";
  std::size_t samples = 0;
  for (auto& st : out.steps) samples += st.samples();
  // Through the one checked atomic writer: never over the input, a device, a
  // FIFO or a folder; a failed write leaves the old file (issue 25 item 2).
  if (krbms::nasa::is_csv_path(c.ext_out))
    krbms::nasa::write_rw_csv(c.ext_out, out.procedure, out.description, out.steps);
  else
    krbms::nasa::write_rw_mat(c.ext_out, out, krbms::nasa::MatWriteFormat::kV5Compressed);
  std::cout << "wrote " << c.ext_out << ": data.step(" << out.steps.front().number << ".." << out.steps.back().number << "), "
            << out.steps.size() << " steps, " << samples << " samples, " << std::filesystem::file_size(c.ext_out) << " bytes\n";
  return 0;
}

}  // namespace

void add_nasa_commands(CLI::App& app) {
  NasaCli& c = nasa_cli();
  c.calibrate = app.add_subcommand("calibrate", "calibrate a cell from a NASA RW .mat file (spec 6) into a cell TOML");
  c.calibrate->add_option("file", c.cal_file,
                          "NASA Randomized Battery Usage .mat file (MAT level 5 or 7.3), or the same steps as a .csv time series")
      ->required();
  c.calibrate->add_option("--out", c.cal_out, "cell TOML to write (read it with --cell-file)")->required();
  c.calibrate->add_option("--plot", c.cal_plot, "folder for the OCV and SOH figures (gnuplot, PNG)");
  c.calibrate->add_option("--ocv-method", c.cal_method,
                          "auto (default): pulse when the file has a pulsed-load test, else rc; pulse: rest-end voltages of "
                          "the pulsed-load test; average: mean of the reference charge and discharge; rc: ohmic + RC "
                          "overpotential removed; paper: ohmic drop only")
      ->check(CLI::IsMember({"auto", "pulse", "average", "rc", "paper"}));
  c.calibrate->add_option("--name", c.cal_name, "cell name in the TOML (default: the file name)");
  c.calibrate->add_option("--cxx-out", c.cal_cxx, "also write the cell as C++ assignments (src/sim/builtin_rw26.inc)");
  c.calibrate->add_flag("--json", c.cal_json, "print one JSON object instead of the summary");
  c.calibrate->add_option("--fit-steps", c.cal_fit_steps,
                          "FIRST-LAST[,FIRST-LAST...] or random-walk: fit R0..C2 and Ea on these steps (each after a rest, "
                          "simulated as validate does) instead of the pulsed-load test; random-walk = the second random-walk "
                          "day after every pulsed-load test (default: none; docs/nasa.md)");
  c.calibrate->add_option("--from-step", c.cal_from, "with --to-step: one fit window data.step(FIRST..LAST), as --fit-steps FIRST-LAST")
      ->check(CLI::PositiveNumber);
  c.calibrate->add_option("--to-step", c.cal_to, "with --from-step: the fit window's last step")->check(CLI::PositiveNumber);
  c.calibrate->add_flag("--fit-hysteresis", c.cal_fit_hyst,
                        "with --fit-steps: fit a one-state hysteresis too (hyst_m_volt, hyst_gamma; default: off)");
  c.calibrate->add_flag("--fit-diffusion", c.cal_fit_diff,
                        "with --fit-steps: fit solid diffusion too (diff_tau_s, diff_gain: the OCV read at a surface SOC "
                        "that lags the mean; default: off)");
  c.calibrate->add_option("--fit-soc-points", c.cal_fit_soc_points,
                          "with --fit-steps: fit R0, R1, R2 as tables at N evenly spaced SOC points (2-64; default 0: none)")
      ->check(CLI::Range(0, 64));
  c.calibrate->add_option("--q-ah", c.cal_q_ah,
                          "capacity [Ah] to use as q_fresh_ah instead of the reference discharges' (or, without any, the "
                          "pulsed-load test's): the summary and the TOML's source say so")
      ->check(CLI::Range(1e-3, 1e4));
  c.calibrate->add_option("--fit-to-step", c.cal_fit_to,
                          "fit R0..C2 only to the steps up to this one (of the pulsed-load test and the power discharge): "
                          "the later pulses held out for krbms validate --from-step; the pulse OCV still uses every rest")
      ->check(CLI::PositiveNumber);
  c.cal_csv.add_to(c.calibrate);
  c.inspect = app.add_subcommand("inspect", "list the steps of a NASA RW .mat file by type and comment");
  c.inspect->add_option("file", c.insp_file, "NASA Randomized Battery Usage .mat file, or a .csv time series")->required();
  c.inspect->add_flag("--json", c.insp_json, "print one JSON object instead of the tables");
  c.insp_csv.add_to(c.inspect);
  c.extract = app.add_subcommand("extract", "write steps K..L of a NASA RW .mat file to a smaller one (data/nasa/README.md)");
  c.extract->add_option("file", c.ext_file, "NASA Randomized Battery Usage .mat file, or a .csv time series")->required();
  c.extract->add_option("--out", c.ext_out,
                        "file to write: a .csv name writes the CSV form (time_s, relative_time_s, voltage_v, current_a, "
                        "temperature_c, step, type, comment, date; exact round trip), any other a zlib-compressed MAT "
                        "level 5 file")
      ->required();
  c.extract->add_option("--from-step", c.ext_from, "first step (1-based)")->check(CLI::PositiveNumber);
  c.extract->add_option("--to-step", c.ext_to, "last step (default: the last)")->check(CLI::PositiveNumber);
  c.ext_csv.add_to(c.extract);
}

int dispatch_nasa_commands() {
  NasaCli& c = nasa_cli();
  if (c.calibrate && c.calibrate->parsed()) return run_calibrate(c);
  if (c.inspect && c.inspect->parsed()) return run_inspect(c);
  if (c.extract && c.extract->parsed()) return run_extract(c);
  return -1;
}
