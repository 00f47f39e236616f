#include "experiment_support.hpp"

#include <algorithm>
#include <cmath>
#include <functional>

#include "krbms/sim/builtin_cells.hpp"
#include "krbms/sim/error.hpp"
#include "krbms/sim/validate.hpp"

namespace krbms {

namespace detail {

void require_cells(const ExperimentSettings& s, const std::string& experiment) {
  if (s.cells.empty()) throw UsageError("experiment " + experiment + ": no cells");
}

std::vector<Scenario> paper_scenarios(const ExperimentSettings& s) {
  std::vector<Scenario> v;
  for (const auto& sc : builtin_scenarios(s.scenario_set)) {
    Scenario x = sc;
    if (s.horizon_s > 0) x.horizon_s = s.horizon_s;
    v.push_back(x);
  }
  return v;
}

std::vector<CellParams> pick_cells(const ExperimentSettings& s, const std::vector<std::string>& names) {
  std::vector<CellParams> out;
  for (const auto& c : s.cells)
    for (const auto& n : names)
      if (c.name == n) out.push_back(c);
  return out.empty() ? s.cells : out;  // custom cells: use them all
}

ExperimentPart run_part(const std::string& part, const ExperimentSettings& s, std::vector<CellParams> cells,
                        std::vector<Scenario> scenarios, std::vector<std::string> methods,
                        const MethodParams<double>& params, const std::string& label, bool end_at_plant_limit) {
  ExperimentPart p;
  p.name = part;
  p.grid.cells = std::move(cells);
  p.grid.scenarios = std::move(scenarios);
  for (const auto& m : s.extra_methods)
    if (std::find(methods.begin(), methods.end(), m) == methods.end()) methods.push_back(m);
  p.grid.methods = std::move(methods);
  p.grid.trials = s.trials;
  p.grid.base_seed = s.base_seed;
  p.grid.threads = s.threads;
  p.grid.params = params;
  p.grid.end_at_plant_limit = end_at_plant_limit;
  p.runs = run_grid(p.grid, s.reuse, s.progress ? s.progress(label) : Progress{});
  return p;
}

double mean_metric(const std::vector<RunRecord>& runs, const std::string& cell, const std::string& scen,
                   const std::string& method, const std::string& metric) {
  double sum = 0;
  int n = 0;
  for (const auto& r : runs)
    if (r.cell == cell && r.scenario == scen && r.method == method) {
      sum += metric_value(r, metric);
      ++n;
    }
  return n ? sum / n : std::nan("");
}

std::vector<Contrast> contrasts(const ExperimentPart& part, const std::string& a, const std::string& b) {
  const auto tests = paired_tests(part.runs, part.grid);
  std::vector<Contrast> out;
  for (const auto& c : part.grid.cells)
    for (const auto& sc : part.grid.scenarios) {
      const TestRow* ov = find_test(tests, c.name, sc.id, a, b, "ov_mV");
      const TestRow* t80 = find_test(tests, c.name, sc.id, a, b, "t80_s");
      if (!ov || !t80) continue;
      out.push_back({c.name, sc.id, ov->t.mean_a, ov->t.mean_b, ov->t.mean_diff, ov->t.p, t80->t.mean_a, t80->t.mean_b,
                     t80->t.p, mean_metric(part.runs, c.name, sc.id, a, "mean_abs_r_a"),
                     mean_metric(part.runs, c.name, sc.id, a, "max_abs_r_a")});
    }
  return out;
}

}  // namespace detail

Scenario scenario_variant(const Scenario& base, const std::string& suffix, const std::function<void(Scenario&)>& mutate) {
  Scenario v = base;
  mutate(v);
  if (identical(v, base)) return base;  // the base level of a sweep is the scenario itself, seeds and all
  v.id = base.id + "-" + suffix;
  validate(v, "scenario " + clip_input(v.id));
  return v;
}

const TestRow* find_test(const std::vector<TestRow>& tests, const std::string& cell, const std::string& scenario,
                         const std::string& a, const std::string& b, const std::string& metric) {
  for (const auto& t : tests) {
    if (t.cell != cell || t.scenario != scenario || t.metric != metric) continue;
    if (t.method_a == a && t.method_b == b) return &t;
  }
  return nullptr;
}

}  // namespace krbms
