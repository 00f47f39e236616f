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
std::string table_md(const NearOracleResult& r);
std::string table_md(const GatingResult& r);

/// The table of whichever experiment `r` is.
std::string experiment_table_md(const ExperimentResult& r);

}  // namespace krbms
