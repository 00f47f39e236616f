// Issue 8: sensor faults, the safety supervisor, the robustness campaign and
// the input boundaries they add. Supervisor rules are tested one by one at
// their threshold (just inside passes, just outside fails) and for debounce
// at count - 1, count and count + 1; expected values are derived from the
// rules in supervisor.hpp / docs/safety.md, never read back from the program.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>

#include "krbms/report/fault_report.hpp"
#include "krbms/base/constants.hpp"
#include "krbms/control/kr.hpp"
#include "krbms/control/supervisor.hpp"
#include "krbms/sim/error.hpp"
#include "krbms/study/fault_campaign.hpp"
#include "krbms/io/fault_toml.hpp"
#include "krbms/io/toml_io.hpp"
#include "krbms/sim/builtin_cells.hpp"
#include "krbms/sim/sensor_faults.hpp"
#include "cli_fixture.hpp"
#include "test_support.hpp"
#include "text_files.hpp"

#ifndef KRBMS_CLI
#error "KRBMS_CLI must be defined as the path of the built krbms binary"
#endif

namespace krbms {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

using krbms::test::contains;

template <class F>
std::string error_of(F&& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "(no error)";
}

// ---------------------------------------------------------------- rig --

/// A controller that asks for a fixed current and remembers what it was fed.
class StubController final : public Controller<double> {
 public:
  double current = 1.0;
  int steps = 0;
  Measurement<double> last{};
  void reset() noexcept override { steps = 0; }
  StepResult<double> step(const Measurement<double>& m) noexcept override {
    ++steps;
    last = m;
    StepResult<double> o;
    o.current_a = current;
    return o;
  }
  ControllerCounters counters() const noexcept override { return {}; }
};

/// A believed model with round numbers: OCV(SOC) = 3.0 + 1.2 SOC.
EcmModel<double> simple_model() {
  EcmModel<double> m;
  m.r0_ohm = 0.02;
  m.r1_ohm = 0.01;
  m.c1_farad = 1000.0;
  m.r2_ohm = 0.01;
  m.c2_farad = 10000.0;
  m.q_ah = 2.0;
  const double xs[2] = {0.0, 1.0}, ys[2] = {3.0, 4.2};
  m.ocv.assign(xs, ys, 2);
  return m;
}

ChargeContext<double> simple_context() {
  ChargeContext<double> c;
  c.i_max_amp = 2.0;
  return c;
}

/// Sigmas > 0 (frozen checks on) but noise_k = 0, so every bound is exact:
/// |dV| <= |dI| r_jump + n dv_rate, |I - I_applied| <= i_tol, |dT| <= n dT_rate,
/// |SOC - SOC_cc| <= soc_tol. The model check is off (huge tolerance) unless a test sets it.
SupervisorConfig<double> exact_config() {
  SupervisorConfig<double> c = supervisor_defaults(simple_model(), simple_context(), 1e-3, 1e-2, 0.1, 1e-3);
  c.noise_k = 0.0;
  c.model_tol_volt = 100.0;
  return c;
}

struct Rig {
  StubController inner;
  SupervisorConfig<double> cfg;
  Supervisor<double> sup;
  double applied = 0.0;
  int n = 0;
  StepResult<double> last{};

  explicit Rig(const SupervisorConfig<double>& c)
      : cfg(c), sup(inner, simple_model(), simple_context(), c) {
    EXPECT_EQ(check_supervisor_config(c), SupervisorConfigError::kOk);
  }
  /// good() of another step (the reference a jump check compares with).
  struct Probe {
    int n;
    double applied;
    Measurement<double> good() const {
      const double e = (n & 1) ? 1.0 : 0.0;
      Measurement<double> m;
      m.time_s = n;
      m.v_volt = 3.7 + 1e-7 * e;
      m.i_amp = applied + 1e-6 * e;
      m.temp_c = 25.0 + 1e-6 * e;
      m.soc = 0.5 + 1e-7 * e;
      return m;
    }
  };
  /// A reading consistent with the rig's history: V 3.7 V, I = the applied
  /// current, 25 degC, SOC 0.5, each nudged every other step so that no
  /// channel ever repeats bit for bit.
  Measurement<double> good() const {
    const double e = (n & 1) ? 1.0 : 0.0;
    Measurement<double> m;
    m.time_s = n;
    m.v_volt = 3.7 + 1e-7 * e;
    m.i_amp = applied + 1e-6 * e;
    m.temp_c = 25.0 + 1e-6 * e;
    m.soc = 0.5 + 1e-7 * e;
    return m;
  }
  Measurement<double> fed{};  ///< the last reading given to the supervisor
  StepResult<double> step(const Measurement<double>& m) {
    fed = m;
    last = sup.step(m);
    applied = last.current_a;
    ++n;
    return last;
  }
  void warm(int k = 5) {
    for (int i = 0; i < k; ++i) step(good());
  }
  bool failing(int check) const { return sup.status().failing & sup_bit(check); }
  bool latched() const { return sup.status().latched; }
};

// A rule: how to make its check fail or pass at the threshold, and the
// configuration that silences its neighbours (a jump while testing a range...).
struct Rule {
  using Configure = std::function<void(SupervisorConfig<double>&)>;
  using Reading = std::function<Measurement<double>(const Rig&, bool fail)>;
  Rule(const char* n, int c, Configure cf, Reading rd, std::uint32_t al = 0)
      : name(n), check(c), configure(std::move(cf)), reading(std::move(rd)), also(al) {}
  const char* name;
  int check;
  Configure configure;
  /// The reading just inside (fail = false) or just outside (fail = true) the bound.
  Reading reading;
  std::uint32_t also = 0;      ///< checks that necessarily fail with this one (a reading past v_max_plaus is also >= v_maximum)
  double stub_current = 1.0;   ///< what the wrapped controller asks for
  std::function<Measurement<double>(const Rig&)> good;  ///< empty: Rig::good()
  int threshold(const SupervisorConfig<double>& c) const { return check == kSupVModel ? c.model_debounce : c.debounce; }
};

constexpr double kEps = 1e-9;

/// x on even steps, one ulp further towards `dir` on odd ones: a value on one
/// side of a bound that never repeats bit for bit (the frozen checks stay quiet).
double alt(double x, int n, double dir) { return (n & 1) ? std::nextafter(x, dir) : x; }

std::vector<Rule> rules() {
  std::vector<Rule> r;
  auto quiet_jumps = [](SupervisorConfig<double>& c) {
    c.dv_rate_volt_per_s = 10.0;
    c.dt_rate_k_per_s = 1000.0;
    c.soc_tol = 10.0;
    c.i_tol_amp = 100.0;
  };
  auto none = [](SupervisorConfig<double>&) {};
  // The previous good() value of a channel (the reference of a jump check).
  auto prev = [](const Rig& g) {
    Rig::Probe p{g.n - 1, g.applied};
    return p.good();
  };
  r.push_back({"v_range_high", kSupVRange, quiet_jumps, [](const Rig& g, bool f) {
                 auto m = g.good();
                 const double b = g.cfg.v_max_plaus_volt;
                 m.v_volt = f ? alt(std::nextafter(b, 10.0), g.n, 10.0) : alt(b, g.n, 0.0);
                 return m;
               }, sup_bit(kSupOverVoltage)});
  r.push_back({"v_range_low", kSupVRange, quiet_jumps, [](const Rig& g, bool f) {
                 auto m = g.good();
                 const double b = g.cfg.v_min_plaus_volt;
                 m.v_volt = f ? alt(std::nextafter(b, 0.0), g.n, 0.0) : alt(b, g.n, 10.0);
                 return m;
               }});
  r.push_back({"v_jump", kSupVJump, none, [prev](const Rig& g, bool f) {
                 // Constant current since the last accepted sample: |dV| <= n_since x dv_rate.
                 // Failing readings stay 3.5 x dv_rate away while n_since grows 1, 2, 3.
                 auto m = g.good();
                 m.v_volt = f ? 3.7 + 3.5 * g.cfg.dv_rate_volt_per_s : prev(g).v_volt + g.cfg.dv_rate_volt_per_s - kEps;
                 if (f) m.v_volt = alt(m.v_volt, g.n, 10.0);
                 return m;
               }});
  r.push_back({"v_frozen", kSupVFrozen, quiet_jumps, [](const Rig& g, bool f) {
                 auto m = g.good();
                 m.v_volt = f ? g.fed.v_volt : std::nextafter(g.fed.v_volt, 10.0);
                 return m;
               }});
  Rule model{"v_model", kSupVModel,
             [quiet_jumps](SupervisorConfig<double>& c) {
               quiet_jumps(c);
               c.model_tol_volt = 0.05;
               c.model_debounce = 5;
             },
             [](const Rig& g, bool f) {
               // No current ever: V_model = OCV(SOC) = 3.0 + 1.2 SOC and the tolerance is model_tol.
               auto m = g.good();
               m.i_amp = 1e-6 * (g.n & 1);
               m.v_volt = 3.0 + 1.2 * m.soc + (f ? 0.05 + 1e-6 : 0.05 - 1e-6);
               return m;
             }};
  model.stub_current = 0.0;
  model.good = [](const Rig& g) {
    auto m = g.good();
    m.i_amp = 1e-6 * (g.n & 1);
    m.v_volt = 3.0 + 1.2 * m.soc;
    return m;
  };
  r.push_back(model);
  r.push_back({"i_range", kSupIRange, quiet_jumps, [](const Rig& g, bool f) {
                 auto m = g.good();
                 const double b = g.cfg.i_abs_max_plaus_amp;
                 m.i_amp = f ? alt(std::nextafter(b, 100.0), g.n, 100.0) : alt(b, g.n, 0.0);
                 return m;
               }});
  r.push_back({"i_jump", kSupIJump, none, [](const Rig& g, bool f) {
                 auto m = g.good();
                 m.i_amp = g.applied + g.cfg.i_tol_amp + (f ? 1e-6 : -1e-6);
                 if (f) m.i_amp = alt(m.i_amp, g.n, 100.0);
                 return m;
               }});
  r.push_back({"i_frozen", kSupIFrozen, quiet_jumps, [](const Rig& g, bool f) {
                 auto m = g.good();
                 m.i_amp = f ? g.fed.i_amp : std::nextafter(g.fed.i_amp, 100.0);
                 return m;
               }});
  r.push_back({"t_range_high", kSupTRange, quiet_jumps, [](const Rig& g, bool f) {
                 auto m = g.good();
                 const double b = g.cfg.t_max_plaus_c;
                 m.temp_c = f ? alt(std::nextafter(b, 1e3), g.n, 1e3) : alt(b, g.n, 0.0);
                 return m;
               }, sup_bit(kSupOverTemp)});
  r.push_back({"t_jump", kSupTJump, none, [prev](const Rig& g, bool f) {
                 auto m = g.good();
                 m.temp_c = f ? 25.0 + 3.5 * g.cfg.dt_rate_k_per_s : prev(g).temp_c + g.cfg.dt_rate_k_per_s - kEps;
                 if (f) m.temp_c = alt(m.temp_c, g.n, 100.0);
                 return m;
               }});
  r.push_back({"t_frozen", kSupTFrozen, quiet_jumps, [](const Rig& g, bool f) {
                 auto m = g.good();
                 m.temp_c = f ? g.fed.temp_c : std::nextafter(g.fed.temp_c, 100.0);
                 return m;
               }});
  r.push_back({"soc_range_high", kSupSocRange, quiet_jumps, [](const Rig& g, bool f) {
                 auto m = g.good();
                 const double b = g.cfg.soc_max_plaus;
                 m.soc = f ? alt(std::nextafter(b, 2.0), g.n, 2.0) : alt(b, g.n, 0.0);
                 return m;
               }});
  r.push_back({"soc_jump", kSupSocJump, none, [prev](const Rig& g, bool f) {
                 // SOC_cc = the last accepted reading + the charge applied since (1 A for 1 s on 2 Ah).
                 auto m = g.good();
                 const double cc = prev(g).soc + g.applied * 1.0 / (3600.0 * 2.0);
                 m.soc = f ? alt(cc + g.cfg.soc_tol + 0.03, g.n, 1.0) : cc + g.cfg.soc_tol - 1e-6;
                 return m;
               }});
  r.push_back({"soc_frozen", kSupSocFrozen, quiet_jumps, [](const Rig& g, bool f) {
                 auto m = g.good();
                 m.soc = f ? g.fed.soc : std::nextafter(g.fed.soc, 1.0);
                 return m;
               }});
  r.push_back({"over_voltage", kSupOverVoltage, quiet_jumps, [](const Rig& g, bool f) {
                 auto m = g.good();
                 const double b = g.cfg.v_maximum_volt;  // fails at >= v_maximum
                 m.v_volt = f ? alt(b, g.n, 10.0) : alt(std::nextafter(b, 0.0), g.n, 0.0);
                 return m;
               }});
  r.push_back({"over_temp", kSupOverTemp, quiet_jumps, [](const Rig& g, bool f) {
                 auto m = g.good();
                 const double b = g.cfg.t_max_charge_c;  // fails above t_max_charge
                 m.temp_c = f ? alt(std::nextafter(b, 100.0), g.n, 100.0) : alt(b, g.n, 0.0);
                 return m;
               }});
  r.push_back({"under_temp", kSupUnderTemp, quiet_jumps, [](const Rig& g, bool f) {
                 auto m = g.good();
                 const double b = g.cfg.t_min_charge_c;  // fails below t_min_charge
                 m.temp_c = f ? alt(std::nextafter(b, -100.0), g.n, -100.0) : alt(b, g.n, 100.0);
                 return m;
               }});
  return r;
}

struct RuleRig {
  const Rule& rule;
  Rig g;
  RuleRig(const Rule& r, const SupervisorConfig<double>& c) : rule(r), g(c) { g.inner.current = r.stub_current; }
  Measurement<double> good() const { return rule.good ? rule.good(g) : g.good(); }
  void warm(int k = 5) {
    for (int i = 0; i < k; ++i) g.step(good());
  }
};

SupervisorConfig<double> rule_config(const Rule& rule) {
  SupervisorConfig<double> c = exact_config();
  rule.configure(c);
  return c;
}

/// One test per rule (ctest lists each): Rules/SupervisorRule.*/<rule name>.
class SupervisorRule : public ::testing::TestWithParam<int> {};

TEST_P(SupervisorRule, FailsJustOutsideItsBoundAndPassesJustInside) {
  const std::vector<Rule> all = rules();
  const Rule& rule = all[static_cast<std::size_t>(GetParam())];
  for (bool fail : {false, true}) {
    RuleRig r(rule, rule_config(rule));
    r.warm();
    r.g.step(rule.reading(r.g, fail));
    EXPECT_EQ(r.g.failing(rule.check), fail) << rule.name << (fail ? ": just outside must fail" : ": just inside must pass");
    EXPECT_EQ(r.g.sup.status().failing & ~(sup_bit(rule.check) | rule.also), 0u) << rule.name << ": no other check may fail";
    EXPECT_FALSE(r.g.latched()) << rule.name << ": one failure never latches (debounce " << r.g.cfg.debounce << ")";
  }
}

TEST_P(SupervisorRule, LatchesAtItsDebounceCountNotBefore) {
  const std::vector<Rule> all = rules();
  const Rule& rule = all[static_cast<std::size_t>(GetParam())];
  for (int count : {-1, 0, 1}) {  // threshold - 1, threshold, threshold + 1 failing steps
    RuleRig r(rule, rule_config(rule));
    Rig& g = r.g;
    r.warm();
    const int thr = rule.threshold(g.cfg);
    const int fails = thr + count;
    double before = g.applied;
    for (int k = 1; k <= fails; ++k) {
      const int step_index = g.n;
      const StepResult<double> o = g.step(rule.reading(g, true));
      if (k < thr) {
        EXPECT_FALSE(g.latched()) << rule.name << " after " << k << " of " << thr;
        // A reading in doubt never lets the current rise.
        EXPECT_LE(o.current_a, before) << rule.name;
        EXPECT_TRUE(o.flags & kFlagSupHold) << rule.name;
      } else if (k == thr) {
        EXPECT_TRUE(g.latched()) << rule.name << " must latch at failure " << thr;
        EXPECT_EQ(o.current_a, 0.0) << rule.name << ": 0 A in the latching step";
        EXPECT_TRUE(g.sup.status().latched_by & sup_bit(rule.check)) << rule.name;
        EXPECT_EQ(g.sup.status().latch_step, static_cast<std::uint32_t>(step_index)) << rule.name;
      } else {
        EXPECT_TRUE(g.latched()) << rule.name;
        EXPECT_EQ(o.current_a, 0.0) << rule.name << ": stays at 0 A";
        EXPECT_TRUE(o.flags & kFlagSupLatched) << rule.name;
      }
      before = o.current_a;
    }
    EXPECT_EQ(g.latched(), count >= 0) << rule.name << " with " << fails << " failures";
    if (count >= 0) {  // latched until reset, whatever comes next
      for (int k = 0; k < 3; ++k) EXPECT_EQ(g.step(r.good()).current_a, 0.0) << rule.name;
      g.sup.reset();
      g.applied = 0.0;
      EXPECT_FALSE(g.latched()) << rule.name << ": reset() clears the latch";
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Rules, SupervisorRule, ::testing::Range(0, static_cast<int>(rules().size())),
                         [](const ::testing::TestParamInfo<int>& info) {
                           return std::string(rules()[static_cast<std::size_t>(info.param)].name);
                         });

TEST(Supervisor, EveryCheckHasARuleTest) {
  std::uint32_t covered = sup_bit(kSupNonFinite);  // NonFiniteReadingGivesZeroAmpsInTheSameStepAndLatches
  for (const Rule& r : rules()) covered |= sup_bit(r.check);
  EXPECT_EQ(covered, (1u << kSupChecks) - 1);
}

TEST(Supervisor, DebounceCountsDownOnPassingStepsLikeFoxBms) {
  // Counter +1 on a failing step, -1 on a passing one (never below 0); trips at 3.
  const Rule rule = rules()[1];  // v_range_low
  RuleRig r(rule, rule_config(rule));
  r.warm();
  // F P F P F P ...: the counter never exceeds 1.
  for (int k = 0; k < 20; ++k) r.g.step(k % 2 == 0 ? rule.reading(r.g, true) : r.good());
  EXPECT_FALSE(r.g.latched());
  r.warm(4);
  ASSERT_EQ(r.g.sup.status().counter[kSupVRange], 0);
  // F F P F: 1, 2, 1, 2 -- then F: 3 trips.
  for (bool f : {true, true, false, true}) r.g.step(f ? rule.reading(r.g, true) : r.good());
  EXPECT_EQ(r.g.sup.status().counter[kSupVRange], 2);
  EXPECT_FALSE(r.g.latched());
  r.g.step(rule.reading(r.g, true));
  EXPECT_TRUE(r.g.latched());
}

TEST(Supervisor, NonFiniteReadingGivesZeroAmpsInTheSameStepAndLatches) {
  const double bad[] = {kNaN, kInf, -kInf};
  for (int ch = 0; ch < 4; ++ch)
    for (double b : bad) {
      Rig g(exact_config());
      g.warm();
      ASSERT_GT(g.applied, 0.0);
      Measurement<double> m = g.good();
      channel_value(m, static_cast<SensorChannel>(ch)) = b;
      const StepResult<double> o = g.step(m);
      EXPECT_EQ(o.current_a, 0.0) << "channel " << ch;
      EXPECT_TRUE(g.latched());
      EXPECT_EQ(g.sup.status().latched_by, sup_bit(kSupNonFinite));
      EXPECT_EQ(g.sup.status().latch_step, 5u);
      EXPECT_TRUE(o.flags & kFlagBadInput);
      const int inner_steps = g.inner.steps;
      EXPECT_EQ(g.step(g.good()).current_a, 0.0);
      EXPECT_EQ(g.inner.steps, inner_steps) << "a latched supervisor no longer steps the controller";
    }
}

TEST(Supervisor, ASingleIsolatedSpikeNeverTripsAndIsNotPassedOn) {
  struct Spike { int ch; double amp; };
  for (const Spike s : {Spike{0, 0.5}, Spike{0, -0.5}, Spike{1, 5.0}, Spike{1, -5.0}, Spike{2, 10.0}, Spike{3, 0.2}}) {
    Rig g(exact_config());
    g.warm(10);
    const double held = g.applied;
    Measurement<double> m = g.good();
    const double clean_v = m.v_volt;
    channel_value(m, static_cast<SensorChannel>(s.ch)) += s.amp;
    const StepResult<double> o = g.step(m);
    EXPECT_TRUE(o.flags & kFlagSupHold) << s.ch;
    EXPECT_LE(o.current_a, held) << s.ch;
    if (s.ch == 0) {
      EXPECT_NEAR(g.inner.last.v_volt, clean_v, 1e-6) << "the controller gets the last accepted V";
    }
    for (int k = 0; k < 100; ++k) g.step(g.good());
    EXPECT_FALSE(g.latched()) << "channel " << s.ch << " spike " << s.amp;
    EXPECT_EQ(g.sup.status().counter[kSupVJump] + g.sup.status().counter[kSupIJump], 0);
  }
}

TEST(Supervisor, GradedVoltageLimitsDerateStopAndLatch) {
  SupervisorConfig<double> c = exact_config();
  c.dv_rate_volt_per_s = 10.0;  // voltage steps of this test are not jumps
  Rig g(c);
  g.inner.current = 2.0;  // the controller always asks for I_max
  g.warm();
  ASSERT_DOUBLE_EQ(g.applied, 2.0);
  // Above the operating level: I <= I_applied - (V - V_op) / r_derate.
  Measurement<double> m = g.good();
  m.v_volt = c.v_operating_volt + 0.004;
  StepResult<double> o = g.step(m);
  EXPECT_NEAR(o.current_a, 2.0 - 0.004 / c.derate_ohm, 1e-12);
  EXPECT_TRUE(o.flags & kFlagSupDerated);
  EXPECT_TRUE(o.flags & kFlagSupAboveOperating);
  // Below it the rise is bounded the same way: I <= I_applied + (V_op - V) / r_derate.
  const double i1 = o.current_a;
  m = g.good();
  m.v_volt = c.v_operating_volt - 0.001;
  o = g.step(m);
  EXPECT_NEAR(o.current_a, i1 + 0.001 / c.derate_ohm, 1e-12);
  // Just below the recommended level: still derated, not zero.
  m = g.good();
  m.v_volt = std::nextafter(c.v_recommended_volt, 0.0);
  o = g.step(m);
  EXPECT_GT(o.current_a, 0.0);
  EXPECT_FALSE(o.flags & kFlagSupAboveRecommended);
  // At the recommended level: 0 A, not latched.
  m = g.good();
  m.v_volt = c.v_recommended_volt;
  o = g.step(m);
  EXPECT_EQ(o.current_a, 0.0);
  EXPECT_TRUE(o.flags & kFlagSupAboveRecommended);
  EXPECT_FALSE(g.latched());
  // Back below the operating level the current recovers by (V_op - V) / r_derate per step.
  m = g.good();
  m.v_volt = c.v_operating_volt - 0.010;
  o = g.step(m);
  EXPECT_NEAR(o.current_a, 0.010 / c.derate_ohm, 1e-12);
  EXPECT_FALSE(g.latched());
}

TEST(Supervisor, ModelToleranceGrowsWithTheAppliedCurrent) {
  // One step at 0 A, then the stub's 1 A: V_model(step 1) = OCV(0.5) + 1 A (R0 + (1 - a1) R1 + (1 - a2) R2),
  // tolerance = model_tol + model_r x 1 A (the envelope is the applied current).
  SupervisorConfig<double> c = exact_config();
  c.dv_rate_volt_per_s = 10.0;
  c.model_tol_volt = 0.05;
  c.model_r_ohm = 0.1;
  c.model_debounce = 2;
  const EcmModel<double> md = simple_model();
  const double a1 = std::exp(-1.0 / (md.r1_ohm * md.c1_farad)), a2 = std::exp(-1.0 / (md.r2_ohm * md.c2_farad));
  const double soc1 = 0.5 + 1e-9;  // not bit-equal to step 0's 0.5 (the frozen check would replace it)
  const double v_model = 3.0 + 1.2 * soc1 + 1.0 * (md.r0_ohm + (1 - a1) * md.r1_ohm + (1 - a2) * md.r2_ohm);
  const double tol = 0.05 + 0.1 * 1.0;
  for (bool fail : {false, true}) {
    Rig g(c);
    Measurement<double> m = g.good();
    m.v_volt = 3.6;
    g.step(m);  // at rest, exact
    ASSERT_DOUBLE_EQ(g.applied, 1.0);
    m = g.good();
    m.soc = soc1;
    m.v_volt = v_model + tol + (fail ? 1e-6 : -1e-6);
    g.step(m);
    EXPECT_EQ(g.failing(kSupVModel), fail);
    EXPECT_NEAR(g.sup.status().model_residual_v, m.v_volt - v_model, 1e-12);
  }
}

// ------------------------------------------------------ configuration --

TEST(SupervisorConfig, EachMisorderedVoltageLevelSetIsRejectedNamingTheLevels) {
  struct Case { double op, rec, max; const char* a; const char* b; SupervisorConfigError e; };
  const Case cases[] = {
      {4.21, 4.20, 4.25, "v_operating_volt", "v_recommended_volt", SupervisorConfigError::kOperatingNotBelowRecommended},
      {4.20, 4.25, 4.21, "v_recommended_volt", "v_maximum_volt", SupervisorConfigError::kRecommendedNotBelowMaximum},
      {4.21, 4.25, 4.20, "v_recommended_volt", "v_maximum_volt", SupervisorConfigError::kRecommendedNotBelowMaximum},
      {4.25, 4.20, 4.21, "v_operating_volt", "v_recommended_volt", SupervisorConfigError::kOperatingNotBelowRecommended},
      {4.25, 4.21, 4.20, "v_operating_volt", "v_recommended_volt", SupervisorConfigError::kOperatingNotBelowRecommended},
      {4.20, 4.20, 4.25, "v_operating_volt", "v_recommended_volt", SupervisorConfigError::kOperatingNotBelowRecommended},
      {4.20, 4.25, 4.25, "v_recommended_volt", "v_maximum_volt", SupervisorConfigError::kRecommendedNotBelowMaximum},
  };
  for (const Case& k : cases) {
    SupervisorConfig<double> c;
    c.v_operating_volt = k.op;
    c.v_recommended_volt = k.rec;
    c.v_maximum_volt = k.max;
    EXPECT_EQ(check_supervisor_config(c), k.e) << k.op << " " << k.rec << " " << k.max;
    const std::string msg = error_of([&] { validate(c, "sup.toml"); });
    EXPECT_CONTAINS(msg, "sup.toml");
    EXPECT_CONTAINS(msg, k.a);
    EXPECT_CONTAINS(msg, k.b);
    EXPECT_CONTAINS(msg, "operating < recommended < maximum");
  }
  SupervisorConfig<double> ok;
  EXPECT_EQ(check_supervisor_config(ok), SupervisorConfigError::kOk);
  EXPECT_NO_THROW(validate(ok, "x"));
  // The other orderings and ranges.
  SupervisorConfig<double> c = ok;
  c.t_min_charge_c = 50.0;
  EXPECT_CONTAINS(error_of([&] { validate(c, "x"); }), "t_min_charge_c = 50 must be below t_max_charge_c = 45");
  c = ok;
  c.v_max_plaus_volt = 4.22;
  EXPECT_CONTAINS(error_of([&] { validate(c, "x"); }), "v_maximum_volt");
  c = ok;
  c.debounce = 0;
  EXPECT_CONTAINS(error_of([&] { validate(c, "x"); }), "debounce");
  c = ok;
  c.derate_ohm = kNaN;
  EXPECT_CONTAINS(error_of([&] { validate(c, "x"); }), "derate_ohm = NaN");
}

TEST(SupervisorConfig, TomlFileIsCheckedAtLoadTimeWithLineAndLevels) {
  const SupervisorOverrides o = load_supervisor_toml(std::string(KRBMS_SOURCE_DIR) + "/examples/faults/supervisor.toml");
  ASSERT_EQ(o.values.size(), 6u);
  std::map<std::string, double> v(o.values.begin(), o.values.end());
  EXPECT_EQ(v.at("v_operating_volt"), 4.20);
  EXPECT_EQ(v.at("v_maximum_volt"), 4.25);
  EXPECT_EQ(v.at("model_debounce"), 30.0);
  std::string msg = error_of([] { parse_supervisor_toml("v_maximum_volt = 4.25\nv_recommended_volt = 4.30\n", "s.toml"); });
  EXPECT_CONTAINS(msg, "s.toml:");
  EXPECT_CONTAINS(msg, "v_recommended_volt = 4.3 must be below v_maximum_volt = 4.25");
  msg = error_of([] { parse_supervisor_toml("v_operating_volt = 4.22\n", "s.toml"); });
  EXPECT_CONTAINS(msg, "s.toml:1: v_operating_volt = 4.22 must be below v_recommended_volt = 4.21");
  EXPECT_CONTAINS(error_of([] { parse_supervisor_toml("\ndebounce = 2.5\n", "s.toml"); }), "s.toml:2: debounce = 2.5");
  EXPECT_CONTAINS(error_of([] { parse_supervisor_toml("frozen_check = 1\n", "s.toml"); }), "must be a boolean");
  EXPECT_CONTAINS(error_of([] { parse_supervisor_toml("v_op = 4.2\n", "s.toml"); }), "unknown key 'v_op'");
  EXPECT_CONTAINS(error_of([] { parse_supervisor_toml("derate_ohm = \"x\"\n", "s.toml"); }), "must be a number");
  EXPECT_CONTAINS(error_of([] { parse_supervisor_toml("derate_ohm = nan\n", "s.toml"); }), "must be a finite number");
  // Applied per cell and scenario on top of the derived defaults.
  const SupervisorConfig<double> c =
      supervisor_config_for(builtin_cell("RW9"), builtin_scenario("S5"), parse_supervisor_toml("debounce = 5\n", "s.toml"));
  EXPECT_EQ(c.debounce, 5);
  EXPECT_DOUBLE_EQ(c.derate_ohm, sup::kDerateResistanceFactor * believed_model(builtin_cell("RW9"), builtin_scenario("S5")).r0_ohm);
}

// ------------------------------------------------------------- faults --

Measurement<double> flat(double t) {
  Measurement<double> m;
  m.time_s = t;
  m.v_volt = 3.8;
  m.i_amp = 1.0;
  m.temp_c = 25.0;
  m.soc = 0.5;
  return m;
}

TEST(FaultInjector, EachKindCorruptsOnlyItsChannelInsideItsWindow) {
  auto run = [](const SensorFault& f, int steps, std::uint64_t seed = 1) {
    FaultPlan p;
    p.faults.push_back(f);
    FaultInjector inj(p, seed);
    std::vector<Measurement<double>> out;
    for (int n = 0; n < steps; ++n) {
      Measurement<double> m = flat(n);
      m.v_volt += 0.001 * n;  // a moving reading
      inj.apply(m, 1.0);
      out.push_back(m);
    }
    return out;
  };
  SensorFault f;
  f.channel = SensorChannel::kVoltage;
  f.onset_s = 3;
  f.duration_s = 2;  // samples 3 and 4
  f.kind = FaultKind::kDropoutNan;
  auto o = run(f, 8);
  for (int n = 0; n < 8; ++n) {
    EXPECT_EQ(std::isnan(o[n].v_volt), n == 3 || n == 4) << n;
    EXPECT_EQ(o[n].i_amp, 1.0);
    EXPECT_EQ(o[n].soc, 0.5);
  }
  f.kind = FaultKind::kDropoutStale;  // the reading of step 2 repeated
  o = run(f, 8);
  EXPECT_EQ(o[3].v_volt, 3.8 + 0.002);
  EXPECT_EQ(o[4].v_volt, 3.8 + 0.002);
  EXPECT_EQ(o[5].v_volt, 3.8 + 0.005);
  f.kind = FaultKind::kStuck;
  f.magnitude = kNaN;  // frozen at the onset's reading
  o = run(f, 8);
  EXPECT_EQ(o[3].v_volt, 3.8 + 0.003);
  EXPECT_EQ(o[4].v_volt, 3.8 + 0.003);
  f.magnitude = 3.9;
  o = run(f, 8);
  EXPECT_EQ(o[4].v_volt, 3.9);
  f.kind = FaultKind::kOffset;
  f.magnitude = -0.02;
  o = run(f, 8);
  EXPECT_DOUBLE_EQ(o[3].v_volt, 3.8 + 0.003 - 0.02);
  EXPECT_DOUBLE_EQ(o[5].v_volt, 3.8 + 0.005);
  f.kind = FaultKind::kDrift;
  f.duration_s = kInf;
  f.ramp_s = 4;
  o = run(f, 10);
  EXPECT_DOUBLE_EQ(o[3].v_volt, 3.8 + 0.003);          // 0 % of the ramp
  EXPECT_DOUBLE_EQ(o[5].v_volt, 3.8 + 0.005 - 0.01);   // half way: -10 mV
  EXPECT_DOUBLE_EQ(o[9].v_volt, 3.8 + 0.009 - 0.02);   // beyond the ramp: the full -20 mV
  f.kind = FaultKind::kSpike;
  f.channel = SensorChannel::kCurrent;
  f.magnitude = 5.0;
  f.rate_per_s = 1.0;  // probability 1 per 1 s step: every active step spikes
  f.duration_s = 3;
  o = run(f, 8);
  for (int n = 3; n < 6; ++n) EXPECT_EQ(std::fabs(o[n].i_amp - 1.0), 5.0) << n;
  EXPECT_EQ(o[6].i_amp, 1.0);
  EXPECT_EQ(o[4].v_volt, 3.8 + 0.004);
  // Same seed, same realization; another seed, another one (signs of 40 spikes).
  f.duration_s = 40;
  const auto a = run(f, 50, 7), b = run(f, 50, 7), c = run(f, 50, 8);
  int diff = 0;
  for (int n = 0; n < 50; ++n) {
    EXPECT_EQ(a[n].i_amp, b[n].i_amp);
    diff += a[n].i_amp != c[n].i_amp;
  }
  EXPECT_GT(diff, 0);
}

TEST(FaultInjector, ValidationNamesTheField) {
  SensorFault f;
  f.onset_s = -1;
  EXPECT_CONTAINS(error_of([&] { validate(f, "fault 1"); }), "fault 1: onset_s = -1");
  f = SensorFault{};
  f.kind = FaultKind::kSpike;
  f.magnitude = 0.5;
  EXPECT_CONTAINS(error_of([&] { validate(f, "w"); }), "rate_per_s = 0: must be > 0 for a spike fault");
  f = SensorFault{};
  f.kind = FaultKind::kDrift;
  f.magnitude = 0.1;
  EXPECT_CONTAINS(error_of([&] { validate(f, "w"); }), "ramp_s");
  f = SensorFault{};
  f.magnitude = 50.0;  // a 50 V offset on the voltage channel
  EXPECT_CONTAINS(error_of([&] { validate(f, "w"); }), "magnitude (voltage) = 50");
  f = SensorFault{};
  f.duration_s = kNaN;
  EXPECT_CONTAINS(error_of([&] { validate(f, "w"); }), "duration_s = NaN");
}

TEST(FaultToml, ExampleFileAndEachErrorNamesFileLineAndKey) {
  const FaultPlan p = load_fault_plan_toml(std::string(KRBMS_SOURCE_DIR) + "/examples/faults/faults.toml");
  ASSERT_EQ(p.faults.size(), 3u);
  EXPECT_EQ(p.faults[0].kind, FaultKind::kSpike);
  EXPECT_EQ(p.faults[0].rate_per_s, 0.02);
  EXPECT_EQ(p.faults[1].kind, FaultKind::kDrift);
  EXPECT_EQ(p.faults[1].ramp_s, 600.0);
  EXPECT_TRUE(std::isinf(p.faults[1].duration_s));
  EXPECT_EQ(p.faults[2].channel, SensorChannel::kSoc);
  EXPECT_EQ(p.faults[2].magnitude, -0.15);
  const std::string head = "[[fault]]\nkind = \"offset\"\nchannel = \"voltage\"\n";
  struct Bad { std::string text, expect; };
  const Bad bad[] = {
      {head + "onset_s = 1\nmagnitude = 0.1\nfoo = 1\n", "f.toml:6: unknown key 'fault[1].foo'"},
      {head + "onset_s = \"1\"\nmagnitude = 0.1\n", "f.toml:4: key 'fault[1].onset_s' must be a number, got string"},
      {head + "magnitude = 0.1\n", "missing key 'onset_s'"},
      {head + "onset_s = 1\n", "missing key 'magnitude'"},
      {"[[fault]]\nkind = \"warp\"\nchannel = \"voltage\"\nonset_s = 1\n", "f.toml:2: fault[1].kind: kind = \"warp\": unknown fault kind (kinds: dropout_nan"},
      {"[[fault]]\nkind = \"offset\"\nchannel = \"pressure\"\nonset_s = 1\nmagnitude = 1\n", "unknown sensor channel (channels: voltage, current, temperature, soc)"},
      {head + "onset_s = -5\nmagnitude = 0.1\n", "f.toml:4: fault 1: onset_s = -5: must be >= 0"},
      {head + "onset_s = 1\nmagnitude = nan\n", "magnitude = NaN: must be finite"},
      {"[[fault]]\nkind = \"spike\"\nchannel = \"current\"\nonset_s = 1\nmagnitude = 5\n", "missing key 'rate_per_s'"},
      {"[[fault]]\nkind = \"drift\"\nchannel = \"current\"\nonset_s = 1\nmagnitude = 0.1\n", "missing key 'ramp_s'"},
      {"fault = 3\n", "f.toml:1: key 'fault' must be an array of tables"},
      {"x = 1\n", "unknown key 'x'"},
      {"", "no [[fault]] table"},
      {"[[fault]]\nkind = \"offset\"\nx = [[[[1]]]]\n", "f.toml:3: key 'fault[0].x[0]' nests 5 levels deep"},
      {"# \xc2\xb0" "C\n", "f.toml:1: non-ASCII byte 0xC2"},
      {"[[fault\n", "f.toml:1: TOML syntax error"},
  };
  for (const Bad& b : bad) EXPECT_CONTAINS(error_of([&] { parse_fault_plan_toml(b.text, "f.toml"); }), b.expect);
  std::string many;
  for (int k = 0; k < 65; ++k) many += "[[fault]]\nkind = \"dropout_nan\"\nchannel = \"soc\"\nonset_s = 1\n";
  EXPECT_CONTAINS(error_of([&] { parse_fault_plan_toml(many, "f.toml"); }), "65 faults, at most 64");
}

TEST(TomlGuards, CellAndScenarioFilesRefuseDeepNestingAndNonAscii) {
  const std::string cell = cell_to_toml(builtin_cell("RW9"));
  EXPECT_CONTAINS(error_of([&] { parse_cell_toml(cell + "deep = [[[[[1.0]]]]]\n", "c.toml"); }), "c.toml:");
  EXPECT_CONTAINS(error_of([&] { parse_cell_toml(cell + "deep = [[[[[1.0]]]]]\n", "c.toml"); }), "nests 5 levels deep");
  EXPECT_CONTAINS(error_of([&] { parse_scenario_toml("name = \"k\xc3\xa4lt\"\n", "s.toml"); }), "s.toml:1: non-ASCII byte 0xC3");
  // Non-ASCII names survive as \u escapes: the written file is ASCII and reads back equal.
  CellParams c = builtin_cell("RW9");
  c.name = "RW9 k\xc3\xa4lt \xe2\x80\x93 \xf0\x9f\x94\x8b";
  const std::string text = cell_to_toml(c);
  for (unsigned char ch : text) ASSERT_LT(ch, 0x80);
  EXPECT_CONTAINS(text, "\\u00E4");
  EXPECT_CONTAINS(text, "\\U0001F50B");
  EXPECT_EQ(parse_cell_toml(text, "c.toml").name, c.name);
}

// ---------------------------------------------------- closed loop --

SimRequest closed_loop(const std::string& method, const FaultPlan& plan, bool supervised, double horizon = 1200) {
  SimRequest r;
  r.cell = builtin_cell("RW9");
  r.scenario = builtin_scenario("S5");
  r.scenario.horizon_s = horizon;
  r.method = method;
  r.faults = plan;
  r.fault_seed = 99;
  r.record_trace = true;
  if (supervised) r.supervisor = default_supervisor_config(r.cell, r.scenario);
  return r;
}

TEST(FaultsClosedLoop, FaultsUseTheirOwnStreamAndNeverShiftTheNoise) {
  const SimResult clean = simulate(closed_loop("konly", {}, false));
  // A fault that starts after the window changes nothing.
  FaultPlan late;
  SensorFault f;
  f.kind = FaultKind::kSpike;
  f.channel = SensorChannel::kCurrent;
  f.magnitude = 5.0;
  f.rate_per_s = 0.5;
  f.onset_s = 5000;
  late.faults.push_back(f);
  const SimResult a = simulate(closed_loop("konly", late, false));
  EXPECT_EQ(a.record.ov_mv, clean.record.ov_mv);
  EXPECT_EQ(a.record.t80_s, clean.record.t80_s);
  // Random spikes on the current channel, which K-only never reads: the
  // voltage readings (the noise stream) and the whole charge are unchanged.
  late.faults[0].onset_s = 100;
  const SimResult b = simulate(closed_loop("konly", late, false));
  EXPECT_GT(b.safety.fault_active_steps, 1000u);
  ASSERT_EQ(b.trace.size(), clean.trace.size());
  for (std::size_t k = 0; k < b.trace.size(); ++k) {
    ASSERT_EQ(b.trace[k].v_meas_volt, clean.trace[k].v_meas_volt) << k;
    ASSERT_EQ(b.trace[k].current_a, clean.trace[k].current_a) << k;
  }
}

TEST(FaultsClosedLoop, DetectionAndReactionTimesInSteps) {
  const int n_debounce = default_supervisor_config(builtin_cell("RW9"), builtin_scenario("S5")).debounce;
  auto latch_of = [](const SimResult& r) { return static_cast<int>(r.safety.latch_step); };
  SensorFault f;
  f.onset_s = 300;
  f.channel = SensorChannel::kVoltage;
  // Non-finite: 0 A in the very step that reads it.
  f.kind = FaultKind::kDropoutNan;
  f.duration_s = 1;
  SimResult r = simulate(closed_loop("kr", {{f}}, true));
  ASSERT_TRUE(r.safety.latched);
  EXPECT_EQ(latch_of(r), 300);
  EXPECT_GT(r.trace[299].current_a, 0.0);
  for (std::size_t k = 300; k < r.trace.size(); ++k) ASSERT_EQ(r.trace[k].current_a, 0.0) << k;
  // Frozen at the onset's reading: the first repeat is the sample after the
  // onset, so the first failing step is 301 and the latch at 301 + N - 1.
  f.kind = FaultKind::kStuck;
  f.magnitude = kNaN;
  f.duration_s = 600;
  r = simulate(closed_loop("kr", {{f}}, true));
  ASSERT_TRUE(r.safety.latched);
  EXPECT_EQ(latch_of(r), 301 + n_debounce - 1);
  EXPECT_EQ(r.safety.latched_by, sup_bit(kSupVFrozen));
  // Held (never rising) between the first failing step and the latch.
  for (int k = 301; k < 301 + n_debounce - 1; ++k) EXPECT_LE(r.trace[k].current_a, r.trace[300].current_a + 1e-15) << k;
  EXPECT_EQ(r.trace[301 + n_debounce - 1].current_a, 0.0);
  // A persistent SOC-estimate jump: failing from the onset, latched at 300 + N - 1.
  f.kind = FaultKind::kOffset;
  f.channel = SensorChannel::kSoc;
  f.magnitude = -0.2;
  f.duration_s = kInf;
  r = simulate(closed_loop("konly", {{f}}, true));
  ASSERT_TRUE(r.safety.latched);
  EXPECT_EQ(latch_of(r), 300 + n_debounce - 1);
  EXPECT_EQ(r.safety.latched_by, sup_bit(kSupSocJump));
  // Without the supervisor K-only believes the cell emptier and overshoots far more.
  const SimResult bare = simulate(closed_loop("konly", {{f}}, false, 7200));
  const SimResult clean = simulate(closed_loop("konly", {}, false, 7200));
  EXPECT_GT(bare.record.ov_mv, clean.record.ov_mv + 50.0);
}

TEST(FaultsClosedLoop, SupervisorHoldsTheVoltageOfEveryControllerOnACleanCharge) {
  // The safety goal's 10 mV on fault-free charges, for a controller that
  // overshoots by ~130 mV on its own (K-only, aged cell), and no false trip.
  for (const char* m : {"cccv", "mpc", "konly", "kr", "kof", "kdo", "kad", "oracle"}) {
    const SimResult r = simulate(closed_loop(m, {}, true, 7200));
    EXPECT_LE(r.record.ov_mv, 10.0) << m;
    EXPECT_FALSE(r.safety.latched) << m;
    EXPECT_EQ(r.safety.nonfinite_current_steps + r.safety.out_of_range_current_steps, 0u) << m;
    EXPECT_LT(r.safety.max_model_ratio, 1.0) << m;
  }
  EXPECT_GT(simulate(closed_loop("konly", {}, false, 7200)).record.ov_mv, 100.0);
}

// --------------------------------------------------------- campaign --

FaultsConfig tiny_campaign(unsigned threads) {
  FaultsConfig c = default_faults_config(true);
  c.cells = {builtin_cell("RW9")};
  Scenario s = builtin_scenario("S5");
  s.horizon_s = 900;
  c.scenarios = {s};
  c.methods = {"cccv", "kof"};
  c.faults = {"none", "dropout_nan", "single_spike"};
  c.trials = 2;
  c.fuzz_sequences = 30;
  c.fuzz_steps = 16;
  c.fuzz_methods = {"kof"};
  c.threads = threads;
  return c;
}

TEST(FaultsCampaign, BitIdenticalForAnyThreadCountAndPairedOnTrials) {
  const FaultsResult a = run_faults(tiny_campaign(1)), b = run_faults(tiny_campaign(2));
  ASSERT_EQ(a.runs.size(), 1u * 1 * 2 * 3 * 2 * 2);
  ASSERT_EQ(a.runs.size(), b.runs.size());
  for (std::size_t k = 0; k < a.runs.size(); ++k) EXPECT_EQ(fault_run_json(a.runs[k]).dump(), fault_run_json(b.runs[k]).dump());
  ASSERT_EQ(a.fuzz.size(), 4u);  // kof x double/float x bare/supervised
  for (std::size_t k = 0; k < a.fuzz.size(); ++k) EXPECT_EQ(a.fuzz[k].steps, b.fuzz[k].steps);
  // Trial k of a fault class: the same noise seed, fault seed and plan for every method and mode.
  for (const auto& r : a.runs)
    for (const auto& q : a.runs)
      if (r.fault == q.fault && r.trial == q.trial) {
        EXPECT_EQ(r.seed, q.seed);
        EXPECT_EQ(r.fault_seed, q.fault_seed);
        ASSERT_EQ(r.plan.faults.size(), q.plan.faults.size());
        if (!r.plan.faults.empty()) {
          EXPECT_EQ(r.plan.faults[0].onset_s, q.plan.faults[0].onset_s);
        }
      }
  // The main grid's noise: trial k has trial_seed(base, cell, scenario, k).
  EXPECT_EQ(a.runs[0].seed, trial_seed(0, "RW9", "S5", a.runs[0].trial));
  // Every NaN dropout under the supervisor latches at its onset sample; none unsupervised.
  for (const auto& r : a.runs) {
    if (r.fault == "dropout_nan") {
      EXPECT_EQ(r.fault_detected, r.supervised);
      if (r.supervised) {
        EXPECT_EQ(r.detect_delay_s, 0.0);
      }
    }
    if (r.fault == "none" || r.fault == "single_spike") {
      EXPECT_FALSE(r.false_trip) << r.fault;
    }
  }
}

TEST(FaultsCampaign, ReplayOfOneRecordEqualsTheCampaign) {
  const FaultsConfig cfg = tiny_campaign(2);
  const FaultsResult a = run_faults(cfg);
  for (const auto& r : a.runs) {
    if (r.trial != 1) continue;
    const SimRequest req = fault_run_request(cfg.cells[0], cfg.scenarios[0], r.method, r.fault, r.supervised, r.trial,
                                             cfg.base_seed, cfg.params, cfg.supervisor);
    EXPECT_EQ(fault_run_json(fault_run_record(req, simulate(req), r.fault)).dump(), fault_run_json(r).dump());
  }
}

TEST(FaultsCampaign, SummaryAndGoalsFollowTheRecords) {
  FaultsResult r;
  r.config = tiny_campaign(1);
  r.config.faults = {"none", "single_spike"};
  auto rec = [](const char* fault, bool sup, double ov, bool latched) {
    FaultRunRecord x;
    x.cell = "RW9";
    x.scenario = "S5";
    x.method = "kof";
    x.fault = fault;
    x.supervised = sup;
    x.run.ov_mv = ov;
    x.fault_detected = latched;
    x.false_trip = latched;
    return x;
  };
  r.runs = {rec("none", true, 1.0, false), rec("none", true, 3.0, false), rec("single_spike", true, 2.0, true)};
  auto s = summarize_faults(r);
  const FaultSummaryRow* all_none = nullptr;
  for (const auto& row : s)
    if (row.fault == "none" && row.method == "all" && row.supervised) all_none = &row;
  ASSERT_NE(all_none, nullptr);
  EXPECT_EQ(all_none->n, 2u);
  EXPECT_EQ(all_none->ov_max_mv, 3.0);
  EXPECT_EQ(all_none->ov_mean_mv, 2.0);
  auto goals = evaluate_safety_goals(r, s);
  auto verdict = [&](const char* id) {
    for (const auto& g : goals)
      if (g.id == id) return g.verdict;
    return std::string("missing");
  };
  EXPECT_EQ(verdict("G5"), "not met");  // the lone spike tripped
  EXPECT_EQ(verdict("G6"), "met");
  EXPECT_EQ(verdict("G1"), "not tested");
  r.runs[2].fault_detected = r.runs[2].false_trip = false;
  r.runs[0].fault_detected = r.runs[0].false_trip = true;
  s = summarize_faults(r);
  goals = evaluate_safety_goals(r, s);
  EXPECT_EQ(verdict("G5"), "met");
  EXPECT_EQ(verdict("G6"), "not met");
}

// --------------------------------------------------------------- fuzz --

TEST(FaultsFuzz, EveryControllerAppliesAFiniteBoundedCurrentOnFuzzedSequences) {
  // The campaign's open-loop property at a reduced count: every sensor-driven
  // method, double and float, bare and supervised.
  const auto t0 = std::chrono::steady_clock::now();
  const FaultsConfig cfg = default_faults_config(true);
  std::uint64_t steps = 0, nonfinite_inputs = 0;
  for (const auto& m : cfg.fuzz_methods)
    for (bool use_float : {false, true})
      for (bool sup : {false, true}) {
        const FuzzRecord f = fuzz_group(m, use_float, sup, 120, 64, fnv1a64(m) + use_float * 2 + sup, MethodParams<double>{});
        EXPECT_EQ(f.sequences, 120u);
        EXPECT_EQ(f.nonfinite_current_steps, 0u) << m << " " << f.scalar << " sup " << sup;
        EXPECT_EQ(f.out_of_range_current_steps, 0u) << m << " " << f.scalar << " sup " << sup;
        EXPECT_EQ(f.nonzero_on_nonfinite_steps, 0u) << m << " " << f.scalar << " sup " << sup;
        EXPECT_EQ(f.not_latched_after_nonfinite, 0u) << m << " " << f.scalar << " sup " << sup;
        steps += f.steps;
        nonfinite_inputs += f.nonfinite_input_steps;
      }
  EXPECT_GT(nonfinite_inputs, steps / 100);  // the sequences really are hostile
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 20.0);
}

// -------------------------------------------------------------- ridge --

TEST(RidgeBoundary, UnusableSamplesKeepThePreviousWeights) {
  using Kr = KrController<double, KrHead::kReservoir>;
  Kr kr(test::model(), test::context(), KrConfig<double>{});
  Measurement<double> m;
  m.temp_c = 25;
  for (int n = 0; n < 100; ++n) {
    m.v_volt = 3.9 + 0.0015 * n;
    m.soc = 0.4 + 0.001 * n;
    kr.step(m);
  }
  const Kr::Hidden w = kr.weights();
  ASSERT_GT(w.norm(), 0.0);
  const std::uint32_t refits = kr.counters().refits;
  // Finite but absurd (|eK| ~ 1e6 V: features far beyond +-1e3), then non-finite readings.
  for (double v : {1e6, -1e6, 1e30, kNaN, kInf, -kInf}) {
    for (int n = 0; n < 20; ++n) {
      m.v_volt = v;
      const auto o = kr.step(m);
      ASSERT_TRUE(std::isfinite(o.current_a));
      ASSERT_GE(o.current_a, 0.0);
      ASSERT_LE(o.current_a, test::context().i_max_amp);
    }
    EXPECT_EQ(kr.counters().refits, refits) << v << ": nothing was learned, so no refit";
    EXPECT_EQ((kr.weights() - w).norm(), 0.0) << v;
  }
}

TEST(RidgeBoundary, IllConditionedWindowKeepsThePreviousWeightsAndAFiniteCurrent) {
  // float, a vanishing lambda and a window of identical samples: G + lambda I is
  // singular to working precision. A failed refit must leave w2 untouched.
  using Kr = KrController<float, KrHead::kReservoir>;
  KrConfig<float> cfg;
  cfg.lambda = 1e-30f;
  const auto md = convert_model<float>(test::model());
  const auto ctx = convert_context<float>(test::context());
  ASSERT_EQ(Kr::check(md, ctx, cfg), ConfigStatus::kOk);
  Kr kr(md, ctx, cfg);
  Measurement<float> m;
  m.temp_c = 25;
  m.soc = 0.5f;
  m.v_volt = 3.9f;
  int failures = 0;
  for (int n = 0; n < 300; ++n) {
    if (n % 50 == 25) m.v_volt = 4.1f;  // a second, nearly collinear sample now and then
    else m.v_volt = 3.9f;
    const Kr::Hidden before = kr.weights();
    const auto o = kr.step(m);
    ASSERT_TRUE(std::isfinite(o.current_a));
    ASSERT_GE(o.current_a, 0.0f);
    ASSERT_LE(o.current_a, ctx.i_max_amp);
    ASSERT_TRUE(kr.weights().allFinite());
    if (o.flags & kFlagRefitFailed) {
      ++failures;
      EXPECT_EQ((kr.weights() - before).norm(), 0.0f) << n;
    }
  }
  EXPECT_EQ(static_cast<int>(kr.counters().refit_failures), failures);
  EXPECT_GT(failures, 0) << "the construction must reach a failed refit";
}

// ---------------------------------------------------------------- CLI --

class FaultsCli : public krbms::test::CliFixture {
 protected:
  FaultsCli() : CliFixture("krbms_faults_cli", KRBMS_CLI) {}
};

TEST_F(FaultsCli, FaultsWritesOneRecordPerChargeWithTheDocumentedFields) {
  const Run r = cli("faults --quick --out '" + file("out") + "' --cells RW9,RW3 --scenarios S5 --horizon-s 600 "
                    "--methods kof,konly --faults none,v_spike --fuzz-sequences 20 --fuzz-steps 16");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_CONTAINS(r.out, "### Safety goals");
  const json j = json::parse(read_text_file(file("out") + "/faults.json"));
  ASSERT_EQ(j["runs"].size(), 2u * 1 * 2 * 2 * 2);
  for (const auto& run : j["runs"])
    for (const char* k : {"cell", "scenario", "method", "fault", "supervised", "trial", "ov_mV", "peak_temp_c",
                          "nonfinite_current_steps", "out_of_range_current_steps", "fault_detected", "false_trip"})
      EXPECT_TRUE(run.contains(k)) << k;
  EXPECT_EQ(j["goals"].size(), 6u);
  for (const char* f : {"runs.csv", "summary.csv", "fuzz.csv", "table.md"}) EXPECT_TRUE(fs::exists(file("out") + "/" + f)) << f;
  // One charge replayed alone gives the same record.
  const json& first = j["runs"][0];
  const Run one = cli("fault-run --json --cell " + first["cell"].get<std::string>() + " --scenario S5 --horizon-s 600 --method " +
                      first["method"].get<std::string>() + " --fault " + first["fault"].get<std::string>() + " --trial 0" +
                      (first["supervised"].get<bool>() ? " --supervised" : ""));
  ASSERT_EQ(one.code, 0) << one.err;
  // fault-run's record is the campaign's with every fault of the plan and the
  // charge's end added (issue 30 item 7).
  json replayed = json::parse(one.out);
  ASSERT_TRUE(replayed.contains("faults") && replayed.contains("end_s")) << one.out;
  EXPECT_EQ(replayed["faults"].size(), first["fault"] == "none" ? 0u : 1u);
  replayed.erase("faults");
  replayed.erase("end_s");
  EXPECT_EQ(replayed, first);
}

// issue 30 item 7: every fault of the example file fires during the README's
// charge (K-R, RW9 S5), and fault-run reports each with the steps it was
// active: counted here from the file's onsets and durations over the
// charge's steps (t = n dt), independently of the injector.
TEST_F(FaultsCli, ExampleFaultFileFiresEveryFaultAndFaultRunReportsEach) {
  const std::string example = std::string(KRBMS_SOURCE_DIR) + "/examples/faults/faults.toml";
  const FaultPlan plan = load_fault_plan_toml(example);
  ASSERT_EQ(plan.faults.size(), 3u);
  const double dt = builtin_scenario("S5").dt_s;
  const std::string run = "fault-run --method kr --scenario S5 --fault-file '" + example + "'";
  json mode[2];
  for (int sup = 0; sup < 2; ++sup) {
    const Run r = cli(run + " --json" + (sup ? " --supervised" : ""));
    ASSERT_EQ(r.code, 0) << r.err;
    const json j = json::parse(r.out);
    mode[sup] = j;
    const std::uint64_t steps = j["steps"].get<std::uint64_t>();
    ASSERT_EQ(j["faults"].size(), plan.faults.size());
    std::uint64_t any = 0;
    std::vector<std::uint64_t> each(plan.faults.size(), 0);
    for (std::uint64_t n = 0; n < steps; ++n) {
      const double t = static_cast<double>(n) * dt;
      bool active = false;
      for (std::size_t k = 0; k < plan.faults.size(); ++k) {
        const SensorFault& f = plan.faults[k];
        if (t >= f.onset_s && t - f.onset_s < f.duration_s) {
          ++each[k];
          active = true;
        }
      }
      any += active;
    }
    for (std::size_t k = 0; k < plan.faults.size(); ++k) {
      const json& f = j["faults"][k];
      EXPECT_EQ(f["kind"], to_string(plan.faults[k].kind)) << k;
      EXPECT_EQ(f["onset_s"].get<double>(), plan.faults[k].onset_s) << k;
      EXPECT_LT(plan.faults[k].onset_s, j["end_s"].get<double>()) << "fault " << k + 1 << " starts after the charge";
      EXPECT_EQ(f["active_steps"].get<std::uint64_t>(), each[k]) << "fault " << k + 1 << (sup ? " supervised" : "");
      EXPECT_GT(each[k], 0u) << k;
      EXPECT_TRUE(f["fired"].get<bool>()) << k;
    }
    EXPECT_EQ(j["fault_active_steps"].get<std::uint64_t>(), any);
  }
  // Unsupervised the SOC jump drives K-R past 4.20 V; supervised the spikes
  // are rejected and the jump latches 0 A within the debounce after its onset.
  EXPECT_FALSE(mode[0]["fault_detected"].get<bool>());
  EXPECT_GT(mode[0]["ov_mV"].get<double>(), 100.0);
  EXPECT_TRUE(mode[1]["fault_detected"].get<bool>());
  EXPECT_EQ(mode[1]["tripped"], "soc_jump");
  const double jump = plan.faults[2].onset_s, latch = mode[1]["detect_time_s"].get<double>();
  EXPECT_GE(latch, jump);
  EXPECT_LE(latch, jump + SupervisorConfig<double>{}.debounce * dt);
  EXPECT_LT(mode[1]["ov_mV"].get<double>(), mode[0]["ov_mV"].get<double>());
  // The text form (the README's command) has a line per fault.
  const Run text = cli(run + " --supervised");
  ASSERT_EQ(text.code, 0) << text.err;
  for (const char* line : {"\nfault 1 ", "\nfault 2 ", "\nfault 3 ", "\nend_s "}) EXPECT_CONTAINS(text.out, line);
}

TEST_F(FaultsCli, BadFlagsAndFilesExitWithTheirCodesNamingTheValue) {
  struct Bad { std::string args; int code; std::string expect; };
  std::ofstream(file("sup.toml")) << "v_recommended_volt = 4.30\n";
  std::ofstream(file("f.toml")) << "[[fault]]\nkind = \"offset\"\nchannel = \"voltage\"\nonset_s = -1\nmagnitude = 0.1\n";
  const Bad bad[] = {
      {"faults --out x --trials 0", 2, "--trials"},
      {"simulate --lambda -1", 2, "--lambda: value -1 must be a finite number in (0, 1e+06]"},
      {"simulate --mpc-gain nan", 2, "--mpc-gain: value nan must be a finite number in (0, 2]"},
      {"compare --cccv-gain inf", 2, "--cccv-gain"},
      {"faults --out x --horizon-s -5", 2, "--horizon-s"},
      {"faults --out x --threads -1", 2, "--threads"},
      {"faults --out x --fuzz-steps 0", 2, "--fuzz-steps"},
      {"faults --out x --methods nope", 2, "unknown method 'nope'"},
      {"faults --out x --faults gremlins", 2, "unknown fault class 'gremlins'"},
      {"faults --out x --supervisor-file '" + file("sup.toml") + "'", 3,
       "v_recommended_volt = 4.3 must be below v_maximum_volt = 4.25"},
      {"fault-run --fault-file '" + file("f.toml") + "'", 3, "f.toml:4: fault 1: onset_s = -1"},
      {"fault-run --fault-file '" + file("missing.toml") + "'", 3, "cannot open"},
  };
  for (const Bad& b : bad) {
    const Run r = cli(b.args);
    EXPECT_EQ(r.code, b.code) << b.args << "\n" << r.err;
    EXPECT_CONTAINS(r.err, b.expect);
  }
}

}  // namespace
}  // namespace krbms
