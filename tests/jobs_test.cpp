// The jobs layer: the text forms of settings, the one MPC tuning rule, and
// the same request giving the same result through the C++ job and the CLI
// (tests/python/test_grid.py runs it through Python and the CLI).
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "krbms/io/toml_io.hpp"
#include "krbms/jobs/charge_jobs.hpp"
#include "krbms/jobs/experiment_job.hpp"
#include "krbms/jobs/grid_job.hpp"
#include "krbms/jobs/mpc_tuning.hpp"
#include "krbms/jobs/parse.hpp"
#include "krbms/jobs/reproduce.hpp"
#include "krbms/jobs/tune_ekf_job.hpp"
#include "krbms/report/experiment_report.hpp"
#include "krbms/report/grid_report.hpp"
#include "krbms/report/records.hpp"
#include "krbms/sim/builtin_cells.hpp"
#include "krbms/sim/error.hpp"

#ifndef KRBMS_CLI
#error "KRBMS_CLI must be defined as the path of the built krbms binary"
#endif

namespace {

using namespace krbms;
namespace fs = std::filesystem;

std::string jobs_dir(const std::string& name) {
  const fs::path p = fs::temp_directory_path() / ("krbms_jobs_test_" + std::to_string(::getpid()) + "_" + name);
  fs::remove_all(p);
  fs::create_directories(p);
  return p.string();
}

int run_cli(const std::string& args, const std::string& stdout_path) {
  return std::system((std::string(KRBMS_CLI) + " " + args + " > '" + stdout_path + "' 2>/dev/null").c_str());
}

std::string usage_message(const std::function<void()>& f) {
  try {
    f();
  } catch (const UsageError& e) {
    return e.what();
  }
  return "(no UsageError)";
}

TEST(JobsParse, ListsDropEmptyEntries) {
  EXPECT_EQ(split_list("kr,,cccv,"), (std::vector<std::string>{"kr", "cccv"}));
  EXPECT_TRUE(split_list("").empty());
  EXPECT_EQ(split_list("S5"), (std::vector<std::string>{"S5"}));
}

TEST(JobsParse, MethodsAreCheckedAndKeptAsGiven) {
  EXPECT_EQ(checked_methods({"kr", "recommended"}), (std::vector<std::string>{"kr", "recommended"}));
  EXPECT_EQ(usage_message([] { checked_methods({"kr", "nope"}); }).rfind("unknown method 'nope'", 0), 0u);
}

TEST(JobsParse, Shards) {
  const Shard s = parse_shard("2/5");
  EXPECT_EQ(s.index, 2u);
  EXPECT_EQ(s.count, 5u);
  for (const char* bad : {"2", "2/", "/5", "2/5x", "a/5", "2 /5"})
    EXPECT_EQ(usage_message([bad] { parse_shard(bad); }),
              std::string("--shard '") + bad + "': expected i/N with 0 <= i < N")
        << bad;
  EXPECT_EQ(usage_message([] { parse_shard("x", "shard"); }), "shard 'x': expected i/N with 0 <= i < N");
}

TEST(JobsParse, ComparePairsSplitAtTheFirstColon) {
  EXPECT_EQ(parse_compare("konly:cccv"), (ComparePair{"konly", "cccv"}));
  EXPECT_EQ(parse_compare("a:b:c"), (ComparePair{"a", "b:c"}));
  EXPECT_EQ(usage_message([] { parse_compare("konly"); }), "--compare 'konly': expected A:B");
  EXPECT_EQ(usage_message([] { parse_compare("konly", "compare"); }), "compare 'konly': expected A:B");
}

TEST(JobsMpcTuning, GivenValuesOrNoMpcAreNotTuned) {
  const std::vector<CellParams> cells = {builtin_cell("RW20")};
  MethodParams<double> p;
  p.mpc.gain = 0.7;
  p.mpc.rate_limit_a_per_s = 0.03;
  for (const auto& [runs, policy] : std::vector<std::pair<bool, MpcTuningPolicy>>{
           {true, {true, true, 1}}, {true, {false, false, 1}}, {false, {true, false, 1}}}) {
    MethodParams<double> q = p;
    const MpcTuning tu = choose_mpc(cells, 0, 1, runs, policy, q, {});
    EXPECT_FALSE(tu.tuned);
    EXPECT_EQ(tu.gain, 0.7);
    EXPECT_EQ(tu.rate_limit_a_per_s, 0.03);
    EXPECT_EQ(q.mpc.gain, 0.7);
    EXPECT_EQ(q.mpc.rate_limit_a_per_s, 0.03);
    EXPECT_TRUE(tu.candidates.empty());
  }
}

TEST(JobsMpcTuning, TunedValuesAreTheSearchsAndGoIntoTheParameters) {
  const std::vector<CellParams> cells = {builtin_cell("RW20")};
  MethodParams<double> q;
  std::vector<std::string> stages;
  const MpcTuning tu = choose_mpc(cells, 4, 0, true, {true, false, 1}, q, [&](const std::string& stage) {
    stages.push_back(stage);
    return Progress{};
  });
  const MpcTuning direct = tune_mpc(cells, builtin_scenario("S1"), 4, 1, 0);
  EXPECT_TRUE(tu.tuned);
  EXPECT_EQ(tu.gain, direct.gain);
  EXPECT_EQ(tu.rate_limit_a_per_s, direct.rate_limit_a_per_s);
  EXPECT_EQ(tu.heldout_trials, 1u);
  EXPECT_EQ(q.mpc.gain, tu.gain);
  EXPECT_EQ(q.mpc.rate_limit_a_per_s, tu.rate_limit_a_per_s);
  EXPECT_EQ(stages, (std::vector<std::string>{kStageMpcTuning}));
  EXPECT_TRUE(runs_mpc({"kr", "mpc"}));
  EXPECT_FALSE(runs_mpc({"kr", "mpc_x"}));
}

TEST(JobsGrid, CancelledBeforeTheGridRunsNothing) {
  GridRequest req;
  req.cells = {builtin_cell("RW9")};
  req.scenarios = {builtin_scenario("S5")};
  req.methods = {"konly"};
  req.trials = 50;
  std::atomic<bool> cancel{true};
  EXPECT_THROW(run_grid_job(req, {}, &cancel), Cancelled);
  req.methods = {"nope"};
  EXPECT_THROW(run_grid_job(req), UsageError);
  req.methods = {"kr"};
  req.shard = {3, 3};
  EXPECT_THROW(run_grid_job(req), UsageError);
}

// One request, two front ends: `krbms grid ... --out D` writes what the C++
// job returns, and chooses the same MPC tuning.
TEST(JobsGrid, TheCliGridIsTheJob) {
  const std::string d = jobs_dir("grid");
  ASSERT_EQ(run_cli("grid --cells RW20,RW9 --scenarios S5 --methods mpc,kr,konly --trials 2 --seed 3 "
                    "--heldout-trials 1 --compare konly:mpc --out " + d + "/cli",
                    d + "/stdout.txt"),
            0);
  GridRequest req;
  req.cells = {builtin_cell("RW20"), builtin_cell("RW9")};
  req.scenarios = {builtin_scenario("S5")};
  req.methods = split_list("mpc,kr,konly");
  req.trials = 2;
  req.base_seed = 3;
  req.compare = {parse_compare("konly:mpc")};
  req.mpc.heldout_trials = 1;
  const GridResult r = run_grid_job(req);
  ASSERT_TRUE(r.mpc_tuning.tuned);
  EXPECT_EQ(r.config.params.mpc.gain, r.mpc_tuning.gain);
  EXPECT_EQ(runs_csv(r.runs), read_text_file(d + "/cli/runs.csv"));
  const auto cli_json = nlohmann::json::parse(read_text_file(d + "/cli/grid.json"));
  EXPECT_EQ(cli_json["config"], grid_config_json(r.config, r.mpc_tuning));
  EXPECT_EQ(cli_json["config"]["mpc_tuning"]["gain"].get<double>(), r.mpc_tuning.gain);
  write_grid_outputs(d + "/job", grid_config_json(r.config, r.mpc_tuning), r.config, r.runs, r.mpc_tuning);
  for (const char* f : {"runs.csv", "summary.csv", "tests.csv", "table.md", "grid.json"})
    EXPECT_EQ(read_text_file(d + "/job/" + f), read_text_file(d + "/cli/" + f)) << f;
  EXPECT_EQ(read_text_file(d + "/stdout.txt"), read_text_file(d + "/job/table.md"));
}

TEST(JobsCharges, CompareIsOneSimulateJobPerMethodOnTheSameNoise) {
  CompareRequest req;
  req.cell = builtin_cell("RW3");
  req.scenario = builtin_scenario("S3");
  req.scenario.horizon_s = 1500;
  req.methods = {"konly", "kr", "cccv"};
  req.base_seed = 7;
  const CompareResult r = run_compare_job(req);
  ASSERT_EQ(r.runs.size(), 3u);
  for (std::size_t k = 0; k < 3; ++k) {
    SimRequest one;
    one.cell = req.cell;
    one.scenario = req.scenario;
    one.method = req.methods[k];
    one.base_seed = 7;
    EXPECT_EQ(runs_csv({r.runs[k]}), runs_csv({run_simulate_job(one).record})) << req.methods[k];
    EXPECT_EQ(r.runs[k].seed, r.runs[0].seed);
  }
  req.methods = {"kr", "nope"};
  EXPECT_THROW(run_compare_job(req), UsageError);
}

TEST(JobsExperiment, UnknownNamesAndExtraMethodsAreUsageErrors) {
  ExperimentRequest req;
  req.name = "nope";
  EXPECT_EQ(usage_message([&] { run_experiment_job(req); }).find("unknown experiment 'nope'"), 0u);
  req.name = "drift";
  req.extra_methods = {"nope"};
  EXPECT_THROW(run_experiment_job(req), UsageError);
}

}  // namespace

namespace {

std::vector<std::string> files_under(const std::string& dir) {
  std::vector<std::string> out;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    if (e.is_regular_file()) out.push_back(fs::relative(e.path(), dir).string());
  std::sort(out.begin(), out.end());
  return out;
}

// One experiment request through the experiment job and through reproduce:
// the same MPC tuning and the same files (before the fix the experiment job
// ran the MPC untuned, so every MPC row and grid.json differed).
TEST(JobsExperiment, TheExperimentJobIsReproducesExperiment) {
  const std::string d = jobs_dir("exp");
  ReproduceOptions o;
  o.out_dir = d + "/repro";
  o.trials = 1;
  o.horizon_s = 1500;
  o.heldout_trials = 1;
  o.figures = false;
  o.only = {"drift"};
  reproduce(o);

  ExperimentRequest req;
  req.name = "drift";
  req.trials = 1;
  req.horizon_s = 1500;
  req.mpc.heldout_trials = 1;
  const ExperimentJobResult r = run_experiment_job(req);
  ASSERT_TRUE(r.mpc_tuning.tuned);
  write_experiment(d + "/job", r.result, r.mpc_tuning);
  const auto grid = nlohmann::json::parse(read_text_file(d + "/repro/grid/grid.json"))["config"];
  EXPECT_EQ(grid["mpc_tuning"]["gain"].get<double>(), r.mpc_tuning.gain);
  EXPECT_EQ(grid["mpc_tuning"]["rate_limit_a_per_s"].get<double>(), r.mpc_tuning.rate_limit_a_per_s);
  const auto files = files_under(d + "/job");
  ASSERT_FALSE(files.empty());
  EXPECT_EQ(files, files_under(d + "/repro/drift"));
  for (const auto& f : files)
    EXPECT_EQ(read_text_file(d + "/job/" + f), read_text_file(d + "/repro/drift/" + f)) << f;

  req.mpc.tune = false;  // the old behaviour: the MPC's defaults
  const ExperimentJobResult untuned = run_experiment_job(req);
  EXPECT_FALSE(untuned.mpc_tuning.tuned);
  EXPECT_EQ(untuned.mpc_tuning.gain, MethodParams<double>{}.mpc.gain);
}

// The CLI's experiment command is the experiment job.
TEST(JobsExperiment, TheCliExperimentIsTheJob) {
  const std::string d = jobs_dir("exp_cli");
  ASSERT_EQ(run_cli("noise --trials 1 --seed 2 --heldout-trials 1 --out " + d + "/cli", d + "/stdout.txt"), 0);
  ExperimentRequest req;
  req.name = "noise";
  req.trials = 1;
  req.base_seed = 2;
  req.mpc.heldout_trials = 1;
  const ExperimentJobResult r = run_experiment_job(req);
  ASSERT_TRUE(r.mpc_tuning.tuned);
  write_experiment(d + "/job", r.result, r.mpc_tuning);
  const auto files = files_under(d + "/job");
  EXPECT_EQ(files, files_under(d + "/cli"));
  for (const auto& f : files) EXPECT_EQ(read_text_file(d + "/job/" + f), read_text_file(d + "/cli/" + f)) << f;
}

}  // namespace
