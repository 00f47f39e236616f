// Statistics over run records: pure functions (google/benchmark style).
#pragma once
#include <cstddef>
#include <vector>

namespace krbms {

/// Mean, sample standard deviation (n - 1) and the 95 % confidence interval
/// of the mean, mean +- t_{0.975, n-1} s / sqrt(n) (Student t, Boost.Math).
/// n = 0: everything NaN. n = 1: std and the interval NaN.
struct Summary {
  std::size_t n = 0;
  double mean = 0, std = 0, ci95_half = 0, ci95_lo = 0, ci95_hi = 0, min = 0, max = 0;
};
Summary summarize(const std::vector<double>& x);

/// Paired two-sided t-test of A against B on the differences d = a - b
/// (shared-noise pairs), Cohen's d of the differences (d_z = mean_d / sd_d)
/// and the relative change 100 (mean_a - mean_b) / |mean_b|.
/// Edge cases: n < 2 -> t, p, d NaN. sd_d = 0 and mean_d = 0 (identical
/// samples) -> t = 0, p = 1, d = 0. sd_d = 0, mean_d != 0 -> t, d = +-Inf,
/// p = 0. mean_b = 0 -> rel_change NaN. Throws std::invalid_argument when the
/// sizes differ.
struct PairedTest {
  std::size_t n = 0;
  double mean_a = 0, mean_b = 0, mean_diff = 0, sd_diff = 0, t = 0, p = 1, cohen_d = 0, rel_change_pct = 0;
};
PairedTest paired_t_test(const std::vector<double>& a, const std::vector<double>& b);

/// Two-sided p-value of a Student t statistic with df degrees of freedom.
double student_t_two_sided_p(double t, double df);
/// The q-quantile of Student t with df degrees of freedom.
double student_t_quantile(double q, double df);

}  // namespace krbms

namespace krbms {

/// Sample autocorrelation r_k = sum_t (x_t - m)(x_{t+k} - m) / sum_t (x_t - m)^2
/// for k = 0..max_lag (Box & Jenkins' estimator); r_0 = 1. A constant series
/// gives NaN for k > 0. max_lag must be < x.size().
std::vector<double> autocorrelation(const std::vector<double>& x, std::size_t max_lag);

/// The q-quantile by the nearest-rank rule (the ceil(q n)-th smallest value;
/// Hyndman & Fan 1996, definition 1): p95 of 20 trials is the 19th value.
/// NaN for an empty sample.
double quantile_nearest_rank(std::vector<double> x, double q);

/// The two-sided 95 % white-noise band of a sample autocorrelation: 1.96 / sqrt(N).
double white_noise_band(std::size_t n);

}  // namespace krbms
