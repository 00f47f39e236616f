// Charge protocols (issue 18 item 3; sim/protocol.hpp, docs/protocols.md):
// the PyBaMM phrasing parsed into steps, each step's physics checked against
// quantities derived from the trace alone, a controller step against
// simulate(), the grid over a protocol, and the CLI's options.
#include <gtest/gtest.h>
#include <matio.h>
#include <sys/wait.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "krbms/io/mat_table.hpp"
#include "krbms/report/protocol_records.hpp"
#include "krbms/sim/builtin_cells.hpp"
#include "krbms/sim/error.hpp"
#include "krbms/sim/protocol.hpp"
#include "krbms/study/grid.hpp"
#include "text_files.hpp"

#ifndef KRBMS_CLI
#error "KRBMS_CLI must be defined as the path of the built krbms binary"
#endif

namespace krbms {
namespace {

namespace fs = std::filesystem;

SimRequest base_request(const char* scen = "S5") {
  SimRequest r;
  r.cell = builtin_cell("RW9");
  r.scenario = builtin_scenario(scen);
  r.scenario.horizon_s = 3600;
  r.base_seed = 7;
  r.trial = 2;
  return r;
}

std::string parse_error_of(const std::string& text) {
  try {
    parse_protocol(text);
  } catch (const InputError& e) {
    return e.what();
  }
  return "(no error)";
}

/// The rows of one step of a trace.
std::vector<ProtocolTraceRow> rows_of(const ProtocolResult& r, std::uint32_t step) {
  std::vector<ProtocolTraceRow> out;
  for (const auto& t : r.trace)
    if (t.step == step) out.push_back(t);
  return out;
}

double integral_ah(const std::vector<ProtocolTraceRow>& rows, double dt) {
  double q = 0;
  for (const auto& t : rows) q += t.current_a * dt;
  return q / 3600.0;
}

fs::path temp_dir() {
  fs::path d = fs::temp_directory_path() / ("krbms_protocol_test_" + std::to_string(::getpid()));
  fs::create_directories(d);
  return d;
}

TEST(ProtocolParse, PybammPhrasingsGiveTheirStepTypesValuesAndUnits) {
  const SimRequest b = base_request();
  {
    const ProtocolStep s = parse_step("Charge at 1C until 4.2 V", "t");
    EXPECT_EQ(s.kind, StepKind::kCharge);
    EXPECT_EQ(s.set, SetPoint::kCRate);
    EXPECT_EQ(s.value, 1.0);
    // 1 C = the nameplate capacity in A (A10: c_rate_on_fresh_capacity).
    EXPECT_DOUBLE_EQ(step_current_a(s, b.cell, b.scenario), b.cell.q_fresh_ah);
    ASSERT_EQ(s.until.size(), 1u);
    EXPECT_EQ(s.until[0].what, Quantity::kVoltage);
    EXPECT_EQ(s.until[0].value, 4.2);
    EXPECT_EQ(s.until[0].cmp, Compare::kAtLeast);  // PyBaMM: a charge's voltage cut-off is V > value
  }
  {
    const ProtocolStep s = parse_step("Hold at 4.2 V until C/20", "t");
    EXPECT_EQ(s.kind, StepKind::kHold);
    EXPECT_EQ(s.value, 4.2);
    ASSERT_EQ(s.until.size(), 1u);
    EXPECT_EQ(s.until[0].what, Quantity::kCRate);
    EXPECT_DOUBLE_EQ(s.until[0].value, 0.05);
    EXPECT_EQ(s.until[0].cmp, Compare::kMagnitudeBelow);  // PyBaMM: |C-rate| < value
  }
  {
    const ProtocolStep s = parse_step("Rest for 10 minutes", "t");
    EXPECT_EQ(s.kind, StepKind::kRest);
    ASSERT_EQ(s.until.size(), 1u);
    EXPECT_EQ(s.until[0].what, Quantity::kTime);
    EXPECT_EQ(s.until[0].value, 600.0);
  }
  {
    const ProtocolStep s = parse_step("Discharge at 2 A until 3.2 V", "t");
    EXPECT_EQ(s.kind, StepKind::kDischarge);
    EXPECT_EQ(s.set, SetPoint::kCurrent);
    EXPECT_EQ(step_current_a(s, b.cell, b.scenario), -2.0);  // krbms sign: discharge negative
    EXPECT_EQ(s.until[0].cmp, Compare::kAtMost);
  }
  {
    const ProtocolStep s = parse_step("Charge at 5 W for 1 hour", "t");
    EXPECT_EQ(s.set, SetPoint::kPower);
    EXPECT_EQ(s.value, 5.0);
    EXPECT_EQ(s.until[0].value, 3600.0);
  }
  {
    const ProtocolStep s = parse_step("Discharge at 500 mA until 3.2 V or 30 minutes", "t");
    EXPECT_DOUBLE_EQ(s.value, 0.5);
    ASSERT_EQ(s.until.size(), 2u);
    EXPECT_EQ(s.until[1].what, Quantity::kTime);
    EXPECT_EQ(s.until[1].value, 1800.0);
  }
  {
    const ProtocolStep s = parse_step("Charge at C/2 for 90 seconds or until 4100 mV", "t");
    EXPECT_DOUBLE_EQ(s.value, 0.5);
    ASSERT_EQ(s.until.size(), 2u);
    EXPECT_EQ(s.until[0].value, 90.0);
    EXPECT_DOUBLE_EQ(s.until[1].value, 4.1);
  }
  {
    const ProtocolStep s = parse_step("charge at 200mW for 2 h", "t");  // words in any case, units glued
    EXPECT_DOUBLE_EQ(s.value, 0.2);
    EXPECT_EQ(s.until[0].value, 7200.0);
  }
  {
    const ProtocolStep s = parse_step("Charge with kdo until 80 % SOC", "t");
    EXPECT_EQ(s.kind, StepKind::kController);
    EXPECT_EQ(s.method, "kdo");
    EXPECT_EQ(s.until[0].what, Quantity::kSoc);
    EXPECT_DOUBLE_EQ(s.until[0].value, 0.8);
  }
  {
    const ProtocolStep s = parse_step("Rest until 3.9 V or 20 degC", "t");
    EXPECT_EQ(s.until[0].cmp, Compare::kCrossing);
    EXPECT_EQ(s.until[1].what, Quantity::kTemperature);
    const ProtocolStep g = parse_step("Discharge at 1C until < 3.3V or 40 degC", "t");
    EXPECT_EQ(g.until[0].cmp, Compare::kAtMost);
    EXPECT_EQ(g.until[1].cmp, Compare::kAtLeast);  // a discharge heats the cell too
  }
}

TEST(ProtocolParse, AMisspeltWordIsQuotedInTheError) {
  EXPECT_NE(parse_error_of("Chrage at 1C until 4.2 V").find("'Chrage'"), std::string::npos) << parse_error_of("Chrage at 1C");
  EXPECT_NE(parse_error_of("Chrage at 1C until 4.2 V").find("did you mean 'Charge'?"), std::string::npos);
  EXPECT_NE(parse_error_of("Charge at 1C untill 4.2 V").find("'untill'"), std::string::npos);
  EXPECT_NE(parse_error_of("Charge at 1 Q until 4.2 V").find("'Q'"), std::string::npos);
  EXPECT_NE(parse_error_of("Charge at 1C until 4.2 Vv").find("'Vv'"), std::string::npos);
  EXPECT_NE(parse_error_of("Rest for 10 minuts").find("'minuts'"), std::string::npos);
  EXPECT_NE(parse_error_of("Charge with kdoo until 80 % SOC").find("'kdoo'"), std::string::npos);
  EXPECT_NE(parse_error_of("Hold at 4.2 V until C/20; Rest").find("--protocol step 2"), std::string::npos);
  EXPECT_NE(parse_error_of("Rest").find("'for' or 'until'"), std::string::npos);
  EXPECT_NE(parse_error_of("Charge at -1C until 4.2 V").find("positive"), std::string::npos);
  EXPECT_NE(parse_error_of(" ; # nothing").find("no step"), std::string::npos);
  EXPECT_NE(parse_error_of("Rest for 10 minutes (5 minute period)").find("'(5 minute period)'"), std::string::npos);
}

TEST(ProtocolParse, FilesTakeOneStepALineWithComments) {
  const fs::path d = temp_dir();
  const fs::path f = d / "p.txt";
  std::ofstream(f) << "# CC-CV then rest\nCharge at 1C until 4.2 V  # CC\n\nHold at 4.2 V until C/20\nRest for 1 hour\n";
  const Protocol p = load_protocol_file(f.string());
  ASSERT_EQ(p.steps.size(), 3u);
  EXPECT_EQ(p.steps[1].kind, StepKind::kHold);
  EXPECT_EQ(p.steps[2].until[0].value, 3600.0);
  EXPECT_EQ(p.steps[1].where, f.string() + ":4");
  std::ofstream(f) << "Rest for 1 hour\nRest fro 1 hour\n";
  try {
    load_protocol_file(f.string());
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(f.string() + ":2"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("'fro'"), std::string::npos) << e.what();
  }
  fs::remove_all(d);
}

TEST(ProtocolRun, RestHoldsZeroCurrentAndTheVoltageRelaxesTowardOcv) {
  const SimRequest b = base_request();
  const ProtocolResult r = run_protocol(b, parse_protocol("Charge at 1C for 20 minutes; Rest for 30 minutes"), true);
  const std::vector<ProtocolTraceRow> rest = rows_of(r, 1);
  ASSERT_EQ(rest.size(), 1800u);
  const TheveninPlant plant(b.cell, plant_conditions(b.scenario));
  const double ocv = plant.ocv(rest.back().soc_true);
  for (std::size_t k = 0; k < rest.size(); ++k) {
    EXPECT_EQ(rest[k].current_a, 0.0);
    EXPECT_EQ(rest[k].soc_true, rest[0].soc_true);
    if (k >= 2) {  // row 0 reads the charge current
      EXPECT_LE(rest[k].v_true_volt, rest[k - 1].v_true_volt) << k;
    }
    EXPECT_GE(rest[k].v_true_volt, ocv);
  }
  // After 30 min the RC overpotentials have mostly decayed: much nearer OCV than at the start of the rest.
  EXPECT_LT(r.steps[1].end_v_true_volt - ocv, 0.2 * (rest[1].v_true_volt - ocv));
}

TEST(ProtocolRun, ChargeStopsAtTheFirstMeasuredVoltageAtTheLimitAndCountsItsCharge) {
  const SimRequest b = base_request();
  const ProtocolResult r = run_protocol(b, parse_protocol("Charge at 1C until 4.2 V; Rest for 1 minute"), true);
  const std::vector<ProtocolTraceRow> cc = rows_of(r, 0), rest = rows_of(r, 1);
  ASSERT_GT(cc.size(), 100u);
  for (std::size_t k = 1; k < cc.size(); ++k) {
    EXPECT_LT(cc[k].v_meas_volt, 4.2) << k;
  }
  // The reading that ended it is the next step's first: at or above 4.2 V, measured.
  EXPECT_GE(rest.front().v_meas_volt, 4.2);
  EXPECT_EQ(rest.front().v_meas_volt, r.steps[0].end_v_meas_volt);
  EXPECT_EQ(r.steps[0].end_reason, "until 4.2 V");
  // Coulomb counting from the trace: every row at 1 C for dt.
  const double dt = b.scenario.dt_s;
  EXPECT_NEAR(r.steps[0].charge_ah, integral_ah(cc, dt), 1e-12);
  EXPECT_NEAR(r.steps[0].charge_ah, b.cell.q_fresh_ah * cc.size() * dt / 3600.0, 1e-12);
  EXPECT_EQ(r.steps[0].duration_s, cc.size() * dt);
  const double q = b.cell.q_fresh_ah * b.scenario.soh;  // the plant's capacity
  EXPECT_NEAR(r.steps[0].end_soc_true - b.scenario.soc0, r.steps[0].charge_ah / q, 1e-12);
}

TEST(ProtocolRun, HoldKeepsTheVoltageAtTheTargetUntilTheCurrentTapers) {
  const SimRequest b = base_request();
  const ProtocolResult r = run_protocol(b, parse_protocol("Charge at 1C until 4.2 V; Hold at 4.2 V until C/20"), true);
  const std::vector<ProtocolTraceRow> cv = rows_of(r, 1);
  ASSERT_GT(cv.size(), 100u);
  const double c20 = one_c_a(b.cell, b.scenario) / 20.0;
  for (std::size_t k = 1; k < cv.size(); ++k) {
    EXPECT_NEAR(cv[k].v_true_volt, 4.2, 1e-6) << k;       // true: the plant model inverted
    EXPECT_NEAR(cv[k].v_meas_volt, 4.2, 0.012) << k;      // measured: within 6 sigma of the sensor
    EXPECT_GE(std::fabs(cv[k].i_meas_a), c20) << k;       // otherwise the step would have ended here
    EXPECT_LE(cv[k].current_a, cv[k - 1].current_a + 1e-9) << k;  // the CV current tapers
  }
  EXPECT_EQ(r.steps[1].end_reason, "until C/20");
  EXPECT_LT(std::fabs(r.steps[1].end_i_meas_a), c20);
  EXPECT_NEAR(r.steps[1].end_v_true_volt, 4.2, 1e-6);
  EXPECT_LT(cv.back().current_a, c20 + 4 * 0.05);  // the true current: within 4 sigma_I of the cut-off
}

TEST(ProtocolRun, DischargeLowersSocByTheIntegralOfTheCurrent) {
  SimRequest b = base_request("S1");
  b.scenario.soc0 = 0.9;
  const ProtocolResult r = run_protocol(b, parse_protocol("Discharge at 1C for 30 minutes; Discharge at 1 A until 3.5 V"), true);
  const double q = b.cell.q_fresh_ah * b.scenario.soh, dt = b.scenario.dt_s;
  const std::vector<ProtocolTraceRow> d1 = rows_of(r, 0), d2 = rows_of(r, 1);
  ASSERT_EQ(d1.size(), 1800u);
  EXPECT_NEAR(integral_ah(d1, dt), -0.5 * b.cell.q_fresh_ah, 1e-12);
  EXPECT_NEAR(r.steps[0].end_soc_true, 0.9 + integral_ah(d1, dt) / q, 1e-12);
  EXPECT_NEAR(r.final_state.soc, 0.9 + (integral_ah(d1, dt) + integral_ah(d2, dt)) / q, 1e-12);
  EXPECT_LE(r.steps[1].end_v_meas_volt, 3.5);
  for (std::size_t k = 1; k < d2.size(); ++k) {
    EXPECT_GT(d2[k].v_meas_volt, 3.5);
  }
}

TEST(ProtocolRun, PowerStepsDrawPOverTheMeasuredVoltage) {
  const SimRequest b = base_request("S1");
  const ProtocolResult r = run_protocol(b, parse_protocol("Charge at 5 W for 1 minute; Discharge at 2500 mW for 30 s"), true);
  ASSERT_EQ(r.trace.size(), 90u);
  for (const auto& t : r.trace) EXPECT_NEAR(t.current_a * t.v_meas_volt, t.step == 0 ? 5.0 : -2.5, 1e-12) << t.time_s;
}

TEST(ProtocolRun, AStepEndsWhenItsCurrentTakesTheSocOutOfRange) {
  SimRequest b = base_request("S1");
  b.scenario.soc0 = 0.05;
  const ProtocolResult r = run_protocol(b, parse_protocol("Discharge at 1C for 1 hour; Charge at 1C for 1 minute"), true);
  EXPECT_EQ(r.steps[0].end_reason, "soc limit");
  EXPECT_LT(r.steps[0].end_soc_true, 0.0);
  EXPECT_GE(rows_of(r, 0).back().soc_true, 0.0);  // the interval that crossed 0 is the last
  EXPECT_EQ(r.steps[1].intervals, 60u);           // a current back into range runs normally
  EXPECT_EQ(r.steps[1].end_reason, "for 1 minute");
  EXPECT_GT(r.steps[1].end_soc_true, 0.0);
}

TEST(ProtocolRun, DriveCycleReproducesTheCsvCurrentInEitherSignConvention) {
  const fs::path d = temp_dir();
  const fs::path f = d / "cycle.csv";
  std::vector<double> csv;
  {
    std::ofstream o(f);
    o << "time_s,current_a\n";
    for (int k = 0; k < 60; ++k) {
      csv.push_back(std::round(2000.0 * std::sin(0.3 * k)) / 1000.0);  // both signs, exact in decimal
      o << k << "," << csv.back() << "\n";
    }
  }
  const SimRequest b = base_request();
  for (SignConvention sign : {SignConvention::kKrbms, SignConvention::kPybamm}) {
    ProtocolParseOptions opt;
    opt.drive_sign = sign;
    const double s = sign == SignConvention::kPybamm ? -1.0 : 1.0;
    const ProtocolResult r = run_protocol(b, parse_protocol("Run " + f.string() + " for 150 seconds", "--protocol", opt), true);
    ASSERT_EQ(r.trace.size(), 150u);
    for (std::size_t k = 0; k < r.trace.size(); ++k) {
      // Repeated with PyBaMM's period: the last time plus the first step (60 s).
      const std::size_t j = k % 60;
      if (j < 59) {
        EXPECT_EQ(r.trace[k].current_a, s * csv[j]) << k;
      } else {
        EXPECT_DOUBLE_EQ(r.trace[k].current_a, s * csv[59]) << k;
      }
    }
  }
  const ProtocolResult once = run_protocol(b, parse_protocol("Run " + f.string()), true);
  EXPECT_EQ(once.trace.size(), 59u);  // PyBaMM's default duration: the cycle's last time
  EXPECT_EQ(once.steps[0].end_reason, "default duration");
  fs::remove_all(d);
}

TEST(ProtocolRun, ControllerStepIsSimulatesChargeBitForBit) {
  for (const char* m : {"kdo", "kr", "cccv", "mpc"}) {
    SimRequest b = base_request();
    b.method = m;
    b.record_trace = true;
    const SimResult sim = simulate(b);
    const ProtocolResult r = run_protocol(b, parse_protocol(std::string("Charge with ") + m + " until 80 % SOC"), true);
    ASSERT_EQ(r.records.size(), 1u);
    const RunRecord& a = r.records[0];
    for (const auto& name : metric_names()) EXPECT_EQ(metric_value(a, name), metric_value(sim.record, name)) << m << " " << name;
    EXPECT_EQ(a.seed, sim.record.seed);
    EXPECT_EQ(a.method, m);
    ASSERT_EQ(r.trace.size(), sim.trace.size());
    for (std::size_t k = 0; k < r.trace.size(); ++k) {
      ASSERT_EQ(r.trace[k].current_a, sim.trace[k].current_a) << m << " " << k;
      ASSERT_EQ(r.trace[k].v_meas_volt, sim.trace[k].v_meas_volt) << m << " " << k;
    }
    EXPECT_EQ(r.steps[0].end_reason, "stop rule");
    EXPECT_NEAR(r.steps[0].charge_ah, sim.record.throughput_ah, 0.0);
  }
}

TEST(ProtocolRun, ControllerStepAfterOtherStepsStartsFromTheirState) {
  const SimRequest b = base_request();
  const ProtocolResult r =
      run_protocol(b, parse_protocol("Discharge at 0.5C for 5 minutes; Rest for 5 minutes; Charge with kr until 70 % SOC"), true);
  ASSERT_EQ(r.records.size(), 1u);
  const RunRecord& rec = r.records[0];
  EXPECT_EQ(r.steps[2].record, 0);
  EXPECT_EQ(rec.end_s, r.steps[2].duration_s);  // record times from the step's start
  EXPECT_GE(rec.final_soc, 0.70);
  EXPECT_LT(rec.final_soc, 0.72);
  const std::vector<ProtocolTraceRow> kr = rows_of(r, 2);
  EXPECT_EQ(kr.size(), rec.steps);
  EXPECT_EQ(kr.front().soc_true, r.steps[1].end_soc_true);
  // Same request, bit-identical protocol result.
  const ProtocolResult again =
      run_protocol(b, parse_protocol("Discharge at 0.5C for 5 minutes; Rest for 5 minutes; Charge with kr until 70 % SOC"), true);
  ASSERT_EQ(again.trace.size(), r.trace.size());
  for (std::size_t k = 0; k < r.trace.size(); ++k) ASSERT_EQ(again.trace[k].v_meas_volt, r.trace[k].v_meas_volt);
}

TEST(ProtocolGrid, TheGridsMethodsRunInTheControllerStep) {
  GridConfig cfg;
  cfg.cells = {builtin_cell("RW9")};
  Scenario sc = builtin_scenario("S5");
  sc.horizon_s = 3600;
  cfg.scenarios = {sc};
  cfg.methods = {"cccv", "kr"};
  cfg.trials = 2;
  cfg.threads = 2;
  const std::vector<RunRecord> plain = run_grid(cfg);
  cfg.protocol = std::make_shared<const Protocol>(parse_protocol("Charge with kr until 80 % SOC"));
  const std::vector<RunRecord> proto = run_grid(cfg);
  ASSERT_EQ(proto.size(), plain.size());
  for (std::size_t k = 0; k < plain.size(); ++k) {
    EXPECT_EQ(proto[k].method, plain[k].method);  // the grid's method replaced the protocol's kr
    for (const auto& name : metric_names()) EXPECT_EQ(metric_value(proto[k], name), metric_value(plain[k], name)) << k << name;
  }
  cfg.protocol = std::make_shared<const Protocol>(parse_protocol("Rest for 1 minute; Charge with kr until 80 % SOC"));
  const std::vector<RunRecord> after_rest = run_grid(cfg);
  EXPECT_NE(after_rest[0].t80_s, plain[0].t80_s);
  cfg.protocol = std::make_shared<const Protocol>(parse_protocol("Rest for 1 minute"));
  EXPECT_THROW(run_grid(cfg), UsageError);
}

TEST(ProtocolExport, AMatTraceHoldsTheCsvColumnsInEitherSign) {
  if (!mat_export_built()) GTEST_SKIP() << "built without libmatio";
  const fs::path d = temp_dir();
  const ProtocolResult r = run_protocol(base_request(), parse_protocol("Charge at 1C for 5 s; Discharge at 2 A for 5 s"), true);
  for (SignConvention sign : {SignConvention::kKrbms, SignConvention::kPybamm}) {
    const std::string path = (d / "t.mat").string();
    write_protocol_trace(path, r, sign);
    mat_t* mat = Mat_Open(path.c_str(), MAT_ACC_RDONLY);
    ASSERT_NE(mat, nullptr);
    matvar_t* v = Mat_VarRead(mat, "trace");
    ASSERT_NE(v, nullptr);
    const char* name = sign == SignConvention::kPybamm ? "current_A_discharge_positive" : "current_A";
    const matvar_t* f = Mat_VarGetStructFieldByName(v, name, 0);
    ASSERT_NE(f, nullptr) << name;
    ASSERT_EQ(f->dims[0], r.trace.size());
    const double* i = static_cast<const double*>(f->data);
    for (std::size_t k = 0; k < r.trace.size(); ++k)
      EXPECT_EQ(i[k], (sign == SignConvention::kPybamm ? -1.0 : 1.0) * r.trace[k].current_a) << k;
    Mat_VarFree(v);
    Mat_Close(mat);
  }
  fs::remove_all(d);
}

// ---- the CLI

struct StepsCliRun {
  int code = -1;
  std::string out, err;
};

using krbms::test::slurp;

StepsCliRun cli(const fs::path& dir, const std::string& args) {
  const std::string cmd = std::string("'") + KRBMS_CLI + "' " + args + " >'" + (dir / "out.txt").string() + "' 2>'" +
                          (dir / "err.txt").string() + "' </dev/null";
  const int st = std::system(cmd.c_str());
  StepsCliRun r;
  if (st != -1 && WIFEXITED(st)) r.code = WEXITSTATUS(st);
  r.out = slurp(dir / "out.txt");
  r.err = slurp(dir / "err.txt");
  return r;
}

TEST(ProtocolCli, AMisspeltWordIsExitThreeAndQuoted) {
  const fs::path d = temp_dir();
  StepsCliRun r = cli(d, "simulate --protocol 'Chrage at 1C until 4.2 V; Rest for 10 minutes'");
  EXPECT_EQ(r.code, 3) << r.err;
  EXPECT_NE(r.err.find("'Chrage'"), std::string::npos) << r.err;
  r = cli(d, "grid --protocol 'Rest for 10 minuts' --out '" + (d / "g").string() + "'");
  EXPECT_EQ(r.code, 3) << r.err;
  EXPECT_NE(r.err.find("'minuts'"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(d / "g"));
  r = cli(d, "simulate --sign pybamm --trace '" + (d / "t.csv").string() + "'");  // --sign needs a protocol
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("--sign"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(d / "t.csv"));
  r = cli(d, "simulate --protocol 'Rest for 1 s' --sign pybam");
  EXPECT_EQ(r.code, 3) << r.err;
  EXPECT_NE(r.err.find("'pybam'"), std::string::npos) << r.err;
  fs::remove_all(d);
}

TEST(ProtocolCli, ProtocolFileWithCommentsAndATraceInPybammSign) {
  const fs::path d = temp_dir();
  std::ofstream(d / "p.txt") << "# a short CC-CV\nCharge at 1C for 2 minutes   # CC\nRest for 30 seconds\n";
  StepsCliRun r = cli(d, "simulate --protocol-file '" + (d / "p.txt").string() + "' --json --trace '" + (d / "k.csv").string() + "'");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("\"end_reason\":\"for 2 minutes\""), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("\"end_reason\":\"for 30 seconds\""), std::string::npos) << r.out;
  r = cli(d, "simulate --protocol 'Charge at 1C for 2 minutes; Rest for 30 seconds' --sign pybamm --trace '" +
                 (d / "p.csv").string() + "'");
  ASSERT_EQ(r.code, 0) << r.err;
  std::istringstream k(slurp(d / "k.csv")), p(slurp(d / "p.csv"));
  std::string lk, lp;
  std::getline(k, lk);
  std::getline(p, lp);
  EXPECT_EQ(lk.rfind("step,time_s,current_A,", 0), 0u) << lk;
  EXPECT_EQ(lp.rfind("step,time_s,current_A_discharge_positive,", 0), 0u) << lp;
  std::getline(k, lk);
  std::getline(p, lp);
  auto col = [](const std::string& line, int c) {
    std::stringstream s(line);
    std::string cell;
    for (int j = 0; j <= c; ++j) std::getline(s, cell, ',');
    return std::stod(cell);
  };
  EXPECT_GT(col(lk, 2), 0.0);  // charging: positive in krbms's sign
  EXPECT_EQ(col(lp, 2), -col(lk, 2));
  fs::remove_all(d);
}

}  // namespace
}  // namespace krbms
