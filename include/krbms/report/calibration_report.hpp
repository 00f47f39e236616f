// A NASA RW file calibrated end to end (read with io/nasa_mat.hpp, fed to the
// Calibrator of study/calibrate.hpp), and what `krbms calibrate` / `krbms
// inspect` print and write: text reports, JSON, the cell TOML, the figures.
#pragma once
#include <string>

#include "krbms/io/calibration_json.hpp"
#include "krbms/study/calibrate.hpp"

namespace krbms {

FileSummary inspect_nasa_file(const std::string& path, const CalibrationOptions& options = {});
CalibrationResult calibrate_nasa_file(const std::string& path, const CalibrationOptions& options = {});

/// Human-readable reports.
std::string calibration_summary(const CalibrationResult& r);
std::string inspect_report(const FileSummary& s);
/// The cell TOML with provenance comments on top (parse_cell_toml reads it).
std::string calibrated_cell_toml(const CalibrationResult& r);
/// Writes ocv.dat/ocv.gp/ocv.png and soh.dat/soh.gp/soh.png into `dir`
/// (created) and runs gnuplot. Throws InputError when gnuplot is missing or fails.
void write_calibration_plots(const CalibrationResult& r, const std::string& dir);

}  // namespace krbms
