// The few <cmath> functions that krbms's inline header code needs (the
// controllers' steps, the plant, the noise), as krbms::fm::exp, ...
//
// Why not <cmath>: it preprocesses to about 10 000 lines, and the headers
// every translation unit includes (controller.hpp, plant.hpp, simulate.hpp)
// used to pull it in for a handful of calls (issue 26 item 4: a 19-line job
// file preprocessed to 65 000 lines). A .cpp file that computes includes
// <cmath> itself.
//
// On GCC and Clang these are the compiler's builtins, which is what <cmath>'s
// std::exp, std::isfinite, ... are there (libstdc++ implements std::exp(float)
// as __builtin_expf, std::isfinite as __builtin_isfinite; std::exp(double) is
// ::exp, which the compiler treats as the same builtin): the same
// instructions or the same libm call, so results are bit-identical to the
// std:: calls. Any other compiler gets <cmath> itself.
#pragma once

#if defined(__GNUC__) || defined(__clang__)

namespace krbms::fm {

inline bool isfinite(double x) noexcept { return __builtin_isfinite(x); }
inline bool isfinite(float x) noexcept { return __builtin_isfinite(x); }
inline bool isnan(double x) noexcept { return __builtin_isnan(x); }
inline bool isnan(float x) noexcept { return __builtin_isnan(x); }
inline double fabs(double x) noexcept { return __builtin_fabs(x); }
inline float fabs(float x) noexcept { return __builtin_fabsf(x); }
inline double exp(double x) noexcept { return __builtin_exp(x); }
inline float exp(float x) noexcept { return __builtin_expf(x); }
inline double log(double x) noexcept { return __builtin_log(x); }
inline float log(float x) noexcept { return __builtin_logf(x); }
inline double sqrt(double x) noexcept { return __builtin_sqrt(x); }
inline float sqrt(float x) noexcept { return __builtin_sqrtf(x); }
inline double fmin(double x, double y) noexcept { return __builtin_fmin(x, y); }
inline float fmin(float x, float y) noexcept { return __builtin_fminf(x, y); }
inline double fmax(double x, double y) noexcept { return __builtin_fmax(x, y); }
inline float fmax(float x, float y) noexcept { return __builtin_fmaxf(x, y); }

}  // namespace krbms::fm

#else

#include <cmath>

namespace krbms::fm {
using std::exp;
using std::fabs;
using std::fmax;
using std::fmin;
using std::isfinite;
using std::isnan;
using std::log;
using std::sqrt;
}  // namespace krbms::fm

#endif

namespace krbms::fm {

/// std::min and std::max as <algorithm> defines them ((b < a) ? b : a and
/// (a < b) ? b : a): the same operand on ties and with NaN.
template <class T>
constexpr const T& min(const T& a, const T& b) noexcept {
  return (b < a) ? b : a;
}
template <class T>
constexpr const T& max(const T& a, const T& b) noexcept {
  return (a < b) ? b : a;
}

}  // namespace krbms::fm
