/* K-R's configuration (spec 5.4-5.6; the controllers: control/kr.hpp, every
 * K-R variant of the method table). One line per field, in schema order: the
 * C++ struct, its defaults and its schema description below, and the C API's
 * krbms_params fields, all come from this list (control/config_schema.hpp).
 *
 * OPEN A5: ridge lambda on the scaled features. OPEN A6: fixed feature scales,
 * so features are O(1) and no statistic of the data enters the map
 * (firmware-friendly, causal). OPEN A8: saturate I_K to [0, I_max] before
 * adding R (true), or add R to the raw I_K and saturate the sum only (false,
 * the other reading). The reservoir seed: the paper's "Xavier-initialized
 * from a fixed seed" ("KR"). kr_learn false: frozen weights (set_weights), no
 * buffering and no refit (the cross-cell experiment, spec 8.1). Gating
 * (spec 5.6): R_applied = R s((|eK|_RMS - theta)/tau) s((SOH_th - SOH)/tau_SOH),
 * s the logistic function, |eK|_RMS over the last gate_window steps; OPEN
 * A23: the tau values and the RMS window (theta, SOH_th from the paper);
 * gate_window <= 8 keeps a double K-R state within 8 KiB. OPEN A7: R = 0
 * until the first refit, which happens once refit_every samples are buffered
 * (the window then fills up to `window`). */
#ifndef KRBMS_KR_FIELDS

#define KRBMS_KR_FIELDS(REAL, INT, FLAG, HOST_FLAG)                                                                 \
  REAL(kr_lambda, lambda, 100.0, "", (lo_open(0.0, kKrMaxLambda)), "K-R ridge lambda on the scaled features (A5)")   \
  REAL(kr_r_max_a, r_max_a, paper::kRMax_a, "A", (positive()), "K-R: bound on the correction R")                    \
  INT(kr_feature_mask, feature_mask, std::uint8_t, uint32_t, kMaskAll, "", (closed(0, 255)),                        \
      "K-R: bit k enables feature k of [eK, eK^2, T, SOC, eK*SOC, SOH, T*eK, dT/dt]; the method may clear more")     \
  INT(kr_reservoir_seed, reservoir_seed, std::uint64_t, uint64_t, 0x4B52u, "", (closed(0, 18446744073709551615.0)), \
      "K-R: seed of the fixed Xavier-uniform reservoir")                                                            \
  REAL(kr_ek_scale_v, ek_scale_v, 0.05, "V", (positive()), "K-R feature scale of eK (A6)")                          \
  REAL(kr_temp_center_c, temp_center_c, 25, "degC", (finite()), "K-R feature centre of T (A6)")                      \
  REAL(kr_temp_scale_k, temp_scale_k, 10, "K", (positive()), "K-R feature scale of T (A6)")                         \
  REAL(kr_dtdt_scale_k_per_s, dtdt_scale_k_per_s, 1, "K/s", (positive()), "K-R feature scale of dT/dt (A6)")        \
  FLAG(kr_saturate_ik_first, saturate_ik_first, true,                                                               \
       "K-R: clip I_K to [0, I_max] before adding R (false: the other reading of spec 5.4, A8)")                    \
  INT(kr_window, window, int, int, paper::kWindow, "samples", (closed(1, paper::kWindow)), "K-R ridge window")      \
  INT(kr_refit_every, refit_every, int, int, paper::kRefitEvery, "steps", (closed(1, std::numeric_limits<int>::max())), \
      "K-R: steps between refits")                                                                                  \
  HOST_FLAG(kr_learn, learn, true, "K-R: train online (kr_frozen sets false)")                                      \
  HOST_FLAG(gate, gate, false, "K-R: apply the gate of spec 5.6 (kr_gated sets true)")                              \
  REAL(gate_theta_v, gate_theta_v, 0.010, "V", (finite()), "gate threshold on |eK|_RMS (A23)")                      \
  REAL(gate_tau_v, gate_tau_v, 0.002, "V", (positive()), "gate softness on |eK|_RMS (A23)")                         \
  REAL(gate_soh_th, gate_soh_th, 0.95, "", (finite()), "gate SOH threshold (A23)")                                  \
  REAL(gate_tau_soh, gate_tau_soh, 0.01, "", (positive()), "gate softness on SOH (A23)")                            \
  INT(gate_window, gate_window, int, int, 8, "steps", (closed(1, 8)), "gate: steps of the |eK|_RMS")

#endif /* KRBMS_KR_FIELDS */

/* The C++ part; krbms_core.h reads the list alone (KRBMS_CONFIG_FIELDS_ONLY). */
#if defined(__cplusplus) && !defined(KRBMS_CONFIG_FIELDS_ONLY) && !defined(KRBMS_CONTROL_KR_CONFIG_HPP)
#define KRBMS_CONTROL_KR_CONFIG_HPP
#include <cstdint>
#include <limits>

#include "krbms/base/constants.hpp"
#include "krbms/control/config_schema.hpp"

namespace krbms {

/// Feature indices of f = [eK, eK^2, T, SOC, eK*SOC, SOH, T*eK, dT/dt].
enum KrFeature : int {
  kFeatEk = 0,
  kFeatEk2 = 1,
  kFeatT = 2,
  kFeatSoc = 3,
  kFeatEkSoc = 4,
  kFeatSoh = 5,
  kFeatTEk = 6,
  kFeatDTdt = 7,
};
inline constexpr std::uint8_t kMaskAll = 0xFF;
inline constexpr std::uint8_t kMaskNoCross = static_cast<std::uint8_t>(~((1u << kFeatEkSoc) | (1u << kFeatTEk)));
inline constexpr std::uint8_t kMaskNoSoh = static_cast<std::uint8_t>(~(1u << kFeatSoh));

/// Largest ridge lambda check() accepts (and the schema's bound).
inline constexpr double kKrMaxLambda = 1e6;

template <class S>
struct KrConfig {
  KRBMS_CFG_MEMBERS(KRBMS_KR_FIELDS)
  /// Optional observer of every usable (f, y) sample (offline training data);
  /// called from step(), so it must not allocate in a firmware build. Not a
  /// field: not described, not in the C API, not carried to another scalar.
  void (*on_sample)(void* ctx, const S* f, S y) = nullptr;
  void* on_sample_ctx = nullptr;
};

namespace schema {
template <class C, class V>
void describe_kr(C& c, V& v) {
  KRBMS_CFG_DESCRIBE(KRBMS_KR_FIELDS)
}
}  // namespace schema

}  // namespace krbms
#endif /* C++ */
