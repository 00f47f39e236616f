// Reporters over a protocol run (sim/protocol.hpp): its trace as CSV, its
// steps as a table and as JSON. Formatting only.
#pragma once
#include <string>

#include <nlohmann/json.hpp>

#include "krbms/sim/protocol.hpp"

namespace krbms {

/// step,time_s,current_A,v_true_V,v_meas_V,i_meas_A,soc_true,soc_meas,temp_C
/// (krbms sign: charge current positive). With SignConvention::kPybamm the
/// two current columns are negated and named current_A_discharge_positive and
/// i_meas_A_discharge_positive (PyBaMM's "Current [A]" sign).
std::string protocol_trace_csv(const ProtocolResult& r, SignConvention sign = SignConvention::kKrbms);

/// The trace to `path`: a MAT file (struct `trace`, one field per column)
/// when it ends in .mat (as simulate's --trace), else protocol_trace_csv;
/// written atomically.
void write_protocol_trace(const std::string& path, const ProtocolResult& r, SignConvention sign = SignConvention::kKrbms);

/// One line per step: duration, charge, end reading and end reason; then the
/// controller steps' records (records.hpp runs_table).
std::string protocol_table(const ProtocolResult& r);

/// {"sign_convention": "krbms", "seed", "steps": [{..., "record": run_json}]}.
nlohmann::json protocol_json(const ProtocolResult& r);

}  // namespace krbms
