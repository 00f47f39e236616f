// Solid diffusion in a spherical particle as a sum of first-order modes
// (issue 28: an optional structure of a real cell's twin; none of the
// paper's cells has it).
//
// Fick's law in a sphere of radius R_p with diffusivity D and a uniform
// surface flux: the surface concentration minus the mean is, in the
// Laplace domain, (j R_p / D) sum_k 2 / (beta_k^2 + s tau_d), tau_d =
// R_p^2 / D, beta_k the positive roots of tan(beta) = beta (Carslaw &
// Jaeger, Conduction of Heat in Solids, 2nd ed. 1959, sec. 9.3; the same
// expansion as the single-particle models' "eigenfunction" reductions,
// e.g. Subramanian et al., J. Electrochem. Soc. 152 (2005) A2002). In
// units of SOC (mean rate dSOC/dt = I / (3600 Q)), each mode is
//   d_k' = (2/3) g dSOC/dt - d_k / tau_k,   tau_k = tau_d / beta_k^2,
// the surface SOC is SOC + sum_k d_k, and the cell's voltage reads the OCV
// there: V += OCV(SOC + sum d_k) - OCV(SOC). g = 1 is the ideal particle
// in the cell's own SOC scale; a full cell (two electrodes, one OCV table)
// fits g freely. The first kModes modes carry sum 1/beta_k^2 = 0.0887 of
// the particle's 1/10 (the rest, all faster than tau_d / 700, is left out;
// g absorbs it). tau_d follows the cell's Arrhenius law (D falls when cold).
#pragma once
#include "krbms/base/fmath.hpp"
#include "krbms/base/rc.hpp"
#include "krbms/sim/cell.hpp"

namespace krbms::diffusion {

inline constexpr int kModes = 8;
/// beta_k^2, beta_k the first positive roots of tan(beta) = beta (tested).
inline constexpr double kBeta2[kModes] = {
    4.493409457909064 * 4.493409457909064,   7.725251836937707 * 7.725251836937707,
    10.904121659428899 * 10.904121659428899, 14.066193912831473 * 14.066193912831473,
    17.220755271930768 * 17.220755271930768, 20.371302959287561 * 20.371302959287561,
    23.519452498689006 * 23.519452498689006, 26.666054258812675 * 26.666054258812675};

/// Advances the modes over dt under a constant SOC rate (exact zero-order
/// hold); tau_d_s is the diffusion time at the step's temperature.
inline void step(double* d, double tau_d_s, double gain, double soc_rate_per_s, double dt_s) {
  const double drive = (2.0 / 3.0) * gain * soc_rate_per_s;
  for (int k = 0; k < kModes; ++k) {
    const double tau = tau_d_s / kBeta2[k];
    d[k] = rc_step(d[k], fm::exp(-dt_s / tau), tau, drive);  // each mode a first-order lag, as an RC pair
  }
}

inline double surface_offset(const double* d) {
  double s = 0.0;
  for (int k = 0; k < kModes; ++k) s += d[k];
  return s;
}

/// The OCV table continued linearly beyond its ends by its end segments'
/// slopes (the surface SOC can leave [0, 1] while the mean does not).
inline double ocv_extended(const OcvTable& t, double soc) {
  const std::size_t n = t.soc.size();
  if (soc > t.soc[n - 1])
    return t.v_volt[n - 1] + (soc - t.soc[n - 1]) * (t.v_volt[n - 1] - t.v_volt[n - 2]) / (t.soc[n - 1] - t.soc[n - 2]);
  if (soc < t.soc[0]) return t.v_volt[0] + (soc - t.soc[0]) * (t.v_volt[1] - t.v_volt[0]) / (t.soc[1] - t.soc[0]);
  return ocv_at(t, soc);
}

/// The voltage the modes add, OCV(SOC + offset) - OCV(SOC), offset =
/// surface_offset(d); `ocv_at_soc` is OCV(SOC) when the caller has it
/// (ocv_at(t, soc) for a SOC in the table, which ocv_extended equals there).
inline double overpotential(const OcvTable& t, double soc, double offset, double ocv_at_soc) {
  return ocv_extended(t, soc + offset) - ocv_at_soc;
}
inline double overpotential(const OcvTable& t, double soc, double offset) {
  return overpotential(t, soc, offset, ocv_extended(t, soc));
}

}  // namespace krbms::diffusion
