// The method registry: command-line names -> configured controllers, over the
// one method table of control/method_table.hpp.
#pragma once
#include <string>
#include <vector>

#include "krbms/control/controller.hpp"
#include "krbms/control/method_table.hpp"
#include "krbms/sim/scenario.hpp"

namespace krbms {

struct MethodInfo {
  std::string name;         ///< command-line name
  std::string label;        ///< as the paper writes it
  std::string description;
  bool needs_plant = false;  ///< the oracle: built by simulate(), not by make_controller
  bool in_core = true;       ///< also in the firmware core's C API (krbms_core.h)
  const MethodSpec* spec = nullptr;  ///< its row of the method table (control/method_table.hpp)
};

/// All methods in table order (kMethodTable).
const std::vector<MethodInfo>& methods();
/// The paper's main-grid methods: cccv, mpc, konly, kr.
const std::vector<std::string>& main_grid_methods();
/// Throws UsageError listing the known names when `name` is unknown.
const MethodInfo& method_info(const std::string& name);

/// CC-CV charges at the scenario's CC target; every other method may use up
/// to its current ceiling (Scenario::i_max_c_rate; paper-results.md).
bool uses_cc_target(const std::string& method);
/// charge_context(cell, s, uses_cc_target(method)).
ChargeContext<double> method_charge_context(const CellParams& cell, const Scenario& s, const std::string& method);

/// Method parameters that experiments may override (MPC tuning, ablations):
/// every method's configuration (control/method_table.hpp) and the offline
/// weights of kr_frozen.
template <class S>
struct MethodParams : MethodConfigs<S> {
  /// kr_frozen: the 16 reservoir read-out weights fitted offline (cross-cell).
  std::vector<double> frozen_w2;
};

/// The parameters with the sensor model the BMS is configured with: when the
/// scenario's noise_known (A41), the ekf and kdo sensor sigmas are multiplied
/// by max(1, noise_scale) -- a BMS designer knows the sensors are noisier
/// than nominal, and never configures a sigma below the datasheet's.
MethodParams<double> bms_sensor_params(const MethodParams<double>& p, const Scenario& s);

/// Every parameter equal (exact floating-point equality; NaN is never equal),
/// and no K-R sample hook on either (a run with a hook has a side effect).
bool identical(const MethodParams<double>& a, const MethodParams<double>& b);

/// The same parameters in another scalar type (the K-R sample hook is not
/// carried over: its signature depends on the scalar). Produced from the
/// schema (include/krbms/sim/schema.hpp); instantiated for float and double.
template <class To>
MethodParams<To> convert_params(const MethodParams<double>& p);
extern template MethodParams<float> convert_params<float>(const MethodParams<double>&);
extern template MethodParams<double> convert_params<double>(const MethodParams<double>&);

std::string to_string(ConfigStatus s);

}  // namespace krbms
