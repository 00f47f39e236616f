// The experiments' markdown tables (table.md, the CLI's output and the
// sections of report.md), formatted from the typed results.
#pragma once
#include <string>

#include "krbms/study/experiments.hpp"

namespace krbms {

std::string table_md(const CrosscellResult& r);
std::string table_md(const SweepResult& r);
std::string table_md(const AblationResult& r);
std::string table_md(const ResidualResult& r);
std::string table_md(const RobustnessResult& r);
/// Parts of the robustness table: per class and method; the verdicts; the
/// near-oracle goal per (cell, scenario, class) -- only K-DO's misses when
/// `misses_only` ("K-DO meets the goal in every row." when there are none).
std::string robustness_class_table_md(const RobustnessResult& r);
std::string robustness_verdicts_md(const RobustnessResult& r);
/// One paragraph: the recommended controller, the rows where it meets the goal, and those it misses.
std::string recommended_summary_md(const RobustnessResult& r);
std::string robustness_goal_table_md(const RobustnessResult& r, bool misses_only);
std::string table_md(const GatingResult& r);

/// The table of whichever experiment `r` is.
std::string experiment_table_md(const ExperimentResult& r);

}  // namespace krbms
