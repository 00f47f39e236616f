// Methods as data: one row per method name. The host registry (sim/methods.hpp,
// make_controller, `krbms list`) and the firmware C API (bindings/c) both read
// this table, so a method's name, label, controller class, K-R variant and C
// enum value are written once.
//
// Adding a controller is three files (issue 26 item 2): its class
// (control/<name>.hpp), its config (control/<name>_config.h: the fields with
// their defaults, units, ranges and docs) and this table -- its kind, its
// config in MethodConfigs, its row, and at the bottom the class it builds.
// make_controller, the C API's params_default and init, the firmware trace's
// parameter file, the schema (TOML, JSON, CLI flags, Python keywords) and the
// float/double conversion all follow from those.
//
// Part of the embeddable core: constexpr data and noexcept lookups only, no
// heap, no exceptions, no strings beyond the literals. The first part is
// light (the configs, no controller class, no Eigen): the host's headers
// include it. The second part, the classes, is read only where controllers
// are built or stepped (#define KRBMS_METHOD_TABLE_CLASSES before including,
// as control/controllers.hpp does); it may come after the first part in any
// order of inclusion.
#ifndef KRBMS_CONTROL_METHOD_TABLE_HPP
#define KRBMS_CONTROL_METHOD_TABLE_HPP
#include <cstddef>
#include <cstdint>

#include "krbms/control/cccv_config.h"
#include "krbms/control/ekf_config.h"
#include "krbms/control/kad_config.h"
#include "krbms/control/kdo_config.h"
#include "krbms/control/kof_config.h"
#include "krbms/control/kr_config.h"
#include "krbms/control/mpc_config.h"

namespace krbms {

/// Which controller class a method builds.
enum class ControllerKind : std::uint8_t {
  kCccv,      ///< CccvController
  kMpc,       ///< MpcController
  kKOnly,     ///< KOnlyController
  kKrFull,    ///< KrController<S, KrHead::kReservoir> (KR_full and its variants)
  kKrLinear,  ///< KrController<S, KrHead::kLinear>
  kKof,       ///< KofController
  kKdo,       ///< KdoController
  kKad,       ///< KadController
  kEkf,       ///< EkfController (control/ekf.hpp; host only)
  kOracle,    ///< the oracle: knows the plant, built by simulate() (sim/simulate.cpp)
};

/// Every method's configuration: (member, struct), in schema order (the
/// order of TOML keys, CLI flags and Python keywords; each config's
/// describe_<member>() is in its header).
#define KRBMS_METHOD_CONFIGS(X) X(cccv, CccvConfig) X(mpc, MpcConfig) X(kr, KrConfig) X(kof, KofConfig) X(kdo, KdoConfig) X(kad, KadConfig) X(ekf, EkfConfig)

/// One member per config of KRBMS_METHOD_CONFIGS.
template <class S>
struct MethodConfigs {
#define KRBMS_METHOD_CONFIG_MEMBER(member, Config) Config<S> member{};
  KRBMS_METHOD_CONFIGS(KRBMS_METHOD_CONFIG_MEMBER)
#undef KRBMS_METHOD_CONFIG_MEMBER
};

/// Not in the firmware core's C API.
inline constexpr int kNoCMethod = -1;

struct MethodSpec {
  const char* name;         ///< command-line name
  const char* label;        ///< as the paper writes it
  const char* description;  ///< one line for `krbms list`
  ControllerKind kind;
  /// K-R variants: features kept (ANDed into KrConfig::feature_mask), the
  /// paper's gate switched on, offline read-out weights with no learning.
  std::uint8_t kr_feature_mask;
  bool kr_gate;
  bool kr_frozen;
  /// Value of this method in krbms_core.h's `krbms_method` (kNoCMethod: host
  /// only). An alias carries the value of the method it names.
  int c_method;
  /// Another name of the method `alias_of` names (nullptr: a method of its own).
  const char* alias_of;
};

/// The controller `recommended` aliases (issue 27: K-AD meets the near-oracle
/// goal in every row of `krbms robustness`; before it K-DO, issue 17).
inline constexpr const char* kRecommendedMethod = "kad";

inline constexpr MethodSpec kMethodTable[] = {
    {"cccv", "CC-CV", "constant current, then proportional taper on the measured voltage", ControllerKind::kCccv,
     kMaskAll, false, false, 0, nullptr},
    {"mpc", "MPC", "one-step receding horizon on the believed ECM, rate-limited", ControllerKind::kMpc, kMaskAll, false,
     false, 1, nullptr},
    {"konly", "K-only", "inversion of the believed ECM (the K step alone)", ControllerKind::kKOnly, kMaskAll, false,
     false, 2, nullptr},
    {"kr", "K-R", "K step + ridge-learned bounded correction, 16-unit reservoir (KR_full)", ControllerKind::kKrFull,
     kMaskAll, false, false, 3, nullptr},
    {"kr_linear", "KR_linear", "K-R with ridge directly on the 8 raw features", ControllerKind::kKrLinear, kMaskAll,
     false, false, 4, nullptr},
    {"kr_no_cross", "KR_no_cross", "K-R without the cross features eK*SOC and T*eK", ControllerKind::kKrFull,
     kMaskNoCross, false, false, 5, nullptr},
    {"kr_no_soh", "KR_no_SOH", "K-R without the SOH feature", ControllerKind::kKrFull, kMaskNoSoh, false, false, 6,
     nullptr},
    {"kr_gated", "K-R gated", "K-R with the paper's proposed gate on |eK|_RMS and SOH (spec 5.6)",
     ControllerKind::kKrFull, kMaskAll, true, false, 7, nullptr},
    {"kr_frozen", "K-R frozen", "KR_full with read-out weights fitted offline on other cells, no online training",
     ControllerKind::kKrFull, kMaskAll, false, true, 8, nullptr},
    {"kof", "K-OF", "krbms's offset-free K step: eK identified as an extra series resistance (docs/near-oracle.md)",
     ControllerKind::kKof, kMaskAll, false, false, 9, nullptr},
    {"kdo", "K-DO", "krbms's K step with a disturbance observer: extra resistance and offset (docs/near-oracle.md)",
     ControllerKind::kKdo, kMaskAll, false, false, 10, nullptr},
    {"kad", "K-AD", "krbms's K step with an augmented disturbance model: missed RC polarization identified online, "
     "voltage predicted over a horizon (docs/near-oracle.md)",
     ControllerKind::kKad, kMaskAll, false, false, 11, nullptr},
    {"ekf", "EKF", "joint EKF (Plett 2004) re-identifying SOC, V1, V2, R0; K step on the re-identified model",
     ControllerKind::kEkf, kMaskAll, false, false, kNoCMethod, nullptr},
    {"oracle", "Oracle", "knows the true plant and state, no noise: the physical bound", ControllerKind::kOracle,
     kMaskAll, false, false, kNoCMethod, nullptr},
    {"oracle_causal", "Causal oracle",
     "the oracle held to the sensors a charger regulates on: keeps the *measured* voltage at 4.20 V (a voltage "
     "sensor bias b lets the true voltage reach 4.20 V - b): what is attainable without knowing the truth (A47)",
     ControllerKind::kOracle, kMaskAll, false, false, kNoCMethod, nullptr},
    {"recommended", "K-AD (recommended)", "alias of the controller krbms recommends (kad; see the README)",
     ControllerKind::kKad, kMaskAll, false, false, 11, kRecommendedMethod},
};

inline constexpr std::size_t kMethodCount = sizeof(kMethodTable) / sizeof(kMethodTable[0]);

/// Two NUL-terminated names are equal (constexpr strcmp).
inline constexpr bool same_name(const char* a, const char* b) noexcept {
  for (; *a != '\0' && *a == *b; ++a, ++b) {
  }
  return *a == *b;
}

/// Index of the row of `name` in kMethodTable; -1 when there is none.
/// (Indices, not pointers, so that the checks below stay constant
/// expressions in a sanitized build too.)
inline constexpr int method_index(const char* name) noexcept {
  if (!name) return -1;
  for (std::size_t k = 0; k < kMethodCount; ++k)
    if (same_name(kMethodTable[k].name, name)) return static_cast<int>(k);
  return -1;
}

/// Index of the row of C enum value `c` that is not an alias; -1 when there is none.
inline constexpr int c_method_index(int c) noexcept {
  for (std::size_t k = 0; k < kMethodCount; ++k)
    if (kMethodTable[k].c_method == c && kMethodTable[k].alias_of == nullptr) return static_cast<int>(k);
  return -1;
}

/// The row of `name`; nullptr when there is none.
inline const MethodSpec* find_method_spec(const char* name) noexcept {
  const int k = method_index(name);
  return k < 0 ? nullptr : &kMethodTable[k];
}

/// The row of C enum value `c` that is not an alias; nullptr when there is none.
inline const MethodSpec* find_c_method(int c) noexcept {
  const int k = c_method_index(c);
  return k < 0 ? nullptr : &kMethodTable[k];
}

/// Number of methods in the firmware core (C enum values 0..n-1, aliases not counted).
inline constexpr int c_method_count() noexcept {
  int n = 0;
  for (const MethodSpec& m : kMethodTable)
    if (m.c_method != kNoCMethod && m.alias_of == nullptr) ++n;
  return n;
}

/// The C enum values are 0..n-1 with exactly one non-alias row each, and
/// every alias names a row of its own value and kind.
inline constexpr bool c_methods_dense() noexcept {
  const int n = c_method_count();
  for (int c = 0; c < n; ++c) {
    int rows = 0;
    for (const MethodSpec& m : kMethodTable)
      if (m.c_method == c && m.alias_of == nullptr) ++rows;
    if (rows != 1) return false;
  }
  for (const MethodSpec& m : kMethodTable) {
    if (m.c_method >= n) return false;
    if (m.alias_of == nullptr) continue;
    const int k = method_index(m.alias_of);
    if (k < 0) return false;
    const MethodSpec& target = kMethodTable[k];
    if (target.alias_of != nullptr || target.c_method != m.c_method || target.kind != m.kind) return false;
  }
  return true;
}
static_assert(c_methods_dense(), "kMethodTable: C enum values must be 0..n-1, one row each; aliases match their target");

/// The K-R configuration of a variant row: the row's feature mask ANDed in,
/// the gate and the frozen (no learning) switch set.
template <class S>
KrConfig<S> kr_variant_config(const MethodSpec& m, KrConfig<S> cfg) noexcept {
  cfg.feature_mask = static_cast<std::uint8_t>(cfg.feature_mask & m.kr_feature_mask);
  if (m.kr_gate) cfg.gate = true;
  if (m.kr_frozen) cfg.learn = false;
  return cfg;
}

}  // namespace krbms
#endif  // KRBMS_CONTROL_METHOD_TABLE_HPP

// ------------------------------------------------------------ the classes
#if defined(KRBMS_METHOD_TABLE_CLASSES) && !defined(KRBMS_CONTROL_METHOD_TABLE_CLASSES_HPP)
#define KRBMS_CONTROL_METHOD_TABLE_CLASSES_HPP
#include "krbms/control/cccv.hpp"
#include "krbms/control/ekf.hpp"
#include "krbms/control/kad.hpp"
#include "krbms/control/kdo.hpp"
#include "krbms/control/kof.hpp"
#include "krbms/control/konly.hpp"
#include "krbms/control/kr.hpp"
#include "krbms/control/mpc.hpp"

namespace krbms {

/// Builds the controller of row `m` through `place`, after its check():
/// `place.template make<T>(args...)` constructs a T (on the heap, or in a C
/// API object) and returns it, or nullptr when it will not (a kind the place
/// does not hold). `frozen_w2` (kr_frozen): the read-out weights, or nullptr.
/// Returns the check's status; kBadParameter for a place that refused, and
/// for the oracle (built by simulate() from the true plant).
template <class S, class Place>
ConfigStatus build_controller(const MethodSpec& m, const EcmModel<S>& model, const ChargeContext<S>& ctx,
                              const MethodConfigs<S>& c, const S* frozen_w2, Place& place) {
  ConfigStatus s = ConfigStatus::kBadParameter;
  auto made = [&s](const void* p) { return p ? s : ConfigStatus::kBadParameter; };
  switch (m.kind) {
    case ControllerKind::kCccv:
      if ((s = CccvController<S>::check(ctx, c.cccv)) != ConfigStatus::kOk) return s;
      return made(place.template make<CccvController<S>>(ctx, c.cccv));
    case ControllerKind::kMpc:
      if ((s = MpcController<S>::check(model, ctx, c.mpc)) != ConfigStatus::kOk) return s;
      return made(place.template make<MpcController<S>>(model, ctx, c.mpc));
    case ControllerKind::kKOnly:
      if ((s = KOnlyController<S>::check(model, ctx)) != ConfigStatus::kOk) return s;
      return made(place.template make<KOnlyController<S>>(model, ctx));
    case ControllerKind::kKof:
      if ((s = KofController<S>::check(model, ctx, c.kof)) != ConfigStatus::kOk) return s;
      return made(place.template make<KofController<S>>(model, ctx, c.kof));
    case ControllerKind::kKdo:
      if ((s = KdoController<S>::check(model, ctx, c.kdo)) != ConfigStatus::kOk) return s;
      return made(place.template make<KdoController<S>>(model, ctx, c.kdo));
    case ControllerKind::kKad:
      if ((s = KadController<S>::check(model, ctx, c.kad)) != ConfigStatus::kOk) return s;
      return made(place.template make<KadController<S>>(model, ctx, c.kad));
    case ControllerKind::kEkf:
      if ((s = EkfController<S>::check(model, ctx, c.ekf)) != ConfigStatus::kOk) return s;
      return made(place.template make<EkfController<S>>(model, ctx, c.ekf));
    case ControllerKind::kKrLinear: {
      using Kr = KrController<S, KrHead::kLinear>;
      const KrConfig<S> cfg = kr_variant_config(m, c.kr);
      if ((s = Kr::check(model, ctx, cfg)) != ConfigStatus::kOk) return s;
      return made(place.template make<Kr>(model, ctx, cfg));
    }
    case ControllerKind::kKrFull: {
      using Kr = KrController<S, KrHead::kReservoir>;
      const KrConfig<S> cfg = kr_variant_config(m, c.kr);
      typename Kr::Hidden w;
      if (m.kr_frozen) {
        if (!frozen_w2) return ConfigStatus::kBadParameter;
        for (int k = 0; k < Kr::kN; ++k) w[k] = frozen_w2[k];
        if (!w.allFinite()) return ConfigStatus::kBadParameter;
      }
      if ((s = Kr::check(model, ctx, cfg)) != ConfigStatus::kOk) return s;
      Kr* k = place.template make<Kr>(model, ctx, cfg);
      if (k && m.kr_frozen) k->set_weights(w);
      return made(k);
    }
    case ControllerKind::kOracle:
      return ConfigStatus::kBadParameter;
  }
  return ConfigStatus::kBadParameter;
}

/// A type as a value, for visit_core_kind.
template <class T>
struct TypeTag {
  using type = T;
};

/// f(TypeTag<controller class of kind k>{}) for the kinds of the C API (the
/// others, EKF and the oracle, give K-R's class: core_kinds_only() in
/// bindings/c keeps them out of it).
template <class S, class F>
constexpr decltype(auto) visit_core_kind(ControllerKind k, F&& f) noexcept {
  switch (k) {
    case ControllerKind::kCccv: return f(TypeTag<CccvController<S>>{});
    case ControllerKind::kMpc: return f(TypeTag<MpcController<S>>{});
    case ControllerKind::kKOnly: return f(TypeTag<KOnlyController<S>>{});
    case ControllerKind::kKrLinear: return f(TypeTag<KrController<S, KrHead::kLinear>>{});
    case ControllerKind::kKof: return f(TypeTag<KofController<S>>{});
    case ControllerKind::kKdo: return f(TypeTag<KdoController<S>>{});
    case ControllerKind::kKad: return f(TypeTag<KadController<S>>{});
    default: return f(TypeTag<KrController<S, KrHead::kReservoir>>{});  // kKrFull
  }
}

}  // namespace krbms
#endif  // the classes
