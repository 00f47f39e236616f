#include "krbms/sim/methods.hpp"

#include "krbms/sim/error.hpp"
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
#if defined(__x86_64__) && defined(__GLIBCXX__)
  // A new field must be compared here: these sizes are the guard.
  static_assert(sizeof(CccvConfig<double>) == 8 && sizeof(MpcConfig<double>) == 16 && sizeof(KrConfig<double>) == 136 &&
                    sizeof(KofConfig<double>) == 40 && sizeof(EkfConfig<double>) == 80 &&
                    sizeof(MethodParams<double>) == 304,
                "a method's parameters changed: update identical()");
#endif
  const KrConfig<double>&x = a.kr, &y = b.kr;
  if (x.on_sample || y.on_sample) return false;
  const bool kr = x.lambda == y.lambda && x.r_max_a == y.r_max_a && x.feature_mask == y.feature_mask &&
                  x.reservoir_seed == y.reservoir_seed && x.ek_scale_v == y.ek_scale_v &&
                  x.temp_center_c == y.temp_center_c && x.temp_scale_k == y.temp_scale_k &&
                  x.dtdt_scale_k_per_s == y.dtdt_scale_k_per_s && x.saturate_ik_first == y.saturate_ik_first &&
                  x.window == y.window && x.refit_every == y.refit_every && x.learn == y.learn && x.gate == y.gate &&
                  x.gate_theta_v == y.gate_theta_v && x.gate_tau_v == y.gate_tau_v && x.gate_soh_th == y.gate_soh_th &&
                  x.gate_tau_soh == y.gate_tau_soh && x.gate_window == y.gate_window &&
                  x.on_sample_ctx == y.on_sample_ctx;
  const KofConfig<double>&k = a.kof, &l = b.kof;
  const bool kof = k.ema_gain == l.ema_gain && k.min_current_frac == l.min_current_frac && k.margin_v == l.margin_v &&
                   k.r_extra_max_factor == l.r_extra_max_factor && k.soc_gain == l.soc_gain;
  const EkfConfig<double>&e = a.ekf, &f = b.ekf;
  const bool ekf = e.sigma_v_volt == f.sigma_v_volt && e.sigma_soc == f.sigma_soc && e.q_soc == f.q_soc &&
                   e.q_v_volt == f.q_v_volt && e.q_r0_frac == f.q_r0_frac && e.p0_soc == f.p0_soc &&
                   e.p0_v_volt == f.p0_v_volt && e.p0_r0_frac == f.p0_r0_frac && e.r0_min_frac == f.r0_min_frac &&
                   e.r0_max_frac == f.r0_max_frac;
  return kr && kof && ekf && a.cccv.k_cv_a_per_v == b.cccv.k_cv_a_per_v && a.mpc.gain == b.mpc.gain &&
         a.mpc.rate_limit_a_per_s == b.mpc.rate_limit_a_per_s && a.frozen_w2 == b.frozen_w2;
}

}  // namespace krbms
