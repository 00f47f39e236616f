// The supervisor in a firmware-style translation unit (-fno-exceptions
// -fno-rtti, no test framework): it compiles, wraps a controller without
// allocating, and latches 0 A on a NaN reading. Exit 0 on success.
#include <cmath>
#include <cstdio>
#include <limits>
#include <new>

#include "krbms/control/konly.hpp"
#include "krbms/control/supervisor.hpp"

int main() {
  using namespace krbms;
  EcmModel<float> m;
  m.r0_ohm = 0.02f;
  m.r1_ohm = 0.02f;
  m.c1_farad = 1700.0f;
  m.r2_ohm = 0.02f;
  m.c2_farad = 11000.0f;
  m.q_ah = 2.0f;
  const float xs[2] = {0.0f, 1.0f}, ys[2] = {3.0f, 4.2f};
  m.ocv.assign(xs, ys, 2);
  ChargeContext<float> ctx;
  ctx.i_max_amp = 2.0f;
  // Both objects in static storage: no heap anywhere.
  static KOnlyController<float> inner(m, ctx);
  const SupervisorConfig<float> cfg = supervisor_defaults(m, ctx, 0.002f, 0.05f, 0.5f, 0.005f);
  if (Supervisor<float>::check(m, ctx, cfg) != ConfigStatus::kOk) return 1;
  static Supervisor<float> sup(inner, m, ctx, cfg);
  Measurement<float> x;
  x.temp_c = 25.0f;
  x.soc = 0.3f;
  x.v_volt = 3.36f;  // at rest: OCV(0.3) = 3.0 + 1.2 x 0.3 (the model check agrees)
  const StepResult<float> a = sup.step(x);
  if (!(a.current_a > 0.0f) || sup.status().latched) return 2;
  x.v_volt = std::numeric_limits<float>::quiet_NaN();
  const StepResult<float> b = sup.step(x);
  if (b.current_a != 0.0f || !sup.status().latched || !(b.flags & kFlagSupLatched)) return 3;
  std::printf("supervisor without exceptions or RTTI: ok (%.3f A, then latched at 0 A)\n", static_cast<double>(a.current_a));
  return 0;
}
