// The digital twin: 2-RC Thevenin cell with lumped thermal dynamics (spec §2).
//
//   V_term = OCV(SOC) + I R0 + V1 + V2                         (charge I > 0)
//   dVj/dt = -Vj/(Rj Cj) + I/Cj,  j = 1, 2        exact zero-order hold over dt
//   dSOC/dt = I / (3600 Q),  Q = Q_fresh SOH                   [Ah]
//   m cp dT/dt = Q_gen - hA (T - T_amb),  Q_gen = I^2 R0 + I (V1 + V2)
//   R(T) = R_ref f_age(SOH) exp(Ea/R_gas (1/T - 1/T_ref))     (every resistance)
// and, only for a cell that has them (issue 28; none of the paper's cells):
//   R_j x factor_j(SOC)                        tables in SOC (CellParams::rsoc_*)
//   V_term += V_h,  V_h <- e V_h + (1 - e) M sgn(I),  e = exp(-gamma |I| dt / (3600 Q))
//                                              one-state hysteresis (Plett 2015, vol. 1, sec. 2.7)
//   V_term += OCV(SOC + sum_k d_k) - OCV(SOC)   solid diffusion, 8 modes (include/krbms/sim/diffusion.hpp)
//
// Following Drake's System/Context split, a TheveninPlant is immutable after
// construction; the state that changes lives in PlantState, owned by the caller.
#pragma once
#include <string>

#include "krbms/base/fmath.hpp"
#include "krbms/base/rc.hpp"
#include "krbms/sim/cell.hpp"
#include "krbms/sim/diffusion.hpp"
#include "krbms/sim/limits.hpp"

namespace krbms {

/// Operating conditions of one charge.
struct PlantConditions {
  double soh = 1.0;                ///< state of health, (0, 1.2]
  double t_amb_c = 25.0;           ///< ambient temperature
  double r0_drift_frac = 0.0;      ///< R_int ramps linearly to (1 + frac) over the ramp
  double r0_drift_ramp_s = 3600.0; ///< duration of that ramp
};

struct PlantState {
  double time_s = 0.0;
  double soc = 0.0;
  double v1_volt = 0.0;
  double v2_volt = 0.0;
  double temp_k = paper::kTRef_k;
  double hyst_volt = 0.0;  ///< hysteresis voltage M h in [-M, M] (0 for a cell without hysteresis)
  double diff_volt = 0.0;  ///< diffusion overpotential OCV(surface SOC) - OCV(SOC) (0 without diffusion)
  double diff_soc[diffusion::kModes] = {};  ///< the diffusion modes d_k
  double diff_offset = 0.0;  ///< sum d_k: the surface SOC is soc + diff_offset (0 without diffusion)
};

/// The factor a resistance grows by at `soh` when it grows by the fraction
/// growth_at_soh80 at SOH 0.8: linear in 1 - SOH (OPEN, docs/assumptions.md A2).
double ageing_factor(double growth_at_soh80, double soh);

struct Resistances {
  double r0_ohm, r1_ohm, r2_ohm;
};

struct RcDecays {
  double a1, a2;
};

class TheveninPlant {
 public:
  /// Validates the cell and the conditions (throws InputError naming the field).
  TheveninPlant(const CellParams& cell, const PlantConditions& cond);

  /// At rest (V1 = V2 = 0) at ambient temperature.
  PlantState initial_state(double soc) const;

  /// Arrhenius factor exp(Ea/R (1/T - 1/T_ref)), T in kelvin.
  double arrhenius(double temp_k) const { return fm::exp(ea_over_r_k_ * (1.0 / temp_k - inv_t_ref_per_k_)); }
  /// Growth factor of R0 from ageing (linear in 1 - SOH, OPEN choice; R1 and R2 grow by their own).
  double r0_age_factor() const { return r0_age_; }
  /// True resistances at a temperature and time (drift applies to R0 only).
  /// This and the step below are inline: a simulator calls them every step.
  /// At a SOC too: it matters only for a cell with SOC tables (rsoc_*).
  Resistances resistances(double temp_k, double time_s, double soc) const {
    const double f_t = arrhenius(temp_k);
    const double ramp = fm::min(1.0, fm::max(0.0, time_s / cond_.r0_drift_ramp_s));  // time_s, ramp > 0: not NaN
    const double drift = 1.0 + cond_.r0_drift_frac * ramp;
    Resistances r{cell_.r0_ohm * r0_age_ * f_t * drift, cell_.r1_ohm * rrc_age_ * f_t, cell_.r2_ohm * rrc_age_ * f_t};
    if (has_rsoc_) apply_soc_factors(r, soc);
    return r;
  }
  Resistances resistances(const PlantState& x) const { return resistances(x.temp_k, x.time_s, x.soc); }
  /// OCV(SOC) plus the hysteresis and diffusion voltages: the cell's voltage at zero current with relaxed RC pairs.
  double open_circuit(const PlantState& x) const { return ocv(x.soc) + x.hyst_volt + x.diff_volt; }

  double terminal_voltage(const PlantState& x, double current_a) const;
  /// The same with the resistances of state x already computed (a simulator
  /// evaluates them once per step: each costs an exp).
  double terminal_voltage(const PlantState& x, double current_a, const Resistances& r) const {
    return terminal_voltage_at(ocv(x.soc), x, current_a, r);
  }
  /// The same with OCV(x.soc) already computed (a simulator needs it three
  /// times per step at two states).
  static double terminal_voltage_at(double ocv_volt, const PlantState& x, double current_a, const Resistances& r) {
    return ocv_volt + x.hyst_volt + x.diff_volt + current_a * r.r0_ohm + x.v1_volt + x.v2_volt;
  }

  /// Advances the state by dt under constant current (zero-order hold).
  /// RC pairs and SOC are exact; the thermal ODE is integrated exactly with
  /// Q_gen and the resistances frozen at the start of the interval.
  void step(PlantState& x, double current_a, double dt_s) const;
  /// The same with precomputed resistances of x and thermal decay exp(-dt hA / (m cp)).
  void step(PlantState& x, double current_a, double dt_s, const Resistances& r, double thermal_decay) const;
  /// The same with the RC decays exp(-dt / (R1 C1)), exp(-dt / (R2 C2)) of r
  /// precomputed too (rc_decays), for repeated trial steps from one state.
  void step(PlantState& x, double current_a, double dt_s, const Resistances& r, double thermal_decay,
            const RcDecays& a) const {
    const double i = current_a;
    const double q_gen = i * i * r.r0_ohm + i * (x.v1_volt + x.v2_volt);
    x.v1_volt = rc_step(x.v1_volt, a.a1, r.r1_ohm, i);
    x.v2_volt = rc_step(x.v2_volt, a.a2, r.r2_ohm, i);
    const double dsoc = i * dt_s / (phys::kSecondsPerHour * capacity_ah_);
    x.soc += dsoc;
    if (has_hyst_) step_hysteresis(x, dsoc);
    if (has_diff_) step_diffusion(x, dsoc, dt_s);
    // m cp dT/dt = Q - hA (T - Ta): exact for constant Q over dt.
    const double t_inf = cond_.t_amb_c + phys::kCelsiusToKelvin + q_gen / cell_.ha_w_per_k;
    x.temp_k = t_inf + (x.temp_k - t_inf) * thermal_decay;
    x.time_s += dt_s;
  }
  RcDecays rc_decays(const Resistances& r, double dt_s) const {
    return {rc_decay(r.r1_ohm, cell_.c1_farad, dt_s), rc_decay(r.r2_ohm, cell_.c2_farad, dt_s)};
  }
  double thermal_decay(double dt_s) const;

  /// True while x is within the plant's physical range (issue 25,
  /// include/krbms/sim/limits.hpp): SOC in [-1, 2.5], temperature in
  /// [-60, 150] degC, V1 and V2 finite, and the surface SOC of a cell with
  /// solid diffusion (soc + diff_offset) in the same SOC range; NaN anywhere is outside. Every loop
  /// that steps a plant under a current it was given (simulate, a protocol,
  /// Python's Plant.step) asks after each step and stops with
  /// fail_unphysical; nothing is clamped.
  static bool physical(const PlantState& x) {
    constexpr double kMinK = limits::kMinPlantTempC + phys::kCelsiusToKelvin;
    constexpr double kMaxK = limits::kMaxPlantTempC + phys::kCelsiusToKelvin;
    const double surface = x.soc + x.diff_offset;
    return x.soc >= limits::kMinPlantSoc && x.soc <= limits::kMaxPlantSoc && x.temp_k >= kMinK && x.temp_k <= kMaxK &&
           fm::isfinite(x.v1_volt + x.v2_volt) && surface >= limits::kMinPlantSoc && surface <= limits::kMaxPlantSoc;
  }
  /// Throws InputError "<who>: the plant left its physical range at t = <time_s> s: <state> = <value> ...",
  /// naming the first state out of range and why the range ends there.
  [[noreturn]] static void fail_unphysical(const PlantState& x, const std::string& who);

  double capacity_ah() const { return capacity_ah_; }
  /// ocv_at(cell().ocv, soc) with the grid's spacing precomputed (an O(1)
  /// segment search on an evenly spaced SOC grid).
  double ocv(double soc) const { return ocv_at(cell_.ocv, soc, ocv_inv_spacing_); }
  const CellParams& cell() const { return cell_; }
  const PlantConditions& conditions() const { return cond_; }

 private:
  void apply_soc_factors(Resistances& r, double soc) const;
  /// V_h <- e V_h + (1 - e) M sgn(dsoc), e = exp(-gamma |dsoc|).
  void step_hysteresis(PlantState& x, double dsoc) const {
    if (dsoc == 0.0) return;
    const double e = fm::exp(-cell_.hyst_gamma * fm::fabs(dsoc));
    x.hyst_volt = e * x.hyst_volt + (1.0 - e) * (dsoc > 0.0 ? cell_.hyst_m_volt : -cell_.hyst_m_volt);
  }
  /// The modes over dt (tau_d at the step's starting temperature), then the overpotential at the new SOC.
  void step_diffusion(PlantState& x, double dsoc, double dt_s) const {
    if (dt_s > 0.0) diffusion::step(x.diff_soc, cell_.diff_tau_s * arrhenius(x.temp_k), cell_.diff_gain, dsoc / dt_s, dt_s);
    x.diff_offset = diffusion::surface_offset(x.diff_soc);
    x.diff_volt = diffusion::overpotential(cell_.ocv, x.soc, x.diff_offset);
  }
  CellParams cell_;
  bool has_rsoc_ = false;
  bool has_hyst_ = false;
  bool has_diff_ = false;
  PlantConditions cond_;
  double capacity_ah_;
  double r0_age_;
  double rrc_age_;
  double ocv_inv_spacing_ = 0.0;
  double ea_over_r_k_ = 0.0;      // Ea / R_gas
  double inv_t_ref_per_k_ = 0.0;  // 1 / T_ref
};

}  // namespace krbms
