// krbms fit-paper: the paper twin's unpublished cell values, fitted to the
// model-only rows of its Table 3 (study/fit_paper, docs/assumptions.md A40).
#include <cmath>
#include <cstdio>
#include <iostream>
#include <memory>

#include "commands.hpp"
#include "krbms/io/atomic_file.hpp"
#include "krbms/io/paper_fit_toml.hpp"
#include "krbms/jobs/parse.hpp"
#include "krbms/sim/builtin_cells.hpp"

namespace krbms::cli {

namespace {

struct FitPaperOptions {
  std::string out, cells = "RW9,RW3,RW20,RW13", cell_set = kLiteratureCellSet;
  std::uint64_t trials = 20;
  int max_evaluations = 400;
  unsigned threads = 0;
  bool lambda = false;
  CLI::Option* cell_set_option = nullptr;
};

/// --fit-lambda: K-R's ridge lambda from the K-R t80 column, on the fitted cells.
int run_fit_lambda(const FitPaperOptions& o) {
  const std::string set = o.cell_set_option && o.cell_set_option->count() ? o.cell_set : kPaperFitCellSet;
  std::vector<CellParams> cells;
  std::vector<std::vector<PaperFitTarget>> rows;
  for (const auto& n : split_list(o.cells)) {
    cells.push_back(builtin_cell(n, set));
    rows.push_back(paper_lambda_targets(n));
  }
  PaperFitOptions opt;
  opt.trials = o.trials;
  opt.threads = o.threads;
  const PaperLambdaFit f = fit_lambda_to_rows(cells, rows, opt);
  write_file_atomic(o.out, paper_lambda_to_toml(f, set));
  std::printf("K-R ridge lambda from the t80 of %zu K-R rows of Table 3 (cells of the %s set, %llu trials each):\n",
              f.rows.size(), set.c_str(), static_cast<unsigned long long>(o.trials));
  for (std::size_t k = 0; k < f.lambdas.size(); ++k)
    std::printf("  lambda %10.4g  cost %12.4g  rows within 1 %%: %zu of %zu%s\n", f.lambdas[k], f.costs[k], f.rows_within[k],
                f.rows.size(), k == f.best ? "  <- lowest cost" : "");
  if (std::isnan(f.within_lo))
    std::printf("lambda %.4g (lowest cost); at no grid value next to it is every row within 1 %%\n", f.lambda);
  else
    std::printf("lambda %.4g (lowest cost); every row within 1 %% for lambda %.4g to %.4g on the grid\n", f.lambda, f.within_lo,
                f.within_hi);
  std::printf("written: %s\n", o.out.c_str());
  return 0;
}

int run_fit_paper(const FitPaperOptions& o) {
  if (o.lambda) return run_fit_lambda(o);
  std::vector<CellParams> cells;
  for (const auto& n : split_list(o.cells)) cells.push_back(builtin_cell(n, o.cell_set));
  PaperFitOptions opt;
  opt.trials = o.trials;
  opt.threads = o.threads;
  opt.max_evaluations = o.max_evaluations;
  const PaperFit f = fit_paper(cells, opt, stage_progress(progress_bars(), "paper fit"));
  std::string text = paper_fit_to_toml(f, cells);
  if (o.cell_set != kLiteratureCellSet) {  // the start is not the usual one: the file says so
    const std::size_t at = text.find("\ntrials = ");
    text.insert(at == std::string::npos ? 0 : at + 1,
                "# started from the " + o.cell_set + " cell set (krbms fit-paper --cell-set " + o.cell_set + ")\n");
  }
  write_file_atomic(o.out, text);
  for (const auto& c : f.cells) {
    std::printf("%-5s cost %.2f over %zu residuals, %d evaluations%s\n", c.cell.c_str(), c.cost, c.residuals,
                c.evaluations, c.at_bound.empty() ? "" : " (some values on a bound)");
    for (int p = 0; p < kPaperFitParams; ++p) {
      const auto i = static_cast<std::size_t>(p);
      std::printf("      %-22s %12.5g  +- %5.1f %%  (start %.4g)\n", kPaperFitNames[i], c.value[i], 100.0 * c.rel_sigma[i],
                  c.start[i]);
    }
  }
  std::printf("written: %s\n", o.out.c_str());
  return 0;
}

}  // namespace

void add_fit_paper_command(CLI::App& app, Commands& commands) {
  auto o = std::make_shared<FitPaperOptions>();
  auto* cmd = app.add_subcommand(
      "fit-paper", "fit the paper twin's unpublished R0, R1, C1, R2, C2 and m*cp per cell to its CC-CV and K-only rows");
  cmd->add_option("--out", o->out, "the fitted set as TOML (the checked-in one is data/paper_fit.toml)")->required();
  cmd->add_option("--cells", o->cells, "built-in cells to fit, comma-separated");
  o->cell_set_option =
      add_cell_set_option(cmd, o->cell_set)
          ->description("the built-in set whose values the fit starts from: literature (published LCO values; the "
                        "default, as data/paper_fit.toml was made) or paper-fit (the checked-in fit, refined); with "
                        "--fit-lambda, the cells the lambda is fitted on (default there: paper-fit)")
          ->default_str(kLiteratureCellSet);
  cmd->add_flag("--fit-lambda", o->lambda,
                "fit K-R's ridge lambda (A5) to the t80 of Table 3's K-R rows instead of the cells (a log grid 0.1 to "
                "10^4 in 0.1-decade steps; data/paper_lambda.toml), on the paper-fit cells unless --cell-set is given");
  cmd->add_option("--trials", o->trials, "trials per row at every evaluation (common random numbers)")
      ->check(between(std::uint64_t{1}, std::uint64_t{200}));
  cmd->add_option("--max-evaluations", o->max_evaluations, "BOBYQA's evaluation budget per cell")
      ->check(between(10, 100000));
  cmd->add_option("--threads", o->threads, "worker threads (0: all cores)");
  add_quiet_flag(cmd);
  commands.push_back({cmd, [o] { return run_fit_paper(*o); }});
}

}  // namespace krbms::cli
