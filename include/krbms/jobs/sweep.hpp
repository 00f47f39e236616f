// Scenario sweeps (`krbms grid --sweep FIELD=v1,v2,...`, issue 30 item 6):
// the grid's scenarios at several values of any scenario field of the schema
// (include/krbms/sim/schema.hpp), each value a scenario variant with a name
// of its own, so that the rows of table.md, runs.csv and grid.json tell the
// levels apart.
#pragma once
#include <string>
#include <vector>

#include "krbms/sim/scenario.hpp"

namespace krbms {

/// One swept field and its levels, as written ("0", "true", "taper").
struct ScenarioSweep {
  std::string field;
  std::vector<std::string> values;
};

/// "t_amb_c=0,5,10" -> {t_amb_c, {"0", "5", "10"}}. UsageError naming `what`
/// for a missing '=', no value, a repeated value, or a field the schema does
/// not have (listing the fields); id and name are not swept (the variants
/// are named from the levels).
ScenarioSweep parse_sweep(const std::string& text, const std::string& what = "--sweep");

/// Every scenario of `bases` at every combination of the sweeps' levels (the
/// first sweep outermost, base scenario outermost of all), each named
/// "<id>-<field>=<value>" (one such part per sweep, in order) with the same
/// added to its name. A level is read as the field's kind and checked against
/// its range, and each variant is validated: UsageError naming `what`, the
/// field and the value. Two sweeps of one field are refused. Each variant's id
/// enters its trial seeds (A21), as an experiment's sweep levels do (A25).
std::vector<Scenario> sweep_scenarios(const std::vector<Scenario>& bases, const std::vector<ScenarioSweep>& sweeps,
                                      const std::string& what = "--sweep");

}  // namespace krbms
