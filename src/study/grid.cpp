#include "krbms/study/grid.hpp"

#include <algorithm>
#include <chrono>
#include <deque>
#include <exception>
#include <functional>
#include <map>
#include <mutex>
#include <thread>
#include <unordered_map>

#include "krbms/sim/error.hpp"
#include "krbms/sim/text.hpp"
#include "krbms/sim/limits.hpp"
#include "krbms/base/rng.hpp"

namespace krbms {

void validate(const GridConfig& cfg) {
  if (cfg.cells.empty()) throw UsageError("grid: no cells");
  if (cfg.scenarios.empty()) throw UsageError("grid: no scenarios");
  if (cfg.methods.empty()) throw UsageError("grid: no methods");
  if (cfg.trials < 1) throw UsageError("grid: --trials must be >= 1");
  if (cfg.shard_count < 1 || cfg.shard_index >= cfg.shard_count)
    throw UsageError("grid: shard " + std::to_string(cfg.shard_index) + "/" + std::to_string(cfg.shard_count) +
                     " is not a valid shard (need 0 <= i < N)");
  limits::check_limit("--trials", cfg.trials, limits::kMaxTrials, "trials per cell, scenario and method");
  if (cfg.protocol && cfg.protocol->controller_steps().size() != 1)
    throw UsageError("grid --protocol: the protocol needs exactly one 'Charge with <method>' step (the grid's methods "
                     "run in it; its record is the grid's), not " + std::to_string(cfg.protocol->controller_steps().size()));
  for (const auto& m : cfg.methods)
    if (method_info(m).name == "kr_frozen" && cfg.params.frozen_w2.size() != 16)
      throw UsageError("grid: method kr_frozen needs 16 offline weights, got " + std::to_string(cfg.params.frozen_w2.size()) +
                       " (it runs in `krbms crosscell` (or reproduce), which trains them on the other cells)");
  for (size_t a = 0; a < cfg.methods.size(); ++a)
    for (size_t b = a + 1; b < cfg.methods.size(); ++b)
      if (cfg.methods[a] == cfg.methods[b]) throw UsageError("grid: method " + quote_input(cfg.methods[a]) + " given twice");
  for (size_t a = 0; a < cfg.scenarios.size(); ++a)
    for (size_t b = a + 1; b < cfg.scenarios.size(); ++b)
      if (cfg.scenarios[a].id == cfg.scenarios[b].id)
        throw UsageError("grid: scenario " + quote_input(cfg.scenarios[a].id) + " given twice");
  const double charges = static_cast<double>(cfg.cells.size()) * static_cast<double>(cfg.scenarios.size()) *
                         static_cast<double>(cfg.methods.size()) * static_cast<double>(cfg.trials);
  if (charges > static_cast<double>(limits::kMaxChargesPerRun))
    limits::check_limit("grid: charges (cells x scenarios x methods x trials)", static_cast<std::uint64_t>(std::min(charges, 1.8e19)),
                        limits::kMaxChargesPerRun, limits::charges_why(cfg.trials, charges));
  for (size_t a = 0; a < cfg.cells.size(); ++a)
    for (size_t b = a + 1; b < cfg.cells.size(); ++b)
      if (cfg.cells[a].name == cfg.cells[b].name) throw UsageError("grid: cell " + quote_input(cfg.cells[a].name) + " given twice");
  for (const auto& c : cfg.cells) validate(c, "cell " + clip_input(c.name));
  for (const auto& s : cfg.scenarios) validate(s, "scenario " + clip_input(s.id));
  for (const auto& c : cfg.cells)
    for (const auto& s : cfg.scenarios) validate_pair(c, s, "scenario " + clip_input(s.id) + " with cell " + clip_input(c.name));
  for (const auto& [a, b] : cfg.compare) {
    method_info(a);
    method_info(b);
    for (const std::string& m : {a, b})
      if (std::find(cfg.methods.begin(), cfg.methods.end(), m) == cfg.methods.end())
        throw UsageError("grid: --compare " + a + ":" + b + " names method " + quote_input(m) + ", which the grid does not run");
  }
}

std::vector<GridTask> grid_tasks(const GridConfig& cfg, bool shard_only) {
  std::vector<GridTask> tasks;
  std::size_t index = 0;
  for (std::size_t c = 0; c < cfg.cells.size(); ++c)
    for (std::size_t s = 0; s < cfg.scenarios.size(); ++s)
      for (std::size_t m = 0; m < cfg.methods.size(); ++m)
        for (std::uint64_t t = 0; t < cfg.trials; ++t, ++index)
          if (!shard_only || index % cfg.shard_count == cfg.shard_index) tasks.push_back({index, c, s, m, t});
  return tasks;
}

std::vector<RunRecord> run_grid(const GridConfig& cfg, const Progress& progress, const std::atomic<bool>* cancel) {
  return run_grid(cfg, RunReuse{}, progress, cancel);
}

void run_charges(std::vector<SimRequest> reqs, unsigned threads,
                 const std::function<void(std::size_t, SimResult&&)>& done, const Progress& progress,
                 const std::atomic<bool>* cancel) {
  run_charges(
      reqs.size(), [&reqs](std::size_t k) { return reqs[k]; }, threads, done, progress, cancel);
}

void run_charges(std::size_t count, const std::function<SimRequest(std::size_t)>& request, unsigned threads,
                 const std::function<void(std::size_t, SimResult&&)>& done, const Progress& progress,
                 const std::atomic<bool>* cancel) {
  struct Group {
    std::uint64_t seed = 0;
    std::uint32_t steps = 0;  // the longest charge of the group
    std::vector<std::size_t> members;
    std::once_flag drawn;
    NoiseTape tape;
    std::atomic<std::size_t> left{0};
  };
  // Each request is made twice, here for its seed and length and in the
  // worker to run it: a request is ~2 KB, so a grid of 2 * 10^6 charges never
  // holds them all (issue 25 item 7).
  std::deque<Group> groups;  // in order of first appearance; Group is not movable
  std::unordered_map<std::uint64_t, std::size_t> by_seed;
  std::vector<std::size_t> group_of(count);
  for (std::size_t k = 0; k < count; ++k) {
    const SimRequest req = request(k);
    const std::uint64_t seed = charge_noise_seed(req);
    const auto [it, fresh] = by_seed.emplace(seed, groups.size());
    if (fresh) groups.emplace_back().seed = seed;
    Group& g = groups[it->second];
    g.steps = std::max(g.steps, charge_steps(req.scenario));
    g.members.push_back(k);
    group_of[k] = it->second;
  }
  by_seed = {};
  std::vector<std::size_t> order;
  order.reserve(count);
  for (Group& g : groups) {
    order.insert(order.end(), g.members.begin(), g.members.end());
    g.left.store(g.members.size());
  }
  parallel_for(
      order.size(), threads,
      [&](std::size_t j) {
        const std::size_t k = order[j];
        Group& g = groups[group_of[k]];
        SimRequest req = request(k);
        if (g.members.size() > 1) {  // a lone charge draws its own normals
          std::call_once(g.drawn, [&g] { g.tape = draw_noise_tape(g.seed, g.steps); });
          req.noise_tape = &g.tape;
        }
        SimResult r = simulate(req);
        if (g.left.fetch_sub(1) == 1) g.tape = NoiseTape{};  // the group's last charge has ended
        done(k, std::move(r));
      },
      progress, cancel);
}

namespace {

/// For each task of `cfg`, the index of the identical charge in `runs` of
/// the earlier grid `r`, or -1 when there is none (or `r` is not usable at all).
std::vector<long long> reuse_index(const GridConfig& cfg, const std::vector<GridTask>& tasks, const GridConfig* rp,
                                   const std::vector<RunRecord>* runs) {
  std::vector<long long> idx(tasks.size(), -1);
  if (!rp || !runs || cfg.protocol || rp->protocol) return idx;  // a protocol grid is never reused
  const GridConfig& r = *rp;
  if (r.shard_count != 1 || r.base_seed != cfg.base_seed || !identical(r.params, cfg.params) ||
      runs->size() != r.cells.size() * r.scenarios.size() * r.methods.size() * r.trials)
    return idx;
  auto find = [](const auto& list, const auto& item, auto same) -> long long {
    for (std::size_t k = 0; k < list.size(); ++k)
      if (same(list[k], item)) return static_cast<long long>(k);
    return -1;
  };
  std::vector<long long> cell(cfg.cells.size()), scen(cfg.scenarios.size()), meth(cfg.methods.size());
  for (std::size_t k = 0; k < cell.size(); ++k)
    cell[k] = find(r.cells, cfg.cells[k], [](const CellParams& a, const CellParams& b) { return identical(a, b); });
  for (std::size_t k = 0; k < scen.size(); ++k)
    scen[k] = find(r.scenarios, cfg.scenarios[k], [](const Scenario& a, const Scenario& b) { return identical(a, b); });
  for (std::size_t k = 0; k < meth.size(); ++k)
    meth[k] = find(r.methods, cfg.methods[k], [](const std::string& a, const std::string& b) { return a == b; });
  const auto n_s = static_cast<long long>(r.scenarios.size()), n_m = static_cast<long long>(r.methods.size()),
             n_t = static_cast<long long>(r.trials);
  for (std::size_t k = 0; k < tasks.size(); ++k) {
    const GridTask& t = tasks[k];
    const long long c = cell[t.cell], s = scen[t.scenario], m = meth[t.method];
    if (c < 0 || s < 0 || m < 0 || t.trial >= r.trials) continue;
    idx[k] = ((c * n_s + s) * n_m + m) * n_t + static_cast<long long>(t.trial);
  }
  return idx;
}

/// For each task, the identical earlier record of any grid in `reuse`
/// (the first one that has it), or null.
std::vector<const RunRecord*> reused_records(const GridConfig& cfg, const std::vector<GridTask>& tasks,
                                             const RunReuse& reuse) {
  std::vector<const RunRecord*> rec(tasks.size(), nullptr);
  std::vector<std::pair<const GridConfig*, const std::vector<RunRecord>*>> sources = {{reuse.cfg, reuse.runs}};
  sources.insert(sources.end(), reuse.more.begin(), reuse.more.end());
  for (const auto& [g, runs] : sources) {
    const std::vector<long long> idx = reuse_index(cfg, tasks, g, runs);
    for (std::size_t k = 0; k < tasks.size(); ++k)
      if (!rec[k] && idx[k] >= 0) rec[k] = &(*runs)[static_cast<std::size_t>(idx[k])];
  }
  return rec;
}

}  // namespace

std::vector<RunRecord> run_grid(const GridConfig& cfg, const RunReuse& reuse, const Progress& progress,
                                const std::atomic<bool>* cancel) {
  return run_grid(cfg, reuse, progress, cancel, nullptr);
}

std::vector<RunRecord> run_grid(const GridConfig& cfg, const RunReuse& reuse, const Progress& progress,
                                const std::atomic<bool>* cancel, GridTraces* traces) {
  validate(cfg);
  const std::vector<GridTask> tasks = grid_tasks(cfg);
  std::vector<RunRecord> out(tasks.size());
  const std::vector<const RunRecord*> known = reused_records(cfg, tasks, reuse);
  std::vector<std::size_t> todo;
  std::vector<std::vector<TraceRow>*> trace_of;  // per todo entry; null: not traced
  for (std::size_t k = 0; k < tasks.size(); ++k) {
    // The map's nodes exist before the workers start, so each writes only its own.
    std::vector<TraceRow>* tr = traces && traces->want && traces->want(tasks[k]) ? &traces->rows[tasks[k].index] : nullptr;
    if (known[k] && !tr) {
      out[k] = *known[k];
    } else {
      todo.push_back(k);
      trace_of.push_back(tr);
    }
  }
  auto request = [&](std::size_t j) {
    const GridTask& t = tasks[todo[j]];
    SimRequest req;
    req.cell = cfg.cells[t.cell];
    req.scenario = cfg.scenarios[t.scenario];
    req.method = cfg.methods[t.method];
    req.trial = t.trial;
    req.base_seed = cfg.base_seed;
    req.params = cfg.params;
    req.record_trace = trace_of[j] != nullptr;
    req.protocol = cfg.protocol.get();
    req.end_at_plant_limit = cfg.end_at_plant_limit;
    return req;
  };
  run_charges(
      todo.size(), request, cfg.threads,
      [&](std::size_t j, SimResult&& r) {
        out[todo[j]] = std::move(r.record);
        if (trace_of[j]) *trace_of[j] = std::move(r.trace);
      },
      progress, cancel);
  return out;
}

bool tuning_improves(bool best_feasible, double best_ov, double best_t80, bool feasible, double ov, double t80) {
  if (feasible != best_feasible) return feasible;
  if (!feasible) return t80 < best_t80;
  return ov < best_ov || (ov == best_ov && t80 < best_t80);
}

CandidateRuns run_candidates(const std::vector<CellParams>& cells, const std::vector<Scenario>& scenarios,
                             std::uint64_t trials, std::uint64_t heldout_base_seed, const MethodParams<double>& base,
                             const std::string& reference, const std::string& method, int n,
                             const std::function<void(int, MethodParams<double>&)>& set, unsigned threads,
                             const Progress& progress) {
  const std::size_t per_row = static_cast<std::size_t>(n) + 1;  // the reference, then the candidates
  const std::size_t rows = cells.size() * scenarios.size() * trials;
  std::vector<RunRecord> res(rows * per_row);
  auto request = [&](std::size_t k) {
    const std::size_t row = k / per_row;
    const int q = static_cast<int>(k % per_row) - 1;
    SimRequest req;
    req.cell = cells[row / (scenarios.size() * trials)];
    req.scenario = scenarios[(row / trials) % scenarios.size()];
    req.trial = row % trials;
    req.base_seed = heldout_base_seed;
    req.params = base;
    req.method = q < 0 ? reference : method;
    if (q >= 0) set(q, req.params);
    return req;
  };
  run_charges(res.size(), request, threads, [&](std::size_t k, SimResult&& r) { res[k] = std::move(r.record); }, progress);
  CandidateRuns out;
  out.candidates.assign(static_cast<std::size_t>(n), {});
  for (std::size_t k = 0; k < res.size(); ++k) {
    const int q = static_cast<int>(k % per_row) - 1;
    (q < 0 ? out.reference : out.candidates[static_cast<std::size_t>(q)]).push_back(res[k]);
  }
  return out;
}

namespace {
/// Means of OV and t80 over a set of runs.
std::pair<double, double> mean_ov_t80(const std::vector<RunRecord>& runs) {
  double ov = 0, t80 = 0;
  for (const auto& r : runs) {
    ov += r.ov_mv;
    t80 += r.t80_s;
  }
  const double n = static_cast<double>(runs.size());
  return {ov / n, t80 / n};
}
}  // namespace

MpcTuning tune_mpc(const std::vector<CellParams>& cells, const Scenario& s1, std::uint64_t base_seed,
                   std::uint64_t heldout_trials, unsigned threads, const Progress& progress) {
  limits::check_limit("--heldout-trials", heldout_trials, limits::kMaxHeldoutTrials, "held-out trials per cell");
  // Candidate grid (OPEN A13): gains spanning under- to over-correction of
  // the one-step error, rate limits from a slow 0.05 A/s to 1 A/s.
  static const double kGains[] = {0.25, 0.5, 0.75, 1.0, 1.25, 1.5};
  static const double kRates[] = {0.05, 0.1, 0.2, 0.5, 1.0};
  MpcTuning tu;
  tu.tuned = true;
  tu.heldout_trials = heldout_trials;
  // Held-out seeds: a base seed derived from the evaluation base seed; the
  // schedule's hash makes their noise disjoint from every evaluation trial.
  std::uint64_t x = base_seed ^ 0x484F4C444F5554ULL;  // "HOLDOUT"
  tu.heldout_base_seed = splitmix64(x);
  const CandidateRuns runs = run_candidates(
      cells, {s1}, heldout_trials, tu.heldout_base_seed, MethodParams<double>{}, "cccv", "mpc", 30,
      [](int q, MethodParams<double>& p) {
        p.mpc.gain = kGains[q / 5];
        p.mpc.rate_limit_a_per_s = kRates[q % 5];
      },
      threads, progress);
  tu.cccv_t80_s = mean_ov_t80(runs.reference).second;
  for (int q = 0; q < 30; ++q) {
    const auto [ov, t80] = mean_ov_t80(runs.candidates[static_cast<std::size_t>(q)]);
    const MpcTuning::Candidate c{kGains[q / 5], kRates[q % 5], ov, t80};
    tu.candidates.push_back(c);
    const bool feasible = c.t80_s <= tu.cccv_t80_s;
    if (q == 0 || tuning_improves(tu.feasible, tu.s1_ov_mv, tu.s1_t80_s, feasible, c.ov_mv, c.t80_s)) {
      tu.feasible = feasible;
      tu.gain = c.gain;
      tu.rate_limit_a_per_s = c.rate;
      tu.s1_ov_mv = c.ov_mv;
      tu.s1_t80_s = c.t80_s;
    }
  }
  return tu;
}

EkfTuning tune_ekf(const std::vector<CellParams>& cells, const std::vector<Scenario>& scenarios,
                   std::uint64_t base_seed, std::uint64_t heldout_trials, unsigned threads,
                   const Progress& progress) {
  limits::check_limit("--heldout-trials", heldout_trials, limits::kMaxHeldoutTrials, "held-out trials per cell");
  // Candidate grid (OPEN A39): per-step standard deviations around the
  // orders of magnitude of the model errors they stand for -- the SOC drift
  // of a capacity off by 0-25 % at 1 C (up to ~7e-5 per step), RC voltages
  // off by a few mV, R0 changes of 0.1-3 % per step.
  static const double kQSoc[] = {1e-5, 1e-4, 1e-3};
  static const double kQV[] = {3e-5, 1e-4, 5e-4};
  static const double kQR[] = {1e-3, 3e-3, 1e-2, 3e-2};
  constexpr int nq = 3 * 3 * 4;
  EkfTuning tu;
  tu.heldout_trials = heldout_trials;
  std::uint64_t x = base_seed ^ 0x454B46484F4C44ULL;  // "EKFHOLD": disjoint from MPC's held-out seeds
  tu.heldout_base_seed = splitmix64(x);
  const CandidateRuns runs = run_candidates(
      cells, scenarios, heldout_trials, tu.heldout_base_seed, MethodParams<double>{}, "cccv", "ekf", nq,
      [](int q, MethodParams<double>& p) {
        p.ekf.q_soc = kQSoc[q / 12];
        p.ekf.q_v_volt = kQV[(q / 4) % 3];
        p.ekf.q_r0_frac = kQR[q % 4];
      },
      threads, progress);
  tu.cccv_t80_s = mean_ov_t80(runs.reference).second;
  for (int q = 0; q < nq; ++q) {
    const auto [ov, t80] = mean_ov_t80(runs.candidates[static_cast<std::size_t>(q)]);
    const EkfTuning::Candidate e{kQSoc[q / 12], kQV[(q / 4) % 3], kQR[q % 4], ov, t80};
    tu.candidates.push_back(e);
    const bool feasible = e.t80_s <= tu.cccv_t80_s;
    if (q == 0 || tuning_improves(tu.feasible, tu.ov_mv, tu.t80_s, feasible, e.ov_mv, e.t80_s)) {
      tu.feasible = feasible;
      tu.q_soc = e.q_soc;
      tu.q_v_volt = e.q_v_volt;
      tu.q_r0_frac = e.q_r0_frac;
      tu.ov_mv = e.ov_mv;
      tu.t80_s = e.t80_s;
    }
  }
  return tu;
}

const std::vector<std::string>& summary_metrics() {
  static const std::vector<std::string> m = {"t80_s",        "reached_80",   "ov_mV",        "rmse_mV",
                                             "throughput_ah", "final_soc",   "peak_temp_c",  "time_above_s",
                                             "mean_abs_r_a", "max_abs_r_a", "refits",        "refit_failures"};
  return m;
}

const std::vector<std::string>& tested_metrics() {
  static const std::vector<std::string> m = {"t80_s", "ov_mV", "rmse_mV", "time_above_s", "peak_temp_c",
                                             "throughput_ah"};
  return m;
}

namespace {
/// runs indexed by (cell, scenario, method) -> values by trial order.
using Key = std::tuple<std::string, std::string, std::string>;
std::map<Key, std::vector<const RunRecord*>> group(const std::vector<RunRecord>& runs) {
  std::map<Key, std::vector<const RunRecord*>> g;
  for (const auto& r : runs) g[{r.cell, r.scenario, r.method}].push_back(&r);
  for (auto& [k, v] : g)
    std::sort(v.begin(), v.end(), [](const RunRecord* a, const RunRecord* b) { return a->trial < b->trial; });
  return g;
}
}  // namespace

std::vector<SummaryRow> summarize_runs(const std::vector<RunRecord>& runs, const GridConfig& cfg) {
  const auto g = group(runs);
  std::vector<SummaryRow> out;
  for (const auto& c : cfg.cells)
    for (const auto& s : cfg.scenarios)
      for (const auto& m : cfg.methods) {
        const auto it = g.find({c.name, s.id, m});
        if (it == g.end()) continue;
        for (const auto& metric : summary_metrics()) {
          std::vector<double> v;
          for (const RunRecord* r : it->second) v.push_back(metric_value(*r, metric));
          out.push_back({c.name, s.id, m, metric, summarize(v)});
        }
      }
  return out;
}

std::vector<TestRow> paired_tests(const std::vector<RunRecord>& runs, const GridConfig& cfg) {
  std::vector<std::pair<std::string, std::string>> pairs;
  const bool has_kr = std::find(cfg.methods.begin(), cfg.methods.end(), "kr") != cfg.methods.end();
  if (has_kr)
    for (const auto& m : cfg.methods)
      if (m != "kr") pairs.emplace_back("kr", m);
  for (const auto& p : cfg.compare)
    if (std::find(pairs.begin(), pairs.end(), p) == pairs.end()) pairs.push_back(p);
  const auto g = group(runs);
  std::vector<TestRow> out;
  for (const auto& c : cfg.cells)
    for (const auto& s : cfg.scenarios)
      for (const auto& [a, b] : pairs) {
        const auto ia = g.find({c.name, s.id, a}), ib = g.find({c.name, s.id, b});
        if (ia == g.end() || ib == g.end()) continue;
        // Match on trial: the pairing is on shared noise.
        std::map<std::uint64_t, const RunRecord*> bt;
        for (const RunRecord* r : ib->second) bt[r->trial] = r;
        for (const auto& metric : tested_metrics()) {
          std::vector<double> va, vb;
          for (const RunRecord* r : ia->second)
            if (auto jt = bt.find(r->trial); jt != bt.end()) {
              va.push_back(metric_value(*r, metric));
              vb.push_back(metric_value(*jt->second, metric));
            }
          out.push_back({c.name, s.id, a, b, metric, paired_t_test(va, vb)});
        }
      }
  return out;
}

}  // namespace krbms
