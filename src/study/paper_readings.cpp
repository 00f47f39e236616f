#include "krbms/study/paper_readings.hpp"

#include "krbms/sim/builtin_cells.hpp"
#include "krbms/sim/error.hpp"

namespace krbms {

std::vector<PaperReadingResult> compare_paper_readings(const std::vector<PaperReading>& readings,
                                                       const PaperReadingsOptions& opt, const Progress& progress) {
  if (readings.empty()) throw UsageError("paper-readings: no readings to compare");
  if (opt.cells.empty()) throw UsageError("paper-readings: no cells");
  if (opt.trials == 0 || opt.fit.trials == 0) throw UsageError("paper-readings: trials must be at least 1");
  std::vector<PaperReadingResult> out;
  for (std::size_t k = 0; k < readings.size(); ++k) {
    PaperReadingResult r;
    r.reading = readings[k];
    PaperFitOptions fit = opt.fit;
    fit.reading = r.reading;
    fit.threads = opt.threads;
    // Training 1: the plant, per cell, from the start set's values (literature: as data/paper_fit.toml was made).
    std::vector<CellParams> cells;
    std::vector<std::vector<PaperFitTarget>> kr_rows;
    for (const std::string& name : opt.cells) {
      const CellParams lit = builtin_cell(name, opt.start_cell_set);
      r.cells.push_back(fit_cell_to_rows(lit, paper_fit_targets(name, r.reading), fit));
      r.fit_cost += r.cells.back().cost;
      cells.push_back(apply_paper_fit(lit, r.cells.back().value));
      kr_rows.push_back(paper_lambda_targets(name));
    }
    // Training 2: lambda from the K-R t80 column, on the fitted cells.
    r.lambda = fit_lambda_to_rows(cells, kr_rows, fit, opt.lambda_grid).lambda;
    // Tuning: the MPC by the paper's rule under this reading's S1.
    GridConfig g;
    g.cells = cells;
    for (const char* id : kReadingScenarios) g.scenarios.push_back(apply_reading(builtin_scenario(id), r.reading));
    g.methods = {"cccv", "mpc", "konly", "kr"};
    g.trials = opt.trials;
    g.base_seed = opt.base_seed;
    g.threads = opt.threads;
    g.params.kr.lambda = r.lambda;
    r.mpc = tune_mpc(cells, g.scenarios.front(), opt.base_seed, opt.mpc_heldout_trials, opt.threads);
    g.params.mpc.gain = r.mpc.gain;
    g.params.mpc.rate_limit_a_per_s = r.mpc.rate_limit_a_per_s;
    // Prediction: the main grid under the reading.
    r.rows = compare_with_paper(run_grid(g), true);
    r.agreement = paper_agreement(r.rows);
    out.push_back(std::move(r));
    if (progress) progress(k + 1, readings.size());
  }
  return out;
}

std::pair<std::size_t, std::size_t> agreement_of_method(const PaperAgreement& a, const std::string& method) {
  std::size_t within = 0, all = 0;
  for (const PaperNumber& n : a.numbers)
    if (n.method == method) ++all, within += n.within;
  return {within, all};
}

}  // namespace krbms
