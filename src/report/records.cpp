#include "krbms/report/records.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iterator>
#include <memory>
#include <fmt/format.h>

#include "krbms/io/atomic_file.hpp"
#include "krbms/io/mat_stream.hpp"
#include "krbms/io/mat_table.hpp"
#include "krbms/sim/methods.hpp"

namespace krbms {


std::vector<std::string> run_columns() {
  std::vector<std::string> c = {"cell", "scenario", "method", "trial", "seed"};
  for (const auto& m : metric_names()) c.push_back(m);
  return c;
}

std::string runs_csv(const std::vector<RunRecord>& runs) {
  std::string out;
  const auto cols = run_columns();
  for (size_t k = 0; k < cols.size(); ++k) out += (k ? "," : "") + cols[k];
  out += "\n";
  for (const auto& r : runs) {
    out += csv_text(r.cell) + "," + csv_text(r.scenario) + "," + csv_text(r.method) + "," + std::to_string(r.trial) + "," +
           std::to_string(r.seed);
    for (const auto& m : metric_names()) out += "," + exact_number(metric_value(r, m));
    out += "\n";
  }
  return out;
}

void write_runs_csv(const std::string& path, const std::vector<RunRecord>& runs) {
  AtomicFile out(path);
  std::string buf;
  const auto cols = run_columns();
  for (size_t k = 0; k < cols.size(); ++k) buf += (k ? "," : "") + cols[k];
  buf += "\n";
  for (const auto& r : runs) {
    buf += csv_text(r.cell) + "," + csv_text(r.scenario) + "," + csv_text(r.method) + "," + std::to_string(r.trial) + "," +
           std::to_string(r.seed);
    for (const auto& m : metric_names()) buf += "," + exact_number(metric_value(r, m));
    buf += "\n";
    if (buf.size() >= (1u << 16)) {
      out.write(buf);
      buf.clear();
    }
  }
  out.write(buf);
  out.commit();
}

std::string trace_csv(const std::vector<TraceRow>& trace) {
  std::string out;
  for (std::size_t k = 0; k < trace_columns().size(); ++k) out += (k ? "," : "") + trace_columns()[k];
  out += "\n";
  // A quantity the controller does not estimate is NaN: an empty field (read as missing by pandas and MATLAB).
  auto est = [](double v) { return std::isfinite(v) ? fmt::format("{:.9g}", v) : std::string(); };
  for (const auto& t : trace)
    out += fmt::format("{},{:.6f},{:.6f},{:.6f},{:.6f},{:.6f},{:.6f},{:.6f},{:.6f},{:.4f},{},{},{},{},{},{},{},{}\n", t.time_s,
                       t.v_true_volt, t.v_meas_volt, t.current_a, t.i_k_a, t.r_a, t.ek_v, t.soc_true, t.soc_obs,
                       t.temp_c, t.flags, est(t.est_soc), est(t.est_v_rc1_volt), est(t.est_v_rc2_volt),
                       est(t.est_r0_ohm), est(t.est_r_extra_ohm), est(t.est_offset_v), est(t.est_gate));
  return out;
}

const std::vector<std::string>& trace_columns() {
  static const std::vector<std::string> cols = {
      "time_s",     "v_true_V",   "v_meas_V",   "current_A",  "i_k_A",          "r_A",          "ek_V",
      "soc_true",   "soc_obs",    "temp_C",     "flags",      "est_soc",        "est_v_rc1_V",  "est_v_rc2_V",
      "est_r0_ohm", "est_r_extra_ohm", "est_offset_V", "est_gate"};
  return cols;
}

std::vector<double> trace_column(const std::vector<TraceRow>& trace, std::size_t k) {
  std::vector<double> v;
  v.reserve(trace.size());
  for (const TraceRow& t : trace) {
    const double row[] = {t.time_s,     t.v_true_volt, t.v_meas_volt, t.current_a,          t.i_k_a,
                          t.r_a,        t.ek_v,        t.soc_true,    t.soc_obs,            t.temp_c,
                          static_cast<double>(t.flags), t.est_soc,    t.est_v_rc1_volt,     t.est_v_rc2_volt,
                          t.est_r0_ohm, t.est_r_extra_ohm, t.est_offset_v, t.est_gate};
    static_assert(sizeof(row) / sizeof(row[0]) == 18, "one value per trace column");
    v.push_back(row[k]);
  }
  return v;
}

void write_trace(const std::string& path, const std::vector<TraceRow>& trace) {
  if (!is_mat_path(path)) return write_file_atomic(path, trace_csv(trace));
  std::vector<MatColumn> cols;
  for (std::size_t k = 0; k < trace_columns().size(); ++k) cols.push_back({trace_columns()[k], trace_column(trace, k), {}, false});
  write_mat_table(path, "trace", cols);
}

namespace {
/// TraceRow's columns as numbers, in trace_columns() order.
void trace_values(const TraceRow& t, double* v) {
  const double row[] = {t.time_s,     t.v_true_volt, t.v_meas_volt, t.current_a,          t.i_k_a,
                        t.r_a,        t.ek_v,        t.soc_true,    t.soc_obs,            t.temp_c,
                        static_cast<double>(t.flags), t.est_soc,    t.est_v_rc1_volt,     t.est_v_rc2_volt,
                        t.est_r0_ohm, t.est_r_extra_ohm, t.est_offset_v, t.est_gate};
  std::copy(std::begin(row), std::end(row), v);
}
constexpr std::size_t kCsvFlushBytes = 1 << 16;
}  // namespace

TraceFileWriter::TraceFileWriter(const std::string& path) {
  if (is_mat_path(path)) {
    mat_ = std::make_unique<MatTableStream>(path, "trace", trace_columns());
    return;
  }
  csv_ = std::make_unique<AtomicFile>(path);
  for (std::size_t k = 0; k < trace_columns().size(); ++k) buf_ += (k ? "," : "") + trace_columns()[k];
  buf_ += "\n";
}

TraceFileWriter::~TraceFileWriter() = default;

void TraceFileWriter::row(const TraceRow& t) {
  if (mat_) {
    double v[18];
    static_assert(sizeof(v) / sizeof(v[0]) == 18, "one value per trace column");
    trace_values(t, v);
    mat_->add_row(v);
    return;
  }
  // trace_csv's format, appended in place.
  auto out = std::back_inserter(buf_);
  fmt::format_to(out, "{},{:.6f},{:.6f},{:.6f},{:.6f},{:.6f},{:.6f},{:.6f},{:.6f},{:.4f},{}", t.time_s, t.v_true_volt,
                 t.v_meas_volt, t.current_a, t.i_k_a, t.r_a, t.ek_v, t.soc_true, t.soc_obs, t.temp_c, t.flags);
  for (const double e : {t.est_soc, t.est_v_rc1_volt, t.est_v_rc2_volt, t.est_r0_ohm, t.est_r_extra_ohm, t.est_offset_v,
                         t.est_gate}) {
    buf_ += ',';
    if (std::isfinite(e)) fmt::format_to(out, "{:.9g}", e);
  }
  buf_ += '\n';
  if (buf_.size() >= kCsvFlushBytes) {
    csv_->write(buf_);
    buf_.clear();
  }
}

void TraceFileWriter::commit() {
  if (mat_) return mat_->commit();
  csv_->write(buf_);
  buf_.clear();
  csv_->commit();
}

void write_runs_mat(const std::string& path, const std::vector<RunRecord>& runs) {
  auto ascii = [](const std::string& t) {
    for (const char c : t)
      if (static_cast<unsigned char>(c) >= 0x80) return false;
    return true;
  };
  bool all_ascii = true;
  for (const RunRecord& r : runs) all_ascii = all_ascii && ascii(r.cell) && ascii(r.scenario) && ascii(r.method);
  if (all_ascii) {
    // Streamed: the columns computed as they are written (issue 25 item 7).
    std::vector<MatColumnSource> src = {{"cell", nullptr, [&](std::size_t k) { return runs[k].cell; }},
                                        {"scenario", nullptr, [&](std::size_t k) { return runs[k].scenario; }},
                                        {"method", nullptr, [&](std::size_t k) { return runs[k].method; }},
                                        {"trial", [&](std::size_t k) { return static_cast<double>(runs[k].trial); }, nullptr},
                                        // A 64-bit seed is not exact in a double: it is kept as its decimal text.
                                        {"seed", nullptr, [&](std::size_t k) { return std::to_string(runs[k].seed); }}};
    for (const auto& m : metric_names())
      src.push_back({m, [&runs, &m](std::size_t k) { return metric_value(runs[k], m); }, nullptr});
    return write_mat_columns(path, "runs", runs.size(), src);
  }
  // libmatio's own (it writes a non-ASCII text its own way).
  write_mat_table(path, "runs", runs_mat_columns(runs));
}

std::vector<MatColumn> runs_mat_columns(const std::vector<RunRecord>& runs) {
  std::vector<MatColumn> cols = {{"cell", {}, {}, true}, {"scenario", {}, {}, true}, {"method", {}, {}, true},
                                 {"trial", {}, {}, false}, {"seed", {}, {}, true}};
  for (const auto& m : metric_names()) cols.push_back({m, {}, {}, false});
  for (const RunRecord& r : runs) {
    cols[0].texts.push_back(r.cell);
    cols[1].texts.push_back(r.scenario);
    cols[2].texts.push_back(r.method);
    cols[3].numbers.push_back(static_cast<double>(r.trial));
    // A 64-bit seed is not exact in a double: it is kept as its decimal text.
    cols[4].texts.push_back(std::to_string(r.seed));
    for (std::size_t k = 0; k < metric_names().size(); ++k) cols[5 + k].numbers.push_back(metric_value(r, metric_names()[k]));
  }
  return cols;
}

std::string runs_table(const std::vector<RunRecord>& runs) {
  std::string out = fmt::format("{:<6} {:<4} {:<12} {:>9} {:>9} {:>9} {:>8} {:>8} {:>10} {:>7}\n", "cell", "scen",
                                "method", "t80 [s]", "OV [mV]", "RMSE[mV]", "Ah", "Tpk[C]", "t>4.2V[s]", "refits");
  for (const auto& r : runs) {
    const std::string t80 = r.reached_80 ? fmt::format("{:.0f}", r.t80_s) : fmt::format(">{:.0f}", r.t80_s);
    out += fmt::format("{:<6} {:<4} {:<12} {:>9} {:>9.1f} {:>9.1f} {:>8.3f} {:>8.2f} {:>10.0f} {:>7}\n", r.cell,
                       r.scenario, method_info(r.method).label, t80, r.ov_mv, r.rmse_mv, r.throughput_ah,
                       r.peak_temp_c, r.time_above_s, r.refits);
  }
  return out + kMetricsLegend + "; Tpk: peak true temperature; t>4.2V: time with true V above 4.20 V\n";
}

}  // namespace krbms
