// Methods as data: one row per method name. The host registry (sim/methods.hpp,
// make_controller, `krbms list`) and the firmware C API (bindings/c) both read
// this table, so a method's name, label, controller class, K-R variant and C
// enum value are written once.
//
// Part of the embeddable core: constexpr data and noexcept lookups only, no
// heap, no exceptions, no strings beyond the literals.
#pragma once
#include <cstddef>
#include <cstdint>

#include "krbms/control/cccv.hpp"
#include "krbms/control/kdo.hpp"
#include "krbms/control/kof.hpp"
#include "krbms/control/konly.hpp"
#include "krbms/control/kr.hpp"
#include "krbms/control/mpc.hpp"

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
  kEkf,       ///< EkfController (control/ekf.hpp; host only)
  kOracle,    ///< the oracle: knows the plant, built by simulate() (sim/simulate.cpp)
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
    {"ekf", "EKF", "joint EKF (Plett 2004) re-identifying SOC, V1, V2, R0; K step on the re-identified model",
     ControllerKind::kEkf, kMaskAll, false, false, kNoCMethod, nullptr},
    {"oracle", "Oracle", "knows the true plant and state, no noise: the physical bound", ControllerKind::kOracle,
     kMaskAll, false, false, kNoCMethod, nullptr},
    {"recommended", "K-DO (recommended)", "alias of the controller krbms recommends (kdo; see the README)",
     ControllerKind::kKdo, kMaskAll, false, false, 10, "kdo"},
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

/// The controller class of each kind that lives in this layer (not the oracle).
template <ControllerKind K, class S>
struct ControllerOf;
template <class S>
struct ControllerOf<ControllerKind::kCccv, S> { using type = CccvController<S>; };
template <class S>
struct ControllerOf<ControllerKind::kMpc, S> { using type = MpcController<S>; };
template <class S>
struct ControllerOf<ControllerKind::kKOnly, S> { using type = KOnlyController<S>; };
template <class S>
struct ControllerOf<ControllerKind::kKrFull, S> { using type = KrController<S, KrHead::kReservoir>; };
template <class S>
struct ControllerOf<ControllerKind::kKrLinear, S> { using type = KrController<S, KrHead::kLinear>; };
template <class S>
struct ControllerOf<ControllerKind::kKof, S> { using type = KofController<S>; };

}  // namespace krbms
