// krbms list: every built-in cell of every cell set, every built-in scenario
// of every scenario set, and the methods -- each with the set it belongs to
// and the name to give it on the command line.
#include <algorithm>
#include <cstdio>
#include <string>

#include "commands.hpp"
#include "krbms/sim/builtin_cells.hpp"

namespace krbms::cli {

namespace {

void print_cell(const CellParams& c, const std::string& set) {
  std::printf("  %-5s %-11s Q_fresh %.3f Ah  R0 %.4f Ohm  SOH range %.2f-%.2f  OCV(0.5) %.3f V\n", c.name.c_str(),
              set.c_str(), c.q_fresh_ah, c.r0_ohm, c.soh_min, c.soh_max, ocv_at(c.ocv, 0.5));
}

int run_list() {
  std::printf("cells (--cell NAME, of --cell-set SET; the default set is %s; %s, calibrated from the NASA RW26 file "
              "(data/cells/RW26.toml, docs/nasa.md), is the same in every set):\n",
              kPaperFitCellSet, kRealBuiltinCell);
  for (const auto& set : cell_set_names())
    for (const auto& n : builtin_cell_names()) print_cell(builtin_cell(n, set), set);
  // RW26 is calibrated from NASA's measurements (data/cells/RW26.toml): the
  // same cell whatever --cell-set says.
  print_cell(builtin_rw26_cell(), "every set");
  std::printf("scenarios (--scenario ID, of --scenario-set SET; the default set is %s):\n", kPaperScenarioSet);
  for (const auto& set : scenario_set_names())
    for (const auto& s : builtin_scenarios(set)) {
      const std::string stop = s.stop == StopRule::kHorizon
                                   ? "fixed window of " + std::to_string(static_cast<long>(s.horizon_s)) + " s"
                                   : "to SOC " + printf_number("%.2f", s.stop_soc) + " (at most " +
                                         std::to_string(static_cast<long>(s.horizon_s)) + " s)";
      std::printf("  %-3s %-12s %-11s ambient %4.1f C  SOH %.2f  mismatch %2.0f %%  CC-CV %.1f C, others <= %.1f C  "
                  "SOC0 %.2f  %s\n",
                  s.id.c_str(), set.c_str(), s.name.c_str(), s.t_amb_c, s.soh, s.mismatch * 100, s.c_rate,
                  s.i_max_c_rate, s.soc0, stop.c_str());
    }
  std::printf("methods (--method NAME):\n");
  // kr_frozen is not listed: it needs offline weights, which only the
  // crosscell experiment trains (issue 19; README "Commands"); every other
  // method runs everywhere.
  int wn = 0, wl = 0;  // the columns as wide as their longest entry
  for (const auto& m : methods()) {
    wn = std::max(wn, static_cast<int>(m.name.size()));
    wl = std::max(wl, static_cast<int>(m.label.size()));
  }
  for (const auto& m : methods())
    if (m.name != "kr_frozen")
      std::printf("  %-*s %-*s %s\n", wn, m.name.c_str(), wl, m.label.c_str(), m.description.c_str());
  return 0;
}

}  // namespace

void add_list_command(CLI::App& app, Commands& commands) {
  commands.push_back({app.add_subcommand("list", "show every built-in cell and scenario of every set, and the methods"),
                      run_list});
}

}  // namespace krbms::cli
