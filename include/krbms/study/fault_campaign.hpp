// The robustness campaign (issue 8, `krbms faults`; docs/safety.md):
//
//  * closed loop: every controller x every fault class x trials, with and
//    without the safety supervisor, on the main grid's cells and scenarios.
//    Trial k of (cell, scenario) reads the main grid's noise of trial k
//    (trial_seed), and its fault realization is drawn from a seed derived
//    from that noise seed and the fault class, so every method and both
//    supervision modes of a trial see the same noise and the same fault;
//  * open loop ("fuzz"): randomized and fuzzed sensor sequences (NaN, +-Inf,
//    huge values, spikes, stuck values, stale repeats) fed straight to each
//    controller, bare and supervised, in double and float, checking that
//    every step applies a finite current in [0, I_max] and that a
//    non-finite V, I or T gives 0 A in that step and a latched fault.
//
// Results are stored by task index, so they are bit-identical for any
// thread count.
#pragma once
#include <atomic>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "krbms/control/supervisor_config.hpp"
#include "krbms/sim/builtin_cells.hpp"
#include "krbms/sim/supervisor_config.hpp"
#include "krbms/study/grid.hpp"
#include "krbms/sim/sensor_faults.hpp"

namespace krbms {

/// The campaign's fault classes in table order ("none" first).
const std::vector<std::string>& fault_class_names();
/// The fault plan of class `name` for one trial: its channel, onset, duration
/// and magnitude drawn from `seed`; onsets fall in [5 %, 50 %] of the
/// window. Throws UsageError for an unknown class.
FaultPlan fault_class_plan(const std::string& name, std::uint64_t seed, double horizon_s, double dt_s, double i_max_a);
/// The fault seed of a trial: a function of its noise seed and the class only.
std::uint64_t fault_seed_of(std::uint64_t noise_seed, const std::string& fault_class);

struct FaultsConfig {
  std::vector<CellParams> cells;                   ///< default: the four built-in cells
  std::vector<Scenario> scenarios;                 ///< default: S1, S3, S5
  /// The built-in sets the cells and scenarios were taken from (faults.json
  /// names them when they are not the defaults, paper-fit and paper).
  std::string cell_set = kPaperFitCellSet;
  std::string scenario_set = kPaperScenarioSet;
  std::vector<std::string> methods;                ///< default: cccv, mpc, konly, kr, kof, kdo, oracle
  std::vector<std::string> faults;                 ///< default: every class
  std::uint64_t trials = 20;                       ///< per (cell, scenario): 12 x 20 = 240 per (method, fault, mode)
  std::uint64_t base_seed = 0;
  unsigned threads = 0;
  MethodParams<double> params{};
  std::optional<SupervisorOverrides> supervisor;   ///< TOML overrides of the defaults
  /// Open-loop fuzz: sequences per (method, scalar, mode), steps per sequence.
  std::uint64_t fuzz_sequences = 100000;
  int fuzz_steps = 64;
  std::vector<std::string> fuzz_methods;           ///< default: every sensor-driven method
};

/// Defaults (all built-in cells and scenarios, the seven controllers, every
/// class); `quick`: 1 trial per (cell, scenario) and 2000 fuzz sequences.
FaultsConfig default_faults_config(bool quick);
/// Throws UsageError / InputError for an empty or invalid configuration.
void validate(const FaultsConfig& cfg);

/// One closed-loop charge of the campaign.
struct FaultRunRecord {
  std::string cell, scenario, method, fault;
  bool supervised = false;
  std::uint64_t trial = 0, seed = 0, fault_seed = 0;
  FaultPlan plan;                 ///< the fault realization
  std::vector<std::uint32_t> active_steps_each;  ///< steps each fault of the plan was active (SimResult)
  RunRecord run;                  ///< t80, OV, peak temperature, ... as in runs.csv
  SafetyRecord safety;
  bool fault_detected = false;    ///< the supervisor latched
  bool false_trip = false;        ///< latched on a fault-free run ("none"), on a lone spike, or before the onset
  double detect_time_s = -1;      ///< time of the latch (-1: none)
  double detect_delay_s = -1;     ///< latch time - fault onset (-1: no latch or no fault)
};

/// Re-runs one record exactly (`krbms fault-run`): the same request the campaign builds.
SimRequest fault_run_request(const CellParams& cell, const Scenario& sc, const std::string& method,
                             const std::string& fault_class, bool supervised, std::uint64_t trial,
                             std::uint64_t base_seed, const MethodParams<double>& params,
                             const std::optional<SupervisorOverrides>& overrides);
FaultRunRecord fault_run_record(const SimRequest& req, const SimResult& res, const std::string& fault_class);

/// One (method, scalar, mode) group of the open-loop fuzz.
struct FuzzRecord {
  std::string method, scalar;
  bool supervised = false;
  std::uint64_t sequences = 0, steps = 0;
  std::uint64_t nonfinite_current_steps = 0, out_of_range_current_steps = 0;
  std::uint64_t nonfinite_input_steps = 0;          ///< steps with a non-finite V, I, T or SOC
  std::uint64_t nonzero_on_nonfinite_steps = 0;     ///< ... that did not give 0 A in that step
  std::uint64_t not_latched_after_nonfinite = 0;    ///< supervised: steps after one that were not latched at 0 A
};

struct FaultsResult {
  FaultsConfig config;
  std::vector<FaultRunRecord> runs;
  std::vector<FuzzRecord> fuzz;
  double seconds = 0;
};

/// Runs the campaign. `progress(label)` may return an empty callback.
FaultsResult run_faults(const FaultsConfig& cfg, const std::function<Progress(const std::string&)>& progress = {},
                        const std::atomic<bool>* cancel = nullptr);

/// Runs `sequences` fuzz sequences of one group (the unit of work of run_faults).
FuzzRecord fuzz_group(const std::string& method, bool use_float, bool supervised, std::uint64_t sequences, int steps,
                      std::uint64_t seed, const MethodParams<double>& params);

/// One summary row per (fault, method, mode), then per (fault, mode) over all methods ("all").
struct FaultSummaryRow {
  std::string fault, method;
  bool supervised = false;
  std::size_t n = 0;
  double ov_max_mv = 0, ov_p95_mv = 0, ov_mean_mv = 0, peak_temp_max_c = 0, time_above_limit_mean_s = 0,
         time_above_limit_max_s = 0, time_over_temp_max_s = 0, t80_mean_s = 0, detected_frac = 0,
         detect_delay_max_s = -1;
  std::size_t detected = 0, false_trips = 0;
  std::uint64_t nonfinite_current_steps = 0, out_of_range_current_steps = 0;
};
std::vector<FaultSummaryRow> summarize_faults(const FaultsResult& r);

/// The campaign's goals (issue 8), each decided from the data.
struct SafetyGoal {
  std::string id, goal, verdict, evidence;  ///< verdict: "met", "not met", "stated", "not tested"
  std::string data_json;  ///< the numbers behind the verdict, as compact JSON text (faults.json's "data")
};
std::vector<SafetyGoal> evaluate_safety_goals(const FaultsResult& r, const std::vector<FaultSummaryRow>& summary);

/// The names of the supervisor checks set in `bits` (SupervisorStatus::latched_by), "+"-joined.
std::string tripped_names(std::uint32_t bits);

}  // namespace krbms
