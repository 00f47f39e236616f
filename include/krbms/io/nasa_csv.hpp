// RW step files as CSV time series (issue 28 item 2; docs/nasa.md "CSV
// input"): one row per sample, columns time [s], voltage [V], current [A],
// temperature [degC] and optionally relative_time [s], step, type (C/D/R),
// comment and date. nasa::StepReader reads a file named *.csv whose content
// is not a MAT header with this backend (io/nasa_mat.hpp), so inspect,
// calibrate, validate and extract take a CSV wherever they take an RW .mat.
//
// Reading (streamed: the memory is the largest step):
//   * optional '#' lines first (metadata: `# current_sign: discharge-positive`,
//     `# procedure: ...`, `# description: ...`; other '#' lines are ignored),
//     then one header row; fields separated by ',', RFC 4180 quoting ("" is a
//     quote; a quoted field may hold commas and newlines); CRLF or LF;
//   * columns by name, case-insensitively, with a unit suffix ignored
//     ("Voltage [V]", "time (s)"), or as CsvFormat::columns says;
//   * steps: a new step wherever the step column's value changes; without a
//     step column wherever the type or a non-empty comment changes; without
//     either, wherever the class of the current changes (C above
//     +kCsvRestBandA, D below -kCsvRestBandA, R in between; needs the sign);
//   * relativeTime = time - time of the step's first sample, unless a
//     relative_time column is given (krbms extract writes one: exact round trip).
// Every problem is an InputError naming the file, the line, the column and
// what is wrong.
#pragma once
#include <string>
#include <vector>

#include "krbms/study/rw_data.hpp"

namespace krbms::nasa {

/// The dead band of the current [A] inside which a sample (no type column,
/// no step column) or a step's median current (a step column, no type
/// column) counts as a rest. 10 mA: 1/200 C of an 18650 of 2 Ah, above the
/// offset of a cycler's current channel at rest, below the 10-mA CV cut-off
/// of the twin's reference charge (which then stays a charge).
inline constexpr double kCsvRestBandA = 0.01;

/// True when `path` ends in ".csv" (any case).
bool is_csv_path(const std::string& path);

/// `--csv-columns time=Test_Time,voltage=Volts,...` into `format.columns`
/// (keys: time, relative_time, voltage, current, temperature, step, type,
/// comment, date). Throws UsageError on an unknown key, a repeated key or an
/// empty name.
void parse_csv_columns(const std::string& spec, CsvFormat& format);
/// "auto", "charge-positive" or "discharge-positive"; throws UsageError otherwise.
CurrentSign parse_current_sign(const std::string& s);
const char* to_string(CurrentSign s);

/// Writes steps as the CSV form, atomically (io/atomic_file.hpp): '#' lines
/// with the procedure and description, the header
/// `time_s,relative_time_s,voltage_v,current_a,temperature_c,step,type,comment,date`,
/// one row per sample (numbers in the shortest form that reads back to the
/// same double; a NaN temperature as an empty field), the step numbered by
/// its position in `steps` (from 1, as a MAT file's data.step(k)), comment
/// and date on the step's first row, an empty step as one row with empty
/// channels. The current as stored (no current_sign line: auto).
void write_rw_csv(const std::string& path, const std::string& procedure, const std::string& description,
                  const std::vector<Step>& steps);

}  // namespace krbms::nasa
