// Reporters over run records: they only format, to strings the caller writes.
#pragma once
#include <string>
#include <vector>

#include "krbms/io/grid_json.hpp"  // run_json
#include "krbms/sim/simulate.hpp"
#include "krbms/sim/text.hpp"

namespace krbms {

/// Column names of runs.csv: cell, scenario, method, trial, seed, then metric_names().
std::vector<std::string> run_columns();
std::string runs_csv(const std::vector<RunRecord>& runs);
std::string trace_csv(const std::vector<TraceRow>& trace);

/// A readable side-by-side table of runs (one row per run).
std::string runs_table(const std::vector<RunRecord>& runs);


}  // namespace krbms
