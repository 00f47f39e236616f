// K-DO ("K step with a disturbance observer"): krbms's recommended
// controller (issue 17), the successor of K-OF (kof.hpp).
//
// Like K-OF it keeps the believed ECM and reads the strictly causal residual
//   eK(t) = V_meas(t) - [OCV(SOC_pred) + I_prev R_int,m + V1_pred + V2_pred]
// as the voltage the believed model misses under the current just applied,
// and inverts the corrected model
//   I = [V_target - margin - OCV(SOC_obs) - V1_obs - V2_obs - d] / (R_int,m + r_x),  clipped to [0, I_max].
// What it estimates, and why (derivation in docs/near-oracle.md):
//  * r_x, the extra series resistance, eK ~ I_prev r_x: every resistance
//    error (the believed resistances' mismatch, Arrhenius at a cold ambient,
//    ageing, a drift) scales with the current. Unlike K-OF it is not bounded
//    by a few R_int,m: at 5 degC the paper-fit cells' resistance is ~6x the
//    believed one, and K-OF's bound of 5 R_int,m is what made it overshoot by
//    >100 mV at the paper's 1.5 C ceiling.
//  * d, a slow additive voltage offset: a wrong OCV table, a biased or
//    lagging SOC estimate, a believed polarization that is too large. It is
//    learned where r_x cannot take it: below the learning current (eK / I is
//    ill-conditioned there, eK is not), when r_x is at a bound, and in the
//    taper in proportion to how far the current has left the level r_x was
//    learned at (at a constant current d and r_x are interchangeable, and d
//    is held).
//  * r_x is tracked with its trend (double exponential smoothing) and a 1/n
//    start-up, so it does not lag the residual's drift in the taper.
//  * The sensor noise the BMS is configured with (sigma_v_volt, sigma_soc)
//    sets the SOC filter's gain (as 1/sigma_SOC) and the margin (as
//    sqrt(sigma_V / 2 mV)); the r_x and d gains do not change with it.
// Stability: with d fixed, the loop from the commanded current to the true
// voltage has the gain R_true / (R_int,m + r_x) <= 1 once r_x has converged
// (the effective resistance the average identifies includes the
// polarization, which the 1 s step only partly sees), so the correction
// never overshoots the target by amplification; r_x and d are first-order
// averages with gains in (0, 1], stable for any bounded input.
// Firmware rules: no heap, no exceptions, float or double, finite output in
// [0, I_max] for any input (tested).
#pragma once
#include <algorithm>
#include <cmath>
#include <cstdint>

#include "krbms/base/constants.hpp"
#include "krbms/control/kdo_config.h"
#include "krbms/control/observer.hpp"

namespace krbms {

template <class S>
class KdoController final : public Controller<S> {
 public:
  KdoController(const EcmModel<S>& model, const ChargeContext<S>& ctx, const KdoConfig<S>& cfg) noexcept
      : obs_(model, ctx.dt_s), ctx_(ctx), cfg_(cfg) {
    // How the sensor noise the BMS is configured with sets the filters
    // (docs/near-oracle.md): the SOC filter's gain falls as the reading's
    // sigma grows (its noise enters the K step divided by R_int,m), the aim
    // moves below V_target with the square root of the voltage sigma. The
    // r_x and d averages keep their gains: their noise is small against the
    // lag a slower average adds in the taper.
    const S ns = S(paper::kSigmaSoc) / cfg.sigma_soc;
    g_r_ = cfg.r_gain;
    g_d_ = cfg.d_gain;
    g_soc_ = clamp_safe(cfg.soc_gain * ns, S(1e-4), S(1));
    margin_ = cfg.margin_v * std::sqrt(std::max(S(1), cfg.sigma_v_volt / S(paper::kSigmaV_v)));
    // Brown's double exponential smoothing: level gain g = 1 - b^2, trend gain (1 - b)^2.
    const S b = std::sqrt(S(1) - g_r_);
    g_t_ = cfg.trend ? (S(1) - b) * (S(1) - b) : S(0);
    reset();
  }

  static ConfigStatus check(const EcmModel<S>& model, const ChargeContext<S>& ctx, const KdoConfig<S>& cfg) noexcept {
    const ConfigStatus s = check_model_context(model, ctx);
    if (s != ConfigStatus::kOk) return s;
    const S unit[] = {cfg.r_gain, cfg.soc_gain, cfg.d_gain};
    for (S g : unit)
      if (!finite_positive(g) || g > S(1)) return ConfigStatus::kBadParameter;
    const S pos[] = {cfg.min_current_frac, cfg.r_extra_max_factor, cfg.d_max_v, cfg.max_rate_factor, cfg.sigma_v_volt,
                     cfg.sigma_soc};
    for (S p : pos)
      if (!finite_positive(p)) return ConfigStatus::kBadParameter;
    if (!std::isfinite(static_cast<double>(cfg.margin_v)) || cfg.margin_v < S(0) || cfg.min_current_frac > S(1))
      return ConfigStatus::kBadParameter;
    return ConfigStatus::kOk;
  }

  void reset() noexcept override {
    obs_.reset();
    r_x_ = rate_ = d_ = i_ref_ = S(0);
    n_learn_ = 0;
    counters_ = {};
  }

  StepResult<S> step(const Measurement<S>& m) noexcept override {
    StepResult<S> out;
    if (!admit_reading(m, counters_, out)) {
      obs_.propagate(S(0));
      return out;
    }
    const S ek = m.v_volt - obs_.predict_voltage(m.soc);
    const S i_prev = obs_.i_prev();
    const S r_m = obs_.model().r0_ohm;
    if (i_prev >= cfg_.min_current_frac * ctx_.i_max_amp) {
      // What the current model misses at this current.
      const S miss = ek - (d_ + i_prev * r_x_);
      // Share the miss: d learns it once the current has left the level r_x
      // was learned at (weight in [0, 1], zero at a constant current).
      const S w = i_ref_ > S(0) ? clamp_safe((i_ref_ - i_prev) / i_ref_, S(0), S(1)) : S(0);
      d_ = clamp_safe(d_ + g_d_ * w * miss, -cfg_.d_max_v, cfg_.d_max_v);
      // Level and trend of r_x (the trend removes the lag of a slow average
      // while the residual per ampere drifts in the taper).
      // The first samples are averaged with weight 1/n (a running mean) until
      // the average's own gain takes over: no start-up lag of ~1/g steps.
      ++n_learn_;
      const S g = std::max(g_r_, S(1) / static_cast<S>(n_learn_));
      const S innov = (ek - d_) / i_prev - (r_x_ + rate_);
      const S r_free = r_x_ + rate_ + g * innov;
      r_x_ = clamp_safe(r_free, S(-0.5) * r_m, cfg_.r_extra_max_factor * r_m);
      // At a bound of r_x the rest of the miss is an offset: the model stays
      // right at the current it runs at (a believed model whose polarization
      // is too large -- a cell warmer than believed -- asks for r_x < -R/2).
      if (r_x_ != r_free) {
        d_ = clamp_safe(d_ + g * (ek - d_ - i_prev * r_x_), -cfg_.d_max_v, cfg_.d_max_v);
        rate_ = S(0);  // the trend restarts from this step's innovation
      }
      rate_ = clamp_safe(rate_ + g_t_ * innov, -cfg_.max_rate_factor * r_m, cfg_.max_rate_factor * r_m);
      if (w == S(0)) i_ref_ = i_ref_ + g_r_ * (i_prev - i_ref_);  // the level r_x is being learned at
      if (i_ref_ < i_prev) i_ref_ = i_prev;
    } else if (counters_.steps > 1) {
      // Below the learning current eK / I_prev is ill-conditioned, but eK
      // itself is not: what the model still misses is taken as an offset
      // (a wrong OCV, a lagging SOC estimate), and r_x is held.
      rate_ = S(0);
      d_ = clamp_safe(d_ + g_d_ * (ek - d_ - i_prev * r_x_), -cfg_.d_max_v, cfg_.d_max_v);
    }
    obs_.correct(m.soc, g_soc_);
    corrected_k_step(obs_, ctx_, margin_, d_, r_x_, ek, out);
    return out;
  }

  /// The identified extra series resistance [Ohm] and voltage offset [V].
  S extra_resistance() const noexcept { return r_x_; }
  S offset_v() const noexcept { return d_; }
  ControllerCounters counters() const noexcept override { return counters_; }
  Estimates<S> estimates() const noexcept override {
    Estimates<S> e = observer_estimates(obs_);
    e.r_extra_ohm = r_x_;
    e.r0_ohm = obs_.model().r0_ohm + r_x_;
    e.offset_v = d_;
    return e;
  }

 private:
  EcmObserver<S> obs_;
  ChargeContext<S> ctx_;
  KdoConfig<S> cfg_;
  S g_r_ = 0, g_t_ = 0, g_d_ = 0, g_soc_ = 0, margin_ = 0;
  S r_x_ = 0, rate_ = 0, d_ = 0, i_ref_ = 0;
  std::uint32_t n_learn_ = 0;
  ControllerCounters counters_{};
};

}  // namespace krbms
