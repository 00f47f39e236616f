// Float vs double (issue 7, item 3): the single-precision K-R and KR_linear
// give the double build's OV within 1 mV and t80 within 1 s over the main
// grid's scenarios (4 built-in cells x S1, S3, S5, a few trials each, the
// same sensor noise for both precisions).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "krbms/study/grid.hpp"
#include "krbms/sim/simulate.hpp"
#include "krbms/sim/builtin_cells.hpp"

namespace krbms {
namespace {

struct Pair {
  std::string label;
  double i_max = 0;
  RunRecord d, f;
};

TEST(CoreFloat, KrAndKrLinearInFloatMatchDoubleOnTheMainGridScenarios) {
  constexpr std::uint64_t kTrials = 3;
  std::vector<SimRequest> reqs;
  for (const auto& cell : builtin_cell_names())
    for (const auto& sc : builtin_scenarios())
      for (const char* method : {"kr", "kr_linear"})
        for (std::uint64_t t = 0; t < kTrials; ++t) {
          SimRequest r;
          r.cell = builtin_cell(cell);
          r.scenario = sc;
          r.method = method;
          r.trial = t;
          reqs.push_back(r);
        }
  ASSERT_EQ(reqs.size(), 4u * 3u * 2u * kTrials);
  std::vector<Pair> out(reqs.size());
  parallel_for(reqs.size(), 0, [&](std::size_t k) {
    SimRequest r = reqs[k];
    out[k].label = r.cell.name + " " + r.scenario.id + " " + r.method + " trial " + std::to_string(r.trial);
    out[k].i_max = method_charge_context(r.cell, r.scenario, r.method).i_max_amp;
    out[k].d = simulate(r).record;
    r.scalar = Scalar::kFloat;
    out[k].f = simulate(r).record;
  });
  double max_dov = 0, max_dt80 = 0;
  int differ = 0;
  for (const Pair& p : out) {
    SCOPED_TRACE(p.label);
    EXPECT_EQ(p.d.seed, p.f.seed);  // the same sensor noise
    EXPECT_NEAR(p.f.ov_mv, p.d.ov_mv, 1.0);
    EXPECT_NEAR(p.f.t80_s, p.d.t80_s, 1.0);
    EXPECT_EQ(p.f.reached_80, p.d.reached_80);
    EXPECT_EQ(p.f.refits, p.d.refits);
    EXPECT_EQ(p.f.refit_failures, 0u);
    EXPECT_EQ(p.d.invalid_current_steps, 0u);
    // simulate() checks the current against the double I_max; a float
    // controller clamps to float(I_max), which can round up by < 1 ulp
    // (0.9925 A -> 0.99250000715 A) and is then counted. Only then.
    if (static_cast<double>(static_cast<float>(p.i_max)) <= p.i_max) {
      EXPECT_EQ(p.f.invalid_current_steps, 0u);
    }
    EXPECT_GT(p.f.max_abs_r_a, 0.0);  // the correction acted in float too
    max_dov = std::max(max_dov, std::fabs(p.f.ov_mv - p.d.ov_mv));
    max_dt80 = std::max(max_dt80, std::fabs(p.f.t80_s - p.d.t80_s));
    if (p.f.rmse_mv != p.d.rmse_mv || p.f.throughput_ah != p.d.throughput_ah) ++differ;
  }
  // The float runs really ran in float: their trajectories are not the double ones bit for bit.
  EXPECT_GT(differ, static_cast<int>(out.size()) / 2);
  std::printf("float vs double over %zu charges: max |dOV| %.4f mV, max |dt80| %.3f s\n", out.size(), max_dov,
              max_dt80);
}

}  // namespace
}  // namespace krbms
