#pragma once
#include <cstdint>

namespace krbms {

/// SplitMix64 step (Steele, Lea & Flood 2014): a good 64-bit mixer, used to
/// seed generators and to draw the fixed reservoir.
inline std::uint64_t splitmix64(std::uint64_t& x) noexcept {
  std::uint64_t z = (x += 0x9E3779B97F4A7C15ULL);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}

}  // namespace krbms
