#include "krbms/sim/plant.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "krbms/base/lut.hpp"
#include "krbms/base/rc.hpp"
#include "krbms/sim/error.hpp"
#include "krbms/sim/schema.hpp"
#include "krbms/sim/text.hpp"
#include "krbms/sim/validate.hpp"

namespace krbms {

namespace {
/// Reference SOH at which the spec states the resistance growth (spec §2).
constexpr double kAgeingReferenceSoh = 0.80;
}  // namespace

/// OPEN (spec §2): shape of resistance growth with SOH. We take it linear in
/// (1 - SOH) through the paper's point at SOH 0.8 and extrapolate the same
/// line below 0.8 and above 1.0 (docs/assumptions.md, A2).
double ageing_factor(double growth_at_soh80, double soh) {
  return 1.0 + growth_at_soh80 * (1.0 - soh) / (1.0 - kAgeingReferenceSoh);
}

namespace {

/// InputError "<where>: <field> = <v>: must be in ..." when v is outside the
/// range of the scenario field `field` (a condition comes from it).
void check_scenario_range(const std::string& where, const char* field, double v) {
  for (const schema::FieldInfo& f : schema::fields<Scenario>())
    if (f.name == field) return schema::check_value(where, f, v);
  throw std::logic_error(std::string("plant: no scenario field ") + field);
}
}  // namespace

TheveninPlant::TheveninPlant(const CellParams& cell, const PlantConditions& cond) : cell_(cell), cond_(cond) {
  validate(cell_, cell_.name.empty() ? "cell" : "cell " + clip_input(cell_.name));
  const std::string where = "conditions";
  // The ranges of the scenario fields of the same names (include/krbms/sim/schema.hpp).
  check_scenario_range(where, "soh", cond_.soh);
  check_scenario_range(where, "t_amb_c", cond_.t_amb_c);
  check_scenario_range(where, "r0_drift_frac", cond_.r0_drift_frac);
  require_positive(where, "r0_drift_ramp_s", cond_.r0_drift_ramp_s);
  capacity_ah_ = cell_.q_fresh_ah * cond_.soh;
  r0_age_ = ageing_factor(cell_.r0_growth_at_soh80, cond_.soh);
  rrc_age_ = ageing_factor(cell_.rrc_growth_at_soh80, cond_.soh);
  if (!(r0_age_ > 0.0)) fail_field(where, "soh", cond_.soh, "gives a non-positive R0 ageing factor for this cell");
  if (!(rrc_age_ > 0.0)) fail_field(where, "soh", cond_.soh, "gives a non-positive R1/R2 ageing factor for this cell");
  ocv_inv_spacing_ = even_inv_spacing(cell_.ocv.soc.data(), static_cast<int>(cell_.ocv.soc.size()));
  ea_over_r_k_ = cell_.ea_j_per_mol / phys::kGasConstant_j_per_mol_k;
  inv_t_ref_per_k_ = 1.0 / cell_.t_ref_k;
  has_rsoc_ = cell_.has_soc_resistances();
  has_hyst_ = cell_.has_hysteresis();
  has_diff_ = cell_.has_diffusion();
}

void TheveninPlant::apply_soc_factors(Resistances& r, double soc) const {
  const std::vector<double>& s = cell_.rsoc_soc;
  const std::size_t n = s.size();
  // Linear between the points, the end values beyond them (and for NaN: the state check stops the run).
  std::size_t lo = 0;
  double w = 0.0;
  if (soc >= s.back()) {
    lo = n - 2, w = 1.0;
  } else if (soc > s.front()) {
    lo = static_cast<std::size_t>(std::upper_bound(s.begin(), s.end(), soc) - s.begin()) - 1;
    w = (soc - s[lo]) / (s[lo + 1] - s[lo]);
  }
  auto f = [&](const std::vector<double>& t) { return t[lo] + w * (t[lo + 1] - t[lo]); };
  r.r0_ohm *= f(cell_.rsoc_r0_factor);
  r.r1_ohm *= f(cell_.rsoc_r1_factor);
  r.r2_ohm *= f(cell_.rsoc_r2_factor);
}

void TheveninPlant::fail_unphysical(const PlantState& x, const std::string& who) {
  const std::string at = who + ": the plant left its physical range at t = " + format_value(x.time_s) + " s: ";
  const std::string why = "; the run stops (the bounds are in include/krbms/sim/limits.hpp)";
  const double temp_c = x.temp_k - phys::kCelsiusToKelvin;
  if (!(x.soc <= limits::kMaxPlantSoc))  // NaN included
    throw InputError(at + "SOC = " + format_value(x.soc) + ", above " + format_value(limits::kMaxPlantSoc) +
                     " (charged past full by more than an overcharge abuse test, which ends at 250 % SOC; the "
                     "OCV table ends at SOC 1): the charge went on far past full" + why);
  if (!(x.soc >= limits::kMinPlantSoc))
    throw InputError(at + "SOC = " + format_value(x.soc) + ", below " + format_value(limits::kMinPlantSoc) +
                     " (discharged by more than a whole capacity past empty, more than a forced-discharge abuse "
                     "test): the discharge went on far past empty" + why);
  if (!(temp_c <= limits::kMaxPlantTempC && temp_c >= limits::kMinPlantTempC))
    throw InputError(at + "temperature = " + format_value(temp_c) + " degC, outside [" +
                     format_value(limits::kMinPlantTempC) + ", " + format_value(limits::kMaxPlantTempC) +
                     "] degC (above 150 degC a Li-ion cell is in thermal runaway, which the lumped thermal model "
                     "does not have): the heat I^2 R of this current and resistance is more than the cell survives" +
                     why);
  if (!fm::isfinite(x.v1_volt + x.v2_volt))
    throw InputError(at + "the RC voltages are not finite (V1 = " + format_value(x.v1_volt) + " V, V2 = " +
                     format_value(x.v2_volt) + " V)" + why);
  throw InputError(at + "the surface SOC of the solid diffusion = " + format_value(x.soc + x.diff_offset) +
                   " (SOC " + format_value(x.soc) + " + the modes' " + format_value(x.diff_offset) + "), outside [" +
                   format_value(limits::kMinPlantSoc) + ", " + format_value(limits::kMaxPlantSoc) +
                   "]: the particle's surface would be emptied or filled far past its mean (diff_tau_s x diff_gain "
                   "too large for this current)" + why);
}

PlantState TheveninPlant::initial_state(double soc) const {
  require_range("initial state", "soc", soc, 0.0, 1.0);
  PlantState x;
  x.soc = soc;
  x.temp_k = cond_.t_amb_c + phys::kCelsiusToKelvin;
  return x;
}

double TheveninPlant::terminal_voltage(const PlantState& x, double i) const {
  return terminal_voltage(x, i, resistances(x));
}

double TheveninPlant::thermal_decay(double dt) const {
  return std::exp(-dt * cell_.ha_w_per_k / cell_.heat_capacity_j_per_k());
}

void TheveninPlant::step(PlantState& x, double i, double dt) const {
  step(x, i, dt, resistances(x), thermal_decay(dt));
}

void TheveninPlant::step(PlantState& x, double i, double dt, const Resistances& r, double a_th) const {
  step(x, i, dt, r, a_th, rc_decays(r, dt));
}

}  // namespace krbms
