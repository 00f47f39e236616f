#include "krbms/jobs/tune_ekf_job.hpp"

#include "krbms/control/ekf.hpp"
#include "krbms/sim/builtin_cells.hpp"

namespace krbms {

TuneEkfResult run_tune_ekf_job(const TuneEkfRequest& request, const StageProgress& progress) {
  std::vector<CellParams> cells = request.cells;
  if (cells.empty())
    for (const auto& n : builtin_cell_names()) cells.push_back(builtin_cell(n));
  TuneEkfResult r;
  r.tuning = tune_ekf(cells, builtin_scenarios(request.scenario_set), request.base_seed, request.heldout_trials, request.threads,
                      stage_progress(progress, kStageEkfTuning));
  const EkfConfig<double> def{};
  r.defaults_match = def.q_soc == r.tuning.q_soc && def.q_v_volt == r.tuning.q_v_volt &&
                     def.q_r0_frac == r.tuning.q_r0_frac;
  return r;
}

}  // namespace krbms
