// Beyond the paper (issue 17): fourteen mismatches a real BMS meets at the paper's operating point -- a wrong OCV
// table (shifted, tilted), a wrong capacity, a biased SOC estimate, a biased
// temperature sensor, 4x sensor noise (its level known to the BMS), a +30 %
// R_int drift, a real cell (RW26) believed to be a literature cell, and all of
// them at once -- on the paper's S1, S3, S5, for K-only, K-R, KR_linear, the tuned MPC,
// K-OF, the EKF, K-DO, K-AD (recommended) and the oracle (docs/near-oracle.md).
#pragma once
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "krbms/study/experiment.hpp"
#include "krbms/study/stats.hpp"

namespace krbms {

/// One mismatch class: an id (the suffix of its scenario ids), what it
/// changes, and the change itself.
struct MismatchClass {
  std::string id;           ///< e.g. "ocv-20mV"
  std::string description;  ///< e.g. "believed OCV 20 mV below the true one"
  std::function<void(Scenario&)> mutate;
  bool real_cell = false;   ///< the plant is RW26 (the part "rw26"), not the settings' cells
  /// When set, the plant of each of the settings' cells is this function of it
  /// (the part named after the class id); the belief follows the plant as in
  /// every class (the scenario's mismatch below its resistances).
  std::function<CellParams(const CellParams&)> plant_cell = nullptr;
  /// What the goal allows above kGoalP95OvMv in this class (issue 27 item 3):
  /// a voltage sensor reading b low lets every controller that regulates on
  /// it take the true voltage |b| above 4.20 V, so the attainable goal is
  /// p95 OV <= 5 mV + |b| there. 0 elsewhere.
  double ov_allowance_mv = 0.0;
};

/// The resistances real RW cells show at 25 degC (docs/nasa.md; issue 27:
/// R0 ~ 0.1 Ohm, R0 + R1 + R2 ~ 0.25-0.3 Ohm): R0 0.095, R1 0.12, R2 0.06 Ohm,
/// with `cell`'s own RC time constants (C1, C2 rescaled) and everything else kept.
CellParams with_rw_level_resistances(const CellParams& cell);

/// The classes in table order: clean first, the combined worst case and the
/// real cell last.
const std::vector<MismatchClass>& mismatch_classes();

/// The methods of the experiment, in table order; kad is `recommended` (kRecommendedMethod).
const std::vector<std::string>& robustness_methods();

/// The goal of issue 17: p95 OV <= 5 mV on the true voltage and mean t80 <=
/// 1.03 x the oracle's.
inline constexpr double kGoalP95OvMv = 5.0;
inline constexpr double kGoalT80Ratio = 1.03;

/// One (cell, scenario, mismatch class, method).
struct RobustnessRow {
  std::string cell, scenario, mismatch, method;
  std::size_t trials = 0;
  double mean_ov_mV = 0, p95_ov_mV = 0, t80_s = 0, t80_over_oracle = 0;
  double t80_over_causal_oracle = 0;  ///< the goal's t80 reference (A47; = t80_over_oracle without a voltage sensor bias)
  bool goal_met = false;
  /// This method − the recommended one (kad), paired on trials (NaN for it itself).
  double ov_diff_vs_recommended_mV = 0, ov_p_vs_recommended = 1, t80_diff_vs_recommended_s = 0, t80_p_vs_recommended = 1;
};

/// One (mismatch class, method) over every cell, scenario and trial of the class.
struct RobustnessClassRow {
  std::string mismatch, method;
  std::size_t rows = 0, rows_goal_met = 0;
  /// Charges that ended (at the 4 h cap, or by the current taper of the stop
  /// rule) above V_target with the voltage still rising: the controller ran
  /// away, and their OV is a lower bound.
  std::size_t runaway_charges = 0;
  double mean_ov_mV = 0;
  double p95_ov_mV = 0;        ///< p95 over every charge of the class
  double worst_p95_ov_mV = 0;  ///< the largest per-row p95
  double mean_t80_over_oracle = 0, worst_t80_over_oracle = 0;
  PairedTest ov_vs_recommended, t80_vs_recommended;  ///< paired over every (cell, scenario, trial); a = this method
};

/// The paper's argument, per class: residual learning (the better of K-R and
/// KR_linear) against re-identification (the EKF), and the recommended controller.
struct RobustnessVerdict {
  std::string mismatch;
  std::string learner;  ///< "kr" or "kr_linear": the one with the lower mean OV
  std::string winner;   ///< "residual learning", "re-identification", "neither (tie)"
  bool learner_meets_goal = false, ekf_meets_goal = false, recommended_meets_goal = false;
  std::string text;     ///< one sentence, computed from the rows
};

struct RobustnessResult : ExperimentOutput {
  std::vector<RobustnessRow> rows;             ///< per (cell, scenario, class, method), in grid order
  std::vector<RobustnessClassRow> classes;     ///< per (class, method)
  std::vector<RobustnessVerdict> verdicts;     ///< per class
  std::uint64_t trials = 0;                    ///< per row
  bool reduced = false;                        ///< fewer trials than the settings' (krbms reproduce)
};

/// `trials` 0: the settings' trials.
RobustnessResult run_robustness(const ExperimentSettings& s, std::uint64_t trials = 0);

}  // namespace krbms
