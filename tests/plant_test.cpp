// The digital twin against hand-derived solutions (spec §2).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include "krbms/base/lut.hpp"
#include "krbms/base/rc.hpp"
#include "krbms/sim/error.hpp"
#include "krbms/sim/builtin_cells.hpp"
#include "krbms/sim/plant.hpp"

namespace krbms {
namespace {

CellParams cell() { return builtin_cell("RW9"); }

TEST(RcPair, StepResponseEqualsAnalyticSolution) {
  // From rest under constant I: V(t) = R I (1 - exp(-t / (R C))).
  const double r = 0.02, c = 1500.0, i = 2.0;
  double v = 0.0;
  for (int n = 1; n <= 300; ++n) {
    v = rc_step(v, rc_decay(r, c, 1.0), r, i);
    EXPECT_NEAR(v, r * i * (1.0 - std::exp(-n / (r * c))), 1e-12) << "t = " << n;
  }
}

TEST(RcPair, ZeroOrderHoldIsExactForAnyStep) {
  const double r = 0.03, c = 800.0, i = 1.7;
  double once = 0.013, tenth = 0.013;
  once = rc_step(once, rc_decay(r, c, 1.0), r, i);
  for (int k = 0; k < 10; ++k) tenth = rc_step(tenth, rc_decay(r, c, 0.1), r, i);
  EXPECT_NEAR(once, tenth, 1e-15);
}

TEST(Plant, OneStepOfOneSecondEqualsTenOfATenthUnderConstantCurrent) {
  // Thermal feedback changes R within the step; with Ea = 0 no R depends on
  // the temperature, so the ZOH is exact (the largest physical mass, 100 kg,
  // keeps the temperature near constant too).
  CellParams c = cell();
  c.ea_j_per_mol = 0.0;
  c.mass_kg = 100.0;
  const TheveninPlant p(c, PlantConditions{});
  PlantState a = p.initial_state(0.3), b = a;
  a.v1_volt = b.v1_volt = 0.01;
  p.step(a, 1.5, 1.0);
  for (int k = 0; k < 10; ++k) p.step(b, 1.5, 0.1);
  EXPECT_NEAR(a.v1_volt, b.v1_volt, 1e-14);
  EXPECT_NEAR(a.v2_volt, b.v2_volt, 1e-14);
  EXPECT_NEAR(a.soc, b.soc, 1e-14);
  EXPECT_NEAR(a.time_s, b.time_s, 1e-12);
}

TEST(Plant, SocGainIsChargeOverCapacity) {
  const CellParams c = cell();
  PlantConditions cond;
  cond.soh = 0.8;
  const TheveninPlant p(c, cond);
  PlantState x = p.initial_state(0.2);
  double charge_as = 0.0;
  for (int n = 0; n < 500; ++n) {
    const double i = 0.5 + 0.001 * n;
    p.step(x, i, 1.0);
    charge_as += i;
  }
  EXPECT_NEAR(x.soc - 0.2, charge_as / (3600.0 * c.q_fresh_ah * 0.8), 1e-12);
}

TEST(Plant, ArrheniusFactorAt5CMatchesFormula) {
  const TheveninPlant p(cell(), PlantConditions{});
  const double expected = std::exp(25000.0 / 8.314462618 * (1.0 / 278.15 - 1.0 / 298.15));
  EXPECT_NEAR(p.arrhenius(278.15) / p.arrhenius(298.15), expected, 1e-12);
  EXPECT_NEAR(p.arrhenius(298.15), 1.0, 1e-15);
  EXPECT_NEAR(expected, 2.0656, 1e-3);  // sanity: about 2x at 5 degC
}

TEST(Plant, ResistancesScaleWithTemperatureAgeAndDrift) {
  const CellParams c = cell();
  PlantConditions cond;
  cond.soh = 0.8;
  cond.r0_drift_frac = 0.3;
  cond.r0_drift_ramp_s = 1000.0;
  const TheveninPlant p(c, cond);
  const double f = p.arrhenius(278.15);
  const Resistances start = p.resistances(278.15, 0.0, 0.5);
  EXPECT_NEAR(start.r0_ohm, c.r0_ohm * 1.8 * f, 1e-15);  // +80 % at SOH 0.8 (spec §2)
  EXPECT_NEAR(start.r1_ohm, c.r1_ohm * 1.5 * f, 1e-15);  // +50 %
  EXPECT_NEAR(start.r2_ohm, c.r2_ohm * 1.5 * f, 1e-15);
  EXPECT_NEAR(p.resistances(278.15, 500.0, 0.5).r0_ohm, start.r0_ohm * 1.15, 1e-15);
  EXPECT_NEAR(p.resistances(278.15, 5000.0, 0.5).r0_ohm, start.r0_ohm * 1.3, 1e-15);
  // Linear in (1 - SOH) between: SOH 0.9 gives half the growth.
  cond = PlantConditions{};
  cond.soh = 0.9;
  EXPECT_NEAR(TheveninPlant(c, cond).r0_age_factor(), 1.4, 1e-12);
}

TEST(Plant, TemperatureApproachesSteadyStateWithThermalTimeConstant) {
  // Q_gen constant: make the RC pairs small (the smallest physical R, 1e-6
  // Ohm: tau = R C well below a step, settled within the first), so Q = I^2
  // (R0 + R1 + R2), and Ea = 0 so no R changes with temperature.
  CellParams c = cell();
  c.ea_j_per_mol = 0.0;
  c.r1_ohm = c.r2_ohm = 1e-6;
  const TheveninPlant p(c, PlantConditions{});
  PlantState x = p.initial_state(0.5);
  const double i = 2.0, q = i * i * (c.r0_ohm + c.r1_ohm + c.r2_ohm);
  const double t_inf = 298.15 + q / c.ha_w_per_k;
  const double tau = c.mass_kg * c.cp_j_per_kg_k / c.ha_w_per_k;
  // The RC pairs start at 0 V: their heat I^2 (R1 + R2) is missing for at
  // most the first 1 s step, so the temperature lags by at most that energy
  // over the heat capacity (1.8e-7 K here), and never more as it decays.
  const double tol = i * i * (c.r1_ohm + c.r2_ohm) * 1.0 / (c.mass_kg * c.cp_j_per_kg_k) + 1e-9;
  for (int n = 1; n <= 900; ++n) {
    p.step(x, i, 1.0);
    if (n % 100 == 0) {
      EXPECT_NEAR(x.temp_k, t_inf + (298.15 - t_inf) * std::exp(-n / tau), tol) << "t = " << n;
    }
  }
}

TEST(Plant, TerminalVoltageIsOcvPlusOhmicPlusPolarization) {
  const CellParams c = cell();
  const TheveninPlant p(c, PlantConditions{});
  PlantState x = p.initial_state(0.5);
  x.v1_volt = 0.01;
  x.v2_volt = 0.02;
  EXPECT_NEAR(p.terminal_voltage(x, 2.0), 3.777 + 2.0 * c.r0_ohm + 0.03, 1e-12);
}

TEST(Plant, RejectsImpossibleConditionsNamingTheField) {
  PlantConditions cond;
  cond.soh = 0.0;
  try {
    TheveninPlant p(cell(), cond);
    FAIL() << "SOH 0 accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("soh"), std::string::npos) << e.what();
  }
  cond.soh = 1.0;
  cond.t_amb_c = std::nan("");
  EXPECT_THROW(TheveninPlant(cell(), cond), InputError);
  const TheveninPlant p(cell(), PlantConditions{});
  EXPECT_THROW(p.initial_state(1.5), InputError);
}

TEST(BuiltinCells, MatchThePaperTableAndAreValid) {
  struct Row { const char* name; double q, soh_lo, soh_hi, ocv_half; };
  const Row rows[] = {{"RW9", 2.079, 0.36, 1.01, 3.777}, {"RW3", 1.985, 0.53, 1.01, 3.768},
                      {"RW20", 2.102, 0.50, 1.01, 3.772}, {"RW13", 2.061, 0.53, 1.03, 3.783}};
  for (const auto& r : rows) {
    const CellParams c = builtin_cell(r.name);
    EXPECT_EQ(c.q_fresh_ah, r.q);
    EXPECT_EQ(c.soh_min, r.soh_lo);
    EXPECT_EQ(c.soh_max, r.soh_hi);
    EXPECT_NEAR(ocv_at(c.ocv, 0.5), r.ocv_half, 1e-12);
    EXPECT_NEAR(ocv_at(c.ocv, 1.0), 4.20, 1e-12);
    EXPECT_NO_THROW(validate(c));
  }
  EXPECT_THROW(builtin_cell("RW99"), UsageError);
}

TEST(Ocv, InterpolatesLinearlyAndExtrapolatesTheEndSegments) {
  OcvTable t{{0.0, 0.5, 1.0}, {3.0, 3.8, 4.2}};
  EXPECT_DOUBLE_EQ(ocv_at(t, 0.25), 3.4);
  EXPECT_DOUBLE_EQ(ocv_at(t, 0.75), 4.0);
  EXPECT_DOUBLE_EQ(ocv_at(t, -0.1), 3.0 - 0.1 * 1.6);  // slope of the first segment
  EXPECT_DOUBLE_EQ(ocv_at(t, 1.2), 4.2 + 0.2 * 0.8);   // slope of the last segment
}

/// Query points that stress a segment search: random values, every grid point
/// and its two floating-point neighbours, and points outside the table.
std::vector<double> queries(const std::vector<double>& x) {
  std::mt19937_64 g(7);
  std::uniform_real_distribution<double> u(x.front() - 0.2, x.back() + 0.2);
  std::vector<double> q;
  for (int k = 0; k < 2000; ++k) q.push_back(u(g));
  for (double v : x) {
    q.push_back(v);
    q.push_back(std::nextafter(v, -1e9));
    q.push_back(std::nextafter(v, 1e9));
  }
  return q;
}

TEST(Ocv, PlantLookupEqualsTheBisectionBitForBit) {
  // The plant finds the segment in O(1) on an evenly spaced grid; the value
  // must be exactly ocv_at's bisection, on and off the grid points (the
  // bisection itself is checked against std::upper_bound in Lut.*).
  CellParams c = cell();
  ASSERT_GT(even_inv_spacing(c.ocv.soc.data(), static_cast<int>(c.ocv.soc.size())), 0.0);  // 51 even points
  for (int variant = 0; variant < 2; ++variant) {
    if (variant == 1) {  // an uneven grid: the bisection path
      c.ocv.soc = {0.0, 0.02, 0.1, 0.35, 0.5, 0.8, 0.97, 1.0};
      c.ocv.v_volt = {3.0, 3.3, 3.5, 3.7, 3.8, 4.0, 4.15, 4.2};
      ASSERT_EQ(even_inv_spacing(c.ocv.soc.data(), 8), 0.0);
    }
    const TheveninPlant p(c, PlantConditions{});
    for (double s : queries(c.ocv.soc)) ASSERT_EQ(p.ocv(s), ocv_at(c.ocv, s)) << "variant " << variant << " soc " << s;
  }
}

TEST(Lut, EvenGridSegmentEqualsTheBisection) {
  // Evenly spaced SOC grid (the controller's believed OCV): the O(1) guess
  // with its correction must return the segment x[lo] <= xq < x[lo + 1].
  const CellParams c = cell();
  Lut<double> even;
  ASSERT_TRUE(even.assign(c.ocv.soc.data(), c.ocv.v_volt.data(), static_cast<int>(c.ocv.soc.size())));
  ASSERT_GT(even.inv_spacing, 0.0);
  Lut<double> bisect = even;
  bisect.inv_spacing = 0.0;  // forces the bisection
  for (double q : queries(c.ocv.soc)) {
    EXPECT_EQ(even(q), bisect(q)) << q;
    EXPECT_EQ(even.slope(q), bisect.slope(q)) << q;
    if (q > even.x[0] && q < even.x[even.n - 1]) {
      const int lo = static_cast<int>(std::upper_bound(even.x, even.x + even.n, q) - even.x) - 1;
      ASSERT_EQ(even.segment(q), lo) << q;
    }
  }
  // The same grid in float (a float controller's believed OCV) is off its
  // even points by its rounding alone: still the O(1) guess, and the same
  // segments as the bisection.
  Lut<float> evenf;
  ASSERT_TRUE(evenf.assign(c.ocv.soc.data(), c.ocv.v_volt.data(), static_cast<int>(c.ocv.soc.size())));
  ASSERT_GT(evenf.inv_spacing, 0.0f);
  Lut<float> bisectf = evenf;
  bisectf.inv_spacing = 0.0f;
  for (double qd : queries(c.ocv.soc)) {
    const float q = static_cast<float>(qd);
    EXPECT_EQ(evenf(q), bisectf(q)) << q;
    if (q > evenf.x[0] && q < evenf.x[evenf.n - 1]) {
      const int lo = static_cast<int>(std::upper_bound(evenf.x, evenf.x + evenf.n, q) - evenf.x) - 1;
      ASSERT_EQ(evenf.segment(q), lo) << q;
    }
  }
  // A grid that is not even is detected (and then bisected).
  const double xs[] = {0.0, 0.1, 0.5, 1.0}, ys[] = {3.0, 3.5, 3.8, 4.2};
  Lut<double> uneven;
  ASSERT_TRUE(uneven.assign(xs, ys, 4));
  EXPECT_EQ(uneven.inv_spacing, 0.0);
  EXPECT_DOUBLE_EQ(uneven(0.3), 3.5 + 0.5 * 0.3);
}

}  // namespace
}  // namespace krbms
