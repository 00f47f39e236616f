// Beyond the paper: the oracle bound, K-OF and the EKF baseline against MPC
// and K-R, clean, under 4x sensor noise and a +30 % R_int drift
// (docs/near-oracle.md).
#pragma once
#include <string>
#include <vector>

#include "krbms/study/experiment.hpp"

namespace krbms {

/// One number per near-oracle method.
struct NearOracleValues {
  double oracle = 0, mpc = 0, kr = 0, ekf = 0, kof = 0;
};

struct NearOracleRow {
  std::string cell, scenario;
  NearOracleValues p95_ov_mV;     ///< p95 over trials of the overshoot (nearest rank)
  NearOracleValues mean_t80_s;    ///< mean t80 over trials
  double t80_ratio_kof_oracle = 0, t80_ratio_ekf_oracle = 0;
  /// Paired differences, method a − method b (NaN when the test is absent).
  double kof_vs_kr_ov_diff_mV = 0, kof_vs_kr_ov_p = 0;
  double kof_vs_mpc_ov_diff_mV = 0, kof_vs_mpc_ov_p = 0;
  double kof_vs_mpc_t80_diff_s = 0, kof_vs_mpc_t80_p = 0;
  double kof_vs_ekf_ov_diff_mV = 0, kof_vs_ekf_ov_p = 0;
  /// The near-oracle goal: p95 OV <= 5 mV, t80 within 3 % of the oracle's,
  /// and not worse than K-R or MPC on either metric.
  bool goal_met = false, goal_met_ekf = false;
};

struct NearOracleResult : ExperimentOutput {
  std::vector<NearOracleRow> rows;  ///< per (cell, scenario variant), in grid order
};

NearOracleResult run_nearoracle(const ExperimentSettings& s);

}  // namespace krbms
