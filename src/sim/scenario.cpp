#include "krbms/sim/scenario.hpp"

#include <algorithm>

#include "krbms/sim/builtin_cells.hpp"
#include "krbms/sim/error.hpp"
#include "krbms/sim/limits.hpp"
#include "krbms/sim/validate.hpp"
#include "krbms/sim/schema.hpp"

namespace krbms {

namespace {

// Spec §4 table: ambient, SOH, mismatch, CC target.
std::vector<Scenario> spec_scenarios() {
  std::vector<Scenario> v(3);
  v[0].id = "S1"; v[0].name = "standard";   v[0].t_amb_c = 25.0; v[0].soh = 1.00; v[0].mismatch = 0.15; v[0].c_rate = 1.0;
  v[1].id = "S3"; v[1].name = "cold start"; v[1].t_amb_c = 5.0;  v[1].soh = 1.00; v[1].mismatch = 0.25; v[1].c_rate = 0.5;
  v[2].id = "S5"; v[2].name = "aged";       v[2].t_amb_c = 25.0; v[2].soh = 0.80; v[2].mismatch = 0.35; v[2].c_rate = 1.0;
  return v;
}

// The paper's protocol, as its Table 3 pins it down (../shared/spec/paper-results.md):
// SOC 0.1, CC-CV at the CC target, every other controller up to 1.5 C on
// Q_fresh; OPEN A11: the charge ends at 80 % true SOC (docs/assumptions.md
// compares this reading with the others), with a 4 h cap no charge reaches.
// These are Scenario's defaults (include/krbms/sim/scenario.hpp), written
// there alone: the paper set is the spec's table on them.
std::vector<Scenario> paper_set() { return spec_scenarios(); }

// krbms's protocol before the paper's was pinned down: SOC 0.2, every
// controller's ceiling = the CC target, a fixed window per scenario, the same
// for every method -- 2 h at 1 C, 3 h at 0.5 C.
std::vector<Scenario> fixed_window_set() {
  std::vector<Scenario> v = spec_scenarios();
  for (auto& s : v) {
    s.i_max_c_rate = s.c_rate;
    s.soc0 = 0.2;
    s.stop = StopRule::kHorizon;
  }
  v[0].horizon_s = 7200.0;
  v[1].horizon_s = 10800.0;
  v[2].horizon_s = 7200.0;
  return v;
}

}  // namespace

const std::vector<std::string>& scenario_set_names() {
  static const std::vector<std::string> names = {kPaperScenarioSet, kFixedWindowScenarioSet};
  return names;
}

const std::vector<Scenario>& builtin_scenarios(const std::string& set) {
  static const std::vector<Scenario> paper = paper_set();
  static const std::vector<Scenario> fixed = fixed_window_set();
  if (set == kPaperScenarioSet) return paper;
  if (set == kFixedWindowScenarioSet) return fixed;
  throw UsageError("unknown scenario set " + quote_input(set) + " (built-in sets: " + std::string(kPaperScenarioSet) + ", " +
                   kFixedWindowScenarioSet + ")");
}

Scenario builtin_scenario(const std::string& id, const std::string& set) {
  std::string known;
  for (const auto& s : builtin_scenarios(set)) {
    if (s.id == id) return s;
    known += (known.empty() ? "" : ", ") + s.id;
  }
  throw UsageError("unknown scenario " + quote_input(id) + " (built-in scenarios: " + known + ")");
}

void validate(const Scenario& s, const std::string& where) {
  // The ranges are the schema's (include/krbms/sim/schema.hpp); the two rules
  // that tie a field to another value follow the field they name.
  const auto& f = schema::fields<Scenario>();
  const std::vector<schema::Value> v = schema::values(s);
  for (std::size_t k = 0; k < f.size(); ++k) {
    schema::check_value(where, f[k], v[k]);
    if (f[k].name == "mismatch" && !(s.mismatch < 1.0))
      fail_field(where, "mismatch", s.mismatch, "must be < 1 (believed resistance > 0)");
    if (f[k].name == "dt_s" && s.horizon_s < s.dt_s)
      fail_field(where, "horizon_s", s.horizon_s, "must be at least one step (dt_s)");
  }
  require_printable(where, "id", s.id);
  require_printable(where, "name", s.name);
  require_printable(where, "belief_cell", s.belief_cell);
  if (!s.belief_cell.empty()) {
    const auto& names = builtin_cell_names();
    if (s.belief_cell != "RW26" && std::find(names.begin(), names.end(), s.belief_cell) == names.end()) {
      std::string known;
      for (const auto& n : names) known += n + ", ";
      throw InputError(where + ": belief_cell = " + quote_input(s.belief_cell) + ": not a built-in cell (" + known +
                       "RW26, or empty for the plant's own)");
    }
  }
  // Bounded before any work (issue 19): horizon_s / dt_s steps a charge.
  if (limits::steps_of(s.horizon_s, s.dt_s) > limits::kMaxStepsPerCharge)
    fail_field(where, "dt_s", s.dt_s,
               "horizon_s / dt_s = " + format_value(s.horizon_s / s.dt_s) + " steps a charge, more than the limit of " +
                   std::to_string(limits::kMaxStepsPerCharge) + " (include/krbms/sim/limits.hpp)");
}

double nominal_charge_s(const Scenario& s) {
  if (s.stop != StopRule::kSoc && s.stop != StopRule::kSocHard) return s.horizon_s;
  const double t = std::max(s.stop_soc - s.soc0, 0.0) * phys::kSecondsPerHour / s.i_max_c_rate;
  return t > 0.0 ? std::min(t, s.horizon_s) : s.horizon_s;
}

PlantConditions plant_conditions(const Scenario& s) {
  PlantConditions c;
  c.soh = s.soh;
  c.t_amb_c = s.t_amb_c;
  c.r0_drift_frac = s.r0_drift_frac;
  c.r0_drift_ramp_s = nominal_charge_s(s);
  return c;
}

double one_c_a(const CellParams& cell, const Scenario& s) {
  return cell.q_fresh_ah * (s.c_rate_on_fresh_capacity ? 1.0 : s.soh);
}

double cc_target_a(const CellParams& cell, const Scenario& s) { return s.c_rate * one_c_a(cell, s); }

double ceiling_current_a(const CellParams& cell, const Scenario& s) { return s.i_max_c_rate * one_c_a(cell, s); }

EcmModel<double> believed_model(const CellParams& plant_cell, const Scenario& s) {
  // issue 17: a BMS that knows only a literature cell believes its parameters.
  const CellParams cell = s.belief_cell.empty() ? plant_cell : builtin_cell(s.belief_cell, kLiteratureCellSet);
  double r0 = cell.r0_ohm, r1 = cell.r1_ohm, r2 = cell.r2_ohm, q = cell.q_fresh_ah;
  if (s.belief != BeliefReference::kFreshReference) {
    // kAgedReference: the BMS knows the cell's SOH (capacity and resistance
    // growth) but not the temperature: its resistances are the aged ones at T_ref.
    const TheveninPlant plant(cell, plant_conditions(s));
    const double t_k = s.belief == BeliefReference::kTrueCondition ? s.t_amb_c + phys::kCelsiusToKelvin : cell.t_ref_k;
    const Resistances r = plant.resistances(t_k, 0.0, s.soc0);
    r0 = r.r0_ohm;
    r1 = r.r1_ohm;
    r2 = r.r2_ohm;
    q = plant.capacity_ah();
  }
  EcmModel<double> m;
  const double under = 1.0 - s.mismatch;  // spec §4: all resistances under-estimated
  m.r0_ohm = r0 * under;
  m.r1_ohm = r1 * under;
  m.r2_ohm = r2 * under;
  m.c1_farad = cell.c1_farad;
  m.c2_farad = cell.c2_farad;
  m.q_ah = q * (1.0 + s.capacity_belief_frac);
  // A41: believed OCV = OCV + offset + tilt (SOC - 0.5) / 0.8 -- the tilt's
  // error is -tilt/2 at SOC 0.1 and +tilt/2 at 0.9.
  std::vector<double> ocv_v = cell.ocv.v_volt;
  for (std::size_t k = 0; k < ocv_v.size(); ++k)
    ocv_v[k] += s.ocv_offset_v + s.ocv_tilt_v * (cell.ocv.soc[k] - 0.5) / 0.8;
  if (!m.ocv.assign(cell.ocv.soc.data(), ocv_v.data(), static_cast<int>(cell.ocv.soc.size())))
    throw InputError("cell " + clip_input(cell.name) + ": ocv table cannot be loaded into the controller (2..64 increasing points)");
  return m;
}

ChargeContext<double> charge_context(const CellParams& cell, const Scenario& s, bool cc_target) {
  ChargeContext<double> c;
  c.v_target_volt = paper::kVTarget_v;
  c.i_max_amp = cc_target ? cc_target_a(cell, s) : ceiling_current_a(cell, s);
  c.dt_s = s.dt_s;
  c.soh_est = s.soh;
  return c;
}

SensorNoise sensor_noise(const Scenario& s) {
  SensorNoise n;
  n.scale = s.noise_scale;
  return n;
}

bool identical(const Scenario& a, const Scenario& b) { return schema::equal(a, b); }

}  // namespace krbms
