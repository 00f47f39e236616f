/*
 * krbms_core.h - C API of the krbms controller core (firmware build).
 *
 * The charging controllers of krbms (CC-CV, MPC, K-only, K-R and its
 * variants) behind a plain C99 interface, for a C or C++ BMS build. The
 * library behind it (libkrbms_core.a) is C++17 compiled with -fno-exceptions
 * -fno-rtti; it depends on nothing but Eigen (fixed-size, header-only) and
 * the standard headers, uses no heap at all, does no I/O and keeps its whole
 * state in the caller's krbms_controller object, whose size is a compile-time
 * constant.
 *
 * Use (double precision; every name with an `f` suffix is the same in float):
 *
 *   static krbms_controller ctl;            // KRBMS_CONTROLLER_BYTES, 16-aligned
 *   krbms_params p;
 *   krbms_params_default(&p, KRBMS_METHOD_KR);
 *   p.r0_ohm = ...; ... p.ocv_points = n; p.ocv_soc[k] = ...; p.ocv_volt[k] = ...;
 *   p.i_max_amp = 2.079; p.soh_est = 0.8;
 *   if (krbms_init(&ctl, &p) != KRBMS_OK) ...            // validated, no side effects on failure
 *   every control period:
 *     krbms_measurement m = {t, v, i, temp, soc};
 *     krbms_output out;
 *     krbms_step(&ctl, &m, &out);                           // out.current_a in [0, I_max]
 *
 * Every function is reentrant on distinct controllers and never blocks. A
 * controller may be copied with memcpy only to an address with the same
 * alignment; every function given a controller at another address returns
 * KRBMS_ERR_ALIGNMENT without touching it (krbms_step: with 0 A in `out`).
 * A measurement, an output and a diagnostics struct may be at any address
 * (they are copied); krbms_params_default fills any address too. Thread safety: one
 * controller, one caller at a time.
 *
 * See docs/firmware.md for the sizes, costs and a Cortex-M4F estimate.
 */
#ifndef KRBMS_CORE_H
#define KRBMS_CORE_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define KRBMS_CORE_API_VERSION 4 /* 4: K-AD's kad_tau_extra1_mult, kad_tau_extra2_mult (A48); 3: KRBMS_METHOD_KAD and its kad_* fields (issue 27); 2: krbms_params fields in schema order (issue 26) */

/** Capacity of the believed OCV(SOC) table. */
#define KRBMS_OCV_MAX_POINTS 64
/** Most read-out weights of any method (the 16-unit reservoir). */
#define KRBMS_MAX_WEIGHTS 16
/** Longest ridge window [samples]. */
#define KRBMS_MAX_WINDOW 60

/**
 * Storage for one controller of any method. The library checks at compile
 * time that every controller fits (sizes of each: krbms_state_bytes()).
 */
#define KRBMS_CONTROLLER_BYTES 8448
#define KRBMS_CONTROLLERF_BYTES 4352

#ifndef KRBMS_ALIGN16
#if defined(__cplusplus)
#define KRBMS_ALIGN16 alignas(16)
#elif defined(__STDC_VERSION__) && __STDC_VERSION__ >= 201112L
#define KRBMS_ALIGN16 _Alignas(16)
#elif defined(__GNUC__) || defined(__clang__)
#define KRBMS_ALIGN16 __attribute__((aligned(16)))
#else
#error "krbms_core.h: define KRBMS_ALIGN16 as your compiler's 16-byte alignment specifier"
#endif
#endif

/** Opaque controller state (double precision); allocate it statically or on the stack. */
typedef struct krbms_controller {
  KRBMS_ALIGN16 unsigned char opaque[KRBMS_CONTROLLER_BYTES];
} krbms_controller;

/** Opaque controller state (single precision). */
typedef struct krbms_controllerf {
  KRBMS_ALIGN16 unsigned char opaque[KRBMS_CONTROLLERF_BYTES];
} krbms_controllerf;

/** The methods, as `krbms list` names them. */
typedef enum krbms_method {
  KRBMS_METHOD_CCCV = 0,        /**< "cccv": CC, then proportional taper on the measured voltage */
  KRBMS_METHOD_MPC = 1,         /**< "mpc": one-step MPC on the believed ECM, rate-limited */
  KRBMS_METHOD_KONLY = 2,       /**< "konly": inversion of the believed ECM (K step) */
  KRBMS_METHOD_KR = 3,          /**< "kr": K-R, 16-unit reservoir (KR_full) */
  KRBMS_METHOD_KR_LINEAR = 4,   /**< "kr_linear": ridge on the 8 raw features */
  KRBMS_METHOD_KR_NO_CROSS = 5, /**< "kr_no_cross": without eK*SOC and T*eK */
  KRBMS_METHOD_KR_NO_SOH = 6,   /**< "kr_no_soh": without the SOH feature */
  KRBMS_METHOD_KR_GATED = 7,    /**< "kr_gated": K-R with the gate on |eK|_RMS and SOH */
  KRBMS_METHOD_KR_FROZEN = 8,   /**< "kr_frozen": KR_full with fixed read-out weights kr_frozen_w2 */
  KRBMS_METHOD_KOF = 9,         /**< "kof": offset-free K step, eK as an extra resistance */
  KRBMS_METHOD_KDO = 10,        /**< "kdo": K step with a disturbance observer (recommended before K-AD) */
  KRBMS_METHOD_KAD = 11,        /**< "kad" (alias "recommended"): K step with an augmented disturbance model (issue 27) */
  KRBMS_METHOD_COUNT = 12
} krbms_method;

/** Result codes. krbms_status_string() gives a one-line description. */
typedef enum krbms_status {
  KRBMS_OK = 0,
  KRBMS_ERR_NULL = 1,            /**< a pointer argument is NULL */
  KRBMS_ERR_ALIGNMENT = 2,       /**< the controller object is not 16-byte aligned (every function taking one checks), or init's params not aligned for their type */
  KRBMS_ERR_METHOD = 3,          /**< unknown method */
  KRBMS_ERR_OCV = 4,             /**< OCV table: 2..64 points, finite, SOC strictly increasing */
  KRBMS_ERR_MODEL = 5,           /**< a believed R, C or Q is not finite and > 0 */
  KRBMS_ERR_CONTEXT = 6,         /**< V_target, I_max or dt not finite and > 0, or SOH outside (0, 1.2] */
  KRBMS_ERR_PARAMETER = 7,       /**< a method option is out of range */
  KRBMS_ERR_NOT_INITIALIZED = 8  /**< the controller was not set up by a successful init */
} krbms_status;

/** Status bits of krbms_output.flags (the same bits as the C++ StepFlag). */
#define KRBMS_FLAG_BAD_INPUT (1u << 0)     /**< a measurement was not finite: 0 A, no learning */
#define KRBMS_FLAG_IK_SAT_HIGH (1u << 1)   /**< the K step asked for more than I_max */
#define KRBMS_FLAG_IK_SAT_LOW (1u << 2)    /**< the K step asked for less than 0 A */
#define KRBMS_FLAG_R_CLAMPED (1u << 3)     /**< |R| hit R_max */
#define KRBMS_FLAG_REFIT (1u << 4)         /**< ridge refit this step */
#define KRBMS_FLAG_REFIT_FAILED (1u << 5)  /**< the refit failed; previous weights kept */
#define KRBMS_FLAG_CV (1u << 6)            /**< CC-CV in constant-voltage mode */
#define KRBMS_FLAG_RATE_LIMITED (1u << 7)  /**< MPC rate limit active */

/* The configuration fields of the core's methods: each method's config
 * header lists its fields once (name, member, default, unit, range, doc);
 * the C++ structs, their schema and these C fields come from that list.
 * KRBMS_CORE_CONFIGS names the configs in krbms_params, in order. */
#define KRBMS_CONFIG_FIELDS_ONLY 1
#include "krbms/control/cccv_config.h"
#include "krbms/control/kad_config.h"
#include "krbms/control/kdo_config.h"
#include "krbms/control/kof_config.h"
#include "krbms/control/kr_config.h"
#include "krbms/control/mpc_config.h"
#undef KRBMS_CONFIG_FIELDS_ONLY
#define KRBMS_CORE_CONFIGS(X) \
  X(cccv, KRBMS_CCCV_FIELDS) X(mpc, KRBMS_MPC_FIELDS) X(kr, KRBMS_KR_FIELDS) X(kof, KRBMS_KOF_FIELDS) X(kdo, KRBMS_KDO_FIELDS) \
      X(kad, KRBMS_KAD_FIELDS)
#define KRBMS_C_REAL_DOUBLE(name, member, def, unit, range, doc) double name;
#define KRBMS_C_REAL_FLOAT(name, member, def, unit, range, doc) float name;
#define KRBMS_C_INT(name, member, cxx_type, c_type, def, unit, range, doc) c_type name;
#define KRBMS_C_FLAG(name, member, def, doc) int name;
#define KRBMS_C_NONE(name, member, def, doc)
#define KRBMS_C_FIELDS_DOUBLE(config, FIELDS) FIELDS(KRBMS_C_REAL_DOUBLE, KRBMS_C_INT, KRBMS_C_FLAG, KRBMS_C_NONE)
#define KRBMS_C_FIELDS_FLOAT(config, FIELDS) FIELDS(KRBMS_C_REAL_FLOAT, KRBMS_C_INT, KRBMS_C_FLAG, KRBMS_C_NONE)

/**
 * Everything a controller is configured with. Fill it with
 * krbms_params_default(), which sets every option to the library's default
 * and the believed model and I_max to 0 (invalid: they must be given).
 */
typedef struct krbms_params {
  krbms_method method;
  /* The controller's believed (possibly wrong) 2-RC equivalent circuit. */
  double r0_ohm;   /**< ohmic resistance R_int,m */
  double r1_ohm;
  double c1_farad;
  double r2_ohm;
  double c2_farad;
  double q_ah;     /**< capacity */
  int ocv_points;  /**< 2..KRBMS_OCV_MAX_POINTS */
  double ocv_soc[KRBMS_OCV_MAX_POINTS];   /**< strictly increasing */
  double ocv_volt[KRBMS_OCV_MAX_POINTS];
  /* The charge. */
  double v_target_volt;  /**< default 4.20 V */
  double i_max_amp;      /**< charger limit = CC target */
  double dt_s;           /**< control period, default 1 s */
  double soh_est;        /**< the BMS's SOH estimate, (0, 1.2], default 1 */
  /* The methods' options, one field per line of each config's list
     (include/krbms/control/<name>_config.h: name, default, unit, range and
     doc of every field), in that order: cccv_gain_a_per_v; mpc_gain,
     mpc_rate_limit_a_per_s; kr_lambda, kr_r_max_a, kr_feature_mask
     (uint32_t), kr_reservoir_seed (uint64_t), kr_ek_scale_v,
     kr_temp_center_c, kr_temp_scale_k, kr_dtdt_scale_k_per_s,
     kr_saturate_ik_first (int), kr_window (int), kr_refit_every (int),
     gate_theta_v, gate_tau_v, gate_soh_th, gate_tau_soh, gate_window (int);
     kof_ema_gain, kof_min_current_frac, kof_margin_v,
     kof_r_extra_max_factor, kof_soc_gain; kdo_margin_v,
     kdo_min_current_frac, kdo_r_extra_max_factor, kdo_r_gain, kdo_soc_gain,
     kdo_d_gain, kdo_d_max_v, kdo_trend (int), kdo_max_rate_factor,
     kdo_sigma_v_volt, kdo_sigma_soc. The others are double. Each range is
     checked by krbms_init (docs/firmware.md lists them). */
  KRBMS_CORE_CONFIGS(KRBMS_C_FIELDS_DOUBLE)
  /* kr_frozen: the read-out weights fitted offline */
  double kr_frozen_w2[KRBMS_MAX_WEIGHTS];
} krbms_params;

/** One control period's readings. Charge current positive. */
typedef struct krbms_measurement {
  double time_s;
  double v_volt;  /**< terminal voltage */
  double i_amp;   /**< current */
  double temp_c;  /**< cell temperature */
  double soc;     /**< the BMS's SOC estimate */
} krbms_measurement;

/** What one step returns. */
typedef struct krbms_output {
  double current_a;  /**< the current to apply, finite and in [0, I_max] */
  double i_k_a;      /**< K-step current (after saturation) */
  double r_a;        /**< learned correction R (0 for methods without one) */
  double ek_v;       /**< causal one-step residual eK (0 when not computed) */
  double soc_obs;    /**< the controller's SOC */
  uint32_t flags;    /**< KRBMS_FLAG_* */
} krbms_output;

/** Read-only view of a controller (krbms_get_diagnostics). */
typedef struct krbms_diagnostics {
  krbms_method method;
  uint32_t steps;
  uint32_t refits;
  uint32_t refit_failures;
  uint32_t bad_inputs;
  double last_ek_v;       /**< eK of the last step */
  double last_r_a;        /**< R of the last step */
  double last_current_a;
  uint32_t last_flags;
  double gate;            /**< kr_gated: the gate's last value; 1 otherwise */
  int n_weights;          /**< 16 (reservoir), 8 (linear) or 0 */
  double weights[KRBMS_MAX_WEIGHTS];  /**< the current read-out weights w2 */
  double kof_r_extra_ohm; /**< kof, kdo, kad: the identified extra series resistance; 0 otherwise */
  double kdo_offset_v;    /**< kdo, kad: the identified voltage offset; 0 otherwise */
  uint32_t state_bytes;   /**< sizeof of this method's controller state */
} krbms_diagnostics;

/* ---- single precision: the same structures with float values ---- */

typedef struct krbms_paramsf {
  krbms_method method;
  float r0_ohm, r1_ohm, c1_farad, r2_ohm, c2_farad, q_ah;
  int ocv_points;
  float ocv_soc[KRBMS_OCV_MAX_POINTS];
  float ocv_volt[KRBMS_OCV_MAX_POINTS];
  float v_target_volt, i_max_amp, dt_s, soh_est;
  KRBMS_CORE_CONFIGS(KRBMS_C_FIELDS_FLOAT)
  float kr_frozen_w2[KRBMS_MAX_WEIGHTS];
} krbms_paramsf;

typedef struct krbms_measurementf {
  float time_s, v_volt, i_amp, temp_c, soc;
} krbms_measurementf;

typedef struct krbms_outputf {
  float current_a, i_k_a, r_a, ek_v, soc_obs;
  uint32_t flags;
} krbms_outputf;

typedef struct krbms_diagnosticsf {
  krbms_method method;
  uint32_t steps, refits, refit_failures, bad_inputs;
  float last_ek_v, last_r_a, last_current_a;
  uint32_t last_flags;
  float gate;
  int n_weights;
  float weights[KRBMS_MAX_WEIGHTS];
  float kof_r_extra_ohm;
  float kdo_offset_v;
  uint32_t state_bytes;
} krbms_diagnosticsf;

/* ---- functions ---- */

/** Every option to its default; model, OCV and I_max to 0 (must be set). NULL: no-op. */
void krbms_params_default(krbms_params* p, krbms_method method);
void krbms_params_defaultf(krbms_paramsf* p, krbms_method method);

/**
 * Validates `p` and sets up `c` for a new charge. On any error the controller
 * is left unusable (krbms_step answers KRBMS_ERR_NOT_INITIALIZED and 0 A).
 */
krbms_status krbms_init(krbms_controller* c, const krbms_params* p);
krbms_status krbms_initf(krbms_controllerf* c, const krbms_paramsf* p);

/**
 * One control period: measurements in, current out. Never allocates, blocks
 * or prints. `out` is always written when non-NULL: on an error status its
 * current is 0 A. Non-finite readings give 0 A and KRBMS_FLAG_BAD_INPUT.
 */
krbms_status krbms_step(krbms_controller* c, const krbms_measurement* m, krbms_output* out);
krbms_status krbms_stepf(krbms_controllerf* c, const krbms_measurementf* m, krbms_outputf* out);

/** Back to the state before the first step of a charge (same parameters). */
krbms_status krbms_reset(krbms_controller* c);
krbms_status krbms_resetf(krbms_controllerf* c);

krbms_status krbms_get_diagnostics(const krbms_controller* c, krbms_diagnostics* d);
krbms_status krbms_get_diagnosticsf(const krbms_controllerf* c, krbms_diagnosticsf* d);

/** Static strings; never NULL ("unknown ..." for out-of-range values). */
const char* krbms_status_string(krbms_status s);
const char* krbms_method_name(krbms_method m);
/** `name` as `krbms list` prints it ("kr", "kr_linear", ...; "recommended" gives kad). */
krbms_status krbms_method_from_name(const char* name, krbms_method* m);

/** sizeof of a method's C++ controller state (0 for an unknown method). */
size_t krbms_state_bytes(krbms_method m);
size_t krbms_state_bytesf(krbms_method m);

#ifdef __cplusplus
}
#endif

#endif /* KRBMS_CORE_H */
