// Issue 17: the mismatch classes, K-DO, K-AD (recommended) and the robustness experiment.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <set>

#include "krbms/control/kdo.hpp"
#include "krbms/sim/builtin_cells.hpp"
#include "krbms/sim/error.hpp"
#include "krbms/sim/limits.hpp"
#include "krbms/sim/schema.hpp"
#include "krbms/sim/simulate.hpp"
#include "krbms/study/robustness.hpp"
#include "test_support.hpp"

namespace krbms {
namespace {

// ---------------------------------------------------------------- classes

/// Every field of the believed model and every sensor reading of one step,
/// as numbers: what a mismatch class may change.
struct Belief {
  EcmModel<double> m;
  ChargeContext<double> ctx;
  MethodParams<double> bms;
};

Belief belief_of(const CellParams& cell, const Scenario& s) {
  return {believed_model(cell, s), charge_context(cell, s), bms_sensor_params(MethodParams<double>{}, s)};
}

TEST(MismatchClasses, EachChangesExactlyTheFieldItNames) {
  const CellParams cell = builtin_cell("RW9");
  const Scenario base = builtin_scenario("S1");
  const Belief b0 = belief_of(cell, base);
  const TheveninPlant plant0(cell, plant_conditions(base));
  // What each class may change: (believed OCV, believed Q, the BMS's sensor
  // sigmas, the plant's drift, the scenario's noise and sensor biases).
  for (const MismatchClass& c : mismatch_classes()) {
    if (c.real_cell) continue;  // another plant: checked below
    Scenario s = base;
    c.mutate(s);
    const Belief b = belief_of(cell, s);
    // The believed resistances and capacitances never change.
    EXPECT_EQ(b.m.r0_ohm, b0.m.r0_ohm) << c.id;
    EXPECT_EQ(b.m.r1_ohm, b0.m.r1_ohm) << c.id;
    EXPECT_EQ(b.m.r2_ohm, b0.m.r2_ohm) << c.id;
    EXPECT_EQ(b.m.c1_farad, b0.m.c1_farad) << c.id;
    EXPECT_EQ(b.m.c2_farad, b0.m.c2_farad) << c.id;
    EXPECT_EQ(b.ctx.i_max_amp, b0.ctx.i_max_amp) << c.id;
    // The believed capacity: only cap+-10 % and the worst case (+10 %).
    const double q_expected = c.id == "cap+10%" || c.id == "worst" ? 1.10 : c.id == "cap-10%" ? 0.90 : 1.0;
    EXPECT_NEAR(b.m.q_ah, b0.m.q_ah * q_expected, 1e-12) << c.id;
    // The believed OCV: offset o and tilt t (error t (SOC - 0.5) / 0.8), at two SOCs.
    const double o = c.id == "ocv+20mV" ? 0.02 : c.id == "ocv-20mV" || c.id == "worst" ? -0.02 : 0.0;
    const double t = c.id == "tilt+20mV" ? 0.02 : c.id == "tilt-20mV" || c.id == "worst" ? -0.02 : 0.0;
    for (double soc : {0.1, 0.5, 0.9})
      EXPECT_NEAR(b.m.ocv(soc) - b0.m.ocv(soc), o + t * (soc - 0.5) / 0.8, 1e-12) << c.id << " at " << soc;
    // The operating classes of issue 27 change one operating field each, to the value their id names.
    Scenario back = s;
    bool operating = true;
    if (c.id.rfind("amb", 0) == 0) {
      EXPECT_EQ(s.t_amb_c, std::stod(c.id.substr(3))) << c.id;
      back.t_amb_c = base.t_amb_c;
    } else if (c.id == "soh-0.1") {
      EXPECT_NEAR(s.soh, base.soh - 0.1, 1e-15);
      back.soh = base.soh;
    } else if (c.id.rfind("soc0=", 0) == 0) {
      EXPECT_EQ(s.soc0, std::stod(c.id.substr(5))) << c.id;
      back.soc0 = base.soc0;
    } else if (c.id.rfind("dt", 0) == 0) {
      EXPECT_EQ(c.id.substr(c.id.size() - 1), "s") << c.id;
      EXPECT_EQ(s.dt_s, std::stod(c.id.substr(2))) << c.id;
      back.dt_s = base.dt_s;
    } else {
      operating = false;
    }
    // The plant: among the belief classes only the drift changes it (at t = 0 it is the same cell).
    const TheveninPlant plant(cell, plant_conditions(s));
    const double late = 0.9 * nominal_charge_s(s);
    const double drift = c.id == "drift+30%" || c.id == "worst" ? 0.30 : 0.0;
    if (!operating) {
      EXPECT_NEAR(plant.resistances(298.15, late, 0.5).r0_ohm / plant0.resistances(298.15, late, 0.5).r0_ohm, 1.0 + drift * 0.9,
                  1e-12)
          << c.id;
    }
    // The sensors: noise scale and biases only where named.
    EXPECT_EQ(s.noise_scale, c.id == "noise4x" || c.id == "worst" ? 4.0 : 1.0) << c.id;
    EXPECT_EQ(s.soc_bias, c.id == "soc+3%" ? 0.03 : c.id == "soc-3%" || c.id == "worst" ? -0.03 : 0.0) << c.id;
    EXPECT_EQ(s.temp_bias_c, c.id == "temp+3C" || c.id == "worst" ? 3.0 : c.id == "temp-3C" ? -3.0 : 0.0) << c.id;
    // The sensor and actuator classes (A47): one field each, to the value and sign their id names.
    EXPECT_EQ(s.v_sensor_bias_v, c.id == "vbias-10mV" ? -0.010 : c.id == "vbias+10mV" ? 0.010 : 0.0) << c.id;
    EXPECT_EQ(s.i_sensor_bias_a, c.id == "ibias-50mA" ? -0.050 : c.id == "ibias+50mA" ? 0.050 : 0.0) << c.id;
    EXPECT_EQ(s.i_sensor_gain_frac, c.id == "igain-2%" ? -0.02 : c.id == "igain+2%" ? 0.02 : 0.0) << c.id;
    EXPECT_EQ(s.actuator_gain_frac, c.id == "act+3%" ? 0.03 : c.id == "act-3%" ? -0.03 : 0.0) << c.id;
    // Only a voltage sensor reading low lets the goal allow more overshoot, by exactly its bias.
    EXPECT_EQ(c.ov_allowance_mv, c.id == "vbias-10mV" ? 10.0 : 0.0) << c.id;
    // The BMS knows the noise it is given: the EKF's and K-DO's sigmas follow noise_scale.
    EXPECT_EQ(b.bms.kdo.sigma_v_volt, b0.bms.kdo.sigma_v_volt * s.noise_scale) << c.id;
    EXPECT_EQ(b.bms.ekf.sigma_soc, b0.bms.ekf.sigma_soc * s.noise_scale) << c.id;
    // Nothing else of the scenario moves.
    back.ocv_offset_v = base.ocv_offset_v;
    back.ocv_tilt_v = base.ocv_tilt_v;
    back.capacity_belief_frac = base.capacity_belief_frac;
    back.soc_bias = base.soc_bias;
    back.temp_bias_c = base.temp_bias_c;
    back.noise_scale = base.noise_scale;
    back.r0_drift_frac = base.r0_drift_frac;
    back.v_sensor_bias_v = base.v_sensor_bias_v;
    back.i_sensor_bias_a = base.i_sensor_bias_a;
    back.i_sensor_gain_frac = base.i_sensor_gain_frac;
    back.actuator_gain_frac = base.actuator_gain_frac;
    back.id = base.id;
    EXPECT_TRUE(identical(back, base)) << c.id;
  }
}

/// Records what the charger hands the controller; applies a fixed current.
class Recorder final : public Controller<double> {
 public:
  std::vector<Measurement<double>> seen;
  void reset() noexcept override {}
  StepResult<double> step(const Measurement<double>& m) noexcept override {
    seen.push_back(m);
    StepResult<double> o;
    o.current_a = 1.0;
    return o;
  }
  ControllerCounters counters() const noexcept override { return {}; }
};

TEST(Robustness, AChargeThatLeavesThePlantsPhysicalRangeEndsThereAsARunawayWhenAsked) {
  // A charger holding 1 A whatever the voltage, over a fixed window (stop rule horizon) longer than it
  // takes to pass 250 % SOC, t = (2.5 - 0.1) Q / 1 A. simulate() refuses it
  // by default (issue 25); with end_at_plant_limit (krbms robustness: the EKF at 10 s) the charge ends
  // at its last physical state, flagged as a runaway.
  Recorder fixed;
  SimRequest r;
  r.cell = builtin_cell("RW9");
  r.scenario = builtin_scenario("S1");
  r.scenario.horizon_s = 40000.0;
  r.scenario.stop = StopRule::kHorizon;
  r.method = "cccv";  // labels the record
  r.controller = &fixed;
  EXPECT_THROW(simulate(r), InputError);
  r.end_at_plant_limit = true;
  const RunRecord rec = simulate(r).record;
  EXPECT_TRUE(rec.ended_rising);
  EXPECT_LE(rec.final_soc, limits::kMaxPlantSoc);
  EXPECT_GT(rec.final_soc, limits::kMaxPlantSoc - 0.01);  // 1 A for 1 s is 1.3e-4 of SOC
  const double t_expected = (limits::kMaxPlantSoc - r.scenario.soc0) * r.cell.q_fresh_ah * 3600.0;
  EXPECT_NEAR(rec.end_s, t_expected, 0.02 * t_expected);  // the capacity at SOH 1 is the fresh one
  EXPECT_GT(rec.ov_mv, 100.0);
}

TEST(MismatchClasses, SensorBiasesShiftTheReadingsTheControllerSeesAndNothingElse) {
  // Noise-free: each reading is the truth plus exactly the named bias; the
  // plant (its true voltage) does not move.
  auto readings = [](const Scenario& sc) {
    Recorder rec;
    SimRequest r;
    r.cell = builtin_cell("RW9");
    r.scenario = sc;
    r.scenario.noise_scale = 0.0;
    r.scenario.horizon_s = 50.0;
    r.controller = &rec;
    r.record_trace = true;
    const SimResult res = simulate(r);
    return std::make_pair(rec.seen, res.trace);
  };
  const Scenario s = builtin_scenario("S1");
  Scenario b = s;
  b.soc_bias = 0.03;
  b.temp_bias_c = -3.0;
  const auto [m0, t0] = readings(s);
  const auto [m1, t1] = readings(b);
  ASSERT_EQ(m0.size(), 50u);
  ASSERT_EQ(m1.size(), 50u);
  for (std::size_t k = 0; k < m0.size(); ++k) {
    EXPECT_EQ(t0[k].v_true_volt, t1[k].v_true_volt) << k;
    EXPECT_EQ(m1[k].v_volt, m0[k].v_volt) << k;
    EXPECT_EQ(m1[k].i_amp, m0[k].i_amp) << k;
    EXPECT_NEAR(m1[k].soc - t1[k].soc_true, 0.03, 1e-15) << k;
    EXPECT_NEAR(m0[k].soc - t0[k].soc_true, 0.0, 1e-15) << k;
    EXPECT_NEAR(m1[k].temp_c - t1[k].temp_c, -3.0, 1e-12) << k;
    EXPECT_NEAR(m0[k].temp_c - t0[k].temp_c, 0.0, 1e-12) << k;
  }
}

TEST(MismatchClasses, TheRealCellClassBelievesTheLiteratureCell) {
  const MismatchClass* rc = nullptr;
  for (const auto& c : mismatch_classes())
    if (c.real_cell) rc = &c;
  ASSERT_NE(rc, nullptr);
  Scenario s = builtin_scenario("S1");
  rc->mutate(s);
  const CellParams plant = builtin_cell("RW26");
  const CellParams lit = builtin_cell(s.belief_cell, kLiteratureCellSet);
  const EcmModel<double> m = believed_model(plant, s);
  EXPECT_EQ(m.r0_ohm, lit.r0_ohm);  // mismatch 0: the literature cell's own resistance
  EXPECT_EQ(m.q_ah, lit.q_fresh_ah);
  EXPECT_NE(m.r0_ohm, plant.r0_ohm);
  EcmModel<double> lit_m;
  ASSERT_TRUE(lit_m.ocv.assign(lit.ocv.soc.data(), lit.ocv.v_volt.data(), static_cast<int>(lit.ocv.soc.size())));
  EXPECT_EQ(m.ocv(0.5), lit_m.ocv(0.5));
  // An unknown belief cell is refused, naming the field.
  s.belief_cell = "RW99";
  try {
    validate(s, "scenario S1");
    FAIL() << "no exception";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("belief_cell = 'RW99'"), std::string::npos) << e.what();
  }
}

// Issue 27 item 3, A47: the causal oracle keeps the *measured* voltage at
// 4.20 V, so a sensor reading b low lets the true voltage reach 4.20 V + |b|;
// without a voltage sensor bias it is the oracle bit for bit. Both oracles
// get what they command, up to what the charger delivers at I_max.
TEST(Oracles, TheCausalOracleRegulatesTheSensorAndBothRespectTheCharger) {
  SimRequest r;
  r.cell = builtin_cell("RW9");
  r.scenario = builtin_scenario("S3");  // 4.20 V comes at ~900 s: most of the charge is voltage-limited
  r.method = "oracle";
  r.record_trace = true;
  SimRequest c = r;
  c.method = "oracle_causal";
  const SimResult o = simulate(r), oc = simulate(c);
  EXPECT_EQ(oc.record.t80_s, o.record.t80_s);
  ASSERT_EQ(oc.trace.size(), o.trace.size());
  for (std::size_t k = 0; k < o.trace.size(); ++k) ASSERT_EQ(oc.trace[k].current_a, o.trace[k].current_a) << k;
  r.scenario.v_sensor_bias_v = c.scenario.v_sensor_bias_v = -0.010;
  const SimResult o2 = simulate(r), oc2 = simulate(c);
  EXPECT_EQ(o2.record.ov_mv, o.record.ov_mv);          // the oracle reads no sensor
  EXPECT_NEAR(oc2.record.ov_mv, 10.0, 1e-6);           // the true voltage held at 4.21 V
  EXPECT_LT(oc2.record.t80_s, o2.record.t80_s);        // and so it charges faster than the oracle
  r.scenario.v_sensor_bias_v = 0.0;
  r.scenario.actuator_gain_frac = -0.03;  // the charger delivers 3 % less: at most 0.97 I_max
  const SimResult o3 = simulate(r);
  double peak = 0.0;
  for (const auto& row : o3.trace) peak = std::max(peak, row.current_a);
  const double i_max = charge_context(r.cell, r.scenario).i_max_amp;
  EXPECT_NEAR(peak, 0.97 * i_max, 1e-9);
  EXPECT_GT(o3.record.t80_s, o.record.t80_s);
  // A current sensor reading 0.2 A low: a 0 A command still gets 0.2 A, the oracle too.
  r.scenario.actuator_gain_frac = 0.0;
  r.scenario.stop = StopRule::kHorizon;  // on into the taper
  r.scenario.horizon_s = 7200;
  auto lowest = [](const SimResult& s) {
    double low = 1e9;
    for (const auto& row : s.trace) low = std::min(low, row.current_a);
    return low;
  };
  EXPECT_LT(lowest(simulate(r)), 0.2);  // without the bias the taper goes below 0.2 A
  r.scenario.i_sensor_bias_a = -0.2;
  EXPECT_GE(lowest(simulate(r)), 0.2 - 1e-12);
}

// ------------------------------------------------------------------- K-DO

TEST(Kdo, WithoutMismatchOrNoiseItMatchesTheOracle) {
  // Issue 17: noise-free sensors and no mismatch -- the believed model is the
  // plant's at its true condition, and the plant stays at that condition (a
  // heat capacity ~2e4 x the cell's: no self-heating, which a static ECM
  // cannot follow): t80 within 1 % of the oracle's, OV within 1 mV.
  for (const auto& name : builtin_cell_names())
    for (const char* sc : {"S1", "S3", "S5"}) {
      SimRequest r;
      r.cell = builtin_cell(name);
      r.cell.cp_j_per_kg_k = 1e4;  // with 100 kg: ~2e4 x the cell's heat capacity
      r.cell.mass_kg = 100.0;
      r.scenario = builtin_scenario(sc);
      r.scenario.noise_scale = 0.0;
      r.scenario.mismatch = 0.0;
      r.scenario.belief = BeliefReference::kTrueCondition;
      r.method = "recommended";
      const RunRecord k = simulate(r).record;
      r.method = "oracle";
      const RunRecord o = simulate(r).record;
      EXPECT_LE(k.ov_mv, o.ov_mv + 1.0) << name << " " << sc;
      EXPECT_NEAR(k.t80_s / o.t80_s, 1.0, 0.01) << name << " " << sc;
      EXPECT_EQ(k.invalid_current_steps, 0u);
    }
}

TEST(Kdo, IdentifiesAnExtraResistanceAndAnOffsetFromAPlantWrittenOutHere) {
  // The plant: the believed model's own equations (exact ZOH of each RC pair,
  // coulomb counting) written out here, with R0 = 2 R0,m and the OCV 15 mV
  // above the believed one, noise-free. At a constant current K-DO learns
  // the extra resistance as r_x (the two are interchangeable there); below
  // the learning current what is left is learned as the offset d. At the end
  // the true voltage sits at V_target - margin.
  const EcmModel<double> md = test::model();
  ChargeContext<double> ctx = test::context();
  KdoConfig<double> cfg;
  KdoController<double> k(md, ctx, cfg);
  double soc = 0.5, v1 = 0, v2 = 0, i_prev = 0;
  const double a1 = std::exp(-ctx.dt_s / (md.r1_ohm * md.c1_farad)), a2 = std::exp(-ctx.dt_s / (md.r2_ohm * md.c2_farad));
  const double offset = 0.015, r0 = 2.0 * md.r0_ohm;
  double v_true = 0;
  for (int n = 0; n < 6000; ++n) {
    Measurement<double> m;
    m.time_s = n;
    m.soc = soc;
    m.temp_c = 25;
    v_true = md.ocv(soc) + offset + i_prev * r0 + v1 + v2;
    m.v_volt = v_true;
    m.i_amp = i_prev;
    const double i = k.step(m).current_a;
    ASSERT_GE(i, 0.0);
    ASSERT_LE(i, ctx.i_max_amp);
    v1 = a1 * v1 + (1 - a1) * md.r1_ohm * i;
    v2 = a2 * v2 + (1 - a2) * md.r2_ohm * i;
    soc += i * ctx.dt_s / (3600.0 * md.q_ah);
    i_prev = i;
  }
  // The voltage the next step sees with the last current: at the aim.
  EXPECT_NEAR(v_true, ctx.v_target_volt - cfg.margin_v, 2e-4);
  // The identified model explains the residual at the last current.
  EXPECT_NEAR(k.offset_v() + i_prev * k.extra_resistance(), offset + i_prev * (r0 - md.r0_ohm), 2e-4);
}

TEST(Kdo, RefusesImpossibleParameters) {
  const EcmModel<double> md = test::model();
  const ChargeContext<double> ctx = test::context();
  EXPECT_EQ(KdoController<double>::check(md, ctx, KdoConfig<double>{}), ConfigStatus::kOk);
  auto bad = [&](auto set) {
    KdoConfig<double> c;
    set(c);
    return KdoController<double>::check(md, ctx, c) == ConfigStatus::kBadParameter;
  };
  EXPECT_TRUE(bad([](KdoConfig<double>& c) { c.r_gain = 0; }));
  EXPECT_TRUE(bad([](KdoConfig<double>& c) { c.soc_gain = 1.5; }));
  EXPECT_TRUE(bad([](KdoConfig<double>& c) { c.margin_v = -0.001; }));
  EXPECT_TRUE(bad([](KdoConfig<double>& c) { c.sigma_v_volt = std::nan(""); }));
  EXPECT_TRUE(bad([](KdoConfig<double>& c) { c.min_current_frac = 2; }));
}

// ------------------------------------------------------------- experiment

TEST(Robustness, RowsClassesAndVerdictsFollowFromTheRuns) {
  ExperimentSettings s;
  s.cells = {builtin_cell("RW9")};
  s.trials = 2;
  s.threads = 2;
  const RobustnessResult r = run_robustness(s);
  const std::size_t n_methods = robustness_methods().size();
  // 14 belief classes, 10 operating (dt2s and dt10s with them) and 8 sensor/actuator classes x 3 scenarios
  // on RW9, but amb5C in S3 (S3 is at 5 degC: its clean row), RW9 with real-RW resistances in S1, S3, S5,
  // plus the real cell in S1 and S3.
  EXPECT_EQ(r.rows.size(), (14 * 3 + 10 * 3 - 1 + 8 * 3 + 3 + 2) * n_methods);
  // The rw-R rows ran on RW9 with the RW-level resistances (its own part), at the scenario's own conditions.
  const ExperimentPart* rw_r = nullptr;
  for (const auto& part : r.parts)
    if (part.name == "rw-R") rw_r = &part;
  ASSERT_NE(rw_r, nullptr);
  ASSERT_FALSE(rw_r->runs.empty());
  for (const auto& run : rw_r->runs) EXPECT_EQ(run.scenario.rfind("-rw-R"), run.scenario.size() - 5) << run.scenario;
  for (const auto& x : r.rows) EXPECT_FALSE(x.mismatch == "amb5C" && x.scenario == "S3");
  EXPECT_EQ(r.classes.size(), mismatch_classes().size() * n_methods);
  EXPECT_EQ(r.verdicts.size(), mismatch_classes().size());
  std::set<std::string> ids;
  for (const auto& c : mismatch_classes()) ids.insert(c.id);
  EXPECT_EQ(ids.size(), mismatch_classes().size());
  // Each row's numbers are its runs' (recomputed here from the part's records).
  const RobustnessRow* row = nullptr;
  for (const auto& x : r.rows)
    if (x.mismatch == "soc-3%" && x.scenario == "S5" && x.method == "kr") row = &x;
  ASSERT_NE(row, nullptr);
  std::vector<double> ov, t80, t80_oracle;
  for (const auto& run : r.parts[0].runs) {
    if (run.scenario != "S5-soc-3%") continue;
    if (run.method == "kr") {
      ov.push_back(run.ov_mv);
      t80.push_back(run.t80_s);
    }
    if (run.method == "oracle") t80_oracle.push_back(run.t80_s);
  }
  ASSERT_EQ(ov.size(), 2u);
  EXPECT_DOUBLE_EQ(row->mean_ov_mV, (ov[0] + ov[1]) / 2);
  EXPECT_DOUBLE_EQ(row->p95_ov_mV, std::max(ov[0], ov[1]));  // nearest rank of 2: the larger
  EXPECT_DOUBLE_EQ(row->t80_over_oracle, ((t80[0] + t80[1]) / 2) / ((t80_oracle[0] + t80_oracle[1]) / 2));
  EXPECT_EQ(row->goal_met, row->p95_ov_mV <= kGoalP95OvMv && row->t80_over_oracle <= kGoalT80Ratio);
  // The oracle never overshoots (beyond the rounding of its root search: 1e-15 V in the cold
  // classes); the clean class is the paper's scenario itself.
  for (const auto& x : r.rows)
    if (x.method == "oracle") {
      EXPECT_LE(x.p95_ov_mV, 1e-9) << x.mismatch;
    }
  for (const auto& run : r.parts[0].runs) EXPECT_NE(run.scenario, "S1-clean");
}

}  // namespace
}  // namespace krbms
