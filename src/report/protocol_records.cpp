#include "krbms/report/protocol_records.hpp"

#include <fmt/format.h>

#include <iterator>
#include <memory>

#include "krbms/io/atomic_file.hpp"
#include "krbms/io/grid_json.hpp"
#include "krbms/io/mat_stream.hpp"
#include "krbms/io/mat_table.hpp"
#include "krbms/report/records.hpp"

namespace krbms {

std::string protocol_trace_csv(const ProtocolResult& r, SignConvention sign) {
  const bool pybamm = sign == SignConvention::kPybamm;
  const double s = pybamm ? -1.0 : 1.0;
  std::string out = pybamm ? "step,time_s,current_A_discharge_positive,v_true_V,v_meas_V,i_meas_A_discharge_positive,"
                             "soc_true,soc_meas,temp_C\n"
                           : "step,time_s,current_A,v_true_V,v_meas_V,i_meas_A,soc_true,soc_meas,temp_C\n";
  for (const auto& t : r.trace)
    out += fmt::format("{},{},{:.6f},{:.6f},{:.6f},{:.6f},{:.6f},{:.6f},{:.4f}\n", t.step, t.time_s, s * t.current_a + 0.0,
                       t.v_true_volt, t.v_meas_volt, s * t.i_meas_a + 0.0, t.soc_true, t.soc_meas, t.temp_c);
  return out;
}

void write_protocol_trace(const std::string& path, const ProtocolResult& r, SignConvention sign) {
  if (!is_mat_path(path)) return write_file_atomic(path, protocol_trace_csv(r, sign));
  const bool pybamm = sign == SignConvention::kPybamm;
  const double s = pybamm ? -1.0 : 1.0;
  std::vector<MatColumn> cols;
  for (const char* name : {"step", "time_s", pybamm ? "current_A_discharge_positive" : "current_A", "v_true_V", "v_meas_V",
                           pybamm ? "i_meas_A_discharge_positive" : "i_meas_A", "soc_true", "soc_meas", "temp_C"})
    cols.push_back({name, {}, {}, false});
  for (const auto& t : r.trace) {
    const double v[9] = {static_cast<double>(t.step), t.time_s, s * t.current_a + 0.0, t.v_true_volt, t.v_meas_volt,
                         s * t.i_meas_a + 0.0, t.soc_true, t.soc_meas, t.temp_c};
    for (std::size_t c = 0; c < cols.size(); ++c) cols[c].numbers.push_back(v[c]);
  }
  write_mat_table(path, "trace", cols);
}

namespace {
std::vector<std::string> protocol_trace_columns(bool pybamm) {
  return {"step", "time_s", pybamm ? "current_A_discharge_positive" : "current_A", "v_true_V", "v_meas_V",
          pybamm ? "i_meas_A_discharge_positive" : "i_meas_A", "soc_true", "soc_meas", "temp_C"};
}
}  // namespace

ProtocolTraceFileWriter::ProtocolTraceFileWriter(const std::string& path, SignConvention sign)
    : sign_(sign == SignConvention::kPybamm ? -1.0 : 1.0) {
  const bool pybamm = sign == SignConvention::kPybamm;
  if (is_mat_path(path)) {
    mat_ = std::make_unique<MatTableStream>(path, "trace", protocol_trace_columns(pybamm));
    return;
  }
  csv_ = std::make_unique<AtomicFile>(path);
  const auto cols = protocol_trace_columns(pybamm);
  for (std::size_t k = 0; k < cols.size(); ++k) buf_ += (k ? "," : "") + cols[k];
  buf_ += "\n";
}

ProtocolTraceFileWriter::~ProtocolTraceFileWriter() = default;

void ProtocolTraceFileWriter::row(const ProtocolTraceRow& t) {
  const double s = sign_;
  if (mat_) {
    const double v[9] = {static_cast<double>(t.step), t.time_s, s * t.current_a + 0.0, t.v_true_volt, t.v_meas_volt,
                         s * t.i_meas_a + 0.0, t.soc_true, t.soc_meas, t.temp_c};
    mat_->add_row(v);
    return;
  }
  fmt::format_to(std::back_inserter(buf_), "{},{},{:.6f},{:.6f},{:.6f},{:.6f},{:.6f},{:.6f},{:.4f}\n", t.step, t.time_s,
                 s * t.current_a + 0.0, t.v_true_volt, t.v_meas_volt, s * t.i_meas_a + 0.0, t.soc_true, t.soc_meas,
                 t.temp_c);
  if (buf_.size() >= (1u << 16)) {
    csv_->write(buf_);
    buf_.clear();
  }
}

void ProtocolTraceFileWriter::commit() {
  if (mat_) return mat_->commit();
  csv_->write(buf_);
  buf_.clear();
  csv_->commit();
}

std::string protocol_table(const ProtocolResult& r) {
  // With a Repeat, each row also says its cycle and the SOH it ran at.
  bool repeats = false;
  for (const auto& s : r.steps) repeats = repeats || s.cycle != 0;
  std::string out = fmt::format("{:>4} {:<40} {:>9} {:>9} {:>8} {:>8} {:>7}  {}\n", "step", "as written", "start [s]",
                                "dur. [s]", "Ah", "V end", "SOC end", "ended by");
  if (repeats) out.insert(5, fmt::format("{:>6} {:>6} ", "cycle", "SOH"));
  std::vector<RunRecord> recs;
  for (const auto& s : r.steps) {
    const std::string text = s.text.size() > 40 ? s.text.substr(0, 37) + "..." : s.text;
    const std::string cyc = !repeats ? "" : s.cycle ? fmt::format("{:>6} {:>6.4f} ", s.cycle, s.soh) : fmt::format("{:>6} {:>6.4f} ", "-", s.soh);
    out += fmt::format("{:>4} {}{:<40} {:>9.0f} {:>9.0f} {:>8.4f} {:>8.4f} {:>7.4f}  {}\n", s.index + 1, cyc, text, s.start_s,
                       s.duration_s, s.charge_ah, s.end_v_meas_volt, s.end_soc_true, s.end_reason);
  }
  if (repeats) out += fmt::format("SOH {:.4f} at the start, {:.4f} after the last step\n", r.steps.front().soh, r.final_soh);
  if (!r.records.empty()) out += "\ncontroller steps (times from the step's start):\n" + runs_table(r.records);
  return out;
}

nlohmann::json protocol_json(const ProtocolResult& r) {
  nlohmann::json j;
  j["sign_convention"] = "krbms: charge current positive";
  j["seed"] = r.seed;
  j["steps"] = nlohmann::json::array();
  bool repeats = false;
  for (const auto& s : r.steps) repeats = repeats || s.cycle != 0;
  if (repeats) j["final_soh"] = r.final_soh;
  for (const auto& s : r.steps) {
    nlohmann::json e = {{"step", s.index + 1},
                        {"text", s.text},
                        {"kind", to_string(s.kind)},
                        {"start_s", s.start_s},
                        {"duration_s", s.duration_s},
                        {"intervals", s.intervals},
                        {"charge_ah", s.charge_ah},
                        {"energy_wh", s.energy_wh},
                        {"end_reason", s.end_reason},
                        {"end_v_true_V", s.end_v_true_volt},
                        {"end_v_meas_V", s.end_v_meas_volt},
                        {"end_i_meas_A", s.end_i_meas_a},
                        {"end_soc_true", s.end_soc_true},
                        {"end_soc_meas", s.end_soc_meas},
                        {"end_temp_C", s.end_temp_c}};
    if (s.cycle != 0) {  // a step of a Repeat
      e["cycle"] = s.cycle;
      e["soh"] = s.soh;
    }
    if (s.record >= 0) e["record"] = run_json(r.records[static_cast<std::size_t>(s.record)]);
    j["steps"].push_back(e);
  }
  return j;
}

}  // namespace krbms
