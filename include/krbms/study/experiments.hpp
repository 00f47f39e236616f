// The paper's further experiments (spec §8), each a function of settings
// returning a typed result (its own header); this header gathers them and
// runs one by name for the front ends and krbms reproduce. Reporters format
// the results (report/experiment_tables), io serializes them
// (io/experiment_json), the claim rules read them (study/claims).
#pragma once
#include <string>
#include <variant>
#include <vector>

#include "krbms/study/ablation.hpp"
#include "krbms/study/crosscell.hpp"
#include "krbms/study/experiment.hpp"
#include "krbms/study/gating.hpp"
#include "krbms/study/residual.hpp"
#include "krbms/study/robustness.hpp"
#include "krbms/study/sweeps.hpp"

namespace krbms {

/// One experiment's result; the alternative says which experiment it is.
using ExperimentResult =
    std::variant<CrosscellResult, MismatchResult, NoiseResult, DriftResult, AblationResult, ResidualResult,
                 SohSweepResult, TempSweepResult, GatingResult, RobustnessResult>;

/// crosscell, mismatch, noise, drift, ablation, residual, sohsweep, tempsweep, gating, robustness.
const std::vector<std::string>& experiment_names();
/// Throws UsageError for an unknown name or no cells.
ExperimentResult run_experiment(const std::string& name, const ExperimentSettings& s);

/// What every result has: name, title, grids.
const ExperimentOutput& output_of(const ExperimentResult& r);

/// The result of type T among `v` (the first), nullptr when not there.
template <class T>
const T* find_result(const std::vector<ExperimentResult>& v) {
  for (const auto& r : v)
    if (const T* t = std::get_if<T>(&r)) return t;
  return nullptr;
}

}  // namespace krbms
