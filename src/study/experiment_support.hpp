// The helpers the experiments share (src/study only): scenarios and cells of
// an experiment, running one part, and the contrast rows of a part.
#pragma once
#include <string>
#include <vector>

#include "krbms/study/experiment.hpp"

namespace krbms::detail {

/// Throws UsageError when the settings have no cells.
void require_cells(const ExperimentSettings& s, const std::string& experiment);

/// The built-in scenarios S1, S3, S5, with the settings' window when set.
std::vector<Scenario> paper_scenarios(const ExperimentSettings& s);

/// The settings' cells with these names, in the settings' order; all of the
/// settings' cells when none has one of the names (custom cells).
std::vector<CellParams> pick_cells(const ExperimentSettings& s, const std::vector<std::string>& names);

/// One grid of an experiment: `methods` plus the settings' extra methods,
/// with the settings' trials, seed, threads and reuse.
ExperimentPart run_part(const std::string& part, const ExperimentSettings& s, std::vector<CellParams> cells,
                        std::vector<Scenario> scenarios, std::vector<std::string> methods,
                        const MethodParams<double>& params, const std::string& label, bool end_at_plant_limit = false);

/// Mean of `metric` (metric_value) over the trials of (cell, scenario, method); NaN when none.
double mean_metric(const std::vector<RunRecord>& runs, const std::string& cell, const std::string& scen,
                   const std::string& method, const std::string& metric);

/// a vs b for every (cell, scenario) of a part that has both paired tests.
std::vector<Contrast> contrasts(const ExperimentPart& part, const std::string& a, const std::string& b);

}  // namespace krbms::detail
