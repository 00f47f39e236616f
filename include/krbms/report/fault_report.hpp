// Reporters of the sensor-fault campaign (study/fault_campaign.hpp):
// faults.json, runs.csv, summary.csv, fuzz.csv and table.md.
#pragma once
#include <string>
#include <vector>

#include "krbms/io/fault_json.hpp"
#include "krbms/study/fault_campaign.hpp"

namespace krbms {

/// DIR/faults.json (config, runs, fuzz, summary, goals), runs.csv, summary.csv,
/// fuzz.csv, table.md, each written atomically.
void write_faults(const std::string& dir, const FaultsResult& r);
/// The tables of table.md (without the title line).
std::string faults_table_md(const FaultsResult& r, const std::vector<FaultSummaryRow>& summary,
                            const std::vector<SafetyGoal>& goals);

}  // namespace krbms
