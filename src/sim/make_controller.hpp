// make_controller's definition, instantiated once per scalar type in
// methods_double.cpp and methods_float.cpp (two translation units, so the
// build compiles the controllers of both precisions in parallel).
#pragma once
#include "krbms/control/konly.hpp"
#include "krbms/sim/error.hpp"
#include "krbms/sim/methods.hpp"
#include <string>

namespace krbms {

namespace detail {
inline void require_ok(ConfigStatus s, const std::string& method) {
  if (s != ConfigStatus::kOk) throw InputError("method " + method + ": " + to_string(s));
}
}  // namespace detail

template <class S>
std::unique_ptr<Controller<S>> make_controller(const std::string& method, const EcmModel<S>& model,
                                               const ChargeContext<S>& ctx, const MethodParams<S>& p) {
  method_info(method);  // throws for unknown names
  if (method == "cccv") {
    detail::require_ok(CccvController<S>::check(ctx, p.cccv), method);
    return std::make_unique<CccvController<S>>(ctx, p.cccv);
  }
  if (method == "mpc") {
    detail::require_ok(MpcController<S>::check(model, ctx, p.mpc), method);
    return std::make_unique<MpcController<S>>(model, ctx, p.mpc);
  }
  if (method == "oracle")
    throw UsageError("method oracle needs the true plant: it runs only inside simulate()");
  if (method == "kof" || method == "recommended") {
    detail::require_ok(KofController<S>::check(model, ctx, p.kof), method);
    return std::make_unique<KofController<S>>(model, ctx, p.kof);
  }
  if (method == "ekf") {
    detail::require_ok(EkfController<S>::check(model, ctx, p.ekf), method);
    return std::make_unique<EkfController<S>>(model, ctx, p.ekf);
  }
  if (method == "konly") {
    detail::require_ok(KOnlyController<S>::check(model, ctx), method);
    return std::make_unique<KOnlyController<S>>(model, ctx);
  }
  KrConfig<S> cfg = p.kr;
  bool linear = false;
  if (method == "kr_linear") linear = true;
  if (method == "kr_no_cross") cfg.feature_mask &= kMaskNoCross;
  if (method == "kr_no_soh") cfg.feature_mask &= kMaskNoSoh;
  if (method == "kr_gated") cfg.gate = true;
  if (method == "kr_frozen") {
    using Kr = KrController<S, KrHead::kReservoir>;
    if (p.frozen_w2.size() != static_cast<size_t>(Kr::kN))
      throw InputError("method kr_frozen: needs " + std::to_string(Kr::kN) + " offline weights, got " +
                       std::to_string(p.frozen_w2.size()));
    cfg.learn = false;
    detail::require_ok(Kr::check(model, ctx, cfg), method);
    auto c = std::make_unique<Kr>(model, ctx, cfg);
    typename Kr::Hidden w;
    for (int k = 0; k < Kr::kN; ++k) w[k] = static_cast<S>(p.frozen_w2[static_cast<size_t>(k)]);
    c->set_weights(w);
    return c;
  }
  if (linear) {
    detail::require_ok(KrController<S, KrHead::kLinear>::check(model, ctx, cfg), method);
    return std::make_unique<KrController<S, KrHead::kLinear>>(model, ctx, cfg);
  }
  detail::require_ok(KrController<S, KrHead::kReservoir>::check(model, ctx, cfg), method);
  return std::make_unique<KrController<S, KrHead::kReservoir>>(model, ctx, cfg);
}

}  // namespace krbms
