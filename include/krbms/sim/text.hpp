// Number-to-text helpers shared by every layer above sim (tables, CSV,
// messages). Formatting only: no I/O.
#pragma once
#include <string>

namespace krbms {

/// A p-value for a table: "n/a", "<1e-300", 1.2e-05 or 0.034.
std::string format_p(double p);

/// One double through a printf format ("%.3f"); the format must take exactly one double.
std::string printf_number(const char* format, double v);

}  // namespace krbms
