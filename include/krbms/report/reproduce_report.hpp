// The report of krbms reproduce (report.md): the headline table, the claims
// table (claims.md section), and the whole document from the typed results.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "krbms/study/paper_results.hpp"

#include "krbms/study/claims.hpp"
#include "krbms/study/experiments.hpp"
#include "krbms/study/fault_campaign.hpp"

namespace krbms {

/// The headline table of the report and README: per scenario, every method's
/// mean and p95 OV and t80 relative to the oracle, with paired tests against
/// K-R and MPC pooled over cells (needs "oracle", "kr" and "mpc" in `runs`).
std::string headline_md(const std::vector<RunRecord>& runs);

/// The claims table with each verdict and its evidence, then the claims the
/// twin does not bear out.
std::string claims_md(const std::vector<Claim>& claims);

/// What report.md is made of.
struct ReportInputs {
  std::uint64_t trials = 0;
  bool quick = false;
  std::uint64_t base_seed = 0;
  MpcTuning tuning;
  double seconds = 0;                              ///< wall time so far
  const std::vector<RunRecord>* grid_runs = nullptr;
  std::string grid_table_md;                       ///< grid/table.md as written
  std::string real_cell_table_md;                  ///< realcell/table.md (RW26), empty: not run
  const std::vector<RunRecord>* real_cell_runs = nullptr;  ///< its runs (issue 31: the finding about the paper's twin)
  double real_cell_r0_ohm = 0.0;                   ///< RW26's R0 at t_ref, fresh
  std::vector<double> grid_cell_r0_ohm;            ///< the main grid's cells' R0 at t_ref, fresh
  const std::vector<Claim>* claims = nullptr;
  const std::vector<ExperimentResult>* experiments = nullptr;  ///< in run order
  const FaultsResult* faults = nullptr;            ///< nullptr: the campaign did not run
  std::vector<std::string> figures;                ///< drawn figures, "figures/<stem>.png"
  std::string scenario_set;                        ///< the built-in scenarios' set (A11)
  std::string cell_set;                            ///< the built-in cells' set (A40)
  std::string other_cell_set;                      ///< the set of other_claims
  std::uint64_t other_trials = 0;                  ///< its trials per (cell, scenario, method)
  const std::vector<Claim>* other_claims = nullptr;  ///< the same claims on the other cell set, or nullptr
  std::vector<PaperComparison> paper;              ///< Table 3 beside the main grid
};
std::string report_md(const ReportInputs& in);

}  // namespace krbms
