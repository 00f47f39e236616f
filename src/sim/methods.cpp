#include "krbms/sim/methods.hpp"

#include "krbms/sim/error.hpp"
#include "krbms/sim/text.hpp"
#include "krbms/sim/schema.hpp"
#include <string>

namespace krbms {

const std::vector<MethodInfo>& methods() {
  static const std::vector<MethodInfo> all = [] {
    std::vector<MethodInfo> v;
    for (const MethodSpec& m : kMethodTable)
      v.push_back({m.name, m.label, m.description, m.kind == ControllerKind::kOracle, m.c_method != kNoCMethod, &m});
    return v;
  }();
  return all;
}

const std::vector<std::string>& main_grid_methods() {
  static const std::vector<std::string> m = {"cccv", "mpc", "konly", "kr"};
  return m;
}

const MethodInfo& method_info(const std::string& name) {
  std::string known;
  for (const auto& m : methods()) {
    if (m.name == name) return m;
    known += (known.empty() ? "" : ", ") + m.name;
  }
  throw UsageError("unknown method " + quote_input(name) + " (methods: " + known + ")");
}

bool uses_cc_target(const std::string& method) { return method_info(method).spec->kind == ControllerKind::kCccv; }

ChargeContext<double> method_charge_context(const CellParams& cell, const Scenario& s, const std::string& method) {
  return charge_context(cell, s, uses_cc_target(method));
}

std::string to_string(ConfigStatus s) {
  switch (s) {
    case ConfigStatus::kOk: return "ok";
    case ConfigStatus::kBadModel: return "believed model has a non-positive or non-finite R, C or Q, or no OCV table";
    case ConfigStatus::kBadContext: return "charge context has a non-positive V_target, I_max or dt, or SOH outside (0, 1.2]";
    case ConfigStatus::kBadParameter: return "a method parameter is out of range";
  }
  return "unknown status";
}

MethodParams<double> bms_sensor_params(const MethodParams<double>& p, const Scenario& s) {
  if (!s.noise_known || !(s.noise_scale > 1.0)) return p;
  MethodParams<double> q = p;
  q.ekf.sigma_v_volt *= s.noise_scale;
  q.ekf.sigma_soc *= s.noise_scale;
  q.kdo.sigma_v_volt *= s.noise_scale;
  q.kdo.sigma_soc *= s.noise_scale;
  q.kad.sigma_v_volt *= s.noise_scale;
  return q;
}

bool identical(const MethodParams<double>& a, const MethodParams<double>& b) {
  // The sample hook is not a parameter (not in the schema): a run with one has a side effect.
  if (a.kr.on_sample || b.kr.on_sample || a.kr.on_sample_ctx != b.kr.on_sample_ctx) return false;
  return schema::equal(a, b);
}

}  // namespace krbms
