// krbms bench: every controller step, ridge refits, the plant, whole charges
// and the main grid, timed on this machine (docs/firmware.md).
#include <fcntl.h>
#include <sched.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <utility>

#include "krbms/control/controllers.hpp"
#include "core_commands_internal.hpp"

namespace krbms::cli_core {
namespace {

using Json = nlohmann::ordered_json;

volatile double g_sink = 0.0;  // keeps results alive

double ns_between(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double, std::nano>(b - a).count();
}

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const double pos = q * static_cast<double>(v.size() - 1);
  const auto lo = static_cast<std::size_t>(std::floor(pos));
  const std::size_t hi = std::min(lo + 1, v.size() - 1);
  return v[lo] + (pos - static_cast<double>(lo)) * (v[hi] - v[lo]);
}
double median(const std::vector<double>& v) { return percentile(v, 0.5); }

/// The cost of one Clock::now() pair, subtracted from single-step samples.
double clock_overhead_ns() {
  std::vector<double> v;
  for (int k = 0; k < 20000; ++k) {
    const auto a = Clock::now();
    const auto b = Clock::now();
    v.push_back(ns_between(a, b));
  }
  return median(v);
}

struct StepTiming {
  double mean_ns = 0, p50_ns = 0, p99_ns = 0, p999_ns = 0, max_ns = 0;
};

template <class S>
StepTiming time_steps(const SimRequest& req, const std::vector<Measurement<double>>& stream, int batch_reps,
                      int latency_reps, double overhead_ns) {
  auto c = controller_for<S>(req);
  std::vector<Measurement<S>> ms;
  for (const auto& m : stream) ms.push_back(convert_measurement<S>(m));
  double acc = 0;
  for (const auto& m : ms) acc += static_cast<double>(c->step(m).current_a);  // warm-up
  std::vector<double> means, lat;
  for (int r = 0; r < batch_reps; ++r) {
    c->reset();
    const auto a = Clock::now();
    for (const auto& m : ms) acc += static_cast<double>(c->step(m).current_a);
    means.push_back(ns_between(a, Clock::now()) / static_cast<double>(ms.size()));
  }
  lat.reserve(ms.size() * static_cast<std::size_t>(latency_reps));
  for (int r = 0; r < latency_reps; ++r) {
    c->reset();
    for (const auto& m : ms) {
      const auto a = Clock::now();
      acc += static_cast<double>(c->step(m).current_a);
      const auto b = Clock::now();
      lat.push_back(std::max(0.0, ns_between(a, b) - overhead_ns));
    }
  }
  g_sink = g_sink + acc;
  StepTiming t;
  t.mean_ns = median(means);
  t.p50_ns = percentile(lat, 0.50);
  t.p99_ns = percentile(lat, 0.99);
  t.p999_ns = percentile(lat, 0.999);
  t.max_ns = lat.empty() ? 0.0 : *std::max_element(lat.begin(), lat.end());
  return t;
}

/// krbms_step / krbms_stepf per step (the firmware's call), median of batch means.
template <class S>
double time_capi(krbms_method method, const SimRequest& req, const std::vector<Measurement<double>>& stream,
                 const std::vector<double>& frozen, int reps) {
  const EcmModel<double> m = believed_model(req.cell, req.scenario);
  const ChargeContext<double> c = charge_context(req.cell, req.scenario);
  using P = std::conditional_t<std::is_same_v<S, float>, krbms_paramsf, krbms_params>;
  using H = std::conditional_t<std::is_same_v<S, float>, krbms_controllerf, krbms_controller>;
  using M = std::conditional_t<std::is_same_v<S, float>, krbms_measurementf, krbms_measurement>;
  using O = std::conditional_t<std::is_same_v<S, float>, krbms_outputf, krbms_output>;
  P p;
  if constexpr (std::is_same_v<S, float>) krbms_params_defaultf(&p, method);
  else krbms_params_default(&p, method);
  p.r0_ohm = static_cast<S>(m.r0_ohm);
  p.r1_ohm = static_cast<S>(m.r1_ohm);
  p.c1_farad = static_cast<S>(m.c1_farad);
  p.r2_ohm = static_cast<S>(m.r2_ohm);
  p.c2_farad = static_cast<S>(m.c2_farad);
  p.q_ah = static_cast<S>(m.q_ah);
  p.ocv_points = m.ocv.n;
  for (int k = 0; k < m.ocv.n; ++k) {
    p.ocv_soc[k] = static_cast<S>(m.ocv.x[k]);
    p.ocv_volt[k] = static_cast<S>(m.ocv.y[k]);
  }
  p.v_target_volt = static_cast<S>(c.v_target_volt);
  p.i_max_amp = static_cast<S>(c.i_max_amp);
  p.dt_s = static_cast<S>(c.dt_s);
  p.soh_est = static_cast<S>(c.soh_est);
  for (std::size_t k = 0; k < frozen.size() && k < KRBMS_MAX_WEIGHTS; ++k) p.kr_frozen_w2[k] = static_cast<S>(frozen[k]);
  static H h;  // ~8 KiB: not on the stack
  krbms_status st;
  if constexpr (std::is_same_v<S, float>) st = krbms_initf(&h, &p);
  else st = krbms_init(&h, &p);
  if (st != KRBMS_OK) throw InputError(std::string("C API init: ") + krbms_status_string(st));
  std::vector<M> ms;
  for (const auto& x : stream) ms.push_back(M{static_cast<S>(x.time_s), static_cast<S>(x.v_volt),
                                              static_cast<S>(x.i_amp), static_cast<S>(x.temp_c), static_cast<S>(x.soc)});
  double acc = 0;
  std::vector<double> means;
  for (int r = 0; r <= reps; ++r) {  // pass 0: warm-up
    if constexpr (std::is_same_v<S, float>) krbms_resetf(&h);
    else krbms_reset(&h);
    O o;
    const auto a = Clock::now();
    for (const auto& x : ms) {
      if constexpr (std::is_same_v<S, float>) krbms_stepf(&h, &x, &o);
      else krbms_step(&h, &x, &o);
      acc += static_cast<double>(o.current_a);
    }
    if (r > 0) means.push_back(ns_between(a, Clock::now()) / static_cast<double>(ms.size()));
  }
  g_sink = g_sink + acc;
  return median(means);
}

struct RefitTiming {
  double median_us = 0, p99_us = 0, window_fit_us = 0;
};

template <class S, KrHead H>
RefitTiming time_refit(const SimRequest& req, const std::vector<Measurement<double>>& stream, int reps, int per_rep) {
  using C = KrController<S, H>;
  KrConfig<S> cfg;
  cfg.refit_every = 1 << 30;  // fill the window without refitting
  C c(convert_model<S>(believed_model(req.cell, req.scenario)), convert_context<S>(charge_context(req.cell, req.scenario)),
      cfg);
  for (std::size_t n = 0; n < 600 && n < stream.size(); ++n) c.step(convert_measurement<S>(stream[n]));
  int ok = 0;
  std::vector<double> means, single;
  for (int r = 0; r <= reps; ++r) {
    const auto a = Clock::now();
    for (int k = 0; k < per_rep; ++k) ok += c.refit() ? 1 : 0;
    if (r > 0) means.push_back(ns_between(a, Clock::now()) / 1000.0 / per_rep);
  }
  const double oh = clock_overhead_ns();
  for (int k = 0; k < per_rep * 2; ++k) {
    const auto a = Clock::now();
    ok += c.refit() ? 1 : 0;
    single.push_back(std::max(0.0, ns_between(a, Clock::now()) - oh) / 1000.0);
  }
  WindowMatrix<S, C::kMaxWindow, C::kN> phi;
  Eigen::Matrix<S, C::kMaxWindow, 1> y;
  c.window(phi, y);
  typename C::Hidden w;
  std::vector<double> fits;
  for (int r = 0; r <= reps; ++r) {
    const auto a = Clock::now();
    for (int k = 0; k < per_rep; ++k) ok += ridge_solve<S, C::kMaxWindow, C::kN>(phi, y, cfg.lambda, w) ? 1 : 0;
    if (r > 0) fits.push_back(ns_between(a, Clock::now()) / 1000.0 / per_rep);
  }
  g_sink = g_sink + ok + static_cast<double>(w[0]);
  RefitTiming t;
  t.median_us = median(means);
  t.p99_us = percentile(single, 0.99);
  t.window_fit_us = median(fits);
  return t;
}

/// What simulate() does for the plant each step: two terminal voltages, the
/// exact step and the resistances of the new state.
double time_plant_ns(int n, int reps) {
  const CellParams cell = builtin_cell("RW9");
  const Scenario sc = builtin_scenario("S5");
  const TheveninPlant plant(cell, plant_conditions(sc));
  const double i = ceiling_current_a(cell, sc), a_th = plant.thermal_decay(sc.dt_s);
  std::vector<double> means;
  double acc = 0;
  for (int r = 0; r <= reps; ++r) {
    PlantState x = plant.initial_state(sc.soc0);
    Resistances res = plant.resistances(x);
    const auto a = Clock::now();
    for (int k = 0; k < n; ++k) {
      acc += plant.terminal_voltage(x, i, res);
      plant.step(x, i, sc.dt_s, res, a_th);
      res = plant.resistances(x);
      acc += plant.terminal_voltage(x, i, res);
    }
    if (r > 0) means.push_back(ns_between(a, Clock::now()) / n);
  }
  g_sink = g_sink + acc;
  return median(means);
}

double time_sensor_ns(int n, int reps) {
  const SensorNoise noise{};
  Rng rng(42);
  std::vector<double> means;
  double acc = 0;
  for (int r = 0; r <= reps; ++r) {
    const auto a = Clock::now();
    for (int k = 0; k < n; ++k) acc += measure(TrueReading{double(k), 4.0, 2.0, 25.0, 0.5}, noise, rng).v_volt;
    if (r > 0) means.push_back(ns_between(a, Clock::now()) / n);
  }
  g_sink = g_sink + acc;
  return median(means);
}

std::string first_line_value(const char* path, const char* key) {
  std::ifstream f(path);
  std::string line;
  while (std::getline(f, line))
    if (line.rfind(key, 0) == 0) {
      const auto c = line.find(':');
      return c == std::string::npos ? line : line.substr(c + 2);
    }
  return "unknown";
}

std::string load_average() {
  std::ifstream f("/proc/loadavg");
  std::string a, b, c;
  f >> a >> b >> c;
  return a + " " + b + " " + c;
}

std::string utc_now() {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[64];
  std::strftime(buf, sizeof buf, "%Y-%m-%d %H:%M UTC", &tm);
  return buf;
}

}  // namespace

/// Pins the calling thread to one logical CPU for its lifetime; restores the
/// previous affinity (so the grid's worker threads get every CPU again).
class CpuPin {
 public:
  explicit CpuPin(int cpu) {
    if (cpu < 0) return;
    if (sched_getaffinity(0, sizeof(old_), &old_) != 0) throw UsageError("bench --cpu: cannot read the CPU affinity");
    if (cpu >= CPU_SETSIZE || !CPU_ISSET(cpu, &old_))
      throw UsageError("bench --cpu " + std::to_string(cpu) + ": not one of this process's CPUs");
    cpu_set_t one;
    CPU_ZERO(&one);
    CPU_SET(cpu, &one);
    if (sched_setaffinity(0, sizeof(one), &one) != 0) throw UsageError("bench --cpu: cannot set the CPU affinity");
    pinned_ = true;
  }
  ~CpuPin() { release(); }
  void release() {
    if (pinned_) sched_setaffinity(0, sizeof(old_), &old_);
    pinned_ = false;
  }
  CpuPin(const CpuPin&) = delete;
  CpuPin& operator=(const CpuPin&) = delete;

 private:
  cpu_set_t old_{};
  bool pinned_ = false;
};

/// Repetition counts of one bench run (--quick: a few seconds).
struct BenchReps {
  int step, latency, charge, refit, refit_n;
  std::uint64_t grid_trials;
  explicit BenchReps(bool quick)
      : step(quick ? 2 : 15), latency(quick ? 1 : 10), charge(quick ? 1 : 5), refit(quick ? 3 : 15),
        refit_n(quick ? 200 : 2000), grid_trials(quick ? 2 : 20) {}
};

Json machine_json(bool quick) {
  return {{"cpu", first_line_value("/proc/cpuinfo", "model name")},
          {"logical_cpus", std::thread::hardware_concurrency()},
#ifdef __VERSION__
          {"compiler", std::string("g++ ") + __VERSION__},
#endif
          {"date", utc_now()},
          {"loadavg_before", load_average()},
          {"quick", quick},
          // the K-R kernels the C++ controllers run (krbms/base/simd.hpp; KRBMS_NO_AVX=1 forces sse2)
          {"simd", simd::avx() ? "avx" : "sse2"}};
}

/// Per-method timings, keyed by method name (the JSON objects of the same names).
struct MethodTimings {
  Json step_ns, p50, p99, p999, pmax, f32_ns, f32_p99, f32_p999, capi, capi_f32, state, state_f32, charge, sim_step;
  /// The K-R family's steps again with the AVX kernels off (simd.hpp), in the
  /// same run: what the run-time choice is worth (empty without AVX).
  Json sse2_ns, sse2_f32_ns;
  std::vector<std::string> skipped;
};

/// Every method's controller on the recorded stream (double, float, C API) and its whole charge.
MethodTimings time_methods(const SimRequest& base, const Replay& rp, const std::vector<double>& frozen,
                           const BenchReps& n, double overhead) {
  MethodTimings m;
  for (const auto& info : methods()) {
    SimRequest req = base;
    req.method = info.name;
    if (info.name == "kr_frozen") req.params.frozen_w2 = frozen;
    try {
      const StepTiming d = time_steps<double>(req, rp.readings, n.step, n.latency, overhead);
      const StepTiming f = time_steps<float>(req, rp.readings, n.step, n.latency, overhead);
      m.step_ns[info.name] = d.mean_ns;
      m.p50[info.name] = d.p50_ns;
      m.p99[info.name] = d.p99_ns;
      m.p999[info.name] = d.p999_ns;
      m.pmax[info.name] = d.max_ns;
      m.f32_ns[info.name] = f.mean_ns;
      m.f32_p99[info.name] = f.p99_ns;
      m.f32_p999[info.name] = f.p999_ns;
      if (simd::avx() && info.name.rfind("kr", 0) == 0) {
        simd::set_avx(false);
        m.sse2_ns[info.name] = time_steps<double>(req, rp.readings, n.step, 0, overhead).mean_ns;
        m.sse2_f32_ns[info.name] = time_steps<float>(req, rp.readings, n.step, 0, overhead).mean_ns;
        simd::set_avx(true);
      }
      std::vector<double> ch;
      double steps = 1;
      for (int r = 0; r < n.charge; ++r) {
        const auto a = Clock::now();
        const SimResult res = simulate(req);
        ch.push_back(ns_between(a, Clock::now()) / 1e6);
        g_sink = g_sink + res.record.ov_mv;
        steps = static_cast<double>(res.record.steps);
      }
      m.charge[info.name] = median(ch);
      m.sim_step[info.name] = median(ch) * 1e6 / steps;  // plant + sensors + controller + metrics
    } catch (const std::exception& e) {
      m.skipped.push_back(info.name + ": " + e.what());
      continue;
    }
    krbms_method cm;
    if (krbms_method_from_name(info.name.c_str(), &cm) == KRBMS_OK) {
      m.capi[info.name] = time_capi<double>(cm, req, rp.readings, frozen, n.step);
      m.capi_f32[info.name] = time_capi<float>(cm, req, rp.readings, frozen, n.step);
      m.state[info.name] = krbms_state_bytes(cm);
      m.state_f32[info.name] = krbms_state_bytesf(cm);
    }
  }
  return m;
}

/// The ridge refits (KR_full and KR_linear, double and float) into j.
void time_refits(Json& j, const SimRequest& base, const Replay& rp, const BenchReps& n) {
  const RefitTiming rf64 = time_refit<double, KrHead::kReservoir>(base, rp.readings, n.refit, n.refit_n);
  const RefitTiming rf32 = time_refit<float, KrHead::kReservoir>(base, rp.readings, n.refit, n.refit_n);
  const RefitTiming rl64 = time_refit<double, KrHead::kLinear>(base, rp.readings, n.refit, n.refit_n);
  const RefitTiming rl32 = time_refit<float, KrHead::kLinear>(base, rp.readings, n.refit, n.refit_n);
  j["refit_us"] = {{"kr_full_f64", rf64.median_us}, {"kr_full_f32", rf32.median_us},
                   {"kr_linear_f64", rl64.median_us}, {"kr_linear_f32", rl32.median_us}};
  j["refit_p99_us"] = {{"kr_full_f64", rf64.p99_us}, {"kr_full_f32", rf32.p99_us},
                       {"kr_linear_f64", rl64.p99_us}, {"kr_linear_f32", rl32.p99_us}};
  j["window_fit_us"] = {{"kr_full_f64", rf64.window_fit_us}, {"kr_full_f32", rf32.window_fit_us},
                        {"kr_linear_f64", rl64.window_fit_us}, {"kr_linear_f32", rl32.window_fit_us}};
}

/// The main grid without MPC tuning on `threads` threads: charges and seconds.
std::pair<std::size_t, double> run_main_grid(std::uint64_t trials, unsigned threads) {
  GridConfig g;
  for (const auto& c : builtin_cell_names()) g.cells.push_back(builtin_cell(c));
  g.scenarios = builtin_scenarios();
  g.methods = main_grid_methods();
  g.trials = trials;
  g.threads = threads;
  const auto a = Clock::now();
  const std::size_t charges = run_grid(g).size();
  return {charges, ns_between(a, Clock::now()) / 1e9};
}

/// Peak resident memory [kB] of `krbms grid --trials N --no-tune` run as a
/// child process of this very binary (what a user runs: records streamed to
/// its files), or -1 when it cannot be run.
double grid_child_peak_kb(std::uint64_t trials, unsigned threads) {
  char tmpl[] = "/tmp/krbms_bench_grid_XXXXXX";
  if (!mkdtemp(tmpl)) return -1;
  const std::string out = std::string(tmpl) + "/g";
  const std::string t = std::to_string(trials), th = std::to_string(threads);
  double kb = -1;
  const pid_t pid = fork();
  if (pid == 0) {
    const int null = open("/dev/null", O_WRONLY);
    if (null >= 0) {
      dup2(null, 1);
      dup2(null, 2);
    }
    execl("/proc/self/exe", "krbms", "grid", "--trials", t.c_str(), "--threads", th.c_str(), "--no-tune", "--quiet",
          "--out", out.c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  int status = 0;
  rusage ru{};
  if (pid > 0 && wait4(pid, &status, 0, &ru) == pid && WIFEXITED(status) && WEXITSTATUS(status) == 0)
    kb = static_cast<double>(ru.ru_maxrss);
  std::error_code ec;
  std::filesystem::remove_all(tmpl, ec);
  return kb;
}

/// The main grid without MPC tuning, on every CPU (grid_s), and issue 29
/// item 5's figures: charges per second on 1 thread and on every CPU, and
/// the peak memory a grid adds per 1 000 charges (the slope of `krbms grid`'s
/// peak resident memory from a 5-trial to a 50-trial grid, 240 and 2 400
/// charges), into j.
void time_grid(Json& j, const BenchOptions& opt, std::uint64_t trials) {
  const unsigned all = opt.threads == 0 ? std::max(1u, std::thread::hardware_concurrency()) : opt.threads;
  const auto [charges, seconds] = run_main_grid(trials, all);
  j["grid_s"] = seconds * 20.0 / static_cast<double>(trials);
  j["grid_measured_s"] = seconds;
  j["grid_runs_measured"] = charges;
  j["grid_trials_measured"] = trials;
  j["grid_extrapolated_to_20_trials"] = trials != 20;
  j["grid_threads"] = all;
  Json rate = Json::object();
  rate["1"] = all == 1 ? static_cast<double>(charges) / seconds : [&] {
    const auto [c1, s1] = run_main_grid(trials, 1);
    return static_cast<double>(c1) / s1;
  }();
  rate[std::to_string(all)] = static_cast<double>(charges) / seconds;
  j["grid_charges_per_s"] = rate;  // by thread count
  const std::size_t per_trial = builtin_cell_names().size() * builtin_scenarios().size() * main_grid_methods().size();
  const double small = grid_child_peak_kb(5, all), big = grid_child_peak_kb(50, all);
  j["grid_peak_kb"] = {{"trials_5", small}, {"trials_50", big}};
  j["grid_peak_kb_per_1000_charges"] =
      small < 0 || big < 0 ? Json() : Json(std::max(0.0, big - small) * 1000.0 / (static_cast<double>(per_trial) * (50 - 5)));
}

/// The issues' targets on this machine, each with its value and whether it is met.
Json bench_targets(const Json& j, const MethodTimings& m) {
  auto num = [&j](const char* a1, const char* a2) {
    return j.contains(a1) && j[a1].contains(a2) ? j[a1][a2].get<double>() : NAN;
  };
  double worst_p999 = 0;
  for (const auto& [k, v] : m.p999.items()) worst_p999 = std::max(worst_p999, v.get<double>());
  for (const auto& [k, v] : m.f32_p999.items()) worst_p999 = std::max(worst_p999, v.get<double>());
  Json targets = Json::array();
  auto target = [&targets](const std::string& what, double value, double limit, const std::string& unit) {
    targets.push_back({{"what", what}, {"value", value}, {"limit", limit}, {"unit", unit}, {"ok", value <= limit}});
  };
  target("K-R step, refits amortized (double)", num("step_ns", "kr"), 200, "ns");
  target("whole K-R charge, RW9 S5 (double)", num("charge_ms", "kr"), 2, "ms");
  target("KR_full refit 60x16 (double)", num("refit_us", "kr_full_f64"), 3, "us");
  target("KR_linear refit (double)", num("refit_us", "kr_linear_f64"), 1, "us");
  target("worst step p99.9, any method or precision", worst_p999, 10000, "ns");
  target("KR_full state (double)", num("state_bytes", "kr"), 8192, "B");
  // Issue 17: the recommended controller within 2x the K-R step, in the same run.
  target("recommended step / K-R step (double)", num("step_ns", "recommended") / num("step_ns", "kr"), 2, "x");
  return targets;
}

/// The human-readable report of a bench run.
void print_bench(const Json& j, const MethodTimings& m, const BenchOptions& opt, double overhead) {
  const auto& mc = j["machine"];
  const auto grid_trials = j["grid_trials_measured"].get<std::uint64_t>();
  std::printf("krbms bench%s: %s, %u logical CPUs, %s, %s kernels, %s; load %s -> %s\n", opt.quick ? " --quick" : "",
              mc["cpu"].get<std::string>().c_str(), mc["logical_cpus"].get<unsigned>(),
              mc.contains("compiler") ? mc["compiler"].get<std::string>().c_str() : "unknown compiler",
              mc["simd"].get<std::string>().c_str(),
              mc["date"].get<std::string>().c_str(), mc["loadavg_before"].get<std::string>().c_str(),
              j["loadavg_after"].get<std::string>().c_str());
  std::printf("stream: %s; clock overhead %.0f ns subtracted from single-step samples\n",
              j["stream"].get<std::string>().c_str(), overhead);
  std::printf("single-thread measurements on CPU %d -> %d%s\n\n", mc["cpu_at_start"].get<int>(),
              mc["cpu_at_end"].get<int>(), opt.cpu >= 0 ? " (pinned)" : " (not pinned: --cpu N pins them)");
  std::printf("controller step [ns]    mean    p50    p99  p99.9     max | f32 mean  f32 p99 | C API f64  f32 | state B f64   f32 | charge ms  sim step ns\n");
  for (const auto& [k, v] : m.step_ns.items()) {
    auto get = [&k = k](const Json& o) { return o.contains(k) ? o[k].get<double>() : NAN; };
    std::printf("  %-14s %9.0f %6.0f %6.0f %6.0f %7.0f | %8.0f %8.0f | %9.0f %4.0f | %11.0f %5.0f | %9.2f %12.0f\n",
                k.c_str(), v.get<double>(), get(m.p50), get(m.p99), get(m.p999), get(m.pmax), get(m.f32_ns),
                get(m.f32_p99), get(m.capi), get(m.capi_f32), get(m.state), get(m.state_f32), get(m.charge),
                get(m.sim_step));
  }
  if (!m.sse2_ns.empty()) {
    std::printf("\nthe same steps with the AVX kernels off (SSE2; mean ns, double / float):");
    for (const auto& [k, v] : m.sse2_ns.items())
      std::printf(" %s %.0f / %.0f", k.c_str(), v.get<double>(), m.sse2_f32_ns[k].get<double>());
    std::printf("\n");
  }
  std::printf("\nridge refit [us]        sliding stats (median, p99)   from-scratch window fit\n");
  for (const char* k : {"kr_full_f64", "kr_full_f32", "kr_linear_f64", "kr_linear_f32"})
    std::printf("  %-20s %10.3f %10.3f %18.3f\n", k, j["refit_us"][k].get<double>(), j["refit_p99_us"][k].get<double>(),
                j["window_fit_us"][k].get<double>());
  std::printf("\nplant step %.0f ns, sensor reading %.0f ns\n", j["plant_step_ns"].get<double>(),
              j["sensor_ns"].get<double>());
  std::printf("main grid (4 cells x 3 scenarios x 4 methods x 20 trials, %u threads, no MPC tuning): %.2f s%s\n",
              j["grid_threads"].get<unsigned>(), j["grid_s"].get<double>(),
              grid_trials != 20 ? (" (extrapolated from " + std::to_string(grid_trials) + " trials)").c_str() : "");
  for (const auto& [k, v] : j["grid_charges_per_s"].items())
    std::printf("  on %s thread%s: %.0f charges/s\n", k.c_str(), k == "1" ? "" : "s", v.get<double>());
  if (j["grid_peak_kb_per_1000_charges"].is_null())
    std::printf("  peak memory per 1 000 charges: unknown (krbms grid could not be run as a child)\n");
  else
    std::printf("  krbms grid peak memory: %.0f kB at 5 trials, %.0f kB at 50: %.0f kB per 1 000 charges\n",
                j["grid_peak_kb"]["trials_5"].get<double>(), j["grid_peak_kb"]["trials_50"].get<double>(),
                j["grid_peak_kb_per_1000_charges"].get<double>());
  std::printf("C handles: krbms_controller %zu B, krbms_controllerf %zu B\n\ntargets:\n", sizeof(krbms_controller),
              sizeof(krbms_controllerf));
  for (const auto& t : j["targets"])
    std::printf("  [%s] %-44s %10.3f %s (limit %g)\n", t["ok"].get<bool>() ? "ok" : "MISS",
                t["what"].get<std::string>().c_str(), t["value"].get<double>(), t["unit"].get<std::string>().c_str(),
                t["limit"].get<double>());
  for (const auto& s : m.skipped) std::printf("skipped %s\n", s.c_str());
  std::printf("(timings on a shared machine are noisy: repeat, pin with --cpu and compare medians; make callgrind "
              "counts instructions)\n");
}

int run_bench(const BenchOptions& opt) {
  const BenchReps n(opt.quick);
  Json j;
  j["machine"] = machine_json(opt.quick);
  CpuPin pin(opt.cpu);
  j["machine"]["cpu_pinned"] = opt.cpu;
  j["machine"]["cpu_at_start"] = sched_getcpu();

  // The readings of one K-R charge, RW9 S5 trial 0: the same stream for every method.
  SimRequest base;
  base.cell = builtin_cell("RW9");
  base.scenario = builtin_scenario("S5");
  base.method = "kr";
  const Replay rp = replay_charge(base);
  const std::vector<double> frozen = learned_weights(rp);
  const double overhead = clock_overhead_ns();
  j["clock_overhead_ns"] = overhead;
  j["stream"] = "sensor readings of RW9 S5 trial 0 under K-R, " + std::to_string(rp.readings.size()) + " steps";

  const MethodTimings m = time_methods(base, rp, frozen, n, overhead);
  j["step_ns"] = m.step_ns;
  j["step_p50_ns"] = m.p50;
  j["step_p99_ns"] = m.p99;
  j["step_p999_ns"] = m.p999;
  j["step_max_ns"] = m.pmax;
  j["step_f32_ns"] = m.f32_ns;
  j["step_sse2_ns"] = m.sse2_ns;
  j["step_sse2_f32_ns"] = m.sse2_f32_ns;
  j["step_f32_p99_ns"] = m.f32_p99;
  j["step_f32_p999_ns"] = m.f32_p999;
  j["capi_step_ns"] = m.capi;
  j["capi_step_f32_ns"] = m.capi_f32;
  time_refits(j, base, rp, n);
  j["plant_step_ns"] = time_plant_ns(opt.quick ? 20000 : 200000, opt.quick ? 3 : 9);
  j["sensor_ns"] = time_sensor_ns(opt.quick ? 20000 : 200000, opt.quick ? 3 : 9);
  j["charge_ms"] = m.charge;
  j["sim_step_ns"] = m.sim_step;

  j["machine"]["cpu_at_end"] = sched_getcpu();  // of the single-thread measurements
  pin.release();
  time_grid(j, opt, n.grid_trials);
  j["state_bytes"] = m.state;
  j["state_bytes_f32"] = m.state_f32;
  j["handle_bytes"] = {{"krbms_controller", sizeof(krbms_controller)}, {"krbms_controllerf", sizeof(krbms_controllerf)}};
  j["loadavg_after"] = load_average();
  if (!m.skipped.empty()) j["skipped"] = m.skipped;
  j["targets"] = bench_targets(j, m);

  if (opt.json) {
    std::printf("%s\n", j.dump().c_str());
    return 0;
  }
  print_bench(j, m, opt, overhead);
  return 0;
}

}  // namespace krbms::cli_core
