/* An outside C99 program against the INSTALLED C API, built with the C
 * compiler through pkg-config (ctest install.c_pkg_config):
 *   cc main.c $(pkg-config --cflags --libs krbms-core)     -- no -lstdc++
 * A CC-CV charge of a 2 Ah cell (a 1-RC plant written here, OCV linear
 * 3.4..4.2 V) from SOC 0.2 to 0.8. Checks: init succeeds; far below 4.2 V the
 * controller asks for exactly I_max (constant current); every current is
 * finite and in [0, I_max]; near the target it tapers below I_max; the plant
 * reaches SOC 0.8. Exit 0 when all hold, 1 otherwise. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "krbms_core.h"

static krbms_controller ctl; /* static storage: ~8 KiB, 16-byte aligned by its type */

int main(void) {
  krbms_params p;
  krbms_output out;
  double soc = 0.2, v1 = 0.0, t = 0.0, i_applied = 0.0, i_min_seen = 1e9;
  const double a = exp(-1.0 / (0.05 * 1700.0));
  int k, failures = 0, first = 1;

  krbms_params_default(&p, KRBMS_METHOD_CCCV);
  p.r0_ohm = 0.03;
  p.r1_ohm = 0.02;
  p.c1_farad = 1700;
  p.r2_ohm = 0.02;
  p.c2_farad = 11000;
  p.q_ah = 2.0;
  p.ocv_points = 2;
  p.ocv_soc[0] = 0.0;
  p.ocv_volt[0] = 3.4;
  p.ocv_soc[1] = 1.0;
  p.ocv_volt[1] = 4.2;
  p.i_max_amp = 2.0;
  if (krbms_init(&ctl, &p) != KRBMS_OK) {
    printf("FAIL krbms_init\n");
    return 1;
  }
  if (strcmp(krbms_method_name(KRBMS_METHOD_CCCV), "cccv") != 0) {
    printf("FAIL krbms_method_name(KRBMS_METHOD_CCCV) = %s\n", krbms_method_name(KRBMS_METHOD_CCCV));
    ++failures;
  }
  for (k = 0; k < 4 * 3600 && soc < 0.8; ++k) {
    krbms_measurement m;
    m.time_s = t;
    m.v_volt = 3.4 + 0.8 * soc + 0.048 * i_applied + v1;
    m.i_amp = i_applied;
    m.temp_c = 25.0;
    m.soc = soc;
    if (krbms_step(&ctl, &m, &out) != KRBMS_OK) {
      printf("FAIL krbms_step at step %d\n", k);
      return 1;
    }
    if (!(isfinite(out.current_a) && out.current_a >= 0.0 && out.current_a <= p.i_max_amp)) {
      printf("FAIL step %d: current %g outside [0, %g]\n", k, out.current_a, p.i_max_amp);
      ++failures;
      break;
    }
    if (first && out.current_a != p.i_max_amp) {
      printf("FAIL first step at %.3f V: %g A, want I_max = %g A\n", m.v_volt, out.current_a, p.i_max_amp);
      ++failures;
    }
    first = 0;
    if (out.current_a < i_min_seen) i_min_seen = out.current_a;
    i_applied = out.current_a;
    v1 = a * v1 + (1.0 - a) * 0.05 * i_applied; /* exact ZOH of the RC pair */
    soc += i_applied / (3600.0 * 2.0);
    t += 1.0;
  }
  if (soc < 0.8) {
    printf("FAIL SOC %g after %d s: 0.8 not reached\n", soc, k);
    ++failures;
  }
  if (!(i_min_seen < p.i_max_amp)) {
    printf("FAIL no taper: the current never fell below I_max\n");
    ++failures;
  }
  printf("%s: %d steps, SOC %.4f, lowest current %.4f A\n", failures ? "FAIL" : "ok", k, soc, i_min_seen);
  return failures ? 1 : 0;
}
