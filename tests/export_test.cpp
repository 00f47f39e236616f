// Issue 18, item 6: traces with every controller's internal estimates and
// the supervisor's flags; traces and runs as MAT files (read back here with
// libmatio's own reader); grid --scenario-file.
#include <gtest/gtest.h>
#include <matio.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "krbms/control/controller.hpp"
#include "krbms/control/supervisor.hpp"
#include "krbms/io/mat_table.hpp"
#include "krbms/io/toml_io.hpp"
#include "krbms/report/records.hpp"
#include "krbms/sim/builtin_cells.hpp"
#include "krbms/sim/error.hpp"
#include "krbms/sim/scenario.hpp"
#include "krbms/sim/simulate.hpp"
#include "krbms/sim/supervisor_config.hpp"
#include "temp_dir.hpp"
#include "text_files.hpp"

namespace krbms {
namespace {

namespace fs = std::filesystem;

using krbms::test::slurp;

class ExportTest : public ::testing::Test {
 protected:
  void SetUp() override { dir_ = test::make_temp_dir("krbms_export_test"); }
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }
  std::string file(const std::string& n) const { return (dir_ / n).string(); }
  /// `krbms <args>` through the shell; its exit code.
  int cli(const std::string& args) const {
    const std::string cmd = std::string("'") + KRBMS_CLI + "' " + args + " >" + file("out.txt") + " 2>" + file("err.txt");
    const int st = std::system(cmd.c_str());
    return st != -1 && WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  }
  fs::path dir_;
};

/// A struct variable read with libmatio (an implementation independent of ours).
class MatFile {
 public:
  MatFile(const std::string& path, const char* var) {
    mat_ = Mat_Open(path.c_str(), MAT_ACC_RDONLY);
    if (mat_) v_ = Mat_VarRead(mat_, var);
  }
  ~MatFile() {
    if (v_) Mat_VarFree(v_);
    if (mat_) Mat_Close(mat_);
  }
  bool ok() const { return v_ && v_->class_type == MAT_C_STRUCT; }
  std::vector<std::string> fields() const {
    std::vector<std::string> out;
    char* const* names = Mat_VarGetStructFieldnames(v_);
    for (unsigned k = 0; k < Mat_VarGetNumberOfFields(v_); ++k) out.emplace_back(names[k]);
    return out;
  }
  std::vector<double> numbers(const char* field) const {
    matvar_t* f = Mat_VarGetStructFieldByName(v_, field, 0);
    if (!f || f->class_type != MAT_C_DOUBLE || f->rank != 2 || f->dims[1] != 1) return {};
    const double* d = static_cast<const double*>(f->data);
    return std::vector<double>(d, d + f->dims[0]);
  }
  std::vector<std::string> texts(const char* field) const {
    matvar_t* f = Mat_VarGetStructFieldByName(v_, field, 0);
    std::vector<std::string> out;
    if (!f || f->class_type != MAT_C_CELL || f->dims[1] != 1) return out;
    for (std::size_t k = 0; k < f->dims[0]; ++k) {
      matvar_t* c = Mat_VarGetCell(f, static_cast<int>(k));
      out.emplace_back(static_cast<const char*>(c->data), c->nbytes);
    }
    return out;
  }

 private:
  mat_t* mat_ = nullptr;
  matvar_t* v_ = nullptr;
};

TEST_F(ExportTest, MatTableRoundTripsThroughLibmatioAndIsBitReproducible) {
  const double nan = std::nan("");
  const std::vector<MatColumn> cols = {{"x", {1.0, -2.5, 1e-300}, {}, false},
                                       {"label", {}, {"a", "", "RW9"}, true},
                                       {"gap", {nan, 0.0, 3.0}, {}, false}};
  write_mat_table(file("t.mat"), "tab", cols);
  const MatFile m(file("t.mat"), "tab");
  ASSERT_TRUE(m.ok());
  EXPECT_EQ(m.fields(), (std::vector<std::string>{"x", "label", "gap"}));
  EXPECT_EQ(m.numbers("x"), cols[0].numbers);  // exact: MAT stores IEEE doubles
  EXPECT_EQ(m.texts("label"), cols[1].texts);
  const std::vector<double> gap = m.numbers("gap");
  ASSERT_EQ(gap.size(), 3u);
  EXPECT_TRUE(std::isnan(gap[0]));
  EXPECT_EQ(gap[2], 3.0);
  // No creation date in the header: the same table gives the same bytes.
  write_mat_table(file("u.mat"), "tab", cols);
  EXPECT_EQ(slurp(file("t.mat")), slurp(file("u.mat")));
  EXPECT_EQ(slurp(file("t.mat")).substr(0, 37), "MATLAB 5.0 MAT-file, written by krbms");
  // Nothing but the file itself is left in the folder (no temporaries).
  std::size_t n = 0;
  for (const auto& e : fs::directory_iterator(dir_)) n += e.path().extension() == ".mat" ? 0 : 1;
  EXPECT_EQ(n, 0u);
}

TEST_F(ExportTest, MatTableRefusesBadNamesUnequalColumnsAndUnwritablePaths) {
  EXPECT_THROW(write_mat_table(file("a.mat"), "2bad", {{"x", {1.0}, {}, false}}), UsageError);
  EXPECT_THROW(write_mat_table(file("a.mat"), "t", {{"v-true", {1.0}, {}, false}}), UsageError);
  EXPECT_THROW(write_mat_table(file("a.mat"), "t", {{"x", {1.0}, {}, false}, {"y", {1.0, 2.0}, {}, false}}), UsageError);
  fs::create_directory(file("sub.mat"));
  try {
    write_mat_table(file("sub.mat"), "t", {{"x", {1.0}, {}, false}});
    ADD_FAILURE() << "a folder was accepted as the target";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("sub.mat"), std::string::npos) << e.what();
  }
  EXPECT_THROW(write_mat_table(file("no/such/dir/a.mat"), "t", {{"x", {1.0}, {}, false}}), InputError);
  EXPECT_FALSE(fs::exists(file("a.mat")));
  EXPECT_TRUE(is_mat_path("run.MAT"));
  EXPECT_FALSE(is_mat_path("run.csv"));
  EXPECT_FALSE(is_mat_path("mat"));
}

SimResult traced(const std::string& method, bool supervised = false) {
  SimRequest r;
  r.cell = builtin_cell("RW9");
  r.scenario = builtin_scenario("S5");
  r.method = method;
  r.record_trace = true;
  if (supervised) r.supervisor = default_supervisor_config(r.cell, r.scenario);
  return simulate(r);
}

TEST(TraceEstimates, EachControllerReportsWhatItEstimatesAndNothingElse) {
  const EcmModel<double> believed = believed_model(builtin_cell("RW9"), builtin_scenario("S5"));
  // CC-CV estimates nothing; it enters CV mode (flag) once the voltage reaches the target.
  const SimResult cccv = traced("cccv");
  bool cv = false;
  for (const TraceRow& t : cccv.trace) {
    EXPECT_TRUE(std::isnan(t.est_soc) && std::isnan(t.est_r0_ohm) && std::isnan(t.est_offset_v) && std::isnan(t.est_gate));
    cv = cv || (t.flags & kFlagCv) != 0;
  }
  EXPECT_TRUE(cv) << "CC-CV never flagged CV mode";
  // K-DO: its resistance is the believed R0 plus the identified r_x, and it has an offset.
  const SimResult kdo = traced("kdo");
  bool moved = false;
  for (const TraceRow& t : kdo.trace) {
    ASSERT_TRUE(std::isfinite(t.est_r0_ohm) && std::isfinite(t.est_offset_v) && std::isfinite(t.est_soc));
    EXPECT_NEAR(t.est_r0_ohm - t.est_r_extra_ohm, believed.r0_ohm, 1e-15);
    EXPECT_TRUE(std::isnan(t.est_gate));
    moved = moved || t.est_r_extra_ohm != 0.0;
  }
  EXPECT_TRUE(moved) << "K-DO's r_x never left 0 on an aged cell whose believed R0 is 15 % low";
  // The EKF estimates R0 itself; the plain K-R no gate, the gated one a gate in [0, 1].
  const SimResult ekf = traced("ekf");
  EXPECT_NE(ekf.trace.back().est_r0_ohm, believed.r0_ohm);
  EXPECT_NEAR(ekf.trace.back().est_r0_ohm - ekf.trace.back().est_r_extra_ohm, believed.r0_ohm, 1e-15);
  EXPECT_TRUE(std::isnan(ekf.trace.back().est_offset_v));
  for (const TraceRow& t : traced("kr").trace) EXPECT_TRUE(std::isnan(t.est_gate) && std::isnan(t.est_r0_ohm));
  for (const TraceRow& t : traced("kr_gated").trace) EXPECT_TRUE(t.est_gate >= 0.0 && t.est_gate <= 1.0) << t.est_gate;
}

TEST(TraceEstimates, TheSupervisorsFlagsAndItsInnerControllersEstimatesReachTheTrace) {
  const SimResult plain = traced("kr"), sup = traced("kr", true);
  std::uint32_t seen = 0;
  for (const TraceRow& t : sup.trace) seen |= t.flags;
  EXPECT_NE(seen & (kFlagSupDerated | kFlagSupAboveOperating | kFlagSupHold | kFlagSupLatched), 0u)
      << "a supervised K-R charge to 4.2 V never showed a supervisor flag";
  std::uint32_t plain_seen = 0;
  for (const TraceRow& t : plain.trace) plain_seen |= t.flags;
  EXPECT_EQ(plain_seen & 0xffff0000u, 0u) << "supervisor bits without a supervisor";
  EXPECT_TRUE(std::isfinite(sup.trace.back().est_soc));  // the inner K-R's observer, through the supervisor
}

TEST_F(ExportTest, TraceMatHoldsTheCsvColumnsExactly) {
  const SimResult kdo = traced("kdo");
  write_trace(file("tr.mat"), kdo.trace);
  write_trace(file("tr.csv"), kdo.trace);
  const MatFile m(file("tr.mat"), "trace");
  ASSERT_TRUE(m.ok());
  EXPECT_EQ(m.fields(), trace_columns());
  const std::string header = slurp(file("tr.csv")).substr(0, slurp(file("tr.csv")).find('\n'));
  std::string joined;
  for (const auto& c : trace_columns()) joined += (joined.empty() ? "" : ",") + c;
  EXPECT_EQ(header, joined);
  const std::vector<double> t = m.numbers("time_s"), i = m.numbers("current_A"), d = m.numbers("est_offset_V");
  ASSERT_EQ(t.size(), kdo.trace.size());
  for (std::size_t k = 0; k < t.size(); ++k) {
    EXPECT_EQ(t[k], kdo.trace[k].time_s);
    EXPECT_EQ(i[k], kdo.trace[k].current_a);
    EXPECT_EQ(d[k], kdo.trace[k].est_offset_v);
  }
}

TEST_F(ExportTest, GridWritesRunsMatAndTakesScenarioFiles) {
  // A built-in scenario written as a file, given alone: the grid runs exactly that scenario (its id, so its seeds).
  Scenario s3 = builtin_scenario("S3");
  std::ofstream(file("s3.toml")) << scenario_to_toml(s3);
  ASSERT_EQ(cli("grid --cells RW9 --scenario-file " + file("s3.toml") + " --methods konly,kdo --trials 2 --no-tune --out " +
                file("a")),
            0)
      << slurp(file("err.txt"));
  ASSERT_EQ(cli("grid --cells RW9 --scenarios S3 --methods konly,kdo --trials 2 --no-tune --out " + file("b")), 0);
  EXPECT_EQ(slurp(file("a/runs.csv")), slurp(file("b/runs.csv")));
  // runs.mat holds runs.csv's columns: one row per run.
  const MatFile m(file("b/runs.mat"), "runs");
  ASSERT_TRUE(m.ok());
  EXPECT_EQ(m.texts("scenario"), (std::vector<std::string>{"S3", "S3", "S3", "S3"}));
  EXPECT_EQ(m.texts("method"), (std::vector<std::string>{"konly", "konly", "kdo", "kdo"}));
  const std::string csv = slurp(file("b/runs.csv"));
  std::istringstream lines(csv);
  std::string line;
  std::getline(lines, line);  // header
  const std::vector<double> ov = m.numbers("ov_mV");
  const std::vector<std::string> seeds = m.texts("seed");
  ASSERT_EQ(ov.size(), 4u);
  for (std::size_t k = 0; k < 4 && std::getline(lines, line); ++k) {
    std::vector<std::string> f;
    std::stringstream ss(line);
    for (std::string x; std::getline(ss, x, ',');) f.push_back(x);
    ASSERT_GT(f.size(), 7u);
    EXPECT_EQ(seeds[k], f[4]);
    EXPECT_EQ(ov[k], std::stod(f[7])) << "row " << k;  // runs.csv writes exact (round-trip) numbers
  }
  // With --scenarios too, the file's scenario is added; a bad file is an input error naming it.
  std::ofstream(file("bad.toml")) << "id = \"X\"\nsoh = 7\n";
  EXPECT_EQ(cli("grid --cells RW9 --scenario-file " + file("bad.toml") + " --methods kdo --trials 1 --no-tune --out " +
                file("c")),
            3);
  EXPECT_NE(slurp(file("err.txt")).find("bad.toml"), std::string::npos) << slurp(file("err.txt"));
  EXPECT_FALSE(fs::exists(file("c")));
}

}  // namespace
}  // namespace krbms
