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
#include "krbms/report/paper_compare.hpp"
#include "krbms/sim/error.hpp"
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
  std::string reading;  // empty: krbms's reading (the paper scenario set as it is)
  int global_evaluations = 0;
};

/// A reading named BELIEF/wS1-S3-S5 (study/fit_paper parse_reading; every
/// reading of paper_reading_family is named so); UsageError otherwise.
PaperReading reading_by_name(const std::string& name, const char* flag = "--reading") {
  const PaperReading r = parse_reading(name);
  if (r.name.empty())
    throw UsageError(std::string(flag) + " '" + name + "': not BELIEF/wS1-S3-S5 (BELIEF fresh, aged or true; each window in s, 0 for the "
                     "stop rule or 60 to 86400; e.g. aged/w3800-3800-2100; krbms paper-readings compares " +
                     std::to_string(paper_reading_family().size()) + " such readings)");
  return r;
}

/// A comment line before the file's first "trials = " key: what the fit started from or ran under.
std::string with_header_line(std::string text, const std::string& line) {
  const std::size_t at = text.find("\ntrials = ");
  text.insert(at == std::string::npos ? 0 : at + 1, "# " + line + "\n");
  return text;
}

std::string reading_line(const PaperReading& r) {
  return "under the reading " + r.name + ": " + describe_reading(r) + " (krbms fit-paper --reading)";
}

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
  if (!o.reading.empty()) opt.reading = reading_by_name(o.reading);
  const PaperLambdaFit f = fit_lambda_to_rows(cells, rows, opt);
  write_file_atomic(o.out, o.reading.empty() ? paper_lambda_to_toml(f, set)
                                             : with_header_line(paper_lambda_to_toml(f, set), reading_line(opt.reading)));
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
  opt.global_evaluations = o.global_evaluations;
  if (!o.reading.empty()) opt.reading = reading_by_name(o.reading);
  const PaperFit f = fit_paper(cells, opt, stage_progress(progress_bars(), "paper fit"));
  std::string text = paper_fit_to_toml(f, cells);
  if (!o.reading.empty()) text = with_header_line(text, reading_line(opt.reading));  // not krbms's reading: the file says which
  if (o.cell_set != kLiteratureCellSet)  // the start is not the usual one: the file says so
    text = with_header_line(text, "started from the " + o.cell_set + " cell set (krbms fit-paper --cell-set " + o.cell_set + ")");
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
  cmd->add_option("--reading", o->reading,
                  "fit under this reading of the paper's protocol: BELIEF/wS1-S3-S5, BELIEF fresh, aged or true (A10), the "
                  "fixed window of S1, S3, S5 in s, 0 for the stop rule; e.g. aged/w3800-3800-2100 (default: the paper "
                  "scenario set as krbms reads it)");
  cmd->add_option("--global-evaluations", o->global_evaluations,
                  "a global stage first: NLopt CRS2 over the bounds with this budget per cell, then BOBYQA (default 0: none)")
      ->check(between(0, 100000));
  cmd->add_option("--threads", o->threads, "worker threads (0: all cores)");
  add_quiet_flag(cmd);
  commands.push_back({cmd, [o] { return run_fit_paper(*o); }});
}

namespace {

struct PaperReadingsCliOptions {
  std::string out, readings;
  PaperReadingsOptions study;
};

int run_paper_readings(const PaperReadingsCliOptions& o) {
  std::vector<PaperReading> readings;
  if (o.readings.empty()) readings = paper_reading_family();
  else
    for (const auto& n : split_list(o.readings)) readings.push_back(reading_by_name(n, "--readings"));
  const auto results = compare_paper_readings(readings, o.study, stage_progress(progress_bars(), "readings"));
  const std::string md = paper_readings_md(results, o.study);
  if (!o.out.empty()) write_file_atomic(o.out, md);
  std::cout << md;
  return 0;
}

}  // namespace

void add_paper_readings_command(CLI::App& app, Commands& commands) {
  auto o = std::make_shared<PaperReadingsCliOptions>();
  o->study.fit.trials = 8;
  o->study.fit.max_evaluations = 300;
  auto* cmd = app.add_subcommand(
      "paper-readings",
      "issue 31: identify the plant, lambda and MPC under each reading of the paper's protocol (belief convention x "
      "metric windows) and count the Table 3 numbers each reproduces");
  cmd->add_option("--readings", o->readings,
                  "readings, comma-separated, each BELIEF/wS1-S3-S5 as fit-paper --reading (default: the whole family, 57 readings)");
  cmd->add_option("--cells", o->study.cells, "built-in cells")->delimiter(',');
  add_cell_set_option(cmd, o->study.start_cell_set)
      ->description("the built-in set whose values every plant fit starts from (literature, as data/paper_fit.toml was made)")
      ->default_str(kLiteratureCellSet);
  cmd->add_option("--trials", o->study.trials, "evaluation trials per (cell, scenario, method)")
      ->check(between(std::uint64_t{1}, std::uint64_t{1000}));
  cmd->add_option("--fit-trials", o->study.fit.trials, "trials per row at every evaluation of the fits (common random numbers)")
      ->check(between(std::uint64_t{1}, std::uint64_t{200}));
  cmd->add_option("--fit-evaluations", o->study.fit.max_evaluations, "BOBYQA's budget per cell")->check(between(10, 100000));
  cmd->add_option("--global-evaluations", o->study.fit.global_evaluations,
                  "a CRS2 stage before BOBYQA with this budget per cell (default 0: none)")
      ->check(between(0, 100000));
  cmd->add_option("--seed", o->study.base_seed, "the evaluation grid's base seed")->check(CLI::NonNegativeNumber);
  cmd->add_option("--threads", o->study.threads, "worker threads (0: all cores)");
  cmd->add_option("--out", o->out, "also write the table to this Markdown file");
  add_quiet_flag(cmd);
  commands.push_back({cmd, [o] { return run_paper_readings(*o); }});
}

}  // namespace krbms::cli
