// The one controller interface (spec §5) and the data it exchanges.
//
// Part of the embeddable core: header-only templates on the scalar type S
// (float or double), no heap use after construction, no exceptions, no RTTI
// needed, no I/O. Every step() is noexcept and returns a finite current in
// [0, I_max] whatever it is fed (NaN, +-Inf included).
#pragma once
#include <cstdint>
#include <limits>

#include "krbms/base/fmath.hpp"
#include "krbms/base/lut.hpp"

namespace krbms {

/// What the controller reads each step (spec §3): noisy terminal voltage,
/// current, cell temperature and an SOC estimate. Charge current positive.
template <class S>
struct Measurement {
  S time_s = 0;
  S v_volt = 0;
  S i_amp = 0;
  S temp_c = 0;
  S soc = 0;
};

/// The controller's own (mismatched) equivalent-circuit model.
template <class S>
struct EcmModel {
  S r0_ohm = 0;   ///< believed ohmic resistance R_int,m
  S r1_ohm = 0;
  S c1_farad = 0;
  S r2_ohm = 0;
  S c2_farad = 0;
  S q_ah = 0;     ///< believed capacity
  Lut<S> ocv;     ///< believed OCV(SOC)
};

/// Fixed facts of one charge that every controller is configured with.
template <class S>
struct ChargeContext {
  S v_target_volt = S(4.2);
  S i_max_amp = 0;   ///< charger limit (the CC target current)
  S dt_s = S(1);     ///< control period
  S soh_est = S(1);  ///< the BMS's SOH estimate (a K-R feature)
};

/// Status bits of one step.
enum StepFlag : std::uint32_t {
  kFlagBadInput = 1u << 0,      ///< a measurement was not finite: 0 A applied, learning skipped
  kFlagIkSatHigh = 1u << 1,     ///< K step asked for more than I_max
  kFlagIkSatLow = 1u << 2,      ///< K step asked for less than 0 A
  kFlagRClamped = 1u << 3,      ///< |R| hit R_max
  kFlagRefit = 1u << 4,         ///< ridge refit this step
  kFlagRefitFailed = 1u << 5,   ///< refit failed; previous weights kept
  kFlagCv = 1u << 6,            ///< CC-CV: in constant-voltage mode
  kFlagRateLimited = 1u << 7,   ///< MPC: rate limit active
};

/// What one step returns: the current to apply and its parts.
template <class S>
struct StepResult {
  S current_a = 0;  ///< I applied, in [0, I_max]
  S i_k_a = 0;      ///< K-step current (after saturation)
  S r_a = 0;        ///< learned correction R (0 for methods without one)
  S ek_v = 0;       ///< causal one-step residual eK (0 when not computed)
  S soc_obs = 0;    ///< the controller's SOC (observer state, or the reading)
  std::uint32_t flags = 0;
};

struct ControllerCounters {
  std::uint32_t steps = 0;
  std::uint32_t refits = 0;
  std::uint32_t refit_failures = 0;
  std::uint32_t bad_inputs = 0;
};

/// The same model in another scalar type (double <-> float).
template <class To, class From>
EcmModel<To> convert_model(const EcmModel<From>& m) noexcept {
  EcmModel<To> o;
  o.r0_ohm = static_cast<To>(m.r0_ohm);
  o.r1_ohm = static_cast<To>(m.r1_ohm);
  o.c1_farad = static_cast<To>(m.c1_farad);
  o.r2_ohm = static_cast<To>(m.r2_ohm);
  o.c2_farad = static_cast<To>(m.c2_farad);
  o.q_ah = static_cast<To>(m.q_ah);
  o.ocv.assign(m.ocv.x, m.ocv.y, m.ocv.n);
  return o;
}

template <class To, class From>
ChargeContext<To> convert_context(const ChargeContext<From>& c) noexcept {
  ChargeContext<To> o;
  o.v_target_volt = static_cast<To>(c.v_target_volt);
  o.i_max_amp = static_cast<To>(c.i_max_amp);
  o.dt_s = static_cast<To>(c.dt_s);
  o.soh_est = static_cast<To>(c.soh_est);
  return o;
}

template <class To, class From>
Measurement<To> convert_measurement(const Measurement<From>& m) noexcept {
  Measurement<To> o;
  o.time_s = static_cast<To>(m.time_s);
  o.v_volt = static_cast<To>(m.v_volt);
  o.i_amp = static_cast<To>(m.i_amp);
  o.temp_c = static_cast<To>(m.temp_c);
  o.soc = static_cast<To>(m.soc);
  return o;
}

/// Result codes of a controller's configuration check (no exceptions in the core).
enum class ConfigStatus : int {
  kOk = 0,
  kBadModel,        ///< a believed R, C or Q is not finite and > 0, or the OCV table is empty
  kBadContext,      ///< V_target, I_max or dt not finite and > 0, SOH outside (0, 1.2]
  kBadParameter,    ///< a method-specific parameter out of range
};

template <class S>
inline bool finite_positive(S v) noexcept {
  return fm::isfinite(static_cast<double>(v)) && v > S(0);
}

template <class S>
inline ConfigStatus check_model_context(const EcmModel<S>& m, const ChargeContext<S>& c) noexcept {
  if (!finite_positive(m.r0_ohm) || !finite_positive(m.r1_ohm) || !finite_positive(m.c1_farad) ||
      !finite_positive(m.r2_ohm) || !finite_positive(m.c2_farad) || !finite_positive(m.q_ah) || m.ocv.n < 2)
    return ConfigStatus::kBadModel;
  if (!finite_positive(c.v_target_volt) || !finite_positive(c.i_max_amp) || !finite_positive(c.dt_s) ||
      !finite_positive(c.soh_est) || c.soh_est > S(1.2))
    return ConfigStatus::kBadContext;
  return ConfigStatus::kOk;
}

/// Clamp to [lo, hi]; NaN maps to lo (the safe side for a charger).
template <class S>
inline S clamp_safe(S v, S lo, S hi) noexcept {
  if (!(v > lo)) return lo;  // NaN and v <= lo
  return v < hi ? v : hi;
}

template <class S>
inline bool all_finite(const Measurement<S>& m) noexcept {
  return fm::isfinite(static_cast<double>(m.v_volt)) && fm::isfinite(static_cast<double>(m.i_amp)) &&
         fm::isfinite(static_cast<double>(m.temp_c)) && fm::isfinite(static_cast<double>(m.soc));
}

/// The start of every controller's step(): counts the step; for a reading
/// with a non-finite field also counts a bad input, flags `out` (which stays
/// 0 A) and returns false -- the controller then advances its own state as
/// it must and returns `out`.
template <class S>
inline bool admit_reading(const Measurement<S>& m, ControllerCounters& c, StepResult<S>& out) noexcept {
  ++c.steps;
  if (all_finite(m)) return true;
  ++c.bad_inputs;
  out.flags = kFlagBadInput;
  return false;
}

/// What a controller estimates inside (issue 18: traces show it), read
/// after its step: the values that step used. NaN where the controller has
/// no such estimate (CC-CV estimates nothing; only the EKF estimates R0
/// itself, K-OF and K-DO an extra resistance on top of the believed R0).
template <class S>
struct Estimates {
  static constexpr S kNone = std::numeric_limits<S>::quiet_NaN();
  S soc = kNone;          ///< its SOC (observer state, EKF state)
  S v_rc1_volt = kNone;   ///< its RC1 polarisation voltage
  S v_rc2_volt = kNone;   ///< its RC2 polarisation voltage
  S r0_ohm = kNone;       ///< the series resistance it now believes (EKF R0^; K-OF/K-DO R_int,m + r_x)
  S r_extra_ohm = kNone;  ///< r_x: identified resistance above the believed R_int,m (K-OF, K-DO, EKF)
  S offset_v = kNone;     ///< K-DO: the identified voltage offset d
  S gate = kNone;         ///< KR_gated: the gate's value (1: correction fully on)
};

/// One interface for every controller: adding a controller is one new class;
/// the simulator does not change.
template <class S>
class Controller {
 public:
  virtual ~Controller() = default;
  /// Back to the state before the first step of a charge. Never allocates.
  virtual void reset() noexcept = 0;
  /// One control period: measurements in, current out. Never allocates,
  /// throws or prints; the current is finite and in [0, I_max].
  virtual StepResult<S> step(const Measurement<S>& m) noexcept = 0;
  virtual ControllerCounters counters() const noexcept = 0;
  /// Its internal estimates after the last step (NaN: not estimated). Never allocates.
  virtual Estimates<S> estimates() const noexcept { return {}; }
};

}  // namespace krbms
