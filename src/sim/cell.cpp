#include "krbms/sim/cell.hpp"

#include <algorithm>
#include <cmath>

#include "krbms/base/lut.hpp"
#include "krbms/sim/error.hpp"
#include "krbms/sim/scenario.hpp"
#include "krbms/sim/schema.hpp"
#include "krbms/sim/validate.hpp"

namespace krbms {

void validate(const CellParams& c, const std::string& where) {
  // The ranges are the schema's (include/krbms/sim/schema.hpp); soh_min <=
  // soh_max follows soh_max, and the OCV table's shape and order come last.
  const auto& f = schema::fields<CellParams>();
  const std::vector<schema::Value> v = schema::values(c);
  for (std::size_t k = 0; k < f.size(); ++k) {
    if (f[k].kind == schema::Kind::kNumbers) continue;  // the OCV table, below
    schema::check_value(where, f[k], v[k]);
    if (f[k].name == "soh_max" && c.soh_min > c.soh_max)
      fail_field(where, "soh_min", c.soh_min, "must not exceed soh_max = " + format_value(c.soh_max));
  }
  require_printable(where, "name", c.name);
  require_printable(where, "source", c.source);
  const auto& t = c.ocv;
  if (t.soc.size() != t.v_volt.size())
    throw InputError(where + ": ocv.soc has " + std::to_string(t.soc.size()) + " points but ocv.v_volt has " +
                     std::to_string(t.v_volt.size()));
  if (t.soc.size() < 2 || t.soc.size() > 64)
    throw InputError(where + ": ocv table has " + std::to_string(t.soc.size()) + " points: needs 2 to 64");
  for (size_t k = 0; k < t.soc.size(); ++k) {
    const std::string idx = "[" + std::to_string(k) + "]";
    require_range(where, "ocv.soc" + idx, t.soc[k], 0.0, 1.0);
    require_range(where, "ocv.v_volt" + idx, t.v_volt[k], 1.0, 5.0);
    if (k > 0 && !(t.soc[k] > t.soc[k - 1]))
      fail_field(where, "ocv.soc" + idx, t.soc[k], "SOC grid must be strictly increasing (previous " +
                                                   format_value(t.soc[k - 1]) + ")");
    if (k > 0 && !(t.v_volt[k] > t.v_volt[k - 1]))
      fail_field(where, "ocv.v_volt" + idx, t.v_volt[k], "OCV must be strictly increasing with SOC (previous " +
                                                     format_value(t.v_volt[k - 1]) + ")");
  }
  // The table spans SOC 0 to 1: the plant never extrapolates it (issue 19).
  constexpr double kSpanTol = 1e-9;
  if (!(t.soc.front() <= kSpanTol))
    fail_field(where, "ocv.soc[0]", t.soc.front(), "the OCV table must start at SOC 0");
  if (!(t.soc.back() >= 1.0 - kSpanTol))
    fail_field(where, "ocv.soc[" + std::to_string(t.soc.size() - 1) + "]", t.soc.back(),
               "the OCV table must end at SOC 1");
}

void validate_pair(const CellParams& c, const Scenario& s, const std::string& where) {
  // The plant's SOH within the SOH range the cell was characterised over;
  // SOH 1 (the fresh reference) is always accepted (docs/assumptions.md).
  const double hi = std::max(c.soh_max, 1.0);
  if (!(s.soh >= c.soh_min && s.soh <= hi))
    fail_field(where, "soh", s.soh,
               "must be within cell " + c.name + "'s SOH range [" + format_value(c.soh_min) + ", " + format_value(hi) +
                   "] (soh_min, max(soh_max, 1))");
}

bool identical(const CellParams& a, const CellParams& b) { return schema::equal(a, b); }

}  // namespace krbms
