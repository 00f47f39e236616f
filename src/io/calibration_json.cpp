#include "krbms/io/calibration_json.hpp"

#include "krbms/base/constants.hpp"
#include "krbms/io/json_number.hpp"
#include "krbms/study/rw_data.hpp"

namespace krbms {

namespace {

nlohmann::json table_json(const OcvTable& t) { return {{"soc", t.soc}, {"v_volt", t.v_volt}}; }

nlohmann::json pulse_json(const CalibrationResult& r) {
  nlohmann::json pts = nlohmann::json::array();
  for (const auto& p : r.pulse.points)
    pts.push_back({{"step", p.step}, {"soc", p.soc}, {"v_end_v", p.v_end_v}, {"v_ocv_v", p.v_ocv_v}, {"tau_s", p.tau_s},
                   {"temp_c", json_number(p.temp_c)}});
  return {{"first_step", r.pulse_first_step}, {"last_step", r.pulse_last_step}, {"capacity_ah", r.pulse.capacity_ah},
          {"test_charge_ah", r.pulse.test_charge_ah}, {"rests", pts}};
}

nlohmann::json uncertainty_json(const TheveninFit& d) {
  nlohmann::json u = nlohmann::json::array();
  for (const auto& x : d.uncertainty)
    u.push_back({{"name", x.name}, {"value", x.value}, {"rel_se", json_number(x.rel_se)}, {"at_bound", x.at_bound}});
  return {{"method", "Gauss-Newton (J^T J)^-1 s^2 of the log parameters, x (1 + rho) / (1 - rho)"},
          {"residual_lag1_autocorrelation", d.residual_rho}, {"parameters", u}};
}

nlohmann::json dynamic_json(const CalibrationResult& r) {
  const TheveninFit& d = r.dynamic;
  nlohmann::json segs = nlohmann::json::array();
  for (std::size_t k = 0; k < r.fit_segments.size(); ++k)
    segs.push_back({{"label", r.fit_segments[k].label},
                    {"rmse_mv", k < d.segment_rmse_v.size() ? json_number(d.segment_rmse_v[k] * 1e3) : nlohmann::json(nullptr)}});
  return {{"fitted", d.fitted}, {"note", d.note}, {"solver", d.solver}, {"samples", d.samples}, {"evaluations", d.evaluations},
          {"rmse_mv", d.rmse_v * 1e3}, {"segments", segs}, {"ea_j_per_mol", d.ea_j_per_mol},
          {"uncertainty", uncertainty_json(d)},
          {"at_measured_temperature", {{"temp_c", d.temp_c}, {"r0_ohm", d.r0_ohm_at_temp}, {"r1_ohm", d.r1_ohm_at_temp},
                                       {"tau1_s", d.tau1_s_at_temp}, {"r2_ohm", d.r2_ohm_at_temp}, {"tau2_s", d.tau2_s_at_temp}}},
          {"at_t_ref_arrhenius_extrapolated", {{"r0_ohm", d.r0_ohm}, {"r1_ohm", d.r1_ohm}, {"c1_farad", d.c1_farad},
                                               {"r2_ohm", d.r2_ohm}, {"c2_farad", d.c2_farad}}}};
}

nlohmann::json declared_json(const CalibrationResult& r) {
  const TheveninFit& d = r.declared;
  nlohmann::json wins = nlohmann::json::array();
  for (std::size_t k = 0; k < r.declared_labels.size(); ++k)
    wins.push_back({{"label", r.declared_labels[k]},
                    {"rmse_mv", k < d.segment_rmse_v.size() ? json_number(d.segment_rmse_v[k] * 1e3) : nlohmann::json(nullptr)}});
  return {{"fitted", d.fitted}, {"solver", d.solver}, {"samples", d.samples}, {"evaluations", d.evaluations},
          {"rmse_mv", d.rmse_v * 1e3}, {"windows", wins}, {"ea_j_per_mol", d.ea_j_per_mol},
          {"uncertainty", uncertainty_json(d)},
          {"hyst_m_volt", d.hyst_m_volt}, {"hyst_gamma", d.hyst_gamma},
          {"diff_tau_s", d.diff_tau_s}, {"diff_gain", d.diff_gain}, {"rsoc_soc", d.rsoc_soc},
          {"rsoc_r0_factor", d.rsoc_r0_factor}, {"rsoc_r1_factor", d.rsoc_r1_factor}, {"rsoc_r2_factor", d.rsoc_r2_factor},
          {"at_t_ref_fresh", {{"r0_ohm", d.r0_ohm}, {"r1_ohm", d.r1_ohm}, {"c1_farad", d.c1_farad},
                              {"r2_ohm", d.r2_ohm}, {"c2_farad", d.c2_farad}}}};
}

nlohmann::json ageing_json(const CalibrationResult& r) {
  nlohmann::json pts = nlohmann::json::array();
  for (const auto& p : r.pulse_resistances)
    pts.push_back({{"step", p.step}, {"date", p.date}, {"soh", p.soh}, {"r0_measured_ohm", p.r0_measured_ohm},
                   {"temp_c", json_number(p.temp_c)}, {"r0_t_ref_ohm", p.r0_ohm}});
  const AgeingFit& a = r.ageing;
  return {{"fitted", a.fitted}, {"points", pts}, {"r0_fresh_ohm", a.r0_fresh_ohm}, {"slope_ohm_per_unit_soh_loss", a.slope_ohm},
          {"growth_at_soh80", a.growth_at_soh80}, {"paper_growth_at_soh80", paper::kR0GrowthAtSoh80}, {"soh_min", a.soh_min},
          {"rms_residual_ohm", a.rms_residual_ohm}};
}

}  // namespace

nlohmann::json inspect_json(const FileSummary& s) {
  nlohmann::json types = nlohmann::json::array(), groups = nlohmann::json::array();
  for (const auto& t : s.types)
    types.push_back({{"type", std::string(1, t.type)}, {"steps", t.count}, {"samples", t.samples},
                     {"duration_s", t.duration_s}, {"net_charge_stored_ah", t.charge_raw_ah},
                     {"positive_current_steps", t.positive_current}, {"negative_current_steps", t.negative_current},
                     {"sign_factor", t.sign_factor}});
  for (const auto& g : s.groups)
    groups.push_back({{"type", std::string(1, g.type)}, {"comment", g.comment}, {"steps", g.count}, {"samples", g.samples},
                      {"total_duration_s", g.total_duration_s}, {"min_duration_s", g.count ? g.min_duration_s : 0.0},
                      {"max_duration_s", g.max_duration_s}});
  return {{"file", s.info.path},
          {"version", nasa::to_string(s.info.version)},
          {"compressed", s.info.compressed},
          {"file_size_bytes", s.info.file_size_bytes},
          {"procedure", s.info.procedure},
          {"description", s.info.description},
          {"steps", s.steps},
          {"empty_steps", s.empty_steps},
          {"temperature_missing_steps", s.temperature_missing_steps},
          {"largest_step_bytes", s.largest_step_bytes},
          {"sign_convention", s.sign_convention},
          {"types", types},
          {"groups", groups},
          {"warnings", s.warnings}};
}

nlohmann::json calibration_json(const CalibrationResult& r) {
  nlohmann::json refs = nlohmann::json::array();
  for (const auto& x : r.references)
    refs.push_back({{"kind", x.pulse_test ? "pulsed-load test" : "reference discharge"}, {"step", x.step}, {"date", x.date}, {"samples", x.samples}, {"duration_s", x.duration_s},
                    {"capacity_ah", x.capacity_ah}, {"soh", x.soh}, {"v_start_v", x.v_start_v}, {"v_end_v", x.v_end_v}});
  nlohmann::json by_type = nlohmann::json::object();
  for (const auto& t : r.file.types) by_type[std::string(1, t.type)] = t.count;
  return {{"file", r.file.info.path},
          {"version", nasa::to_string(r.file.info.version)},
          {"cell", r.cell.name},
          {"q_fresh_ah", r.q_fresh_ah},
          {"capacity_from", r.capacity_from},
          {"pulse_only", r.pulse_only},
          {"r_int_ohm", r.r_int_ohm},
          {"r_int_measured_ohm", r.r_int_measured_ohm},
          {"r_int_temp_c", json_number(r.r_int_temp_c)},
          {"r_int_step", r.r_int_step},
          {"ocv_at_half_v", r.ocv_at_half_v},
          {"ocv_method", to_string(r.ocv_method)},
          {"ocv", table_json(r.cell.ocv)},
          {"ocv_paper", table_json(r.ocv_paper)},
          {"ocv_rc", table_json(r.ocv_rc)},
          {"paper_bias_predicted_v", r.paper_bias_predicted_v},
          {"soh", r.soh()},
          {"soh_min", r.cell.soh_min},
          {"soh_max", r.cell.soh_max},
          {"n_reference_discharges", r.references.size()},
          {"skipped_reference_discharges", r.skipped_references},
          {"reference_discharges", refs},
          {"rc", {{"fitted", r.rc.fitted}, {"r1_ohm", r.cell.r1_ohm}, {"c1_farad", r.cell.c1_farad}, {"r2_ohm", r.cell.r2_ohm},
                  {"c2_farad", r.cell.c2_farad}, {"tau1_s", r.rc.tau1_s}, {"tau2_s", r.rc.tau2_s},
                  {"rms_residual_v", r.rc.rms_residual_v}, {"rest_step", r.rc.rest_step}, {"note", r.rc.note}}},
          {"ocv_pulse", table_json(r.ocv_pulse)},
          {"ocv_average", table_json(r.ocv_average)},
          {"ocv_rc_relaxation", table_json(r.ocv_rc_relaxation)},
          {"pulse_test", pulse_json(r)},
          {"rms_vs_pulse_mv", {{"paper", json_number(r.rms_vs_pulse_paper_v * 1e3)}, {"rc", json_number(r.rms_vs_pulse_rc_v * 1e3)},
                               {"rc_relaxation", json_number(r.rms_vs_pulse_rc_relaxation_v * 1e3)},
                               {"average", json_number(r.rms_vs_pulse_average_v * 1e3)}}},
          {"dynamic_fit", dynamic_json(r)},
          {"declared_fit", declared_json(r)},
          {"ageing", ageing_json(r)},
          {"steps", r.file.steps},
          {"empty_steps", r.file.empty_steps},
          {"steps_by_type", by_type},
          {"sign_convention", r.file.sign_convention},
          {"source", r.cell.source},
          {"cell_resistances", {{"r0_ohm", r.cell.r0_ohm},
                                {"r1_ohm", r.cell.r1_ohm},
                                {"c1_farad", r.cell.c1_farad},
                                {"r2_ohm", r.cell.r2_ohm},
                                {"c2_farad", r.cell.c2_farad},
                                {"ea_j_per_mol", r.cell.ea_j_per_mol},
                                {"from", r.cell_resistances_from}}},
          {"warnings", r.warnings}};
}

}  // namespace krbms
