// faults.json of the sensor-fault campaign (study/fault_campaign.hpp):
// config, goals, summary, fuzz and one run per line.
#pragma once
#include <functional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "krbms/study/fault_campaign.hpp"

namespace krbms {

nlohmann::json fault_run_json(const FaultRunRecord& r);
/// Every fault of the record's plan, in order (`krbms fault-run`; a campaign
/// run has one, which fault_run_json's fault_* keys give): kind, channel,
/// onset_s, duration_s (null: to the end), magnitude, rate_per_s, ramp_s, the
/// steps it was active and whether it fired (active at least one step).
nlohmann::json fault_plan_json(const FaultRunRecord& r);
/// The whole faults.json text.
std::string faults_json_text(const FaultsResult& r, const std::vector<FaultSummaryRow>& summary,
                             const std::vector<SafetyGoal>& goals);
/// The same text handed to `emit` piece by piece, a run at a time (a file
/// writer: no copy of the whole text is held; issue 25 item 7).
void write_faults_json(const FaultsResult& r, const std::vector<FaultSummaryRow>& summary,
                       const std::vector<SafetyGoal>& goals, const std::function<void(const std::string&)>& emit);

}  // namespace krbms
