// Running a protocol (sim/protocol.hpp; docs/protocols.md): one plant, one
// sensor-noise stream, the steps in order. A controller step is simulate()'s
// own closed loop started from the protocol's state (charge_segment.hpp).
//
// Timing, as simulate(): at each reading (time t) the sensors read the
// plant under the current applied before t; the step decides I(t); the
// plant advances over [t, t + dt] under I(t). A step applies its current for
// at least one interval; its conditions are checked on every reading after
// its first (the first reads the previous step's current).
#include <algorithm>
#include <cmath>
#include <memory>

#include "charge_segment.hpp"
#include "krbms/base/rng.hpp"
#include "krbms/sim/error.hpp"
#include "krbms/sim/limits.hpp"
#include "krbms/sim/methods.hpp"
#include "krbms/sim/protocol.hpp"
#include "krbms/sim/text.hpp"
#include "krbms/sim/validate.hpp"

namespace krbms {

namespace {

constexpr double kDayS = 24.0 * 3600.0;

/// Intervals of a duration: ceil(d / dt), at least one.
std::uint64_t intervals_of(double duration_s, double dt_s) {
  const double n = std::ceil(duration_s / dt_s - 1e-9);
  return n < 1.0 ? 1 : n > 1e15 ? static_cast<std::uint64_t>(1e15) : static_cast<std::uint64_t>(n);
}

/// The longest a step may run [intervals]: its time conditions, or PyBaMM's
/// default duration (base_step.py default_duration: one day; CRate: 2 h / C;
/// a drive cycle: its length); a controller step, the scenario's horizon.
std::uint64_t max_intervals(const ProtocolStep& s, const Scenario& sc, bool* by_time) {
  std::uint64_t n = 0;
  for (const Until& u : s.until)
    if (u.what == Quantity::kTime) n = n ? std::min(n, intervals_of(u.value, sc.dt_s)) : intervals_of(u.value, sc.dt_s);
  *by_time = n != 0;
  if (n) return n;
  if (s.kind == StepKind::kController) return charge_steps(sc);
  if (s.kind == StepKind::kDrive) return intervals_of(s.drive->time_s.back(), sc.dt_s);
  if (s.set == SetPoint::kCRate) return intervals_of(2.0 * 3600.0 / s.value, sc.dt_s);
  return intervals_of(kDayS, sc.dt_s);
}

/// The measured conditions of a step (not its time conditions).
class Conditions {
 public:
  Conditions(const ProtocolStep& s, double one_c_a, bool skip_soc) : s_(s), one_c_(one_c_a), skip_soc_(skip_soc) {
    cmp_.resize(s.until.size());
    for (std::size_t k = 0; k < s.until.size(); ++k) cmp_[k] = s.until[k].cmp;
  }
  double quantity(const Until& u, const Measurement<double>& m) const {
    switch (u.what) {
      case Quantity::kVoltage: return m.v_volt;
      case Quantity::kCurrent: return std::fabs(m.i_amp);
      case Quantity::kCRate: return std::fabs(m.i_amp) / one_c_;
      case Quantity::kSoc: return m.soc;
      case Quantity::kTemperature: return m.temp_c;
      case Quantity::kTime: return 0.0;
    }
    return 0.0;
  }
  /// The step's first reading: a crossing condition waits for the other side.
  void start(const Measurement<double>& m) {
    for (std::size_t k = 0; k < cmp_.size(); ++k)
      if (cmp_[k] == Compare::kCrossing)
        cmp_[k] = quantity(s_.until[k], m) >= s_.until[k].value ? Compare::kAtMost : Compare::kAtLeast;
  }
  /// The first condition (in written order) the reading meets, or -1.
  int met(const Measurement<double>& m) const {
    for (std::size_t k = 0; k < cmp_.size(); ++k) {
      const Until& u = s_.until[k];
      if (u.what == Quantity::kTime || (skip_soc_ && u.what == Quantity::kSoc)) continue;
      const double q = quantity(u, m), v = u.value;
      const bool hit = cmp_[k] == Compare::kAtLeast        ? q >= v
                       : cmp_[k] == Compare::kAtMost       ? q <= v
                       : cmp_[k] == Compare::kMagnitudeAbove ? q > v
                                                             : q < v;  // kMagnitudeBelow
      if (hit) return static_cast<int>(k);
    }
    return -1;
  }

 private:
  const ProtocolStep& s_;
  double one_c_;
  bool skip_soc_;
  std::vector<Compare> cmp_;
};

}  // namespace

/// The plant is not simulated past empty or full: a current that took the
/// true SOC beyond [0, 1] (or further beyond) ends its step.
bool past_limit(double soc, double current_a) {
  return (soc < 0.0 && current_a < 0.0) || (soc > 1.0 && current_a > 0.0) || !std::isfinite(soc);
}

namespace {

std::string reason_of(const Until& u) { return u.text.rfind("for ", 0) == 0 ? u.text : "until " + u.text; }

/// The time condition that bounds the step (the shortest), as written.
std::string time_reason(const ProtocolStep& s, double dt) {
  std::string best;
  std::uint64_t n = 0;
  for (const Until& u : s.until)
    if (u.what == Quantity::kTime && (best.empty() || intervals_of(u.value, dt) < n)) {
      n = intervals_of(u.value, dt);
      best = reason_of(u);
    }
  return best;
}

/// A drive cycle's current at time t from the step's start: linear between
/// its samples, repeated after its end with PyBaMM's period (base_step.py:
/// the last time plus the first sample step), linear across the seam.
double drive_current(const DriveCycle& d, double t) {
  const std::vector<double>& ts = d.time_s;
  const std::vector<double>& is = d.current_a;
  const double period = ts.back() + (ts[1] - ts[0]);
  double u = t >= period ? std::fmod(t, period) : t;
  if (u > ts.back()) return is.back() + (u - ts.back()) / (period - ts.back()) * (is.front() - is.back());
  const auto it = std::upper_bound(ts.begin(), ts.end(), u);
  const std::size_t hi = std::min<std::size_t>(static_cast<std::size_t>(it - ts.begin()), ts.size() - 1);
  const std::size_t lo = hi - 1;
  if (u <= ts[lo]) return is[lo];
  return is[lo] + (u - ts[lo]) / (ts[hi] - ts[lo]) * (is[hi] - is[lo]);
}

/// The current that puts the true terminal voltage at `target` at the end of
/// the interval (an ideal potentiostat, as PyBaMM's voltage step: the plant's
/// own model inverted by secant iterations on an exact copy of its step),
/// within [-limit, limit].
double hold_current(const TheveninPlant& plant, const PlantState& x, double i_prev, double target, double dt,
                    double a_th, double limit) {
  const Resistances r = plant.resistances(x);
  const RcDecays decays = plant.rc_decays(r, dt);
  auto f = [&](double i) {
    PlantState y = x;
    plant.step(y, i, dt, r, a_th, decays);
    return plant.terminal_voltage(y, i) - target;
  };
  double i0 = std::clamp(i_prev, -limit, limit), f0 = f(i0);
  double i1 = std::clamp(i0 - f0 / r.r0_ohm, -limit, limit);
  for (int k = 0; k < 40; ++k) {
    const double f1 = f(i1);
    if (std::fabs(f1) < 1e-10 || f1 == f0 || i1 == i0) break;
    const double i2 = std::clamp(i1 - f1 * (i1 - i0) / (f1 - f0), -limit, limit);
    i0 = i1;
    f0 = f1;
    i1 = i2;
  }
  return i1;
}

const char* segment_reason(ChargeSegment::End e) {
  switch (e) {
    case ChargeSegment::End::kStopRule: return "stop rule";
    case ChargeSegment::End::kHorizon: return "horizon";
    case ChargeSegment::End::kSocLimit: return "soc limit";
    case ChargeSegment::End::kMaxSteps:
    case ChargeSegment::End::kUntil: break;
  }
  return "";
}

}  // namespace

namespace {
/// The in-memory trace of run_protocol(..., bool).
class VectorTraceSink final : public ProtocolTraceSink {
 public:
  explicit VectorTraceSink(std::vector<ProtocolTraceRow>& rows) : rows_(rows) {}
  void row(const ProtocolTraceRow& r) override { rows_.push_back(r); }

 private:
  std::vector<ProtocolTraceRow>& rows_;
};
}  // namespace

ProtocolResult run_protocol(const SimRequest& base, const Protocol& protocol, bool record_trace) {
  std::vector<ProtocolTraceRow> rows;
  VectorTraceSink sink(rows);
  ProtocolResult r = run_protocol(base, protocol, record_trace ? &sink : nullptr);
  r.trace = std::move(rows);
  return r;
}

ProtocolResult run_protocol(const SimRequest& base, const Protocol& protocol, ProtocolTraceSink* trace) {
  const Scenario& sc = base.scenario;
  validate(sc, "scenario " + clip_input(sc.id));
  validate_pair(base.cell, sc, "scenario " + clip_input(sc.id));
  if (!base.faults.faults.empty()) throw UsageError("a protocol runs without sensor faults");
  if (base.controller) throw UsageError("a protocol runs the registry's methods, not an external controller");
  if (protocol.steps.empty()) throw InputError("protocol: no step");
  for (const ProtocolStep& s : protocol.steps)
    if (s.repeat > protocol.repeats.size() || (s.repeat != 0) != (s.cycle != 0))
      throw UsageError(s.where + ": the step's repeat block " + std::to_string(s.repeat) + " / cycle " +
                       std::to_string(s.cycle) + " is not one of the protocol's " +
                       std::to_string(protocol.repeats.size()) + " repeat blocks");
  // The scenario the steps run in: a Repeat with ageing lowers its SOH after each cycle.
  Scenario now = sc;
  {
    // A loss per cycle is known before the run: the SOH the last cycle leaves must be one the cell can run.
    Scenario last = sc;
    for (const RepeatBlock& b : protocol.repeats) last.soh -= b.times * b.soh_loss_per_cycle;
    if (last.soh != sc.soh) {
      try {
        validate(last, "scenario " + clip_input(sc.id));
        validate_pair(base.cell, last, "scenario " + clip_input(sc.id));
      } catch (const InputError& e) {
        throw InputError(std::string("protocol: its Repeat ageing takes SOH from ") + format_value(sc.soh) + " to " +
                         format_value(last.soh) + ", which this cell cannot run: " + e.what());
      }
    }
  }
  TheveninPlant plant(base.cell, plant_conditions(now));
  const double dt = sc.dt_s;
  double a_th = plant.thermal_decay(dt);
  double one_c = one_c_a(base.cell, now), hold_limit = ceiling_current_a(base.cell, now);
  const SensorNoise noise = sensor_noise(sc);
  // issue 25: every current a step asks of the cell within kMaxCurrentCRate
  // (before, "Charge at 1e6 A for 10 s" ended at SOC 134 and 8e7 degC).
  double i_limit = limits::kMaxCurrentCRate * one_c;
  auto current_error = [&](const ProtocolStep& s, double i, const std::string& what) {
    return InputError(s.where + " \"" + clip_input(s.text) + "\": " + what + " |I| = " + format_value(std::fabs(i)) +
                      " A is more than " + format_value(limits::kMaxCurrentCRate) + " C of cell " +
                      clip_input(base.cell.name) + " (" + format_value(i_limit) + " A, 1 C = " + format_value(one_c) +
                      " A; no Li-ion cell takes more: include/krbms/sim/limits.hpp)");
  };
  for (const ProtocolStep& s : protocol.steps) {
    if ((s.kind == StepKind::kCharge || s.kind == StepKind::kDischarge) && s.set != SetPoint::kPower) {
      const double i = step_current_a(s, base.cell, sc);
      if (!(std::fabs(i) <= i_limit)) throw current_error(s, i, "the current");
    } else if (s.kind == StepKind::kDrive) {
      for (std::size_t k = 0; k < s.drive->current_a.size(); ++k)
        if (!(std::fabs(s.drive->current_a[k]) <= i_limit))
          throw current_error(s, s.drive->current_a[k],
                              "drive cycle " + clip_input(s.drive->path) + " at t = " +
                                     format_value(s.drive->time_s[k]) + " s:");
    }
  }
  {
    std::uint64_t total = 0;
    for (const ProtocolStep& s : protocol.steps) {
      bool by_time = false;
      total += max_intervals(s, sc, &by_time);
      if (total > limits::kMaxStepsPerCharge)
        throw InputError(s.where + " \"" + clip_input(s.text) + "\": the protocol would run more than " +
                         std::to_string(limits::kMaxStepsPerCharge) + " intervals of " + format_value(dt) + " s");
    }
  }
  ProtocolResult out;
  out.seed = charge_noise_seed(base);
  Rng rng(out.seed);
  ProtocolNoise pn(rng);
  PlantState x = plant.initial_state(sc.soc0);
  double i_prev = 0.0;
  std::uint64_t since_poll = 0;
  auto truth_of = [&](double i_before) {
    const Resistances r = plant.resistances(x);
    return TrueReading{x.time_s, plant.terminal_voltage(x, i_before, r), i_before, x.temp_k - phys::kCelsiusToKelvin,
                       x.soc};
  };
  // |I| throughput of the repeat cycle under way [Ah], and the ageing at its end.
  double cycle_ah = 0.0;
  auto end_cycle = [&](const ProtocolStep& last) {
    const RepeatBlock& b = protocol.repeats[last.repeat - 1];
    const double loss = b.soh_loss_per_cycle + b.soh_loss_per_ah * cycle_ah;
    cycle_ah = 0.0;
    if (!(loss > 0.0)) return;
    now.soh -= loss;
    try {
      validate(now, "scenario " + clip_input(sc.id));
      validate_pair(base.cell, now, "scenario " + clip_input(sc.id));
    } catch (const InputError& e) {
      throw InputError(b.where + " \"" + clip_input(b.header) + "\": after cycle " + std::to_string(last.cycle) +
                       " the SOH is " + format_value(now.soh) + ", which this cell cannot run: " + e.what());
    }
    // The aged cell: capacity and resistances at the new SOH; SOC (a fraction of
    // the capacity), polarization, temperature and time carry over.
    plant = TheveninPlant(base.cell, plant_conditions(now));
    a_th = plant.thermal_decay(dt);
    one_c = one_c_a(base.cell, now);
    hold_limit = ceiling_current_a(base.cell, now);
    i_limit = limits::kMaxCurrentCRate * one_c;
  };
  for (std::size_t k = 0; k < protocol.steps.size(); ++k) {
    const ProtocolStep& s = protocol.steps[k];
    if (k > 0 && protocol.steps[k - 1].repeat != 0 &&
        (s.repeat != protocol.steps[k - 1].repeat || s.cycle != protocol.steps[k - 1].cycle))
      end_cycle(protocol.steps[k - 1]);
    StepSummary sum;
    sum.index = static_cast<std::uint32_t>(k);
    sum.text = s.text;
    sum.kind = s.kind;
    sum.start_s = x.time_s;
    sum.cycle = s.cycle;
    sum.soh = now.soh;
    bool by_time = false;
    const std::uint64_t n_max = max_intervals(s, sc, &by_time);
    if (s.kind == StepKind::kController) {
      SimRequest req = base;
      req.scenario = now;
      req.method = s.method;
      req.record_trace = false;
      req.trace_sink = nullptr;
      req.noise_tape = nullptr;
      req.protocol = nullptr;
      ChargeSegment seg;
      seg.x = x;
      seg.i_prev = i_prev;
      seg.noise = &pn;
      // "until X % SOC" is the stop rule's SOC (A11: on the true SOC) when the rule reads one.
      const bool soc_rule = sc.stop == StopRule::kSoc || sc.stop == StopRule::kSocHard;
      seg.stop_soc = sc.stop_soc;
      int soc_conditions = 0;
      for (const Until& u : s.until)
        if (u.what == Quantity::kSoc && soc_rule) {
          seg.stop_soc = u.value;
          if (++soc_conditions > 1) throw InputError(s.where + " \"" + clip_input(s.text) + "\": more than one SOC condition");
        }
      seg.max_steps = static_cast<std::uint32_t>(std::min<std::uint64_t>(n_max, charge_steps(sc)));
      auto conds = std::make_shared<Conditions>(s, one_c, soc_rule);
      seg.until = [conds](const Measurement<double>& m) { return conds->met(m); };
      seg.trace = trace;
      seg.step_index = sum.index;
      const SimResult r = simulate_segment(req, seg);
      sum.record = static_cast<int>(out.records.size());
      out.records.push_back(r.record);
      sum.intervals = r.record.steps;
      sum.charge_ah = r.record.throughput_ah;
      sum.energy_wh = seg.energy_wh;
      cycle_ah += r.record.throughput_ah;  // a controller only charges
      sum.end_reason = seg.end == ChargeSegment::End::kUntil      ? reason_of(s.until[static_cast<std::size_t>(seg.until_met)])
                       : seg.end == ChargeSegment::End::kMaxSteps ? time_reason(s, dt)
                                                                  : segment_reason(seg.end);
      x = seg.x;
      i_prev = seg.i_prev;
    } else {
      Conditions conds(s, one_c, false);
      const double fixed = s.kind == StepKind::kCharge || s.kind == StepKind::kDischarge
                               ? (s.set == SetPoint::kPower ? 0.0 : step_current_a(s, base.cell, now))
                               : 0.0;
      if (!(std::fabs(fixed) <= i_limit)) throw current_error(s, fixed, "on the aged cell (SOH " + format_value(now.soh) + "), the current");
      const double power_sign = s.kind == StepKind::kDischarge ? -1.0 : 1.0;
      for (std::uint64_t n = 0;; ++n) {
        if (base.interrupted && (++since_poll & 4095u) == 0 && base.interrupted())
          throw InputError("protocol: interrupted in " + s.where);
        const TrueReading truth = truth_of(i_prev);
        const Measurement<double> md = read_sensors(truth, noise, pn.next(), now);
        if (n == 0) conds.start(md);
        if (n > 0) {
          const int hit = conds.met(md);
          if (hit >= 0) {
            sum.end_reason = reason_of(s.until[static_cast<std::size_t>(hit)]);
            pn.give_back();
            break;
          }
        }
        if (n >= n_max) {
          sum.end_reason = by_time ? time_reason(s, dt) : "default duration";
          pn.give_back();
          break;
        }
        double i = 0.0;
        switch (s.kind) {
          case StepKind::kCharge:
          case StepKind::kDischarge:
            if (s.set == SetPoint::kPower) {
              if (!(md.v_volt > 0.0))
                throw InputError(s.where + " \"" + clip_input(s.text) + "\": the measured voltage " + format_value(md.v_volt) +
                                 " V is not positive: no current gives the power");
              i = power_sign * s.value / md.v_volt;  // I = P / V on the reading (a cycler's power mode)
              if (!(std::fabs(i) <= i_limit))
                throw current_error(s, i, "at t = " + format_value(x.time_s) + " s, V = " + format_value(md.v_volt) +
                                              " V, the power needs");
            } else {
              i = fixed;
            }
            break;
          case StepKind::kHold: i = hold_current(plant, x, i_prev, s.value, dt, a_th, hold_limit); break;
          case StepKind::kDrive: i = drive_current(*s.drive, static_cast<double>(n) * dt); break;
          case StepKind::kRest:
          case StepKind::kController: break;
        }
        const Resistances r = plant.resistances(x);
        const double v_start = plant.terminal_voltage(x, i, r);
        const double soc_before = x.soc;
        plant.step(x, i, dt, r, a_th);
        if (!TheveninPlant::physical(x))  // issue 25
          TheveninPlant::fail_unphysical(x, s.where + " \"" + clip_input(s.text) + "\" (cell " +
                                                clip_input(base.cell.name) + ", scenario " + clip_input(sc.id) + ")");
        const double v_end = plant.terminal_voltage(x, i);
        if (trace)
          trace->row({sum.index, truth.time_s, i, truth.v_volt, md.v_volt, md.i_amp, soc_before, md.soc, truth.temp_c});
        sum.charge_ah += i * dt / phys::kSecondsPerHour;
        cycle_ah += std::fabs(i) * dt / phys::kSecondsPerHour;
        sum.energy_wh += i * 0.5 * (v_start + v_end) * dt / phys::kSecondsPerHour;
        ++sum.intervals;
        i_prev = i;
        if (past_limit(x.soc, i)) {
          sum.end_reason = "soc limit";
          break;
        }
      }
    }
    // The reading that ended the step: the next step's first (given back).
    const TrueReading truth = truth_of(i_prev);
    const Measurement<double> md = read_sensors(truth, noise, pn.next(), now);
    pn.give_back();
    sum.duration_s = x.time_s - sum.start_s;
    sum.end_v_true_volt = truth.v_volt;
    sum.end_v_meas_volt = md.v_volt;
    sum.end_i_meas_a = md.i_amp;
    sum.end_soc_true = truth.soc;
    sum.end_soc_meas = md.soc;
    sum.end_temp_c = truth.temp_c;
    out.steps.push_back(std::move(sum));
  }
  if (protocol.steps.back().repeat != 0) end_cycle(protocol.steps.back());
  out.final_state = x;
  out.final_soh = now.soh;
  return out;
}

SimResult simulate_protocol_charge(const SimRequest& req) {
  const std::vector<std::size_t> idx = req.protocol->controller_steps();
  if (idx.size() != 1)
    throw UsageError("a grid over a protocol needs exactly one 'Charge with <method>' step (the grid's methods run "
                     "in it and its record is the grid's); this protocol has " + std::to_string(idx.size()));
  Protocol p = *req.protocol;
  p.steps[idx[0]].method = method_info(req.method).name;
  SimRequest base = req;
  base.protocol = nullptr;
  ProtocolResult r = run_protocol(base, p, false);
  SimResult out;
  out.record = std::move(r.records.front());
  out.record.method = req.method;  // as the grid names it
  return out;
}

}  // namespace krbms
