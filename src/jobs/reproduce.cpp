#include "krbms/report/fault_report.hpp"
#include "krbms/report/experiment_report.hpp"
#include "krbms/jobs/reproduce.hpp"

#include <algorithm>
#include <functional>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fmt/format.h>
#include <map>
#include <optional>
#include <set>

#include "krbms/sim/error.hpp"
#include "krbms/study/fault_campaign.hpp"
#include "krbms/io/atomic_file.hpp"
#include "krbms/io/toml_io.hpp"
#include "krbms/sim/builtin_cells.hpp"
#include "krbms/jobs/background_jobs.hpp"
#include "krbms/report/figures.hpp"
#include "krbms/report/records.hpp"
#include "krbms/report/grid_report.hpp"

namespace krbms {

namespace {

constexpr double kStrongP = 1e-3;  // the paper's significance level for its main claims

std::string verdict_of(int yes, int total) {
  if (total == 0) return "not tested";
  if (yes == total) return "supported";
  if (yes == 0) return "not supported";
  return "mixed";
}

const ExperimentOutput* find_exp(const std::vector<ExperimentOutput>& v, const std::string& name) {
  for (const auto& e : v)
    if (e.name == name) return &e;
  return nullptr;
}

double jnum(const nlohmann::json& j, const char* k) {
  return j.contains(k) && j.at(k).is_number() ? j.at(k).get<double>() : std::nan("");
}

std::string p_text(double p) {
  if (!std::isfinite(p)) return "n/a";
  if (p < 1e-300) return "<1e-300";
  return p < 1e-3 ? fmt::format("{:.1e}", p) : fmt::format("{:.3f}", p);
}

/// Per-row evidence lines "cell scenario: ..." joined with "; ".
struct Evidence {
  int yes = 0, total = 0;
  std::string text;
  nlohmann::json rows = nlohmann::json::array();
  void add(bool ok, const std::string& line, nlohmann::json row) {
    ++total;
    yes += ok;
    text += (text.empty() ? "" : "; ") + line + (ok ? "" : " ✗");
    row["supports"] = ok;
    rows.push_back(std::move(row));
  }
};

Claim make_claim(const std::string& id, const std::string& claim, const Evidence& e, const std::string& rule) {
  Claim c;
  c.id = id;
  c.claim = claim;
  c.verdict = verdict_of(e.yes, e.total);
  c.evidence = fmt::format("{} of {} cases meet the rule ({}). {}", e.yes, e.total, rule, e.text);
  c.data = e.rows;
  return c;
}

}  // namespace

std::vector<Claim> evaluate_claims(const GridConfig& grid, const std::vector<RunRecord>& grid_runs,
                                   const std::vector<ExperimentOutput>& exps) {
  std::vector<Claim> out;
  const auto tests = paired_tests(grid_runs, grid);
  auto main_rows = [&](const std::vector<std::string>& scenarios, const std::string& metric, auto ok, auto line) {
    Evidence e;
    for (const auto& c : grid.cells)
      for (const auto& s : scenarios)
        if (const TestRow* t = find_test(tests, c.name, s, "kr", "konly", metric))
          e.add(ok(t->t), c.name + " " + s + ": " + line(t->t),
                {{"table", "grid/tests.csv"}, {"cell", c.name}, {"scenario", s}, {"method_a", "kr"},
                 {"method_b", "konly"}, {"metric", metric}, {"mean_diff", t->t.mean_diff}, {"p", t->t.p}});
    return e;
  };
  // C1, C2: cold and aged scenarios, main grid.
  out.push_back(make_claim(
      "C1", "K-R lowers overshoot against K-only in the cold (S3) and aged (S5) scenarios with p < 1e-3",
      main_rows({"S3", "S5"}, "ov_mV", [](const PairedTest& t) { return t.mean_diff < 0 && t.p < kStrongP; },
                [](const PairedTest& t) { return fmt::format("ΔOV {:+.1f} mV, p {}", t.mean_diff, p_text(t.p)); }),
      "K-R − K-only OV < 0 with p < 1e-3"));
  out.push_back(make_claim(
      "C2", "... at the cost of a longer t80",
      main_rows({"S3", "S5"}, "t80_s", [](const PairedTest& t) { return t.mean_diff > 0 && t.p < kStrongP; },
                [](const PairedTest& t) { return fmt::format("Δt80 {:+.0f} s ({:+.1f} %), p {}", t.mean_diff, t.rel_change_pct, p_text(t.p)); }),
      "K-R − K-only t80 > 0 with p < 1e-3"));
  // C3: over-correction in S1: slower with no material overshoot benefit.
  {
    Evidence e;
    for (const auto& c : grid.cells) {
      const TestRow* t80 = find_test(tests, c.name, "S1", "kr", "konly", "t80_s");
      const TestRow* ov = find_test(tests, c.name, "S1", "kr", "konly", "ov_mV");
      if (!t80 || !ov) continue;
      const bool slower = t80->t.mean_diff > 0 && t80->t.p < kStrongP;
      const bool no_benefit = !(ov->t.mean_diff < -0.1 * ov->t.mean_b && ov->t.p < kStrongP);
      e.add(slower && no_benefit,
            fmt::format("{} S1: Δt80 {:+.0f} s (p {}), ΔOV {:+.1f} mV of {:.1f} (p {})", c.name, t80->t.mean_diff,
                        p_text(t80->t.p), ov->t.mean_diff, ov->t.mean_b, p_text(ov->t.p)),
            {{"table", "grid/tests.csv"}, {"cell", c.name}, {"scenario", "S1"}, {"t80_diff_s", t80->t.mean_diff},
             {"t80_p", t80->t.p}, {"ov_diff_mV", ov->t.mean_diff}, {"ov_p", ov->t.p}});
    }
    out.push_back(make_claim("C3", "K-R over-corrects in fresh cells at moderate temperature (S1)", e,
                             "in S1 K-R is slower (p < 1e-3) without lowering OV by 10 % or more at p < 1e-3"));
  }
  // C4: residual autocorrelation.
  if (const ExperimentOutput* r = find_exp(exps, "residual")) {
    Evidence e;
    for (const auto& row : r->extra.at("rows")) {
      const auto& acf = row.at("acf");
      const double l1 = acf.at(1).get<double>(), l60 = acf.at(60).get<double>(), band = row.at("band").get<double>();
      e.add(l1 > 0.5 && std::fabs(l60) > band,
            fmt::format("{} {}: lag-1 {:.2f}, lag-60 {:.2f}, band {:.3f}", row.at("cell").get<std::string>(),
                        row.at("scenario").get<std::string>(), l1, l60, band),
            {{"table", "residual/table.md"}, {"cell", row.at("cell")}, {"scenario", row.at("scenario")},
             {"lag1", l1}, {"lag60", l60}, {"band", band}});
    }
    out.push_back(make_claim("C4", "The K-step residual eK is strongly autocorrelated", e,
                             "lag-1 ACF > 0.5 and |lag-60 ACF| outside the white-noise band"));
  } else {
    out.push_back({"C4", "The K-step residual eK is strongly autocorrelated", "not tested", "residual experiment not run", {}});
  }
  // C5: KR_linear matches KR_full.
  if (const ExperimentOutput* a = find_exp(exps, "ablation")) {
    Evidence e;
    for (const auto& row : a->extra.at("rows")) {
      const double d = jnum(row, "kr_vs_linear_ov_diff_mV"), full = row.at("ov_mV").at("kr").get<double>();
      const double dt = jnum(row, "kr_vs_linear_t80_diff_s"), t80 = row.at("t80_s").at("kr").get<double>();
      e.add(std::fabs(d) <= std::max(2.0, 0.05 * full) && std::fabs(dt) <= 0.01 * t80,
            fmt::format("{} {}: OV full − linear {:+.2f} mV (p {}), t80 {:+.0f} s", row.at("cell").get<std::string>(),
                        row.at("scenario").get<std::string>(), d, p_text(jnum(row, "kr_vs_linear_ov_p")), dt),
            {{"table", "ablation/tests.csv"}, {"cell", row.at("cell")}, {"scenario", row.at("scenario")},
             {"ov_diff_mV", d}, {"t80_diff_s", dt}});
    }
    out.push_back(make_claim("C5", "KR_linear matches KR_full", e,
                             "|OV difference| <= max(2 mV, 5 % of KR_full) and |t80 difference| <= 1 %"));
  } else {
    out.push_back({"C5", "KR_linear matches KR_full", "not tested", "ablation experiment not run", {}});
  }
  // C6: frozen cross-cell weights lose little.
  if (const ExperimentOutput* x = find_exp(exps, "crosscell")) {
    Evidence e;
    for (const auto& sp : x->extra.at("splits"))
      for (const auto& row : sp.at("rows")) {
        const double online = jnum(row, "ov_b_mV"), frozen = jnum(row, "ov_a_mV");
        e.add(frozen - online <= std::max(2.0, 0.10 * online),
              fmt::format("split {} {} {}: online {:.1f}, frozen {:.1f} mV (p {})", sp.at("split").get<int>(),
                          row.at("cell").get<std::string>(), row.at("scenario").get<std::string>(), online, frozen,
                          p_text(jnum(row, "ov_p"))),
              {{"table", "crosscell/split" + std::to_string(sp.at("split").get<int>()) + "/tests.csv"},
               {"cell", row.at("cell")}, {"scenario", row.at("scenario")}, {"ov_online_mV", online},
               {"ov_frozen_mV", frozen}});
      }
    out.push_back(make_claim("C6", "Frozen cross-cell weights lose little against online training", e,
                             "frozen OV − online OV <= max(2 mV, 10 % of online OV)"));
  } else {
    out.push_back({"C6", "Frozen cross-cell weights lose little against online training", "not tested", "crosscell not run", {}});
  }
  // C7: benefit grows with mismatch.
  if (const ExperimentOutput* m = find_exp(exps, "mismatch")) {
    std::map<std::pair<std::string, std::string>, std::map<double, double>> red;  // (cell, base) -> level -> reduction
    for (const auto& row : m->extra.at("levels"))
      red[{row.at("cell").get<std::string>(), row.at("base_scenario").get<std::string>()}][row.at("level").get<double>()] =
          -jnum(row, "ov_diff_mV");
    Evidence e;
    for (const auto& [key, lv] : red) {
      bool mono = true;
      double prev = -1e300;
      std::string vals;
      for (const auto& [level, r] : lv) {
        mono &= r > prev;
        prev = r;
        vals += fmt::format("{}{:.0f} %: {:.1f}", vals.empty() ? "" : ", ", level * 100, r);
      }
      e.add(mono, key.first + " " + key.second + ": reduction " + vals + " mV",
            {{"table", "mismatch/table.md"}, {"cell", key.first}, {"scenario", key.second}});
    }
    out.push_back(make_claim("C7", "The benefit of K-R over K-only grows with the mismatch", e,
                             "OV reduction (K-only − K-R) strictly increasing over 10 → 25 → 50 % mismatch"));
  } else {
    out.push_back({"C7", "The benefit of K-R over K-only grows with the mismatch", "not tested", "mismatch not run", {}});
  }
  // C8, C9: the benefit survives 4x noise and drift (cold and aged scenarios).
  auto survives = [&](const char* exp, const char* level_suffix, const std::string& id, const std::string& claim) {
    const ExperimentOutput* x = find_exp(exps, exp);
    if (!x) return Claim{id, claim, "not tested", std::string(exp) + " not run", {}};
    Evidence e;
    for (const auto& row : x->extra.at("levels")) {
      const std::string sc = row.at("scenario").get<std::string>();
      const std::string base = row.at("base_scenario").get<std::string>();
      if (sc.find(level_suffix) == std::string::npos || (base != "S3" && base != "S5")) continue;
      const double d = jnum(row, "ov_diff_mV"), p = jnum(row, "ov_p");
      e.add(d < 0 && p < kStrongP,
            fmt::format("{} {}: ΔOV {:+.1f} mV, p {}", row.at("cell").get<std::string>(), base, d, p_text(p)),
            {{"table", std::string(exp) + "/tests.csv"}, {"cell", row.at("cell")}, {"scenario", sc},
             {"ov_diff_mV", d}, {"p", p}});
    }
    return make_claim(id, claim, e, "K-R − K-only OV < 0 with p < 1e-3 in S3 and S5");
  };
  out.push_back(survives("noise", "-n4", "C8", "The benefit survives 4x sensor noise"));
  out.push_back(survives("drift", "-d30", "C9", "The benefit survives a +30 % mid-charge R_int drift"));
  // C10: gating, with the paper's suggested values and with the gate tuned on
  // held-out seeds and cells.
  if (const ExperimentOutput* g = find_exp(exps, "gating")) {
    for (const bool tuned : {false, true}) {
      const std::string k = tuned ? "tuned" : "gated";
      Evidence e;
      for (const auto& row : g->extra.at("rows")) {
        const std::string sc = row.at("scenario").get<std::string>();
        const std::string cell = row.at("cell").get<std::string>();
        if (sc == "S1") {
          const double dt = jnum(row, ("t80_" + k + "_s").c_str()) - jnum(row, "t80_konly_s");
          e.add(std::fabs(dt) <= 0.01 * jnum(row, "t80_konly_s"),
                fmt::format("{} S1: {} t80 {:+.0f} s vs K-only (regression removed?)", cell, k, dt),
                {{"table", "gating/table.md"}, {"cell", cell}, {"scenario", sc}, {"t80_diff_s", dt}});
        } else {
          const double d = jnum(row, (k + "_vs_konly_ov_diff_mV").c_str()), p = jnum(row, (k + "_vs_konly_ov_p").c_str());
          const double kr_d = jnum(row, "ov_kr_mV") - jnum(row, "ov_konly_mV");
          e.add(d < 0 && p < kStrongP && d <= 0.5 * kr_d,
                fmt::format("{} {}: {} ΔOV {:+.1f} mV vs K-R's {:+.1f} (p {})", cell, sc, k, d, kr_d, p_text(p)),
                {{"table", "gating/table.md"}, {"cell", cell}, {"scenario", sc}, {"ov_diff_mV", d}, {"p", p}});
        }
      }
      out.push_back(make_claim(tuned ? "C10t" : "C10",
                               tuned ? "Gating (tuned on held-out seeds and cells) removes the fresh-cell regression "
                                       "without losing the cold/aged benefit"
                                     : "Gating removes the fresh-cell regression without losing the cold/aged benefit",
                               e,
                               "S1: gated t80 within 1 % of K-only; S3/S5: gated keeps at least half of K-R's OV "
                               "reduction, p < 1e-3"));
    }
  } else {
    out.push_back({"C10", "Gating removes the fresh-cell regression", "not tested", "gating not run", {}});
  }
  return out;
}

namespace {

// ---------------------------------------------------------------- figures --

/// The figures of some experiments and trajectories, and the gnuplot runs
/// that draw them (each run writes only its own files).
struct FigureJobs {
  std::vector<std::string> figures;  ///< report paths, figures/<stem>.png
  std::vector<std::function<void()>> jobs;
};

FigureJobs figure_jobs(const std::string& dir, const std::vector<ExperimentOutput>& exps,
                       const std::map<std::string, std::vector<TraceRow>>& traces) {
  FigureJobs out;
  std::vector<std::string>& figs = out.figures;
  std::vector<std::function<void()>>& jobs = out.jobs;
  auto add = [&](const std::string& stem) { figs.push_back("figures/" + stem + ".png"); };
  if (const ExperimentOutput* x = find_exp(exps, "crosscell")) {
    BarPlot b;
    b.title = "Cross-cell: online K-R vs frozen offline read-out (mean OV over trials)";
    b.ylabel = "peak voltage above 4.20 V [mV]";
    b.series = {"online K-R", "frozen (trained on 2 other cells)"};
    b.values.assign(2, {});
    b.errors.clear();
    for (const auto& sp : x->extra.at("splits"))
      for (const auto& row : sp.at("rows")) {
        b.categories.push_back(fmt::format("{} {} (split {})", row.at("cell").get<std::string>(),
                                           row.at("scenario").get<std::string>(), sp.at("split").get<int>()));
        b.values[0].push_back(jnum(row, "ov_b_mV"));
        b.values[1].push_back(jnum(row, "ov_a_mV"));
      }
    jobs.push_back([dir, stem = std::string("fig1_crosscell"), b] { render(dir, stem, b); });
    add("fig1_crosscell");
  }
  if (const ExperimentOutput* m = find_exp(exps, "mismatch")) {
    LinePlot p;
    p.title = "Overshoot reduction of K-R vs K-only against model mismatch";
    p.xlabel = "resistance under-estimate of the controller's ECM [%]";
    p.ylabel = "OV(K-only) − OV(K-R) [mV]";
    p.yzero = true;
    std::map<std::string, Series> by;
    for (const auto& row : m->extra.at("levels")) {
      const std::string key = row.at("cell").get<std::string>() + " " + row.at("base_scenario").get<std::string>();
      by[key].title = key;
      by[key].x.push_back(100 * row.at("level").get<double>());
      by[key].y.push_back(-jnum(row, "ov_diff_mV"));
    }
    for (auto& [k, s] : by) p.series.push_back(s);
    jobs.push_back([dir, stem = std::string("fig2_mismatch"), p] { render(dir, stem, p); });
    add("fig2_mismatch");
  }
  auto per_scenario_bars = [&](const ExperimentOutput& e, const std::string& stem, const std::string& title,
                               const std::vector<std::pair<double, std::string>>& series /*level,label*/,
                               bool reduction) {
    BarPlot b;
    b.title = title;
    b.ylabel = reduction ? "OV(K-only) − OV(K-R) [mV], mean over cells ± sd" : "peak voltage above 4.20 V [mV]";
    for (const char* sc : {"S1", "S3", "S5"}) b.categories.push_back(sc);
    for (const auto& [level, label] : series) {
      b.series.push_back(label);
      std::vector<double> v, err;
      for (const auto& cat : b.categories) {
        std::vector<double> xs;
        for (const auto& row : e.extra.at("levels"))
          if (row.at("base_scenario").get<std::string>() == cat && row.at("level").get<double>() == level)
            xs.push_back(-jnum(row, "ov_diff_mV"));
        const Summary s = summarize(xs);
        v.push_back(s.mean);
        err.push_back(std::isfinite(s.std) ? s.std : 0.0);
      }
      b.values.push_back(v);
      b.errors.push_back(err);
    }
    jobs.push_back([dir, stem, b] { render(dir, stem, b); });
    add(stem);
  };
  if (const ExperimentOutput* n = find_exp(exps, "noise"))
    per_scenario_bars(*n, "fig3_noise", "Overshoot reduction of K-R vs K-only under sensor noise x1, x2, x4",
                      {{1.0, "noise x1"}, {2.0, "noise x2"}, {4.0, "noise x4"}}, true);
  if (const ExperimentOutput* d = find_exp(exps, "drift")) {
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
        for (const auto& row : d->extra.at("levels"))
          if (row.at("base_scenario").get<std::string>() == cat && row.at("level").get<double>() == level)
            xs.push_back(jnum(row, kr ? "ov_a_mV" : "ov_b_mV"));
        const Summary s = summarize(xs);
        v.push_back(s.mean);
        err.push_back(std::isfinite(s.std) ? s.std : 0.0);
      }
      b.values.push_back(v);
      b.errors.push_back(err);
    }
    jobs.push_back([dir, stem = std::string("fig4_drift"), b] { render(dir, stem, b); });
    add("fig4_drift");
  }
  if (const ExperimentOutput* a = find_exp(exps, "ablation")) {
    BarPlot b;
    b.title = "Ablation: mean overshoot per scenario (mean over cells ± sd)";
    b.ylabel = "peak voltage above 4.20 V [mV]";
    for (const char* sc : {"S1", "S3", "S5"}) b.categories.push_back(sc);
    for (const char* m : {"konly", "kr_no_cross", "kr_no_soh", "kr_linear", "kr"}) {
      b.series.push_back(method_info(m).label);
      std::vector<double> v, err;
      for (const auto& cat : b.categories) {
        std::vector<double> xs;
        for (const auto& row : a->extra.at("rows"))
          if (row.at("scenario").get<std::string>() == cat) xs.push_back(row.at("ov_mV").at(m).get<double>());
        const Summary s = summarize(xs);
        v.push_back(s.mean);
        err.push_back(std::isfinite(s.std) ? s.std : 0.0);
      }
      b.values.push_back(v);
      b.errors.push_back(err);
    }
    jobs.push_back([dir, stem = std::string("fig5_ablation"), b] { render(dir, stem, b); });
    add("fig5_ablation");
  }
  auto sweep_fig = [&](const ExperimentOutput& e, const std::string& stem, const std::string& title,
                       const std::string& xlabel, double xscale) {
    LinePlot p;
    p.title = title;
    p.xlabel = xlabel;
    p.ylabel = "mean |R| over the charge [A]";
    p.y2label = "OV(K-only) − OV(K-R) [mV]";
    p.yref_on = true;
    p.yref = 0.5;
    p.yref_title = "clamp R_max = 0.5 A";
    std::map<double, std::vector<double>> r, red;
    for (const auto& row : e.extra.at("levels")) {
      r[row.at("level").get<double>()].push_back(jnum(row, "mean_abs_r_a"));
      red[row.at("level").get<double>()].push_back(-jnum(row, "ov_diff_mV"));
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
    jobs.push_back([dir, stem, p] { render(dir, stem, p); });
    add(stem);
  };
  if (const ExperimentOutput* s = find_exp(exps, "sohsweep"))
    sweep_fig(*s, "fig6_soh", "Correction magnitude and overshoot reduction vs SOH (mean over cells)", "state of health", 1.0);
  if (const ExperimentOutput* t = find_exp(exps, "tempsweep"))
    sweep_fig(*t, "fig7_temperature", "Correction magnitude and overshoot reduction vs ambient temperature (mean over cells)",
              "ambient temperature [°C]", 1.0);
  if (const ExperimentOutput* r = find_exp(exps, "residual")) {
    LinePlot p;
    p.title = "Autocorrelation of the causal residual eK (K-R), RW9";
    p.xlabel = "lag [s]";
    p.ylabel = "sample autocorrelation";
    p.yzero = true;
    double band = 0;
    for (const auto& row : r->extra.at("rows")) {
      if (row.at("cell").get<std::string>() != r->extra.at("rows").at(0).at("cell").get<std::string>()) continue;
      Series s;
      s.title = row.at("scenario").get<std::string>();
      s.style = "lines";
      const auto acf = row.at("acf").get<std::vector<double>>();
      for (size_t k = 1; k < acf.size(); ++k) {
        s.x.push_back(static_cast<double>(k));
        s.y.push_back(acf[k]);
      }
      band = row.at("band").get<double>();
      p.series.push_back(s);
    }
    p.yref_on = true;
    p.yref = band;
    p.yref_title = "white-noise band +1.96/sqrt(N)";
    jobs.push_back([dir, stem = std::string("fig8_residual_acf"), p] { render(dir, stem, p); });
    add("fig8_residual_acf");
  }
  if (const ExperimentOutput* n = find_exp(exps, "nearoracle")) {
    BarPlot b;
    b.title = "p95 over trials of the overshoot (mean over cells): clean, 4x noise, +30 % drift";
    b.ylabel = "p95 peak voltage above 4.20 V [mV]";
    std::vector<std::string> ids;
    for (const auto& row : n->extra.at("rows")) {
      const std::string id = row.at("scenario").get<std::string>();
      if (std::find(ids.begin(), ids.end(), id) == ids.end()) ids.push_back(id);
    }
    b.categories = ids;
    for (const char* m : {"oracle", "mpc", "kr", "ekf", "kof"}) {
      b.series.push_back(method_info(m).label);
      std::vector<double> v, err;
      for (const auto& id : ids) {
        std::vector<double> xs;
        for (const auto& row : n->extra.at("rows"))
          if (row.at("scenario").get<std::string>() == id) xs.push_back(jnum(row.at("p95_ov_mV"), m));
        const Summary sm = summarize(xs);
        v.push_back(sm.mean);
        err.push_back(std::isfinite(sm.std) ? sm.std : 0.0);
      }
      b.values.push_back(v);
      b.errors.push_back(err);
    }
    jobs.push_back([dir, stem = std::string("fig9_nearoracle"), b] { render(dir, stem, b); });
    add("fig9_nearoracle");
  }
  // Trajectories: one charge per scenario, all methods overlaid.
  std::map<std::string, std::vector<std::pair<std::string, const std::vector<TraceRow>*>>> by_scen;
  for (const auto& [key, tr] : traces) {
    const auto slash = key.find('/');
    by_scen[key.substr(0, slash)].emplace_back(key.substr(slash + 1), &tr);
  }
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
        const TraceRow& r = (*tr)[k];
        sv.x.push_back(r.time_s); sv.y.push_back(r.v_true_volt);
        si.x.push_back(r.time_s); si.y.push_back(r.current_a);
        st.x.push_back(r.time_s); st.y.push_back(r.temp_c);
        ss.x.push_back(r.time_s); ss.y.push_back(r.soc_true);
      }
      v.series.push_back(sv); i.series.push_back(si); t.series.push_back(st); s.series.push_back(ss);
    }
    pp.panels = {v, i, t, s};
    const std::string stem = "trajectory_" + scen;
    jobs.push_back([dir, stem, pp] { render(dir, stem, pp); });
    add(stem);
  }
  return out;
}


std::string claims_md(const std::vector<Claim>& claims) {
  std::string s = "| id | claim of the paper | verdict in our twin | evidence |\n|---|---|---|---|\n";
  for (const auto& c : claims) {
    std::string ev = c.evidence;
    for (auto& ch : ev)
      if (ch == '|') ch = '/';
    s += "| " + c.id + " | " + c.claim + " | **" + c.verdict + "** | " + ev + " |\n";
  }
  std::string contra;
  for (const auto& c : claims)
    if (c.verdict == "not supported" || c.verdict == "mixed")
      contra += "- " + c.id + " (" + c.claim + "): **" + c.verdict + "** in our twin.\n";
  if (!contra.empty()) s += "\nWhere our twin does not bear the paper out:\n\n" + contra;
  return s;
}

}  // namespace

std::string headline_md(const std::vector<RunRecord>& runs) {
  // Per scenario, pooled over cells: the pairs (cell, trial) share their noise
  // across methods, so the tests are paired over all of them.
  using Key = std::tuple<std::string, std::string, std::string, std::uint64_t>;  // scenario, method, cell, trial
  std::map<Key, const RunRecord*> by;
  std::vector<std::string> scen, meth;
  for (const auto& r : runs) {
    by[{r.scenario, r.method, r.cell, r.trial}] = &r;
    if (std::find(scen.begin(), scen.end(), r.scenario) == scen.end()) scen.push_back(r.scenario);
    if (std::find(meth.begin(), meth.end(), r.method) == meth.end()) meth.push_back(r.method);
  }
  auto series = [&](const std::string& sc, const std::string& m, bool ov) {
    std::vector<double> v;
    for (const auto& [k, r] : by)
      if (std::get<0>(k) == sc && std::get<1>(k) == m) v.push_back(ov ? r->ov_mv : r->t80_s);
    return v;  // ordered by (cell, trial): the same order for every method
  };
  auto cmp = [](const std::vector<double>& a, const std::vector<double>& b) {
    if (a.size() != b.size() || a.empty()) return std::string("n/a");
    const PairedTest t = paired_t_test(a, b);
    return fmt::format("{:+.1f} ({})", t.mean_diff, format_p(t.p));
  };
  std::string s =
      "Pooled over the four cells (n = cells x trials pairs per scenario, shared noise). OV on the true voltage; "
      "t80 relative to the oracle's mean; differences are method − K-R and method − MPC with the paired t-test p.\n\n"
      "| scenario | method | mean OV [mV] | p95 OV [mV] | mean t80 [s] | t80 / oracle | ΔOV vs K-R [mV] (p) | "
      "Δt80 vs K-R [s] (p) | ΔOV vs MPC [mV] (p) | Δt80 vs MPC [s] (p) |\n"
      "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|\n";
  for (const auto& sc : scen) {
    const double t_or = summarize(series(sc, "oracle", false)).mean;
    for (const auto& m : meth) {
      const auto ov = series(sc, m, true), t80 = series(sc, m, false);
      const bool self_kr = m == "kr", self_mpc = m == "mpc";
      s += fmt::format("| {} | {} | {:.1f} | {:.1f} | {:.0f} | {:.3f} | {} | {} | {} | {} |\n", sc,
                       method_info(m).label, summarize(ov).mean, quantile_nearest_rank(ov, 0.95), summarize(t80).mean,
                       summarize(t80).mean / t_or, self_kr ? "—" : cmp(ov, series(sc, "kr", true)),
                       self_kr ? "—" : cmp(t80, series(sc, "kr", false)), self_mpc ? "—" : cmp(ov, series(sc, "mpc", true)),
                       self_mpc ? "—" : cmp(t80, series(sc, "mpc", false)));
    }
  }
  return s;
}

ReproduceResult reproduce(const ReproduceOptions& opt) {
  namespace fs = std::filesystem;
  const auto t0 = std::chrono::steady_clock::now();
  for (const auto& n : opt.only)
    if (n != "faults" && std::find(experiment_names().begin(), experiment_names().end(), n) == experiment_names().end())
      run_experiment(n, ExperimentSettings{});  // throws the UsageError listing the names
  const std::uint64_t trials = opt.quick ? std::min<std::uint64_t>(opt.trials, 3) : opt.trials;
  const std::string out = opt.out_dir;
  std::error_code ec;
  fs::create_directories(out + "/figures", ec);
  if (ec) throw InputError(out + ": cannot create output folder (" + ec.message() + ")");

  // Main grid, with the paper's MPC tuning.
  GridConfig grid;
  for (const auto& n : builtin_cell_names()) grid.cells.push_back(builtin_cell(n));
  grid.scenarios = builtin_scenarios();
  if (opt.horizon_s > 0)
    for (auto& sc : grid.scenarios) sc.horizon_s = opt.horizon_s;
  grid.methods = main_grid_methods();
  grid.methods.insert(grid.methods.begin(), "oracle");  // the bound: a row in every table
  grid.methods.push_back("ekf");                         // the classical re-identification baseline
  grid.methods.push_back("kof");                         // krbms's recommended controller
  grid.trials = trials;
  grid.base_seed = opt.base_seed;
  grid.threads = opt.threads;
  const MpcTuning tu = tune_mpc(grid.cells, opt.base_seed, opt.quick ? std::min<std::uint64_t>(2, opt.heldout_trials) : opt.heldout_trials, opt.threads,
                                opt.progress ? opt.progress("MPC tuning") : Progress{});
  grid.params.mpc.gain = tu.gain;
  grid.params.mpc.rate_limit_a_per_s = tu.rate_limit_a_per_s;
  // The trajectories (one charge per scenario and method: RW9, trial 0) are main-grid charges, traced.
  GridTraces traced;
  traced.want = [](const GridTask& t) { return t.cell == 0 && t.trial == 0; };
  const auto runs = run_grid(grid, RunReuse{}, opt.progress ? opt.progress("main grid") : Progress{}, nullptr, &traced);
  std::map<std::string, std::vector<TraceRow>> traces;
  std::vector<std::string> trace_files;  // in the order of `traces`' insertion
  for (const GridTask& t : grid_tasks(grid))
    if (traced.want(t)) {
      const std::string key = grid.scenarios[t.scenario].id + "/" + grid.methods[t.method];
      trace_files.push_back(key);
      traces[key] = std::move(traced.rows.at(t.index));
    }
  std::vector<ExperimentOutput> exps;
  exps.reserve(experiment_names().size());  // es.reuse and the side jobs point into it
  std::optional<FaultsResult> faults;
  ReproduceResult res;
  // Files and figures are written on a side thread as their data is ready,
  // while the charges go on. Declared after everything its jobs read, so an
  // exception unwinding this function stops it first.
  BackgroundJobs side;
  const std::string fig_dir = out + "/figures";
  side.push({[&] { write_grid_outputs(out + "/grid", grid_config_json(grid, tu), grid, runs, tu); }});
  for (const std::string& key : trace_files)
    side.push({[&, key] {
      const auto slash = key.find('/');
      write_file_atomic(fig_dir + "/trace_" + grid.cells[0].name + "_" + key.substr(0, slash) + "_" +
                            key.substr(slash + 1) + ".csv",
                        trace_csv(traces.at(key)));
    }});
  auto draw = [&](FigureJobs fj) {
    res.figures.insert(res.figures.end(), fj.figures.begin(), fj.figures.end());
    side.push(std::move(fj.jobs));
  };
  if (opt.figures) draw(figure_jobs(fig_dir, {}, traces));

  // Experiments.
  ExperimentSettings es;
  es.cells = grid.cells;
  es.trials = trials;
  es.base_seed = opt.base_seed;
  es.threads = opt.threads;
  es.params = grid.params;
  es.progress = opt.progress;
  es.horizon_s = opt.horizon_s;
  // About 3 800 experiment charges repeat main-grid charges exactly (a
  // sweep's base level is the scenario itself), and 480 of nearoracle's
  // repeat charges of noise and drift (the same variants).
  es.reuse = {&grid, &runs, {}};
  for (const auto& name : experiment_names()) {
    if (!opt.only.empty() && std::find(opt.only.begin(), opt.only.end(), name) == opt.only.end()) continue;
    exps.push_back(run_experiment(name, es));
    const ExperimentOutput& e = exps.back();
    for (const ExperimentPart& p : e.parts) es.reuse.more.emplace_back(&p.grid, &p.runs);
    side.push({[&out, &e, &tu] { write_experiment(out + "/" + e.name, e, tu); }});
    if (opt.figures) draw(figure_jobs(fig_dir, {e}, {}));
  }

  // Sensor faults and the safety supervisor (issue 8), reduced: one trial per
  // cell and scenario, 500 fuzz sequences per group; `krbms faults` runs it all.
  if (opt.only.empty() || std::find(opt.only.begin(), opt.only.end(), "faults") != opt.only.end()) {
    FaultsConfig fc = default_faults_config(true);
    fc.cells = grid.cells;
    fc.scenarios = grid.scenarios;
    fc.base_seed = opt.base_seed;
    fc.threads = opt.threads;
    fc.params = grid.params;
    fc.fuzz_sequences = 500;
    faults = run_faults(fc, opt.progress);
    side.push({[&] { write_faults(out + "/faults", *faults); }});
  }

  res.claims = evaluate_claims(grid, runs, exps);
  if (opt.figures && faults) {
    const auto summary = summarize_faults(*faults);
    BarPlot b;
    b.title = "Sensor faults: worst true overshoot over every controller and trial, without and with the supervisor";
    b.ylabel = "max peak voltage above 4.20 V [mV]";
    b.series = {"no supervisor", "supervisor"};
    b.values.assign(2, {});
    for (const auto& f : faults->config.faults) {
      std::string label = f;  // gnuplot's enhanced text reads '_' as a subscript
      std::replace(label.begin(), label.end(), '_', ' ');
      b.categories.push_back(label);
      for (const auto& row : summary)
        if (row.fault == f && row.method == "all") b.values[row.supervised ? 1 : 0].push_back(row.ov_max_mv);
    }
    FigureJobs fj;
    fj.figures = {"figures/fig10_faults.png"};
    fj.jobs = {[fig_dir, b] { render(fig_dir, "fig10_faults", b); }};
    draw(std::move(fj));
  }
  side.finish();  // the report below reads grid/table.md

  // claims.json
  nlohmann::json cj = nlohmann::json::array();
  for (const auto& c : res.claims)
    cj.push_back({{"id", c.id}, {"claim", c.claim}, {"verdict", c.verdict}, {"evidence", c.evidence}, {"data", c.data}});
  write_file_atomic(out + "/claims.json", cj.dump(1) + "\n");

  // report.md
  res.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::string r = "# krbms reproduction of Pasupuleti (2026), K-R charging control\n\n";
  r += "Paper: R. Pasupuleti, \"Causally Consistent Residual Learning for Lithium-Ion Batteries: Aging Compensation "
       "Without Parameter Re-Identification, Validated on Unseen NASA Randomized-Usage Cells\", Research Square, 2026, "
       "doi:10.21203/rs.3.rs-9454069/v1.\n\n";
  r += "Every number below was computed by `krbms reproduce` from the data in this folder; every verdict is decided by "
       "code (`evaluate_claims`, src/jobs/reproduce.cpp) from the tables it cites. The twin's open choices are in "
       "docs/assumptions.md.\n\n## Configuration\n\n";
  r += fmt::format("- trials per (cell, scenario, method): {}{}\n- base seed: {} (seed schedule in grid/grid.json)\n"
                   "- cells: RW9, RW3, RW20, RW13 (built-in); scenarios S1, S3, S5\n"
                   "- MPC tuned on held-out seeds: gain {}, rate limit {} A/s\n- wall time: {:.1f} s\n\n",
                   trials, opt.quick ? " (--quick)" : "", opt.base_seed, tu.gain, tu.rate_limit_a_per_s, res.seconds);
  r += "## Headline: every method against the oracle bound\n\n" + headline_md(runs) + "\n";
  r += "## Claims of the paper, tested\n\n" + claims_md(res.claims) + "\n";
  std::string table = read_text_file(out + "/grid/table.md");
  r += "## Main grid (paper Table 3 shape)\n\n" + table.substr(table.find('\n') + 1) + "\n";
  auto fig = [&](const std::string& stem, const std::string& caption) {
    if (std::find(res.figures.begin(), res.figures.end(), "figures/" + stem + ".png") != res.figures.end())
      r += "![" + caption + "](figures/" + stem + ".png)\n\n*" + caption + "* (also figures/" + stem + ".svg)\n\n";
  };
  for (const char* sc : {"S1", "S3", "S5"}) fig(std::string("trajectory_") + sc, std::string("One charge of RW9 in ") + sc);
  const std::map<std::string, std::pair<std::string, std::string>> figmap = {
      {"crosscell", {"fig1_crosscell", "Figure 1: cross-cell online vs frozen"}},
      {"mismatch", {"fig2_mismatch", "Figure 2: OV reduction vs mismatch"}},
      {"noise", {"fig3_noise", "Figure 3: OV reduction under 1x/2x/4x noise"}},
      {"drift", {"fig4_drift", "Figure 4: drift test"}},
      {"ablation", {"fig5_ablation", "Figure 5: ablation"}},
      {"sohsweep", {"fig6_soh", "Figure 6: |R| and OV reduction vs SOH"}},
      {"tempsweep", {"fig7_temperature", "Figure 7: |R| and OV reduction vs ambient temperature"}},
      {"residual", {"fig8_residual_acf", "Residual autocorrelation"}},
      {"nearoracle", {"fig9_nearoracle", "p95 overshoot of MPC, K-R, EKF and K-OF against the oracle"}}};
  for (const auto& e : exps) {
    r += "## " + e.title + "\n\nData: `" + e.name + "/`.\n\n" + e.table_md + "\n";
    if (auto it = figmap.find(e.name); it != figmap.end()) fig(it->second.first, it->second.second);
  }
  if (faults) {
    const auto summary = summarize_faults(*faults);
    const auto goals = evaluate_safety_goals(*faults, summary);
    r += "## Sensor faults and the safety supervisor (reduced campaign)\n\nData: `faults/` (faults.json, runs.csv, "
         "summary.csv, fuzz.csv). Rules, thresholds and sources: docs/safety.md. This is the reduced form (one trial "
         "per cell and scenario, 500 fuzz sequences per group); the full campaign is `krbms faults --out DIR` (20 "
         "trials per cell and scenario, 1e5 fuzz sequences per group).\n\n" +
         faults_table_md(*faults, summary, goals) + "\n";
    fig("fig10_faults", "Worst true overshoot per fault class, without and with the safety supervisor");
  }
  r += "## Files\n\n- `grid/`: runs.csv, summary.csv, tests.csv, grid.json, table.md\n- one folder per experiment in "
       "the same conventions\n- `claims.json`: the verdicts with the rows behind them\n- `figures/`: PNG + SVG, "
       "with the data and gnuplot script of each\n";
  if (faults) r += "- `faults/`: the reduced sensor-fault campaign (faults.json with one record per charge)\n";
  write_file_atomic(out + "/report.md", r);
  return res;
}

}  // namespace krbms
