// Small validation helpers shared by every input boundary. Each throws
// InputError with "<where>: <field> = <value>: <problem>".
#pragma once
#include <string>

#include "krbms/sim/text.hpp"

namespace krbms {


[[noreturn]] void fail_field(const std::string& where, const std::string& field, double value,
                             const std::string& problem);

void require_finite(const std::string& where, const std::string& field, double v);
void require_positive(const std::string& where, const std::string& field, double v);
void require_nonnegative(const std::string& where, const std::string& field, double v);
/// lo < v <= hi  (lo_open) or lo <= v <= hi.
void require_range(const std::string& where, const std::string& field, double v, double lo, double hi,
                   bool lo_open = false);

}  // namespace krbms
