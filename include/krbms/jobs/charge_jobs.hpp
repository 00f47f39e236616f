// One charge (krbms simulate, krbms.simulate()) and one cell charged side by
// side with several methods on the same sensor noise (krbms compare).
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "krbms/sim/simulate.hpp"

namespace krbms {

/// The simulate job's request is the charge itself (sim/simulate SimRequest):
/// cell, scenario, method, seed or (base seed, trial), parameters, scalar
/// type, trace, or a caller's controller (Python). Errors as simulate().
SimResult run_simulate_job(const SimRequest& request);

struct CompareRequest {
  CellParams cell;
  Scenario scenario;
  std::vector<std::string> methods;  ///< in table order
  std::uint64_t base_seed = 0;       ///< trial 0 of this schedule: the same noise for every method
  MethodParams<double> params{};     ///< as given: compare does not tune the MPC
};

struct CompareResult {
  std::vector<RunRecord> runs;       ///< one per method, in request order
};

/// Checks every method name first (UsageError), then runs the charges.
CompareResult run_compare_job(const CompareRequest& request);

}  // namespace krbms
