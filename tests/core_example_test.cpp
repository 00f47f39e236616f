// The C example (examples/firmware/charge.c, the binary at
// KRBMS_FIRMWARE_EXAMPLE) replays a simulated charge through the C API and
// must give the C++ controller's currents step for step: `krbms
// firmware-trace` writes the parameters and the exact sensor readings, the
// example writes its outputs, and both are compared with simulate()'s trace.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "krbms/sim/simulate.hpp"
#include "krbms/sim/builtin_cells.hpp"

#ifndef KRBMS_CLI
#error "KRBMS_CLI must be defined as the path of the built krbms binary"
#endif
#ifndef KRBMS_FIRMWARE_EXAMPLE
#error "KRBMS_FIRMWARE_EXAMPLE must be defined as the path of the built C example"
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

  /// firmware-trace + the example; returns the example's rows.
  std::vector<std::vector<double>> replay(const std::string& method, bool use_float) {
    const std::string fl = use_float ? " --float" : "";
    const Proc t = run(std::string(KRBMS_CLI) + " firmware-trace --cell RW3 --scenario S3 --trial 2 --method " + method +
                          fl + " --out-dir '" + dir_.string() + "'",
                      dir_);
    EXPECT_EQ(t.code, 0) << t.err;
    const fs::path out = dir_ / "out.csv";
    const Proc e = run(std::string(KRBMS_FIRMWARE_EXAMPLE) + fl + " '" + (dir_ / "params.txt").string() + "' '" +
                          (dir_ / "measurements.csv").string() + "' '" + out.string() + "'",
                      dir_);
    EXPECT_EQ(e.code, 0) << e.err;
    EXPECT_NE(e.err.find(method + (use_float ? " (float)" : " (double)")), std::string::npos) << e.err;
    std::string header;
    auto rows = read_csv(out, &header);
    EXPECT_EQ(header, "step,time_s,current_A,i_k_A,r_A,ek_V,soc_obs,flags");
    return rows;
  }

  void expect_matches_simulate(const std::string& method, bool use_float) {
    SCOPED_TRACE(method + (use_float ? " float" : " double"));
    const auto rows = replay(method, use_float);
    SimRequest req;
    req.cell = builtin_cell("RW3");
    req.scenario = builtin_scenario("S3");
    req.trial = 2;
    req.method = method;
    req.scalar = use_float ? Scalar::kFloat : Scalar::kDouble;
    req.record_trace = true;
    const SimResult sim = simulate(req);
    ASSERT_EQ(rows.size(), sim.trace.size());
    ASSERT_GT(rows.size(), 1000u);
    double r_abs = 0;
    int refits = 0;
    for (std::size_t n = 0; n < rows.size(); ++n) {
      ASSERT_EQ(rows[n].size(), 8u) << n;
      ASSERT_EQ(rows[n][0], static_cast<double>(n));
      if (use_float) {  // %.9g round-trips a float
        ASSERT_EQ(static_cast<float>(rows[n][2]), static_cast<float>(sim.trace[n].current_a)) << "step " << n;
        ASSERT_EQ(static_cast<float>(rows[n][5]), static_cast<float>(sim.trace[n].ek_v)) << "step " << n;
        ASSERT_EQ(static_cast<float>(rows[n][4]), static_cast<float>(sim.trace[n].r_a)) << "step " << n;
      } else {  // %.17g round-trips a double
        ASSERT_EQ(rows[n][2], sim.trace[n].current_a) << "step " << n;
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
