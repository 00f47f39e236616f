// Number-to-text helpers shared by every layer above sim (tables, CSV,
// messages). Formatting only: no I/O.
#pragma once
#include <string>

namespace krbms {

/// %.17g: the shortest text that reads back as the same double.
std::string exact_number(double v);

/// A CSV cell: exact_number, or "nan", "inf", "-inf".
std::string csv_number(double v);

/// A value in an error message: %.10g, "NaN", "+Inf" or "-Inf".
std::string format_value(double v);

/// A p-value for a table: "n/a", "<1e-300", 1.2e-05 or 0.034.
std::string format_p(double p);

/// One double through a printf format ("%.3f"); the format must take exactly one double.
std::string printf_number(const char* format, double v);

}  // namespace krbms
