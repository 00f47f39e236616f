#include "krbms/sim/scenario.hpp"

#include "krbms/sim/error.hpp"
#include "krbms/sim/limits.hpp"
#include "krbms/sim/validate.hpp"
#include "krbms/sim/schema.hpp"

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
  // Bounded before any work (issue 19): horizon_s / dt_s steps a charge.
  if (limits::steps_of(s.horizon_s, s.dt_s) > limits::kMaxStepsPerCharge)
    fail_field(where, "dt_s", s.dt_s,
               "horizon_s / dt_s = " + format_value(s.horizon_s / s.dt_s) + " steps a charge, more than the limit of " +
                   std::to_string(limits::kMaxStepsPerCharge) + " (include/krbms/sim/limits.hpp)");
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

bool identical(const Scenario& a, const Scenario& b) { return schema::equal(a, b); }

}  // namespace krbms
