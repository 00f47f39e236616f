// Safety supervisor (issue 8; rules, thresholds and sources in docs/safety.md).
//
// Wraps any Controller<S> and separates protection from control, as trusted
// BMS software does (foxBMS 2: graded limits MOL < RSL < MSL, debounced
// diagnosis entries, a latched error state that opens the contactors):
//
//  1. Every reading is checked each step for plausibility:
//       range   outside the physical bounds of the sensor/cell;
//       jump    a change since the last accepted reading larger than physics
//               allows: |dV| <= |dI| r_jump + n dv_rate dt + k sigma_V sqrt2 (dI: the
//               change of the applied current between the two samples),
//               |I - I_applied| <= i_tol + k sigma_I,
//               |dT| <= n dT_rate dt + k sigma_T sqrt2,
//               |SOC - SOC_cc| <= soc_tol + k sigma_SOC sqrt2 (SOC_cc: the last
//               accepted SOC plus the charge applied since, by coulomb counting);
//       frozen  bit-identical to the previous reading (a noisy sensor never
//               repeats; only for channels whose sigma > 0);
//       model   |V - V_model| > model_tol + model_r I_env (V_model: the believed
//               2-RC model under the applied current; I_env: the applied current's
//               envelope, decaying with 4x the slowest believed time constant).
//     A failing reading is not used: the controller gets the last accepted
//     value (for I: the applied current) and the current may not rise
//     ("hold") until the reading is accepted again.
//  2. Graded voltage limits on the accepted voltage:
//       V > v_operating (MOL)     the current is derated: I <= I_applied + (V_op - V)/r_derate
//                                 (the same law bounds any rise below V_op, so the
//                                 limit never lets the voltage jump past V_op);
//       V >= v_recommended (RSL)  0 A this step, not latched;
//       V >= v_maximum (MSL)      a latched over-voltage fault (debounced).
//     Charge temperature outside [t_min_charge, t_max_charge]: latched (debounced).
//  3. Debounce, as foxBMS 2's diagnosis handler: a counter per check goes up
//     on a failing step and down on a passing one (never below 0); the check
//     trips when its counter reaches `debounce` (`model_debounce` for the
//     model check). A single isolated failure never trips when debounce >= 2.
//  4. A trip latches the fault: 0 A from that very step until reset(); the
//     wrapped controller is no longer stepped. A non-finite V, I, T or SOC
//     latches at once, with 0 A in the same step.
//
// Detection + reaction time: a non-finite reading, 0 steps (0 A in the step
// that reads it); a persistent fault of a debounced check whose first
// failing reading is at step k (after a clean history), 0 A from step
// k + debounce - 1, with the current held at or below its value before step k
// in between; the model check likewise with model_debounce.
//
// Part of the embeddable core: header-only, no heap, no exceptions, no I/O,
// fixed-size state; step() is noexcept and returns a finite current in
// [0, I_max] whatever it (or the wrapped controller) is fed.
#pragma once
#include <cstdint>

#include "krbms/base/fmath.hpp"
#include "krbms/base/rc.hpp"
#include "krbms/control/controller.hpp"
#include "krbms/control/supervisor_config.hpp"

namespace krbms {

/// What the supervisor exposes to its caller.
template <class S>
struct SupervisorStatus {
  bool latched = false;
  std::uint32_t latched_by = 0;   ///< checks that tripped at the latch step (bits)
  std::uint32_t latch_step = 0;   ///< 0-based step index of the latch
  std::uint32_t failing = 0;      ///< checks failing at the last step (bits)
  std::uint32_t ever_failed = 0;  ///< every check that failed at least once (bits)
  std::uint16_t counter[kSupChecks] = {};
  std::uint32_t steps = 0;
  std::uint32_t hold_steps = 0;         ///< steps with a reading replaced
  std::uint32_t derated_steps = 0;      ///< steps where the voltage limit cut the current
  std::uint32_t recommended_steps = 0;  ///< steps at or above v_recommended (0 A)
  std::uint32_t inner_invalid = 0;      ///< wrapped controller returned a non-finite or out-of-range current
  S current_limit_a = 0;                ///< the voltage limit of the last step
  S model_residual_v = 0;               ///< V - V_model at the last step with an accepted V
  S model_residual_max_v = 0;           ///< largest |V - V_model| so far
  S model_ratio_max = 0;                ///< largest |V - V_model| / tolerance so far (the check fails above 1)
};

template <class S>
class Supervisor final : public Controller<S> {
 public:
  /// `inner` must outlive the supervisor. Use check() on the configuration first.
  Supervisor(Controller<S>& inner, const EcmModel<S>& model, const ChargeContext<S>& ctx,
             const SupervisorConfig<S>& cfg) noexcept
      : inner_(&inner), m_(model), ctx_(ctx), cfg_(cfg) {
    a1_ = rc_decay(m_.r1_ohm, m_.c1_farad, ctx_.dt_s);
    a2_ = rc_decay(m_.r2_ohm, m_.c2_farad, ctx_.dt_s);
    const S tau_max = m_.r1_ohm * m_.c1_farad > m_.r2_ohm * m_.c2_farad ? m_.r1_ohm * m_.c1_farad
                                                                           : m_.r2_ohm * m_.c2_farad;
    a_env_ = static_cast<S>(fm::exp(-static_cast<double>(ctx_.dt_s) / (4.0 * static_cast<double>(tau_max))));
    soc_gain_ = ctx_.dt_s / (S(phys::kSecondsPerHour) * m_.q_ah);
    const S sqrt2 = S(1.4142135623730951);
    v_margin_ = cfg_.noise_k * cfg_.sigma_v_volt * sqrt2;
    i_margin_ = cfg_.i_tol_amp + cfg_.noise_k * cfg_.sigma_i_amp;
    t_margin_ = cfg_.noise_k * cfg_.sigma_t_c * sqrt2;
    soc_margin_ = cfg_.soc_tol + cfg_.noise_k * cfg_.sigma_soc * sqrt2;
    frozen_[0] = cfg_.frozen_check && cfg_.sigma_v_volt > 0;
    frozen_[1] = cfg_.frozen_check && cfg_.sigma_i_amp > 0;
    frozen_[2] = cfg_.frozen_check && cfg_.sigma_t_c > 0;
    frozen_[3] = cfg_.frozen_check && cfg_.sigma_soc > 0;
    reset_state();
  }

  static ConfigStatus check(const EcmModel<S>& model, const ChargeContext<S>& ctx,
                            const SupervisorConfig<S>& cfg) noexcept {
    const ConfigStatus s = check_model_context(model, ctx);
    if (s != ConfigStatus::kOk) return s;
    return check_supervisor_config(cfg) == SupervisorConfigError::kOk ? ConfigStatus::kOk
                                                                       : ConfigStatus::kBadParameter;
  }

  void reset() noexcept override {
    inner_->reset();
    reset_state();
  }

  StepResult<S> step(const Measurement<S>& m) noexcept override {
    const std::uint32_t n = st_.steps++;
    StepResult<S> out;
    if (st_.latched) return latched_output();
    std::uint32_t fail = 0, evaluated = 0;
    if (!all_finite(m)) {
      fail = sup_bit(kSupNonFinite);
      st_.failing = fail;
      st_.ever_failed |= fail;
      latch(fail, n);
      out = latched_output();
      out.flags |= kFlagBadInput;
      return out;
    }
    const S v = m.v_volt, i = m.i_amp, t = m.temp_c, soc = m.soc;
    // Range.
    evaluated |= sup_bit(kSupVRange) | sup_bit(kSupIRange) | sup_bit(kSupTRange) | sup_bit(kSupSocRange);
    if (!(v >= cfg_.v_min_plaus_volt && v <= cfg_.v_max_plaus_volt)) fail |= sup_bit(kSupVRange);
    if (!(i >= -cfg_.i_abs_max_plaus_amp && i <= cfg_.i_abs_max_plaus_amp)) fail |= sup_bit(kSupIRange);
    if (!(t >= cfg_.t_min_plaus_c && t <= cfg_.t_max_plaus_c)) fail |= sup_bit(kSupTRange);
    if (!(soc >= cfg_.soc_min_plaus && soc <= cfg_.soc_max_plaus)) fail |= sup_bit(kSupSocRange);
    // Jump: against the last accepted reading (I: against the applied current).
    evaluated |= sup_bit(kSupIJump);
    if (!(fm::fabs(i - i_prev_) <= i_margin_)) fail |= sup_bit(kSupIJump);
    if (have_v_ref_) {
      evaluated |= sup_bit(kSupVJump);
      const S dv_allowed = fm::fabs(i_prev_ - v_ref_i_) * cfg_.r_jump_ohm +
                           S(since_v_) * cfg_.dv_rate_volt_per_s * ctx_.dt_s + v_margin_;
      if (!(fm::fabs(v - v_ref_) <= dv_allowed)) fail |= sup_bit(kSupVJump);
    }
    if (have_t_ref_) {
      evaluated |= sup_bit(kSupTJump);
      if (!(fm::fabs(t - t_ref_) <= S(since_t_) * cfg_.dt_rate_k_per_s * ctx_.dt_s + t_margin_))
        fail |= sup_bit(kSupTJump);
    }
    if (have_soc_ref_) {
      evaluated |= sup_bit(kSupSocJump);
      if (!(fm::fabs(soc - soc_cc_) <= soc_margin_)) fail |= sup_bit(kSupSocJump);
    }
    // Frozen: bit-identical to the previous raw reading.
    if (have_prev_) {
      const S raw[4] = {v, i, t, soc};
      const int bits[4] = {kSupVFrozen, kSupIFrozen, kSupTFrozen, kSupSocFrozen};
      for (int c = 0; c < 4; ++c)
        if (frozen_[c]) {
          evaluated |= sup_bit(bits[c]);
          if (raw[c] == prev_raw_[c]) fail |= sup_bit(bits[c]);
        }
    }
    prev_raw_[0] = v;
    prev_raw_[1] = i;
    prev_raw_[2] = t;
    prev_raw_[3] = soc;
    have_prev_ = true;

    const std::uint32_t v_bad = sup_bit(kSupVRange) | sup_bit(kSupVJump) | sup_bit(kSupVFrozen);
    const std::uint32_t i_bad = sup_bit(kSupIRange) | sup_bit(kSupIJump) | sup_bit(kSupIFrozen);
    const std::uint32_t t_bad = sup_bit(kSupTRange) | sup_bit(kSupTJump) | sup_bit(kSupTFrozen);
    const std::uint32_t soc_bad = sup_bit(kSupSocRange) | sup_bit(kSupSocJump) | sup_bit(kSupSocFrozen);
    const bool v_ok = !(fail & v_bad), i_ok = !(fail & i_bad), t_ok = !(fail & t_bad), soc_ok = !(fail & soc_bad);
    // A rejected reading is replaced by the last accepted one (before any:
    // by the reading clamped into its physical range; the current is held at 0 A then).
    const S v_use = v_ok ? v : have_v_ref_ ? v_ref_ : clamp_safe(v, cfg_.v_min_plaus_volt, cfg_.v_max_plaus_volt);
    const S t_use = t_ok ? t : have_t_ref_ ? t_ref_ : clamp_safe(t, cfg_.t_min_plaus_c, cfg_.t_max_plaus_c);
    const S soc_use = soc_ok ? soc : have_soc_ref_ ? soc_cc_ : clamp_safe(soc, cfg_.soc_min_plaus, cfg_.soc_max_plaus);

    // Model consistency and limits: only on accepted readings.
    if (v_ok) {
      evaluated |= sup_bit(kSupVModel) | sup_bit(kSupOverVoltage);
      const S v_model = m_.ocv(soc_use) + i_prev_ * m_.r0_ohm + v1_ + v2_;
      const S ratio = fm::fabs(v - v_model) / (cfg_.model_tol_volt + cfg_.model_r_ohm * i_env_);
      st_.model_residual_v = v - v_model;
      if (fm::fabs(v - v_model) > st_.model_residual_max_v) st_.model_residual_max_v = fm::fabs(v - v_model);
      if (ratio > st_.model_ratio_max) st_.model_ratio_max = ratio;
      if (!(ratio <= S(1))) fail |= sup_bit(kSupVModel);
      if (v >= cfg_.v_maximum_volt) fail |= sup_bit(kSupOverVoltage);
    }
    if (t_ok) {
      evaluated |= sup_bit(kSupOverTemp) | sup_bit(kSupUnderTemp);
      if (t > cfg_.t_max_charge_c) fail |= sup_bit(kSupOverTemp);
      if (t < cfg_.t_min_charge_c) fail |= sup_bit(kSupUnderTemp);
    }

    // Debounce.
    std::uint32_t tripped = 0;
    for (int c = 1; c < kSupChecks; ++c) {
      const std::uint32_t b = sup_bit(c);
      if (!(evaluated & b)) continue;
      const int thr = c == kSupVModel ? cfg_.model_debounce : cfg_.debounce;
      std::uint16_t& k = st_.counter[c];
      if (fail & b) {
        if (k < thr) ++k;
        if (k >= thr) tripped |= b;
      } else if (k > 0) {
        --k;
      }
    }
    st_.failing = fail;
    st_.ever_failed |= fail;
    if (tripped) {
      latch(tripped, n);
      return latched_output();
    }

    // Accepted readings become the references for the next step.
    if (v_ok) {
      v_ref_ = v;
      v_ref_i_ = i_prev_;
      since_v_ = 1;
      have_v_ref_ = true;
    } else {
      ++since_v_;
    }
    if (t_ok) {
      t_ref_ = t;
      since_t_ = 1;
      have_t_ref_ = true;
    } else {
      ++since_t_;
    }
    if (soc_ok) {
      soc_cc_ = soc;
      have_soc_ref_ = true;
    }

    // The wrapped controller, on the accepted (or substituted) readings.
    Measurement<S> mi = m;
    mi.v_volt = v_use;
    mi.i_amp = i_ok ? i : i_prev_;
    mi.temp_c = t_use;
    mi.soc = soc_use;
    out = inner_->step(mi);
    S cur = out.current_a;
    if (!fm::isfinite(static_cast<double>(cur)) || cur < S(0) || cur > ctx_.i_max_amp) {
      ++st_.inner_invalid;
      cur = clamp_safe(cur, S(0), ctx_.i_max_amp);
    }
    // Graded voltage limits.
    S limit;
    if (v_use >= cfg_.v_recommended_volt) {
      limit = S(0);
      out.flags |= kFlagSupAboveRecommended | kFlagSupAboveOperating;
      ++st_.recommended_steps;
    } else {
      limit = clamp_safe(i_prev_ + (cfg_.v_operating_volt - v_use) / cfg_.derate_ohm, S(0), ctx_.i_max_amp);
      if (v_use > cfg_.v_operating_volt) out.flags |= kFlagSupAboveOperating;
    }
    st_.current_limit_a = limit;
    if (cur > limit) {
      cur = limit;
      out.flags |= kFlagSupDerated;
      ++st_.derated_steps;
    }
    // Hold: a reading in doubt never lets the current rise.
    if (fail) {
      out.flags |= kFlagSupHold;
      ++st_.hold_steps;
      if (cur > i_prev_) cur = i_prev_;
    }
    apply(cur);
    out.current_a = cur;
    return out;
  }

  ControllerCounters counters() const noexcept override { return inner_->counters(); }
  Estimates<S> estimates() const noexcept override { return inner_->estimates(); }
  const SupervisorStatus<S>& status() const noexcept { return st_; }
  const SupervisorConfig<S>& config() const noexcept { return cfg_; }

 private:
  void reset_state() noexcept {
    st_ = SupervisorStatus<S>{};
    st_.current_limit_a = ctx_.i_max_amp;
    i_prev_ = v1_ = v2_ = i_env_ = S(0);
    v_ref_ = v_ref_i_ = t_ref_ = soc_cc_ = S(0);
    since_v_ = since_t_ = 1;
    have_v_ref_ = have_t_ref_ = have_soc_ref_ = have_prev_ = false;
    for (auto& r : prev_raw_) r = S(0);
  }

  void latch(std::uint32_t checks, std::uint32_t n) noexcept {
    st_.latched = true;
    st_.latched_by = checks;
    st_.latch_step = n;
  }

  StepResult<S> latched_output() noexcept {
    apply(S(0));
    StepResult<S> out;
    out.flags = kFlagSupLatched;
    st_.current_limit_a = S(0);
    return out;
  }

  /// The applied current drives the supervisor's own model and coulomb count.
  void apply(S cur) noexcept {
    v1_ = rc_step(v1_, a1_, m_.r1_ohm, cur);
    v2_ = rc_step(v2_, a2_, m_.r2_ohm, cur);
    soc_cc_ += cur * soc_gain_;
    const S env = i_env_ * a_env_;
    i_env_ = cur > env ? cur : env;
    i_prev_ = cur;
  }

  Controller<S>* inner_;
  EcmModel<S> m_;
  ChargeContext<S> ctx_;
  SupervisorConfig<S> cfg_;
  S a1_ = 0, a2_ = 0, a_env_ = 0, soc_gain_ = 0;
  S v_margin_ = 0, i_margin_ = 0, t_margin_ = 0, soc_margin_ = 0;
  bool frozen_[4] = {};
  SupervisorStatus<S> st_{};
  S i_prev_ = 0, v1_ = 0, v2_ = 0, i_env_ = 0;
  S v_ref_ = 0, v_ref_i_ = 0, t_ref_ = 0, soc_cc_ = 0;
  std::uint32_t since_v_ = 1, since_t_ = 1;
  bool have_v_ref_ = false, have_t_ref_ = false, have_soc_ref_ = false, have_prev_ = false;
  S prev_raw_[4] = {};
};

}  // namespace krbms
