#include "krbms/study/robustness.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <tuple>

#include "experiment_support.hpp"
#include "krbms/sim/builtin_cells.hpp"
#include "krbms/sim/text.hpp"

namespace krbms {

namespace {

// The combined worst case takes each class at the sign that makes the
// controller believe it has more headroom than it has (docs/assumptions.md
// A41): a lower believed OCV (offset -20 mV, tilt -20 mV: -10 mV at SOC 0.9),
// a larger believed capacity (its SOC lags), an SOC reading 3 % low, a
// temperature reading 3 degC high (warmer: lower resistance to a model that
// reads T), 4x noise and the +30 % drift.
void worst_case(Scenario& x) {
  x.ocv_offset_v = -0.020;
  x.ocv_tilt_v = -0.020;
  x.capacity_belief_frac = 0.10;
  x.soc_bias = -0.03;
  x.temp_bias_c = 3.0;
  x.noise_scale = 4.0;
  x.r0_drift_frac = 0.30;
}

/// The literature cell a BMS without a calibration would believe RW26 to be
/// (A41): RW9, the paper's reference cell, with its published parameters.
constexpr const char* kRealCellBelief = "RW9";

double p95(std::vector<double> v) { return quantile_nearest_rank(std::move(v), 0.95); }

struct CaseKey {
  std::string cell, scenario, mismatch;
  bool operator<(const CaseKey& o) const {
    return std::tie(cell, scenario, mismatch) < std::tie(o.cell, o.scenario, o.mismatch);
  }
};

/// Per method, the trials' OV and t80 in trial order.
struct Samples {
  std::map<std::string, std::vector<double>> ov, t80;
  std::map<std::string, std::size_t> runaway;
};

bool meets(double p95_ov, double ratio, double allowance_mv) {
  return p95_ov <= kGoalP95OvMv + allowance_mv && ratio <= kGoalT80Ratio;
}

std::string fmt1(double v) { return printf_number("%.1f", v); }

RobustnessVerdict class_verdict(const std::string& cls, const std::map<std::string, const RobustnessClassRow*>& by) {
  RobustnessVerdict v;
  v.mismatch = cls;
  const RobustnessClassRow* kr = by.count("kr") ? by.at("kr") : nullptr;
  const RobustnessClassRow* lin = by.count("kr_linear") ? by.at("kr_linear") : nullptr;
  const RobustnessClassRow* ekf = by.count("ekf") ? by.at("ekf") : nullptr;
  const RobustnessClassRow* rec = by.count(kRecommendedMethod) ? by.at(kRecommendedMethod) : nullptr;
  if (!kr || !lin || !ekf || !rec) return v;
  const RobustnessClassRow* learner = lin->mean_ov_mV < kr->mean_ov_mV ? lin : kr;
  v.learner = learner->method;
  auto all_met = [](const RobustnessClassRow* r) { return r->rows > 0 && r->rows_goal_met == r->rows; };
  v.learner_meets_goal = all_met(learner);
  v.ekf_meets_goal = all_met(ekf);
  v.recommended_meets_goal = all_met(rec);
  // Learner vs EKF on the class's charges: the paired tests against the recommended controller
  // share the pairs, so the difference learner - ekf is their difference.
  const double d_ov = learner->mean_ov_mV - ekf->mean_ov_mV;
  const double d_t80 = learner->mean_t80_over_oracle - ekf->mean_t80_over_oracle;
  const double tol_ov = 0.5, tol_t80 = 0.005;  // practical ties: 0.5 mV, 0.5 % of t80
  const bool learner_better = d_ov < -tol_ov && d_t80 <= tol_t80;
  const bool ekf_better = d_ov > tol_ov && d_t80 >= -tol_t80;
  v.winner = learner_better ? "residual learning" : ekf_better ? "re-identification" : "neither (trade-off or tie)";
  std::string t = "mean OV " + learner->method + " " + fmt1(learner->mean_ov_mV) + " mV vs EKF " +
                  fmt1(ekf->mean_ov_mV) + " mV, t80/oracle " + fmt1(100 * learner->mean_t80_over_oracle) +
                  " % vs " + fmt1(100 * ekf->mean_t80_over_oracle) + " %: ";
  if (learner_better) t += "residual learning wins";
  else if (ekf_better) t += "re-identification wins";
  else t += "neither wins on both axes";
  if (!v.learner_meets_goal && !v.ekf_meets_goal) t += "; both miss the goal";
  const std::string rec_label = method_info(kRecommendedMethod).label;
  t += v.recommended_meets_goal ? "; " + rec_label + " meets it in every row"
                                : "; " + rec_label + " meets it in " + std::to_string(rec->rows_goal_met) + " of " +
                                      std::to_string(rec->rows) + " rows";
  v.text = t;
  return v;
}

}  // namespace

CellParams with_rw_level_resistances(const CellParams& cell) {
  // docs/nasa.md: RW26's pulse test gives an onset drop of ~0.1 Ohm and R0 + R1 + R2 ~ 0.25-0.3 Ohm at 25 degC.
  CellParams c = cell;
  const double tau1 = cell.r1_ohm * cell.c1_farad, tau2 = cell.r2_ohm * cell.c2_farad;
  c.r0_ohm = 0.095;
  c.r1_ohm = 0.12;
  c.c1_farad = tau1 / c.r1_ohm;
  c.r2_ohm = 0.06;
  c.c2_farad = tau2 / c.r2_ohm;
  return c;
}

const std::vector<MismatchClass>& mismatch_classes() {
  static const std::vector<MismatchClass> c = {
      {"clean", "the paper's scenario: resistance mismatch only", [](Scenario&) {}},
      {"ocv+20mV", "believed OCV 20 mV above the true one", [](Scenario& x) { x.ocv_offset_v = 0.020; }},
      {"ocv-20mV", "believed OCV 20 mV below the true one", [](Scenario& x) { x.ocv_offset_v = -0.020; }},
      {"tilt+20mV", "believed OCV error -10 mV at SOC 0.1 rising to +10 mV at 0.9",
       [](Scenario& x) { x.ocv_tilt_v = 0.020; }},
      {"tilt-20mV", "believed OCV error +10 mV at SOC 0.1 falling to -10 mV at 0.9",
       [](Scenario& x) { x.ocv_tilt_v = -0.020; }},
      {"cap+10%", "believed capacity 10 % above the reference", [](Scenario& x) { x.capacity_belief_frac = 0.10; }},
      {"cap-10%", "believed capacity 10 % below the reference", [](Scenario& x) { x.capacity_belief_frac = -0.10; }},
      {"soc+3%", "SOC estimate biased +3 %", [](Scenario& x) { x.soc_bias = 0.03; }},
      {"soc-3%", "SOC estimate biased -3 %", [](Scenario& x) { x.soc_bias = -0.03; }},
      {"temp+3C", "temperature reading biased +3 degC", [](Scenario& x) { x.temp_bias_c = 3.0; }},
      {"temp-3C", "temperature reading biased -3 degC", [](Scenario& x) { x.temp_bias_c = -3.0; }},
      {"noise4x", "4x sensor noise, its level known to the BMS", [](Scenario& x) { x.noise_scale = 4.0; }},
      {"drift+30%", "plant R_int drifts +30 % over the charge", [](Scenario& x) { x.r0_drift_frac = 0.30; }},
      {"worst", "all at once, each at its worse sign (OCV -20 mV, tilt -20 mV, capacity +10 %, SOC -3 %, T +3 degC, "
                "4x noise, +30 % drift)",
       worst_case},
      // issue 27: operating conditions where 4.20 V comes early, while the
      // polarization the belief misses is still building (cold, aged and
      // cold at S5, a higher SOH loss, a half-charged start) and longer
      // control periods.
      {"amb-10C", "ambient -10 degC (the belief stays at 25 degC)", [](Scenario& x) { x.t_amb_c = -10.0; }},
      {"amb0C", "ambient 0 degC", [](Scenario& x) { x.t_amb_c = 0.0; }},
      {"amb5C", "ambient 5 degC (S5: aged and cold; S3 is at 5 degC already and is left out)", [](Scenario& x) { x.t_amb_c = 5.0; }},
      {"amb10C", "ambient 10 degC", [](Scenario& x) { x.t_amb_c = 10.0; }},
      {"soh-0.1", "SOH 0.1 below the scenario's (S1 and S3 0.9, S5 0.7)", [](Scenario& x) { x.soh -= 0.1; }},
      {"soc0=0.3", "the charge starts at SOC 0.3", [](Scenario& x) { x.soc0 = 0.3; }},
      {"soc0=0.5", "the charge starts at SOC 0.5", [](Scenario& x) { x.soc0 = 0.5; }},
      {"dt2s", "control period 2 s (the plant and sensors too)", [](Scenario& x) { x.dt_s = 2.0; }},
      {"dt5s", "control period 5 s (the plant and sensors too)", [](Scenario& x) { x.dt_s = 5.0; }},
      // A charge a controller drives out of the plant's physical range (the EKF at 10 s, RW20 S3: past 250 % SOC)
      // ends there as a runaway (SimRequest::end_at_plant_limit) instead of stopping the experiment.
      {"dt10s", "control period 10 s (the plant and sensors too)", [](Scenario& x) { x.dt_s = 10.0; }},
      {"rw-R", "plant resistances at the level real RW cells show (R0 0.095, R1 0.12, R2 0.06 Ohm at 25 degC, "
               "each cell's time constants kept); belief the scenario's mismatch below them",
       [](Scenario&) {}, false, with_rw_level_resistances},
      // issue 27 item 2: sensor and actuator errors (A47). The charger
      // regulates on its current sensor and the SOC estimate counts it.
      {"vbias-10mV", "voltage sensor reads 10 mV low (goal: p95 OV <= 5 + 10 mV)",
       [](Scenario& x) { x.v_sensor_bias_v = -0.010; }, false, nullptr, 10.0},
      {"vbias+10mV", "voltage sensor reads 10 mV high", [](Scenario& x) { x.v_sensor_bias_v = 0.010; }},
      {"ibias-50mA", "current sensor reads 50 mA low: the charger delivers 50 mA more, the SOC estimate runs low",
       [](Scenario& x) { x.i_sensor_bias_a = -0.050; }},
      {"ibias+50mA", "current sensor reads 50 mA high: 50 mA less delivered, the SOC estimate runs high",
       [](Scenario& x) { x.i_sensor_bias_a = 0.050; }},
      {"igain-2%", "current sensor gain -2 %: 2 % more delivered, the SOC estimate runs low",
       [](Scenario& x) { x.i_sensor_gain_frac = -0.02; }},
      {"igain+2%", "current sensor gain +2 %", [](Scenario& x) { x.i_sensor_gain_frac = 0.02; }},
      {"act+3%", "the charger delivers 3 % more than commanded (an exact current sensor reads it)",
       [](Scenario& x) { x.actuator_gain_frac = 0.03; }},
      {"act-3%", "the charger delivers 3 % less than commanded", [](Scenario& x) { x.actuator_gain_frac = -0.03; }},
      {"rw26-lit", "plant: the real cell RW26 (calibrated from NASA data); belief: the literature RW9",
       [](Scenario& x) {
         x.belief_cell = kRealCellBelief;
         x.mismatch = 0.0;  // the belief is wrong by being another cell
       },
       true},
  };
  return c;
}

const std::vector<std::string>& robustness_methods() {
  static const std::vector<std::string> m = {"oracle", "oracle_causal", "konly", "kr", "kr_linear", "mpc",
                                             "kof", "ekf", "kdo", "kad"};
  return m;
}

RobustnessResult run_robustness(const ExperimentSettings& settings, std::uint64_t trials) {
  detail::require_cells(settings, "robustness");
  ExperimentSettings s = settings;
  if (trials > 0) s.trials = trials;
  RobustnessResult out;
  out.name = "robustness";
  out.title = "Beyond the paper: 34 mismatch and operating classes (OCV, capacity, SOC and temperature bias, noise, "
              "drift; cold, aged and cold, lower SOH, a half-charged start, 2, 5 and 10 s control periods; real-RW "
              "resistances; voltage and current sensor errors, a charger's gain error; a real cell), K-AD "
              "(recommended) and K-DO against the oracle";
  out.trials = s.trials;
  out.reduced = s.trials < settings.trials;
  // Scenario variant id -> (base scenario id, class id).
  std::map<std::string, std::pair<std::string, std::string>> origin;
  std::vector<Scenario> synthetic, real;
  std::map<std::string, std::vector<Scenario>> on_other_plant;  // class id -> its scenarios (plant_cell classes)
  const CellParams rw26 = builtin_cell("RW26");
  for (const auto& base : detail::paper_scenarios(s))
    for (const auto& c : mismatch_classes()) {
      if (c.plant_cell) {  // the same scenario on other plants: its own part, its own ids
        Scenario v = base;
        c.mutate(v);
        v.id = base.id + "-" + c.id;
        validate(v, "scenario " + clip_input(v.id));
        origin[v.id] = {base.id, c.id};
        on_other_plant[c.id].push_back(v);
        continue;
      }
      // RW26 was measured between SOH 0.87 and 1.03: S5's 0.8 is outside it (as in reproduce's real-cell section).
      if (c.real_cell && (base.soh < rw26.soh_min || base.soh > std::max(rw26.soh_max, 1.0))) continue;
      const Scenario v = scenario_variant(base, c.id, c.mutate);
      if (v.id == base.id && c.id != "clean") continue;  // the class changes nothing here (S3 is at 5 degC): clean has it
      origin[v.id] = {base.id, c.id};
      (c.real_cell ? real : synthetic).push_back(v);
    }
  out.parts.push_back(detail::run_part("", s, s.cells, synthetic, robustness_methods(), s.params, "robustness", true));
  for (const auto& c : mismatch_classes()) {
    if (!c.plant_cell || !on_other_plant.count(c.id)) continue;
    std::vector<CellParams> plants;
    for (const auto& cell : s.cells) plants.push_back(c.plant_cell(cell));
    out.parts.push_back(
        detail::run_part(c.id, s, plants, on_other_plant.at(c.id), robustness_methods(), s.params, "robustness " + c.id, true));
  }
  if (!real.empty())
    out.parts.push_back(
        detail::run_part("rw26", s, {rw26}, real, robustness_methods(), s.params, "robustness rw26", true));

  // Collect the trials of every (cell, scenario, class) per method, in trial order.
  std::map<CaseKey, Samples> samples;
  std::vector<CaseKey> order;
  for (const auto& part : out.parts)
    for (const auto& r : part.runs) {
      const auto& o = origin.at(r.scenario);
      const CaseKey k{r.cell, o.first, o.second};
      auto [it, fresh] = samples.try_emplace(k);
      if (fresh) order.push_back(k);
      it->second.ov[r.method].push_back(r.ov_mv);
      it->second.t80[r.method].push_back(r.t80_s);
      if (r.ended_rising) ++it->second.runaway[r.method];
    }
  std::map<std::string, double> allowance;
  for (const auto& c : mismatch_classes()) allowance[c.id] = c.ov_allowance_mv;
  // Class pools: per (class, method) the concatenated trials, in one fixed order.
  std::map<std::string, Samples> pools;
  std::map<std::string, std::vector<std::size_t>> rows_of_class;
  for (const CaseKey& k : order) {
    const Samples& sm = samples.at(k);
    const double oracle_t80 = summarize(sm.t80.at("oracle")).mean;
    // The goal's t80 reference: the causal oracle (A47), the oracle itself
    // wherever no voltage sensor bias separates the two (bit for bit).
    const double causal_t80 = summarize(sm.t80.at("oracle_causal")).mean;
    const std::vector<double>& rec_ov = sm.ov.at(kRecommendedMethod);
    const std::vector<double>& rec_t80 = sm.t80.at(kRecommendedMethod);
    for (const auto& m : robustness_methods()) {
      const std::vector<double>& ov = sm.ov.at(m);
      const std::vector<double>& t80 = sm.t80.at(m);
      RobustnessRow row;
      row.cell = k.cell;
      row.scenario = k.scenario;
      row.mismatch = k.mismatch;
      row.method = m;
      row.trials = ov.size();
      row.mean_ov_mV = summarize(ov).mean;
      row.p95_ov_mV = p95(ov);
      row.t80_s = summarize(t80).mean;
      row.t80_over_oracle = row.t80_s / oracle_t80;
      row.t80_over_causal_oracle = row.t80_s / causal_t80;
      row.goal_met = meets(row.p95_ov_mV, row.t80_over_causal_oracle, allowance.at(k.mismatch));
      if (m == kRecommendedMethod) {
        row.ov_diff_vs_recommended_mV = row.t80_diff_vs_recommended_s = std::nan("");
        row.ov_p_vs_recommended = row.t80_p_vs_recommended = std::nan("");
      } else {
        const PairedTest a = paired_t_test(ov, rec_ov), b = paired_t_test(t80, rec_t80);
        row.ov_diff_vs_recommended_mV = a.mean_diff;
        row.ov_p_vs_recommended = a.p;
        row.t80_diff_vs_recommended_s = b.mean_diff;
        row.t80_p_vs_recommended = b.p;
      }
      rows_of_class[k.mismatch].push_back(out.rows.size());
      out.rows.push_back(row);
      Samples& pool = pools[k.mismatch];
      pool.runaway[m] += sm.runaway.count(m) ? sm.runaway.at(m) : 0;
      pool.ov[m].insert(pool.ov[m].end(), ov.begin(), ov.end());
      // t80 pooled as the ratio to the row's oracle mean (comparable across cells and scenarios).
      for (double t : t80) pool.t80[m].push_back(t / oracle_t80);
    }
  }
  for (const auto& c : mismatch_classes()) {
    if (!pools.count(c.id)) continue;
    const Samples& pool = pools.at(c.id);
    std::map<std::string, const RobustnessClassRow*> by;
    const std::size_t first = out.classes.size();
    for (const auto& m : robustness_methods()) {
      RobustnessClassRow cr;
      cr.mismatch = c.id;
      cr.method = m;
      for (std::size_t idx : rows_of_class.at(c.id)) {
        const RobustnessRow& r = out.rows[idx];
        if (r.method != m) continue;
        ++cr.rows;
        cr.rows_goal_met += r.goal_met ? 1 : 0;
        cr.worst_p95_ov_mV = std::max(cr.worst_p95_ov_mV, r.p95_ov_mV);
        cr.worst_t80_over_oracle = std::max(cr.worst_t80_over_oracle, r.t80_over_oracle);
      }
      cr.runaway_charges = pool.runaway.count(m) ? pool.runaway.at(m) : 0;
      cr.mean_ov_mV = summarize(pool.ov.at(m)).mean;
      cr.p95_ov_mV = p95(pool.ov.at(m));
      cr.mean_t80_over_oracle = summarize(pool.t80.at(m)).mean;
      cr.ov_vs_recommended = paired_t_test(pool.ov.at(m), pool.ov.at(kRecommendedMethod));
      cr.t80_vs_recommended = paired_t_test(pool.t80.at(m), pool.t80.at(kRecommendedMethod));
      out.classes.push_back(cr);
    }
    for (std::size_t k = first; k < out.classes.size(); ++k) by[out.classes[k].method] = &out.classes[k];
    out.verdicts.push_back(class_verdict(c.id, by));
  }
  return out;
}

}  // namespace krbms
