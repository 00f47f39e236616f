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
  const MethodSpec& m = *method_info(method).spec;  // throws for unknown names
  switch (m.kind) {
    case ControllerKind::kCccv:
      detail::require_ok(CccvController<S>::check(ctx, p.cccv), method);
      return std::make_unique<CccvController<S>>(ctx, p.cccv);
    case ControllerKind::kMpc:
      detail::require_ok(MpcController<S>::check(model, ctx, p.mpc), method);
      return std::make_unique<MpcController<S>>(model, ctx, p.mpc);
    case ControllerKind::kOracle:
      throw UsageError("method oracle needs the true plant: it runs only inside simulate()");
    case ControllerKind::kKof:
      detail::require_ok(KofController<S>::check(model, ctx, p.kof), method);
      return std::make_unique<KofController<S>>(model, ctx, p.kof);
    case ControllerKind::kKdo:
      detail::require_ok(KdoController<S>::check(model, ctx, p.kdo), method);
      return std::make_unique<KdoController<S>>(model, ctx, p.kdo);
    case ControllerKind::kEkf:
      detail::require_ok(EkfController<S>::check(model, ctx, p.ekf), method);
      return std::make_unique<EkfController<S>>(model, ctx, p.ekf);
    case ControllerKind::kKOnly:
      detail::require_ok(KOnlyController<S>::check(model, ctx), method);
      return std::make_unique<KOnlyController<S>>(model, ctx);
    case ControllerKind::kKrLinear: {
      using Kr = KrController<S, KrHead::kLinear>;
      const KrConfig<S> cfg = kr_variant_config(m, p.kr);
      detail::require_ok(Kr::check(model, ctx, cfg), method);
      return std::make_unique<Kr>(model, ctx, cfg);
    }
    case ControllerKind::kKrFull: {
      using Kr = KrController<S, KrHead::kReservoir>;
      const KrConfig<S> cfg = kr_variant_config(m, p.kr);
      if (!m.kr_frozen) {
        detail::require_ok(Kr::check(model, ctx, cfg), method);
        return std::make_unique<Kr>(model, ctx, cfg);
      }
      if (p.frozen_w2.size() != static_cast<size_t>(Kr::kN))
        throw UsageError("method " + method + ": needs " + std::to_string(Kr::kN) + " offline weights, got " +
                         std::to_string(p.frozen_w2.size()) +
                         " (kr_frozen runs in `krbms crosscell` (or reproduce), which trains them on the other cells)");
      detail::require_ok(Kr::check(model, ctx, cfg), method);
      auto c = std::make_unique<Kr>(model, ctx, cfg);
      typename Kr::Hidden w;
      for (int k = 0; k < Kr::kN; ++k) w[k] = static_cast<S>(p.frozen_w2[static_cast<size_t>(k)]);
      c->set_weights(w);
      return c;
    }
  }
  throw UsageError("method " + method + ": no controller for its kind");
}

}  // namespace krbms
