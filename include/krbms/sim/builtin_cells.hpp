// The four NASA Randomized Battery Usage cells of the paper (spec §6) as
// built-in calibrations. See docs/assumptions.md (A1, A3, A4) for sources.
#pragma once
#include <string>
#include <vector>

#include "krbms/sim/cell.hpp"

namespace krbms {

/// Names of the built-in cells in the paper's order: RW9, RW3, RW20, RW13.
const std::vector<std::string>& builtin_cell_names();

/// A built-in cell by name (case-sensitive). Throws UsageError listing the
/// known names when the name is unknown.
CellParams builtin_cell(const std::string& name);

/// RW26, calibrated by `krbms calibrate` from the real NASA file (issue 16):
/// data/cells/RW26.toml, compiled in as src/sim/builtin_rw26.inc (both written
/// by one command, docs/nasa.md). Not one of builtin_cell_names() (the paper's
/// four); builtin_cell("RW26") returns it.
CellParams builtin_rw26_cell();

/// LCO OCV shape of Chen & Rincon-Mora (2006), shifted so OCV(0.5) equals
/// `ocv_at_half_v`, sampled on `points` evenly spaced SOC values in [0, 1].
OcvTable lco_ocv_table(double ocv_at_half_v, int points = 51);

}  // namespace krbms
