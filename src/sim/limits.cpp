#include "krbms/sim/limits.hpp"

#include <cmath>

#include "krbms/sim/error.hpp"

namespace krbms::limits {

void check_limit(const std::string& what, std::uint64_t value, std::uint64_t limit, const std::string& why) {
  if (value <= limit) return;
  throw UsageError(what + " = " + std::to_string(value) + " is more than the limit of " + std::to_string(limit) +
                   (why.empty() ? "" : " (" + why + ")") + "; the limits are in include/krbms/sim/limits.hpp");
}

std::uint64_t steps_of(double horizon_s, double dt_s) {
  const double n = std::ceil(horizon_s / dt_s);
  if (!(n > 0) || !(n < 1.8e19)) return UINT64_MAX;
  return static_cast<std::uint64_t>(n);
}

}  // namespace krbms::limits
