// Issue 25 item 7: memory within the documented limits. Each reproducer of
// the issue, scaled to a few seconds, run as the built CLI (memory_probe.hpp)
// with its peak memory asserted far below what holding the data would take,
// and the streamed outputs checked against the in-memory writers byte for
// byte (and against libmatio's reader). docs/safety.md "Hostile input" has
// the before / after numbers.
#include <gtest/gtest.h>
#include <matio.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

#include "krbms/io/atomic_file.hpp"
#include "krbms/io/grid_json.hpp"
#include "krbms/io/nasa_mat.hpp"
#include "krbms/io/mat_stream.hpp"
#include "krbms/io/mat_table.hpp"
#include "krbms/report/protocol_records.hpp"
#include "krbms/report/records.hpp"
#include "krbms/sim/builtin_cells.hpp"
#include "krbms/sim/error.hpp"
#include "krbms/sim/limits.hpp"
#include "krbms/sim/protocol.hpp"
#include "krbms/sim/simulate.hpp"
#include "krbms/study/grid.hpp"
#include "memory_probe.hpp"
#include "temp_dir.hpp"
#include "text_files.hpp"

namespace krbms {
namespace {

namespace fs = std::filesystem;
using test::quote;
using test::slurp;
using test::spit;

class HostileMemoryTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = test::make_temp_dir("krbms_hostile_memory");
    fs::create_directories(dir_ / "cwd");
  }
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }
  std::string f(const std::string& name) const { return (dir_ / name).string(); }
  test::MemoryProbe run(const std::string& args, const std::string& prefix = "") {
    return test::run_memory_probe(f("cwd"), args, f("stderr.txt"), prefix);
  }
  /// Entries of the folder other than `keep` (temporaries, scratch files left behind).
  std::vector<std::string> others(const std::vector<std::string>& keep) const {
    std::vector<std::string> out;
    for (const auto& e : fs::directory_iterator(dir_)) {
      const std::string n = e.path().filename().string();
      if (n != "cwd" && n != "stderr.txt" && std::find(keep.begin(), keep.end(), n) == keep.end()) out.push_back(n);
    }
    return out;
  }
  fs::path dir_;
};

/// The simulate request of `krbms simulate` with these method and window flags (the CLI's defaults otherwise).
SimRequest cli_request(const std::string& method, double horizon_s, double dt_s) {
  SimRequest r;
  r.cell = builtin_cell("RW9");
  r.scenario = builtin_scenario("S5");
  r.scenario.stop = StopRule::kHorizon;
  r.scenario.horizon_s = horizon_s;
  r.scenario.dt_s = dt_s;
  r.method = method;
  r.record_trace = true;
  return r;
}

/// A column of a MAT struct read with libmatio (an implementation independent of ours).
std::vector<double> matio_column(const std::string& path, const char* var, const char* field) {
  std::vector<double> out;
  mat_t* m = Mat_Open(path.c_str(), MAT_ACC_RDONLY);
  if (!m) return out;
  matvar_t* v = Mat_VarRead(m, var);
  if (v && v->class_type == MAT_C_STRUCT) {
    matvar_t* c = Mat_VarGetStructFieldByName(v, field, 0);
    if (c && c->class_type == MAT_C_DOUBLE && c->rank == 2 && c->dims[1] == 1) {
      const double* d = static_cast<const double*>(c->data);
      out.assign(d, d + c->dims[0]);
    }
  }
  if (v) Mat_VarFree(v);
  Mat_Close(m);
  return out;
}

// ---------------------------------------------------------------- traces

TEST_F(HostileMemoryTest, AMillionStepTraceStreamsToDiskInAFewMegabytes) {
  // 10^6 steps (2 * 10^5 under ASan, which is ~10 x slower): holding the
  // trace takes 144 bytes a row (TraceRow) plus its CSV text, ~140 bytes a
  // row, before it is written: 280 MB for 10^6 rows. Streamed, the peak is
  // the program's own ~15 MB (plus, as an upper bound, the test's pages).
  const double steps = test::kMemoryProbeUnderAsan ? 2e5 : 1e6;
  const std::string window = "--method cccv --stop horizon --dt-s 0.2 --horizon-s " + std::to_string(steps * 0.2);
  for (const char* name : {"t.csv", "t.mat"}) {
    SCOPED_TRACE(name);
    const test::MemoryProbe o = run("simulate " + window + " --trace " + quote(f(name)));
    ASSERT_EQ(o.code, 0) << o.err;
    const double holding_kb = steps * 144 / 1024;
    if (!test::kMemoryProbeUnderAsan) {
      EXPECT_LT(o.peak_kb, holding_kb / 3) << "peak " << o.peak_kb << " KB";
    }
    std::printf("[trace] %s, %.0f steps: peak %ld KB, %.2f s (holding the rows alone: %.0f KB)\n", name, steps, o.peak_kb,
                o.seconds, holding_kb);
  }
  // Every row is there: a header and `steps` lines; the MAT file has the size
  // of its layout and libmatio reads every row back.
  const std::string csv = slurp(f("t.csv"));
  EXPECT_EQ(static_cast<double>(std::count(csv.begin(), csv.end(), '\n')), steps + 1);
  EXPECT_EQ(fs::file_size(f("t.mat")), mat_table_file_bytes("trace", trace_columns(), static_cast<std::uint64_t>(steps)));
  const std::vector<double> t = matio_column(f("t.mat"), "trace", "time_s");
  ASSERT_EQ(static_cast<double>(t.size()), steps);
  EXPECT_EQ(t[0], 0.0);
  EXPECT_NEAR(t.back(), (steps - 1) * 0.2, 1e-5);  // the plant's clock sums dt: ~3e-6 s off after 10^6 steps
  for (std::size_t k = 1; k < t.size(); ++k) ASSERT_GT(t[k], t[k - 1]) << k;
  EXPECT_TRUE(others({"t.csv", "t.mat"}).empty());  // no temporaries, no scratch file
}

TEST_F(HostileMemoryTest, AStreamedTraceFitsWhereHoldingItRanOutOfMemory) {
  if (test::kMemoryProbeUnderAsan) GTEST_SKIP() << "ASan reserves terabytes of address space: ulimit -v cannot apply";
  // 10^6 rows under an address-space limit of 200 MB: holding them (144 MB of
  // rows and ~140 MB of CSV text, growing by doubling) ended in std::bad_alloc.
  const test::MemoryProbe o = run("simulate --method cccv --stop horizon --dt-s 0.2 --horizon-s 200000 --trace " + quote(f("t.csv")),
                                   "ulimit -v 200000; ");
  EXPECT_EQ(o.code, 0) << o.err;
  EXPECT_EQ(o.err.find("out of memory"), std::string::npos) << o.err;
}

TEST_F(HostileMemoryTest, StreamedTracesAreTheBytesOfTheInMemoryWriters) {
  // The CLI's streamed trace against write_trace (trace_csv; libmatio's
  // write_mat_table) on the rows of the same charge in memory: a short
  // charge (one block) and one of 20 000 rows (two blocks spilled to the
  // scratch file and a partial one).
  for (const double horizon : {400.0, 4000.0}) {
    SimRequest req = cli_request("kr", horizon, 0.2);
    const SimResult mem = simulate(req);
    ASSERT_EQ(mem.trace.size(), static_cast<std::size_t>(horizon / 0.2 + 0.5));
    write_trace(f("mem.csv"), mem.trace);
    write_trace(f("mem.mat"), mem.trace);
    const std::string window = "--method kr --stop horizon --dt-s 0.2 --horizon-s " + std::to_string(horizon);
    for (const char* ext : {"csv", "mat"}) {
      SCOPED_TRACE(std::string(ext) + " " + std::to_string(horizon));
      const std::string out = f(std::string("cli.") + ext);
      const test::MemoryProbe o = run("simulate " + window + " --trace " + quote(out));
      ASSERT_EQ(o.code, 0) << o.err;
      EXPECT_TRUE(slurp(out) == slurp(f(std::string("mem.") + ext))) << "the streamed file differs";
    }
  }
  // The writer itself, fed the rows by hand.
  const SimResult mem = simulate(cli_request("kdo", 2000.0, 0.1));  // 20 000 rows, every estimate column set
  {
    TraceFileWriter csv(f("w.csv")), mat(f("w.mat"));
    for (const TraceRow& r : mem.trace) {
      csv.row(r);
      mat.row(r);
    }
    csv.commit();
    mat.commit();
  }
  EXPECT_EQ(slurp(f("w.csv")), trace_csv(mem.trace));
  write_trace(f("ref.mat"), mem.trace);
  EXPECT_TRUE(slurp(f("w.mat")) == slurp(f("ref.mat")));
  EXPECT_EQ(matio_column(f("w.mat"), "trace", "est_soc"), trace_column(mem.trace, 11));
}

TEST_F(HostileMemoryTest, StreamedProtocolTracesAreTheBytesOfTheInMemoryWriters) {
  // Three steps, ~19 000 intervals at 1 s: a rest, a constant current, a controller.
  const std::string text = "Rest for 4 hours; Charge at 0.2C for 1 hour; Charge with kr until 90 % SOC";
  SimRequest base;
  base.cell = builtin_cell("RW9");
  base.scenario = builtin_scenario("S5");
  const Protocol p = parse_protocol(text);
  for (const SignConvention sign : {SignConvention::kKrbms, SignConvention::kPybamm}) {
    const ProtocolResult mem = run_protocol(base, p, true);
    ASSERT_GT(mem.trace.size(), 2 * kMatStreamBlockRows);
    write_protocol_trace(f("mem.csv"), mem, sign);
    write_protocol_trace(f("mem.mat"), mem, sign);
    for (const char* ext : {"csv", "mat"}) {
      SCOPED_TRACE(ext);
      const std::string out = f(std::string("cli.") + ext);
      const test::MemoryProbe o = run("simulate --protocol " + quote(text) + " --sign " + to_string(sign) + " --trace " + quote(out));
      ASSERT_EQ(o.code, 0) << o.err;
      EXPECT_TRUE(slurp(out) == slurp(f(std::string("mem.") + ext))) << "the streamed file differs";
    }
    // The same protocol run with a sink holds no trace of its own.
    ProtocolTraceFileWriter w(f("sink.csv"), sign);
    const ProtocolResult streamed = run_protocol(base, p, &w);
    w.commit();
    EXPECT_TRUE(streamed.trace.empty());
    EXPECT_EQ(slurp(f("sink.csv")), protocol_trace_csv(mem, sign));
  }
}

TEST_F(HostileMemoryTest, MatTableStreamIsLibmatiosLayoutAtEveryBlockBoundary) {
  // Numbers that round-trip only bit for bit: NaN, -0, denormals, 1e308.
  auto value = [](std::size_t row, std::size_t col) {
    const double special[] = {std::nan(""), -0.0, 5e-324, 1e308, -1.0 / 3.0};
    return row % 7 == 3 ? special[(row + col) % 5] : static_cast<double>(row) * 0.25 - static_cast<double>(col);
  };
  const std::vector<std::string> names = {"a", "bbbbb", "c_long_name_15x"};
  for (const std::size_t rows : {std::size_t{0}, std::size_t{1}, kMatStreamBlockRows - 1, kMatStreamBlockRows,
                                 kMatStreamBlockRows + 1, 2 * kMatStreamBlockRows + 77}) {
    SCOPED_TRACE(rows);
    std::vector<MatColumn> cols;
    for (const auto& n : names) cols.push_back({n, {}, {}, false});
    {
      MatTableStream s(f("s.mat"), "tab", names);
      for (std::size_t r = 0; r < rows; ++r) {
        double v[3];
        for (std::size_t c = 0; c < 3; ++c) cols[c].numbers.push_back(v[c] = value(r, c));
        s.add_row(v);
      }
      s.commit();
    }
    write_mat_table(f("ref.mat"), "tab", cols);
    EXPECT_TRUE(slurp(f("s.mat")) == slurp(f("ref.mat")));
    EXPECT_EQ(fs::file_size(f("s.mat")), mat_table_file_bytes("tab", names, rows));
    const std::vector<double> back = matio_column(f("s.mat"), "tab", "bbbbb");
    ASSERT_EQ(back.size(), rows);
    for (std::size_t r = 0; r < rows; ++r)
      ASSERT_EQ(std::memcmp(&back[r], &cols[1].numbers[r], sizeof(double)), 0) << r;
  }
  // Column sources (runs.mat): numbers and texts, a 4-character name (small element).
  const std::vector<std::string> texts = {"", "RW9", "abcdefghi", "S5-m50", "kr"};
  std::vector<MatColumn> ref = {{"cell", {}, texts, true}, {"x", {1.5, -2.0, 0.0, 1e-300, 7.0}, {}, false}};
  write_mat_table(f("ref.mat"), "runs", ref);
  write_mat_columns(f("src.mat"), "runs", texts.size(),
                    {{"cell", nullptr, [&](std::size_t k) { return texts[k]; }},
                     {"x", [&](std::size_t k) { return ref[1].numbers[k]; }, nullptr}});
  EXPECT_TRUE(slurp(f("src.mat")) == slurp(f("ref.mat")));
  write_mat_table(f("ref0.mat"), "runs", {{"cell", {}, {}, true}, {"x", {}, {}, false}});
  write_mat_columns(f("src0.mat"), "runs", 0, {{"cell", nullptr, [&](std::size_t k) { return texts[k]; }},
                                                {"x", [&](std::size_t k) { return ref[1].numbers[k]; }, nullptr}});
  EXPECT_TRUE(slurp(f("src0.mat")) == slurp(f("ref0.mat")));
}

TEST_F(HostileMemoryTest, AnUncommittedOrFailedTraceLeavesNothingBehind) {
  SimRequest req = cli_request("cccv", 4000.0, 0.2);  // 20 000 rows: two blocks go to the scratch file
  const SimResult mem = simulate(req);
  {
    TraceFileWriter w(f("gone.mat"));
    for (const TraceRow& r : mem.trace) w.row(r);
  }  // not committed: a charge that failed
  EXPECT_TRUE(others({}).empty());
  // A file-size limit: the scratch file's first block (1.2 MB) cannot be
  // written; exit 3 naming the file, nothing left (SIGXFSZ is ignored).
  const test::MemoryProbe o = run("simulate --method cccv --stop horizon --dt-s 0.2 --horizon-s 20000 --trace " + quote(f("big.mat")),
                                   "ulimit -f 1000; ");
  EXPECT_EQ(o.code, 3) << o.err;
  EXPECT_NE(o.err.find("big.mat"), std::string::npos) << o.err;
  EXPECT_TRUE(others({}).empty());
}

// ---------------------------------------------------------------- drive cycles

/// A valid drive cycle of `rows` rows at 1 Hz, about 22 bytes a row.
void write_cycle(const std::string& path, std::size_t rows) {
  std::string s = "time_s,current_a\n";
  s.reserve(rows * 24);
  char buf[64];
  for (std::size_t k = 0; k < rows; ++k) {
    std::snprintf(buf, sizeof buf, "%zu.00,%.8f\n", k, -1.0 - static_cast<double>(k % 100) * 0.01);
    s += buf;
  }
  spit(path, s);
}

TEST_F(HostileMemoryTest, ADriveCycleIsHeldAsItsColumnsOnly) {
  // 3 * 10^6 rows, ~70 MB of text: held as 16 bytes a row (48 MB), read in
  // 64 KiB pieces. The whole text, its copy and the columns grown by doubling
  // (as before) took ~3 x the file; a cycle named by three steps is held once.
  const std::size_t rows = test::kMemoryProbeUnderAsan ? 500000 : 3000000;
  write_cycle(f("d.csv"), rows);
  const double file_kb = static_cast<double>(fs::file_size(f("d.csv"))) / 1024;
  const double columns_kb = static_cast<double>(rows) * 16 / 1024;
  const std::string d = f("d.csv"), same = f("cwd/../d.csv");  // one file, two names
  for (const std::string& p : {"Run " + d + " for 10 seconds",
                               "Run " + d + " for 10 seconds; Rest for 1 s; Run " + same + " for 5 s; Run " + d + " for 1 s"}) {
    SCOPED_TRACE(p);
    const test::MemoryProbe o = run("simulate --protocol " + quote(p));
    ASSERT_EQ(o.code, 0) << o.err;
    if (!test::kMemoryProbeUnderAsan) {
      EXPECT_LT(o.peak_kb, columns_kb + 40 * 1024) << "peak " << o.peak_kb << " KB";
    }
    std::printf("[drive] %zu rows, %.0f KB file, %s: peak %ld KB (the columns: %.0f KB), %.2f s\n", rows, file_kb,
                p.find("Rest") == std::string::npos ? "one step" : "three steps", o.peak_kb, columns_kb, o.seconds);
  }
}

TEST_F(HostileMemoryTest, ADriveCycleThatFitsOnlyStreamedRunsUnderAMemoryLimit) {
  if (test::kMemoryProbeUnderAsan) GTEST_SKIP() << "ASan reserves terabytes of address space: ulimit -v cannot apply";
  write_cycle(f("d.csv"), 3000000);
  // Before: the 70 MB text, its copy in a stream and the columns (up to 2 x
  // 48 MB while they grew) did not fit in 200 MB of address space (~400 MB needed).
  const test::MemoryProbe o = run("simulate --protocol " + quote("Run " + f("d.csv") + " for 10 seconds"), "ulimit -v 200000; ");
  EXPECT_EQ(o.code, 0) << o.err;
  // And far below what it needs, the CLI says memory ran out (exit 3), not "internal error".
  const test::MemoryProbe low = run("simulate --protocol " + quote("Run " + f("d.csv") + " for 10 seconds"), "ulimit -v 70000; ");
  EXPECT_EQ(low.code, 3) << low.err;
  EXPECT_NE(low.err.find("krbms: out of memory"), std::string::npos) << low.err;
  EXPECT_EQ(low.err.find("internal error"), std::string::npos) << low.err;
}

TEST(HostileMemoryDrive, TheTextParserReadsWhatTheFileReaderReads) {
  // Header, CRLF, blank lines, blanks around fields, a last line without a
  // newline; the pybamm sign negates the current.
  const std::string text = "time_s,current_a\r\n0,1.5\r\n\r\n  1 , -2\n2.5,0x1p-2\n\n3,4";
  const DriveCycle d = parse_drive_cycle(text, "t.csv");
  EXPECT_EQ(d.time_s, (std::vector<double>{0, 1, 2.5, 3}));
  EXPECT_EQ(d.current_a, (std::vector<double>{1.5, -2, 0.25, 4}));
  EXPECT_EQ(parse_drive_cycle(text, "t.csv", SignConvention::kPybamm).current_a, (std::vector<double>{-1.5, 2, -0.25, -4}));
  const std::string dir = test::make_temp_dir("krbms_drive");
  spit(dir + "/t.csv", text);
  const DriveCycle f = load_drive_cycle(dir + "/t.csv");
  EXPECT_EQ(f.time_s, d.time_s);
  EXPECT_EQ(f.current_a, d.current_a);
  // Errors name the line: the first row not at 0, a time going back, a field
  // that is not a number (a NUL inside it included), a header after line 1.
  auto error = [](const std::string& t) {
    try {
      parse_drive_cycle(t, "e.csv");
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_EQ(error("1,2\n2,3\n"), "drive cycle e.csv:1: the first time is 1 s; a drive cycle starts at 0 (as PyBaMM's)");
  EXPECT_EQ(error("0,2\n1,3\n1,4\n"), "drive cycle e.csv:3: time 1 s is not after the previous one");
  EXPECT_EQ(error("0,2\n1,3x\n"), "drive cycle e.csv:2: '1,3x' is not two numbers time_s,current_a");
  // (A NUL inside a field ended it for strtod: "1\09" read as 1. The message
  // quotes the line, so it is cut at the NUL.)
  EXPECT_EQ(error(std::string("0,2\n1", 5) + std::string(1, '\0') + "9,3\n"), "drive cycle e.csv:2: '1");
  EXPECT_EQ(error("0,1\nt,i\n"), "drive cycle e.csv:2: 't,i' is not two numbers time_s,current_a");
  EXPECT_EQ(error("0,1\n"), "drive cycle e.csv: needs at least two rows time_s,current_a");
  EXPECT_NE(error("0," + std::string(5000, '1') + "\n1,1\n").find("e.csv:1: a line of more than 4096 bytes"), std::string::npos);
  std::error_code ec;
  fs::remove_all(dir, ec);
}

TEST(HostileMemoryDrive, ACycleNamedByManyStepsIsLoadedOnce) {
  const std::string dir = test::make_temp_dir("krbms_drive");
  spit(dir + "/d.csv", "0,1\n1,2\n");
  spit(dir + "/e.csv", "0,1\n1,2\n");
  ProtocolParseOptions opt;
  opt.base_dir = dir;
  const Protocol p = parse_protocol("Run d.csv for 1 s; Run e.csv for 1 s; Run ./d.csv for 1 s", "--protocol", opt);
  ASSERT_EQ(p.steps.size(), 3u);
  EXPECT_EQ(p.steps[0].drive.get(), p.steps[2].drive.get());  // the same file (device, inode): one copy
  EXPECT_NE(p.steps[0].drive.get(), p.steps[1].drive.get());
  std::error_code ec;
  fs::remove_all(dir, ec);
}

// ---------------------------------------------------------------- runs, fuzz, .mat

TEST_F(HostileMemoryTest, AGridHoldsAFewHundredBytesACharge) {
  // 80 000 two-second charges: the charges cost nothing, what is left is what
  // a grid holds per charge. Before: every request (~2 KB) up front, then
  // grid.json as one JSON document (~2.5 KB a run) and runs.mat in
  // libmatio's structures (~1.3 KB a run): 310 MB. Now ~420 bytes a charge.
  if (test::kMemoryProbeUnderAsan) GTEST_SKIP() << "a measure of the Release build";
  spit(f("h.toml"), "base = \"S5\"\nhorizon_s = 2\n");
  const test::MemoryProbe o = run("grid --scenario-file " + quote(f("h.toml")) +
                                   " --methods cccv,konly --trials 10000 --no-tune --quiet --out " + quote(f("g")));
  ASSERT_EQ(o.code, 0) << o.err;
  const double charges = 4 * 2 * 10000;
  EXPECT_LT(o.peak_kb, (charges * 1024 + 20e6) / 1024) << "peak " << o.peak_kb << " KB";  // under 1 KB a charge
  std::printf("[grid] %.0f charges: peak %ld KB (%.0f bytes a charge), %.2f s\n", charges, o.peak_kb,
              static_cast<double>(o.peak_kb) * 1024 / charges, o.seconds);
  // Every run is in each file: a runs.csv line, a grid.json record, a runs.mat row.
  const std::string csv = slurp(f("g/runs.csv"));
  EXPECT_EQ(static_cast<double>(std::count(csv.begin(), csv.end(), '\n')), charges + 1);
  EXPECT_EQ(static_cast<double>(matio_column(f("g/runs.mat"), "runs", "t80_s").size()), charges);
  const std::string json = slurp(f("g/grid.json"));
  std::size_t records = 0;
  for (std::size_t at = 0; (at = json.find("\"invalid_current_steps\"", at)) != std::string::npos; ++at) ++records;
  EXPECT_EQ(static_cast<double>(records), charges);
}

TEST_F(HostileMemoryTest, AFaultCampaignHoldsAFewHundredBytesACharge) {
  // (Its own test: the peak of a child includes what this process holds when
  // it forks, here the files read back above.)
  if (test::kMemoryProbeUnderAsan) GTEST_SKIP() << "a measure of the Release build";
  // The fault campaign the same way: 40 000 two-second charges (2 cells x 1
  // scenario x 1 method x 1 class x 2 modes x 10^4 trials). Before: 234 MB
  // (every request held, faults.json and runs.csv as whole strings); now ~650
  // bytes a charge (a FaultRunRecord holds its fault plan).
  const test::MemoryProbe fo = run("faults --cells RW9,RW3 --scenarios S1 --methods cccv --faults none --trials 10000 "
                                    "--fuzz-sequences 0 --horizon-s 2 --quiet --out " + quote(f("fo")));
  ASSERT_EQ(fo.code, 0) << fo.err;
  EXPECT_LT(fo.peak_kb, (40000.0 * 1536 + 20e6) / 1024) << "peak " << fo.peak_kb << " KB";
  const std::string fcsv = slurp(f("fo/runs.csv"));
  EXPECT_EQ(std::count(fcsv.begin(), fcsv.end(), '\n'), 40001);
  std::printf("[faults] 40000 charges: peak %ld KB, %.2f s\n", fo.peak_kb, fo.seconds);
}

TEST_F(HostileMemoryTest, GridFilesWrittenARunAtATimeAreTheBytesOfTheWholeDocument) {
  // A small grid's records, with a name that CSV must quote; and no runs at all.
  GridConfig cfg;
  cfg.cells = {builtin_cell("RW9"), builtin_cell("RW3")};
  cfg.scenarios = {builtin_scenario("S5")};
  cfg.scenarios[0].horizon_s = 60;
  cfg.methods = {"cccv", "konly"};
  cfg.trials = 3;
  cfg.threads = 2;
  std::vector<RunRecord> runs = run_grid(cfg);
  ASSERT_EQ(runs.size(), 12u);
  const nlohmann::json config = grid_config_json(cfg, MpcTuning{});
  for (const bool empty : {false, true}) {
    SCOPED_TRACE(empty ? "no runs" : "12 runs");
    const std::vector<RunRecord> rs = empty ? std::vector<RunRecord>{} : runs;
    const auto summary = summarize_runs(rs, cfg);
    const auto tests = paired_tests(rs, cfg);
    write_grid_json(f("grid.json"), config, rs, summary, tests);
    EXPECT_EQ(slurp(f("grid.json")), grid_json_text(config, rs, summary, tests));
    // ... and it reads back as the same records.
    if (!empty) {
      EXPECT_EQ(read_grid_file(f("grid.json")).runs.size(), rs.size());
    }
    write_runs_csv(f("runs.csv"), rs);
    EXPECT_EQ(slurp(f("runs.csv")), runs_csv(rs));
  }
  // runs.mat: the streamed columns against libmatio's writer on the same table.
  runs[0].cell = "a,b\"c";
  write_runs_mat(f("runs.mat"), runs);
  write_mat_table(f("ref.mat"), "runs", runs_mat_columns(runs));
  EXPECT_TRUE(slurp(f("runs.mat")) == slurp(f("ref.mat")));
}

TEST(HostileMemoryMat, FieldNamesAreBoundedBeforeTheyAreAllocated) {
  // fuzz.mat's first find (tests/fuzz/mat): a compressed variable whose
  // struct states 4 GiB of field names; they were allocated before reading.
  const std::string bytes = slurp(std::string(KRBMS_SOURCE_DIR) + "/tests/fuzz/mat/crash_compressed_field_names_4gib.mat");
  ASSERT_FALSE(bytes.empty());
  try {
    nasa::StepReader r(bytes.data(), bytes.size(), "crash.mat");
    nasa::Step s;
    while (r.next(s)) {
    }
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("fields, more than 4096 (corrupt file)"), std::string::npos) << e.what();
  }
}

TEST_F(HostileMemoryTest, RunsOverTheChargeLimitAreRefusedWithTheMemoryTheyWouldNeed) {
  // robustness at 10^4 trials: 4 cells x 95 scenario variants x 10 methods x 10^4 = 3.8 * 10^7 charges
  // (32 classes x 3 scenarios, amb5C not in S3), refused before any work
  // with the flag, the value, the memory and the limit.
  const test::MemoryProbe o = run("robustness --trials 10000 --no-tune --out " + quote(f("r")));
  EXPECT_EQ(o.code, 2) << o.err;
  EXPECT_NE(o.err.find("= 38000000 is more than the limit of 2000000 (--trials 10000; about 19.5 GB of memory"), std::string::npos)
      << o.err;
  EXPECT_LT(o.seconds, 5.0);
  EXPECT_FALSE(fs::exists(f("r")));
}

TEST_F(HostileMemoryTest, FuzzSequencesAreBounded) {
  const test::MemoryProbe a = run("faults --fuzz-sequences 1e8 --out " + quote(f("f")));
  EXPECT_EQ(a.code, 2) << a.err;
  EXPECT_NE(a.err.find("--fuzz-sequences"), std::string::npos) << a.err;
  EXPECT_NE(a.err.find(std::to_string(limits::kMaxFuzzSequences)), std::string::npos) << a.err;
  const test::MemoryProbe b = run("faults --fuzz-sequences 10000000 --fuzz-steps 1000 --out " + quote(f("f")));
  EXPECT_EQ(b.code, 2) << b.err;
  EXPECT_NE(b.err.find("--fuzz-sequences x --fuzz-steps = 10000000000 is more than the limit of 1000000000"), std::string::npos)
      << b.err;
  EXPECT_FALSE(fs::exists(f("f")));
}

TEST_F(HostileMemoryTest, ASparseEightGigabyteMatFileIsRefusedAtOnce) {
  // A valid 128-byte MAT v5 header, then 8 GB of holes (zeros): each zero
  // 8-byte tag was skipped one at a time, 30 s to refuse.
  std::string header(128, ' ');
  const std::string text = "MATLAB 5.0 MAT-file";
  header.replace(0, text.size(), text);
  header[124] = '\0';
  header[125] = '\1';
  header[126] = 'I';
  header[127] = 'M';
  spit(f("sparse.mat"), header);
  ASSERT_EQ(::truncate(f("sparse.mat").c_str(), 8LL << 30), 0);
  const test::MemoryProbe o = run("inspect " + quote(f("sparse.mat")));
  EXPECT_EQ(o.code, 3) << o.err;
  EXPECT_NE(o.err.find("sparse.mat: at byte 128: data element of unknown type 0"), std::string::npos) << o.err;
  EXPECT_LT(o.seconds, 2.0);
  std::printf("[sparse] 8 GB sparse .mat refused in %.3f s\n", o.seconds);
}

}  // namespace
}  // namespace krbms
