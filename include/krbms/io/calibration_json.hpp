// `krbms calibrate --json` and `krbms inspect --json`: a calibration and a
// file summary (study/calibrate.hpp) as JSON.
#pragma once
#include <nlohmann/json.hpp>

#include "krbms/study/calibrate.hpp"

namespace krbms {

nlohmann::json calibration_json(const CalibrationResult& r);
nlohmann::json inspect_json(const FileSummary& s);

}  // namespace krbms
