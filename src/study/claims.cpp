#include "krbms/study/claims.hpp"

#include <algorithm>
#include <cmath>
#include <fmt/format.h>
#include <map>

#include "krbms/sim/text.hpp"

namespace krbms {

namespace {

constexpr double kStrongP = 1e-3;  // the paper's significance level for its main claims

/// The cases of one claim as they are decided.
struct Evidence {
  std::vector<EvidenceRow> rows;
  void add(bool ok, std::string line, EvidenceRow row) {
    row.supports = ok;
    row.line = std::move(line);
    rows.push_back(std::move(row));
  }
};

EvidenceRow row_of(const std::string& table, const std::string& cell, const std::string& scenario) {
  EvidenceRow r;
  r.table = table;
  r.cell = cell;
  r.scenario = scenario;
  return r;
}

Claim make_claim(const std::string& id, const std::string& claim, Evidence e, const std::string& rule) {
  int yes = 0;
  std::string text;
  for (const auto& r : e.rows) {
    yes += r.supports;
    text += (text.empty() ? "" : "; ") + r.line + (r.supports ? "" : " ✗");
  }
  const int total = static_cast<int>(e.rows.size());
  Claim c;
  c.id = id;
  c.claim = claim;
  c.verdict = verdict_of(yes, total);
  c.evidence = fmt::format("{} of {} cases meet the rule ({}). {}", yes, total, rule, text);
  c.rows = std::move(e.rows);
  return c;
}

Claim not_run(const std::string& id, const std::string& claim, const std::string& why) {
  Claim c;
  c.id = id;
  c.claim = claim;
  c.verdict = "not tested";
  c.evidence = why;
  c.ran = false;
  return c;
}

/// K-R vs K-only on `metric` in the main grid's S3 and S5, per cell.
template <class Ok, class Line>
Evidence main_rows(const MainGridTests& g, const std::string& metric, Ok ok, Line line) {
  Evidence e;
  for (const auto& cell : g.cells)
    for (const char* s : {"S3", "S5"})
      if (const TestRow* t = find_test(g.tests, cell, s, "kr", "konly", metric)) {
        EvidenceRow r = row_of("grid/tests.csv", cell, s);
        r.method_a = "kr";
        r.method_b = "konly";
        r.metric = metric;
        r.mean_diff = t->t.mean_diff;
        r.p = t->t.p;
        e.add(ok(t->t), cell + " " + s + ": " + line(t->t), r);
      }
  return e;
}

/// K-R vs K-only OV at the sweep's top level in S3 and S5 (C8, C9).
Evidence survives(const SweepResult& x, double top_level, const std::string& table) {
  Evidence e;
  for (const auto& row : x.rows) {
    if (row.level != top_level || (row.base_scenario != "S3" && row.base_scenario != "S5")) continue;
    const double d = row.ov_diff_mV, p = row.ov_p;
    EvidenceRow r = row_of(table, row.cell, row.scenario);
    r.ov_diff_mV = d;
    r.p = p;
    e.add(d < 0 && p < kStrongP, fmt::format("{} {}: ΔOV {:+.1f} mV, p {}", row.cell, row.base_scenario, d, format_p(p)),
          r);
  }
  return e;
}

/// C10 and C10t: one gate arm of the gating rows.
Evidence gate_evidence(const GatingResult& g, GateArm GatingRow::*arm, const std::string& k) {
  Evidence e;
  for (const auto& row : g.rows) {
    const GateArm& a = row.*arm;
    EvidenceRow r = row_of("gating/table.md", row.cell, row.scenario);
    if (row.scenario == "S1") {
      const double dt = a.t80_s - row.t80_konly_s;
      r.t80_diff_s = dt;
      e.add(std::fabs(dt) <= 0.01 * row.t80_konly_s,
            fmt::format("{} S1: {} t80 {:+.0f} s vs K-only (regression removed?)", row.cell, k, dt), r);
    } else {
      const double d = a.vs_konly_ov_diff_mV, p = a.vs_konly_ov_p;
      const double kr_d = row.ov_kr_mV - row.ov_konly_mV;
      r.ov_diff_mV = d;
      r.p = p;
      e.add(d < 0 && p < kStrongP && d <= 0.5 * kr_d,
            fmt::format("{} {}: {} ΔOV {:+.1f} mV vs K-R's {:+.1f} (p {})", row.cell, row.scenario, k, d, kr_d,
                        format_p(p)),
            r);
    }
  }
  return e;
}

const char* const kGateRule =
    "S1: gated t80 within 1 % of K-only; S3/S5: gated keeps at least half of K-R's OV reduction, p < 1e-3";

}  // namespace

std::string verdict_of(int yes, int total) {
  if (total == 0) return "not tested";
  if (yes == total) return "supported";
  if (yes == 0) return "not supported";
  return "mixed";
}

MainGridTests main_grid_tests(const GridConfig& grid, const std::vector<RunRecord>& runs) {
  MainGridTests g;
  for (const auto& c : grid.cells) g.cells.push_back(c.name);
  g.tests = paired_tests(runs, grid);
  return g;
}

Claim claim_c1(const MainGridTests& g) {
  return make_claim(
      "C1", "K-R lowers overshoot against K-only in the cold (S3) and aged (S5) scenarios with p < 1e-3",
      main_rows(g, "ov_mV", [](const PairedTest& t) { return t.mean_diff < 0 && t.p < kStrongP; },
                [](const PairedTest& t) { return fmt::format("ΔOV {:+.1f} mV, p {}", t.mean_diff, format_p(t.p)); }),
      "K-R − K-only OV < 0 with p < 1e-3");
}

Claim claim_c2(const MainGridTests& g) {
  return make_claim(
      "C2", "... at the cost of a longer t80",
      main_rows(g, "t80_s", [](const PairedTest& t) { return t.mean_diff > 0 && t.p < kStrongP; },
                [](const PairedTest& t) {
                  return fmt::format("Δt80 {:+.0f} s ({:+.1f} %), p {}", t.mean_diff, t.rel_change_pct, format_p(t.p));
                }),
      "K-R − K-only t80 > 0 with p < 1e-3");
}

Claim claim_c3(const MainGridTests& g) {
  // Over-correction in S1: slower with no material overshoot benefit.
  Evidence e;
  for (const auto& cell : g.cells) {
    const TestRow* t80 = find_test(g.tests, cell, "S1", "kr", "konly", "t80_s");
    const TestRow* ov = find_test(g.tests, cell, "S1", "kr", "konly", "ov_mV");
    if (!t80 || !ov) continue;
    const bool slower = t80->t.mean_diff > 0 && t80->t.p < kStrongP;
    const bool no_benefit = !(ov->t.mean_diff < -0.1 * ov->t.mean_b && ov->t.p < kStrongP);
    EvidenceRow r = row_of("grid/tests.csv", cell, "S1");
    r.t80_diff_s = t80->t.mean_diff;
    r.t80_p = t80->t.p;
    r.ov_diff_mV = ov->t.mean_diff;
    r.ov_p = ov->t.p;
    e.add(slower && no_benefit,
          fmt::format("{} S1: Δt80 {:+.0f} s (p {}), ΔOV {:+.1f} mV of {:.1f} (p {})", cell, t80->t.mean_diff,
                      format_p(t80->t.p), ov->t.mean_diff, ov->t.mean_b, format_p(ov->t.p)),
          r);
  }
  return make_claim("C3", "K-R over-corrects in fresh cells at moderate temperature (S1)", e,
                    "in S1 K-R is slower (p < 1e-3) without lowering OV by 10 % or more at p < 1e-3");
}

Claim claim_c4(const ResidualResult* res) {
  const char* claim = "The K-step residual eK is strongly autocorrelated";
  if (!res) return not_run("C4", claim, "residual experiment not run");
  Evidence e;
  for (const auto& row : res->rows) {
    const double l1 = row.acf.at(1), l60 = row.acf.at(60), band = row.band;
    EvidenceRow r = row_of("residual/table.md", row.cell, row.scenario);
    r.lag1 = l1;
    r.lag60 = l60;
    r.band = band;
    e.add(l1 > 0.5 && std::fabs(l60) > band,
          fmt::format("{} {}: lag-1 {:.2f}, lag-60 {:.2f}, band {:.3f}", row.cell, row.scenario, l1, l60, band), r);
  }
  return make_claim("C4", claim, e, "lag-1 ACF > 0.5 and |lag-60 ACF| outside the white-noise band");
}

Claim claim_c5(const AblationResult* a) {
  const char* claim = "KR_linear matches KR_full";
  if (!a) return not_run("C5", claim, "ablation experiment not run");
  Evidence e;
  for (const auto& row : a->rows) {
    const double d = row.kr_vs_linear_ov_diff_mV.value_or(std::nan("")), full = row.ov_mV.kr;
    const double dt = row.kr_vs_linear_t80_diff_s.value_or(std::nan("")), t80 = row.t80_s.kr;
    EvidenceRow r = row_of("ablation/tests.csv", row.cell, row.scenario);
    r.ov_diff_mV = d;
    r.t80_diff_s = dt;
    e.add(std::fabs(d) <= std::max(2.0, 0.05 * full) && std::fabs(dt) <= 0.01 * t80,
          fmt::format("{} {}: OV full − linear {:+.2f} mV (p {}), t80 {:+.0f} s", row.cell, row.scenario, d,
                      format_p(row.kr_vs_linear_ov_p.value_or(std::nan(""))), dt),
          r);
  }
  return make_claim("C5", claim, e, "|OV difference| <= max(2 mV, 5 % of KR_full) and |t80 difference| <= 1 %");
}

Claim claim_c6(const CrosscellResult* x) {
  const char* claim = "Frozen cross-cell weights lose little against online training";
  if (!x) return not_run("C6", claim, "crosscell not run");
  Evidence e;
  for (const auto& sp : x->splits)
    for (const auto& row : sp.rows) {
      const double online = row.ov_b_mV, frozen = row.ov_a_mV;
      EvidenceRow r = row_of("crosscell/split" + std::to_string(sp.split) + "/tests.csv", row.cell, row.scenario);
      r.ov_online_mV = online;
      r.ov_frozen_mV = frozen;
      e.add(frozen - online <= std::max(2.0, 0.10 * online),
            fmt::format("split {} {} {}: online {:.1f}, frozen {:.1f} mV (p {})", sp.split, row.cell, row.scenario,
                        online, frozen, format_p(row.ov_p)),
            r);
    }
  return make_claim("C6", claim, e, "frozen OV − online OV <= max(2 mV, 10 % of online OV)");
}

Claim claim_c7(const MismatchResult* m) {
  const char* claim = "The benefit of K-R over K-only grows with the mismatch";
  if (!m) return not_run("C7", claim, "mismatch not run");
  std::map<std::pair<std::string, std::string>, std::map<double, double>> red;  // (cell, base) -> level -> reduction
  for (const auto& row : m->rows) red[{row.cell, row.base_scenario}][row.level] = -row.ov_diff_mV;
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
          row_of("mismatch/table.md", key.first, key.second));
  }
  return make_claim("C7", claim, e, "OV reduction (K-only − K-R) strictly increasing over 10 → 25 → 50 % mismatch");
}

Claim claim_c8(const NoiseResult* n) {
  const char* claim = "The benefit survives 4x sensor noise";
  if (!n) return not_run("C8", claim, "noise not run");
  return make_claim("C8", claim, survives(*n, kNoiseTopScale, "noise/tests.csv"),
                    "K-R − K-only OV < 0 with p < 1e-3 in S3 and S5");
}

Claim claim_c9(const DriftResult* d) {
  const char* claim = "The benefit survives a +30 % mid-charge R_int drift";
  if (!d) return not_run("C9", claim, "drift not run");
  return make_claim("C9", claim, survives(*d, kDriftTopFrac, "drift/tests.csv"),
                    "K-R − K-only OV < 0 with p < 1e-3 in S3 and S5");
}

Claim claim_c10(const GatingResult* g) {
  if (!g) return not_run("C10", "Gating removes the fresh-cell regression", "gating not run");
  return make_claim("C10", "Gating removes the fresh-cell regression without losing the cold/aged benefit",
                    gate_evidence(*g, &GatingRow::gated, "gated"), kGateRule);
}

Claim claim_c10t(const GatingResult& g) {
  return make_claim("C10t",
                    "Gating (tuned on held-out seeds and cells) removes the fresh-cell regression without losing the "
                    "cold/aged benefit",
                    gate_evidence(g, &GatingRow::tuned, "tuned"), kGateRule);
}

std::vector<Claim> evaluate_claims(const GridConfig& grid, const std::vector<RunRecord>& grid_runs,
                                   const std::vector<ExperimentResult>& exps) {
  const MainGridTests g = main_grid_tests(grid, grid_runs);
  std::vector<Claim> out = {claim_c1(g),
                            claim_c2(g),
                            claim_c3(g),
                            claim_c4(find_result<ResidualResult>(exps)),
                            claim_c5(find_result<AblationResult>(exps)),
                            claim_c6(find_result<CrosscellResult>(exps)),
                            claim_c7(find_result<MismatchResult>(exps)),
                            claim_c8(find_result<NoiseResult>(exps)),
                            claim_c9(find_result<DriftResult>(exps)),
                            claim_c10(find_result<GatingResult>(exps))};
  if (const GatingResult* gating = find_result<GatingResult>(exps)) out.push_back(claim_c10t(*gating));
  return out;
}

}  // namespace krbms
