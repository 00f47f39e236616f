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
};

struct Scenario {
  std::string id;                   ///< e.g. "S5"
  std::string name;                 ///< e.g. "aged"
  double t_amb_c = 25.0;            ///< ambient temperature
  double soh = 1.0;                 ///< true state of health of the plant
  double mismatch = 0.15;           ///< believed resistances = true reference x (1 - mismatch)
  double c_rate = 1.0;              ///< CC target (and I_max) in C
  double soc0 = 0.2;                ///< OPEN A11: initial SOC, cell at rest at ambient
  double horizon_s = 10800.0;       ///< OPEN A11: fixed 3 h window, the same for every method
  double dt_s = paper::kDt_s;
  double noise_scale = 1.0;         ///< multiplies every sensor sigma
  double r0_drift_frac = 0.0;       ///< plant R_int ramps to (1 + x) over the horizon
  BeliefReference belief = BeliefReference::kFreshReference;
  bool c_rate_on_fresh_capacity = true;  ///< OPEN A10: 1 C = Q_fresh (nameplate) [A]
};

/// S1, S3, S5 in the paper's order.
const std::vector<Scenario>& builtin_scenarios();
/// Throws UsageError listing the known ids when unknown.
Scenario builtin_scenario(const std::string& id);

/// Every field equal (exact floating-point equality; NaN is never equal).
bool identical(const Scenario& a, const Scenario& b);

/// Throws InputError naming the field and value for an impossible scenario.
void validate(const Scenario& s, const std::string& where = "scenario");

PlantConditions plant_conditions(const Scenario& s);
/// The CC target = I_max [A].
double charge_current_a(const CellParams& cell, const Scenario& s);
/// The controller's (mismatched) ECM for this cell and scenario.
EcmModel<double> believed_model(const CellParams& cell, const Scenario& s);
ChargeContext<double> charge_context(const CellParams& cell, const Scenario& s);
SensorNoise sensor_noise(const Scenario& s);

}  // namespace krbms
