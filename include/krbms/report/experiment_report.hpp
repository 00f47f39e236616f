// Writes an experiment's outputs (study/experiments.hpp).
#pragma once
#include <string>

#include "krbms/study/experiments.hpp"

namespace krbms {

/// Writes DIR/<part>/{runs,summary,tests}.csv + grid.json (DIR itself for a
/// single part), DIR/<name>.json with the extra numbers, DIR/table.md.
void write_experiment(const std::string& dir, const ExperimentOutput& out, const MpcTuning& tuning);

}  // namespace krbms
