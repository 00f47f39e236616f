// The experiments' <name>.json files and claims.json, serialized from the
// typed results (study/experiments.hpp, study/claims.hpp). Non-finite
// numbers are written as null.
#pragma once
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "krbms/study/claims.hpp"
#include "krbms/study/experiments.hpp"

namespace krbms {

/// The "results" object of an experiment's <name>.json.
nlohmann::json results_json(const CrosscellResult& r);
nlohmann::json results_json(const SweepResult& r);
nlohmann::json results_json(const AblationResult& r);
nlohmann::json results_json(const ResidualResult& r);
nlohmann::json results_json(const RobustnessResult& r);
nlohmann::json results_json(const GatingResult& r);

/// The text of <name>.json: {"version", "experiment", "title", "results"}.
std::string experiment_json_text(const ExperimentResult& r, const std::string& format_version);

/// claims.json: one object per claim with the rows behind its verdict
/// ("data": null for a claim whose experiment did not run).
nlohmann::json claims_json(const std::vector<Claim>& claims);
std::string claims_json_text(const std::vector<Claim>& claims);

}  // namespace krbms
