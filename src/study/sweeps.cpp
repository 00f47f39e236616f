#include "krbms/study/sweeps.hpp"

#include <fmt/format.h>
#include <functional>
#include <map>

#include "experiment_support.hpp"
#include "krbms/sim/builtin_cells.hpp"

namespace krbms {

namespace {

struct Level {
  std::string suffix;
  double value;
};

/// A sweep over one scenario field for K-R vs K-only.
SweepResult sweep(const std::string& name, const std::string& title, const ExperimentSettings& s,
                  const std::vector<CellParams>& cells, const std::vector<Scenario>& bases,
                  const std::vector<Level>& levels, const std::string& field_label,
                  const std::function<void(Scenario&, double)>& set,
                  std::vector<std::string> methods = {"konly", "kr"}) {
  detail::require_cells(s, name);
  SweepResult out;
  out.name = name;
  out.title = title;
  out.field_label = field_label;
  std::vector<Scenario> variants;
  std::map<std::string, std::pair<std::string, double>> meta;  // id -> (base, level)
  for (const auto& b : bases)
    for (const auto& l : levels) {
      Scenario v = scenario_variant(b, l.suffix, [&](Scenario& x) { set(x, l.value); });
      meta[v.id] = {b.id, l.value};
      variants.push_back(v);
    }
  out.parts.push_back(detail::run_part("", s, cells, variants, std::move(methods), s.params, name));
  for (const auto& c : detail::contrasts(out.parts[0], "kr", "konly")) {
    SweepRow row;
    static_cast<Contrast&>(row) = c;
    const auto& [b, level] = meta[c.scenario];
    row.base_scenario = b;
    row.level = level;
    out.rows.push_back(row);
  }
  return out;
}

/// The base scenario of a single-scenario sweep, with the settings' window.
Scenario sweep_base(const ExperimentSettings& s, const std::string& id) {
  Scenario base = builtin_scenario(id, s.scenario_set);
  if (s.horizon_s > 0) base.horizon_s = s.horizon_s;
  return base;
}

}  // namespace

MismatchResult run_mismatch(const ExperimentSettings& s) {
  return {sweep("mismatch", "Mismatch severity: believed resistances 10, 25, 50 % low (RW9, RW20)", s,
                detail::pick_cells(s, {"RW9", "RW20"}), detail::paper_scenarios(s),
                {{"m10", 0.10}, {"m25", 0.25}, {"m50", 0.50}}, "mismatch",
                [](Scenario& x, double v) { x.mismatch = v; })};
}

NoiseResult run_noise(const ExperimentSettings& s) {
  return {sweep("noise", "Noise robustness: every sensor sigma x1, x2, x4", s, s.cells, detail::paper_scenarios(s),
                {{"n1", 1.0}, {"n2", 2.0}, {"n4", kNoiseTopScale}}, "noise scale",
                [](Scenario& x, double v) { x.noise_scale = v; })};
}

DriftResult run_drift(const ExperimentSettings& s) {
  return {sweep("drift", "Mid-charge drift: plant R_int ramps to +30 % over the charge, controller fixed", s, s.cells,
                detail::paper_scenarios(s), {{"d0", 0.0}, {"d30", kDriftTopFrac}}, "R_int drift",
                [](Scenario& x, double v) { x.r0_drift_frac = v; })};
}

SohSweepResult run_sohsweep(const ExperimentSettings& s) {
  std::vector<Level> lv;
  for (int k = 0; k <= 6; ++k) {
    const double soh = (100 - 5 * k) / 100.0;  // the decimal levels exactly as written (0.80 is S5's SOH)
    lv.push_back({fmt::format("soh{:.2f}", soh), soh});
  }
  return {sweep("sohsweep", "SOH sweep 1.00 -> 0.70 (S5 conditions: 25 degC, 35 % mismatch, 1 C)", s, s.cells,
                {sweep_base(s, "S5")}, lv, "SOH", [](Scenario& x, double v) { x.soh = v; })};
}

TempSweepResult run_tempsweep(const ExperimentSettings& s) {
  std::vector<Level> lv;
  for (int t = 5; t <= 45; t += 10) lv.push_back({fmt::format("t{}", t), static_cast<double>(t)});
  return {sweep("tempsweep", "Ambient sweep 5 -> 45 degC (S1 conditions: fresh, 15 % mismatch, 1 C)", s, s.cells,
                {sweep_base(s, "S1")}, lv, "ambient [degC]", [](Scenario& x, double v) { x.t_amb_c = v; })};
}

}  // namespace krbms
