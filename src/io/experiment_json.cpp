#include "krbms/io/experiment_json.hpp"

#include <cmath>

#include "krbms/io/json_number.hpp"

namespace krbms {

namespace {


nlohmann::json contrast_json(const Contrast& c) {
  return {{"cell", c.cell},
          {"scenario", c.scenario},
          {"ov_a_mV", json_number(c.ov_a_mV)},
          {"ov_b_mV", json_number(c.ov_b_mV)},
          {"ov_diff_mV", json_number(c.ov_diff_mV)},
          {"ov_p", json_number(c.ov_p)},
          {"t80_a_s", json_number(c.t80_a_s)},
          {"t80_b_s", json_number(c.t80_b_s)},
          {"t80_p", json_number(c.t80_p)},
          {"mean_abs_r_a", json_number(c.mean_abs_r_a)},
          {"max_abs_r_a", json_number(c.max_abs_r_a)}};
}

nlohmann::json candidate_json(const GateCandidate& c) {
  return {{"theta_v", c.theta_v}, {"tau_v", c.tau_v},           {"soh_th", c.soh_th},
          {"s1_t80_s", c.s1_t80_s}, {"s3_s5_ov_mV", c.s3_s5_ov_mV}, {"feasible", c.feasible}};
}

nlohmann::json evidence_json(const EvidenceRow& r) {
  nlohmann::json j = {{"table", r.table}, {"cell", r.cell}, {"scenario", r.scenario}, {"supports", r.supports}};
  if (!r.method_a.empty()) j["method_a"] = r.method_a;
  if (!r.method_b.empty()) j["method_b"] = r.method_b;
  if (!r.metric.empty()) j["metric"] = r.metric;
  const std::pair<const char*, const std::optional<double>*> numbers[] = {
      {"mean_diff", &r.mean_diff},   {"p", &r.p},         {"t80_diff_s", &r.t80_diff_s},
      {"t80_p", &r.t80_p},           {"ov_diff_mV", &r.ov_diff_mV}, {"ov_p", &r.ov_p},
      {"lag1", &r.lag1},             {"lag60", &r.lag60}, {"band", &r.band},
      {"ov_online_mV", &r.ov_online_mV}, {"ov_frozen_mV", &r.ov_frozen_mV}};
  for (const auto& [key, v] : numbers)
    if (v->has_value()) j[key] = **v;
  return j;
}

}  // namespace

nlohmann::json results_json(const CrosscellResult& r) {
  nlohmann::json out;
  out["splits"] = nlohmann::json::array();
  for (const auto& sp : r.splits) {
    nlohmann::json sj = {{"split", sp.split}, {"train", sp.train}, {"test", sp.test}, {"pairs", sp.pairs},
                         {"weights", sp.weights}};
    sj["rows"] = nlohmann::json::array();
    for (const auto& row : sp.rows) {
      nlohmann::json j = contrast_json(row);
      j["frozen_refits"] = row.frozen_refits;
      sj["rows"].push_back(j);
    }
    out["splits"].push_back(sj);
  }
  return out;
}

nlohmann::json results_json(const SweepResult& r) {
  nlohmann::json out;
  out["levels"] = nlohmann::json::array();
  for (const auto& row : r.rows) {
    nlohmann::json j = contrast_json(row);
    j["base_scenario"] = row.base_scenario;
    j["level"] = row.level;
    out["levels"].push_back(j);
  }
  out["field"] = r.field_label;
  return out;
}

nlohmann::json results_json(const AblationResult& r) {
  nlohmann::json out;
  out["rows"] = nlohmann::json::array();
  for (const auto& row : r.rows) {
    nlohmann::json j = {{"cell", row.cell}, {"scenario", row.scenario}};
    for (const auto& m : kAblationMethods) j["ov_mV"][m.name] = json_number(row.ov_mV.*m.value);
    for (const auto& m : kAblationMethods) j["t80_s"][m.name] = json_number(row.t80_s.*m.value);
    if (row.kr_vs_linear_ov_diff_mV) j["kr_vs_linear_ov_diff_mV"] = json_number(*row.kr_vs_linear_ov_diff_mV);
    if (row.kr_vs_linear_ov_p) j["kr_vs_linear_ov_p"] = json_number(*row.kr_vs_linear_ov_p);
    if (row.kr_vs_linear_t80_diff_s) j["kr_vs_linear_t80_diff_s"] = json_number(*row.kr_vs_linear_t80_diff_s);
    out["rows"].push_back(j);
  }
  return out;
}

nlohmann::json results_json(const ResidualResult& r) {
  nlohmann::json out;
  out["rows"] = nlohmann::json::array();
  for (const auto& row : r.rows)
    out["rows"].push_back({{"cell", row.cell}, {"scenario", row.scenario}, {"acf", row.acf}, {"band", row.band},
                           {"n", row.n}, {"trials", row.trials}, {"lags_outside_band", row.lags_outside_band}});
  return out;
}

nlohmann::json results_json(const RobustnessResult& r) {
  nlohmann::json out;
  out["trials"] = r.trials;
  out["reduced"] = r.reduced;
  nlohmann::json allowance = nlohmann::json::object();
  for (const auto& c : mismatch_classes())
    if (c.ov_allowance_mv != 0.0) allowance[c.id] = c.ov_allowance_mv;
  out["goal"] = {{"p95_ov_mV_max", kGoalP95OvMv},
                 {"p95_ov_mV_allowance", allowance},
                 {"t80_over_oracle_max", kGoalT80Ratio},
                 {"t80_reference", "oracle_causal"}};
  out["rows"] = nlohmann::json::array();
  for (const auto& row : r.rows)
    out["rows"].push_back({{"cell", row.cell}, {"scenario", row.scenario}, {"mismatch", row.mismatch},
                           {"method", row.method}, {"trials", row.trials}, {"mean_ov_mV", json_number(row.mean_ov_mV)},
                           {"p95_ov_mV", json_number(row.p95_ov_mV)}, {"t80_s", json_number(row.t80_s)},
                           {"t80_over_oracle", json_number(row.t80_over_oracle)},
                           {"t80_over_causal_oracle", json_number(row.t80_over_causal_oracle)}, {"goal_met", row.goal_met},
                           {"ov_diff_vs_recommended_mV", json_number(row.ov_diff_vs_recommended_mV)},
                           {"ov_p_vs_recommended", json_number(row.ov_p_vs_recommended)},
                           {"t80_diff_vs_recommended_s", json_number(row.t80_diff_vs_recommended_s)},
                           {"t80_p_vs_recommended", json_number(row.t80_p_vs_recommended)}});
  out["classes"] = nlohmann::json::array();
  for (const auto& c : r.classes)
    out["classes"].push_back({{"mismatch", c.mismatch}, {"method", c.method}, {"rows", c.rows},
                              {"rows_goal_met", c.rows_goal_met}, {"runaway_charges", c.runaway_charges}, {"mean_ov_mV", json_number(c.mean_ov_mV)},
                              {"p95_ov_mV", json_number(c.p95_ov_mV)}, {"worst_p95_ov_mV", json_number(c.worst_p95_ov_mV)},
                              {"mean_t80_over_oracle", json_number(c.mean_t80_over_oracle)},
                              {"worst_t80_over_oracle", json_number(c.worst_t80_over_oracle)},
                              {"ov_diff_vs_recommended_mV", json_number(c.ov_vs_recommended.mean_diff)},
                              {"ov_p_vs_recommended", json_number(c.ov_vs_recommended.p)},
                              {"t80_ratio_diff_vs_recommended", json_number(c.t80_vs_recommended.mean_diff)},
                              {"t80_p_vs_recommended", json_number(c.t80_vs_recommended.p)}});
  out["verdicts"] = nlohmann::json::array();
  for (const auto& v : r.verdicts)
    out["verdicts"].push_back({{"mismatch", v.mismatch}, {"learner", v.learner}, {"winner", v.winner},
                               {"learner_meets_goal", v.learner_meets_goal}, {"ekf_meets_goal", v.ekf_meets_goal},
                               {"recommended_meets_goal", v.recommended_meets_goal}, {"text", v.text}});
  return out;
}

nlohmann::json results_json(const GatingResult& r) {
  const GateTuning& t = r.gate_tuning;
  nlohmann::json cands = nlohmann::json::array();
  for (const auto& c : t.candidates) cands.push_back(candidate_json(c));
  nlohmann::json out;
  out["gate_tuning"] = {{"heldout_base_seed", t.heldout_base_seed}, {"heldout_trials", t.heldout_trials},
                        {"tuning_cells", t.tuning_cells}, {"konly_s1_t80_s", t.konly_s1_t80_s},
                        {"chosen", candidate_json(t.chosen)}, {"candidates", cands}};
  out["rows"] = nlohmann::json::array();
  for (const auto& row : r.rows)
    out["rows"].push_back({{"cell", row.cell}, {"scenario", row.scenario},
                           {"ov_konly_mV", json_number(row.ov_konly_mV)}, {"ov_kr_mV", json_number(row.ov_kr_mV)},
                           {"ov_gated_mV", json_number(row.gated.ov_mV)}, {"ov_tuned_mV", json_number(row.tuned.ov_mV)},
                           {"t80_konly_s", json_number(row.t80_konly_s)}, {"t80_kr_s", json_number(row.t80_kr_s)},
                           {"t80_gated_s", json_number(row.gated.t80_s)}, {"t80_tuned_s", json_number(row.tuned.t80_s)},
                           {"gated_vs_konly_ov_diff_mV", json_number(row.gated.vs_konly_ov_diff_mV)},
                           {"gated_vs_konly_ov_p", json_number(row.gated.vs_konly_ov_p)},
                           {"gated_vs_konly_t80_diff_s", json_number(row.gated.vs_konly_t80_diff_s)},
                           {"gated_vs_konly_t80_p", json_number(row.gated.vs_konly_t80_p)},
                           {"tuned_vs_konly_ov_diff_mV", json_number(row.tuned.vs_konly_ov_diff_mV)},
                           {"tuned_vs_konly_ov_p", json_number(row.tuned.vs_konly_ov_p)},
                           {"tuned_vs_konly_t80_diff_s", json_number(row.tuned.vs_konly_t80_diff_s)},
                           {"tuned_vs_konly_t80_p", json_number(row.tuned.vs_konly_t80_p)}});
  return out;
}

std::string experiment_json_text(const ExperimentResult& r, const std::string& format_version) {
  const ExperimentOutput& o = output_of(r);
  const nlohmann::json results = std::visit([](const auto& x) { return results_json(x); }, r);
  const nlohmann::json j = {{"version", format_version}, {"experiment", o.name}, {"title", o.title}, {"results", results}};
  return j.dump(1) + "\n";
}

nlohmann::json claims_json(const std::vector<Claim>& claims) {
  nlohmann::json cj = nlohmann::json::array();
  for (const auto& c : claims) {
    nlohmann::json data;  // null: the experiment did not run
    if (c.ran) {
      data = nlohmann::json::array();
      for (const auto& row : c.rows) data.push_back(evidence_json(row));
    }
    cj.push_back({{"id", c.id}, {"claim", c.claim}, {"verdict", c.verdict}, {"evidence", c.evidence}, {"data", data}});
  }
  return cj;
}

std::string claims_json_text(const std::vector<Claim>& claims) { return claims_json(claims).dump(1) + "\n"; }

}  // namespace krbms
