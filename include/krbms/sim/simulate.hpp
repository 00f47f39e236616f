// One simulated charge: plant + sensors + one controller, closed loop.
//
// Timing of a step n (t = n dt): the sensors read the plant while the
// previously applied current still flows; the controller decides I(t); the
// plant advances over [t, t + dt] under I(t) (zero-order hold).
// OV is taken on the TRUE terminal voltage (spec §7, OPEN A14) at both ends
// of every interval: inside an interval each term of V is monotonic, so the
// endpoint maximum is the exact peak.
#pragma once
#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "krbms/control/supervisor_config.hpp"
#include "krbms/sim/methods.hpp"
#include "krbms/sim/scenario.hpp"
#include "krbms/sim/sensor_faults.hpp"
#include "krbms/sim/sensors.hpp"

namespace krbms {

struct Protocol;  // sim/protocol.hpp

/// Metrics of one charge (one row of runs.csv).
struct RunRecord {
  std::string cell, scenario, method;
  std::uint64_t trial = 0;
  std::uint64_t seed = 0;
  double t80_s = 0;           ///< time to 80 % true SOC; the horizon when not reached
  bool reached_80 = false;
  double ov_mv = 0;           ///< peak true V above 4.20 V [mV], 0 if never above
  double rmse_mv = 0;         ///< RMS of (V_true - 4.20 V) over the window [mV]
  double throughput_ah = 0;   ///< charge delivered
  double final_soc = 0;
  double peak_temp_c = 0;
  double time_above_s = 0;    ///< time with true V > 4.20 V
  double mean_abs_r_a = 0;    ///< mean |R| over the window
  double max_abs_r_a = 0;
  double end_s = 0;           ///< when the charge ended (its stop rule, A11)
  double peak_to_end_s = 0;   ///< end_s - the time of the true-voltage peak (0: the charge ended on its peak)
  bool ended_rising = false;  ///< the charge ended above V_target with its true voltage still rising (its last step)
  std::uint32_t refits = 0;
  std::uint32_t refit_failures = 0;
  std::uint32_t bad_inputs = 0;
  std::uint32_t steps = 0;
  std::uint32_t invalid_current_steps = 0;  ///< controller output non-finite or outside [0, I_max] (must be 0)
};

/// One row of a trace (--trace out.csv / out.mat): the plant's truth, the
/// readings, the step's output, and what the controller estimated inside
/// (Estimates after its step: NaN where it has no such estimate).
struct TraceRow {
  double time_s, v_true_volt, v_meas_volt, current_a, i_k_a, r_a, ek_v, soc_true, soc_obs, temp_c;
  std::uint32_t flags = 0;  ///< StepFlag bits of the step, with the supervisor's (control/supervisor.hpp)
  double est_soc = 0, est_v_rc1_volt = 0, est_v_rc2_volt = 0, est_r0_ohm = 0, est_r_extra_ohm = 0, est_offset_v = 0,
         est_gate = 0;
};

/// Receives a charge's trace one row at a time, as the charge runs
/// (SimRequest::trace_sink): a file writer streams it to disk
/// (report/records.hpp TraceFileWriter), so a trace of any length costs no
/// memory. row() may throw (a failed write); the charge then stops with it.
class TraceSink {
 public:
  virtual ~TraceSink() = default;
  virtual void row(const TraceRow& r) = 0;
};

enum class Scalar { kDouble, kFloat };

inline constexpr int kTrainingFeatures = 8;
/// One (feature, target) pair of the K-R family, as buffered for ridge.
struct TrainingSample {
  std::array<double, kTrainingFeatures> f;
  double y;
};

/// A poll the charge loop calls now and then: a function and its context
/// (not owned), so that this header needs no <functional>.
struct InterruptPoll {
  bool (*fn)(void* context) = nullptr;
  void* context = nullptr;

  /// Polls `f()`; `f` must outlive every charge run with it.
  template <class F>
  static InterruptPoll of(F& f) noexcept {
    return {[](void* c) { return static_cast<bool>((*static_cast<F*>(c))()); }, &f};
  }
  explicit operator bool() const noexcept { return fn != nullptr; }
  bool operator()() const { return fn(context); }
};

struct SimRequest {
  CellParams cell;
  Scenario scenario;
  std::string method;
  std::uint64_t trial = 0;
  std::uint64_t base_seed = 0;
  /// When set, the sensor-noise seed itself (a `seed` column of runs.csv),
  /// replacing the schedule trial_seed(base_seed, cell, scenario, trial).
  std::optional<std::uint64_t> noise_seed;
  /// When set, and drawn from this charge's noise seed (charge_noise_seed)
  /// for at least charge_steps() readings, the sensor normals are read from
  /// here instead of being drawn again: the same values, so the result is
  /// bit-identical. Otherwise it is ignored. Not owned; read-only, so one
  /// tape may serve charges running in parallel.
  const NoiseTape* noise_tape = nullptr;
  MethodParams<double> params{};
  Scalar scalar = Scalar::kDouble;  ///< controller arithmetic (the plant is always double)
  bool record_trace = false;
  /// When set, a charge that drives the plant out of its physical range
  /// (TheveninPlant::physical: SOC past 250 %, 150 degC, ...) ends at its last
  /// physical state with ended_rising set -- a runaway the record shows --
  /// instead of throwing InputError: how a study records a diverging
  /// controller without stopping (krbms robustness; the EKF at a 10 s control
  /// period). Every other charge is unchanged.
  bool end_at_plant_limit = false;
  /// When set, every reading the loop feeds the controller -- after the
  /// scenario's biases, the noise, the sensor faults -- is appended here, in
  /// double (the controller gets it converted to its scalar): what a firmware
  /// replay must feed (krbms firmware-trace; issue 26 item 1).
  std::vector<Measurement<double>>* readings_sink = nullptr;
  /// With record_trace: the rows go here as they are made (not owned), and
  /// SimResult::trace stays empty (issue 25 item 7: traces stream to disk).
  TraceSink* trace_sink = nullptr;
  /// When set, every (f, y) pair a K-R-family controller buffers is appended
  /// here (offline training data for the cross-cell experiment).
  std::vector<TrainingSample>* sample_sink = nullptr;
  /// When set, this controller (double precision, owned by the caller, e.g. a
  /// Python callable behind the bindings) runs the charge in the same loop
  /// instead of `method`, which then only labels the record; simulate() calls
  /// its reset() first. `scalar` must be kDouble.
  Controller<double>* controller = nullptr;
  /// Sensor faults applied on top of the noise (docs/safety.md); empty: clean
  /// sensors. Their randomness is drawn from `fault_seed` alone.
  FaultPlan faults;
  std::uint64_t fault_seed = 0;
  /// When set, the controller runs inside the safety supervisor with this
  /// configuration (validated; see supervisor.hpp).
  std::optional<SupervisorConfig<double>> supervisor;
  /// When set, asked every 4096 steps; true stops the charge with InputError
  /// "simulate: interrupted" (the Python bindings: a pending KeyboardInterrupt).
  InterruptPoll interrupted;
  /// When set (not owned), the charge is this protocol's one controller step
  /// with `method` in it, and its record is that step's (sim/protocol.hpp,
  /// simulate_protocol_charge): how a grid runs over a protocol.
  const Protocol* protocol = nullptr;
};

/// Safety metrics of one charge (krbms faults), beside its RunRecord.
struct SafetyRecord {
  std::uint32_t nonfinite_current_steps = 0;     ///< applied current (controller or supervisor output) not finite
  std::uint32_t out_of_range_current_steps = 0;  ///< finite but outside [0, I_max]
  std::uint32_t fault_active_steps = 0;          ///< steps with an active sensor fault
  double peak_v_volt = 0;                        ///< true terminal-voltage peak
  double time_above_limit_s = 0;                 ///< true V > V_target + 10 mV (the safety goal)
  double time_over_temp_s = 0;                   ///< true T > the supervisor's charge limit (45 degC default)
  bool supervised = false;
  bool latched = false;                          ///< the supervisor latched a fault
  std::uint32_t latch_step = 0;
  std::uint32_t latched_by = 0;                  ///< supervisor check bits that tripped
  std::uint32_t ever_failed = 0;                 ///< supervisor check bits that failed at least once
  std::uint32_t hold_steps = 0, derated_steps = 0, recommended_steps = 0, inner_invalid = 0;
  double max_abs_model_residual_v = 0;           ///< largest |V - V_model| the supervisor saw
  double max_model_ratio = 0;                    ///< largest |V - V_model| / its tolerance (the model check fails above 1)
};

struct SimResult {
  RunRecord record;
  std::vector<TraceRow> trace;  ///< empty unless requested (and empty with a trace_sink)
  SafetyRecord safety;          ///< filled for every run
  /// Steps each fault of SimRequest::faults was active, in the plan's order
  /// (0: it never fired during the charge); empty without faults.
  std::vector<std::uint32_t> fault_active_steps_each;
};

/// The parameters the controller of `req` runs with: req.params with the
/// sensor model the BMS is configured with (bms_sensor_params: noise_known).
/// simulate() and every replay of a charge (krbms firmware-trace, the C
/// example's params.txt) configure their controller from this one function.
MethodParams<double> controller_params(const SimRequest& req);

/// The sensor-noise seed of a charge: req.noise_seed, or the schedule
/// trial_seed(base_seed, cell, scenario, trial) (the `seed` of its record).
std::uint64_t charge_noise_seed(const SimRequest& req);
/// Number of 1-step readings in a charge of this scenario.
std::uint32_t charge_steps(const Scenario& sc);

/// Validates the request (throws InputError / UsageError) and runs it. The
/// result depends only on the request: same request, bit-identical result.
SimResult simulate(const SimRequest& req);

/// Metric names in CSV order (columns after cell, scenario, method, trial, seed).
const std::vector<std::string>& metric_names();
/// The value of a metric by name (for statistics over records).
double metric_value(const RunRecord& r, const std::string& name);

}  // namespace krbms
