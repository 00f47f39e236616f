// Reporters over run records: they only format, to strings the caller writes.
#pragma once
#include <memory>
#include <string>
#include <vector>

#include "krbms/io/grid_json.hpp"  // run_json
#include "krbms/io/mat_table.hpp"  // MatColumn
#include "krbms/sim/simulate.hpp"
#include "krbms/sim/text.hpp"

namespace krbms {

/// Column names of runs.csv: cell, scenario, method, trial, seed, then metric_names().
std::vector<std::string> run_columns();
std::string runs_csv(const std::vector<RunRecord>& runs);
/// runs_csv's bytes written to `path` (atomically) a run at a time.
void write_runs_csv(const std::string& path, const std::vector<RunRecord>& runs);
std::string trace_csv(const std::vector<TraceRow>& trace);
/// The trace's column names (the CSV header; the MAT file's field names).
const std::vector<std::string>& trace_columns();
/// Column k of trace_columns() as numbers (flags as their integer value; NaN: not estimated).
std::vector<double> trace_column(const std::vector<TraceRow>& trace, std::size_t k);

/// Writes a trace to `path`: a MAT file (struct `trace`, one N x 1 field per
/// column) when the name ends in .mat, else CSV. Atomic either way.
void write_trace(const std::string& path, const std::vector<TraceRow>& trace);
class AtomicFile;
class MatTableStream;

/// A trace written to `path` as the charge runs (SimRequest::trace_sink):
/// the bytes write_trace gives the same rows -- CSV (trace_csv), or a MAT
/// file when the name ends in .mat -- in a few MB of memory whatever the
/// length (issue 25 item 7). The target is checked when it is constructed
/// (before the charge); commit() puts the file in place; destroyed without
/// commit() (the charge failed), it leaves nothing behind.
class TraceFileWriter final : public TraceSink {
 public:
  explicit TraceFileWriter(const std::string& path);
  ~TraceFileWriter() override;
  void row(const TraceRow& t) override;
  void commit();

 private:
  std::unique_ptr<AtomicFile> csv_;
  std::unique_ptr<MatTableStream> mat_;
  std::string buf_;
};

/// Writes runs as a MAT file: struct `runs`, one N x 1 field per runs.csv column
/// (cell, scenario, method and seed as cell arrays of text; seed as text because
/// a 64-bit seed is not exact in a double).
void write_runs_mat(const std::string& path, const std::vector<RunRecord>& runs);
/// The columns of runs.mat as libmatio's writer takes them (cell, scenario,
/// method, trial, seed as decimal text, then metric_names()).
std::vector<MatColumn> runs_mat_columns(const std::vector<RunRecord>& runs);

/// What the metrics of the printed tables mean (issue 30 item 6: "RMSE" is
/// no model error), one line for every table that prints them: runs_table,
/// the grid's table.md and the report that quotes it (A14 has the sampling).
inline constexpr const char* kMetricsLegend =
    "t80: time to 80 % true SOC; OV: overshoot, the highest true terminal voltage above 4.20 V; RMSE: the RMS of "
    "(true V - 4.20 V) over every step of the charge, how far the charge stays from the 4.20 V limit (the paper's "
    "RMSE; not a model error)";

/// A readable side-by-side table of runs (one row per run), then the line
/// "RMSE ...: " of kMetricsLegend for its columns.
std::string runs_table(const std::vector<RunRecord>& runs);


}  // namespace krbms
