// EKF re-identification baseline (issue 6): the classical remedy for a wrong
// ECM, after Plett, "Extended Kalman filtering for battery management
// systems of LiPB-based HEV battery packs", J. Power Sources 134 (2004),
// part 2 (modeling and identification) and part 3 (state and parameter
// estimation; the joint EKF of section 4).
//
// A joint EKF on the augmented state x = [SOC, V1, V2, R0] of the believed
// 2-RC model, R0 a random walk:
//   SOC(t+1) = SOC(t) + I dt / (3600 Q_m)
//   Vj(t+1)  = a_j Vj(t) + (1 - a_j) R_j,m I,   a_j = exp(-dt / (R_j,m C_j,m))
//   R0(t+1)  = R0(t) + w_R
// observed through the terminal voltage and the BMS's SOC estimate,
//   y = [V, SOC_read] = [OCV_m(SOC) + I_prev R0 + V1 + V2, SOC] + v,
// with the linearization H = [[dOCV/dSOC, 1, 1, I_prev], [1, 0, 0, 0]].
// The K step then inverts the re-identified model:
//   I = [V_target - OCV_m(SOC^) - V1^ - V2^] / R0^, clipped to [0, I_max].
// R1, C1, R2, C2, Q and the OCV stay the believed ones: with only the terminal
// voltage, R0 and the RC resistances are not separately observable at the
// near-constant currents of a charge (Plett 2004 part 3 notes the joint
// filter's parameter estimates need excitation), so R0^ becomes an effective
// series resistance that absorbs the RC mismatch in quasi-steady state.
//
// Covariances (OPEN A39, docs/assumptions.md): measurement noise from the
// sensor model (sigma_V, sigma_SOC), process noise tuned on held-out seeds
// (`krbms tune-ekf`). Joseph-form covariance update for numerical safety;
// the state is projected back onto physical bounds after each update.
#pragma once
#include <cmath>

#include <Eigen/Core>

#include "krbms/base/constants.hpp"
#include "krbms/control/controller.hpp"
#include "krbms/control/ekf_config.h"
#include "krbms/base/rc.hpp"

namespace krbms {

template <class S>
class EkfController final : public Controller<S> {
 public:
  using Vec = Eigen::Matrix<S, 4, 1>;
  using Mat = Eigen::Matrix<S, 4, 4>;

  EkfController(const EcmModel<S>& model, const ChargeContext<S>& ctx, const EkfConfig<S>& cfg) noexcept
      : m_(model), ctx_(ctx), cfg_(cfg) {
    a1_ = rc_decay(m_.r1_ohm, m_.c1_farad, ctx.dt_s);
    a2_ = rc_decay(m_.r2_ohm, m_.c2_farad, ctx.dt_s);
    g_ = ctx.dt_s / (S(phys::kSecondsPerHour) * m_.q_ah);
    reset();
  }

  static ConfigStatus check(const EcmModel<S>& model, const ChargeContext<S>& ctx, const EkfConfig<S>& cfg) noexcept {
    const ConfigStatus s = check_model_context(model, ctx);
    if (s != ConfigStatus::kOk) return s;
    const S pos[] = {cfg.sigma_v_volt, cfg.sigma_soc, cfg.q_soc,     cfg.q_v_volt,    cfg.q_r0_frac,
                     cfg.p0_soc,       cfg.p0_v_volt, cfg.p0_r0_frac, cfg.r0_min_frac, cfg.r0_max_frac};
    for (S v : pos)
      if (!finite_positive(v)) return ConfigStatus::kBadParameter;
    if (!(cfg.r0_min_frac < S(1) && cfg.r0_max_frac > S(1))) return ConfigStatus::kBadParameter;
    return ConfigStatus::kOk;
  }

  void reset() noexcept override {
    started_ = false;
    x_.setZero();
    x_[3] = m_.r0_ohm;
    p_.setZero();
    p_(0, 0) = cfg_.p0_soc * cfg_.p0_soc;
    p_(1, 1) = p_(2, 2) = cfg_.p0_v_volt * cfg_.p0_v_volt;
    p_(3, 3) = sq(cfg_.p0_r0_frac * m_.r0_ohm);
    i_prev_ = S(0);
    counters_ = {};
  }

  StepResult<S> step(const Measurement<S>& m) noexcept override {
    StepResult<S> out;
    if (!admit_reading(m, counters_, out)) {
      predict(S(0));
      return out;
    }
    if (!started_) {  // the cell at rest at the first reading
      x_[0] = clamp_safe(m.soc, S(0), S(1));
      started_ = true;
    }
    const S v_pred = m_.ocv(x_[0]) + i_prev_ * x_[3] + x_[1] + x_[2];
    out.ek_v = m.v_volt - v_pred;  // the same causal residual as K-R, before the update
    update(m.v_volt - v_pred, m.soc - x_[0]);
    const S r0 = x_[3];
    const S ik_model = (ctx_.v_target_volt - m_.ocv(x_[0]) - x_[1] - x_[2]) / m_.r0_ohm;
    const S i_raw = (ctx_.v_target_volt - m_.ocv(x_[0]) - x_[1] - x_[2]) / r0;
    if (i_raw > ctx_.i_max_amp) out.flags |= kFlagIkSatHigh;
    if (!(i_raw >= S(0))) out.flags |= kFlagIkSatLow;
    const S i = clamp_safe(i_raw, S(0), ctx_.i_max_amp);
    predict(i);
    out.current_a = i;
    out.i_k_a = clamp_safe(ik_model, S(0), ctx_.i_max_amp);
    out.r_a = i - out.i_k_a;  // the correction relative to the plain K step
    out.soc_obs = x_[0];
    return out;
  }

  /// The re-identified series resistance R0^ [Ohm] (after the last update).
  S r0_estimate() const noexcept { return x_[3]; }
  const Vec& state() const noexcept { return x_; }
  const Mat& covariance() const noexcept { return p_; }
  ControllerCounters counters() const noexcept override { return counters_; }
  Estimates<S> estimates() const noexcept override {
    Estimates<S> e;
    e.soc = x_[0];
    e.v_rc1_volt = x_[1];
    e.v_rc2_volt = x_[2];
    e.r0_ohm = x_[3];
    e.r_extra_ohm = x_[3] - m_.r0_ohm;
    return e;
  }

 private:
  static S sq(S v) noexcept { return v * v; }

  void predict(S i) noexcept {
    x_[0] = clamp_safe(x_[0] + g_ * i, S(0), S(1));
    x_[1] = rc_step(x_[1], a1_, m_.r1_ohm, i);
    x_[2] = rc_step(x_[2], a2_, m_.r2_ohm, i);
    // P <- F P F^T + Q with F = diag(1, a1, a2, 1).
    const S f[4] = {S(1), a1_, a2_, S(1)};
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 4; ++c) p_(r, c) *= f[r] * f[c];
    p_(0, 0) += sq(cfg_.q_soc);
    p_(1, 1) += sq(cfg_.q_v_volt);
    p_(2, 2) += sq(cfg_.q_v_volt);
    p_(3, 3) += sq(cfg_.q_r0_frac * m_.r0_ohm);
    i_prev_ = i;
  }

  /// Measurement update with innovations (V, SOC); keeps the prior when the
  /// innovation covariance is not positive or the result is not finite.
  void update(S innov_v, S innov_soc) noexcept {
    Eigen::Matrix<S, 2, 4> h;
    h << m_.ocv.slope(x_[0]), S(1), S(1), i_prev_, S(1), S(0), S(0), S(0);
    const Eigen::Matrix<S, 4, 2> pht = p_ * h.transpose();
    Eigen::Matrix<S, 2, 2> s = h * pht;
    s(0, 0) += sq(cfg_.sigma_v_volt);
    s(1, 1) += sq(cfg_.sigma_soc);
    const S det = s(0, 0) * s(1, 1) - s(0, 1) * s(1, 0);
    if (!(det > S(0)) || !std::isfinite(static_cast<double>(det))) {
      ++counters_.refit_failures;
      return;
    }
    Eigen::Matrix<S, 2, 2> s_inv;
    s_inv << s(1, 1) / det, -s(0, 1) / det, -s(1, 0) / det, s(0, 0) / det;
    const Eigen::Matrix<S, 4, 2> k = pht * s_inv;
    const Eigen::Matrix<S, 2, 1> innov(innov_v, innov_soc);
    const Vec x_new = x_ + k * innov;
    const Mat ikh = Mat::Identity() - k * h;
    Eigen::Matrix<S, 2, 2> r = Eigen::Matrix<S, 2, 2>::Zero();
    r(0, 0) = sq(cfg_.sigma_v_volt);
    r(1, 1) = sq(cfg_.sigma_soc);
    Mat p_new = ikh * p_ * ikh.transpose() + k * r * k.transpose();  // Joseph form
    p_new = S(0.5) * (p_new + p_new.transpose());
    if (!x_new.allFinite() || !p_new.allFinite()) {
      ++counters_.refit_failures;
      return;
    }
    x_ = x_new;
    p_ = p_new;
    x_[0] = clamp_safe(x_[0], S(0), S(1));
    x_[3] = clamp_safe(x_[3], cfg_.r0_min_frac * m_.r0_ohm, cfg_.r0_max_frac * m_.r0_ohm);
  }

  EcmModel<S> m_;
  ChargeContext<S> ctx_;
  EkfConfig<S> cfg_;
  S a1_ = 0, a2_ = 0, g_ = 0;
  bool started_ = false;
  Vec x_;
  Mat p_;
  S i_prev_ = 0;
  ControllerCounters counters_{};
};

}  // namespace krbms
