// The claims of the paper (spec §9), each decided by one rule over the typed
// results: the main grid's paired tests (C1-C3) and the experiments (C4-C10t).
// Pure: no I/O. report/reproduce_report formats them (claims.md, report.md),
// io/experiment_json writes claims.json.
#pragma once
#include <optional>
#include <string>
#include <vector>

#include "krbms/study/experiments.hpp"

namespace krbms {

/// One case a claim's rule was applied to, with the numbers it read.
struct EvidenceRow {
  std::string table;            ///< the file the numbers are in, relative to the output folder
  std::string cell, scenario;
  bool supports = false;        ///< the case meets the rule
  std::string line;             ///< "cell scenario: numbers", as in the evidence text
  /// The paired test of the main grid the row is (C1, C2; empty otherwise).
  std::string method_a, method_b, metric;
  /// The numbers behind the case (each claim sets its own).
  std::optional<double> mean_diff, p;                 ///< C1, C2: method_a − method_b on `metric`; C8-C10: p
  std::optional<double> t80_diff_s, t80_p;            ///< C3, C5, C10 (S1)
  std::optional<double> ov_diff_mV, ov_p;             ///< C3, C5, C8-C10
  std::optional<double> lag1, lag60, band;            ///< C4: residual ACF and white-noise band
  std::optional<double> ov_online_mV, ov_frozen_mV;   ///< C6
};

/// One verdict: "supported", "not supported", "mixed" or "not tested".
struct Claim {
  std::string id, claim, verdict, evidence;
  std::vector<EvidenceRow> rows;  ///< the cases behind the verdict
  bool ran = true;                ///< false: the experiment behind it was not run (no rows at all)
};

/// "supported" when every case meets the rule, "not supported" when none,
/// "mixed" otherwise, "not tested" without cases.
std::string verdict_of(int yes, int total);

/// The main grid's K-R vs K-only paired tests, for C1-C3.
struct MainGridTests {
  std::vector<std::string> cells;  ///< the grid's cells in order
  std::vector<TestRow> tests;      ///< paired_tests of the main grid
};
MainGridTests main_grid_tests(const GridConfig& grid, const std::vector<RunRecord>& runs);

Claim claim_c1(const MainGridTests& g);   ///< K-R lowers OV vs K-only in S3, S5 (p < 1e-3)
Claim claim_c2(const MainGridTests& g);   ///< ... with a longer t80
Claim claim_c3(const MainGridTests& g);   ///< K-R over-corrects in S1
Claim claim_c4(const ResidualResult* r);  ///< eK strongly autocorrelated
Claim claim_c5(const AblationResult* a);  ///< KR_linear matches KR_full
Claim claim_c6(const CrosscellResult* x); ///< frozen weights lose little
Claim claim_c7(const MismatchResult* m);  ///< benefit grows with the mismatch
Claim claim_c8(const NoiseResult* n);     ///< benefit survives 4x noise
Claim claim_c9(const DriftResult* d);     ///< benefit survives +30 % drift
Claim claim_c10(const GatingResult* g);   ///< the paper's gate
Claim claim_c10t(const GatingResult& g);  ///< the tuned gate

/// Every claim in order C1..C10, C10t (C10t only when gating ran); a
/// missing experiment gives its claim "not tested".
std::vector<Claim> evaluate_claims(const GridConfig& grid, const std::vector<RunRecord>& grid_runs,
                                   const std::vector<ExperimentResult>& experiments);

}  // namespace krbms
