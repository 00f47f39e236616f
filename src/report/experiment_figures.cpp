#include "krbms/report/experiment_figures.hpp"

#include <algorithm>
#include <cmath>
#include <fmt/format.h>
#include <set>
#include <tuple>

#include "krbms/base/constants.hpp"
#include "krbms/sim/methods.hpp"
#include "krbms/study/stats.hpp"

namespace krbms {

namespace {

/// The x-axis title of the per-scenario bar charts (the scenarios: src/sim/scenario.cpp).
const char* const kScenarioAxis = "base scenario (S1 standard 25 °C, S3 cold start 5 °C, S5 aged SOH 0.80)";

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
  b.xlabel = kScenarioAxis;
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

/// Mean |R| (left axis) and OV reduction (right) per level of a sweep, mean over cells ± sd.
LinePlot sweep_figure(const SweepResult& e, const std::string& title, const std::string& xlabel, double xscale) {
  LinePlot p;
  p.title = title;
  p.xlabel = xlabel;
  p.ylabel = "mean |R| over the charge [A], mean over cells ± sd";
  p.y2label = "OV(K-only) − OV(K-R) [mV], mean over cells ± sd";
  p.yref_on = true;
  p.yref = paper::kRMax_a;
  p.yref_title = fmt::format("clamp R_max = {:g} A (left axis)", paper::kRMax_a);
  std::map<double, std::vector<double>> r, red;
  for (const auto& row : e.rows) {
    r[row.level].push_back(row.mean_abs_r_a);
    red[row.level].push_back(-row.ov_diff_mV);
  }
  Series sr{"mean |R| (left)", {}, {}, {}, false, "linespoints", {}}, so{"OV reduction (right)", {}, {}, {}, true, "linespoints", {}};
  double top = paper::kRMax_a;
  for (const auto& [lv, v] : r) {
    const Summary s = summarize(v), s2 = summarize(red[lv]);
    const double sd = std::isfinite(s.std) ? s.std : 0.0, sd2 = std::isfinite(s2.std) ? s2.std : 0.0;
    sr.x.push_back(lv * xscale);
    sr.y.push_back(s.mean);
    sr.err.push_back(sd);
    so.x.push_back(lv * xscale);
    so.y.push_back(s2.mean);
    so.err.push_back(sd2);
    if (std::isfinite(s.mean)) top = std::max(top, s.mean + sd);
  }
  // The clamp line inside the frame, not on it: the left axis runs 20 % past
  // the larger of the clamp and the highest |R| bar.
  p.ymin = 0;
  p.ymax = 1.2 * top;
  p.series = {sr, so};
  return p;
}

std::vector<Figure> figures_of(const CrosscellResult& r) { return {{figure_stem("crosscell"), crosscell_figure(r)}}; }
std::vector<Figure> figures_of(const MismatchResult& r) { return {{figure_stem("mismatch"), mismatch_figure(r)}}; }
std::vector<Figure> figures_of(const NoiseResult& r) { return {{figure_stem("noise"), noise_figure(r)}}; }
std::vector<Figure> figures_of(const DriftResult& r) { return {{figure_stem("drift"), drift_figure(r)}}; }
std::vector<Figure> figures_of(const AblationResult& r) { return {{figure_stem("ablation"), ablation_figure(r)}}; }
std::vector<Figure> figures_of(const SohSweepResult& r) { return {{figure_stem("soh"), sohsweep_figure(r)}}; }
std::vector<Figure> figures_of(const TempSweepResult& r) { return {{figure_stem("temperature"), tempsweep_figure(r)}}; }
std::vector<Figure> figures_of(const ResidualResult& r) { return {{figure_stem("residual_acf"), residual_figure(r)}}; }
std::vector<Figure> figures_of(const RobustnessResult& r) { return {{figure_stem("robustness"), robustness_figure(r)}}; }
std::vector<Figure> figures_of(const GatingResult&) { return {}; }

/// Each experiment's figure, by the experiment's name (gating draws none).
const std::map<std::string, std::string>& experiment_figure_names() {
  static const std::map<std::string, std::string> m = {
      {"crosscell", "crosscell"}, {"mismatch", "mismatch"},   {"noise", "noise"},           {"drift", "drift"},
      {"ablation", "ablation"},   {"residual", "residual_acf"}, {"sohsweep", "soh"},       {"tempsweep", "temperature"},
      {"robustness", "robustness"}};
  return m;
}

}  // namespace

const std::vector<std::string>& figure_order() {
  // report_md's order: the paper-vs-twin section, the trajectories after it,
  // the experiments in run order, the fault campaign last.
  static const std::vector<std::string> order = [] {
    std::vector<std::string> v = {"paper_vs_twin_ov", "paper_vs_twin_t80", "trajectory_S1", "trajectory_S3", "trajectory_S5"};
    for (const auto& e : experiment_names())
      if (auto it = experiment_figure_names().find(e); it != experiment_figure_names().end()) v.push_back(it->second);
    v.push_back("faults");
    return v;
  }();
  return order;
}

int figure_number(const std::string& name) {
  const auto& o = figure_order();
  const auto it = std::find(o.begin(), o.end(), name);
  return it == o.end() ? 0 : static_cast<int>(it - o.begin()) + 1;
}

std::string figure_stem(const std::string& name) {
  const int n = figure_number(name);
  return n == 0 ? name : fmt::format("fig{:02d}_{}", n, name);
}

void render(const std::string& dir, const Figure& f) {
  std::visit([&](const auto& p) { render(dir, f.stem, p); }, f.plot);
}

BarPlot crosscell_figure(const CrosscellResult& r) {
  BarPlot b;
  b.title = "Cross-cell: online K-R vs frozen offline read-out (mean OV over trials)";
  b.ylabel = "peak voltage above 4.20 V [mV], mean over trials";
  b.xlabel = "unseen test cell and scenario (split: which pair of cells trained the frozen read-out)";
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
  b.ylabel = "peak voltage above 4.20 V [mV], mean over cells ± sd";
  b.xlabel = kScenarioAxis;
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
  b.ylabel = "peak voltage above 4.20 V [mV], mean over cells ± sd";
  b.xlabel = kScenarioAxis;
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
  return sweep_figure(r, "K-R's correction |R| and overshoot reduction vs SOH (mean over cells ± sd)",
                      "state of health = capacity / fresh capacity [-]", 1.0);
}

LinePlot tempsweep_figure(const TempSweepResult& r) {
  return sweep_figure(r, "K-R's correction |R| and overshoot reduction vs ambient temperature\n(mean over cells ± sd)",
                      "ambient temperature [°C]", 1.0);
}

PanelPlot residual_figure(const ResidualResult& r) {
  PanelPlot pp;
  pp.title = "Autocorrelation of the causal residual eK of K-R, every cell (mean over the traced trials)";
  std::vector<std::string> cells;
  for (const auto& row : r.rows)
    if (std::find(cells.begin(), cells.end(), row.cell) == cells.end()) cells.push_back(row.cell);
  for (const auto& cell : cells) {
    LinePlot p;
    p.title = cell;
    p.xlabel = "lag [s]";
    p.ylabel = "sample autocorrelation [-]";
    p.yzero = true;
    p.ymin = -0.2;
    p.ymax = 1.0;
    double band = 0;
    for (const auto& row : r.rows) {
      if (row.cell != cell) continue;
      Series s;
      s.title = row.scenario;
      s.style = "lines";
      for (size_t k = 1; k < row.acf.size(); ++k) {
        s.x.push_back(static_cast<double>(k));
        s.y.push_back(row.acf[k]);
      }
      band = std::max(band, row.band);  // the widest: that of the shortest series
      p.series.push_back(s);
    }
    p.yref_on = true;
    p.yref_both = true;
    p.yref = band;
    p.yref_title = fmt::format("white noise ±{:.3f}", band);  // ±1.96/sqrt(N): the caption says so
    pp.panels.push_back(p);
  }
  return pp;
}

BarPlot robustness_figure(const RobustnessResult& r) {
  BarPlot b;
  b.title = std::to_string(mismatch_classes().size()) +
            " mismatch and operating classes: p95 overshoot over every cell, scenario and trial of a class\n(" +
            std::to_string(r.trials) + " trials per row)";
  b.ylabel = "p95 peak above 4.20 V [mV] (log; 0 mV: a stub at 0.1)";
  b.xlabel = "mismatch class (the codes: caption and docs/near-oracle.md)";
  b.log_y = true;
  b.log_y_min = 0.1;
  b.yref = kGoalP95OvMv;
  b.yref_title = fmt::format("goal: {:g} mV", kGoalP95OvMv);
  for (const auto& c : mismatch_classes())
    for (const auto& row : r.classes)
      if (row.mismatch == c.id) {
        b.categories.push_back(c.id);
        break;
      }
  for (const auto& m : robustness_methods()) {
    // The oracle (0 mV in every class: the bound the goal is measured from) is
    // drawn at the floor, a stub that says "zero", not left out.
    b.series.push_back(method_info(m).label + (m == "oracle" ? " (0 mV, at the floor)" : ""));
    std::vector<double> v;
    for (const auto& cat : b.categories)
      for (const auto& row : r.classes)
        if (row.mismatch == cat && row.method == m) v.push_back(row.p95_ov_mV);
    b.values.push_back(v);
  }
  return b;
}

std::string robustness_codes_text() {
  std::string s;
  for (const auto& c : mismatch_classes()) s += (s.empty() ? "" : "; ") + c.id + " = " + c.description;
  return s;
}

BarPlot faults_figure(const FaultsResult& f) {
  // What a fault adds (issue 30 item 8): the worst-case overshoot of a method
  // with the fault minus the same method's without any fault ("none"),
  // maximised over the methods. The raw worst overshoot was K-only's
  // fault-free 202 mV for 10 of 13 classes. Without a "none" class in the
  // campaign the raw worst overshoot is drawn, and the axis says so.
  const auto summary = summarize_faults(f);
  const FaultsConfig full = default_faults_config(false);
  const bool reduced = f.config.trials < full.trials || f.config.fuzz_sequences < full.fuzz_sequences;
  const bool have_none = std::find(f.config.faults.begin(), f.config.faults.end(), "none") != f.config.faults.end();
  auto worst = [&summary](const std::string& fault, const std::string& method, bool sup) {
    for (const auto& row : summary)
      if (row.fault == fault && row.method == method && row.supervised == sup) return row.ov_max_mv;
    return 0.0;
  };
  BarPlot b;
  b.title = fmt::format("Sensor faults{}: {} over every controller and trial\n({} trial{} per cell and "
                        "scenario), without and with the supervisor",
                        reduced ? " (reduced campaign)" : "",
                        have_none ? "the overshoot each fault adds, worst" : "worst true overshoot", f.config.trials,
                        f.config.trials == 1 ? "" : "s");
  b.ylabel = have_none ? "worst overshoot with the fault − without it [mV]" : "max peak voltage above 4.20 V [mV]";
  b.xlabel = "injected sensor fault (classes: docs/safety.md); log axis: 0 mV is the short stub at 0.1";
  b.log_y = true;
  b.log_y_min = 0.1;
  b.series = {"no supervisor", "supervisor"};
  b.values.assign(2, {});
  for (const auto& fault : f.config.faults) {
    if (have_none && fault == "none") continue;  // 0 by definition
    b.categories.push_back(fault);  // as written: the terminals are noenhanced
    for (const bool sup : {false, true}) {
      double v = 0;
      for (const auto& m : f.config.methods)
        v = std::max(v, have_none ? worst(fault, m, sup) - worst("none", m, sup) : worst(fault, m, sup));
      b.values[sup ? 1 : 0].push_back(std::max(0.0, v));
    }
  }
  return b;
}

std::vector<Figure> experiment_figures(const ExperimentResult& r) {
  return std::visit([](const auto& x) { return figures_of(x); }, r);
}

std::vector<Figure> trajectory_figures(const std::map<std::string, std::vector<TraceRow>>& traces) {
  // One charge per scenario, all methods overlaid; the oracle first (drawn
  // widest, underneath), the others after it each with its own dash and colour.
  std::map<std::string, std::vector<std::pair<std::string, const std::vector<TraceRow>*>>> by_scen;
  for (const auto& [key, tr] : traces) {
    const auto slash = key.find('/');
    by_scen[key.substr(0, slash)].emplace_back(key.substr(slash + 1), &tr);
  }
  std::vector<Figure> out;
  for (auto& [scen, list] : by_scen) {
    std::stable_partition(list.begin(), list.end(), [](const auto& m) { return m.first == "oracle"; });
    // The zoom: while any method is within 5 mV of 4.20 V or above (plus a margin),
    // over [-15 mV, the largest overshoot] capped at 40 mV (the
    // top panel shows larger excursions at full scale).
    double t_near = 1e300, t_far = 0, t_end = 0, peak_mv = 0;
    for (const auto& [method, tr] : list)
      for (const TraceRow& row : *tr) {
        if (row.v_true_volt >= 4.195) {
          t_near = std::min(t_near, row.time_s);
          t_far = std::max(t_far, row.time_s);
        }
        t_end = std::max(t_end, row.time_s);
        peak_mv = std::max(peak_mv, 1000 * (row.v_true_volt - 4.20));
      }
    if (t_near > t_far) t_near = 0, t_far = t_end;  // no method came near 4.20 V: the whole charge
    const double margin = 0.25 * (t_far - t_near) + 30;
    const double zoom_from = std::max(0.0, t_near - margin), zoom_to = std::min(t_end, t_far + margin);
    const double zoom_top = std::clamp(1.15 * peak_mv + 2, 10.0, 40.0);
    PanelPlot pp;
    pp.title = "RW9 " + scen + ", trial 0 (same sensor noise for every method)";
    LinePlot v, z, i, t, s;
    v.title = "terminal voltage (true), full scale";
    z.title = fmt::format("overshoot: true voltage − 4.20 V, zoomed to [−15, {:.0f}] mV (larger excursions leave the panel)",
                          zoom_top);
    i.title = "applied current";
    t.title = "cell temperature";
    s.title = "state of charge (true)";
    for (LinePlot* p : {&v, &z, &i, &t, &s}) p->xlabel = "time [s]";
    v.ylabel = "V [V]";
    z.ylabel = "V − 4.20 V [mV]";
    i.ylabel = "I [A]";
    t.ylabel = "T [°C]";
    s.ylabel = "SOC [-]";
    v.yref_on = true, v.yref = 4.2, v.yref_title = "4.20 V";
    z.yzero = true, z.xmin = zoom_from, z.xmax = zoom_to, z.ymin = -15, z.ymax = zoom_top;
    s.yref_on = true, s.yref = 0.8, s.yref_title = "80 %";
    for (const auto& [method, tr] : list) {
      Series sv{method_info(method).label, {}, {}, {}, false, "lines", {}};
      Series sz = sv, si = sv, st = sv, ss = sv;
      std::size_t peak_k = 0;
      for (std::size_t k = 1; k < tr->size(); ++k)
        if ((*tr)[k].v_true_volt > (*tr)[peak_k].v_true_volt) peak_k = k;
      for (size_t k = 0; k < tr->size(); ++k) {
        const TraceRow& row = (*tr)[k];
        if (row.time_s >= zoom_from && row.time_s <= zoom_to) {  // every sample in the zoom: the peak is not skipped
          sz.x.push_back(row.time_s);
          sz.y.push_back(1000 * (row.v_true_volt - 4.20));
        }
        // Every 5 s elsewhere keeps the files small; the voltage's own peak is always kept.
        if (k % 5 != 0 && k + 1 != tr->size() && k != peak_k) continue;
        sv.x.push_back(row.time_s); sv.y.push_back(row.v_true_volt);
        si.x.push_back(row.time_s); si.y.push_back(row.current_a);
        st.x.push_back(row.time_s); st.y.push_back(row.temp_c);
        ss.x.push_back(row.time_s); ss.y.push_back(row.soc_true);
      }
      v.series.push_back(sv); z.series.push_back(sz); i.series.push_back(si); t.series.push_back(st); s.series.push_back(ss);
    }
    // One key, on the top panel: every panel draws the same methods in the same styles.
    for (LinePlot* p : {&z, &i, &t, &s}) p->key = false;
    s.title = "state of charge (true); grey line: 80 %";
    // The full-scale panel holds every sample's peak with room above it (it
    // touched the frame at 4.4 V when K-only peaked at 4.3996 V in S3).
    double v_top = 4.2;
    for (const Series& sv : v.series)
      for (double y : sv.y) v_top = std::max(v_top, y);
    v.ymax = std::ceil((v_top + 0.03) * 20.0) / 20.0;
    pp.panels = {v, z, i, t, s};
    out.push_back({figure_stem("trajectory_" + scen), pp});
  }
  return out;
}

}  // namespace krbms
