#include "krbms/sim/builtin_cells.hpp"

#include <cmath>

#include "krbms/sim/error.hpp"
#include "krbms/sim/text.hpp"

namespace krbms {

namespace {

// Chen, M. & Rincon-Mora, G. A. (2006), "Accurate electrical battery model
// capable of predicting runtime and I-V performance", IEEE Trans. Energy
// Conversion 21(2):504-511, Table/Fig. of the extracted parameters for a
// LiCoO2 (LCO) 850 mAh cell:
//   V_oc(SOC) = -1.031 e^(-35 SOC) + 3.685 + 0.2156 SOC - 0.1178 SOC^2 + 0.3201 SOC^3
//   R_series  = 0.1562 e^(-24.37 SOC) + 0.07446                       [Ohm]
//   R_TS = 0.32577 e^(-29.14 SOC) + 0.04669, C_TS = -752.9 e^(-13.51 SOC) + 703.6
//   R_TL = 6.603 e^(-155.2 SOC) + 0.04984,   C_TL = -6056 e^(-27.12 SOC) + 4475
// We evaluate the RC values at SOC = 0.5 (constant over SOC, as the spec's ECM
// has constant R, C) and scale them from the 0.85 Ah cell to each NASA cell's
// capacity (R ~ 1/Q, C ~ Q: electrode area scales with capacity in one
// chemistry and format). See docs/assumptions.md A3.
constexpr double kChenCapacity_ah = 0.85;
/// OCV of a full cell: the 4.20 V charge limit of the NASA RW protocol (spec §6).
constexpr double kOcvFull_v = 4.20;

double chen_ocv_v(double s) {
  return -1.031 * std::exp(-35.0 * s) + 3.685 + 0.2156 * s - 0.1178 * s * s + 0.3201 * s * s * s;
}
double chen_r_series_ohm(double s) { return 0.1562 * std::exp(-24.37 * s) + 0.07446; }
double chen_r_ts_ohm(double s) { return 0.32577 * std::exp(-29.14 * s) + 0.04669; }
double chen_c_ts_farad(double s) { return -752.9 * std::exp(-13.51 * s) + 703.6; }
double chen_r_tl_ohm(double s) { return 6.603 * std::exp(-155.2 * s) + 0.04984; }
double chen_c_tl_farad(double s) { return -6056.0 * std::exp(-27.12 * s) + 4475.0; }

struct NasaRow {
  const char* name;
  double q_fresh_ah;
  double soh_min, soh_max;
  double ocv_at_half_v;
  const char* profile;
};

// Spec §6 table: what the paper reports of its calibration of each cell.
constexpr NasaRow kNasa[] = {
    {"RW9", 2.079, 0.36, 1.01, 3.777, "DS1 uniform charge/discharge"},
    {"RW3", 1.985, 0.53, 1.01, 3.768, "DS2 uniform discharge, room temperature"},
    {"RW20", 2.102, 0.50, 1.01, 3.772, "DS5 skewed-high random walk, room temperature"},
    {"RW13", 2.061, 0.53, 1.03, 3.783, "DS7 skewed-low random walk, room temperature"},
};

CellParams make_cell(const NasaRow& row) {
  constexpr double kSocEval = 0.5;
  const double scale = kChenCapacity_ah / row.q_fresh_ah;  // R ~ 1/Q
  CellParams c;
  c.name = row.name;
  c.q_fresh_ah = row.q_fresh_ah;
  c.soh_min = row.soh_min;
  c.soh_max = row.soh_max;
  c.r0_ohm = chen_r_series_ohm(kSocEval) * scale;
  c.r1_ohm = chen_r_ts_ohm(kSocEval) * scale;
  c.c1_farad = chen_c_ts_farad(kSocEval) / scale;
  c.r2_ohm = chen_r_tl_ohm(kSocEval) * scale;
  c.c2_farad = chen_c_tl_farad(kSocEval) / scale;
  c.ocv = lco_ocv_table(row.ocv_at_half_v);
  c.source = std::string("built-in: NASA RW ") + row.profile +
             " (Bole, Kulkarni & Daigle 2014; Q_fresh, SOH range, OCV(0.5) as reported by Pasupuleti 2026); "
             "OCV shape and R0/R1/C1/R2/C2 from Chen & Rincon-Mora 2006 (LCO), scaled to capacity";
  return c;
}

}  // namespace

OcvTable lco_ocv_table(double ocv_at_half_v, int points) {
  // Two anchors (docs/assumptions.md A4): OCV(0.5) is the paper's calibrated
  // value; OCV(1.0) = 4.20 V, the NASA protocol's charge limit that defines a
  // full cell. Below SOC 0.5 Chen's shape is shifted; above it, it is shifted
  // and stretched to meet the upper anchor.
  OcvTable t;
  const double c_half = chen_ocv_v(0.5);
  const double shift = ocv_at_half_v - c_half;
  const double stretch = (kOcvFull_v - ocv_at_half_v) / (chen_ocv_v(1.0) - c_half);
  for (int k = 0; k < points; ++k) {
    const double s = static_cast<double>(k) / (points - 1);
    const double c = chen_ocv_v(s);
    t.soc.push_back(s);
    t.v_volt.push_back(s <= 0.5 ? c + shift : ocv_at_half_v + (c - c_half) * stretch);
  }
  return t;
}

const std::vector<std::string>& builtin_cell_names() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> v;
    for (const auto& r : kNasa) v.emplace_back(r.name);
    return v;
  }();
  return names;
}

const std::vector<std::string>& every_builtin_cell_name() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> v = builtin_cell_names();
    v.emplace_back(kRealBuiltinCell);
    return v;
  }();
  return names;
}

const std::vector<std::string>& cell_set_names() {
  static const std::vector<std::string> names = {kPaperFitCellSet, kLiteratureCellSet};
  return names;
}

namespace {

struct FittedValue {
  const char* cell;
  const char* key;
  double value;
};
// Generated from data/paper_fit.toml by cmake/paper_fit.cmake.
const FittedValue kPaperFit[] = {
#include "paper_fit_cells.inc"
    {nullptr, nullptr, 0.0},
};

CellParams paper_fit_cell(CellParams c) {
  int found = 0;
  for (const FittedValue& f : kPaperFit) {
    if (!f.cell || c.name != f.cell) continue;
    const std::string key = f.key;
    double* dst = key == "r0_ohm"          ? &c.r0_ohm
                  : key == "r1_ohm"        ? &c.r1_ohm
                  : key == "c1_farad"      ? &c.c1_farad
                  : key == "r2_ohm"        ? &c.r2_ohm
                  : key == "c2_farad"      ? &c.c2_farad
                  : key == "cp_j_per_kg_k" ? &c.cp_j_per_kg_k
                                           : nullptr;
    if (dst) {
      *dst = f.value;
      ++found;
    }
  }
  if (found != 6)
    throw UsageError("cell " + clip_input(c.name) + ": the paper-fit set has no fitted values for it (data/paper_fit.toml; "
                     "krbms fit-paper regenerates it) -- use the literature set");
  c.source += "; R0, R1, C1, R2, C2 and m*cp fitted to the paper's CC-CV and K-only rows (krbms fit-paper, "
              "data/paper_fit.toml)";
  return c;
}

}  // namespace

CellParams builtin_cell(const std::string& name, const std::string& set) {
  if (set != kPaperFitCellSet && set != kLiteratureCellSet)
    throw UsageError("unknown cell set " + quote_input(set) + " (built-in sets: " + std::string(kPaperFitCellSet) + ", " +
                     kLiteratureCellSet + ")");
  for (const auto& r : kNasa)
    if (name == r.name) return set == kPaperFitCellSet ? paper_fit_cell(make_cell(r)) : make_cell(r);
  if (name == kRealBuiltinCell) return builtin_rw26_cell();  // a real cell calibrated from NASA data (builtin_rw26.cpp)
  std::string known;
  for (const auto& n : every_builtin_cell_name()) known += (known.empty() ? "" : ", ") + n;
  throw UsageError("unknown cell " + quote_input(name) + " (built-in cells: " + known + ")");
}

}  // namespace krbms
