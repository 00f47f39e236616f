#include "krbms/sim/sensor_faults.hpp"

#include <cmath>

#include "krbms/sim/error.hpp"
#include "krbms/sim/validate.hpp"

namespace krbms {

namespace {
constexpr const char* kKindNames[kFaultKinds] = {"dropout_nan", "dropout_stale", "stuck", "spike",
                                                 "offset",      "drift",         "fuzz"};
constexpr const char* kChannelNames[kSensorChannels] = {"voltage", "current", "temperature", "soc"};
// Largest offset / spike / stuck value accepted per channel (V, A, K, SOC):
// beyond these a "fault" is no longer a sensor error but a different
// sensor. Stuck values may lie outside the physical range (a rail).
constexpr double kMaxMagnitude[kSensorChannels] = {10.0, 100.0, 200.0, 2.0};
constexpr double kMaxRatePerS = 1000.0;
}  // namespace

const char* to_string(FaultKind k) {
  const int i = static_cast<int>(k);
  return i >= 0 && i < kFaultKinds ? kKindNames[i] : "unknown";
}

const char* to_string(SensorChannel c) {
  const int i = static_cast<int>(c);
  return i >= 0 && i < kSensorChannels ? kChannelNames[i] : "unknown";
}

FaultKind parse_fault_kind(const std::string& name, const std::string& where) {
  std::string known;
  for (int k = 0; k < kFaultKinds; ++k) {
    if (name == kKindNames[k]) return static_cast<FaultKind>(k);
    known += (k ? ", " : "") + std::string(kKindNames[k]);
  }
  throw InputError(where + ": kind = \"" + clip_input(name) + "\": unknown fault kind (kinds: " + known + ")");
}

SensorChannel parse_sensor_channel(const std::string& name, const std::string& where) {
  std::string known;
  for (int k = 0; k < kSensorChannels; ++k) {
    if (name == kChannelNames[k]) return static_cast<SensorChannel>(k);
    known += (k ? ", " : "") + std::string(kChannelNames[k]);
  }
  throw InputError(where + ": channel = \"" + clip_input(name) + "\": unknown sensor channel (channels: " + known + ")");
}

void validate(const SensorFault& f, const std::string& where) {
  const int k = static_cast<int>(f.kind), c = static_cast<int>(f.channel);
  if (k < 0 || k >= kFaultKinds) fail_field(where, "kind", k, "unknown fault kind");
  if (c < 0 || c >= kSensorChannels) fail_field(where, "channel", c, "unknown sensor channel");
  require_nonnegative(where, "onset_s", f.onset_s);
  if (!(f.duration_s > 0.0)) fail_field(where, "duration_s", f.duration_s, "must be > 0 (or inf: to the end)");
  const double lim = kMaxMagnitude[c];
  const std::string unit = std::string(" (") + to_string(f.channel) + ")";
  switch (f.kind) {
    case FaultKind::kStuck:
      if (!std::isnan(f.magnitude)) require_range(where, "magnitude", f.magnitude, -lim, lim);
      break;
    case FaultKind::kSpike:
    case FaultKind::kOffset:
    case FaultKind::kDrift:
      require_range(where, "magnitude" + unit, f.magnitude, -lim, lim);
      break;
    default:
      require_finite(where, "magnitude", f.magnitude);
      break;
  }
  require_range(where, "rate_per_s", f.rate_per_s, 0.0, kMaxRatePerS);
  if ((f.kind == FaultKind::kSpike || f.kind == FaultKind::kFuzz) && !(f.rate_per_s > 0.0))
    fail_field(where, "rate_per_s", f.rate_per_s, std::string("must be > 0 for a ") + to_string(f.kind) + " fault");
  require_nonnegative(where, "ramp_s", f.ramp_s);
  if (f.kind == FaultKind::kDrift && !(f.ramp_s > 0.0))
    fail_field(where, "ramp_s", f.ramp_s, "must be > 0 for a drift fault");
}

}  // namespace krbms
