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
#include <cmath>
#include <cstdint>

#include "krbms/base/constants.hpp"
#include "krbms/control/controller.hpp"
#include "krbms/base/rc.hpp"

namespace krbms {

/// The supervisor's checks, by index; bit (1 << id) in the status masks.
enum SupervisorCheck : int {
  kSupNonFinite = 0,
  kSupVRange,
  kSupVJump,
  kSupVFrozen,
  kSupVModel,
  kSupIRange,
  kSupIJump,
  kSupIFrozen,
  kSupTRange,
  kSupTJump,
  kSupTFrozen,
  kSupSocRange,
  kSupSocJump,
  kSupSocFrozen,
  kSupOverVoltage,   ///< accepted V >= v_maximum (MSL)
  kSupOverTemp,      ///< accepted T > t_max_charge
  kSupUnderTemp,     ///< accepted T < t_min_charge
  kSupChecks
};

inline constexpr std::uint32_t sup_bit(int check) noexcept { return 1u << check; }

/// Short names of the checks (reports, JSON).
inline const char* supervisor_check_name(int check) noexcept {
  static const char* const names[kSupChecks] = {"non_finite", "v_range",   "v_jump",     "v_frozen",  "v_model",
                                                "i_range",    "i_jump",    "i_frozen",   "t_range",   "t_jump",
                                                "t_frozen",   "soc_range", "soc_jump",   "soc_frozen", "over_voltage",
                                                "over_temp",  "under_temp"};
  return check >= 0 && check < kSupChecks ? names[check] : "unknown";
}

/// Status bits the supervisor adds to StepResult::flags (controllers use bits 0-15).
enum SupervisorFlag : std::uint32_t {
  kFlagSupLatched = 1u << 16,          ///< a fault is latched: 0 A until reset()
  kFlagSupHold = 1u << 17,             ///< a reading failed a check: replaced, current held
  kFlagSupDerated = 1u << 18,          ///< the voltage limit cut the controller's current
  kFlagSupAboveOperating = 1u << 19,   ///< accepted V > v_operating (MOL)
  kFlagSupAboveRecommended = 1u << 20, ///< accepted V >= v_recommended (RSL): 0 A this step
};

/// Named defaults (docs/safety.md has the source of each).
namespace sup {
/// Datasheet LCO 18650 charge voltage 4.20 V (the CV setpoint) = MOL.
inline constexpr double kOperatingVolt = paper::kVTarget_v;
/// The safety goal: never more than 10 mV above the charge voltage = RSL.
inline constexpr double kRecommendedVolt = 4.21;
/// Datasheet charge-voltage tolerance 4.20 +- 0.05 V: the upper end = MSL.
inline constexpr double kMaximumVolt = 4.25;
/// Datasheet charge temperature window [degC].
inline constexpr double kChargeTempMinC = 0.0;
inline constexpr double kChargeTempMaxC = 45.0;
/// r_derate = this x believed R0: >= the true R0 for up to 4x under-estimation.
inline constexpr double kDerateResistanceFactor = 4.0;
/// r_jump = model_r = this x believed (R0 + R1 + R2): cold (0 degC, x2.5), end
/// of life (SOH 0.8: R0 x1.8) and a 35 % under-estimate together give ~x6.9 on R0.
inline constexpr double kJumpResistanceFactor = 6.0;
}  // namespace sup

template <class S>
struct SupervisorConfig {
  // Graded voltage limits on the accepted measured voltage [V].
  S v_operating_volt = S(sup::kOperatingVolt);
  S v_recommended_volt = S(sup::kRecommendedVolt);
  S v_maximum_volt = S(sup::kMaximumVolt);
  S derate_ohm = S(0.1);  ///< headroom resistance of the derating law [Ohm]
  // Charge temperature window [degC].
  S t_min_charge_c = S(sup::kChargeTempMinC);
  S t_max_charge_c = S(sup::kChargeTempMaxC);
  // Physical bounds of the readings.
  S v_min_plaus_volt = S(2.0);   ///< below any Li-ion discharge cut-off
  S v_max_plaus_volt = S(5.0);   ///< above any Li-ion charge voltage
  S i_abs_max_plaus_amp = S(10); ///< |I| beyond this cannot come from the charger
  S t_min_plaus_c = S(-40);
  S t_max_plaus_c = S(100);
  S soc_min_plaus = S(-0.05);
  S soc_max_plaus = S(1.05);
  // Jump bounds.
  S r_jump_ohm = S(0.5);             ///< largest plausible cell resistance [Ohm]
  S dv_rate_volt_per_s = S(0.01);    ///< V change at constant current (OCV + RC relaxation)
  S dt_rate_k_per_s = S(0.2);        ///< cell temperature change
  S i_tol_amp = S(0.1);              ///< charger current accuracy
  S soc_tol = S(0.01);               ///< SOC estimate vs coulomb counting
  S sigma_v_volt = S(paper::kSigmaV_v);  ///< sensor noise, 1 sigma
  S sigma_i_amp = S(paper::kSigmaI_a);
  S sigma_t_c = S(paper::kSigmaT_c);
  S sigma_soc = S(paper::kSigmaSoc);
  S noise_k = S(6);                  ///< noise margin in sigmas
  // Model consistency.
  S model_tol_volt = S(0.1);
  S model_r_ohm = S(0.5);
  // Debounce thresholds [steps].
  int debounce = 3;
  int model_debounce = 30;
  bool frozen_check = true;  ///< only on channels whose sigma > 0
};

/// Defaults for a believed model, charge and sensor noise (sigmas of 1 step).
template <class S>
SupervisorConfig<S> supervisor_defaults(const EcmModel<S>& m, const ChargeContext<S>& ctx, S sigma_v, S sigma_i,
                                        S sigma_t, S sigma_soc) noexcept {
  SupervisorConfig<S> c;
  c.v_operating_volt = ctx.v_target_volt;
  c.derate_ohm = S(sup::kDerateResistanceFactor) * m.r0_ohm;
  c.r_jump_ohm = S(sup::kJumpResistanceFactor) * (m.r0_ohm + m.r1_ohm + m.r2_ohm);
  c.model_r_ohm = c.r_jump_ohm;
  c.i_abs_max_plaus_amp = S(2) * ctx.i_max_amp;
  c.sigma_v_volt = sigma_v;
  c.sigma_i_amp = sigma_i;
  c.sigma_t_c = sigma_t;
  c.sigma_soc = sigma_soc;
  return c;
}

/// The same configuration in another scalar type (double <-> float).
template <class To, class From>
SupervisorConfig<To> convert_supervisor_config(const SupervisorConfig<From>& c) noexcept {
  SupervisorConfig<To> o;
  o.v_operating_volt = static_cast<To>(c.v_operating_volt);
  o.v_recommended_volt = static_cast<To>(c.v_recommended_volt);
  o.v_maximum_volt = static_cast<To>(c.v_maximum_volt);
  o.derate_ohm = static_cast<To>(c.derate_ohm);
  o.t_min_charge_c = static_cast<To>(c.t_min_charge_c);
  o.t_max_charge_c = static_cast<To>(c.t_max_charge_c);
  o.v_min_plaus_volt = static_cast<To>(c.v_min_plaus_volt);
  o.v_max_plaus_volt = static_cast<To>(c.v_max_plaus_volt);
  o.i_abs_max_plaus_amp = static_cast<To>(c.i_abs_max_plaus_amp);
  o.t_min_plaus_c = static_cast<To>(c.t_min_plaus_c);
  o.t_max_plaus_c = static_cast<To>(c.t_max_plaus_c);
  o.soc_min_plaus = static_cast<To>(c.soc_min_plaus);
  o.soc_max_plaus = static_cast<To>(c.soc_max_plaus);
  o.r_jump_ohm = static_cast<To>(c.r_jump_ohm);
  o.dv_rate_volt_per_s = static_cast<To>(c.dv_rate_volt_per_s);
  o.dt_rate_k_per_s = static_cast<To>(c.dt_rate_k_per_s);
  o.i_tol_amp = static_cast<To>(c.i_tol_amp);
  o.soc_tol = static_cast<To>(c.soc_tol);
  o.sigma_v_volt = static_cast<To>(c.sigma_v_volt);
  o.sigma_i_amp = static_cast<To>(c.sigma_i_amp);
  o.sigma_t_c = static_cast<To>(c.sigma_t_c);
  o.sigma_soc = static_cast<To>(c.sigma_soc);
  o.noise_k = static_cast<To>(c.noise_k);
  o.model_tol_volt = static_cast<To>(c.model_tol_volt);
  o.model_r_ohm = static_cast<To>(c.model_r_ohm);
  o.debounce = c.debounce;
  o.model_debounce = c.model_debounce;
  o.frozen_check = c.frozen_check;
  return o;
}

/// What check_supervisor_config() finds wrong first (no exceptions in the core).
enum class SupervisorConfigError : int {
  kOk = 0,
  kNotFinite,                     ///< a parameter is NaN or infinite
  kOperatingNotBelowRecommended,  ///< v_operating_volt >= v_recommended_volt
  kRecommendedNotBelowMaximum,    ///< v_recommended_volt >= v_maximum_volt
  kPlausibleVoltageRange,         ///< not v_min_plaus < v_operating and v_maximum < v_max_plaus
  kChargeTemperatureOrder,        ///< t_min_charge_c >= t_max_charge_c
  kPlausibleTemperatureRange,     ///< not t_min_plaus < t_min_charge and t_max_charge < t_max_plaus
  kPlausibleSocRange,             ///< not soc_min_plaus < 0 and 1 < soc_max_plaus
  kNonPositive,                   ///< a resistance, rate, tolerance or bound <= 0, a sigma or noise_k < 0
  kDebounce,                      ///< a debounce threshold outside [1, 65535]
};

inline const char* to_cstring(SupervisorConfigError e) noexcept {
  switch (e) {
    case SupervisorConfigError::kOk: return "ok";
    case SupervisorConfigError::kNotFinite: return "a parameter is not finite";
    case SupervisorConfigError::kOperatingNotBelowRecommended:
      return "v_operating_volt must be below v_recommended_volt (operating < recommended < maximum)";
    case SupervisorConfigError::kRecommendedNotBelowMaximum:
      return "v_recommended_volt must be below v_maximum_volt (operating < recommended < maximum)";
    case SupervisorConfigError::kPlausibleVoltageRange:
      return "the plausible voltage range must contain the limits (v_min_plaus_volt < v_operating_volt, "
             "v_maximum_volt < v_max_plaus_volt)";
    case SupervisorConfigError::kChargeTemperatureOrder: return "t_min_charge_c must be below t_max_charge_c";
    case SupervisorConfigError::kPlausibleTemperatureRange:
      return "the plausible temperature range must contain the charge window (t_min_plaus_c < t_min_charge_c, "
             "t_max_charge_c < t_max_plaus_c)";
    case SupervisorConfigError::kPlausibleSocRange: return "the plausible SOC range must contain [0, 1]";
    case SupervisorConfigError::kNonPositive:
      return "resistances, rates, tolerances and current bound must be > 0, sigmas and noise_k >= 0";
    case SupervisorConfigError::kDebounce: return "debounce thresholds must be in [1, 65535]";
  }
  return "unknown";
}

template <class S>
SupervisorConfigError check_supervisor_config(const SupervisorConfig<S>& c) noexcept {
  const S vals[] = {c.v_operating_volt, c.v_recommended_volt, c.v_maximum_volt, c.derate_ohm, c.t_min_charge_c,
                    c.t_max_charge_c,   c.v_min_plaus_volt,   c.v_max_plaus_volt, c.i_abs_max_plaus_amp,
                    c.t_min_plaus_c,    c.t_max_plaus_c,      c.soc_min_plaus,  c.soc_max_plaus, c.r_jump_ohm,
                    c.dv_rate_volt_per_s, c.dt_rate_k_per_s,  c.i_tol_amp,      c.soc_tol,     c.sigma_v_volt,
                    c.sigma_i_amp,      c.sigma_t_c,          c.sigma_soc,      c.noise_k,     c.model_tol_volt,
                    c.model_r_ohm};
  for (S v : vals)
    if (!std::isfinite(static_cast<double>(v))) return SupervisorConfigError::kNotFinite;
  if (!(c.v_operating_volt < c.v_recommended_volt)) return SupervisorConfigError::kOperatingNotBelowRecommended;
  if (!(c.v_recommended_volt < c.v_maximum_volt)) return SupervisorConfigError::kRecommendedNotBelowMaximum;
  if (!(c.v_min_plaus_volt < c.v_operating_volt) || !(c.v_maximum_volt < c.v_max_plaus_volt))
    return SupervisorConfigError::kPlausibleVoltageRange;
  if (!(c.t_min_charge_c < c.t_max_charge_c)) return SupervisorConfigError::kChargeTemperatureOrder;
  if (!(c.t_min_plaus_c < c.t_min_charge_c) || !(c.t_max_charge_c < c.t_max_plaus_c))
    return SupervisorConfigError::kPlausibleTemperatureRange;
  if (!(c.soc_min_plaus < S(0)) || !(c.soc_max_plaus > S(1))) return SupervisorConfigError::kPlausibleSocRange;
  if (!(c.derate_ohm > 0) || !(c.r_jump_ohm > 0) || !(c.dv_rate_volt_per_s > 0) || !(c.dt_rate_k_per_s > 0) ||
      !(c.i_tol_amp > 0) || !(c.soc_tol > 0) || !(c.model_tol_volt > 0) || !(c.model_r_ohm >= 0) ||
      !(c.i_abs_max_plaus_amp > 0) || c.sigma_v_volt < 0 || c.sigma_i_amp < 0 || c.sigma_t_c < 0 ||
      c.sigma_soc < 0 || c.noise_k < 0)
    return SupervisorConfigError::kNonPositive;
  if (c.debounce < 1 || c.debounce > 65535 || c.model_debounce < 1 || c.model_debounce > 65535)
    return SupervisorConfigError::kDebounce;
  return SupervisorConfigError::kOk;
}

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
    a_env_ = static_cast<S>(std::exp(-static_cast<double>(ctx_.dt_s) / (4.0 * static_cast<double>(tau_max))));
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
    if (!(std::fabs(i - i_prev_) <= i_margin_)) fail |= sup_bit(kSupIJump);
    if (have_v_ref_) {
      evaluated |= sup_bit(kSupVJump);
      const S dv_allowed = std::fabs(i_prev_ - v_ref_i_) * cfg_.r_jump_ohm +
                           S(since_v_) * cfg_.dv_rate_volt_per_s * ctx_.dt_s + v_margin_;
      if (!(std::fabs(v - v_ref_) <= dv_allowed)) fail |= sup_bit(kSupVJump);
    }
    if (have_t_ref_) {
      evaluated |= sup_bit(kSupTJump);
      if (!(std::fabs(t - t_ref_) <= S(since_t_) * cfg_.dt_rate_k_per_s * ctx_.dt_s + t_margin_))
        fail |= sup_bit(kSupTJump);
    }
    if (have_soc_ref_) {
      evaluated |= sup_bit(kSupSocJump);
      if (!(std::fabs(soc - soc_cc_) <= soc_margin_)) fail |= sup_bit(kSupSocJump);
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
      const S ratio = std::fabs(v - v_model) / (cfg_.model_tol_volt + cfg_.model_r_ohm * i_env_);
      st_.model_residual_v = v - v_model;
      if (std::fabs(v - v_model) > st_.model_residual_max_v) st_.model_residual_max_v = std::fabs(v - v_model);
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
    if (!std::isfinite(static_cast<double>(cur)) || cur < S(0) || cur > ctx_.i_max_amp) {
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
