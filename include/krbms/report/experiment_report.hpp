// Writes an experiment's outputs (study/experiments.hpp).
#pragma once
#include <string>

#include "krbms/study/experiments.hpp"

namespace krbms {

/// Writes DIR/<part>/{runs,summary,tests}.csv + grid.json (DIR itself for a
/// single part), DIR/<name>.json with the typed results
/// (io/experiment_json), DIR/table.md (report/experiment_tables), and for
/// robustness DIR/robustness.csv (robustness_csv).
void write_experiment(const std::string& dir, const ExperimentResult& result, const MpcTuning& tuning);

/// One line per (cell, scenario, mismatch class, method): the trials' mean
/// and p95 OV, mean t80 and its ratio to the oracle's, the goal, and the
/// paired differences against the recommended controller (kad, kRecommendedMethod).
std::string robustness_csv(const RobustnessResult& r);

}  // namespace krbms
