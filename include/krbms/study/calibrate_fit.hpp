// Calibration from measured dynamics (issue 16), used by study/calibrate.hpp:
//   * the pulse OCV: OCV(SOC) from the rest-end voltages of a pulsed-load test
//     (each rest's relaxation extrapolated from its own tail; SOC by coulomb
//     counting from full);
//   * the pseudo-OCV "average": the mean of the reference charge and discharge
//     curves at equal SOC;
//   * R0, R1, C1, R2, C2 fitted by least squares (NLopt, BOBYQA) to the
//     measured voltage of pulsed-load and reference power-discharge steps.
// Everything here works on steps in memory (nasa::Step, current normalized to
// the project's convention: charge positive); nothing needs a data file.
#pragma once
#include <cstddef>
#include <limits>
#include <string>
#include <vector>

#include "krbms/study/rw_data.hpp"
#include "krbms/sim/cell.hpp"

namespace krbms {

/// One rest of a pulsed-load test and what it says about the OCV.
struct PulseRestPoint {
  std::size_t step = 0;       ///< 1-based step number of the rest
  double soc = 0.0;           ///< by coulomb counting from full (1 before the first pulse)
  double v_end_v = 0.0;       ///< last voltage sample of the rest
  double v_ocv_v = 0.0;       ///< v_end extrapolated to t -> infinity from the rest's tail
  double tau_s = 0.0;         ///< time constant of the tail fit (0: not extrapolated)
  double temp_c = 0.0;        ///< last temperature sample
};

struct PulseOcv {
  std::vector<PulseRestPoint> points;   ///< in test order (SOC falling)
  OcvTable table;                       ///< resampled (monotone cubic) onto the calibration grid
  double capacity_ah = 0.0;             ///< the SOC scale used (see pulse_ocv)
  double test_charge_ah = 0.0;          ///< charge the whole test delivered
  std::vector<std::string> warnings;
};

/// Grid of the calibrated OCV tables: `points` (2..64) SOC values, denser at
/// both ends, s_k = (1 - cos(pi k / (points - 1))) / 2.
std::vector<double> ocv_grid(std::size_t points);

/// OCV from a pulsed-load test: `test` holds its steps in file order (rests
/// and discharge pulses, from the rest before the first pulse to the rest
/// after the last), current charge-positive. SOC of a rest = 1 - (charge
/// discharged before it) / capacity_ah; capacity_ah <= 0 means the test's
/// own total charge (the last rest is then SOC 0). Points below SOC 0 are
/// replaced by the linear interpolation at SOC 0; if no point reaches SOC 0,
/// the last two are extrapolated (warning). Throws InputError (naming `where`)
/// when the test has fewer than three rests.
PulseOcv pulse_ocv(const std::vector<nasa::Step>& test, double capacity_ah, std::size_t points,
                   const std::string& where);

/// v(t) = E + a exp(-t / tau) fitted to the second half of a rest; returns E
/// (tau_s set, 0 when the tail is too short or not a relaxation: then the last
/// sample is returned). The extrapolation is limited to the voltage change
/// over the tail (a guard against a near-linear tail).
double extrapolate_rest(const std::vector<double>& t, const std::vector<double>& v, double* tau_s);

/// The pseudo-OCV: reference charge (SOC 0 -> 1 by its own charge) and
/// reference discharge (1 -> 0), each resampled onto the grid, averaged, made
/// strictly increasing. Current charge-positive.
OcvTable average_ocv(const nasa::Step& charge, const nasa::Step& discharge, std::size_t points,
                     const std::string& where);

/// A stretch of contiguous steps for the dynamic fit, with its starting SOC.
struct FitSegment {
  std::vector<nasa::Step> steps;   ///< current charge-positive
  double soc0 = 1.0;
  double capacity_ah = 0.0;        ///< SOC scale (Q of the cycle)
  /// Samples below this SOC (coulomb counted) are simulated but not fitted:
  /// below the lowest rest of a pulsed-load test the pulse OCV is extrapolated.
  double soc_min = 0.0;
  std::string label;               ///< e.g. "pulsed load, data.step(9..35)"
  // A declared window (calibrate --fit-steps, issue 28), simulated as
  // `krbms validate` does: the SOC starts from the rest voltage v_rest_v
  // (minus M h on the branch `hyst_branch`) through the OCV table and is kept
  // in [0, 1] at every sample; every sample is fitted. NaN: soc0 as given.
  double v_rest_v = std::numeric_limits<double>::quiet_NaN();
  int hyst_branch = 0;             ///< +1 after a charge, -1 after a discharge, 0 unknown
  double r0_age = 1.0;             ///< ageing factors of the segment's SOH (A2): its resistances are fresh x these
  double rrc_age = 1.0;
};

/// What the dynamic fit identifies beyond R0, R1, tau1, R2, tau2 and Ea (issue 28).
struct FitStructure {
  bool hysteresis = false;         ///< M and gamma of the one-state hysteresis (CellParams::hyst_*)
  bool diffusion = false;          ///< tau_d and g of the solid diffusion modes (CellParams::diff_*)
  /// The branch the OCV table was measured on: -1 when it comes from rests
  /// after discharge pulses (the pulse OCV), so that the model's mean OCV is
  /// the table + M (and the calibrated cell's table is shifted by M); 0 when
  /// the table is already the mean.
  int ocv_branch = 0;
  /// SOC points of R0, R1, R2 factor tables (CellParams::rsoc_*), fitted in
  /// log with the point nearest SOC 0.5 fixed at 1 (the scalars carry the level). Empty: none.
  std::vector<double> soc_points;
};

/// R0, R1, C1, R2, C2 by least squares on measured voltage.
struct TheveninFit {
  bool fitted = false;
  std::string note;                ///< why not, when !fitted
  // At the mean measured temperature of the fitted samples (what the data says):
  double temp_c = 0.0;
  double r0_ohm_at_temp = 0.0, r1_ohm_at_temp = 0.0, r2_ohm_at_temp = 0.0;
  double tau1_s_at_temp = 0.0, tau2_s_at_temp = 0.0;
  // At the cell's t_ref, EXTRAPOLATED with the Arrhenius law and the fitted Ea:
  double r0_ohm = 0.0, r1_ohm = 0.0, c1_farad = 0.0, r2_ohm = 0.0, c2_farad = 0.0;
  double ea_j_per_mol = 0.0;       ///< fitted activation energy (0: the cell's was used)
  double rmse_v = 0.0;             ///< over all fitted samples
  std::vector<double> segment_rmse_v;
  std::size_t samples = 0;         ///< fitted samples (SOC >= soc_min)
  int evaluations = 0;
  std::string solver;              ///< "NLopt LN_BOBYQA"
  /// Issue 28: one line per fitted parameter (name, value, relative standard
  /// error). Gauss-Newton at the optimum: cov = s^2 (J^T J)^-1 of the log
  /// parameters (forward differences of the residuals), s^2 = SSE / (n - p),
  /// inflated by sqrt((1 + rho) / (1 - rho)) for the lag-1 autocorrelation rho
  /// of the residuals (AR(1)); a parameter the data do not pin (singular
  /// J^T J, or its bound reached) has an infinite error.
  struct Uncertainty {
    std::string name;
    double value = 0.0;        ///< in the unit of the name (at the fit's mean temperature for R and tau)
    double rel_se = 0.0;       ///< standard error / value (of the log parameter)
    bool at_bound = false;
  };
  std::vector<Uncertainty> uncertainty;
  double residual_rho = 0.0;   ///< lag-1 autocorrelation of the residuals
  // FitStructure's parameters (zero / empty when not fitted):
  double hyst_m_volt = 0.0, hyst_gamma = 0.0;
  double diff_tau_s = 0.0, diff_gain = 1.0;  ///< tau_d at t_ref (with the fitted Ea), g
  std::vector<double> rsoc_soc, rsoc_r0_factor, rsoc_r1_factor, rsoc_r2_factor;
};

/// Fits the model V = OCV(SOC) + I R0(T) + V1 + V2 (the twin's, measured
/// temperature in the Arrhenius factor of every resistance, C fixed) to the
/// segments' voltage: R0, R1, tau1, R2, tau2 at the mean temperature and the
/// activation energy Ea (one for all resistances), bounded BOBYQA in log
/// parameters, deterministic. The t_ref values use the fitted Ea.
/// `r0_guess` seeds R0 (e.g. the rest-to-discharge step).
/// `structure` adds hysteresis and SOC tables to the parameters (the default: neither).
TheveninFit fit_thevenin(const std::vector<FitSegment>& segments, const CellParams& base, double r0_guess,
                         const FitStructure& structure = {});


}  // namespace krbms
