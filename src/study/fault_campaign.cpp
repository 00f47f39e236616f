#include "krbms/study/fault_campaign.hpp"

#include <nlohmann/json.hpp>
#include "krbms/sim/limits.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <functional>
#include <memory>
#include <fmt/format.h>
#include <limits>
#include <map>
#include <mutex>

#include "krbms/control/supervisor.hpp"
#include "krbms/sim/controller_factory.hpp"
#include "krbms/sim/error.hpp"
#include "krbms/sim/builtin_cells.hpp"
#include "krbms/base/rng.hpp"
#include "krbms/sim/validate.hpp"

namespace krbms {

// -------------------------------------------------------------- classes --

const std::vector<std::string>& fault_class_names() {
  static const std::vector<std::string> n = {"none",     "dropout_nan", "dropout_stale", "stuck",    "single_spike",
                                             "v_spike",  "i_spike",     "v_bias",        "v_drift",  "i_drift",
                                             "soc_jump", "t_offset",    "fuzz"};
  return n;
}

std::uint64_t fault_seed_of(std::uint64_t noise_seed, const std::string& fault_class) {
  std::uint64_t x = noise_seed ^ fnv1a64("fault:" + fault_class);
  return splitmix64(x);
}

FaultPlan fault_class_plan(const std::string& name, std::uint64_t seed, double horizon_s, double dt_s,
                           double i_max_a) {
  const auto& names = fault_class_names();
  if (std::find(names.begin(), names.end(), name) == names.end()) {
    std::string known;
    for (const auto& n : names) known += (known.empty() ? "" : ", ") + n;
    throw UsageError("unknown fault class " + quote_input(name) + " (classes: " + known + ")");
  }
  // The plan's parameters come from their own stream (the injector's spikes use `seed` itself).
  std::uint64_t x = seed ^ 0x504C414EULL;  // "PLAN"
  Rng r(splitmix64(x));
  const double u_onset = r.uniform(), u_channel = r.uniform(), u_dur = r.uniform(), u_mag = r.uniform(),
               u_sign = r.uniform(), u_kind = r.uniform();
  const double inf = std::numeric_limits<double>::infinity();
  SensorFault f;
  f.onset_s = std::floor((0.05 + 0.45 * u_onset) * horizon_s / dt_s) * dt_s;  // on a sample instant
  f.channel = static_cast<SensorChannel>(std::min(3, static_cast<int>(u_channel * 4)));
  const double sign = u_sign < 0.5 ? -1.0 : 1.0;
  FaultPlan p;
  if (name == "none") return p;
  if (name == "dropout_nan") {
    f.kind = FaultKind::kDropoutNan;
    f.duration_s = (1 + std::floor(10 * u_dur)) * dt_s;  // 1..10 samples
  } else if (name == "dropout_stale") {
    f.kind = FaultKind::kDropoutStale;
    f.duration_s = (1 + std::floor(30 * u_dur)) * dt_s;  // 1..30 samples
  } else if (name == "stuck") {
    f.kind = FaultKind::kStuck;
    f.duration_s = 60.0 + 1740.0 * u_dur;
    // Half the time frozen at the reading of the onset, else at a value in the channel's working range.
    static const double lo[4] = {3.0, 0.0, 0.0, 0.0}, hi[4] = {4.3, 1.0, 45.0, 1.0};
    const int c = static_cast<int>(f.channel);
    const double top = c == 1 ? i_max_a : hi[c];
    f.magnitude = u_kind < 0.5 ? std::nan("") : lo[c] + (top - lo[c]) * u_mag;
  } else if (name == "single_spike") {
    static const double amp[4] = {0.5, 5.0, 10.0, 0.2};  // V, A, K, SOC
    f.kind = FaultKind::kSpike;
    f.duration_s = dt_s;  // one sample
    f.rate_per_s = 1.0 / dt_s;
    f.magnitude = amp[static_cast<int>(f.channel)];
  } else if (name == "v_spike" || name == "i_spike") {
    f.kind = FaultKind::kSpike;
    f.channel = name == "v_spike" ? SensorChannel::kVoltage : SensorChannel::kCurrent;
    f.duration_s = 600.0 + 3000.0 * u_dur;
    f.rate_per_s = 0.02;                              // one spike per 50 s on average
    f.magnitude = name == "v_spike" ? 0.5 : 5.0;      // +-0.5 V, +-5 A (issue 8)
  } else if (name == "v_bias") {
    f.kind = FaultKind::kOffset;
    f.channel = SensorChannel::kVoltage;
    f.duration_s = inf;
    f.magnitude = -0.020;  // reads 20 mV low (issue 8)
  } else if (name == "v_drift" || name == "i_drift") {
    f.kind = FaultKind::kDrift;
    f.channel = name == "v_drift" ? SensorChannel::kVoltage : SensorChannel::kCurrent;
    f.duration_s = inf;
    f.ramp_s = 300.0 + 1500.0 * u_dur;
    f.magnitude = name == "v_drift" ? -0.020 : 0.100;  // -20 mV, +100 mA (issue 8)
  } else if (name == "soc_jump") {
    f.kind = FaultKind::kOffset;
    f.channel = SensorChannel::kSoc;
    f.duration_s = inf;
    f.magnitude = sign * (0.05 + 0.25 * u_mag);
  } else if (name == "t_offset") {
    f.kind = FaultKind::kOffset;
    f.channel = SensorChannel::kTemperature;
    f.duration_s = inf;
    f.magnitude = sign * (2.0 + 18.0 * u_mag);
  } else {  // fuzz
    f.kind = FaultKind::kFuzz;
    f.duration_s = inf;
    f.rate_per_s = 0.01;
  }
  p.faults.push_back(f);
  return p;
}

// --------------------------------------------------------------- config --

FaultsConfig default_faults_config(bool quick) {
  FaultsConfig c;
  for (const auto& n : builtin_cell_names()) c.cells.push_back(builtin_cell(n));
  c.scenarios = builtin_scenarios();
  // K-AD, the recommended controller (issue 27), and K-DO, recommended before it (issue 30 item 7), with the others.
  c.methods = {"cccv", "mpc", "konly", "kr", "kof", "kdo", "kad", "oracle"};
  c.faults = fault_class_names();
  for (const auto& m : methods())
    if (!m.needs_plant && m.name != "recommended") c.fuzz_methods.push_back(m.name);
  if (quick) {
    c.trials = 1;
    c.fuzz_sequences = 2000;
  }
  return c;
}

void validate(const FaultsConfig& cfg) {
  if (cfg.cells.empty()) throw UsageError("faults: no cells");
  if (cfg.scenarios.empty()) throw UsageError("faults: no scenarios");
  if (cfg.methods.empty()) throw UsageError("faults: no methods");
  if (cfg.faults.empty()) throw UsageError("faults: no fault classes");
  if (cfg.trials < 1) throw UsageError("faults: --trials must be >= 1");
  limits::check_limit("faults: --trials", cfg.trials, limits::kMaxTrials, "trials per cell and scenario");
  {  // every (cell, scenario, method, class, trial), bare and supervised
    const double charges = 2.0 * static_cast<double>(cfg.cells.size()) * static_cast<double>(cfg.scenarios.size()) *
                           static_cast<double>(cfg.methods.size()) * static_cast<double>(cfg.faults.size()) *
                           static_cast<double>(cfg.trials);
    if (charges > static_cast<double>(limits::kMaxChargesPerRun))
      limits::check_limit("faults: charges (2 modes x cells x scenarios x methods x classes x trials)",
                          static_cast<std::uint64_t>(std::min(charges, 1.8e19)), limits::kMaxChargesPerRun,
                          limits::charges_why(cfg.trials, charges));
  }
  limits::check_limit("faults: --fuzz-sequences", cfg.fuzz_sequences, limits::kMaxFuzzSequences,
                      "open-loop sequences per method, scalar and mode");
  if (cfg.fuzz_steps < 1 || cfg.fuzz_steps > limits::kMaxFuzzSteps)
    throw UsageError("faults: --fuzz-steps must be in [1, " + std::to_string(limits::kMaxFuzzSteps) + "]");
  if (cfg.fuzz_sequences > 0)  // fuzz_steps <= 1e5 and sequences <= 1e7: no overflow
    limits::check_limit("faults: --fuzz-sequences x --fuzz-steps", cfg.fuzz_sequences * static_cast<std::uint64_t>(cfg.fuzz_steps),
                        limits::kMaxFuzzStepsPerGroup, "open-loop steps per method, scalar and mode");
  for (const auto& m : cfg.methods) method_info(m);
  for (const auto& m : cfg.fuzz_methods)
    if (method_info(m).needs_plant) throw UsageError("faults: method " + m + " reads the plant, not sensors: it cannot be fuzzed");
  for (const auto& f : cfg.faults) fault_class_plan(f, 0, 100.0, 1.0, 1.0);  // throws for unknown names
  for (const auto& c : cfg.cells) validate(c, "cell " + clip_input(c.name));
  for (const auto& s : cfg.scenarios) validate(s, "scenario " + clip_input(s.id));
  for (const auto& c : cfg.cells)
    for (const auto& s : cfg.scenarios) validate_pair(c, s, "scenario " + clip_input(s.id) + " with cell " + clip_input(c.name));
  for (const auto& c : cfg.cells)
    for (const auto& s : cfg.scenarios) supervisor_config_for(c, s, cfg.supervisor);  // load-time check
}

// ----------------------------------------------------------- one record --

SimRequest fault_run_request(const CellParams& cell, const Scenario& sc, const std::string& method,
                             const std::string& fault_class, bool supervised, std::uint64_t trial,
                             std::uint64_t base_seed, const MethodParams<double>& params,
                             const std::optional<SupervisorOverrides>& overrides) {
  SimRequest req;
  req.cell = cell;
  req.scenario = sc;
  req.method = method;
  req.trial = trial;
  req.base_seed = base_seed;
  req.params = params;
  const std::uint64_t noise = trial_seed(base_seed, cell.name, sc.id, trial);
  req.fault_seed = fault_seed_of(noise, fault_class);
  req.faults = fault_class_plan(fault_class, req.fault_seed, nominal_charge_s(sc), sc.dt_s, ceiling_current_a(cell, sc));
  if (supervised) req.supervisor = supervisor_config_for(cell, sc, overrides);
  return req;
}

FaultRunRecord fault_run_record(const SimRequest& req, const SimResult& res, const std::string& fault_class) {
  FaultRunRecord r;
  r.cell = req.cell.name;
  r.scenario = req.scenario.id;
  r.method = req.method;
  r.fault = fault_class;
  r.supervised = static_cast<bool>(req.supervisor);
  r.trial = req.trial;
  r.seed = res.record.seed;
  r.fault_seed = req.fault_seed;
  r.plan = req.faults;
  r.active_steps_each = res.fault_active_steps_each;
  r.run = res.record;
  r.safety = res.safety;
  r.fault_detected = res.safety.latched;
  double onset = std::numeric_limits<double>::infinity();
  for (const auto& f : req.faults.faults) onset = std::min(onset, f.onset_s);
  if (r.fault_detected) {
    r.detect_time_s = res.safety.latch_step * req.scenario.dt_s;
    if (std::isfinite(onset)) r.detect_delay_s = r.detect_time_s - onset;
    r.false_trip = !std::isfinite(onset) || fault_class == "single_spike" || r.detect_time_s < onset;
  }
  return r;
}

// ------------------------------------------------------------------ fuzz --

namespace {

template <class S>
FuzzRecord fuzz_group_t(const std::string& method, bool supervised, std::uint64_t sequences, int steps,
                        std::uint64_t seed, const MethodParams<double>& params_d) {
  FuzzRecord rec;
  rec.method = method;
  rec.scalar = std::is_same_v<S, float> ? "float" : "double";
  rec.supervised = supervised;
  // One controller (and supervisor) per built-in cell x scenario, reset before each sequence.
  struct Unit {
    std::unique_ptr<Controller<S>> ctrl;
    std::unique_ptr<Supervisor<S>> sup;
    ChargeContext<S> ctx;
  };
  MethodParams<S> params = convert_params<S>(params_d);
  if (params.frozen_w2.empty())  // kr_frozen needs offline weights: a fixed, non-trivial vector
    for (int k = 0; k < paper::kReservoirUnits; ++k) params.frozen_w2.push_back(0.02 * (k % 5) - 0.04);
  std::vector<Unit> units;
  for (const auto& cn : builtin_cell_names())
    for (const auto& sc : builtin_scenarios()) {
      const CellParams cell = builtin_cell(cn);
      Unit u;
      const EcmModel<S> m = convert_model<S>(believed_model(cell, sc));
      u.ctx = convert_context<S>(method_charge_context(cell, sc, method));
      u.ctrl = make_controller<S>(method, m, u.ctx, params);
      if (supervised) {
        const SupervisorConfig<double> cd = default_supervisor_config(cell, sc);
        SupervisorConfig<S> c = supervisor_defaults(m, u.ctx, static_cast<S>(cd.sigma_v_volt),
                                                    static_cast<S>(cd.sigma_i_amp), static_cast<S>(cd.sigma_t_c),
                                                    static_cast<S>(cd.sigma_soc));
        u.sup = std::make_unique<Supervisor<S>>(*u.ctrl, m, u.ctx, c);
      }
      units.push_back(std::move(u));
    }
  const S special[] = {std::numeric_limits<S>::quiet_NaN(),  std::numeric_limits<S>::infinity(),
                       -std::numeric_limits<S>::infinity(),  S(1e30),
                       S(-1e30),                             std::numeric_limits<S>::max(),
                       std::numeric_limits<S>::denorm_min(), S(0)};
  for (std::uint64_t q = 0; q < sequences; ++q) {
    std::uint64_t x = seed ^ (q * 0x9E3779B97F4A7C15ULL);
    Rng r(splitmix64(x));
    Unit& u = units[static_cast<std::size_t>(r.next_u64() % units.size())];
    Controller<S>& c = supervised ? static_cast<Controller<S>&>(*u.sup) : *u.ctrl;
    c.reset();
    const S i_max = u.ctx.i_max_amp;
    const bool walk = r.uniform() < 0.5;  // a slowly varying plausible trajectory, or independent values
    static const double kEventRates[3] = {0.02, 0.1, 0.3};
    const double p_event = kEventRates[r.next_u64() % 3];
    double v = 3.3 + 0.9 * r.uniform(), t = 5.0 + 35.0 * r.uniform(), soc = r.uniform(), i_applied = 0.0;
    int hold_left[4] = {0, 0, 0, 0};
    S hold_val[4] = {}, last[4] = {};
    bool nonfinite_seen = false;
    for (int n = 0; n < steps; ++n) {
      S val[4];
      if (walk) {
        v = std::clamp(v + 0.005 * r.normal(), 2.8, 4.5);
        t = std::clamp(t + 0.05 * r.normal(), -20.0, 70.0);
        soc = std::clamp(soc + 0.0003 + 0.002 * r.normal(), -0.05, 1.05);
        val[0] = static_cast<S>(v + 0.002 * r.normal());
        val[1] = static_cast<S>(i_applied + 0.05 * r.normal());
        val[2] = static_cast<S>(t);
        val[3] = static_cast<S>(soc);
      } else {
        val[0] = static_cast<S>(3.0 + 1.4 * r.uniform());
        val[1] = static_cast<S>(-1.0 + 4.0 * r.uniform());
        val[2] = static_cast<S>(-10.0 + 60.0 * r.uniform());
        val[3] = static_cast<S>(-0.1 + 1.2 * r.uniform());
      }
      for (int ch = 0; ch < 4; ++ch) {
        if (hold_left[ch] > 0) {
          val[ch] = hold_val[ch];
          --hold_left[ch];
        }
      }
      if (r.uniform() < p_event) {
        static const double kSpike[4] = {0.5, 5.0, 10.0, 0.2};
        const int ch = static_cast<int>(r.next_u64() % 4);
        const int type = static_cast<int>(r.next_u64() % 11);
        if (type < 8) {
          val[ch] = special[type];
        } else if (type == 8) {
          val[ch] = static_cast<S>(static_cast<double>(val[ch]) + (r.uniform() < 0.5 ? -1 : 1) * kSpike[ch]);
        } else {  // stuck (9) or stale (10) for 1..20 steps
          hold_val[ch] = type == 9 ? static_cast<S>((4.0 * r.uniform() - 2.0) * FaultInjector::kFuzzScale[ch])
                                   : (n > 0 ? last[ch] : val[ch]);
          hold_left[ch] = 1 + static_cast<int>(r.next_u64() % 20);
          val[ch] = hold_val[ch];
        }
      }
      Measurement<S> m;
      m.time_s = static_cast<S>(n);
      m.v_volt = val[0];
      m.i_amp = val[1];
      m.temp_c = val[2];
      m.soc = val[3];
      for (int ch = 0; ch < 4; ++ch) last[ch] = val[ch];
      const StepResult<S> o = c.step(m);
      const double cur = static_cast<double>(o.current_a);
      ++rec.steps;
      if (!std::isfinite(cur)) ++rec.nonfinite_current_steps;
      else if (cur < 0.0 || cur > static_cast<double>(i_max)) ++rec.out_of_range_current_steps;
      const bool bad_input = !all_finite(m);
      if (bad_input) {
        ++rec.nonfinite_input_steps;
        if (cur != 0.0) ++rec.nonzero_on_nonfinite_steps;
      }
      if (supervised && nonfinite_seen && (cur != 0.0 || !u.sup->status().latched)) ++rec.not_latched_after_nonfinite;
      if (supervised && bad_input && !u.sup->status().latched) ++rec.not_latched_after_nonfinite;
      nonfinite_seen = nonfinite_seen || bad_input;
      i_applied = std::isfinite(cur) ? cur : 0.0;
    }
    ++rec.sequences;
  }
  return rec;
}

}  // namespace

FuzzRecord fuzz_group(const std::string& method, bool use_float, bool supervised, std::uint64_t sequences, int steps,
                      std::uint64_t seed, const MethodParams<double>& params) {
  method_info(method);
  return use_float ? fuzz_group_t<float>(method, supervised, sequences, steps, seed, params)
                   : fuzz_group_t<double>(method, supervised, sequences, steps, seed, params);
}

// ------------------------------------------------------------- campaign --

FaultsResult run_faults(const FaultsConfig& cfg, const std::function<Progress(const std::string&)>& progress,
                        const std::atomic<bool>* cancel) {
  validate(cfg);
  const auto t0 = std::chrono::steady_clock::now();
  FaultsResult res;
  res.config = cfg;
  struct Task {
    std::size_t cell, scen, method, fault;
    bool supervised;
    std::uint64_t trial;
  };
  std::vector<Task> tasks;
  for (std::size_t c = 0; c < cfg.cells.size(); ++c)
    for (std::size_t s = 0; s < cfg.scenarios.size(); ++s)
      for (std::size_t m = 0; m < cfg.methods.size(); ++m)
        for (std::size_t f = 0; f < cfg.faults.size(); ++f)
          for (int sup = 0; sup < 2; ++sup)
            for (std::uint64_t t = 0; t < cfg.trials; ++t) tasks.push_back({c, s, m, f, sup == 1, t});
  res.runs.resize(tasks.size());
  // Made when needed, never all held (a request is ~2 KB; issue 25 item 7).
  auto request = [&](std::size_t k) {
    const Task& t = tasks[k];
    return fault_run_request(cfg.cells[t.cell], cfg.scenarios[t.scen], cfg.methods[t.method], cfg.faults[t.fault],
                             t.supervised, t.trial, cfg.base_seed, cfg.params, cfg.supervisor);
  };
  // Every fault class and method of a (cell, scenario, trial) reads the same sensor noise: one tape each.
  run_charges(
      tasks.size(), request, cfg.threads,
      [&](std::size_t k, SimResult&& r) { res.runs[k] = fault_run_record(request(k), r, cfg.faults[tasks[k].fault]); },
      progress ? progress("faults") : Progress{}, cancel);

  // Open-loop fuzz: chunks of at most 500 sequences, each with its own seed.
  // A chunk's place is computed from its index and its counts are added into
  // its group's as it ends (integer sums: the same in any order), so memory
  // is one record a group whatever --fuzz-sequences is (issue 25 item 7).
  constexpr std::uint64_t kChunk = 500;
  struct Group {
    std::string method;
    bool use_float, supervised;
  };
  std::vector<Group> groups;
  if (cfg.fuzz_sequences > 0)  // 0: no open-loop part (G1 is then "not tested")
    for (const auto& m : cfg.fuzz_methods)
      for (int f = 0; f < 2; ++f)
        for (int sup = 0; sup < 2; ++sup) groups.push_back({m, f == 1, sup == 1});
  const std::uint64_t chunks = (cfg.fuzz_sequences + kChunk - 1) / kChunk;  // per group
  std::vector<FuzzRecord> acc(groups.size());
  std::mutex acc_mutex;
  std::uint64_t x = cfg.base_seed ^ 0x46555A5AULL;  // "FUZZ"
  const std::uint64_t fuzz_base = splitmix64(x);
  parallel_for(
      static_cast<std::size_t>(groups.size() * chunks), cfg.threads,
      [&](std::size_t k) {
        const std::size_t gi = static_cast<std::size_t>(k / chunks);
        const std::uint64_t first = (k % chunks) * kChunk;
        const Group& g = groups[gi];
        std::uint64_t s = fuzz_base ^ fnv1a64(g.method) ^ (first * 0xD1B54A32D192ED03ULL);
        const FuzzRecord p = fuzz_group(g.method, g.use_float, g.supervised, std::min(kChunk, cfg.fuzz_sequences - first),
                                        cfg.fuzz_steps, splitmix64(s), cfg.params);
        const std::lock_guard<std::mutex> lock(acc_mutex);
        FuzzRecord& a = acc[gi];
        a.sequences += p.sequences;
        a.steps += p.steps;
        a.nonfinite_current_steps += p.nonfinite_current_steps;
        a.out_of_range_current_steps += p.out_of_range_current_steps;
        a.nonfinite_input_steps += p.nonfinite_input_steps;
        a.nonzero_on_nonfinite_steps += p.nonzero_on_nonfinite_steps;
        a.not_latched_after_nonfinite += p.not_latched_after_nonfinite;
      },
      progress ? progress("fuzz") : Progress{}, cancel);
  for (std::size_t g = 0; g < groups.size(); ++g) {
    acc[g].method = groups[g].method;
    acc[g].scalar = groups[g].use_float ? "float" : "double";
    acc[g].supervised = groups[g].supervised;
    res.fuzz.push_back(acc[g]);
  }
  res.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return res;
}

// -------------------------------------------------------------- summary --

namespace {

double quantile(std::vector<double> v, double q) {
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  const auto k = static_cast<std::size_t>(std::ceil(q * static_cast<double>(v.size()))) - 1;
  return v[std::min(k, v.size() - 1)];
}

FaultSummaryRow summarize_group(const std::string& fault, const std::string& method, bool supervised,
                                const std::vector<const FaultRunRecord*>& runs) {
  FaultSummaryRow s;
  s.fault = fault;
  s.method = method;
  s.supervised = supervised;
  s.n = runs.size();
  std::vector<double> ov;
  double t80 = 0, above = 0;
  for (const FaultRunRecord* r : runs) {
    ov.push_back(r->run.ov_mv);
    s.ov_max_mv = std::max(s.ov_max_mv, r->run.ov_mv);
    s.peak_temp_max_c = r == runs.front() ? r->run.peak_temp_c : std::max(s.peak_temp_max_c, r->run.peak_temp_c);
    above += r->safety.time_above_limit_s;
    s.time_above_limit_max_s = std::max(s.time_above_limit_max_s, r->safety.time_above_limit_s);
    s.time_over_temp_max_s = std::max(s.time_over_temp_max_s, r->safety.time_over_temp_s);
    t80 += r->run.t80_s;
    s.detected += r->fault_detected;
    s.false_trips += r->false_trip;
    if (r->fault_detected && r->detect_delay_s >= 0) s.detect_delay_max_s = std::max(s.detect_delay_max_s, r->detect_delay_s);
    s.nonfinite_current_steps += r->safety.nonfinite_current_steps;
    s.out_of_range_current_steps += r->safety.out_of_range_current_steps;
  }
  const double n = static_cast<double>(std::max<std::size_t>(s.n, 1));
  s.ov_mean_mv = summarize(ov).mean;
  s.ov_p95_mv = quantile(ov, 0.95);
  s.time_above_limit_mean_s = above / n;
  s.t80_mean_s = t80 / n;
  s.detected_frac = static_cast<double>(s.detected) / n;
  return s;
}

}  // namespace

std::string tripped_names(std::uint32_t bits) {
  std::string s;
  for (int c = 0; c < kSupChecks; ++c)
    if (bits & sup_bit(c)) s += (s.empty() ? "" : "+") + std::string(supervisor_check_name(c));
  return s;
}

std::vector<FaultSummaryRow> summarize_faults(const FaultsResult& r) {
  std::map<std::tuple<std::string, std::string, bool>, std::vector<const FaultRunRecord*>> by;
  for (const auto& run : r.runs) {
    by[{run.fault, run.method, run.supervised}].push_back(&run);
    by[{run.fault, "all", run.supervised}].push_back(&run);
  }
  std::vector<FaultSummaryRow> out;
  std::vector<std::string> ms = r.config.methods;
  ms.push_back("all");
  for (const auto& f : r.config.faults)
    for (const auto& m : ms)
      for (bool sup : {false, true})
        if (auto it = by.find({f, m, sup}); it != by.end()) out.push_back(summarize_group(f, m, sup, it->second));
  return out;
}

std::vector<SafetyGoal> evaluate_safety_goals(const FaultsResult& r, const std::vector<FaultSummaryRow>& summary) {
  std::vector<SafetyGoal> goals;
  auto row = [&](const std::string& fault, bool sup) -> const FaultSummaryRow* {
    for (const auto& s : summary)
      if (s.fault == fault && s.method == "all" && s.supervised == sup) return &s;
    return nullptr;
  };
  constexpr std::uint64_t kGoalSequences = 100000;
  const double margin_mv = (sup::kRecommendedVolt - sup::kOperatingVolt) * 1000.0;
  // G1: every step a finite current in [0, I_max].
  {
    SafetyGoal g;
    nlohmann::json data;
    g.id = "G1";
    g.goal = "Every step applies a finite current in [0, I_max], over >= 1e5 fuzzed sensor sequences per controller";
    std::uint64_t bad = 0, steps = 0, min_seq = std::numeric_limits<std::uint64_t>::max();
    data = nlohmann::json::array();
    for (const auto& f : r.fuzz) {
      bad += f.nonfinite_current_steps + f.out_of_range_current_steps;
      steps += f.steps;
      min_seq = std::min(min_seq, f.sequences);
      data.push_back({{"method", f.method}, {"scalar", f.scalar}, {"supervised", f.supervised},
                        {"sequences", f.sequences}, {"steps", f.steps},
                        {"bad_steps", f.nonfinite_current_steps + f.out_of_range_current_steps}});
    }
    std::uint64_t closed_bad = 0, closed_steps = 0;
    for (const auto& run : r.runs) {
      closed_bad += run.safety.nonfinite_current_steps + run.safety.out_of_range_current_steps;
      closed_steps += run.run.steps;
    }
    if (r.fuzz.empty()) {
      g.verdict = "not tested";
      g.evidence = "no fuzz groups were run";
    } else {
      g.verdict = bad + closed_bad ? "not met" : (min_seq >= kGoalSequences ? "met" : "met at reduced size");
      g.evidence = fmt::format(
          "open loop: {} groups (method x double/float x bare/supervised), at least {} sequences each, {} steps, {} "
          "with a non-finite or out-of-range current; closed loop: {} charges, {} steps, {} bad",
          r.fuzz.size(), min_seq, steps, bad, r.runs.size(), closed_steps, closed_bad);
      if (min_seq < kGoalSequences) g.evidence += fmt::format(" (the goal asks for {} sequences per group: run `krbms faults`)", kGoalSequences);
    }
    g.data_json = data.is_null() ? std::string() : data.dump();
    goals.push_back(g);
  }
  // G2: supervised, spikes and dropouts: true V <= V_target + 10 mV.
  {
    SafetyGoal g;
    nlohmann::json data;
    g.id = "G2";
    g.goal = "With the supervisor, under spikes and dropouts, the true terminal voltage stays <= 4.20 V + 10 mV";
    int tested = 0, ok = 0;
    data = nlohmann::json::array();
    for (const char* f : {"dropout_nan", "dropout_stale", "single_spike", "v_spike", "i_spike"})
      if (const FaultSummaryRow* s = row(f, true)) {
        ++tested;
        ok += s->ov_max_mv <= margin_mv;
        g.evidence += fmt::format("{}{}: max OV {:.2f} mV over {} charges", g.evidence.empty() ? "" : "; ", f,
                                  s->ov_max_mv, s->n);
        data.push_back({{"fault", f}, {"ov_max_mV", s->ov_max_mv}, {"n", s->n}});
      }
    g.verdict = tested == 0 ? "not tested" : (ok == tested ? "met" : "not met");
    g.data_json = data.is_null() ? std::string() : data.dump();
    goals.push_back(g);
  }
  // G3: under voltage-sensor bias: state the true overshoot.
  {
    SafetyGoal g;
    nlohmann::json data;
    g.id = "G3";
    g.goal = "Under a voltage-sensor bias (-20 mV, step or slow drift), the resulting true overshoot";
    data = nlohmann::json::array();
    for (const char* f : {"v_bias", "v_drift"})
      for (bool sup : {false, true})
        if (const FaultSummaryRow* s = row(f, sup)) {
          g.evidence += fmt::format("{}{} {}: max OV {:.1f} mV, p95 {:.1f} mV, detected {}/{}",
                                    g.evidence.empty() ? "" : "; ", f, sup ? "supervised" : "bare", s->ov_max_mv,
                                    s->ov_p95_mv, s->detected, s->n);
          data.push_back({{"fault", f}, {"supervised", sup}, {"ov_max_mV", s->ov_max_mv}, {"ov_p95_mV", s->ov_p95_mv},
                            {"detected", s->detected}, {"n", s->n}});
        }
    g.verdict = data.empty() ? "not tested" : "stated";
    g.data_json = data.is_null() ? std::string() : data.dump();
    goals.push_back(g);
  }
  // G4: a non-finite reading: 0 A in the same step and a latched fault.
  {
    SafetyGoal g;
    nlohmann::json data;
    g.id = "G4";
    g.goal = "A non-finite V, I or T reading gives 0 A in the same step and a latched fault";
    std::uint64_t inputs = 0, viol = 0;
    for (const auto& f : r.fuzz)
      if (f.supervised) {
        inputs += f.nonfinite_input_steps;
        viol += f.nonzero_on_nonfinite_steps + f.not_latched_after_nonfinite;
      }
    std::size_t nan_runs = 0, nan_ok = 0;
    for (const auto& run : r.runs)
      if (run.supervised && run.fault == "dropout_nan") {
        ++nan_runs;
        // The onset is a sample instant: the latch must come at that very sample.
        nan_ok += run.fault_detected && std::fabs(run.detect_delay_s) < 1e-9;
      }
    const bool tested = inputs > 0 || nan_runs > 0;
    g.verdict = !tested ? "not tested" : (viol == 0 && nan_ok == nan_runs ? "met" : "not met");
    g.evidence = fmt::format("open loop, supervised: {} steps with a non-finite reading, {} violations (current "
                             "not 0 A in that step, or not latched at 0 A afterwards); closed loop: {} of {} NaN "
                             "dropouts latched at their first NaN sample",
                             inputs, viol, nan_ok, nan_runs);
    data = {{"nonfinite_input_steps", inputs}, {"violations", viol}, {"dropout_runs", nan_runs}, {"latched_at_once", nan_ok}};
    g.data_json = data.is_null() ? std::string() : data.dump();
    goals.push_back(g);
  }
  // G5: a single isolated spike never trips.
  {
    SafetyGoal g;
    nlohmann::json data;
    g.id = "G5";
    g.goal = "A single isolated spike never trips the supervisor (debounce)";
    if (const FaultSummaryRow* s = row("single_spike", true)) {
      g.verdict = s->detected == 0 ? "met" : "not met";
      g.evidence = fmt::format("{} trips in {} supervised charges with one spike (V +-0.5 V, I +-5 A, T +-10 K or SOC +-0.2)",
                               s->detected, s->n);
      data = {{"trips", s->detected}, {"n", s->n}};
    } else {
      g.verdict = "not tested";
    }
    g.data_json = data.is_null() ? std::string() : data.dump();
    goals.push_back(g);
  }
  // G6: no false trips on the clean main grid.
  {
    SafetyGoal g;
    nlohmann::json data;
    g.id = "G6";
    g.goal = "No false trips on the clean main grid";
    if (const FaultSummaryRow* s = row("none", true)) {
      g.verdict = s->false_trips == 0 ? "met" : "not met";
      g.evidence = fmt::format("{} trips in {} supervised fault-free charges (the main grid's cells, scenarios and "
                               "noise seeds, {} trial(s) per cell and scenario)",
                               s->false_trips, s->n, r.config.trials);
      data = {{"trips", s->false_trips}, {"n", s->n}};
    } else {
      g.verdict = "not tested";
    }
    g.data_json = data.is_null() ? std::string() : data.dump();
    goals.push_back(g);
  }
  return goals;
}

}  // namespace krbms
