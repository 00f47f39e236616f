// Google Benchmark suite: ns per controller step (mean, and p50/p99/p99.9 of
// single steps), ns per C API step, us per ridge refit, ns per plant step,
// ms per whole charge, s per main grid.
// Run: make bench   (medians of 5 repetitions). `krbms bench` prints the
// same quantities as a table or JSON without Google Benchmark.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <memory>
#include <string>
#include <type_traits>
#include <vector>

#include "krbms/control/kr.hpp"
#include "krbms/study/grid.hpp"
#include "krbms/sim/controller_factory.hpp"
#include "krbms/sim/methods.hpp"
#include "krbms/sim/simulate.hpp"
#include "krbms/sim/builtin_cells.hpp"
#include "krbms/sim/plant.hpp"
#include "krbms/sim/sensors.hpp"
#ifdef KRBMS_HAVE_CORE
#include "krbms_core.h"
#endif

namespace {

using namespace krbms;

SimRequest base_request(const std::string& method) {
  SimRequest r;
  r.cell = builtin_cell("RW9");
  r.scenario = builtin_scenario("S5");
  r.method = method;
  return r;
}

/// The exact sensor readings of one K-R charge (RW9 S5 trial 0), rebuilt
/// from its trace and seed: the same stream for every method.
const std::vector<Measurement<double>>& recorded_stream() {
  static const std::vector<Measurement<double>> stream = [] {
    SimRequest r = base_request("kr");
    r.record_trace = true;
    const SimResult res = simulate(r);
    Rng rng(res.record.seed);
    const SensorNoise noise = sensor_noise(r.scenario);
    std::vector<Measurement<double>> out;
    double i_prev = 0;
    for (const auto& t : res.trace) {
      out.push_back(measure(TrueReading{t.time_s, t.v_true_volt, i_prev, t.temp_c, t.soc_true}, noise, rng));
      i_prev = t.current_a;
    }
    return out;
  }();
  return stream;
}

/// Read-out weights learned by K-R on that stream (for kr_frozen).
const std::vector<double>& frozen_weights() {
  static const std::vector<double> w = [] {
    const SimRequest r = base_request("kr");
    KrController<double, KrHead::kReservoir> c(believed_model(r.cell, r.scenario), charge_context(r.cell, r.scenario),
                                               KrConfig<double>{});
    for (const auto& m : recorded_stream()) c.step(m);
    std::vector<double> out;
    for (int k = 0; k < c.kN; ++k) out.push_back(c.weights()[k]);
    return out;
  }();
  return w;
}

template <class S>
MethodParams<S> params_for(const std::string& method) {
  MethodParams<S> p;
  if (method == "kr_frozen") p.frozen_w2 = frozen_weights();
  return p;
}

template <class S>
std::unique_ptr<Controller<S>> controller(const std::string& method) {
  const CellParams cell = builtin_cell("RW9");
  const Scenario sc = builtin_scenario("S5");
  return make_controller<S>(method, convert_model<S>(believed_model(cell, sc)),
                            convert_context<S>(charge_context(cell, sc)), params_for<S>(method));
}

template <class S>
std::vector<Measurement<S>> stream_as() {
  std::vector<Measurement<S>> ms;
  for (const auto& m : recorded_stream()) ms.push_back(convert_measurement<S>(m));
  return ms;
}

/// Controller step alone (refits amortized), over the recorded stream.
template <class S>
void BM_ControllerStep(benchmark::State& state, std::string method) {
  const auto ms = stream_as<S>();
  auto c = controller<S>(method);
  size_t k = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(c->step(ms[k]));
    if (++k == ms.size()) {
      k = 0;
      c->reset();
    }
  }
  state.SetItemsProcessed(state.iterations());
}

/// Single-step latencies: every step timed alone (clock overhead subtracted),
/// reported as p50, p99, p99.9 and max counters over whole charges.
template <class S>
void BM_StepLatency(benchmark::State& state, std::string method) {
  using Clock = std::chrono::steady_clock;
  const auto ms = stream_as<S>();
  auto c = controller<S>(method);
  std::vector<double> ov;
  for (int k = 0; k < 10000; ++k) {
    const auto a = Clock::now();
    ov.push_back(std::chrono::duration<double, std::nano>(Clock::now() - a).count());
  }
  std::nth_element(ov.begin(), ov.begin() + ov.size() / 2, ov.end());
  const double overhead = ov[ov.size() / 2];
  std::vector<double> lat;
  for (auto _ : state) {
    c->reset();
    for (const auto& m : ms) {
      const auto a = Clock::now();
      benchmark::DoNotOptimize(c->step(m));
      lat.push_back(std::max(0.0, std::chrono::duration<double, std::nano>(Clock::now() - a).count() - overhead));
    }
  }
  std::sort(lat.begin(), lat.end());
  auto q = [&lat](double p) { return lat[static_cast<size_t>(p * static_cast<double>(lat.size() - 1))]; };
  state.counters["p50_ns"] = q(0.5);
  state.counters["p99_ns"] = q(0.99);
  state.counters["p999_ns"] = q(0.999);
  state.counters["max_ns"] = lat.back();
  state.SetItemsProcessed(state.iterations() * static_cast<int64_t>(ms.size()));
}

#ifdef KRBMS_HAVE_CORE
/// krbms_step / krbms_stepf: what a firmware calls.
template <class S>
void BM_CApiStep(benchmark::State& state, krbms_method method) {
  constexpr bool kF = std::is_same_v<S, float>;
  using P = std::conditional_t<kF, krbms_paramsf, krbms_params>;
  using H = std::conditional_t<kF, krbms_controllerf, krbms_controller>;
  using M = std::conditional_t<kF, krbms_measurementf, krbms_measurement>;
  using O = std::conditional_t<kF, krbms_outputf, krbms_output>;
  const SimRequest r = base_request("kr");
  const EcmModel<double> md = believed_model(r.cell, r.scenario);
  const ChargeContext<double> cd = charge_context(r.cell, r.scenario);
  P p;
  if constexpr (kF) krbms_params_defaultf(&p, method);
  else krbms_params_default(&p, method);
  p.r0_ohm = S(md.r0_ohm); p.r1_ohm = S(md.r1_ohm); p.c1_farad = S(md.c1_farad);
  p.r2_ohm = S(md.r2_ohm); p.c2_farad = S(md.c2_farad); p.q_ah = S(md.q_ah);
  p.ocv_points = md.ocv.n;
  for (int k = 0; k < md.ocv.n; ++k) { p.ocv_soc[k] = S(md.ocv.x[k]); p.ocv_volt[k] = S(md.ocv.y[k]); }
  p.v_target_volt = S(cd.v_target_volt); p.i_max_amp = S(cd.i_max_amp); p.dt_s = S(cd.dt_s); p.soh_est = S(cd.soh_est);
  for (size_t k = 0; k < frozen_weights().size(); ++k) p.kr_frozen_w2[k] = S(frozen_weights()[k]);
  static H h;
  krbms_status st;
  if constexpr (kF) st = krbms_initf(&h, &p);
  else st = krbms_init(&h, &p);
  if (st != KRBMS_OK) {
    state.SkipWithError(krbms_status_string(st));
    return;
  }
  std::vector<M> ms;
  for (const auto& x : recorded_stream()) ms.push_back(M{S(x.time_s), S(x.v_volt), S(x.i_amp), S(x.temp_c), S(x.soc)});
  size_t k = 0;
  O o;
  for (auto _ : state) {
    if constexpr (kF) krbms_stepf(&h, &ms[k], &o);
    else krbms_step(&h, &ms[k], &o);
    benchmark::DoNotOptimize(o);
    if (++k == ms.size()) {
      k = 0;
      if constexpr (kF) krbms_resetf(&h);
      else krbms_reset(&h);
    }
  }
  state.SetItemsProcessed(state.iterations());
}
#endif

/// One whole charge (plant + sensors + controller).
void BM_Charge(benchmark::State& state, std::string method) {
  SimRequest r = base_request(method);
  r.params = params_for<double>(method);
  double steps = 0;
  for (auto _ : state) {
    const SimResult res = simulate(r);
    benchmark::DoNotOptimize(res.record.ov_mv);
    steps += res.record.steps;
  }
  state.counters["ns_per_step"] = benchmark::Counter(steps, benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}

/// The controller's refit: the sliding statistics -> 16x16 (or 8x8) Cholesky.
template <class S, KrHead H>
void BM_Refit(benchmark::State& state) {
  const CellParams cell = builtin_cell("RW9");
  const Scenario sc = builtin_scenario("S5");
  KrConfig<S> cfg;
  cfg.refit_every = 1 << 30;  // fill the window without refitting
  KrController<S, H> c(convert_model<S>(believed_model(cell, sc)), convert_context<S>(charge_context(cell, sc)), cfg);
  for (int n = 0; n < 600; ++n) c.step(convert_measurement<S>(recorded_stream()[static_cast<size_t>(n)]));
  for (auto _ : state) benchmark::DoNotOptimize(c.refit());
}

/// The same fit from scratch on the 60-sample window (Phi^T Phi, Cholesky):
/// what a refit costs without the sliding statistics.
template <class S, KrHead H>
void BM_WindowFit(benchmark::State& state) {
  const CellParams cell = builtin_cell("RW9");
  const Scenario sc = builtin_scenario("S5");
  using C = KrController<S, H>;
  C c(convert_model<S>(believed_model(cell, sc)), convert_context<S>(charge_context(cell, sc)), KrConfig<S>{});
  for (int n = 0; n < 600; ++n) c.step(convert_measurement<S>(recorded_stream()[static_cast<size_t>(n)]));
  WindowMatrix<S, C::kMaxWindow, C::kN> phi;
  Eigen::Matrix<S, C::kMaxWindow, 1> y;
  c.window(phi, y);
  Eigen::Matrix<S, C::kN, 1> w;
  for (auto _ : state) benchmark::DoNotOptimize(ridge_solve<S, C::kMaxWindow, C::kN>(phi, y, S(0.1), w));
}

/// The plant's work per simulated step, as simulate() does it: two terminal
/// voltages, the exact step and the resistances of the new state.
void BM_PlantStep(benchmark::State& state) {
  const CellParams cell = builtin_cell("RW9");
  const Scenario sc = builtin_scenario("S5");
  const TheveninPlant p(cell, plant_conditions(sc));
  const double i = ceiling_current_a(cell, sc), a_th = p.thermal_decay(sc.dt_s);
  PlantState x = p.initial_state(sc.soc0);
  Resistances res = p.resistances(x);
  for (auto _ : state) {
    benchmark::DoNotOptimize(p.terminal_voltage(x, i, res));
    p.step(x, i, sc.dt_s, res, a_th);
    res = p.resistances(x);
    benchmark::DoNotOptimize(p.terminal_voltage(x, i, res));
    if (x.soc > 0.95) x = p.initial_state(sc.soc0);
  }
}

/// The main grid (4 cells x S1, S3, S5 x cccv, mpc, konly, kr x 20 trials), all cores, no MPC tuning.
void BM_MainGrid(benchmark::State& state) {
  GridConfig g;
  for (const auto& c : builtin_cell_names()) g.cells.push_back(builtin_cell(c));
  g.scenarios = builtin_scenarios();
  g.methods = main_grid_methods();
  g.trials = static_cast<std::uint64_t>(state.range(0));
  for (auto _ : state) benchmark::DoNotOptimize(run_grid(g).size());
}

void register_all() {
  for (const auto& m : methods()) {
    if (m.needs_plant) continue;  // the oracle runs only inside simulate()
    benchmark::RegisterBenchmark(("step_f64/" + m.name).c_str(), BM_ControllerStep<double>, m.name);
    benchmark::RegisterBenchmark(("step_f32/" + m.name).c_str(), BM_ControllerStep<float>, m.name);
    benchmark::RegisterBenchmark(("step_latency_f64/" + m.name).c_str(), BM_StepLatency<double>, m.name)
        ->Iterations(5);
    benchmark::RegisterBenchmark(("step_latency_f32/" + m.name).c_str(), BM_StepLatency<float>, m.name)
        ->Iterations(5);
#ifdef KRBMS_HAVE_CORE
    krbms_method cm;
    if (krbms_method_from_name(m.name.c_str(), &cm) == KRBMS_OK) {
      benchmark::RegisterBenchmark(("capi_step_f64/" + m.name).c_str(), BM_CApiStep<double>, cm);
      benchmark::RegisterBenchmark(("capi_step_f32/" + m.name).c_str(), BM_CApiStep<float>, cm);
    }
#endif
    benchmark::RegisterBenchmark(("charge/" + m.name).c_str(), BM_Charge, m.name)->Unit(benchmark::kMillisecond);
  }
  benchmark::RegisterBenchmark("refit/kr_full_f64", BM_Refit<double, KrHead::kReservoir>)->Unit(benchmark::kMicrosecond);
  benchmark::RegisterBenchmark("refit/kr_full_f32", BM_Refit<float, KrHead::kReservoir>)->Unit(benchmark::kMicrosecond);
  benchmark::RegisterBenchmark("refit/kr_linear_f64", BM_Refit<double, KrHead::kLinear>)->Unit(benchmark::kMicrosecond);
  benchmark::RegisterBenchmark("refit/kr_linear_f32", BM_Refit<float, KrHead::kLinear>)->Unit(benchmark::kMicrosecond);
  benchmark::RegisterBenchmark("window_fit/kr_full_f64", BM_WindowFit<double, KrHead::kReservoir>)->Unit(benchmark::kMicrosecond);
  benchmark::RegisterBenchmark("window_fit/kr_full_f32", BM_WindowFit<float, KrHead::kReservoir>)->Unit(benchmark::kMicrosecond);
  benchmark::RegisterBenchmark("window_fit/kr_linear_f64", BM_WindowFit<double, KrHead::kLinear>)->Unit(benchmark::kMicrosecond);
  benchmark::RegisterBenchmark("window_fit/kr_linear_f32", BM_WindowFit<float, KrHead::kLinear>)->Unit(benchmark::kMicrosecond);
  benchmark::RegisterBenchmark("plant_step", BM_PlantStep);
  benchmark::RegisterBenchmark("main_grid", BM_MainGrid)->Arg(20)->Iterations(1)->Unit(benchmark::kSecond)->UseRealTime();
}

}  // namespace

int main(int argc, char** argv) {
  register_all();
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
