#include "krbms/io/tuning_json.hpp"

#include <nlohmann/json.hpp>

namespace krbms {

std::string ekf_tuning_json_text(const EkfTuning& tu, std::uint64_t heldout_trials, bool defaults_match,
                                 const std::string& cell_set, const std::string& scenario_set) {
  nlohmann::ordered_json j;
  j["heldout_base_seed"] = tu.heldout_base_seed;
  j["heldout_trials"] = heldout_trials;
  if (!cell_set.empty()) j["cell_set"] = cell_set;
  if (!scenario_set.empty()) j["scenario_set"] = scenario_set;
  j["cccv_t80_s"] = tu.cccv_t80_s;
  j["chosen"] = {{"q_soc", tu.q_soc}, {"q_v_volt", tu.q_v_volt}, {"q_r0_frac", tu.q_r0_frac},
                 {"ov_mV", tu.ov_mv}, {"t80_s", tu.t80_s}, {"feasible", tu.feasible}, {"defaults_match", defaults_match}};
  j["candidates"] = nlohmann::ordered_json::array();
  for (const auto& c : tu.candidates)
    j["candidates"].push_back({{"q_soc", c.q_soc}, {"q_v_volt", c.q_v_volt}, {"q_r0_frac", c.q_r0_frac},
                               {"ov_mV", c.ov_mv}, {"t80_s", c.t80_s}});
  return j.dump(1) + "\n";
}

}  // namespace krbms
