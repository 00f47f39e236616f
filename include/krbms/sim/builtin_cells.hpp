// The four NASA Randomized Battery Usage cells of the paper (spec §6) as
// built-in calibrations. See docs/assumptions.md (A1, A3, A4) for sources.
#pragma once
#include <string>
#include <vector>

#include "krbms/sim/cell.hpp"

namespace krbms {

/// The built-in cell sets (issue 15, docs/assumptions.md A40): "paper-fit",
/// the literature cells with R0, R1, C1, R2, C2 and m*cp fitted to the
/// paper's model-only rows (data/paper_fit.toml, `krbms fit-paper`; the
/// default), and "literature", the values of published LCO data alone (A1,
/// A3, A15).
inline constexpr const char* kPaperFitCellSet = "paper-fit";
inline constexpr const char* kLiteratureCellSet = "literature";
const std::vector<std::string>& cell_set_names();

/// Names of the built-in cells in the paper's order: RW9, RW3, RW20, RW13.
const std::vector<std::string>& builtin_cell_names();

/// A built-in cell by name (case-sensitive) of a set. Throws UsageError
/// listing the known names (or sets) when either is unknown.
CellParams builtin_cell(const std::string& name, const std::string& set = kPaperFitCellSet);

/// RW26, calibrated by `krbms calibrate` from the real NASA file (issue 16):
/// data/cells/RW26.toml, compiled in as src/sim/builtin_rw26.inc (both written
/// by one command, docs/nasa.md). Not one of builtin_cell_names() (the paper's
/// four); builtin_cell("RW26") returns it.
CellParams builtin_rw26_cell();
/// Every name builtin_cell() takes: the paper's four, then RW26 (the same in
/// every set: it is calibrated from data, not taken from a set).
const std::vector<std::string>& every_builtin_cell_name();
/// RW26: the built-in cell that belongs to no set.
inline constexpr const char* kRealBuiltinCell = "RW26";

/// LCO OCV shape of Chen & Rincon-Mora (2006), shifted so OCV(0.5) equals
/// `ocv_at_half_v`, sampled on `points` evenly spaced SOC values in [0, 1].
OcvTable lco_ocv_table(double ocv_at_half_v, int points = 51);

}  // namespace krbms
