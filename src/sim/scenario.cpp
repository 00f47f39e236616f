#include "krbms/sim/scenario.hpp"

#include "krbms/sim/error.hpp"
#include "krbms/sim/validate.hpp"

namespace krbms {

const std::vector<Scenario>& builtin_scenarios() {
  // Spec §4 table: ambient, SOH, mismatch, CC target.
  static const std::vector<Scenario> all = [] {
    std::vector<Scenario> v(3);
    v[0].id = "S1"; v[0].name = "standard";   v[0].t_amb_c = 25.0; v[0].soh = 1.00; v[0].mismatch = 0.15; v[0].c_rate = 1.0;
    v[1].id = "S3"; v[1].name = "cold start"; v[1].t_amb_c = 5.0;  v[1].soh = 1.00; v[1].mismatch = 0.25; v[1].c_rate = 0.5;
    v[2].id = "S5"; v[2].name = "aged";       v[2].t_amb_c = 25.0; v[2].soh = 0.80; v[2].mismatch = 0.35; v[2].c_rate = 1.0;
    // OPEN A11: a fixed window per scenario, the same for every method: 2 h at
    // 1 C, 3 h at 0.5 C (K-R at 0.5 C - 0.5 A needs about 2.4 h to 80 %).
    v[0].horizon_s = 7200.0;
    v[1].horizon_s = 10800.0;
    v[2].horizon_s = 7200.0;
    return v;
  }();
  return all;
}

Scenario builtin_scenario(const std::string& id) {
  std::string known;
  for (const auto& s : builtin_scenarios()) {
    if (s.id == id) return s;
    known += (known.empty() ? "" : ", ") + s.id;
  }
  throw UsageError("unknown scenario '" + id + "' (built-in scenarios: " + known + ")");
}

void validate(const Scenario& s, const std::string& where) {
  require_range(where, "t_amb_c", s.t_amb_c, -40.0, 80.0);
  require_range(where, "soh", s.soh, 0.0, 1.2, true);
  require_range(where, "mismatch", s.mismatch, -1.0, 1.0, true);  // believed R = R (1 - m) > 0
  if (!(s.mismatch < 1.0)) fail_field(where, "mismatch", s.mismatch, "must be < 1 (believed resistance > 0)");
  require_range(where, "c_rate", s.c_rate, 0.0, 10.0, true);
  require_range(where, "soc0", s.soc0, 0.0, 1.0);
  require_range(where, "dt_s", s.dt_s, 0.0, 60.0, true);
  require_range(where, "horizon_s", s.horizon_s, 0.0, 30.0 * 86400.0, true);
  if (s.horizon_s < s.dt_s) fail_field(where, "horizon_s", s.horizon_s, "must be at least one step (dt_s)");
  require_range(where, "noise_scale", s.noise_scale, 0.0, 100.0);
  require_range(where, "r0_drift_frac", s.r0_drift_frac, -0.5, 5.0);
}

PlantConditions plant_conditions(const Scenario& s) {
  PlantConditions c;
  c.soh = s.soh;
  c.t_amb_c = s.t_amb_c;
  c.r0_drift_frac = s.r0_drift_frac;
  c.r0_drift_ramp_s = s.horizon_s;
  return c;
}

double charge_current_a(const CellParams& cell, const Scenario& s) {
  return s.c_rate * cell.q_fresh_ah * (s.c_rate_on_fresh_capacity ? 1.0 : s.soh);
}

EcmModel<double> believed_model(const CellParams& cell, const Scenario& s) {
  double r0 = cell.r0_ohm, r1 = cell.r1_ohm, r2 = cell.r2_ohm, q = cell.q_fresh_ah;
  if (s.belief == BeliefReference::kTrueCondition) {
    const TheveninPlant plant(cell, plant_conditions(s));
    const Resistances r = plant.resistances(s.t_amb_c + phys::kCelsiusToKelvin, 0.0);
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
  m.q_ah = q;
  if (!m.ocv.assign(cell.ocv.soc.data(), cell.ocv.v_volt.data(), static_cast<int>(cell.ocv.soc.size())))
    throw InputError("cell " + cell.name + ": ocv table cannot be loaded into the controller (2..64 increasing points)");
  return m;
}

ChargeContext<double> charge_context(const CellParams& cell, const Scenario& s) {
  ChargeContext<double> c;
  c.v_target_volt = paper::kVTarget_v;
  c.i_max_amp = charge_current_a(cell, s);
  c.dt_s = s.dt_s;
  c.soh_est = s.soh;
  return c;
}

SensorNoise sensor_noise(const Scenario& s) {
  SensorNoise n;
  n.scale = s.noise_scale;
  return n;
}

bool identical(const Scenario& a, const Scenario& b) {
#if defined(__x86_64__) && defined(__GLIBCXX__)
  static_assert(sizeof(Scenario) == 144, "Scenario changed: update identical()");  // the guard for new fields
#endif
  return a.id == b.id && a.name == b.name && a.t_amb_c == b.t_amb_c && a.soh == b.soh && a.mismatch == b.mismatch &&
         a.c_rate == b.c_rate && a.soc0 == b.soc0 && a.horizon_s == b.horizon_s && a.dt_s == b.dt_s &&
         a.noise_scale == b.noise_scale && a.r0_drift_frac == b.r0_drift_frac && a.belief == b.belief &&
         a.c_rate_on_fresh_capacity == b.c_rate_on_fresh_capacity;
}

}  // namespace krbms
