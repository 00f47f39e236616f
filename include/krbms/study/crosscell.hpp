// Cross-cell validation (spec §8): the reservoir read-out fitted offline on
// two cells' online K-R charges, frozen, and run on the two other cells,
// against online K-R there.
#pragma once
#include <cstddef>
#include <string>
#include <vector>

#include "krbms/study/experiment.hpp"

namespace krbms {

/// Frozen (a) vs online K-R (b) in one (test cell, scenario).
struct CrosscellRow : Contrast {
  double frozen_refits = 0;  ///< refits of the frozen controller summed over trials (0: it never trains)
};

struct CrosscellSplit {
  int split = 0;                      ///< 1, 2, 3
  std::vector<std::string> train;     ///< the two training cells
  std::vector<std::string> test;      ///< the two unseen cells
  std::size_t pairs = 0;              ///< pooled (feature, target) training pairs
  std::vector<double> weights;        ///< the 16 frozen read-out weights
  std::vector<CrosscellRow> rows;
};

struct CrosscellResult : ExperimentOutput {
  std::vector<CrosscellSplit> splits;  ///< parts[k] is split k + 1's grid
};

CrosscellResult run_crosscell(const ExperimentSettings& s);

/// Offline ridge fit of the reservoir read-out on pooled samples (the frozen
/// cross-cell weights): lambda scaled by N / window so each sample is
/// regularized as online. Returns 16 weights; throws InputError on failure.
std::vector<double> fit_offline_weights(const std::vector<TrainingSample>& samples, const KrConfig<double>& cfg);

}  // namespace krbms
