// Private to src/sim: a controller's charge as one step of a protocol
// (protocol_run.cpp), run by simulate()'s own closed loop (simulate.cpp), so
// that "Charge with kdo until 80 % SOC" is the same charge as simulate().
#pragma once
#include <cstdint>
#include <cstring>
#include <functional>
#include <vector>

#include "krbms/sim/protocol.hpp"
#include "krbms/sim/sensors.hpp"

namespace krbms {

/// The sensor readings of a protocol: one noise stream, four normals a
/// reading, in order. A step that ends on a reading (an until condition met)
/// gives its normals back, so the next step, starting at the same instant,
/// reads the same values.
class ProtocolNoise {
 public:
  explicit ProtocolNoise(Rng& rng) : normals_(rng) {}
  const double* next() {
    if (held_) {
      held_ = false;
      return z_;
    }
    last_ = normals_.next();
    return last_;
  }
  /// The reading last returned by next() is read again by the next next().
  void give_back() {
    if (last_ != z_) std::memcpy(z_, last_, sizeof z_);
    last_ = z_;
    held_ = true;
  }

 private:
  SensorNormals normals_;
  double z_[kNormalsPerReading] = {};
  const double* last_ = z_;
  bool held_ = false;
};

/// The sensors of simulate() (spec §3) with the scenario's biases (issue 17)
/// and sensor errors (issue 27, A47): the voltage offset, the current
/// sensor's (1 + gain) I + bias, and `soc_drift`, what the BMS's SOC estimate
/// has counted of the current sensor's error so far.
inline Measurement<double> read_sensors(const TrueReading& truth, const SensorNoise& noise, const double* z,
                                        const Scenario& sc, double soc_drift = 0.0) {
  Measurement<double> m = measure(truth, noise, z);
  m.soc += sc.soc_bias;  // +0.0 leaves a reading bit-identical
  m.temp_c += sc.temp_bias_c;
  m.v_volt += sc.v_sensor_bias_v;
  if (sc.i_sensor_gain_frac != 0.0 || sc.i_sensor_bias_a != 0.0)  // (a -0.0 reading stays -0.0 without them)
    m.i_amp += sc.i_sensor_gain_frac * truth.i_amp + sc.i_sensor_bias_a;
  if (soc_drift != 0.0) m.soc += soc_drift;
  return m;
}

/// How a controller step ran (what simulate()'s loop reads and writes
/// besides its request).
struct ChargeSegment {
  enum class End { kStopRule, kHorizon, kMaxSteps, kUntil, kSocLimit };
  // In.
  PlantState x;                ///< the state the step starts from (out: where it ended)
  double i_prev = 0.0;         ///< the current before it (the first reading's); out: the last applied
  ProtocolNoise* noise = nullptr;
  double stop_soc = 0.8;       ///< the stop rule's SOC (the step's "until X % SOC")
  std::uint32_t max_steps = 0; ///< the step's "for": at most this many intervals
  /// The step's measured conditions, asked on every reading after its first;
  /// returns the index of the condition met, or -1.
  std::function<int(const Measurement<double>&)> until;
  ProtocolTraceSink* trace = nullptr;  ///< the protocol's trace rows (not owned), or none
  std::uint32_t step_index = 0;
  // Out.
  End end = End::kHorizon;
  int until_met = -1;
  double energy_wh = 0.0;
};

/// The true SOC beyond [0, 1] under a current driving it further (protocol_run.cpp).
bool past_limit(double soc, double current_a);

/// simulate()'s closed loop from seg.x (simulate.cpp); req.scenario's stop
/// rule with seg.stop_soc. Validates like simulate().
SimResult simulate_segment(const SimRequest& req, ChargeSegment& seg);

}  // namespace krbms
