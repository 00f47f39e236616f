// One description per configuration struct (issue 14, item 2): every field's
// name, member, unit, range and doc, written once in describe(). Every
// interface is produced from it by a visitor: equality and float/double
// conversion (values / assign, below), validation (check_fields), TOML and
// JSON (include/krbms/io/schema_io.hpp), the CLI options
// (apps/cli/schema_cli.hpp) and the Python keywords and to_dict
// (bindings/python/schema.cpp).
//
// Described so far: Scenario, MethodParams<S>, CellParams (equality,
// validation, the cell TOML file) and SupervisorConfig<S> (the field names of
// a supervisor TOML file, setting a field by name, validation).
//
// Names are the same in every interface: the TOML / JSON key, the Python
// keyword and attribute, and -- with '_' written '-' -- the CLI flag
// (kr_lambda: --kr-lambda); the older names every front end still accepts
// are one table, aliases<T>() below. Method parameters carry their controller's prefix (cccv_,
// mpc_, kr_, gate_, kof_, ekf_), the names of the C API's krbms_params where
// the core has the field (bindings/c/include/krbms_core.h).
//
// A visitor V has these members (each may be a template on the member type,
// which is const when the described object is):
//   number(name, double-or-float& member, unit, Range, doc)
//   integer(name, int / uint8_t / uint64_t& member, unit, Range, doc)
//   flag(name, bool& member, doc)
//   choice(name, T& member, const Choice<T> (&choices)[N], doc)
//   text(name, std::string& member, doc)
//   numbers(name, std::vector<double>& member, unit, doc)   (every element finite)
#pragma once
#include <cmath>
#include <cstdint>
#include <iterator>
#include <limits>
#include <string>
#include <type_traits>
#include <variant>
#include <vector>

#include "krbms/control/config_schema.hpp"
#include "krbms/control/supervisor_config.hpp"
#include "krbms/sim/cell.hpp"
#include "krbms/sim/methods.hpp"
#include "krbms/sim/scenario.hpp"

namespace krbms::schema {

// Range, closed(), lo_open(), open(), positive(), finite(), kInf: in
// control/config_schema.hpp, so a controller's config header (control layer)
// describes its own fields.

/// "[lo, hi]", "(lo, hi]", "> lo", ">= lo", "< hi", "a finite number"; `num`
/// formats a bound (format_value in messages, %g on the command line).
template <class Fmt>
std::string range_text(const Range& r, Fmt&& num) {
  const bool lo = std::isfinite(r.lo), hi = std::isfinite(r.hi);
  if (lo && hi) return std::string(r.lo_open ? "(" : "[") + num(r.lo) + ", " + num(r.hi) + (r.hi_open ? ")" : "]");
  if (lo) return std::string(r.lo_open ? "> " : ">= ") + num(r.lo);
  if (hi) return std::string(r.hi_open ? "< " : "<= ") + num(r.hi);
  return "a finite number";
}

template <class T>
struct Choice {
  const char* text;
  T value;
};

/// The text of `value` among `choices` ("?" for a value none has).
template <class T, std::size_t N>
const char* choice_text(const Choice<T> (&choices)[N], T value) {
  for (const auto& c : choices)
    if (c.value == value) return c.text;
  return "?";
}

inline constexpr Choice<BeliefReference> kBeliefChoices[] = {
    {"fresh_reference", BeliefReference::kFreshReference},
    {"aged_reference", BeliefReference::kAgedReference},
    {"true_condition", BeliefReference::kTrueCondition},
};
inline constexpr Choice<bool> kCRateBaseChoices[] = {{"fresh", true}, {"aged", false}};
inline constexpr Choice<StopRule> kStopChoices[] = {
    {"soc", StopRule::kSoc},
    {"soc_hard", StopRule::kSocHard},
    {"horizon", StopRule::kHorizon},
    {"taper", StopRule::kTaper},
};

// ------------------------------------------------------------- Scenario

template <class Sc, class V>
void describe_scenario(Sc& s, V& v) {
  v.text("id", s.id, "scenario id, e.g. S5 (enters the trial seeds)");
  v.text("name", s.name, "description, e.g. aged");
  v.number("t_amb_c", s.t_amb_c, "degC", closed(-40.0, 80.0), "ambient temperature");
  v.number("soh", s.soh, "", lo_open(0.0, 1.2), "true state of health of the plant");
  v.flag("soh_extrapolate", s.soh_extrapolate,
         "run a plant SOH outside the cell's measured SOH range [soh_min, max(soh_max, 1)], its resistance growth "
         "extrapolated along the ageing law beyond the cell's data; refused otherwise (A43)");
  v.number("mismatch", s.mismatch, "", lo_open(-1.0, 1.0),
           "believed resistances = (1 - mismatch) x true reference; must be < 1");
  v.number("c_rate", s.c_rate, "C", lo_open(0.0, 10.0), "CC-CV's CC target");
  v.number("i_max_c_rate", s.i_max_c_rate, "C", lo_open(0.0, 10.0),
           "current ceiling of every controller but CC-CV (A10)");
  v.number("soc0", s.soc0, "", closed(0.0, 1.0), "initial SOC, cell at rest at ambient (A11)");
  v.choice("stop", s.stop, kStopChoices,
           "when a charge ends: soc (true SOC >= stop_soc with true V <= 4.20 V, or later once the current is "
           "below stop_current_c_rate), soc_hard (true SOC >= stop_soc), horizon (fixed window), taper (current "
           "below stop_current_c_rate once SOC >= 0.5); every rule ends at horizon_s at the latest (A11)");
  v.number("stop_soc", s.stop_soc, "", lo_open(0.0, 1.0), "stop = soc: the true SOC that ends the charge (A11)");
  v.number("stop_current_c_rate", s.stop_current_c_rate, "C", lo_open(0.0, 10.0),
           "stop = taper, and soc above V_target: the applied current that ends the charge (A11)");
  v.number("horizon_s", s.horizon_s, "s", lo_open(0.0, 30.0 * 86400.0),
           "longest charge: every stop rule ends here at the latest; at least dt_s (A11)");
  v.number("dt_s", s.dt_s, "s", lo_open(0.0, 60.0), "control period");
  v.number("noise_scale", s.noise_scale, "", closed(0.0, 100.0), "multiplies every sensor sigma");
  v.number("r0_drift_frac", s.r0_drift_frac, "", closed(-0.5, 5.0),
           "plant R_int ramps to (1 + x) x over the window (A19)");
  v.number("ocv_offset_v", s.ocv_offset_v, "V", closed(-0.5, 0.5), "believed OCV = true OCV + this (A41)");
  v.number("ocv_tilt_v", s.ocv_tilt_v, "V", closed(-0.5, 0.5),
           "believed OCV error rises by this from SOC 0.1 to 0.9, zero at SOC 0.5 (A41)");
  v.number("capacity_belief_frac", s.capacity_belief_frac, "", lo_open(-1.0, 1.0),
           "believed capacity = reference x (1 + x) (A41)");
  v.number("soc_bias", s.soc_bias, "", closed(-0.5, 0.5), "added to every SOC reading (A41)");
  v.number("temp_bias_c", s.temp_bias_c, "degC", closed(-50.0, 50.0), "added to every temperature reading (A41)");
  v.number("v_sensor_bias_v", s.v_sensor_bias_v, "V", closed(-0.5, 0.5), "added to every voltage reading (A47)");
  v.number("i_sensor_bias_a", s.i_sensor_bias_a, "A", closed(-5.0, 5.0),
           "current sensor offset: it reads (1 + i_sensor_gain_frac) I + this; the charger regulates on it and the SOC "
           "estimate counts it (A47)");
  v.number("i_sensor_gain_frac", s.i_sensor_gain_frac, "", closed(-0.5, 0.5),
           "current sensor gain error (see i_sensor_bias_a) (A47)");
  v.number("actuator_gain_frac", s.actuator_gain_frac, "", closed(-0.5, 0.5),
           "the charger delivers (1 + this) x the commanded current (A47)");
  v.flag("noise_known", s.noise_known,
         "the BMS is configured with the actual sensor noise (ekf, kdo and kad sensor sigmas x noise_scale) (A41)");
  v.text("belief_cell", s.belief_cell,
         "believe this built-in cell's literature parameters instead of the plant's own (empty: the plant's) (A41)");
  v.choice("belief", s.belief, kBeliefChoices, "where the controller's believed ECM is taken (A10)");
  v.choice("c_rate_base", s.c_rate_on_fresh_capacity, kCRateBaseChoices,
           "1 C = the fresh (nameplate) or the aged capacity (A10)");
}

template <class V>
void describe(Scenario& s, V&& v) {
  describe_scenario(s, v);
}
template <class V>
void describe(const Scenario& s, V&& v) {
  describe_scenario(s, v);
}

// -------------------------------------------------------- MethodParams

// The upper bounds the controllers' own check() applies (firmware code, no
// schema there): the same constants, so the two cannot disagree.
inline constexpr double kMaxLambda = kKrMaxLambda;
inline constexpr double kMaxCccvGain_a_per_v = kCccvMaxGain_a_per_v;
inline constexpr double kMaxMpcRate_a_per_s = kMpcMaxRate_a_per_s;

// Each controller describes its own config (control/<name>_config.h); the
// method parameters are those, in the method table's order, and the offline
// weights of kr_frozen after K-R's.
template <class P, class V>
void describe_method_params(P& p, V& v) {
#define KRBMS_DESCRIBE_METHOD_CONFIG(member, Config)                                                      \
  describe_##member(p.member, v);                                                                         \
  if constexpr (std::is_same_v<std::remove_cv_t<decltype(p.member)>, std::remove_cv_t<decltype(p.kr)>>) \
    v.numbers("kr_frozen_w2", p.frozen_w2, "A", "kr_frozen: the 16 read-out weights fitted offline (cross-cell)");
  KRBMS_METHOD_CONFIGS(KRBMS_DESCRIBE_METHOD_CONFIG)
#undef KRBMS_DESCRIBE_METHOD_CONFIG
}

template <class S, class V>
void describe(MethodParams<S>& p, V&& v) {
  describe_method_params(p, v);
}
template <class S, class V>
void describe(const MethodParams<S>& p, V&& v) {
  describe_method_params(p, v);
}

// ------------------------------------------------------------- CellParams

// The OCV table is the [ocv] table of a cell file: its two arrays are named
// "ocv.soc" and "ocv.v_volt" (the TOML reader and writer put them in that
// table). validate(CellParams) adds the rules that tie values together: the
// table's shape and monotonicity, soh_min <= soh_max.
//
// Physical ranges (issue 19): every size within about three orders of
// magnitude of an 18650 cell (2-3.5 Ah, R0 20-100 mOhm, 45 g, h A ~ 0.05
// W/K; Samsung SDI ICR18650-26C datasheet, Chen & Rincon-Mora 2006),
// material constants within their physical span (cp of solids and liquids
// 100-1e4 J/(kg K), activation energies up to 200 kJ/mol), t_ref within
// -73..127 degC, SOH 0.1-1.2, OCV 1-5 V (every Li-ion chemistry, LTO to
// LCO). docs/assumptions.md "Physical ranges of a cell".
template <class C, class V>
void describe_cell(C& c, V& v) {
  v.text("name", c.name, "cell name, e.g. RW9 (\"custom\" when a file gives none)");
  v.text("source", c.source, "provenance (citation or calibration file)");
  v.number("q_fresh_ah", c.q_fresh_ah, "Ah", closed(1e-3, 1e4),
           "fresh capacity (NASA: mean of the first 3 reference discharges)");
  v.number("r0_ohm", c.r0_ohm, "Ohm", closed(1e-5, 10.0), "ohmic resistance R_int at t_ref_k, fresh");
  v.number("r1_ohm", c.r1_ohm, "Ohm", closed(1e-6, 10.0), "fast RC pair: resistance");
  v.number("c1_farad", c.c1_farad, "F", closed(0.1, 1e8), "fast RC pair: capacitance");
  v.number("r2_ohm", c.r2_ohm, "Ohm", closed(1e-6, 10.0), "slow RC pair: resistance");
  v.number("c2_farad", c.c2_farad, "F", closed(0.1, 1e8), "slow RC pair: capacitance");
  v.number("mass_kg", c.mass_kg, "kg", closed(1e-3, 100.0), "cell mass (18650: about 45 g)");
  v.number("cp_j_per_kg_k", c.cp_j_per_kg_k, "J/(kg K)", closed(100.0, 1e4), "specific heat capacity (open point, docs/assumptions.md; Maleki et al. 1999)");
  v.number("ha_w_per_k", c.ha_w_per_k, "W/K", closed(1e-5, 1e3), "heat transfer to ambient, h x A");
  v.number("ea_j_per_mol", c.ea_j_per_mol, "J/mol", closed(0.0, 2e5), "Arrhenius activation energy of the resistances");
  v.number("t_ref_k", c.t_ref_k, "K", closed(200.0, 400.0), "reference temperature of the resistances");
  v.number("r0_growth_at_soh80", c.r0_growth_at_soh80, "", closed(0.0, 10.0),
           "fractional increase of R_int at SOH 0.8");
  v.number("rrc_growth_at_soh80", c.rrc_growth_at_soh80, "", closed(0.0, 10.0),
           "fractional increase of R1, R2 at SOH 0.8");
  v.number("soh_min", c.soh_min, "", closed(0.1, 1.2), "lowest SOH seen in the NASA data (information only)");
  v.number("soh_max", c.soh_max, "", closed(0.1, 1.2), "highest SOH seen in the NASA data (information only)");
  v.number("hyst_m_volt", c.hyst_m_volt, "V", closed(0.0, 0.2),
           "hysteresis: half-width of the band between the charge and discharge OCV (0: none; Plett 2015 vol. 1 sec. 2.7)");
  v.number("hyst_gamma", c.hyst_gamma, "", closed(0.0, 1e4),
           "hysteresis: rate of approach to a branch per unit of SOC moved (exp(-gamma dSOC))");
  v.number("diff_tau_s", c.diff_tau_s, "s", closed(0.0, 1e6),
           "solid diffusion: particle diffusion time R_p^2 / D at t_ref (0: none; include/krbms/sim/diffusion.hpp)");
  v.number("diff_gain", c.diff_gain, "", closed(0.0, 100.0),
           "solid diffusion: gain of the surface-SOC modes in the cell's SOC scale (1: an ideal particle)");
  v.numbers("rsoc_soc", c.rsoc_soc, "", "SOC-dependent resistances: SOC points, strictly increasing in [0, 1] (empty: none)");
  v.numbers("rsoc_r0_factor", c.rsoc_r0_factor, "", "R0 multiplier at each rsoc_soc point, in [0.05, 20]");
  v.numbers("rsoc_r1_factor", c.rsoc_r1_factor, "", "R1 multiplier at each rsoc_soc point, in [0.05, 20]");
  v.numbers("rsoc_r2_factor", c.rsoc_r2_factor, "", "R2 multiplier at each rsoc_soc point, in [0.05, 20]");
  v.numbers("ocv.soc", c.ocv.soc, "", "OCV table: SOC grid from 0 to 1, strictly increasing, 2 to 64 points");
  v.numbers("ocv.v_volt", c.ocv.v_volt, "V", "OCV table: voltage at each SOC, in [1, 5], strictly increasing");
}

template <class V>
void describe(CellParams& c, V&& v) {
  describe_cell(c, v);
}
template <class V>
void describe(const CellParams& c, V&& v) {
  describe_cell(c, v);
}

// ------------------------------------------------------ SupervisorConfig

// The supervisor itself is firmware code (control/supervisor.hpp: no heap, no
// exceptions); its fields are described here, on the host side. The names are
// the keys of a supervisor TOML file (io/fault_toml.hpp). validate() in
// sim/supervisor_config.cpp adds the rules that order one field against
// another (operating < recommended < maximum, the plausible ranges around
// the limits and the charge window) and the core's own check.
inline constexpr Range kBelowZero{-kInf, 0.0, false, true};
inline constexpr Range kAboveOne{1.0, kInf, true, false};

template <class C, class V>
void describe_supervisor(C& c, V& v) {
  v.number("v_operating_volt", c.v_operating_volt, "V", finite(),
           "operating limit (MOL): the current is derated above it");
  v.number("v_recommended_volt", c.v_recommended_volt, "V", finite(), "recommended limit (RSL): 0 A, not latched");
  v.number("v_maximum_volt", c.v_maximum_volt, "V", finite(), "maximum limit (MSL): latched over-voltage fault");
  v.number("derate_ohm", c.derate_ohm, "Ohm", positive(), "headroom resistance of the derating law");
  v.number("t_min_charge_c", c.t_min_charge_c, "degC", finite(), "charge temperature window: lower end");
  v.number("t_max_charge_c", c.t_max_charge_c, "degC", finite(), "charge temperature window: upper end");
  v.number("v_min_plaus_volt", c.v_min_plaus_volt, "V", finite(), "plausible voltage: lower bound");
  v.number("v_max_plaus_volt", c.v_max_plaus_volt, "V", finite(), "plausible voltage: upper bound");
  v.number("i_abs_max_plaus_amp", c.i_abs_max_plaus_amp, "A", positive(),
           "plausible current: |I| beyond this cannot come from the charger");
  v.number("t_min_plaus_c", c.t_min_plaus_c, "degC", finite(), "plausible temperature: lower bound");
  v.number("t_max_plaus_c", c.t_max_plaus_c, "degC", finite(), "plausible temperature: upper bound");
  v.number("soc_min_plaus", c.soc_min_plaus, "", kBelowZero, "plausible SOC: lower bound (noise around empty)");
  v.number("soc_max_plaus", c.soc_max_plaus, "", kAboveOne, "plausible SOC: upper bound (noise around full)");
  v.number("r_jump_ohm", c.r_jump_ohm, "Ohm", positive(), "voltage jump check: largest plausible cell resistance");
  v.number("dv_rate_volt_per_s", c.dv_rate_volt_per_s, "V/s", positive(),
           "voltage jump check: change at constant current (OCV + RC relaxation)");
  v.number("dt_rate_k_per_s", c.dt_rate_k_per_s, "K/s", positive(), "temperature jump check: largest change");
  v.number("i_tol_amp", c.i_tol_amp, "A", positive(), "current check: charger current accuracy");
  v.number("soc_tol", c.soc_tol, "", positive(), "SOC check: SOC estimate against coulomb counting");
  v.number("sigma_v_volt", c.sigma_v_volt, "V", closed(0.0, kInf), "voltage sensor noise, 1 sigma");
  v.number("sigma_i_amp", c.sigma_i_amp, "A", closed(0.0, kInf), "current sensor noise, 1 sigma");
  v.number("sigma_t_c", c.sigma_t_c, "degC", closed(0.0, kInf), "temperature sensor noise, 1 sigma");
  v.number("sigma_soc", c.sigma_soc, "", closed(0.0, kInf), "SOC estimate noise, 1 sigma");
  v.number("noise_k", c.noise_k, "", closed(0.0, kInf), "noise margin of the jump checks, in sigmas");
  v.number("model_tol_volt", c.model_tol_volt, "V", positive(), "model check: voltage tolerance");
  v.number("model_r_ohm", c.model_r_ohm, "Ohm", closed(0.0, kInf),
           "model check: tolerance per ampere of the applied current's envelope");
  v.integer("debounce", c.debounce, "steps", closed(1.0, 65535.0), "failing steps before a check trips");
  v.integer("model_debounce", c.model_debounce, "steps", closed(1.0, 65535.0),
            "failing steps before the model check trips");
  v.flag("frozen_check", c.frozen_check, "check for bit-identical readings (only on channels whose sigma > 0)");
}

template <class S, class V>
void describe(SupervisorConfig<S>& c, V&& v) {
  describe_supervisor(c, v);
}
template <class S, class V>
void describe(const SupervisorConfig<S>& c, V&& v) {
  describe_supervisor(c, v);
}

// ------------------------------------------------- generic visitors

enum class Kind { kNumber, kInteger, kFlag, kChoice, kText, kNumbers };

/// One field as data (for documentation, help texts, Python's schema()).
struct FieldInfo {
  std::string name, unit, doc;
  Kind kind = Kind::kNumber;
  Range range{};
  std::vector<std::string> choices;  ///< kChoice: the accepted texts
};

namespace detail {
struct InfoVisitor {
  std::vector<FieldInfo>& out;
  void add(const char* n, Kind k, const char* unit, Range r, const char* doc) {
    FieldInfo f;
    f.name = n;
    f.unit = unit;
    f.doc = doc;
    f.kind = k;
    f.range = r;
    out.push_back(std::move(f));
  }
  template <class T>
  void number(const char* n, T&, const char* unit, Range r, const char* doc) { add(n, Kind::kNumber, unit, r, doc); }
  template <class T>
  void integer(const char* n, T&, const char* unit, Range r, const char* doc) { add(n, Kind::kInteger, unit, r, doc); }
  template <class T>
  void flag(const char* n, T&, const char* doc) { add(n, Kind::kFlag, "", {}, doc); }
  template <class T, class C, std::size_t N>
  void choice(const char* n, T&, const Choice<C> (&c)[N], const char* doc) {
    add(n, Kind::kChoice, "", {}, doc);
    for (const auto& x : c) out.back().choices.emplace_back(x.text);
  }
  template <class T>
  void text(const char* n, T&, const char* doc) { add(n, Kind::kText, "", {}, doc); }
  template <class T>
  void numbers(const char* n, T&, const char* unit, const char* doc) { add(n, Kind::kNumbers, unit, {}, doc); }
};
}  // namespace detail

/// Every field of T in schema order.
template <class T>
const std::vector<FieldInfo>& fields() {
  static const std::vector<FieldInfo> all = [] {
    std::vector<FieldInfo> out;
    const T def{};
    describe(def, detail::InfoVisitor{out});
    return out;
  }();
  return all;
}

/// An older spelling of a field (issue 26 item 3): one table for every front
/// end. The CLI takes it as a flag (flag_of(name): --lambda), Python as a
/// keyword (ridge_lambda=); both refuse it together with another spelling of
/// the same field. Deprecated: kept so that earlier command lines and scripts
/// still run; the schema name is the one documented.
struct Alias {
  const char* name;   ///< the older name, '_' form (the CLI writes '_' as '-')
  const char* field;  ///< the schema field it sets
  /// A flag alias sets the field to this value when given (CLI) or True
  /// (Python), e.g. kr_raw_ik: kr_saturate_ik_first = false. nullptr: the
  /// alias takes the field's own value.
  const char* value_if_flag = nullptr;
  /// The CLI help, when not "alias of --<field>".
  const char* help = nullptr;
};

/// The aliases of T's fields (empty for the types that have none).
template <class T>
struct Aliases {
  static constexpr const Alias* begin() { return nullptr; }
  static constexpr const Alias* end() { return nullptr; }
};
inline constexpr Alias kScenarioAliases[] = {
    {"ambient_c", "t_amb_c"},
    {"drift", "r0_drift_frac"},
};
inline constexpr Alias kMethodAliases[] = {
    {"lambda", "kr_lambda"},        // the CLI's older flag (--lambda)
    {"ridge_lambda", "kr_lambda"},  // Python's older keyword
    {"mpc_rate", "mpc_rate_limit_a_per_s"},
    {"cccv_gain", "cccv_gain_a_per_v"},
    {"kr_raw_ik", "kr_saturate_ik_first", "false",
     "K-R: add R to the unsaturated I_K (the other reading of spec 5.4; = --kr-saturate-ik-first=false)"},
};
template <>
struct Aliases<Scenario> {
  static constexpr const Alias* begin() { return std::begin(kScenarioAliases); }
  static constexpr const Alias* end() { return std::end(kScenarioAliases); }
};
template <class S>
struct Aliases<MethodParams<S>> {
  static constexpr const Alias* begin() { return std::begin(kMethodAliases); }
  static constexpr const Alias* end() { return std::end(kMethodAliases); }
};
/// Every alias of T, in table order: `for (const Alias& a : aliases<T>())`.
template <class T>
constexpr Aliases<T> aliases() {
  return {};
}

/// A field's value, scalar-neutral: numbers as double, integers as int64 or
/// uint64, choices as their text.
using Value = std::variant<double, std::int64_t, std::uint64_t, bool, std::string, std::vector<double>>;

namespace detail {
struct ValuesVisitor {
  std::vector<Value>& out;
  template <class T>
  void number(const char*, const T& m, const char*, Range, const char*) { out.emplace_back(static_cast<double>(m)); }
  template <class T>
  void integer(const char*, const T& m, const char*, Range, const char*) {
    if constexpr (std::is_same_v<T, std::uint64_t>) out.emplace_back(m);
    else out.emplace_back(static_cast<std::int64_t>(m));
  }
  void flag(const char*, const bool& m, const char*) { out.emplace_back(m); }
  template <class T, std::size_t N>
  void choice(const char*, const T& m, const Choice<T> (&c)[N], const char*) {
    out.emplace_back(std::string(choice_text(c, m)));
  }
  void text(const char*, const std::string& m, const char*) { out.emplace_back(m); }
  void numbers(const char*, const std::vector<double>& m, const char*, const char*) { out.emplace_back(m); }
};

struct AssignVisitor {
  const std::vector<Value>& in;
  std::size_t k = 0;
  template <class T>
  void number(const char*, T& m, const char*, Range, const char*) { m = static_cast<T>(std::get<double>(in[k++])); }
  template <class T>
  void integer(const char*, T& m, const char*, Range, const char*) {
    if constexpr (std::is_same_v<T, std::uint64_t>) m = std::get<std::uint64_t>(in[k++]);
    else m = static_cast<T>(std::get<std::int64_t>(in[k++]));
  }
  void flag(const char*, bool& m, const char*) { m = std::get<bool>(in[k++]); }
  template <class T, std::size_t N>
  void choice(const char*, T& m, const Choice<T> (&c)[N], const char*) {
    const std::string& t = std::get<std::string>(in[k++]);
    for (const auto& x : c)
      if (t == x.text) m = x.value;
  }
  void text(const char*, std::string& m, const char*) { m = std::get<std::string>(in[k++]); }
  void numbers(const char*, std::vector<double>& m, const char*, const char*) {
    m = std::get<std::vector<double>>(in[k++]);
  }
};
}  // namespace detail

/// Every field's value in schema order.
template <class T>
std::vector<Value> values(const T& x) {
  std::vector<Value> out;
  describe(x, detail::ValuesVisitor{out});
  return out;
}

/// Sets every field of `x` from values() of another object of the same schema
/// (e.g. MethodParams<double> -> MethodParams<float>: numbers are cast).
template <class T>
void assign(T& x, const std::vector<Value>& v) {
  describe(x, detail::AssignVisitor{v, 0});
}

/// Every field equal (exact floating-point equality: NaN is never equal).
template <class T>
bool equal(const T& a, const T& b) {
  return values(a) == values(b);
}

/// Throws InputError "<where>: <field> = <value>: <problem>" for the first
/// field outside its range (schema order), like validate() does.
void check_value(const std::string& where, const FieldInfo& f, const Value& v);
template <class T>
void check_fields(const T& x, const std::string& where) {
  const auto& f = fields<T>();
  const std::vector<Value> v = values(x);
  for (std::size_t k = 0; k < f.size(); ++k) check_value(where, f[k], v[k]);
}

}  // namespace krbms::schema
