#include "krbms/report/reproduce_report.hpp"

#include <algorithm>
#include <fmt/format.h>
#include <map>
#include <tuple>

#include "krbms/report/experiment_figures.hpp"
#include "krbms/report/experiment_tables.hpp"
#include "krbms/report/fault_report.hpp"
#include "krbms/report/paper_compare.hpp"
#include "krbms/sim/builtin_cells.hpp"
#include "krbms/sim/methods.hpp"
#include "krbms/sim/text.hpp"
#include "krbms/study/stats.hpp"

namespace krbms {

namespace {

std::string configuration_md(const ReportInputs& in) {
  return fmt::format("- trials per (cell, scenario, method): {}{}\n- base seed: {} (seed schedule in grid/grid.json)\n"
                     "- cells: RW9, RW3, RW20, RW13 of the built-in cell set '{}' (A40); scenarios S1, S3, S5 of "
                     "the scenario set '{}' (A11)\n"
                     "- MPC tuned on held-out seeds: gain {}, rate limit {} A/s\n- wall time: {:.1f} s\n\n",
                     in.trials, in.quick ? " (--quick)" : "", in.base_seed, in.cell_set, in.scenario_set, in.tuning.gain,
                     in.tuning.rate_limit_a_per_s, in.seconds);
}

/// The embedded figure (figure_stem(name)) and its numbered caption, when it was drawn.
/// `alt` is a few words; `caption` two or three sentences saying what to look at.
std::string figure_md(const ReportInputs& in, const std::string& name, const std::string& alt, const std::string& caption) {
  const std::string stem = figure_stem(name);
  if (std::find(in.figures.begin(), in.figures.end(), "figures/" + stem + ".png") == in.figures.end()) return "";
  const std::string label = fmt::format("Figure {}", figure_number(name));
  return "![" + label + ": " + alt + "](figures/" + stem + ".png)\n\n*" + label + ".* " + caption + " (also figures/" +
         stem + ".svg)\n\n";
}

/// Each experiment's figure: its name in figure_order(), alt text and caption.
struct FigureText {
  std::string name, alt, caption;
};

std::string sweep_caption(const std::string& what) {
  return "K-R's mean correction |R| (left axis; the grey line is its clamp R_max = 0.5 A) and its overshoot "
         "reduction against K-only (right axis) as " + what + ", mean over cells with ± sd error bars. Where |R| sits "
         "at the clamp, K-R's correction is saturated and cannot grow with the error it is meant to cancel.";
}

std::string experiments_md(const ReportInputs& in) {
  const std::map<std::string, FigureText> figmap = {
      {"crosscell",
       {"crosscell", "cross-cell online vs frozen",
        "Mean overshoot over the trials of online K-R and of K-R whose read-out was trained offline on two other cells "
        "and then frozen, for every unseen test cell and scenario of the three splits. Where the two bars of a group "
        "have the same height, training on other cells loses nothing; the table above gives the paired difference "
        "and its p."}},
      {"mismatch",
       {"mismatch", "OV reduction vs mismatch",
        "Overshoot reduction of K-R against K-only (above the dashed zero line: K-R overshoots less) as the "
        "controllers' believed resistances are made lower than the plant's, one line per cell and scenario, each "
        "point a mean over the trials. Look at whether the lines rise with the mismatch: whether the learned "
        "correction pays off more the wronger the model."}},
      {"noise",
       {"noise", "OV reduction under 1x/2x/4x noise",
        "Overshoot reduction of K-R against K-only per base scenario with every sensor's noise sigma at x1, x2 and "
        "x4, mean over cells with ± sd error bars. A bar above zero means K-R overshoots less; compare the three bars "
        "of a scenario to see whether that survives more noise."}},
      {"drift",
       {"drift", "drift test",
        "Mean overshoot of K-only and K-R per base scenario without drift and with the plant's internal resistance "
        "ramping to +30 % over the charge (the controllers are not told), mean over cells with ± sd error bars. The "
        "rise from a method's no-drift bar to its +30 % bar is what the drift costs it."}},
      {"ablation",
       {"ablation", "ablation",
        "Mean overshoot per base scenario of K-only, of K-R without its cross features (KR_no_cross), without the "
        "SOH feature (KR_no_SOH), with ridge on the raw features instead of the reservoir (KR_linear), and of the full "
        "K-R (KR_full), mean over cells with ± sd error bars. A reduced variant as low as K-R shows that the part it "
        "drops is not what lowers the overshoot."}},
      {"residual",
       {"residual_acf", "residual autocorrelation, every cell",
        "Sample autocorrelation of K-R's causal residual eK at lags 1 to 60 s, one panel per cell and one line per "
        "scenario, with the white-noise band ±1.96/sqrt(N) as grey lines on both sides of zero. Lines far outside the band "
        "mean the residual is correlated in time rather than white; the table above counts the lags outside it."}},
      {"sohsweep", {"soh", "|R| and OV reduction vs SOH", sweep_caption("the state of health falls")}},
      {"tempsweep", {"temperature", "|R| and OV reduction vs ambient temperature", sweep_caption("the ambient temperature changes")}},
      {"robustness",
       {"robustness", "p95 overshoot per mismatch class and method",
        "p95 overshoot over every cell, scenario and trial of each mismatch class, per method, on a log axis with the "
        "5 mV goal dashed (15 mV in vbias-10mV, where the voltage sensor hides 10 mV: A47); a zero (the oracle, in "
        "every class, and the causal oracle but there) is drawn as a short bar at the 0.1 mV floor. Bars under the "
        "dashed line meet the overshoot half of the goal. The tick codes: " + robustness_codes_text() + "."}}};
  std::string r;
  for (const auto& x : *in.experiments) {
    const ExperimentOutput& e = output_of(x);
    r += "## " + e.title + "\n\nData: `" + e.name + "/`.\n\n" + experiment_table_md(x) + "\n";
    if (auto it = figmap.find(e.name); it != figmap.end())
      r += figure_md(in, it->second.name, it->second.alt, it->second.caption);
  }
  return r;
}

std::string faults_md(const ReportInputs& in) {
  const auto summary = summarize_faults(*in.faults);
  const auto goals = evaluate_safety_goals(*in.faults, summary);
  const FaultsConfig& c = in.faults->config;
  return "## Sensor faults and the safety supervisor (reduced campaign)\n\nData: `faults/` (faults.json, runs.csv, "
         "summary.csv, fuzz.csv). Rules, thresholds and sources: docs/safety.md. This is the reduced form (one trial "
         "per cell and scenario, 500 fuzz sequences per group); the full campaign is `krbms faults --out DIR` (20 "
         "trials per cell and scenario, 1e5 fuzz sequences per group).\n\n" +
         faults_table_md(*in.faults, summary, goals) + "\n" +
         figure_md(in, "faults", "the overshoot each sensor fault adds (reduced campaign)",
                   fmt::format("The overshoot each injected sensor fault adds: for every controller, its worst true "
                               "overshoot with the fault minus its worst without any fault, the largest over the "
                               "controllers; without (left bar) and with (right bar) the safety supervisor, on a log "
                               "axis where 0 mV is the short stub at 0.1 mV. It comes from the reduced "
                               "campaign ({} trial{} per cell and scenario, {} fuzz sequences per group), not from the "
                               "full `krbms faults` run. A supervisor bar lower than its neighbour "
                               "is overshoot the supervisor prevented.",
                               c.trials, c.trials == 1 ? "" : "s", c.fuzz_sequences));
}

std::string trajectory_md(const ReportInputs& in, const std::string& scen, const std::string& what) {
  return figure_md(in, "trajectory_" + scen, "one charge of RW9 in " + scen,
                   "One charge of RW9 in " + scen + " (" + what + "), trial 0, every method with the same sensor "
                   "noise; each method has its own colour, dash and width (the oracle widest, underneath). The second "
                   "panel is the true voltage minus 4.20 V in mV over the end of the charge: a line above zero is "
                   "overshoot, the OV of the tables. The lower panels show how each controller gets there: its "
                   "current, the heating, and the SOC reaching 80 %.");
}

}  // namespace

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

namespace {
/// Issue 31: what a measured RW cell says about the paper's twin, from the runs.
std::string real_cell_finding_md(const ReportInputs& in) {
  if (!in.real_cell_runs || in.grid_cell_r0_ohm.empty()) return "";
  double t80 = 0.0;
  std::size_t n = 0;
  for (const auto& r : *in.real_cell_runs)
    if (r.scenario == "S1" && r.method == "cccv") t80 += r.t80_s, ++n;
  double paper = 0.0;
  std::size_t m = 0;
  for (const auto& p : paper_table3())
    if (p.scenario == "S1" && p.method == "cccv") paper += p.t80_s.mean, ++m;
  if (!n || !m) return "";
  t80 /= static_cast<double>(n);
  paper /= static_cast<double>(m);
  const auto [lo, hi] = std::minmax_element(in.grid_cell_r0_ohm.begin(), in.grid_cell_r0_ohm.end());
  const std::string first = "**What a measured cell says about the paper's twin.** CC-CV at 1 C (S1) reaches 80 % SOC in " +
         printf_number("%.0f", t80) + " s on RW26 against the " + printf_number("%.0f", paper) +
         " s the paper reports for each of its four cells: with RW26's measured R0 of " +
         printf_number("%.1f", in.real_cell_r0_ohm * 1e3) + " mOhm (25 degC, fresh) the charge leaves 1 C for the " +
         "4.20 V limit before 80 % SOC; the paper's " + printf_number("%.0f", paper) +
         " s is the CC phase alone (SOC 0.1 to 0.8 at 1 C takes 2520 s), so its cells never reach 4.20 V below 80 % SOC.";
  if (in.cell_set != kPaperFitCellSet) return first + "\n\n";
  return first + " The main grid's cells (paper-fit), fitted to reproduce the paper's model-only rows, have R0 " +
         printf_number("%.1f", *lo * 1e3) + "-" + printf_number("%.1f", *hi * 1e3) + " mOhm: " +
         printf_number("%.0f", in.real_cell_r0_ohm / *hi) + "-" + printf_number("%.0f", in.real_cell_r0_ohm / *lo) +
         " times less than the measured RW cell. The paper's twin therefore is not a realistic RW cell (a finding about "
         "the paper, issue 31; RW26 is a sibling of its cells, docs/nasa.md).\n\n";
}
}  // namespace

std::string report_md(const ReportInputs& in) {
  std::string r = "# krbms reproduction of Pasupuleti (2026), K-R charging control\n\n";
  r += "Paper: R. Pasupuleti, \"Causally Consistent Residual Learning for Lithium-Ion Batteries: Aging Compensation "
       "Without Parameter Re-Identification, Validated on Unseen NASA Randomized-Usage Cells\", Research Square, 2026, "
       "doi:10.21203/rs.3.rs-9454069/v1.\n\n";
  r += "Every number below was computed by `krbms reproduce` from the data in this folder; every verdict is decided by "
       "code (`evaluate_claims`, src/study/claims.cpp) from the tables it cites. The twin's open choices are in "
       "docs/assumptions.md.\n\n## Configuration\n\n";
  r += configuration_md(in);
  r += "## Headline: every method against the oracle bound\n\n" + headline_md(*in.grid_runs) + "\n";
  if (in.experiments)
    if (const RobustnessResult* rob = find_result<RobustnessResult>(*in.experiments))
      r += recommended_summary_md(*rob) + "\n";
  r += "## Claims of the paper, tested\n\n" + claims_md(*in.claims) + "\n";
  if (!in.paper.empty()) r += paper_effects_md(paper_effects(in.paper)) + "\n";
  if (in.other_claims) {
    r += "## Claim verdicts on the two cell sets\n\nThe same claims, decided the same way, with the built-in cells of the "
         "set '" + in.other_cell_set + "', " + std::to_string(in.other_trials) + " trials per (cell, scenario, method) "
         "(its complete results: `cells_" + in.other_cell_set + "/`).\n\n"
         "| id | " + in.cell_set + " | " + in.other_cell_set + " | |\n|---|---|---|---|\n";
    for (const Claim& c : *in.claims)
      for (const Claim& o : *in.other_claims)
        if (o.id == c.id)
          r += "| " + c.id + " | " + c.verdict + " | " + o.verdict + " | " + (c.verdict == o.verdict ? "" : "differs") + " |\n";
    r += "\n";
  }
  const std::string& table = in.grid_table_md;
  r += "## Main grid (paper Table 3 shape)\n\n" + table.substr(table.find('\n') + 1) + "\n";
  if (!in.paper.empty()) {
    r += "## Paper vs twin, row by row (Table 3)\n\nThe paper's mean ± std over 20 trials beside the twin's (same "
         "cell, scenario and method); Δ = twin − paper. A row is *fitted* when the cell set's unpublished values "
         "were fitted to it (`krbms fit-paper`), *predicted* otherwise.\n\n" +
         paper_compare_short_md(in.paper) + "\n" + paper_agreement_md(paper_agreement(in.paper)) + "\n" +
         figure_md(in, "paper_vs_twin_ov", "overshoot, paper vs twin",
                   "Each marker is one cell and scenario of one method: the paper's Table 3 mean overshoot across, the "
                   "twin's up, each with its ± std as error bars. Markers on the line twin = paper are reproduced; "
                   "markers below it are where the twin overshoots less than the paper reports.") +
         figure_md(in, "paper_vs_twin_t80", "time to 80 % SOC, paper vs twin",
                   "The same comparison for the time to 80 % SOC: the paper's mean across, the twin's up, ± std as "
                   "error bars. A method whose markers sit off the line as a group charges faster or slower in the twin "
                   "than in the paper.") +
         "Every row:\n\n" + paper_compare_md(in.paper) + "\n";
  }
  r += trajectory_md(in, "S1", "standard: 25 °C, fresh, 15 % resistance mismatch, 1 C") +
       trajectory_md(in, "S3", "cold start: 5 °C, 25 % mismatch, 0.5 C") +
       trajectory_md(in, "S5", "aged: SOH 0.80, 35 % mismatch, 1 C");
  if (!in.real_cell_table_md.empty()) {
    const std::string& t = in.real_cell_table_md;
    r += "## On a real cell: RW26\n\nThe main grid's methods, parameters and seeds on the built-in cell RW26, calibrated "
         "from NASA's measured RW26 file (a sibling of the paper's cells, run at 40 degC; docs/nasa.md: its twin is "
         "validated against held-out measured voltage). The controllers' belief is that cell's own calibration, "
         "mismatched as every scenario says; a scenario whose SOH lies outside RW26's measured range (0.87-1.03: S5's "
         "0.80) is not run. Data: `realcell/`.\n\n" +
         real_cell_finding_md(in) + t.substr(t.find('\n') + 1) + "\n";
  }
  r += experiments_md(in);
  if (in.faults) r += faults_md(in);
  r += "## Files\n\n- `grid/`: runs.csv, summary.csv, tests.csv, grid.json, table.md\n- `realcell/`: the same for RW26\n- one folder per experiment in "
       "the same conventions\n- `claims.json`: the verdicts with the rows behind them\n- `figures/`: PNG + SVG, "
       "with the data and gnuplot script of each\n";
  if (in.faults) r += "- `faults/`: the reduced sensor-fault campaign (faults.json with one record per charge)\n";
  return r;
}

}  // namespace krbms
