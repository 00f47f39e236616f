// krbms compare: one cell charged side by side with several methods, on the
// same sensor noise (trial 0).
#include <cstdint>
#include <iostream>
#include <memory>

#include "commands.hpp"
#include "krbms/jobs/charge_jobs.hpp"
#include "krbms/report/records.hpp"
#include "krbms/study/grid.hpp"

namespace krbms::cli {

namespace {

struct CompareOptions {
  Selection sel;
  Tuning tune;
  std::uint64_t base_seed = 0;
  std::vector<std::string> methods = main_grid_methods();
};

int run_compare(const CompareOptions& o) {
  CompareRequest req;
  req.cell = o.sel.load_cell();
  req.scenario = o.sel.load_scenario();
  req.methods = o.methods;
  req.base_seed = o.base_seed;
  req.params = o.tune.params();
  const CompareResult res = run_compare_job(req);
  const Scenario& sc = req.scenario;
  // The sets, when not the defaults (the line is as before otherwise).
  const std::string cell_set = o.sel.cell.stated_cell_set(), scenario_set = o.sel.scenario.stated_scenario_set();
  std::cout << "Cell " << req.cell.name << (cell_set.empty() ? "" : " (" + cell_set + " cell set)") << ", scenario "
            << sc.id << (scenario_set.empty() ? "" : " (" + scenario_set + " scenario set)") << " (" << sc.name
            << "): ambient " << sc.t_amb_c
            << " C, SOH " << sc.soh << ", mismatch " << sc.mismatch * 100 << " %, CC " << sc.c_rate << " C, SOC "
            << sc.soc0 << " -> window " << sc.horizon_s << " s; trial 0 of base seed " << req.base_seed
            << ", same sensor noise for every method\n\n";
  std::cout << runs_table(res.runs);
  return 0;
}

}  // namespace

void add_compare_command(CLI::App& app, Commands& commands) {
  auto o = std::make_shared<CompareOptions>();
  auto* cmp = app.add_subcommand("compare", "charge one cell side by side with several methods (same noise)");
  o->sel.add_to(cmp);
  o->tune.add_to(cmp);
  cmp->add_option("--base-seed", o->base_seed, "base seed of the trial schedule (trial 0)")->check(CLI::NonNegativeNumber);
  cmp->add_option("--methods", o->methods, "methods to compare, comma-separated: " + method_names_help())->delimiter(',');
  commands.push_back({cmp, [o] { return run_compare(*o); }});
}

}  // namespace krbms::cli
