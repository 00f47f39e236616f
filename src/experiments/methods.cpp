#include "krbms/experiments/methods.hpp"

#include "krbms/error.hpp"
#include "krbms/sim/schema.hpp"
#include <string>

namespace krbms {

const std::vector<MethodInfo>& methods() {
  static const std::vector<MethodInfo> all = {
      {"cccv", "CC-CV", "constant current, then proportional taper on the measured voltage"},
      {"mpc", "MPC", "one-step receding horizon on the believed ECM, rate-limited"},
      {"konly", "K-only", "inversion of the believed ECM (the K step alone)"},
      {"kr", "K-R", "K step + ridge-learned bounded correction, 16-unit reservoir (KR_full)"},
      {"kr_linear", "KR_linear", "K-R with ridge directly on the 8 raw features"},
      {"kr_no_cross", "KR_no_cross", "K-R without the cross features eK*SOC and T*eK"},
      {"kr_no_soh", "KR_no_SOH", "K-R without the SOH feature"},
      {"kr_gated", "K-R gated", "K-R with the paper's proposed gate on |eK|_RMS and SOH (spec 5.6)"},
      {"kr_frozen", "K-R frozen", "KR_full with read-out weights fitted offline on other cells, no online training"},
      {"kof", "K-OF", "krbms's offset-free K step: eK identified as an extra series resistance (docs/near-oracle.md)"},
      {"ekf", "EKF", "joint EKF (Plett 2004) re-identifying SOC, V1, V2, R0; K step on the re-identified model", false,
       false},
      {"oracle", "Oracle", "knows the true plant and state, no noise: the physical bound", true, false},
      {"recommended", "K-OF (recommended)", "alias of the controller krbms recommends (kof; see the README)"},
  };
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
  throw UsageError("unknown method '" + name + "' (methods: " + known + ")");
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

bool identical(const MethodParams<double>& a, const MethodParams<double>& b) {
  // The sample hook is not a parameter (not in the schema): a run with one has a side effect.
  if (a.kr.on_sample || b.kr.on_sample || a.kr.on_sample_ctx != b.kr.on_sample_ctx) return false;
  return schema::equal(a, b);
}

}  // namespace krbms
