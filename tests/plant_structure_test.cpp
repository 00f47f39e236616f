// Issue 28 item 1: the twin's optional structure beyond the paper's ECM --
// one-state hysteresis (Plett 2015, vol. 1, sec. 2.7) and resistances as
// tables in SOC -- against solutions derived here by hand.
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "krbms/io/toml_io.hpp"
#include "krbms/sim/builtin_cells.hpp"
#include "krbms/sim/error.hpp"
#include "krbms/sim/plant.hpp"

namespace krbms {
namespace {

CellParams with_hysteresis(double m, double gamma) {
  CellParams c = builtin_cell("RW9");
  c.hyst_m_volt = m;
  c.hyst_gamma = gamma;
  c.ea_j_per_mol = 0.0;  // no temperature dependence: the voltage below is the formula's
  return c;
}

TEST(Hysteresis, ApproachesTheChargeBranchAsOneMinusExpOfTheSocMoved) {
  // Under constant charge current every step multiplies (V_h - M) by
  // exp(-gamma dSOC), so after any number of steps V_h = M (1 - exp(-gamma SOC moved)) from V_h = 0.
  const double m = 0.02, gamma = 12.0;
  const TheveninPlant p(with_hysteresis(m, gamma), PlantConditions{});
  PlantState x = p.initial_state(0.3);
  ASSERT_EQ(x.hyst_volt, 0.0);
  const double i = 1.5;
  for (int n = 1; n <= 600; ++n) {
    p.step(x, i, 1.0);
    const double moved = x.soc - 0.3;
    ASSERT_NEAR(x.hyst_volt, m * (1.0 - std::exp(-gamma * moved)), 1e-12) << "step " << n;
  }
  // ... and the terminal voltage carries it: OCV + V_h + I R0 + V1 + V2.
  const Resistances r = p.resistances(x);
  EXPECT_NEAR(p.terminal_voltage(x, i), p.ocv(x.soc) + x.hyst_volt + i * r.r0_ohm + x.v1_volt + x.v2_volt, 1e-14);
  EXPECT_GT(x.hyst_volt, 0.7 * m);  // 1 - exp(-12 x 0.125) = 0.78
}

TEST(Hysteresis, HoldsAtRestAndCrossesToTheDischargeBranch) {
  const double m = 0.015, gamma = 30.0;
  const TheveninPlant p(with_hysteresis(m, gamma), PlantConditions{});
  PlantState x = p.initial_state(0.6);
  x.hyst_volt = m;  // resting on the charge branch
  for (int n = 0; n < 3600; ++n) p.step(x, 0.0, 1.0);
  EXPECT_EQ(x.hyst_volt, m);  // a rest moves no SOC: the state holds
  const double soc0 = x.soc;
  for (int n = 0; n < 900; ++n) p.step(x, -2.0, 1.0);
  // From +M toward -M: V_h = -M + 2 M exp(-gamma |SOC moved|).
  EXPECT_NEAR(x.hyst_volt, -m + 2.0 * m * std::exp(-gamma * (soc0 - x.soc)), 1e-12);
  EXPECT_LT(x.hyst_volt, 0.0);
}

TEST(Hysteresis, ACellWithoutItIsThePapersTwin) {
  const CellParams c = builtin_cell("RW9");
  ASSERT_FALSE(c.has_hysteresis());
  ASSERT_FALSE(c.has_soc_resistances());
  const TheveninPlant p(c, PlantConditions{});
  PlantState x = p.initial_state(0.2);
  for (int n = 0; n < 500; ++n) p.step(x, n % 2 ? 2.0 : -1.0, 1.0);
  EXPECT_EQ(x.hyst_volt, 0.0);
  const Resistances r = p.resistances(x);
  EXPECT_EQ(p.terminal_voltage(x, 1.0), p.ocv(x.soc) + 1.0 * r.r0_ohm + x.v1_volt + x.v2_volt);
}

TEST(Diffusion, TheModesAreTheRootsOfTanBetaEqualsBeta) {
  // beta_k in (k pi, (k + 1/2) pi) with tan(beta) = beta; the sum of 1/beta^2
  // over all roots is 1/10 (the steady surface-minus-mean offset of a sphere
  // under constant flux, j R / (5 D): Carslaw & Jaeger sec. 9.3), so the
  // first eight carry a bit less: the tail, with the asymptotic roots
  // beta_k ~ (k + 1/2) pi - 1 / ((k + 1/2) pi), is 0.01126.
  double sum = 0.0;
  for (int k = 0; k < diffusion::kModes; ++k) {
    const double b = std::sqrt(diffusion::kBeta2[k]);
    EXPECT_GT(b, (k + 1) * M_PI);
    EXPECT_LT(b, (k + 1.5) * M_PI);
    EXPECT_NEAR(std::tan(b), b, 1e-9 * b) << "root " << k + 1;
    sum += 1.0 / diffusion::kBeta2[k];
  }
  double tail = 0.0;
  for (int k = 9; k < 200000; ++k) {
    const double b = (k + 0.5) * M_PI - 1.0 / ((k + 0.5) * M_PI);
    tail += 1.0 / (b * b);
  }
  EXPECT_NEAR(sum, 0.1 - tail, 2e-6);
}

CellParams with_diffusion(double tau_d, double gain) {
  CellParams c = builtin_cell("RW9");
  c.diff_tau_s = tau_d;
  c.diff_gain = gain;
  c.ea_j_per_mol = 0.0;  // tau_d at every temperature the reference one
  return c;
}

TEST(Diffusion, ConstantCurrentSettlesAtTheSteadyOffsetAndARestRelaxesIt) {
  // Under a constant SOC rate q each mode settles at (2/3) g q tau_d / beta_k^2,
  // so the surface offset at (2/3) g q tau_d sum_k 1/beta_k^2; at rest each
  // decays as exp(-t beta_k^2 / tau_d), and the voltage returns to the OCV.
  const double tau_d = 600.0, g = 0.5, i = 1.0;
  const TheveninPlant p(with_diffusion(tau_d, g), PlantConditions{});
  PlantState x = p.initial_state(0.3);
  for (int n = 0; n < 1200; ++n) p.step(x, i, 1.0);  // 40 tau_1: every mode settled
  const double q = i / (3600.0 * p.capacity_ah());
  double sum_inv = 0.0;
  for (double b2 : diffusion::kBeta2) sum_inv += 1.0 / b2;
  const double offset = diffusion::surface_offset(x.diff_soc);
  EXPECT_NEAR(offset, (2.0 / 3.0) * g * q * tau_d * sum_inv, 1e-9 * offset);
  EXPECT_GT(offset, 0.0);  // charging: the surface is fuller than the mean
  EXPECT_NEAR(x.diff_volt, p.ocv(x.soc + offset) - p.ocv(x.soc), 1e-12);
  EXPECT_GT(x.diff_volt, 0.0);
  const Resistances r = p.resistances(x);
  EXPECT_NEAR(p.terminal_voltage(x, i), p.ocv(x.soc) + x.diff_volt + i * r.r0_ohm + x.v1_volt + x.v2_volt, 1e-14);
  // A rest of 300 s: the slowest mode has decayed by exp(-300 beta_1^2 / tau_d).
  const double d1 = x.diff_soc[0];
  for (int n = 0; n < 300; ++n) p.step(x, 0.0, 1.0);
  EXPECT_NEAR(x.diff_soc[0], d1 * std::exp(-300.0 * diffusion::kBeta2[0] / tau_d), 1e-12 * d1);
  for (int n = 0; n < 3000; ++n) p.step(x, 0.0, 1.0);
  EXPECT_LT(std::fabs(x.diff_volt), 1e-9);
}

TEST(Diffusion, ACellWithoutItIsThePapersTwin) {
  const CellParams c = builtin_cell("RW9");
  ASSERT_FALSE(c.has_diffusion());
  const TheveninPlant p(c, PlantConditions{});
  PlantState x = p.initial_state(0.2);
  for (int n = 0; n < 500; ++n) p.step(x, n % 2 ? 2.0 : -1.0, 1.0);
  EXPECT_EQ(x.diff_volt, 0.0);
  for (double d : x.diff_soc) EXPECT_EQ(d, 0.0);
}

TEST(Diffusion, ASurfaceFarPastTheMeanStopsTheRunNamingIt) {
  // tau_d 10^6 s and g 100 (the schema's ends): at 2 A the surface SOC runs
  // ~0.07 ahead per second; once it passes 2.5 the plant is out of its
  // physical range (A42) and the error names the surface SOC, not the mean.
  const TheveninPlant p(with_diffusion(1e6, 100.0), PlantConditions{});
  PlantState x = p.initial_state(0.2);
  int n = 0;
  while (TheveninPlant::physical(x) && n < 3600) p.step(x, 2.0, 1.0), ++n;
  ASSERT_LT(n, 3600);
  EXPECT_LT(x.soc, 1.0);  // the mean is still in range
  try {
    TheveninPlant::fail_unphysical(x, "test");
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("the surface SOC of the solid diffusion"), std::string::npos) << e.what();
  }
  // A paper cell's state has no offset: the check is the SOC's own.
  PlantState y = TheveninPlant(builtin_cell("RW9"), PlantConditions{}).initial_state(0.5);
  EXPECT_TRUE(TheveninPlant::physical(y));
  y.diff_offset = 2.1;
  EXPECT_FALSE(TheveninPlant::physical(y));
}

TEST(Diffusion, TheSurfaceMayLeaveTheTableAndTheOcvContinuesLinearly) {
  // Near full the surface SOC passes 1: the OCV continues with its last
  // segment's slope instead of being clamped (which would hide the
  // overpotential exactly where a charge ends).
  const CellParams c = with_diffusion(3000.0, 1.0);
  const OcvTable& t = c.ocv;
  const std::size_t n = t.soc.size();
  const double slope = (t.v_volt[n - 1] - t.v_volt[n - 2]) / (t.soc[n - 1] - t.soc[n - 2]);
  EXPECT_NEAR(diffusion::ocv_extended(t, 1.02), t.v_volt[n - 1] + 0.02 * slope, 1e-12);
  const double slope0 = (t.v_volt[1] - t.v_volt[0]) / (t.soc[1] - t.soc[0]);
  EXPECT_NEAR(diffusion::ocv_extended(t, -0.01), t.v_volt[0] - 0.01 * slope0, 1e-12);
  EXPECT_EQ(diffusion::ocv_extended(t, 0.5), ocv_at(t, 0.5));
}

CellParams with_soc_tables() {
  CellParams c = builtin_cell("RW9");
  c.rsoc_soc = {0.0, 0.2, 1.0};
  c.rsoc_r0_factor = {2.0, 1.0, 1.5};
  c.rsoc_r1_factor = {3.0, 1.0, 1.0};
  c.rsoc_r2_factor = {1.0, 0.5, 4.0};
  return c;
}

TEST(SocResistances, AreTheTableTimesTheTemperatureAndAgeingLaw) {
  const CellParams c = with_soc_tables();
  PlantConditions cond;
  cond.soh = 0.9;
  const TheveninPlant p(c, cond);
  CellParams flat = c;
  flat.rsoc_soc.clear(), flat.rsoc_r0_factor.clear(), flat.rsoc_r1_factor.clear(), flat.rsoc_r2_factor.clear();
  const TheveninPlant q(flat, cond);
  const double t = 290.0;
  auto ratio = [&](double soc) {
    const Resistances a = p.resistances(t, 0.0, soc), b = q.resistances(t, 0.0, soc);
    return Resistances{a.r0_ohm / b.r0_ohm, a.r1_ohm / b.r1_ohm, a.r2_ohm / b.r2_ohm};
  };
  // At the points, between them (linear: SOC 0.6 is halfway from 0.2 to 1.0), and beyond the ends.
  EXPECT_NEAR(ratio(0.0).r0_ohm, 2.0, 1e-12);
  EXPECT_NEAR(ratio(0.1).r1_ohm, 2.0, 1e-12);
  EXPECT_NEAR(ratio(0.6).r0_ohm, 1.25, 1e-12);
  EXPECT_NEAR(ratio(0.6).r2_ohm, 2.25, 1e-12);
  EXPECT_NEAR(ratio(1.3).r2_ohm, 4.0, 1e-12);
  EXPECT_NEAR(ratio(-0.2).r0_ohm, 2.0, 1e-12);
  // The state's own SOC is the one used.
  PlantState x = p.initial_state(0.6);
  EXPECT_NEAR(p.resistances(x).r2_ohm / q.resistances(x).r2_ohm, 2.25, 1e-12);
}

TEST(SocResistances, ImpossibleTablesAreRefusedNamingTheField) {
  auto refused = [](CellParams c, const std::string& field) {
    try {
      validate(c, "cell.toml");
      ADD_FAILURE() << "accepted: " << field;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(field), std::string::npos) << e.what();
    }
  };
  CellParams c = with_soc_tables();
  c.rsoc_r1_factor.pop_back();
  refused(c, "rsoc_r1_factor");
  c = with_soc_tables();
  c.rsoc_soc = {0.0, 0.5, 0.4};
  refused(c, "rsoc_soc[2]");
  c = with_soc_tables();
  c.rsoc_r0_factor[1] = 0.0;
  refused(c, "rsoc_r0_factor[1]");
  c = with_soc_tables();
  c.rsoc_soc = {0.5}, c.rsoc_r0_factor = {1}, c.rsoc_r1_factor = {1}, c.rsoc_r2_factor = {1};
  refused(c, "rsoc_soc");
  c = with_hysteresis(0.01, -1.0);
  refused(c, "hyst_gamma");
  c = with_hysteresis(0.5, 10.0);
  refused(c, "hyst_m_volt");
}

TEST(CellFile, TheNewStructureRoundTripsAndAPaperCellWritesNoneOfIt) {
  CellParams c = with_soc_tables();
  c.hyst_m_volt = 0.012;
  c.hyst_gamma = 25.0;
  const std::string text = cell_to_toml(c);
  EXPECT_NE(text.find("hyst_m_volt"), std::string::npos);
  EXPECT_NE(text.find("rsoc_r2_factor"), std::string::npos);
  EXPECT_TRUE(identical(parse_cell_toml(text, "c.toml"), c));
  CellParams d = c;
  d.diff_tau_s = 1800.0;
  d.diff_gain = 0.4;
  const std::string with_diffusion = cell_to_toml(d);
  EXPECT_NE(with_diffusion.find("diff_gain"), std::string::npos);
  EXPECT_TRUE(identical(parse_cell_toml(with_diffusion, "c.toml"), d));
  const std::string paper = cell_to_toml(builtin_cell("RW9"));
  EXPECT_EQ(paper.find("hyst_"), std::string::npos);
  EXPECT_EQ(paper.find("diff_"), std::string::npos);
  EXPECT_EQ(paper.find("rsoc_"), std::string::npos);
  // A file with a bad table names the key's line.
  std::string wrong = text;
  const std::string key = "rsoc_r0_factor = [";
  wrong.insert(wrong.find(key) + key.size(), "-1, ");
  try {
    parse_cell_toml(wrong, "c.toml");
    ADD_FAILURE() << "accepted a 4-point factor table on 3 SOC points";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("rsoc_r0_factor"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace krbms
