// Validation of a calibrated twin against measured voltage (issue 16, `krbms
// validate`): the twin (sim/plant.hpp) is driven with a file's *measured*
// current, both signs, sample for sample (on the file's `time` channel; between
// two samples of one step the mean of their currents, across a step boundary
// the last sample's current), its temperature set
// to the measured one at every sample; it starts at rest from the SOC that the
// last voltage of the rest before the window implies (OCV inverted) and at the
// SOH of the last reference discharge before the window. The error is the
// measured minus the simulated terminal voltage at every sample.
//
// Two passes over a file: an index of the steps (what the window and the SOH
// need), then the window itself, streamed (TwinValidator).
#pragma once
#include <cstddef>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "krbms/study/rw_data.hpp"
#include "krbms/sim/cell.hpp"

namespace krbms {

/// What the first pass keeps of each step.
struct StepIndexEntry {
  std::size_t number = 0;
  char type = '?';
  std::string comment;
  double t_start_s = 0.0, t_end_s = 0.0;   ///< `time` channel
  double duration_s = 0.0;                 ///< relativeTime span
  double charge_raw_ah = 0.0;              ///< integral of the stored current
  std::size_t samples = 0;
};

struct StepIndex {
  std::vector<StepIndexEntry> steps;       ///< in file order (empty steps included, samples 0)
  void add(const nasa::Step& s);
  /// Sign factor of a step type (stored x factor = charge positive), the
  /// rule of the calibration: D removes charge, C adds it, R follows D.
  int sign_factor(char type) const;
  const StepIndexEntry* find(std::size_t number) const;
};

struct ValidationOptions {
  std::size_t from_step = 0, to_step = 0;  ///< 0: the default window (see default_validation_window)
  double default_span_s = 86400.0;         ///< length of the default window
  double min_anchor_rest_s = 1200.0;       ///< the rest before the default window lasts at least this
  std::size_t max_trace_points = 200000;   ///< samples kept for the figure (decimated beyond)
  double soh = 0.0;                        ///< > 0: the plant's SOH, instead of the last reference discharge's
};

/// The default window: a held-out stretch of random walk that no calibration
/// fit uses. It starts after the first rest of at least min_anchor_rest_s that
/// follows the first pulsed-load test (its 'rest post pulsed load'), or, in a
/// file without one, the first reference discharge; it spans default_span_s
/// and stops before the next reference or pulsed-load step. Returns
/// {first, last} step numbers; throws InputError (naming `where`) when there is none.
std::pair<std::size_t, std::size_t> default_validation_window(const StepIndex& index, const ValidationOptions& opt,
                                                              const std::string& where);

/// Issue 28, the training days of `calibrate --fit-steps random-walk`: after
/// every pulsed-load test, the SECOND window of the default window's rule (a
/// rest of at least min_anchor_rest_s, then up to default_span_s of random
/// walk, stopping before a reference or pulsed-load step). The first window
/// after a test -- the default validation window after the first test, and
/// the end-of-life window of docs/nasa.md after the 13th -- is never among them.
/// Empty when the file has no such days.
std::vector<std::pair<std::size_t, std::size_t>> random_walk_training_days(const StepIndex& index,
                                                                           const ValidationOptions& opt = {});

struct ValidationTrace {
  std::vector<double> t_s, v_meas_v, v_sim_v, i_a;  ///< decimated to max_trace_points
};

struct ValidationResult {
  std::size_t first_step = 0, last_step = 0, samples = 0;
  double rmse_v = 0.0, max_abs_v = 0.0, mean_v = 0.0;  ///< of measured - simulated
  /// The error split (issue 28): samples at rest (measured |I| <= 10 mA) and under load.
  double rmse_rest_v = 0.0, rmse_load_v = 0.0;
  std::size_t rest_samples = 0, load_samples = 0;
  double soc0 = 0.0, v_rest_v = 0.0;       ///< initial SOC and the rest voltage it came from
  std::size_t rest_step = 0;
  double soh = 1.0;                        ///< plant SOH (last reference discharge before the window / q_fresh)
  std::size_t soh_step = 0;                ///< that reference discharge (0: none, SOH 1, or given)
  bool soh_given = false;                  ///< the SOH was given (validate --soh), not read from the file
  double duration_s = 0.0;
  double charge_in_ah = 0.0, charge_out_ah = 0.0;  ///< measured, over the window
  std::string start_date;
  ValidationTrace trace;
};

/// SOC at which the table's OCV equals v (clamped to 0..1; the table is increasing).
double soc_from_ocv(const OcvTable& t, double v);
/// The voltage a window starts from: the mean of the rest's last (up to) five
/// samples (less noise; the rest is relaxed there). NaN for an empty rest.
double rest_voltage_v(const nasa::Step& rest);

/// Streams the window's steps through the twin.
class TwinValidator {
 public:
  /// `rest` is the step before the window (a rest): its last voltage sets the SOC.
  /// `branch`: the hysteresis branch the cell rests on (+1 after a charge,
  /// -1 after a discharge, 0 unknown); matters only for a cell with hysteresis.
  TwinValidator(const CellParams& cell, double soh, const nasa::Step& rest, const ValidationOptions& opt, int branch = 0);
  /// The next step of the window, current already normalized (charge positive).
  void add(const nasa::Step& s);
  ValidationResult finish();

 private:
  CellParams cell_;
  ValidationOptions opt_;
  ValidationResult r_;
  double sse_ = 0.0, sum_ = 0.0, sse_rest_ = 0.0;
  std::size_t stride_ = 1, seen_ = 0;
  bool have_prev_ = false;
  double t_prev_ = 0.0, i_prev_ = 0.0;
  struct PlantHolder;
  std::shared_ptr<PlantHolder> plant_;
};

}  // namespace krbms
