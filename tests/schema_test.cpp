// The schema of the configuration structs (include/krbms/sim/schema.hpp):
// every field round-trips through TOML and JSON, every field takes part in
// equality and conversion, and a value outside a field's range is refused
// the same way by the validation, TOML files and the CLI.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>
#include <vector>

#include "krbms/sim/controller_factory.hpp"
#include "krbms/sim/limits.hpp"
#include "krbms/sim/error.hpp"
#include "krbms/io/schema_json.hpp"
#include "krbms/io/fault_toml.hpp"
#include "krbms/io/toml_io.hpp"
#include "krbms/sim/builtin_cells.hpp"
#include "krbms/report/grid_report.hpp"
#include "krbms/sim/schema.hpp"
#include "krbms/sim/supervisor_config.hpp"
#include "krbms_core.h"
#include "test_support.hpp"

#ifndef KRBMS_CLI
#error "KRBMS_CLI must be defined as the path of the built krbms binary"
#endif

namespace krbms {
namespace {

using schema::FieldInfo;
using schema::Kind;
using schema::Range;

/// A value inside the range that is not the default (for numbers).
double inside(const Range& r, double def) {
  double v;
  if (std::isfinite(r.lo) && std::isfinite(r.hi)) v = r.lo + 0.37 * (r.hi - r.lo);
  else if (std::isfinite(r.lo)) v = r.lo + 1.2345;
  else if (std::isfinite(r.hi)) v = r.hi - 1.2345;
  else v = def + 1.2345;
  if (v == def) v = std::isfinite(r.lo) && std::isfinite(r.hi) ? r.lo + 0.61 * (r.hi - r.lo) : v + 0.5;
  return v;
}

/// Changes field `only` (every field when only < 0) to another valid value.
struct Mutator {
  int only;
  int k = 0;
  bool mine() { return only < 0 || k++ == only; }
  template <class T>
  void number(const char*, T& m, const char*, Range r, const char*) {
    if (mine()) m = static_cast<T>(inside(r, static_cast<double>(m)));
  }
  template <class T>
  void integer(const char*, T& m, const char*, Range r, const char*) {
    if (!mine()) return;
    const double hi = std::isfinite(r.hi) ? std::min(r.hi, 1e9) : 1e9;
    T v = static_cast<T>(std::floor(r.lo + 0.37 * (hi - r.lo)));
    if (v == m) v = static_cast<T>(v + 1);
    m = v;
  }
  void flag(const char*, bool& m, const char*) {
    if (mine()) m = !m;
  }
  template <class T, std::size_t N>
  void choice(const char*, T& m, const schema::Choice<T> (&c)[N], const char*) {
    if (!mine()) return;
    for (const auto& x : c)
      if (x.value != m) {
        m = x.value;
        return;
      }
  }
  void text(const char* n, std::string& m, const char*) {
    if (!mine()) return;
    if (std::string(n) == "belief_cell") m = m == "RW9" ? "RW3" : "RW9";  // the one text field with a fixed choice
    else m += "-changed";
  }
  void numbers(const char*, std::vector<double>& m, const char*, const char*) {
    if (!mine()) return;
    m.clear();
    for (int j = 0; j < 16; ++j) m.push_back(0.125 * j - 1.0 / 3.0);
  }
};

template <class T>
T mutated(int only = -1) {
  T x{};
  schema::describe(x, Mutator{only});
  return x;
}

// The schema replaces the sizeof guards that identical() had: a new member
// must be described in schema.hpp, and this is the one place that says so.
#if defined(__x86_64__) && defined(__GLIBCXX__)
static_assert(sizeof(Scenario) == 288, "Scenario changed: describe the new field in include/krbms/sim/schema.hpp");
static_assert(sizeof(MethodParams<double>) == 496,
              "a method's parameters changed: describe the new field in include/krbms/sim/schema.hpp");
static_assert(sizeof(CellParams) == 360, "CellParams changed: describe the new field in include/krbms/sim/schema.hpp");
static_assert(sizeof(SupervisorConfig<double>) == 216,
              "SupervisorConfig changed: describe the new field in include/krbms/sim/schema.hpp");
#endif

TEST(Schema, NamesAreUniqueAndEveryMemberIsDescribed) {
  EXPECT_EQ(schema::fields<Scenario>().size(), 29u);
  // 1 CC-CV + 2 MPC + 18 K-R (gate included) + 1 frozen weights + 5 K-OF + 11 K-DO + 13 K-AD + 10 EKF.
  EXPECT_EQ(schema::fields<MethodParams<double>>().size(), 61u);
  std::vector<std::string> names;
  for (const auto& f : schema::fields<Scenario>()) names.push_back(f.name);
  for (const auto& f : schema::fields<MethodParams<double>>()) names.push_back(f.name);
  for (std::size_t a = 0; a < names.size(); ++a)
    for (std::size_t b = a + 1; b < names.size(); ++b) EXPECT_NE(names[a], names[b]);
  for (const auto& f : schema::fields<MethodParams<double>>()) {
    const std::string n = f.name;
    EXPECT_TRUE(n.rfind("cccv_", 0) == 0 || n.rfind("mpc_", 0) == 0 || n.rfind("kr_", 0) == 0 ||
                n.rfind("gate", 0) == 0 || n.rfind("kof_", 0) == 0 || n.rfind("kdo_", 0) == 0 || n.rfind("kad_", 0) == 0 ||
                n.rfind("ekf_", 0) == 0)
        << n << ": a method parameter is named with its controller's prefix";
  }
}

TEST(Schema, DefaultsAndMutatedValuesAreInRange) {
  EXPECT_NO_THROW(schema::check_fields(MethodParams<double>{}, "defaults"));
  for (const auto& s : builtin_scenarios()) EXPECT_NO_THROW(validate(s));
  EXPECT_NO_THROW(validate(mutated<Scenario>()));
  EXPECT_NO_THROW(schema::check_fields(mutated<MethodParams<double>>(), "mutated"));
  // The mutation changes every field (so the round trips below test each one).
  const auto d = schema::values(Scenario{}), m = schema::values(mutated<Scenario>());
  for (std::size_t k = 0; k < d.size(); ++k) EXPECT_FALSE(d[k] == m[k]) << schema::fields<Scenario>()[k].name;
  const auto dp = schema::values(MethodParams<double>{}), mp = schema::values(mutated<MethodParams<double>>());
  for (std::size_t k = 0; k < dp.size(); ++k)
    EXPECT_FALSE(dp[k] == mp[k]) << schema::fields<MethodParams<double>>()[k].name;
}

TEST(Schema, EveryScenarioFieldRoundTripsThroughTomlAndJson) {
  for (const Scenario& s : {Scenario{}, builtin_scenario("S3"), mutated<Scenario>()}) {
    const Scenario t = parse_scenario_toml(scenario_to_toml(s), "s.toml");
    EXPECT_TRUE(identical(s, t)) << scenario_to_toml(s) << "\n" << scenario_to_toml(t);
    Scenario j;
    schema::from_json(nlohmann::json::parse(schema::to_json(s).dump()), j, "json");
    EXPECT_TRUE(identical(s, j)) << schema::to_json(s).dump();
  }
}

TEST(Schema, EveryMethodParameterRoundTripsThroughTomlAndJson) {
  for (const MethodParams<double>& p : {MethodParams<double>{}, mutated<MethodParams<double>>()}) {
    const MethodParams<double> t = parse_method_params_toml(method_params_to_toml(p), "p.toml");
    EXPECT_TRUE(identical(p, t)) << method_params_to_toml(p) << "\n" << method_params_to_toml(t);
    MethodParams<double> j;
    schema::from_json(nlohmann::json::parse(schema::to_json(p).dump()), j, "json");
    EXPECT_TRUE(identical(p, j)) << schema::to_json(p).dump();
  }
  // A TOML file may give any subset; the rest keeps the base.
  const MethodParams<double> one = parse_method_params_toml("kr_lambda = 2.5\ngate = true\nkr_window = 30\n", "p.toml");
  EXPECT_EQ(one.kr.lambda, 2.5);
  EXPECT_TRUE(one.kr.gate);
  EXPECT_EQ(one.kr.window, 30);
  EXPECT_EQ(one.mpc.gain, MpcConfig<double>{}.gain);
}

TEST(Schema, ChangingAnyOneFieldMakesEqualityFalse) {
  const int ns = static_cast<int>(schema::fields<Scenario>().size());
  for (int k = 0; k < ns; ++k) {
    EXPECT_FALSE(identical(Scenario{}, mutated<Scenario>(k))) << schema::fields<Scenario>()[k].name;
    EXPECT_TRUE(identical(mutated<Scenario>(k), mutated<Scenario>(k))) << schema::fields<Scenario>()[k].name;
  }
  const int np = static_cast<int>(schema::fields<MethodParams<double>>().size());
  for (int k = 0; k < np; ++k) {
    const std::string& n = schema::fields<MethodParams<double>>()[k].name;
    EXPECT_FALSE(identical(MethodParams<double>{}, mutated<MethodParams<double>>(k))) << n;
    EXPECT_TRUE(identical(mutated<MethodParams<double>>(k), mutated<MethodParams<double>>(k))) << n;
    // ... and the float copy carries it (convert_params is produced from the schema).
    const MethodParams<double> back = convert_params<double>(mutated<MethodParams<double>>(k));
    EXPECT_TRUE(identical(back, mutated<MethodParams<double>>(k))) << n;
    EXPECT_FALSE(schema::values(convert_params<float>(MethodParams<double>{})) ==
                 schema::values(convert_params<float>(mutated<MethodParams<double>>(k))))
        << n;
  }
  Scenario nan;
  nan.soh = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(identical(nan, nan));  // NaN is never equal
}

// --------------------------------------------- the same rules everywhere

struct FieldProbe {
  std::string field;
  double value;
  bool accepted;
};

std::string exact(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

/// For every bounded number and integer field: the bound and the nearest values on each side.
template <class T>
std::vector<FieldProbe> boundary_probes() {
  std::vector<FieldProbe> out;
  for (const FieldInfo& f : schema::fields<T>()) {
    if (f.kind != Kind::kNumber && f.kind != Kind::kInteger) continue;
    const Range& r = f.range;
    const bool integer = f.kind == Kind::kInteger;
    auto add = [&](double v) { out.push_back({f.name, v, r.contains(v)}); };
    if (std::isfinite(r.lo) && !(integer && r.lo == 0 && f.name == "kr_reservoir_seed")) {
      add(r.lo);
      add(integer ? r.lo - 1 : std::nextafter(r.lo, -schema::kInf));
      add(integer ? r.lo + 1 : std::nextafter(r.lo, schema::kInf));
    }
    if (std::isfinite(r.hi) && r.hi < 1e9) {
      add(r.hi);
      add(integer ? r.hi + 1 : std::nextafter(r.hi, schema::kInf));
      add(integer ? r.hi - 1 : std::nextafter(r.hi, -schema::kInf));
    }
  }
  return out;
}

template <class T>
bool toml_accepts(const std::string& text) {
  try {
    if constexpr (std::is_same_v<T, Scenario>) parse_scenario_toml(text, "x.toml");
    else parse_method_params_toml(text, "x.toml");
    return true;
  } catch (const InputError&) {
    return false;
  }
}

TEST(Schema, OutOfRangeIsRefusedAlikeByValidationAndToml) {
  std::size_t n = 0;
  for (const FieldProbe& p : boundary_probes<Scenario>()) {
    Scenario s = builtin_scenario("S3");
    // The rules beyond the ranges (validate()): horizon_s >= dt_s, mismatch < 1,
    // and at most limits::kMaxStepsPerCharge steps (a tiny dt_s; issue 19).
    if ((p.field == "horizon_s" && p.value < s.dt_s) || (p.field == "mismatch" && p.value == 1.0) ||
        (p.field == "dt_s" && krbms::limits::steps_of(s.horizon_s, p.value) > krbms::limits::kMaxStepsPerCharge)) {
      EXPECT_FALSE(toml_accepts<Scenario>("base = \"S3\"\n" + p.field + " = " + exact(p.value) + "\n"));
      continue;
    }
    const std::string text = "base = \"S3\"\n" + p.field + " = " + exact(p.value) + "\n";
    EXPECT_EQ(toml_accepts<Scenario>(text), p.accepted) << text;
    ++n;
  }
  for (const FieldProbe& p : boundary_probes<MethodParams<double>>()) {
    std::string v = exact(p.value);
    for (const auto& f : schema::fields<MethodParams<double>>())
      if (f.name == p.field && f.kind == Kind::kInteger) v = std::to_string(static_cast<long long>(p.value));
    const std::string text = p.field + " = " + v + "\n";
    EXPECT_EQ(toml_accepts<MethodParams<double>>(text), p.accepted) << text;
    ++n;
  }
  EXPECT_GT(n, 60u);
}


/// Sets the field `name` to v; false when v is not representable in the member's type.
struct SetByName {
  const std::string& name;
  double v;
  bool ok = true;
  template <class T>
  void number(const char* n, T& m, const char*, Range, const char*) {
    if (name == n) m = static_cast<T>(v);
  }
  template <class T>
  void integer(const char* n, T& m, const char*, Range, const char*) {
    if (name != n) return;
    if (v < static_cast<double>(std::numeric_limits<T>::min()) || v > static_cast<double>(std::numeric_limits<T>::max()))
      ok = false;
    else m = static_cast<T>(v);
  }
  template <class... A>
  void flag(A&&...) {}
  template <class... A>
  void choice(A&&...) {}
  template <class... A>
  void text(A&&...) {}
  template <class... A>
  void numbers(A&&...) {}
};

/// The C API's field of each core parameter, and the method that reads it.
struct CField {
  const char* name;
  krbms_method method;
  bool (*set)(krbms_params&, double);
};
const CField kCFields[] = {
    {"cccv_gain_a_per_v", KRBMS_METHOD_CCCV, [](krbms_params& p, double v) { p.cccv_gain_a_per_v = v; return true; }},
    {"mpc_gain", KRBMS_METHOD_MPC, [](krbms_params& p, double v) { p.mpc_gain = v; return true; }},
    {"mpc_rate_limit_a_per_s", KRBMS_METHOD_MPC, [](krbms_params& p, double v) { p.mpc_rate_limit_a_per_s = v; return true; }},
    {"kr_lambda", KRBMS_METHOD_KR_GATED, [](krbms_params& p, double v) { p.kr_lambda = v; return true; }},
    {"kr_r_max_a", KRBMS_METHOD_KR_GATED, [](krbms_params& p, double v) { p.kr_r_max_a = v; return true; }},
    {"kr_feature_mask", KRBMS_METHOD_KR_GATED,
     [](krbms_params& p, double v) { p.kr_feature_mask = static_cast<std::uint32_t>(v); return v >= 0; }},
    {"kr_ek_scale_v", KRBMS_METHOD_KR_GATED, [](krbms_params& p, double v) { p.kr_ek_scale_v = v; return true; }},
    {"kr_temp_center_c", KRBMS_METHOD_KR_GATED, [](krbms_params& p, double v) { p.kr_temp_center_c = v; return true; }},
    {"kr_temp_scale_k", KRBMS_METHOD_KR_GATED, [](krbms_params& p, double v) { p.kr_temp_scale_k = v; return true; }},
    {"kr_dtdt_scale_k_per_s", KRBMS_METHOD_KR_GATED, [](krbms_params& p, double v) { p.kr_dtdt_scale_k_per_s = v; return true; }},
    {"kr_window", KRBMS_METHOD_KR_GATED, [](krbms_params& p, double v) { p.kr_window = static_cast<int>(v); return true; }},
    {"kr_refit_every", KRBMS_METHOD_KR_GATED, [](krbms_params& p, double v) { p.kr_refit_every = static_cast<int>(v); return true; }},
    {"gate_theta_v", KRBMS_METHOD_KR_GATED, [](krbms_params& p, double v) { p.gate_theta_v = v; return true; }},
    {"gate_tau_v", KRBMS_METHOD_KR_GATED, [](krbms_params& p, double v) { p.gate_tau_v = v; return true; }},
    {"gate_soh_th", KRBMS_METHOD_KR_GATED, [](krbms_params& p, double v) { p.gate_soh_th = v; return true; }},
    {"gate_tau_soh", KRBMS_METHOD_KR_GATED, [](krbms_params& p, double v) { p.gate_tau_soh = v; return true; }},
    {"gate_window", KRBMS_METHOD_KR_GATED, [](krbms_params& p, double v) { p.gate_window = static_cast<int>(v); return true; }},
    {"kof_ema_gain", KRBMS_METHOD_KOF, [](krbms_params& p, double v) { p.kof_ema_gain = v; return true; }},
    {"kof_min_current_frac", KRBMS_METHOD_KOF, [](krbms_params& p, double v) { p.kof_min_current_frac = v; return true; }},
    {"kof_margin_v", KRBMS_METHOD_KOF, [](krbms_params& p, double v) { p.kof_margin_v = v; return true; }},
    {"kof_r_extra_max_factor", KRBMS_METHOD_KOF, [](krbms_params& p, double v) { p.kof_r_extra_max_factor = v; return true; }},
    {"kof_soc_gain", KRBMS_METHOD_KOF, [](krbms_params& p, double v) { p.kof_soc_gain = v; return true; }},
    {"kdo_margin_v", KRBMS_METHOD_KDO, [](krbms_params& p, double v) { p.kdo_margin_v = v; return true; }},
    {"kdo_min_current_frac", KRBMS_METHOD_KDO, [](krbms_params& p, double v) { p.kdo_min_current_frac = v; return true; }},
    {"kdo_r_extra_max_factor", KRBMS_METHOD_KDO, [](krbms_params& p, double v) { p.kdo_r_extra_max_factor = v; return true; }},
    {"kdo_r_gain", KRBMS_METHOD_KDO, [](krbms_params& p, double v) { p.kdo_r_gain = v; return true; }},
    {"kdo_soc_gain", KRBMS_METHOD_KDO, [](krbms_params& p, double v) { p.kdo_soc_gain = v; return true; }},
    {"kdo_d_gain", KRBMS_METHOD_KDO, [](krbms_params& p, double v) { p.kdo_d_gain = v; return true; }},
    {"kdo_d_max_v", KRBMS_METHOD_KDO, [](krbms_params& p, double v) { p.kdo_d_max_v = v; return true; }},
    {"kdo_max_rate_factor", KRBMS_METHOD_KDO, [](krbms_params& p, double v) { p.kdo_max_rate_factor = v; return true; }},
    {"kdo_sigma_v_volt", KRBMS_METHOD_KDO, [](krbms_params& p, double v) { p.kdo_sigma_v_volt = v; return true; }},
    {"kdo_sigma_soc", KRBMS_METHOD_KDO, [](krbms_params& p, double v) { p.kdo_sigma_soc = v; return true; }},
    {"kad_margin_v", KRBMS_METHOD_KAD, [](krbms_params& p, double v) { p.kad_margin_v = v; return true; }},
    {"kad_horizon_s", KRBMS_METHOD_KAD, [](krbms_params& p, double v) { p.kad_horizon_s = v; return true; }},
    {"kad_q_ohm2_per_s", KRBMS_METHOD_KAD, [](krbms_params& p, double v) { p.kad_q_ohm2_per_s = v; return true; }},
    {"kad_q_offset_v2_per_s", KRBMS_METHOD_KAD, [](krbms_params& p, double v) { p.kad_q_offset_v2_per_s = v; return true; }},
    {"kad_prior_ohm", KRBMS_METHOD_KAD, [](krbms_params& p, double v) { p.kad_prior_ohm = v; return true; }},
    {"kad_prior_offset_v", KRBMS_METHOD_KAD, [](krbms_params& p, double v) { p.kad_prior_offset_v = v; return true; }},
    {"kad_soft_start_frac", KRBMS_METHOD_KAD, [](krbms_params& p, double v) { p.kad_soft_start_frac = v; return true; }},
    {"kad_r_floor_frac", KRBMS_METHOD_KAD, [](krbms_params& p, double v) { p.kad_r_floor_frac = v; return true; }},
    {"kad_soc_gain", KRBMS_METHOD_KAD, [](krbms_params& p, double v) { p.kad_soc_gain = v; return true; }},
    {"kad_uncertainty_k", KRBMS_METHOD_KAD, [](krbms_params& p, double v) { p.kad_uncertainty_k = v; return true; }},
    {"kad_tau_extra1_mult", KRBMS_METHOD_KAD, [](krbms_params& p, double v) { p.kad_tau_extra1_mult = v; return true; }},
    {"kad_tau_extra2_mult", KRBMS_METHOD_KAD, [](krbms_params& p, double v) { p.kad_tau_extra2_mult = v; return true; }},
    {"kad_sigma_v_volt", KRBMS_METHOD_KAD, [](krbms_params& p, double v) { p.kad_sigma_v_volt = v; return true; }},
};

krbms_params c_params(krbms_method method) {
  krbms_params p;
  krbms_params_default(&p, method);
  const EcmModel<double> m = test::model();
  const ChargeContext<double> c = test::context();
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
  p.v_target_volt = c.v_target_volt;
  p.i_max_amp = c.i_max_amp;
  p.dt_s = c.dt_s;
  p.soh_est = c.soh_est;
  return p;
}

/// The method of the C++ core that reads a parameter (its prefix).
std::string method_of(const std::string& name) {
  if (name.rfind("cccv_", 0) == 0) return "cccv";
  if (name.rfind("mpc_", 0) == 0) return "mpc";
  if (name.rfind("kof_", 0) == 0) return "kof";
  if (name.rfind("kdo_", 0) == 0) return "kdo";
  if (name.rfind("kad_", 0) == 0) return "kad";
  if (name.rfind("ekf_", 0) == 0) return "ekf";
  return "kr_gated";  // kr_ and gate_: every K-R check, the gate's included
}

// The controllers' own check() (firmware code: no heap, no exceptions, no
// schema) must accept exactly the schema's range, through the C++ core
// (make_controller: what the library, the CLI and Python configure) and the
// C API (krbms_init), at each bound and the nearest values on each side.
TEST(Schema, TheCoreChecksAgreeWithTheSchemaAtEveryBoundary) {
  std::size_t n = 0;
  for (const FieldProbe& p : boundary_probes<MethodParams<double>>()) {
    MethodParams<double> mp;
    SetByName set{p.field, p.value};
    schema::describe(mp, set);
    if (set.ok) {
      bool made = true;
      try {
        make_controller<double>(method_of(p.field), test::model(), test::context(), mp);
      } catch (const InputError&) {
        made = false;
      }
      EXPECT_EQ(made, p.accepted) << "make_controller: " << p.field << " = " << exact(p.value);
      ++n;
    }
    if (p.field.rfind("ekf_", 0) == 0) continue;  // the EKF is host-only (not in the C API)
    const CField* cf = nullptr;
    for (const CField& c : kCFields)
      if (p.field == c.name) cf = &c;
    ASSERT_NE(cf, nullptr) << p.field << ": a core parameter without its C API field in this table";
    krbms_params cp = c_params(cf->method);
    if (!cf->set(cp, p.value)) continue;
    static krbms_controller h;
    EXPECT_EQ(krbms_init(&h, &cp) == KRBMS_OK, p.accepted) << "krbms_init: " << p.field << " = " << exact(p.value);
    ++n;
  }
  EXPECT_GT(n, 100u);
}


TEST(Schema, GridJsonRecordsEveryMethodParameter) {
  GridConfig cfg;
  cfg.cells = {builtin_cell("RW9")};
  cfg.scenarios = {builtin_scenario("S5")};
  cfg.methods = {"kr_gated"};
  cfg.params = mutated<MethodParams<double>>();
  const nlohmann::json j = grid_config_json(cfg, MpcTuning{});
  ASSERT_TRUE(j.contains("params"));
  EXPECT_EQ(j["params"].size(), schema::fields<MethodParams<double>>().size());
  for (const auto& f : schema::fields<MethodParams<double>>()) EXPECT_TRUE(j["params"].contains(f.name)) << f.name;
  // ... with their values: read back, they are the run's parameters.
  MethodParams<double> back;
  schema::from_json(j["params"], back, "grid.json: params");
  EXPECT_TRUE(identical(back, cfg.params));
  EXPECT_EQ(j["params"]["gate_theta_v"].get<double>(), cfg.params.kr.gate_theta_v);
  // Every scenario field too.
  EXPECT_EQ(j["scenarios"][0].size(), schema::fields<Scenario>().size());
}

int cli_code(const std::string& args) {
  const std::string cmd = std::string(KRBMS_CLI) + " " + args + " >/dev/null 2>&1";
  const int st = std::system(cmd.c_str());
  return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
}

TEST(Schema, OutOfRangeMethodParametersAreRefusedByTheCliAsTheSchemaSays) {
  for (const FieldProbe& p : boundary_probes<MethodParams<double>>()) {
    std::string v = exact(p.value);
    for (const auto& f : schema::fields<MethodParams<double>>())
      if (f.name == p.field && f.kind == Kind::kInteger) v = std::to_string(static_cast<long long>(p.value));
    std::string flag = "--" + p.field;
    for (char& c : flag)
      if (c == '_') c = '-';
    // A 10-step CC-CV charge: only the parsing of the flag matters here.
    const int code = cli_code("simulate --method cccv --horizon-s 10 " + flag + "=" + v);
    EXPECT_EQ(code, p.accepted ? 0 : 2) << flag << "=" << v;
  }
}

TEST(Schema, OldFlagSpellingsAreAliasesOfTheSchemaNames) {
  EXPECT_EQ(cli_code("simulate --method cccv --horizon-s 10 --lambda 2e6"), 2);
  EXPECT_EQ(cli_code("simulate --method cccv --horizon-s 10 --lambda 5 --kr-lambda 5"), 2);  // one or the other
  EXPECT_EQ(cli_code("simulate --method cccv --horizon-s 10 --ambient-c 100"), 3);             // the scenario's rule
  EXPECT_EQ(cli_code("simulate --method cccv --horizon-s 10 --t-amb-c 100"), 3);
  EXPECT_EQ(cli_code("simulate --method cccv --horizon-s 10 --belief psychic"), 2);
  EXPECT_EQ(cli_code("simulate --method cccv --horizon-s 10 --belief true_condition --c-rate-base aged"), 0);
}

}  // namespace
}  // namespace krbms

// ------------------------------------------------------------ CellParams

namespace krbms {
namespace {

/// Mutator for a valid cell: the OCV table stays increasing, soh_max stays >= soh_min.
struct CellMutator : Mutator {
  template <class T>
  void number(const char* n, T& m, const char* u, Range r, const char* d) {
    if (std::string(n) != "soh_max") return Mutator::number(n, m, u, r, d);
    if (mine()) m = m + 0.05 <= 1.2 ? m + 0.05 : m - 0.01;
  }
  void numbers(const char* n, std::vector<double>& m, const char*, const char*) {
    if (!mine()) return;
    const bool soc = std::string(n) == "ocv.soc" || std::string(n) == "rsoc_soc";
    for (std::size_t j = 0; j < m.size(); ++j) m[j] = soc ? m[j] * m[j] : m[j] + 0.001 * static_cast<double>(j + 1);  // SOC still 0 to 1
  }
};

/// RW9, and for a change of an rsoc_* field (or of every field, only < 0)
/// with a 3-point SOC table of factors 1 (the four arrays go together).
CellParams cell_base(int only = -1) {
  CellParams c = builtin_cell("RW9");
  const std::string name = only < 0 ? "rsoc_" : schema::fields<CellParams>()[static_cast<std::size_t>(only)].name;
  if (name.rfind("rsoc_", 0) == 0) {
    c.rsoc_soc = {0.0, 0.5, 1.0};
    c.rsoc_r0_factor = c.rsoc_r1_factor = c.rsoc_r2_factor = {1.0, 1.0, 1.0};
  }
  return c;
}

CellParams mutated_cell(int only = -1) {
  CellParams c = cell_base(only);
  schema::describe(c, CellMutator{{only}});
  return c;
}

TEST(CellSchema, EveryMemberIsDescribedAndChangingAnyOneFieldMakesIdenticalFalse) {
  // 2 texts + 19 numbers + the four SOC-table arrays + the two OCV arrays.
  const auto& f = schema::fields<CellParams>();
  ASSERT_EQ(f.size(), 27u);
  for (std::size_t a = 0; a < f.size(); ++a)
    for (std::size_t b = a + 1; b < f.size(); ++b) EXPECT_NE(f[a].name, f[b].name);
  const CellParams rw9 = builtin_cell("RW9");
  EXPECT_TRUE(identical(rw9, builtin_cell("RW9")));
  for (int k = 0; k < static_cast<int>(f.size()); ++k) {
    EXPECT_FALSE(identical(cell_base(k), mutated_cell(k))) << f[k].name;
    EXPECT_TRUE(identical(mutated_cell(k), mutated_cell(k))) << f[k].name;
    EXPECT_NO_THROW(validate(mutated_cell(k))) << f[k].name;
  }
  CellParams nan = rw9;
  nan.r1_ohm = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(identical(nan, nan));  // NaN is never equal
}

TEST(CellSchema, EveryFieldRoundTripsThroughToml) {
  std::vector<CellParams> cells;
  for (const char* n : {"RW9", "RW3", "RW20", "RW13"}) cells.push_back(builtin_cell(n));
  cells.push_back(mutated_cell());
  for (int k = 0; k < static_cast<int>(schema::fields<CellParams>().size()); ++k) cells.push_back(mutated_cell(k));
  for (const CellParams& c : cells) {
    const CellParams t = parse_cell_toml(cell_to_toml(c), "c.toml");
    EXPECT_TRUE(identical(c, t)) << cell_to_toml(c) << "\n" << cell_to_toml(t);
    EXPECT_EQ(cell_to_toml(t), cell_to_toml(c));
  }
  // The layout: every scalar at the top, the OCV arrays in [ocv] at the end
  // (a cell with the optional hysteresis, which a cell without it does not write).
  CellParams full = mutated_cell();
  ASSERT_GT(full.hyst_m_volt, 0.0);
  const std::string text = cell_to_toml(full);
  EXPECT_EQ(text.rfind("# krbms cell file:", 0), 0u);
  const std::size_t ocv = text.find("\n\n[ocv]\nsoc = [");
  ASSERT_NE(ocv, std::string::npos);
  EXPECT_NE(text.find("\nv_volt = [", ocv), std::string::npos);
  for (const FieldInfo& f : schema::fields<CellParams>())
    if (f.kind != Kind::kNumbers) {
      EXPECT_LT(text.find("\n" + f.name + " = "), ocv) << f.name;
    }
}

/// The TOML text of `c` with the line of `field` set to `value`.
std::string with_line(const CellParams& c, const std::string& field, const std::string& value) {
  std::string text = cell_to_toml(c);
  const std::size_t a = text.find("\n" + field + " = ") + 1;
  const std::size_t b = text.find('\n', a);
  return text.substr(0, a) + field + " = " + value + text.substr(b);
}

TEST(CellSchema, OutOfRangeIsRefusedAlikeByValidationAndTomlNamingTheField) {
  CellParams rw9 = builtin_cell("RW9");
  rw9.hyst_m_volt = 0.01;  // so that its file has the hyst_* lines to change
  rw9.hyst_gamma = 10.0;
  std::size_t n = 0, refused = 0;
  for (const FieldProbe& p : boundary_probes<CellParams>()) {
    CellParams c = rw9;
    schema::describe(c, SetByName{p.field, p.value});
    // The one rule beyond the ranges: soh_min <= soh_max.
    const bool ok = p.accepted && c.soh_min <= c.soh_max;
    std::string msg;
    try {
      validate(c, "cell");
    } catch (const InputError& e) {
      msg = e.what();
    }
    EXPECT_EQ(msg.empty(), ok) << p.field << " = " << exact(p.value) << ": " << msg;
    std::string toml_msg;
    try {
      parse_cell_toml(with_line(rw9, p.field, exact(p.value)), "c.toml");
    } catch (const InputError& e) {
      toml_msg = e.what();
    }
    EXPECT_EQ(toml_msg.empty(), ok) << p.field << " = " << exact(p.value) << ": " << toml_msg;
    if (!ok) {
      const std::string named = p.accepted ? "soh_min = " : p.field + " = ";
      EXPECT_EQ(msg.rfind("cell: " + named, 0), 0u) << msg;
      EXPECT_EQ(toml_msg.rfind("c.toml:", 0), 0u) << toml_msg;
      EXPECT_NE(toml_msg.find(": " + named), std::string::npos) << toml_msg;
      ++refused;
    }
    ++n;
  }
  EXPECT_GT(n, 40u);
  EXPECT_GT(refused, 15u);
  // Text fields are strings and the OCV arrays arrays of numbers; an unknown key is named.
  EXPECT_THROW(parse_cell_toml(with_line(rw9, "name", "3"), "c.toml"), InputError);
  EXPECT_THROW(parse_cell_toml(cell_to_toml(rw9) + "bogus = 1\n", "c.toml"), InputError);
  try {
    parse_cell_toml(cell_to_toml(rw9) + "bogus = 1\n", "c.toml");
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("unknown key 'ocv.bogus'"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace krbms

// ------------------------------------------------------ SupervisorConfig

namespace krbms {
namespace {

using Sup = SupervisorConfig<double>;

/// A small change that keeps the defaults' order of the limits.
struct SupMutator {
  int only;
  int k = 0;
  bool mine() { return only < 0 || k++ == only; }
  void number(const char*, double& m, const char*, Range, const char*) {
    if (mine()) m += 0.001 * (std::fabs(m) + 1.0);
  }
  void integer(const char*, int& m, const char*, Range, const char*) {
    if (mine()) m += 1;
  }
  void flag(const char*, bool& m, const char*) {
    if (mine()) m = !m;
  }
};

Sup mutated_sup(int only = -1) {
  Sup c;
  schema::describe(c, SupMutator{only});
  return c;
}

/// The fields of `c` as a supervisor TOML file (only `only` when >= 0).
struct SupToml {
  std::string& out;
  int only;
  int k = 0;
  bool mine() { return only < 0 || k++ == only; }
  void number(const char* n, const double& m, const char*, Range, const char*) {
    if (mine()) out += std::string(n) + " = " + exact(m) + "\n";
  }
  void integer(const char* n, const int& m, const char*, Range, const char*) {
    if (mine()) out += std::string(n) + " = " + std::to_string(m) + "\n";
  }
  void flag(const char* n, const bool& m, const char*) {
    if (mine()) out += std::string(n) + " = " + (m ? "true" : "false") + "\n";
  }
};

std::string sup_toml(const Sup& c, int only = -1) {
  std::string out;
  schema::describe(c, SupToml{out, only});
  return out;
}

Sup apply(const SupervisorOverrides& o) {
  Sup c;
  for (const auto& [k, v] : o.values) set_supervisor_field(c, k, v, o.source);
  return c;
}

TEST(SupervisorSchema, EveryFieldIsDescribedOnceAndNamedAsTheTomlKeys) {
  const auto& f = schema::fields<Sup>();
  ASSERT_EQ(f.size(), 28u);  // 25 numbers, 2 debounce thresholds, frozen_check
  std::vector<std::string> names;
  for (const auto& x : f) names.push_back(x.name);
  EXPECT_EQ(names, supervisor_field_names());
  for (std::size_t a = 0; a < names.size(); ++a)
    for (std::size_t b = a + 1; b < names.size(); ++b) EXPECT_NE(names[a], names[b]);
  EXPECT_NO_THROW(validate(Sup{}, "defaults"));
  EXPECT_NO_THROW(validate(mutated_sup(), "mutated"));
  EXPECT_NO_THROW(validate(default_supervisor_config(builtin_cell("RW9"), builtin_scenario("S5")), "RW9 S5"));
}

TEST(SupervisorSchema, EveryFieldRoundTripsThroughToml) {
  const int n = static_cast<int>(schema::fields<Sup>().size());
  const Sup all = mutated_sup();
  EXPECT_TRUE(schema::equal(apply(parse_supervisor_toml(sup_toml(all), "s.toml")), all)) << sup_toml(all);
  for (int k = 0; k < n; ++k) {
    const Sup one = mutated_sup(k);
    const std::string text = sup_toml(one, k);
    const SupervisorOverrides o = parse_supervisor_toml(text, "s.toml");
    ASSERT_EQ(o.values.size(), 1u) << text;
    EXPECT_TRUE(schema::equal(apply(o), one)) << text;
  }
}

TEST(SupervisorSchema, ChangingAnyOneFieldChangesEqualityAndTheFloatCopy) {
  const int n = static_cast<int>(schema::fields<Sup>().size());
  const auto def_f = schema::values(convert_supervisor_config<float>(Sup{}));
  for (int k = 0; k < n; ++k) {
    const std::string& name = schema::fields<Sup>()[k].name;
    EXPECT_FALSE(schema::equal(Sup{}, mutated_sup(k))) << name;
    EXPECT_TRUE(schema::equal(mutated_sup(k), mutated_sup(k))) << name;
    // convert_supervisor_config (firmware header, written out by hand) carries every field.
    EXPECT_FALSE(schema::values(convert_supervisor_config<float>(mutated_sup(k))) == def_f) << name;
  }
  Sup nan;
  nan.noise_k = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(schema::equal(nan, nan));
}

TEST(SupervisorSchema, OutOfRangeIsRefusedAlikeByValidationAndTomlNamingTheField) {
  std::size_t n = 0, refused = 0;
  for (const FieldProbe& p : boundary_probes<Sup>()) {
    const bool integer = p.field == "debounce" || p.field == "model_debounce";
    const std::string value = integer ? std::to_string(static_cast<long long>(p.value)) : exact(p.value);
    std::string msg, toml_msg;
    try {
      Sup c;
      set_supervisor_field(c, p.field, p.value, "set");
      validate(c, "sup");
    } catch (const InputError& e) {
      msg = e.what();
    }
    try {
      parse_supervisor_toml(p.field + " = " + value + "\n", "s.toml");
    } catch (const InputError& e) {
      toml_msg = e.what();
    }
    EXPECT_EQ(msg.empty(), p.accepted) << p.field << " = " << value << ": " << msg;
    EXPECT_EQ(toml_msg.empty(), p.accepted) << p.field << " = " << value << ": " << toml_msg;
    if (!p.accepted) {
      EXPECT_NE(msg.find(": " + p.field + " = "), std::string::npos) << msg;
      EXPECT_EQ(toml_msg.rfind("s.toml:1: " + p.field + " = ", 0), 0u) << toml_msg;
      ++refused;
    }
    ++n;
  }
  EXPECT_GT(n, 50u);
  EXPECT_GT(refused, 20u);
}

}  // namespace
}  // namespace krbms
