// The paper's protocol (issue 15): CC-CV at its target and the others at the
// 1.5 C ceiling, the stop rule, the scenario and cell sets, and the fit of
// the unpublished cell values to the paper's model-only rows.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <sys/wait.h>
#include <unistd.h>

#include "krbms/io/toml_io.hpp"
#include "krbms/jobs/reproduce.hpp"
#include "krbms/report/paper_compare.hpp"
#include "krbms/sim/builtin_cells.hpp"
#include "krbms/sim/error.hpp"
#include "krbms/sim/simulate.hpp"
#include "krbms/study/fit_paper.hpp"
#include "krbms/study/paper_readings.hpp"
#include "krbms/study/paper_results.hpp"

#if defined(__SANITIZE_ADDRESS__)
#define KRBMS_PROTOCOL_ASAN 1
#endif

namespace krbms {
namespace {

namespace fs = std::filesystem;

RunRecord run(const CellParams& cell, const Scenario& sc, const std::string& method, std::uint64_t trial = 0) {
  SimRequest r;
  r.cell = cell;
  r.scenario = sc;
  r.method = method;
  r.trial = trial;
  return simulate(r).record;
}

TEST(Protocol, ConstantCurrentT80IsTheCoulombCountToWithinOneStep) {
  // Independent derivation: at a constant current I from SOC 0.1, 80 % SOC is
  // reached after 0.7 * 3600 s * Q / I, with Q the plant's capacity (SOH x
  // Q_fresh) and I the CC target (CC-CV) or the 1.5 C ceiling (K-only), both
  // on Q_fresh. K-only holds the ceiling until 80 % on the literature cells.
  for (const char* name : {"RW9", "RW13"}) {
    const CellParams cell = builtin_cell(name, kLiteratureCellSet);
    for (const char* id : {"S1", "S5"}) {
      const Scenario sc = builtin_scenario(id);
      const double q_ah = cell.q_fresh_ah * sc.soh;
      const double t_cccv = 0.7 * 3600.0 * q_ah / (sc.c_rate * cell.q_fresh_ah);
      const double t_konly = 0.7 * 3600.0 * q_ah / (1.5 * cell.q_fresh_ah);
      EXPECT_NEAR(run(cell, sc, "cccv").t80_s, t_cccv, sc.dt_s) << name << " " << id;
      EXPECT_NEAR(run(cell, sc, "konly").t80_s, t_konly, sc.dt_s) << name << " " << id;
    }
  }
}

TEST(Protocol, CcCvChargesAtItsTargetEveryOtherMethodUpToTheCeiling) {
  const CellParams cell = builtin_cell("RW9", kLiteratureCellSet);
  const Scenario s3 = builtin_scenario("S3");
  EXPECT_DOUBLE_EQ(s3.c_rate, 0.5);
  EXPECT_DOUBLE_EQ(s3.i_max_c_rate, 1.5);
  EXPECT_DOUBLE_EQ(s3.soc0, 0.1);
  EXPECT_DOUBLE_EQ(method_charge_context(cell, s3, "cccv").i_max_amp, 0.5 * cell.q_fresh_ah);
  for (const char* m : {"mpc", "konly", "kr", "kof", "ekf"})
    EXPECT_DOUBLE_EQ(method_charge_context(cell, s3, m).i_max_amp, 1.5 * cell.q_fresh_ah) << m;
  // The fixed-window set keeps krbms's earlier protocol.
  const Scenario f3 = builtin_scenario("S3", kFixedWindowScenarioSet);
  EXPECT_DOUBLE_EQ(f3.i_max_c_rate, 0.5);
  EXPECT_DOUBLE_EQ(f3.soc0, 0.2);
  EXPECT_EQ(f3.stop, StopRule::kHorizon);
  EXPECT_DOUBLE_EQ(f3.horizon_s, 10800.0);
  EXPECT_EQ(run(cell, f3, "konly").steps, 10800u);
  EXPECT_THROW(builtin_scenario("S3", "nope"), UsageError);
}

TEST(Protocol, TheSocRuleStopsBelowTheLimitAndOtherwiseRunsPastThePeak) {
  const CellParams cell = builtin_cell("RW9", kLiteratureCellSet);
  const Scenario s1 = builtin_scenario("S1");
  // CC-CV at 1 C is below 4.20 V at 80 % SOC: the charge ends there.
  const RunRecord c = run(cell, s1, "cccv");
  EXPECT_TRUE(c.reached_80);
  EXPECT_NEAR(c.end_s, c.t80_s, s1.dt_s);
  EXPECT_EQ(c.ov_mv, 0.0);
  // K-only in the cold is above 4.20 V at 80 %: it goes on, past its peak, until its current is below C/20.
  const Scenario s3 = builtin_scenario("S3");
  const RunRecord k = run(cell, s3, "konly");
  EXPECT_GT(k.ov_mv, 0.0);
  EXPECT_GT(k.end_s, k.t80_s + 60.0);
  EXPECT_GE(k.peak_to_end_s, 60.0);
  EXPECT_FALSE(k.ended_rising);
  Scenario hard = s3;
  hard.stop = StopRule::kSocHard;
  const RunRecord h = run(cell, hard, "konly");
  EXPECT_NEAR(h.end_s, h.t80_s, s3.dt_s);
  EXPECT_LT(h.ov_mv, k.ov_mv);  // cut before its peak
  EXPECT_TRUE(h.ended_rising);
}

TEST(Protocol, ScenarioSetAndStopRuleReadFromTomlAndBadOnesNamed) {
  const Scenario s = parse_scenario_toml("base = \"S5\"\nscenario_set = \"fixed-window\"\n", "t.toml");
  EXPECT_TRUE(identical(s, builtin_scenario("S5", kFixedWindowScenarioSet)));
  const Scenario t = parse_scenario_toml("base = \"S1\"\nstop = \"taper\"\nstop_current_c_rate = 0.1\n", "t.toml");
  EXPECT_EQ(t.stop, StopRule::kTaper);
  EXPECT_DOUBLE_EQ(t.stop_current_c_rate, 0.1);
  try {
    parse_scenario_toml("base = \"S1\"\nscenario_set = \"old\"\n", "t.toml");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("t.toml:2"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("old"), std::string::npos) << e.what();
  }
  EXPECT_THROW(parse_scenario_toml("stop = \"sometimes\"\n", "t.toml"), InputError);
}

TEST(Protocol, PaperTable3HasEveryRowOnce) {
  const auto& rows = paper_table3();
  ASSERT_EQ(rows.size(), 48u);  // 3 scenarios x 4 methods x 4 cells
  // Spot values copied by hand from ../shared/spec/paper-results.md.
  for (const auto& r : rows) {
    if (r.scenario == "S3" && r.method == "kr" && r.cell == "RW3") {
      EXPECT_EQ(r.t80_s.mean, 2014);
      EXPECT_EQ(r.ov_mv.mean, 181.1);
      EXPECT_EQ(r.rmse_mv.mean, 100.0);
    }
    if (r.scenario == "S5" && r.method == "cccv" && r.cell == "RW13") {
      EXPECT_EQ(r.rmse_mv.mean, 228.1);
    }
  }
}

// Issue 31's tolerances, on rows made up here: t80 +-1 % of the paper's,
// OV +-max(3 mV, 20 %), RMSE +-max(5 mV, 10 %); the boundary counts as within.
TEST(Protocol, PaperAgreementCountsEachNumberAgainstItsTolerance) {
  auto row = [](const char* cell, bool fitted, double pt, double tt, double po, double to, double pr, double tr) {
    PaperComparison c;
    c.paper.scenario = "S1";
    c.paper.method = fitted ? "konly" : "kr";
    c.paper.cell = cell;
    c.paper.t80_s.mean = pt, c.t80_s.mean = tt;
    c.paper.ov_mv.mean = po, c.ov_mv.mean = to;
    c.paper.rmse_mv.mean = pr, c.rmse_mv.mean = tr;
    c.trials = 20;
    c.fitted = fitted;
    return c;
  };
  std::vector<PaperComparison> rows = {
      // t80 1000 +- 10: 1010 in; OV 10 -> +-3: 13 in; RMSE 30 -> +-5: 36 out
      row("RW9", true, 1000, 1010, 10, 13, 30, 36),
      // t80 1011 out; OV 50 -> +-10: 39.9 out; RMSE 200 -> +-20: 180 in
      row("RW3", false, 1000, 1011, 50, 39.9, 200, 180),
  };
  rows.push_back(row("RW20", false, 1000, 1000, 0, 0, 100, 100));
  rows.back().trials = 0;  // the twin has no such runs: not counted
  rows.push_back(row("RW13", false, 1000, std::nan(""), 0, 0, 100, 100));  // NaN is never within
  const PaperAgreement a = paper_agreement(rows);
  ASSERT_EQ(a.numbers.size(), 9u);
  EXPECT_EQ(a.within, 2u + 1u + 2u);
  EXPECT_EQ(a.fitted, 3u);
  EXPECT_EQ(a.fitted_within, 2u);
  EXPECT_EQ(a.predicted, 6u);
  EXPECT_EQ(a.predicted_within, 3u);
  EXPECT_TRUE(a.numbers[0].within);
  EXPECT_TRUE(a.numbers[1].within);
  EXPECT_FALSE(a.numbers[2].within);
  EXPECT_DOUBLE_EQ(a.numbers[4].tolerance, 10.0);
  EXPECT_FALSE(a.numbers[6].within);  // RW13's NaN t80
  const std::string md = paper_agreement_md(a);
  EXPECT_NE(md.find("**5 of 9** Table 3 numbers"), std::string::npos) << md;
  EXPECT_NE(md.find("| S1 | K-only | RMSE | fitted | RW9 | 30.0 | 36.0 |"), std::string::npos) << md;
  EXPECT_NE(md.find("| S1 | K-R | t80 | predicted | RW3, RW13 |"), std::string::npos) << md;
  EXPECT_EQ(md.find("| S1 | K-R | RMSE |"), std::string::npos) << md;  // both within: no miss line
}

TEST(Protocol, PaperFitRecoversKnownValuesFromItsOwnRows) {
  // Round trip with known truth: rows generated by the twin itself from
  // known values are fitted back from a start 30 % off.
  const CellParams base = builtin_cell("RW9", kLiteratureCellSet);
  std::array<double, kPaperFitParams> truth = paper_fit_values(base);
  truth[0] *= 2.0;  // R0
  truth[1] *= 1.5;  // R1
  const CellParams true_cell = apply_paper_fit(base, truth);
  PaperFitOptions opt;
  opt.trials = 2;
  opt.max_evaluations = 300;
  const std::vector<PaperFitTarget> rows = twin_rows(true_cell, paper_fit_targets("RW9"), opt);
  std::array<double, kPaperFitParams> start = truth;
  for (int k = 0; k < kPaperFitParams; ++k) start[static_cast<std::size_t>(k)] *= (k % 2 ? 0.7 : 1.3);
  const PaperFitCell f = fit_cell_to_rows(base, rows, opt, &start);
  // The rows are reproduced (each residual well inside its floor)...
  EXPECT_LT(f.cost, 1.0);
  // ...and the values that the rows inform are recovered: R0 and R1, which
  // set every IR drop, within 10 %; the others within 30 % or their own 3-sigma.
  EXPECT_NEAR(f.value[0] / truth[0], 1.0, 0.10);
  EXPECT_NEAR(f.value[1] / truth[1], 1.0, 0.10);
  for (int k = 2; k < kPaperFitParams; ++k) {
    const auto i = static_cast<std::size_t>(k);
    EXPECT_LE(std::fabs(std::log(f.value[i] / truth[i])), std::max(0.3, 3.0 * f.rel_sigma[i])) << kPaperFitNames[i];
  }
}

// Issue 31 item 4: C1-C3's effect sizes, K-R minus K-only, means over the cells, on rows made up here.
TEST(Protocol, PaperEffectsAreKrMinusKonlyMeansOverTheCells) {
  auto row = [](const char* cell, const char* scen, const char* method, double p_ov, double t_ov, double p_t, double t_t) {
    PaperComparison c;
    c.paper.scenario = scen, c.paper.method = method, c.paper.cell = cell;
    c.paper.ov_mv.mean = p_ov, c.ov_mv.mean = t_ov, c.paper.t80_s.mean = p_t, c.t80_s.mean = t_t;
    c.trials = 20;
    return c;
  };
  const std::vector<PaperComparison> rows = {
      row("RW9", "S3", "konly", 200, 190, 1680, 1680), row("RW9", "S3", "kr", 180, 185, 2000, 1990),
      row("RW3", "S3", "konly", 220, 210, 1680, 1681), row("RW3", "S3", "kr", 190, 200, 2020, 2001),
      row("RW9", "S3", "mpc", 60, 3, 1990, 1960),  // not part of any effect
  };
  const std::vector<PaperEffect> e = paper_effects(rows);
  ASSERT_EQ(e.size(), 2u);  // C1 S3 (OV) and C2 S3 (t80): the only scenario with rows
  EXPECT_EQ(e[0].claim, "C1");
  EXPECT_EQ(e[0].cells, 2u);
  EXPECT_DOUBLE_EQ(e[0].paper_diff, ((180 - 200) + (190 - 220)) / 2.0);  // -25
  EXPECT_DOUBLE_EQ(e[0].twin_diff, ((185 - 190) + (200 - 210)) / 2.0);   // -7.5
  EXPECT_DOUBLE_EQ(e[0].paper_base, 210.0);
  EXPECT_EQ(e[1].claim, "C2");
  EXPECT_DOUBLE_EQ(e[1].paper_diff, 330.0);
  EXPECT_DOUBLE_EQ(e[1].twin_diff, 315.0);
  const std::string md = paper_effects_md(e);
  EXPECT_NE(md.find("| C1 | S3 | ΔOV [mV] | -25.0 (-11.9 %) | -7.5 (-3.8 %) | 0.30 |"), std::string::npos) << md;
}

TEST(Protocol, LambdaFitRecoversAKnownLambdaFromItsOwnRows) {
  // Round trip with known truth: K-R rows made by the twin itself at
  // lambda = 10^1.5 (a grid value), then the search over 10^0 .. 10^3.
  const CellParams cell = builtin_cell("RW9", kPaperFitCellSet);
  PaperFitOptions opt;
  opt.trials = 2;
  MethodParams<double> truth;
  truth.kr.lambda = std::pow(10.0, 1.5);
  const std::vector<PaperFitTarget> rows = twin_rows(cell, paper_lambda_targets("RW9"), opt, truth);
  ASSERT_EQ(rows.size(), 3u);  // S1, S3, S5
  PaperLambdaGrid grid;
  grid.log10_lo = 0.0, grid.log10_hi = 3.0, grid.log10_step = 0.5;
  const PaperLambdaFit f = fit_lambda_to_rows({cell}, {rows}, opt, grid);
  ASSERT_EQ(f.lambdas.size(), 7u);
  EXPECT_EQ(f.lambdas.front(), 1.0);
  EXPECT_EQ(f.lambdas[4], 100.0);  // 10^2 exactly: the grid's exponents are rounded
  EXPECT_DOUBLE_EQ(f.lambda, std::pow(10.0, 1.5));
  EXPECT_EQ(f.costs[f.best], 0.0);  // the same seeds: the same charges
  EXPECT_EQ(f.rows_within[f.best], 3u);
  // The rows inform lambda: a decade off, S1's t80 moves past the 10 s floor.
  EXPECT_GT(f.costs[1], 1.0);
  EXPECT_GT(f.costs[5], 1.0);
  EXPECT_THROW(fit_lambda_to_rows({cell}, {}, opt, grid), UsageError);
  grid.log10_step = 0;
  EXPECT_THROW(fit_lambda_to_rows({cell}, {rows}, opt, grid), UsageError);
}

TEST(Protocol, CompiledLambdaIsTheCheckedInFit) {
  // data/paper_lambda.toml's `lambda` (krbms fit-paper --fit-lambda) is the default of kr_lambda (A5).
  std::istringstream in(read_text_file(std::string(KRBMS_SOURCE_DIR) + "/data/paper_lambda.toml"));
  double fitted = NAN;
  for (std::string line; std::getline(in, line);)
    if (line.rfind("lambda = ", 0) == 0) {
      fitted = std::strtod(line.c_str() + 9, nullptr);
      break;
    }
  EXPECT_EQ(KrConfig<double>{}.lambda, fitted);
  EXPECT_EQ(static_cast<double>(KrConfig<float>{}.lambda), fitted);
}

TEST(Protocol, FitPaperLambdaReproducesTheCheckedInFile) {
#if defined(KRBMS_PROTOCOL_ASAN)
  GTEST_SKIP() << "12 240 charges: the sanitized build checks the round trip instead";
#else
  const std::string out = (fs::temp_directory_path() / ("krbms_lambda_" + std::to_string(::getpid()) + ".toml")).string();
  const std::string cmd = std::string(KRBMS_CLI) + " fit-paper --fit-lambda --quiet --out " + out + " > /dev/null";
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  EXPECT_EQ(read_text_file(out), read_text_file(std::string(KRBMS_SOURCE_DIR) + "/data/paper_lambda.toml"))
      << "krbms fit-paper --fit-lambda no longer reproduces data/paper_lambda.toml: regenerate it";
  fs::remove(out);
#endif
}

TEST(Protocol, PaperFitSetIsBuiltFromTheCheckedInFile) {
  // data/paper_fit.toml -> cmake/paper_fit.cmake -> the built-in cells.
  std::ifstream in(std::string(KRBMS_SOURCE_DIR) + "/data/paper_fit.toml");
  ASSERT_TRUE(in) << "data/paper_fit.toml";
  std::string line, cell;
  int checked = 0;
  while (std::getline(in, line)) {
    if (line.size() > 2 && line.front() == '[' && line.back() == ']') cell = line.substr(1, line.size() - 2);
    const auto eq = line.find(" = ");
    if (cell.empty() || eq == std::string::npos || line.rfind("fit.", 0) == 0) continue;
    const std::string key = line.substr(0, eq);
    const double v = std::strtod(line.c_str() + eq + 3, nullptr);
    const CellParams c = builtin_cell(cell, kPaperFitCellSet);
    const double got = key == "r0_ohm" ? c.r0_ohm : key == "r1_ohm" ? c.r1_ohm : key == "c1_farad" ? c.c1_farad
                     : key == "r2_ohm" ? c.r2_ohm : key == "c2_farad" ? c.c2_farad : key == "cp_j_per_kg_k" ? c.cp_j_per_kg_k
                     : NAN;
    if (std::isnan(got)) continue;
    EXPECT_EQ(got, v) << cell << " " << key;
    ++checked;
  }
  EXPECT_EQ(checked, 4 * 6);
}

TEST(Protocol, FitPaperCommandReproducesTheCheckedInSet) {
#if defined(KRBMS_PROTOCOL_ASAN)
  GTEST_SKIP() << "the fit takes ~10 s a cell in Release; the sanitized build checks the round trip instead";
#else
  // One cell of the four (each cell's fit is its own: the same 168 evaluations
  // whether alone or with the others): the header and RW9's table, byte for
  // byte. The whole file takes four times as long.
  const std::string out = (fs::temp_directory_path() / ("krbms_fit_" + std::to_string(::getpid()) + ".toml")).string();
  const std::string cmd =
      std::string(KRBMS_CLI) + " fit-paper --cells RW9 --max-evaluations 600 --quiet --out " + out + " > /dev/null";
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  const std::string got = read_text_file(out);
  const std::string all = read_text_file(std::string(KRBMS_SOURCE_DIR) + "/data/paper_fit.toml");
  const std::size_t rw9 = all.find("\n[RW9]\n"), next = all.find("\n\n[", rw9 + 1);
  ASSERT_NE(rw9, std::string::npos);
  ASSERT_NE(next, std::string::npos) << "data/paper_fit.toml: no table after [RW9]";
  EXPECT_EQ(got, all.substr(0, next + 1)) << "krbms fit-paper no longer reproduces data/paper_fit.toml: regenerate it";
  fs::remove(out);
#endif
}

TEST(Protocol, NoChargeOfTheReproductionEndsAboveTheLimitWhileRising) {
  // Over the reproduce output: every charge of the main grid and of every
  // experiment reaches its stop rule past its voltage peak.
  ReproduceOptions o;
  o.out_dir = (fs::temp_directory_path() / ("krbms_proto_repro_" + std::to_string(::getpid()))).string();
  o.trials = 1;
  o.quick = true;
  o.figures = false;
  o.heldout_trials = 1;
  o.only = {"mismatch", "drift", "noise", "ablation", "robustness"};
  o.compare_cell_sets = false;
  reproduce(o);
  int files = 0, runs = 0;
  for (const auto& e : fs::recursive_directory_iterator(o.out_dir)) {
    if (e.path().filename() != "runs.csv") continue;
    ++files;
    std::ifstream in(e.path());
    std::string header, line;
    std::getline(in, header);
    std::vector<std::string> cols;
    std::stringstream hs(header);
    for (std::string c; std::getline(hs, c, ',');) cols.push_back(c);
    const auto col = [&](const std::string& n) {
      return static_cast<std::size_t>(std::find(cols.begin(), cols.end(), n) - cols.begin());
    };
    const std::size_t irise = col("ended_rising");
    ASSERT_LT(irise, cols.size()) << e.path();
    while (std::getline(in, line)) {
      std::vector<std::string> v;
      std::stringstream ls(line);
      for (std::string c; std::getline(ls, c, ',');) v.push_back(c);
      ++runs;
      // Under the robustness classes a controller can run away (K-OF under
      // a believed OCV 20 mV low rises until the 4 h cap; the EKF's current
      // tapers below C/20 while its voltage still climbs): the report counts
      // those charges. Every other charge, and every charge of the
      // recommended controller and the oracle, ends past its peak.
      const bool robustness = e.path().string().find("/robustness/") != std::string::npos;
      const std::string method = v[col("method")];
      if (robustness && method != "kdo" && method != "oracle") continue;
      EXPECT_EQ(v[irise], "0") << e.path() << ": " << line;
    }
  }
  EXPECT_GE(files, 6);
  EXPECT_GT(runs, 100);
  fs::remove_all(o.out_dir);
}

// Issue 31: a reading sets the belief of every scenario and, of S1, S3, S5,
// a fixed window (the stop rule `horizon`); the family is the declared one.
TEST(Protocol, AReadingSetsTheBeliefAndTheWindowsOfTheNamedScenarios) {
  PaperReading r;
  r.belief = BeliefReference::kAgedReference;
  r.window_s = {3000.0, 0.0, 2100.0};
  const Scenario s1 = apply_reading(builtin_scenario("S1"), r);
  EXPECT_EQ(s1.belief, BeliefReference::kAgedReference);
  EXPECT_EQ(s1.stop, StopRule::kHorizon);
  EXPECT_EQ(s1.horizon_s, 3000.0);
  const Scenario s3 = apply_reading(builtin_scenario("S3"), r);  // no window: its own rule
  EXPECT_EQ(s3.stop, builtin_scenario("S3").stop);
  EXPECT_EQ(s3.horizon_s, builtin_scenario("S3").horizon_s);
  EXPECT_EQ(s3.belief, BeliefReference::kAgedReference);
  EXPECT_EQ(apply_reading(builtin_scenario("S5"), r).horizon_s, 2100.0);
  Scenario other = builtin_scenario("S5");
  other.id = "S5-cold";  // not one of the three: the belief only
  const Scenario o = apply_reading(other, r);
  EXPECT_EQ(o.stop, other.stop);
  EXPECT_EQ(o.belief, BeliefReference::kAgedReference);
  EXPECT_EQ(describe_reading(r), "belief aged_reference; windows S1 3000 s, S3 stop rule, S5 2100 s");
  const PaperReading p = parse_reading("aged/w3000-0-2100");
  EXPECT_EQ(p.name, "aged/w3000-0-2100");
  EXPECT_EQ(p.belief, r.belief);
  EXPECT_EQ(p.window_s, r.window_s);
  EXPECT_EQ(parse_reading("true/w0-3800-0").belief, BeliefReference::kTrueCondition);
  for (const char* bad : {"aged/w3000-0", "aged/w3000-0-2100-5", "old/w1-2-3", "fresh/w10-3800-0", "fresh/w3800-3800-",
                          "fresh/w3800-3800-99999999", "fresh/w3800--1-0", "aged3000-0-2100"})
    EXPECT_TRUE(parse_reading(bad).name.empty()) << bad;
  // The family: 3 beliefs x 6 window sets, unique names; S3 CC-CV's t80 is a
  // training number exactly where S3 has a fixed window.
  const std::vector<PaperReading> f = paper_reading_family();
  ASSERT_EQ(f.size(), 57u);
  EXPECT_EQ(f.front().name, "fresh/w0-0-0");
  EXPECT_EQ(f.front().window_s, (std::array<double, 3>{0.0, 0.0, 0.0}));
  for (std::size_t i = 0; i < f.size(); ++i)
    for (std::size_t j = i + 1; j < f.size(); ++j) EXPECT_NE(f[i].name, f[j].name);
  for (const PaperReading& x : f) {
    std::size_t with_t80 = 0;
    for (const PaperFitTarget& t : paper_fit_targets("RW9", x)) with_t80 += t.use_t80;
    EXPECT_EQ(with_t80, x.window_s[1] > 0 ? 6u : 5u) << x.name;
  }
}

// Under a fixed S3 window of 3 800 s CC-CV cannot reach 80 %: 0.7 SOC at
// 0.5 C takes 0.7 x 3600 / 0.5 = 5 040 s, so its t80 is reported as the
// window, the paper's 3 800 s (A11); the window ends every method's charge.
TEST(Protocol, AFixedWindowEndsEveryChargeThereAndCapsCccvsT80) {
  const CellParams cell = builtin_cell("RW9", kLiteratureCellSet);
  PaperReading r;
  r.window_s = {0.0, 3800.0, 0.0};
  const Scenario s3 = apply_reading(builtin_scenario("S3"), r);
  const RunRecord c = run(cell, s3, "cccv");
  EXPECT_FALSE(c.reached_80);
  EXPECT_EQ(c.t80_s, 3800.0);
  EXPECT_EQ(c.end_s, 3800.0);
  const RunRecord k = run(cell, s3, "konly");
  EXPECT_NEAR(k.t80_s, 1680.0, 2.0);  // 0.7 x 3600 / 1.5: at I_max to 80 %
  EXPECT_EQ(k.end_s, 3800.0);         // and measured to the end of the window
  EXPECT_NEAR(run(cell, builtin_scenario("S3"), "cccv").t80_s, 5040.0, 5.0);
}

TEST(Protocol, PaperFitUnderAReadingRecoversKnownValuesAndItsGlobalStageIsDeterministic) {
  // Round trip as PaperFitRecoversKnownValuesFromItsOwnRows, with the rows
  // made and fitted under the aged-reference belief and fixed windows.
  const CellParams base = builtin_cell("RW9", kLiteratureCellSet);
  std::array<double, kPaperFitParams> truth = paper_fit_values(base);
  truth[0] *= 0.6;
  truth[3] *= 2.0;
  PaperFitOptions opt;
  opt.trials = 2;
  opt.max_evaluations = 300;
  for (const PaperReading& r : paper_reading_family())
    if (r.name == "aged/w3800-3800-2100") opt.reading = r;
  ASSERT_EQ(opt.reading.name, "aged/w3800-3800-2100");
  const std::vector<PaperFitTarget> rows = twin_rows(apply_paper_fit(base, truth), paper_fit_targets("RW9", opt.reading), opt);
  // The reading changes the rows: the same cell under krbms's reading gives other numbers.
  PaperFitOptions plain = opt;
  plain.reading = PaperReading{};
  const std::vector<PaperFitTarget> other = twin_rows(apply_paper_fit(base, truth), paper_fit_targets("RW9"), plain);
  EXPECT_GT(std::fabs(other[0].rmse_mv - rows[0].rmse_mv), 5.0);  // S1 CC-CV: to 80 % against a 3 800 s window
  std::array<double, kPaperFitParams> start = truth;
  for (int k = 0; k < kPaperFitParams; ++k) start[static_cast<std::size_t>(k)] *= (k % 2 ? 0.7 : 1.3);
  const PaperFitCell f = fit_cell_to_rows(base, rows, opt, &start);
  EXPECT_LT(f.cost, 1.0);
  EXPECT_NEAR(f.value[0] / truth[0], 1.0, 0.15);
  // A global stage (CRS2, seeded by base_seed) gives the same fit twice, no worse than its start's cost.
  opt.global_evaluations = 60;
  opt.max_evaluations = 20;
  const PaperFitCell g1 = fit_cell_to_rows(base, rows, opt, &start);
  const PaperFitCell g2 = fit_cell_to_rows(base, rows, opt, &start);
  EXPECT_EQ(g1.value, g2.value);
  EXPECT_EQ(g1.cost, g2.cost);
  EXPECT_GE(g1.evaluations, 60);
}

TEST(Protocol, PaperReadingsIdentifyEachReadingAndCountItsNumbers) {
  PaperReadingsOptions opt;
  opt.cells = {"RW9"};
  opt.trials = 2;
  opt.mpc_heldout_trials = 1;
  opt.fit.trials = 1;
  opt.fit.max_evaluations = 12;
  opt.lambda_grid = {1.0, 2.0, 1.0};
  std::vector<PaperReading> readings = paper_reading_family();
  readings.resize(2);  // fresh/w0-0-0 (the stop rule), fresh/w0-3800-0 (S3 capped)
  const auto res = compare_paper_readings(readings, opt);
  ASSERT_EQ(res.size(), 2u);
  for (const PaperReadingResult& r : res) {
    ASSERT_EQ(r.cells.size(), 1u);
    EXPECT_EQ(r.fit_cost, r.cells[0].cost);
    EXPECT_TRUE(r.lambda == 10.0 || r.lambda == 100.0) << r.lambda;
    EXPECT_TRUE(r.mpc.tuned);
    EXPECT_EQ(r.agreement.numbers.size(), 36u);  // RW9's 12 rows x 3 numbers
    std::size_t sum = 0;
    for (const char* m : {"cccv", "mpc", "konly", "kr"}) {
      const auto c = agreement_of_method(r.agreement, m);
      EXPECT_EQ(c.second, 9u) << m;
      sum += c.first;
    }
    EXPECT_EQ(sum, r.agreement.within);
  }
  // The reading reached the grid: S3 CC-CV's t80 is 5 040 s under the stop rule, the 3 800 s window under w0-3800-0.
  auto t80 = [](const PaperReadingResult& r) {
    for (const PaperComparison& c : r.rows)
      if (c.paper.scenario == "S3" && c.paper.method == "cccv" && c.trials) return c.t80_s.mean;
    return std::nan("");
  };
  EXPECT_NEAR(t80(res[0]), 5040.0, 60.0);
  EXPECT_EQ(t80(res[1]), 3800.0);
  const std::string md = paper_readings_md(res, opt);
  EXPECT_NE(md.find("| fresh/w0-3800-0 | fresh_reference | rule / 3800 / rule |"), std::string::npos) << md;
  EXPECT_NE(md.find("Table 3 numbers are within tolerance"), std::string::npos) << md;
  EXPECT_THROW(compare_paper_readings({}, opt), UsageError);
  opt.cells.clear();
  EXPECT_THROW(compare_paper_readings(readings, opt), UsageError);
}

TEST(Protocol, AnUnknownReadingIsRefusedNamingTheChoices) {
  const std::string cmd = std::string(KRBMS_CLI) + " fit-paper --reading nonsense --out /dev/null 2>&1";
  FILE* p = ::popen(cmd.c_str(), "r");
  ASSERT_NE(p, nullptr);
  std::string err;
  char buf[512];
  while (std::fgets(buf, sizeof buf, p)) err += buf;
  const int st = ::pclose(p);
  EXPECT_NE(WEXITSTATUS(st), 0);
  EXPECT_NE(err.find("--reading 'nonsense'"), std::string::npos) << err;
  EXPECT_NE(err.find("aged/w3800-3800-2100"), std::string::npos) << err;
}

TEST(Protocol, PaperReadingsCommandReproducesARowOfTheCheckedInStudy) {
#if defined(KRBMS_PROTOCOL_ASAN)
  GTEST_SKIP() << "a reading's fits and grid take ~8 s in Release; the sanitized build checks the small study";
#else
  // docs/paper_readings.md is `krbms paper-readings --trials 20` (57
  // readings, ~8 min): one reading of it, regenerated, gives its row verbatim.
  const std::string out = (fs::temp_directory_path() / ("krbms_readings_" + std::to_string(::getpid()) + ".md")).string();
  const std::string cmd = std::string(KRBMS_CLI) + " paper-readings --readings aged/w3800-3800-2100 --quiet --out " + out +
                          " > /dev/null";
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  const std::string got = read_text_file(out), doc = read_text_file(std::string(KRBMS_SOURCE_DIR) + "/docs/paper_readings.md");
  const std::size_t at = got.find("| aged/w3800-3800-2100 |");
  ASSERT_NE(at, std::string::npos) << got;
  const std::string row = got.substr(at, got.find('\n', at) - at + 1);
  EXPECT_NE(doc.find(row), std::string::npos) << "docs/paper_readings.md no longer has the row\n" << row
                                              << "regenerate it with krbms paper-readings --out docs/paper_readings.md";
  EXPECT_EQ(got.substr(0, got.find("\n\n")), doc.substr(0, doc.find("\n\n")));  // the same description
  fs::remove(out);
#endif
}

TEST(Protocol, AChargeThatFailsInsideThePaperFitIsReportedWithTheValuesItRanAt) {
  // A cell whose OCV ends at 4.14 V: no SOC reaches 4.20 V at rest, so K-only
  // under the stop rule charges on past full until the plant leaves its
  // physical range (SOC 250 %), and the simulator refuses it. The fit says
  // which charge and at which values, not NLopt's bare "nlopt failure".
  CellParams cell = builtin_cell("RW9", kLiteratureCellSet);
  for (std::size_t k = 0; k < cell.ocv.soc.size(); ++k)
    if (cell.ocv.soc[k] > 0.5) cell.ocv.v_volt[k] -= 0.06 * std::min(1.0, (cell.ocv.soc[k] - 0.5) / 0.3);
  ASSERT_LT(cell.ocv.v_volt.back(), 4.2);
  PaperFitOptions opt;
  opt.trials = 1;
  opt.max_evaluations = 10;
  for (int global : {0, 20}) {
    opt.global_evaluations = global;
    try {
      fit_cell_to_rows(cell, paper_fit_targets("RW9"), opt);
      FAIL() << "no exception";
    } catch (const InputError& e) {
      const std::string m = e.what();
      EXPECT_NE(m.find("fit-paper: cell RW9: a charge failed at r0_ohm = "), std::string::npos) << m;
      EXPECT_NE(m.find("heat_capacity_j_per_k = "), std::string::npos) << m;
      EXPECT_NE(m.find("physical range"), std::string::npos) << m;
      EXPECT_EQ(m.find("nlopt failure"), std::string::npos) << m;
    }
  }
}

}  // namespace
}  // namespace krbms
