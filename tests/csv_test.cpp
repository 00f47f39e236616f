// Issue 28 item 2: CSV time series as RW step files (io/nasa_csv.hpp,
// docs/nasa.md "CSV input") and the calibration of a file that holds only a
// pulsed-load test (docs/assumptions.md A46). Everything here runs on
// data/nasa/RW26_extract.mat (a fresh clone; no ../shared).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "cli_fixture.hpp"
#include "krbms/io/nasa_csv.hpp"
#include "krbms/io/nasa_mat.hpp"
#include "krbms/io/toml_io.hpp"
#include "krbms/report/calibration_report.hpp"
#include "krbms/sim/error.hpp"
#include "krbms/study/calibrate.hpp"
#include "krbms/study/calibrate_twin.hpp"

#ifndef KRBMS_CLI
#error "KRBMS_CLI must be defined as the path of the built krbms binary"
#endif
#ifndef KRBMS_SOURCE_DIR
#error "KRBMS_SOURCE_DIR must be defined as the project's source folder"
#endif

namespace {

namespace fs = std::filesystem;
using krbms::nasa::Step;

std::string extract_mat() { return (fs::path(KRBMS_SOURCE_DIR) / "data" / "nasa" / "RW26_extract.mat").string(); }

std::vector<Step> csv_read_all(const std::string& path, const krbms::nasa::ReaderLimits& limits = {}) {
  krbms::nasa::StepReader r(path, limits);
  std::vector<Step> out;
  Step s;
  while (r.next(s)) out.push_back(s);
  return out;
}

std::string csv_g17(double x) {
  char b[40];
  std::snprintf(b, sizeof b, "%.17g", x);
  return b;
}

class CsvTest : public krbms::test::CliFixture {
 protected:
  CsvTest() : CliFixture("krbms_csv_test", KRBMS_CLI) {}
  std::string write(const std::string& name, const std::string& content) {
    const std::string p = file(name);
    std::ofstream(p, std::ios::binary) << content;
    return p;
  }
  /// The InputError of reading `content` as a CSV ("" when it reads).
  std::string error_of(const std::string& content, const krbms::nasa::ReaderLimits& limits = {}) {
    const std::string p = write("bad.csv", content);
    try {
      csv_read_all(p, limits);
    } catch (const krbms::InputError& e) {
      const std::string m = e.what();
      EXPECT_EQ(m.rfind(p + ": ", 0), 0u) << "the message must start with the file: " << m;
      return m;
    }
    return "";
  }
};

// ============================================================== part A: the round trip
TEST_F(CsvTest, ExtractedCsvReadsBackSampleForSample) {
  ok("extract " + extract_mat() + " --out x.csv");
  const std::vector<Step> mat = csv_read_all(extract_mat()), csv = csv_read_all(file("x.csv"));
  ASSERT_EQ(csv.size(), 273u);
  ASSERT_EQ(mat.size(), csv.size());
  for (std::size_t k = 0; k < mat.size(); ++k) {
    const Step &a = mat[k], &b = csv[k];
    EXPECT_EQ(a.number, b.number);
    EXPECT_EQ(a.type, b.type) << "step " << a.number;
    EXPECT_EQ(a.comment, b.comment);
    EXPECT_EQ(a.date, b.date);
    // Bit for bit: the writer's shortest round-trip form reads back to the same double.
    EXPECT_EQ(a.time_s, b.time_s) << "step " << a.number;
    EXPECT_EQ(a.relative_time_s, b.relative_time_s);
    EXPECT_EQ(a.voltage_v, b.voltage_v);
    EXPECT_EQ(a.current_a, b.current_a);
    EXPECT_EQ(a.temperature_c, b.temperature_c);
  }
  const std::string head = ok("inspect x.csv");
  EXPECT_NE(head.find("x.csv: CSV"), std::string::npos) << head;
}

TEST_F(CsvTest, ExtractedCsvCalibratesAndValidatesAsTheMat) {
  ok("extract " + extract_mat() + " --out x.csv");
  const krbms::CalibrationResult m = krbms::calibrate_nasa_file(extract_mat());
  const krbms::CalibrationResult c = krbms::calibrate_nasa_file(file("x.csv"));
  // The same doubles go through the same code: equal, not merely close.
  EXPECT_EQ(c.q_fresh_ah, m.q_fresh_ah);
  EXPECT_EQ(c.cell.ocv.v_volt, m.cell.ocv.v_volt);
  EXPECT_EQ(c.cell.r0_ohm, m.cell.r0_ohm);
  // q_fresh is the reference discharge data.step(3), by a trapezoid written here.
  const Step ref = csv_read_all(file("x.csv"))[2];
  ASSERT_EQ(ref.comment, "reference discharge");
  double q = 0;
  for (std::size_t k = 1; k < ref.samples(); ++k)
    q += 0.5 * (ref.current_a[k] + ref.current_a[k - 1]) * (ref.relative_time_s[k] - ref.relative_time_s[k - 1]);
  EXPECT_NEAR(c.q_fresh_ah, std::fabs(q) / 3600.0, 1e-12);
  const krbms::ValidationResult vm = krbms::validate_nasa_file(extract_mat(), m.cell);
  const krbms::ValidationResult vc = krbms::validate_nasa_file(file("x.csv"), c.cell);
  EXPECT_EQ(vc.rmse_v, vm.rmse_v);
  EXPECT_EQ(vc.first_step, 36u);
  // And through the CLI, which takes the CSV wherever it takes the MAT file.
  ok("calibrate x.csv --out c.toml");
  const std::string v = ok("validate x.csv --cell-file c.toml");
  char want[64];
  std::snprintf(want, sizeof want, "rmse_mV %.2f", vm.rmse_v * 1e3);
  EXPECT_NE(v.find(want), std::string::npos) << v;
}

TEST_F(CsvTest, HandWrittenCsvWithOtherNamesOrderAndDischargePositiveSign) {
  // Other names (two by alias, three by --csv-columns), another order, no
  // type and no relative_time column (types from the current, relativeTime
  // from time), the current discharge positive as declared on the command line.
  const std::vector<Step> mat = csv_read_all(extract_mat());
  const krbms::CalibrationResult m = krbms::calibrate_nasa_file(extract_mat());
  ASSERT_NE(m.file.sign_convention.find("discharge current is stored positive"), std::string::npos);
  std::string dp = "Comment,Step_Index,Volts,Test_Time (s),Amps,Cell_Temp\n";
  std::string cp = "# current_sign: charge-positive\nStep_Index,Test_Time (s),Volts,Amps,Cell_Temp,Step_Type,Comment\n";
  for (const Step& s : mat)
    for (std::size_t k = 0; k < s.samples(); ++k) {
      const std::string n = std::to_string(s.number), com = k == 0 ? "\"" + s.comment + "\"" : "";
      dp += com + "," + n + "," + csv_g17(s.voltage_v[k]) + "," + csv_g17(s.time_s[k]) + "," + csv_g17(s.current_a[k]) + "," +
            csv_g17(s.temperature_c[k]) + "\n";
      cp += n + "," + csv_g17(s.time_s[k]) + "," + csv_g17(s.voltage_v[k]) + "," + csv_g17(-s.current_a[k]) + "," +
            csv_g17(s.temperature_c[k]) + "," + std::string(1, s.type) + "," + com + "\n";
    }
  write("dp.csv", dp);
  write("cp.csv", cp);
  krbms::CalibrationOptions opt;
  krbms::nasa::parse_csv_columns("voltage=Volts,current=amps,temperature=Cell_Temp", opt.limits.csv);
  opt.limits.csv.sign = krbms::nasa::CurrentSign::kDischargePositive;
  opt.limits.csv.sign_given = true;
  const std::vector<Step> steps = csv_read_all(file("dp.csv"), opt.limits);
  ASSERT_EQ(steps.size(), mat.size());
  std::size_t same_type = 0;
  for (std::size_t k = 0; k < mat.size(); ++k) {
    same_type += steps[k].type == mat[k].type;
    for (std::size_t j = 0; j < mat[k].samples(); ++j) ASSERT_EQ(steps[k].current_a[j], -mat[k].current_a[j]);
  }
  // The derived types: every step but the one-sample random-walk steps whose
  // single current sample lies in the 10 mA dead band.
  EXPECT_GE(same_type, mat.size() - 4);
  const krbms::CalibrationResult d = krbms::calibrate_nasa_file(file("dp.csv"), opt);
  EXPECT_NE(d.file.sign_convention.find("charge current is stored positive"), std::string::npos) << d.file.sign_convention;
  // relativeTime = time - time0 instead of the stored relativeTime: the two
  // differ by < 5e-11 s per sample on the extract (floating-point noise of
  // the stored channels), i.e. ~1e-14 of the capacity.
  EXPECT_NEAR(d.q_fresh_ah, m.q_fresh_ah, 1e-9 * m.q_fresh_ah);
  const double vm = krbms::validate_nasa_file(extract_mat(), m.cell).rmse_v;
  EXPECT_NEAR(krbms::validate_nasa_file(file("dp.csv"), d.cell, {}, opt.limits).rmse_v, vm, 1e-6);
  // The charge-positive file with its '# current_sign' line and a type column.
  krbms::CalibrationOptions o2;
  krbms::nasa::parse_csv_columns("voltage=Volts,current=Amps,temperature=Cell_Temp", o2.limits.csv);
  const krbms::CalibrationResult c = krbms::calibrate_nasa_file(file("cp.csv"), o2);
  EXPECT_NEAR(c.q_fresh_ah, m.q_fresh_ah, 1e-9 * m.q_fresh_ah);
  // The CLI: the same flags; a wrong declared sign makes every discharge a charge.
  const std::string flags = " --csv-columns voltage=Volts,current=Amps,temperature=Cell_Temp";
  EXPECT_NE(ok("calibrate dp.csv --out d.toml --current-sign discharge-positive" + flags).find("Q_fresh"), std::string::npos);
  const Run wrong = cli("calibrate dp.csv --out w.toml --current-sign charge-positive" + flags);
  EXPECT_EQ(wrong.code, 3) << wrong.err;
  EXPECT_NE(wrong.err.find("no reference discharge"), std::string::npos) << wrong.err;
  EXPECT_EQ(cli("inspect dp.csv --current-sign sideways").code, 2);
  const Run no_sign = cli("inspect dp.csv" + flags);
  EXPECT_EQ(no_sign.code, 3);
  EXPECT_NE(no_sign.err.find("no type column"), std::string::npos) << no_sign.err;
}

TEST_F(CsvTest, AMatFileNamedCsvIsReadAsMat) {
  fs::copy_file(extract_mat(), file("really_mat.csv"));
  EXPECT_NE(ok("inspect really_mat.csv").find("MAT level 5"), std::string::npos);
}

TEST_F(CsvTest, EmptyStepsAndAwkwardCommentsRoundTrip) {
  std::vector<Step> steps(3);
  steps[0].comment = "rest, with \"quotes\"\nand a second line";
  steps[0].type = 'R';
  steps[0].date = "01-Jan-2015 00:00:00";
  for (int k = 0; k < 3; ++k) {
    steps[0].time_s.push_back(10.0 + k);
    steps[0].relative_time_s.push_back(0.1 * k);
    steps[0].voltage_v.push_back(4.1);
    steps[0].current_a.push_back(0.0);
    steps[0].temperature_c.push_back(std::nan(""));  // a step without temperature
  }
  steps[1].type = 'D';  // an empty step (a known quirk of the MAT files)
  steps[1].comment = "  leading blanks";
  steps[2] = steps[0];
  steps[2].comment = "plain";
  steps[2].temperature_c = {25, 25.5, 26};
  krbms::nasa::write_rw_csv(file("w.csv"), "proc", "desc\nwith a newline", steps);
  krbms::nasa::StepReader r(file("w.csv"));
  std::vector<Step> back;
  Step s;
  while (r.next(s)) back.push_back(s);
  ASSERT_EQ(back.size(), 3u);
  EXPECT_EQ(r.info().procedure, "proc");
  EXPECT_EQ(r.info().description, "desc with a newline");
  EXPECT_EQ(back[0].comment, steps[0].comment);
  EXPECT_TRUE(back[0].temperature_missing);
  EXPECT_EQ(back[0].relative_time_s, steps[0].relative_time_s);
  EXPECT_TRUE(back[1].empty());
  EXPECT_EQ(back[1].type, 'D');
  EXPECT_EQ(back[1].comment, "  leading blanks");
  EXPECT_EQ(back[2].number, 3u);
  EXPECT_EQ(back[2].temperature_c, steps[2].temperature_c);
}

// ============================================================== part A: hostile input
TEST_F(CsvTest, MalformedCsvNamesTheLineTheColumnAndTheProblem) {
  const std::string h = "time,voltage,current,temperature,type,comment\n";
  const std::string good = h + "0,4.1,0,25,R,rest\n1,4.1,0,25,R,\n";
  EXPECT_EQ(error_of(good), "");
  EXPECT_EQ(error_of("\xEF\xBB\xBF" + good), "");  // a UTF-8 byte-order mark (spreadsheet exports)
  {
    const std::string bom = "\xEF\xBB\xBF" + good;
    krbms::nasa::StepReader mem(bom.data(), bom.size(), "mem.csv");
    Step s;
    EXPECT_TRUE(mem.next(s));
    EXPECT_EQ(s.samples(), 2u);
  }
  struct Case {
    std::string content, want;
  };
  const std::vector<Case> cases = {
      {"", "empty file"},
      {"# only a comment\n", "no header row"},
      {h, "line 1: no data rows"},
      {"time,voltage,current,type\n0,4,0,R\n", "no temperature column"},
      {"time,voltage,current,temperature\n0,4,0,25\n", "no type column"},
      {"time,voltage,current,temperature,type,t\n0,4,0,25,R,1\n", "two columns for time"},
      {h + "0,4.1x,0,25,R,\n", "line 2, column 'voltage': '4.1x' is not a number"},
      {h + "0,4.1,,25,R,\n", "line 2, column 'current': empty field"},
      {h + "0,nan,0,25,R,\n", "line 2, column 'voltage': 'nan' is NaN"},
      {h + "0,4.1,-inf,25,R,\n", "line 2, column 'current': '-inf' is infinite"},
      {h + "0,4.1,0,1e999,R,\n", "out of the range of a double"},
      {h + "0,4.1,0,25,X,\n", "line 2, column 'type': type 'X': expected C, D or R"},
      {h + "0,4.1,0,25,R,\n2,4.1,0,25,R,\n1,4.1,0,25,R,\n", "line 4, column 'time': time 1 s is before the previous sample's 2 s"},
      {h + "0,4.1,0,25,R,\n1,4.1,0,25,R\n", "line 3: 5 fields, the header (line 1) has 6 (a ragged row)"},
      {h + "0,4.1,0,25,R,\n1,4.1,0,,R,\n", "line 3, column 'temperature': empty temperature in step 1"},
      {h + "0,4.1,0,25,R,\"never closed\n1,4.1,0,25,R,\n", "line 2: a quoted field opened on this line is never closed"},
      {h + "0,4.1,0,25,R,\"closed\"x\n", "line 2: text after the closing quote"},
      {h + "0,4.1,0,25,R,half\"quoted\n", "line 2: a quote inside the unquoted field 6"},
      {h + "0,4.1,0,25,R,\"multi\nline, \"\"quoted\"\"\"\n1,4.1,0,25,R,\n1x,4.1,0,25,R,\n",
       "line 5, column 'time': '1x' is not a number"},  // the quoted newline counted
      {h + std::string("0,4.1,0,25,R,a\0b\n", 18), "line 2: a NUL byte"},
      {"# current_sign: upwards\n" + good, "line 1: current_sign 'upwards'"},
      {h + "0,4.1,0,25,R," + std::string(2 << 20, 'x') + "\n", "line 2: the record is longer than 1048576 bytes"},
  };
  for (const Case& c : cases) {
    const std::string e = error_of(c.content);
    EXPECT_NE(e.find(c.want), std::string::npos) << "want '" << c.want << "', got '" << e << "'";
  }
  krbms::nasa::ReaderLimits l;
  krbms::nasa::parse_csv_columns("voltage=Volts", l.csv);
  EXPECT_NE(error_of(good, l).find("--csv-columns voltage=Volts: no column 'Volts' in the header"), std::string::npos);
  EXPECT_THROW(krbms::nasa::parse_csv_columns("volume=V", l.csv), krbms::UsageError);
  EXPECT_THROW(krbms::nasa::parse_csv_columns("time", l.csv), krbms::UsageError);
  // The CLI: exit 3 and the message on stderr.
  write("ragged.csv", h + "0,4.1,0,25,R,\n1,4.1\n");
  const Run r = cli("inspect ragged.csv");
  EXPECT_EQ(r.code, 3);
  EXPECT_NE(r.err.find("ragged.csv: line 3: 2 fields"), std::string::npos) << r.err;
}

// ============================================================== part B: a pulse test only
/// The first pulsed-load test of the extract, data.step(9..35) (krbms inspect:
/// 13 pulses of 1 A and 14 rests), as a file of its own: steps 1..27.
class PulseOnlyTest : public CsvTest {
 protected:
  void SetUp() override {
    CsvTest::SetUp();
    ok("extract " + extract_mat() + " --from-step 9 --to-step 35 --out pulse.mat");
  }
};

TEST_F(PulseOnlyTest, CalibratesFromThePulseTestsCharge) {
  const krbms::CalibrationResult r = krbms::calibrate_nasa_file(file("pulse.mat"));
  EXPECT_TRUE(r.pulse_only);
  EXPECT_EQ(r.capacity_from, "pulsed-load tests");
  EXPECT_EQ(r.ocv_method, krbms::OcvMethod::kPulse);
  EXPECT_TRUE(r.dynamic.fitted) << r.dynamic.note;
  ASSERT_EQ(r.references.size(), 1u);
  EXPECT_TRUE(r.references[0].pulse_test);
  EXPECT_DOUBLE_EQ(r.references[0].soh, 1.0);
  EXPECT_EQ(r.r_int_step, 2u);  // the first pulse, after the rest at full
  // The test's charge by one trapezoid over the absolute time of all its
  // samples (written here): the calibration integrates within steps and holds
  // the last current across the gaps between steps, so the two differ by at
  // most max(|I|) x gap over the 26 boundaries.
  const std::vector<Step> steps = csv_read_all(file("pulse.mat"));
  std::vector<double> t, i;
  for (const Step& s : steps) t.insert(t.end(), s.time_s.begin(), s.time_s.end()), i.insert(i.end(), s.current_a.begin(), s.current_a.end());
  double q = 0, bound = 0;
  for (std::size_t k = 1; k < t.size(); ++k) q += 0.5 * (i[k] + i[k - 1]) * (t[k] - t[k - 1]);
  std::size_t at = 0;
  for (std::size_t s = 0; s + 1 < steps.size(); ++s) {
    at += steps[s].samples();
    bound += std::max(std::fabs(i[at - 1]), std::fabs(i[at])) * (t[at] - t[at - 1]);
  }
  q /= 3600.0;  // stored discharge-positive
  bound /= 3600.0;
  EXPECT_LT(bound, 2e-4 * q);
  EXPECT_NEAR(r.q_fresh_ah, q, bound + 1e-12);
  // Against the reference discharge of the same cycle (data.step(3) of the
  // extract, 2.1472 Ah): the pulses stop at the same 3.2 V (docs/nasa.md).
  const krbms::CalibrationResult full = krbms::calibrate_nasa_file(extract_mat());
  EXPECT_NEAR(r.q_fresh_ah / full.q_fresh_ah, 1.0, 0.002);
  EXPECT_NE(r.cell.source.find("complete pulsed-load tests (no reference discharge)"), std::string::npos) << r.cell.source;
  // Only the pulse OCV exists without a reference discharge.
  krbms::CalibrationOptions paper;
  paper.ocv_method = krbms::OcvMethod::kPaper;
  try {
    krbms::calibrate_nasa_file(file("pulse.mat"), paper);
    ADD_FAILURE() << "--ocv-method paper on a pulse-only file must be refused";
  } catch (const krbms::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("needs a reference discharge"), std::string::npos) << e.what();
  }
}

TEST_F(PulseOnlyTest, AnIncompleteTestNeedsTheCapacityGiven) {
  ok("extract pulse.mat --to-step 12 --out part.mat");  // six pulses: does not reach the cut-off
  const Run r = cli("calibrate part.mat --out p.toml");
  EXPECT_EQ(r.code, 3);
  EXPECT_NE(r.err.find("no pulsed-load test runs down to the cut-off"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("--q-ah"), std::string::npos) << r.err;
  const std::string out = ok("calibrate part.mat --out p.toml --q-ah 2.1");
  EXPECT_NE(out.find("Q_fresh      2.1000 Ah (GIVEN by --q-ah"), std::string::npos) << out;
  const krbms::CellParams c = krbms::load_cell_toml(file("p.toml"));
  EXPECT_DOUBLE_EQ(c.q_fresh_ah, 2.1);
  EXPECT_NE(c.source.find("GIVEN (--q-ah)"), std::string::npos) << c.source;
  // --q-ah overrides measured capacities too: the SOH is then relative to it.
  krbms::CalibrationOptions o;
  o.q_ah = 2.0;
  const krbms::CalibrationResult full = krbms::calibrate_nasa_file(extract_mat(), o);
  EXPECT_EQ(full.capacity_from, "--q-ah");
  EXPECT_DOUBLE_EQ(full.q_fresh_ah, 2.0);
  EXPECT_NEAR(full.references[0].soh, full.references[0].capacity_ah / 2.0, 1e-15);
}

TEST_F(PulseOnlyTest, PredictsItsOwnHeldOutPulses) {
  // Fit R0..C2 on the first seven pulses (data.step(2..15)), validate on the
  // last six (16..27, to the cut-off and the rest after it).
  const nlohmann::json all = nlohmann::json::parse(ok("calibrate pulse.mat --out all.toml --json"));
  const nlohmann::json held = nlohmann::json::parse(ok("calibrate pulse.mat --out held.toml --fit-to-step 15 --json"));
  EXPECT_LT(held["dynamic_fit"]["samples"].get<double>(), 0.7 * all["dynamic_fit"]["samples"].get<double>()) << held["dynamic_fit"].dump();
  const nlohmann::json v =
      nlohmann::json::parse(ok("validate pulse.mat --cell-file held.toml --from-step 16 --to-step 27 --json"));
  EXPECT_EQ(v["first_step"], 16);
  EXPECT_EQ(v["rest_step"], 15);
  // Measured 14.8 mV (4.6 mV without the final pulse into the cut-off); the
  // built-in RW9 on the same window: 110 mV.
  EXPECT_LT(v["rmse_mV"].get<double>(), 20.0) << v.dump();
  const nlohmann::json rw9 =
      nlohmann::json::parse(ok("validate pulse.mat --cell RW9 --soh 1 --from-step 16 --to-step 27 --json"));
  EXPECT_GT(rw9["rmse_mV"].get<double>(), 50.0);
  // The pulse-only cell on the extract's default held-out day (random walk,
  // data.step(36..273)): measured 13.3 mV, against 17.7 mV for the cell
  // calibrated from the whole extract (docs/nasa.md).
  const nlohmann::json day = nlohmann::json::parse(ok("validate " + extract_mat() + " --cell-file all.toml --json"));
  EXPECT_EQ(day["first_step"], 36);
  EXPECT_LT(day["rmse_mV"].get<double>(), 15.0) << day.dump();
}

TEST(PulseOnlyTwin, EveryCompletePulseTestIsAnSohPoint) {
  // Three pulsed-load tests of the twin (known truth) at SOH 1.0, 0.95, 0.90,
  // each after its CC-CV charge to full, with every other step left out: the
  // SOH trajectory is the ratio of their charges, and R0 at each first pulse
  // gives the ageing fit.
  std::vector<Step> steps;
  for (double soh : {1.0, 0.95, 0.90}) {
    krbms::TwinProtocol p;
    p.cycle_soh = {soh};
    p.random_walk_steps = 0;
    p.pulsed_load_test = true;
    p.pulse_s = 1200.0;  // 20-min pulses: 6-7 a test, a quicker test
    krbms::generate_twin_steps(p, [&](const Step& s) {
      if (s.comment.rfind("pulsed load", 0) == 0 || s.comment == "rest post pulsed load") steps.push_back(s);
    });
  }
  for (std::size_t k = 0; k < steps.size(); ++k) steps[k].number = k + 1;
  krbms::Calibrator cal({}, "twin_pulses");
  for (const Step& s : steps) cal.add(s);
  const krbms::CalibrationResult r = cal.finish(cal.summary());
  ASSERT_TRUE(r.pulse_only);
  ASSERT_EQ(r.references.size(), 3u);
  // Q_fresh is their mean (A46: as the reference discharges'), so each SOH is
  // its share; the truth is 1 : 0.95 : 0.90 up to the charge the CV cut-off
  // and the 3.2 V knee leave in the cell (-0.2 % on the twin, docs/nasa.md;
  // measured here: Q -0.15 %, the SOH ratios within 1.5e-4, as the
  // systematic part cancels).
  const double mean = (1.0 + 0.95 + 0.90) / 3.0;
  EXPECT_NEAR(r.references[0].soh, 1.0 / mean, 0.001);
  EXPECT_NEAR(r.references[1].soh, 0.95 / mean, 0.001);
  EXPECT_NEAR(r.references[2].soh, 0.90 / mean, 0.001);
  EXPECT_NEAR(r.q_fresh_ah, mean * krbms::twin_test_cell().q_fresh_ah, 0.003 * r.q_fresh_ah);
  EXPECT_TRUE(r.ageing.fitted);
  EXPECT_EQ(r.ageing.points, 3u);
  EXPECT_GT(r.ageing.slope_ohm, 0.0);  // the twin's R0 grows as the SOH falls (A2)
}

}  // namespace
