// A C++ firmware build of the core (ctest core.cpp_consumer_without_exceptions_or_rtti):
// this file is compiled with -fno-exceptions -fno-rtti, uses the header-only
// controllers directly and the C API of libkrbms_core.a, and checks on a
// closed-loop charge against a small plant that both give the same currents.
// Exit 0 when they agree step for step, 1 otherwise.
#include <cmath>
#include <cstdio>

#include "krbms/control/kr.hpp"
#include "krbms_core.h"

#if defined(__cpp_exceptions) || defined(__GXX_RTTI)
#error "this check must be compiled with -fno-exceptions -fno-rtti"
#endif

namespace {

// The believed model: a linear OCV and a 2-RC circuit; the "true" cell has
// 60 % more resistance, so K-R has something to learn.
template <class S>
krbms::EcmModel<S> model() {
  krbms::EcmModel<S> m;
  m.r0_ohm = S(0.03);
  m.r1_ohm = S(0.02);
  m.c1_farad = S(1700);
  m.r2_ohm = S(0.02);
  m.c2_farad = S(11000);
  m.q_ah = S(2.0);
  const S soc[3] = {S(0), S(0.5), S(1)};
  const S ocv[3] = {S(3.4), S(3.75), S(4.2)};
  m.ocv.assign(soc, ocv, 3);
  return m;
}

struct Plant {  // 1-RC truth, exact ZOH; temperature constant
  double soc = 0.2, v1 = 0.0;
  double voltage(double i) const { return 3.4 + 0.8 * soc + 0.048 * i + v1; }
  void step(double i) {
    const double a = std::exp(-1.0 / (0.05 * 1700.0));
    v1 = a * v1 + (1.0 - a) * 0.05 * i;
    soc += i / (3600.0 * 2.0);
  }
};

template <class S, class Handle, class Params, class Meas, class Out>
int run(const char* label, krbms_status (*init)(Handle*, const Params*),
        krbms_status (*step)(Handle*, const Meas*, Out*), void (*defaults)(Params*, krbms_method)) {
  using Kr = krbms::KrController<S, krbms::KrHead::kReservoir>;
  const krbms::EcmModel<S> m = model<S>();
  krbms::ChargeContext<S> ctx;
  ctx.i_max_amp = S(2.0);
  ctx.soh_est = S(0.9);
  static Kr direct(m, ctx, krbms::KrConfig<S>{});  // static: ~8 KiB

  Params p;
  defaults(&p, KRBMS_METHOD_KR);
  p.r0_ohm = m.r0_ohm;
  p.r1_ohm = m.r1_ohm;
  p.c1_farad = m.c1_farad;
  p.r2_ohm = m.r2_ohm;
  p.c2_farad = m.c2_farad;
  p.q_ah = m.q_ah;
  p.ocv_points = m.ocv.n;
  for (int k = 0; k < m.ocv.n; ++k) {
    p.ocv_soc[k] = m.ocv.x[k];
    p.ocv_volt[k] = m.ocv.y[k];
  }
  p.i_max_amp = ctx.i_max_amp;
  p.soh_est = ctx.soh_est;
  static Handle h;
  if (init(&h, &p) != KRBMS_OK) {
    std::printf("%s: krbms_init failed\n", label);
    return 1;
  }
  Plant plant;
  double i_prev = 0.0;
  int refits = 0;
  for (int n = 0; n < 3000; ++n) {
    krbms::Measurement<S> x;
    x.time_s = S(n);
    x.v_volt = S(plant.voltage(i_prev) + 0.002 * std::sin(0.7 * n));
    x.i_amp = S(i_prev);
    x.temp_c = S(25);
    x.soc = S(plant.soc);
    const krbms::StepResult<S> a = direct.step(x);
    const Meas cm = {x.time_s, x.v_volt, x.i_amp, x.temp_c, x.soc};
    Out b;
    if (step(&h, &cm, &b) != KRBMS_OK || a.current_a != b.current_a || a.r_a != b.r_a || a.ek_v != b.ek_v ||
        a.flags != b.flags) {
      std::printf("%s: step %d differs: C++ %.9g A, C API %.9g A\n", label, n, double(a.current_a),
                  double(b.current_a));
      return 1;
    }
    refits += (b.flags & KRBMS_FLAG_REFIT) ? 1 : 0;
    i_prev = double(b.current_a);
    plant.step(i_prev);
  }
  if (refits != 300 || direct.counters().refits != 300u) {
    std::printf("%s: expected 300 refits, saw %d\n", label, refits);
    return 1;
  }
  std::printf("%s: 3000 steps identical, 300 refits, final SOC %.3f\n", label, plant.soc);
  return 0;
}

}  // namespace

int main() {
  int rc = run<double>("double", krbms_init, krbms_step, krbms_params_default);
  rc |= run<float>("float", krbms_initf, krbms_stepf, krbms_params_defaultf);
  return rc;
}
