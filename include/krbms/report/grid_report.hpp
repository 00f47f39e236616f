// Reporters for a Monte-Carlo grid: runs.csv, summary.csv, tests.csv,
// grid.json, table.md. They only format records; writing is atomic.
#pragma once
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "krbms/io/grid_json.hpp"
#include "krbms/sim/text.hpp"
#include "krbms/study/grid.hpp"

namespace krbms {

std::string summary_csv(const std::vector<SummaryRow>& rows);
std::string tests_csv(const std::vector<TestRow>& rows);
/// Per scenario: methods as rows, cells as column groups of t80, OV, RMSE
/// (mean +- std); then K-R vs K-only and K-R vs MPC tests.
std::string grid_table_md(const GridConfig& cfg, const std::vector<SummaryRow>& summary,
                          const std::vector<TestRow>& tests, const MpcTuning& tuning);

/// Writes the five files into `dir` (created if missing), each atomically.
/// `config` is the JSON written as grid.json's "config".
void write_grid_outputs(const std::string& dir, const nlohmann::json& config, const GridConfig& cfg,
                        const std::vector<RunRecord>& runs, const MpcTuning& tuning);

/// Reads the shard folders' grid.json files, checks that they are shards of
/// one grid (same configuration but for the shard, disjoint, complete), and
/// writes the files a single run would have written into `out_dir`.
void merge_grids(const std::vector<std::string>& shard_dirs, const std::string& out_dir);

}  // namespace krbms
