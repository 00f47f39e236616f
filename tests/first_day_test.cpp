// Issue 30: what a new user trips on. The help lists every method of the
// registry and states the defaults that plain `simulate` runs; `list` shows
// every built-in cell of every set; every charge says what it ran; a SOH
// outside a cell's data is refused naming the flag that allows it; grid's
// --compare tests are in its table and --sweep makes named scenario variants;
// "RMSE" is the RMS of (true V - 4.20 V); firmware-trace's replay command
// runs as printed. Expected values come from the library (registry, built-in
// cells, simulate()) or from the program's own trace, never from its text.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "krbms/base/constants.hpp"
#include "krbms/base/rng.hpp"
#include "krbms/io/toml_io.hpp"
#include "krbms/sim/builtin_cells.hpp"
#include "krbms/sim/error.hpp"
#include "krbms/sim/methods.hpp"
#include "krbms/sim/plant.hpp"
#include "krbms/sim/scenario.hpp"
#include "krbms/sim/simulate.hpp"
#include "krbms/sim/text.hpp"
#include "cli_fixture.hpp"
#include "temp_dir.hpp"
#include "text_files.hpp"

#ifndef KRBMS_CLI
#error "KRBMS_CLI must be defined as the path of the built krbms binary"
#endif

namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using krbms::test::contains;
using krbms::test::lines_of;
using krbms::test::quote;
using krbms::test::slurp;

class FirstDay : public krbms::test::CliFixture {
 protected:
  FirstDay() : CliFixture("krbms_first_day_test", KRBMS_CLI) {}
};

/// The help entry of `flag`: its line and continuation lines (CLI11 puts a
/// long type on one line and the text on the next).
std::string help_entry(const std::string& help, const std::string& flag) {
  std::string out;
  bool in = false;
  for (const std::string& line : lines_of(help)) {
    const bool entry = line.size() > 2 && line[0] == ' ' && line[1] == ' ' && line[2] == '-';
    if (entry) {
      std::istringstream w(line);
      std::string names;
      w >> names;
      in = false;
      std::stringstream ns(names);
      for (std::string n; std::getline(ns, n, ',');)
        if (n.substr(0, n.find('=')) == flag) in = true;
    } else if (line.empty() || line[0] != ' ') {
      in = false;
    }
    if (in) out += line + "\n";
  }
  return out;
}

/// `word` occurs in `text` as a whole name (not inside kr_linear for kr).
bool has_name(const std::string& text, const std::string& word) {
  auto name_char = [](char c) { return std::isalnum(static_cast<unsigned char>(c)) || c == '_'; };
  for (std::size_t p = text.find(word); p != std::string::npos; p = text.find(word, p + 1)) {
    const bool left = p == 0 || !name_char(text[p - 1]);
    const bool right = p + word.size() >= text.size() || !name_char(text[p + word.size()]);
    if (left && right) return true;
  }
  return false;
}

/// "(default: X)" of a help entry; "" when it states none.
std::string stated_default(const std::string& entry) {
  const std::string key = "(default: ";
  const std::size_t p = entry.rfind(key);
  if (p == std::string::npos) return "";
  return entry.substr(p + key.size(), entry.find(')', p) - p - key.size());
}

// Every command that takes a method lists every method of the registry (an
// alias as what it names); firmware-trace every method of the C API.
TEST_F(FirstDay, EveryMethodFlagListsTheRegistrysMethods) {
  struct Cmd {
    const char* name;
    const char* flag;
    bool c_api;
  };
  for (const Cmd c : {Cmd{"simulate", "--method", false}, Cmd{"compare", "--methods", false},
                      Cmd{"grid", "--methods", false}, Cmd{"faults", "--methods", false},
                      Cmd{"fault-run", "--method", false}, Cmd{"firmware-trace", "--method", true}}) {
    const std::string entry = help_entry(ok(std::string(c.name) + " --help"), c.flag);
    ASSERT_FALSE(entry.empty()) << c.name << " has no " << c.flag;
    std::size_t listed = 0;
    for (const krbms::MethodInfo& m : krbms::methods()) {
      const bool expected = c.c_api ? m.in_core : m.name != "kr_frozen";  // crosscell alone trains kr_frozen
      EXPECT_EQ(has_name(entry, m.name), expected) << c.name << " " << c.flag << " and " << m.name << ":\n" << entry;
      listed += expected;
      if (expected && m.spec->alias_of) {
        EXPECT_CONTAINS(entry, m.name + " (= " + m.spec->alias_of + ")");
      }
    }
    EXPECT_GE(listed, 12u) << c.name;
  }
}

// `simulate --help` states the defaults, and they are what plain `simulate` runs.
TEST_F(FirstDay, SimulateHelpStatesTheDefaultsThatPlainSimulateRuns) {
  const std::string help = ok("simulate --help");
  const json plain = json::parse(ok("simulate --json"));
  EXPECT_EQ(stated_default(help_entry(help, "--cell")), plain.at("cell").get<std::string>());
  EXPECT_EQ(stated_default(help_entry(help, "--scenario")), plain.at("scenario").get<std::string>());
  EXPECT_EQ(stated_default(help_entry(help, "--method")), plain.at("method").get<std::string>());
  EXPECT_EQ(stated_default(help_entry(help, "--trial")), std::to_string(plain.at("trial").get<std::uint64_t>()));
  // The seed plain simulate drew is trial 0's of base seed 0 (the stated defaults).
  EXPECT_EQ(stated_default(help_entry(help, "--base-seed")), "0");
  EXPECT_EQ(plain.at("seed").get<std::uint64_t>(), krbms::trial_seed(0, "RW9", "S5", 0));
  // The first line says what no flags mean, including the sets.
  const std::string first = krbms::test::first_line(help);
  for (const char* k : {"cell RW9", "paper-fit", "scenario S5", "paper set", "method kr"}) EXPECT_CONTAINS(first, k);
  // Method parameters show their defaults: the library's.
  const krbms::MethodParams<double> def{};
  EXPECT_EQ(std::stod(stated_default(help_entry(help, "--kr-lambda"))), def.kr.lambda);
  EXPECT_EQ(std::stod(stated_default(help_entry(help, "--mpc-gain"))), def.mpc.gain);
  // The cell help names every built-in cell, RW26 included.
  for (const auto& n : krbms::every_builtin_cell_name()) EXPECT_TRUE(has_name(help_entry(help, "--cell"), n)) << n;
}

// `krbms list`: every built-in cell of every set, RW26 once as "every set",
// each with the values of builtin_cell(name, set); both scenario sets.
TEST_F(FirstDay, ListShowsEveryCellOfEverySetAndSaysWhichSet) {
  const std::string out = ok("list");
  std::map<std::string, std::string> row;  // "name set" -> its line
  for (const std::string& line : lines_of(out)) {
    std::istringstream w(line);
    std::string name, set, more;
    w >> name >> set >> more;
    if (set == "every") set = "every set";
    row[name + " " + set] = line;
  }
  auto r0 = [](const krbms::CellParams& c) { return krbms::printf_number("R0 %.4f Ohm", c.r0_ohm); };
  for (const auto& set : krbms::cell_set_names())
    for (const auto& n : krbms::builtin_cell_names()) {
      const auto it = row.find(n + " " + set);
      ASSERT_NE(it, row.end()) << n << " of " << set << " is not listed:\n" << out;
      EXPECT_CONTAINS(it->second, r0(krbms::builtin_cell(n, set)));
    }
  ASSERT_EQ(row.count("RW26 every set"), 1u) << out;
  EXPECT_CONTAINS(row["RW26 every set"], r0(krbms::builtin_rw26_cell()));
  EXPECT_NE(krbms::builtin_cell("RW9", "paper-fit").r0_ohm, krbms::builtin_cell("RW9", "literature").r0_ohm);
  for (const auto& set : krbms::scenario_set_names())
    for (const auto& s : krbms::builtin_scenarios(set)) EXPECT_EQ(row.count(s.id + " " + set), 1u) << s.id << " " << set;
}

// A protocol without --cell / --scenario says what it ran, in the table and
// in the JSON: the defaults, and the seed of trial 0 (what simulate runs).
TEST_F(FirstDay, ProtocolRunStatesCellScenarioAndSeed) {
  const std::string protocol = "--protocol " + quote("Charge at 1C until 4.2 V; Rest for 1 minute");
  const std::string text = ok("simulate " + protocol);
  const std::string ran = krbms::test::first_line(text);
  const std::string seed = std::to_string(krbms::trial_seed(0, "RW9", "S5", 0));
  for (const std::string& k : {std::string("ran: cell RW9 (paper-fit set; the default)"),
                               std::string("scenario S5 aged (paper set; the default)"), std::string("SOH 0.80"),
                               "sensor-noise seed " + seed + " (trial 0 of base seed 0)"})
    EXPECT_CONTAINS(ran, k);
  const json j = json::parse(ok("simulate --json " + protocol));
  EXPECT_EQ(j.at("cell"), "RW9");
  EXPECT_EQ(j.at("scenario"), "S5");
  EXPECT_EQ(std::to_string(j.at("seed").get<std::uint64_t>()), seed);
  // Chosen, they are named without "the default"; another set is named.
  const std::string chosen = krbms::test::first_line(ok("simulate --cell RW3 --cell-set literature --scenario S1 --seed 7 " + protocol));
  EXPECT_CONTAINS(chosen, "cell RW3 (literature set), scenario S1 standard (paper set)");
  EXPECT_CONTAINS(chosen, "sensor-noise seed 7 (--seed)");
}

// Issue 30 item 5 (docs/assumptions.md A43): a SOH outside the cell's
// measured range is refused, naming the flag; with it the charge runs with
// the resistance growth extrapolated along the ageing law (A2), and says so.
TEST_F(FirstDay, SohOutsideTheCellsDataIsRefusedNamingTheFlagThatAllowsIt) {
  const krbms::CellParams rw26 = krbms::builtin_cell("RW26");
  krbms::Scenario s5 = krbms::builtin_scenario("S5");
  ASSERT_LT(s5.soh, rw26.soh_min);  // the case of the issue: S5's 0.80 below RW26's data
  const Run refused = cli("simulate --cell RW26 --scenario S5");
  EXPECT_EQ(refused.code, 3);
  EXPECT_CONTAINS(refused.err, "soh = 0.8: must be within cell RW26's SOH range");
  EXPECT_CONTAINS(refused.err, "--soh-extrapolate");
  const std::string out = ok("simulate --cell RW26 --scenario S5 --soh-extrapolate");
  EXPECT_CONTAINS(out, "SOH 0.80 (outside the cell's measured SOH range");
  EXPECT_CONTAINS(out, "extrapolated");
  // In the library: refused without the field, run with it, and the plant's
  // R0 is the ageing line's value at SOH 0.8 (A2), below the data.
  krbms::SimRequest req;
  req.cell = rw26;
  req.scenario = s5;
  req.method = "konly";
  EXPECT_THROW(krbms::simulate(req), krbms::InputError);
  req.scenario.soh_extrapolate = true;
  const krbms::SimResult r = krbms::simulate(req);
  EXPECT_GT(r.record.steps, 0u);
  const krbms::TheveninPlant plant(rw26, krbms::plant_conditions(req.scenario));
  const double r0 = plant.resistances(rw26.t_ref_k, 0.0, 0.5).r0_ohm;
  EXPECT_NEAR(r0, rw26.r0_ohm * (1.0 + rw26.r0_growth_at_soh80 * (1.0 - 0.8) / 0.2), 1e-12);
  // The scenario file spelling: soh_extrapolate = true.
  krbms::test::spit(file("s.toml"), "base = \"S5\"\nsoh_extrapolate = true\n");
  EXPECT_EQ(cli("simulate --cell RW26 --scenario-file " + quote(file("s.toml")) + " --json").code, 0);
}

// grid --compare A:B: the test is in table.md (and stdout) as in tests.csv;
// --sweep FIELD=...: one named variant per value, each the charge simulate()
// runs of that scenario; values are range-checked by the schema.
TEST_F(FirstDay, GridPrintsItsCompareTestsAndSweepsAnyScenarioField) {
  const std::string out = file("g");
  const std::string table = ok("grid --quiet --no-tune --trials 2 --cells RW9 --scenarios S5 --methods konly,kdo "
                               "--horizon-s 900 --sweep t_amb_c=0,15 --compare kdo:konly --out " + quote(out));
  EXPECT_EQ(table, slurp(out + "/table.md"));
  EXPECT_CONTAINS(table, "## Paired tests: K-DO vs K-only (difference K-DO − K-only, shared noise)");
  const json g = json::parse(slurp(out + "/grid.json"));
  // Every tests.csv row of the pair is a row of the table.
  std::size_t rows = 0;
  for (const json& t : g.at("tests")) {
    if (t.at("method_a") != "kdo" || t.at("method_b") != "konly") continue;
    const std::string metric = t.at("metric");
    if (metric != "t80_s" && metric != "ov_mV" && metric != "rmse_mV") continue;
    ++rows;
    EXPECT_CONTAINS(table, "| RW9 | " + t.at("scenario").get<std::string>() + " | " + metric + " | " +
                               krbms::printf_number("%.2f", t.at("mean_diff").get<double>()) + " |");
  }
  EXPECT_EQ(rows, 2u * 3u);  // two variants x three metrics
  // The variants: S5 at each value, named by it, each charge simulate()'s.
  ASSERT_EQ(g.at("config").at("scenarios").size(), 2u);
  std::map<std::string, double> ambient = {{"S5-t_amb_c=0", 0.0}, {"S5-t_amb_c=15", 15.0}};
  for (const json& run : g.at("runs")) {
    const std::string id = run.at("scenario");
    ASSERT_EQ(ambient.count(id), 1u) << id;
    krbms::SimRequest req;
    req.cell = krbms::builtin_cell("RW9");
    req.scenario = krbms::builtin_scenario("S5");
    req.scenario.horizon_s = 900;
    req.scenario.t_amb_c = ambient[id];
    req.scenario.id = id;
    req.method = run.at("method");
    req.trial = run.at("trial");
    const krbms::RunRecord r = krbms::simulate(req).record;
    EXPECT_EQ(run.at("ov_mV").get<double>(), r.ov_mv) << id;
    EXPECT_EQ(run.at("seed").get<std::uint64_t>(), r.seed) << id;
  }
  EXPECT_CONTAINS(table, "## S5-t_amb_c=0 (aged, t_amb_c=0)");
  // Out of the schema's range, an unknown field, a choice that is none, a swept override: usage errors.
  const std::string base = "grid --quiet --no-tune --trials 1 --cells RW9 --scenarios S5 --methods konly --out " +
                           quote(file("h")) + " ";
  const struct {
    std::string args, expect;
  } bad[] = {{"--sweep t_amb_c=0,100", "--sweep t_amb_c='100': outside the field's range [-40, 80]"},
             {"--sweep warp=1", "'warp' is not a scenario field"},
             {"--sweep stop=soc,never", "not one of soc, soc_hard, horizon, taper"},
             {"--sweep soh=0.9 --soh 0.95", "--sweep soh and its override --soh were both given"}};
  for (const auto& b : bad) {
    const Run r = cli(base + b.args);
    EXPECT_EQ(r.code, 2) << b.args;
    EXPECT_CONTAINS(r.err, b.expect);
  }
  EXPECT_FALSE(fs::exists(file("h")));
}

// "RMSE" as every table defines it: the RMS over the charge of (true V -
// 4.20 V), recomputed here from the trace's true voltage (row n is the
// voltage at the start of step n, the end of step n - 1; the end of the last
// step is taken as its start).
TEST_F(FirstDay, RmseIsTheRmsOfTrueVoltageAboveTheLimitOverTheCharge) {
  const std::string trace = file("t.csv");
  const json j = json::parse(ok("simulate --json --method konly --trace " + quote(trace)));
  const std::vector<std::string> rows = lines_of(slurp(trace));
  ASSERT_GT(rows.size(), 100u);
  ASSERT_EQ(rows[0].substr(0, 17), "time_s,v_true_V,v");
  std::vector<double> v;
  for (std::size_t k = 1; k < rows.size(); ++k) v.push_back(std::stod(rows[k].substr(rows[k].find(',') + 1)));
  ASSERT_EQ(v.size(), j.at("steps").get<std::size_t>());
  double sq = 0;
  for (std::size_t n = 1; n <= v.size(); ++n) {
    const double end = n < v.size() ? v[n] : v.back();
    sq += (end - krbms::paper::kVTarget_v) * (end - krbms::paper::kVTarget_v);
  }
  EXPECT_NEAR(j.at("rmse_mV").get<double>(), std::sqrt(sq / v.size()) * 1e3, 0.05);
  const std::string table = ok("simulate --method konly");
  EXPECT_CONTAINS(table, "RMSE: the RMS of (true V - 4.20 V) over every step of the charge");
  EXPECT_CONTAINS(table, "not a model error");
}

// firmware-trace prints a replay command that runs as printed from where
// krbms was started: here the build folder (a relative path) and another
// folder (an absolute one); both name the C example of this build.
TEST_F(FirstDay, FirmwareTraceReplayCommandRunsAsPrinted) {
  const std::string build = fs::path(KRBMS_CLI).parent_path().string();
  const fs::path example = fs::canonical(KRBMS_FIRMWARE_EXAMPLE);
  for (const std::string& cwd : {build, dir_.string()}) {
    const std::string fw = file(cwd == build ? "fw_build" : "fw_other");
    const Run t = shell(quote(KRBMS_CLI) + " firmware-trace --horizon-s 120 --out-dir " + quote(fw), cwd);
    ASSERT_EQ(t.code, 0) << t.err;
    std::string replay;
    for (const std::string& line : lines_of(t.out))
      if (line.rfind("replay: ", 0) == 0) replay = line.substr(8);
    ASSERT_FALSE(replay.empty()) << t.out;
    const std::string program = replay.substr(0, replay.find(' '));
    EXPECT_EQ(fs::canonical(fs::path(cwd) / program), example) << replay;
    EXPECT_EQ(fs::path(program).is_absolute(), cwd != build) << replay;
    ASSERT_EQ(replay.substr(replay.size() - 8), " out.csv");
    const std::string out_csv = file("out.csv");
    const Run r = shell(replay.substr(0, replay.size() - 7) + quote(out_csv), cwd);
    EXPECT_EQ(r.code, 0) << replay << "\n" << r.err;
    EXPECT_EQ(lines_of(slurp(out_csv)).size(), lines_of(slurp(fw + "/expected.csv")).size());
    fs::remove(out_csv);
  }
}

}  // namespace
