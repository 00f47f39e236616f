// krbms.grid() and krbms.GridResult: the Monte-Carlo grid of `krbms grid`,
// its runs, paired tests, summaries and MPC tuning as tables.
#include <atomic>
#include <optional>

#include "common.hpp"
#include "krbms/sim/builtin_cells.hpp"
#include "krbms/jobs/grid_job.hpp"
#include "krbms/study/grid.hpp"

namespace krbms_py {

namespace {

/// A grid run: records, paired tests, summaries and the MPC tuning.
struct PyGridResult {
  py::object runs, tests, summary;
  py::dict mpc_tuning;
};

py::object table(std::vector<py::dict>& rows, const std::vector<std::string>& cols, const py::object& dataframe) {
  py::list l;
  for (auto& r : rows) l.append(r);
  bool want = false;
  py::object pd;
  if (dataframe.is_none()) {
    try {
      pd = py::module_::import("pandas");
      want = true;
    } catch (py::error_already_set& e) {
      if (!e.matches(PyExc_ImportError)) throw;
    }
  } else if (py::cast<bool>(dataframe)) {
    pd = py::module_::import("pandas");  // ImportError when asked for and missing
    want = true;
  }
  if (!want) return std::move(l);
  return pd.attr("DataFrame")(l, py::arg("columns") = cols);
}

/// The grid job's request from grid()'s arguments, checked in this order.
krbms::GridRequest grid_request(const py::object& cells, const py::object& scenarios, const py::object& methods,
                                const py::object& trials, const py::object& base_seed, unsigned threads,
                                const py::object& compare, const std::string& scenario_set, const Tuning& tuning) {
  krbms::GridRequest req;
  auto seq = [](const py::object& o, const char* what) {
    if (PyUnicode_Check(o.ptr()) || !py::isinstance<py::iterable>(o))
      throw py::type_error(std::string(what) + " must be a list, got " + type_name(o));
    return py::reinterpret_borrow<py::iterable>(o);
  };
  if (cells.is_none()) for (const auto& n : krbms::builtin_cell_names()) req.cells.push_back(krbms::builtin_cell(n));
  else for (const py::handle h : seq(cells, "cells")) req.cells.push_back(to_cell(h));
  if (scenarios.is_none()) req.scenarios = krbms::builtin_scenarios(scenario_set);
  else for (const py::handle h : seq(scenarios, "scenarios"))
    req.scenarios.push_back(PyUnicode_Check(h.ptr()) ? krbms::builtin_scenario(py::cast<std::string>(h), scenario_set)
                                                     : to_scenario(h));
  if (methods.is_none()) req.methods = krbms::main_grid_methods();
  else for (const py::handle h : seq(methods, "methods")) req.methods.push_back(to_string(h, "methods[]"));
  req.trials = to_u64(trials, "trials");
  if (req.trials < 1) throw UsageError("grid: trials must be >= 1");
  req.base_seed = to_u64(base_seed, "base_seed");
  req.threads = threads;
  req.mpc.scenario_set = scenario_set;
  req.params = tuning.params();
  for (const py::handle h : seq(compare, "compare")) {
    if (PyUnicode_Check(h.ptr())) {
      req.compare.push_back(krbms::parse_compare(py::cast<std::string>(h), "compare"));
    } else {
      const auto p = py::cast<std::vector<std::string>>(h);
      if (p.size() != 2) throw UsageError("compare: each pair must be (A, B) or 'A:B'");
      req.compare.emplace_back(p[0], p[1]);
    }
  }
  req.mpc.user_override = tuning.mpc_given;
  return req;
}

std::vector<py::dict> test_rows(const std::vector<krbms::RunRecord>& runs, const krbms::GridConfig& cfg) {
  std::vector<py::dict> rows;
  for (const auto& t : krbms::paired_tests(runs, cfg)) {
    py::dict d;
    d["cell"] = t.cell;
    d["scenario"] = t.scenario;
    d["method_a"] = t.method_a;
    d["method_b"] = t.method_b;
    d["metric"] = t.metric;
    d["n"] = t.t.n;
    d["mean_a"] = t.t.mean_a;
    d["mean_b"] = t.t.mean_b;
    d["mean_diff"] = t.t.mean_diff;
    d["sd_diff"] = t.t.sd_diff;
    d["t"] = t.t.t;
    d["p"] = t.t.p;
    d["cohen_d"] = t.t.cohen_d;
    d["rel_change_pct"] = t.t.rel_change_pct;
    rows.push_back(d);
  }
  return rows;
}

std::vector<py::dict> summary_rows(const std::vector<krbms::RunRecord>& runs, const krbms::GridConfig& cfg) {
  std::vector<py::dict> rows;
  for (const auto& s : krbms::summarize_runs(runs, cfg)) {
    py::dict d;
    d["cell"] = s.cell;
    d["scenario"] = s.scenario;
    d["method"] = s.method;
    d["metric"] = s.metric;
    d["n"] = s.s.n;
    d["mean"] = s.s.mean;
    d["std"] = s.s.std;
    d["ci95_lo"] = s.s.ci95_lo;
    d["ci95_hi"] = s.s.ci95_hi;
    d["min"] = s.s.min;
    d["max"] = s.s.max;
    rows.push_back(d);
  }
  return rows;
}

py::dict mpc_tuning_dict(const krbms::MpcTuning& tu) {
  py::dict d;
  d["tuned"] = tu.tuned;
  d["gain"] = tu.gain;
  d["rate_limit_a_per_s"] = tu.rate_limit_a_per_s;
  d["feasible"] = tu.feasible;
  d["s1_ov_mV"] = tu.s1_ov_mv;
  d["s1_t80_s"] = tu.s1_t80_s;
  d["cccv_t80_s"] = tu.cccv_t80_s;
  d["heldout_base_seed"] = tu.heldout_base_seed;
  d["heldout_trials"] = tu.heldout_trials;
  return d;
}

/// The tables of a finished grid: pandas DataFrames or lists of dicts (see table()).
PyGridResult grid_result(const std::vector<krbms::RunRecord>& runs, const krbms::GridConfig& cfg,
                         const krbms::MpcTuning& tu, const py::object& dataframe) {
  std::vector<py::dict> run_rows;
  for (const auto& r : runs) run_rows.push_back(record_dict(r));
  std::vector<py::dict> tests = test_rows(runs, cfg), summary = summary_rows(runs, cfg);
  std::vector<std::string> run_cols = {"cell", "scenario", "method", "trial", "seed"};
  for (const auto& m : krbms::metric_names()) run_cols.push_back(m);
  PyGridResult out;
  out.runs = table(run_rows, run_cols, dataframe);
  out.tests = table(tests,
                    {"cell", "scenario", "method_a", "method_b", "metric", "n", "mean_a", "mean_b", "mean_diff",
                     "sd_diff", "t", "p", "cohen_d", "rel_change_pct"},
                    dataframe);
  out.summary = table(summary, {"cell", "scenario", "method", "metric", "n", "mean", "std", "ci95_lo", "ci95_hi",
                                "min", "max"},
                      dataframe);
  out.mpc_tuning = mpc_tuning_dict(tu);
  return out;
}

PyGridResult py_grid(const py::object& cells, const py::object& scenarios, const py::object& methods,
                     const py::object& trials, const py::object& base_seed, unsigned threads,
                     const py::object& compare, bool tune_mpc, const py::object& heldout_trials,
                     const py::object& dataframe, const py::object& progress, const std::string& scenario_set,
                     const py::object& protocol, const Tuning& tuning) {
  krbms::GridRequest req =
      grid_request(cells, scenarios, methods, trials, base_seed, threads, compare, scenario_set, tuning);
  req.protocol = protocol_arg(protocol, "grid(protocol=...)");
  req.mpc.tune = tune_mpc;
  req.mpc.heldout_trials = to_u64(heldout_trials, "heldout_trials");
  if (req.mpc.heldout_trials < 1) throw UsageError("grid: heldout_trials must be >= 1");
  if (!progress.is_none() && !PyCallable_Check(progress.ptr()))
    throw py::type_error("progress must be callable (done, total), got " + type_name(progress));
  krbms::grid_config(req);  // validates

  // The library calls progress from this (the calling) thread while its
  // workers run: there the GIL is taken back to see Ctrl-C and to call the
  // user's progress; an error stops the grid and is raised afterwards.
  std::atomic<bool> cancel{false};
  std::optional<py::error_already_set> error;
  const krbms::StageProgress stages = [&](const std::string& stage) -> krbms::Progress {
    return [&, stage](std::size_t done, std::size_t total) {
      py::gil_scoped_acquire gil;
      if (error) return;
      try {
        if (PyErr_CheckSignals() != 0) throw py::error_already_set();
        if (!progress.is_none()) progress(done, total, stage);
      } catch (py::error_already_set& e) {
        error = std::move(e);
        cancel.store(true);
      }
    };
  };

  krbms::GridResult r;
  try {
    py::gil_scoped_release release;
    r = krbms::run_grid_job(req, stages, &cancel);
  } catch (const InputError&) {  // Cancelled too
    if (!error) throw;
  }
  if (error) throw *error;
  return grid_result(r.runs, r.config, r.mpc_tuning, dataframe);
}

}  // namespace

void bind_grid(py::module_& m) {
  py::class_<PyGridResult>(m, "GridResult", guarded_metaclass(),
                           "A grid: runs, tests and summary (pandas DataFrames when pandas is importable, else\n"
                           "lists of dicts) and the MPC tuning (dict).")
      .def_readonly("runs", &PyGridResult::runs, "one row per run, the columns of runs.csv")
      .def_readonly("tests", &PyGridResult::tests, "paired t-tests, the columns of tests.csv")
      .def_readonly("summary", &PyGridResult::summary, "per (cell, scenario, method, metric), the columns of summary.csv")
      .def_readonly("mpc_tuning", &PyGridResult::mpc_tuning, "the MPC tuning of config.json (tuned False: not searched)")
      .def("__repr__", [](const PyGridResult& g) {
        return "krbms.GridResult(" + std::to_string(py::len(g.runs)) + " runs, " + std::to_string(py::len(g.tests)) +
               " tests)";
      });
  m.def(
      "grid",
      [](const py::object& cells, const py::object& scenarios, const py::object& methods, const py::object& trials,
         const py::object& base_seed, unsigned threads, const py::object& compare, bool tune_mpc,
         const py::object& heldout_trials, const py::object& dataframe, const py::object& progress,
         const std::string& scenario_set, const py::object& protocol, const py::kwargs& params) {
        return py_grid(cells, scenarios, methods, trials, base_seed, threads, compare, tune_mpc, heldout_trials,
                       dataframe, progress, scenario_set, protocol, tuning_of(params, "grid()"));
      },
      py::arg("cells") = py::none(), py::arg("scenarios") = py::none(), py::arg("methods") = py::none(),
      py::kw_only(), py::arg("trials") = 20, py::arg("base_seed") = 0, py::arg("threads") = 0,
      py::arg("compare") = py::list(), py::arg("tune_mpc") = true, py::arg("heldout_trials") = 3,
      py::arg("dataframe") = py::none(), py::arg("progress") = py::none(),
      py::arg("scenario_set") = std::string(krbms::kPaperScenarioSet), py::arg("protocol") = py::none(),
      "grid(cells=None, scenarios=None, methods=None, *, trials=20, base_seed=0, threads=0, compare=[],\n"
      "     tune_mpc=True, heldout_trials=3, dataframe=None, progress=None, scenario_set='paper',\n"
      "     protocol=None, **method_params) -> GridResult\n\n"
      "The Monte-Carlo grid of `krbms grid` (defaults: the 4 built-in cells, S1 S3 S5 of scenario_set,\n"
      "cccv mpc konly kr, 20 trials; base_seed is the CLI's --seed). cells / scenarios may hold names or Cell / Scenario\n"
      "objects. compare: extra paired tests, ('A', 'B') or 'A:B'. The MPC is tuned on held-out seeds as in\n"
      "the CLI unless tune_mpc=False or mpc_gain / mpc_rate_limit_a_per_s is given. dataframe: None = pandas when\n"
      "importable, True = require pandas, False = lists of dicts. progress(done, total, stage) is called\n"
      "about every 50 ms; Ctrl-C stops the grid (KeyboardInterrupt). The GIL is released while it runs.\n"
      "protocol: a krbms.Protocol or its text (as `krbms grid --protocol`): every charge runs it with the grid's\n"
      "method in its one 'Charge with' step, whose record is the run (docs/protocols.md).");
}

}  // namespace krbms_py
