// The hostile-input probe suite (issue 19): a table of probes over every
// subcommand and loader -- malformed and absurd values, device files, FIFOs,
// huge sizes, empty and root paths, symlinks -- each run as the built binary
// (KRBMS_CLI) under a 60 s timeout. Each probe asserts its exit code, that
// stderr names the offending flag or file, that it did not crash or hang,
// and its peak memory (ru_maxrss of the child). docs/safety.md "Hostile
// input" has the table. Runs in the ASan build too (make test).
#include <gtest/gtest.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>
#include <string>
#include <vector>

#include "krbms/io/toml_io.hpp"
#include "krbms/sim/builtin_cells.hpp"
#include "krbms/sim/error.hpp"
#include "krbms/sim/limits.hpp"
#include "cli_probe.hpp"
#include "text_files.hpp"


namespace {

namespace fs = std::filesystem;

using krbms::test::slurp;
using krbms::test::spit;
using krbms::test::quote;

/// Peak memory a probe may use: 256 MB (issue 19), 1 GB under ASan, whose
/// shadow memory and quarantine inflate every allocation.
#if defined(__SANITIZE_ADDRESS__)
constexpr long kPeakLimitKb = 1024L * 1024;
#else
constexpr long kPeakLimitKb = 256L * 1024;
#endif

using Outcome = krbms::test::CliOutcome;

/// A fresh folder with every hostile file the probes name.
class HostileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    std::string tmpl = ::testing::TempDir();
    if (tmpl.empty() || tmpl.back() != '/') tmpl += '/';
    tmpl += "krbms_hostile_XXXXXX";
    std::vector<char> buf(tmpl.begin(), tmpl.end());
    buf.push_back('\0');
    ASSERT_NE(::mkdtemp(buf.data()), nullptr);
    dir_ = buf.data();
    fs::create_directories(dir_ / "cwd");
    const std::string rw9 = krbms::cell_to_toml(krbms::builtin_cell("RW9"));
    spit(f("cell.toml"), rw9);
    spit(f("target.toml"), rw9);
    fs::create_symlink(f("target.toml"), f("link.toml"));
    fs::create_symlink(f("missing.toml"), f("dangling.toml"));
    ASSERT_EQ(::mkfifo(f("fifo").c_str(), 0600), 0);
    spit(f("big.toml"), std::string(krbms::limits::kMaxTomlBytes + 1, '#'));
    spit(f("dt.toml"), "base = \"S5\"\ndt_s = 1e-9\n");
    spit(f("month.toml"), "base = \"S5\"\nhorizon_s = 2592000\ndt_s = 0.001\n");
    spit(f("s9.toml"), "base = \"S9\"\n");
    spit(f("soh.toml"), "base = \"S5\"\nsoh = 1e-300\n");
    spit(f("ocv.toml"), with_line(rw9, "ocv", "[ocv]\nsoc = [0.4, 0.5, 0.6]\nv_volt = [3.7, 3.75, 3.8]\n"));
    spit(f("ha.toml"), replace_key(rw9, "ha_w_per_k", "ha_w_per_k = 1e-300"));
    spit(f("nul.toml"), replace_key(rw9, "name", "name = \"a\\u0000b\""));
    spit(f("sup.toml"), "derate_ohm = 1e-300\n");
    fs::create_directories(dir_ / "ver");
    spit(f("ver/grid.json"), "{\"version\": 3}\n");
    spit(f("mat.mat"), "MATLAB 5.0 MAT-file");
  }
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }

  std::string f(const std::string& name) const { return (dir_ / name).string(); }

  /// The cell TOML with the line of `key` replaced (or the [ocv] table when key is "ocv").
  static std::string replace_key(const std::string& toml, const std::string& key, const std::string& line) {
    std::istringstream in(toml);
    std::string l, out;
    while (std::getline(in, l)) out += (l.rfind(key + " =", 0) == 0 ? line : l) + "\n";
    return out;
  }
  static std::string with_line(const std::string& toml, const std::string&, const std::string& ocv) {
    return toml.substr(0, toml.find("[ocv]")) + ocv;
  }

  /// `krbms <args>` in dir/cwd under `timeout 60`, stdin from /dev/null.
  Outcome run(const std::string& args) { return krbms::test::run_cli(f("cwd"), args, f("stderr.txt")); }

  fs::path dir_;
};

struct Probe {
  std::string args;   ///< "@" is replaced by the probe folder
  int code;
  std::string names;  ///< stderr must contain this (the flag, file or field)
};

TEST_F(HostileTest, EveryProbeFailsCleanlyNamingTheCulprit) {
  const std::string D = dir_.string();
  auto at = [&](std::string s) {
    for (std::size_t p; (p = s.find('@')) != std::string::npos;) s.replace(p, 1, D);
    return s;
  };
  const std::vector<Probe> probes = {
      // Output paths: empty and root, everywhere (nothing is created).
      {"reproduce --quick --only residual --no-figures --out ''", 2, "--out"},
      {"reproduce --quick --only residual --no-figures --out /", 2, "--out"},
      {"reproduce --quick --only residual --no-figures --out /./..//", 2, "--out"},
      {"grid --out ''", 2, "--out"},
      {"grid --out /", 2, "--out"},
      {"faults --out /", 2, "--out"},
      {"residual --out ''", 2, "--out"},
      {"merge @/ver --out /", 2, "--out"},
      {"cell RW9 --out ''", 2, "--out"},
      {"tune-ekf --out /", 2, "--out"},
      {"simulate --trace ''", 2, "--trace"},
      {"fault-run --trace /", 2, "--trace"},
      {"firmware-trace --out-dir ''", 2, "--out-dir"},
      {"calibrate @/mat.mat --out ''", 2, "--out"},
      // The atomic writer: devices, symlinks, directories.
      {"cell RW9 --out /dev/full", 3, "/dev/full: is not a regular file"},
      {"cell RW9 --out /dev/null", 3, "/dev/null: is not a regular file"},
      {"cell RW9 --out @", 3, "is a directory"},
      {"cell RW9 --out @/dangling.toml", 3, "dangling.toml: is a symlink whose target cannot be resolved"},
      {"cell RW9 --out @/fifo", 3, "fifo: is not a regular file"},
      // Reads: devices, FIFOs, folders, huge files, the size caps.
      {"simulate --cell-file /dev/zero", 3, "/dev/zero: not a regular file"},
      {"simulate --cell-file @/fifo", 3, "fifo: not a regular file"},
      {"simulate --scenario-file @/fifo", 3, "fifo: not a regular file"},
      {"simulate --cell-file @", 3, "is a directory"},
      {"simulate --cell-file @/big.toml", 3, "more than the limit of 4194304"},
      {"inspect @/fifo", 3, "not a regular file"},
      {"calibrate @/fifo --out @/x.toml", 3, "not a regular file"},
      {"inspect /dev/zero", 3, "not a regular file"},
      {"merge @/fifo --out @/m", 3, "fifo"},
      {"faults --out @/f --supervisor-file @/fifo", 3, "fifo: not a regular file"},
      {"fault-run --fault-file /dev/zero", 3, "/dev/zero: not a regular file"},
      // Bounded jobs: trials, held-out trials, steps a charge.
      {"grid --trials 100000000 --out @/g", 2, "--trials"},
      {"grid --heldout-trials 100000000 --out @/g", 2, "--heldout-trials"},
      {"reproduce --trials 100000000 --out @/r", 2, "--trials"},
      {"residual --trials 100000000 --out @/r", 2, "--trials"},
      {"residual --heldout-trials 100000000 --out @/r", 2, "--heldout-trials"},
      {"faults --trials 100000000 --out @/f", 2, "--trials"},
      {"faults --trials 10000 --out @/f", 2, "faults: charges"},
      {"tune-ekf --heldout-trials 100000000", 2, "--heldout-trials"},
      {"grid --trials 0 --out @/g", 2, "must be >= 1"},
      {"simulate --scenario-file @/dt.toml", 3, "dt_s = 1e-09"},
      {"simulate --scenario-file @/month.toml", 3, "more than the limit of 10000000"},
      {"simulate --dt-s 1e-9", 3, "dt_s"},
      // Physical ranges, NaN and Inf.
      {"simulate --scenario-file @/soh.toml", 3, "soh = 1e-300"},
      {"simulate --soh 1e-300", 3, "soh = 1e-300"},
      {"simulate --soh ''", 2, "--soh"},
      {"simulate --soh nan", 2, "--soh"},
      {"simulate --t-amb-c inf", 2, "--t-amb-c"},
      {"simulate --cell-file @/ocv.toml", 3, "ocv.soc[0] = 0.4"},
      {"simulate --cell-file @/ha.toml", 3, "ha_w_per_k = 1e-300"},
      {"simulate --cell-file @/nul.toml", 3, "control character 0x00"},
      {"fault-run --supervisor-file @/sup.toml", 3, "derate_ohm = 1e-300"},
      {"faults --out @/f --mpc-gain nan", 2, "--mpc-gain"},
      {"fault-run --mpc-gain nan", 2, "--mpc-gain"},
      // Exit codes and messages.
      {"merge @/ver --out @/m", 3, "ver/grid.json: not a krbms grid file"},
      {"simulate --scenario-file @/s9.toml", 3, "s9.toml:1: base"},
      {"nosuchcmd", 2, "unknown command 'nosuchcmd'"},
      {"reproduce --only foo --out @/r", 2, "unknown experiment 'foo'"},
      {"reproduce --only residual,residual --out @/r", 2, "given twice"},
      // Seeds: integers in [0, 2^64).
      {"simulate --seed 18446744073709551616", 2, "--seed"},
      {"simulate --seed -1", 2, "--seed"},
      {"faults --seed -1 --out @/f", 2, "--seed"},
      {"fault-run --trial -1", 2, "--trial"},
      {"tune-ekf --seed -1", 2, "--seed"},
      {"grid --seed 1e3 --out @/g", 2, "--seed"},
      {"grid --shard -1/2 --out @/g", 2, "--shard '-1/2'"},
      // Duplicates and dropped arguments.
      {"grid --methods kr,kr --no-tune --out @/g", 2, "method 'kr' given twice"},
      {"grid --scenarios S1,S1 --no-tune --out @/g", 2, "scenario 'S1' given twice"},
      {"grid --methods kr,konly --compare ekf:kr --no-tune --out @/g", 2, "names method 'ekf'"},
      {"grid --methods kr_frozen --no-tune --out @/g", 2, "kr_frozen needs 16 offline weights"},
      {"simulate --method kr_frozen", 2, "kr_frozen"},
  };
  long worst_kb = 0;
  for (const Probe& p : probes) {
    const Outcome o = run(at(p.args));
    SCOPED_TRACE("krbms " + at(p.args));
    EXPECT_EQ(o.code, p.code) << "stderr: " << o.err;
    EXPECT_NE(o.err.find(at(p.names)), std::string::npos) << "stderr does not name '" << at(p.names) << "': " << o.err;
    EXPECT_EQ(o.err.find("internal error"), std::string::npos) << o.err;
    EXPECT_LT(o.peak_kb, kPeakLimitKb) << "peak memory " << o.peak_kb << " KB";
    worst_kb = std::max(worst_kb, o.peak_kb);
  }
  // Nothing was written into the working folder by any probe.
  EXPECT_TRUE(fs::is_empty(dir_ / "cwd"));
  // The device nodes and the symlink's target are what they were.
  struct stat st {};
  ASSERT_EQ(::stat("/dev/null", &st), 0);
  EXPECT_TRUE(S_ISCHR(st.st_mode));
  ASSERT_EQ(::stat("/dev/full", &st), 0);
  EXPECT_TRUE(S_ISCHR(st.st_mode));
  std::printf("[probe] %zu probes, peak memory of the worst %ld KB\n", probes.size(), worst_kb);
}

TEST_F(HostileTest, SymlinkIsWrittenThroughToItsTarget) {
  const Outcome o = run("cell RW3 --out " + quote(f("link.toml")));
  ASSERT_EQ(o.code, 0) << o.err;
  EXPECT_TRUE(fs::is_symlink(f("link.toml")));  // the link stays a link
  EXPECT_EQ(slurp(f("target.toml")), krbms::cell_to_toml(krbms::builtin_cell("RW3")));
}

TEST_F(HostileTest, CommandNeverOverwritesItsOwnInput) {
  const std::string before = slurp(f("cell.toml"));
  // compare reads the cell file, then would write the trace over it.
  const Outcome o = run("simulate --cell-file " + quote(f("cell.toml")) + " --trace " + quote(f("cell.toml")));
  EXPECT_EQ(o.code, 3) << o.err;
  EXPECT_NE(o.err.find("cell.toml: is an input of this command"), std::string::npos) << o.err;
  EXPECT_EQ(slurp(f("cell.toml")), before);
  // Through a symlink to it, too.
  const Outcome l = run("simulate --cell-file " + quote(f("target.toml")) + " --trace " + quote(f("link.toml")));
  EXPECT_EQ(l.code, 3) << l.err;
  EXPECT_NE(l.err.find("is an input of this command"), std::string::npos) << l.err;
}

TEST_F(HostileTest, StaleTemporariesOfDeadProcessesAreRemoved) {
  // A pid that is not running: a child that has exited and been reaped.
  const pid_t dead = ::fork();
  if (dead == 0) ::_exit(0);
  ::waitpid(dead, nullptr, 0);
  // The writer's temporaries are "<name>.tmp.<pid>.<6 letters or digits>" (io/atomic_file.hpp).
  const std::string stale = f("out.toml") + ".tmp." + std::to_string(dead) + ".aB3xY9";
  const std::string alive = f("out.toml") + ".tmp." + std::to_string(::getpid()) + ".aB3xY9";  // this test runs: kept
  // Not the writer's own pattern: a user's files, never removed (issue 25 item 2).
  const std::string user1 = f("out.toml") + ".tmp", user2 = f("out.toml") + ".tmp." + std::to_string(dead);
  for (const auto& p : {stale, alive, user1, user2}) spit(p, "half");
  const Outcome o = run("cell RW9 --out " + quote(f("out.toml")));
  ASSERT_EQ(o.code, 0) << o.err;
  EXPECT_FALSE(fs::exists(stale));
  EXPECT_TRUE(fs::exists(alive));
  EXPECT_EQ(slurp(user1), "half");
  EXPECT_EQ(slurp(user2), "half");
}

TEST_F(HostileTest, ChargeBeyondTheStepLimitIsRefusedBeforeAnyWork) {
  // 30 days at 0.25 s = 10 368 000 steps, just above the limit: refused at once.
  spit(f("limit.toml"), "base = \"S5\"\nhorizon_s = 2592000\ndt_s = 0.25\n");
  const auto t0 = std::chrono::steady_clock::now();
  const Outcome o = run("simulate --scenario-file " + quote(f("limit.toml")));
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_EQ(o.code, 3) << o.err;
  EXPECT_NE(o.err.find("horizon_s / dt_s = 10368000 steps a charge, more than the limit of 10000000"), std::string::npos) << o.err;
  EXPECT_LT(s, 5.0);
}

}  // namespace

#include "krbms/jobs/reproduce.hpp"

namespace {

TEST_F(HostileTest, ReproduceOnlyLeavesNoStaleExperimentFolders) {
  // A results folder from an earlier full run: an experiment folder krbms
  // wrote (it holds table.md), and a folder of the user's.
  fs::create_directories(dir_ / "res" / "ablation");
  spit(f("res/ablation/table.md"), "# stale\n");
  fs::create_directories(dir_ / "res" / "mine");
  spit(f("res/mine/notes.txt"), "keep\n");
  krbms::ReproduceOptions o;
  o.out_dir = f("res");
  o.quick = true;
  o.trials = 1;
  o.only = {"residual"};
  o.figures = false;
  o.horizon_s = 300;  // a short window: the folders, not the numbers, are tested
  o.threads = 2;
  krbms::reproduce(o);
  EXPECT_FALSE(fs::exists(dir_ / "res" / "ablation"));
  EXPECT_TRUE(fs::exists(dir_ / "res" / "residual" / "table.md"));
  EXPECT_TRUE(fs::exists(dir_ / "res" / "mine" / "notes.txt"));
  EXPECT_TRUE(fs::exists(dir_ / "res" / "report.md"));
}

TEST_F(HostileTest, ReproduceRefusesEmptyAndRootOutBeforeAnyWork) {
  for (const char* out : {"", "/", "//.", "/.."}) {
    krbms::ReproduceOptions o;
    o.out_dir = out;
    o.figures = false;
    EXPECT_THROW(krbms::reproduce(o), krbms::UsageError) << out;
  }
  krbms::ReproduceOptions o;
  o.out_dir = f("r");
  o.trials = krbms::limits::kMaxTrials + 1;
  EXPECT_THROW(krbms::reproduce(o), krbms::UsageError);
  EXPECT_FALSE(fs::exists(dir_ / "r"));  // nothing created
}

}  // namespace

#include "krbms/io/nasa_mat_writer.hpp"

namespace {

/// One step of n constant samples (time 0, 0, ...: monotonic), compressed.
void write_constant_rw(const std::string& path, std::size_t n, std::size_t steps) {
  krbms::nasa::RwFile rw;
  for (std::size_t k = 0; k < steps; ++k) {
    krbms::nasa::Step s;
    s.comment = "rest";
    s.type = 'R';
    s.date = "06-Jan-2014 15:23:00";
    s.relative_time_s.assign(n, 0.0);
    s.time_s.assign(n, 0.0);
    s.voltage_v.assign(n, 3.7);
    s.current_a.assign(n, 0.0);
    s.temperature_c.assign(n, 25.0);
    rw.steps.push_back(std::move(s));
  }
  krbms::nasa::write_rw_mat(path, rw, krbms::nasa::MatWriteFormat::kV5Compressed);
}

TEST_F(HostileTest, CompressedMatBombsStayUnder256MB) {
  // 1.9 M samples a step (just under the 2 M limit): ~76 MB of channels
  // from a file of a few hundred KB; 4 such steps; and one step above the limit.
  write_constant_rw(f("near.mat"), 1'900'000, 4);
  write_constant_rw(f("over.mat"), 2'100'000, 1);
  const auto size = fs::file_size(f("near.mat"));
  EXPECT_LT(size, 2u << 20) << "the bomb is not small";
  const Outcome near = run("inspect " + quote(f("near.mat")));
  EXPECT_NE(near.code, 124) << "hang";
  EXPECT_LT(near.code, 4) << near.err;
  EXPECT_LT(near.peak_kb, kPeakLimitKb);
  const Outcome over = run("inspect " + quote(f("over.mat")));
  EXPECT_EQ(over.code, 3) << over.err;
  EXPECT_NE(over.err.find("more than the limit of 2000000"), std::string::npos) << over.err;
  EXPECT_LT(over.peak_kb, kPeakLimitKb);
  std::printf("[bomb] %ju-byte file: inspect exit %d, peak %ld KB; over the limit: peak %ld KB\n",
              static_cast<std::uintmax_t>(size), near.code, near.peak_kb, over.peak_kb);
}

}  // namespace

#include "krbms/report/records.hpp"
#include "krbms/sim/text.hpp"

namespace {

TEST(HostileText, NamesAreQuotedInCsvAndEscapedInMarkdown) {
  // RFC 4180: a field with a comma, quote, CR or LF is quoted, quotes doubled.
  EXPECT_EQ(krbms::csv_text("RW9"), "RW9");
  EXPECT_EQ(krbms::csv_text("a,b\"c"), "\"a,b\"\"c\"");
  EXPECT_EQ(krbms::csv_text("x\ny"), "\"x\ny\"");
  EXPECT_EQ(krbms::md_text("a|b\\c"), "a\\|b\\\\c");
  krbms::RunRecord r;
  r.cell = "a,b\"c";
  r.scenario = "S1";
  r.method = "kr";
  const std::string csv = krbms::runs_csv({r});
  const std::string row = csv.substr(csv.find('\n') + 1);
  EXPECT_EQ(row.rfind("\"a,b\"\"c\",S1,kr,0,", 0), 0u) << row;
  // Every row has as many fields as the header, counted outside quotes.
  auto fields = [](const std::string& line) {
    int n = 1;
    bool q = false;
    for (char c : line) {
      if (c == '"') q = !q;
      else if (c == ',' && !q) ++n;
    }
    return n;
  };
  EXPECT_EQ(fields(row.substr(0, row.find('\n'))), fields(csv.substr(0, csv.find('\n'))));
}

TEST(HostileText, ControlCharactersInNamesAreRefusedEverywhere) {
  krbms::CellParams c = krbms::builtin_cell("RW9");
  c.name = std::string("a\0b", 3);
  try {
    krbms::validate(c, "cell");
    ADD_FAILURE() << "a NUL in a name was accepted";
  } catch (const krbms::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("name holds the control character 0x00 at byte 2"), std::string::npos) << e.what();
  }
  krbms::Scenario s = krbms::builtin_scenario("S5");
  s.name = "two\nlines";
  EXPECT_THROW(krbms::validate(s, "scenario"), krbms::InputError);
}

}  // namespace

namespace {

TEST_F(HostileTest, MergeRefusesNonIntegerTrialsAndSeeds) {
  const Outcome g = run("grid --cells RW9 --scenarios S1 --methods cccv --trials 1 --no-tune --out " + quote(f("s")));
  ASSERT_EQ(g.code, 0) << g.err;
  const std::string text = slurp(f("s/grid.json"));
  for (const char* bad : {"0.5", "1e30", "-1", "\"0\""}) {
    std::string t = text;
    const std::size_t at = t.find("\"trial\": 0");
    ASSERT_NE(at, std::string::npos);
    t.replace(at, 10, std::string("\"trial\": ") + bad);
    fs::create_directories(dir_ / "b");
    spit(f("b/grid.json"), t);
    const Outcome m = run("merge " + quote(f("b")) + " --out " + quote(f("m")));
    EXPECT_EQ(m.code, 3) << bad << ": " << m.err;
    EXPECT_NE(m.err.find("field 'trial'"), std::string::npos) << bad << ": " << m.err;
  }
  // The shard's own folder as --out: its grid.json is an input, and none of
  // the shard's files is touched.
  spit(f("s/runs.csv"), "mine\n");
  const Outcome self = run("merge " + quote(f("s")) + " --out " + quote(f("s")));
  EXPECT_EQ(self.code, 3) << self.err;
  EXPECT_NE(self.err.find("is an input of this command"), std::string::npos) << self.err;
  EXPECT_EQ(slurp(f("s/runs.csv")), "mine\n");
}

}  // namespace

#include "krbms/report/calibration_report.hpp"

namespace krbms {
namespace {

// issue 19: the library's plot writers refuse the filesystem root as calibrate's
// and the CLI's --plot do (a Python or C++ caller reaches them without the CLI).
TEST(Hostile, ValidationAndCalibrationPlotsRefuseTheFilesystemRoot) {
  const ValidationResult v{};
  try {
    write_validation_plot(v, "/", "t");
    FAIL() << "no exception";
  } catch (const UsageError& e) {  // a usage error, as on the command line (exit 2)
    EXPECT_NE(std::string(e.what()).find("--plot '/'"), std::string::npos) << e.what();
  }
  const CalibrationResult c{};
  EXPECT_THROW(write_calibration_plots(c, "/"), UsageError);
}

}  // namespace
}  // namespace krbms
