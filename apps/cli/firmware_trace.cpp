// krbms firmware-trace: the believed model, the exact sensor readings and the
// C++ controller's currents of one charge, for examples/firmware.
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "core_commands_internal.hpp"
#include "krbms_core.h"
#include "krbms/sim/text.hpp"

namespace krbms::cli_core {
namespace {

/// `p` as a shell word: as it is when it holds only safe characters, else in single quotes.
std::string quote_path(const std::string& p) {
  if (!p.empty() && p.find_first_not_of("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789/._-+=:,@") ==
                        std::string::npos)
    return p;
  std::string q = "'";
  for (const char c : p) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

/// The C example that replays the folder (issue 30 item 6: a path that runs
/// from where krbms was started): the build's
/// <build>/examples/firmware/krbms_firmware_example beside this krbms,
/// relative to the working folder when it lies below it; "" when there is
/// none (an installed krbms: the example is built in a build folder only).
std::string firmware_example_path() {
  namespace fs = std::filesystem;
  char buf[4096];
  const ssize_t n = ::readlink("/proc/self/exe", buf, sizeof buf - 1);
  if (n <= 0) return {};
  buf[n] = '\0';
  std::error_code ec;
  const fs::path exe = fs::path(buf).parent_path() / "examples" / "firmware" / "krbms_firmware_example";
  if (!fs::is_regular_file(exe, ec)) return {};
  const fs::path cwd = fs::current_path(ec);
  if (ec) return exe.string();
  const fs::path rel = exe.lexically_relative(cwd);
  if (rel.empty() || *rel.begin() == "..") return exe.string();
  return (rel.has_parent_path() ? rel : fs::path(".") / rel).string();
}

/// The C++ controller's outputs on the rebuilt readings; throws when they do
/// not reproduce the simulated charge's currents exactly.
template <class S>
std::vector<StepResult<S>> checked_outputs(const Replay& r) {
  auto c = controller_for<S>(r.req);
  const double i_max = method_charge_context(r.req.cell, r.req.scenario, r.req.method).i_max_amp;
  std::vector<StepResult<S>> out;
  out.reserve(r.readings.size());
  for (std::size_t n = 0; n < r.readings.size(); ++n) {
    out.push_back(c->step(convert_measurement<S>(r.readings[n])));
    // simulate()'s charger clamp: float(I_max) may round above the double I_max.
    double i = static_cast<double>(out.back().current_a);
    if (!std::isfinite(i) || i < 0.0 || i > i_max) i = std::isfinite(i) ? std::clamp(i, 0.0, i_max) : 0.0;
    if (applied_current(i, r.req.scenario) != r.sim.trace[n].current_a)  // the trace holds what the cell got (A47)
      throw std::logic_error("replayed sensor readings do not reproduce the simulated charge at step " +
                             std::to_string(n));
  }
  return out;
}

/// " (literature cell set)", or " of the literature cell set" (!paren), when
/// the set is not obvious; "" otherwise.
std::string sets_text(const std::string& set, const char* what, bool paren = true) {
  if (set.empty()) return {};
  return paren ? " (" + set + " " + what + " set)" : " of the " + set + " " + what + " set";
}

std::string params_text(const SimRequest& req, const TraceOptions& t) {
  const EcmModel<double> m = believed_model(req.cell, req.scenario);
  const ChargeContext<double> c = method_charge_context(req.cell, req.scenario, req.method);
  const MethodParams<double> p = controller_params(req);  // as simulate() configures the controller
  std::ostringstream o;
  o << "# krbms firmware parameters: cell " << req.cell.name << sets_text(t.stated_cell_set, "cell", false)
    << ", scenario " << req.scenario.id << sets_text(t.stated_scenario_set, "scenario", false)
    << " (the controller's believed model and options); read by examples/firmware\n";
  o << "method " << req.method << "\n";
  o << "r0_ohm " << g17(m.r0_ohm) << "\nr1_ohm " << g17(m.r1_ohm) << "\nc1_farad " << g17(m.c1_farad) << "\nr2_ohm "
    << g17(m.r2_ohm) << "\nc2_farad " << g17(m.c2_farad) << "\nq_ah " << g17(m.q_ah) << "\n";
  o << "v_target_volt " << g17(c.v_target_volt) << "\ni_max_amp " << g17(c.i_max_amp) << "\ndt_s " << g17(c.dt_s)
    << "\nsoh_est " << g17(c.soh_est) << "\n";
  // Every option of the C API's methods, in its order (krbms_core.h:
  // KRBMS_CORE_CONFIGS, from each method's config header).
#define KRBMS_TEXT_REAL(name, member, def, unit, range, doc) o << #name " " << g17(cfg.member) << "\n";
#define KRBMS_TEXT_INT(name, member, cxx_type, c_type, def, unit, range, doc) \
  o << #name " " << static_cast<unsigned long long>(cfg.member) << "\n";
#define KRBMS_TEXT_FLAG(name, member, def, doc) o << #name " " << (cfg.member ? 1 : 0) << "\n";
#define KRBMS_TEXT_NONE(name, member, def, doc)
#define KRBMS_CONFIG_TEXT(config, FIELDS)                                           \
  {                                                                                 \
    const auto& cfg = p.config;                                                     \
    FIELDS(KRBMS_TEXT_REAL, KRBMS_TEXT_INT, KRBMS_TEXT_FLAG, KRBMS_TEXT_NONE)       \
  }
  KRBMS_CORE_CONFIGS(KRBMS_CONFIG_TEXT)
  for (std::size_t j = 0; j < p.frozen_w2.size(); ++j) o << "kr_frozen_w2 " << j << " " << g17(p.frozen_w2[j]) << "\n";
  for (int j = 0; j < m.ocv.n; ++j) o << "ocv " << g17(m.ocv.x[j]) << " " << g17(m.ocv.y[j]) << "\n";
  return o.str();
}

template <class S>
std::string expected_csv(const std::vector<StepResult<S>>& out, const std::vector<Measurement<double>>& readings) {
  // The C example's output format and precision (examples/firmware/charge.c).
  const char* fmt = sizeof(S) == sizeof(float) ? "%d,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%u\n"
                                               : "%d,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%u\n";
  std::string s = "step,time_s,current_A,i_k_A,r_A,ek_V,soc_obs,flags\n";
  char buf[256];
  for (std::size_t n = 0; n < out.size(); ++n) {
    const StepResult<S>& o = out[n];
    std::snprintf(buf, sizeof buf, fmt, static_cast<int>(n), static_cast<double>(static_cast<S>(readings[n].time_s)),
                  static_cast<double>(o.current_a), static_cast<double>(o.i_k_a), static_cast<double>(o.r_a),
                  static_cast<double>(o.ek_v), static_cast<double>(o.soc_obs), static_cast<unsigned>(o.flags));
    s += buf;
  }
  return s;
}

}  // namespace

int run_firmware_trace(const TraceOptions& t) {
  SimRequest req;
  req.cell = t.cell;
  req.scenario = t.scenario;
  req.params = t.params;
  req.method = t.method;
  req.base_seed = t.base_seed;
  req.trial = t.trial;
  req.noise_seed = t.seed;
  req.scalar = t.use_float ? Scalar::kFloat : Scalar::kDouble;
  method_info(req.method);
  krbms_method cm;
  if (krbms_method_from_name(req.method.c_str(), &cm) != KRBMS_OK)
    throw UsageError("method " + krbms::quote_input(req.method) + " has no C API counterpart");
  if (req.method == "kr_frozen") {  // frozen weights: those a K-R charge of the same readings learned
    SimRequest kr = req;
    kr.method = "kr";
    kr.scalar = Scalar::kDouble;
    req.params.frozen_w2 = learned_weights(replay_charge(kr));
  }
  const Replay r = replay_charge(req);
  std::string expected;
  if (t.use_float) expected = expected_csv(checked_outputs<float>(r), r.readings);
  else expected = expected_csv(checked_outputs<double>(r), r.readings);

  std::string meas = "time_s,v_meas_V,i_meas_A,temp_meas_C,soc_meas,v_true_V,current_A\n";
  for (std::size_t n = 0; n < r.readings.size(); ++n) {
    const Measurement<double>& m = r.readings[n];
    meas += g17(m.time_s) + "," + g17(m.v_volt) + "," + g17(m.i_amp) + "," + g17(m.temp_c) + "," + g17(m.soc) + "," +
            g17(r.sim.trace[n].v_true_volt) + "," + g17(r.sim.trace[n].current_a) + "\n";
  }
  const std::string dir = t.out_dir;
  check_output_path(dir, "--out-dir");
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) throw InputError("--out-dir " + dir + ": " + ec.message());
  write_file_atomic(dir + "/params.txt", params_text(req, t));
  write_file_atomic(dir + "/measurements.csv", meas);
  write_file_atomic(dir + "/expected.csv", expected);
  std::printf("%s%s %s%s %s (%s): %zu steps, OV %.1f mV, t80 %.0f s, %u refits; seed %llu\n", req.cell.name.c_str(),
              sets_text(t.stated_cell_set, "cell").c_str(), req.scenario.id.c_str(),
              sets_text(t.stated_scenario_set, "scenario").c_str(), req.method.c_str(), t.use_float ? "float" : "double", r.readings.size(),
              r.sim.record.ov_mv, r.sim.record.t80_s, r.sim.record.refits,
              static_cast<unsigned long long>(r.sim.record.seed));
  std::printf("wrote %s/params.txt, measurements.csv, expected.csv\n", dir.c_str());
  const std::string example = firmware_example_path();
  std::printf("replay: %s %s%s/params.txt %s/measurements.csv out.csv%s\n",
              example.empty() ? "<build>/examples/firmware/krbms_firmware_example" : quote_path(example).c_str(),
              t.use_float ? "--float " : "", quote_path(dir).c_str(), quote_path(dir).c_str(),
              example.empty() ? "  (the C example of a build folder: cmake --build <build> --target krbms_firmware_example)"
                              : "");
  return 0;
}

}  // namespace krbms::cli_core
