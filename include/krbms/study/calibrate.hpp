// Per-cell calibration from a NASA RW file (spec §6), `krbms calibrate`:
//   * Q_fresh = mean capacity of the first three reference discharges;
//   * SOH trajectory = trapezoidal integral of the discharge current over
//     every reference discharge, divided by Q_fresh;
//   * OCV-SOC table from the first reference discharge by compensating the
//     ohmic drop with R_int (the paper's method) or, by default, also the RC
//     overpotential with R1, C1, R2, C2 fitted to the relaxation after that
//     discharge (see OcvMethod);
//   * R_int from the voltage step between the rest after the reference charge
//     and the onset of the reference discharge.
// Current sign: the files' convention is detected per step type from the
// data and normalized to the project's (charge positive); every reference
// discharge must then really discharge (negative charge, falling voltage).
// The calibration streams the file: it keeps the first reference discharge
// until the step after it has been seen, and summaries of everything else.
#pragma once
#include <cstddef>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "krbms/study/calibrate_fit.hpp"
#include "krbms/study/rw_data.hpp"
#include "krbms/sim/cell.hpp"

namespace krbms {

/// How the OCV table is extracted from the first reference discharge.
enum class OcvMethod {
  /// The paper's: OCV = V - I R_int. Leaves the RC overpotential in the
  /// table, a bias near I (R1 + R2) (about -80 mV at 2 A on RW9's values).
  kPaper,
  /// Default: OCV = V - I R0(T) - V1 - V2, with V1, V2 propagated through the
  /// discharge from R1, C1, R2, C2 fitted (two exponentials) to the rest
  /// after it, all resistances Arrhenius-scaled with the measured temperature.
  kRc,
  /// OCV from the rest-end voltages of a pulsed-load test (each rest's
  /// relaxation extrapolated from its own tail), SOC by coulomb counting from
  /// full (study/calibrate_fit.hpp). Needs a pulsed-load test in the file.
  kPulse,
  /// Pseudo-OCV: mean of the reference charge and discharge curves at equal SOC.
  kAverage,
  /// Default: kPulse when the file has a pulsed-load test, else kRc
  /// (resolved by the calibration; CalibrationResult::ocv_method says which).
  kAuto,
};
const char* to_string(OcvMethod m);
/// "paper", "rc", "pulse", "average" or "auto"; throws UsageError otherwise.
OcvMethod parse_ocv_method(const std::string& s);

struct CalibrationOptions {
  OcvMethod ocv_method = OcvMethod::kAuto;
  std::string cell_name;                  ///< default: the file name without folder and extension
  std::size_t ocv_points = 64;            ///< points of the output table (2..64: the controller's table)
  std::size_t min_reference_samples = 10; ///< shorter reference discharges are skipped (warning)
  std::size_t min_ocv_samples = 50;       ///< the OCV discharge needs at least this many samples
  double incomplete_margin_v = 0.15;      ///< a reference discharge ending this far above the lowest end voltage is incomplete
  std::size_t plot_points = 500;          ///< raw OCV samples kept for the figures
  bool statistics_only = false;           ///< inspect: step statistics only, no reference-cycle checks
  /// Issue 28: windows data.step(first..last) to fit R0..C2 and Ea (and
  /// `structure`) on instead of the pulsed-load test, each simulated as
  /// `krbms validate` does (calibrate --fit-steps). Each must follow a rest.
  std::vector<std::pair<std::size_t, std::size_t>> fit_windows;
  FitStructure structure;                 ///< what the fit on fit_windows identifies beyond the 2-RC
  /// calibrate --fit-steps random-walk: fit_windows = random_walk_training_days()
  /// of the file (study/twin_validation.hpp; a first pass over the file finds them).
  bool fit_random_walk_days = false;
  /// The declared windows hold at most this many samples (the fit keeps them,
  /// its per-sample inputs and the uncertainty's Jacobian: ~300 bytes each).
  std::size_t max_fit_samples = 1000000;
  /// > 0: q_fresh_ah [Ah] as given (`--q-ah`), whatever the file's capacities
  /// say (the SOH trajectory is then relative to it).
  double q_ah = 0.0;
  /// > 0: the dynamic fit uses the pulsed-load test's steps up to this one
  /// only (`--fit-to-step`: later pulses held out for validate).
  std::size_t fit_to_step = 0;
  nasa::ReaderLimits limits;
};

/// Steps of one type ('C', 'D', 'R' or another letter).
struct StepTypeStats {
  char type = '?';
  std::size_t count = 0;
  std::size_t samples = 0;
  double duration_s = 0.0;
  double charge_raw_ah = 0.0;            ///< sum of the integral of the stored current
  std::size_t positive_current = 0;      ///< steps whose stored net charge is > 0
  std::size_t negative_current = 0;
  int sign_factor = 1;                   ///< stored current x sign_factor = project convention
};

/// Steps of one (type, comment).
struct StepGroupStats {
  char type = '?';
  std::string comment;
  std::size_t count = 0;
  std::size_t samples = 0;
  double total_duration_s = 0.0;
  double min_duration_s = 0.0;
  double max_duration_s = 0.0;
};

/// What `krbms inspect` reports.
struct FileSummary {
  nasa::MatFileInfo info;
  std::size_t steps = 0;
  std::size_t empty_steps = 0;
  std::size_t temperature_missing_steps = 0;
  std::size_t largest_step_bytes = 0;
  std::vector<StepTypeStats> types;      ///< sorted by type letter
  std::vector<StepGroupStats> groups;    ///< sorted by type, then comment
  std::size_t other_groups = 0;          ///< distinct comments beyond the 256 tracked
  std::string sign_convention;           ///< what was found in the file, in words
  std::vector<std::string> warnings;
  std::size_t warning_count = 0;

  int sign_factor(char type) const;      ///< 1 for types not seen
};

/// A capacity measurement: a reference discharge or, in a file without one,
/// a complete pulsed-load test (docs/assumptions.md A46).
struct ReferenceDischarge {
  bool pulse_test = false;               ///< a pulsed-load test (its first step .. its last), not a reference discharge
  std::size_t step = 0;                  ///< 1-based step number (a pulsed-load test: its first step)
  std::string date;
  std::size_t samples = 0;
  double duration_s = 0.0;
  double capacity_ah = 0.0;              ///< trapezoidal integral of the discharge current
  double soh = 0.0;                      ///< capacity / Q_fresh
  double v_start_v = 0.0, v_end_v = 0.0;
  double mean_current_a = 0.0;           ///< project convention (negative)
};

/// R1, C1, R2, C2 from the relaxation after the OCV reference discharge.
struct RcFit {
  bool fitted = false;                   ///< false: the built-in RW9 values were used
  double r1_ohm = 0.0, c1_farad = 0.0, r2_ohm = 0.0, c2_farad = 0.0;  ///< at t_ref
  double tau1_s = 0.0, tau2_s = 0.0;     ///< at the rest's temperature
  double rms_residual_v = 0.0;
  std::size_t rest_step = 0;
  double temp_c = 0.0;                   ///< temperature at the start of the rest (NaN if missing)
  std::string note;                      ///< why no fit, when fitted == false
};

/// R0 at the onset of the first pulse of one pulsed-load test (ageing, issue 16 item 4).
struct PulseResistance {
  std::size_t step = 0;                  ///< the pulse
  std::string date;
  double r0_measured_ohm = 0.0;          ///< rest-to-pulse voltage step / current step
  double temp_c = 0.0;                   ///< at the onset
  double r0_ohm = 0.0;                   ///< Arrhenius-scaled to t_ref (an extrapolation from the test temperature)
  double soh = 0.0;                      ///< of the reference discharge before it (capacity / Q_fresh)
};

/// Resistance growth fitted to the pulse resistances: R0(SOH) = a + b (1 - SOH).
struct AgeingFit {
  bool fitted = false;
  std::size_t points = 0;
  double r0_fresh_ohm = 0.0;             ///< a (SOH 1, at t_ref)
  double slope_ohm = 0.0;                ///< b
  double growth_at_soh80 = 0.0;          ///< 0.2 b / a: fractional increase at SOH 0.8 (the paper: 0.8)
  double soh_min = 1.0;                  ///< lowest SOH of the points (the fit extrapolates below it)
  double rms_residual_ohm = 0.0;
};

struct CalibrationResult {
  FileSummary file;
  CellParams cell;                       ///< what `--out` writes
  /// Which of the resistance sets the summary prints the cell's R0 ... C2
  /// are (issue 30 item 6: "the dynamic fit's, at t_ref ...").
  std::string cell_resistances_from;
  OcvMethod ocv_method = OcvMethod::kRc;
  double q_fresh_ah = 0.0;
  double r_int_ohm = 0.0;                ///< R_int at t_ref (= cell.r0_ohm unless the dynamic fit replaces it)
  double r_int_measured_ohm = 0.0;       ///< as measured, at r_int_temp_c
  double r_int_temp_c = 0.0;             ///< NaN when the file has no temperature there
  std::size_t r_int_step = 0;            ///< the reference discharge it was measured on
  double discharge_current_a = 0.0;      ///< mean |I| of the OCV reference discharge
  std::vector<ReferenceDischarge> references;   ///< the ones used, in file order
  /// Where q_fresh_ah came from: "reference discharges", "pulsed-load tests"
  /// (a file without a usable reference discharge, A46) or "--q-ah".
  std::string capacity_from = "reference discharges";
  bool pulse_only = false;               ///< no usable reference discharge: capacity, R_int and OCV from the pulsed-load test
  std::vector<std::size_t> skipped_references;  ///< step numbers of the ones left out
  RcFit rc;
  OcvTable ocv_paper;                    ///< every table that could be computed, whatever the method
  OcvTable ocv_rc;                       ///< rc with the dynamic fit's R and C when there is one
  OcvTable ocv_rc_relaxation;            ///< rc with R1..C2 of the rest after the discharge (the old default)
  OcvTable ocv_pulse;                    ///< empty without a pulsed-load test
  OcvTable ocv_average;                  ///< empty without a reference charge
  PulseOcv pulse;                        ///< the pulsed-load test's rest points
  std::size_t pulse_first_step = 0, pulse_last_step = 0;
  /// RMS difference of each table from the pulse OCV over SOC 0.05-0.95 (NaN if absent).
  double rms_vs_pulse_paper_v = 0.0, rms_vs_pulse_rc_v = 0.0, rms_vs_pulse_rc_relaxation_v = 0.0,
         rms_vs_pulse_average_v = 0.0;
  TheveninFit dynamic;                   ///< R0..C2 fitted to pulsed-load and power-discharge voltage
  /// R0..C2, Ea and the structure fitted on the declared windows (--fit-steps);
  /// its resistances are fresh values at t_ref (each window at its own SOH).
  TheveninFit declared;
  std::vector<std::string> declared_labels;  ///< one per window: data.step(a..b), SOH x
  double declared_ocv_shift_v = 0.0;     ///< added to the OCV table: M when a discharge-branch table became the mean
  std::vector<FitSegment> fit_segments;  ///< what the dynamic fit used (the steps, current normalized)
  std::vector<PulseResistance> pulse_resistances;
  AgeingFit ageing;
  double ocv_at_half_v = 0.0;            ///< of the selected table
  double paper_bias_predicted_v = 0.0;   ///< I (R1 + R2) at the discharge, from the RC values used
  std::vector<double> raw_soc, raw_ocv_paper_v, raw_ocv_rc_v;  ///< decimated samples (figures)
  std::vector<std::string> warnings;

  std::vector<double> soh() const;
};

/// The calibration as a streaming consumer of steps (the file functions below
/// feed it from a StepReader; tests can feed it directly).
class Calibrator {
 public:
  Calibrator(CalibrationOptions options, std::string source_name);
  ~Calibrator();
  Calibrator(const Calibrator&) = delete;
  Calibrator& operator=(const Calibrator&) = delete;
  void add(const nasa::Step& step);
  /// Throws InputError (naming the file and the step) when the file cannot be
  /// calibrated: no reference discharge, a reference discharge that does not
  /// discharge, no rest before any reference discharge, ...
  CalibrationResult finish(FileSummary summary);
  /// The step statistics so far (also what inspect uses).
  FileSummary summary() const;

  struct State;

 private:
  std::unique_ptr<State> s_;
};

/// The OCV table resampled to `points` (<= 64) strictly increasing points on
/// a grid that is denser at both ends: local linear fits of (soc, v) samples
/// (any order), then made strictly increasing. Throws InputError when the
/// samples do not span SOC 0-1.
OcvTable resample_ocv(const std::vector<double>& soc, const std::vector<double>& v, std::size_t points,
                      const std::string& where);

}  // namespace krbms
