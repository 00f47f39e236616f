// Monte-Carlo engine: determinism across threads, shards + merge, pairing,
// outputs with the documented columns, bad input.
#include <gtest/gtest.h>

#include <filesystem>
#include <nlohmann/json.hpp>

#include "krbms/sim/error.hpp"
#include "krbms/study/grid.hpp"
#include "krbms/io/atomic_file.hpp"
#include "krbms/io/toml_io.hpp"
#include <unistd.h>
#include "krbms/sim/builtin_cells.hpp"
#include "krbms/report/grid_report.hpp"
#include "krbms/report/records.hpp"
#include "text_files.hpp"

namespace krbms {
namespace {

namespace fs = std::filesystem;

GridConfig mini(std::vector<std::string> methods = {"cccv", "konly", "kr"}) {
  GridConfig c;
  c.cells = {builtin_cell("RW9"), builtin_cell("RW20")};
  for (const char* s : {"S1", "S5"}) {
    Scenario sc = builtin_scenario(s);
    sc.horizon_s = 1800;  // short window: the test is about the engine
    c.scenarios.push_back(sc);
  }
  c.methods = std::move(methods);
  c.trials = 3;
  c.base_seed = 7;
  return c;
}

std::string grid_dir(const std::string& name) {
  const fs::path p = fs::temp_directory_path() / ("krbms_grid_test_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(p);
  return p.string();
}

using krbms::test::first_line;

TEST(Grid, TasksEnumerateCellScenarioMethodTrialInOrder) {
  const GridConfig c = mini();
  const auto t = grid_tasks(c);
  ASSERT_EQ(t.size(), 2u * 2u * 3u * 3u);
  EXPECT_EQ(t[0].trial, 0u);
  EXPECT_EQ(t[1].trial, 1u);
  EXPECT_EQ(t[3].method, 1u);
  EXPECT_EQ(t[9].scenario, 1u);
  EXPECT_EQ(t[18].cell, 1u);
  for (size_t k = 0; k < t.size(); ++k) EXPECT_EQ(t[k].index, k);
}

TEST(Grid, OneAndTwoThreadsGiveByteIdenticalRuns) {
  GridConfig a = mini(), b = mini();
  a.threads = 1;
  b.threads = 2;
  EXPECT_EQ(runs_csv(run_grid(a)), runs_csv(run_grid(b)));
}

TEST(Grid, ChangingTheMethodListChangesNoRow) {
  const auto all = run_grid(mini({"cccv", "konly", "kr"}));
  const auto only = run_grid(mini({"kr"}));
  std::vector<RunRecord> kr_rows;
  for (const auto& r : all)
    if (r.method == "kr") kr_rows.push_back(r);
  EXPECT_EQ(runs_csv(kr_rows), runs_csv(only));
}

/// run_grid with reuse, and the number of charges it simulated (the total
/// its progress callback reports).
std::pair<std::vector<RunRecord>, std::size_t> run_reusing(const GridConfig& cfg, const RunReuse& reuse) {
  std::size_t total = 0;
  auto runs = run_grid(cfg, reuse, [&total](std::size_t, std::size_t n) { total = n; });
  return {runs, total};
}

TEST(Grid, ReusedChargesAreBitIdenticalAndOnlyExactRepeatsAreReused) {
  GridConfig main_cfg = mini({"konly", "kr"});
  main_cfg.cells = {builtin_cell("RW9")};
  main_cfg.scenarios.resize(1);  // S1
  main_cfg.trials = 2;
  const auto main_runs = run_grid(main_cfg);
  const RunReuse reuse{&main_cfg, &main_runs, {}};

  // Overlaps the main grid in RW9 x S1 x {konly, kr} x trials {0, 1} only.
  GridConfig cfg = mini({"kr", "mpc", "konly"});  // RW9, RW20 x S1, S5 x 3 trials
  const std::size_t all = 2 * 2 * 3 * 3, repeats = 1 * 1 * 2 * 2;
  const auto [reused, simulated] = run_reusing(cfg, reuse);
  EXPECT_EQ(simulated, all - repeats);
  EXPECT_EQ(runs_csv(reused), runs_csv(run_grid(cfg)));  // the same bytes as simulating everything

  // Anything that changes the charge disables the reuse for it.
  GridConfig p = cfg;
  p.params.kr.lambda = 0.2;  // any parameter, even of a method only the main grid's kr uses
  EXPECT_EQ(run_reusing(p, reuse).second, all);
  GridConfig s = cfg;
  s.base_seed = 8;
  EXPECT_EQ(run_reusing(s, reuse).second, all);
  GridConfig c = cfg;
  c.cells[0].ha_w_per_k *= 1.01;  // same name, another cell
  EXPECT_EQ(run_reusing(c, reuse).second, all);
  GridConfig h = cfg;
  h.scenarios[0].horizon_s = 1200;  // same id, another scenario
  EXPECT_EQ(run_reusing(h, reuse).second, all);
  GridConfig sharded = main_cfg;  // an incomplete earlier grid is not used at all
  sharded.shard_count = 2;
  EXPECT_EQ(run_reusing(cfg, RunReuse{&sharded, &main_runs, {}}).second, all);
}

TEST(Grid, ChargesAreReusedFromEveryEarlierGridInOrder) {
  // Two earlier grids: the main one (RW9 x S1) and an experiment's (RW20 x
  // S5, with a 'kr' of other parameters that must not be taken).
  GridConfig a = mini({"konly", "kr"});
  a.cells = {builtin_cell("RW9")};
  a.scenarios.resize(1);
  a.trials = 2;
  const auto a_runs = run_grid(a);
  GridConfig b = mini({"konly"});
  b.cells = {builtin_cell("RW20")};
  b.scenarios = {b.scenarios[1]};
  const auto b_runs = run_grid(b);
  GridConfig other = b;
  other.methods = {"kr"};
  other.params.kr.lambda = 0.3;
  const auto other_runs = run_grid(other);
  RunReuse reuse{&a, &a_runs, {{&other, &other_runs}, {&b, &b_runs}}};
  const GridConfig cfg = mini({"kr", "konly"});  // RW9, RW20 x S1, S5 x 3 trials
  const std::size_t all = 2 * 2 * 2 * 3, from_a = 2 * 2, from_b = 3;
  const auto [runs, simulated] = run_reusing(cfg, reuse);
  EXPECT_EQ(simulated, all - from_a - from_b);
  EXPECT_EQ(runs_csv(runs), runs_csv(run_grid(cfg)));
}

TEST(Grid, ChargesSharingANoiseTapeEqualTheChargesRunAlone) {
  // Methods of one trial share a seed (one tape); trials, cells and an
  // explicit noise seed do not; a group may mix horizons (the tape is as long
  // as its longest charge). Each result must equal simulate() alone, on one
  // thread or two.
  std::vector<SimRequest> reqs;
  for (const char* cell : {"RW9", "RW20"})
    for (std::uint64_t trial = 0; trial < 2; ++trial)
      for (const char* m : {"kr", "konly", "oracle", "ekf"}) {
        SimRequest r;
        r.cell = builtin_cell(cell);
        r.scenario = builtin_scenario("S3");
        r.scenario.horizon_s = std::string(m) == "konly" ? 900 : 1500;
        r.method = m;
        r.trial = trial;
        r.base_seed = 11;
        reqs.push_back(r);
      }
  reqs[5].noise_seed = 77;  // alone in its group
  std::vector<RunRecord> alone;
  for (const auto& r : reqs) alone.push_back(simulate(r).record);
  for (unsigned threads : {1u, 2u}) {
    std::vector<RunRecord> shared(reqs.size());
    std::vector<int> calls(reqs.size(), 0);
    run_charges(reqs, threads, [&](std::size_t k, SimResult&& r) {
      shared[k] = r.record;
      ++calls[k];
    });
    EXPECT_EQ(runs_csv(shared), runs_csv(alone)) << threads;
    EXPECT_EQ(calls, std::vector<int>(reqs.size(), 1));
  }
  EXPECT_NE(runs_csv({alone[5]}), runs_csv({alone[4]}));  // the explicit seed did change that charge's noise
}

TEST(Grid, TracedChargesKeepTheirRecordsAndAreNeverReused) {
  GridConfig cfg = mini({"konly", "kr"});
  const auto plain = run_grid(cfg);
  const RunReuse reuse{&cfg, &plain, {}};  // everything could be reused...
  GridTraces traces;
  traces.want = [](const GridTask& t) { return t.cell == 1 && t.trial == 2; };
  std::size_t simulated = 0;
  const auto runs = run_grid(cfg, reuse, [&](std::size_t, std::size_t n) { simulated = n; }, nullptr, &traces);
  EXPECT_EQ(runs_csv(runs), runs_csv(plain));
  EXPECT_EQ(simulated, 2u * 2u);  // ...except the traced charges: 2 scenarios x 2 methods
  ASSERT_EQ(traces.rows.size(), 4u);
  for (const auto& t : grid_tasks(cfg)) {
    if (!traces.want(t)) continue;
    SimRequest req;
    req.cell = cfg.cells[t.cell];
    req.scenario = cfg.scenarios[t.scenario];
    req.method = cfg.methods[t.method];
    req.trial = t.trial;
    req.base_seed = cfg.base_seed;
    req.record_trace = true;
    const auto want = simulate(req).trace;
    const auto& got = traces.rows.at(t.index);
    ASSERT_EQ(got.size(), want.size());
    ASSERT_EQ(got.size(), simulate(req).record.steps);  // the charge's own length (its stop rule)
    for (std::size_t k = 0; k < got.size(); ++k) ASSERT_EQ(got[k].current_a, want[k].current_a) << k;
    EXPECT_EQ(got.back().v_true_volt, want.back().v_true_volt);
  }
}

TEST(Grid, EveryRowReplaysAloneFromItsSeed) {
  GridConfig c = mini({"kr"});
  const auto runs = run_grid(c);
  const RunRecord& r = runs[4];
  SimRequest req;
  req.cell = builtin_cell(r.cell);
  for (const auto& s : c.scenarios)
    if (s.id == r.scenario) req.scenario = s;
  req.method = r.method;
  req.noise_seed = r.seed;
  RunRecord replay = simulate(req).record;
  replay.trial = r.trial;  // the trial index is bookkeeping; everything measured must match
  EXPECT_EQ(runs_csv({replay}), runs_csv({r}));
}

TEST(Grid, TwoShardsMergedEqualTheUnshardedRun) {
  const GridConfig full = mini();
  MpcTuning tu;
  const std::string d_full = grid_dir("full"), d0 = grid_dir("s0"), d1 = grid_dir("s1"), d_m = grid_dir("merged");
  write_grid_outputs(d_full, grid_config_json(full, tu), full, run_grid(full), tu);
  for (size_t i = 0; i < 2; ++i) {
    GridConfig s = mini();
    s.shard_index = i;
    s.shard_count = 2;
    const auto runs = run_grid(s);
    EXPECT_EQ(runs.size(), 18u);
    write_grid_outputs(i ? d1 : d0, grid_config_json(s, tu), s, runs, tu);
  }
  merge_grids({d1, d0}, d_m);  // any order
  for (const char* f : {"runs.csv", "summary.csv", "tests.csv", "grid.json", "table.md"})
    EXPECT_EQ(read_text_file(d_full + "/" + f), read_text_file(d_m + "/" + f)) << f;
  EXPECT_THROW(merge_grids({d0}, grid_dir("incomplete")), InputError);      // a shard is missing
  EXPECT_THROW(merge_grids({d0, d0}, grid_dir("dup")), InputError);         // the same shard twice
  EXPECT_THROW(merge_grids({d_full, d0}, grid_dir("mixed")), InputError);   // not shards of one run
  fs::remove_all(d_full); fs::remove_all(d0); fs::remove_all(d1); fs::remove_all(d_m);
}

TEST(Grid, MergeRejectsMalformedShardFiles) {
  const std::string d = grid_dir("bad");
  fs::create_directories(d);
  write_file_atomic(d + "/grid.json", "{ not json");
  try {
    merge_grids({d}, grid_dir("bad_out"));
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("grid.json"), std::string::npos) << e.what();
  }
  write_file_atomic(d + "/grid.json", R"({"version": "something-else"})");
  EXPECT_THROW(merge_grids({d}, grid_dir("bad_out")), InputError);
  EXPECT_THROW(merge_grids({grid_dir("does_not_exist")}, grid_dir("bad_out")), InputError);
  fs::remove_all(d);
}

TEST(Grid, MiniGridWritesEveryFileWithTheDocumentedColumns) {
  GridConfig c = mini({"cccv", "mpc", "konly", "kr"});
  c.trials = 2;
  c.compare = {{"mpc", "cccv"}};
  MpcTuning tu;
  const std::string d = grid_dir("files");
  const auto runs = run_grid(c);
  write_grid_outputs(d, grid_config_json(c, tu), c, runs, tu);
  EXPECT_EQ(first_line(read_text_file(d + "/runs.csv")),
            "cell,scenario,method,trial,seed,t80_s,reached_80,ov_mV,rmse_mV,throughput_ah,final_soc,peak_temp_c,"
            "time_above_s,mean_abs_r_a,max_abs_r_a,end_s,peak_to_end_s,ended_rising,refits,refit_failures,bad_inputs,steps,invalid_current_steps");
  EXPECT_EQ(first_line(read_text_file(d + "/summary.csv")), "cell,scenario,method,metric,n,mean,std,ci95_lo,ci95_hi,min,max");
  const std::string tests = read_text_file(d + "/tests.csv");
  EXPECT_EQ(first_line(tests),
            "cell,scenario,method_a,method_b,metric,n,mean_a,mean_b,mean_diff,sd_diff,t,p,cohen_d,rel_change_pct");
  EXPECT_NE(tests.find("RW9,S5,kr,konly,ov_mV,2,"), std::string::npos);
  EXPECT_NE(tests.find("RW20,S1,mpc,cccv,t80_s,2,"), std::string::npos);  // the --compare pair
  const auto j = nlohmann::json::parse(read_text_file(d + "/grid.json"));
  for (const char* k : {"version", "config", "runs", "summary", "tests"}) EXPECT_TRUE(j.contains(k)) << k;
  EXPECT_EQ(j["runs"].size(), runs.size());
  EXPECT_EQ(j["runs"][0]["cell"], "RW9");
  EXPECT_TRUE(j["runs"][0].contains("ov_mV"));
  EXPECT_TRUE(j["tests"][0].contains("cohen_d"));
  EXPECT_TRUE(j["config"].contains("seed_schedule"));
  const std::string table = read_text_file(d + "/table.md");
  EXPECT_NE(table.find("## S1"), std::string::npos);
  EXPECT_NE(table.find("| K-R |"), std::string::npos);
  EXPECT_NE(table.find("Paired tests: K-R vs K-only"), std::string::npos);
  // Nothing half-written is left behind.
  for (const auto& e : fs::directory_iterator(d)) EXPECT_EQ(e.path().string().find(".tmp."), std::string::npos);
  fs::remove_all(d);
}

TEST(Grid, SummaryAndTestsAgreeWithTheRuns) {
  GridConfig c = mini({"konly", "kr"});
  const auto runs = run_grid(c);
  const auto sum = summarize_runs(runs, c);
  const auto tests = paired_tests(runs, c);
  // Recompute one mean and one paired difference by hand from the records.
  double m = 0, d = 0;
  for (const auto& r : runs)
    if (r.cell == "RW20" && r.scenario == "S5") {
      if (r.method == "kr") m += r.ov_mv / 3, d += r.ov_mv / 3;
      else d -= r.ov_mv / 3;
    }
  bool found_s = false, found_t = false;
  for (const auto& s : sum)
    if (s.cell == "RW20" && s.scenario == "S5" && s.method == "kr" && s.metric == "ov_mV") {
      EXPECT_NEAR(s.s.mean, m, 1e-9);
      EXPECT_EQ(s.s.n, 3u);
      found_s = true;
    }
  for (const auto& t : tests)
    if (t.cell == "RW20" && t.scenario == "S5" && t.metric == "ov_mV") {
      EXPECT_EQ(t.method_a, "kr");
      EXPECT_EQ(t.method_b, "konly");
      EXPECT_NEAR(t.t.mean_diff, d, 1e-9);
      found_t = true;
    }
  EXPECT_TRUE(found_s && found_t);
}

TEST(Grid, RejectsBadConfigurations) {
  GridConfig c = mini();
  c.trials = 0;
  EXPECT_THROW(validate(c), UsageError);
  c = mini({"kr", "bogus"});
  EXPECT_THROW(validate(c), UsageError);
  c = mini();
  c.shard_index = 2;
  c.shard_count = 2;
  EXPECT_THROW(validate(c), UsageError);
  c = mini();
  c.cells.push_back(builtin_cell("RW9"));
  EXPECT_THROW(validate(c), UsageError);
  c = mini();
  c.scenarios[0].soh = 2.0;
  EXPECT_THROW(validate(c), InputError);
}

TEST(MpcTuning, PicksTheLowestOvershootAmongCandidatesAsFastAsCccv) {
  const MpcTuning tu = tune_mpc({builtin_cell("RW9")}, builtin_scenario("S1"), 1, 1, 2);
  ASSERT_EQ(tu.candidates.size(), 30u);
  EXPECT_TRUE(tu.tuned);
  EXPECT_NE(tu.heldout_base_seed, 1u);  // held-out seeds are not the evaluation seeds
  bool any_feasible = false;
  for (const auto& c : tu.candidates) {
    if (c.t80_s > tu.cccv_t80_s) continue;
    any_feasible = true;
    EXPECT_GE(c.ov_mv, tu.s1_ov_mv);
  }
  EXPECT_EQ(tu.feasible, any_feasible);
  if (tu.feasible) {
    EXPECT_LE(tu.s1_t80_s, tu.cccv_t80_s);
  }
}

}  // namespace
}  // namespace krbms
