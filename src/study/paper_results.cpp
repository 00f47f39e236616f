#include "krbms/study/paper_results.hpp"

#include <algorithm>
#include <cmath>

#include "krbms/study/stats.hpp"

namespace krbms {

const std::vector<PaperRow>& paper_table3() {
  // Pasupuleti 2026, Table 3 (../shared/spec/paper-results.md): t80 [s] / OV [mV] / RMSE [mV], mean and std.
  static const std::vector<PaperRow> rows = {
      {"S1", "cccv", "RW9", {2519, 0}, {0.0, 0.0}, {252.1, 0.2}},
      {"S1", "cccv", "RW3", {2519, 0}, {0.0, 0.0}, {265.4, 0.3}},
      {"S1", "cccv", "RW20", {2519, 0}, {0.0, 0.0}, {252.1, 0.2}},
      {"S1", "cccv", "RW13", {2519, 0}, {0.0, 0.0}, {246.7, 0.2}},
      {"S1", "mpc", "RW9", {1682, 0}, {14.7, 1.3}, {135.5, 0.0}},
      {"S1", "mpc", "RW3", {1682, 0}, {14.2, 1.3}, {147.9, 0.0}},
      {"S1", "mpc", "RW20", {1682, 0}, {14.7, 1.5}, {135.8, 0.0}},
      {"S1", "mpc", "RW13", {1683, 0}, {15.3, 2.0}, {131.4, 0.0}},
      {"S1", "konly", "RW9", {1680, 0}, {24.7, 2.5}, {134.9, 0.0}},
      {"S1", "konly", "RW3", {1680, 0}, {24.3, 3.0}, {147.4, 0.0}},
      {"S1", "konly", "RW20", {1680, 0}, {23.6, 1.8}, {135.2, 0.0}},
      {"S1", "konly", "RW13", {1680, 0}, {24.2, 2.1}, {130.8, 0.0}},
      {"S1", "kr", "RW9", {1733, 1}, {18.3, 3.0}, {144.4, 0.1}},
      {"S1", "kr", "RW3", {1754, 1}, {17.9, 2.6}, {159.1, 0.1}},
      {"S1", "kr", "RW20", {1729, 1}, {18.0, 2.5}, {144.1, 0.2}},
      {"S1", "kr", "RW13", {1737, 2}, {17.9, 2.9}, {140.5, 0.2}},
      {"S3", "cccv", "RW9", {3800, 0}, {0.0, 0.0}, {284.8, 0.0}},
      {"S3", "cccv", "RW3", {3800, 0}, {0.0, 0.0}, {303.6, 0.0}},
      {"S3", "cccv", "RW20", {3800, 0}, {0.0, 0.0}, {285.3, 0.0}},
      {"S3", "cccv", "RW13", {3800, 0}, {0.0, 0.0}, {277.9, 0.0}},
      {"S3", "mpc", "RW9", {1986, 1}, {64.6, 2.2}, {36.1, 0.2}},
      {"S3", "mpc", "RW3", {1914, 1}, {65.6, 3.4}, {45.3, 0.4}},
      {"S3", "mpc", "RW20", {1970, 1}, {64.8, 2.6}, {35.6, 0.2}},
      {"S3", "mpc", "RW13", {2006, 1}, {64.0, 3.7}, {34.0, 0.2}},
      {"S3", "konly", "RW9", {1680, 0}, {218.0, 2.2}, {118.0, 0.0}},
      {"S3", "konly", "RW3", {1680, 0}, {217.6, 2.2}, {124.1, 0.0}},
      {"S3", "konly", "RW20", {1680, 0}, {217.5, 2.4}, {120.5, 0.0}},
      {"S3", "konly", "RW13", {1680, 0}, {218.3, 2.4}, {114.3, 0.0}},
      {"S3", "kr", "RW9", {1996, 0}, {183.8, 2.2}, {89.7, 0.1}},
      {"S3", "kr", "RW3", {2014, 0}, {181.1, 2.2}, {100.0, 0.1}},
      {"S3", "kr", "RW20", {1992, 1}, {184.3, 1.7}, {90.8, 0.1}},
      {"S3", "kr", "RW13", {1999, 0}, {183.1, 2.2}, {86.0, 0.1}},
      {"S5", "cccv", "RW9", {2015, 0}, {0.0, 0.0}, {233.4, 0.2}},
      {"S5", "cccv", "RW3", {2015, 0}, {0.0, 0.0}, {247.5, 0.2}},
      {"S5", "cccv", "RW20", {2015, 0}, {0.0, 0.0}, {233.3, 0.2}},
      {"S5", "cccv", "RW13", {2015, 0}, {0.0, 0.0}, {228.1, 0.2}},
      {"S5", "mpc", "RW9", {1353, 0}, {21.7, 2.2}, {102.4, 0.0}},
      {"S5", "mpc", "RW3", {1348, 0}, {21.4, 2.2}, {113.8, 0.0}},
      {"S5", "mpc", "RW20", {1352, 0}, {20.9, 1.9}, {102.4, 0.1}},
      {"S5", "mpc", "RW13", {1356, 0}, {21.0, 2.3}, {98.8, 0.1}},
      {"S5", "konly", "RW9", {1344, 0}, {97.7, 1.8}, {112.3, 0.0}},
      {"S5", "konly", "RW3", {1344, 0}, {97.7, 2.0}, {123.9, 0.0}},
      {"S5", "konly", "RW20", {1344, 0}, {97.5, 2.1}, {113.0, 0.0}},
      {"S5", "konly", "RW13", {1344, 0}, {97.5, 1.3}, {108.2, 0.0}},
      {"S5", "kr", "RW9", {1596, 0}, {69.0, 2.0}, {133.2, 0.0}},
      {"S5", "kr", "RW3", {1610, 0}, {68.3, 2.8}, {147.3, 0.0}},
      {"S5", "kr", "RW20", {1593, 0}, {69.7, 1.7}, {133.2, 0.0}},
      {"S5", "kr", "RW13", {1598, 0}, {68.8, 2.3}, {129.3, 0.0}},
  };
  return rows;
}

std::vector<PaperComparison> compare_with_paper(const std::vector<RunRecord>& runs, bool fitted_cells) {
  std::vector<PaperComparison> out;
  for (const PaperRow& p : paper_table3()) {
    PaperComparison c;
    c.paper = p;
    c.fitted = fitted_cells && paper_row_is_model_only(p.method);
    std::vector<double> t, o, r;
    for (const RunRecord& x : runs)
      if (x.cell == p.cell && x.scenario == p.scenario && x.method == p.method) {
        t.push_back(x.t80_s);
        o.push_back(x.ov_mv);
        r.push_back(x.rmse_mv);
      }
    c.trials = t.size();
    auto stat = [](const std::vector<double>& v) {
      PaperStat s;  // 0 +- 0 without runs; std 0 for a single trial
      if (v.empty()) return s;
      const Summary x = summarize(v);
      s.mean = x.mean;
      s.std = v.size() > 1 ? x.std : 0.0;
      return s;
    };
    c.t80_s = stat(t);
    c.ov_mv = stat(o);
    c.rmse_mv = stat(r);
    out.push_back(c);
  }
  return out;
}

bool paper_row_is_model_only(const std::string& method) { return method == "cccv" || method == "konly"; }

std::vector<PaperEffect> paper_effects(const std::vector<PaperComparison>& rows) {
  struct Want {
    const char *claim, *scenario, *metric;
  };
  static const Want kWant[] = {{"C1", "S3", "ov_mV"}, {"C1", "S5", "ov_mV"}, {"C2", "S3", "t80_s"},
                               {"C2", "S5", "t80_s"}, {"C3", "S1", "t80_s"}, {"C3", "S1", "ov_mV"}};
  auto value = [](const PaperComparison& r, bool paper, const std::string& metric) {
    const PaperStat& s = metric == "ov_mV" ? (paper ? r.paper.ov_mv : r.ov_mv) : (paper ? r.paper.t80_s : r.t80_s);
    return s.mean;
  };
  std::vector<PaperEffect> out;
  for (const Want& w : kWant) {
    PaperEffect e{w.claim, w.scenario, w.metric};
    for (const PaperComparison& kr : rows) {
      if (kr.trials == 0 || kr.paper.method != "kr" || kr.paper.scenario != w.scenario) continue;
      const PaperComparison* ko = nullptr;
      for (const PaperComparison& r : rows)
        if (r.trials > 0 && r.paper.method == "konly" && r.paper.scenario == w.scenario && r.paper.cell == kr.paper.cell) ko = &r;
      if (!ko) continue;
      e.paper_diff += value(kr, true, w.metric) - value(*ko, true, w.metric);
      e.paper_base += value(*ko, true, w.metric);
      e.twin_diff += value(kr, false, w.metric) - value(*ko, false, w.metric);
      e.twin_base += value(*ko, false, w.metric);
      ++e.cells;
    }
    if (e.cells == 0) continue;
    const double n = static_cast<double>(e.cells);
    e.paper_diff /= n, e.paper_base /= n, e.twin_diff /= n, e.twin_base /= n;
    out.push_back(e);
  }
  return out;
}

PaperAgreement paper_agreement(const std::vector<PaperComparison>& rows, const PaperTolerance& tol) {
  PaperAgreement a;
  for (const PaperComparison& r : rows) {
    if (r.trials == 0) continue;
    auto add = [&](const char* metric, double paper, double twin, double tolerance) {
      PaperNumber n{r.paper.scenario, r.paper.method, r.paper.cell, metric, r.fitted, paper, twin, tolerance, false};
      n.within = std::fabs(twin - paper) <= tolerance;  // NaN: not within
      a.within += n.within;
      (r.fitted ? a.fitted : a.predicted) += 1;
      (r.fitted ? a.fitted_within : a.predicted_within) += n.within;
      a.numbers.push_back(std::move(n));
    };
    const double p_t = r.paper.t80_s.mean, p_o = r.paper.ov_mv.mean, p_r = r.paper.rmse_mv.mean;
    add("t80", p_t, r.t80_s.mean, tol.t80_rel * std::fabs(p_t));
    add("OV", p_o, r.ov_mv.mean, std::max(tol.ov_abs_mv, tol.ov_rel * std::fabs(p_o)));
    add("RMSE", p_r, r.rmse_mv.mean, std::max(tol.rmse_abs_mv, tol.rmse_rel * std::fabs(p_r)));
  }
  return a;
}

}  // namespace krbms
