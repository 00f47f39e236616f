#include "krbms/sim/simulate.hpp"

#include <algorithm>
#include <cmath>
#include <memory>
#include <type_traits>

#include "krbms/control/supervisor.hpp"
#include "krbms/sim/controller_factory.hpp"
#include "krbms/sim/error.hpp"
#include "krbms/sim/text.hpp"
#include "krbms/sim/protocol.hpp"
#include "charge_segment.hpp"
#include "krbms/sim/supervisor_config.hpp"
#include "krbms/sim/plant.hpp"
#include "krbms/base/rng.hpp"

namespace krbms {

namespace {

constexpr double kSocForT80 = 0.80;  // spec §7
constexpr double kMilli = 1000.0;
/// The safety goal of issue 8: true V at most 10 mV above V_target (the supervisor's RSL).
constexpr double kSafetyMarginV = sup::kRecommendedVolt - sup::kOperatingVolt;

/// The oracle (issue: the physical bound): knows the true plant and its true
/// state, reads no sensor, and applies the largest current in [0, I_max] that
/// keeps the true terminal voltage <= V_target at both ends of the step --
/// the quantity OV is measured on. The end-of-step voltage is increasing in I,
/// so bisection on an exact copy of the plant step finds it.
class OracleController final : public Controller<double> {
 public:
  /// `ceiling_a`: the most the charger delivers (A47: its command is capped at I_max).
  OracleController(const TheveninPlant& plant, const PlantState* x, const ChargeContext<double>& ctx, double a_th,
                   double ceiling_a)
      : plant_(plant), x_(x), ctx_(ctx), a_th_(a_th), ceiling_a_(ceiling_a) {}
  void reset() noexcept override { counters_ = {}; }
  StepResult<double> step(const Measurement<double>&) noexcept override {
    ++counters_.steps;
    const PlantState& x = *x_;
    const Resistances r = plant_.resistances(x);
    const RcDecays decays = plant_.rc_decays(r, ctx_.dt_s);  // the same for every trial current
    const double vt = ctx_.v_target_volt;
    auto v_end = [&](double i) {
      PlantState y = x;
      plant_.step(y, i, ctx_.dt_s, r, a_th_, decays);
      return plant_.terminal_voltage(y, i);
    };
    double hi = std::clamp((vt - plant_.open_circuit(x) - x.v1_volt - x.v2_volt) / r.r0_ohm, 0.0, ceiling_a_);
    double f_hi = v_end(hi) - vt, i = hi;
    if (f_hi > 0.0) {
      // Illinois regula falsi on the bracket [0, hi]: V_end is nearly linear
      // in I, so a few iterations reach 1e-9 A; the feasible end is kept.
      double lo = 0.0, f_lo = v_end(0.0) - vt;
      i = 0.0;
      if (f_lo < 0.0) {
        int side = 0;
        for (int k = 0; k < 60 && hi - lo > 1e-9; ++k) {
          const double mid = std::clamp(hi - f_hi * (hi - lo) / (f_hi - f_lo), lo, hi);
          const double f_mid = v_end(mid) - vt;
          if (f_mid > 0.0) {
            hi = mid;
            f_hi = f_mid;
            if (side == -1) f_lo *= 0.5;
            side = -1;
          } else {
            lo = mid;
            f_lo = f_mid;
            if (side == 1) f_hi *= 0.5;
            side = 1;
            if (f_mid > -1e-12) break;
          }
        }
        i = lo;
      }
    }
    StepResult<double> out;
    out.current_a = out.i_k_a = i;
    out.soc_obs = x.soc;
    return out;
  }
  ControllerCounters counters() const noexcept override { return counters_; }

 private:
  const TheveninPlant& plant_;
  const PlantState* x_;
  ChargeContext<double> ctx_;
  double a_th_;
  double ceiling_a_;
  ControllerCounters counters_{};
};

template <class S>
void collect_sample(void* ctx, const S* f, S y) {
  auto* sink = static_cast<std::vector<TrainingSample>*>(ctx);
  TrainingSample s;
  for (int k = 0; k < kTrainingFeatures; ++k) s.f[static_cast<size_t>(k)] = static_cast<double>(f[k]);
  s.y = static_cast<double>(y);
  sink->push_back(s);
}

/// One trace row: the step's truth, reading and output, and the controller's estimates after it.
template <class S>
TraceRow trace_row(double t, double v_true, double v_meas, double i, const StepResult<S>& out, double soc_true,
                   double temp_c, const Controller<S>& ctrl) {
  const Estimates<S> e = ctrl.estimates();
  TraceRow row{t, v_true, v_meas, i, static_cast<double>(out.i_k_a), static_cast<double>(out.r_a),
               static_cast<double>(out.ek_v), soc_true, static_cast<double>(out.soc_obs), temp_c};
  row.flags = out.flags;
  row.est_soc = static_cast<double>(e.soc);
  row.est_v_rc1_volt = static_cast<double>(e.v_rc1_volt);
  row.est_v_rc2_volt = static_cast<double>(e.v_rc2_volt);
  row.est_r0_ohm = static_cast<double>(e.r0_ohm);
  row.est_r_extra_ohm = static_cast<double>(e.r_extra_ohm);
  row.est_offset_v = static_cast<double>(e.offset_v);
  row.est_gate = static_cast<double>(e.gate);
  return row;
}

/// "cell RW9, scenario S5, method kdo, trial 0" (and the protocol step): which charge a message is about.
std::string charge_name(const SimRequest& req, const ChargeSegment* seg) {
  return "cell " + clip_input(req.cell.name) + ", scenario " + clip_input(req.scenario.id) + ", method " +
         clip_input(req.method) + ", trial " + std::to_string(req.trial) +
         (seg ? ", protocol step " + std::to_string(seg->step_index + 1) : std::string());
}

}  // namespace

MethodParams<double> controller_params(const SimRequest& req) { return bms_sensor_params(req.params, req.scenario); }

namespace {

/// One charge; with `seg`, a protocol's controller step (charge_segment.hpp):
/// from its state, on its noise stream, ended also by its conditions.
template <class S>
SimResult run(const SimRequest& req, ChargeSegment* seg = nullptr) {
  const Scenario& sc = req.scenario;
  const TheveninPlant plant(req.cell, plant_conditions(sc));
  // CC-CV at its CC target, every other controller (and an external one) up to the ceiling.
  const ChargeContext<double> ctx_d =
      req.controller ? charge_context(req.cell, sc) : method_charge_context(req.cell, sc, req.method);
  const ChargeContext<S> ctx = convert_context<S>(ctx_d);
  MethodParams<S> params = convert_params<S>(controller_params(req));
  if (req.sample_sink) {
    params.kr.on_sample = &collect_sample<S>;
    params.kr.on_sample_ctx = req.sample_sink;
  }
  PlantState x = seg ? seg->x : plant.initial_state(sc.soc0);
  const double t0 = seg ? seg->x.time_s : 0.0;  // times in the record are from the charge's start
  const double a_th = plant.thermal_decay(sc.dt_s);
  std::unique_ptr<Controller<S>> owned;
  Controller<S>* ctrl = nullptr;
  if constexpr (std::is_same_v<S, double>) {
    if (req.controller) {
      ctrl = req.controller;
      ctrl->reset();
    } else if (method_info(req.method).needs_plant) {
      // A47: the oracle gets exactly what it commands, up to what the charger
      // delivers at I_max; the causal oracle regulates the voltage its sensor reads.
      ChargeContext<double> ctx_o = ctx_d;
      if (req.method == "oracle_causal") ctx_o.v_target_volt -= sc.v_sensor_bias_v;
      const double ceiling = std::min(ctx_d.i_max_amp, applied_current(ctx_d.i_max_amp, sc));
      owned = std::make_unique<OracleController>(plant, &x, ctx_o, a_th, ceiling);
    }
  }
  if (!ctrl && !owned) owned = make_controller<S>(req.method, convert_model<S>(believed_model(req.cell, sc)), ctx, params);
  if (!ctrl) ctrl = owned.get();
  const SensorNoise noise = sensor_noise(sc);
  // Safety supervisor around the controller (krbms faults); `active` is what runs.
  std::unique_ptr<Supervisor<S>> sup;
  if (req.supervisor)
    sup = std::make_unique<Supervisor<S>>(*ctrl, convert_model<S>(believed_model(req.cell, sc)), ctx,
                                          convert_supervisor_config<S>(*req.supervisor));
  Controller<S>* const active = sup ? static_cast<Controller<S>*>(sup.get()) : ctrl;
  FaultInjector injector(req.faults, req.fault_seed);

  SimResult res;
  RunRecord& rec = res.record;
  SafetyRecord& safety = res.safety;
  safety.supervised = static_cast<bool>(sup);
  rec.cell = req.cell.name;
  rec.scenario = sc.id;
  rec.method = req.method;
  rec.trial = req.trial;
  rec.seed = charge_noise_seed(req);
  const double dt = sc.dt_s;
  const double v_target = ctx_d.v_target_volt;
  const double i_max = ctx_d.i_max_amp;
  const std::uint32_t horizon_steps = charge_steps(sc);  // the horizon: no stop rule runs longer
  const std::uint32_t steps = seg ? std::min(horizon_steps, seg->max_steps) : horizon_steps;
  const double stop_soc = seg ? seg->stop_soc : sc.stop_soc;
  // OPEN A11: the stop rule ends the charge after the step that meets it.
  const double stop_i_a = sc.stop_current_c_rate * one_c_a(req.cell, sc);
  constexpr double kTaperFromSoc = 0.5;  // the taper rule is armed from this true SOC on (A11)
  // The trial's noise: from a shared tape of the same seed, or drawn here a
  // block ahead (the same values either way).
  const double* tape = req.noise_tape && req.noise_tape->seed == rec.seed && req.noise_tape->readings() >= steps
                           ? req.noise_tape->z.data()
                           : nullptr;
  Rng rng(rec.seed);
  SensorNormals normals(rng);
  // Reserved up to 2^16 rows: a long horizon (10^7 steps) that its stop rule
  // ends early does not allocate its whole length up front.
  if (req.record_trace && !req.trace_sink) res.trace.reserve(std::min<std::uint32_t>(steps, 1u << 16));

  Resistances res_x = plant.resistances(x);  // of the current state x
  double ocv_x = plant.ocv(x.soc);                              // of the current state x
  double i_prev = seg ? seg->i_prev : 0.0, peak_v = -1e300, peak_s = 0.0, sq_err = 0.0, sum_abs_r = 0.0;
  double soc_drift = 0.0;  // A47: the SOC the BMS has counted of its current sensor's error
  // The oracle knows the true plant, the charger's error included: its command is what the cell gets (A47).
  const bool exact_charger = !req.controller && method_info(req.method).needs_plant;
  const double charger_floor = applied_current(0.0, sc);  // > 0 only for a current sensor reading low
  double v_end_last = -1e300, v_end_before = -1e300;  // the true V at the ends of the last two steps
  rec.peak_temp_c = x.temp_k - phys::kCelsiusToKelvin;
  rec.t80_s = sc.horizon_s;
  if (x.soc >= kSocForT80) {
    rec.t80_s = 0.0;
    rec.reached_80 = true;
  }
  std::uint32_t n = 0;
  bool left_physical_range = false;
  for (; n < steps; ++n) {
    if (req.interrupted && (n & 4095u) == 4095u && req.interrupted())  // issue 19: Ctrl-C in Python
      throw InputError("simulate: interrupted after " + std::to_string(n) + " steps");
    const double t = x.time_s;
    const double v_now = TheveninPlant::terminal_voltage_at(ocv_x, x, i_prev, res_x);
    const TrueReading truth{t, v_now, i_prev, x.temp_k - phys::kCelsiusToKelvin, x.soc};
    // issue 17: biased sensors (read_sensors)
    Measurement<double> md =
        read_sensors(truth, noise, seg ? seg->noise->next() : tape ? tape + kNormalsPerReading * n : normals.next(), sc,
                     soc_drift);
    if (injector.apply(md, dt)) ++safety.fault_active_steps;
    if (seg && n > 0 && seg->until && (seg->until_met = seg->until(md)) >= 0) {
      seg->noise->give_back();  // the next step's first reading
      seg->end = ChargeSegment::End::kUntil;
      break;
    }
    if (req.readings_sink) req.readings_sink->push_back(md);
    const StepResult<S> out = active->step(convert_measurement<S>(md));
    double i = static_cast<double>(out.current_a);
    if (!std::isfinite(i)) ++safety.nonfinite_current_steps;
    else if (i < 0.0 || i > i_max) ++safety.out_of_range_current_steps;
    if (!std::isfinite(i) || i < 0.0 || i > i_max) {
      ++rec.invalid_current_steps;  // an interface violation; the charger clamps it
      i = std::isfinite(i) ? std::clamp(i, 0.0, i_max) : 0.0;
    }
    if (!exact_charger) i = applied_current(i, sc);  // A47: what the charger delivers for the command
    else if (charger_floor > 0.0) i = std::max(i, charger_floor);  // the oracles: not below what a 0 A command gives
    if (sc.i_sensor_gain_frac != 0.0 || sc.i_sensor_bias_a != 0.0)
      soc_drift += (sc.i_sensor_gain_frac * i + sc.i_sensor_bias_a) * dt / (phys::kSecondsPerHour * plant.capacity_ah());
    const double v_start = TheveninPlant::terminal_voltage_at(ocv_x, x, i, res_x);
    const double soc_before = x.soc;
    const PlantState x_before = x;
    plant.step(x, i, dt, res_x, a_th);
    if (!TheveninPlant::physical(x)) {
      if (!req.end_at_plant_limit) TheveninPlant::fail_unphysical(x, charge_name(req, seg));  // issue 25
      x = x_before;  // the charge ends at its last physical state, a runaway (ended_rising)
      left_physical_range = true;
      break;
    }
    res_x = plant.resistances(x);
    ocv_x = plant.ocv(x.soc);
    const double v_end = TheveninPlant::terminal_voltage_at(ocv_x, x, i, res_x);
    v_end_before = v_end_last;
    v_end_last = v_end;
    if (v_start > peak_v) {
      peak_v = v_start;
      peak_s = t;
    }
    if (v_end > peak_v) {
      peak_v = v_end;
      peak_s = t + dt;
    }
    sq_err += (v_end - v_target) * (v_end - v_target);
    if (v_end > v_target) rec.time_above_s += dt;
    if (std::max(v_start, v_end) > v_target + kSafetyMarginV) safety.time_above_limit_s += dt;
    if (x.temp_k - phys::kCelsiusToKelvin > sup::kChargeTempMaxC) safety.time_over_temp_s += dt;
    rec.throughput_ah += i * dt / phys::kSecondsPerHour;
    rec.peak_temp_c = std::max(rec.peak_temp_c, x.temp_k - phys::kCelsiusToKelvin);
    const double r = static_cast<double>(out.r_a);
    sum_abs_r += std::fabs(r);
    rec.max_abs_r_a = std::max(rec.max_abs_r_a, std::fabs(r));
    if (!rec.reached_80 && x.soc >= kSocForT80) {
      rec.reached_80 = true;
      rec.t80_s = (t - t0) + dt * (kSocForT80 - soc_before) / (x.soc - soc_before);
    }
    if (seg) {
      seg->energy_wh += i * 0.5 * (v_start + v_end) * dt / phys::kSecondsPerHour;
      if (seg->trace) seg->trace->row({seg->step_index, t, i, v_now, md.v_volt, md.i_amp, soc_before, md.soc, truth.temp_c});
    }
    if (req.record_trace) {
      const TraceRow row = trace_row(t, v_now, md.v_volt, i, out, soc_before, truth.temp_c, *active);
      if (req.trace_sink) req.trace_sink->row(row);
      else res.trace.push_back(row);
    }
    i_prev = i;
    const bool full = x.soc >= stop_soc;
    if ((sc.stop == StopRule::kSocHard && full) ||
        (sc.stop == StopRule::kSoc && full && (v_end <= v_target || i < stop_i_a)) ||
        (sc.stop == StopRule::kTaper && soc_before >= kTaperFromSoc && i < stop_i_a)) {
      ++n;
      if (seg) seg->end = ChargeSegment::End::kStopRule;
      break;
    }
    if (seg && past_limit(x.soc, i)) {  // the plant is not simulated past empty or full
      ++n;
      seg->end = ChargeSegment::End::kSocLimit;
      break;
    }
  }
  if (seg) {
    if (n == steps && seg->end == ChargeSegment::End::kHorizon && steps < horizon_steps)
      seg->end = ChargeSegment::End::kMaxSteps;
    seg->x = x;
    seg->i_prev = i_prev;
  }
  const std::uint32_t done = n;  // steps simulated
  rec.steps = done;
  rec.end_s = x.time_s - t0;
  rec.peak_to_end_s = x.time_s - peak_s;
  rec.ended_rising = left_physical_range || (v_end_last > v_target && v_end_last > v_end_before);
  rec.final_soc = x.soc;
  rec.ov_mv = std::max(0.0, peak_v - v_target) * kMilli;
  safety.peak_v_volt = peak_v;
  if (sup) {
    const SupervisorStatus<S>& st = sup->status();
    safety.latched = st.latched;
    safety.latch_step = st.latch_step;
    safety.latched_by = st.latched_by;
    safety.ever_failed = st.ever_failed;
    safety.hold_steps = st.hold_steps;
    safety.derated_steps = st.derated_steps;
    safety.recommended_steps = st.recommended_steps;
    safety.inner_invalid = st.inner_invalid;
    safety.max_model_ratio = static_cast<double>(st.model_ratio_max);
    safety.max_abs_model_residual_v = static_cast<double>(st.model_residual_max_v);
  }
  rec.rmse_mv = done ? std::sqrt(sq_err / done) * kMilli : 0.0;  // done = 0: a protocol step ended at once
  rec.mean_abs_r_a = done ? sum_abs_r / done : 0.0;
  const ControllerCounters c = ctrl->counters();
  rec.refits = c.refits;
  rec.refit_failures = c.refit_failures;
  rec.bad_inputs = c.bad_inputs;
  for (std::size_t k = 0; k < req.faults.faults.size(); ++k) res.fault_active_steps_each.push_back(injector.active_steps(k));
  return res;
}

}  // namespace

std::uint64_t charge_noise_seed(const SimRequest& req) {
  return req.noise_seed ? *req.noise_seed : trial_seed(req.base_seed, req.cell.name, req.scenario.id, req.trial);
}

std::uint32_t charge_steps(const Scenario& sc) {
  return static_cast<std::uint32_t>(std::floor(sc.horizon_s / sc.dt_s + 1e-9));
}

/// simulate()'s checks; true: run the controller in single precision.
static bool checked_float(const SimRequest& req) {
  validate(req.scenario, "scenario " + clip_input(req.scenario.id));
  validate_pair(req.cell, req.scenario, "scenario " + clip_input(req.scenario.id));
  if (req.controller) {
    if (req.scalar != Scalar::kDouble) throw UsageError("an external controller runs in double precision only");
    return false;
  }
  method_info(req.method);
  for (std::size_t k = 0; k < req.faults.faults.size(); ++k) validate(req.faults.faults[k], "fault " + std::to_string(k + 1));
  if (req.supervisor) validate(*req.supervisor, req.cell, "supervisor");
  // The oracle reads the plant itself, in double, whatever the controller scalar.
  return req.scalar == Scalar::kFloat && !method_info(req.method).needs_plant;
}

SimResult simulate(const SimRequest& req) {
  if (req.protocol) return simulate_protocol_charge(req);
  return checked_float(req) ? run<float>(req) : run<double>(req);
}

SimResult simulate_segment(const SimRequest& req, ChargeSegment& seg) {
  return checked_float(req) ? run<float>(req, &seg) : run<double>(req, &seg);
}

const std::vector<std::string>& metric_names() {
  static const std::vector<std::string> names = {
      "t80_s",        "reached_80",   "ov_mV",          "rmse_mV",      "throughput_ah",
      "final_soc",    "peak_temp_c",  "time_above_s",   "mean_abs_r_a", "max_abs_r_a", "end_s", "peak_to_end_s", "ended_rising",
      "refits",       "refit_failures", "bad_inputs",   "steps",        "invalid_current_steps"};
  return names;
}

double metric_value(const RunRecord& r, const std::string& name) {
  if (name == "t80_s") return r.t80_s;
  if (name == "reached_80") return r.reached_80 ? 1.0 : 0.0;
  if (name == "ov_mV") return r.ov_mv;
  if (name == "rmse_mV") return r.rmse_mv;
  if (name == "throughput_ah") return r.throughput_ah;
  if (name == "final_soc") return r.final_soc;
  if (name == "peak_temp_c") return r.peak_temp_c;
  if (name == "time_above_s") return r.time_above_s;
  if (name == "mean_abs_r_a") return r.mean_abs_r_a;
  if (name == "max_abs_r_a") return r.max_abs_r_a;
  if (name == "end_s") return r.end_s;
  if (name == "peak_to_end_s") return r.peak_to_end_s;
  if (name == "ended_rising") return r.ended_rising ? 1.0 : 0.0;
  if (name == "refits") return r.refits;
  if (name == "refit_failures") return r.refit_failures;
  if (name == "bad_inputs") return r.bad_inputs;
  if (name == "steps") return r.steps;
  if (name == "invalid_current_steps") return r.invalid_current_steps;
  throw UsageError("unknown metric " + quote_input(name));
}

}  // namespace krbms
