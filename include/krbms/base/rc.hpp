// Exact zero-order-hold propagation of one parallel RC pair, shared by the
// plant and the controllers' observers.
#pragma once
#include "krbms/base/fmath.hpp"

namespace krbms {

/// dV/dt = -V/(R C) + I/C with I constant over dt has the exact solution
///   V(t+dt) = a V(t) + (1 - a) R I,   a = exp(-dt / (R C)).
/// (any linear-systems text, e.g. Plett, "Battery Management Systems" vol. 1, §2.)
template <class S>
inline S rc_decay(S r_ohm, S c_farad, S dt_s) noexcept {
  return fm::exp(-dt_s / (r_ohm * c_farad));
}

template <class S>
inline S rc_step(S v_volt, S a, S r_ohm, S i_amp) noexcept {
  return a * v_volt + (S(1) - a) * r_ohm * i_amp;
}

}  // namespace krbms
