// Charge protocols (issue 18 item 3): a list of steps -- charge / discharge
// at a C-rate, a current or a power; hold at a voltage; rest; a drive cycle
// from a CSV file; a controller's charge -- each with "until" conditions,
// written in PyBaMM's Experiment phrasing ("Charge at 1C until 4.2 V",
// "Hold at 4.2 V until C/20", "Rest for 10 minutes"; PyBaMM
// src/pybamm/experiment/step/steps.py, base_step.py, step_termination.py).
// The grammar, the semantics and the sign convention: docs/protocols.md.
//
// Sign convention: krbms's, CHARGE CURRENT POSITIVE (as the plant,
// sim/plant.hpp). PyBaMM's is the opposite (discharge positive); it is
// offered for drive-cycle import and trace export (SignConvention).
#pragma once
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "krbms/sim/plant.hpp"
#include "krbms/sim/simulate.hpp"

namespace krbms {

enum class SignConvention {
  kKrbms,   ///< charge current positive (krbms, the plant)
  kPybamm,  ///< discharge current positive (PyBaMM's "Current [A]")
};
/// "krbms" or "pybamm"; throws InputError naming `where` otherwise.
SignConvention parse_sign_convention(const std::string& text, const std::string& where = "--sign");
const char* to_string(SignConvention s);

enum class StepKind {
  kCharge,      ///< "Charge at <x> C|A|mA|W|mW"
  kDischarge,   ///< "Discharge at <x> C|A|mA|W|mW"
  kHold,        ///< "Hold at <x> V|mV": the terminal voltage held at the target
  kRest,        ///< "Rest": zero current
  kDrive,       ///< "Run <file.csv>": the current of a drive cycle (time_s,current_a)
  kController,  ///< "Charge with <method>": a krbms controller's charge, as simulate() runs it
};
const char* to_string(StepKind k);

/// What a charge / discharge step's value is.
enum class SetPoint { kNone, kCRate, kCurrent, kPower };

/// The quantity of an "until" condition.
enum class Quantity { kVoltage, kCurrent, kCRate, kSoc, kTemperature, kTime };

/// How a condition compares: at or above, at or below, |I| below (PyBaMM's
/// current and C-rate cut-offs), or crossing the value from the side the
/// quantity starts the step on (voltage, SOC and temperature of a rest,
/// hold or drive step without an operator: krbms's reading; PyBaMM has no
/// voltage cut-off on such steps).
enum class Compare { kAtLeast, kAtMost, kMagnitudeBelow, kMagnitudeAbove, kCrossing };

struct Until {
  Quantity what = Quantity::kTime;
  Compare cmp = Compare::kAtLeast;
  /// SI: V, A, C-rate (multiple of 1 C), SOC fraction (0.8 for "80 % SOC"),
  /// degC, s.
  double value = 0.0;
  std::string text;  ///< as written, e.g. "4.2 V" (an end reason quotes it)
};

/// A drive cycle: current against time, krbms sign (charge positive) once loaded.
struct DriveCycle {
  std::string path;
  std::vector<double> time_s, current_a;
};

struct ProtocolStep {
  StepKind kind = StepKind::kRest;
  SetPoint set = SetPoint::kNone;
  /// Charge / discharge: the magnitude (C-rate, A or W; the sign comes from
  /// the kind). Hold: the voltage [V].
  double value = 0.0;
  std::string method;                   ///< kController: the registry's method name
  std::shared_ptr<const DriveCycle> drive;  ///< kDrive
  std::vector<Until> until;             ///< any one met ends the step; "for" is a kTime condition
  std::string text;                     ///< the step as written
  std::string where;                    ///< e.g. "--protocol step 2", "p.txt:4"
  /// Inside a "Repeat N times: ...; End repeat" block: the block (1-based
  /// index into Protocol::repeats) and the cycle (1..N); 0 outside any.
  std::uint32_t repeat = 0, cycle = 0;
};

/// "Repeat <N> times [with ageing <x> % SOH per cycle | per Ah]: <steps>; End
/// repeat": the block's steps run N times in order (Protocol::steps holds
/// them N times, cycle 1..N). With ageing, the cell's SOH drops by x % (SOH
/// points) after each cycle, or by x % per Ah the cycle moved through the cell
/// (the integral of |I|); the plant is rebuilt at the new SOH (capacity
/// Q_fresh SOH, resistances grown as A2) with its SOC, polarization and
/// temperature carried over, and every later step runs on the aged cell
/// (docs/protocols.md "Repeat").
struct RepeatBlock {
  std::uint32_t times = 1;
  double soh_loss_per_cycle = 0.0;  ///< SOH fraction lost after each cycle (0.005 for "0.5 % SOH per cycle")
  double soh_loss_per_ah = 0.0;     ///< SOH fraction lost per Ah of |I| throughput in the cycle
  std::string header;               ///< as written before the ':', e.g. "Repeat 10 times"
  std::string where;
};

struct Protocol {
  std::vector<ProtocolStep> steps;
  std::vector<RepeatBlock> repeats;
  /// The controller steps' indices into `steps`.
  std::vector<std::size_t> controller_steps() const;
  /// The steps as written, joined with "; " (a repeat block once, as
  /// "<header>: <its steps>; End repeat"): parse_protocol(text()) gives this protocol.
  std::string text() const;
};

struct ProtocolParseOptions {
  /// The sign of the current column of drive-cycle CSV files.
  SignConvention drive_sign = SignConvention::kKrbms;
  /// Relative drive-cycle paths are taken from here ("": the working directory).
  std::string base_dir;
  /// Steps named "<source>:<line>" (a file) instead of "<source> step <n>".
  bool name_by_line = false;
};

/// One step. Throws InputError "<where> \"<text>\": <problem>" quoting the
/// word that failed (e.g. "unknown instruction 'Chrage' (did you mean
/// 'Charge'?)").
ProtocolStep parse_step(const std::string& text, const std::string& where, const ProtocolParseOptions& opt = {});
/// Steps separated by ';' or new lines; '#' starts a comment to the end of
/// its line; blank steps are skipped. A drive cycle named by several steps
/// is read once and shared; the rows of all of them together are at most
/// limits::kMaxDriveCycleRows. Steps are named "<source> step N"
/// ("--protocol step 2"), or "<source>:<line>" with opt.name_by_line (a file).
/// Throws InputError for no step at all.
Protocol parse_protocol(const std::string& text, const std::string& source = "--protocol",
                        const ProtocolParseOptions& opt = {});
/// The same for a file (one step a line); drive-cycle paths relative to its directory.
Protocol load_protocol_file(const std::string& path, SignConvention drive_sign = SignConvention::kKrbms);
/// A drive-cycle CSV (time_s,current_a; an optional header line; times from
/// 0, strictly increasing); the current converted to krbms's sign. Read in
/// 64 KiB pieces, twice (the rows counted, then parsed into columns reserved
/// exactly): memory is 16 bytes a row, whatever the file's size. Limits
/// (sim/limits.hpp): kMaxDriveCycleBytes a file, kMaxDriveCycleRows rows.
DriveCycle load_drive_cycle(const std::string& path, SignConvention sign = SignConvention::kKrbms);
/// The same from the file's text (`name` in messages): the fuzz target's entry.
DriveCycle parse_drive_cycle(std::string_view text, const std::string& name, SignConvention sign = SignConvention::kKrbms);

/// The current [A] of a charge / discharge step at a C-rate or current
/// (krbms sign: charge positive); 1 C is one_c_a(cell, scenario).
double step_current_a(const ProtocolStep& s, const CellParams& cell, const Scenario& sc);

/// One row of a protocol trace: the reading at the start of an interval and
/// the current applied over it (zero-order hold, as simulate()).
struct ProtocolTraceRow {
  std::uint32_t step;  ///< index into Protocol::steps
  double time_s, current_a, v_true_volt, v_meas_volt, i_meas_a, soc_true, soc_meas, temp_c;
};

/// Receives a protocol's trace one row at a time, as it runs (a file writer:
/// report/protocol_records.hpp ProtocolTraceFileWriter). row() may throw.
class ProtocolTraceSink {
 public:
  virtual ~ProtocolTraceSink() = default;
  virtual void row(const ProtocolTraceRow& r) = 0;
};

/// What one step did.
struct StepSummary {
  std::uint32_t index = 0;
  std::string text;
  StepKind kind = StepKind::kRest;
  double start_s = 0, duration_s = 0;
  std::uint32_t intervals = 0;  ///< control intervals (dt) run
  double charge_ah = 0;         ///< integral of the applied current (krbms sign: charged positive)
  double energy_wh = 0;         ///< integral of I x V_true (charged positive)
  /// The reading that ended the step (the next step's first reading).
  double end_v_true_volt = 0, end_v_meas_volt = 0, end_i_meas_a = 0, end_soc_true = 0, end_soc_meas = 0,
         end_temp_c = 0;
  /// Why it ended: "until <condition as written>", "for <duration as
  /// written>", "stop rule" (a controller's own, A11), "horizon" (a
  /// controller step's scenario horizon), "default duration" (PyBaMM's: 2 h
  /// / C-rate for a C-rate step, 24 h otherwise; a drive cycle's length),
  /// "soc limit" (its current took the true SOC out of [0, 1]).
  std::string end_reason;
  int record = -1;  ///< kController: index into ProtocolResult::records
  std::uint32_t cycle = 0;  ///< its repeat cycle (ProtocolStep::cycle; 0 outside a repeat)
  double soh = 1.0;         ///< the cell's SOH while the step ran (lower after ageing cycles)
};

struct ProtocolResult {
  std::vector<StepSummary> steps;
  std::vector<ProtocolTraceRow> trace;  ///< empty unless requested
  std::vector<RunRecord> records;       ///< one per controller step, in order (times from the step's start)
  std::uint64_t seed = 0;               ///< the sensor-noise seed (charge_noise_seed of the request)
  PlantState final_state;
  double final_soh = 1.0;               ///< the SOH after the last step (the scenario's unless a Repeat aged the cell)
};

/// Runs `protocol` on the plant of `base` (cell, scenario: soc0, ambient,
/// SOH, drift, dt, noise; seeds, method parameters, scalar type; its method
/// and controller are unused). The sensors are simulate()'s, on one noise
/// stream for the whole protocol. Until conditions are evaluated on the
/// measured readings (docs/protocols.md). Same request, bit-identical result.
ProtocolResult run_protocol(const SimRequest& base, const Protocol& protocol, bool record_trace = false);
/// The same with its trace handed to `trace` row by row (none: no trace);
/// ProtocolResult::trace stays empty, so a trace of any length costs no memory.
ProtocolResult run_protocol(const SimRequest& base, const Protocol& protocol, ProtocolTraceSink* trace);

/// The grid's charge over a protocol: `req.protocol`'s one controller step
/// runs `req.method`; the result is that step's record (and simulate()'s
/// trace of it when asked). Called by simulate() when req.protocol is set.
SimResult simulate_protocol_charge(const SimRequest& req);

}  // namespace krbms
