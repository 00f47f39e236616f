// krbms list: the built-in cells, scenarios and methods.
#include <cstdio>

#include "commands.hpp"
#include "krbms/sim/builtin_cells.hpp"

namespace krbms::cli {

namespace {

int run_list() {
  std::printf("cells:\n");
  for (const auto& n : builtin_cell_names()) {
    const CellParams c = builtin_cell(n);
    std::printf("  %-5s Q_fresh %.3f Ah  R0 %.4f Ohm  SOH range %.2f-%.2f  OCV(0.5) %.3f V\n", n.c_str(), c.q_fresh_ah,
                c.r0_ohm, c.soh_min, c.soh_max, ocv_at(c.ocv, 0.5));
  }
  std::printf("scenarios:\n");
  for (const auto& s : builtin_scenarios())
    std::printf("  %-3s %-11s ambient %4.1f C  SOH %.2f  mismatch %2.0f %%  CC-CV %.1f C, others <= %.1f C  SOC0 %.2f  "
                "to SOC %.2f (at most %.0f s)\n",
                s.id.c_str(), s.name.c_str(), s.t_amb_c, s.soh, s.mismatch * 100, s.c_rate, s.i_max_c_rate, s.soc0,
                s.stop_soc, s.horizon_s);
  std::printf("methods:\n");
  // kr_frozen is not listed: it needs offline weights, which only the
  // crosscell experiment trains (issue 19; README "Commands"); every other
  // method runs everywhere.
  for (const auto& m : methods())
    if (m.name != "kr_frozen") std::printf("  %-12s %-12s %s\n", m.name.c_str(), m.label.c_str(), m.description.c_str());
  return 0;
}

}  // namespace

void add_list_command(CLI::App& app, Commands& commands) {
  commands.push_back({app.add_subcommand("list", "show the built-in cells, scenarios and methods"), run_list});
}

}  // namespace krbms::cli
