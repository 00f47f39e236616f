#include "krbms/jobs/charge_jobs.hpp"

#include "krbms/jobs/parse.hpp"

namespace krbms {

SimResult run_simulate_job(const SimRequest& request) { return simulate(request); }

CompareResult run_compare_job(const CompareRequest& request) {
  checked_methods(request.methods);
  CompareResult r;
  for (const auto& m : request.methods) {
    SimRequest req;
    req.cell = request.cell;
    req.scenario = request.scenario;
    req.method = m;
    req.base_seed = request.base_seed;
    req.params = request.params;
    r.runs.push_back(simulate(req).record);
  }
  return r;
}

}  // namespace krbms
