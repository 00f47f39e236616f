// The safety supervisor's host-side configuration: defaults per cell and
// scenario, named fields (the supervisor TOML file), validation.
#pragma once
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "krbms/control/supervisor_config.hpp"
#include "krbms/sim/cell.hpp"
#include "krbms/sim/scenario.hpp"

namespace krbms {

/// Host-side check of a supervisor configuration: InputError naming `where`,
/// the fields and their values (e.g. the two voltage levels out of order).
void validate(const SupervisorConfig<double>& c, const std::string& where);
/// validate() and the rule that needs the cell (issue 19, docs/safety.md): the
/// derating converges only for derate_ohm >= R0 / 2, R0 = the cell's r0_ohm.
void validate(const SupervisorConfig<double>& c, const CellParams& cell, const std::string& where);

/// The configuration krbms uses for a cell and scenario: supervisor_defaults()
/// on the believed model, the charge, and the scenario's sensor noise.
SupervisorConfig<double> default_supervisor_config(const CellParams& cell, const Scenario& s);

/// Overrides of supervisor fields read from a TOML file (io/fault_toml.hpp):
/// applied on top of each (cell, scenario)'s defaults.
struct SupervisorOverrides {
  std::string source;                                 ///< file name, for messages
  std::vector<std::pair<std::string, double>> values;  ///< field name -> value, in key order
};
/// The field names a supervisor TOML file may set.
const std::vector<std::string>& supervisor_field_names();
/// Sets field `name`; throws InputError naming `where` for an unknown name or
/// a non-integer debounce.
void set_supervisor_field(SupervisorConfig<double>& c, const std::string& name, double value, const std::string& where);
/// Defaults for (cell, scenario), the overrides applied, validated.
SupervisorConfig<double> supervisor_config_for(const CellParams& cell, const Scenario& s,
                                               const std::optional<SupervisorOverrides>& overrides);

}  // namespace krbms
