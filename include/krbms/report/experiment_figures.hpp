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

BarPlot crosscell_figure(const CrosscellResult& r);     ///< fig1: online vs frozen OV per split
LinePlot mismatch_figure(const MismatchResult& r);      ///< fig2: OV reduction vs mismatch
BarPlot noise_figure(const NoiseResult& r);             ///< fig3: OV reduction per noise level
BarPlot drift_figure(const DriftResult& r);             ///< fig4: OV with and without drift
BarPlot ablation_figure(const AblationResult& r);       ///< fig5: mean OV per ablation method
LinePlot sohsweep_figure(const SohSweepResult& r);      ///< fig6: |R| and OV reduction vs SOH
LinePlot tempsweep_figure(const TempSweepResult& r);    ///< fig7: |R| and OV reduction vs ambient
LinePlot residual_figure(const ResidualResult& r);      ///< fig8: eK autocorrelation, first cell
BarPlot robustness_figure(const RobustnessResult& r);   ///< fig9: p95 OV per method and mismatch class
BarPlot faults_figure(const FaultsResult& f);           ///< fig10: worst OV per fault class

/// The figures of one experiment (none for gating).
std::vector<Figure> experiment_figures(const ExperimentResult& r);

/// One panel figure per scenario ("trajectory_S1"), from traces keyed
/// "<scenario>/<method>" (RW9, trial 0).
std::vector<Figure> trajectory_figures(const std::map<std::string, std::vector<TraceRow>>& traces);

}  // namespace krbms
