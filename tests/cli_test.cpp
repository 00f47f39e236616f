// End-to-end tests of the krbms command-line tool (the binary at KRBMS_CLI):
// exit codes, the JSON and CSV it prints or writes, and reproducibility.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "krbms/base/simd.hpp"
#include "krbms/sim/methods.hpp"
#include "krbms/sim/scenario.hpp"
#include "krbms/sim/builtin_cells.hpp"
#include "krbms_core.h"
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
using krbms::test::slurp;
using krbms::test::spit;
using krbms::test::quote;

/// A unique folder per test for the CLI's output files, removed afterwards.
class CliTest : public krbms::test::CliFixture {
 protected:
  CliTest() : CliFixture("krbms_cli_test", KRBMS_CLI) {}

  /// Runs a simulate command that must succeed and print one JSON object.
  json simulate_json(const std::string& args, std::string* raw = nullptr) {
    const Run r = cli("simulate " + args + " --json");
    EXPECT_EQ(r.code, 0) << "stderr: " << r.err;
    if (raw) *raw = r.out;
    try {
      return json::parse(r.out);  // throws on anything but one JSON value (plus whitespace)
    } catch (const std::exception& e) {
      ADD_FAILURE() << "stdout is not one JSON value: " << e.what() << "\nstdout: " << r.out;
      return json();
    }
  }
};

std::vector<std::string> split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::string cur;
  for (char c : s) {
    if (c == sep) {
      out.push_back(cur);
      cur.clear();
    } else {
      cur += c;
    }
  }
  out.push_back(cur);
  return out;
}

using krbms::test::lines_of;

/// Steps of the default window of a built-in scenario (the library's value:
/// the window is a documented, configurable choice, OPEN A11).
double horizon_steps(const char* scenario) {
  const krbms::Scenario s = krbms::builtin_scenario(scenario);
  return std::floor(s.horizon_s / s.dt_s + 1e-9);
}

/// The first word of each indented line of the section `name:` of `list`.
std::vector<std::string> list_section(const std::string& text, const std::string& name) {
  std::vector<std::string> out;
  bool in = false;
  for (const auto& line : lines_of(text)) {
    if (!line.empty() && line[0] != ' ') {
      in = line.rfind(name + ":", 0) == 0 || line.rfind(name + " (", 0) == 0;
      continue;
    }
    if (!in) continue;
    std::istringstream ss(line);
    std::string word;
    if (ss >> word) out.push_back(word);
  }
  return out;
}

// ===========================================================================
// list
// ===========================================================================

TEST_F(CliTest, ListShowsEveryCellScenarioAndMethod) {
  const Run r = cli("list");
  ASSERT_EQ(r.code, 0) << r.err;
  // Every cell of each set (paper-fit, literature), then RW26 (issue 30 item 3);
  // the scenarios of each set (paper, fixed-window).
  EXPECT_EQ(list_section(r.out, "cells"), (std::vector<std::string>{"RW9", "RW3", "RW20", "RW13", "RW9", "RW3", "RW20",
                                                                     "RW13", "RW26"}));
  EXPECT_EQ(list_section(r.out, "scenarios"), (std::vector<std::string>{"S1", "S3", "S5", "S1", "S3", "S5"}));
  EXPECT_EQ(list_section(r.out, "methods"),
            (std::vector<std::string>{"cccv", "mpc", "konly", "kr", "kr_linear", "kr_no_cross", "kr_no_soh", "kr_gated",
                                      "kof", "kdo", "kad", "ekf", "oracle", "oracle_causal", "recommended"}));
  // And the library's registries agree with what the tool prints.
  std::vector<std::string> cells;
  for (std::size_t set = 0; set < krbms::cell_set_names().size(); ++set)
    for (const auto& n : krbms::builtin_cell_names()) cells.push_back(n);
  cells.push_back(krbms::kRealBuiltinCell);
  EXPECT_EQ(list_section(r.out, "cells"), cells);
  std::vector<std::string> methods;
  for (const auto& m : krbms::methods())
    if (m.name != "kr_frozen") methods.push_back(m.name);  // needs offline weights: crosscell only (issue 19)
  EXPECT_EQ(list_section(r.out, "methods"), methods);
}

// ===========================================================================
// simulate --json
// ===========================================================================

void expect_metrics_sane(const json& j, double horizon_s) {
  for (const char* k : {"cell", "scenario", "method", "seed", "t80_s", "ov_mV", "rmse_mV"})
    EXPECT_TRUE(j.contains(k)) << "missing key " << k << " in " << j.dump();
  ASSERT_TRUE(j["seed"].is_number_integer()) << j.dump();
  for (const char* k : {"t80_s", "ov_mV", "rmse_mV"}) {
    ASSERT_TRUE(j[k].is_number()) << k;
    EXPECT_TRUE(std::isfinite(j[k].get<double>())) << k;
  }
  EXPECT_GT(j["t80_s"].get<double>(), 0.0);
  EXPECT_LE(j["t80_s"].get<double>(), horizon_s);
  EXPECT_GE(j["ov_mV"].get<double>(), 0.0);
  EXPECT_GT(j["rmse_mV"].get<double>(), 0.0);
}

TEST_F(CliTest, SimulateJsonEchoesTheRequest) {
  std::string raw;
  const json j = simulate_json("--cell RW9 --scenario S5 --method kr", &raw);
  ASSERT_TRUE(j.is_object()) << raw;
  EXPECT_EQ(lines_of(raw).size(), 1u) << "expected exactly one line of output:\n" << raw;
  EXPECT_EQ(j["cell"], "RW9");
  EXPECT_EQ(j["scenario"], "S5");
  EXPECT_EQ(j["method"], "kr");
  expect_metrics_sane(j, krbms::builtin_scenario("S5").horizon_s);
  // The charge ends at its stop rule (80 % SOC), one step per second, before the horizon.
  EXPECT_EQ(j.value("steps", -1.0), j.value("end_s", -2.0));
  EXPECT_LT(j.value("steps", -1.0), horizon_steps("S5"));
  EXPECT_GE(j.value("final_soc", 0.0), 0.8);

  // Another request: the fields follow it (they are not fixed strings).
  const json k = simulate_json("--cell RW20 --scenario S3 --method cccv --horizon-s 600");
  ASSERT_TRUE(k.is_object());
  EXPECT_EQ(k["cell"], "RW20");
  EXPECT_EQ(k["scenario"], "S3");
  EXPECT_EQ(k["method"], "cccv");
  expect_metrics_sane(k, 600.0);
  EXPECT_EQ(k.value("steps", -1.0), 600.0);
  EXPECT_NE(k["seed"], j["seed"]);
}

TEST_F(CliTest, SimulateIsDeterministicAndTheSeedReproducesIt) {
  std::string first, second;
  const json a = simulate_json("--cell RW9 --scenario S5 --method kr --horizon-s 600", &first);
  simulate_json("--cell RW9 --scenario S5 --method kr --horizon-s 600", &second);
  ASSERT_TRUE(a.is_object());
  EXPECT_EQ(first, second);

  const std::uint64_t seed = a["seed"].get<std::uint64_t>();
  std::string reseeded;
  simulate_json("--cell RW9 --scenario S5 --method kr --horizon-s 600 --seed " + std::to_string(seed), &reseeded);
  EXPECT_EQ(reseeded, first);

  // A different seed is really used: other noise, other metrics.
  const std::uint64_t other = seed ^ 1u;
  const json b = simulate_json("--cell RW9 --scenario S5 --method kr --horizon-s 600 --seed " + std::to_string(other));
  ASSERT_TRUE(b.is_object());
  EXPECT_EQ(b["seed"].get<std::uint64_t>(), other);
  EXPECT_NE(b["rmse_mV"].get<double>(), a["rmse_mV"].get<double>());
}

TEST_F(CliTest, TraceDoesNotChangeTheMetrics) {
  std::string plain, traced;
  simulate_json("--cell RW3 --scenario S1 --method mpc --horizon-s 600", &plain);
  simulate_json("--cell RW3 --scenario S1 --method mpc --horizon-s 600 --trace " + quote(file("t.csv")), &traced);
  EXPECT_EQ(plain, traced);
  EXPECT_TRUE(fs::exists(file("t.csv")));
}

// ===========================================================================
// Errors and exit codes
// ===========================================================================

TEST_F(CliTest, UnknownNamesExitWithUsageCodeNamingTheValue) {
  struct Case {
    std::string args, bad;
  };
  const std::vector<Case> cases = {
      {"simulate --method nosuchmethod --horizon-s 10", "nosuchmethod"},
      {"simulate --cell RW99 --horizon-s 10", "RW99"},
      {"simulate --scenario S7 --horizon-s 10", "S7"},
      {"cell RW42", "RW42"},
  };
  for (const auto& c : cases) {
    SCOPED_TRACE(c.args);
    const Run r = cli(c.args);
    EXPECT_EQ(r.code, 2);
    EXPECT_CONTAINS(r.err, "'" + c.bad + "'");
    EXPECT_EQ(r.out, "");
  }
}

TEST_F(CliTest, BadFlagsExitWithUsageCode) {
  EXPECT_EQ(cli("simulate --no-such-flag").code, 2);
  EXPECT_EQ(cli("").code, 2);  // a subcommand is required
  EXPECT_EQ(cli("frobnicate").code, 2);
  EXPECT_EQ(cli("simulate --soh notanumber").code, 2);
}

TEST_F(CliTest, MalformedCellFileExitsWithBadInputCodeNamingTheFile) {
  const std::string path = file("broken_cell.toml");
  spit(path, "name = \"x\"\nq_fresh_ah = = 2.0\n");
  Run r = cli("simulate --horizon-s 10 --cell-file " + quote(path));
  EXPECT_EQ(r.code, 3);
  EXPECT_CONTAINS(r.err, path);
  EXPECT_CONTAINS(r.err, "broken_cell.toml:2");
  EXPECT_EQ(r.out, "");

  // A well-formed file with an impossible value: also exit 3, with file and line.
  const std::string neg = file("negative_r0.toml");
  const Run exported = cli("cell RW9");
  ASSERT_EQ(exported.code, 0);
  std::string text = exported.out;
  const size_t at = text.find("\nr0_ohm = ");
  ASSERT_NE(at, std::string::npos);
  const size_t end = text.find('\n', at + 1);
  text = text.substr(0, at) + "\nr0_ohm = -0.03" + text.substr(end);
  spit(neg, text);
  int line = 1;
  for (size_t k = 0; k <= at; ++k) line += text[k] == '\n' ? 1 : 0;
  r = cli("simulate --horizon-s 10 --cell-file " + quote(neg));
  EXPECT_EQ(r.code, 3);
  EXPECT_CONTAINS(r.err, neg + ":" + std::to_string(line));
  EXPECT_CONTAINS(r.err, "r0_ohm");

  // A missing file: exit 3 naming it.
  const std::string missing = file("no_such_cell.toml");
  r = cli("simulate --horizon-s 10 --cell-file " + quote(missing));
  EXPECT_EQ(r.code, 3);
  EXPECT_CONTAINS(r.err, missing);
}

TEST_F(CliTest, ImpossibleOverridesExitWithBadInputCode) {
  Run r = cli("simulate --soh 1.5 --horizon-s 10");
  EXPECT_EQ(r.code, 3);
  EXPECT_CONTAINS(r.err, "soh");
  EXPECT_CONTAINS(r.err, "1.5");
  EXPECT_EQ(r.out, "");

  r = cli("simulate --mismatch 1 --horizon-s 10");
  EXPECT_EQ(r.code, 3);
  EXPECT_CONTAINS(r.err, "mismatch");

  // Within the schema's (0, 1.2] but above RW9's SOH range (issue 19) ...
  r = cli("simulate --soh 1.2 --horizon-s 10 --json");
  EXPECT_EQ(r.code, 3);
  EXPECT_CONTAINS(r.err, "soh = 1.2: must be within cell RW9's SOH range [0.36, 1.01]");
  // ... whose boundary is accepted.
  r = cli("simulate --soh 1.01 --horizon-s 10 --json");
  EXPECT_EQ(r.code, 0) << r.err;
}

TEST_F(CliTest, MalformedScenarioFileExitsWithBadInputCode) {
  const std::string path = file("bad_scenario.toml");
  spit(path, "base = \"S5\"\nbelief = \"sometimes\"\n");
  const Run r = cli("simulate --horizon-s 10 --scenario-file " + quote(path));
  EXPECT_EQ(r.code, 3);
  EXPECT_CONTAINS(r.err, path + ":2");
  EXPECT_CONTAINS(r.err, "belief");
}

TEST_F(CliTest, TraceToAMissingFolderExitsWithBadInputCode) {
  const std::string path = file("no_such_folder/out.csv");
  const Run r = cli("simulate --horizon-s 10 --trace " + quote(path));
  EXPECT_EQ(r.code, 3);
  EXPECT_CONTAINS(r.err, path);
  EXPECT_FALSE(fs::exists(path));
}

// ===========================================================================
// --trace
// ===========================================================================

void expect_trace(const std::string& csv, size_t rows) {
  const auto lines = lines_of(csv);
  ASSERT_EQ(lines.size(), rows + 1) << "header + one row per step";
  EXPECT_EQ(lines[0],
            "time_s,v_true_V,v_meas_V,current_A,i_k_A,r_A,ek_V,soc_true,soc_obs,temp_C,flags,est_soc,est_v_rc1_V,"
            "est_v_rc2_V,est_r0_ohm,est_r_extra_ohm,est_offset_V,est_gate");
  for (size_t k = 1; k < lines.size(); ++k) {
    auto f = split(lines[k], ',');
    while (f.size() < 18) f.emplace_back();  // trailing empty fields (estimates this controller does not make)
    ASSERT_EQ(f.size(), 18u) << "row " << k << ": " << lines[k];
    // The estimates (columns 11-17) are empty where the controller does not estimate them.
    for (size_t c = 11; c < f.size(); ++c)
      if (f[c].empty()) f[c] = "0";
    std::vector<double> v;
    for (const auto& s : f) {
      size_t used = 0;
      v.push_back(std::stod(s, &used));
      ASSERT_EQ(used, s.size()) << "not a number: '" << s << "' in row " << k;
      ASSERT_TRUE(std::isfinite(v.back())) << lines[k];
    }
    EXPECT_EQ(v[0], static_cast<double>(k - 1)) << "time of row " << k;  // dt = 1 s, first row at t = 0
    EXPECT_GE(v[3], 0.0) << "current of row " << k;                        // charge current is positive
    EXPECT_GT(v[1], 2.5);
    EXPECT_LT(v[1], 5.0);
    EXPECT_GE(v[7], 0.0);
  }
}

TEST_F(CliTest, TraceHasOneRowPerStepForTheDefaultWindow) {
  const std::string path = file("out.csv");
  const json j = simulate_json("--cell RW9 --scenario S5 --method kr --trace " + quote(path));
  ASSERT_TRUE(j.is_object());
  const double steps = j.value("end_s", -1.0);  // dt = 1 s: one step per second of the charge
  EXPECT_EQ(j.value("steps", -1.0), steps);
  expect_trace(slurp(path), static_cast<size_t>(steps));
  for (const auto& e : fs::directory_iterator(dir_))
    EXPECT_FALSE(contains(e.path().filename().string(), ".tmp.")) << e.path();
}

TEST_F(CliTest, TraceFollowsTheHorizon) {
  const std::string path = file("short.csv");
  const Run r = cli("simulate --cell RW13 --scenario S3 --method konly --horizon-s 100 --trace " + quote(path));
  ASSERT_EQ(r.code, 0) << r.err;
  expect_trace(slurp(path), 100);

  // The first trace row starts at the scenario's SOC0.
  const auto rows = lines_of(slurp(path));
  ASSERT_GE(rows.size(), 2u);
  EXPECT_DOUBLE_EQ(std::stod(split(rows[1], ',')[7]), krbms::builtin_scenario("S3").soc0);
}

// ===========================================================================
// cell export
// ===========================================================================

TEST_F(CliTest, ExportedCellFileReproducesTheBuiltinCell) {
  const Run exported = cli("cell RW9");
  ASSERT_EQ(exported.code, 0) << exported.err;
  EXPECT_CONTAINS(exported.out, "name = \"RW9\"");
  EXPECT_CONTAINS(exported.out, "[ocv]");
  const std::string path = file("rw9.toml");
  spit(path, exported.out);

  for (const char* request : {"--scenario S5 --method kr --horizon-s 600", "--scenario S3 --method mpc --horizon-s 600"}) {
    SCOPED_TRACE(request);
    std::string builtin, from_file;
    simulate_json(std::string("--cell RW9 ") + request, &builtin);
    simulate_json("--cell-file " + quote(path) + " " + request, &from_file);
    EXPECT_FALSE(builtin.empty());
    EXPECT_EQ(from_file, builtin);
  }

  // `cell --out` writes the same text as stdout.
  const std::string out = file("rw9_out.toml");
  const Run written = cli("cell RW9 --out " + quote(out));
  ASSERT_EQ(written.code, 0) << written.err;
  EXPECT_EQ(written.out, "");
  EXPECT_EQ(slurp(out), exported.out);
}

TEST_F(CliTest, ExportedCellsDifferPerCell) {
  std::set<std::string> texts;
  for (const auto& name : krbms::builtin_cell_names()) {
    const Run r = cli("cell " + name);
    ASSERT_EQ(r.code, 0) << name << ": " << r.err;
    EXPECT_CONTAINS(r.out, "name = \"" + name + "\"");
    texts.insert(r.out);
  }
  EXPECT_EQ(texts.size(), krbms::builtin_cell_names().size());
}

#if KRBMS_CLI_HAS_BENCH
// `krbms bench --quick --json`: one object with a timing for every method the
// controllers build (the oracle reported as skipped), percentiles in order,
// and the C API's sizes as this test's own compiler sees them.
TEST_F(CliTest, BenchJsonTimesEveryMethodWithOrderedPercentiles) {
  const Run r = cli("bench --quick --json");
  ASSERT_EQ(r.code, 0) << r.err;
  const json j = json::parse(r.out);
  for (const auto& info : krbms::methods()) {
    SCOPED_TRACE(info.name);
    if (info.needs_plant) {
      ASSERT_TRUE(j.contains("skipped"));
      EXPECT_CONTAINS(j["skipped"].dump(), info.name);
      continue;
    }
    for (const char* key : {"step_ns", "step_p50_ns", "step_p99_ns", "step_p999_ns", "step_max_ns", "step_f32_ns",
                            "charge_ms", "sim_step_ns"}) {
      ASSERT_TRUE(j[key].contains(info.name)) << key;
      const double v = j[key][info.name].get<double>();
      EXPECT_TRUE(std::isfinite(v) && v >= 0.0) << key << " = " << v;
    }
    const double p50 = j["step_p50_ns"][info.name], p99 = j["step_p99_ns"][info.name],
                 p999 = j["step_p999_ns"][info.name], pmax = j["step_max_ns"][info.name];
    EXPECT_LE(p50, p99);
    EXPECT_LE(p99, p999);
    EXPECT_LE(p999, pmax);
    // Every timing measured something (a step takes time). No ratio between two timings is asserted:
    // they come from different loops, and on a shared machine either may be slowed at any moment
    // (a sim-step >= 0.5 x step check failed under load; speed is for `krbms bench`, not for tests).
    EXPECT_GT(j["sim_step_ns"][info.name].get<double>(), 0.0);
    EXPECT_GT(j["step_ns"][info.name].get<double>(), 0.0);
    EXPECT_EQ(j["capi_step_ns"].contains(info.name), info.in_core);
    if (info.in_core) {
      EXPECT_LE(j["state_bytes"][info.name].get<double>(), sizeof(krbms_controller));
    }
  }
  EXPECT_EQ(j["handle_bytes"]["krbms_controller"].get<std::size_t>(), sizeof(krbms_controller));
  EXPECT_EQ(j["handle_bytes"]["krbms_controllerf"].get<std::size_t>(), sizeof(krbms_controllerf));
  EXPECT_GT(j["grid_threads"].get<unsigned>(), 0u);
  // Issue 29 item 5: the grid's throughput on 1 thread and on every thread, and krbms grid's peak memory
  // measured as a child process at 5 and 50 trials (a process holding the CLI needs more than 1 MB).
  ASSERT_TRUE(j["grid_charges_per_s"].contains("1"));
  ASSERT_TRUE(j["grid_charges_per_s"].contains(std::to_string(j["grid_threads"].get<unsigned>())));
  for (const auto& [k, v] : j["grid_charges_per_s"].items()) EXPECT_GT(v.get<double>(), 0.0) << k;
  EXPECT_GT(j["grid_peak_kb"]["trials_5"].get<double>(), 1000.0);
  EXPECT_GT(j["grid_peak_kb"]["trials_50"].get<double>(), 1000.0);
  EXPECT_GE(j["grid_peak_kb_per_1000_charges"].get<double>(), 0.0);
  // Which K-R kernels ran (krbms/base/simd.hpp), and with AVX the K-R family timed again without it.
  const std::string simd = j["machine"]["simd"].get<std::string>();
  ASSERT_TRUE(simd == "avx" || simd == "sse2") << simd;
  EXPECT_EQ(simd == "avx", krbms::simd::avx());
  if (simd == "avx") {
    for (const char* m : {"kr", "kr_linear", "kr_gated"}) {
      EXPECT_GT(j["step_sse2_ns"][m].get<double>(), 0.0) << m;
      EXPECT_GT(j["step_sse2_f32_ns"][m].get<double>(), 0.0) << m;
    }
    EXPECT_FALSE(j["step_sse2_ns"].contains("kad"));  // no AVX kernels there
  } else {
    EXPECT_TRUE(j["step_sse2_ns"].empty());
  }
}

// KRBMS_NO_AVX=1 makes the run use the SSE2 kernels (and say so).
TEST_F(CliTest, BenchSaysItRanTheSse2KernelsWhenAvxIsTurnedOff) {
  const Run r = shell("KRBMS_NO_AVX=1 " + quote(KRBMS_CLI) + " bench --quick --json");
  ASSERT_EQ(r.code, 0) << r.err;
  const json j = json::parse(r.out);
  EXPECT_EQ(j["machine"]["simd"].get<std::string>(), "sse2");
  EXPECT_TRUE(j["step_sse2_ns"].empty());
}
#else
// The sanitized build of `make test` leaves `krbms bench` out (cmake/core.cmake):
// the command still parses and says why it does nothing, as a usage error.
TEST_F(CliTest, BenchLeftOutOfThisBuildSaysSo) {
  const Run r = cli("bench --quick");
  EXPECT_EQ(r.code, 2);
  EXPECT_CONTAINS(r.err, "krbms: bench: this krbms was built without it (-DKRBMS_CLI_BENCH=OFF");
  EXPECT_EQ(r.out, "");
}
#endif

}  // namespace
