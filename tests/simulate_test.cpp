// Closed-loop simulation: determinism, pairing on shared noise, metrics.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <vector>

#include "krbms/base/simd.hpp"
#include "krbms/sim/error.hpp"
#include "krbms/sim/simulate.hpp"
#include "test_support.hpp"
#include "krbms/sim/builtin_cells.hpp"
#include "krbms/base/rng.hpp"
#include "krbms/sim/sensors.hpp"

namespace krbms {
namespace {

SimRequest request(const std::string& method, const char* scen = "S5", double horizon = 3600) {
  SimRequest r;
  r.cell = builtin_cell("RW9");
  r.scenario = builtin_scenario(scen);
  r.scenario.horizon_s = horizon;
  r.method = method;
  r.trial = 3;
  r.base_seed = 42;
  r.record_trace = true;
  return r;
}

using test::bit_identical;

TEST(Simulate, SameSeedGivesABitIdenticalTrace) {
  for (const char* m : {"kr", "mpc", "cccv"}) {
    const SimResult a = simulate(request(m)), b = simulate(request(m));
    EXPECT_TRUE(bit_identical(a.trace, b.trace)) << m;
    EXPECT_EQ(a.record.ov_mv, b.record.ov_mv);
  }
  SimRequest other = request("kr");
  other.trial = 4;
  EXPECT_FALSE(bit_identical(simulate(request("kr")).trace, simulate(other).trace));
}

TEST(Simulate, MethodsInTheSameTrialReadIdenticalNoise) {
  const SimResult a = simulate(request("kr")), b = simulate(request("cccv"));
  // Each charge ends at its own stop rule: the common steps read the same noise.
  const size_t common = std::min(a.trace.size(), b.trace.size());
  ASSERT_GT(common, 1000u);
  bool any_different_truth = false;
  for (size_t n = 0; n < common; ++n) {
    EXPECT_NEAR(a.trace[n].v_meas_volt - a.trace[n].v_true_volt, b.trace[n].v_meas_volt - b.trace[n].v_true_volt,
                1e-12)
        << n;
    any_different_truth |= a.trace[n].v_true_volt != b.trace[n].v_true_volt;
  }
  EXPECT_TRUE(any_different_truth);  // the methods really did charge differently
}

TEST(Simulate, ReplayingTheRecordedSeedReproducesTheRun) {
  const SimResult a = simulate(request("kr"));
  SimRequest r = request("kr");
  r.trial = 999;
  r.base_seed = 0;
  r.noise_seed = a.record.seed;
  const SimResult b = simulate(r);
  EXPECT_TRUE(bit_identical(a.trace, b.trace));
  EXPECT_EQ(a.record.seed, trial_seed(42, "RW9", "S5", 3));
}

TEST(Simulate, SeedScheduleDependsOnCellScenarioAndTrialOnly) {
  const auto s = trial_seed(1, "RW9", "S5", 0);
  EXPECT_NE(s, trial_seed(2, "RW9", "S5", 0));
  EXPECT_NE(s, trial_seed(1, "RW3", "S5", 0));
  EXPECT_NE(s, trial_seed(1, "RW9", "S1", 0));
  EXPECT_NE(s, trial_seed(1, "RW9", "S5", 1));
  EXPECT_EQ(s, trial_seed(1, "RW9", "S5", 0));
}

TEST(Simulate, MetricsAreConsistentWithTheTrace) {
  SimRequest r = request("konly", "S5", 7200);
  r.scenario.stop = StopRule::kHorizon;  // the whole window, past 80 % and the overshoot
  const SimResult res = simulate(r);
  const auto& tr = res.trace;
  ASSERT_EQ(tr.size(), 7200u);
  double ah = 0, peak = 0, t80 = -1;
  for (size_t n = 0; n < tr.size(); ++n) {
    ah += tr[n].current_a / 3600.0;
    peak = std::max(peak, tr[n].v_true_volt);
    if (t80 < 0 && n + 1 < tr.size() && tr[n + 1].soc_true >= 0.8) t80 = tr[n].time_s;
  }
  EXPECT_NEAR(res.record.throughput_ah, ah, 1e-9);
  // OV includes the instant after each current change, so it bounds the sampled peak.
  EXPECT_GE(res.record.ov_mv + 1e-9, (peak - 4.2) * 1000.0);
  EXPECT_TRUE(res.record.reached_80);
  EXPECT_GE(res.record.t80_s, t80);
  EXPECT_LE(res.record.t80_s, t80 + 1.0);
  EXPECT_EQ(res.record.invalid_current_steps, 0u);
  // SOC bookkeeping: delivered charge / capacity.
  EXPECT_NEAR(res.record.final_soc - r.scenario.soc0, ah / (2.079 * 0.8), 1e-9);
}

TEST(Simulate, ModelInversionOvershootsUnderMismatchWhileCccvRegulatesOnTheMeasurement) {
  // S5: true R0 is 1.8 / 0.65 = 2.8x the believed one. The K step trusts its
  // model, so at I_max the true voltage exceeds 4.2 V by about
  // I (R0 - R0_m) ~ 2.08 A x 0.035 Ohm ~ 70 mV before polarization; CC-CV
  // feeds back the measured voltage and stays within a few sigma_V.
  const RunRecord k = simulate(request("konly", "S5", 7200)).record;
  const RunRecord c = simulate(request("cccv", "S5", 7200)).record;
  EXPECT_GT(k.ov_mv, 70.0);
  EXPECT_LT(c.ov_mv, 10.0);
}

TEST(Simulate, FloatControllerTracksDouble) {
  SimRequest d = request("kr", "S5", 7200), f = d;
  f.scalar = Scalar::kFloat;
  const RunRecord a = simulate(d).record, b = simulate(f).record;
  EXPECT_NEAR(a.ov_mv, b.ov_mv, 1.0);
  EXPECT_NEAR(a.t80_s, b.t80_s, 1.0);
}

// The AVX kernels of the K-R step (krbms/base/simd.hpp) give the charges of
// the baseline SSE2 kernels bit for bit: every trace field of every step, for
// each K-R variant, double and float, mild and strong mismatch.
TEST(Simulate, KrChargesAreBitIdenticalWithTheAvxKernelsOnAndOff) {
  if (!simd::avx_supported()) GTEST_SKIP() << "no AVX on this CPU";
  const auto bits = [](double v) {
    std::uint64_t u;
    std::memcpy(&u, &v, sizeof u);
    return u;
  };
  const auto fields = [&bits](const TraceRow& r) {
    return std::vector<std::uint64_t>{bits(r.time_s),  bits(r.v_true_volt), bits(r.v_meas_volt), bits(r.current_a),
                                      bits(r.i_k_a),   bits(r.r_a),         bits(r.ek_v),        bits(r.soc_true),
                                      bits(r.soc_obs), bits(r.temp_c),      r.flags,             bits(r.est_gate)};
  };
  const bool was = simd::avx();
  int compared = 0;
  for (const char* method : {"kr", "kr_linear", "kr_gated", "kr_no_cross"})
    for (const char* scen : {"S1", "S5"})
      for (const Scalar sc : {Scalar::kDouble, Scalar::kFloat}) {
        SimRequest r = request(method, scen, 7200);
        r.scalar = sc;
        r.record_trace = true;
        simd::set_avx(false);
        const SimResult base = simulate(r);
        simd::set_avx(true);
        const SimResult avx = simulate(r);
        ASSERT_EQ(base.trace.size(), avx.trace.size()) << method << " " << scen;
        ASSERT_GT(base.trace.size(), 500u);
        for (std::size_t k = 0; k < base.trace.size(); ++k)
          ASSERT_EQ(fields(base.trace[k]), fields(avx.trace[k])) << method << " " << scen << " step " << k;
        EXPECT_GT(base.record.refits, 10u);
        ++compared;
      }
  simd::set_avx(was);
  EXPECT_EQ(compared, 16);
}

// A10: the three places the believed ECM copy can be taken, derived here from
// the cell's own numbers (spec section 2: Arrhenius with Ea, T_ref; +80 % R0
// and +50 % R1, R2 at SOH 0.8), then under-estimated by the mismatch.
TEST(Simulate, TheBeliefIsTakenAtTheFreshTheAgedOrTheTrueCondition) {
  const CellParams c = builtin_cell("RW9");
  auto believed = [&](const char* scen, BeliefReference b) {
    Scenario s = builtin_scenario(scen);
    s.belief = b;
    return believed_model(c, s);
  };
  const double cold = std::exp(c.ea_j_per_mol / 8.314462618 * (1.0 / (5.0 + 273.15) - 1.0 / c.t_ref_k));
  for (const char* scen : {"S3", "S5"}) {
    const Scenario s = builtin_scenario(scen);
    const double under = 1.0 - s.mismatch;
    const double age0 = s.soh == 1.0 ? 1.0 : 1.0 + c.r0_growth_at_soh80;
    const double age_rc = s.soh == 1.0 ? 1.0 : 1.0 + c.rrc_growth_at_soh80;
    const double temp = s.t_amb_c == 5.0 ? cold : 1.0;
    ASSERT_TRUE(s.soh == 1.0 || s.soh == 0.8) << scen;
    const EcmModel<double> f = believed(scen, BeliefReference::kFreshReference);
    const EcmModel<double> a = believed(scen, BeliefReference::kAgedReference);
    const EcmModel<double> t = believed(scen, BeliefReference::kTrueCondition);
    EXPECT_NEAR(f.r0_ohm, c.r0_ohm * under, 1e-15) << scen;
    EXPECT_NEAR(f.r1_ohm, c.r1_ohm * under, 1e-15) << scen;
    EXPECT_NEAR(f.q_ah, c.q_fresh_ah, 1e-15) << scen;
    EXPECT_NEAR(a.r0_ohm, c.r0_ohm * age0 * under, 1e-12) << scen;  // blind to the temperature
    EXPECT_NEAR(a.r1_ohm, c.r1_ohm * age_rc * under, 1e-12) << scen;
    EXPECT_NEAR(a.r2_ohm, c.r2_ohm * age_rc * under, 1e-12) << scen;
    EXPECT_NEAR(a.q_ah, c.q_fresh_ah * s.soh, 1e-12) << scen;
    EXPECT_NEAR(t.r0_ohm, c.r0_ohm * age0 * temp * under, 1e-9 * c.r0_ohm) << scen;
    EXPECT_NEAR(t.r2_ohm, c.r2_ohm * age_rc * temp * under, 1e-9 * c.r2_ohm) << scen;
    EXPECT_EQ(a.c1_farad, c.c1_farad);
  }
  EXPECT_GT(cold, 2.0);  // 5 degC: every resistance about doubles
}

TEST(Simulate, RejectsBadRequests) {
  SimRequest r = request("kr");
  r.scenario.dt_s = 0;
  EXPECT_THROW(simulate(r), InputError);
  r = request("nonsense");
  EXPECT_THROW(simulate(r), UsageError);
  r = request("kr");
  r.cell.r0_ohm = -0.01;
  EXPECT_THROW(simulate(r), InputError);
}

TEST(Sensors, NormalsDrawnABlockAheadAreTheSameSequence) {
  // simulate() reads its noise through SensorNormals; the readings must be the
  // ones measure() draws straight from the Rng, four normals per reading, across
  // several refills of the block.
  Rng direct(12345), ahead_rng(12345);
  SensorNormals ahead(ahead_rng);
  SensorNoise noise;
  noise.scale = 3.0;
  for (int k = 0; k < 1000; ++k) {
    const TrueReading t{static_cast<double>(k), 3.9 + 1e-4 * k, 1.5, 25.0, 0.3};
    const Measurement<double> a = measure(t, noise, direct), b = measure(t, noise, ahead.next());
    ASSERT_EQ(a.v_volt, b.v_volt) << k;
    ASSERT_EQ(a.i_amp, b.i_amp) << k;
    ASSERT_EQ(a.temp_c, b.temp_c) << k;
    ASSERT_EQ(a.soc, b.soc) << k;
  }
}

TEST(Sensors, FilledNormalsAreTheSequenceOfNormalCalls) {
  // fill_normals computes the same pairs in two passes; any count, with or
  // without a spare pending from an earlier normal(), and the stream after it.
  for (const std::size_t n : {0u, 1u, 2u, 3u, 63u, 64u, 65u, 257u}) {
    for (const bool spare_first : {false, true}) {
      Rng one(99 + n), fill(99 + n);
      if (spare_first) {
        ASSERT_EQ(one.normal(), fill.normal());  // leaves a spare in both
      }
      std::vector<double> z(n + 1, -7.0);
      fill.fill_normals(z.data(), n);
      for (std::size_t k = 0; k < n; ++k) ASSERT_EQ(z[k], one.normal()) << n << " " << k;
      EXPECT_EQ(z[n], -7.0) << "wrote past the end";
      for (int k = 0; k < 5; ++k) ASSERT_EQ(fill.normal(), one.normal()) << n << " after " << k;
    }
  }
}

TEST(Simulate, ANoiseTapeOfTheChargesSeedGivesTheSameChargeAnyOtherIsIgnored) {
  for (const char* m : {"kr", "mpc", "oracle"}) {
    const SimRequest req = request(m, "S3", 1200);
    const SimResult alone = simulate(req);
    const NoiseTape tape = draw_noise_tape(charge_noise_seed(req), charge_steps(req.scenario) + 10);
    SimRequest taped = req;
    taped.noise_tape = &tape;
    const SimResult shared = simulate(taped);
    EXPECT_TRUE(bit_identical(alone.trace, shared.trace)) << m;
    EXPECT_EQ(alone.record.ov_mv, shared.record.ov_mv) << m;
    // The tape is really read: the same seed with other values changes the charge.
    NoiseTape loud = tape;
    for (double& z : loud.z) z *= 2.0;
    taped.noise_tape = &loud;
    EXPECT_FALSE(bit_identical(alone.trace, simulate(taped).trace)) << m;
    // Another seed's tape, or one too short for the charge, is not used.
    NoiseTape other = draw_noise_tape(charge_noise_seed(req) + 1, charge_steps(req.scenario));
    for (double& z : other.z) z *= 2.0;
    taped.noise_tape = &other;
    EXPECT_TRUE(bit_identical(alone.trace, simulate(taped).trace)) << m;
    NoiseTape short_tape = loud;
    short_tape.z.resize(short_tape.z.size() - kNormalsPerReading * 11);
    taped.noise_tape = &short_tape;
    EXPECT_TRUE(bit_identical(alone.trace, simulate(taped).trace)) << m;
  }
  SimRequest fixed = request("kr", "S3", 600);
  fixed.noise_seed = 123;  // an explicit noise seed is the charge's seed
  EXPECT_EQ(charge_noise_seed(fixed), 123u);
  EXPECT_EQ(charge_steps(fixed.scenario), 600u);
}

// Issue 27, A47: the sensor and actuator errors, checked against their
// definitions written out here (no sensor noise, so every reading is exact).
TEST(Simulate, SensorAndActuatorErrorsActAsDefined) {
  SimRequest base = request("cccv", "S1", 600);  // CC-CV's CC phase: its command does not depend on the readings
  base.scenario.noise_scale = 0.0;
  std::vector<Measurement<double>> clean_readings, readings;
  base.readings_sink = &clean_readings;
  const SimResult clean = simulate(base);
  SimRequest e = base;
  e.readings_sink = &readings;
  e.scenario.v_sensor_bias_v = -0.02;
  e.scenario.i_sensor_bias_a = 0.05;
  e.scenario.i_sensor_gain_frac = 0.04;
  e.scenario.actuator_gain_frac = -0.03;
  const SimResult err = simulate(e);
  ASSERT_EQ(err.trace.size(), 600u);
  ASSERT_EQ(clean.trace.size(), 600u);
  const double q_ah = base.cell.q_fresh_ah * base.scenario.soh, dt = base.scenario.dt_s;
  double drift = 0.0, i_prev = 0.0;
  for (std::size_t k = 0; k < err.trace.size(); ++k) {
    const double cmd = clean.trace[k].current_a;  // no errors: the applied current is the command
    const double applied = ((1.0 - 0.03) * cmd - 0.05) / 1.04;  // the reading (1.04 I + 0.05) regulated onto 0.97 cmd
    EXPECT_NEAR(err.trace[k].current_a, applied, 1e-12) << k;
    EXPECT_NEAR(readings[k].v_volt - err.trace[k].v_true_volt, -0.02, 1e-12) << k;
    EXPECT_NEAR(readings[k].i_amp, 1.04 * i_prev + 0.05, 1e-12) << k;  // the last applied current, as read
    EXPECT_NEAR(readings[k].soc - err.trace[k].soc_true, drift, 1e-12) << k;  // the BMS counted the sensor's error
    drift += (0.04 * applied + 0.05) * dt / (3600.0 * q_ah);
    i_prev = applied;
  }
  EXPECT_GT(drift, 0.002);  // 600 s of ~0.13 A counted too much: the SOC estimate runs high
  // The charger's cut is what the cell sees: less charge in, so less SOC.
  EXPECT_LT(err.trace.back().soc_true, clean.trace.back().soc_true);
  // An actuator error alone: the sensor reads the true (more) current, the SOC estimate does not drift.
  SimRequest a = base;
  std::vector<Measurement<double>> ra;
  a.readings_sink = &ra;
  a.scenario.actuator_gain_frac = 0.03;
  const SimResult act = simulate(a);
  EXPECT_NEAR(act.trace[10].current_a, 1.03 * clean.trace[10].current_a, 1e-12);
  EXPECT_NEAR(ra[11].i_amp, act.trace[10].current_a, 1e-12);
  EXPECT_NEAR(ra[11].soc, act.trace[11].soc_true, 1e-15);
  // The fields are checked like every scenario field.
  SimRequest bad = base;
  bad.scenario.i_sensor_gain_frac = -0.9;
  EXPECT_THROW(simulate(bad), InputError);
}

}  // namespace
}  // namespace krbms
