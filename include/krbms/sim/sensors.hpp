// Sensor model (spec §3): each reading is the true value plus independent
// Gaussian noise. Exactly four normals are drawn per step, in a fixed order
// (V, I, T, SOC), whatever the controller does, so the noise sequence of a
// trial is independent of the method.
#pragma once
#include <cstddef>
#include <cstdint>
#include <vector>

#include "krbms/base/constants.hpp"
#include "krbms/control/controller.hpp"
#include "krbms/base/rng.hpp"

namespace krbms {

struct SensorNoise {
  double sigma_v_volt = paper::kSigmaV_v;
  double sigma_i_amp = paper::kSigmaI_a;
  double sigma_t_c = paper::kSigmaT_c;
  double sigma_soc = paper::kSigmaSoc;
  double scale = 1.0;  ///< multiplies every sigma (noise experiment: 1x, 2x, 4x)
};

/// True values at a sample instant.
struct TrueReading {
  double time_s, v_volt, i_amp, temp_c, soc;
};

/// Normals per sensor reading (V, I, T, SOC).
inline constexpr std::size_t kNormalsPerReading = 4;

/// One noisy measurement from four standard normals z = (V, I, T, SOC).
inline Measurement<double> measure(const TrueReading& t, const SensorNoise& n, const double* z) noexcept {
  Measurement<double> m;
  m.time_s = t.time_s;
  m.v_volt = t.v_volt + n.scale * n.sigma_v_volt * z[0];
  m.i_amp = t.i_amp + n.scale * n.sigma_i_amp * z[1];
  m.temp_c = t.temp_c + n.scale * n.sigma_t_c * z[2];
  m.soc = t.soc + n.scale * n.sigma_soc * z[3];
  return m;
}

/// Draws one noisy measurement; advances `rng` by exactly four normals.
inline Measurement<double> measure(const TrueReading& t, const SensorNoise& n, Rng& rng) noexcept {
  const double z[4] = {rng.normal(), rng.normal(), rng.normal(), rng.normal()};  // in this order
  return measure(t, n, z);
}

/// The same normals as four rng.normal() calls per reading, drawn a block of
/// readings ahead: consecutive normals do not depend on each other, so the
/// logarithm, division and square root of many draws overlap instead of
/// sitting on the simulation step's critical path. Bit-identical to measure()
/// with the Rng (the draws beyond the last reading are simply not used).
class SensorNormals {
 public:
  explicit SensorNormals(Rng& rng) noexcept : rng_(rng) {}
  /// The four normals of the next reading.
  const double* next() noexcept {
    if (pos_ == kSize) {
      rng_.fill_normals(z_, kSize);
      pos_ = 0;
    }
    const double* z = z_ + pos_;
    pos_ += kNormalsPerReading;
    return z;
  }

 private:
  static constexpr std::size_t kSize = kNormalsPerReading * 64;
  Rng& rng_;
  double z_[kSize];
  std::size_t pos_ = kSize;
};

/// The sensor normals of one noise seed, drawn once: every method of a trial
/// reads the same noise realization (spec §3), so the charges of a trial can
/// share one tape instead of each drawing it again. z holds the first
/// z.size() values of Rng(seed).normal(), in order.
struct NoiseTape {
  std::uint64_t seed = 0;
  std::vector<double> z;
  std::size_t readings() const noexcept { return z.size() / kNormalsPerReading; }
};

inline NoiseTape draw_noise_tape(std::uint64_t seed, std::size_t readings) {
  NoiseTape t;
  t.seed = seed;
  t.z.resize(readings * kNormalsPerReading);
  Rng rng(seed);
  rng.fill_normals(t.z.data(), t.z.size());
  return t;
}

}  // namespace krbms
