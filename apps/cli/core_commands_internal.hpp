// Internal to the CLI: what `krbms bench` (bench_command.cpp) and
// `krbms firmware-trace` (firmware_trace.cpp) share. Split in three
// translation units so that the build compiles them in parallel.
#pragma once

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <memory>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <type_traits>
#include <vector>

#include "krbms/sim/error.hpp"
#include "krbms/study/grid.hpp"
#include "krbms/sim/controller_factory.hpp"
#include "krbms/sim/simulate.hpp"
#include "krbms/io/atomic_file.hpp"
#include "krbms/io/toml_io.hpp"
#include "krbms/sim/builtin_cells.hpp"
#include "krbms/sim/plant.hpp"
#include "krbms/sim/sensors.hpp"
#include "krbms_core.h"

namespace CLI {
class App;
}

namespace krbms::cli_core {

using Clock = std::chrono::steady_clock;

struct BenchOptions {
  CLI::App* cmd = nullptr;
  bool json = false;
  bool quick = false;
  unsigned threads = 0;
  int cpu = -1;  ///< pin the single-thread measurements to this logical CPU (-1: the scheduler's choice)
};

struct TraceOptions {
  CLI::App* cmd = nullptr;
  std::string method = "kr", out_dir;
  std::optional<std::uint64_t> seed;
  std::uint64_t base_seed = 0, trial = 0;
  bool use_float = false;
  /// From simulate's flags (cli::Selection, cli::Tuning; core_commands.cpp
  /// reads them), so that this header needs no CLI11.
  CellParams cell;
  Scenario scenario;
  MethodParams<double> params;
  std::string stated_cell_set, stated_scenario_set;  ///< "" when obvious (a file, or the default set)
};

/// One simulated charge and the exact sensor readings its controller saw,
/// recorded by simulate()'s own loop (SimRequest::readings_sink): after the
/// scenario's biases, the noise and the sensor faults.
struct Replay {
  SimRequest req;
  SimResult sim;
  std::vector<Measurement<double>> readings;
};

Replay replay_charge(const SimRequest& request);

template <class S>
std::unique_ptr<Controller<S>> controller_for(const SimRequest& req) {
  return make_controller<S>(req.method, convert_model<S>(believed_model(req.cell, req.scenario)),
                            convert_context<S>(method_charge_context(req.cell, req.scenario, req.method)),
                            convert_params<S>(controller_params(req)));  // as simulate() configures it
}

/// Read-out weights of a K-R charge on these readings (for kr_frozen).
std::vector<double> learned_weights(const Replay& r);
/// %.17g: round-trips a double.
std::string g17(double v);

int run_bench(const BenchOptions& o);
int run_firmware_trace(const TraceOptions& t);

}  // namespace krbms::cli_core
