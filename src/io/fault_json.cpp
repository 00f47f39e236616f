#include "krbms/io/fault_json.hpp"

#include <functional>

#include "krbms/io/json_number.hpp"
#include "krbms/io/schema_json.hpp"

namespace krbms {

nlohmann::json fault_run_json(const FaultRunRecord& r) {
  nlohmann::json j = {{"cell", r.cell},
                      {"scenario", r.scenario},
                      {"method", r.method},
                      {"fault", r.fault},
                      {"supervised", r.supervised},
                      {"trial", r.trial},
                      {"seed", r.seed},
                      {"fault_seed", r.fault_seed},
                      {"ov_mV", r.run.ov_mv},
                      {"peak_v_volt", r.safety.peak_v_volt},
                      {"peak_temp_c", r.run.peak_temp_c},
                      {"time_above_s", r.run.time_above_s},
                      {"time_above_limit_s", r.safety.time_above_limit_s},
                      {"time_over_temp_s", r.safety.time_over_temp_s},
                      {"t80_s", r.run.t80_s},
                      {"reached_80", r.run.reached_80},
                      {"steps", r.run.steps},
                      {"nonfinite_current_steps", r.safety.nonfinite_current_steps},
                      {"out_of_range_current_steps", r.safety.out_of_range_current_steps},
                      {"fault_active_steps", r.safety.fault_active_steps},
                      {"fault_detected", r.fault_detected},
                      {"false_trip", r.false_trip},
                      {"detect_time_s", r.detect_time_s},
                      {"detect_delay_s", r.detect_delay_s},
                      {"tripped", tripped_names(r.safety.latched_by)},
                      {"hold_steps", r.safety.hold_steps},
                      {"max_model_residual_v", r.safety.max_abs_model_residual_v},
                      {"max_model_ratio", r.safety.max_model_ratio},
                      {"derated_steps", r.safety.derated_steps}};
  if (!r.plan.faults.empty()) {
    const SensorFault& f = r.plan.faults[0];
    j["fault_kind"] = to_string(f.kind);
    j["fault_channel"] = to_string(f.channel);
    j["fault_onset_s"] = f.onset_s;
    j["fault_duration_s"] = json_number(f.duration_s);
    j["fault_magnitude"] = json_number(f.magnitude);
  }
  return j;
}

nlohmann::json fault_plan_json(const FaultRunRecord& r) {
  nlohmann::json out = nlohmann::json::array();
  for (std::size_t k = 0; k < r.plan.faults.size(); ++k) {
    const SensorFault& f = r.plan.faults[k];
    const std::uint32_t active = k < r.active_steps_each.size() ? r.active_steps_each[k] : 0;
    out.push_back({{"kind", to_string(f.kind)},
                   {"channel", to_string(f.channel)},
                   {"onset_s", f.onset_s},
                   {"duration_s", json_number(f.duration_s)},
                   {"magnitude", json_number(f.magnitude)},
                   {"rate_per_s", f.rate_per_s},
                   {"ramp_s", f.ramp_s},
                   {"active_steps", active},
                   {"fired", active > 0}});
  }
  return out;
}

namespace {

nlohmann::json summary_json(const FaultSummaryRow& s) {
  return {{"fault", s.fault},
          {"method", s.method},
          {"supervised", s.supervised},
          {"n", s.n},
          {"ov_max_mV", s.ov_max_mv},
          {"ov_p95_mV", json_number(s.ov_p95_mv)},
          {"ov_mean_mV", json_number(s.ov_mean_mv)},
          {"peak_temp_max_c", s.peak_temp_max_c},
          {"time_above_limit_mean_s", s.time_above_limit_mean_s},
          {"time_above_limit_max_s", s.time_above_limit_max_s},
          {"time_over_temp_max_s", s.time_over_temp_max_s},
          {"t80_mean_s", s.t80_mean_s},
          {"detected", s.detected},
          {"detected_frac", s.detected_frac},
          {"detect_delay_max_s", s.detect_delay_max_s},
          {"false_trips", s.false_trips},
          {"nonfinite_current_steps", s.nonfinite_current_steps},
          {"out_of_range_current_steps", s.out_of_range_current_steps}};
}

nlohmann::json fuzz_json(const FuzzRecord& f) {
  return {{"method", f.method},
          {"scalar", f.scalar},
          {"supervised", f.supervised},
          {"sequences", f.sequences},
          {"steps", f.steps},
          {"nonfinite_current_steps", f.nonfinite_current_steps},
          {"out_of_range_current_steps", f.out_of_range_current_steps},
          {"nonfinite_input_steps", f.nonfinite_input_steps},
          {"nonzero_on_nonfinite_steps", f.nonzero_on_nonfinite_steps},
          {"not_latched_after_nonfinite", f.not_latched_after_nonfinite}};
}

}  // namespace

namespace {
/// `sc` is the built-in scenario of its id in `set`, with any window.
bool builtin_but_window(const Scenario& sc, const std::string& set) {
  for (const Scenario& b : builtin_scenarios(set)) {
    if (b.id != sc.id) continue;
    Scenario x = sc;
    x.horizon_s = b.horizon_s;
    return identical(x, b);
  }
  return false;
}
}  // namespace

void write_faults_json(const FaultsResult& r, const std::vector<FaultSummaryRow>& summary,
                       const std::vector<SafetyGoal>& goals, const std::function<void(const std::string&)>& emit) {
  // faults.json: one run per line, so the file stays readable and diffable.
  nlohmann::json cfg = {{"cells", nlohmann::json::array()},
                        {"scenarios", nlohmann::json::array()},
                        {"methods", r.config.methods},
                        {"faults", r.config.faults},
                        {"trials_per_cell_scenario", r.config.trials},
                        {"base_seed", r.config.base_seed},
                        {"fuzz_sequences", r.config.fuzz_sequences},
                        {"fuzz_steps", r.config.fuzz_steps},
                        {"fuzz_methods", r.config.fuzz_methods},
                        {"seed_schedule",
                         "noise seed = trial_seed(base_seed, cell, scenario, trial), as the main grid; fault seed = "
                         "SplitMix64(noise seed ^ FNV-1a(\"fault:\" + class)) (src/study/fault_campaign.cpp)"}};
  for (const auto& c : r.config.cells) cfg["cells"].push_back(c.name);
  for (const auto& sc : r.config.scenarios) {
    nlohmann::json e = {{"id", sc.id}, {"horizon_s", sc.horizon_s}};
    // A scenario that is not its set's built-in (a file, or fields overridden
    // on the command line; the window aside) is recorded whole.
    if (!builtin_but_window(sc, r.config.scenario_set)) e["fields"] = schema::to_json(sc);
    cfg["scenarios"].push_back(std::move(e));
  }
  // The built-in sets, when not the defaults (docs/assumptions.md A11, A40).
  if (r.config.cell_set != kPaperFitCellSet) cfg["cell_set"] = r.config.cell_set;
  if (r.config.scenario_set != kPaperScenarioSet) cfg["scenario_set"] = r.config.scenario_set;
  if (r.config.supervisor) {
    nlohmann::json o = nlohmann::json::object();
    for (const auto& [k, v] : r.config.supervisor->values) o[k] = v;
    cfg["supervisor_overrides"] = {{"file", r.config.supervisor->source}, {"values", o}};
  }
  // Handed to `emit` in pieces of at least 64 KiB (and the rest at the end).
  std::string j;
  auto flush = [&](bool last) {
    if (last || j.size() >= (1u << 16)) {
      emit(j);
      j.clear();
    }
  };
  j = "{\n\"version\": \"krbms-faults-1\",\n\"config\": " + cfg.dump() + ",\n\"goals\": [\n";
  for (std::size_t k = 0; k < goals.size(); ++k)
    j += nlohmann::json({{"id", goals[k].id}, {"goal", goals[k].goal}, {"verdict", goals[k].verdict},
                         {"evidence", goals[k].evidence}, {"data", goals[k].data_json.empty() ? nlohmann::json() : nlohmann::json::parse(goals[k].data_json)}})
             .dump() +
         (k + 1 < goals.size() ? ",\n" : "\n");
  j += "],\n\"summary\": [\n";
  for (std::size_t k = 0; k < summary.size(); ++k)
    j += summary_json(summary[k]).dump() + (k + 1 < summary.size() ? ",\n" : "\n");
  j += "],\n\"fuzz\": [\n";
  for (std::size_t k = 0; k < r.fuzz.size(); ++k) j += fuzz_json(r.fuzz[k]).dump() + (k + 1 < r.fuzz.size() ? ",\n" : "\n");
  j += "],\n\"runs\": [\n";
  for (std::size_t k = 0; k < r.runs.size(); ++k) {
    j += fault_run_json(r.runs[k]).dump() + (k + 1 < r.runs.size() ? ",\n" : "\n");
    flush(false);
  }
  j += "]\n}\n";
  flush(true);
}

std::string faults_json_text(const FaultsResult& r, const std::vector<FaultSummaryRow>& summary,
                             const std::vector<SafetyGoal>& goals) {
  std::string text;
  write_faults_json(r, summary, goals, [&text](const std::string& piece) { text += piece; });
  return text;
}

}  // namespace krbms
