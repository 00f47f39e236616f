// A NASA RW file calibrated end to end (read with io/nasa_mat.hpp, fed to the
// Calibrator of study/calibrate.hpp), and what `krbms calibrate` / `krbms
// inspect` print and write: text reports, JSON, the cell TOML, the figures.
#pragma once
#include <string>

#include "krbms/io/calibration_json.hpp"
#include "krbms/study/calibrate.hpp"
#include "krbms/study/twin_validation.hpp"

namespace krbms {

FileSummary inspect_nasa_file(const std::string& path, const CalibrationOptions& options = {});
CalibrationResult calibrate_nasa_file(const std::string& path, const CalibrationOptions& options = {});

/// `krbms validate`: the twin of `cell` driven by the file's measured current
/// over a window of steps (study/twin_validation.hpp). Reads the file twice
/// (`reader`: the limits, and how a CSV file is read).
ValidationResult validate_nasa_file(const std::string& path, const CellParams& cell, const ValidationOptions& options = {},
                                    const nasa::ReaderLimits& reader = {});
std::string validation_summary(const ValidationResult& r, const std::string& path, const std::string& cell_name);
nlohmann::json validation_json(const ValidationResult& r, const std::string& path, const std::string& cell_name);
/// validation.dat/.gp/.png in `dir`: measured vs simulated voltage over the
/// window, the error below.
void write_validation_plot(const ValidationResult& r, const std::string& dir, const std::string& title);

/// Human-readable reports.
std::string calibration_summary(const CalibrationResult& r);
std::string inspect_report(const FileSummary& s);
/// The cell TOML with provenance comments on top (parse_cell_toml reads it).
std::string calibrated_cell_toml(const CalibrationResult& r);
/// The cell as C++ assignments to a CellParams `c` (every double with 17
/// significant digits, so it round-trips exactly), for a built-in cell.
std::string cell_cxx(const CellParams& cell, const std::string& command);
/// Writes ocv.dat/ocv.gp/ocv.png and soh.dat/soh.gp/soh.png into `dir`
/// (created) and runs gnuplot. Throws InputError when gnuplot is missing or fails.
void write_calibration_plots(const CalibrationResult& r, const std::string& dir);

}  // namespace krbms
