#include "krbms/sim/cell.hpp"

#include <cmath>

#include "krbms/base/lut.hpp"
#include "krbms/sim/error.hpp"
#include "krbms/sim/validate.hpp"

namespace krbms {

void validate(const CellParams& c, const std::string& where) {
  require_positive(where, "q_fresh_ah", c.q_fresh_ah);
  require_positive(where, "r0_ohm", c.r0_ohm);
  require_positive(where, "r1_ohm", c.r1_ohm);
  require_positive(where, "c1_farad", c.c1_farad);
  require_positive(where, "r2_ohm", c.r2_ohm);
  require_positive(where, "c2_farad", c.c2_farad);
  require_positive(where, "mass_kg", c.mass_kg);
  require_positive(where, "cp_j_per_kg_k", c.cp_j_per_kg_k);
  require_positive(where, "ha_w_per_k", c.ha_w_per_k);
  require_nonnegative(where, "ea_j_per_mol", c.ea_j_per_mol);
  require_positive(where, "t_ref_k", c.t_ref_k);
  require_range(where, "r0_growth_at_soh80", c.r0_growth_at_soh80, 0.0, 10.0);
  require_range(where, "rrc_growth_at_soh80", c.rrc_growth_at_soh80, 0.0, 10.0);
  require_range(where, "soh_min", c.soh_min, 0.0, 1.2, true);
  require_range(where, "soh_max", c.soh_max, 0.0, 1.2, true);
  if (c.soh_min > c.soh_max) fail_field(where, "soh_min", c.soh_min, "must not exceed soh_max = " + format_value(c.soh_max));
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

bool identical(const CellParams& a, const CellParams& b) {
#if defined(__x86_64__) && defined(__GLIBCXX__)
  // A new field must be compared here: this size is the guard.
  static_assert(sizeof(CellParams) == 232, "CellParams changed: update identical()");
#endif
  return a.name == b.name && a.q_fresh_ah == b.q_fresh_ah && a.r0_ohm == b.r0_ohm && a.r1_ohm == b.r1_ohm &&
         a.c1_farad == b.c1_farad && a.r2_ohm == b.r2_ohm && a.c2_farad == b.c2_farad && a.mass_kg == b.mass_kg &&
         a.cp_j_per_kg_k == b.cp_j_per_kg_k && a.ha_w_per_k == b.ha_w_per_k && a.ea_j_per_mol == b.ea_j_per_mol &&
         a.t_ref_k == b.t_ref_k && a.r0_growth_at_soh80 == b.r0_growth_at_soh80 &&
         a.rrc_growth_at_soh80 == b.rrc_growth_at_soh80 && a.soh_min == b.soh_min && a.soh_max == b.soh_max &&
         a.ocv.soc == b.ocv.soc && a.ocv.v_volt == b.ocv.v_volt && a.source == b.source;
}

}  // namespace krbms
