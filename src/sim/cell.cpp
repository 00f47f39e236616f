#include "krbms/sim/cell.hpp"

#include <cmath>

#include "krbms/base/lut.hpp"
#include "krbms/sim/error.hpp"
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
  const auto& t = c.ocv;
  if (t.soc.size() != t.v_volt.size())
    throw InputError(where + ": ocv.soc has " + std::to_string(t.soc.size()) + " points but ocv.v_volt has " +
                     std::to_string(t.v_volt.size()));
  if (t.soc.size() < 2 || t.soc.size() > 64)
    throw InputError(where + ": ocv table has " + std::to_string(t.soc.size()) + " points: needs 2 to 64");
  for (size_t k = 0; k < t.soc.size(); ++k) {
    const std::string idx = "[" + std::to_string(k) + "]";
    require_range(where, "ocv.soc" + idx, t.soc[k], 0.0, 1.0);
    require_range(where, "ocv.v_volt" + idx, t.v_volt[k], 0.0, 10.0, true);
    if (k > 0 && !(t.soc[k] > t.soc[k - 1]))
      fail_field(where, "ocv.soc" + idx, t.soc[k], "SOC grid must be strictly increasing (previous " +
                                                   format_value(t.soc[k - 1]) + ")");
    if (k > 0 && !(t.v_volt[k] > t.v_volt[k - 1]))
      fail_field(where, "ocv.v_volt" + idx, t.v_volt[k], "OCV must be strictly increasing with SOC (previous " +
                                                     format_value(t.v_volt[k - 1]) + ")");
  }
}

bool identical(const CellParams& a, const CellParams& b) { return schema::equal(a, b); }

}  // namespace krbms
