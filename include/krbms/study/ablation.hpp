// Ablation (spec §8): K-only, KR_no_cross, KR_no_SOH, KR_linear and KR_full
// on the main grid's cells and scenarios.
#pragma once
#include <array>
#include <optional>
#include <string>
#include <vector>

#include "krbms/study/experiment.hpp"

namespace krbms {

/// One number per ablation method.
struct AblationValues {
  double konly = 0, kr_no_cross = 0, kr_no_soh = 0, kr_linear = 0, kr = 0;
};

/// The ablation's methods in table order: registry name and member.
struct AblationMethod {
  const char* name;
  double AblationValues::*value;
};
inline constexpr std::array<AblationMethod, 5> kAblationMethods = {{{"konly", &AblationValues::konly},
                                                                    {"kr_no_cross", &AblationValues::kr_no_cross},
                                                                    {"kr_no_soh", &AblationValues::kr_no_soh},
                                                                    {"kr_linear", &AblationValues::kr_linear},
                                                                    {"kr", &AblationValues::kr}}};

struct AblationRow {
  std::string cell, scenario;
  AblationValues ov_mV;   ///< mean overshoot over trials
  AblationValues t80_s;   ///< mean t80 over trials
  /// KR_full − KR_linear, paired; empty when the part has no such test.
  std::optional<double> kr_vs_linear_ov_diff_mV, kr_vs_linear_ov_p, kr_vs_linear_t80_diff_s;
};

struct AblationResult : ExperimentOutput {
  std::vector<AblationRow> rows;  ///< per (cell, scenario), in grid order
};

AblationResult run_ablation(const ExperimentSettings& s);

}  // namespace krbms
