#include "krbms/study/calibrate_twin.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <functional>
#include <limits>
#include <memory>

#include "krbms/base/constants.hpp"
#include "krbms/sim/error.hpp"
#include "krbms/sim/builtin_cells.hpp"
#include "krbms/sim/plant.hpp"
#include "krbms/base/rng.hpp"

namespace krbms {

CellParams twin_test_cell() {
  CellParams c = builtin_cell("RW9", kLiteratureCellSet);
  c.name = "TWIN";
  c.source = "krbms digital twin for calibration tests: built-in RW9 with an OCV knee below SOC 0.003";
  // RW9's OCV from SOC 0.045 upward, stretched over 0.003-1, below it a knee.
  constexpr double kKneeSoc = 0.003, kRw9Start = 0.045;
  const OcvTable rw9 = c.ocv;
  OcvTable t;
  t.soc = {0.0, 0.001};
  t.v_volt = {2.80, 3.30};
  constexpr int kUpper = 61;
  for (int k = 0; k < kUpper; ++k) {
    const double s = kKneeSoc + (1.0 - kKneeSoc) * k / (kUpper - 1);
    const double src = kRw9Start + (1.0 - kRw9Start) * (s - kKneeSoc) / (1.0 - kKneeSoc);
    t.soc.push_back(s);
    t.v_volt.push_back(ocv_at(rw9, src));
  }
  c.ocv = t;
  validate(c, "twin_test_cell");
  return c;
}

TwinProtocol realistic_protocol(std::size_t steps) {
  TwinProtocol p;
  p.cell = twin_test_cell();
  p.rw_step_s = 60.0;  // RW13-style: a new setpoint every minute
  p.random_walk_steps = 1250;
  const std::size_t per_cycle = p.random_walk_steps + 4;
  const std::size_t cycles = std::max<std::size_t>(3, (steps + per_cycle - 1) / per_cycle);
  p.cycle_soh.clear();
  for (std::size_t k = 0; k < cycles; ++k) p.cycle_soh.push_back(1.0 - 0.4 * static_cast<double>(k) / static_cast<double>(cycles - 1));
  p.seed = 2014;
  return p;
}

namespace {

std::string date_string(double t_abs_s) {
  // 06-Jan-2014 10:00:00 plus the experiment time, in MATLAB's datestr format.
  std::tm base{};
  base.tm_year = 2014 - 1900;
  base.tm_mon = 0;
  base.tm_mday = 6;
  base.tm_hour = 10;
  const std::time_t t = timegm(&base) + static_cast<std::time_t>(std::floor(t_abs_s));
  std::tm d{};
  gmtime_r(&t, &d);
  static const char* mon[] = {"Jan", "Feb", "Mar", "Apr", "May", "Jun", "Jul", "Aug", "Sep", "Oct", "Nov", "Dec"};
  char buf[32];
  std::snprintf(buf, sizeof buf, "%02d-%s-%04d %02d:%02d:%02d", d.tm_mday, mon[d.tm_mon], d.tm_year + 1900, d.tm_hour,
                d.tm_min, d.tm_sec);
  return buf;
}

class TwinRunner {
 public:
  TwinRunner(const TwinProtocol& p, const std::function<void(const nasa::Step&)>& sink)
      : p_(p), sink_(sink), rng_(p.seed), noise_(p.seed ^ 0x9E3779B97F4A7C15ULL) {}

  TwinTruth run() {
    if (p_.cycle_soh.empty()) throw InputError("twin protocol: cycle_soh is empty");
    if (!(p_.dt_s > 0)) throw InputError("twin protocol: dt_s must be > 0");
    set_soh(p_.cycle_soh.front());
    x_ = plant_->initial_state(p_.soc0);
    for (double soh : p_.cycle_soh) {
      set_soh(soh);
      // Reference cycle: CC-CV charge, rest, CC discharge, rest.
      run_step('C', "reference charge", p_.ref_current_a, kCcCv, 6 * 3600.0);
      run_step('R', "rest post reference charge", 0.0, kRest, p_.rest_post_charge_s);
      TwinReference ref;
      ref.soh = soh;
      const Resistances r = plant_->resistances(x_);
      ref.r0_ohm = r.r0_ohm;
      ref.r1_ohm = r.r1_ohm;
      ref.r2_ohm = r.r2_ohm;
      ref.temp_c = x_.temp_k - phys::kCelsiusToKelvin;
      ref.soc_start = x_.soc;
      run_step('D', "reference discharge", -p_.ref_current_a, kCcToVmin, 6 * 3600.0);
      ref.step = number_;
      ref.capacity_ah = last_capacity_ah_;
      ref.soc_end = soc_at_last_sample_;
      truth_.references.push_back(ref);
      run_step('R', "rest post reference discharge", 0.0, kRest, p_.rest_post_discharge_s);
      if (p_.pulsed_load_test && truth_.references.size() == 1) pulsed_load_test();
      for (std::size_t k = 0; k < p_.random_walk_steps; ++k) random_walk_step();
    }
    truth_.steps = number_;
    return truth_;
  }

 private:
  enum Mode { kRest, kCc, kCcCv, kCcToVmin };

  void set_soh(double soh) {
    PlantConditions cond;
    cond.soh = soh;
    cond.t_amb_c = p_.t_amb_c;
    plant_ = std::make_unique<TheveninPlant>(p_.cell, cond);
    decay_ = plant_->thermal_decay(p_.dt_s);
  }

  void pulsed_load_test() {
    run_step('C', "charge (before pulsed load)", p_.ref_current_a, kCcCv, 6 * 3600.0);
    run_step('R', "pulsed load (rest)", 0.0, kRest, p_.pulse_rest_s);
    for (int k = 0; k < 1000; ++k) {
      run_step('D', "pulsed load (discharge)", -p_.pulse_current_a, kCcToVmin, p_.pulse_s);
      if (last_v_ <= p_.v_min_v) break;
      run_step('R', "pulsed load (rest)", 0.0, kRest, p_.pulse_rest_s);
    }
    run_step('R', "rest post pulsed load", 0.0, kRest, p_.rest_post_pulsed_load_s);
  }

  void random_walk_step() {
    if (rng_.uniform() < p_.rw_rest_probability) {
      run_step('R', "rest (random walk)", 0.0, kRest, p_.rw_step_s);
      return;
    }
    const double mag = p_.rw_current_min_a + (p_.rw_current_max_a - p_.rw_current_min_a) * rng_.uniform();
    if (rng_.uniform() < 0.5) run_step('C', "charge (random walk)", mag, kCc, p_.rw_step_s);
    else run_step('D', "discharge (random walk)", -mag, kCc, p_.rw_step_s);
  }

  /// One step at `current_a` (project sign) in `mode` for at most max_s.
  void run_step(char type, const char* comment, double current_a, Mode mode, double max_s) {
    nasa::Step s;
    s.number = ++number_;
    s.type = type;
    s.comment = comment;
    s.date = date_string(t_abs_);
    bool cv = false;
    double t_rel = 0.0, q_as = 0.0;
    const std::size_t max_samples = static_cast<std::size_t>(std::ceil(max_s / p_.dt_s - 1e-9));
    for (std::size_t k = 0; k < max_samples; ++k) {
      const Resistances r = plant_->resistances(x_);
      double i = current_a;
      if (cv) i = std::clamp((p_.v_max_v - plant_->open_circuit(x_) - x_.v1_volt - x_.v2_volt) / r.r0_ohm, 0.0, current_a);
      double v = plant_->terminal_voltage(x_, i, r);
      if (mode == kCcCv && !cv && v >= p_.v_max_v) {  // the charger switches to CV at this sample
        cv = true;
        i = std::clamp((p_.v_max_v - plant_->open_circuit(x_) - x_.v1_volt - x_.v2_volt) / r.r0_ohm, 0.0, current_a);
        v = plant_->terminal_voltage(x_, i, r);
      }
      s.relative_time_s.push_back(t_rel);
      s.time_s.push_back(t_abs_);
      s.voltage_v.push_back(v);
      s.current_a.push_back(i);
      s.temperature_c.push_back(x_.temp_k - phys::kCelsiusToKelvin);
      soc_at_last_sample_ = x_.soc;
      last_v_ = v;
      bool stop = false;
      if (mode == kCcToVmin && v <= p_.v_min_v) stop = true;
      if (mode == kCc && ((i > 0 && v >= p_.v_max_v) || (i < 0 && v <= p_.v_min_v))) stop = true;
      if (cv && i < p_.cv_cutoff_a) stop = true;
      if (!stop && k + 1 < max_samples) q_as += -i * p_.dt_s;  // charge between this sample and the next
      plant_->step(x_, i, p_.dt_s, r, decay_);
      t_abs_ += p_.dt_s;
      t_rel += p_.dt_s;
      if (stop) break;
    }
    last_capacity_ah_ = q_as / phys::kSecondsPerHour;
    emit(s);
  }

  void emit(nasa::Step& s) {
    const double sign = p_.discharge_positive ? -1.0 : 1.0;
    for (std::size_t k = 0; k < s.samples(); ++k) {
      s.voltage_v[k] += p_.sigma_v_v * noise_.normal();
      s.current_a[k] = sign * (s.current_a[k] + p_.sigma_i_a * noise_.normal());
      s.temperature_c[k] = p_.temperature_nan ? std::numeric_limits<double>::quiet_NaN()
                                              : s.temperature_c[k] + p_.sigma_t_c * noise_.normal();
    }
    truth_.largest_step_samples = std::max(truth_.largest_step_samples, s.samples());
    sink_(s);
    if (p_.empty_step_every > 0 && number_ % p_.empty_step_every == 0) {
      nasa::Step e;
      e.number = ++number_;
      e.type = 'R';
      e.comment = "rest (random walk)";
      e.date = date_string(t_abs_);
      sink_(e);
    }
  }

  const TwinProtocol& p_;
  const std::function<void(const nasa::Step&)>& sink_;
  Rng rng_, noise_;
  std::unique_ptr<TheveninPlant> plant_;
  double decay_ = 1.0;
  PlantState x_;
  double t_abs_ = 0.0;
  std::size_t number_ = 0;
  double last_capacity_ah_ = 0.0, soc_at_last_sample_ = 0.0, last_v_ = 0.0;
  TwinTruth truth_;
};

}  // namespace

TwinTruth generate_twin_steps(const TwinProtocol& p, const std::function<void(const nasa::Step&)>& sink) {
  return TwinRunner(p, sink).run();
}

}  // namespace krbms
