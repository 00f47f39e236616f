// The in-memory form of a NASA Randomized Battery Usage (RW) file (spec §6;
// Bole, Kulkarni & Daigle 2014): what the reader (io/nasa_mat.hpp) returns
// and what the calibration (study/calibrate.hpp) consumes, one step at a time.
#pragma once
#include "krbms/sim/limits.hpp"
#include <cstddef>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

namespace krbms::nasa {

/// The format of an RW step file: MAT level 5, MAT 7.3 (HDF5) or a CSV time
/// series (io/nasa_csv.hpp, docs/nasa.md "CSV input").
enum class MatVersion { kV5, kV73, kCsv };
const char* to_string(MatVersion v);

/// A step comment as the calibration compares it: lower case, runs of white
/// space as one space, none at the ends ("Rest  post Reference charge " ->
/// "rest post reference charge").
std::string normalized_comment(const std::string& comment);

/// The channels of one step, in the units of the RW files.
struct Step {
  std::size_t number = 0;               ///< 1-based position in data.step (MATLAB index)
  std::string comment;                  ///< e.g. "reference discharge"
  char type = '?';                      ///< 'C' charge, 'D' discharge, 'R' rest (as stored)
  std::string date;                     ///< start of the step, as stored (e.g. "06-Jan-2014 15:23:00")
  std::vector<double> relative_time_s;  ///< seconds since the start of the step
  std::vector<double> time_s;           ///< as stored in `time` (checked for monotonicity only)
  std::vector<double> voltage_v;        ///< terminal voltage [V]
  std::vector<double> current_a;        ///< current [A], SIGN AS STORED IN THE FILE (see calibrate.hpp)
  std::vector<double> temperature_c;    ///< cell temperature [degC]; all NaN when the channel is empty
  bool temperature_missing = false;     ///< the temperature channel of this step was NaN throughout

  std::size_t samples() const { return voltage_v.size(); }
  bool empty() const { return voltage_v.empty(); }
  /// relativeTime span [s] (0 for fewer than two samples).
  double duration_s() const;
};

/// What the reader found before the first step.
struct MatFileInfo {
  std::string path;
  MatVersion version = MatVersion::kV5;
  bool compressed = false;           ///< v5: `data` is a zlib-compressed variable
  std::string header_text;           ///< the MAT header's descriptive text
  std::uint64_t file_size_bytes = 0;
  std::size_t step_count = 0;        ///< elements of data.step
  std::string procedure;             ///< data.procedure (filled when read; v5 may store it after data.step)
  std::string description;           ///< data.description
};

/// The sign convention of a CSV file's current column (docs/nasa.md "CSV input").
enum class CurrentSign {
  kAuto,               ///< as stored; the calibration detects it per step type (needs step types)
  kChargePositive,     ///< as krbms: taken as stored
  kDischargePositive,  ///< negated on reading, so that the steps are charge positive
};

/// How a CSV file is read (ignored for a MAT file): column names given by
/// `--csv-columns` (the others are found by their aliases) and the sign.
struct CsvFormat {
  /// (key, header name) pairs: key is time, relative_time, voltage, current,
  /// temperature, step, type, comment or date; the name is matched case-insensitively.
  std::vector<std::pair<std::string, std::string>> columns;
  CurrentSign sign = CurrentSign::kAuto;
  bool sign_given = false;           ///< `--current-sign` given: overrides a '# current_sign:' line of the file
};

/// Reader limits: a file stating more than this is rejected before any
/// allocation (a real RW step holds at most a few 10^4 samples); and how a
/// CSV file is read.
struct ReaderLimits {
  std::uint64_t max_samples_per_step = limits::kMaxMatSamplesPerStep;  ///< 80 MB a step
  std::size_t max_string_chars = 1 << 16;
  std::size_t max_warnings = 20;     ///< further warnings are counted, not stored
  std::size_t max_csv_record_bytes = 1 << 20;  ///< one CSV record (a line, or more with a quoted newline)
  CsvFormat csv;
};

}  // namespace krbms::nasa
