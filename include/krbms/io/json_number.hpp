// JSON numbers in every file krbms writes: finite doubles as numbers, NaN
// and +-Inf as null (JSON has no non-finite numbers).
#pragma once
#include <cmath>

#include <nlohmann/json.hpp>

namespace krbms {

inline nlohmann::json json_number(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }

}  // namespace krbms
