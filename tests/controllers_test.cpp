// Controller invariants and hand-derived checks (spec §5).
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <set>
#include <string>
#include <vector>

#include "krbms/control/cccv.hpp"
#include "krbms/control/konly.hpp"
#include "krbms/control/kr.hpp"
#include "krbms/control/method_table.hpp"
#include "krbms/control/mpc.hpp"
#include "krbms/sim/error.hpp"
#include "krbms/sim/controller_factory.hpp"
#include "test_support.hpp"

namespace krbms {
namespace {

using Kr = KrController<double, KrHead::kReservoir>;
using KrLin = KrController<double, KrHead::kLinear>;

Measurement<double> meas(double v, double soc, double temp_c = 25.0, double t = 0.0) {
  Measurement<double> m;
  m.time_s = t;
  m.v_volt = v;
  m.i_amp = 0.0;
  m.temp_c = temp_c;
  m.soc = soc;
  return m;
}

TEST(KOnly, FirstStepInvertsTheBelievedModelAtRest) {
  const auto md = test::model();
  auto ctx = test::context();
  ctx.i_max_amp = 100.0;  // no saturation
  KOnlyController<double> k(md, ctx);
  const auto out = k.step(meas(3.9, 0.6));
  EXPECT_NEAR(out.current_a, (4.2 - md.ocv(0.6)) / md.r0_ohm, 1e-12);
}

TEST(KR, ResidualIsTheHandDerivedCausalOneStepError) {
  const auto md = test::model();
  const auto ctx = test::context();
  Kr kr(md, ctx, KrConfig<double>{});
  const double v0 = 3.70, s0 = 0.25;
  const auto o0 = kr.step(meas(v0, s0));
  EXPECT_NEAR(o0.ek_v, v0 - md.ocv(s0), 1e-12);  // first step: rest at the first SOC reading
  const double i0 = o0.current_a;
  const double a1 = std::exp(-1.0 / (md.r1_ohm * md.c1_farad)), a2 = std::exp(-1.0 / (md.r2_ohm * md.c2_farad));
  const double soc_pred = s0 + i0 * 1.0 / (3600.0 * md.q_ah);
  const double v_model = md.ocv(soc_pred) + i0 * md.r0_ohm + (1 - a1) * md.r1_ohm * i0 + (1 - a2) * md.r2_ohm * i0;
  const double v1 = 3.80;
  const auto o1 = kr.step(meas(v1, 0.2501, 25.0, 1.0));
  EXPECT_NEAR(o1.ek_v, v1 - v_model, 1e-12);
}

TEST(KR, ResidualDoesNotDependOnTheCurrentChosenInTheSameStep) {
  const auto md = test::model();
  const auto ctx = test::context();
  Kr a(md, ctx, KrConfig<double>{}), b(md, ctx, KrConfig<double>{});
  for (int n = 0; n < 30; ++n) {
    const auto m = meas(3.9 + 0.001 * n, 0.5 + 0.0005 * n, 25.0, n);
    a.step(m);
    b.step(m);
  }
  // Give b different weights: its R, hence its current at this step, changes.
  Kr::Hidden w = Kr::Hidden::Constant(0.05);
  b.set_weights(w);
  const auto m = meas(3.95, 0.52, 25.0, 30);
  const auto oa = a.step(m), ob = b.step(m);
  ASSERT_NE(oa.current_a, ob.current_a);
  EXPECT_EQ(oa.ek_v, ob.ek_v);  // eK(t) is unaffected by I(t)
  // ... while I(t) does enter eK(t+1): the residual uses the previous current.
  const auto m2 = meas(3.95, 0.52, 25.0, 31);
  EXPECT_NE(a.peek_residual(m2), b.peek_residual(m2));
}

TEST(Ridge, RecoversKnownWeightsAndEqualsTheNormalEquations) {
  std::mt19937_64 gen(7);
  std::normal_distribution<double> nd(0.0, 1.0);
  WindowMatrix<double, 60, 16> phi;
  for (int r = 0; r < 60; ++r)
    for (int c = 0; c < 16; ++c) phi(r, c) = nd(gen);
  Eigen::Matrix<double, 16, 1> w_true;
  for (int c = 0; c < 16; ++c) w_true[c] = 0.1 * (c - 8);
  const Eigen::Matrix<double, 60, 1> y = phi * w_true;
  Eigen::Matrix<double, 16, 1> w = Eigen::Matrix<double, 16, 1>::Zero();
  ASSERT_TRUE((ridge_solve<double, 60, 16>(phi, y, 1e-9, w)));
  EXPECT_LT((w - w_true).cwiseAbs().maxCoeff(), 1e-8);
  // With a real lambda, equal to (Phi'Phi + lambda I)^-1 Phi'y by an independent solver (QR).
  const double lambda = 0.7;
  ASSERT_TRUE((ridge_solve<double, 60, 16>(phi, y, lambda, w)));
  const Eigen::MatrixXd a = phi.transpose() * phi + lambda * Eigen::MatrixXd::Identity(16, 16);
  const Eigen::VectorXd ref = a.colPivHouseholderQr().solve(Eigen::VectorXd(phi.transpose() * y));
  EXPECT_LT((w - ref).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(Ridge, FailedFactorizationKeepsThePreviousWeights) {
  WindowMatrix<double, 60, 8> phi = WindowMatrix<double, 60, 8>::Zero();
  phi(0, 0) = std::numeric_limits<double>::quiet_NaN();
  Eigen::Matrix<double, 60, 1> y = Eigen::Matrix<double, 60, 1>::Ones();
  Eigen::Matrix<double, 8, 1> w = Eigen::Matrix<double, 8, 1>::Constant(0.25);
  EXPECT_FALSE((ridge_solve<double, 60, 8>(phi, y, 0.1, w)));
  EXPECT_EQ(w, (Eigen::Matrix<double, 8, 1>::Constant(0.25)));
}

/// G = Phi^T Phi of a random ReLU-like window, stored as PairPacked<N>.
template <class S, int N>
std::vector<S> pair_packed(const Eigen::MatrixXd& g) {
  std::vector<S> p(PairPacked<N>::kSize, S(-999));
  for (int j = 0; j < N; ++j)
    for (int i = PairPacked<N>::start(j); i < N; ++i) p[static_cast<size_t>(PairPacked<N>::index(i, j))] = static_cast<S>(g(i, j));
  return p;
}

template <class S, int N>
void expect_packed_solve_equals_qr(double rel_tol) {
  std::mt19937_64 gen(11);
  std::normal_distribution<double> nd(0.0, 1.0);
  for (int trial = 0; trial < 20; ++trial) {
    Eigen::MatrixXd phi(60, N);
    for (int r = 0; r < 60; ++r)
      for (int c = 0; c < N; ++c) phi(r, c) = std::max(0.0, nd(gen)) * (1 + c % 3);
    Eigen::VectorXd y(60);
    for (int r = 0; r < 60; ++r) y[r] = nd(gen);
    const double lambda = trial % 2 ? 0.1 : 1e-4;
    const Eigen::MatrixXd g = phi.transpose() * phi;
    const Eigen::VectorXd b = phi.transpose() * y;
    // Independent reference: column-pivoted QR of the dense system.
    const Eigen::VectorXd ref =
        (g + lambda * Eigen::MatrixXd::Identity(N, N)).colPivHouseholderQr().solve(b);
    const std::vector<S> p = pair_packed<S, N>(g);
    std::vector<S> bs(N), w(N, S(0));
    for (int i = 0; i < N; ++i) bs[static_cast<size_t>(i)] = static_cast<S>(b[i]);
    ASSERT_TRUE((ridge_solve_packed<S, N>(p.data(), static_cast<S>(lambda), bs.data(), w.data())));
    for (int i = 0; i < N; ++i)
      EXPECT_NEAR(w[static_cast<size_t>(i)], ref[i], rel_tol * ref.cwiseAbs().maxCoeff()) << "trial " << trial << " i " << i;
  }
}

TEST(Ridge, PackedLdltSolveEqualsAnIndependentQrSolve) {
  EXPECT_EQ(PairPacked<16>::kSize, 144);  // 8 more entries than the plain 136
  EXPECT_EQ(PairPacked<8>::kSize, 40);
  expect_packed_solve_equals_qr<double, 16>(1e-10);
  expect_packed_solve_equals_qr<double, 8>(1e-10);
  expect_packed_solve_equals_qr<float, 16>(2e-3);
  expect_packed_solve_equals_qr<float, 8>(2e-3);
}

// The left-looking solver the refit uses performs, entry by entry, the same
// operations in the same order as the right-looking reference: the same
// result bit for bit, and the same refusals (the controllers' outputs depend
// on this: docs/firmware.md, reproduce). Windows like the refit's (ReLU
// features, some units never active), badly scaled and nearly singular ones,
// exact zeros and signed zeros in G and b.
template <class S, int N>
void expect_packed_solve_equals_reference() {
  std::mt19937_64 gen(29);
  std::normal_distribution<double> nd(0.0, 1.0);
  std::uniform_int_distribution<int> pick(0, 9);
  int solved = 0, refused = 0;
  for (int trial = 0; trial < 400; ++trial) {
    const int rows = 1 + trial % 60;
    Eigen::MatrixXd phi(rows, N);
    for (int r = 0; r < rows; ++r)
      for (int c = 0; c < N; ++c) phi(r, c) = std::max(0.0, nd(gen)) * std::pow(10.0, (c * trial) % 7 - 3);
    if (trial % 3 == 0) phi.col(trial % N).setZero();  // a unit that never fired
    if (trial % 5 == 0 && N > 2) phi.col(1) = phi.col(0) * 3.0;  // collinear
    Eigen::MatrixXd g = phi.transpose() * phi;
    Eigen::VectorXd b = phi.transpose() * Eigen::VectorXd::NullaryExpr(rows, [&] { return nd(gen); });
    if (trial % 7 == 0) {
      g(N - 1, 0) = g(0, N - 1) = -0.0;
      b[N / 2] = -0.0;
    }
    if (trial % 11 == 0) g(2, 2) = -g(2, 2) - 1.0;  // indefinite: refused by both
    const double lambdas[] = {0.1, 1e-4, 1e-12, 0.0, 10.0};
    const S lambda = static_cast<S>(lambdas[pick(gen) % 5]);
    const std::vector<S> p = pair_packed<S, N>(g);
    std::vector<S> bs(N);
    for (int i = 0; i < N; ++i) bs[static_cast<size_t>(i)] = static_cast<S>(b[i]);
    std::vector<S> w(N, S(0.5)), w_ref(N, S(0.5));
    const bool ok = ridge_solve_packed<S, N>(p.data(), lambda, bs.data(), w.data());
    const bool ok_ref = ridge_solve_packed_reference<S, N>(p.data(), lambda, bs.data(), w_ref.data());
    ASSERT_EQ(ok, ok_ref) << "trial " << trial;
    ASSERT_EQ(0, std::memcmp(w.data(), w_ref.data(), sizeof(S) * N)) << "trial " << trial;
    (ok ? solved : refused) += 1;
  }
  EXPECT_GT(solved, 200);  // both outcomes exercised
  EXPECT_GT(refused, 10);
}

/// Runs `body` with the AVX kernels off (the baseline SSE2 forms) and, where
/// the CPU has AVX, on (krbms/base/simd.hpp); restores the default after.
template <class F>
void in_every_simd_mode(F body) {
  const bool was = simd::avx();
  for (const bool avx : {false, true}) {
    if (avx && !simd::avx_supported()) continue;
    simd::set_avx(avx);
    SCOPED_TRACE(avx ? "AVX kernels" : "baseline kernels");
    body();
  }
  simd::set_avx(was);
}

TEST(Ridge, PackedLdltSolveIsBitIdenticalToTheRightLookingReference) {
  in_every_simd_mode([] {  // the AVX form of double: quads of rows (ridge_solve_packed_avx)
    expect_packed_solve_equals_reference<double, 16>();
    expect_packed_solve_equals_reference<float, 16>();
    expect_packed_solve_equals_reference<double, 8>();
    expect_packed_solve_equals_reference<float, 8>();
  });
}

// The Gram update of the K-R window (KrController::add_outer) in vectors --
// aligned pairs for double, four entries per vector for float -- performs per
// entry the arithmetic of the plain loop, G(i, j) += h_i h_j - o_i o_j: the
// same statistics bit for bit after every step of a sliding window (the
// controllers' outputs depend on this). ReLU-like samples with units that
// never fire, units that fire now and then, -0 and subnormal activations.
template <class S, int N>
void expect_rank2_update_equals_plain_loop() {
  std::mt19937_64 gen(31);
  std::normal_distribution<double> nd(0.0, 1.0);
  std::uniform_int_distribution<int> pick(0, 19);
  constexpr int kWin = 60;
  std::vector<std::vector<S>> win(kWin, std::vector<S>(N, S(0)));
  alignas(16) S g_ref[PairPacked<N>::kSize] = {}, g_vec[PairPacked<N>::kSize] = {}, g_fused[PairPacked<N>::kSize] = {};
  alignas(16) S h[N], o[N];
  Eigen::Matrix<S, N, 1> b_ref = Eigen::Matrix<S, N, 1>::Zero(), b_vec = Eigen::Matrix<S, N, 1>::Zero();
  for (int t = 0; t < 600; ++t) {
    for (int i = 0; i < N; ++i) {
      double v = std::max(0.0, nd(gen)) * std::pow(10.0, i % 5 - 2);
      if (i % 4 == 3) v = 0.0;                                        // never fires
      if (i % 4 == 1 && (t / 37) % 2) v = 0.0;                       // fires in stretches
      const int r = pick(gen);
      if (r == 0) v = -0.0;
      if (r == 1) v = static_cast<double>(std::numeric_limits<S>::denorm_min()) * 3;
      h[i] = static_cast<S>(v);
      o[i] = win[static_cast<size_t>(t % kWin)][static_cast<size_t>(i)];
      win[static_cast<size_t>(t % kWin)][static_cast<size_t>(i)] = h[i];
    }
    packed_rank2_update_reference<S, N>(g_ref, h, o);
    packed_rank2_update<S, N>(g_vec, h, o);
    ASSERT_EQ(0, std::memcmp(g_ref, g_vec, sizeof g_ref)) << "step " << t;
    // The update with the right-hand side (KrController::push): the same G,
    // and b as Eigen's b += h * y - o * y_o, the expression it replaced.
    const S y = static_cast<S>(nd(gen)), yo = static_cast<S>(t % 7 ? nd(gen) : 0.0);
    using M = Eigen::Matrix<S, N, 1>;
    b_ref += Eigen::Map<const M>(h) * y - Eigen::Map<const M>(o) * yo;
    packed_rank2_update_rhs<S, N>(g_fused, b_vec.data(), h, o, y, yo);
    ASSERT_EQ(0, std::memcmp(g_ref, g_fused, sizeof g_ref)) << "step " << t;
    ASSERT_EQ(0, std::memcmp(b_ref.data(), b_vec.data(), sizeof(S) * N)) << "step " << t;
  }
  EXPECT_GT(std::count_if(std::begin(g_ref), std::end(g_ref), [](S v) { return v != S(0); }), PairPacked<N>::kSize / 2);  // a live update
}

TEST(Ridge, PackedRank2UpdateIsBitIdenticalToThePlainLoop) {
  in_every_simd_mode([] {
    expect_rank2_update_equals_plain_loop<double, 16>();
    expect_rank2_update_equals_plain_loop<float, 16>();
    expect_rank2_update_equals_plain_loop<double, 8>();
    expect_rank2_update_equals_plain_loop<float, 8>();
  });
}

TEST(Ridge, SimdSwitchTurnsTheAvxKernelsOffAndOnOnlyWhereTheCpuHasThem) {
  const bool was = simd::avx();
  simd::set_avx(false);
  EXPECT_FALSE(simd::avx());
  simd::set_avx(true);
  EXPECT_EQ(simd::avx(), simd::avx_supported());
  simd::set_avx(was);
}

#if KRBMS_AVX_DISPATCH
// The reservoir's AVX form performs Eigen's W.lazyProduct(f).cwiseMax(0)
// operation for operation: the same h bit for bit, over features of every
// sign and size, exact zeros of both signs (a unit at -0 stays -0, as
// Eigen's max keeps it) and subnormal products.
template <class S>
void expect_reservoir_avx_equals_eigen() {
  if (!simd::avx_supported()) GTEST_SKIP() << "no AVX on this CPU";
  std::mt19937_64 gen(77);
  std::normal_distribution<double> nd(0.0, 1.0);
  std::uniform_int_distribution<int> pick(0, 9);
  Eigen::Matrix<S, 16, 8> w;
  for (int r = 0; r < 16; ++r)
    for (int c = 0; c < 8; ++c) w(r, c) = static_cast<S>(nd(gen) * 0.6);
  w(3, 0) = S(0);
  int neg_zero = 0, positive = 0;
  for (int t = 0; t < 20000; ++t) {
    Eigen::Matrix<S, 8, 1> f;
    for (int c = 0; c < 8; ++c) {
      double v = nd(gen) * std::pow(10.0, pick(gen) - 4);
      if (pick(gen) == 0) v = 0.0;
      if (pick(gen) == 1) v = -0.0;
      if (pick(gen) == 2) v = static_cast<double>(std::numeric_limits<S>::denorm_min()) * (1 + pick(gen));
      f[c] = static_cast<S>(v);
    }
    if (t % 50 == 0) f.setZero();
    if (t % 50 == 1) f = -f.cwiseAbs();
    if (t % 50 == 2)  // every product of row 5 is -0: h_5 = -0
      for (int c = 0; c < 8; ++c) f[c] = w(5, c) > S(0) ? S(-0.0) : S(0.0);
    const Eigen::Matrix<S, 16, 1> ref = w.lazyProduct(f).cwiseMax(S(0));
    alignas(32) S h[16];
    reservoir_relu_avx<S, 16, 8>(w.data(), f.data(), h);
    ASSERT_EQ(0, std::memcmp(ref.data(), h, sizeof h)) << "sample " << t;
    for (const S v : h) {
      neg_zero += (v == S(0) && std::signbit(v)) ? 1 : 0;
      positive += v > S(0) ? 1 : 0;
    }
  }
  EXPECT_GT(neg_zero, 0);  // the sign of zero was exercised
  EXPECT_GT(positive, 20000);
}

TEST(Ridge, AvxReservoirIsBitIdenticalToEigensProduct) {
  expect_reservoir_avx_equals_eigen<double>();
  expect_reservoir_avx_equals_eigen<float>();
}
#endif

TEST(Ridge, PackedLdltSolveRejectsWhatIsNotPositiveDefinite) {
  Eigen::MatrixXd g = Eigen::MatrixXd::Identity(8, 8);
  std::vector<double> b(8, 1.0), w(8, 0.25);
  const std::vector<double> keep = w;
  g(3, 3) = -2.0;  // indefinite even after lambda
  EXPECT_FALSE((ridge_solve_packed<double, 8>(pair_packed<double, 8>(g).data(), 0.1, b.data(), w.data())));
  EXPECT_EQ(w, keep);
  g = Eigen::MatrixXd::Ones(8, 8);  // rank one; with lambda = 0 singular: a zero pivot
  EXPECT_FALSE((ridge_solve_packed<double, 8>(pair_packed<double, 8>(g).data(), 0.0, b.data(), w.data())));
  EXPECT_EQ(w, keep);
  g = Eigen::MatrixXd::Identity(8, 8);
  g(5, 2) = g(2, 5) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE((ridge_solve_packed<double, 8>(pair_packed<double, 8>(g).data(), 0.1, b.data(), w.data())));
  EXPECT_EQ(w, keep);
  g = Eigen::MatrixXd::Identity(8, 8);
  b[6] = std::numeric_limits<double>::infinity();
  EXPECT_FALSE((ridge_solve_packed<double, 8>(pair_packed<double, 8>(g).data(), 0.1, b.data(), w.data())));
  EXPECT_EQ(w, keep);
  b[6] = 1.0;  // and a well-posed system solves: (I + 0.1 I) w = 1
  ASSERT_TRUE((ridge_solve_packed<double, 8>(pair_packed<double, 8>(g).data(), 0.1, b.data(), w.data())));
  for (double v : w) EXPECT_NEAR(v, 1.0 / 1.1, 1e-15);
}

TEST(KR, LinearHeadLearnsTheProportionalCorrectionItsTargetDefines) {
  // With eK the first feature and y = -eK / R_int,m inside the clamp, the
  // ridge fit of KR_linear reproduces y from f: after a refit, R ~ -eK/R_m.
  const auto md = test::model();
  const auto ctx = test::context();
  KrConfig<double> cfg;
  cfg.lambda = 1e-6;
  KrLin kr(md, ctx, cfg);
  std::mt19937_64 gen(3);
  std::uniform_real_distribution<double> u(-0.004, 0.004);
  // Feed measurements equal to the model's own prediction plus a small residual.
  double last_r = 0.0, last_target = 0.0;
  for (int n = 0; n < 40; ++n) {
    const double soc = 0.5;
    Measurement<double> m = meas(0.0, soc, 25.0, n);
    const double v_model = -kr.peek_residual(m);  // peek = V_meas - V_model with V_meas = 0
    m.v_volt = v_model + u(gen);                   // eK = the drawn residual
    const double ek = kr.peek_residual(m);
    const auto out = kr.step(m);
    last_r = out.r_a;
    last_target = -ek / md.r0_ohm;
  }
  EXPECT_GT(kr.counters().refits, 0u);
  EXPECT_NEAR(last_r, last_target, 0.02);
}

TEST(KR, SaturatingIkFirstLetsRActDuringConstantCurrent) {
  const auto md = test::model();
  const auto ctx = test::context();
  KrConfig<double> first, raw;
  raw.saturate_ik_first = false;
  Kr a(md, ctx, first), b(md, ctx, raw);
  Kr::Hidden w = Kr::Hidden::Constant(-1.0);  // makes R = -R_max for any positive phi
  a.set_weights(w);
  b.set_weights(w);
  const auto m = meas(3.7, 0.3);  // far from 4.2 V: I_K >> I_max
  const auto oa = a.step(m), ob = b.step(m);
  ASSERT_NEAR(oa.r_a, -0.5, 1e-12);
  EXPECT_NEAR(oa.current_a, ctx.i_max_amp - 0.5, 1e-12);
  EXPECT_NEAR(ob.current_a, ctx.i_max_amp, 1e-12);  // R is swallowed by the saturation
}

TEST(Cccv, ConstantCurrentThenProportionalTaper) {
  const auto ctx = test::context();
  CccvConfig<double> cfg;
  CccvController<double> c(ctx, cfg);
  EXPECT_EQ(c.step(meas(4.10, 0.7)).current_a, ctx.i_max_amp);
  EXPECT_EQ(c.step(meas(4.19, 0.7)).current_a, ctx.i_max_amp);
  const auto o = c.step(meas(4.21, 0.8));  // enters CV: I = I_prev + k (4.2 - V)
  EXPECT_TRUE(o.flags & kFlagCv);
  EXPECT_NEAR(o.current_a, ctx.i_max_amp - cfg.k_cv_a_per_v * 0.01, 1e-12);
  const auto o2 = c.step(meas(4.204, 0.8));
  EXPECT_NEAR(o2.current_a, o.current_a - cfg.k_cv_a_per_v * 0.004, 1e-12);
  const auto o3 = c.step(meas(4.15, 0.8));  // stays in CV, capped at I_max
  EXPECT_TRUE(o3.flags & kFlagCv);
  EXPECT_EQ(o3.current_a, ctx.i_max_amp);
}

TEST(Mpc, RespectsTheRateLimit) {
  const auto md = test::model();
  const auto ctx = test::context();
  MpcConfig<double> cfg;
  cfg.gain = 1.0;
  cfg.rate_limit_a_per_s = 0.1;
  MpcController<double> c(md, ctx, cfg);
  double prev = ctx.i_max_amp;  // starts at the CC setpoint
  for (int n = 0; n < 100; ++n) {
    const double v = n < 50 ? 3.8 : 4.3;  // far below, then far above the target
    const auto o = c.step(meas(v, 0.5, 25.0, n));
    EXPECT_LE(std::fabs(o.current_a - prev), 0.1 + 1e-12) << n;
    prev = o.current_a;
  }
  EXPECT_LT(prev, ctx.i_max_amp);
}

// Over randomized measurements with NaN and +-Inf in each input, every method
// returns a finite current in [0, I_max], and |R| <= R_max.
template <class S>
void fuzz_all_methods() {
  const EcmModel<S> m = convert_model<S>(test::model());
  const ChargeContext<S> ctx = convert_context<S>(test::context());
  const S special[] = {std::numeric_limits<S>::quiet_NaN(), std::numeric_limits<S>::infinity(),
                       -std::numeric_limits<S>::infinity(), S(1e30), S(-1e30), S(0)};
  for (const auto& info : methods()) {
    if (info.needs_plant) continue;  // the oracle reads the plant, not sensors
    auto c = make_controller<S>(info.name, m, ctx, test::params_for<S>(info.name));
    std::mt19937_64 gen(11);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    for (int n = 0; n < 4000; ++n) {
      Measurement<S> x;
      x.time_s = S(n);
      x.v_volt = S(3.0 + 1.4 * u(gen));
      x.i_amp = S(-1.0 + 4.0 * u(gen));
      x.temp_c = S(-10 + 60 * u(gen));
      x.soc = S(-0.1 + 1.2 * u(gen));
      if (u(gen) < 0.1) {
        S* fields[] = {&x.v_volt, &x.i_amp, &x.temp_c, &x.soc};
        *fields[gen() % 4] = special[gen() % 6];
      }
      const auto o = c->step(x);
      ASSERT_TRUE(std::isfinite(static_cast<double>(o.current_a))) << info.name << " step " << n;
      ASSERT_GE(o.current_a, S(0)) << info.name;
      ASSERT_LE(o.current_a, ctx.i_max_amp) << info.name;
      // K-R's R is bounded by R_max; K-OF's and K-DO's r_a is I - I_K, both in [0, I_max].
      const bool kr = info.spec->kind == ControllerKind::kKrFull || info.spec->kind == ControllerKind::kKrLinear;
      ASSERT_LE(std::fabs(static_cast<double>(o.r_a)), kr ? 0.5 + 1e-6 : static_cast<double>(ctx.i_max_amp)) << info.name;
      ASSERT_TRUE(std::isfinite(static_cast<double>(o.r_a))) << info.name;
    }
  }
}

TEST(AllMethods, CurrentIsFiniteAndBoundedUnderHostileInputsDouble) { fuzz_all_methods<double>(); }
TEST(AllMethods, CurrentIsFiniteAndBoundedUnderHostileInputsFloat) { fuzz_all_methods<float>(); }

TEST(AllMethods, NonFiniteReadingGivesZeroAmpsAndIsCounted) {
  const auto md = test::model();
  const auto ctx = test::context();
  for (const auto& info : methods()) {
    if (info.needs_plant) continue;  // the oracle reads the plant, not sensors
    auto c = make_controller<double>(info.name, md, ctx, test::params_for<double>(info.name));
    c->step(meas(3.8, 0.4));
    const auto o = c->step(meas(std::numeric_limits<double>::quiet_NaN(), 0.4, 25.0, 1));
    EXPECT_EQ(o.current_a, 0.0) << info.name;
    EXPECT_TRUE(o.flags & kFlagBadInput) << info.name;
    EXPECT_EQ(c->counters().bad_inputs, 1u) << info.name;
  }
}

TEST(Config, InvalidParametersAreRejected) {
  const auto md = test::model();
  const auto ctx = test::context();
  KrConfig<double> k;
  k.lambda = 0.0;
  EXPECT_EQ(Kr::check(md, ctx, k), ConfigStatus::kBadParameter);
  k = KrConfig<double>{};
  k.window = 61;
  EXPECT_EQ(Kr::check(md, ctx, k), ConfigStatus::kBadParameter);
  auto bad = md;
  bad.r0_ohm = -1.0;
  EXPECT_EQ(Kr::check(bad, ctx, KrConfig<double>{}), ConfigStatus::kBadModel);
  auto badc = ctx;
  badc.i_max_amp = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(KOnlyController<double>::check(md, badc), ConfigStatus::kBadContext);
  MethodParams<double> p;
  p.mpc.rate_limit_a_per_s = -1;
  EXPECT_THROW(make_controller<double>("mpc", md, ctx, p), InputError);
  EXPECT_THROW(make_controller<double>("nope", md, ctx, MethodParams<double>{}), UsageError);
}

TEST(KR, ReservoirIsXavierUniformAndFixedBySeed) {
  const auto md = test::model();
  const auto ctx = test::context();
  Kr a(md, ctx, KrConfig<double>{}), b(md, ctx, KrConfig<double>{});
  EXPECT_EQ(a.reservoir(), b.reservoir());
  const double lim = std::sqrt(6.0 / (8 + 16));
  EXPECT_LE(a.reservoir().cwiseAbs().maxCoeff(), lim);
  EXPECT_GT(a.reservoir().cwiseAbs().maxCoeff(), 0.8 * lim);  // spread over the range
  KrConfig<double> other;
  other.reservoir_seed = 99;
  EXPECT_NE(Kr(md, ctx, other).reservoir(), a.reservoir());
}

TEST(KR, FeatureMasksDropTheAblatedFeatures) {
  const auto md = test::model();
  const auto ctx = test::context();
  KrConfig<double> c;
  c.feature_mask = kMaskNoCross & kMaskNoSoh;
  KrLin k(md, ctx, c);
  const auto f = k.features(meas(4.0, 0.6, 35.0), 0.02);
  EXPECT_EQ(f[kFeatEkSoc], 0.0);
  EXPECT_EQ(f[kFeatTEk], 0.0);
  EXPECT_EQ(f[kFeatSoh], 0.0);
  EXPECT_NEAR(f[kFeatEk], 0.02 / 0.05, 1e-12);
  EXPECT_NEAR(f[kFeatEk2], 0.16, 1e-12);
  EXPECT_NEAR(f[kFeatT], 1.0, 1e-12);
  EXPECT_NEAR(f[kFeatSoc], 0.6, 1e-12);
}

}  // namespace
}  // namespace krbms

namespace krbms {
namespace {

template <class C>
void expect_refit_equals_window_ridge(double tol) {
  const auto md = test::model();
  const auto ctx = test::context();
  C kr(md, ctx, KrConfig<double>{});
  std::mt19937_64 gen(5);
  std::uniform_real_distribution<double> u(-0.01, 0.01);
  for (int n = 0; n < 1237; ++n) {  // many wrap-arounds of the 60-sample window
    Measurement<double> m = meas(0.0, 0.3 + 0.0004 * n, 25.0 + 0.01 * n, n);
    m.v_volt = -kr.peek_residual(m) + 0.02 + u(gen);
    kr.step(m);
  }
  ASSERT_TRUE(kr.refit());
  WindowMatrix<double, 60, C::kN> phi;
  Eigen::Matrix<double, 60, 1> y;
  kr.window(phi, y);
  Eigen::Matrix<double, C::kN, 1> ref = Eigen::Matrix<double, C::kN, 1>::Zero();
  ASSERT_TRUE((ridge_solve<double, 60, C::kN>(phi, y, KrConfig<double>{}.lambda, ref)));
  EXPECT_LT((kr.weights() - ref).cwiseAbs().maxCoeff(), tol);
  EXPECT_GT(ref.cwiseAbs().maxCoeff(), 1e-3);  // a non-trivial fit
}

// The residual eK of a step is exactly V_meas - predict_voltage() of the
// state step() starts from (peek_residual: a copy of the observer), bit for
// bit, through the first step, rejected readings (the observer propagated
// under 0 A) and restarts: a guard for any reordering of the step.
template <class S, KrHead H>
void expect_residual_is_the_fresh_prediction() {
  const EcmModel<S> md = convert_model<S>(test::model());
  const ChargeContext<S> ctx = convert_context<S>(test::context());
  KrController<S, H> kr(md, ctx, KrConfig<S>{});
  std::mt19937_64 gen(7);
  std::uniform_real_distribution<double> u(-0.01, 0.01);
  int checked = 0;
  for (int n = 0; n < 700; ++n) {
    if (n == 350) kr.reset();
    Measurement<S> m = convert_measurement<S>(meas(0.0, 0.3 + 0.0004 * n, 25.0 + 0.01 * n, n));
    const S peek = kr.peek_residual(m);
    m.v_volt = -peek + S(0.02 + u(gen));
    const bool bad = n % 97 == 5 || n == 351;
    if (bad) m.v_volt = std::numeric_limits<S>::quiet_NaN();
    const S expect = kr.peek_residual(m);
    const StepResult<S> r = kr.step(m);
    if (bad) continue;
    ASSERT_EQ(0, std::memcmp(&expect, &r.ek_v, sizeof(S))) << "step " << n;
    ++checked;
  }
  EXPECT_GT(checked, 680);
}

TEST(KR, ResidualIsTheObserversFreshPredictionEveryStep) {
  expect_residual_is_the_fresh_prediction<double, KrHead::kReservoir>();
  expect_residual_is_the_fresh_prediction<float, KrHead::kReservoir>();
  expect_residual_is_the_fresh_prediction<double, KrHead::kLinear>();
}

TEST(KR, SlidingStatisticsRefitEqualsRidgeOnTheWindowReservoir) { expect_refit_equals_window_ridge<Kr>(1e-9); }
TEST(KR, SlidingStatisticsRefitEqualsRidgeOnTheWindowLinear) { expect_refit_equals_window_ridge<KrLin>(1e-9); }

}  // namespace
}  // namespace krbms

namespace krbms {
namespace {

// ---------------------------------------------------------- method table --

TEST(MethodTable, NamesAreUniqueAndEveryAliasNamesAMethodOfItsOwnKind) {
  std::set<std::string> names;
  for (const MethodSpec& m : kMethodTable) {
    EXPECT_TRUE(names.insert(m.name).second) << m.name << " twice";
    if (m.alias_of) {
      const MethodSpec* t = find_method_spec(m.alias_of);
      ASSERT_NE(t, nullptr) << m.name;
      EXPECT_EQ(t->kind, m.kind) << m.name;
      EXPECT_EQ(t->c_method, m.c_method) << m.name;
    }
  }
  EXPECT_EQ(find_method_spec("nope"), nullptr);
  EXPECT_EQ(find_method_spec(nullptr), nullptr);
  ASSERT_NE(find_method_spec("recommended"), nullptr);
  EXPECT_STREQ(find_method_spec("recommended")->alias_of, "kad");
}

TEST(MethodTable, KrVariantsChangeOnlyTheirOwnSwitch) {
  // Feature order of spec 5.4: [eK, eK^2, T, SOC, eK*SOC, SOH, T*eK, dT/dt].
  const KrConfig<double> base{};
  const auto cfg = [&](const char* name) { return kr_variant_config(*find_method_spec(name), base); };
  EXPECT_EQ(cfg("kr").feature_mask, 0xFF);
  EXPECT_EQ(cfg("kr_no_cross").feature_mask, 0xFF & ~(1u << 4) & ~(1u << 6));  // eK*SOC, T*eK
  EXPECT_EQ(cfg("kr_no_soh").feature_mask, 0xFF & ~(1u << 5));                 // SOH
  EXPECT_FALSE(cfg("kr").gate);
  EXPECT_TRUE(cfg("kr_gated").gate);
  EXPECT_EQ(cfg("kr_gated").feature_mask, 0xFF);
  EXPECT_TRUE(cfg("kr").learn);
  EXPECT_FALSE(cfg("kr_frozen").learn);
  EXPECT_FALSE(cfg("kr_frozen").gate);
  // A mask the user already narrowed stays narrowed (AND, not assignment).
  KrConfig<double> narrow{};
  narrow.feature_mask = 0x0F;
  EXPECT_EQ(kr_variant_config(*find_method_spec("kr_no_soh"), narrow).feature_mask, 0x0F);
}

TEST(MethodTable, TheRegistryListsTheTableInOrder) {
  ASSERT_EQ(methods().size(), kMethodCount);
  for (std::size_t k = 0; k < kMethodCount; ++k) {
    EXPECT_EQ(methods()[k].name, kMethodTable[k].name);
    EXPECT_EQ(methods()[k].label, kMethodTable[k].label);
    EXPECT_EQ(methods()[k].spec, &kMethodTable[k]);
    EXPECT_EQ(methods()[k].in_core, kMethodTable[k].c_method != kNoCMethod);
  }
  EXPECT_TRUE(method_info("oracle").needs_plant);
  EXPECT_FALSE(method_info("ekf").in_core);
}

}  // namespace
}  // namespace krbms
