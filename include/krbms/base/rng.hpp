// Deterministic random numbers, passed in explicitly (never global).
// xoshiro256** (Blackman & Vigna 2018, https://prng.di.unimi.it/) seeded by
// SplitMix64; normals by Marsaglia's polar method. Written here rather than taken from
// <random> because std::normal_distribution differs between standard
// libraries, and a trial must replay bit-identically everywhere.
#pragma once
#include <cstddef>
#include <cstdint>
#include <string>

#include "krbms/base/fmath.hpp"
#include "krbms/base/splitmix.hpp"

namespace krbms {

/// FNV-1a 64-bit hash of a name (stable across platforms and runs).
inline std::uint64_t fnv1a64(const std::string& s) noexcept {
  std::uint64_t h = 0xCBF29CE484222325ULL;
  for (unsigned char c : s) {
    h ^= c;
    h *= 0x100000001B3ULL;
  }
  return h;
}

class Rng {
 public:
  explicit Rng(std::uint64_t seed) noexcept {
    std::uint64_t x = seed;
    for (auto& w : s_) w = splitmix64(x);
  }
  std::uint64_t next_u64() noexcept {
    const std::uint64_t result = rotl(s_[1] * 5, 7) * 9;
    const std::uint64_t t = s_[1] << 17;
    s_[2] ^= s_[0];
    s_[3] ^= s_[1];
    s_[1] ^= s_[2];
    s_[0] ^= s_[3];
    s_[2] ^= t;
    s_[3] = rotl(s_[3], 45);
    return result;
  }
  /// Uniform in (0, 1): 53 random bits, never exactly 0.
  double uniform() noexcept {
    // 53 bits fit a signed 64-bit integer: its conversion is one instruction
    // (an unsigned one is not, before AVX-512), and exact either way.
    return (static_cast<double>(static_cast<std::int64_t>(next_u64() >> 11)) + 0.5) * 0x1.0p-53;
  }
  /// Standard normal by Marsaglia's polar method (Marsaglia & Bray 1964):
  /// no trigonometric calls; the second value of each pair is kept.
  double normal() noexcept {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    double u, v, s;
    polar_point(u, v, s);
    const double f = polar_scale(s);
    spare_ = v * f;
    has_spare_ = true;
    return u * f;
  }
  /// n normals, bit-identical to n calls of normal(), in two passes over
  /// chunks of pairs: first the accepted points (the branchy, cheap part),
  /// then their scale factors, whose logarithms, divisions and square roots
  /// do not depend on each other and so overlap in the pipeline.
  void fill_normals(double* out, std::size_t n) noexcept {
    std::size_t k = 0;
    if (n > 0 && has_spare_) {
      out[k++] = spare_;
      has_spare_ = false;
    }
    constexpr std::size_t kChunk = 32;  // pairs per pass (768 B of scratch)
    double us[kChunk], vs[kChunk], ss[kChunk];
    while (n - k >= 2) {
      const std::size_t pairs = fm::min(kChunk, (n - k) / 2);
      for (std::size_t p = 0; p < pairs; ++p) polar_point(us[p], vs[p], ss[p]);
      for (std::size_t p = 0; p < pairs; ++p) {
        const double f = polar_scale(ss[p]);
        out[k++] = us[p] * f;
        out[k++] = vs[p] * f;
      }
    }
    if (k < n) out[k] = normal();  // an odd count: the pair's second value stays the spare
  }

 private:
  /// The polar method's point (u, v), uniform in the unit disc without its
  /// centre, and s = u^2 + v^2 (rejection sampling from the square).
  void polar_point(double& u, double& v, double& s) noexcept {
    do {
      u = 2.0 * uniform() - 1.0;
      v = 2.0 * uniform() - 1.0;
      s = u * u + v * v;
    } while (s >= 1.0 || s == 0.0);
  }
  /// The factor that maps a point of the disc to two independent normals.
  static double polar_scale(double s) noexcept { return fm::sqrt(-2.0 * fm::log(s) / s); }
  static std::uint64_t rotl(std::uint64_t x, int k) noexcept { return (x << k) | (x >> (64 - k)); }
  std::uint64_t s_[4];
  double spare_ = 0.0;
  bool has_spare_ = false;
};

/// The documented seed schedule: the noise of trial k is a function of
/// (base seed, cell, scenario, trial) only -- never of the method -- so every
/// method of trial k reads the same noise realization (spec §3).
inline std::uint64_t trial_seed(std::uint64_t base_seed, const std::string& cell, const std::string& scenario,
                                std::uint64_t trial) noexcept {
  std::uint64_t x = base_seed;
  std::uint64_t h = splitmix64(x);
  x = h ^ fnv1a64(cell);
  h = splitmix64(x);
  x = h ^ fnv1a64(scenario);
  h = splitmix64(x);
  x = h ^ trial;
  return splitmix64(x);
}

}  // namespace krbms
