// Shared fixtures for the tests: a believed model and context from a built-in cell.
#pragma once
#include <cstring>
#include <string>
#include <vector>

#include "krbms/sim/methods.hpp"
#include "krbms/sim/scenario.hpp"
#include "krbms/sim/builtin_cells.hpp"
#include "krbms/report/records.hpp"

namespace krbms::test {

/// Every trace column bit for bit, NaN estimates included (not memcmp of the
/// rows themselves: TraceRow has padding, whose bytes are unspecified).
inline bool bit_identical(const std::vector<TraceRow>& a, const std::vector<TraceRow>& b) {
  if (a.size() != b.size()) return false;
  for (std::size_t k = 0; k < trace_columns().size(); ++k) {
    const std::vector<double> x = trace_column(a, k), y = trace_column(b, k);
    if (std::memcmp(x.data(), y.data(), x.size() * sizeof(double)) != 0) return false;
  }
  return true;
}

// The literature cells: the fixtures' numbers were derived for their values.
inline EcmModel<double> model(const char* cell = "RW9", const char* scen = "S5") {
  return believed_model(builtin_cell(cell, kLiteratureCellSet), builtin_scenario(scen));
}
inline ChargeContext<double> context(const char* cell = "RW9", const char* scen = "S5") {
  return charge_context(builtin_cell(cell, kLiteratureCellSet), builtin_scenario(scen));
}

/// Default parameters, plus the offline weights kr_frozen needs (a fixed,
/// non-trivial vector).
template <class S>
MethodParams<S> params_for(const std::string& method) {
  MethodParams<S> p;
  if (method == "kr_frozen")
    for (int k = 0; k < 16; ++k) p.frozen_w2.push_back(0.02 * (k % 5) - 0.04);
  return p;
}

}  // namespace krbms::test
