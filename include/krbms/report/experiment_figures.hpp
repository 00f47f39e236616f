// The figures of krbms reproduce, built from the typed results: one function
// per figure. Each returns the plot; render() (report/figures.hpp) draws it.
#pragma once
#include <map>
#include <string>
#include <variant>
#include <vector>

#include "krbms/report/figures.hpp"
#include "krbms/study/experiments.hpp"
#include "krbms/study/fault_campaign.hpp"

namespace krbms {

/// A figure to draw: DIR/<stem>.{dat,gp,png,svg}.
struct Figure {
  std::string stem;
  std::variant<LinePlot, BarPlot, PanelPlot> plot;
};
void render(const std::string& dir, const Figure& f);

/// The figures in the order report.md shows them (the paper-vs-twin plots,
/// the trajectories S1, S3, S5, the experiments' in run order, the fault
/// campaign's): "paper_vs_twin_ov", ..., "trajectory_S1", ..., "crosscell", ..., "faults".
const std::vector<std::string>& figure_order();
/// Figure `name`'s number in the report (1-based position in figure_order()), 0 when unknown.
int figure_number(const std::string& name);
/// Its file stem, numbered so a folder listing sorts as the report reads:
/// "fig06_crosscell"; an unknown name is returned as is.
std::string figure_stem(const std::string& name);

BarPlot crosscell_figure(const CrosscellResult& r);     ///< online vs frozen OV per split
LinePlot mismatch_figure(const MismatchResult& r);      ///< OV reduction vs mismatch
BarPlot noise_figure(const NoiseResult& r);             ///< OV reduction per noise level
BarPlot drift_figure(const DriftResult& r);             ///< OV with and without drift
BarPlot ablation_figure(const AblationResult& r);       ///< mean OV per ablation method
LinePlot sohsweep_figure(const SohSweepResult& r);      ///< |R| and OV reduction vs SOH
LinePlot tempsweep_figure(const TempSweepResult& r);    ///< |R| and OV reduction vs ambient
PanelPlot residual_figure(const ResidualResult& r);     ///< eK autocorrelation, one panel per cell
BarPlot robustness_figure(const RobustnessResult& r);   ///< p95 OV per method and mismatch class
BarPlot faults_figure(const FaultsResult& f);           ///< the OV each fault class adds, worst controller (says when reduced)
/// What the robustness figure's tick codes mean: "clean = ...; ocv+20mV = ...".
std::string robustness_codes_text();

/// The figures of one experiment (none for gating).
std::vector<Figure> experiment_figures(const ExperimentResult& r);

/// One panel figure per scenario (stem figure_stem("trajectory_S1")), from
/// traces keyed "<scenario>/<method>" (RW9, trial 0): voltage, V − 4.20 V in
/// mV zoomed on the end of the charge, current, temperature, SOC.
std::vector<Figure> trajectory_figures(const std::map<std::string, std::vector<TraceRow>>& traces);

}  // namespace krbms
