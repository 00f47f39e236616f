// The C API of the controller core (bindings/c/include/krbms_core.h) over the
// header-only controllers of include/krbms/control.
//
// Built into libkrbms_core.a with -fno-exceptions -fno-rtti. Nothing here
// allocates, throws, prints or uses RTTI: a controller is constructed by
// placement new inside the caller's krbms_controller object and dispatched
// by a switch on the method to the concrete (final) class, so every call is
// direct and inlinable. tests/core_*_test.cpp and the `krbms_core_symbols`
// test check the library's undefined symbols for heap, exception and I/O use.
#include "krbms_core.h"

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <new>
#include <type_traits>

// The controllers are compiled here into their own namespace. A program may
// link this library next to the host library (krbms, built with exceptions
// and RTTI), which instantiates the same templates: under one name the linker
// would keep one copy of each vtable and inline function, possibly the one
// compiled without RTTI, behind the host code's back. Renaming the namespace
// for this translation unit keeps the two sets of instantiations apart.
#define krbms krbms_core_fw
#include "krbms/control/controllers.hpp"

namespace {

using namespace krbms;  // krbms_core_fw, see above

template <class S>
using KrFull = KrController<S, KrHead::kReservoir>;
template <class S>
using KrLin = KrController<S, KrHead::kLinear>;

constexpr std::size_t cmax(std::size_t a, std::size_t b) { return a > b ? a : b; }

/// The largest size and alignment of the controllers of the C API's methods.
template <class S>
constexpr std::size_t core_controller_bytes(bool align) noexcept {
  std::size_t n = 0;
  for (const MethodSpec& m : kMethodTable) {
    if (m.c_method == kNoCMethod) continue;
    n = cmax(n, visit_core_kind<S>(m.kind, [align](auto tag) { return align ? alignof(typename decltype(tag)::type) : sizeof(typename decltype(tag)::type); }));
  }
  return n;
}
template <class S>
constexpr std::size_t kCtrlBytes = core_controller_bytes<S>(false);
template <class S>
constexpr std::size_t kCtrlAlign = core_controller_bytes<S>(true);

/// The methods of the table that this library builds: every row with a C
/// enum value, and each of those of a kind compiled here.
constexpr bool core_kinds_only() noexcept {
  for (const MethodSpec& m : kMethodTable)
    if (m.c_method != kNoCMethod && (m.kind == ControllerKind::kEkf || m.kind == ControllerKind::kOracle)) return false;
  return true;
}
static_assert(c_method_count() == KRBMS_METHOD_COUNT, "kMethodTable and krbms_method disagree on the methods of the core");
static_assert(core_kinds_only(), "a method of the C API has a controller kind the core does not compile");
static_assert(kMethodTable[c_method_index(KRBMS_METHOD_CCCV)].kind == ControllerKind::kCccv &&
                  kMethodTable[c_method_index(KRBMS_METHOD_MPC)].kind == ControllerKind::kMpc &&
                  kMethodTable[c_method_index(KRBMS_METHOD_KONLY)].kind == ControllerKind::kKOnly &&
                  kMethodTable[c_method_index(KRBMS_METHOD_KR)].kind == ControllerKind::kKrFull &&
                  kMethodTable[c_method_index(KRBMS_METHOD_KR_LINEAR)].kind == ControllerKind::kKrLinear &&
                  kMethodTable[c_method_index(KRBMS_METHOD_KR_NO_CROSS)].kr_feature_mask == kMaskNoCross &&
                  kMethodTable[c_method_index(KRBMS_METHOD_KR_NO_SOH)].kr_feature_mask == kMaskNoSoh &&
                  kMethodTable[c_method_index(KRBMS_METHOD_KR_GATED)].kr_gate && kMethodTable[c_method_index(KRBMS_METHOD_KR_FROZEN)].kr_frozen &&
                  kMethodTable[c_method_index(KRBMS_METHOD_KOF)].kind == ControllerKind::kKof &&
                  kMethodTable[c_method_index(KRBMS_METHOD_KDO)].kind == ControllerKind::kKdo &&
                  kMethodTable[c_method_index(KRBMS_METHOD_KAD)].kind == ControllerKind::kKad,
              "krbms_core.h's krbms_method values name other rows of kMethodTable");

/// What lives inside the caller's opaque storage.
template <class S>
struct Impl {
  std::uint32_t magic;
  std::uint32_t method;
  ControllerKind kind;
  S last_ek, last_r, last_current;
  std::uint32_t last_flags;
  alignas(kCtrlAlign<S>) unsigned char storage[kCtrlBytes<S>];
};

/// The C types of each scalar.
template <class S>
struct Api;
template <>
struct Api<double> {
  using Handle = krbms_controller;
  using Params = krbms_params;
  using Meas = krbms_measurement;
  using Out = krbms_output;
  using Diag = krbms_diagnostics;
  static constexpr std::uint32_t kMagic = 0x4B524D64u;  // "KRMd"
};
template <>
struct Api<float> {
  using Handle = krbms_controllerf;
  using Params = krbms_paramsf;
  using Meas = krbms_measurementf;
  using Out = krbms_outputf;
  using Diag = krbms_diagnosticsf;
  static constexpr std::uint32_t kMagic = 0x4B524D66u;  // "KRMf"
};

static_assert(sizeof(Impl<double>) <= KRBMS_CONTROLLER_BYTES,
              "a double controller outgrew krbms_controller: raise KRBMS_CONTROLLER_BYTES in bindings/c/include/krbms_core.h");
static_assert(sizeof(Impl<float>) <= KRBMS_CONTROLLERF_BYTES,
              "a float controller outgrew krbms_controllerf: raise KRBMS_CONTROLLERF_BYTES in bindings/c/include/krbms_core.h");
static_assert(alignof(Impl<double>) <= alignof(krbms_controller), "krbms_controller is under-aligned");
static_assert(alignof(Impl<float>) <= alignof(krbms_controllerf), "krbms_controllerf is under-aligned");
static_assert(KRBMS_OCV_MAX_POINTS == 64 && sizeof(Lut<double>::x) == 64 * sizeof(double), "OCV capacity");
static_assert(KRBMS_MAX_WEIGHTS == KrFull<double>::kN && KrLin<double>::kN <= KRBMS_MAX_WEIGHTS, "weights");
static_assert(KRBMS_MAX_WINDOW == KrFull<double>::kMaxWindow, "window");
static_assert(KRBMS_FLAG_BAD_INPUT == kFlagBadInput && KRBMS_FLAG_IK_SAT_HIGH == kFlagIkSatHigh &&
                  KRBMS_FLAG_IK_SAT_LOW == kFlagIkSatLow && KRBMS_FLAG_R_CLAMPED == kFlagRClamped &&
                  KRBMS_FLAG_REFIT == kFlagRefit && KRBMS_FLAG_REFIT_FAILED == kFlagRefitFailed &&
                  KRBMS_FLAG_CV == kFlagCv && KRBMS_FLAG_RATE_LIMITED == kFlagRateLimited,
              "flag bits of the C API and of the C++ core differ");

/// The controller object is not at an address its state may live at (issue
/// 25: a controller memcpy'd to a 16n+8 address passed krbms_step's magic
/// check and crashed in the first aligned SIMD load). Every entry point
/// taking a controller asks this before touching it.
template <class S>
bool misaligned(const void* c) noexcept {
  return reinterpret_cast<std::uintptr_t>(c) % alignof(Impl<S>) != 0;
}

/// The same for a struct argument the library reads in place (krbms_init's params).
template <class T>
bool misaligned_arg(const T* p) noexcept {
  return reinterpret_cast<std::uintptr_t>(p) % alignof(T) != 0;
}

template <class S>
Impl<S>* impl(typename Api<S>::Handle* c) noexcept {
  return std::launder(reinterpret_cast<Impl<S>*>(c->opaque));
}
template <class S>
const Impl<S>* impl(const typename Api<S>::Handle* c) noexcept {
  return std::launder(reinterpret_cast<const Impl<S>*>(c->opaque));
}

template <class T, class S>
T& as(Impl<S>& im) noexcept {
  return *std::launder(reinterpret_cast<T*>(im.storage));
}
template <class T, class S>
const T& as(const Impl<S>& im) noexcept {
  return *std::launder(reinterpret_cast<const T*>(im.storage));
}

/// Calls f with the concrete controller (a direct, devirtualized call).
template <class S, class I, class F>
decltype(auto) visit(I& im, F&& f) noexcept {
  return visit_core_kind<S>(im.kind, [&im, &f](auto tag) noexcept -> decltype(auto) {
    using T = typename decltype(tag)::type;
    return f(as<T>(im));
  });
}

krbms_status from_config(ConfigStatus s) noexcept {
  switch (s) {
    case ConfigStatus::kOk: return KRBMS_OK;
    case ConfigStatus::kBadModel: return KRBMS_ERR_MODEL;
    case ConfigStatus::kBadContext: return KRBMS_ERR_CONTEXT;
    case ConfigStatus::kBadParameter: return KRBMS_ERR_PARAMETER;
  }
  return KRBMS_ERR_PARAMETER;
}

// The C fields of every config (krbms_core.h: KRBMS_CORE_CONFIGS) to and from
// the C++ configs, field by field from the config headers' lists.
#define KRBMS_TO_C_REAL(name, member, def, unit, range, doc) p->name = cfg.member;
#define KRBMS_TO_C_INT(name, member, cxx_type, c_type, def, unit, range, doc) p->name = static_cast<c_type>(cfg.member);
#define KRBMS_TO_C_FLAG(name, member, def, doc) p->name = cfg.member ? 1 : 0;
#define KRBMS_FROM_C_REAL(name, member, def, unit, range, doc) cfg.member = p->name;
#define KRBMS_FROM_C_INT(name, member, cxx_type, c_type, def, unit, range, doc)                       \
  if (!(::krbms::schema::Range range).contains(static_cast<double>(p->name))) return KRBMS_ERR_PARAMETER; \
  cfg.member = static_cast<cxx_type>(p->name);
#define KRBMS_FROM_C_FLAG(name, member, def, doc) cfg.member = p->name != 0;
#define KRBMS_C_NO_FIELD(name, member, def, doc)
#define KRBMS_CONFIG_TO_C(config, FIELDS)     \
  {                                           \
    const auto& cfg = c.config;               \
    FIELDS(KRBMS_TO_C_REAL, KRBMS_TO_C_INT, KRBMS_TO_C_FLAG, KRBMS_C_NO_FIELD) \
  }
#define KRBMS_CONFIG_FROM_C(config, FIELDS) \
  {                                         \
    auto& cfg = c.config;                   \
    FIELDS(KRBMS_FROM_C_REAL, KRBMS_FROM_C_INT, KRBMS_FROM_C_FLAG, KRBMS_C_NO_FIELD) \
  }

template <class S>
void params_default_into(typename Api<S>::Params* p, krbms_method method) noexcept {
  std::memset(static_cast<void*>(p), 0, sizeof(*p));
  p->method = method;
  const ChargeContext<S> ctx{};
  p->v_target_volt = ctx.v_target_volt;
  p->i_max_amp = S(0);
  p->dt_s = ctx.dt_s;
  p->soh_est = ctx.soh_est;
  const MethodConfigs<S> c{};
  KRBMS_CORE_CONFIGS(KRBMS_CONFIG_TO_C)
}

/// The configs of `p` (its INT fields checked against their ranges before
/// the narrowing; the rest is each controller's check()).
template <class S>
krbms_status configs_from_c(const typename Api<S>::Params* p, MethodConfigs<S>& c) noexcept {
  using namespace ::krbms::schema;  // the ranges' closed(), kInf ...
  KRBMS_CORE_CONFIGS(KRBMS_CONFIG_FROM_C)
  return KRBMS_OK;
}

/// build_controller's place: the controller inside the caller's object.
template <class S>
struct CorePlace {
  unsigned char* storage;
  template <class T, class... A>
  T* make(A&&... a) noexcept {
    if constexpr (std::is_same_v<T, EkfController<S>>) {
      return nullptr;  // host only (no C enum value; core_kinds_only)
    } else {
      static_assert(sizeof(T) <= kCtrlBytes<S> && alignof(T) <= kCtrlAlign<S>, "a core controller outgrew the storage");
      return new (storage) T(std::forward<A>(a)...);
    }
  }
};

/// Filled in place, or (at an address not aligned for the struct) in a local
/// copy moved in with memcpy, which needs no alignment.
template <class S>
void params_default(typename Api<S>::Params* p, krbms_method method) noexcept {
  if (!p) return;
  if (!misaligned_arg(p)) return params_default_into<S>(p, method);
  typename Api<S>::Params local;
  params_default_into<S>(&local, method);
  std::memcpy(static_cast<void*>(p), &local, sizeof local);
}

template <class S>
krbms_status init(typename Api<S>::Handle* c, const typename Api<S>::Params* p) noexcept {
  if (!c || !p) return KRBMS_ERR_NULL;
  if (misaligned<S>(c)) return KRBMS_ERR_ALIGNMENT;
  Impl<S>* im = new (c->opaque) Impl<S>;
  im->magic = 0;  // unusable until everything below succeeds
  im->method = 0;
  im->kind = ControllerKind::kCccv;
  im->last_ek = im->last_r = im->last_current = S(0);
  im->last_flags = 0;
  if (misaligned_arg(p)) return KRBMS_ERR_ALIGNMENT;  // read in place (no 1.3 KB copy on the stack)
  const std::uint32_t method = static_cast<std::uint32_t>(p->method);
  if (method >= KRBMS_METHOD_COUNT) return KRBMS_ERR_METHOD;
  const MethodSpec& spec = *find_c_method(static_cast<int>(method));

  ChargeContext<S> ctx;
  ctx.v_target_volt = p->v_target_volt;
  ctx.i_max_amp = p->i_max_amp;
  ctx.dt_s = p->dt_s;
  ctx.soh_est = p->soh_est;

  EcmModel<S> model;
  if (spec.kind != ControllerKind::kCccv) {  // CC-CV needs no model
    model.r0_ohm = p->r0_ohm;
    model.r1_ohm = p->r1_ohm;
    model.c1_farad = p->c1_farad;
    model.r2_ohm = p->r2_ohm;
    model.c2_farad = p->c2_farad;
    model.q_ah = p->q_ah;
    if (!model.ocv.assign(p->ocv_soc, p->ocv_volt, p->ocv_points)) return KRBMS_ERR_OCV;
  }
  MethodConfigs<S> configs;
  if (const krbms_status st = configs_from_c<S>(p, configs); st != KRBMS_OK) return st;
  CorePlace<S> place{im->storage};
  const ConfigStatus s = build_controller(spec, model, ctx, configs, spec.kr_frozen ? p->kr_frozen_w2 : nullptr, place);
  if (s != ConfigStatus::kOk) return from_config(s);
  im->method = method;
  im->kind = spec.kind;
  im->magic = Api<S>::kMagic;
  return KRBMS_OK;
}

template <class S>
krbms_status step(typename Api<S>::Handle* c, const typename Api<S>::Meas* m, typename Api<S>::Out* out) noexcept {
  if (!out) return KRBMS_ERR_NULL;
  // memset and memcpy need no alignment: `out` reads 0 A on every error, and
  // the measurement and output are copied, so any address of theirs works.
  std::memset(static_cast<void*>(out), 0, sizeof(*out));
  if (!c || !m) return KRBMS_ERR_NULL;
  if (misaligned<S>(c)) return KRBMS_ERR_ALIGNMENT;
  Impl<S>* im = impl<S>(c);
  if (im->magic != Api<S>::kMagic) return KRBMS_ERR_NOT_INITIALIZED;
  typename Api<S>::Meas mm;
  std::memcpy(&mm, static_cast<const void*>(m), sizeof mm);
  Measurement<S> x;
  x.time_s = mm.time_s;
  x.v_volt = mm.v_volt;
  x.i_amp = mm.i_amp;
  x.temp_c = mm.temp_c;
  x.soc = mm.soc;
  const StepResult<S> r = visit<S>(*im, [&x](auto& ctl) noexcept { return ctl.step(x); });
  typename Api<S>::Out o;
  std::memset(static_cast<void*>(&o), 0, sizeof o);
  o.current_a = r.current_a;
  o.i_k_a = r.i_k_a;
  o.r_a = r.r_a;
  o.ek_v = r.ek_v;
  o.soc_obs = r.soc_obs;
  o.flags = r.flags;
  std::memcpy(static_cast<void*>(out), &o, sizeof o);
  im->last_ek = r.ek_v;
  im->last_r = r.r_a;
  im->last_current = r.current_a;
  im->last_flags = r.flags;
  return KRBMS_OK;
}

template <class S>
krbms_status reset(typename Api<S>::Handle* c) noexcept {
  if (!c) return KRBMS_ERR_NULL;
  if (misaligned<S>(c)) return KRBMS_ERR_ALIGNMENT;
  Impl<S>* im = impl<S>(c);
  if (im->magic != Api<S>::kMagic) return KRBMS_ERR_NOT_INITIALIZED;
  if (find_c_method(static_cast<int>(im->method))->kr_frozen) {
    // KrController::reset() zeroes w2; the frozen weights are the configuration here.
    KrFull<S>& k = as<KrFull<S>>(*im);
    const typename KrFull<S>::Hidden w = k.weights();
    k.reset();
    k.set_weights(w);
  } else {
    visit<S>(*im, [](auto& ctl) noexcept { ctl.reset(); });
  }
  im->last_ek = im->last_r = im->last_current = S(0);
  im->last_flags = 0;
  return KRBMS_OK;
}

/// What diagnostics show of a controller's learned state: nothing, unless an
/// overload below says more.
template <class C, class D>
void weights_into(const C&, D*) noexcept {}
template <class S, class D>
void weights_into(const KofController<S>& k, D* d) noexcept {
  d->kof_r_extra_ohm = k.extra_resistance();
}
template <class S, class D>
void weights_into(const KdoController<S>& k, D* d) noexcept {
  d->kof_r_extra_ohm = k.extra_resistance();
  d->kdo_offset_v = k.offset_v();
}
template <class S, class D>
void weights_into(const KadController<S>& k, D* d) noexcept {
  d->kof_r_extra_ohm = k.extra_resistance();
  d->kdo_offset_v = k.offset_v();
}
template <class S, KrHead H, class D>
void weights_into(const KrController<S, H>& k, D* d) noexcept {
  d->n_weights = KrController<S, H>::kN;
  for (int j = 0; j < KrController<S, H>::kN; ++j) d->weights[j] = k.weights()[j];
  d->gate = k.last_gate();
}

template <class S>
std::size_t state_bytes(std::uint32_t m) noexcept {
  const MethodSpec* spec = m < KRBMS_METHOD_COUNT ? find_c_method(static_cast<int>(m)) : nullptr;
  if (!spec) return 0;
  return visit_core_kind<S>(spec->kind, [](auto tag) { return sizeof(typename decltype(tag)::type); });
}

template <class S>
krbms_status diagnostics(const typename Api<S>::Handle* c, typename Api<S>::Diag* dst) noexcept {
  if (!c || !dst) return KRBMS_ERR_NULL;
  std::memset(static_cast<void*>(dst), 0, sizeof(*dst));  // memset and memcpy need no alignment
  if (misaligned<S>(c)) return KRBMS_ERR_ALIGNMENT;
  const Impl<S>* im = impl<S>(c);
  if (im->magic != Api<S>::kMagic) return KRBMS_ERR_NOT_INITIALIZED;
  typename Api<S>::Diag local;  // filled here, copied out: `dst` may be at any address
  typename Api<S>::Diag* const d = &local;
  std::memset(static_cast<void*>(d), 0, sizeof(*d));
  d->method = static_cast<krbms_method>(im->method);
  d->gate = S(1);
  visit<S>(*im, [d](const auto& ctl) noexcept {
    const ControllerCounters k = ctl.counters();
    d->steps = k.steps;
    d->refits = k.refits;
    d->refit_failures = k.refit_failures;
    d->bad_inputs = k.bad_inputs;
    weights_into(ctl, d);
  });
  d->last_ek_v = im->last_ek;
  d->last_r_a = im->last_r;
  d->last_current_a = im->last_current;
  d->last_flags = im->last_flags;
  d->state_bytes = static_cast<std::uint32_t>(state_bytes<S>(im->method));
  std::memcpy(static_cast<void*>(dst), d, sizeof(*d));
  return KRBMS_OK;
}

}  // namespace

extern "C" {

void krbms_params_default(krbms_params* p, krbms_method method) { params_default<double>(p, method); }
void krbms_params_defaultf(krbms_paramsf* p, krbms_method method) { params_default<float>(p, method); }

krbms_status krbms_init(krbms_controller* c, const krbms_params* p) { return init<double>(c, p); }
krbms_status krbms_initf(krbms_controllerf* c, const krbms_paramsf* p) { return init<float>(c, p); }

krbms_status krbms_step(krbms_controller* c, const krbms_measurement* m, krbms_output* out) {
  return step<double>(c, m, out);
}
krbms_status krbms_stepf(krbms_controllerf* c, const krbms_measurementf* m, krbms_outputf* out) {
  return step<float>(c, m, out);
}

krbms_status krbms_reset(krbms_controller* c) { return reset<double>(c); }
krbms_status krbms_resetf(krbms_controllerf* c) { return reset<float>(c); }

krbms_status krbms_get_diagnostics(const krbms_controller* c, krbms_diagnostics* d) { return diagnostics<double>(c, d); }
krbms_status krbms_get_diagnosticsf(const krbms_controllerf* c, krbms_diagnosticsf* d) {
  return diagnostics<float>(c, d);
}

const char* krbms_status_string(krbms_status s) {
  switch (s) {
    case KRBMS_OK: return "ok";
    case KRBMS_ERR_NULL: return "a pointer argument is NULL";
    case KRBMS_ERR_ALIGNMENT: return "the controller object is not 16-byte aligned, or the params of init not aligned for their type";
    case KRBMS_ERR_METHOD: return "unknown method";
    case KRBMS_ERR_OCV: return "OCV table needs 2 to 64 finite points with strictly increasing SOC";
    case KRBMS_ERR_MODEL: return "a believed R, C or Q is not finite and positive";
    case KRBMS_ERR_CONTEXT: return "V_target, I_max or dt is not finite and positive, or SOH is outside (0, 1.2]";
    case KRBMS_ERR_PARAMETER: return "a method parameter is out of range";
    case KRBMS_ERR_NOT_INITIALIZED: return "the controller was not initialized by a successful krbms_init";
  }
  return "unknown status";
}

const char* krbms_method_name(krbms_method m) {
  const auto k = static_cast<std::uint32_t>(m);
  return k < KRBMS_METHOD_COUNT ? find_c_method(static_cast<int>(k))->name : "unknown method";
}

krbms_status krbms_method_from_name(const char* name, krbms_method* m) {
  if (!name || !m) return KRBMS_ERR_NULL;
  const MethodSpec* spec = find_method_spec(name);  // aliases ("recommended") included
  if (!spec || spec->c_method == kNoCMethod) return KRBMS_ERR_METHOD;
  *m = static_cast<krbms_method>(spec->c_method);
  return KRBMS_OK;
}

size_t krbms_state_bytes(krbms_method m) { return state_bytes<double>(static_cast<std::uint32_t>(m)); }
size_t krbms_state_bytesf(krbms_method m) { return state_bytes<float>(static_cast<std::uint32_t>(m)); }

}  // extern "C"

#undef krbms
