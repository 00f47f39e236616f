// K-AD ("K step with an augmented disturbance model"; issue 27): the K step
// on the believed ECM plus a model of what the believed ECM misses, identified
// online and used to predict the voltage before it reaches the limit.
//
// Why K-DO is not enough (issue 27, docs/near-oracle.md): K-DO takes the
// residual eK as an extra series resistance r_x and an offset d, both learned
// by first-order averages. When 4.20 V is reached while the polarization the
// believed model misses is still building (a cold or aged cell, a low SOC0, a
// higher-resistance cell), r_x lags the residual and the true voltage rises
// tens of mV above the limit (97 mV on RW9 S5 at 5 degC).
//
// The disturbance model (offset-free MPC's augmented disturbance, Pannocchia
// & Rawlings 2003; Maeder, Borrelli & Morari 2009): the residual is a linear
// system driven by the current the BMS applies,
//   eK(t) = dR0 I(t-1) + sum_j dR_j u_j(t) + d,
//   u_j(t) = a_j u_j(t-1) + (1 - a_j) I(t-1),  a_j = exp(-dt / tau_j),
// over four RC modes: the believed model's own two (tau_j = R_j,m C_j,m) and
// two extra ones at tau_extra1_mult and tau_extra2_mult times the believed
// fast pair's (3 and 10 by default; A48), with unknown extra resistances dR0,
// dR_j and a slow offset d (a wrong OCV, a biased SOC). The extra modes are
// there because a cold or aged cell's time constants are longer than the
// belief's (tau = R C and R rises; Plett, Battery Management Systems vol. 1,
// ch. 2): with the believed modes alone the filter put RW9's missed cold
// polarization (S3, SOC0 0.5) into the 330 s pair and predicted a rise that
// never came, holding the voltage 5-25 mV under the limit in CV (t80 1.034 x
// the oracle's; 1.007 with them). theta = (dR0, dR_1..dR_4, d) is estimated by
// a Kalman filter with a random-walk model (each resistance may drift by
// q_ohm2_per_s, as Arrhenius does while the cell warms), so the missed
// polarization is a state with its own dynamics, not a lagging average.
//
// The current: the largest I in [0, I_max] whose predicted true voltage stays
// at V_target - margin at the start of the interval (the ohmic jump) and at
// constant current over the next horizon_s (one control period at least):
//   V(t + n dt | I) = OCV(SOC_obs) + n dt dOCV/dQ I
//                     + a1^n V1 + (1 - a1^n) R1,m I + a2^n V2 + (1 - a2^n) R2,m I + (R0,m + dR0) I
//                     + sum_j dR_j [a_j^n u_j + (1 - a_j^n) I] + d,
// linear in I, so each n gives a bound (V_target - margin - a_n) / b_n. Its
// slope b_n is floored at r_floor_frac R0,m (no cell has a negative
// resistance; the split between dR0 and d is weakly identified at a constant
// current). The first step, before anything is identified, runs at
// soft_start_frac I_max: its response identifies dR0 at the onset. With
// uncertainty_k > 0 the aim is lowered by k standard deviations of each
// prediction, sqrt(c^T P c) (c: its coefficients of theta), found by two
// fixed-point passes (2 by default, A48: a chance constraint wide in the first
// seconds, before the missed polarization is identified, and narrow once it
// is; its trade-off: docs/near-oracle.md).
// Firmware rules: no heap, no exceptions, float or double, finite output in
// [0, I_max] for any input (a non-finite or non-positive-definite filter
// state restarts the filter from its prior).
#pragma once
#include <algorithm>
#include <cmath>
#include <cstdint>

#include "krbms/base/constants.hpp"
#include "krbms/control/kad_config.h"
#include "krbms/control/observer.hpp"

namespace krbms {

template <class S>
class KadController final : public Controller<S> {
 public:
  static constexpr int kM = 4;       ///< RC modes: the believed pairs 1, 2 and two extra
  static constexpr int kP = kM + 2;  ///< dR0, dR of each mode, d

  KadController(const EcmModel<S>& model, const ChargeContext<S>& ctx, const KadConfig<S>& cfg) noexcept
      : obs_(model, ctx.dt_s), ctx_(ctx), cfg_(cfg) {
    const S dt = ctx.dt_s;
    for (int i = 0; i < kP - 1; ++i) q_[i] = cfg.q_ohm2_per_s * dt;
    q_[kP - 1] = cfg.q_offset_v2_per_s * dt;
    r_var_ = cfg.sigma_v_volt * cfg.sigma_v_volt;
    // The aim moves below V_target with the square root of the configured
    // voltage noise, as K-DO's (a noisier reading moves the current more).
    margin_ = cfg.margin_v * std::sqrt(std::max(S(1), cfg.sigma_v_volt / S(paper::kSigmaV_v)));
    a_[0] = obs_.a1();
    a_[1] = obs_.a2();
    rm_[0] = model.r1_ohm;
    rm_[1] = model.r2_ohm;
    rm_[2] = rm_[3] = S(0);
    // The extra modes' time constants are multiples of the believed fast
    // pair's, tau_x = mult tau_1 (tau_1 = -dt / ln a_1; A48).
    const double tau1 = -static_cast<double>(dt) / std::log(static_cast<double>(a_[0]));
    const double mult[2] = {static_cast<double>(cfg.tau_extra1_mult), static_cast<double>(cfg.tau_extra2_mult)};
    for (int x = 0; x < 2; ++x)
      a_[2 + x] = mult[x] > 0 && tau1 > 0 ? static_cast<S>(std::exp(-static_cast<double>(dt) / (mult[x] * tau1))) : S(0);
    // The decays are fixed for a controller. A believed pair below
    // kLumpDecay is lumped into dR0 (learn(); A44); an extra mode below
    // kExtraDecay is dropped (A48); a mode that is off has its u held at 0.
    for (int j = 0; j < kM; ++j) on_[j] = a_[j] >= S(j < 2 ? kLumpDecay : kExtraDecay);
    steps_ahead_ = static_cast<int>(std::ceil(static_cast<double>(cfg_.horizon_s / dt) - 1e-9));
    if (steps_ahead_ < 1) steps_ahead_ = 1;
    if (steps_ahead_ > kMaxStepsAhead) steps_ahead_ = kMaxStepsAhead;
    reset();
  }

  static ConfigStatus check(const EcmModel<S>& model, const ChargeContext<S>& ctx, const KadConfig<S>& cfg) noexcept {
    const ConfigStatus s = check_model_context(model, ctx);
    if (s != ConfigStatus::kOk) return s;
    const S pos[] = {cfg.q_ohm2_per_s, cfg.q_offset_v2_per_s, cfg.prior_ohm, cfg.prior_offset_v, cfg.sigma_v_volt};
    for (S p : pos)
      if (!finite_positive(p)) return ConfigStatus::kBadParameter;
    const S unit[] = {cfg.soft_start_frac, cfg.r_floor_frac, cfg.soc_gain};
    for (S g : unit)
      if (!finite_positive(g) || g > S(1)) return ConfigStatus::kBadParameter;
    if (!std::isfinite(static_cast<double>(cfg.margin_v)) || cfg.margin_v < S(0)) return ConfigStatus::kBadParameter;
    if (!std::isfinite(static_cast<double>(cfg.horizon_s)) || cfg.horizon_s < S(0) || cfg.horizon_s > S(3600))
      return ConfigStatus::kBadParameter;
    if (!std::isfinite(static_cast<double>(cfg.uncertainty_k)) || cfg.uncertainty_k < S(0) || cfg.uncertainty_k > S(10))
      return ConfigStatus::kBadParameter;
    for (S m : {cfg.tau_extra1_mult, cfg.tau_extra2_mult})
      if (!std::isfinite(static_cast<double>(m)) || m < S(0) || m > S(1000)) return ConfigStatus::kBadParameter;
    return ConfigStatus::kOk;
  }

  void reset() noexcept override {
    obs_.reset();
    restart_filter();
    for (S& u : u_) u = S(0);
    i_prev_ = S(0);
    started_ = false;
    counters_ = {};
  }

  StepResult<S> step(const Measurement<S>& m) noexcept override {
    StepResult<S> out;
    if (!admit_reading(m, counters_, out)) {
      obs_.propagate(S(0));
      advance_features(S(0));
      return out;
    }
    const S ek = m.v_volt - obs_.predict_voltage(m.soc);
    learn(ek);
    obs_.correct(m.soc, cfg_.soc_gain);
    const S i = choose_current();
    const S ik_model = obs_.k_current(ctx_.v_target_volt);
    if (i >= ctx_.i_max_amp) out.flags |= kFlagIkSatHigh;
    if (!(i > S(0))) out.flags |= kFlagIkSatLow;
    obs_.propagate(i);
    advance_features(i);
    started_ = true;
    out.current_a = i;
    out.i_k_a = clamp_safe(ik_model, S(0), ctx_.i_max_amp);
    out.r_a = i - out.i_k_a;  // the correction relative to the plain K step
    out.ek_v = ek;
    out.soc_obs = obs_.soc();
    return out;
  }

  /// The identified extra resistances dR0, dR_1..dR_4 (the believed pairs,
  /// then the extra modes) [Ohm] and offset d [V]: kP values.
  const S* theta() const noexcept { return th_; }
  S extra_resistance() const noexcept {
    S r = th_[0];
    for (int j = 1; j <= kM; ++j) r += th_[j];
    return r;
  }
  S offset_v() const noexcept { return th_[kP - 1]; }
  ControllerCounters counters() const noexcept override { return counters_; }
  Estimates<S> estimates() const noexcept override {
    Estimates<S> e = observer_estimates(obs_);
    e.r_extra_ohm = extra_resistance();
    e.r0_ohm = obs_.model().r0_ohm + th_[0];
    e.offset_v = th_[kP - 1];
    return e;
  }

 private:
  static constexpr int kMaxStepsAhead = 3600;
  /// Bounds kept between the uncertainty passes (a horizon below this many steps).
  static constexpr int kCachedBounds = 16;
  /// Below this per-step decay exp(-dt / (R_j C_j)) an RC pair's extra
  /// resistance is lumped into dR0 (see learn(); A44): a pair then reaches more
  /// than 25 % of its steady state within one step. At the paper's 1 s every
  /// built-in cell's believed pairs are above it in every scenario (the
  /// fastest, RW13's 4.2 s in S5, has 0.79): there nothing changes.
  static constexpr double kLumpDecay = 0.75;
  /// An extra mode whose per-step decay is below this is dropped (A48): it
  /// would charge by more than 10 % within one step and be nearly collinear
  /// with dR0. At the paper's 1 s no built-in cell drops one; at 10 s the
  /// 3 tau_1 mode of RW9 (39 s, decay 0.77) is dropped, which kept its S3 t80
  /// at 1.02 x the oracle's instead of 1.13 (docs/near-oracle.md).
  static constexpr double kExtraDecay = 0.9;

  void restart_filter() noexcept {
    for (int i = 0; i < kP; ++i) {
      th_[i] = S(0);
      for (int j = 0; j < kP; ++j) p_[i][j] = S(0);
    }
    for (int i = 0; i < kP - 1; ++i) p_[i][i] = cfg_.prior_ohm * cfg_.prior_ohm;
    p_[kP - 1][kP - 1] = cfg_.prior_offset_v * cfg_.prior_offset_v;
  }

  /// The Kalman update of theta on this residual (features: the current of
  /// the last interval, the two filtered currents, 1).
  void learn(S ek) noexcept {
    // An RC pair whose per-step decay a_j is below kLumpDecay charges mostly
    // within one control period: its filtered current u_j is then nearly the
    // current itself, so dR_j and dR0 are not separable from the data and a
    // filter that tries swings between them (at dt 10 s RW13's dR0 went to
    // -0.078 Ohm, dR1 to +0.096, and the current to bang-bang between 0 and
    // I_max). Such a pair's extra resistance is lumped into dR0 (A44).
    // (A lumped pair's u_j is held at 0 by advance_features.)
    S h[kP];
    h[0] = i_prev_;
    for (int j = 0; j < kM; ++j) h[1 + j] = u_[j];
    h[kP - 1] = S(1);
    for (int i = 0; i < kP; ++i) p_[i][i] += q_[i];
    S ph[kP];
    S s = r_var_, pred = S(0);
    for (int i = 0; i < kP; ++i) {
      S acc = S(0);
      for (int j = 0; j < kP; ++j) acc += p_[i][j] * h[j];
      ph[i] = acc;
      s += h[i] * acc;
      pred += h[i] * th_[i];
    }
    const S innov = ek - pred;
    if (!(s > S(0)) || !std::isfinite(static_cast<double>(innov))) {
      restart_filter();
      return;
    }
    bool ok = true;
    for (int i = 0; i < kP; ++i) {
      th_[i] += ph[i] / s * innov;
      for (int j = 0; j < kP; ++j) p_[i][j] -= ph[i] * ph[j] / s;
      ok = ok && std::isfinite(static_cast<double>(th_[i])) && p_[i][i] > S(0);
    }
    if (!ok) restart_filter();
  }

  /// The predicted voltage's standard deviation from theta's covariance:
  /// sqrt(c^T P c), c the prediction's coefficients of theta.
  S predicted_sd(const S (&c)[kP]) const noexcept {
    S v = S(0);
    for (int i = 0; i < kP; ++i) {
      S row = S(0);
      for (int j = 0; j < kP; ++j) row += p_[i][j] * c[j];
      v += c[i] * row;
    }
    return v > S(0) ? std::sqrt(v) : S(0);
  }

  /// The largest current whose predicted true voltage, raised by
  /// uncertainty_k of its standard deviations, stays at the aim: the linear
  /// bounds first, then twice the same with the aim lowered by k sd at the
  /// current found (the sd depends on the current through the coefficients).
  S choose_current() const noexcept {
    const EcmModel<S>& md = obs_.model();
    const S soc = obs_.soc(), ocv = md.ocv(soc), v1 = obs_.v1(), v2 = obs_.v2();
    const S* const th = th_;
    const S b_floor = cfg_.r_floor_frac * md.r0_ohm;
    const S soc_up = std::min(S(1), soc + S(0.01));
    const S docv_per_step = soc_up > soc ? (md.ocv(soc_up) - ocv) / (soc_up - soc) * ctx_.dt_s /
                                               (S(phys::kSecondsPerHour) * md.q_ah)
                                         : S(0);
    // The bounds' (a, b) do not depend on the pass: made once and kept for a
    // horizon of up to kCachedBounds - 1 steps (every 1 s horizon), made again
    // in each pass beyond it. The same values in the same order either way.
    S cache_a[kCachedBounds], cache_b[kCachedBounds];
    const bool cached = steps_ahead_ < kCachedBounds;
    S an[kM] = {};
    auto make_bounds = [&](auto&& use) {
      // The start of the interval: the ohmic jump on the present polarization.
      {
        S a = ocv + v1 + v2;
        for (int j = 0; j < kM; ++j) a += th[1 + j] * u_[j];
        use(0, a + th[kP - 1], md.r0_ohm + th[0]);
      }
      // Constant current over the horizon (SOC moves by I dt / Q per step).
      for (int j = 0; j < kM; ++j) an[j] = S(1);
      for (int n = 1; n <= steps_ahead_; ++n) {
        for (int j = 0; j < kM; ++j) an[j] *= a_[j];
        S a = ocv + an[0] * v1 + an[1] * v2;
        for (int j = 0; j < kM; ++j) a += th[1 + j] * an[j] * u_[j];
        a += th[kP - 1];
        S b = md.r0_ohm + th[0];
        for (int j = 0; j < kM; ++j) b += (S(1) - an[j]) * (rm_[j] + th[1 + j]);
        b += docv_per_step * static_cast<S>(n);
        use(n, a, b);
      }
    };
    S sd_start = S(0), sd_end = S(0), best = ctx_.i_max_amp;
    const int passes = cfg_.uncertainty_k > S(0) ? 3 : 1;
    for (int pass = 0; pass < passes; ++pass) {
      best = ctx_.i_max_amp;
      auto bound = [&](int n, S a, S b) {
        if (cached && pass == 0) {
          cache_a[n] = a;
          cache_b[n] = b;
        }
        b = std::max(b, b_floor);
        const S sd = n == steps_ahead_ ? sd_end : sd_start;
        best = std::min(best, (margin_aim() - cfg_.uncertainty_k * sd - a) / b);
      };
      if (cached && pass > 0)
        for (int n = 0; n <= steps_ahead_; ++n) bound(n, cache_a[n], cache_b[n]);
      else
        make_bounds(bound);
      if (!started_) best = std::min(best, cfg_.soft_start_frac * ctx_.i_max_amp);
      best = clamp_safe(best, S(0), ctx_.i_max_amp);
      if (pass + 1 < passes) {  // the aim of the next pass: k sd at the current found
        S cs[kP], ce[kP];
        cs[0] = ce[0] = best;
        for (int j = 0; j < kM; ++j) {
          cs[1 + j] = u_[j];
          ce[1 + j] = an[j] * u_[j] + (S(1) - an[j]) * best;
        }
        cs[kP - 1] = ce[kP - 1] = S(1);
        sd_start = predicted_sd(cs);
        sd_end = predicted_sd(ce);
      }
    }
    return best;
  }

  S margin_aim() const noexcept { return ctx_.v_target_volt - margin_; }

  void advance_features(S i) noexcept {
    for (int j = 0; j < kM; ++j) u_[j] = on_[j] ? a_[j] * u_[j] + (S(1) - a_[j]) * i : S(0);  // a lumped pair: no feature (learn())
    i_prev_ = i;
  }

  EcmObserver<S> obs_;
  ChargeContext<S> ctx_;
  KadConfig<S> cfg_;
  S th_[kP] = {}, p_[kP][kP] = {}, q_[kP] = {};
  S r_var_ = 0, margin_ = 0, i_prev_ = 0;
  S u_[kM] = {}, a_[kM] = {}, rm_[kM] = {};
  bool on_[kM] = {};
  int steps_ahead_ = 1;
  bool started_ = false;
  ControllerCounters counters_{};
};

}  // namespace krbms
