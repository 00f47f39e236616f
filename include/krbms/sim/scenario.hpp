// Charging scenarios (spec §4) as data, and the controller's believed model.
#pragma once
#include <string>
#include <vector>

#include "krbms/control/controller.hpp"
#include "krbms/sim/cell.hpp"
#include "krbms/sim/plant.hpp"
#include "krbms/sim/sensors.hpp"

namespace krbms {

/// Where the controller's believed ECM copy is taken (spec §4, OPEN A10).
enum class BeliefReference {
  kFreshReference,  ///< fresh cell at T_ref: blind to Arrhenius and ageing (default)
  kTrueCondition,   ///< at the scenario's SOH and ambient temperature
  kAgedReference,   ///< at the scenario's SOH but at T_ref: knows the ageing, blind to Arrhenius
};

/// When a charge ends (OPEN A11; the candidates are compared in docs/assumptions.md).
/// Every rule ends the charge at horizon_s at the latest.
enum class StopRule {
  /// At the first step whose true SOC is >= stop_soc and whose true terminal
  /// voltage is at or below V_target or applied current below
  /// stop_current_c_rate: a charge above V_target at 80 % goes on, past its
  /// peak, until its voltage falls back to V_target or its current tapers.
  kSoc,
  kSocHard,  ///< at the first step whose true SOC is >= stop_soc, whatever the voltage
  kHorizon,  ///< at horizon_s: a fixed window, the same for every method
  kTaper,    ///< at the first step, once the true SOC is >= 0.5, whose applied current is < stop_current_c_rate
};

/// The defaults are the paper's protocol (the "paper" set, A11: SOC 0.1,
/// every controller but CC-CV up to 1.5 C, to 80 % true SOC, a 4 h cap), in
/// this one place: the built-in paper set is the spec's table of ambient,
/// SOH, mismatch and CC target on them (src/sim/scenario.cpp), and a
/// scenario file without `base` starts from them.
struct Scenario {
  std::string id;                   ///< e.g. "S5"
  std::string name;                 ///< e.g. "aged"
  double t_amb_c = 25.0;            ///< ambient temperature
  double soh = 1.0;                 ///< true state of health of the plant
  double mismatch = 0.15;           ///< believed resistances = true reference x (1 - mismatch)
  double c_rate = 1.0;              ///< CC-CV's CC target in C
  double i_max_c_rate = 1.5;        ///< current ceiling of every other controller in C (paper-results.md)
  double soc0 = 0.1;                ///< initial SOC, cell at rest at ambient (paper-results.md)
  StopRule stop = StopRule::kSoc;   ///< OPEN A11: when the charge ends
  double stop_soc = 0.8;            ///< StopRule::kSoc: the true SOC that ends the charge
  double stop_current_c_rate = 0.05;  ///< StopRule::kTaper: the current that ends the charge [C]
  double horizon_s = 14400.0;       ///< longest charge (every rule ends here at the latest)
  double dt_s = paper::kDt_s;
  double noise_scale = 1.0;         ///< multiplies every sensor sigma
  double r0_drift_frac = 0.0;       ///< plant R_int ramps to (1 + x) over the horizon
  // What the BMS gets wrong beyond the resistances (issue 17, docs/assumptions.md A41).
  double ocv_offset_v = 0.0;        ///< believed OCV = true OCV + this at every SOC [V]
  double ocv_tilt_v = 0.0;          ///< believed OCV error rises by this from SOC 0.1 to 0.9, zero at 0.5 [V]
  double capacity_belief_frac = 0.0;  ///< believed capacity = reference x (1 + x)
  double soc_bias = 0.0;            ///< added to every SOC reading (a biased SOC estimate)
  double temp_bias_c = 0.0;         ///< added to every temperature reading [degC]
  // Sensor and actuator errors (issue 27; A47): every one 0 leaves a charge bit-identical.
  double v_sensor_bias_v = 0.0;     ///< added to every voltage reading [V]
  /// The current sensor reads (1 + gain) I + bias; the charger regulates on
  /// it (the true current is what makes the reading equal the command) and
  /// the BMS's SOC estimate counts it (its reading drifts by the counted error).
  double i_sensor_bias_a = 0.0;     ///< [A]
  double i_sensor_gain_frac = 0.0;
  double actuator_gain_frac = 0.0;  ///< the charger delivers (1 + this) x the command (read by an exact sensor)
  /// The BMS is configured with the actual sensor noise level (the sensor
  /// sigmas of ekf and kdo scale with noise_scale); false: with the nominal one.
  bool noise_known = true;
  /// Run a SOH outside the cell's measured range [soh_min, max(soh_max, 1)]
  /// (its resistance growth extrapolated, A2); false: such a SOH is refused
  /// (validate_pair, docs/assumptions.md A43). Beside noise_known: no padding.
  bool soh_extrapolate = false;
  /// Believe the literature parameters of this built-in cell instead of the
  /// plant's own (empty: the plant's); mismatch, capacity_belief_frac and the
  /// OCV errors apply on top.
  std::string belief_cell;
  BeliefReference belief = BeliefReference::kFreshReference;
  bool c_rate_on_fresh_capacity = true;  ///< OPEN A10: 1 C = Q_fresh (nameplate) [A]
};

/// The built-in scenario sets (docs/assumptions.md A11): "paper", the
/// protocol the paper's published numbers pin down (the default), and
/// "fixed-window", krbms's protocol before it (SOC 0.2, every controller's
/// ceiling = the CC target, a fixed 2 h / 3 h / 2 h window), kept so earlier
/// results can be regenerated.
inline constexpr const char* kPaperScenarioSet = "paper";
inline constexpr const char* kFixedWindowScenarioSet = "fixed-window";
const std::vector<std::string>& scenario_set_names();
/// S1, S3, S5 of a set in the paper's order; throws UsageError naming the
/// known sets when `set` is unknown.
const std::vector<Scenario>& builtin_scenarios(const std::string& set = kPaperScenarioSet);
/// Throws UsageError listing the known ids (or sets) when unknown.
Scenario builtin_scenario(const std::string& id, const std::string& set = kPaperScenarioSet);

/// The current the cell gets for a command (A47): the charger regulates its
/// current sensor's reading (1 + g) I + b onto (1 + a) x the command, so
/// I = ((1 + a) I_cmd - b) / (1 + g), never below 0 A (a charger does not
/// discharge). All three 0: the command itself, bit for bit.
inline double applied_current(double command_a, const Scenario& sc) {
  if (sc.actuator_gain_frac == 0.0 && sc.i_sensor_bias_a == 0.0 && sc.i_sensor_gain_frac == 0.0) return command_a;
  const double i = ((1.0 + sc.actuator_gain_frac) * command_a - sc.i_sensor_bias_a) / (1.0 + sc.i_sensor_gain_frac);
  return i > 0.0 ? i : 0.0;
}

/// Every field equal (exact floating-point equality; NaN is never equal).
bool identical(const Scenario& a, const Scenario& b);

/// Throws InputError naming the field and value for an impossible scenario.
void validate(const Scenario& s, const std::string& where = "scenario");

/// The length of a charge that holds the ceiling from soc0 to stop_soc on the
/// nameplate capacity, (stop_soc - soc0) x 3600 s / i_max_c_rate, for stop =
/// soc (capped at the horizon); the horizon for the other rules. The time
/// scale of events within a charge: the R_int drift ramp (A19) and the fault
/// onsets of the campaign (A34).
double nominal_charge_s(const Scenario& s);
PlantConditions plant_conditions(const Scenario& s);
/// 1 C of this scenario [A]: Q_fresh, or the aged capacity (c_rate_base).
double one_c_a(const CellParams& cell, const Scenario& s);
/// CC-CV's CC target [A] (c_rate x 1 C).
double cc_target_a(const CellParams& cell, const Scenario& s);
/// The current ceiling of every other controller [A] (i_max_c_rate x 1 C).
double ceiling_current_a(const CellParams& cell, const Scenario& s);
/// The controller's (mismatched) ECM for this cell and scenario.
EcmModel<double> believed_model(const CellParams& cell, const Scenario& s);
/// The charger's context of a controller: its I_max is the CC target when
/// `cc_target` (CC-CV), the ceiling otherwise; method_charge_context
/// (sim/methods.hpp) picks by method name.
ChargeContext<double> charge_context(const CellParams& cell, const Scenario& s, bool cc_target = false);
SensorNoise sensor_noise(const Scenario& s);

}  // namespace krbms
