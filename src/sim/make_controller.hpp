// make_controller's definition, instantiated once per scalar type in
// methods_double.cpp and methods_float.cpp (two translation units, so the
// build compiles the controllers of both precisions in parallel). It is the
// method table's one factory (build_controller, control/method_table.hpp)
// with the controller on the heap, and the table's status as an InputError.
#pragma once
#include <memory>
#include <string>

#include "krbms/control/controllers.hpp"
#include "krbms/sim/error.hpp"
#include "krbms/sim/controller_factory.hpp"

namespace krbms {

namespace detail {
template <class S>
struct HeapPlace {
  std::unique_ptr<Controller<S>> out;
  template <class T, class... A>
  T* make(A&&... a) {
    auto p = std::make_unique<T>(std::forward<A>(a)...);
    T* raw = p.get();
    out = std::move(p);
    return raw;
  }
};
}  // namespace detail

template <class S>
std::unique_ptr<Controller<S>> make_controller(const std::string& method, const EcmModel<S>& model,
                                               const ChargeContext<S>& ctx, const MethodParams<S>& p) {
  const MethodSpec& m = *method_info(method).spec;  // throws for unknown names
  if (m.kind == ControllerKind::kOracle)
    throw UsageError("method oracle needs the true plant: it runs only inside simulate()");
  constexpr int kFrozen = KrController<S, KrHead::kReservoir>::kN;
  S w[kFrozen] = {};
  if (m.kr_frozen) {
    if (p.frozen_w2.size() != static_cast<size_t>(kFrozen))
      throw UsageError("method " + method + ": needs " + std::to_string(kFrozen) + " offline weights, got " +
                       std::to_string(p.frozen_w2.size()) +
                       " (kr_frozen runs in `krbms crosscell` (or reproduce), which trains them on the other cells)");
    for (int k = 0; k < kFrozen; ++k) w[k] = static_cast<S>(p.frozen_w2[static_cast<size_t>(k)]);
  }
  detail::HeapPlace<S> place;
  const ConfigStatus s = build_controller(m, model, ctx, p, m.kr_frozen ? w : nullptr, place);
  if (s != ConfigStatus::kOk) throw InputError("method " + method + ": " + to_string(s));
  return std::move(place.out);
}

}  // namespace krbms
