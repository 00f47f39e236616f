// K-R (spec §5.4) and its ablation variants (spec §5.5).
//
// Each 1 s step: (i) read V, I, T, SOC; (ii) V_model(t|t-1) from the previous
// observer state and the previously applied current; (iii) eK = V_meas -
// V_model; (iv) R = clip(phi(f) . w2, +-R_max); (v) I_K from the current
// observer state; (vi) I = clip(sat(I_K) + R, 0, I_max); (vii) propagate the
// observer under the applied I; (viii) buffer (f, y = clip(-eK/R_int,m,
// +-R_max)) and refit w2 every `refit_every` steps by ridge on the last
// `window` samples.
//
// Head::kReservoir: phi(f) = ReLU(W f), W fixed 16x8 Xavier-uniform from a
// fixed seed (KR_full). Head::kLinear: phi(f) = f (KR_linear, 8 weights).
// A feature mask zeroes features for KR_no_cross / KR_no_SOH.
//
// The ridge normal equations are kept as sliding sufficient statistics,
// G = sum_window phi phi^T and b = sum_window phi y: each step adds the new
// sample and removes the one leaving the window (its phi recomputed from the
// stored base quantities), so a refit is one 16x16 LDL^T factorization and
// two triangular solves (ridge_solve_packed). The result equals ridge_solve()
// on the window up to rounding (tested); the add/remove rounding drift is
// bounded by about 2 n_steps eps max|phi|^2, far below lambda for any charge
// length.
#pragma once
#include <Eigen/Core>
#include <cmath>
#include <cstdint>
#include <cstring>

#include "krbms/base/constants.hpp"
#include "krbms/control/kr_config.h"
#include "krbms/control/observer.hpp"
#include "krbms/control/ridge.hpp"
#include "krbms/base/splitmix.hpp"

namespace krbms {

enum class KrHead { kReservoir, kLinear };

template <class S, KrHead kHead>
class KrController final : public Controller<S> {
 public:
  static constexpr int kF = paper::kFeatures;
  static constexpr int kN = kHead == KrHead::kReservoir ? paper::kReservoirUnits : paper::kFeatures;
  static constexpr int kMaxWindow = paper::kWindow;
  static constexpr int kMaxGateWindow = 8;
  /// Largest |scaled feature| a sample may have to be learned from.
  static constexpr double kMaxFeatureAbs = 1e3;
  using Features = Eigen::Matrix<S, kF, 1>;
  using Hidden = Eigen::Matrix<S, kN, 1>;
  /// The four measured quantities every feature is built from: the scaled
  /// eK, temperature, SOC and dT/dt. The window stores these (half the bytes
  /// of f); assemble() rebuilds f from them bit-identically.
  static constexpr int kBase = 4;
  using Base = Eigen::Matrix<S, kBase, 1>;

  KrController(const EcmModel<S>& model, const ChargeContext<S>& ctx, const KrConfig<S>& cfg) noexcept
      : obs_(model, ctx.dt_s), ctx_(ctx), cfg_(cfg) {
    // Reciprocals of the fixed scales: the step multiplies (a division has
    // about five times a multiplication's latency, on the step's critical path).
    inv_ek_scale_ = S(1) / cfg_.ek_scale_v;
    inv_temp_scale_ = S(1) / cfg_.temp_scale_k;
    inv_dtdt_scale_ = S(1) / (ctx_.dt_s * cfg_.dtdt_scale_k_per_s);
    inv_r0_ = S(1) / model.r0_ohm;
    init_reservoir();
    reset();
  }

  static ConfigStatus check(const EcmModel<S>& model, const ChargeContext<S>& ctx, const KrConfig<S>& cfg) noexcept {
    const ConfigStatus s = check_model_context(model, ctx);
    if (s != ConfigStatus::kOk) return s;
    if (!finite_positive(cfg.lambda) || cfg.lambda > S(kKrMaxLambda) || !finite_positive(cfg.r_max_a) || !finite_positive(cfg.ek_scale_v) ||
        !finite_positive(cfg.temp_scale_k) || !finite_positive(cfg.dtdt_scale_k_per_s) ||
        !std::isfinite(static_cast<double>(cfg.temp_center_c)) || cfg.window < 1 || cfg.window > kMaxWindow ||
        cfg.refit_every < 1 || cfg.gate_window < 1 || cfg.gate_window > kMaxGateWindow || !finite_positive(cfg.gate_tau_v) ||
        !finite_positive(cfg.gate_tau_soh) || !std::isfinite(static_cast<double>(cfg.gate_theta_v)) ||
        !std::isfinite(static_cast<double>(cfg.gate_soh_th)))
      return ConfigStatus::kBadParameter;
    return ConfigStatus::kOk;
  }

  void reset() noexcept override {
    obs_.reset();
    w2_.setZero();
    gram_.setZero();
    rhs_.setZero();
    base_buf_.setZero();
    y_buf_.setZero();
    head_ = 0;
    filled_ = 0;
    since_refit_ = 0;
    t_prev_c_ = S(0);
    have_t_prev_ = false;
    for (auto& e : ek2_buf_) e = S(0);
    ek2_sum_ = S(0);
    last_gate_ = S(1);
    ek2_head_ = ek2_filled_ = 0;
    counters_ = {};
  }

  /// The causal residual alone (for tests and diagnostics): eK(t) given the
  /// state left by the previous step. Does not change the state.
  S peek_residual(const Measurement<S>& m) const noexcept {
    EcmObserver<S> copy = obs_;
    return m.v_volt - copy.predict_voltage(m.soc);
  }

  StepResult<S> step(const Measurement<S>& m) noexcept override {
#if KRBMS_AVX_DISPATCH
    if (simd::avx()) return step_avx(m);
#endif
    return step_body(m);
  }

#if KRBMS_AVX_DISPATCH
  /// The whole step compiled for AVX (simd.hpp), every call in it inlined
  /// (flatten) but the refit's: the AVX kernels of the reservoir and the
  /// window update then sit inside the step instead of behind calls, and f
  /// and h need not pass through memory to reach them. The same IEEE
  /// operations in the same order as step_body in the baseline form (no FMA:
  /// AVX has none; VEX encodings of the same SSE2 operations elsewhere), so
  /// the same bits (tested: whole charges traced with AVX on and off).
  /// `krbms bench --quick --cpu 1`: 105-111 ns a K-R step against 117-118
  /// for the baseline step calling the AVX kernels.
  KRBMS_TARGET_AVX __attribute__((flatten)) StepResult<S> step_avx(const Measurement<S>& m) noexcept {
    return step_body(m);
  }
#endif

  /// The step of the file comment, (i)-(viii).
  __attribute__((always_inline)) inline StepResult<S> step_body(const Measurement<S>& m) noexcept {
    StepResult<S> out;
    if (!admit_reading(m, counters_, out)) {
      obs_.propagate(S(0));
      have_t_prev_ = false;
      return out;
    }
    const S ek = m.v_volt - obs_.predict_voltage(m.soc);             // (ii)-(iii)
    const Base b = base(m, ek);
    const Features f = assemble(b);
    t_prev_c_ = m.temp_c;
    have_t_prev_ = true;
    // A sample enters the learning only with every scaled feature finite and
    // within +-kMaxFeatureAbs (with the default scales: |eK| <= 1.58 V, far
    // beyond any model mismatch): a sensor glitch of 1e30 V would otherwise
    // swamp the sliding Gram statistics for good.
    const bool usable = within_feature_bound(f);
    KRBMS_HOT_ALIGN Hidden h;
    if (usable) phi_to(f, h);
    else h.setZero();
    S r = usable ? h.dot(w2_) : S(0);                                // (iv)
    if (!std::isfinite(static_cast<double>(r))) r = S(0);
    if (r > cfg_.r_max_a || r < -cfg_.r_max_a) {
      r = r > 0 ? cfg_.r_max_a : -cfg_.r_max_a;
      out.flags |= kFlagRClamped;
    }
    if (cfg_.gate) r *= gate_factor(ek, usable);
    obs_.correct(m.soc);
    const S ik_raw = obs_.k_current(ctx_.v_target_volt);              // (v)
    if (ik_raw > ctx_.i_max_amp) out.flags |= kFlagIkSatHigh;
    if (!(ik_raw >= S(0))) out.flags |= kFlagIkSatLow;
    const S ik = cfg_.saturate_ik_first ? clamp_safe(ik_raw, S(0), ctx_.i_max_amp) : ik_raw;
    const S i = clamp_safe(ik + r, S(0), ctx_.i_max_amp);             // (vi)
    obs_.propagate(i);                                                // (vii)
    if (usable) {                                                     // (viii)
      S y = -ek * inv_r0_;
      y = clamp_safe(y, -cfg_.r_max_a, cfg_.r_max_a);
      if (cfg_.on_sample) cfg_.on_sample(cfg_.on_sample_ctx, f.data(), y);
      if (cfg_.learn) {
        push(b, h, y);
        if (++since_refit_ >= cfg_.refit_every) {
          since_refit_ = 0;
          out.flags |= kFlagRefit;
          if (!refit()) out.flags |= kFlagRefitFailed;
        }
      }
    }
    out.current_a = i;
    out.i_k_a = clamp_safe(ik_raw, S(0), ctx_.i_max_amp);
    out.r_a = r;
    out.ek_v = ek;
    out.soc_obs = obs_.soc();
    return out;
  }

  /// Ridge refit of w2 on the buffered window. An ill-conditioned window --
  /// the factorization fails, the result is not finite, or it breaks the
  /// bound |w| <= |b| / lambda that holds exactly for (G + lambda I) w = b
  /// with G positive semi-definite (so the rounded statistics have drifted) --
  /// is retried once on statistics rebuilt from the window itself; if that
  /// fails too, the previous weights are kept and a failure is counted.
  // noinline: kept out of step_avx's flattening (a tenth of the steps; the
  // solver is 13 KB of unrolled code, which would sit in the step twice).
  __attribute__((noinline)) bool refit() noexcept {
    ++counters_.refits;
    if (solve_window()) return true;
    rebuild_statistics();
    if (solve_window()) return true;
    ++counters_.refit_failures;
    return false;
  }

  /// The buffered window as (Phi, y) with unfilled rows zero, for reference
  /// solvers (tests) and offline fits.
  void window(WindowMatrix<S, kMaxWindow, kN>& phi_out, Eigen::Matrix<S, kMaxWindow, 1>& y_out) const noexcept {
    phi_out.setZero();
    y_out.setZero();
    for (int r = 0; r < filled_; ++r) {
      phi_out.row(r) = phi(assemble(base_buf_.row(r).transpose())).transpose();
      y_out[r] = y_buf_[r];
    }
  }

  /// Every |f_k| <= kMaxFeatureAbs (so every f_k finite: NaN and infinity
  /// fail the comparison): one vector comparison.
  static bool within_feature_bound(const Features& f) noexcept {
    return (f.array().abs() <= S(kMaxFeatureAbs)).all();
  }

  /// The feature vector f(t) (scaled, masked) for a measurement and residual.
  Features features(const Measurement<S>& m, S ek) const noexcept { return assemble(base(m, ek)); }

  /// The scaled (eK, T, SOC, dT/dt) of a measurement and residual.
  Base base(const Measurement<S>& m, S ek) const noexcept {
    Base b;
    b << ek * inv_ek_scale_, (m.temp_c - cfg_.temp_center_c) * inv_temp_scale_, clamp_safe(m.soc, S(0), S(1)),
        have_t_prev_ ? (m.temp_c - t_prev_c_) * inv_dtdt_scale_ : S(0);
    return b;
  }

  /// f = [e, e^2, T, SOC, e SOC, SOH, T e, dT/dt] from the base quantities, masked.
  Features assemble(const Base& b) const noexcept {
    const S e = b[0], t = b[1], soc = b[2], dtdt = b[3];
    Features f;
    f << e, e * e, t, soc, e * soc, ctx_.soh_est, t * e, dtdt;
    if ((cfg_.feature_mask & 0xFFu) != 0xFFu)  // KR_full has every feature: one predictable branch
      for (int k = 0; k < kF; ++k)
        if (!(cfg_.feature_mask & (1u << k))) f[k] = S(0);
    return f;
  }

  Hidden phi(const Features& f) const noexcept {
    KRBMS_HOT_ALIGN Hidden h;
    phi_to(f, h);
    return h;
  }
  /// phi(f) written into h (no copy of a returned vector on the step's path).
  void phi_to(const Features& f, Hidden& h) const noexcept {
    if constexpr (kHead == KrHead::kReservoir) {
#if KRBMS_AVX_DISPATCH
      if (simd::avx()) {
        reservoir_relu_avx<S, kN, kF>(w_res_.data(), f.data(), h.data());
        return;
      }
#endif
      h = w_res_.lazyProduct(f).cwiseMax(S(0));  // coefficient-wise: inlined, no GEMV call
    } else {
      h = f;
    }
  }

  const Hidden& weights() const noexcept { return w2_; }
  /// The gate's value at the last step (1 when gating is off).
  S last_gate() const noexcept { return last_gate_; }
  /// Replaces w2 (the frozen cross-cell controller; tests).
  void set_weights(const Hidden& w) noexcept { w2_ = w; }
  const Eigen::Matrix<S, kN, kF>& reservoir() const noexcept { return w_res_; }
  const KrConfig<S>& config() const noexcept { return cfg_; }
  ControllerCounters counters() const noexcept override { return counters_; }
  Estimates<S> estimates() const noexcept override {
    Estimates<S> e = observer_estimates(obs_);
    if (cfg_.gate) e.gate = last_gate_;
    return e;
  }

 private:
  void init_reservoir() noexcept {
    if constexpr (kHead == KrHead::kReservoir) {
      // Xavier/Glorot uniform (Glorot & Bengio 2010): U(-a, a), a = sqrt(6/(fan_in + fan_out)).
      const double a = std::sqrt(6.0 / (kF + kN));
      std::uint64_t x = cfg_.reservoir_seed;
      for (int r = 0; r < kN; ++r)
        for (int c = 0; c < kF; ++c) {
          const double u = static_cast<double>(splitmix64(x) >> 11) * 0x1.0p-53;  // [0, 1)
          w_res_(r, c) = static_cast<S>((2.0 * u - 1.0) * a);
        }
    } else {
      w_res_.setZero();
    }
  }

  /// One LDL^T solve of the packed statistics; w2 changes only on success.
  bool solve_window() noexcept {
    Hidden sol;
    if (!ridge_solve_packed<S, kN>(gram_.data(), cfg_.lambda, rhs_.data(), sol.data())) return false;
    if (!(sol.squaredNorm() * cfg_.lambda * cfg_.lambda <= S(4) * rhs_.squaredNorm())) return false;
    w2_ = sol;
    return true;
  }

  /// G and b recomputed from the filled rows of the window.
  void rebuild_statistics() noexcept {
    gram_.setZero();
    rhs_.setZero();
    const Hidden zero = Hidden::Zero();
    for (int r = 0; r < filled_; ++r) {
      const Hidden h = phi(assemble(base_buf_.row(r).transpose()));
      update_statistics(h, y_buf_[r], zero, S(0));
    }
  }

  /// The product of the two logistic gates; updates the |eK| RMS window.
  S gate_factor(S ek, bool usable) noexcept {
    if (usable) {
      ek2_sum_ -= ek2_buf_[ek2_head_];
      ek2_buf_[ek2_head_] = ek * ek;
      ek2_sum_ += ek * ek;
      ek2_head_ = (ek2_head_ + 1) % cfg_.gate_window;
      if (ek2_filled_ < cfg_.gate_window) ++ek2_filled_;
    }
    const S rms = ek2_filled_ > 0 ? std::sqrt(std::fmax(ek2_sum_, S(0)) / S(ek2_filled_)) : S(0);
    last_gate_ = logistic((rms - cfg_.gate_theta_v) / cfg_.gate_tau_v) *
                 logistic((cfg_.gate_soh_th - ctx_.soh_est) / cfg_.gate_tau_soh);
    return last_gate_;
  }
  static S logistic(S x) noexcept { return S(1) / (S(1) + std::exp(-x)); }

  /// G += h h^T - o o^T on the stored (lower, pair-packed) part and
  /// b += h y - o y_o: packed_rank2_update_rhs, the arithmetic of
  /// G(i, j) += h_i h_j - o_i o_j and b_i += h_i y - o_i y_o per entry, in
  /// vectors (o = 0, y_o = 0 adds h alone: h y - 0 is h y exactly).
  void update_statistics(const Hidden& h, S y, const Hidden& o, S y_o) noexcept {
#if !defined(EIGEN_DONT_VECTORIZE)  // the scalar build's plain loop needs no alignment
    static_assert(alignof(decltype(gram_)) >= 16, "aligned storage");
#endif
    packed_rank2_update_rhs<S, kN>(gram_.data(), rhs_.data(), h.data(), o.data(), y, y_o);
  }

  void push(const Base& b, const Hidden& h, S y) noexcept {
    const int win = cfg_.window;
    KRBMS_HOT_ALIGN Hidden h_old;
    S y_old = S(0);
    if (filled_ == win) {  // the oldest sample leaves the window
      phi_to(assemble(base_buf_.row(head_).transpose()), h_old);
      y_old = y_buf_[head_];
    } else {  // filling: the same arithmetic with a zero sample leaving
      h_old.setZero();
    }
    update_statistics(h, y, h_old, y_old);
    base_buf_.row(head_) = b.transpose();
    y_buf_[head_] = y;
    head_ = (head_ + 1) % win;
    if (filled_ < win) ++filled_;
  }

  EcmObserver<S> obs_;
  ChargeContext<S> ctx_;
  KrConfig<S> cfg_;
  KRBMS_HOT_ALIGN Eigen::Matrix<S, kN, kF> w_res_;
  KRBMS_HOT_ALIGN Hidden w2_;
  using Packed = PairPacked<kN>;
  KRBMS_HOT_ALIGN Eigen::Matrix<S, Packed::kSize, 1> gram_;  // sum phi phi^T over the window, lower part, PairPacked
  KRBMS_HOT_ALIGN Hidden rhs_;                               // sum phi y over the window
  WindowMatrix<S, kMaxWindow, kBase> base_buf_;  // unused rows stay zero
  Eigen::Matrix<S, kMaxWindow, 1> y_buf_;
  int head_ = 0, filled_ = 0, since_refit_ = 0;
  S ek2_buf_[kMaxGateWindow] = {};
  S ek2_sum_ = 0, last_gate_ = 1;
  int ek2_head_ = 0, ek2_filled_ = 0;
  S t_prev_c_ = 0;
  bool have_t_prev_ = false;
  S inv_ek_scale_ = 1, inv_temp_scale_ = 1, inv_dtdt_scale_ = 1, inv_r0_ = 1;
  ControllerCounters counters_{};
};

}  // namespace krbms
