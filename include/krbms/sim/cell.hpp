// Cell parameters: data only, units in every name. Sign convention for the
// whole project: charge current is POSITIVE (spec §2).
#pragma once
#include <string>
#include <vector>

#include "krbms/base/constants.hpp"
#include "krbms/base/lut.hpp"

namespace krbms {

/// Open-circuit voltage as a table of (SOC, V) points; SOC strictly
/// increasing in [0, 1], voltage strictly increasing (an LCO OCV is monotonic).
struct OcvTable {
  std::vector<double> soc;
  std::vector<double> v_volt;
};

/// A cell of the digital twin, at the fresh state and the reference
/// temperature t_ref_k. See docs/assumptions.md for the source of each default.
struct CellParams {
  std::string name;
  double q_fresh_ah = 0.0;        ///< fresh capacity (NASA: mean of first 3 reference discharges)
  double r0_ohm = 0.0;            ///< ohmic resistance R_int at t_ref, fresh
  double r1_ohm = 0.0;            ///< fast RC pair
  double c1_farad = 0.0;
  double r2_ohm = 0.0;            ///< slow RC pair
  double c2_farad = 0.0;
  double mass_kg = 0.045;         ///< 18650 (spec §2: about 45 g)
  double cp_j_per_kg_k = 1000.0;  ///< OPEN: see docs/assumptions.md (Maleki et al. 1999)
  double ha_w_per_k = paper::kHa_w_per_k;
  double ea_j_per_mol = paper::kEa_j_per_mol;
  double t_ref_k = paper::kTRef_k;
  double r0_growth_at_soh80 = paper::kR0GrowthAtSoh80;   ///< fractional increase at SOH 0.8
  double rrc_growth_at_soh80 = paper::kRrcGrowthAtSoh80; ///< same for R1, R2
  double soh_min = 1.0;           ///< SOH range seen in the NASA data (information only)
  double soh_max = 1.0;
  /// Optional structure beyond the paper's ECM (issue 28): none of it is set
  /// in the paper's cells, and a cell without it is the paper's twin bit for bit.
  /// One-state hysteresis (Plett, Battery Management Systems vol. 1, 2015,
  /// sec. 2.7): dh/dt = -gamma |I| / (3600 Q) (h - sgn I), V += hyst_m_volt h,
  /// h in [-1, 1]; the OCV table is the mean of the two branches.
  double hyst_m_volt = 0.0;       ///< half-width M of the hysteresis band [V]; 0: none
  double hyst_gamma = 0.0;        ///< rate of approach to a branch per unit of SOC moved
  /// Resistances as tables in SOC: R_j(SOC) = R_j x factor_j(SOC), linear
  /// between the points, constant beyond the ends (the temperature and ageing
  /// laws multiply as before; C1, C2 stay constant, so the time constants
  /// follow R). Empty: no SOC dependence.
  std::vector<double> rsoc_soc;
  std::vector<double> rsoc_r0_factor;
  std::vector<double> rsoc_r1_factor;
  std::vector<double> rsoc_r2_factor;
  /// Solid diffusion (include/krbms/sim/diffusion.hpp): the OCV read at a
  /// surface SOC that lags the mean through the modes of a spherical particle.
  double diff_tau_s = 0.0;        ///< diffusion time R_p^2 / D at t_ref [s]; 0: none
  double diff_gain = 1.0;         ///< g: the modes' gain in the cell's SOC scale (1: an ideal particle)
  OcvTable ocv;
  std::string source;             ///< provenance (citation or calibration file)

  bool has_hysteresis() const { return hyst_m_volt > 0.0; }
  bool has_soc_resistances() const { return !rsoc_soc.empty(); }
  bool has_diffusion() const { return diff_tau_s > 0.0; }
  /// Heat capacity m*cp [J/K].
  double heat_capacity_j_per_k() const { return mass_kg * cp_j_per_kg_k; }
};

/// Throws InputError naming the field and value when a parameter is
/// impossible: R <= 0, C <= 0, mass/cp/hA <= 0, a non-monotonic OCV table or
/// SOC grid, NaN anywhere. `where` prefixes the message (e.g. a file name).
void validate(const CellParams& cell, const std::string& where = "cell");

struct Scenario;
/// The rules between a cell and the scenario it runs in (issue 19): the
/// scenario's SOH within [soh_min, max(soh_max, 1)]. Throws InputError
/// "<where>: soh = ...".
void validate_pair(const CellParams& cell, const Scenario& s, const std::string& where);

/// OCV(SOC) by linear interpolation; the end segments are extrapolated outside
/// the table. `inv_spacing` = even_inv_spacing(soc grid) (controllers/lut.hpp)
/// finds the segment in O(1) on an evenly spaced grid; 0 bisects. Either way
/// the same segment, so the same value bit for bit.
/// Inline: the plant calls it on every simulated step.
inline double ocv_at(const OcvTable& t, double soc, double inv_spacing = 0.0) {
  // Linear inside the table and linear extrapolation of the end segments
  // outside it (docs/assumptions.md A4): an overcharged plant keeps a rising
  // OCV, so no controller can charge past "full" at a flat 4.20 V.
  const auto& x = t.soc;
  const auto& y = t.v_volt;
  const int n = static_cast<int>(x.size());
  int lo;
  if (!(soc > x.front())) lo = 0;  // also NaN (which then gives NaN)
  else if (soc >= x.back()) lo = n - 2;
  else lo = segment_index(x.data(), n, inv_spacing, soc);
  const double w = (soc - x[lo]) / (x[lo + 1] - x[lo]);
  return y[lo] + w * (y[lo + 1] - y[lo]);
}

/// Every field equal (exact floating-point equality; NaN is never equal).
bool identical(const CellParams& a, const CellParams& b);

}  // namespace krbms
