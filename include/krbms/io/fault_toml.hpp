// TOML files of sensor faults and of supervisor settings (issue 8,
// docs/safety.md). Errors name the file, the line, the key and the value;
// unknown keys are refused (a misspelt key would otherwise be ignored).
#pragma once
#include <string>

#include "krbms/study/fault_campaign.hpp"
#include "krbms/sim/sensor_faults.hpp"

namespace krbms {

/// At most this many [[fault]] entries in one file.
inline constexpr std::size_t kMaxFaultsPerFile = 64;

/// A fault file: one [[fault]] table per fault, with
///   kind        string, required: dropout_nan, dropout_stale, stuck, spike, offset, drift, fuzz
///   channel     string: voltage, current, temperature, soc (required but for fuzz)
///   onset_s     number >= 0, required
///   duration_s  number > 0 or inf (default: to the end of the charge)
///   magnitude   number in the channel's unit: required for spike, offset, drift;
///               stuck: the stuck value (omitted: the reading at the onset)
///   rate_per_s  number > 0, required for spike and fuzz
///   ramp_s      number > 0, required for drift
FaultPlan parse_fault_plan_toml(const std::string& text, const std::string& file);
FaultPlan load_fault_plan_toml(const std::string& path);

/// A supervisor file: top-level keys named as the SupervisorConfig fields
/// (supervisor_field_names()), numbers; debounce and model_debounce whole
/// numbers; frozen_check a boolean. The overrides are checked on the default
/// configuration, so mis-ordered limits fail here, at load time.
SupervisorOverrides parse_supervisor_toml(const std::string& text, const std::string& file);
SupervisorOverrides load_supervisor_toml(const std::string& path);

}  // namespace krbms
