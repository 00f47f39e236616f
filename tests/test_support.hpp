// Shared fixtures for the tests: a believed model and context from a built-in cell.
#pragma once
#include <gtest/gtest.h>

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

/// Every field of two cells equal (EXPECT_EQ, so every difference is reported).
inline void expect_same_cell(const CellParams& a, const CellParams& b) {
  EXPECT_EQ(a.name, b.name);
  EXPECT_EQ(a.source, b.source);
  EXPECT_EQ(a.q_fresh_ah, b.q_fresh_ah);
  EXPECT_EQ(a.r0_ohm, b.r0_ohm);
  EXPECT_EQ(a.r1_ohm, b.r1_ohm);
  EXPECT_EQ(a.c1_farad, b.c1_farad);
  EXPECT_EQ(a.r2_ohm, b.r2_ohm);
  EXPECT_EQ(a.c2_farad, b.c2_farad);
  EXPECT_EQ(a.mass_kg, b.mass_kg);
  EXPECT_EQ(a.cp_j_per_kg_k, b.cp_j_per_kg_k);
  EXPECT_EQ(a.ha_w_per_k, b.ha_w_per_k);
  EXPECT_EQ(a.ea_j_per_mol, b.ea_j_per_mol);
  EXPECT_EQ(a.t_ref_k, b.t_ref_k);
  EXPECT_EQ(a.r0_growth_at_soh80, b.r0_growth_at_soh80);
  EXPECT_EQ(a.rrc_growth_at_soh80, b.rrc_growth_at_soh80);
  EXPECT_EQ(a.soh_min, b.soh_min);
  EXPECT_EQ(a.soh_max, b.soh_max);
  EXPECT_EQ(a.ocv.soc, b.ocv.soc);
  EXPECT_EQ(a.ocv.v_volt, b.ocv.v_volt);
}

}  // namespace krbms::test
