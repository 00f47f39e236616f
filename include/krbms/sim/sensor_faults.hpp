// Sensor faults (issue 8; docs/safety.md): each fault corrupts one channel of
// the noisy reading from an onset for a duration.
//
// Faults are applied to the output of measure(), so the clean noise stream
// (exactly four normals per step, V, I, T, SOC) is never touched and a run
// without faults is bit-identical to one from before faults existed. A
// fault's own randomness (spike times and signs, fuzz events) comes from a
// separate generator seeded by `fault_seed`; its draws depend only on the
// step index and the fault, never on the readings or on the controller, so
// every method of a trial sees the same fault realization.
//
// Host side only (uses std::vector): the firmware core never injects faults.
#pragma once
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "krbms/base/fmath.hpp"
#include "krbms/control/controller.hpp"
#include "krbms/base/rng.hpp"

namespace krbms {

enum class SensorChannel : int { kVoltage = 0, kCurrent = 1, kTemperature = 2, kSoc = 3 };
inline constexpr int kSensorChannels = 4;

enum class FaultKind : int {
  kDropoutNan = 0,    ///< the channel reads NaN (a lost sample)
  kDropoutStale = 1,  ///< the channel repeats the last reading delivered before the onset
  kStuck = 2,         ///< the channel reads `magnitude`; NaN magnitude: the reading at the onset, frozen
  kSpike = 3,         ///< each step with probability rate_per_s dt: reading +- magnitude (random sign)
  kOffset = 4,        ///< reading + magnitude, a step (V/I bias, SOC-estimate jump, temperature offset)
  kDrift = 5,         ///< reading + magnitude min(1, (t - onset) / ramp_s): a slow bias
  kFuzz = 6,          ///< each step with probability rate_per_s dt, a random event on a random channel
};
inline constexpr int kFaultKinds = 7;

/// One fault. Units are the channel's: V, A, degC, SOC fraction.
struct SensorFault {
  FaultKind kind = FaultKind::kOffset;
  SensorChannel channel = SensorChannel::kVoltage;
  double onset_s = 0.0;                                         ///< active on [onset, onset + duration)
  double duration_s = std::numeric_limits<double>::infinity();  ///< default: to the end of the charge
  double magnitude = 0.0;
  double rate_per_s = 0.0;  ///< spike, fuzz: events per second (probability per step = rate dt, at most 1)
  double ramp_s = 0.0;      ///< drift: time to reach `magnitude`
};

/// The faults of one run, applied in order.
struct FaultPlan {
  std::vector<SensorFault> faults;
  bool empty() const { return faults.empty(); }
};

const char* to_string(FaultKind k);
const char* to_string(SensorChannel c);
/// Throw InputError listing the known names when `name` is unknown.
FaultKind parse_fault_kind(const std::string& name, const std::string& where);
SensorChannel parse_sensor_channel(const std::string& name, const std::string& where);
/// Throws InputError "<where>: <field> = <value>: <problem>" for an impossible fault.
void validate(const SensorFault& f, const std::string& where);

inline double& channel_value(Measurement<double>& m, SensorChannel c) noexcept {
  switch (c) {
    case SensorChannel::kVoltage: return m.v_volt;
    case SensorChannel::kCurrent: return m.i_amp;
    case SensorChannel::kTemperature: return m.temp_c;
    case SensorChannel::kSoc: break;
  }
  return m.soc;
}

/// Applies a FaultPlan to successive readings. Deterministic in (plan, seed).
class FaultInjector {
 public:
  /// Fuzz event amplitudes per channel (V, A, K, SOC): spikes up to this, stuck values within +-2x of it around 0.
  static constexpr double kFuzzScale[kSensorChannels] = {1.0, 10.0, 50.0, 1.0};
  static constexpr double kFuzzHuge = 1e30;  ///< a finite but absurd reading
  static constexpr int kFuzzMaxHoldSteps = 20;

  FaultInjector(const FaultPlan& plan, std::uint64_t seed) : plan_(plan), rng_(seed), state_(plan.faults.size()) {}

  /// Corrupts `m` (sampled at m.time_s, control period dt_s) in place. Call
  /// once per step, in time order. Returns true when any fault was active.
  bool apply(Measurement<double>& m, double dt_s) noexcept {
    if (plan_.faults.empty()) return false;  // clean sensors: nothing to corrupt or to remember
    bool any = false;
    for (std::size_t k = 0; k < plan_.faults.size(); ++k) {
      const SensorFault& f = plan_.faults[k];
      State& s = state_[k];
      const bool active = m.time_s >= f.onset_s && m.time_s - f.onset_s < f.duration_s;
      if (!active) continue;
      any = true;
      ++s.active_steps;
      double& x = channel_value(m, f.channel);
      const double p = fm::fmin(1.0, f.rate_per_s * dt_s);
      switch (f.kind) {
        case FaultKind::kDropoutNan:
          x = std::numeric_limits<double>::quiet_NaN();
          break;
        case FaultKind::kDropoutStale:
          if (!s.captured) {
            s.value = have_last_ ? last_[static_cast<int>(f.channel)] : x;
            s.captured = true;
          }
          x = s.value;
          break;
        case FaultKind::kStuck:
          if (!s.captured) {
            s.value = fm::isnan(f.magnitude) ? x : f.magnitude;
            s.captured = true;
          }
          x = s.value;
          break;
        case FaultKind::kSpike: {
          const double u = rng_.uniform(), sign = rng_.uniform();  // two draws every active step
          if (u < p) x += sign < 0.5 ? -f.magnitude : f.magnitude;
          break;
        }
        case FaultKind::kOffset:
          x += f.magnitude;
          break;
        case FaultKind::kDrift:
          x += f.magnitude * fm::fmin(1.0, (m.time_s - f.onset_s) / f.ramp_s);
          break;
        case FaultKind::kFuzz:
          fuzz(m, s, p);
          break;
      }
    }
    for (int c = 0; c < kSensorChannels; ++c) last_[c] = channel_value(m, static_cast<SensorChannel>(c));
    have_last_ = true;
    return any;
  }

  /// Steps fault k of the plan was active so far (it fired when > 0).
  std::uint32_t active_steps(std::size_t k) const noexcept { return state_[k].active_steps; }

 private:
  struct State {
    std::uint32_t active_steps = 0;
    bool captured = false;
    double value = 0.0;
    int hold_left = 0;  // fuzz: steps left of a stuck/stale event
    int hold_channel = 0;
  };

  void fuzz(Measurement<double>& m, State& s, double p) noexcept {
    // Five draws every active step, whatever happens: the stream stays aligned.
    const double u_event = rng_.uniform(), u_channel = rng_.uniform(), u_type = rng_.uniform(), u_a = rng_.uniform(),
                 u_b = rng_.uniform();
    if (s.hold_left > 0) {  // an ongoing stuck/stale event
      channel_value(m, static_cast<SensorChannel>(s.hold_channel)) = s.value;
      --s.hold_left;
      return;
    }
    if (!(u_event < p)) return;
    const int c = static_cast<int>(u_channel * kSensorChannels) % kSensorChannels;
    double& x = channel_value(m, static_cast<SensorChannel>(c));
    const int type = static_cast<int>(u_type * 8) % 8;
    const double scale = kFuzzScale[c];
    switch (type) {
      case 0: x = std::numeric_limits<double>::quiet_NaN(); break;
      case 1: x = std::numeric_limits<double>::infinity(); break;
      case 2: x = -std::numeric_limits<double>::infinity(); break;
      case 3: x = u_a < 0.5 ? kFuzzHuge : -kFuzzHuge; break;
      case 4:
      case 5: x += (u_a < 0.5 ? -1.0 : 1.0) * scale * u_b; break;  // spike
      case 6:                                                     // stuck at a random value
        s.value = (4.0 * u_a - 2.0) * scale;
        s.hold_channel = c;
        s.hold_left = 1 + static_cast<int>(u_b * (kFuzzMaxHoldSteps - 1));
        x = s.value;
        break;
      default:  // stale: the previous reading repeated
        s.value = have_last_ ? last_[c] : x;
        s.hold_channel = c;
        s.hold_left = 1 + static_cast<int>(u_b * (kFuzzMaxHoldSteps - 1));
        x = s.value;
        break;
    }
  }

  FaultPlan plan_;
  Rng rng_;
  std::vector<State> state_;
  double last_[kSensorChannels] = {};
  bool have_last_ = false;
};

}  // namespace krbms
