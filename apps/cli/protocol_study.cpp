// krbms protocol-study: which reading of the paper's unstated stop rule and
// metric window reproduces its model-only rows (docs/assumptions.md A11).
#include <iostream>
#include <memory>

#include "commands.hpp"
#include "krbms/io/atomic_file.hpp"
#include "krbms/report/protocol_report.hpp"
#include "krbms/sim/builtin_cells.hpp"

namespace krbms::cli {

namespace {

struct ProtocolStudyOptions {
  std::uint64_t trials = 20, seed = 0;
  unsigned threads = 0;
  std::string out;
  std::string cell_set = kLiteratureCellSet;  // the protocol is chosen before any fit
};

int run_protocol_study_command(const ProtocolStudyOptions& o) {
  std::vector<CellParams> cells;
  for (const auto& n : builtin_cell_names()) cells.push_back(builtin_cell(n, o.cell_set));
  const ProtocolStudy s = run_protocol_study(cells, o.trials, o.seed, o.threads,
                                             stage_progress(progress_bars(), "protocol study"));
  const std::string md = protocol_study_md(s, o.trials);
  if (!o.out.empty()) write_file_atomic(o.out, md);
  std::cout << md;
  return 0;
}

}  // namespace

void add_protocol_study_command(CLI::App& app, Commands& commands) {
  auto o = std::make_shared<ProtocolStudyOptions>();
  auto* cmd = app.add_subcommand("protocol-study",
                                 "compare readings of the paper's stop rule and metric window with its Table 3");
  cmd->add_option("--trials", o->trials, "trials per (cell, scenario, method)")
      ->check(between(std::uint64_t{1}, std::uint64_t{1000}));
  cmd->add_option("--seed", o->seed, "base seed")->check(CLI::NonNegativeNumber);
  cmd->add_option("--threads", o->threads, "worker threads (0: all cores)");
  cmd->add_option("--out", o->out, "also write the tables to this Markdown file");
  add_cell_set_option(cmd, o->cell_set)->default_str(kLiteratureCellSet);
  add_quiet_flag(cmd);
  commands.push_back({cmd, [o] { return run_protocol_study_command(*o); }});
}

}  // namespace krbms::cli
