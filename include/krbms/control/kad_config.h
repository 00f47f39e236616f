/* K-AD's configuration (docs/near-oracle.md "K-AD"; the controller:
 * control/kad.hpp). One line per field, in schema order: the C++ struct, its
 * defaults and its schema description below, and the C API's krbms_params
 * fields, all come from this list (control/config_schema.hpp). */
#ifndef KRBMS_KAD_FIELDS

/* The defaults were chosen on the conditions of issue 27 at base seed 0,
 * 10 trials (docs/near-oracle.md "K-AD": the search and what it gave):
 * horizon 5 s, random-walk variance 3e-9 Ohm^2/s on each resistance. The
 * voltage sigma is the BMS's configured sensor noise (spec 3: 2 mV), scaled
 * like K-DO's by the scenario's noise_known (A41). The two extra RC modes at
 * 3 and 10 x the believed fast pair's time constant and uncertainty_k 2 (A48)
 * were chosen on the 20-trial robustness run at base seed 0 (2/6, 4/15 and
 * k 0.5, 1 met the goal in every row too) and at a 10 s control period
 * (k 1 missed one row there), and confirmed on seed 7. */
#define KRBMS_KAD_FIELDS(REAL, INT, FLAG, HOST_FLAG)                                                                  \
  REAL(kad_margin_v, margin_v, 0.002, "V", (closed(0.0, kInf)), "K-AD: aim this far below V_target")                  \
  REAL(kad_horizon_s, horizon_s, 5.0, "s", (closed(0.0, 3600.0)),                                                     \
       "K-AD: the voltage predicted at constant current this far ahead (at least one control period) stays at the aim") \
  REAL(kad_q_ohm2_per_s, q_ohm2_per_s, 3e-9, "Ohm^2/s", (positive()),                                                \
       "K-AD: random-walk variance of each identified resistance (how fast it may drift)")                             \
  REAL(kad_q_offset_v2_per_s, q_offset_v2_per_s, 1e-10, "V^2/s", (positive()),                                        \
       "K-AD: random-walk variance of the identified voltage offset")                                                  \
  REAL(kad_prior_ohm, prior_ohm, 1.0, "Ohm", (positive()), "K-AD: prior standard deviation of each resistance error") \
  REAL(kad_prior_offset_v, prior_offset_v, 0.01, "V", (positive()), "K-AD: prior standard deviation of the offset")   \
  REAL(kad_soft_start_frac, soft_start_frac, 0.3, "", (lo_open(0.0, 1.0)),                                            \
       "K-AD: the first step's current as a fraction of I_max (before anything is identified)")                       \
  REAL(kad_r_floor_frac, r_floor_frac, 0.5, "", (lo_open(0.0, 1.0)),                                                  \
       "K-AD: the voltage per ampere it predicts is at least this x R_int,m")                                          \
  REAL(kad_soc_gain, soc_gain, 0.05, "", (lo_open(0.0, 1.0)), "K-AD: SOC filter gain (as K-DO's)")                    \
  REAL(kad_uncertainty_k, uncertainty_k, 2.0, "", (closed(0.0, 10.0)),                                                \
       "K-AD: lower the aim by this many sd of the predicted voltage (0: off)")                                        \
  REAL(kad_tau_extra1_mult, tau_extra1_mult, 3.0, "", (closed(0.0, 1000.0)),                                          \
       "K-AD: an extra RC mode of the disturbance model at this x the believed fast pair's time constant (0: none)")   \
  REAL(kad_tau_extra2_mult, tau_extra2_mult, 10.0, "", (closed(0.0, 1000.0)),                                         \
       "K-AD: a second extra RC mode at this x the believed fast pair's time constant (0: none)")                      \
  REAL(kad_sigma_v_volt, sigma_v_volt, paper::kSigmaV_v, "V", (positive()),                                           \
       "K-AD: the voltage noise sigma the BMS is configured with (x noise_scale when the scenario's noise_known)")

#endif /* KRBMS_KAD_FIELDS */

/* The C++ part; krbms_core.h reads the list alone (KRBMS_CONFIG_FIELDS_ONLY). */
#if defined(__cplusplus) && !defined(KRBMS_CONFIG_FIELDS_ONLY) && !defined(KRBMS_CONTROL_KAD_CONFIG_HPP)
#define KRBMS_CONTROL_KAD_CONFIG_HPP
#include "krbms/base/constants.hpp"
#include "krbms/control/config_schema.hpp"

namespace krbms {

KRBMS_DEFINE_CONFIG(KadConfig, KRBMS_KAD_FIELDS, describe_kad)

}  // namespace krbms
#endif /* C++ */
