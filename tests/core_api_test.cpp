// The C API of the firmware core (bindings/c/include/krbms_core.h, libkrbms_core.a):
// validation, the same currents as the C++ controllers for every method in
// both precisions, reset, diagnostics, hostile inputs, sizes.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <limits>
#include <memory>
#include <random>
#include <set>
#include <string>
#include <type_traits>
#include <vector>

#include "krbms/control/cccv.hpp"
#include "krbms/base/constants.hpp"
#include "krbms/control/kof.hpp"
#include "krbms/control/konly.hpp"
#include "krbms/control/kr.hpp"
#include "krbms/control/mpc.hpp"
#include "krbms/sim/controller_factory.hpp"
#include "krbms/sim/methods.hpp"
#include "krbms/sim/simulate.hpp"
#include "krbms/sim/builtin_cells.hpp"
#include "krbms/sim/sensors.hpp"
#include "core_layout.hpp"
#include "krbms_core.h"
#include "test_support.hpp"

namespace krbms {
namespace {


/// Precision-generic access to the C API.
template <class S>
struct C;
template <>
struct C<double> {
  using P = krbms_params;
  using H = krbms_controller;
  using M = krbms_measurement;
  using O = krbms_output;
  using D = krbms_diagnostics;
  static void defaults(P* p, krbms_method m) { krbms_params_default(p, m); }
  static krbms_status init(H* h, const P* p) { return krbms_init(h, p); }
  static krbms_status step(H* h, const M* m, O* o) { return krbms_step(h, m, o); }
  static krbms_status reset(H* h) { return krbms_reset(h); }
  static krbms_status diag(const H* h, D* d) { return krbms_get_diagnostics(h, d); }
  static std::size_t bytes(krbms_method m) { return krbms_state_bytes(m); }
};
template <>
struct C<float> {
  using P = krbms_paramsf;
  using H = krbms_controllerf;
  using M = krbms_measurementf;
  using O = krbms_outputf;
  using D = krbms_diagnosticsf;
  static void defaults(P* p, krbms_method m) { krbms_params_defaultf(p, m); }
  static krbms_status init(H* h, const P* p) { return krbms_initf(h, p); }
  static krbms_status step(H* h, const M* m, O* o) { return krbms_stepf(h, m, o); }
  static krbms_status reset(H* h) { return krbms_resetf(h); }
  static krbms_status diag(const H* h, D* d) { return krbms_get_diagnosticsf(h, d); }
  static std::size_t bytes(krbms_method m) { return krbms_state_bytesf(m); }
};

/// C API parameters for RW9 S5 (the believed model and context of the simulator).
template <class S>
typename C<S>::P params(krbms_method method, const char* cell = "RW9", const char* scen = "S5") {
  typename C<S>::P p;
  C<S>::defaults(&p, method);
  const EcmModel<double> m = test::model(cell, scen);
  const ChargeContext<double> c = test::context(cell, scen);
  p.r0_ohm = static_cast<S>(m.r0_ohm);
  p.r1_ohm = static_cast<S>(m.r1_ohm);
  p.c1_farad = static_cast<S>(m.c1_farad);
  p.r2_ohm = static_cast<S>(m.r2_ohm);
  p.c2_farad = static_cast<S>(m.c2_farad);
  p.q_ah = static_cast<S>(m.q_ah);
  p.ocv_points = m.ocv.n;
  for (int k = 0; k < m.ocv.n; ++k) {
    p.ocv_soc[k] = static_cast<S>(m.ocv.x[k]);
    p.ocv_volt[k] = static_cast<S>(m.ocv.y[k]);
  }
  p.v_target_volt = static_cast<S>(c.v_target_volt);
  p.i_max_amp = static_cast<S>(c.i_max_amp);
  p.dt_s = static_cast<S>(c.dt_s);
  p.soh_est = static_cast<S>(c.soh_est);
  const MethodParams<double> mp = test::params_for<double>(krbms_method_name(method));
  for (std::size_t k = 0; k < mp.frozen_w2.size(); ++k) p.kr_frozen_w2[k] = static_cast<S>(mp.frozen_w2[k]);
  return p;
}

/// The exact sensor readings of one simulated charge (4 normals per step
/// from Rng(seed) around the trace's true values).
std::vector<Measurement<double>> readings(const std::string& method, const char* cell = "RW9",
                                          const char* scen = "S5") {
  SimRequest req;
  req.cell = builtin_cell(cell);
  req.scenario = builtin_scenario(scen);
  req.method = method;
  req.params = test::params_for<double>(method);
  req.record_trace = true;
  const SimResult res = simulate(req);
  Rng rng(res.record.seed);
  const SensorNoise noise = sensor_noise(req.scenario);
  std::vector<Measurement<double>> out;
  double i_prev = 0;
  for (const TraceRow& t : res.trace) {
    out.push_back(measure(TrueReading{t.time_s, t.v_true_volt, i_prev, t.temp_c, t.soc_true}, noise, rng));
    i_prev = t.current_a;
  }
  return out;
}

template <class S>
typename C<S>::M cmeas(const Measurement<double>& m) {
  return {static_cast<S>(m.time_s), static_cast<S>(m.v_volt), static_cast<S>(m.i_amp), static_cast<S>(m.temp_c),
          static_cast<S>(m.soc)};
}

template <class S>
std::unique_ptr<Controller<S>> cpp_controller(const std::string& method) {
  return make_controller<S>(method, convert_model<S>(test::model()), convert_context<S>(test::context()),
                            test::params_for<S>(method));
}

// Storage for the tests: static, 16-aligned (the type guarantees it).
krbms_controller g_h;
krbms_controllerf g_hf;
template <class S>
typename C<S>::H& handle() {
  if constexpr (std::is_same_v<S, double>) return g_h;
  else return g_hf;
}

TEST(CoreApi, EveryRegistryMethodHasACApiCounterpart) {
  std::set<std::string> names;
  for (const auto& info : methods()) {
    if (!info.in_core) continue;  // the oracle reads the true plant; the EKF baseline is host-only
    krbms_method m;
    ASSERT_EQ(krbms_method_from_name(info.name.c_str(), &m), KRBMS_OK) << info.name << " is missing from the C API";
    krbms_method back;
    ASSERT_EQ(krbms_method_from_name(krbms_method_name(m), &back), KRBMS_OK);
    EXPECT_EQ(back, m);
    names.insert(info.name);
  }
  for (int k = 0; k < KRBMS_METHOD_COUNT; ++k)  // and no C API method the registry does not know
    EXPECT_TRUE(names.count(krbms_method_name(static_cast<krbms_method>(k)))) << k;
  krbms_method m;
  ASSERT_EQ(krbms_method_from_name("recommended", &m), KRBMS_OK);
  EXPECT_EQ(m, KRBMS_METHOD_KAD);
  EXPECT_STREQ(krbms_method_name(KRBMS_METHOD_KR), "kr");
  EXPECT_EQ(krbms_method_from_name("kr_full", &m), KRBMS_ERR_METHOD);
  EXPECT_EQ(krbms_method_from_name("oracle", &m), KRBMS_ERR_METHOD);
  EXPECT_EQ(krbms_method_from_name(nullptr, &m), KRBMS_ERR_NULL);
  EXPECT_STREQ(krbms_method_name(static_cast<krbms_method>(99)), "unknown method");
}

TEST(CoreApi, DefaultsAreTheCppDefaultsAndTheModelMustBeGiven) {
  krbms_params p;
  std::memset(&p, 0xAB, sizeof p);
  krbms_params_default(&p, KRBMS_METHOD_KR);
  const KrConfig<double> k{};
  EXPECT_EQ(p.method, KRBMS_METHOD_KR);
  EXPECT_EQ(p.kr_lambda, k.lambda);
  EXPECT_EQ(p.kr_r_max_a, k.r_max_a);
  EXPECT_EQ(p.kr_ek_scale_v, k.ek_scale_v);
  EXPECT_EQ(p.kr_temp_center_c, k.temp_center_c);
  EXPECT_EQ(p.kr_window, k.window);
  EXPECT_EQ(p.kr_refit_every, k.refit_every);
  EXPECT_EQ(p.kr_saturate_ik_first, 1);
  EXPECT_EQ(p.kr_feature_mask, 0xFFu);
  EXPECT_EQ(p.kr_reservoir_seed, k.reservoir_seed);
  EXPECT_EQ(p.gate_window, k.gate_window);
  EXPECT_EQ(p.mpc_gain, MpcConfig<double>{}.gain);
  EXPECT_EQ(p.kof_ema_gain, KofConfig<double>{}.ema_gain);
  EXPECT_EQ(p.kof_margin_v, KofConfig<double>{}.margin_v);
  EXPECT_EQ(p.cccv_gain_a_per_v, CccvConfig<double>{}.k_cv_a_per_v);
  EXPECT_EQ(p.v_target_volt, 4.2);
  EXPECT_EQ(p.dt_s, 1.0);
  EXPECT_EQ(p.r0_ohm, 0.0);
  EXPECT_EQ(p.ocv_points, 0);
  EXPECT_EQ(p.i_max_amp, 0.0);
  EXPECT_EQ(krbms_init(&g_h, &p), KRBMS_ERR_OCV);  // nothing given: the table is checked first
  krbms_params_default(&p, KRBMS_METHOD_CCCV);     // CC-CV needs no model, but I_max
  EXPECT_EQ(krbms_init(&g_h, &p), KRBMS_ERR_CONTEXT);
  p.i_max_amp = 2.0;
  EXPECT_EQ(krbms_init(&g_h, &p), KRBMS_OK);
  krbms_params_default(nullptr, KRBMS_METHOD_KR);  // no crash
}

TEST(CoreApi, InitValidatesEveryFieldAndAFailedInitLeavesTheControllerUnusable) {
  struct Case {
    const char* what;
    void (*edit)(krbms_params&);
    krbms_status expect;
  };
  const Case cases[] = {
      {"method", [](krbms_params& p) { p.method = static_cast<krbms_method>(KRBMS_METHOD_COUNT); }, KRBMS_ERR_METHOD},
      {"ocv size", [](krbms_params& p) { p.ocv_points = 1; }, KRBMS_ERR_OCV},
      {"ocv capacity", [](krbms_params& p) { p.ocv_points = KRBMS_OCV_MAX_POINTS + 1; }, KRBMS_ERR_OCV},
      {"ocv order", [](krbms_params& p) { p.ocv_soc[3] = p.ocv_soc[2]; }, KRBMS_ERR_OCV},
      {"ocv nan", [](krbms_params& p) { p.ocv_volt[5] = kNaN; }, KRBMS_ERR_OCV},
      {"r0", [](krbms_params& p) { p.r0_ohm = 0.0; }, KRBMS_ERR_MODEL},
      {"c2", [](krbms_params& p) { p.c2_farad = kInf; }, KRBMS_ERR_MODEL},
      {"q", [](krbms_params& p) { p.q_ah = -1.0; }, KRBMS_ERR_MODEL},
      {"i_max", [](krbms_params& p) { p.i_max_amp = kNaN; }, KRBMS_ERR_CONTEXT},
      {"dt", [](krbms_params& p) { p.dt_s = 0.0; }, KRBMS_ERR_CONTEXT},
      {"soh", [](krbms_params& p) { p.soh_est = 1.3; }, KRBMS_ERR_CONTEXT},
      {"lambda", [](krbms_params& p) { p.kr_lambda = 0.0; }, KRBMS_ERR_PARAMETER},
      {"window", [](krbms_params& p) { p.kr_window = KRBMS_MAX_WINDOW + 1; }, KRBMS_ERR_PARAMETER},
      {"refit_every", [](krbms_params& p) { p.kr_refit_every = 0; }, KRBMS_ERR_PARAMETER},
      {"mask", [](krbms_params& p) { p.kr_feature_mask = 0x100u; }, KRBMS_ERR_PARAMETER},
      {"gate tau", [](krbms_params& p) { p.gate_tau_v = -1.0; }, KRBMS_ERR_PARAMETER},
  };
  {
    krbms_params p = params<double>(KRBMS_METHOD_KOF);
    p.kof_ema_gain = 1.5;
    EXPECT_EQ(krbms_init(&g_h, &p), KRBMS_ERR_PARAMETER);
  }
  for (const Case& c : cases) {
    krbms_params p = params<double>(KRBMS_METHOD_KR);
    ASSERT_EQ(krbms_init(&g_h, &p), KRBMS_OK);  // a working controller first ...
    c.edit(p);
    EXPECT_EQ(krbms_init(&g_h, &p), c.expect) << c.what;  // ... that a failed init disables
    krbms_output o;
    o.current_a = 1.0;
    const krbms_measurement m = {0.0, 3.9, 1.0, 25.0, 0.5};
    EXPECT_EQ(krbms_step(&g_h, &m, &o), KRBMS_ERR_NOT_INITIALIZED) << c.what;
    EXPECT_EQ(o.current_a, 0.0) << c.what;
    EXPECT_EQ(krbms_reset(&g_h), KRBMS_ERR_NOT_INITIALIZED);
    krbms_diagnostics d;
    EXPECT_EQ(krbms_get_diagnostics(&g_h, &d), KRBMS_ERR_NOT_INITIALIZED);
  }
  krbms_params p = params<double>(KRBMS_METHOD_KR_FROZEN);
  p.kr_frozen_w2[7] = kNaN;
  EXPECT_EQ(krbms_init(&g_h, &p), KRBMS_ERR_PARAMETER);
  p = params<double>(KRBMS_METHOD_MPC);
  p.mpc_gain = 3.0;
  EXPECT_EQ(krbms_init(&g_h, &p), KRBMS_ERR_PARAMETER);
  krbms_paramsf pf = params<float>(KRBMS_METHOD_KR_LINEAR);
  pf.soh_est = 0.0f;
  EXPECT_EQ(krbms_initf(&g_hf, &pf), KRBMS_ERR_CONTEXT);
}

TEST(CoreApi, NullAndMisalignedArgumentsAreRejected) {
  const krbms_params p = params<double>(KRBMS_METHOD_KR);
  EXPECT_EQ(krbms_init(nullptr, &p), KRBMS_ERR_NULL);
  EXPECT_EQ(krbms_init(&g_h, nullptr), KRBMS_ERR_NULL);
  ASSERT_EQ(krbms_init(&g_h, &p), KRBMS_OK);
  krbms_output o;
  const krbms_measurement m = {0.0, 3.9, 1.0, 25.0, 0.5};
  EXPECT_EQ(krbms_step(&g_h, nullptr, &o), KRBMS_ERR_NULL);
  EXPECT_EQ(krbms_step(&g_h, &m, nullptr), KRBMS_ERR_NULL);
  EXPECT_EQ(krbms_step(nullptr, &m, &o), KRBMS_ERR_NULL);
  EXPECT_EQ(krbms_reset(nullptr), KRBMS_ERR_NULL);
  EXPECT_EQ(krbms_get_diagnostics(&g_h, nullptr), KRBMS_ERR_NULL);
  // Storage 8 bytes off a 16-byte boundary (never dereferenced by init).
  alignas(16) static unsigned char raw[sizeof(krbms_controller) + 16];
  auto* off = reinterpret_cast<krbms_controller*>(raw + 8);
  EXPECT_EQ(krbms_init(off, &p), KRBMS_ERR_ALIGNMENT);
}

/// issue 25: a controller memcpy'd to a 16n+8 address (a K-R one crashed in
/// krbms_step's first aligned SIMD load). Every entry point given it returns
/// KRBMS_ERR_ALIGNMENT, leaves its bytes alone and, for step, answers 0 A;
/// copied back to an aligned address it goes on exactly as the original.
/// Measurements, outputs and diagnostics at odd addresses work as aligned ones.
template <class S>
void misaligned_controller_is_refused_everywhere(krbms_method method) {
  SCOPED_TRACE(std::string(krbms_method_name(method)) + (std::is_same_v<S, float> ? " float" : " double"));
  using H = typename C<S>::H;
  using M = typename C<S>::M;
  using O = typename C<S>::O;
  using D = typename C<S>::D;
  const typename C<S>::P p = params<S>(method);
  auto& h = handle<S>();
  ASSERT_EQ(C<S>::init(&h, &p), KRBMS_OK);
  const auto ms = readings("kr");
  O o{};
  for (std::size_t n = 0; n < 50; ++n) {
    const M m = cmeas<S>(ms[n]);
    ASSERT_EQ(C<S>::step(&h, &m, &o), KRBMS_OK);
  }
  alignas(16) static unsigned char raw[sizeof(H) + 64];
  for (const std::size_t off : {std::size_t{8}, std::size_t{4}, std::size_t{1}}) {
    auto* moved = reinterpret_cast<H*>(raw + off);
    std::memcpy(static_cast<void*>(raw + off), &h, sizeof(H));
    const std::vector<unsigned char> before(raw, raw + sizeof raw);
    const M m = cmeas<S>(ms[50]);
    O out;
    std::memset(&out, 0x5A, sizeof out);  // garbage: must be overwritten
    EXPECT_EQ(C<S>::step(moved, &m, &out), KRBMS_ERR_ALIGNMENT) << off;
    EXPECT_EQ(out.current_a, S(0)) << "krbms_step must answer a safe 0 A";
    EXPECT_EQ(out.flags, 0u);
    EXPECT_EQ(C<S>::reset(moved), KRBMS_ERR_ALIGNMENT);
    D d;
    std::memset(&d, 0x5A, sizeof d);
    EXPECT_EQ(C<S>::diag(moved, &d), KRBMS_ERR_ALIGNMENT);
    EXPECT_EQ(d.steps, 0u);  // zeroed
    EXPECT_EQ(C<S>::init(moved, &p), KRBMS_ERR_ALIGNMENT);
    EXPECT_EQ(std::vector<unsigned char>(raw, raw + sizeof raw), before) << "a refusing call wrote into the controller";
  }
  // Back at an aligned address (the header's rule): the same next output as the original.
  static H copy;
  std::memcpy(static_cast<void*>(&copy), raw + 1, sizeof(H));  // the last misaligned copy (offset 1)
  const M m = cmeas<S>(ms[50]);
  O a{}, b{};
  ASSERT_EQ(C<S>::step(&h, &m, &a), KRBMS_OK);
  ASSERT_EQ(C<S>::step(&copy, &m, &b), KRBMS_OK);
  EXPECT_EQ(std::memcmp(&a, &b, sizeof a), 0);
  // Measurement, output and diagnostics at odd addresses: read and written as at aligned ones.
  alignas(16) static unsigned char odd[sizeof(M) + sizeof(O) + sizeof(D) + 16];
  const M m2 = cmeas<S>(ms[51]);
  std::memcpy(odd + 1, &m2, sizeof m2);
  ASSERT_EQ(C<S>::step(&h, reinterpret_cast<const M*>(odd + 1), reinterpret_cast<O*>(odd + 3 + sizeof(M))), KRBMS_OK);
  ASSERT_EQ(C<S>::step(&copy, &m2, &b), KRBMS_OK);
  EXPECT_EQ(std::memcmp(odd + 3 + sizeof(M), &b, sizeof b), 0);
  D d_aligned;
  ASSERT_EQ(C<S>::diag(&copy, &d_aligned), KRBMS_OK);
  ASSERT_EQ(C<S>::diag(&h, reinterpret_cast<D*>(odd + 5)), KRBMS_OK);
  EXPECT_EQ(std::memcmp(odd + 5, &d_aligned, sizeof d_aligned), 0);
  // Params: defaults at an odd address are the aligned defaults; init refuses params there
  // and leaves the controller unusable (its contract on any error).
  alignas(16) static unsigned char praw[sizeof(typename C<S>::P) + 16];
  typename C<S>::P pd;
  C<S>::defaults(&pd, method);
  C<S>::defaults(reinterpret_cast<typename C<S>::P*>(praw + 4), method);
  EXPECT_EQ(std::memcmp(praw + 4, &pd, sizeof pd), 0);
  std::memcpy(praw + 4, &p, sizeof p);
  EXPECT_EQ(C<S>::init(&h, reinterpret_cast<const typename C<S>::P*>(praw + 4)), KRBMS_ERR_ALIGNMENT);
  EXPECT_EQ(C<S>::step(&h, &m2, &a), KRBMS_ERR_NOT_INITIALIZED);
  EXPECT_EQ(a.current_a, S(0));
}

TEST(CoreApi, MisalignedControllerIsRefusedByEveryEntryPoint) {
  for (int k = 0; k < KRBMS_METHOD_COUNT; ++k) {
    misaligned_controller_is_refused_everywhere<double>(static_cast<krbms_method>(k));
    misaligned_controller_is_refused_everywhere<float>(static_cast<krbms_method>(k));
  }
}

TEST(CoreApi, HeaderCommentNamesTheMethodRecommendedGives) {
  // issue 25: krbms_core.h said "recommended" gives kof; the library gives kdo.
  // The comment of krbms_method_from_name must name what the function returns.
  std::ifstream in(std::string(KRBMS_SOURCE_DIR) + "/bindings/c/include/krbms_core.h");
  ASSERT_TRUE(in) << "krbms_core.h not found";
  krbms_method m;
  ASSERT_EQ(krbms_method_from_name("recommended", &m), KRBMS_OK);
  const std::string expected = std::string("\"recommended\" gives ") + krbms_method_name(m);
  std::string line, found;
  while (std::getline(in, line))
    if (line.find("\"recommended\" gives") != std::string::npos) found = line;
  EXPECT_NE(found.find(expected), std::string::npos) << "header: " << found << "\nexpected: " << expected;
}

TEST(CoreApi, StatusStringsAreDistinct) {
  std::set<std::string> seen;
  for (int s = KRBMS_OK; s <= KRBMS_ERR_NOT_INITIALIZED; ++s) {
    const std::string t = krbms_status_string(static_cast<krbms_status>(s));
    EXPECT_FALSE(t.empty());
    EXPECT_NE(t, "unknown status") << s;
    EXPECT_TRUE(seen.insert(t).second) << t;
  }
  EXPECT_STREQ(krbms_status_string(static_cast<krbms_status>(1000)), "unknown status");
  EXPECT_STREQ(krbms_status_string(KRBMS_OK), "ok");
}

/// A whole charge's readings through the C API and through the C++ factory:
/// every output field identical at every step.
template <class S>
void expect_same_as_cpp(const std::string& name) {
  SCOPED_TRACE(name + (std::is_same_v<S, float> ? " float" : " double"));
  krbms_method method;
  ASSERT_EQ(krbms_method_from_name(name.c_str(), &method), KRBMS_OK);
  const auto ms = readings(name);
  auto cpp = cpp_controller<S>(name);
  const typename C<S>::P p = params<S>(method);
  auto& h = handle<S>();
  ASSERT_EQ(C<S>::init(&h, &p), KRBMS_OK);
  std::uint32_t refits = 0;
  double r_abs = 0;
  for (std::size_t n = 0; n < ms.size(); ++n) {
    const StepResult<S> a = cpp->step(convert_measurement<S>(ms[n]));
    const typename C<S>::M m = cmeas<S>(ms[n]);
    typename C<S>::O b;
    ASSERT_EQ(C<S>::step(&h, &m, &b), KRBMS_OK);
    ASSERT_EQ(a.current_a, b.current_a) << "step " << n;
    ASSERT_EQ(a.i_k_a, b.i_k_a) << "step " << n;
    ASSERT_EQ(a.r_a, b.r_a) << "step " << n;
    ASSERT_EQ(a.ek_v, b.ek_v) << "step " << n;
    ASSERT_EQ(a.soc_obs, b.soc_obs) << "step " << n;
    ASSERT_EQ(a.flags, b.flags) << "step " << n;
    refits += (b.flags & KRBMS_FLAG_REFIT) ? 1u : 0u;
    r_abs += std::fabs(static_cast<double>(b.r_a));
  }
  typename C<S>::D d;
  ASSERT_EQ(C<S>::diag(&h, &d), KRBMS_OK);
  const ControllerCounters k = cpp->counters();
  EXPECT_EQ(d.steps, k.steps);
  EXPECT_EQ(d.refits, k.refits);
  EXPECT_EQ(d.refits, refits);
  EXPECT_EQ(d.refit_failures, k.refit_failures);
  EXPECT_EQ(d.method, method);
  const bool learns = name.rfind("kr", 0) == 0 && name != "kr_frozen";  // kof has no ridge
  EXPECT_EQ(refits, learns ? static_cast<std::uint32_t>(ms.size() / 10) : 0u);  // a refit every 10 steps
  if (name.rfind("kr", 0) == 0) {
    EXPECT_GT(r_abs, 0.0);  // R acted
  }
}

TEST(CoreApi, EveryMethodGivesTheCppControllersOutputsStepForStepInDouble) {
  for (const auto& info : methods())
    if (info.in_core) expect_same_as_cpp<double>(info.name);
}

TEST(CoreApi, EveryMethodGivesTheCppControllersOutputsStepForStepInFloat) {
  for (const auto& info : methods())
    if (info.in_core) expect_same_as_cpp<float>(info.name);
}

template <class S>
std::vector<typename C<S>::O> run_api(typename C<S>::H& h, const std::vector<Measurement<double>>& ms, std::size_t n) {
  std::vector<typename C<S>::O> out(n);
  for (std::size_t k = 0; k < n; ++k) {
    const typename C<S>::M m = cmeas<S>(ms[k]);
    EXPECT_EQ(C<S>::step(&h, &m, &out[k]), KRBMS_OK);
  }
  return out;
}

TEST(CoreApi, ResetRepeatsTheChargeExactlyAndKeepsFrozenWeights) {
  const auto ms = readings("kr");
  for (krbms_method m : {KRBMS_METHOD_KR, KRBMS_METHOD_KR_LINEAR, KRBMS_METHOD_MPC, KRBMS_METHOD_KR_FROZEN}) {
    SCOPED_TRACE(krbms_method_name(m));
    const krbms_params p = params<double>(m);
    ASSERT_EQ(krbms_init(&g_h, &p), KRBMS_OK);
    const auto first = run_api<double>(g_h, ms, 700);
    ASSERT_EQ(krbms_reset(&g_h), KRBMS_OK);
    krbms_diagnostics d;
    ASSERT_EQ(krbms_get_diagnostics(&g_h, &d), KRBMS_OK);
    EXPECT_EQ(d.steps, 0u);
    EXPECT_EQ(d.refits, 0u);
    EXPECT_EQ(d.last_r_a, 0.0);
    const auto second = run_api<double>(g_h, ms, 700);
    for (std::size_t k = 0; k < first.size(); ++k) {
      ASSERT_EQ(first[k].current_a, second[k].current_a) << k;
      ASSERT_EQ(first[k].r_a, second[k].r_a) << k;
    }
    if (m == KRBMS_METHOD_KR_FROZEN) {
      EXPECT_NE(second[0].r_a, 0.0);  // the weights act from step 0
    }
  }
}

TEST(CoreApi, DiagnosticsShowTheLastStepTheWeightsAndTheSize) {
  const auto ms = readings("kr");
  using Kr = KrController<double, KrHead::kReservoir>;
  Kr cpp(test::model(), test::context(), KrConfig<double>{});
  const krbms_params p = params<double>(KRBMS_METHOD_KR);
  ASSERT_EQ(krbms_init(&g_h, &p), KRBMS_OK);
  krbms_output o{};
  for (std::size_t n = 0; n < 1234; ++n) {
    cpp.step(ms[n]);
    const krbms_measurement m = cmeas<double>(ms[n]);
    krbms_step(&g_h, &m, &o);
  }
  krbms_diagnostics d;
  ASSERT_EQ(krbms_get_diagnostics(&g_h, &d), KRBMS_OK);
  EXPECT_EQ(d.steps, 1234u);
  EXPECT_EQ(d.refits, 123u);
  EXPECT_EQ(d.last_ek_v, o.ek_v);
  EXPECT_EQ(d.last_r_a, o.r_a);
  EXPECT_EQ(d.last_current_a, o.current_a);
  EXPECT_EQ(d.last_flags, o.flags);
  EXPECT_NE(d.last_ek_v, 0.0);
  EXPECT_EQ(d.gate, 1.0);
  ASSERT_EQ(d.n_weights, 16);
  double norm = 0;
  for (int k = 0; k < 16; ++k) {
    EXPECT_EQ(d.weights[k], cpp.weights()[k]) << k;
    norm += std::fabs(d.weights[k]);
  }
  EXPECT_GT(norm, 0.0);
  EXPECT_EQ(d.state_bytes, core_layout::core_sizes().kr);  // the core's own layout (core_layout.hpp)

  const krbms_params pl = params<double>(KRBMS_METHOD_KR_LINEAR);
  ASSERT_EQ(krbms_init(&g_h, &pl), KRBMS_OK);
  ASSERT_EQ(krbms_get_diagnostics(&g_h, &d), KRBMS_OK);
  EXPECT_EQ(d.n_weights, 8);
  const krbms_params pc = params<double>(KRBMS_METHOD_CCCV);
  ASSERT_EQ(krbms_init(&g_h, &pc), KRBMS_OK);
  ASSERT_EQ(krbms_get_diagnostics(&g_h, &d), KRBMS_OK);
  EXPECT_EQ(d.n_weights, 0);
  EXPECT_EQ(d.state_bytes, sizeof(CccvController<double>));

  // kof: the identified extra resistance (the true cell has more than believed).
  const krbms_params pk = params<double>(KRBMS_METHOD_KOF);
  ASSERT_EQ(krbms_init(&g_h, &pk), KRBMS_OK);
  KofController<double> kof(test::model(), test::context(), KofConfig<double>{});
  for (std::size_t n = 0; n < 600; ++n) {
    kof.step(ms[n]);
    const krbms_measurement m = cmeas<double>(ms[n]);
    krbms_step(&g_h, &m, &o);
  }
  ASSERT_EQ(krbms_get_diagnostics(&g_h, &d), KRBMS_OK);
  EXPECT_EQ(d.kof_r_extra_ohm, kof.extra_resistance());
  EXPECT_GT(d.kof_r_extra_ohm, 0.0);
  EXPECT_EQ(d.n_weights, 0);

  // The gate of kr_gated is a logistic product in (0, 1].
  const krbms_params pg = params<double>(KRBMS_METHOD_KR_GATED);
  ASSERT_EQ(krbms_init(&g_h, &pg), KRBMS_OK);
  run_api<double>(g_h, ms, 100);
  ASSERT_EQ(krbms_get_diagnostics(&g_h, &d), KRBMS_OK);
  EXPECT_GT(d.gate, 0.0);
  EXPECT_LE(d.gate, 1.0);
}

template <class S>
void expect_safe_under_garbage() {
  const std::vector<double> specials = {kNaN, kInf, -kInf, 1e300, -1e300, 0.0, -5.0, 4.2, 3.7, 0.5, 1e-300};
  std::mt19937_64 rng(7);
  std::uniform_int_distribution<std::size_t> pick(0, specials.size() - 1);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int mi = 0; mi < KRBMS_METHOD_COUNT; ++mi) {
    const auto method = static_cast<krbms_method>(mi);
    SCOPED_TRACE(krbms_method_name(method));
    const typename C<S>::P p = params<S>(method);
    auto& h = handle<S>();
    ASSERT_EQ(C<S>::init(&h, &p), KRBMS_OK);
    int bad = 0;
    for (int n = 0; n < 3000; ++n) {
      double f[5] = {double(n), 3.6 + 0.6 * u(rng), 2.0 * u(rng), 25.0 + 5.0 * u(rng), u(rng)};
      if (n % 3 == 0) f[1 + n % 4] = specials[pick(rng)];
      const bool finite = std::isfinite(static_cast<double>(static_cast<S>(f[1]))) &&
                          std::isfinite(static_cast<double>(static_cast<S>(f[2]))) &&
                          std::isfinite(static_cast<double>(static_cast<S>(f[3]))) &&
                          std::isfinite(static_cast<double>(static_cast<S>(f[4])));
      const typename C<S>::M m = {static_cast<S>(f[0]), static_cast<S>(f[1]), static_cast<S>(f[2]),
                                  static_cast<S>(f[3]), static_cast<S>(f[4])};
      typename C<S>::O o;
      ASSERT_EQ(C<S>::step(&h, &m, &o), KRBMS_OK);
      ASSERT_TRUE(std::isfinite(static_cast<double>(o.current_a))) << n;
      ASSERT_GE(o.current_a, S(0)) << n;
      ASSERT_LE(o.current_a, p.i_max_amp) << n;
      if (!finite) {
        ++bad;
        ASSERT_EQ(o.current_a, S(0)) << n;
        ASSERT_TRUE(o.flags & KRBMS_FLAG_BAD_INPUT) << n;
      }
    }
    typename C<S>::D d;
    ASSERT_EQ(C<S>::diag(&h, &d), KRBMS_OK);
    EXPECT_EQ(d.bad_inputs, static_cast<std::uint32_t>(bad));
    EXPECT_GT(bad, 0);
  }
}

TEST(CoreApi, GarbageInputsGiveAFiniteCurrentInRangeAndNaNGivesZero) {
  expect_safe_under_garbage<double>();
  expect_safe_under_garbage<float>();
}

TEST(CoreApi, StateSizesAreTheCppSizesAndFitTheHandles) {
  using KrF = KrController<double, KrHead::kReservoir>;
  using KrL = KrController<double, KrHead::kLinear>;
  // K-R as the core compiles it: without the host library's cache-line
  // alignment (KRBMS_HOT_ALIGN), which adds at most the padding of its
  // aligned members and never shrinks it.
  const core_layout::Sizes core = core_layout::core_sizes();
  EXPECT_EQ(krbms_state_bytes(KRBMS_METHOD_KR), core.kr);
  EXPECT_EQ(krbms_state_bytes(KRBMS_METHOD_KR_GATED), core.kr);
  EXPECT_EQ(krbms_state_bytes(KRBMS_METHOD_KR_LINEAR), core.kr_linear);
  EXPECT_EQ(krbms_state_bytesf(KRBMS_METHOD_KR), core.kr_f32);
  EXPECT_LE(core.kr_align, alignof(krbms_controller));
  EXPECT_GE(sizeof(KrF), core.kr);
  EXPECT_LE(sizeof(KrF), core.kr + 5 * 64);  // four aligned members and the tail, each under a line of padding
  EXPECT_GE(sizeof(KrL), core.kr_linear);
#if KRBMS_AVX_DISPATCH
  EXPECT_EQ(alignof(KrF), 64u);  // the host's K-R state on cache lines
#endif
  EXPECT_EQ(krbms_state_bytes(KRBMS_METHOD_MPC), sizeof(MpcController<double>));
  EXPECT_EQ(krbms_state_bytes(KRBMS_METHOD_KONLY), sizeof(KOnlyController<double>));
  EXPECT_EQ(krbms_state_bytes(KRBMS_METHOD_KOF), sizeof(KofController<double>));
  EXPECT_EQ(krbms_state_bytes(static_cast<krbms_method>(KRBMS_METHOD_COUNT)), 0u);
  EXPECT_EQ(sizeof(krbms_controller), static_cast<std::size_t>(KRBMS_CONTROLLER_BYTES));
  EXPECT_EQ(sizeof(krbms_controllerf), static_cast<std::size_t>(KRBMS_CONTROLLERF_BYTES));
  EXPECT_GE(alignof(krbms_controller), 16u);
  for (int k = 0; k < KRBMS_METHOD_COUNT; ++k) {
    EXPECT_LT(krbms_state_bytes(static_cast<krbms_method>(k)), sizeof(krbms_controller)) << k;
    EXPECT_LT(krbms_state_bytesf(static_cast<krbms_method>(k)), sizeof(krbms_controllerf)) << k;
  }
  EXPECT_EQ(KRBMS_OCV_MAX_POINTS, 64);
  EXPECT_EQ(KRBMS_MAX_WINDOW, KrF::kMaxWindow);
}

}  // namespace
}  // namespace krbms
