#include "krbms/report/paper_compare.hpp"

#include <algorithm>
#include <fmt/format.h>

#include "krbms/sim/methods.hpp"
#include "krbms/sim/schema.hpp"

namespace krbms {

namespace {

const char* const kMethods[] = {"cccv", "mpc", "konly", "kr"};
const char* const kScenarios[] = {"S1", "S3", "S5"};

std::string pm(const PaperStat& s, int digits) { return fmt::format("{:.{}f} ± {:.{}f}", s.mean, digits, s.std, digits); }

}  // namespace

std::string paper_compare_md(const std::vector<PaperComparison>& rows) {
  std::string o =
      "| scenario | method | cell | row | t80 paper [s] | t80 twin | Δ | OV paper [mV] | OV twin | Δ | RMSE paper [mV] "
      "| RMSE twin | Δ |\n|---|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n";
  for (const auto& r : rows) {
    if (r.trials == 0) continue;
    o += fmt::format("| {} | {} | {} | {} | {} | {} | {:+.0f} | {} | {} | {:+.1f} | {} | {} | {:+.1f} |\n", r.paper.scenario,
                     method_info(r.paper.method).label, r.paper.cell, r.fitted ? "fitted" : "predicted",
                     pm(r.paper.t80_s, 0), pm(r.t80_s, 0), r.t80_s.mean - r.paper.t80_s.mean, pm(r.paper.ov_mv, 1),
                     pm(r.ov_mv, 1), r.ov_mv.mean - r.paper.ov_mv.mean, pm(r.paper.rmse_mv, 1), pm(r.rmse_mv, 1),
                     r.rmse_mv.mean - r.paper.rmse_mv.mean);
  }
  return o;
}

std::string paper_compare_short_md(const std::vector<PaperComparison>& rows) {
  std::string o = "| scenario | method | t80 [s] paper / twin | OV [mV] paper / twin | RMSE [mV] paper / twin |\n"
                  "|---|---|---:|---:|---:|\n";
  for (const char* sc : kScenarios)
    for (const char* m : kMethods) {
      double n = 0, pt = 0, tt = 0, po = 0, to = 0, pr = 0, tr = 0;
      bool fitted = false;
      for (const auto& r : rows)
        if (r.trials > 0 && r.paper.scenario == sc && r.paper.method == m) {
          ++n;
          pt += r.paper.t80_s.mean; tt += r.t80_s.mean;
          po += r.paper.ov_mv.mean; to += r.ov_mv.mean;
          pr += r.paper.rmse_mv.mean; tr += r.rmse_mv.mean;
          fitted = fitted || r.fitted;
        }
      if (n == 0) continue;
      o += fmt::format("| {} | {}{} | {:.0f} / {:.0f} | {:.1f} / {:.1f} | {:.1f} / {:.1f} |\n", sc, method_info(m).label,
                       fitted ? " (fitted)" : "", pt / n, tt / n, po / n, to / n, pr / n, tr / n);
    }
  return o;
}

namespace {

/// Why a group of numbers misses, where a measurement says so.
std::string miss_reason(const PaperNumber& n) {
  if (n.scenario == "S3" && n.method == "cccv" && n.metric == "t80")
    return "0.7 SOC at 0.5 C takes 5 040 s; only a fixed 3 800 s window reproduces 3 800 s (A11, docs/paper_readings.md)";
  if (n.method == "kr" && n.metric == "t80") return "the ridge's lambda (A5) sets how much R acts in the fresh cell";
  if (n.method == "mpc") return "the paper's MPC is another controller than the twin's (issue 31: its reading is not identified)";
  return "not identified: no reading of docs/paper_readings.md reproduces the model-only rows (issue 31)";
}

}  // namespace

std::string paper_effects_md(const std::vector<PaperEffect>& effects) {
  if (effects.empty()) return {};
  std::string o =
      "How large each effect behind C1–C3 is, in the paper's Table 3 and in the twin (K-R − K-only, means over the "
      "cells; in parentheses relative to K-only):\n\n"
      "| claim | scenario | effect | paper | twin | twin ÷ paper |\n|---|---|---|---:|---:|---:|\n";
  for (const PaperEffect& e : effects) {
    const bool ov = e.metric == "ov_mV";
    const int d = ov ? 1 : 0;
    auto cell = [&](double diff, double base) {
      return base != 0.0 ? fmt::format("{:+.{}f} ({:+.1f} %)", diff, d, 100.0 * diff / base) : fmt::format("{:+.{}f}", diff, d);
    };
    const std::string ratio = e.paper_diff != 0.0 ? fmt::format("{:.2f}", e.twin_diff / e.paper_diff) : std::string("—");
    o += fmt::format("| {} | {} | {} | {} | {} | {} |\n", e.claim, e.scenario, ov ? "ΔOV [mV]" : "Δt80 [s]",
                     cell(e.paper_diff, e.paper_base), cell(e.twin_diff, e.twin_base), ratio);
  }
  return o;
}

std::string paper_agreement_md(const PaperAgreement& a) {
  const PaperTolerance tol;
  std::string o = fmt::format(
      "**{} of {}** Table 3 numbers are within tolerance (t80 ±{:.0f} %, OV ±max({:.0f} mV, {:.0f} %), RMSE ±max({:.0f} mV, "
      "{:.0f} %) of the paper's mean): {} of the {} numbers of fitted rows, {} of the {} of predicted rows.\n\n",
      a.within, a.numbers.size(), 100 * tol.t80_rel, tol.ov_abs_mv, 100 * tol.ov_rel, tol.rmse_abs_mv, 100 * tol.rmse_rel,
      a.fitted_within, a.fitted, a.predicted_within, a.predicted);
  if (a.within == a.numbers.size()) return o;
  o += "Every miss, by scenario, method and metric (the cells that miss; paper and twin ranges over them):\n\n"
       "| scenario | method | metric | row | cells missing | paper | twin | reason |\n|---|---|---|---|---|---:|---:|---|\n";
  for (std::size_t i = 0; i < a.numbers.size(); ++i) {
    const PaperNumber& n = a.numbers[i];
    if (n.within) continue;
    bool first = true;  // the first miss of its group prints the group
    for (std::size_t j = 0; j < i && first; ++j) {
      const PaperNumber& m = a.numbers[j];
      first = m.within || m.scenario != n.scenario || m.method != n.method || m.metric != n.metric;
    }
    if (!first) continue;
    std::string cells;
    double plo = n.paper, phi = n.paper, tlo = n.twin, thi = n.twin;
    for (const PaperNumber& m : a.numbers)
      if (!m.within && m.scenario == n.scenario && m.method == n.method && m.metric == n.metric) {
        cells += (cells.empty() ? "" : ", ") + m.cell;
        plo = std::min(plo, m.paper), phi = std::max(phi, m.paper), tlo = std::min(tlo, m.twin), thi = std::max(thi, m.twin);
      }
    const int d = n.metric == "t80" ? 0 : 1;
    auto range = [d](double lo, double hi) {
      return lo == hi ? fmt::format("{:.{}f}", lo, d) : fmt::format("{:.{}f}–{:.{}f}", lo, d, hi, d);
    };
    o += fmt::format("| {} | {} | {} | {} | {} | {} | {} | {} |\n", n.scenario, method_info(n.method).label, n.metric,
                     n.fitted ? "fitted" : "predicted", cells, range(plo, phi), range(tlo, thi), miss_reason(n));
  }
  return o;
}

std::string paper_readings_md(const std::vector<PaperReadingResult>& results, const PaperReadingsOptions& opt) {
  std::string o = fmt::format(
      "Each reading identified from scratch (`krbms paper-readings`): the six plant values per cell fitted to the CC-CV "
      "and K-only rows (BOBYQA{}, {} trials of common random numbers, at most {} evaluations per cell, from the "
      "{} cells), lambda to the K-R t80 column (10^{:g} to 10^{:g} in {:g}-decade steps), the MPC tuned by the "
      "paper's rule under the reading's S1; then the main grid, {} trials, base seed {}. Training numbers: CC-CV, "
      "K-only and K-R's t80; predictions: K-R's OV and RMSE and every MPC number.\n\n"
      "| reading | belief | windows S1 / S3 / S5 [s] | plant-fit cost | λ | MPC gain, rate [A/s] | CC-CV | K-only | K-R | "
      "MPC | within, of 144 |\n|---|---|---|---:|---:|---|---:|---:|---:|---:|---:|\n",
      opt.fit.global_evaluations > 0 ? fmt::format(" after {} evaluations of CRS2", opt.fit.global_evaluations) : "",
      opt.fit.trials, opt.fit.max_evaluations, opt.start_cell_set, opt.lambda_grid.log10_lo, opt.lambda_grid.log10_hi,
      opt.lambda_grid.log10_step, opt.trials, opt.base_seed);
  std::size_t best = 0;
  for (std::size_t k = 0; k < results.size(); ++k) {
    const PaperReadingResult& r = results[k];
    if (r.agreement.within > results[best].agreement.within) best = k;
    const char* belief = schema::choice_text(schema::kBeliefChoices, r.reading.belief);
    std::string windows;
    for (std::size_t s = 0; s < 3; ++s)
      windows += (s ? " / " : "") + (r.reading.window_s[s] > 0 ? fmt::format("{:.0f}", r.reading.window_s[s]) : std::string("rule"));
    auto count = [&](const char* m) {
      const auto c = agreement_of_method(r.agreement, m);
      return fmt::format("{} / {}", c.first, c.second);
    };
    o += fmt::format("| {} | {} | {} | {:.0f} | {:.4g} | {:.3g}, {:.3g} | {} | {} | {} | {} | **{}** |\n", r.reading.name, belief,
                     windows, r.fit_cost, r.lambda, r.mpc.gain, r.mpc.rate_limit_a_per_s, count("cccv"), count("konly"),
                     count("kr"), count("mpc"), r.agreement.within);
  }
  if (results.empty()) return o;
  o += fmt::format("\n\"rule\": the scenario set's stop rule (`soc`, A11). The most numbers within tolerance: **{}**, {}. "
                   "Its misses:\n\n",
                   results[best].reading.name, describe_reading(results[best].reading));
  return o + paper_agreement_md(results[best].agreement);
}

std::vector<Figure> paper_compare_figures(const std::vector<PaperComparison>& rows) {
  std::vector<Figure> out;
  for (int which = 0; which < 2; ++which) {
    const bool ov = which == 0;
    LinePlot p;
    p.title = ov ? "Overshoot: paper Table 3 vs twin (one marker per cell; colour: method, shape: scenario)"
                 : "Time to 80 % SOC: paper Table 3 vs twin (one marker per cell; colour: method, shape: scenario)";
    p.xlabel = ov ? "paper OV [mV], mean ± std of its 20 trials" : "paper t80 [s], mean ± std of its 20 trials";
    p.ylabel = ov ? "twin OV [mV], mean ± std of the trials" : "twin t80 [s], mean ± std of the trials";
    double lo = 1e300, hi = -1e300;
    // Issue 30 item 8: the scenario was not encoded, and the four cells of a
    // row sat on one filled marker. Now colour = method, shape = scenario,
    // open markers (overlapping cells stay visible as overlapping outlines).
    int method_index = 0;
    for (const char* m : kMethods) {
      const int color = method_index++;
      for (const auto& [scen, point] : {std::pair<const char*, int>{"S1", 6}, {"S3", 4}, {"S5", 8}}) {
      Series s{method_info(m).label + ", " + scen, {}, {}, {}, false, "points", {}};
      s.color = color;
      s.point = point;
      for (const auto& r : rows)
        if (r.trials > 0 && r.paper.method == m && r.paper.scenario == scen) {
          const double x = ov ? r.paper.ov_mv.mean : r.paper.t80_s.mean;
          const double y = ov ? r.ov_mv.mean : r.t80_s.mean;
          s.x.push_back(x);
          s.y.push_back(y);
          s.err.push_back(ov ? r.ov_mv.std : r.t80_s.std);
          s.xerr.push_back(ov ? r.paper.ov_mv.std : r.paper.t80_s.std);  // both sides' ± std
          lo = std::min({lo, x, y});
          hi = std::max({hi, x, y});
        }
      if (!s.x.empty()) p.series.push_back(s);
      }
    }
    if (p.series.empty()) continue;
    Series same{"twin = paper", {lo, hi}, {lo, hi}, {}, false, "lines", {}};
    same.color = 6;  // black: apart from the four methods' colours
    p.series.push_back(same);
    out.push_back({figure_stem(ov ? "paper_vs_twin_ov" : "paper_vs_twin_t80"), p});
  }
  return out;
}

}  // namespace krbms
