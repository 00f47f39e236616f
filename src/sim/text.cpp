#include "krbms/sim/text.hpp"

#include <cmath>
#include <cstdio>
#include <fmt/format.h>

namespace krbms {

std::string format_p(double p) {
  if (!std::isfinite(p)) return "n/a";
  if (p < 1e-300) return "<1e-300";
  return p < 1e-3 ? fmt::format("{:.1e}", p) : fmt::format("{:.3f}", p);
}

std::string printf_number(const char* format, double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, format, v);
  return buf;
}

}  // namespace krbms
