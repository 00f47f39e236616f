// The sweeps of the paper (spec §8): one scenario field over levels, K-R
// against K-only at each. They share one mechanism (src/study/sweeps.cpp);
// each has its own result type so that claims and figures find it by type.
#pragma once
#include <string>
#include <vector>

#include "krbms/study/experiment.hpp"

namespace krbms {

/// K-R (a) vs K-only (b) at one level of the swept field.
struct SweepRow : Contrast {
  std::string base_scenario;  ///< the scenario the level was applied to ("S3")
  double level = 0;           ///< the field's value (mismatch fraction, noise scale, ...)
};

struct SweepResult : ExperimentOutput {
  std::string field_label;    ///< the swept field, as the table's column names it
  std::vector<SweepRow> rows; ///< per (cell, base scenario, level), in grid order
};

/// Believed resistances 10, 25, 50 % low, on RW9 and RW20.
struct MismatchResult : SweepResult {};
/// Every sensor sigma x1, x2, x4.
struct NoiseResult : SweepResult {};
/// Plant R_int ramping to +0 % and +30 % over the charge.
struct DriftResult : SweepResult {};
/// SOH 1.00 -> 0.70 in S5 conditions.
struct SohSweepResult : SweepResult {};
/// Ambient 5 -> 45 degC in S1 conditions.
struct TempSweepResult : SweepResult {};

inline constexpr double kNoiseTopScale = 4.0;   ///< the noise sweep's highest level (claim C8)
inline constexpr double kDriftTopFrac = 0.30;   ///< the drift sweep's highest level (claim C9)

MismatchResult run_mismatch(const ExperimentSettings& s);
NoiseResult run_noise(const ExperimentSettings& s);
DriftResult run_drift(const ExperimentSettings& s);
SohSweepResult run_sohsweep(const ExperimentSettings& s);
TempSweepResult run_tempsweep(const ExperimentSettings& s);

}  // namespace krbms
