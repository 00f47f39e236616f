// The safety supervisor's configuration, in the embeddable core: its checks,
// the graded voltage levels, SupervisorConfig with its defaults, conversion
// between scalar types and the configuration check. The supervisor itself
// (control/supervisor.hpp) includes this; a header that only carries a
// configuration (sim/simulate.hpp's SimRequest) includes this alone.
#pragma once
#include <cstdint>

#include "krbms/base/constants.hpp"
#include "krbms/base/fmath.hpp"
#include "krbms/control/controller.hpp"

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
    if (!fm::isfinite(static_cast<double>(v))) return SupervisorConfigError::kNotFinite;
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

}  // namespace krbms
