// Which reading of the paper's unstated stop rule and metric window
// reproduces its model-only rows (issue 15 item 2; docs/assumptions.md A11):
// every candidate runs CC-CV and K-only on the same cells and seeds, and is
// set beside the paper's Table 3.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "krbms/sim/scenario.hpp"
#include "krbms/study/grid.hpp"

namespace krbms {

struct ProtocolCandidate {
  std::string name;         ///< e.g. "soc"
  std::string description;  ///< one line
  StopRule stop = StopRule::kSoc;
  double stop_current_c_rate = 0.05;
  double horizon_s = 14400.0;  ///< 0: the fixed-window set's per-scenario windows
};

/// The candidates in the order the report lists them; the first is the one chosen.
const std::vector<ProtocolCandidate>& protocol_candidates();

/// Twin mean over cells and trials (and the spread over cells) of one
/// (candidate, scenario, method), beside the paper's mean over cells.
struct ProtocolStudyRow {
  std::string candidate, scenario, method;
  double t80_s = 0, ov_mv = 0, ov_max_mv = 0, rmse_mv = 0, rmse_min_mv = 0, rmse_max_mv = 0;
  double paper_t80_s = 0, paper_ov_mv = 0, paper_rmse_mv = 0;
  std::uint32_t ended_rising = 0;  ///< charges that ended above 4.20 V with their voltage still rising
};

struct ProtocolStudy {
  std::vector<ProtocolStudyRow> rows;
  /// Per candidate: RMS over the model-only rows of (twin - paper) / paper
  /// for the RMSE, and CC-CV's largest mean OV (the paper: 0.0 everywhere).
  struct Score {
    std::string candidate;
    double rmse_rel_rms = 0, cccv_ov_max_mv = 0;
    std::uint32_t ended_rising = 0;
  };
  std::vector<Score> scores;
};

ProtocolStudy run_protocol_study(const std::vector<CellParams>& cells, std::uint64_t trials, std::uint64_t base_seed,
                                 unsigned threads, const Progress& progress = {});

}  // namespace krbms
