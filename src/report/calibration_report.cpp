#include "krbms/report/calibration_report.hpp"

#include <cmath>
#include <cstdio>
#include <filesystem>

#include "krbms/io/atomic_file.hpp"
#include "krbms/io/gnuplot.hpp"
#include "krbms/io/nasa_mat.hpp"
#include "krbms/io/toml_io.hpp"
#include "krbms/sim/error.hpp"
#include "krbms/sim/text.hpp"

namespace krbms {

FileSummary inspect_nasa_file(const std::string& path, const CalibrationOptions& options) {
  nasa::StepReader reader(path, options.limits);
  CalibrationOptions opt = options;
  opt.statistics_only = true;
  Calibrator cal(opt, path);
  nasa::Step step;
  while (reader.next(step)) cal.add(step);
  FileSummary s = cal.summary();
  s.info = reader.info();
  s.empty_steps = reader.empty_steps();
  s.largest_step_bytes = reader.largest_step_bytes();
  s.warnings = reader.warnings();
  s.warning_count = reader.warning_count();
  return s;
}

CalibrationResult calibrate_nasa_file(const std::string& path, const CalibrationOptions& options) {
  nasa::StepReader reader(path, options.limits);
  Calibrator cal(options, path);
  nasa::Step step;
  while (reader.next(step)) cal.add(step);
  FileSummary s;
  s.info = reader.info();
  s.empty_steps = reader.empty_steps();
  s.largest_step_bytes = reader.largest_step_bytes();
  s.warnings = reader.warnings();
  s.warning_count = reader.warning_count();
  return cal.finish(std::move(s));
}

// ------------------------------------------------------------ reports
namespace {

std::string type_counts(const FileSummary& s) {
  std::string out;
  for (const auto& t : s.types) out += (out.empty() ? "" : ", ") + std::string(1, t.type) + " " + std::to_string(t.count);
  return out;
}

std::string file_line(const FileSummary& s) {
  std::ostringstream o;
  o << s.info.path << ": " << nasa::to_string(s.info.version) << (s.info.compressed ? " (compressed)" : "") << ", "
    << printf_number("%.1f", s.info.file_size_bytes / 1e6) << " MB, " << s.steps << " steps (" << type_counts(s) << "; "
    << s.empty_steps << " empty)\n";
  return o.str();
}

}  // namespace

std::string inspect_report(const FileSummary& s) {
  std::ostringstream o;
  o << file_line(s);
  if (!s.info.procedure.empty()) o << "procedure: " << s.info.procedure << "\n";
  if (!s.info.description.empty()) o << "description: " << s.info.description << "\n";
  o << "current sign: " << s.sign_convention << "\n\n";
  char buf[256];
  std::snprintf(buf, sizeof buf, "%-4s %8s %10s %12s %10s %10s %12s\n", "type", "steps", "samples", "total [h]", "net [Ah]",
                "+/- steps", "sign factor");
  o << buf;
  for (const auto& t : s.types) {
    std::snprintf(buf, sizeof buf, "%-4c %8zu %10zu %12.2f %+10.3f %5zu/%-5zu %+11d\n", t.type, t.count, t.samples,
                  t.duration_s / 3600.0, t.charge_raw_ah, t.positive_current, t.negative_current, t.sign_factor);
    o << buf;
  }
  o << "\n";
  std::snprintf(buf, sizeof buf, "%-4s %-36s %8s %10s %12s %10s %10s\n", "type", "comment", "steps", "samples",
                "total [h]", "min [s]", "max [s]");
  o << buf;
  for (const auto& g : s.groups) {
    std::snprintf(buf, sizeof buf, "%-4c %-36s %8zu %10zu %12.2f %10.0f %10.0f\n", g.type, ("'" + g.comment + "'").c_str(),
                  g.count, g.samples, g.total_duration_s / 3600.0, g.count ? g.min_duration_s : 0.0, g.max_duration_s);
    o << buf;
  }
  if (s.other_groups) o << "(" << s.other_groups << " steps with further comments not listed)\n";
  if (s.temperature_missing_steps) o << "\ntemperature NaN throughout in " << s.temperature_missing_steps << " steps\n";
  for (const auto& w : s.warnings) o << "warning: " << w << "\n";
  if (s.warning_count > s.warnings.size()) o << "(" << s.warning_count - s.warnings.size() << " more warnings)\n";
  return o.str();
}

std::string calibration_summary(const CalibrationResult& r) {
  std::ostringstream o;
  o << file_line(r.file);
  o << "current sign: " << r.file.sign_convention << "\n";
  const auto& first = r.references.front();
  o << "reference discharges: " << r.references.size() << " used (first data.step(" << first.step << ")"
    << (first.date.empty() ? "" : ", " + first.date) << "), " << r.skipped_references.size() << " skipped\n";
  const auto soh = r.soh();
  o << "Q_fresh      " << printf_number("%.4f", r.q_fresh_ah) << " Ah (mean of the first " << std::min<std::size_t>(3, soh.size())
    << " reference discharges)\n";
  o << "SOH range    " << printf_number("%.3f", *std::min_element(soh.begin(), soh.end())) << " - "
    << printf_number("%.3f", *std::max_element(soh.begin(), soh.end())) << "\n";
  o << "R_int        " << printf_number("%.2f", r.r_int_ohm * 1e3) << " mOhm at t_ref (measured " << printf_number("%.2f", r.r_int_measured_ohm * 1e3)
    << " mOhm at " << (std::isfinite(r.r_int_temp_c) ? printf_number("%.1f", r.r_int_temp_c) + " C" : std::string("unknown temperature"))
    << ", data.step(" << r.r_int_step << "))\n";
  if (r.rc.fitted)
    o << "R1, C1       " << printf_number("%.2f", r.rc.r1_ohm * 1e3) << " mOhm, " << printf_number("%.0f", r.rc.c1_farad) << " F;  R2, C2 "
      << printf_number("%.2f", r.rc.r2_ohm * 1e3) << " mOhm, " << printf_number("%.0f", r.rc.c2_farad) << " F (fitted to data.step(" << r.rc.rest_step
      << "), rms " << printf_number("%.2f", r.rc.rms_residual_v * 1e3) << " mV)\n";
  else
    o << "R1, C1, R2, C2  built-in RW9 (" << r.rc.note << ")\n";
  o << "OCV(0.5)     " << printf_number("%.4f", r.ocv_at_half_v) << " V (method " << to_string(r.ocv_method) << ", "
    << r.cell.ocv.soc.size() << " points; paper " << printf_number("%.4f", ocv_at(r.ocv_paper, 0.5)) << " V, rc "
    << printf_number("%.4f", ocv_at(r.ocv_rc, 0.5)) << " V; predicted paper bias -" << printf_number("%.1f", r.paper_bias_predicted_v * 1e3)
    << " mV)\n";
  for (const auto& w : r.warnings) o << "warning: " << w << "\n";
  if (r.file.warning_count > r.file.warnings.size())
    o << "(" << r.file.warning_count - r.file.warnings.size() << " more reader warnings)\n";
  return o.str();
}

std::string calibrated_cell_toml(const CalibrationResult& r) {
  std::ostringstream o;
  const auto soh = r.soh();
  o << "# Calibrated by `krbms calibrate` from " << r.file.info.path << " (" << nasa::to_string(r.file.info.version) << ")\n";
  o << "# reference discharges used: " << r.references.size() << "; first: data.step(" << r.references.front().step << ") "
    << r.references.front().date << "\n";
  o << "# Q_fresh " << printf_number("%.4f", r.q_fresh_ah) << " Ah, SOH " << printf_number("%.3f", r.cell.soh_min) << "-" << printf_number("%.3f", r.cell.soh_max)
    << ", R_int " << printf_number("%.2f", r.r_int_ohm * 1e3) << " mOhm, OCV(0.5) " << printf_number("%.4f", r.ocv_at_half_v) << " V (method "
    << to_string(r.ocv_method) << ")\n";
  o << "# SOH trajectory:";
  for (std::size_t k = 0; k < soh.size(); ++k) o << (k % 10 == 0 ? "\n#  " : " ") << printf_number("%.4f", soh[k]);
  o << "\n";
  return o.str() + cell_to_toml(r.cell);
}

void write_calibration_plots(const CalibrationResult& r, const std::string& dir) {
  namespace fs = std::filesystem;
  check_output_path(dir, "--plot");
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec || !fs::is_directory(dir)) throw InputError(dir + ": cannot create the plot folder (" + ec.message() + ")");
  const fs::path d = fs::absolute(dir);
  auto quote = [](const fs::path& p) {
    std::string s = "'";
    for (char c : p.string()) s += c == '\'' ? std::string("''") : std::string(1, c);
    return s + "'";
  };
  {
    std::ostringstream o;
    o << "# soc  ocv_selected_v  (table, method " << to_string(r.ocv_method) << ")\n";
    for (std::size_t k = 0; k < r.cell.ocv.soc.size(); ++k) o << r.cell.ocv.soc[k] << " " << r.cell.ocv.v_volt[k] << "\n";
    o << "\n\n# soc  ocv_paper_v  ocv_rc_v  (raw samples of the reference discharge)\n";
    for (std::size_t k = 0; k < r.raw_soc.size(); ++k)
      o << r.raw_soc[k] << " " << r.raw_ocv_paper_v[k] << " " << r.raw_ocv_rc_v[k] << "\n";
    write_file_atomic((d / "ocv.dat").string(), o.str());
  }
  {
    std::ostringstream o;
    o << "# reference_discharge  step  capacity_ah  soh\n";
    for (std::size_t k = 0; k < r.references.size(); ++k)
      o << k + 1 << " " << r.references[k].step << " " << r.references[k].capacity_ah << " " << r.references[k].soh << "\n";
    write_file_atomic((d / "soh.dat").string(), o.str());
  }
  const std::string ocv_body =
      "set title 'OCV-SOC of " + r.cell.name + " from data.step(" + std::to_string(r.r_int_step) + ")'\n"
      "set xlabel 'state of charge [-]'\nset ylabel 'open-circuit voltage [V]'\nset grid\nset key bottom right\n"
      "plot " + quote(d / "ocv.dat") + " index 1 using 1:2 with lines lw 1 lc rgb '#999999' title 'paper: V - I R_{int}', \\\n"
      "     '' index 1 using 1:3 with lines lw 1 lc rgb '#3377cc' title 'rc: V - I R_0 - V_1 - V_2', \\\n"
      "     '' index 0 using 1:2 with linespoints pt 7 ps 0.6 lc rgb '#cc3311' title 'table (" + std::string(to_string(r.ocv_method)) +
      ", " + std::to_string(r.cell.ocv.soc.size()) + " points)'\n";
  const std::string soh_body =
      "set title 'SOH of " + r.cell.name + " (Q_{fresh} = " + printf_number("%.4f", r.q_fresh_ah) + " Ah)'\n"
      "set xlabel 'reference discharge [#]'\nset ylabel 'state of health = capacity / Q_{fresh} [-]'\nset grid\n"
      "plot " + quote(d / "soh.dat") + " using 1:4 with linespoints pt 7 lc rgb '#3377cc' title 'SOH'\n";
  for (const auto& [name, body] : {std::pair<std::string, std::string>{"ocv", ocv_body}, {"soh", soh_body}})
    run_gnuplot((d / (name + ".gp")).string(), {(d / (name + ".png")).string()},
                [&body = body, &quote](const std::vector<std::string>& out) {
                  return "set terminal pngcairo size 900,600 enhanced\nset output " + quote(out[0]) + "\n" + body;
                });
}


}  // namespace krbms
