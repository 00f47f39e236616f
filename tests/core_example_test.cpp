// The C example (examples/firmware/charge.c, the binary at
// KRBMS_FIRMWARE_EXAMPLE) replays a simulated charge through the C API and
// must give the C++ controller's currents step for step: `krbms
// firmware-trace` writes the parameters and the exact sensor readings, the
// example writes its outputs, and both are compared with simulate()'s trace.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "krbms/io/toml_io.hpp"
#include "krbms/sim/builtin_cells.hpp"
#include "krbms/sim/schema.hpp"
#include "krbms/sim/simulate.hpp"
#include "krbms_core.h"

#ifndef KRBMS_CLI
#error "KRBMS_CLI must be defined as the path of the built krbms binary"
#endif
#ifndef KRBMS_FIRMWARE_EXAMPLE
#error "KRBMS_FIRMWARE_EXAMPLE must be defined as the path of the built C example"
#endif
#ifndef KRBMS_FIRMWARE_EXAMPLE_SCALAR
#error "KRBMS_FIRMWARE_EXAMPLE_SCALAR must be defined as the path of the C example on the scalar core"
#endif

namespace krbms {
namespace {

namespace fs = std::filesystem;

struct Proc {
  int code = -1;
  std::string err;
};

Proc run(const std::string& cmd, const fs::path& dir) {
  const std::string err_file = (dir / "stderr.txt").string();
  const int st = std::system((cmd + " >/dev/null 2>'" + err_file + "'").c_str());
  Proc r;
  r.code = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  std::ifstream in(err_file);
  std::ostringstream ss;
  ss << in.rdbuf();
  r.err = ss.str();
  return r;
}

/// Rows of a CSV file as numbers (the header skipped).
std::vector<std::vector<double>> read_csv(const fs::path& p, std::string* header = nullptr) {
  std::ifstream in(p);
  std::string line;
  std::vector<std::vector<double>> rows;
  if (!std::getline(in, line)) return rows;
  if (header) *header = line;
  while (std::getline(in, line)) {
    std::vector<double> row;
    std::stringstream ss(line);
    std::string cell;
    while (std::getline(ss, cell, ',')) row.push_back(std::strtod(cell.c_str(), nullptr));
    rows.push_back(row);
  }
  return rows;
}

class CoreExample : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() / ("krbms_core_example_" + std::to_string(::getpid()) + "_" + info->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  /// firmware-trace + the example; returns the example's rows. `scenario_file`:
  /// a scenario TOML instead of the built-in S3.
  std::vector<std::vector<double>> replay(const std::string& method, bool use_float, const std::string& scenario_file = "",
                                          const std::string& example = KRBMS_FIRMWARE_EXAMPLE) {
    const std::string fl = use_float ? " --float" : "";
    const std::string sc = scenario_file.empty() ? " --scenario S3" : " --scenario-file '" + scenario_file + "'";
    const Proc t = run(std::string(KRBMS_CLI) + " firmware-trace --cell RW3" + sc + " --trial 2 --method " + method +
                          fl + " --out-dir '" + dir_.string() + "'",
                      dir_);
    EXPECT_EQ(t.code, 0) << t.err;
    const fs::path out = dir_ / "out.csv";
    const Proc e = run(example + fl + " '" + (dir_ / "params.txt").string() + "' '" +
                          (dir_ / "measurements.csv").string() + "' '" + out.string() + "'",
                      dir_);
    EXPECT_EQ(e.code, 0) << e.err;
    EXPECT_NE(e.err.find(method + (use_float ? " (float)" : " (double)")), std::string::npos) << e.err;
    std::string header;
    auto rows = read_csv(out, &header);
    EXPECT_EQ(header, "step,time_s,current_A,i_k_A,r_A,ek_V,soc_obs,flags");
    return rows;
  }

  void expect_matches_simulate(const std::string& method, bool use_float, const std::string& scenario_file = "") {
    SCOPED_TRACE(method + (use_float ? " float" : " double") + " " + scenario_file);
    const auto rows = replay(method, use_float, scenario_file);
    SimRequest req;
    req.cell = builtin_cell("RW3");
    req.scenario = scenario_file.empty() ? builtin_scenario("S3") : load_scenario_toml(scenario_file);
    req.trial = 2;
    req.method = method;
    req.scalar = use_float ? Scalar::kFloat : Scalar::kDouble;
    req.record_trace = true;
    const SimResult sim = simulate(req);
    ASSERT_EQ(rows.size(), sim.trace.size());
    ASSERT_GT(rows.size(), scenario_file.empty() ? 1000u : 100u);
    double r_abs = 0;
    int refits = 0;
    for (std::size_t n = 0; n < rows.size(); ++n) {
      ASSERT_EQ(rows[n].size(), 8u) << n;
      ASSERT_EQ(rows[n][0], static_cast<double>(n));
      if (use_float) {  // %.9g round-trips a float
        // The example writes the command; the trace holds what the charger delivered for it (A47).
        // (simulate()'s charger clamp first: float(I_max) may round above the double I_max)
        // (the float the text round-trips, not the double nearest the text)
        const double cmd = std::min(static_cast<double>(static_cast<float>(rows[n][2])),
                                    method_charge_context(req.cell, req.scenario, method).i_max_amp);
        ASSERT_EQ(static_cast<float>(applied_current(cmd, req.scenario)), static_cast<float>(sim.trace[n].current_a))
            << "step " << n;
        ASSERT_EQ(static_cast<float>(rows[n][5]), static_cast<float>(sim.trace[n].ek_v)) << "step " << n;
        ASSERT_EQ(static_cast<float>(rows[n][4]), static_cast<float>(sim.trace[n].r_a)) << "step " << n;
      } else {  // %.17g round-trips a double
        ASSERT_EQ(applied_current(rows[n][2], req.scenario), sim.trace[n].current_a) << "step " << n;
        ASSERT_EQ(rows[n][3], sim.trace[n].i_k_a) << "step " << n;
        ASSERT_EQ(rows[n][4], sim.trace[n].r_a) << "step " << n;
        ASSERT_EQ(rows[n][5], sim.trace[n].ek_v) << "step " << n;
        ASSERT_EQ(rows[n][6], sim.trace[n].soc_obs) << "step " << n;
      }
      r_abs += std::fabs(rows[n][4]);
      refits += (static_cast<unsigned>(rows[n][7]) & 16u) ? 1 : 0;  // KRBMS_FLAG_REFIT
    }
    EXPECT_EQ(static_cast<std::uint32_t>(refits), sim.record.refits);
    if (method.rfind("kr", 0) == 0) {
      EXPECT_GT(r_abs, 0.0);
    }
    // And the C++ controller's own output file (flags included) is the same text.
    std::ifstream a(dir_ / "out.csv"), b(dir_ / "expected.csv");
    std::stringstream sa, sb;
    sa << a.rdbuf();
    sb << b.rdbuf();
    EXPECT_TRUE(sa.str() == sb.str()) << "out.csv differs from expected.csv";
  }

  fs::path dir_;
};

TEST_F(CoreExample, KrChargeMatchesTheCppTraceStepForStepInDouble) { expect_matches_simulate("kr", false); }
TEST_F(CoreExample, KrChargeMatchesTheCppTraceStepForStepInFloat) { expect_matches_simulate("kr", true); }
TEST_F(CoreExample, KrLinearChargeMatchesInBothPrecisions) {
  expect_matches_simulate("kr_linear", false);
  expect_matches_simulate("kr_linear", true);
}
TEST_F(CoreExample, BaselinesMatchToo) {
  expect_matches_simulate("cccv", false);
  expect_matches_simulate("mpc", false);
  expect_matches_simulate("konly", true);
  expect_matches_simulate("kof", false);
}

// The scalar core (krbms_core_scalar: Eigen's vectorization and the
// compiler's off, the plain loops of ridge.hpp; the build `make callgrind`
// counts as the Cortex-M4F proxy) replays the same readings to the same
// charge up to rounding: its sums run in another order (Eigen's scalar
// reductions pair terms where the vector code adds them in sequence), so the
// bits differ, but the command, R and eK stay within a rounding-sized band
// over the whole K-R charge, refit for refit.
TEST_F(CoreExample, TheScalarCoreChargesLikeTheSimdCoreUpToRounding) {
  for (const bool use_float : {false, true}) {
    SCOPED_TRACE(use_float ? "float" : "double");
    const auto simd = replay("kr", use_float);
    const auto scalar = replay("kr", use_float, "", KRBMS_FIRMWARE_EXAMPLE_SCALAR);
    ASSERT_EQ(simd.size(), scalar.size());
    ASSERT_GT(simd.size(), 1000u);
    const double tol = use_float ? 3e-5 : 1e-12;  // A, V (measured: 3.0e-6 and 9.1e-15)
    double worst = 0;
    int refits = 0, differ = 0;
    for (std::size_t n = 0; n < simd.size(); ++n) {
      for (const int col : {2, 4, 5}) {  // current_A, r_A, ek_V
        const double d = std::fabs(simd[n][static_cast<std::size_t>(col)] - scalar[n][static_cast<std::size_t>(col)]);
        worst = std::max(worst, d);
        differ += d > 0 ? 1 : 0;
      }
      ASSERT_EQ(simd[n][7], scalar[n][7]) << "flags of step " << n;
      refits += (static_cast<unsigned>(simd[n][7]) & 16u) ? 1 : 0;
    }
    EXPECT_LE(worst, tol);
    EXPECT_GT(refits, 100);
    std::printf("scalar vs SIMD core, %s: largest difference %.3g, %d values differ\n", use_float ? "float" : "double",
                worst, differ);
  }
}

/// S3 with one field of the scenario schema changed: a value inside the
/// field's range that is not S3's (numbers: x 0.95, or 2 % of the range for a
/// zero), the other choices of a choice, the flag flipped, another cell's
/// belief. Each gives "<toml line>" texts.
std::vector<std::string> scenario_variants() {
  const Scenario s3 = builtin_scenario("S3");
  const std::vector<schema::Value> v = schema::values(s3);
  const auto& f = schema::fields<Scenario>();
  std::vector<std::string> out;
  for (std::size_t k = 0; k < f.size(); ++k) {
    const schema::FieldInfo& fi = f[k];
    if (fi.kind == schema::Kind::kNumber) {
      const double x = std::get<double>(v[k]);
      double y = x * 0.95;  // (x 1.05 would leave a fresh cell's SOH range)
      if (x == 0.0) y = std::isfinite(fi.range.lo) && std::isfinite(fi.range.hi) ? 0.02 * (fi.range.hi - fi.range.lo) : 0.01;
      if (!fi.range.contains(y)) y = x * 1.05;
      char buf[64];
      std::snprintf(buf, sizeof buf, "%.17g", y);
      out.push_back(fi.name + " = " + buf);
    } else if (fi.kind == schema::Kind::kFlag) {
      out.push_back(fi.name + (std::get<bool>(v[k]) ? " = false" : " = true\nnoise_scale = 4"));
    } else if (fi.kind == schema::Kind::kChoice) {
      for (const std::string& c : fi.choices)
        if (c != std::get<std::string>(v[k])) out.push_back(fi.name + " = \"" + c + "\"");
    } else if (fi.name == "belief_cell") {
      out.push_back("belief_cell = \"RW9\"");
    }
  }
  return out;
}

// issue 26 item 1: firmware-trace records what simulate()'s own loop feeds the
// controller, so the C example reproduces simulate() for every scenario
// field (biases, noise known to the BMS, beliefs, stop rules ...), every
// method of the C API and both precisions.
TEST_F(CoreExample, EveryScenarioFieldEveryMethodBothPrecisionsReproduceSimulate) {
  const std::vector<std::string> variants = scenario_variants();
  ASSERT_GE(variants.size(), 20u);
  int k = 0;
  for (const std::string& line : variants) {
    const std::string file = (dir_ / ("sc" + std::to_string(k) + ".toml")).string();
    std::ofstream(file) << "base = \"S3\"\n" << line << "\n";
    // The methods of the C API in turn, the precision alternating.
    const krbms_method m = static_cast<krbms_method>(k % KRBMS_METHOD_COUNT);
    if (m == KRBMS_METHOD_KR_FROZEN) {  // trained offline: firmware-trace trains it on a K-R charge of the same readings
      ++k;
      continue;
    }
    expect_matches_simulate(krbms_method_name(m), k % 2 == 1, file);
    ++k;
  }
  // Every method and both precisions on the biases of issue 26.
  const std::string biased = (dir_ / "biased.toml").string();
  std::ofstream(biased) << "base = \"S5\"\nsoc_bias = 0.02\ntemp_bias_c = 3\nnoise_scale = 4\nnoise_known = true\nhorizon_s = 900\n";
  for (int c = 0; c < KRBMS_METHOD_COUNT; ++c) {
    if (c == KRBMS_METHOD_KR_FROZEN) continue;
    for (bool fl : {false, true}) expect_matches_simulate(krbms_method_name(static_cast<krbms_method>(c)), fl, biased);
  }
}

TEST_F(CoreExample, ReportsBadInputsWithTheLineAndExitCode) {
  {
    std::ofstream p(dir_ / "bad.txt");
    p << "method kr\nr0_ohm 0.02\nr1_ohm banana\n";
  }
  {
    std::ofstream m(dir_ / "m.csv");
    m << "time_s,v_meas_V,i_meas_A,temp_meas_C,soc_meas\n0,3.7,0,25,0.2\n";
  }
  const std::string ex = KRBMS_FIRMWARE_EXAMPLE;
  Proc r = run(ex + " '" + (dir_ / "bad.txt").string() + "' '" + (dir_ / "m.csv").string() + "'", dir_);
  EXPECT_EQ(r.code, 3);
  EXPECT_NE(r.err.find("bad.txt:3"), std::string::npos) << r.err;
  {
    std::ofstream p(dir_ / "nomodel.txt");
    p << "method kr\n";
  }
  r = run(ex + " '" + (dir_ / "nomodel.txt").string() + "' '" + (dir_ / "m.csv").string() + "'", dir_);
  EXPECT_EQ(r.code, 3);
  EXPECT_NE(r.err.find("OCV table"), std::string::npos) << r.err;  // krbms_status_string
  r = run(ex + " --method nope '" + (dir_ / "nomodel.txt").string() + "' '" + (dir_ / "m.csv").string() + "'", dir_);
  EXPECT_EQ(r.code, 2);
  r = run(ex + " --frobnicate a b", dir_);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("usage:"), std::string::npos);
}

TEST_F(CoreExample, ReadsASimulateTraceThroughTheColumnAliases) {
  const fs::path trace = dir_ / "trace.csv";
  Proc r = run(std::string(KRBMS_CLI) + " simulate --method kr --horizon-s 600 --trace '" + trace.string() + "'", dir_);
  ASSERT_EQ(r.code, 0) << r.err;
  r = run(std::string(KRBMS_CLI) + " firmware-trace --method kr --out-dir '" + dir_.string() + "'", dir_);
  ASSERT_EQ(r.code, 0) << r.err;
  const fs::path out = dir_ / "out.csv";
  r = run(std::string(KRBMS_FIRMWARE_EXAMPLE) + " '" + (dir_ / "params.txt").string() + "' '" + trace.string() +
              "' '" + out.string() + "'",
          dir_);
  ASSERT_EQ(r.code, 0) << r.err;
  const auto rows = read_csv(out);
  ASSERT_EQ(rows.size(), 600u);
  for (const auto& row : rows) {
    ASSERT_GE(row[2], 0.0);
    ASSERT_LE(row[2], 1.5 * 2.079 + 1e-12);  // the 1.5 C ceiling on RW9's Q_fresh (paper protocol)
  }
}

}  // namespace
}  // namespace krbms
