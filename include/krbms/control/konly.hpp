// K-only (spec §5.3): invert the believed ECM for the current that would hold
// the terminal voltage at V_target, from the observer state.
#pragma once
#include "krbms/control/observer.hpp"

namespace krbms {

template <class S>
class KOnlyController final : public Controller<S> {
 public:
  KOnlyController(const EcmModel<S>& model, const ChargeContext<S>& ctx) noexcept : obs_(model, ctx.dt_s), ctx_(ctx) {
    reset();
  }

  static ConfigStatus check(const EcmModel<S>& model, const ChargeContext<S>& ctx) noexcept {
    return check_model_context(model, ctx);
  }

  void reset() noexcept override {
    obs_.reset();
    counters_ = {};
  }

  StepResult<S> step(const Measurement<S>& m) noexcept override {
    StepResult<S> out;
    if (!admit_reading(m, counters_, out)) {
      obs_.propagate(S(0));
      return out;
    }
    out.ek_v = m.v_volt - obs_.predict_voltage(m.soc);  // diagnostic only
    obs_.correct(m.soc);
    const S ik = obs_.k_current(ctx_.v_target_volt);
    if (ik > ctx_.i_max_amp) out.flags |= kFlagIkSatHigh;
    if (!(ik >= S(0))) out.flags |= kFlagIkSatLow;
    const S i = clamp_safe(ik, S(0), ctx_.i_max_amp);
    obs_.propagate(i);
    out.current_a = i;
    out.i_k_a = i;
    out.soc_obs = obs_.soc();
    return out;
  }

  ControllerCounters counters() const noexcept override { return counters_; }
  Estimates<S> estimates() const noexcept override { return observer_estimates(obs_); }

 private:
  EcmObserver<S> obs_;
  ChargeContext<S> ctx_;
  ControllerCounters counters_{};
};

}  // namespace krbms
