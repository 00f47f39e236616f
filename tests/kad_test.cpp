// K-AD (control/kad.hpp; issue 27): the augmented disturbance model
// identified from a plant written out here with known extra resistances, and
// the closed loop against the oracle where K-DO overshoots (the limit reached
// while the missed polarization is still building) and at the paper's
// operating point.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "krbms/control/kad.hpp"
#include "krbms/sim/builtin_cells.hpp"
#include "krbms/sim/simulate.hpp"
#include "krbms/study/robustness.hpp"
#include "test_support.hpp"

namespace krbms {
namespace {

TEST(Kad, IdentifiesTheExtraResistancesOfAPlantWrittenOutHere) {
  // The plant: the believed model's equations (exact ZOH of each RC pair,
  // coulomb counting) with R0 = 1.8 R0,m and R1 = 2 R1,m at the believed time
  // constant (C1 halved), the OCV 10 mV above the believed one, noise-free.
  // The residual is then exactly dR0 I_prev + dR1 u1 + d: the filter must
  // find dR0 = 0.8 R0,m, dR1 = R1,m, dR2 = 0, d = 10 mV, and the loop must
  // end with the true voltage at the aim.
  const EcmModel<double> md = test::model();
  const ChargeContext<double> ctx = test::context();
  KadConfig<double> cfg;
  cfg.sigma_v_volt = 1e-4;  // the readings are exact here
  KadController<double> k(md, ctx, cfg);
  const double r0 = 1.8 * md.r0_ohm, r1 = 2.0 * md.r1_ohm, offset = 0.010;
  const double a1 = std::exp(-ctx.dt_s / (md.r1_ohm * md.c1_farad)), a2 = std::exp(-ctx.dt_s / (md.r2_ohm * md.c2_farad));
  double soc = 0.3, v1 = 0, v2 = 0, i_prev = 0, v_true = 0, v_peak = 0;
  std::vector<double> currents;
  for (int n = 0; n < 4000; ++n) {
    Measurement<double> m;
    m.time_s = n;
    m.soc = soc;
    m.temp_c = 25;
    v_true = md.ocv(soc) + offset + i_prev * r0 + v1 + v2;
    v_peak = std::max(v_peak, v_true);
    m.v_volt = v_true;
    m.i_amp = i_prev;
    const double i = k.step(m).current_a;
    ASSERT_TRUE(i >= 0.0 && i <= ctx.i_max_amp) << n << " " << i;
    currents.push_back(i);
    v1 = a1 * v1 + (1 - a1) * r1 * i;
    v2 = a2 * v2 + (1 - a2) * md.r2_ohm * i;
    soc += i * ctx.dt_s / (3600.0 * md.q_ah);
    i_prev = i;
  }
  EXPECT_NEAR(k.theta()[0], r0 - md.r0_ohm, 0.05 * (r0 - md.r0_ohm));
  EXPECT_NEAR(k.theta()[1], r1 - md.r1_ohm, 0.05 * (r1 - md.r1_ohm));
  EXPECT_NEAR(k.theta()[2], 0.0, 0.05 * md.r2_ohm);
  EXPECT_NEAR(k.offset_v(), offset, 1e-3);
  // It never passes the limit and ends at the aim (V_target - margin).
  EXPECT_LE(v_peak, ctx.v_target_volt + 1e-4);
  EXPECT_NEAR(v_true, ctx.v_target_volt - cfg.margin_v, 1e-3);
  // The soft start: the first current is soft_start_frac x I_max.
  EXPECT_DOUBLE_EQ(currents.front(), cfg.soft_start_frac * ctx.i_max_amp);
}

// A44: with a control period long against the fast pair (its per-step decay
// below 0.75), dR1 is not separable from dR0 and is lumped into it: on the
// same written-out plant at dt = 10 s, theta's dR1 stays exactly 0 and dR0
// takes the extra resistance the current sees once the fast pair has settled
// within a step, (R0 - R0,m) + (1 - a1) (R1 - R1,m) as the steady part of it.
TEST(Kad, LumpsAFastPairIntoDr0WhenAStepIsLongAgainstIt) {
  const EcmModel<double> md = test::model();
  ChargeContext<double> ctx = test::context();
  ctx.dt_s = 10.0;
  const double a1 = std::exp(-ctx.dt_s / (md.r1_ohm * md.c1_farad)), a2 = std::exp(-ctx.dt_s / (md.r2_ohm * md.c2_farad));
  ASSERT_LT(a1, 0.75) << "the test model's fast pair must settle within a 10 s step";
  ASSERT_GE(a2, 0.75);
  KadConfig<double> cfg;
  cfg.sigma_v_volt = 1e-4;
  KadController<double> k(md, ctx, cfg);
  const double r0 = 1.8 * md.r0_ohm, r1 = 2.0 * md.r1_ohm;
  double soc = 0.3, v1 = 0, v2 = 0, i_prev = 0;
  for (int n = 0; n < 400; ++n) {
    Measurement<double> m;
    m.time_s = n * ctx.dt_s;
    m.soc = soc;
    m.temp_c = 25;
    m.v_volt = md.ocv(soc) + i_prev * r0 + v1 + v2;
    m.i_amp = i_prev;
    const double i = k.step(m).current_a;
    v1 = a1 * v1 + (1 - a1) * r1 * i;
    v2 = a2 * v2 + (1 - a2) * md.r2_ohm * i;
    soc += i * ctx.dt_s / (3600.0 * md.q_ah);
    i_prev = i;
  }
  EXPECT_EQ(k.theta()[1], 0.0);
  // The extra resistance is found in dR0, within the unlumped pair's share.
  EXPECT_GT(k.theta()[0], 0.8 * (r0 - md.r0_ohm));
  EXPECT_LT(k.theta()[0], (r0 - md.r0_ohm) + (r1 - md.r1_ohm) + 0.01);
  // At the paper's 1 s the same pair is identified on its own (the test above).
  ChargeContext<double> ctx1 = test::context();
  EXPECT_GE(std::exp(-ctx1.dt_s / (md.r1_ohm * md.c1_farad)), 0.75);
}

struct Stats {
  double p95_ov_mv, mean_t80_s;
};

Stats run(const char* method, const CellParams& cell, const Scenario& sc, int trials) {
  std::vector<double> ov;
  double t80 = 0;
  for (int t = 0; t < trials; ++t) {
    SimRequest r;
    r.cell = cell;
    r.scenario = sc;
    r.method = method;
    r.trial = static_cast<std::uint64_t>(t);
    const SimResult s = simulate(r);
    EXPECT_EQ(s.record.invalid_current_steps, 0u);
    EXPECT_TRUE(s.record.reached_80) << method << " " << sc.id;
    ov.push_back(s.record.ov_mv);
    t80 += s.record.t80_s / trials;
  }
  std::sort(ov.begin(), ov.end());
  return {ov[static_cast<std::size_t>(std::ceil(0.95 * trials)) - 1], t80};
}
Stats run(const char* method, const char* cell, const Scenario& sc, int trials) {
  return run(method, builtin_cell(cell), sc, trials);
}

TEST(Kad, StaysNearTheOracleWhereTheLimitComesEarly) {
  // issue 27's rows: K-DO overshoots by 50-130 mV in each (measured); the
  // goal (issue 17) is p95 OV <= 5 mV and t80 <= 1.03 x the oracle's.
  struct Case {
    const char* cell;
    const char* scen;
    double t_amb_c, soc0;
  };
  const Case cases[] = {{"RW9", "S5", 5.0, 0.1}, {"RW3", "S3", 0.0, 0.1}, {"RW9", "S3", 5.0, 0.3}, {"RW13", "S5", 10.0, 0.1}};
  for (const Case& c : cases) {
    Scenario sc = builtin_scenario(c.scen);
    sc.t_amb_c = c.t_amb_c;
    sc.soc0 = c.soc0;
    sc.id = std::string(c.scen) + "-case";
    const Stats kad = run("kad", c.cell, sc, 5), oracle = run("oracle", c.cell, sc, 1), kdo = run("kdo", c.cell, sc, 5);
    EXPECT_LE(kad.p95_ov_mv, kGoalP95OvMv) << c.cell << " " << c.scen << " " << c.t_amb_c;
    EXPECT_LE(kad.mean_t80_s, kGoalT80Ratio * oracle.mean_t80_s) << c.cell << " " << c.scen << " " << c.t_amb_c;
    EXPECT_LT(kad.p95_ov_mv, kdo.p95_ov_mv) << c.cell << " " << c.scen << " " << c.t_amb_c;
  }
}

TEST(Kad, StaysNearTheOracleAtATenSecondControlPeriod) {
  // Before the lumping (A44) the current switched between 0 and I_max here and t80 was 1.76 x the oracle's.
  Scenario sc = builtin_scenario("S3");
  sc.dt_s = 10.0;
  sc.id = "S3-dt10";
  const Stats kad = run("kad", "RW13", sc, 5), oracle = run("oracle", "RW13", sc, 1);
  EXPECT_LE(kad.p95_ov_mv, kGoalP95OvMv);
  EXPECT_LE(kad.mean_t80_s, kGoalT80Ratio * oracle.mean_t80_s);
}

TEST(Kad, StaysNearTheOracleOnACellWithTheResistancesRealRwCellsShow) {
  // issue 27: R0 0.095, R1 0.12, R2 0.06 Ohm at 25 degC (docs/nasa.md: R0 ~ 0.1 Ohm, R0+R1+R2 ~ 0.25-0.3
  // Ohm), the paper-fit RW9's time constants kept; believed with S1's 15 % mismatch, at 25 and 5 degC.
  // Measured: K-DO overshoots 13 and 81 mV (trial 0); K-AD's soft start and model keep it within the goal.
  const CellParams cell = with_rw_level_resistances(builtin_cell("RW9"));
  ASSERT_EQ(cell.r0_ohm, 0.095);
  ASSERT_NEAR(cell.r1_ohm * cell.c1_farad, builtin_cell("RW9").r1_ohm * builtin_cell("RW9").c1_farad, 1e-9);
  for (double t_amb : {25.0, 5.0}) {
    Scenario sc = builtin_scenario("S1");
    sc.t_amb_c = t_amb;
    // 3 trials: the nearest-rank p95 is the largest overshoot.
    const Stats kad = run("kad", cell, sc, 3), oracle = run("oracle", cell, sc, 1);
    EXPECT_LE(kad.p95_ov_mv, kGoalP95OvMv) << t_amb;
    EXPECT_LE(kad.mean_t80_s, kGoalT80Ratio * oracle.mean_t80_s) << t_amb;
  }
}

TEST(Kad, TheUncertaintyMarginKeepsTheFirstSecondsWithinTheGoalOnRealRwResistances) {
  // RW3 with real-RW resistances at S3 (the robustness class rw-R): in trials 11, 13 and 14 K-AD
  // without the margin (kad_uncertainty_k = 0) overshoots by 17-20 mV at t = 3 s, before two seconds
  // of data pin the missed polarization (measured). Lowering the aim by 2 sd of the predicted voltage
  // (the default, A48) keeps them within the goal at a t80 within it too.
  const CellParams cell = with_rw_level_resistances(builtin_cell("RW3"));
  const Scenario sc = builtin_scenario("S3");
  SimRequest o;
  o.cell = cell;
  o.scenario = sc;
  o.method = "oracle";
  const double oracle_t80 = simulate(o).record.t80_s;
  double worst_without = 0;
  for (std::uint64_t trial : {11u, 13u, 14u}) {
    SimRequest r;
    r.cell = cell;
    r.scenario = sc;
    r.method = "kad";
    r.trial = trial;
    ASSERT_EQ(r.params.kad.uncertainty_k, 2.0);  // the default
    const SimResult k2 = simulate(r);
    EXPECT_LE(k2.record.ov_mv, kGoalP95OvMv) << trial;
    EXPECT_LE(k2.record.t80_s, kGoalT80Ratio * oracle_t80) << trial;
    r.params.kad.uncertainty_k = 0.0;
    worst_without = std::max(worst_without, simulate(r).record.ov_mv);
  }
  EXPECT_GT(worst_without, 10.0);  // what the margin is for
}

TEST(Kad, ExtraModesKeepTheCvPhaseAtTheLimitWhenTheColdCellIsSlowerThanItsBelief) {
  // RW9 at S3 (5 degC) from SOC 0.5 (the robustness class soc0=0.5): with only the believed RC modes
  // the filter puts the missed cold polarization into the 330 s pair and predicts a rise that never
  // comes, holding the true voltage 5-25 mV under the limit through CV (t80 1.034 x the oracle's,
  // measured, trial 0); the extra modes at 3 and 10 x tau_1 (A48) bring it to 1.007. Without the
  // margin too (k = 0), so that this tests the modes alone.
  Scenario sc = builtin_scenario("S3");
  sc.soc0 = 0.5;
  SimRequest o;
  o.cell = builtin_cell("RW9");
  o.scenario = sc;
  o.method = "oracle";
  const double oracle_t80 = simulate(o).record.t80_s;
  for (std::uint64_t trial : {0u, 1u, 2u}) {
    SimRequest r = o;
    r.method = "kad";
    r.trial = trial;
    r.params.kad.uncertainty_k = 0.0;
    const SimResult with = simulate(r);
    EXPECT_LE(with.record.t80_s, 1.015 * oracle_t80) << trial;
    EXPECT_LE(with.record.ov_mv, kGoalP95OvMv) << trial;
    r.params.kad.tau_extra1_mult = r.params.kad.tau_extra2_mult = 0.0;
    EXPECT_GT(simulate(r).record.t80_s, kGoalT80Ratio * oracle_t80) << trial;  // what they are for
  }
}

TEST(Kad, MeetsTheGoalAtThePapersOperatingPoint) {
  for (const char* scen : {"S1", "S3", "S5"})
    for (const char* cell : {"RW9", "RW20"}) {
      const Scenario sc = builtin_scenario(scen);
      const Stats kad = run("kad", cell, sc, 5), oracle = run("oracle", cell, sc, 1);
      EXPECT_LE(kad.p95_ov_mv, kGoalP95OvMv) << cell << " " << scen;
      EXPECT_LE(kad.mean_t80_s, kGoalT80Ratio * oracle.mean_t80_s) << cell << " " << scen;
    }
}

TEST(Kad, RefusesImpossibleParametersAndStaysFiniteOnHostileReadings) {
  const EcmModel<double> md = test::model();
  const ChargeContext<double> ctx = test::context();
  EXPECT_EQ(KadController<double>::check(md, ctx, KadConfig<double>{}), ConfigStatus::kOk);
  auto bad = [&](auto mutate) {
    KadConfig<double> c;
    mutate(c);
    return KadController<double>::check(md, ctx, c) == ConfigStatus::kBadParameter;
  };
  EXPECT_TRUE(bad([](KadConfig<double>& c) { c.q_ohm2_per_s = 0; }));
  EXPECT_TRUE(bad([](KadConfig<double>& c) { c.soft_start_frac = 1.5; }));
  EXPECT_TRUE(bad([](KadConfig<double>& c) { c.horizon_s = -1; }));
  EXPECT_TRUE(bad([](KadConfig<double>& c) { c.sigma_v_volt = std::nan(""); }));
  EXPECT_TRUE(bad([](KadConfig<double>& c) { c.margin_v = -0.001; }));
  // Readings far outside anything physical, then NaN, then sane again: the
  // current stays finite and in [0, I_max] (the filter restarts when it must).
  KadController<float> f(convert_model<float>(md), convert_context<float>(ctx), KadConfig<float>{});
  const float vs[] = {3.7f, 1e30f, -1e30f, std::nanf(""), 4.1f, 0.0f, 3.9f, 4.3f, 3.8f};
  for (int rep = 0; rep < 50; ++rep)
    for (float v : vs) {
      Measurement<float> m;
      m.v_volt = v;
      m.soc = 0.5f;
      m.temp_c = 25.0f;
      m.i_amp = 1.0f;
      const float i = f.step(m).current_a;
      ASSERT_TRUE(std::isfinite(i) && i >= 0.0f && i <= static_cast<float>(ctx.i_max_amp)) << v << " -> " << i;
    }
}

}  // namespace
}  // namespace krbms
