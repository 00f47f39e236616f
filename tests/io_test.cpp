// Tests of the TOML cell / scenario files, the cell and scenario validation
// and the atomic file writer.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "krbms/sim/error.hpp"
#include "krbms/base/constants.hpp"
#include "krbms/sim/scenario.hpp"
#include "krbms/io/atomic_file.hpp"
#include "krbms/io/gnuplot.hpp"
#include "krbms/io/toml_io.hpp"
#include "krbms/sim/builtin_cells.hpp"
#include "krbms/sim/cell.hpp"
#include "test_support.hpp"
#include "text_files.hpp"

namespace {

namespace fs = std::filesystem;
using krbms::CellParams;
using krbms::InputError;
using krbms::Scenario;
using krbms::UsageError;

using krbms::kNaN;
using krbms::kInf;

/// Runs `f`, expects an InputError and returns its message ("" after a failure).
std::string input_error(const std::function<void()>& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  } catch (const std::exception& e) {
    ADD_FAILURE() << "expected krbms::InputError, got another exception: " << e.what();
    return {};
  }
  ADD_FAILURE() << "expected krbms::InputError, nothing was thrown";
  return {};
}

using krbms::test::contains;


/// A unique, empty folder, removed at the end of the test.
class TempDir {
 public:
  TempDir() {
    std::string tmpl = ::testing::TempDir();
    if (tmpl.empty() || tmpl.back() != '/') tmpl += '/';
    tmpl += "krbms_io_test_XXXXXX";
    std::vector<char> buf(tmpl.begin(), tmpl.end());
    buf.push_back('\0');
    if (::mkdtemp(buf.data()) == nullptr) throw std::runtime_error("mkdtemp failed for " + tmpl);
    path_ = buf.data();
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const fs::path& path() const { return path_; }
  std::string file(const std::string& name) const { return (path_ / name).string(); }
  std::vector<std::string> entries() const {
    std::vector<std::string> out;
    for (const auto& e : fs::directory_iterator(path_)) out.push_back(e.path().filename().string());
    return out;
  }

 private:
  fs::path path_;
};

using krbms::test::slurp;
using krbms::test::spit;
using krbms::test::expect_same_cell;

void expect_same_scenario(const Scenario& a, const Scenario& b) {
  EXPECT_EQ(a.id, b.id);
  EXPECT_EQ(a.name, b.name);
  EXPECT_EQ(a.t_amb_c, b.t_amb_c);
  EXPECT_EQ(a.soh, b.soh);
  EXPECT_EQ(a.mismatch, b.mismatch);
  EXPECT_EQ(a.c_rate, b.c_rate);
  EXPECT_EQ(a.soc0, b.soc0);
  EXPECT_EQ(a.horizon_s, b.horizon_s);
  EXPECT_EQ(a.dt_s, b.dt_s);
  EXPECT_EQ(a.noise_scale, b.noise_scale);
  EXPECT_EQ(a.r0_drift_frac, b.r0_drift_frac);
  EXPECT_EQ(a.belief, b.belief);
  EXPECT_EQ(a.c_rate_on_fresh_capacity, b.c_rate_on_fresh_capacity);
}

// ---------------------------------------------------------------------------
// A small valid cell file; tests replace single lines, so line numbers are known.
// ---------------------------------------------------------------------------
std::vector<std::string> cell_lines() {
  return {
      "name = \"tiny\"",                 // line 1
      "q_fresh_ah = 2.0",                // line 2
      "r0_ohm = 0.03",                   // line 3
      "r1_ohm = 0.02",                   // line 4
      "c1_farad = 1000.0",               // line 5
      "r2_ohm = 0.05",                   // line 6
      "c2_farad = 5000.0",               // line 7
      "",                                // line 8
      "[ocv]",                           // line 9
      "soc = [0.0, 0.5, 1.0]",           // line 10
      "v_volt = [3.0, 3.7, 4.2]",        // line 11
  };
}

std::string join(const std::vector<std::string>& lines) {
  std::string s;
  for (const auto& l : lines) s += l + "\n";
  return s;
}

/// The cell file with line `line` (1-based) replaced.
std::string cell_with(int line, const std::string& text) {
  auto l = cell_lines();
  l.at(static_cast<size_t>(line - 1)) = text;
  return join(l);
}

// ===========================================================================
// Round trip
// ===========================================================================

TEST(IoCellToml, BuiltinRw9RoundTripsExactly) {
  const CellParams rw9 = krbms::builtin_cell("RW9");
  ASSERT_EQ(rw9.name, "RW9");
  ASSERT_GE(rw9.ocv.soc.size(), 2u);
  const CellParams back = krbms::parse_cell_toml(krbms::cell_to_toml(rw9), "rw9.toml");
  expect_same_cell(back, rw9);
}

TEST(IoCellToml, EveryBuiltinRoundTripsAndTheTextIsAFixedPoint) {
  for (const auto& name : krbms::builtin_cell_names()) {
    SCOPED_TRACE(name);
    const CellParams c = krbms::builtin_cell(name);
    const std::string text = krbms::cell_to_toml(c);
    const CellParams back = krbms::parse_cell_toml(text, name + ".toml");
    expect_same_cell(back, c);
    EXPECT_EQ(krbms::cell_to_toml(back), text);
  }
}

TEST(IoCellToml, AwkwardValuesAndStringsRoundTripExactly) {
  CellParams c = krbms::builtin_cell("RW13");
  c.name = "my \"odd\" cell \\ #1 [x] = y";
  c.source = "path\\to\\file \"quoted\" # not a comment";
  c.q_fresh_ah = 1.0 / 3.0;
  // Awkward but physical (the ranges of issue 19, schema.hpp).
  c.r0_ohm = 1.0000000000000001e-05;  // the smallest R0, far below any printed fixed-point precision
  c.r1_ohm = 0.1;                // not representable exactly in binary
  c.c1_farad = 99999999.999999985;  // just below the largest C, 1e8
  c.r2_ohm = 3.0;                // integral value: must still read back as a float
  c.c2_farad = 12345678.901234567;
  c.ea_j_per_mol = 0.0;          // allowed (>= 0)
  c.soh_min = 0.1;               // the lowest SOH
  c.soh_max = 1.2;
  c.ocv.soc = {0.0, 1e-17, 0.1, 2.0 / 3.0, 1.0};
  c.ocv.v_volt = {1.0, 2.9999999999999996, 3.0, 3.0000000000000004, 5.0};
  ASSERT_NO_THROW(krbms::validate(c));
  const CellParams back = krbms::parse_cell_toml(krbms::cell_to_toml(c), "odd.toml");
  expect_same_cell(back, c);
}

TEST(IoCellToml, LoadFromFileRoundTripsAndUsesThePathInMessages) {
  TempDir dir;
  const std::string path = dir.file("rw3.toml");
  const CellParams rw3 = krbms::builtin_cell("RW3");
  krbms::write_file_atomic(path, krbms::cell_to_toml(rw3));
  expect_same_cell(krbms::load_cell_toml(path), rw3);

  const std::string bad = dir.file("bad_r1.toml");
  spit(bad, cell_with(4, "r1_ohm = -0.5"));
  const std::string msg = input_error([&] { krbms::load_cell_toml(bad); });
  EXPECT_CONTAINS(msg, bad + ":4");
  EXPECT_CONTAINS(msg, "r1_ohm");
}

TEST(IoCellToml, MinimalFileGetsDefaultsForOptionalFields) {
  const CellParams c = krbms::parse_cell_toml(join(cell_lines()), "tiny.toml");
  const CellParams defaults;
  EXPECT_EQ(c.name, "tiny");
  EXPECT_EQ(c.q_fresh_ah, 2.0);
  EXPECT_EQ(c.r0_ohm, 0.03);
  EXPECT_EQ(c.r1_ohm, 0.02);
  EXPECT_EQ(c.c1_farad, 1000.0);
  EXPECT_EQ(c.r2_ohm, 0.05);
  EXPECT_EQ(c.c2_farad, 5000.0);
  EXPECT_EQ(c.mass_kg, defaults.mass_kg);
  EXPECT_EQ(c.cp_j_per_kg_k, defaults.cp_j_per_kg_k);
  EXPECT_EQ(c.ha_w_per_k, defaults.ha_w_per_k);
  EXPECT_EQ(c.ea_j_per_mol, defaults.ea_j_per_mol);
  EXPECT_EQ(c.t_ref_k, defaults.t_ref_k);
  EXPECT_EQ(c.r0_growth_at_soh80, defaults.r0_growth_at_soh80);
  EXPECT_EQ(c.rrc_growth_at_soh80, defaults.rrc_growth_at_soh80);
  EXPECT_EQ(c.soh_min, defaults.soh_min);
  EXPECT_EQ(c.soh_max, defaults.soh_max);
  EXPECT_EQ(c.ocv.soc, (std::vector<double>{0.0, 0.5, 1.0}));
  EXPECT_EQ(c.ocv.v_volt, (std::vector<double>{3.0, 3.7, 4.2}));
}

TEST(IoCellToml, IntegersAreAcceptedAsNumbersAndNameDefaults) {
  auto lines = cell_lines();
  lines[0] = "# no name";
  lines[1] = "q_fresh_ah = 2";
  lines[4] = "c1_farad = 1000";
  lines[9] = "soc = [0, 0.5, 1]";
  const CellParams c = krbms::parse_cell_toml(join(lines), "int.toml");
  EXPECT_EQ(c.q_fresh_ah, 2.0);
  EXPECT_EQ(c.c1_farad, 1000.0);
  EXPECT_EQ(c.ocv.soc, (std::vector<double>{0.0, 0.5, 1.0}));
  EXPECT_EQ(c.name, "custom");
}

// ===========================================================================
// validate(CellParams)
// ===========================================================================

struct CellCase {
  const char* label;
  const char* field;  ///< what the message must name
  std::function<void(CellParams&)> mutate;
};

TEST(IoCellValidate, BuiltinCellsAreValid) {
  for (const auto& name : krbms::builtin_cell_names()) EXPECT_NO_THROW(krbms::validate(krbms::builtin_cell(name))) << name;
}

TEST(IoCellValidate, ImpossibleScalarParametersAreRejectedNamingTheField) {
  const std::vector<CellCase> cases = {
      {"r0 zero", "r0_ohm", [](CellParams& c) { c.r0_ohm = 0.0; }},
      {"r0 negative", "r0_ohm", [](CellParams& c) { c.r0_ohm = -0.01; }},
      {"r1 zero", "r1_ohm", [](CellParams& c) { c.r1_ohm = 0.0; }},
      {"r1 negative", "r1_ohm", [](CellParams& c) { c.r1_ohm = -1e-6; }},
      {"r2 zero", "r2_ohm", [](CellParams& c) { c.r2_ohm = 0.0; }},
      {"r2 negative", "r2_ohm", [](CellParams& c) { c.r2_ohm = -3.0; }},
      {"c1 zero", "c1_farad", [](CellParams& c) { c.c1_farad = 0.0; }},
      {"c1 negative", "c1_farad", [](CellParams& c) { c.c1_farad = -100.0; }},
      {"c2 zero", "c2_farad", [](CellParams& c) { c.c2_farad = 0.0; }},
      {"c2 negative", "c2_farad", [](CellParams& c) { c.c2_farad = -1.0; }},
      {"q zero", "q_fresh_ah", [](CellParams& c) { c.q_fresh_ah = 0.0; }},
      {"q negative", "q_fresh_ah", [](CellParams& c) { c.q_fresh_ah = -2.0; }},
      {"mass zero", "mass_kg", [](CellParams& c) { c.mass_kg = 0.0; }},
      {"cp negative", "cp_j_per_kg_k", [](CellParams& c) { c.cp_j_per_kg_k = -1.0; }},
      {"hA zero", "ha_w_per_k", [](CellParams& c) { c.ha_w_per_k = 0.0; }},
      {"r0 +inf", "r0_ohm", [](CellParams& c) { c.r0_ohm = kInf; }},
      {"c2 -inf", "c2_farad", [](CellParams& c) { c.c2_farad = -kInf; }},
      {"soh_min zero", "soh_min", [](CellParams& c) { c.soh_min = 0.0; }},
      {"soh_min negative", "soh_min", [](CellParams& c) { c.soh_min = -0.1; }},
      {"soh_max above 1.2", "soh_max", [](CellParams& c) { c.soh_max = 1.2000001; }},
      {"soh_max zero", "soh_max", [](CellParams& c) { c.soh_max = 0.0; }},
      {"soh_min above 1.2", "soh_min", [](CellParams& c) { c.soh_min = 1.3; c.soh_max = 1.2; }},
  };
  for (const auto& k : cases) {
    SCOPED_TRACE(k.label);
    CellParams c = krbms::builtin_cell("RW9");
    k.mutate(c);
    const std::string msg = input_error([&] { krbms::validate(c, "here"); });
    // Documented format "<where>: <field> = <value>: <problem>".
    EXPECT_EQ(msg.rfind(std::string("here: ") + k.field + " = ", 0), 0u) << msg;
  }
}

TEST(IoCellValidate, NaNInAnyNumericFieldIsRejectedNamingIt) {
  const std::vector<CellCase> cases = {
      {"", "q_fresh_ah", [](CellParams& c) { c.q_fresh_ah = kNaN; }},
      {"", "r0_ohm", [](CellParams& c) { c.r0_ohm = kNaN; }},
      {"", "r1_ohm", [](CellParams& c) { c.r1_ohm = kNaN; }},
      {"", "c1_farad", [](CellParams& c) { c.c1_farad = kNaN; }},
      {"", "r2_ohm", [](CellParams& c) { c.r2_ohm = kNaN; }},
      {"", "c2_farad", [](CellParams& c) { c.c2_farad = kNaN; }},
      {"", "mass_kg", [](CellParams& c) { c.mass_kg = kNaN; }},
      {"", "cp_j_per_kg_k", [](CellParams& c) { c.cp_j_per_kg_k = kNaN; }},
      {"", "ha_w_per_k", [](CellParams& c) { c.ha_w_per_k = kNaN; }},
      {"", "ea_j_per_mol", [](CellParams& c) { c.ea_j_per_mol = kNaN; }},
      {"", "t_ref_k", [](CellParams& c) { c.t_ref_k = kNaN; }},
      {"", "r0_growth_at_soh80", [](CellParams& c) { c.r0_growth_at_soh80 = kNaN; }},
      {"", "rrc_growth_at_soh80", [](CellParams& c) { c.rrc_growth_at_soh80 = kNaN; }},
      {"", "soh_min", [](CellParams& c) { c.soh_min = kNaN; }},
      {"", "soh_max", [](CellParams& c) { c.soh_max = kNaN; }},
      {"", "ocv.soc[7]", [](CellParams& c) { c.ocv.soc[7] = kNaN; }},
      {"", "ocv.v_volt[3]", [](CellParams& c) { c.ocv.v_volt[3] = kNaN; }},
  };
  for (const auto& k : cases) {
    SCOPED_TRACE(k.field);
    CellParams c = krbms::builtin_cell("RW20");
    ASSERT_GT(c.ocv.soc.size(), 8u);
    k.mutate(c);
    const std::string msg = input_error([&] { krbms::validate(c, "cellX"); });
    EXPECT_EQ(msg.rfind(std::string("cellX: ") + k.field + " = ", 0), 0u) << msg;
    EXPECT_CONTAINS(msg, "NaN");
  }
}

TEST(IoCellValidate, SohRangeBoundariesAreInclusiveAtTheTop) {
  CellParams c = krbms::builtin_cell("RW9");
  c.soh_min = 0.1;  // the physical range's ends (issue 19)
  c.soh_max = 1.2;
  EXPECT_NO_THROW(krbms::validate(c));
  c.soh_min = 0.09999999999999999;
  EXPECT_CONTAINS(input_error([&] { krbms::validate(c); }), "soh_min");
  c.soh_min = 1.1;
  c.soh_max = 1.0;  // min > max
  const std::string msg = input_error([&] { krbms::validate(c); });
  EXPECT_CONTAINS(msg, "soh_min");
}

TEST(IoCellValidate, NonMonotonicOcvTableIsRejected) {
  CellParams c = krbms::builtin_cell("RW9");
  c.ocv.v_volt[5] = c.ocv.v_volt[4];  // flat: not strictly increasing
  std::string msg = input_error([&] { krbms::validate(c); });
  EXPECT_CONTAINS(msg, "ocv.v_volt[5]");

  c = krbms::builtin_cell("RW9");
  c.ocv.v_volt[10] = c.ocv.v_volt[9] - 0.01;  // decreasing
  msg = input_error([&] { krbms::validate(c); });
  EXPECT_CONTAINS(msg, "ocv.v_volt[10]");
  EXPECT_FALSE(contains(msg, "ocv.soc")) << msg;
}

TEST(IoCellValidate, NonMonotonicSocGridIsRejected) {
  CellParams c = krbms::builtin_cell("RW9");
  c.ocv.soc[6] = c.ocv.soc[5];  // repeated SOC point
  std::string msg = input_error([&] { krbms::validate(c); });
  EXPECT_CONTAINS(msg, "ocv.soc[6]");

  c = krbms::builtin_cell("RW9");
  std::swap(c.ocv.soc[2], c.ocv.soc[3]);
  msg = input_error([&] { krbms::validate(c); });
  EXPECT_CONTAINS(msg, "ocv.soc[3]");
  EXPECT_FALSE(contains(msg, "ocv.v_volt")) << msg;

  c = krbms::builtin_cell("RW9");
  c.ocv.soc.back() = 1.01;  // outside [0, 1]
  msg = input_error([&] { krbms::validate(c); });
  EXPECT_CONTAINS(msg, "ocv.soc[");
}

TEST(IoCellValidate, OcvLengthMismatchAndTooShortTablesAreRejected) {
  CellParams c = krbms::builtin_cell("RW9");
  c.ocv.v_volt.pop_back();
  std::string msg = input_error([&] { krbms::validate(c); });
  EXPECT_CONTAINS(msg, "ocv.soc");
  EXPECT_CONTAINS(msg, "ocv.v_volt");
  EXPECT_CONTAINS(msg, std::to_string(c.ocv.soc.size()));
  EXPECT_CONTAINS(msg, std::to_string(c.ocv.v_volt.size()));

  c.ocv.soc = {0.5};
  c.ocv.v_volt = {3.7};
  msg = input_error([&] { krbms::validate(c); });
  EXPECT_CONTAINS(msg, "ocv");

  c.ocv.soc.clear();
  c.ocv.v_volt.clear();
  msg = input_error([&] { krbms::validate(c); });
  EXPECT_CONTAINS(msg, "ocv");
}

// ===========================================================================
// validate(Scenario)
// ===========================================================================

TEST(IoScenarioValidate, BuiltinScenariosAreValid) {
  ASSERT_EQ(krbms::builtin_scenarios().size(), 3u);
  for (const auto& s : krbms::builtin_scenarios()) EXPECT_NO_THROW(krbms::validate(s)) << s.id;
}

TEST(IoScenarioValidate, SohOutsideZeroToOnePointTwoIsRejected) {
  for (double soh : {0.0, -0.2, 1.2000001, 1.5, kNaN, kInf}) {
    SCOPED_TRACE(soh);
    Scenario s = krbms::builtin_scenario("S5");
    s.soh = soh;
    const std::string msg = input_error([&] { krbms::validate(s, "scen"); });
    EXPECT_EQ(msg.rfind("scen: soh = ", 0), 0u) << msg;
  }
  for (double soh : {1e-6, 0.5, 1.0, 1.2}) {
    Scenario s = krbms::builtin_scenario("S5");
    s.soh = soh;
    EXPECT_NO_THROW(krbms::validate(s)) << soh;
  }
}

TEST(IoScenarioValidate, NonPositiveTimeStepIsRejected) {
  for (double dt : {0.0, -1.0, kNaN}) {
    SCOPED_TRACE(dt);
    Scenario s = krbms::builtin_scenario("S1");
    s.dt_s = dt;
    const std::string msg = input_error([&] { krbms::validate(s, "scen"); });
    EXPECT_EQ(msg.rfind("scen: dt_s = ", 0), 0u) << msg;
  }
  Scenario s = krbms::builtin_scenario("S1");
  s.dt_s = 0.5;
  EXPECT_NO_THROW(krbms::validate(s));
}

TEST(IoScenarioValidate, MismatchOfOneOrMoreIsRejected) {
  for (double m : {1.0, 1.0000001, 1.5, 100.0, kNaN}) {
    SCOPED_TRACE(m);
    Scenario s = krbms::builtin_scenario("S3");
    s.mismatch = m;
    const std::string msg = input_error([&] { krbms::validate(s, "scen"); });
    EXPECT_EQ(msg.rfind("scen: mismatch = ", 0), 0u) << msg;
  }
  for (double m : {0.0, 0.5, 0.99, -0.5}) {
    Scenario s = krbms::builtin_scenario("S3");
    s.mismatch = m;
    EXPECT_NO_THROW(krbms::validate(s)) << m;
  }
}

// ===========================================================================
// Malformed cell files
// ===========================================================================

TEST(IoCellToml, SyntaxErrorNamesFileAndLine) {
  const std::string msg =
      input_error([&] { krbms::parse_cell_toml(cell_with(6, "r2_ohm = = 0.05"), "broken.toml"); });
  EXPECT_CONTAINS(msg, "broken.toml");
  EXPECT_CONTAINS(msg, "syntax");
  EXPECT_CONTAINS(msg, "broken.toml:6");
}

TEST(IoCellToml, UnterminatedStringIsASyntaxError) {
  const std::string msg = input_error([&] { krbms::parse_cell_toml(cell_with(1, "name = \"tiny"), "str.toml"); });
  EXPECT_CONTAINS(msg, "str.toml:1");
  EXPECT_CONTAINS(msg, "syntax");
}

TEST(IoCellToml, MissingRequiredKeyIsNamed) {
  const std::vector<std::pair<int, std::string>> required = {
      {2, "q_fresh_ah"}, {3, "r0_ohm"}, {4, "r1_ohm"}, {5, "c1_farad"}, {6, "r2_ohm"}, {7, "c2_farad"}};
  for (const auto& [line, key] : required) {
    SCOPED_TRACE(key);
    const std::string msg = input_error([&] { krbms::parse_cell_toml(cell_with(line, "# removed"), "missing.toml"); });
    EXPECT_CONTAINS(msg, "missing.toml");
    EXPECT_CONTAINS(msg, "'" + key + "'");
    EXPECT_CONTAINS(msg, "missing");
  }
}

TEST(IoCellToml, MissingOcvTableOrArrayIsRejected) {
  auto lines = cell_lines();
  lines.resize(8);  // drop [ocv], soc, v_volt
  std::string msg = input_error([&] { krbms::parse_cell_toml(join(lines), "noocv.toml"); });
  EXPECT_CONTAINS(msg, "noocv.toml");
  EXPECT_CONTAINS(msg, "ocv");

  msg = input_error([&] { krbms::parse_cell_toml(cell_with(11, "# no v_volt"), "nov.toml"); });
  EXPECT_CONTAINS(msg, "nov.toml:9");  // the [ocv] table's line
  EXPECT_CONTAINS(msg, "ocv.v_volt");

  msg = input_error([&] { krbms::parse_cell_toml(cell_with(10, "# no soc"), "nosoc.toml"); });
  EXPECT_CONTAINS(msg, "nosoc.toml:9");
  EXPECT_CONTAINS(msg, "ocv.soc");
}

TEST(IoCellToml, UnknownOrMisspeltKeyIsRejectedWithItsLine) {
  auto lines = cell_lines();
  lines[7] = "mass_kgs = 0.045";  // line 8: misspelt optional key
  std::string msg = input_error([&] { krbms::parse_cell_toml(join(lines), "typo.toml"); });
  EXPECT_CONTAINS(msg, "typo.toml:8");
  EXPECT_CONTAINS(msg, "mass_kgs");

  // A misspelt key inside [ocv].
  lines = cell_lines();
  lines.push_back("v_vlot = [1.0, 2.0]");  // line 12
  msg = input_error([&] { krbms::parse_cell_toml(join(lines), "typo2.toml"); });
  EXPECT_CONTAINS(msg, "typo2.toml:12");
  EXPECT_CONTAINS(msg, "v_vlot");

  // An unknown table.
  lines = cell_lines();
  lines.push_back("[thermal]");  // line 12
  lines.push_back("mass_kg = 0.05");
  msg = input_error([&] { krbms::parse_cell_toml(join(lines), "typo3.toml"); });
  EXPECT_CONTAINS(msg, "typo3.toml:12");
  EXPECT_CONTAINS(msg, "thermal");
}

TEST(IoCellToml, StringWhereANumberIsNeededNamesLineAndKey) {
  std::string msg = input_error([&] { krbms::parse_cell_toml(cell_with(4, "r1_ohm = \"0.02\""), "file.toml"); });
  EXPECT_CONTAINS(msg, "file.toml:4");
  EXPECT_CONTAINS(msg, "r1_ohm");
  EXPECT_CONTAINS(msg, "number");

  msg = input_error([&] { krbms::parse_cell_toml(cell_with(7, "c2_farad = true"), "file.toml"); });
  EXPECT_CONTAINS(msg, "file.toml:7");
  EXPECT_CONTAINS(msg, "c2_farad");

  // An element of an OCV array.
  msg = input_error([&] { krbms::parse_cell_toml(cell_with(11, "v_volt = [3.0, \"x\", 4.2]"), "file.toml"); });
  EXPECT_CONTAINS(msg, "file.toml:11");
  EXPECT_CONTAINS(msg, "ocv.v_volt[1]");

  // A number where an array is needed.
  msg = input_error([&] { krbms::parse_cell_toml(cell_with(10, "soc = 0.5"), "file.toml"); });
  EXPECT_CONTAINS(msg, "file.toml:10");
  EXPECT_CONTAINS(msg, "ocv.soc");

  // A number where a string is needed.
  msg = input_error([&] { krbms::parse_cell_toml(cell_with(1, "name = 7"), "file.toml"); });
  EXPECT_CONTAINS(msg, "file.toml:1");
  EXPECT_CONTAINS(msg, "name");
}

TEST(IoCellToml, ImpossibleValueInTheFileNamesItsLine) {
  const std::vector<std::pair<int, std::string>> cases = {
      {2, "q_fresh_ah = -2.0"}, {3, "r0_ohm = -0.03"}, {4, "r1_ohm = 0.0"},
      {5, "c1_farad = -1000.0"}, {6, "r2_ohm = -1"},   {7, "c2_farad = 0"}};
  for (const auto& [line, text] : cases) {
    SCOPED_TRACE(text);
    const std::string key = text.substr(0, text.find(' '));
    const std::string msg = input_error([&] { krbms::parse_cell_toml(cell_with(line, text), "neg.toml"); });
    EXPECT_CONTAINS(msg, "neg.toml:" + std::to_string(line) + ":");
    EXPECT_CONTAINS(msg, key);
  }
  // An optional key placed after the required ones.
  auto lines = cell_lines();
  lines[7] = "soh_max = 1.5";  // line 8
  const std::string msg = input_error([&] { krbms::parse_cell_toml(join(lines), "neg.toml"); });
  EXPECT_CONTAINS(msg, "neg.toml:8:");
  EXPECT_CONTAINS(msg, "soh_max");
}

TEST(IoCellToml, BadOcvArraysInTheFileNameTheirLine) {
  std::string msg = input_error([&] { krbms::parse_cell_toml(cell_with(11, "v_volt = [3.0, 4.2, 3.7]"), "o.toml"); });
  EXPECT_CONTAINS(msg, "o.toml:11:");
  EXPECT_CONTAINS(msg, "ocv.v_volt[2]");

  msg = input_error([&] { krbms::parse_cell_toml(cell_with(10, "soc = [0.0, 0.6, 0.5]"), "o.toml"); });
  EXPECT_CONTAINS(msg, "o.toml:10:");
  EXPECT_CONTAINS(msg, "ocv.soc[2]");

  msg = input_error([&] { krbms::parse_cell_toml(cell_with(11, "v_volt = [3.0, 3.7]"), "o.toml"); });
  EXPECT_CONTAINS(msg, "o.toml:");
  EXPECT_CONTAINS(msg, "ocv.soc");
  EXPECT_CONTAINS(msg, "ocv.v_volt");
}

TEST(IoCellToml, NanAndInfValuesAreRejected) {
  const std::vector<std::pair<int, std::string>> cases = {
      {3, "r0_ohm = nan"}, {3, "r0_ohm = +nan"}, {7, "c2_farad = inf"},
      {5, "c1_farad = -inf"}, {2, "q_fresh_ah = +inf"}};
  for (const auto& [line, text] : cases) {
    SCOPED_TRACE(text);
    const std::string key = text.substr(0, text.find(' '));
    const std::string msg = input_error([&] { krbms::parse_cell_toml(cell_with(line, text), "nan.toml"); });
    EXPECT_CONTAINS(msg, "nan.toml:" + std::to_string(line) + ":");
    EXPECT_CONTAINS(msg, key);
  }
  const std::string msg =
      input_error([&] { krbms::parse_cell_toml(cell_with(11, "v_volt = [3.0, nan, 4.2]"), "nan.toml"); });
  EXPECT_CONTAINS(msg, "nan.toml:11:");
  EXPECT_CONTAINS(msg, "ocv.v_volt[1]");
}

TEST(IoCellToml, LoadingANonexistentPathNamesIt) {
  TempDir dir;
  const std::string path = dir.file("does_not_exist.toml");
  std::string msg = input_error([&] { krbms::load_cell_toml(path); });
  EXPECT_CONTAINS(msg, path);
  msg = input_error([&] { krbms::load_scenario_toml(path); });
  EXPECT_CONTAINS(msg, path);
  msg = input_error([&] { krbms::read_text_file(path); });
  EXPECT_CONTAINS(msg, path);
}

// ===========================================================================
// Scenario files
// ===========================================================================

TEST(IoScenarioToml, BasePlusOverrideChangesOnlyThatField) {
  const Scenario s5 = krbms::builtin_scenario("S5");
  ASSERT_NE(s5.mismatch, 0.5);
  Scenario expected = s5;
  expected.mismatch = 0.5;
  expect_same_scenario(krbms::parse_scenario_toml("base = \"S5\"\nmismatch = 0.5\n", "sc.toml"), expected);

  // Every built-in base alone reproduces the built-in.
  for (const auto& b : krbms::builtin_scenarios())
    expect_same_scenario(krbms::parse_scenario_toml("base = \"" + b.id + "\"\n", "b.toml"), b);

  // Several overrides, including the string-valued ones.
  expected = s5;
  expected.id = "S5x";
  expected.t_amb_c = -5.0;
  expected.horizon_s = 600.0;
  expected.belief = krbms::BeliefReference::kTrueCondition;
  expected.c_rate_on_fresh_capacity = false;
  expect_same_scenario(krbms::parse_scenario_toml("base = \"S5\"\nid = \"S5x\"\nt_amb_c = -5\nhorizon_s = 600.0\n"
                                                  "belief = \"true_condition\"\nc_rate_base = \"aged\"\n",
                                                  "sc.toml"),
                       expected);
}

TEST(IoScenarioToml, NoBaseStartsFromDefaults) {
  Scenario expected;
  expected.id = "custom";
  expected.soh = 0.9;
  expect_same_scenario(krbms::parse_scenario_toml("soh = 0.9\n", "d.toml"), expected);
}

TEST(IoScenarioToml, UnknownBaseIsABadFileNamingFileAndLine) {
  // A bad value in a file (exit 3) with its file and line, not a usage error (issue 19).
  const std::string msg = input_error([] { krbms::parse_scenario_toml("id = \"x\"\nbase = \"S9\"\n", "sc.toml"); });
  EXPECT_CONTAINS(msg, "sc.toml:2: base: unknown scenario 'S9'");
}

TEST(IoScenarioToml, InvalidBeliefIsRejectedNamingTheKey) {
  const std::string msg =
      input_error([&] { krbms::parse_scenario_toml("base = \"S1\"\nbelief = \"fresh\"\n", "belief.toml"); });
  EXPECT_CONTAINS(msg, "belief.toml:2");
  EXPECT_CONTAINS(msg, "belief");
  EXPECT_CONTAINS(msg, "fresh");
}

TEST(IoScenarioToml, InvalidValuesAndKeysNameTheirLine) {
  std::string msg = input_error([&] { krbms::parse_scenario_toml("base = \"S5\"\n\nsoh = 1.5\n", "v.toml"); });
  EXPECT_CONTAINS(msg, "v.toml:3");
  EXPECT_CONTAINS(msg, "soh");

  msg = input_error([&] { krbms::parse_scenario_toml("dt_s = 0\n", "v.toml"); });
  EXPECT_CONTAINS(msg, "v.toml:1");
  EXPECT_CONTAINS(msg, "dt_s");

  msg = input_error([&] { krbms::parse_scenario_toml("base = \"S1\"\nmismatch = 1.0\n", "v.toml"); });
  EXPECT_CONTAINS(msg, "v.toml:2");
  EXPECT_CONTAINS(msg, "mismatch");

  msg = input_error([&] { krbms::parse_scenario_toml("base = \"S1\"\nsoh_true = 0.9\n", "v.toml"); });
  EXPECT_CONTAINS(msg, "v.toml:2");
  EXPECT_CONTAINS(msg, "soh_true");

  msg = input_error([&] { krbms::parse_scenario_toml("c_rate = \"1C\"\n", "v.toml"); });
  EXPECT_CONTAINS(msg, "v.toml:1");
  EXPECT_CONTAINS(msg, "c_rate");

  msg = input_error([&] { krbms::parse_scenario_toml("soc0 = 0.2\nsoc0 = 0.3\n", "v.toml"); });
  EXPECT_CONTAINS(msg, "v.toml");
  EXPECT_CONTAINS(msg, "syntax");
}

TEST(IoScenarioToml, LoadFromFile) {
  TempDir dir;
  const std::string path = dir.file("scen.toml");
  spit(path, "base = \"S3\"\nnoise_scale = 4.0\n");
  Scenario expected = krbms::builtin_scenario("S3");
  expected.noise_scale = 4.0;
  expect_same_scenario(krbms::load_scenario_toml(path), expected);
}

// ===========================================================================
// write_file_atomic
// ===========================================================================

bool has_tmp_file(const TempDir& dir) {
  for (const auto& e : dir.entries())
    if (contains(e, ".tmp.")) return true;
  return false;
}

TEST(IoAtomicFile, WritesContentExactlyAndLeavesNoTemporaryFile) {
  TempDir dir;
  const std::string path = dir.file("out.csv");
  std::string content = "a,b\n1,2\r\n";
  content.push_back('\0');
  content += "\xff\xfe tail without newline";
  krbms::write_file_atomic(path, content);
  EXPECT_EQ(slurp(path), content);
  EXPECT_EQ(dir.entries(), std::vector<std::string>{"out.csv"});
  EXPECT_FALSE(has_tmp_file(dir));
}

TEST(IoAtomicFile, ReplacesAnExistingLongerFileCompletely) {
  TempDir dir;
  const std::string path = dir.file("out.txt");
  spit(path, std::string(10000, 'x'));
  krbms::write_file_atomic(path, "short\n");
  EXPECT_EQ(slurp(path), "short\n");
  krbms::write_file_atomic(path, "");
  EXPECT_EQ(slurp(path), "");
  EXPECT_TRUE(fs::exists(path));
  EXPECT_EQ(dir.entries(), std::vector<std::string>{"out.txt"});
}

TEST(IoAtomicFile, WritesLargeContent) {
  TempDir dir;
  const std::string path = dir.file("big.bin");
  std::string content(8u << 20, '\0');
  for (size_t k = 0; k < content.size(); ++k) content[k] = static_cast<char>((k * 2654435761u) >> 13);
  krbms::write_file_atomic(path, content);
  EXPECT_EQ(fs::file_size(path), content.size());
  EXPECT_TRUE(slurp(path) == content);
  EXPECT_FALSE(has_tmp_file(dir));
}

TEST(IoAtomicFile, MissingFolderThrowsNamingThePath) {
  TempDir dir;
  const std::string path = (dir.path() / "no_such_folder" / "out.csv").string();
  const std::string msg = input_error([&] { krbms::write_file_atomic(path, "x"); });
  EXPECT_CONTAINS(msg, path);
  EXPECT_FALSE(fs::exists(path));
  EXPECT_TRUE(dir.entries().empty());
}

TEST(IoAtomicFile, FailedRenameThrowsAndCleansUpTheTemporaryFile) {
  TempDir dir;
  const std::string target = dir.file("a_folder");
  fs::create_directory(target);
  fs::create_directory(target + "/inner");  // a non-empty folder cannot be replaced by a file
  const std::string msg = input_error([&] { krbms::write_file_atomic(target, "data"); });
  EXPECT_CONTAINS(msg, target);
  EXPECT_TRUE(fs::is_directory(target));
  EXPECT_FALSE(has_tmp_file(dir)) << "a temporary file was left behind";
}

}  // namespace

// ===========================================================================
// run_gnuplot: figures are drawn to temporaries and moved into place only on
// success.

namespace {

std::string gp_quote(const std::string& s) { return "'" + s + "'"; }

}  // namespace

TEST(IoGnuplot, DrawsEveryOutputAndKeepsTheScriptWithTheFinalNames) {
  if (std::system("command -v gnuplot >/dev/null 2>&1") != 0) GTEST_SKIP() << "gnuplot not installed";
  TempDir dir;
  const std::string png = dir.file("f.png"), svg = dir.file("f.svg");
  krbms::run_gnuplot(dir.file("f.gp"), {png, svg}, [](const std::vector<std::string>& out) {
    return "set terminal pngcairo size 200,100\nset output " + gp_quote(out[0]) + "\nplot x\nunset output\n" +
           "set terminal svg size 200,100\nset output " + gp_quote(out[1]) + "\nplot x\nunset output\n";
  });
  EXPECT_EQ(slurp(png).substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8));
  EXPECT_CONTAINS(slurp(svg), "<svg");
  const std::string gp = slurp(dir.file("f.gp"));
  EXPECT_CONTAINS(gp, gp_quote(png));
  EXPECT_FALSE(contains(gp, ".tmp"));
  std::vector<std::string> names = dir.entries();
  std::sort(names.begin(), names.end());
  EXPECT_EQ(names, (std::vector<std::string>{"f.gp", "f.png", "f.svg"}));  // no temporaries, script copy or log
}

TEST(IoGnuplot, AFailedDrawingLeavesThePreviousFigureAndNamesTheScript) {
  if (std::system("command -v gnuplot >/dev/null 2>&1") != 0) GTEST_SKIP() << "gnuplot not installed";
  TempDir dir;
  const std::string png = dir.file("f.png");
  krbms::write_file_atomic(png, "the previous figure");
  try {
    krbms::run_gnuplot(dir.file("f.gp"), {png}, [](const std::vector<std::string>& out) {
      // Opens the output, then fails in the middle of the drawing.
      return "set terminal pngcairo size 200,100\nset output " + gp_quote(out[0]) + "\nplot no_such_function(x)\n";
    });
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_CONTAINS(std::string(e.what()), dir.file("f.gp"));
    EXPECT_CONTAINS(std::string(e.what()), "gnuplot failed");
    EXPECT_CONTAINS(std::string(e.what()), "no_such_function");  // gnuplot's own message
  }
  EXPECT_EQ(slurp(png), "the previous figure");
  for (const auto& n : dir.entries()) EXPECT_FALSE(contains(n, ".tmp") || contains(n, ".run")) << n;
}
