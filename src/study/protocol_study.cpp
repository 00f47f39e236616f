#include "krbms/study/protocol_study.hpp"

#include <algorithm>
#include <cmath>

#include "krbms/study/paper_results.hpp"

namespace krbms {

namespace {

}  // namespace

const std::vector<ProtocolCandidate>& protocol_candidates() {
  static const std::vector<ProtocolCandidate> c = {
      {"soc", "to 80 % SOC; past it while above 4.20 V, until V falls back or the current < C/20 (chosen)", StopRule::kSoc, 0.05,
       14400.0},
      {"soc_hard", "to 80 % SOC, whatever the voltage (metrics up to t80)", StopRule::kSocHard, 0.05, 14400.0},
      {"taper_c20", "until the current < C/20 (from 50 % SOC on)", StopRule::kTaper, 0.05, 14400.0},
      {"taper_c10", "until the current < C/10 (from 50 % SOC on)", StopRule::kTaper, 0.10, 14400.0},
      {"fixed", "fixed window 2 h / 3 h / 2 h (S1 / S3 / S5), the same for every method", StopRule::kHorizon, 0.05,
       0.0},
      {"cap_3800", "to 80 % SOC as 'soc', every charge capped at 3 800 s", StopRule::kSoc, 0.05, 3800.0},
  };
  return c;
}

ProtocolStudy run_protocol_study(const std::vector<CellParams>& cells, std::uint64_t trials, std::uint64_t base_seed,
                                 unsigned threads, const Progress& progress) {
  ProtocolStudy out;
  const std::vector<std::string> methods = {"cccv", "konly"};
  const auto& cands = protocol_candidates();
  const auto& fixed = builtin_scenarios(kFixedWindowScenarioSet);
  for (std::size_t ci = 0; ci < cands.size(); ++ci) {
    const ProtocolCandidate& cand = cands[ci];
    GridConfig g;
    g.cells = cells;
    g.methods = methods;
    g.trials = trials;
    g.base_seed = base_seed;
    g.threads = threads;
    for (std::size_t k = 0; k < builtin_scenarios().size(); ++k) {
      Scenario s = builtin_scenarios()[k];
      s.stop = cand.stop;
      s.stop_current_c_rate = cand.stop_current_c_rate;
      s.horizon_s = cand.horizon_s > 0 ? cand.horizon_s : fixed[k].horizon_s;
      g.scenarios.push_back(s);
    }
    const std::vector<RunRecord> runs = run_grid(g, Progress{}, nullptr);
    if (progress) progress(ci + 1, cands.size());
    ProtocolStudy::Score score{cand.name, 0.0, 0.0, 0};
    int n_rel = 0;
    for (const auto& sc : g.scenarios)
      for (const auto& m : methods) {
        ProtocolStudyRow row;
        row.candidate = cand.name;
        row.scenario = sc.id;
        row.method = m;
        row.rmse_min_mv = 1e300;
        double n = 0;
        for (const auto& c : cells) {
          double ov = 0, rmse = 0, k = 0;
          for (const auto& r : runs)
            if (r.cell == c.name && r.scenario == sc.id && r.method == m) {
              row.t80_s += r.t80_s;
              ov += r.ov_mv;
              rmse += r.rmse_mv;
              ++k;
              if (r.ended_rising) ++row.ended_rising;
            }
          if (k == 0) continue;
          row.ov_mv += ov;
          row.rmse_mv += rmse;
          n += k;
          row.ov_max_mv = std::max(row.ov_max_mv, ov / k);
          row.rmse_min_mv = std::min(row.rmse_min_mv, rmse / k);
          row.rmse_max_mv = std::max(row.rmse_max_mv, rmse / k);
          for (const PaperRow& p : paper_table3())
            if (p.cell == c.name && p.scenario == sc.id && p.method == m) {
              const double rel = (rmse / k - p.rmse_mv.mean) / p.rmse_mv.mean;
              score.rmse_rel_rms += rel * rel;
              ++n_rel;
            }
        }
        if (n > 0) {
          row.t80_s /= n;
          row.ov_mv /= n;
          row.rmse_mv /= n;
        }
        double pn = 0;
        for (const PaperRow& p : paper_table3())
          if (p.scenario == sc.id && p.method == m) {
            row.paper_t80_s += p.t80_s.mean;
            row.paper_ov_mv += p.ov_mv.mean;
            row.paper_rmse_mv += p.rmse_mv.mean;
            ++pn;
          }
        if (pn > 0) {
          row.paper_t80_s /= pn;
          row.paper_ov_mv /= pn;
          row.paper_rmse_mv /= pn;
        }
        if (m == "cccv") score.cccv_ov_max_mv = std::max(score.cccv_ov_max_mv, row.ov_max_mv);
        score.ended_rising += row.ended_rising;
        out.rows.push_back(row);
      }
    score.rmse_rel_rms = n_rel > 0 ? std::sqrt(score.rmse_rel_rms / n_rel) : 0.0;
    out.scores.push_back(score);
  }
  return out;
}

}  // namespace krbms
