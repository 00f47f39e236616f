// Fixed-capacity piecewise-linear lookup table (OCV as a function of SOC).
// 64 points keep a double K-R state under 8 KiB; calibrated tables are
// resampled to at most that many points.
// Part of the embeddable core: no heap, no exceptions, no I/O.
#pragma once
#include <cstddef>

#include "krbms/base/fmath.hpp"

namespace krbms {

/// (n - 1) / (x[n-1] - x[0]) when the strictly increasing grid x[0..n-1] is
/// evenly spaced to within 1e-6 of a spacing plus the rounding of S (a few
/// ulps of the grid's largest |x|), else 0 (see segment_index). The rounding
/// allowance matters for float: a 0.02-spaced SOC grid stored in float is
/// off its even points by up to ~3e-8 (1.5e-6 of a spacing), and without the
/// allowance every float table fell back to the bisection (six dependent
/// compare-and-move steps per lookup, two lookups per K-R step). The guess
/// is only a starting point: segment_index corrects it to the exact segment
/// either way, so the value looked up does not depend on this test.
template <class S>
S even_inv_spacing(const S* x, int n) noexcept {
  if (n < 2) return S(0);
  const double h = (static_cast<double>(x[n - 1]) - static_cast<double>(x[0])) / (n - 1);
  if (!(h > 0.0)) return S(0);
  const double ulp = sizeof(S) >= sizeof(double) ? 0x1.0p-52 : 0x1.0p-23;
  const double tol = 1e-6 * h + 8.0 * ulp * fm::fmax(fm::fabs(static_cast<double>(x[0])), fm::fabs(static_cast<double>(x[n - 1])));
  if (!(tol < 0.25 * h)) return S(0);  // a grid too fine for S to tell its points apart reliably
  for (int k = 1; k < n - 1; ++k)
    if (!(fm::fabs(static_cast<double>(x[k]) - (static_cast<double>(x[0]) + k * h)) <= tol)) return S(0);
  return static_cast<S>(1.0 / h);
}

/// The segment lo with x[lo] <= xq < x[lo + 1] of a strictly increasing grid,
/// for x[0] < xq < x[n-1]. On an evenly spaced grid (inv_spacing > 0 from
/// even_inv_spacing) the segment is guessed in O(1) and corrected by at most
/// a step or two; otherwise by bisection. Both find the same segment, so a
/// value interpolated on it is bit-identical either way.
template <class S>
int segment_index(const S* x, int n, S inv_spacing, S xq) noexcept {
  if (inv_spacing > S(0)) {
    int lo = static_cast<int>((xq - x[0]) * inv_spacing);
    lo = lo < 0 ? 0 : (lo > n - 2 ? n - 2 : lo);
    while (lo > 0 && x[lo] > xq) --lo;
    while (lo < n - 2 && x[lo + 1] <= xq) ++lo;
    return lo;
  }
  int lo = 0, hi = n - 1;  // invariant x[lo] <= xq < x[hi]
  while (hi - lo > 1) {
    const int mid = (lo + hi) / 2;
    if (x[mid] <= xq) lo = mid; else hi = mid;
  }
  return lo;
}

/// y(x) by linear interpolation on a strictly increasing grid x[0..n-1],
/// held constant outside [x0, x_{n-1}] (the OCV beyond the calibrated range
/// is not extrapolated). Capacity is a compile-time constant so the table can
/// live inside a controller's plain state struct.
template <class S, int kCapacity = 64>
struct Lut {
  static_assert(kCapacity >= 2, "a table needs two points");
  int n = 0;
  S x[kCapacity] = {};
  S y[kCapacity] = {};
  S inv_spacing = 0;  ///< even_inv_spacing(x, n): O(1) segment search when > 0

  /// Loads a table; returns false (and leaves the table empty) when the size
  /// is out of range, a value is not finite or x is not strictly increasing.
  template <class T>
  bool assign(const T* xs, const T* ys, int count) noexcept {
    n = 0;
    inv_spacing = S(0);
    if (count < 2 || count > kCapacity) return false;
    for (int k = 0; k < count; ++k) {
      if (!fm::isfinite(static_cast<double>(xs[k])) || !fm::isfinite(static_cast<double>(ys[k]))) return false;
      if (k > 0 && !(xs[k] > xs[k - 1])) return false;
      x[k] = static_cast<S>(xs[k]);
      y[k] = static_cast<S>(ys[k]);
    }
    n = count;
    inv_spacing = even_inv_spacing(x, n);
    return true;
  }

  /// Interpolated value; NaN input gives y at the lower end (never NaN out).
  S operator()(S xq) const noexcept {
    if (!(xq > x[0])) return y[0];  // also catches NaN
    if (xq >= x[n - 1]) return y[n - 1];
    const int lo = segment(xq), hi = lo + 1;
    const S t = (xq - x[lo]) / (x[hi] - x[lo]);
    return y[lo] + t * (y[hi] - y[lo]);
  }

  /// Slope dy/dx of the segment that contains xq (0 outside the table).
  S slope(S xq) const noexcept {
    if (!(xq > x[0]) || xq >= x[n - 1]) return S(0);
    const int lo = segment(xq), hi = lo + 1;
    return (y[hi] - y[lo]) / (x[hi] - x[lo]);
  }

  int segment(S xq) const noexcept { return segment_index(x, n, inv_spacing, xq); }
};

}  // namespace krbms
