#include "krbms/sim/validate.hpp"

#include <cmath>
#include <cstdio>

#include "krbms/sim/error.hpp"

namespace krbms {


void fail_field(const std::string& where, const std::string& field, double value, const std::string& problem) {
  throw InputError(where + ": " + field + " = " + format_value(value) + ": " + problem);
}

void require_finite(const std::string& where, const std::string& field, double v) {
  if (!std::isfinite(v)) fail_field(where, field, v, "must be a finite number");
}

void require_positive(const std::string& where, const std::string& field, double v) {
  require_finite(where, field, v);
  if (!(v > 0.0)) fail_field(where, field, v, "must be > 0");
}

void require_nonnegative(const std::string& where, const std::string& field, double v) {
  require_finite(where, field, v);
  if (v < 0.0) fail_field(where, field, v, "must be >= 0");
}

void require_range(const std::string& where, const std::string& field, double v, double lo, double hi,
                   bool lo_open) {
  require_finite(where, field, v);
  const bool ok = (lo_open ? v > lo : v >= lo) && v <= hi;
  if (!ok)
    fail_field(where, field, v,
               std::string("must be in ") + (lo_open ? "(" : "[") + format_value(lo) + ", " + format_value(hi) + "]");
}

}  // namespace krbms
