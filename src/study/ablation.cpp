#include "krbms/study/ablation.hpp"

#include "experiment_support.hpp"

namespace krbms {

AblationResult run_ablation(const ExperimentSettings& s) {
  detail::require_cells(s, "ablation");
  AblationResult out;
  out.name = "ablation";
  out.title = "Ablation: K-only, KR_no_cross, KR_no_SOH, KR_linear, KR_full";
  std::vector<std::string> methods;
  for (const auto& m : kAblationMethods) methods.push_back(m.name);
  out.parts.push_back(detail::run_part("", s, s.cells, detail::paper_scenarios(s), methods, s.params, "ablation"));
  const ExperimentPart& part = out.parts[0];
  const auto tests = paired_tests(part.runs, part.grid);
  for (const auto& c : part.grid.cells)
    for (const auto& sc : part.grid.scenarios) {
      AblationRow row;
      row.cell = c.name;
      row.scenario = sc.id;
      for (const auto& m : kAblationMethods) row.ov_mV.*m.value = detail::mean_metric(part.runs, c.name, sc.id, m.name, "ov_mV");
      for (const auto& m : kAblationMethods) row.t80_s.*m.value = detail::mean_metric(part.runs, c.name, sc.id, m.name, "t80_s");
      if (const TestRow* t = find_test(tests, c.name, sc.id, "kr", "kr_linear", "ov_mV")) {
        row.kr_vs_linear_ov_diff_mV = t->t.mean_diff;
        row.kr_vs_linear_ov_p = t->t.p;
      }
      if (const TestRow* t = find_test(tests, c.name, sc.id, "kr", "kr_linear", "t80_s"))
        row.kr_vs_linear_t80_diff_s = t->t.mean_diff;
      out.rows.push_back(row);
    }
  return out;
}

}  // namespace krbms
