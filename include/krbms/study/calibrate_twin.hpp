// The digital twin run through the NASA RW protocol (spec §6), producing
// RW-layout steps with known parameters: reference charge (CC to 4.2 V, then
// CV), rest, reference discharge (CC to 3.2 V), rest, then random-walk steps;
// the cell ages between reference cycles (capacity fades, resistance grows
// through the twin's SOH dependence). Used to test and benchmark
// `krbms calibrate` (the real RW files cannot be downloaded here).
#pragma once
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "krbms/study/rw_data.hpp"
#include "krbms/sim/cell.hpp"

namespace krbms {

/// RW9 of the built-in set with an OCV knee at the bottom (OCV 3.455 V at
/// SOC 0.003, 3.30 V at 0.001, 2.80 V at 0): the protocol window (4.2 V CV to
/// 10 mA, then 3.2 V at 2 A) spans SOC 0.002-0.999, so a reference discharge
/// measures the twin's q_fresh_ah x SOH to within 0.3 % and recovery can be
/// checked against the known parameters.
CellParams twin_test_cell();

struct TwinProtocol {
  CellParams cell = twin_test_cell();        ///< the truth
  std::vector<double> cycle_soh = {1.0, 0.995, 0.99, 0.95, 0.90, 0.85};  ///< SOH at each reference cycle
  double t_amb_c = 25.0;
  double soc0 = 0.5;                         ///< state of charge at the start
  double dt_s = 1.0;                         ///< sampling period (every step)
  double ref_current_a = 2.0;                ///< reference charge and discharge current
  double v_max_v = 4.2, v_min_v = 3.2;       ///< protocol limits
  double cv_cutoff_a = 0.01;                 ///< reference charge ends when the CV current falls below
  double rest_post_charge_s = 1200.0;
  double rest_post_discharge_s = 1800.0;
  std::size_t random_walk_steps = 12;        ///< random-walk steps after each reference cycle
  double rw_step_s = 300.0;                  ///< duration of one random-walk step (RW9: 5 min)
  double rw_current_min_a = 0.5, rw_current_max_a = 4.5;
  double rw_rest_probability = 0.2;
  bool discharge_positive = true;            ///< sign convention of the written current
  bool temperature_nan = false;              ///< RW3: temperature channel NaN throughout
  std::size_t empty_step_every = 0;          ///< insert an empty step after every k-th step (0: none)
  double sigma_v_v = 0.0, sigma_i_a = 0.0, sigma_t_c = 0.0;  ///< measurement noise
  std::uint64_t seed = 1;
  /// Issue 16: after the first reference cycle, a CC-CV charge, then a
  /// pulsed-load test as in RW26 ('pulsed load (rest)' / 'pulsed load
  /// (discharge)' pairs down to v_min, then 'rest post pulsed load').
  bool pulsed_load_test = false;
  double pulse_current_a = 1.0, pulse_s = 600.0, pulse_rest_s = 1200.0, rest_post_pulsed_load_s = 7200.0;
};

/// What the twin knows about each reference discharge.
struct TwinReference {
  std::size_t step = 0;           ///< 1-based step number of the reference discharge
  double soh = 1.0;               ///< the cycle's SOH
  double capacity_ah = 0.0;       ///< charge delivered over its recorded samples (exact ZOH)
  double r0_ohm = 0.0, r1_ohm = 0.0, r2_ohm = 0.0;  ///< true resistances at its onset
  double temp_c = 0.0;            ///< true temperature at its onset
  double soc_start = 0.0, soc_end = 0.0;
};

struct TwinTruth {
  std::vector<TwinReference> references;
  std::size_t steps = 0;
  std::size_t largest_step_samples = 0;
};

/// Runs the protocol; `sink` receives every step (current in the file's
/// convention, see `discharge_positive`). Step numbers start at 1.
TwinTruth generate_twin_steps(const TwinProtocol& p, const std::function<void(const nasa::Step&)>& sink);

/// A protocol of about `steps` steps and the size of a real RW file (for the
/// benchmark): 1-minute random-walk steps at 1 Hz, a reference cycle every
/// ~1250 of them, SOH fading linearly from 1.0 to 0.6.
TwinProtocol realistic_protocol(std::size_t steps);

}  // namespace krbms
