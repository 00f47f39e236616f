// K-OF ("offset-free K step"): krbms's own controller, beyond the paper.
//
// It keeps the believed ECM and the same strictly causal residual eK as K-R,
//   eK(t) = V_meas(t) - [OCV(SOC_pred) + I_prev R_int,m + V1_pred + V2_pred],
// but reads eK as what it physically is -- the voltage the believed model
// misses under the current just applied -- and identifies it online as an
// extra series resistance r_x, eK ~ I_prev r_x (an exponential moving average
// of eK / I_prev while I_prev is large enough to make the ratio informative).
// The K step then inverts the corrected model,
//   I = [V_target - margin - OCV(SOC_obs) - V1_obs - V2_obs] / (R_int,m + r_x),
// With the SOC reading filtered against coulomb counting (soc_gain), this
// at a constant current is exactly the current that puts the true
// voltage at V_target - margin: offset-free control in the sense of
// Pannocchia & Rawlings (2003), with the disturbance modelled as
// current-proportional. Design notes and results: docs/near-oracle.md.
#pragma once
#include <cmath>

#include "krbms/control/kof_config.h"
#include "krbms/control/observer.hpp"

namespace krbms {

template <class S>
class KofController final : public Controller<S> {
 public:
  KofController(const EcmModel<S>& model, const ChargeContext<S>& ctx, const KofConfig<S>& cfg) noexcept
      : obs_(model, ctx.dt_s), ctx_(ctx), cfg_(cfg) {
    reset();
  }

  static ConfigStatus check(const EcmModel<S>& model, const ChargeContext<S>& ctx, const KofConfig<S>& cfg) noexcept {
    const ConfigStatus s = check_model_context(model, ctx);
    if (s != ConfigStatus::kOk) return s;
    if (!finite_positive(cfg.ema_gain) || cfg.ema_gain > S(1) || !finite_positive(cfg.min_current_frac) ||
        !std::isfinite(static_cast<double>(cfg.margin_v)) || cfg.margin_v < S(0) || !finite_positive(cfg.r_extra_max_factor) || !finite_positive(cfg.soc_gain) || cfg.soc_gain > S(1))
      return ConfigStatus::kBadParameter;
    return ConfigStatus::kOk;
  }

  void reset() noexcept override {
    obs_.reset();
    r_x_ = S(0);
    counters_ = {};
  }

  StepResult<S> step(const Measurement<S>& m) noexcept override {
    StepResult<S> out;
    if (!admit_reading(m, counters_, out)) {
      obs_.propagate(S(0));
      return out;
    }
    const S ek = m.v_volt - obs_.predict_voltage(m.soc);
    const S i_prev = obs_.i_prev();
    const S r_m = obs_.model().r0_ohm;
    if (i_prev >= cfg_.min_current_frac * ctx_.i_max_amp) {
      r_x_ += cfg_.ema_gain * (ek / i_prev - r_x_);
      r_x_ = clamp_safe(r_x_, S(-0.5) * r_m, cfg_.r_extra_max_factor * r_m);
    }
    obs_.correct(m.soc, cfg_.soc_gain);
    corrected_k_step(obs_, ctx_, cfg_.margin_v, S(0), r_x_, ek, out);
    return out;
  }

  /// The identified extra series resistance [Ohm].
  S extra_resistance() const noexcept { return r_x_; }
  ControllerCounters counters() const noexcept override { return counters_; }
  Estimates<S> estimates() const noexcept override {
    Estimates<S> e = observer_estimates(obs_);
    e.r_extra_ohm = r_x_;
    e.r0_ohm = obs_.model().r0_ohm + r_x_;
    return e;
  }

 private:
  EcmObserver<S> obs_;
  ChargeContext<S> ctx_;
  KofConfig<S> cfg_;
  S r_x_ = 0;
  ControllerCounters counters_{};
};

}  // namespace krbms
