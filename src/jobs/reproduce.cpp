#include "krbms/jobs/reproduce.hpp"

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <functional>
#include <map>
#include <optional>

#include "krbms/io/atomic_file.hpp"
#include "krbms/io/experiment_json.hpp"
#include "krbms/io/toml_io.hpp"
#include "krbms/jobs/mpc_tuning.hpp"
#include "krbms/jobs/results_folder.hpp"
#include "krbms/study/parallel.hpp"
#include "krbms/report/experiment_figures.hpp"
#include "krbms/report/experiment_report.hpp"
#include "krbms/report/fault_report.hpp"
#include "krbms/report/grid_report.hpp"
#include "krbms/report/paper_compare.hpp"
#include "krbms/report/records.hpp"
#include "krbms/sim/builtin_cells.hpp"
#include "krbms/sim/error.hpp"
#include "krbms/sim/text.hpp"
#include "krbms/sim/limits.hpp"
#include "krbms/study/fault_campaign.hpp"

namespace krbms {

namespace {

bool wanted(const ReproduceOptions& opt, const std::string& name) {
  return opt.only.empty() || std::find(opt.only.begin(), opt.only.end(), name) != opt.only.end();
}

/// Throws the UsageError listing the names for an unknown --only entry.
void check_only(const ReproduceOptions& opt) {
  const auto& names = experiment_names();
  for (std::size_t k = 0; k < opt.only.size(); ++k) {
    const std::string& n = opt.only[k];
    if (n != "faults" && std::find(names.begin(), names.end(), n) == names.end()) {
      std::string known;
      for (const auto& e : names) known += e + ", ";
      throw UsageError("--only: unknown experiment " + quote_input(n) + " (experiments: " + known + "faults)");
    }
    if (std::find(opt.only.begin(), opt.only.begin() + static_cast<long>(k), n) != opt.only.begin() + static_cast<long>(k))
      throw UsageError("--only: experiment " + quote_input(n) + " given twice");
  }
}

/// With --only, the folders of experiments not run this time are removed
/// from an existing output folder when the run is put in place, so the
/// folder holds only what report.md describes (issue 19). Only a folder krbms
/// wrote (it holds table.md) goes.
void remove_stale_experiments(const ReproduceOptions& opt, ResultsFolder& folder) {
  namespace fs = std::filesystem;
  if (opt.only.empty()) return;
  std::vector<std::string> all = experiment_names();
  all.push_back("faults");
  for (const auto& n : all) {
    if (wanted(opt, n)) continue;
    const fs::path dir = fs::path(folder.final_path()) / n;
    std::error_code ec;
    if (fs::is_directory(fs::symlink_status(dir, ec)) && fs::is_regular_file(dir / "table.md", ec))
      folder.remove_on_commit(n);
  }
}

/// The main grid with the oracle, EKF, K-OF, K-DO and K-AD rows, and the paper's MPC
/// tuning on held-out seeds.
struct MainGrid {
  GridConfig grid;
  MpcTuning tuning;
  std::vector<RunRecord> runs;
  std::map<std::string, std::vector<TraceRow>> traces;  ///< "<scenario>/<method>": RW9, trial 0
  std::vector<std::string> trace_keys;                  ///< in grid order
};

MainGrid run_main_grid(const ReproduceOptions& opt, std::uint64_t trials) {
  MainGrid m;
  GridConfig& grid = m.grid;
  for (const auto& n : builtin_cell_names()) grid.cells.push_back(builtin_cell(n, opt.cell_set));
  grid.scenarios = builtin_scenarios(opt.scenario_set);
  if (opt.horizon_s > 0)
    for (auto& sc : grid.scenarios) sc.horizon_s = opt.horizon_s;
  grid.methods = main_grid_methods();
  grid.methods.insert(grid.methods.begin(), "oracle");  // the bound: a row in every table
  grid.methods.push_back("ekf");                         // the classical re-identification baseline
  grid.methods.push_back("kof");                         // krbms's offset-free K step (issue 5)
  grid.methods.push_back("kdo");                         // krbms's disturbance observer (issue 17; recommended before K-AD)
  grid.methods.push_back("kad");                         // krbms's recommended controller (issue 27)
  grid.trials = trials;
  grid.base_seed = opt.base_seed;
  grid.threads = opt.threads;
  MpcTuningPolicy policy;  // always tuned: the paper's protocol
  policy.scenario_set = opt.scenario_set;
  policy.heldout_trials = opt.quick ? std::min(kQuickHeldoutTrials, opt.heldout_trials) : opt.heldout_trials;
  m.tuning = choose_mpc(grid.cells, opt.base_seed, opt.threads, runs_mpc(grid.methods), policy, grid.params, opt.progress);
  // The trajectories (one charge per scenario and method: RW9, trial 0) are main-grid charges, traced.
  GridTraces traced;
  traced.want = [](const GridTask& t) { return t.cell == 0 && t.trial == 0; };
  m.runs = run_grid(grid, RunReuse{}, opt.progress ? opt.progress("main grid") : Progress{}, opt.cancel, &traced);
  for (const GridTask& t : grid_tasks(grid))
    if (traced.want(t)) {
      const std::string key = grid.scenarios[t.scenario].id + "/" + grid.methods[t.method];
      m.trace_keys.push_back(key);
      m.traces[key] = std::move(traced.rows.at(t.index));
    }
  return m;
}

/// The experiments' settings: the main grid's cells, trials, seed and tuned
/// parameters; charges the main grid already ran are taken from it.
ExperimentSettings experiment_settings(const ReproduceOptions& opt, const MainGrid& m) {
  ExperimentSettings es;
  es.cells = m.grid.cells;
  es.trials = m.grid.trials;
  es.base_seed = opt.base_seed;
  es.threads = opt.threads;
  es.params = m.grid.params;
  es.progress = opt.progress;
  es.horizon_s = opt.horizon_s;
  es.scenario_set = opt.scenario_set;
  es.robustness_trials = std::min(m.grid.trials, opt.robustness_trials);
  // About 3 800 experiment charges repeat main-grid charges exactly (a
  // sweep's base level is the scenario itself), and robustness's clean class
  // repeats main-grid charges.
  es.reuse = {&m.grid, &m.runs, {}};
  return es;
}

/// The reduced sensor-fault campaign (issue 8): one trial per cell and
/// scenario, 500 fuzz sequences per group; `krbms faults` runs it all.
FaultsResult run_reduced_faults(const ReproduceOptions& opt, const GridConfig& grid) {
  FaultsConfig fc = default_faults_config(true);
  fc.cells = grid.cells;
  fc.scenarios = grid.scenarios;
  fc.cell_set = opt.cell_set;  // faults.json names them when they are not the defaults
  fc.scenario_set = opt.scenario_set;
  fc.base_seed = opt.base_seed;
  fc.threads = opt.threads;
  fc.params = grid.params;
  fc.fuzz_sequences = 500;
  return run_faults(fc, opt.progress);
}

/// Render jobs for figures, each writing only its own files.
std::vector<std::function<void()>> render_jobs(const std::string& dir, std::vector<Figure> figs) {
  std::vector<std::function<void()>> jobs;
  for (auto& f : figs) jobs.push_back([dir, f = std::move(f)] { render(dir, f); });
  return jobs;
}

}  // namespace

ReproduceResult reproduce(const ReproduceOptions& given) {
  namespace fs = std::filesystem;
  ReproduceOptions opt = given;
  opt.progress = cancellable(std::move(opt.progress), opt.cancel);  // every stage checks opt.cancel
  const auto t0 = std::chrono::steady_clock::now();
  check_output_path(opt.out_dir, "--out");
  check_only(opt);
  if (opt.trials < 1) throw UsageError("--trials must be >= 1");
  limits::check_limit("--trials", opt.trials, limits::kMaxTrials, "trials per cell, scenario and method");
  limits::check_limit("--heldout-trials", opt.heldout_trials, limits::kMaxHeldoutTrials, "held-out trials per cell");
  const std::uint64_t trials = opt.quick ? std::min(opt.trials, kQuickTrials) : opt.trials;
  // Built under a temporary name, put in place at the end (jobs/results_folder.hpp);
  // declared before the side jobs, so they stop before it is removed.
  ResultsFolder folder(opt.out_dir, "--out");
  const std::string out = folder.path();
  std::error_code ec;
  fs::create_directories(out + "/figures", ec);
  if (ec) throw InputError(out + ": cannot create output folder (" + ec.message() + ")");

  const MainGrid mg = run_main_grid(opt, trials);
  // On a real cell (issue 16): the main grid's methods on RW26, calibrated
  // from NASA's measurements, with the main grid's tuned parameters.
  // Only the scenarios within RW26's measured SOH range (S5's SOH 0.8 is below it).
  GridConfig real = mg.grid;
  real.cells = {builtin_cell("RW26")};
  real.scenarios.clear();
  for (const auto& sc : mg.grid.scenarios)
    if (sc.soh >= real.cells[0].soh_min && sc.soh <= std::max(real.cells[0].soh_max, 1.0)) real.scenarios.push_back(sc);
  const std::vector<RunRecord> real_runs = run_grid(real, RunReuse{}, opt.progress ? opt.progress("real cell") : Progress{});
  std::vector<ExperimentResult> exps;
  exps.reserve(experiment_names().size());  // es.reuse and the side jobs point into it
  std::optional<FaultsResult> faults;
  ReproduceResult res;
  // Files and figures are written on a side thread as their data is ready,
  // while the charges go on. Declared after everything its jobs read, so an
  // exception unwinding this function stops it first.
  BackgroundJobs side;
  const std::string fig_dir = out + "/figures";
  auto draw = [&](std::vector<Figure> figs) {
    for (const auto& f : figs) res.figures.push_back("figures/" + f.stem + ".png");
    side.push(render_jobs(fig_dir, std::move(figs)));
  };
  side.push({[&] { write_grid_outputs(out + "/grid", grid_config_json(mg.grid, mg.tuning), mg.grid, mg.runs, mg.tuning); }});
  for (const std::string& key : mg.trace_keys)
    side.push({[&, key] {
      const auto slash = key.find('/');
      write_file_atomic(fig_dir + "/trace_" + mg.grid.cells[0].name + "_" + key.substr(0, slash) + "_" +
                            key.substr(slash + 1) + ".csv",
                        trace_csv(mg.traces.at(key)));
    }});
  if (opt.figures) draw(trajectory_figures(mg.traces));
  const std::vector<PaperComparison> paper = compare_with_paper(mg.runs, opt.cell_set == kPaperFitCellSet);
  if (opt.figures) draw(paper_compare_figures(paper));
  side.push({[&] { write_grid_outputs(out + "/realcell", grid_config_json(real, mg.tuning), real, real_runs, mg.tuning); }});

  ExperimentSettings es = experiment_settings(opt, mg);
  for (const auto& name : experiment_names()) {
    if (!wanted(opt, name)) continue;
    exps.push_back(run_experiment(name, es));
    const ExperimentResult& e = exps.back();
    for (const ExperimentPart& p : output_of(e).parts) es.reuse.more.emplace_back(&p.grid, &p.runs);
    side.push({[&out, &e, &mg] { write_experiment(out + "/" + output_of(e).name, e, mg.tuning); }});
    if (opt.figures) draw(experiment_figures(e));
  }

  if (wanted(opt, "faults")) {
    faults = run_reduced_faults(opt, mg.grid);
    side.push({[&] { write_faults(out + "/faults", *faults); }});
  }

  res.claims = evaluate_claims(mg.grid, mg.runs, exps);
  // The same claims on the other cell set (its own complete folder).
  std::vector<Claim> other_claims;
  ReproduceOptions other = opt;
  other.cell_set = opt.cell_set == kPaperFitCellSet ? kLiteratureCellSet : kPaperFitCellSet;
  other.compare_cell_sets = false;
  other.trials = std::min(opt.trials, opt.compare_trials);
  other.figures = false;
  other.out_dir = out + "/cells_" + other.cell_set;
  other.only.clear();
  for (const auto& name : experiment_names())  // the claims read every experiment but robustness
    if (wanted(opt, name) && name != "robustness") other.only.push_back(name);
  const bool compare = opt.compare_cell_sets && !other.only.empty();
  if (compare) other_claims = reproduce(other).claims;
  if (opt.figures && faults) draw({{figure_stem("faults"), faults_figure(*faults)}});
  side.finish();  // the report below reads grid/table.md

  write_file_atomic(out + "/claims.json", claims_json_text(res.claims));
  res.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ReportInputs ri;
  ri.trials = trials;
  ri.quick = opt.quick;
  ri.base_seed = opt.base_seed;
  ri.tuning = mg.tuning;
  ri.seconds = res.seconds;
  ri.grid_runs = &mg.runs;
  ri.grid_table_md = read_text_file(out + "/grid/table.md");
  ri.real_cell_table_md = read_text_file(out + "/realcell/table.md");
  ri.real_cell_runs = &real_runs;
  ri.real_cell_r0_ohm = real.cells[0].r0_ohm;
  for (const auto& c : mg.grid.cells) ri.grid_cell_r0_ohm.push_back(c.r0_ohm);
  ri.claims = &res.claims;
  ri.experiments = &exps;
  ri.faults = faults ? &*faults : nullptr;
  ri.figures = res.figures;
  ri.scenario_set = opt.scenario_set;
  ri.cell_set = opt.cell_set;
  if (compare) {
    ri.other_cell_set = other.cell_set;
    ri.other_trials = opt.quick ? std::min(other.trials, kQuickTrials) : other.trials;
    ri.other_claims = &other_claims;
  }
  ri.paper = paper;
  remove_stale_experiments(opt, folder);
  write_file_atomic(out + "/report.md", report_md(ri));
  folder.retarget_paths_in(".gp");
  throw_if_cancelled(opt.cancel, "interrupted");
  folder.commit();
  return res;
}

}  // namespace krbms
