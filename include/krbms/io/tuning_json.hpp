// The EKF tuning as JSON (krbms tune-ekf --out FILE).
#pragma once
#include <cstdint>
#include <string>

#include "krbms/study/grid.hpp"

namespace krbms {

/// {heldout_base_seed, heldout_trials, cccv_t80_s, chosen{...}, candidates[...]}, indented by one, with a
/// final newline.
/// `cell_set`, `scenario_set`: the built-in sets it ran on, written as keys
/// when not empty (the CLI states them when they are not the defaults).
std::string ekf_tuning_json_text(const EkfTuning& tuning, std::uint64_t heldout_trials, bool defaults_match,
                                 const std::string& cell_set = {}, const std::string& scenario_set = {});

}  // namespace krbms
