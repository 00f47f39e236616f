#include "krbms/report/calibration_report.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <tuple>

#include "krbms/base/constants.hpp"
#include "krbms/io/atomic_file.hpp"
#include "krbms/io/gnuplot.hpp"
#include "krbms/io/nasa_mat.hpp"
#include "krbms/io/toml_io.hpp"
#include "krbms/sim/error.hpp"
#include "krbms/sim/text.hpp"

namespace krbms {

namespace {
/// "  1 s.e. (Gauss-Newton, AR(1)-inflated for residual rho 0.97): R0 [Ohm] 0.4 %, ..., Ea [J/mol] unpinned\n".
std::string uncertainty_line(const TheveninFit& d) {
  std::string s = "  1 s.e. (Gauss-Newton, inflated for the residuals' lag-1 autocorrelation " +
                  printf_number("%.2f", d.residual_rho) + "):";
  for (std::size_t k = 0; k < d.uncertainty.size(); ++k) {
    const auto& u = d.uncertainty[k];
    s += std::string(k ? "," : "") + " " + u.name + " " +
         (u.at_bound ? std::string("at its bound") : std::isfinite(u.rel_se) ? printf_number("%.2g", 100 * u.rel_se) + " %" : "unpinned");
  }
  return s + "\n";
}
}  // namespace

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
  CalibrationOptions opt = options;
  if (opt.fit_random_walk_days) {  // issue 28: the training days, from a first pass over the file
    StepIndex index;
    nasa::StepReader first_pass(path, options.limits);
    nasa::Step step;
    while (first_pass.next(step)) index.add(step);
    const auto days = random_walk_training_days(index);
    if (days.empty())
      throw InputError(path + ": --fit-steps random-walk: no second random-walk day after any pulsed-load test "
                              "(a rest of at least 20 min, then random-walk steps; docs/nasa.md)");
    opt.fit_windows.insert(opt.fit_windows.end(), days.begin(), days.end());
  }
  nasa::StepReader reader(path, options.limits);
  Calibrator cal(opt, path);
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

/// The plot folder, created, as an absolute path (the gnuplot scripts name files by it).
std::filesystem::path plot_folder(const std::string& dir) {
  namespace fs = std::filesystem;
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec || !fs::is_directory(dir)) throw InputError(dir + ": cannot create the plot folder (" + ec.message() + ")");
  return fs::absolute(dir);
}

/// A path in a gnuplot script (io/gnuplot.hpp: never code, whatever its characters).
std::string quote_path(const std::filesystem::path& p) { return gnuplot_path(p.string()); }

/// "reference discharges: 3 used (first data.step(3), <date>), 0 skipped", or
/// the pulsed-load tests of a file without a reference discharge (A46).
std::string capacity_line(const CalibrationResult& r) {
  std::ostringstream o;
  o << (r.pulse_only ? "complete pulsed-load tests (no reference discharge): " : "reference discharges: ") << r.references.size()
    << " used";
  if (!r.references.empty()) {
    const auto& first = r.references.front();
    o << " (first data.step(" << first.step << ")" << (first.date.empty() ? "" : ", " + first.date) << ")";
  }
  if (!r.pulse_only) o << ", " << r.skipped_references.size() << " skipped";
  o << "\n";
  return o.str();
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
  o << capacity_line(r);
  const auto soh = r.soh();
  o << "Q_fresh      " << printf_number("%.4f", r.q_fresh_ah) << " Ah ("
    << (r.capacity_from == "--q-ah" ? std::string("GIVEN by --q-ah, not measured")
                                     : "mean of the first " + std::to_string(std::min<std::size_t>(3, soh.size())) + " " +
                                           r.capacity_from)
    << ")\n";
  o << "SOH range    " << printf_number("%.3f", r.cell.soh_min) << " - " << printf_number("%.3f", r.cell.soh_max)
    << (soh.empty() ? " (no capacity measured: assumed)" : "") << "\n";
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
    << r.cell.ocv.soc.size() << " points";
  if (r.ocv_paper.soc.empty())
    o << "; no reference discharge: no paper or rc table)\n";
  else
    o << "; paper " << printf_number("%.4f", ocv_at(r.ocv_paper, 0.5)) << " V, rc " << printf_number("%.4f", ocv_at(r.ocv_rc, 0.5))
      << " V; predicted paper bias -" << printf_number("%.1f", r.paper_bias_predicted_v * 1e3) << " mV)\n";
  if (!r.ocv_pulse.soc.empty()) {
    o << "OCV pulse    " << r.pulse.points.size() << " rests of the pulsed-load test data.step(" << r.pulse_first_step << ".."
      << r.pulse_last_step << "), SOC scale " << printf_number("%.4f", r.pulse.capacity_ah) << " Ah; OCV(0.5) "
      << printf_number("%.4f", ocv_at(r.ocv_pulse, 0.5)) << " V\n";
    auto mv = [](double v) { return std::isfinite(v) ? printf_number("%.1f", v * 1e3) + " mV" : std::string("n/a"); };
    o << "vs pulse     RMS over SOC 0.05-0.95: paper " << mv(r.rms_vs_pulse_paper_v) << ", rc " << mv(r.rms_vs_pulse_rc_v)
      << " (rc with the relaxation-fit RC: " << mv(r.rms_vs_pulse_rc_relaxation_v) << "), average " << mv(r.rms_vs_pulse_average_v) << "\n";
  }
  if (r.dynamic.fitted) {
    const auto& d = r.dynamic;
    o << "dynamic fit  " << d.solver << " on " << d.samples << " samples (" << r.fit_segments.size() << " segments), RMSE "
      << printf_number("%.2f", d.rmse_v * 1e3) << " mV, " << d.evaluations << " evaluations\n";
    o << "  at " << printf_number("%.1f", d.temp_c) << " C (measured): R0 " << printf_number("%.2f", d.r0_ohm_at_temp * 1e3) << " mOhm, R1 "
      << printf_number("%.2f", d.r1_ohm_at_temp * 1e3) << " mOhm tau1 " << printf_number("%.1f", d.tau1_s_at_temp) << " s, R2 "
      << printf_number("%.2f", d.r2_ohm_at_temp * 1e3) << " mOhm tau2 " << printf_number("%.0f", d.tau2_s_at_temp) << " s\n";
    o << "  Ea " << printf_number("%.0f", d.ea_j_per_mol) << " J/mol (fitted; the built-in cells: 25000)\n";
    o << uncertainty_line(d);
    o << "  at t_ref (Arrhenius EXTRAPOLATION with that Ea): R0 " << printf_number("%.2f", d.r0_ohm * 1e3) << " mOhm, R1 "
      << printf_number("%.2f", d.r1_ohm * 1e3) << " mOhm, C1 " << printf_number("%.0f", d.c1_farad) << " F, R2 "
      << printf_number("%.2f", d.r2_ohm * 1e3) << " mOhm, C2 " << printf_number("%.0f", d.c2_farad) << " F\n";
  }
  if (r.declared.fitted) {  // issue 28: calibrate --fit-steps
    const auto& d = r.declared;
    o << "declared fit " << d.solver << " on " << d.samples << " samples of " << r.declared_labels.size()
      << " window(s) simulated as validate does, RMSE " << printf_number("%.2f", d.rmse_v * 1e3) << " mV, " << d.evaluations
      << " evaluations\n";
    for (std::size_t k = 0; k < r.declared_labels.size() && k < d.segment_rmse_v.size(); ++k)
      o << "  " << r.declared_labels[k] << ": RMSE " << printf_number("%.2f", d.segment_rmse_v[k] * 1e3) << " mV\n";
    o << "  Ea " << printf_number("%.0f", d.ea_j_per_mol) << " J/mol; at " << printf_number("%.1f", d.temp_c)
      << " C (measured mean), fresh: R0 " << printf_number("%.2f", d.r0_ohm_at_temp * 1e3) << " mOhm, R1 "
      << printf_number("%.2f", d.r1_ohm_at_temp * 1e3) << " mOhm tau1 " << printf_number("%.1f", d.tau1_s_at_temp) << " s, R2 "
      << printf_number("%.2f", d.r2_ohm_at_temp * 1e3) << " mOhm tau2 " << printf_number("%.0f", d.tau2_s_at_temp) << " s\n";
    o << uncertainty_line(d);
    if (d.hyst_m_volt > 0)
      o << "  hysteresis M " << printf_number("%.2f", d.hyst_m_volt * 1e3) << " mV, gamma " << printf_number("%.1f", d.hyst_gamma) << "\n";
    if (d.diff_tau_s > 0)
      o << "  diffusion tau_d " << printf_number("%.0f", d.diff_tau_s) << " s at t_ref, gain " << printf_number("%.3f", d.diff_gain) << "\n";
    if (!d.rsoc_soc.empty()) {
      o << "  SOC tables (R0, R1, R2 factors):";
      for (std::size_t k = 0; k < d.rsoc_soc.size(); ++k)
        o << " " << printf_number("%.2f", d.rsoc_soc[k]) << ": " << printf_number("%.2f", d.rsoc_r0_factor[k]) << "/"
          << printf_number("%.2f", d.rsoc_r1_factor[k]) << "/" << printf_number("%.2f", d.rsoc_r2_factor[k]) << ";";
      o << "\n";
    }
  }
  o << "in the file  R0 " << printf_number("%.2f", r.cell.r0_ohm * 1e3) << " mOhm, R1 " << printf_number("%.2f", r.cell.r1_ohm * 1e3)
    << " mOhm, C1 " << printf_number("%.0f", r.cell.c1_farad) << " F, R2 " << printf_number("%.2f", r.cell.r2_ohm * 1e3)
    << " mOhm, C2 " << printf_number("%.0f", r.cell.c2_farad) << " F, Ea " << printf_number("%.0f", r.cell.ea_j_per_mol)
    << " J/mol at t_ref " << printf_number("%.1f", r.cell.t_ref_k - phys::kCelsiusToKelvin) << " C: " << r.cell_resistances_from << "\n";
  if (r.ageing.fitted)
    o << "ageing       R0(t_ref) = " << printf_number("%.2f", r.ageing.r0_fresh_ohm * 1e3) << " mOhm + "
      << printf_number("%.1f", r.ageing.slope_ohm * 1e3) << " mOhm x (1 - SOH) over " << r.ageing.points
      << " pulsed-load tests (SOH down to " << printf_number("%.3f", r.ageing.soh_min) << "): +"
      << printf_number("%.1f", r.ageing.growth_at_soh80 * 100) << " % at SOH 0.8 (the paper's law: +80 %)\n";
  for (const auto& w : r.warnings) o << "warning: " << w << "\n";
  if (r.file.warning_count > r.file.warnings.size())
    o << "(" << r.file.warning_count - r.file.warnings.size() << " more reader warnings)\n";
  return o.str();
}

std::string calibrated_cell_toml(const CalibrationResult& r) {
  std::ostringstream o;
  const auto soh = r.soh();
  o << "# Calibrated by `krbms calibrate` from " << r.file.info.path << " (" << nasa::to_string(r.file.info.version) << ")\n";
  o << "# " << (r.pulse_only ? "complete pulsed-load tests used (no reference discharge): " : "reference discharges used: ")
    << r.references.size();
  if (!r.references.empty()) o << "; first: data.step(" << r.references.front().step << ") " << r.references.front().date;
  o << "\n";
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
  const fs::path d = plot_folder(dir);
  {
    std::ostringstream o;
    o << "# soc  ocv_selected_v  (table, method " << to_string(r.ocv_method) << ")\n";
    for (std::size_t k = 0; k < r.cell.ocv.soc.size(); ++k) o << r.cell.ocv.soc[k] << " " << r.cell.ocv.v_volt[k] << "\n";
    o << "\n\n# soc  ocv_paper_v  ocv_rc_v  (raw samples of the reference discharge)\n";
    for (std::size_t k = 0; k < r.raw_soc.size(); ++k)
      o << r.raw_soc[k] << " " << r.raw_ocv_paper_v[k] << " " << r.raw_ocv_rc_v[k] << "\n";
    o << "\n\n# soc  v_rest_end_v  v_extrapolated_v  (rests of the pulsed-load test)\n";
    for (const auto& p : r.pulse.points) o << p.soc << " " << p.v_end_v << " " << p.v_ocv_v << "\n";
    if (r.pulse.points.empty()) o << "nan nan nan\n";
    o << "\n\n# soc  ocv_average_v  (pseudo-OCV: mean of the reference charge and discharge)\n";
    for (std::size_t k = 0; k < r.ocv_average.soc.size(); ++k) o << r.ocv_average.soc[k] << " " << r.ocv_average.v_volt[k] << "\n";
    if (r.ocv_average.soc.empty()) o << "nan nan\n";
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
      "set title " + gnuplot_string("OCV-SOC of " + r.cell.name + " from data.step(" + std::to_string(r.r_int_step) + ")", true) + "\n"
      "set xlabel 'state of charge [-]'\nset ylabel 'open-circuit voltage [V]'\nset grid\nset key bottom right\n"
      "plot " + quote_path(d / "ocv.dat") + " index 1 using 1:2 with lines lw 1 lc rgb '#999999' title 'paper: V - I R_{int}', \\\n"
      "     '' index 1 using 1:3 with lines lw 1 lc rgb '#3377cc' title 'rc: V - I R_0 - V_1 - V_2" +
      std::string(r.dynamic.fitted ? " (RC of the rest after the discharge)" : "") + "', \\\n" +
      (r.ocv_average.soc.empty() ? std::string() : "     '' index 3 using 1:2 with lines lw 1 dt 2 lc rgb '#33aa55' title 'average of reference charge and discharge', \\\n") +
      (r.pulse.points.empty() ? std::string() : "     '' index 2 using 1:3 with points pt 6 ps 1.2 lc rgb '#000000' title 'pulsed-load rests (extrapolated)', \\\n") +
      "     '' index 0 using 1:2 with linespoints pt 7 ps 0.6 lc rgb '#cc3311' title 'table (" + std::string(to_string(r.ocv_method)) +
      ", " + std::to_string(r.cell.ocv.soc.size()) + " points)'\n";
  const std::string soh_body =
      "set title " + gnuplot_string("SOH of " + r.cell.name, true) + ".' (Q_{fresh} = " + printf_number("%.4f", r.q_fresh_ah) + " Ah)'\n"
      "set xlabel 'reference discharge [#]'\nset ylabel 'state of health = capacity / Q_{fresh} [-]'\nset grid\n"
      "plot " + quote_path(d / "soh.dat") + " using 1:4 with linespoints pt 7 lc rgb '#3377cc' title 'SOH'\n";
  for (const auto& [name, body] : {std::pair<std::string, std::string>{"ocv", ocv_body}, {"soh", soh_body}})
    run_gnuplot((d / (name + ".gp")).string(), {(d / (name + ".png")).string()},
                [&body = body](const std::vector<std::string>& out) {
                  return "set terminal pngcairo size 900,600 enhanced\nset output " + quote_path(out[0]) + "\n" + body;
                });
}


std::string cell_cxx(const CellParams& c, const std::string& command) {
  std::ostringstream o;
  auto num = [](double v) { return printf_number("%.17g", v); };
  auto str = [](const std::string& s) {
    std::string q = "\"";
    for (char ch : s) {
      if (ch == '\\' || ch == '"') q += '\\';
      q += ch;
    }
    return q + "\"";
  };
  auto vec = [&](const std::vector<double>& v) {
    std::string s = "{";
    for (std::size_t k = 0; k < v.size(); ++k) s += (k ? ", " : "") + num(v[k]);
    return s + "}";
  };
  o << "// Generated by `" << command << "` -- do not edit (src/sim/builtin_rw26.cpp).\n";
  o << "c.name = " << str(c.name) << ";\n";
  const std::pair<const char*, double> fields[] = {
      {"q_fresh_ah", c.q_fresh_ah}, {"r0_ohm", c.r0_ohm}, {"r1_ohm", c.r1_ohm}, {"c1_farad", c.c1_farad},
      {"r2_ohm", c.r2_ohm}, {"c2_farad", c.c2_farad}, {"mass_kg", c.mass_kg}, {"cp_j_per_kg_k", c.cp_j_per_kg_k},
      {"ha_w_per_k", c.ha_w_per_k}, {"ea_j_per_mol", c.ea_j_per_mol}, {"t_ref_k", c.t_ref_k},
      {"r0_growth_at_soh80", c.r0_growth_at_soh80}, {"rrc_growth_at_soh80", c.rrc_growth_at_soh80},
      {"soh_min", c.soh_min}, {"soh_max", c.soh_max}};
  for (const auto& [name, v] : fields) o << "c." << name << " = " << num(v) << ";\n";
  if (c.has_hysteresis()) o << "c.hyst_m_volt = " << num(c.hyst_m_volt) << ";\nc.hyst_gamma = " << num(c.hyst_gamma) << ";\n";
  if (c.has_diffusion()) o << "c.diff_tau_s = " << num(c.diff_tau_s) << ";\nc.diff_gain = " << num(c.diff_gain) << ";\n";
  if (c.has_soc_resistances())
    o << "c.rsoc_soc = " << vec(c.rsoc_soc) << ";\nc.rsoc_r0_factor = " << vec(c.rsoc_r0_factor) << ";\nc.rsoc_r1_factor = "
      << vec(c.rsoc_r1_factor) << ";\nc.rsoc_r2_factor = " << vec(c.rsoc_r2_factor) << ";\n";
  o << "c.ocv.soc = " << vec(c.ocv.soc) << ";\n";
  o << "c.ocv.v_volt = " << vec(c.ocv.v_volt) << ";\n";
  o << "c.source = " << str(c.source) << ";\n";
  return o.str();
}

// ------------------------------------------------------------ validate
namespace {
/// +1 when the last step with current before data.step(rest) charged, -1 when it discharged, 0 when none did.
int hysteresis_branch(const StepIndex& index, std::size_t rest) {
  int branch = 0;
  for (const auto& e : index.steps) {
    if (e.number >= rest) break;
    if (e.type == 'C') branch = 1;
    else if (e.type == 'D') branch = -1;
  }
  return branch;
}
}  // namespace

ValidationResult validate_nasa_file(const std::string& path, const CellParams& cell, const ValidationOptions& options,
                                    const nasa::ReaderLimits& limits) {
  StepIndex index;
  {
    nasa::StepReader reader(path, limits);
    nasa::Step step;
    while (reader.next(step)) index.add(step);
  }
  std::size_t first = options.from_step, last = options.to_step;
  if (first == 0 && last == 0) {
    std::tie(first, last) = default_validation_window(index, options, path);
  } else {
    if (first == 0) throw UsageError("--to-step without --from-step");
    if (last == 0) last = index.steps.empty() ? first : index.steps.back().number;
  }
  if (!(first >= 2 && first <= last && last <= index.steps.size()))
    throw InputError(path + ": validation window data.step(" + std::to_string(first) + ".." + std::to_string(last) +
                     ") is not within data.step(2.." + std::to_string(index.steps.size()) + ")");
  const StepIndexEntry* rest = index.find(first - 1);
  if (!rest || rest->type != 'R' || rest->samples == 0)
    throw InputError(path + ": data.step(" + std::to_string(first - 1) + ") ('" + (rest ? rest->comment : std::string()) +
                     "') before the validation window is not a rest with samples: the initial SOC is taken from a rest's voltage");
  // SOH: the last reference discharge before the window.
  double soh = 1.0;
  std::size_t soh_step = 0;
  for (const auto& e : index.steps) {
    if (e.number >= first) break;
    std::string c;
    for (char ch : e.comment) c += static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
    if (e.type == 'D' && c == "reference discharge" && e.samples >= 10) {
      soh = std::fabs(e.charge_raw_ah) / cell.q_fresh_ah;
      soh_step = e.number;
    }
  }
  if (options.soh > 0) soh = options.soh, soh_step = 0;
  soh = std::clamp(soh, 0.05, 1.2);
  const int fd = index.sign_factor('D'), fc = index.sign_factor('C');
  nasa::StepReader reader(path, limits);
  nasa::Step step;
  std::unique_ptr<TwinValidator> v;
  while (reader.next(step)) {
    if (step.number < first - 1) continue;
    if (step.number > last) break;
    const int f = step.type == 'C' ? fc : fd;
    for (double& i : step.current_a) i *= f;
    if (step.number == first - 1) {
      v = std::make_unique<TwinValidator>(cell, soh, step, options, hysteresis_branch(index, first - 1));
      continue;
    }
    if (v) v->add(step);
  }
  if (!v) throw InputError(path + ": the validation window data.step(" + std::to_string(first) + "..) was not found");
  ValidationResult r = v->finish();
  r.soh_step = soh_step;
  r.soh_given = options.soh > 0;
  return r;
}

std::string validation_summary(const ValidationResult& r, const std::string& path, const std::string& cell_name) {
  std::ostringstream o;
  o << "validate " << cell_name << " on " << path << ": data.step(" << r.first_step << ".." << r.last_step << "), "
    << (r.start_date.empty() ? std::string() : "from " + r.start_date + ", ") << printf_number("%.2f", r.duration_s / 3600.0)
    << " h, " << r.samples << " samples, " << printf_number("%.3f", r.charge_out_ah) << " Ah out / "
    << printf_number("%.3f", r.charge_in_ah) << " Ah in\n";
  o << "start: SOC " << printf_number("%.4f", r.soc0) << " from the last voltage of rest data.step(" << r.rest_step << ") ("
    << printf_number("%.4f", r.v_rest_v) << " V); SOH " << printf_number("%.4f", r.soh)
    << (r.soh_given  ? std::string(" (--soh)")
        : r.soh_step ? " (reference discharge data.step(" + std::to_string(r.soh_step) + "))"
                     : std::string(" (no reference discharge before)"))
    << "\n";
  o << "rmse_mV " << printf_number("%.2f", r.rmse_v * 1e3) << "  max_abs_mV " << printf_number("%.1f", r.max_abs_v * 1e3)
    << "  mean_mV " << printf_number("%+.2f", r.mean_v * 1e3) << "  samples " << r.samples << "  first_step " << r.first_step
    << "  last_step " << r.last_step << "\n";
  o << "split: at rest (|I| <= 10 mA) rmse_mV " << printf_number("%.2f", r.rmse_rest_v * 1e3) << " over " << r.rest_samples
    << " samples; under load rmse_mV " << printf_number("%.2f", r.rmse_load_v * 1e3) << " over " << r.load_samples << " samples\n";
  return o.str();
}

nlohmann::json validation_json(const ValidationResult& r, const std::string& path, const std::string& cell_name) {
  return {{"file", path},          {"cell", cell_name},          {"rmse_mV", r.rmse_v * 1e3}, {"max_abs_mV", r.max_abs_v * 1e3},
          {"mean_mV", r.mean_v * 1e3}, {"samples", r.samples},   {"first_step", r.first_step}, {"last_step", r.last_step},
          {"start_date", r.start_date}, {"duration_h", r.duration_s / 3600.0}, {"soc0", r.soc0}, {"rest_step", r.rest_step},
          {"v_rest_v", r.v_rest_v},    {"soh", r.soh},               {"soh_step", r.soh_step}, {"soh_given", r.soh_given},
          {"charge_out_ah", r.charge_out_ah}, {"charge_in_ah", r.charge_in_ah},
          {"rest", {{"rmse_mV", r.rmse_rest_v * 1e3}, {"samples", r.rest_samples}}},
          {"load", {{"rmse_mV", r.rmse_load_v * 1e3}, {"samples", r.load_samples}}}};
}

void write_validation_plot(const ValidationResult& r, const std::string& dir, const std::string& title) {
  namespace fs = std::filesystem;
  check_output_path(dir, "--plot");  // as calibrate's --plot: never into / or a system folder (issue 19)
  const fs::path d = plot_folder(dir);
  {
    std::ostringstream o;
    o << "# hours_since_window_start  v_measured_v  v_simulated_v  error_mv  current_a(charge+)\n";
    const double t0 = r.trace.t_s.empty() ? 0.0 : r.trace.t_s.front();
    for (std::size_t k = 0; k < r.trace.t_s.size(); ++k)
      o << (r.trace.t_s[k] - t0) / 3600.0 << " " << r.trace.v_meas_v[k] << " " << r.trace.v_sim_v[k] << " "
        << (r.trace.v_meas_v[k] - r.trace.v_sim_v[k]) * 1e3 << " " << r.trace.i_a[k] << "\n";
    write_file_atomic((d / "validation.dat").string(), o.str());
  }
  const std::string dat = quote_path(d / "validation.dat");
  const std::string body =
      "set multiplot layout 2,1 title " + gnuplot_string(title, true) + ".': data.step(" + std::to_string(r.first_step) + ".." +
      std::to_string(r.last_step) + "), RMSE " + printf_number("%.1f", r.rmse_v * 1e3) + " mV, max " +
      printf_number("%.0f", r.max_abs_v * 1e3) + " mV'\n"
      "set lmargin 10\nset grid\nset key bottom left\nset ylabel 'terminal voltage [V]'\nset format x ''\n"
      "plot " + dat + " using 1:2 with lines lw 1.2 lc rgb '#222222' title 'measured', \\\n"
      "     '' using 1:3 with lines lw 1 lc rgb '#cc3311' title 'twin (measured current)'\n"
      "set format x '%g'\nset xlabel 'hours since the start of the window'\nset ylabel 'measured - twin [mV]'\nunset key\n"
      "plot " + dat + " using 1:4 with lines lw 1 lc rgb '#3377cc', 0 with lines lc rgb '#999999'\n"
      "unset multiplot\n";
  run_gnuplot((d / "validation.gp").string(), {(d / "validation.png").string()},
              [&body](const std::vector<std::string>& out) {
                return "set terminal pngcairo size 1100,750 enhanced\nset output " + quote_path(out[0]) + "\n" + body;
              });
}

}  // namespace krbms
