// The controller's ECM observer and the K step (spec §5.3, §5.4).
#pragma once
#include <cmath>

#include "krbms/base/constants.hpp"
#include "krbms/control/controller.hpp"
#include "krbms/base/rc.hpp"

namespace krbms {

/// Open-loop observer of the believed 2-RC model.
///
/// Timing (spec §5.4 loop): at step t the stored *predicted* state is the
/// believed model propagated from step t-1 under the current applied then.
///   predict_voltage():  V_model(t|t-1) = OCV(SOC_pred) + I_prev R_int,m + V1_pred + V2_pred
///   correct(soc_meas):  SOC_obs(t) = SOC estimate read at t (OPEN A9), V_j,obs(t) = V_j,pred
///   k_current():        I_K = [V_target - OCV(SOC_obs) - V1_obs - V2_obs] / R_int,m
///   propagate(I):       exact ZOH of V1, V2 and coulomb counting under the applied I
/// Nothing that step t decides enters predict_voltage() of step t: the
/// residual is strictly causal.
template <class S>
class EcmObserver {
 public:
  EcmObserver() = default;
  EcmObserver(const EcmModel<S>& m, S dt_s) noexcept : m_(m), dt_(dt_s) {
    a1_ = rc_decay(m.r1_ohm, m.c1_farad, dt_s);
    a2_ = rc_decay(m.r2_ohm, m.c2_farad, dt_s);
    soc_gain_ = dt_s / (S(phys::kSecondsPerHour) * m.q_ah);
  }

  void reset() noexcept {
    started_ = false;
    soc_ = soc_pred_ = v1_ = v2_ = v1_pred_ = v2_pred_ = i_prev_ = S(0);
  }

  /// V_model(t|t-1). On the very first step there is no previous state; the
  /// prediction is taken at the first SOC reading with the cell at rest.
  S predict_voltage(S soc_meas) noexcept {
    if (!started_) {
      soc_pred_ = clamp_safe(soc_meas, S(0), S(1));
      started_ = true;
    }
    return m_.ocv(soc_pred_) + i_prev_ * m_.r0_ohm + v1_pred_ + v2_pred_;
  }

  /// gain 1 (the paper's observer): SOC_obs = the reading. gain < 1: a
  /// complementary filter between coulomb counting and the reading.
  void correct(S soc_meas, S gain = S(1)) noexcept {
    if (!std::isfinite(static_cast<double>(soc_meas))) soc_ = soc_pred_;
    else if (gain == S(1)) soc_ = clamp_safe(soc_meas, S(0), S(1));
    else soc_ = clamp_safe(soc_pred_ + gain * (clamp_safe(soc_meas, S(0), S(1)) - soc_pred_), S(0), S(1));
    v1_ = v1_pred_;
    v2_ = v2_pred_;
  }

  S k_current(S v_target) const noexcept { return (v_target - m_.ocv(soc_) - v1_ - v2_) / m_.r0_ohm; }

  void propagate(S i_applied) noexcept {
    v1_pred_ = rc_step(v1_, a1_, m_.r1_ohm, i_applied);
    v2_pred_ = rc_step(v2_, a2_, m_.r2_ohm, i_applied);
    soc_pred_ = clamp_safe(soc_ + i_applied * soc_gain_, S(0), S(1));
    i_prev_ = i_applied;
  }

  const EcmModel<S>& model() const noexcept { return m_; }
  S soc() const noexcept { return soc_; }
  S v1() const noexcept { return v1_; }
  S v2() const noexcept { return v2_; }
  S a1() const noexcept { return a1_; }
  S a2() const noexcept { return a2_; }
  S soc_gain() const noexcept { return soc_gain_; }
  S i_prev() const noexcept { return i_prev_; }

 private:
  EcmModel<S> m_{};
  S dt_ = S(1);
  S a1_ = 0, a2_ = 0, soc_gain_ = 0;
  bool started_ = false;
  S soc_ = 0, soc_pred_ = 0, v1_ = 0, v2_ = 0, v1_pred_ = 0, v2_pred_ = 0, i_prev_ = 0;
};

/// The observer's part of a controller's Estimates (SOC, V1, V2).
template <class S>
Estimates<S> observer_estimates(const EcmObserver<S>& obs) noexcept {
  Estimates<S> e;
  e.soc = obs.soc();
  e.v_rc1_volt = obs.v1();
  e.v_rc2_volt = obs.v2();
  return e;
}

/// The K step of a model corrected by an additive offset d and an extra
/// series resistance r_x (K-OF: d = 0; K-DO), on an observer already
/// corrected for this step:
///   I = [V_target - margin - OCV(SOC_obs) - V1_obs - V2_obs - d] / (R_int,m + r_x),  clipped to [0, I_max].
/// Applies I to the observer and fills `out`: the current, the saturation
/// flags, the plain K step (i_k_a) and I - I_K (r_a), eK and SOC_obs.
template <class S>
void corrected_k_step(EcmObserver<S>& obs, const ChargeContext<S>& ctx, S margin, S d, S r_x, S ek,
                      StepResult<S>& out) noexcept {
  const S ik_model = obs.k_current(ctx.v_target_volt);  // the plain K step, for the trace
  const S num = ctx.v_target_volt - margin - obs.model().ocv(obs.soc()) - obs.v1() - obs.v2() - d;
  const S i_raw = num / (obs.model().r0_ohm + r_x);
  if (i_raw > ctx.i_max_amp) out.flags |= kFlagIkSatHigh;
  if (!(i_raw >= S(0))) out.flags |= kFlagIkSatLow;
  const S i = clamp_safe(i_raw, S(0), ctx.i_max_amp);
  obs.propagate(i);
  out.current_a = i;
  out.i_k_a = clamp_safe(ik_model, S(0), ctx.i_max_amp);
  out.r_a = i - out.i_k_a;  // the correction relative to the plain K step
  out.ek_v = ek;
  out.soc_obs = obs.soc();
}

}  // namespace krbms
