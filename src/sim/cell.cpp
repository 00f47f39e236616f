#include "krbms/sim/cell.hpp"

#include <algorithm>
#include <cmath>

#include "krbms/base/lut.hpp"
#include "krbms/base/constants.hpp"
#include "krbms/sim/error.hpp"
#include "krbms/sim/limits.hpp"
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
  // Hysteresis and SOC-dependent resistances (issue 28).
  const std::size_t ns = c.rsoc_soc.size();
  const std::pair<const char*, const std::vector<double>*> factors[] = {
      {"rsoc_r0_factor", &c.rsoc_r0_factor}, {"rsoc_r1_factor", &c.rsoc_r1_factor}, {"rsoc_r2_factor", &c.rsoc_r2_factor}};
  if (ns == 1 || ns > 64)
    throw InputError(where + ": rsoc_soc has " + std::to_string(ns) + " points: needs none, or 2 to 64");
  for (const auto& [name, f] : factors)
    if (f->size() != ns)
      throw InputError(where + ": " + name + " has " + std::to_string(f->size()) + " points but rsoc_soc has " +
                       std::to_string(ns));
  for (std::size_t k = 0; k < ns; ++k) {
    const std::string idx = "[" + std::to_string(k) + "]";
    require_range(where, "rsoc_soc" + idx, c.rsoc_soc[k], 0.0, 1.0);
    if (k > 0 && !(c.rsoc_soc[k] > c.rsoc_soc[k - 1]))
      fail_field(where, "rsoc_soc" + idx, c.rsoc_soc[k],
                 "SOC points must be strictly increasing (previous " + format_value(c.rsoc_soc[k - 1]) + ")");
    for (const auto& [name, f] : factors) require_range(where, name + idx, (*f)[k], 0.05, 20.0);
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
  // SOH 1 (the fresh reference) is always accepted. Outside it only when the
  // scenario says so: the ageing law (A2) is then extrapolated beyond the
  // cell's data (docs/assumptions.md H5, A43).
  const double hi = std::max(c.soh_max, 1.0);
  if (!s.soh_extrapolate && !(s.soh >= c.soh_min && s.soh <= hi))
    fail_field(where, "soh", s.soh,
               "must be within cell " + c.name + "'s SOH range [" + format_value(c.soh_min) + ", " + format_value(hi) +
                   "] (soh_min, max(soh_max, 1)), where its data end; to run it with the resistance growth "
                   "extrapolated beyond them, set soh_extrapolate = true (--soh-extrapolate; docs/assumptions.md A43)");
  // issue 25: the cell's activation energy at the scenario's ambient (each is
  // in its range alone; 200 kJ/mol at -40 degC made R0 6e9 times larger and
  // heated the cell to 526 000 degC). limits::kMaxArrheniusFactor has the reason.
  const double t_amb_k = s.t_amb_c + phys::kCelsiusToKelvin;
  const double factor = std::exp(c.ea_j_per_mol / phys::kGasConstant_j_per_mol_k * (1.0 / t_amb_k - 1.0 / c.t_ref_k));
  if (!(factor <= limits::kMaxArrheniusFactor && factor >= 1.0 / limits::kMaxArrheniusFactor))
    fail_field(where, "t_amb_c", s.t_amb_c,
               "with cell " + clip_input(c.name) + "'s ea_j_per_mol = " + format_value(c.ea_j_per_mol) +
                   " and t_ref_k = " + format_value(c.t_ref_k) + " its resistances are " + format_value(factor) +
                   " times their reference value at this ambient, outside [1/" +
                   format_value(limits::kMaxArrheniusFactor) + ", " + format_value(limits::kMaxArrheniusFactor) +
                   "] (a real cell's grow about 80 times from 20 to -40 degC; include/krbms/sim/limits.hpp)");
}

bool identical(const CellParams& a, const CellParams& b) { return schema::equal(a, b); }

}  // namespace krbms
