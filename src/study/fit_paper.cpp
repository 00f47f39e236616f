#include "krbms/study/fit_paper.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <nlopt.hpp>

#include "krbms/sim/error.hpp"
#include "krbms/sim/schema.hpp"
#include "krbms/sim/simulate.hpp"
#include "krbms/sim/text.hpp"
#include "krbms/study/paper_results.hpp"
#include "krbms/study/parallel.hpp"

namespace krbms {

const std::array<const char*, kPaperFitParams> kPaperFitNames = {"r0_ohm", "r1_ohm", "tau1_s",
                                                                 "r2_ohm", "tau2_s", "heat_capacity_j_per_k"};

namespace {

// Physical bounds for an LCO 18650 (docs/assumptions.md A40): R0 from a few
// mOhm (a new power cell) to 0.4 Ohm (NASA's RW26 measures 0.12 Ohm at
// 38 degC); R1, R2 alike; tau1 from 1 s to 5 min and tau2 from 1 min to
// ~3 h (the fast and slow diffusion poles of 2-RC fits, Chen & Rincon-Mora
// 2006; Hu, Li & Peng 2012); m*cp for 45 g at 450-2000 J/(kg K) (Maleki et
// al. 1999 measure 830-1000 for LCO cells).
constexpr std::array<double, kPaperFitParams> kLower = {0.005, 0.001, 1.0, 0.001, 60.0, 20.0};
constexpr std::array<double, kPaperFitParams> kUpper = {0.4, 0.4, 300.0, 0.4, 10000.0, 90.0};
// Weights: a residual is (twin - paper) / max(paper std, floor).
constexpr double kFloorT80S = 10.0, kFloorOvMv = 2.0, kFloorRmseMv = 2.0;

struct Objective {
  const CellParams* cell;
  const std::vector<PaperFitTarget>* targets;
  const PaperFitOptions* opt;
  int evaluations = 0;
  nlopt::opt* solver = nullptr;  ///< the optimizer running, stopped when a charge fails
  std::string failure;           ///< the first charge that failed, and where
};

std::vector<double> residuals(const CellParams& cell, const std::vector<PaperFitTarget>& targets,
                              const PaperFitOptions& opt) {
  const std::vector<PaperFitTarget> twin = twin_rows(cell, targets, opt);
  std::vector<double> r;
  for (std::size_t k = 0; k < targets.size(); ++k) {
    const PaperFitTarget& p = targets[k];
    if (p.use_t80) r.push_back((twin[k].t80_s - p.t80_s) / std::max(p.t80_sd, kFloorT80S));
    r.push_back((twin[k].ov_mv - p.ov_mv) / std::max(p.ov_sd, kFloorOvMv));
    r.push_back((twin[k].rmse_mv - p.rmse_mv) / std::max(p.rmse_sd, kFloorRmseMv));
  }
  return r;
}

std::array<double, kPaperFitParams> from_log(const std::vector<double>& x) {
  std::array<double, kPaperFitParams> v{};
  for (int k = 0; k < kPaperFitParams; ++k) v[k] = std::exp(x[static_cast<std::size_t>(k)]);
  return v;
}

double cost_of(const std::vector<double>& r) {
  double c = 0;
  for (double x : r) c += x * x;
  return c;
}

double fit_cost(const std::vector<double>& x, std::vector<double>& /*grad: BOBYQA is derivative-free*/, void* data) {
  auto* o = static_cast<Objective*>(data);
  ++o->evaluations;
  try {
    return cost_of(residuals(apply_paper_fit(*o->cell, from_log(x)), *o->targets, *o->opt));
  } catch (const std::exception& e) {
    // NLopt would report an exception from here only as "nlopt failure":
    // keep what failed and at which values, stop, and say so afterwards.
    if (o->failure.empty()) {
      const auto v = from_log(x);
      o->failure = "a charge failed at";
      for (int k = 0; k < kPaperFitParams; ++k)
        o->failure += std::string(k ? ", " : " ") + kPaperFitNames[static_cast<std::size_t>(k)] + " = " +
                      format_value(v[static_cast<std::size_t>(k)]);
      o->failure += std::string(": ") + e.what();
    }
    if (o->solver) o->solver->force_stop();
    return HUGE_VAL;
  }
}

/// Runs one NLopt stage on `obj` from x (its best point is left in x, its cost
/// in minf). A charge that failed inside the objective stopped the stage; it
/// is reported as the InputError it is, with the values it ran at.
void run_stage(nlopt::opt& solver, Objective& obj, const std::vector<double>& lb, const std::vector<double>& ub,
               std::vector<double>& x, double& minf, const char* stage) {
  solver.set_lower_bounds(lb);
  solver.set_upper_bounds(ub);
  solver.set_min_objective(fit_cost, &obj);
  obj.solver = &solver;
  try {
    solver.optimize(x, minf);
  } catch (const nlopt::roundoff_limited&) {
    // the best point so far is in x
  } catch (const nlopt::forced_stop&) {
  } catch (const std::exception& e) {
    if (obj.failure.empty())
      throw InputError("fit-paper: cell " + obj.cell->name + ": NLopt " + stage + " failed: " + e.what());
  }
  obj.solver = nullptr;
  if (!obj.failure.empty()) throw InputError("fit-paper: cell " + obj.cell->name + ": " + obj.failure);
}

}  // namespace

Scenario apply_reading(Scenario s, const PaperReading& r) {
  s.belief = r.belief;
  for (std::size_t k = 0; k < 3; ++k)
    if (s.id == kReadingScenarios[k] && r.window_s[k] > 0.0) {
      s.stop = StopRule::kHorizon;
      s.horizon_s = r.window_s[k];
    }
  return s;
}

std::string describe_reading(const PaperReading& r) {
  std::string out = std::string("belief ") + schema::choice_text(schema::kBeliefChoices, r.belief) + "; windows";
  for (std::size_t k = 0; k < 3; ++k) {
    const double w = r.window_s[k];
    out += std::string(k ? ", " : " ") + kReadingScenarios[k] +
           (w > 0.0 ? " " + std::to_string(static_cast<long long>(std::lround(w))) + " s" : std::string(" stop rule"));
  }
  return out;
}

PaperReading parse_reading(const std::string& text) {
  PaperReading r;
  const std::size_t slash = text.find("/w");
  if (slash == std::string::npos) return PaperReading{""};
  const std::string b = text.substr(0, slash);
  if (b == "fresh") r.belief = BeliefReference::kFreshReference;
  else if (b == "aged") r.belief = BeliefReference::kAgedReference;
  else if (b == "true") r.belief = BeliefReference::kTrueCondition;
  else return PaperReading{""};
  std::size_t at = slash + 2;
  for (std::size_t k = 0; k < 3; ++k) {
    std::size_t end = at;
    while (end < text.size() && end - at < 6 && text[end] >= '0' && text[end] <= '9') ++end;
    if (end == at || (k < 2 ? end >= text.size() || text[end] != '-' : end != text.size())) return PaperReading{""};
    const double w = std::stod(text.substr(at, end - at));
    if (w != 0.0 && (w < 60.0 || w > 86400.0)) return PaperReading{""};
    r.window_s[k] = w;
    at = end + 1;
  }
  r.name = text;
  return r;
}

std::vector<PaperReading> paper_reading_family() {
  // Candidate windows (docs/assumptions.md, "Readings of the paper's
  // protocol"): the stop rule; S3 alone capped at 3 800 s, the t80 Table 3
  // prints for a CC-CV charge that cannot reach 80 % by then; and fixed
  // windows with S3's 3 800 s, S1 and S5 on a grid around the model-only
  // rows' ends (S1: K-only at 1 680 s, CC-CV at 2 520 s; S5: 1 344 / 2 016 s).
  std::vector<std::array<double, 3>> windows = {{0, 0, 0}, {0, 3800, 0}, {3800, 3800, 3800}};
  for (double s1 : {3400.0, 3800.0, 4400.0, 5000.0})
    for (double s5 : {1700.0, 1900.0, 2100.0, 2400.0}) windows.push_back({s1, 3800.0, s5});
  std::vector<PaperReading> out;
  for (const char* b : {"fresh", "aged", "true"})
    for (const auto& w : windows) {
      std::string name = std::string(b) + "/w";
      for (std::size_t k = 0; k < 3; ++k) name += (k ? "-" : "") + std::to_string(static_cast<long long>(w[k]));
      out.push_back(parse_reading(name));
    }
  return out;
}

std::vector<PaperFitTarget> paper_fit_targets(const std::string& cell, const PaperReading& reading) {
  std::vector<PaperFitTarget> t;
  for (const PaperRow& p : paper_table3())
    if (p.cell == cell && paper_row_is_model_only(p.method)) {
      PaperFitTarget x{p.scenario, p.method, p.t80_s.mean, p.ov_mv.mean, p.rmse_mv.mean,
                       p.t80_s.std, p.ov_mv.std, p.rmse_mv.std, true};
      // A11: S3 CC-CV's 3 800 s is reproduced by no reading that lets every
      // charge reach its stop rule (0.7 SOC at 0.5 C takes 5 040 s); under a
      // reading with a fixed S3 window its t80 is that window, a training number.
      x.use_t80 = !(p.scenario == "S3" && p.method == "cccv") || reading.window_s[1] > 0.0;
      t.push_back(x);
    }
  return t;
}

CellParams apply_paper_fit(CellParams c, const std::array<double, kPaperFitParams>& v) {
  c.r0_ohm = v[0];
  c.r1_ohm = v[1];
  c.c1_farad = v[2] / v[1];
  c.r2_ohm = v[3];
  c.c2_farad = v[4] / v[3];
  c.cp_j_per_kg_k = v[5] / c.mass_kg;
  return c;
}

std::array<double, kPaperFitParams> paper_fit_values(const CellParams& c) {
  return {c.r0_ohm, c.r1_ohm, c.r1_ohm * c.c1_farad, c.r2_ohm, c.r2_ohm * c.c2_farad, c.heat_capacity_j_per_k()};
}

std::vector<PaperFitTarget> twin_rows(const CellParams& cell, const std::vector<PaperFitTarget>& rows,
                                      const PaperFitOptions& opt, const MethodParams<double>& params) {
  const std::size_t n = rows.size() * opt.trials;
  std::vector<RunRecord> rec(n);
  parallel_for(n, opt.threads, [&](std::size_t k) {
    SimRequest req;
    req.cell = cell;
    req.scenario = apply_reading(builtin_scenario(rows[k / opt.trials].scenario), opt.reading);
    req.method = rows[k / opt.trials].method;
    req.trial = k % opt.trials;
    req.base_seed = opt.base_seed;
    req.params = params;
    rec[k] = simulate(req).record;
  });
  std::vector<PaperFitTarget> out = rows;
  for (std::size_t r = 0; r < rows.size(); ++r) {
    double t = 0, o = 0, m = 0;
    for (std::size_t k = 0; k < opt.trials; ++k) {
      const RunRecord& x = rec[r * opt.trials + k];
      t += x.t80_s;
      o += x.ov_mv;
      m += x.rmse_mv;
    }
    const double nt = static_cast<double>(opt.trials);
    out[r].t80_s = t / nt;
    out[r].ov_mv = o / nt;
    out[r].rmse_mv = m / nt;
  }
  return out;
}

PaperFitCell fit_cell_to_rows(const CellParams& cell, const std::vector<PaperFitTarget>& targets,
                              const PaperFitOptions& opt, const std::array<double, kPaperFitParams>* start) {
  if (targets.empty())
    throw UsageError("fit-paper: cell " + cell.name + " has no rows to fit (Table 3 has rows of RW9, RW3, RW20 and RW13)");
  PaperFitCell out;
  out.cell = cell.name;
  out.start = start ? *start : paper_fit_values(cell);
  out.lower = kLower;
  out.upper = kUpper;
  std::vector<double> x(kPaperFitParams), lb(kPaperFitParams), ub(kPaperFitParams);
  for (int k = 0; k < kPaperFitParams; ++k) {
    const auto i = static_cast<std::size_t>(k);
    lb[i] = std::log(kLower[i]);
    ub[i] = std::log(kUpper[i]);
    x[i] = std::clamp(std::log(out.start[i]), lb[i], ub[i]);
  }
  Objective obj{&cell, &targets, &opt, 0, nullptr, {}};
  if (opt.global_evaluations > 0) {
    // Global, then local (issue 31): CRS2-LM (Kaelo & Ali 2006) over the box;
    // its random population is seeded so the fit is deterministic (NLopt's
    // generator is global: cells are fitted one after another, never at once).
    nlopt::srand(opt.base_seed);
    nlopt::opt global(nlopt::GN_CRS2_LM, kPaperFitParams);
    global.set_maxeval(opt.global_evaluations);
    std::vector<double> g = x;
    double gmin = 0;
    run_stage(global, obj, lb, ub, g, gmin, "CRS2");
    std::vector<double> unused;
    if (gmin < fit_cost(x, unused, &obj)) x = g;  // the start, when the population found nothing better
  }
  nlopt::opt solver(nlopt::LN_BOBYQA, kPaperFitParams);
  solver.set_xtol_rel(opt.xtol_rel);
  solver.set_maxeval(opt.max_evaluations);
  solver.set_initial_step(std::vector<double>(kPaperFitParams, 0.3));  // ~35 % moves at first
  double minf = 0;
  run_stage(solver, obj, lb, ub, x, minf, "BOBYQA");
  out.value = from_log(x);
  out.evaluations = obj.evaluations;
  const CellParams best = apply_paper_fit(cell, out.value);
  const std::vector<double> r0 = residuals(best, targets, opt);
  out.cost = cost_of(r0);
  out.residuals = r0.size();
  // Uncertainty: central-difference Jacobian of the weighted residuals in
  // log-parameters, cov = s^2 (J^T J)^-1 with s^2 = cost / (m - p): a 1-sigma
  // of the log is the relative 1-sigma of the value.
  const std::size_t m = r0.size();
  Eigen::MatrixXd J(static_cast<Eigen::Index>(m), kPaperFitParams);
  constexpr double h = 0.02;
  for (int k = 0; k < kPaperFitParams; ++k) {
    std::vector<double> xp = x, xm = x;
    xp[static_cast<std::size_t>(k)] += h;
    xm[static_cast<std::size_t>(k)] -= h;
    const std::vector<double> rp = residuals(apply_paper_fit(cell, from_log(xp)), targets, opt);
    const std::vector<double> rm = residuals(apply_paper_fit(cell, from_log(xm)), targets, opt);
    for (std::size_t i = 0; i < m; ++i) J(static_cast<Eigen::Index>(i), k) = (rp[i] - rm[i]) / (2 * h);
  }
  const double s2 = m > static_cast<std::size_t>(kPaperFitParams) ? out.cost / static_cast<double>(m - kPaperFitParams) : 1.0;
  const Eigen::MatrixXd jtj = J.transpose() * J;
  const Eigen::MatrixXd cov = jtj.completeOrthogonalDecomposition().pseudoInverse() * std::max(s2, 1e-12);
  for (int k = 0; k < kPaperFitParams; ++k) {
    const auto i = static_cast<std::size_t>(k);
    // A direction the rows do not inform has no finite uncertainty.
    out.rel_sigma[i] = jtj(k, k) > 1e-12 ? std::sqrt(std::max(cov(k, k), 0.0)) : INFINITY;
    if (x[i] <= lb[i] + 1e-6 || x[i] >= ub[i] - 1e-6) out.at_bound.push_back(kPaperFitNames[i]);
  }
  return out;
}

std::vector<PaperFitTarget> paper_lambda_targets(const std::string& cell) {
  std::vector<PaperFitTarget> t;
  for (const PaperRow& p : paper_table3())
    if (p.cell == cell && p.method == "kr")
      t.push_back({p.scenario, p.method, p.t80_s.mean, p.ov_mv.mean, p.rmse_mv.mean, p.t80_s.std, p.ov_mv.std, p.rmse_mv.std, true});
  return t;
}

PaperLambdaFit fit_lambda_to_rows(const std::vector<CellParams>& cells, const std::vector<std::vector<PaperFitTarget>>& rows,
                                  const PaperFitOptions& opt, const PaperLambdaGrid& grid) {
  if (cells.size() != rows.size() || cells.empty()) throw UsageError("fit-paper --fit-lambda: one list of rows per cell");
  if (!(grid.log10_step > 0) || !(grid.log10_hi >= grid.log10_lo) || !(std::pow(10.0, grid.log10_hi) <= kKrMaxLambda))
    throw UsageError("fit-paper --fit-lambda: the grid must rise in positive steps up to at most " + std::to_string(kKrMaxLambda));
  PaperLambdaFit f;
  f.options = opt;
  f.grid = grid;
  for (std::size_t c = 0; c < cells.size(); ++c)
    for (const auto& r : rows[c]) f.cells.push_back(cells[c].name), f.rows.push_back(r);
  const int n = static_cast<int>(std::floor((grid.log10_hi - grid.log10_lo) / grid.log10_step + 1e-9)) + 1;
  double best_cost = INFINITY;
  for (int g = 0; g < n; ++g) {
    // Grid values from their index, the exponent rounded to 1e-9 (so that
    // 10^2 is exactly 100, not 10^2.0000000000000004).
    const double lambda = std::pow(10.0, std::round((grid.log10_lo + g * grid.log10_step) * 1e9) / 1e9);
    MethodParams<double> p;
    p.kr.lambda = lambda;
    std::vector<PaperFitTarget> twin;
    for (std::size_t c = 0; c < cells.size(); ++c) {
      const std::vector<PaperFitTarget> t = twin_rows(cells[c], rows[c], opt, p);
      twin.insert(twin.end(), t.begin(), t.end());
    }
    double cost = 0;
    std::size_t within = 0;
    for (std::size_t k = 0; k < twin.size(); ++k) {
      const double d = twin[k].t80_s - f.rows[k].t80_s;
      cost += (d / std::max(f.rows[k].t80_sd, kFloorT80S)) * (d / std::max(f.rows[k].t80_sd, kFloorT80S));
      within += std::fabs(d) <= 0.01 * std::fabs(f.rows[k].t80_s);
    }
    f.lambdas.push_back(lambda);
    f.costs.push_back(cost);
    f.rows_within.push_back(within);
    if (cost < best_cost) best_cost = cost, f.best = static_cast<std::size_t>(g), f.twin = twin;
  }
  f.lambda = f.lambdas[f.best];
  f.within_lo = f.within_hi = NAN;
  const std::size_t all = f.rows.size();
  if (f.rows_within[f.best] == all) {
    std::size_t lo = f.best, hi = f.best;
    while (lo > 0 && f.rows_within[lo - 1] == all) --lo;
    while (hi + 1 < f.lambdas.size() && f.rows_within[hi + 1] == all) ++hi;
    f.within_lo = f.lambdas[lo];
    f.within_hi = f.lambdas[hi];
  }
  return f;
}

PaperFit fit_paper(const std::vector<CellParams>& cells, const PaperFitOptions& opt, const Progress& progress) {
  PaperFit f;
  f.options = opt;
  for (std::size_t k = 0; k < cells.size(); ++k) {
    f.cells.push_back(fit_cell_to_rows(cells[k], paper_fit_targets(cells[k].name, opt.reading), opt));
    if (progress) progress(k + 1, cells.size());
  }
  return f;
}

}  // namespace krbms
