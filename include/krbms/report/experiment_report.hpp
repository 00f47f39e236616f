// Writes an experiment's outputs (study/experiments.hpp).
#pragma once
#include <string>

#include "krbms/study/experiments.hpp"

namespace krbms {

/// Writes DIR/<part>/{runs,summary,tests}.csv + grid.json (DIR itself for a
/// single part), DIR/<name>.json with the typed results
/// (io/experiment_json), DIR/table.md (report/experiment_tables).
void write_experiment(const std::string& dir, const ExperimentResult& result, const MpcTuning& tuning);

}  // namespace krbms
