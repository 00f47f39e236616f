// krbms tune-ekf: the EKF baseline's process noise chosen on held-out seeds
// (jobs/tune_ekf_job), printed as a table and optionally written as JSON.
#include <cstdint>
#include <cstdio>
#include <memory>

#include "commands.hpp"
#include "krbms/io/atomic_file.hpp"
#include "krbms/io/tuning_json.hpp"
#include "krbms/jobs/tune_ekf_job.hpp"
#include "krbms/sim/builtin_cells.hpp"
#include "krbms/sim/limits.hpp"

namespace krbms::cli {

namespace {

struct TuneEkfOptions {
  std::uint64_t trials = 2, seed = 0;
  unsigned threads = 0;
  std::string out;
  std::string cell_set = kPaperFitCellSet, scenario_set = kPaperScenarioSet;
  /// The sets when not the defaults ("" otherwise): stated in the output.
  std::string stated_cell_set() const { return cell_set == kPaperFitCellSet ? std::string() : cell_set; }
  std::string stated_scenario_set() const { return scenario_set == kPaperScenarioSet ? std::string() : scenario_set; }
};

void print_tuning(const EkfTuning& tu, const TuneEkfOptions& o, bool same) {
  std::string sets;  // only when not the defaults: the output is as before otherwise
  if (!o.stated_cell_set().empty()) sets += ", " + o.cell_set + " cell set";
  if (!o.stated_scenario_set().empty()) sets += ", " + o.scenario_set + " scenario set";
  std::printf("EKF tuning on held-out seeds (base %llu, %llu trial(s) per cell x scenario%s); CC-CV mean t80 %.1f s\n",
              static_cast<unsigned long long>(tu.heldout_base_seed), static_cast<unsigned long long>(o.trials),
              sets.c_str(), tu.cccv_t80_s);
  std::printf("%10s %10s %10s %12s %10s\n", "q_soc", "q_v_V", "q_r0_frac", "mean OV mV", "t80 s");
  for (const auto& c : tu.candidates)
    std::printf("%10.0e %10.0e %10.0e %12.2f %10.1f%s\n", c.q_soc, c.q_v_volt, c.q_r0_frac, c.ov_mv, c.t80_s,
                c.q_soc == tu.q_soc && c.q_v_volt == tu.q_v_volt && c.q_r0_frac == tu.q_r0_frac ? "  <- chosen" : "");
  std::printf("chosen: q_soc %g, q_v_volt %g, q_r0_frac %g (%s); the built-in defaults are %s\n", tu.q_soc,
              tu.q_v_volt, tu.q_r0_frac, tu.feasible ? "t80 within CC-CV's" : "no candidate within CC-CV's t80",
              same ? "these values" : "DIFFERENT");
}

int run_tune_ekf(const TuneEkfOptions& o) {
  TuneEkfRequest req;
  req.base_seed = o.seed;
  req.heldout_trials = o.trials;
  req.threads = o.threads;
  for (const auto& n : builtin_cell_names()) req.cells.push_back(builtin_cell(n, o.cell_set));
  req.scenario_set = o.scenario_set;
  const TuneEkfResult r = run_tune_ekf_job(req, progress_bars());
  print_tuning(r.tuning, o, r.defaults_match);
  if (!o.out.empty())
    write_file_atomic(o.out, ekf_tuning_json_text(r.tuning, o.trials, r.defaults_match, o.stated_cell_set(),
                                                  o.stated_scenario_set()));
  return 0;
}

}  // namespace

void add_tune_ekf_command(CLI::App& app, Commands& commands) {
  auto o = std::make_shared<TuneEkfOptions>();
  auto* cmd = app.add_subcommand(
      "tune-ekf", "choose the EKF baseline's process noise on held-out seeds (the values behind its defaults)");
  cmd->add_option("--heldout-trials", o->trials, "held-out trials per (cell, scenario)")
      ->check(between(std::uint64_t{1}, limits::kMaxHeldoutTrials));
  cmd->add_option("--seed", o->seed, "evaluation base seed (the held-out seeds derive from it)");
  cmd->add_option("--threads", o->threads, "worker threads (0: all cores)");
  cmd->add_option("--out", o->out, "also write the candidates as JSON to this file");
  add_cell_set_option(cmd, o->cell_set);
  add_scenario_set_option(cmd, o->scenario_set);
  add_quiet_flag(cmd);
  commands.push_back({cmd, [o] { return run_tune_ekf(*o); }});
}

}  // namespace krbms::cli
