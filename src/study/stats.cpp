#include "krbms/study/stats.hpp"
#include "krbms/base/constants.hpp"

#include <algorithm>
#include <boost/math/distributions/students_t.hpp>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace krbms {

namespace {

double mean_of(const std::vector<double>& x) {
  double s = 0.0;
  for (double v : x) s += v;
  return s / static_cast<double>(x.size());
}

double sd_of(const std::vector<double>& x, double m) {
  double ss = 0.0;
  for (double v : x) ss += (v - m) * (v - m);
  return std::sqrt(ss / static_cast<double>(x.size() - 1));
}
}  // namespace

double student_t_two_sided_p(double t, double df) {
  if (std::isnan(t) || !(df > 0)) return kNaN;
  if (std::isinf(t)) return 0.0;
  const boost::math::students_t dist(df);
  return 2.0 * boost::math::cdf(boost::math::complement(dist, std::fabs(t)));
}

double student_t_quantile(double q, double df) {
  const boost::math::students_t dist(df);
  return boost::math::quantile(dist, q);
}

Summary summarize(const std::vector<double>& x) {
  Summary s;
  s.n = x.size();
  if (x.empty()) {
    s.mean = s.std = s.ci95_half = s.ci95_lo = s.ci95_hi = s.min = s.max = kNaN;
    return s;
  }
  s.mean = mean_of(x);
  s.min = *std::min_element(x.begin(), x.end());
  s.max = *std::max_element(x.begin(), x.end());
  if (x.size() < 2) {
    s.std = s.ci95_half = s.ci95_lo = s.ci95_hi = kNaN;
    return s;
  }
  s.std = sd_of(x, s.mean);
  const double n = static_cast<double>(x.size());
  s.ci95_half = student_t_quantile(0.975, n - 1.0) * s.std / std::sqrt(n);
  s.ci95_lo = s.mean - s.ci95_half;
  s.ci95_hi = s.mean + s.ci95_half;
  return s;
}

PairedTest paired_t_test(const std::vector<double>& a, const std::vector<double>& b) {
  if (a.size() != b.size()) throw std::invalid_argument("paired t-test: samples of different sizes");
  PairedTest r;
  r.n = a.size();
  if (a.empty()) {
    r.mean_a = r.mean_b = r.mean_diff = r.sd_diff = r.t = r.p = r.cohen_d = r.rel_change_pct = kNaN;
    return r;
  }
  std::vector<double> d(a.size());
  for (size_t k = 0; k < a.size(); ++k) d[k] = a[k] - b[k];
  r.mean_a = mean_of(a);
  r.mean_b = mean_of(b);
  r.mean_diff = mean_of(d);
  r.rel_change_pct = r.mean_b != 0.0 ? 100.0 * (r.mean_a - r.mean_b) / std::fabs(r.mean_b) : kNaN;
  if (a.size() < 2) {
    r.sd_diff = r.t = r.p = r.cohen_d = kNaN;
    return r;
  }
  r.sd_diff = sd_of(d, r.mean_diff);
  const double n = static_cast<double>(a.size());
  if (r.sd_diff == 0.0) {
    if (r.mean_diff == 0.0) {
      r.t = 0.0;
      r.p = 1.0;
      r.cohen_d = 0.0;
    } else {
      r.t = r.cohen_d = r.mean_diff > 0 ? kInf : -kInf;
      r.p = 0.0;
    }
    return r;
  }
  r.t = r.mean_diff / (r.sd_diff / std::sqrt(n));
  r.p = student_t_two_sided_p(r.t, n - 1.0);
  r.cohen_d = r.mean_diff / r.sd_diff;
  return r;
}

}  // namespace krbms

namespace krbms {

std::vector<double> autocorrelation(const std::vector<double>& x, std::size_t max_lag) {
  if (max_lag >= x.size()) throw std::invalid_argument("autocorrelation: max_lag must be below the series length");
  const double m = mean_of(x);
  double den = 0.0;
  for (double v : x) den += (v - m) * (v - m);
  std::vector<double> r(max_lag + 1, std::numeric_limits<double>::quiet_NaN());
  r[0] = 1.0;
  if (den == 0.0) return r;
  for (std::size_t k = 1; k <= max_lag; ++k) {
    double num = 0.0;
    for (std::size_t t = 0; t + k < x.size(); ++t) num += (x[t] - m) * (x[t + k] - m);
    r[k] = num / den;
  }
  return r;
}

double white_noise_band(std::size_t n) { return 1.96 / std::sqrt(static_cast<double>(n)); }

double quantile_nearest_rank(std::vector<double> x, double q) {
  if (x.empty()) return std::nan("");
  std::sort(x.begin(), x.end());
  const auto k = static_cast<std::size_t>(std::ceil(q * static_cast<double>(x.size())));
  return x[std::min(k == 0 ? 0 : k - 1, x.size() - 1)];
}

}  // namespace krbms
