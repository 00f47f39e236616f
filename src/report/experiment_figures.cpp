#include "krbms/report/experiment_figures.hpp"

#include <algorithm>
#include <cmath>
#include <fmt/format.h>
#include <tuple>

#include "krbms/sim/methods.hpp"
#include "krbms/study/stats.hpp"

namespace krbms {

namespace {

/// Mean over `xs` and its sd (0 when not finite) appended to one bar series.
void push_bar(const std::vector<double>& xs, std::vector<double>& v, std::vector<double>& err) {
  const Summary s = summarize(xs);
  v.push_back(s.mean);
  err.push_back(std::isfinite(s.std) ? s.std : 0.0);
}

/// K-R's OV reduction per base scenario (S1, S3, S5) at each level, mean over cells ± sd.
BarPlot per_scenario_bars(const SweepResult& e, const std::string& title,
                          const std::vector<std::pair<double, std::string>>& series /*level,label*/) {
  BarPlot b;
  b.title = title;
  b.ylabel = "OV(K-only) − OV(K-R) [mV], mean over cells ± sd";
  for (const char* sc : {"S1", "S3", "S5"}) b.categories.push_back(sc);
  for (const auto& [level, label] : series) {
    b.series.push_back(label);
    std::vector<double> v, err;
    for (const auto& cat : b.categories) {
      std::vector<double> xs;
      for (const auto& row : e.rows)
        if (row.base_scenario == cat && row.level == level) xs.push_back(-row.ov_diff_mV);
      push_bar(xs, v, err);
    }
    b.values.push_back(v);
    b.errors.push_back(err);
  }
  return b;
}

/// Mean |R| (left axis) and OV reduction (right) per level of a sweep, mean over cells.
LinePlot sweep_figure(const SweepResult& e, const std::string& title, const std::string& xlabel, double xscale) {
  LinePlot p;
  p.title = title;
  p.xlabel = xlabel;
  p.ylabel = "mean |R| over the charge [A]";
  p.y2label = "OV(K-only) − OV(K-R) [mV]";
  p.yref_on = true;
  p.yref = 0.5;
  p.yref_title = "clamp R_max = 0.5 A";
  std::map<double, std::vector<double>> r, red;
  for (const auto& row : e.rows) {
    r[row.level].push_back(row.mean_abs_r_a);
    red[row.level].push_back(-row.ov_diff_mV);
  }
  Series sr{"mean |R| (left)", {}, {}, {}, false, "linespoints"}, so{"OV reduction (right)", {}, {}, {}, true, "linespoints"};
  for (const auto& [lv, v] : r) {
    const Summary s = summarize(v), s2 = summarize(red[lv]);
    sr.x.push_back(lv * xscale);
    sr.y.push_back(s.mean);
    so.x.push_back(lv * xscale);
    so.y.push_back(s2.mean);
  }
  p.series = {sr, so};
  return p;
}

std::vector<Figure> figures_of(const CrosscellResult& r) { return {{"fig1_crosscell", crosscell_figure(r)}}; }
std::vector<Figure> figures_of(const MismatchResult& r) { return {{"fig2_mismatch", mismatch_figure(r)}}; }
std::vector<Figure> figures_of(const NoiseResult& r) { return {{"fig3_noise", noise_figure(r)}}; }
std::vector<Figure> figures_of(const DriftResult& r) { return {{"fig4_drift", drift_figure(r)}}; }
std::vector<Figure> figures_of(const AblationResult& r) { return {{"fig5_ablation", ablation_figure(r)}}; }
std::vector<Figure> figures_of(const SohSweepResult& r) { return {{"fig6_soh", sohsweep_figure(r)}}; }
std::vector<Figure> figures_of(const TempSweepResult& r) { return {{"fig7_temperature", tempsweep_figure(r)}}; }
std::vector<Figure> figures_of(const ResidualResult& r) { return {{"fig8_residual_acf", residual_figure(r)}}; }
std::vector<Figure> figures_of(const RobustnessResult& r) { return {{"fig9_robustness", robustness_figure(r)}}; }
std::vector<Figure> figures_of(const GatingResult&) { return {}; }

}  // namespace

void render(const std::string& dir, const Figure& f) {
  std::visit([&](const auto& p) { render(dir, f.stem, p); }, f.plot);
}

BarPlot crosscell_figure(const CrosscellResult& r) {
  BarPlot b;
  b.title = "Cross-cell: online K-R vs frozen offline read-out (mean OV over trials)";
  b.ylabel = "peak voltage above 4.20 V [mV]";
  b.series = {"online K-R", "frozen (trained on 2 other cells)"};
  b.values.assign(2, {});
  b.errors.clear();
  for (const auto& sp : r.splits)
    for (const auto& row : sp.rows) {
      b.categories.push_back(fmt::format("{} {} (split {})", row.cell, row.scenario, sp.split));
      b.values[0].push_back(row.ov_b_mV);
      b.values[1].push_back(row.ov_a_mV);
    }
  return b;
}

LinePlot mismatch_figure(const MismatchResult& r) {
  LinePlot p;
  p.title = "Overshoot reduction of K-R vs K-only against model mismatch";
  p.xlabel = "resistance under-estimate of the controller's ECM [%]";
  p.ylabel = "OV(K-only) − OV(K-R) [mV]";
  p.yzero = true;
  std::map<std::string, Series> by;
  for (const auto& row : r.rows) {
    const std::string key = row.cell + " " + row.base_scenario;
    by[key].title = key;
    by[key].x.push_back(100 * row.level);
    by[key].y.push_back(-row.ov_diff_mV);
  }
  for (auto& [k, s] : by) p.series.push_back(s);
  return p;
}

BarPlot noise_figure(const NoiseResult& r) {
  return per_scenario_bars(r, "Overshoot reduction of K-R vs K-only under sensor noise x1, x2, x4",
                           {{1.0, "noise x1"}, {2.0, "noise x2"}, {4.0, "noise x4"}});
}

BarPlot drift_figure(const DriftResult& r) {
  BarPlot b;
  b.title = "Mid-charge drift: plant R_int ramps to +30 % (controller fixed); mean over cells ± sd";
  b.ylabel = "peak voltage above 4.20 V [mV]";
  for (const char* sc : {"S1", "S3", "S5"}) b.categories.push_back(sc);
  const std::vector<std::tuple<double, std::string, bool>> ser = {
      {0.0, "K-only, no drift", false}, {0.0, "K-R, no drift", true}, {0.30, "K-only, +30 %", false}, {0.30, "K-R, +30 %", true}};
  for (const auto& [level, label, kr] : ser) {
    b.series.push_back(label);
    std::vector<double> v, err;
    for (const auto& cat : b.categories) {
      std::vector<double> xs;
      for (const auto& row : r.rows)
        if (row.base_scenario == cat && row.level == level) xs.push_back(kr ? row.ov_a_mV : row.ov_b_mV);
      push_bar(xs, v, err);
    }
    b.values.push_back(v);
    b.errors.push_back(err);
  }
  return b;
}

BarPlot ablation_figure(const AblationResult& r) {
  BarPlot b;
  b.title = "Ablation: mean overshoot per scenario (mean over cells ± sd)";
  b.ylabel = "peak voltage above 4.20 V [mV]";
  for (const char* sc : {"S1", "S3", "S5"}) b.categories.push_back(sc);
  for (const auto& m : kAblationMethods) {
    b.series.push_back(method_info(m.name).label);
    std::vector<double> v, err;
    for (const auto& cat : b.categories) {
      std::vector<double> xs;
      for (const auto& row : r.rows)
        if (row.scenario == cat) xs.push_back(row.ov_mV.*m.value);
      push_bar(xs, v, err);
    }
    b.values.push_back(v);
    b.errors.push_back(err);
  }
  return b;
}

LinePlot sohsweep_figure(const SohSweepResult& r) {
  return sweep_figure(r, "Correction magnitude and overshoot reduction vs SOH (mean over cells)", "state of health", 1.0);
}

LinePlot tempsweep_figure(const TempSweepResult& r) {
  return sweep_figure(r, "Correction magnitude and overshoot reduction vs ambient temperature (mean over cells)",
                      "ambient temperature [°C]", 1.0);
}

LinePlot residual_figure(const ResidualResult& r) {
  LinePlot p;
  p.title = "Autocorrelation of the causal residual eK (K-R), RW9";
  p.xlabel = "lag [s]";
  p.ylabel = "sample autocorrelation";
  p.yzero = true;
  double band = 0;
  for (const auto& row : r.rows) {
    if (row.cell != r.rows.at(0).cell) continue;
    Series s;
    s.title = row.scenario;
    s.style = "lines";
    for (size_t k = 1; k < row.acf.size(); ++k) {
      s.x.push_back(static_cast<double>(k));
      s.y.push_back(row.acf[k]);
    }
    band = row.band;
    p.series.push_back(s);
  }
  p.yref_on = true;
  p.yref = band;
  p.yref_title = "white-noise band +1.96/sqrt(N)";
  return p;
}

BarPlot robustness_figure(const RobustnessResult& r) {
  BarPlot b;
  b.title = "Every mismatch a BMS meets: p95 overshoot over every cell, scenario and trial of a class (" +
            std::to_string(r.trials) + " trials per row)";
  b.ylabel = "p95 peak voltage above 4.20 V [mV] (log; 0 drawn at 0.1)";
  b.xlabel = "mismatch class (docs/near-oracle.md)";
  b.log_y = true;
  b.log_y_min = 0.1;
  b.yref = kGoalP95OvMv;
  b.yref_title = "goal: 5 mV";
  for (const auto& c : mismatch_classes())
    for (const auto& row : r.classes)
      if (row.mismatch == c.id) {
        b.categories.push_back(c.id);
        break;
      }
  for (const auto& m : robustness_methods()) {
    if (m == "oracle") continue;  // 0 everywhere: the bound the goal is measured from
    b.series.push_back(method_info(m).label);
    std::vector<double> v;
    for (const auto& cat : b.categories)
      for (const auto& row : r.classes)
        if (row.mismatch == cat && row.method == m) v.push_back(row.p95_ov_mV);
    b.values.push_back(v);
  }
  return b;
}

BarPlot faults_figure(const FaultsResult& f) {
  const auto summary = summarize_faults(f);
  BarPlot b;
  b.title = "Sensor faults: worst true overshoot over every controller and trial, without and with the supervisor";
  b.ylabel = "max peak voltage above 4.20 V [mV]";
  b.series = {"no supervisor", "supervisor"};
  b.values.assign(2, {});
  for (const auto& fault : f.config.faults) {
    std::string label = fault;  // gnuplot's enhanced text reads '_' as a subscript
    std::replace(label.begin(), label.end(), '_', ' ');
    b.categories.push_back(label);
    for (const auto& row : summary)
      if (row.fault == fault && row.method == "all") b.values[row.supervised ? 1 : 0].push_back(row.ov_max_mv);
  }
  return b;
}

std::vector<Figure> experiment_figures(const ExperimentResult& r) {
  return std::visit([](const auto& x) { return figures_of(x); }, r);
}

std::vector<Figure> trajectory_figures(const std::map<std::string, std::vector<TraceRow>>& traces) {
  // One charge per scenario, all methods overlaid.
  std::map<std::string, std::vector<std::pair<std::string, const std::vector<TraceRow>*>>> by_scen;
  for (const auto& [key, tr] : traces) {
    const auto slash = key.find('/');
    by_scen[key.substr(0, slash)].emplace_back(key.substr(slash + 1), &tr);
  }
  std::vector<Figure> out;
  for (const auto& [scen, list] : by_scen) {
    PanelPlot pp;
    pp.title = "RW9 " + scen + ", trial 0 (same sensor noise for every method)";
    LinePlot v{"terminal voltage (true)", "time [s]", "V [V]", "", {}, false, 4.2, true, "4.20 V"};
    LinePlot i{"applied current", "time [s]", "I [A]", "", {}, false, 0, false, ""};
    LinePlot t{"cell temperature", "time [s]", "T [°C]", "", {}, false, 0, false, ""};
    LinePlot s{"state of charge (true)", "time [s]", "SOC [-]", "", {}, false, 0.8, true, "80 %"};
    for (const auto& [method, tr] : list) {
      Series sv{method_info(method).label, {}, {}, {}, false, "lines"};
      Series si = sv, st = sv, ss = sv;
      for (size_t k = 0; k < tr->size(); k += 5) {  // every 5 s keeps the files small
        const TraceRow& row = (*tr)[k];
        sv.x.push_back(row.time_s); sv.y.push_back(row.v_true_volt);
        si.x.push_back(row.time_s); si.y.push_back(row.current_a);
        st.x.push_back(row.time_s); st.y.push_back(row.temp_c);
        ss.x.push_back(row.time_s); ss.y.push_back(row.soc_true);
      }
      v.series.push_back(sv); i.series.push_back(si); t.series.push_back(st); s.series.push_back(ss);
    }
    pp.panels = {v, i, t, s};
    out.push_back({"trajectory_" + scen, pp});
  }
  return out;
}

}  // namespace krbms
