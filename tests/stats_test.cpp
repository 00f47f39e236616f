// Statistics against independently derived values.
#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>

#include <limits>
#include <string>

#include "krbms/report/grid_report.hpp"
#include "krbms/sim/builtin_cells.hpp"
#include "krbms/sim/text.hpp"
#include "krbms/study/stats.hpp"

namespace krbms {
namespace {

TEST(Summary, MeanStdAndConfidenceIntervalOfOneToFour) {
  // mean 2.5; sample variance (2.25 + 0.25 + 0.25 + 2.25) / 3 = 5/3;
  // t_{0.975,3} = 3.182446305 (any Student-t table); half-width t s / 2.
  const Summary s = summarize({1, 2, 3, 4});
  EXPECT_EQ(s.n, 4u);
  EXPECT_DOUBLE_EQ(s.mean, 2.5);
  EXPECT_NEAR(s.std, std::sqrt(5.0 / 3.0), 1e-15);
  EXPECT_NEAR(s.ci95_half, 3.182446305284263 * std::sqrt(5.0 / 3.0) / 2.0, 1e-9);
  EXPECT_NEAR(s.ci95_lo, 2.5 - s.ci95_half, 1e-15);
  EXPECT_EQ(s.min, 1);
  EXPECT_EQ(s.max, 4);
}

TEST(Summary, SmallSamples) {
  EXPECT_TRUE(std::isnan(summarize({}).mean));
  const Summary one = summarize({3.0});
  EXPECT_EQ(one.mean, 3.0);
  EXPECT_TRUE(std::isnan(one.std));
  EXPECT_TRUE(std::isnan(one.ci95_half));
  const Summary same = summarize({2, 2, 2});
  EXPECT_EQ(same.std, 0.0);
  EXPECT_EQ(same.ci95_half, 0.0);
}

TEST(PairedT, TextbookSample) {
  // a = {5,7,8,6,9}, b = {4,6,6,5,6}: d = {1,1,2,1,3}, mean 1.6,
  // sum of squared deviations 3.2, sd = sqrt(0.8), se = sd / sqrt(5) = 0.4,
  // t = 4 exactly with df = 4. For df = 4 the Student-t tail has the closed
  // form p = 1 - (3/2) x (1 - x^2/3), x = t / sqrt(4 + t^2) = 2/sqrt(5),
  // giving p = 0.0161300899 (also checked by Simpson integration of the density).
  // d_z = 1.6 / sqrt(0.8) = 1.788854382; relative change (7 - 5.4) / 5.4.
  const PairedTest r = paired_t_test({5, 7, 8, 6, 9}, {4, 6, 6, 5, 6});
  EXPECT_EQ(r.n, 5u);
  EXPECT_NEAR(r.mean_diff, 1.6, 1e-15);
  EXPECT_NEAR(r.sd_diff, std::sqrt(0.8), 1e-15);
  EXPECT_NEAR(r.t, 4.0, 1e-12);
  const double x = 2.0 / std::sqrt(5.0);
  EXPECT_NEAR(r.p, 1.0 - 1.5 * x * (1.0 - x * x / 3.0), 1e-12);
  EXPECT_NEAR(r.p, 0.0161300899, 1e-9);
  EXPECT_NEAR(r.cohen_d, 1.6 / std::sqrt(0.8), 1e-12);
  EXPECT_NEAR(r.rel_change_pct, 100.0 * 1.6 / 5.4, 1e-12);
  // Swapping A and B flips the signs, not the p-value.
  const PairedTest s = paired_t_test({4, 6, 6, 5, 6}, {5, 7, 8, 6, 9});
  EXPECT_NEAR(s.t, -4.0, 1e-12);
  EXPECT_NEAR(s.p, r.p, 1e-15);
}

TEST(PairedT, DfOneClosedForm) {
  // df = 1 is the Cauchy distribution: p = 1 - (2/pi) atan(|t|).
  // a - b = {1, 3}: mean 2, sd sqrt(2), t = 2 / (sqrt(2)/sqrt(2)) = 2.
  const PairedTest r = paired_t_test({1, 3}, {0, 0});
  EXPECT_NEAR(r.t, 2.0, 1e-12);
  EXPECT_NEAR(r.p, 1.0 - 2.0 / M_PI * std::atan(2.0), 1e-12);
}

TEST(PairedT, EdgeCases) {
  const PairedTest same = paired_t_test({1, 2, 3}, {1, 2, 3});
  EXPECT_EQ(same.t, 0.0);
  EXPECT_EQ(same.p, 1.0);
  EXPECT_EQ(same.cohen_d, 0.0);
  const PairedTest shift = paired_t_test({2, 3, 4}, {1, 2, 3});  // zero variance of differences
  EXPECT_TRUE(std::isinf(shift.t) && shift.t > 0);
  EXPECT_EQ(shift.p, 0.0);
  const PairedTest one = paired_t_test({1}, {2});
  EXPECT_TRUE(std::isnan(one.t));
  EXPECT_TRUE(std::isnan(one.p));
  EXPECT_EQ(one.mean_diff, -1.0);
  const PairedTest zero_b = paired_t_test({1, 2}, {0, 0});
  EXPECT_TRUE(std::isnan(zero_b.rel_change_pct));
  EXPECT_THROW(paired_t_test({1, 2}, {1}), std::invalid_argument);
}

}  // namespace
}  // namespace krbms

#include <random>

namespace krbms {
namespace {

TEST(Autocorrelation, WhiteNoiseStaysInsideTheBand) {
  std::mt19937_64 g(1);
  std::normal_distribution<double> n(0, 1);
  std::vector<double> x(20000);
  for (auto& v : x) v = n(g);
  const auto r = autocorrelation(x, 60);
  EXPECT_EQ(r[0], 1.0);
  int outside = 0;
  for (size_t k = 1; k <= 60; ++k) outside += std::fabs(r[k]) > white_noise_band(x.size());
  EXPECT_LE(outside, 8);  // 5 % of 60 lags expected (3); 8 is far in the tail
}

TEST(Autocorrelation, Ar1LagOneIsPhiAndDecaysGeometrically) {
  std::mt19937_64 g(2);
  std::normal_distribution<double> n(0, 1);
  const double phi = 0.8;
  std::vector<double> x(50000);
  double v = 0;
  for (auto& xv : x) xv = v = phi * v + n(g);
  const auto r = autocorrelation(x, 5);
  EXPECT_NEAR(r[1], phi, 0.02);
  EXPECT_NEAR(r[3], phi * phi * phi, 0.03);
}

TEST(Autocorrelation, HandCheckedShortSeries) {
  // x = 1,2,3,4,5: m = 3, deviations -2..2, sum of squares 10;
  // lag 1: (-2)(-1) + (-1)(0) + 0(1) + 1(2) = 4 -> 0.4; lag 2: (-2)(0) + (-1)(1) + 0(2) = -1 -> -0.1.
  const auto r = autocorrelation({1, 2, 3, 4, 5}, 2);
  EXPECT_NEAR(r[1], 0.4, 1e-15);
  EXPECT_NEAR(r[2], -0.1, 1e-15);
  EXPECT_TRUE(std::isnan(autocorrelation({2, 2, 2}, 1)[1]));
  EXPECT_THROW(autocorrelation({1, 2}, 2), std::invalid_argument);
  EXPECT_NEAR(white_noise_band(400), 0.098, 1e-12);
}

}  // namespace
}  // namespace krbms

namespace krbms {
namespace {

// One p-value text for every table (the grid's table.md used to write
// "< 1e-300" where the report and the experiments wrote "<1e-300").
TEST(Text, PValuesAreFormattedOneWayEverywhere) {
  EXPECT_EQ(format_p(std::nan("")), "n/a");
  EXPECT_EQ(format_p(std::numeric_limits<double>::infinity()), "n/a");
  EXPECT_EQ(format_p(0.0), "<1e-300");
  EXPECT_EQ(format_p(1e-310), "<1e-300");
  EXPECT_EQ(format_p(1.234e-5), "1.2e-05");
  EXPECT_EQ(format_p(0.0123), "0.012");
  EXPECT_EQ(format_p(0.5), "0.500");
  // A grid table with a vanishing p-value uses the same text.
  GridConfig cfg;
  cfg.cells = {builtin_cell("RW9")};
  cfg.scenarios = {builtin_scenario("S5")};
  cfg.methods = {"konly", "kr"};
  TestRow t;
  t.cell = "RW9";
  t.scenario = "S5";
  t.method_a = "kr";
  t.method_b = "konly";
  t.metric = "ov_mV";
  t.t.n = 20;
  t.t.p = 0.0;
  const std::string md = grid_table_md(cfg, {}, {t}, MpcTuning{});
  EXPECT_NE(md.find("<1e-300"), std::string::npos) << md;
  EXPECT_EQ(md.find("< 1e-300"), std::string::npos) << md;
}

TEST(Text, CsvAndExactNumbersReadBack) {
  for (double v : {0.1, 1.0 / 3.0, 4.2, -1e-300, 6.02214076e23}) EXPECT_EQ(std::stod(exact_number(v)), v) << v;
  EXPECT_EQ(csv_number(std::nan("")), "nan");
  EXPECT_EQ(csv_number(-std::numeric_limits<double>::infinity()), "-inf");
  EXPECT_EQ(csv_number(2.5), "2.5");
  EXPECT_EQ(format_value(-std::numeric_limits<double>::infinity()), "-Inf");
}

}  // namespace
}  // namespace krbms
