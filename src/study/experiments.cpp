#include "krbms/study/experiments.hpp"

#include "krbms/sim/error.hpp"

namespace krbms {

const std::vector<std::string>& experiment_names() {
  static const std::vector<std::string> n = {"crosscell", "mismatch", "noise",    "drift",
                                             "ablation",  "residual", "sohsweep", "tempsweep", "gating",
                                             "nearoracle"};
  return n;
}

ExperimentResult run_experiment(const std::string& name, const ExperimentSettings& s) {
  if (s.cells.empty()) throw UsageError("experiment " + name + ": no cells");
  if (name == "crosscell") return run_crosscell(s);
  if (name == "mismatch") return run_mismatch(s);
  if (name == "noise") return run_noise(s);
  if (name == "drift") return run_drift(s);
  if (name == "ablation") return run_ablation(s);
  if (name == "nearoracle") return run_nearoracle(s);
  if (name == "gating") return run_gating(s);
  if (name == "residual") return run_residual(s);
  if (name == "sohsweep") return run_sohsweep(s);
  if (name == "tempsweep") return run_tempsweep(s);
  std::string known;
  for (const auto& n : experiment_names()) known += (known.empty() ? "" : ", ") + n;
  throw UsageError("unknown experiment '" + name + "' (experiments: " + known + ")");
}

const ExperimentOutput& output_of(const ExperimentResult& r) {
  return std::visit([](const auto& x) -> const ExperimentOutput& { return x; }, r);
}

}  // namespace krbms
