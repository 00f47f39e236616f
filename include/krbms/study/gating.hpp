// Gating (spec 5.6): K-R with the gate that closes the correction for a
// small residual or a fresh cell, with the paper's values (theta = 10 mV,
// SOH_th = 0.95) and with the gate tuned on held-out seeds and cells.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "krbms/study/experiment.hpp"

namespace krbms {

/// One gate setting tried by the tuning, and how it did on the held-out charges.
struct GateCandidate {
  double theta_v = 0, tau_v = 0, soh_th = 0;
  double s1_t80_s = 0;      ///< mean S1 t80 over the tuning cells' held-out trials
  double s3_s5_ov_mV = 0;   ///< mean OV over S3 and S5
  bool feasible = false;    ///< S1 t80 within 1 % of K-only's
};

struct GateTuning {
  std::uint64_t heldout_base_seed = 0;
  std::uint64_t heldout_trials = 0;
  std::vector<std::string> tuning_cells;
  double konly_s1_t80_s = 0;     ///< K-only's S1 t80 on the same charges
  GateCandidate chosen;
  std::vector<GateCandidate> candidates;
};

/// One gated method (the paper's gate or the tuned one) in a (cell, scenario).
struct GateArm {
  double ov_mV = 0, t80_s = 0;                       ///< means over trials
  double vs_konly_ov_diff_mV = 0, vs_konly_ov_p = 0;  ///< gated − K-only, paired
  double vs_konly_t80_diff_s = 0, vs_konly_t80_p = 0;
};

struct GatingRow {
  std::string cell, scenario;
  double ov_konly_mV = 0, ov_kr_mV = 0, t80_konly_s = 0, t80_kr_s = 0;
  GateArm gated;   ///< the paper's gate
  GateArm tuned;   ///< the tuned gate
};

struct GatingResult : ExperimentOutput {
  GateTuning gate_tuning;
  std::vector<GatingRow> rows;  ///< per (cell, scenario), in grid order
};

GatingResult run_gating(const ExperimentSettings& s);

}  // namespace krbms
