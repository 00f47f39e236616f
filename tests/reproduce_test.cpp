// Experiments, figures and the reproduction report on a tiny configuration.
#include <gtest/gtest.h>
#include <fmt/format.h>

#include <atomic>
#include <chrono>
#include <filesystem>
#include <functional>
#include <stdexcept>
#include <thread>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <unistd.h>

#include "krbms/control/controllers.hpp"
#include "krbms/report/experiment_report.hpp"
#include "krbms/report/experiment_tables.hpp"
#include "krbms/report/fault_report.hpp"
#include "krbms/sim/controller_factory.hpp"
#include "krbms/sim/error.hpp"
#include "krbms/study/claims.hpp"
#include "krbms/study/experiments.hpp"
#include "krbms/study/grid.hpp"
#include "krbms/io/toml_io.hpp"
#include "krbms/sim/builtin_cells.hpp"
#include "krbms/study/parallel.hpp"
#include "krbms/report/figures.hpp"
#include "krbms/report/records.hpp"
#include "krbms/jobs/reproduce.hpp"
#include "krbms/base/rng.hpp"
#include "text_files.hpp"

namespace krbms {
namespace {

namespace fs = std::filesystem;

std::string repro_dir(const std::string& name) {
  const fs::path p = fs::temp_directory_path() / ("krbms_repro_test_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(p);
  return p.string();
}

ExperimentSettings tiny() {
  ExperimentSettings s;
  for (const auto& n : builtin_cell_names()) s.cells.push_back(builtin_cell(n));
  s.trials = 2;
  s.horizon_s = 1500;
  return s;
}

using krbms::test::first_line_of;

TEST(ParallelFor, RunsEveryJobExactlyOnceOnAnyThreadCount) {
  for (unsigned threads : {1u, 2u, 7u}) {
    std::vector<std::atomic<int>> runs(100);
    parallel_for(runs.size(), threads, [&](std::size_t k) { runs[k].fetch_add(1); });
    for (std::size_t k = 0; k < runs.size(); ++k) EXPECT_EQ(runs[k].load(), 1) << k << " on " << threads;
  }
}

TEST(ParallelFor, RethrowsAJobsExceptionAndStopsHandingOutJobs) {
  std::atomic<int> started{0};
  // One worker takes the jobs in order: after job 3 fails it takes no other.
  EXPECT_THROW(parallel_for(1000, 1,
                            [&](std::size_t k) {
                              started.fetch_add(1);
                              if (k == 3) throw std::runtime_error("job 3");
                            }),
               std::runtime_error);
  EXPECT_EQ(started.load(), 4);
  std::atomic<bool> cancel{true};
  EXPECT_THROW(parallel_for(10, 2, [](std::size_t) {}, {}, &cancel), InputError);
}

TEST(FirstError, KeepsTheFirstExceptionOnly) {
  FirstError e;
  EXPECT_FALSE(e.failed());
  EXPECT_NO_THROW(e.rethrow());
  try { throw std::runtime_error("first"); } catch (...) { e.capture(); }
  try { throw std::logic_error("second"); } catch (...) { e.capture(); }
  EXPECT_TRUE(e.failed());
  try {
    e.rethrow();
    FAIL() << "no exception";
  } catch (const std::runtime_error& x) {
    EXPECT_STREQ(x.what(), "first");
  }
}

TEST(BackgroundJobs, RunsEveryJobOnceAndFinishWaitsForThem) {
  std::atomic<int> ran{0};
  std::atomic<bool> slow_done{false};
  BackgroundJobs bg;
  bg.push({[&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    slow_done = true;
    ++ran;
  }});
  std::vector<std::function<void()>> more(20, [&] { ++ran; });
  bg.push(more);
  bg.finish();
  EXPECT_TRUE(slow_done.load());
  EXPECT_EQ(ran.load(), 21);
}

TEST(BackgroundJobs, FinishRethrowsTheFirstError) {
  BackgroundJobs bg;
  bg.push({[] { throw InputError("gnuplot failed on fig1"); }});
  try {
    bg.finish();
    FAIL() << "no exception";
  } catch (const InputError& e) {
    EXPECT_STREQ(e.what(), "gnuplot failed on fig1");
  }
}

TEST(BackgroundJobs, DestroyedUnfinishedItDropsTheQueuedJobs) {
  std::atomic<int> ran{0};
  {
    BackgroundJobs bg;
    bg.push({[&] {
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
      ++ran;
    }});
    std::this_thread::sleep_for(std::chrono::milliseconds(20));  // the worker is inside the slow job
    bg.push(std::vector<std::function<void()>>(50, [&] { ++ran; }));
  }  // an exception between push and finish ends here
  EXPECT_LE(ran.load(), 1);
}

TEST(Experiments, EachWritesWellFormedOutputs) {
  const ExperimentSettings s = tiny();
  for (const auto& name : experiment_names()) {
    const ExperimentResult res = run_experiment(name, s);
    const ExperimentOutput& out = output_of(res);
    EXPECT_EQ(out.name, name);
    ASSERT_FALSE(out.parts.empty()) << name;
    const std::string d = repro_dir(name);
    write_experiment(d, res, MpcTuning{});
    for (const auto& p : out.parts) {
      const std::string pd = p.name.empty() ? d : d + "/" + p.name;
      EXPECT_EQ(first_line_of(pd + "/runs.csv").substr(0, 37), "cell,scenario,method,trial,seed,t80_s") << name;
      EXPECT_EQ(first_line_of(pd + "/summary.csv"), "cell,scenario,method,metric,n,mean,std,ci95_lo,ci95_hi,min,max") << name;
      EXPECT_EQ(first_line_of(pd + "/tests.csv").substr(0, 40), "cell,scenario,method_a,method_b,metric,n") << name;
      const auto g = nlohmann::json::parse(read_text_file(pd + "/grid.json", limits::kMaxJsonBytes));
      EXPECT_EQ(g["runs"].size(), p.runs.size()) << name;
      // Every run finished with a bounded current at every step.
      for (const auto& r : p.runs) EXPECT_EQ(r.invalid_current_steps, 0u) << name;
    }
    const auto j = nlohmann::json::parse(read_text_file(d + "/" + name + ".json", limits::kMaxJsonBytes));
    EXPECT_EQ(j["experiment"], name);
    if (name == "robustness") {  // the columns issue 17 names, in its order
      EXPECT_EQ(first_line_of(d + "/robustness.csv").substr(0, 84),
                "cell,scenario,mismatch,method,trials,mean_ov_mV,p95_ov_mV,t80_s,t80_over_oracle,goal");
    }
    EXPECT_TRUE(j["results"].is_object()) << name;
    EXPECT_NE(read_text_file(d + "/table.md").find("|---|"), std::string::npos) << name;
    fs::remove_all(d);
  }
  EXPECT_THROW(run_experiment("nope", s), UsageError);
  // An unknown name is reported as such, with the names, whatever the settings.
  const ExperimentSettings defaults;  // named: g++ 12 warns (maybe-uninitialized) on a temporary
  try {
    run_experiment("nope", defaults);
    FAIL() << "no exception";
  } catch (const UsageError& e) {
    EXPECT_NE(std::string(e.what()).find("unknown experiment 'nope' (experiments: crosscell, mismatch"), std::string::npos)
        << e.what();
  }
  EXPECT_THROW(run_experiment("noise", defaults), UsageError);  // no cells
  ReproduceOptions o;
  o.only = {"nope"};
  o.out_dir = repro_dir("only_nope");
  try {
    reproduce(o);
    FAIL() << "no exception";
  } catch (const UsageError& e) {
    EXPECT_NE(std::string(e.what()).find("unknown experiment 'nope'"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(o.out_dir));  // rejected before anything is written
}

TEST(Experiments, SweepVariantsCarryTheirLevelAndOwnSeeds) {
  const ExperimentSettings s = tiny();
  const MismatchResult m = std::get<MismatchResult>(run_experiment("mismatch", s));
  std::set<std::string> ids;
  for (const auto& sc : m.parts[0].grid.scenarios) ids.insert(sc.id);
  EXPECT_TRUE(ids.count("S5-m50"));
  for (const auto& sc : m.parts[0].grid.scenarios)
    if (sc.id == "S3-m10") {
      EXPECT_EQ(sc.mismatch, 0.10);
    }
  // RW9 and RW20 only.
  ASSERT_EQ(m.parts[0].grid.cells.size(), 2u);
  EXPECT_EQ(m.parts[0].grid.cells[1].name, "RW20");
}

TEST(Experiments, ExtraMethodsRunBesideThePapersOnTheSameSeeds) {
  ExperimentSettings s = tiny();
  const DriftResult plain = std::get<DriftResult>(run_experiment("drift", s));
  s.extra_methods = {"kof", "kr"};  // kr is already there: not run twice
  const DriftResult more = std::get<DriftResult>(run_experiment("drift", s));
  std::size_t kof = 0, kr_plain = 0, kr_more = 0;
  for (const auto& r : more.parts[0].runs) {
    kof += r.method == "kof";
    kr_more += r.method == "kr";
  }
  for (const auto& r : plain.parts[0].runs) kr_plain += r.method == "kr";
  EXPECT_EQ(kr_more, kr_plain);
  EXPECT_EQ(kof, kr_plain);
  // The paper's rows and the table are unchanged: the same seeds and results.
  EXPECT_EQ(table_md(more), table_md(plain));
  for (const auto& a : plain.parts[0].runs)
    for (const auto& b : more.parts[0].runs)
      if (a.method == b.method && a.cell == b.cell && a.scenario == b.scenario && a.trial == b.trial) {
        EXPECT_EQ(a.seed, b.seed);
        EXPECT_EQ(a.ov_mv, b.ov_mv);
      }
}

TEST(Experiments, ASweepsBaseLevelIsTheScenarioItselfWithTheMainGridsSeeds) {
  const Scenario s1 = builtin_scenario("S1");
  const Scenario same = scenario_variant(s1, "n1", [](Scenario& x) { x.noise_scale = 1.0; });
  EXPECT_EQ(same.id, "S1");
  EXPECT_TRUE(identical(same, s1));
  EXPECT_EQ(scenario_variant(s1, "n2", [](Scenario& x) { x.noise_scale = 2.0; }).id, "S1-n2");
  // The noise experiment's x1 rows are then exactly the plain grid's S1 rows.
  ExperimentSettings s = tiny();
  s.cells = {builtin_cell("RW9")};
  const NoiseResult x = std::get<NoiseResult>(run_experiment("noise", s));
  GridConfig plain;
  plain.cells = s.cells;
  plain.scenarios = {s1};
  plain.scenarios[0].horizon_s = s.horizon_s;
  plain.methods = {"konly", "kr"};
  plain.trials = s.trials;
  plain.base_seed = s.base_seed;
  plain.params = s.params;
  std::vector<RunRecord> x1;
  for (const auto& r : x.parts[0].runs)
    if (r.scenario == "S1") x1.push_back(r);
  EXPECT_EQ(runs_csv(x1), runs_csv(run_grid(plain)));
}

TEST(Crosscell, EachSplitHoldsEveryMethodInGridOrderAndTheOnlineRowsAreThePlainGrids) {
  // Online K-R and extra methods run apart from kr_frozen (they do not read
  // the frozen weights); the part must still be one grid in grid_tasks order,
  // with the methods kr, kr_frozen, extras, and its online rows must be the
  // rows of a plain grid with the experiment's parameters.
  ExperimentSettings s = tiny();
  s.trials = 2;
  s.extra_methods = {"konly"};
  const CrosscellResult x = std::get<CrosscellResult>(run_experiment("crosscell", s));
  for (const ExperimentPart& p : x.parts) {
    ASSERT_EQ(p.grid.methods, (std::vector<std::string>{"kr", "kr_frozen", "konly"}));
    EXPECT_EQ(p.grid.params.frozen_w2.size(), 16u);
    const auto tasks = grid_tasks(p.grid);
    ASSERT_EQ(p.runs.size(), tasks.size());
    for (std::size_t k = 0; k < tasks.size(); ++k) {
      EXPECT_EQ(p.runs[k].cell, p.grid.cells[tasks[k].cell].name) << k;
      EXPECT_EQ(p.runs[k].scenario, p.grid.scenarios[tasks[k].scenario].id) << k;
      EXPECT_EQ(p.runs[k].method, p.grid.methods[tasks[k].method]) << k;
      EXPECT_EQ(p.runs[k].trial, tasks[k].trial) << k;
    }
    GridConfig plain = p.grid;
    plain.methods = {"kr", "konly"};
    plain.compare.clear();  // kr_frozen:kr names a method the plain grid does not run (refused, issue 19)
    plain.params = s.params;
    const auto want = run_grid(plain);
    std::vector<RunRecord> got;
    for (const auto& r : p.runs)
      if (r.method != "kr_frozen") got.push_back(r);
    std::vector<RunRecord> want_sorted;  // the same rows in the part's order (cell, scenario, method, trial)
    for (const auto& r : p.runs)
      if (r.method != "kr_frozen")
        for (const auto& w : want)
          if (w.cell == r.cell && w.scenario == r.scenario && w.method == r.method && w.trial == r.trial)
            want_sorted.push_back(w);
    EXPECT_EQ(runs_csv(got), runs_csv(want_sorted));
  }
}

TEST(Crosscell, FrozenControllerNeverTrainsAndUsesTheOfflineWeights) {
  ExperimentSettings s = tiny();
  const CrosscellResult x = std::get<CrosscellResult>(run_experiment("crosscell", s));
  ASSERT_EQ(x.parts.size(), 3u);
  ASSERT_EQ(x.splits.size(), 3u);
  for (const auto& sp : x.splits) {
    EXPECT_GT(sp.pairs, 0u);
    EXPECT_EQ(sp.weights.size(), 16u);
  }
  for (const auto& p : x.parts)
    for (const auto& r : p.runs) {
      if (r.method == "kr_frozen") {
        EXPECT_EQ(r.refits, 0u);  // no training on the test cells
      } else {
        EXPECT_GT(r.refits, 0u);
      }
    }
  // The weights used are the offline fit of exactly the pooled training pairs:
  // refit them independently from the same charges and compare.
  std::vector<TrainingSample> pooled;
  for (const char* c : {"RW9", "RW3"})
    for (const auto& sc : builtin_scenarios()) {
      SimRequest req;
      req.cell = builtin_cell(c);
      req.scenario = sc;
      req.scenario.horizon_s = s.horizon_s;
      req.method = "kr";
      std::uint64_t seed = s.base_seed ^ 0x545241494EULL;
      req.base_seed = splitmix64(seed);
      req.sample_sink = &pooled;
      simulate(req);
    }
  EXPECT_EQ(pooled.size(), x.splits[0].pairs);
  const auto w = fit_offline_weights(pooled, KrConfig<double>{});
  const auto used = x.splits[0].weights;
  for (size_t k = 0; k < 16; ++k) EXPECT_DOUBLE_EQ(w[k], used[k]);
  // And a frozen controller with those weights keeps them through a charge.
  MethodParams<double> p;
  p.frozen_w2 = w;
  auto ctrl = make_controller<double>("kr_frozen", believed_model(builtin_cell("RW20"), builtin_scenario("S5")),
                                      charge_context(builtin_cell("RW20"), builtin_scenario("S5")), p);
  Measurement<double> m;
  m.temp_c = 25;
  for (int n = 0; n < 100; ++n) {
    m.v_volt = 3.9 + 0.001 * n;
    m.soc = 0.5;
    ctrl->step(m);
  }
  EXPECT_EQ(ctrl->counters().refits, 0u);
}

TEST(Crosscell, OfflineFitRecoversAKnownReadOut) {
  // Targets generated by a known read-out of the reservoir features are recovered.
  using Kr = KrController<double, KrHead::kReservoir>;
  const auto md = believed_model(builtin_cell("RW9"), builtin_scenario("S1"));
  const Kr probe(md, charge_context(builtin_cell("RW9"), builtin_scenario("S1")), KrConfig<double>{});
  Kr::Hidden w_true;
  for (int k = 0; k < 16; ++k) w_true[k] = 0.01 * (k - 7);
  std::vector<TrainingSample> samples;
  std::uint64_t x = 3;
  for (int n = 0; n < 5000; ++n) {
    TrainingSample s;
    Kr::Features f;
    for (int k = 0; k < 8; ++k) {
      f[k] = (static_cast<double>(splitmix64(x) >> 11) * 0x1.0p-53) * 4.0 - 2.0;
      s.f[static_cast<size_t>(k)] = f[k];
    }
    s.y = probe.phi(f).dot(w_true);
    samples.push_back(s);
  }
  KrConfig<double> cfg;
  cfg.lambda = 1e-9;
  const auto w = fit_offline_weights(samples, cfg);
  for (int k = 0; k < 16; ++k) EXPECT_NEAR(w[static_cast<size_t>(k)], w_true[k], 1e-6);
  EXPECT_THROW(fit_offline_weights({}, cfg), InputError);
}

TEST(Reproduce, WritesEveryFigureAndTraceableVerdicts) {
  ReproduceOptions o;
  o.out_dir = repro_dir("full");
  o.trials = 2;
  o.horizon_s = 1500;
  o.heldout_trials = 1;
  const ReproduceResult r = reproduce(o);
  const std::string report = read_text_file(o.out_dir + "/report.md");
  EXPECT_GE(r.figures.size(), 11u);  // 7 paper figures + residual ACF + 3 trajectories
  for (const auto& f : r.figures) {
    EXPECT_TRUE(is_png_file(o.out_dir + "/" + f)) << f;
    const std::string svg = o.out_dir + "/" + f.substr(0, f.size() - 4) + ".svg";
    EXPECT_TRUE(is_svg_file(svg)) << svg;
    EXPECT_NE(report.find("(" + f + ")"), std::string::npos) << f << " is not embedded in the report";
  }
  const auto claims = nlohmann::json::parse(read_text_file(o.out_dir + "/claims.json"));
  ASSERT_EQ(claims.size(), 11u);  // C1-C10 and C10t (the tuned gate)
  // The same claims on the other cell set, in its own folder and side by side in the report.
  EXPECT_TRUE(fs::exists(o.out_dir + "/cells_literature/report.md"));
  EXPECT_NE(report.find("| C1 | "), std::string::npos);
  EXPECT_NE(report.find("## Claim verdicts on the two cell sets"), std::string::npos);
  const std::set<std::string> verdicts = {"supported", "not supported", "mixed", "not tested"};
  for (const auto& c : claims) {
    EXPECT_TRUE(verdicts.count(c["verdict"].get<std::string>())) << c["id"];
    EXPECT_NE(report.find("| " + c["id"].get<std::string>() + " |"), std::string::npos);
    if (c["verdict"] == "not tested") continue;
    // Traceable: every row names a table file that exists and a cell/scenario in it.
    ASSERT_FALSE(c["data"].empty()) << c["id"];
    for (const auto& row : c["data"]) {
      const std::string table = row["table"].get<std::string>();
      const std::string text = read_text_file(o.out_dir + "/" + table);
      EXPECT_NE(text.find(row["cell"].get<std::string>()), std::string::npos) << c["id"] << " " << table;
    }
    // The verdict agrees with the per-row flags.
    int yes = 0, n = 0;
    for (const auto& row : c["data"]) {
      yes += row["supports"].get<bool>();
      ++n;
    }
    const std::string v = c["verdict"];
    EXPECT_EQ(v, yes == n ? "supported" : yes == 0 ? "not supported" : "mixed") << c["id"];
  }
  // Issue 31: the finding about the paper's twin, from the real cell's runs (read back here from realcell/runs.csv).
  {
    std::istringstream csv(read_text_file(o.out_dir + "/realcell/runs.csv"));
    std::string line;
    std::getline(csv, line);
    double t80 = 0;
    int n = 0;
    while (std::getline(csv, line)) {
      std::vector<std::string> f;
      std::stringstream ls(line);
      for (std::string x; std::getline(ls, x, ',');) f.push_back(x);
      if (f.size() > 5 && f[0] == "RW26" && f[1] == "S1" && f[2] == "cccv") t80 += std::stod(f[5]), ++n;
    }
    ASSERT_GT(n, 0);
    const std::string expect = "CC-CV at 1 C (S1) reaches 80 % SOC in " + fmt::format("{:.0f}", t80 / n) + " s on RW26";
    EXPECT_NE(report.find(expect), std::string::npos) << expect;
    EXPECT_NE(report.find("measured R0 of " + fmt::format("{:.1f}", builtin_cell("RW26").r0_ohm * 1e3) + " mOhm"),
              std::string::npos);
    EXPECT_NE(report.find("times less than the measured RW cell"), std::string::npos);  // the paper-fit set's comparison
  }
  // Issue 31: the count of Table 3's 144 numbers within tolerance (Protocol.PaperAgreement... checks the rule).
  EXPECT_NE(report.find(" of 144** Table 3 numbers are within tolerance"), std::string::npos);
  EXPECT_NE(report.find("How large each effect behind C1–C3 is, in the paper's Table 3 and in the twin"), std::string::npos);
  fs::remove_all(o.out_dir);
}

TEST(Claims, VerdictsFollowTheData) {
  // A synthetic main grid where K-R is better than K-only in every cold/aged
  // case gives C1 "supported"; flipping the sign gives "not supported".
  GridConfig g;
  g.cells = {builtin_cell("RW9")};
  g.scenarios = builtin_scenarios();
  g.methods = {"konly", "kr"};
  g.trials = 5;
  std::vector<RunRecord> runs;
  for (const auto& sc : g.scenarios)
    for (const char* m : {"konly", "kr"})
      for (std::uint64_t t = 0; t < 5; ++t) {
        RunRecord r;
        r.cell = "RW9";
        r.scenario = sc.id;
        r.method = m;
        r.trial = t;
        r.ov_mv = std::string(m) == "kr" ? 50.0 + 0.1 * t : 100.0 + 0.3 * t;
        r.t80_s = std::string(m) == "kr" ? 3000.0 + t : 2000.0 + 2 * t;
        runs.push_back(r);
      }
  auto c = evaluate_claims(g, runs, {});
  EXPECT_EQ(c[0].id, "C1");
  EXPECT_EQ(c[0].verdict, "supported");
  EXPECT_EQ(c[1].verdict, "supported");
  EXPECT_EQ(c[3].verdict, "not tested");  // no residual experiment given
  for (auto& r : runs)
    if (r.method == "kr") r.ov_mv += 100.0;
  c = evaluate_claims(g, runs, {});
  EXPECT_EQ(c[0].verdict, "not supported");
}

}  // namespace
}  // namespace krbms
