// An outside program against the installed krbms (krbms::sim, krbms::io): a
// constant-current charge of the twin and a closed-loop CC-CV charge, both
// checked by coulomb counting, SOC(t) = SOC0 + I t / (3600 Q), which does not
// come from krbms; and a cell written as TOML and read back (toml++, a private
// dependency of the static krbms::io, must reach the link through
// krbmsConfig.cmake). Exit 0 when all checks hold, 1 otherwise.
#include <cmath>
#include <cstdio>

#include "krbms/io/toml_io.hpp"
#include "krbms/sim/builtin_cells.hpp"
#include "krbms/sim/plant.hpp"
#include "krbms/sim/scenario.hpp"
#include "krbms/sim/simulate.hpp"

namespace {
int failures = 0;
void check(bool ok, const char* what, double got, double want) {
  std::printf("%s %s: %.12g (want %.12g)\n", ok ? "ok  " : "FAIL", what, got, want);
  if (!ok) ++failures;
}
}  // namespace

int main() {
  const krbms::CellParams cell = krbms::builtin_cell("RW9");
  // 1. Open loop: 1.5 A for 600 steps of 1 s from SOC 0.3.
  const krbms::TheveninPlant plant(cell, krbms::PlantConditions{});
  krbms::PlantState x = plant.initial_state(0.3);
  for (int k = 0; k < 600; ++k) plant.step(x, 1.5, 1.0);
  const double want = 0.3 + 1.5 * 600.0 / (3600.0 * plant.capacity_ah());
  check(std::fabs(x.soc - want) < 1e-12, "open-loop SOC after 600 s at 1.5 A", x.soc, want);
  check(std::fabs(x.time_s - 600.0) < 1e-9, "open-loop time", x.time_s, 600.0);
  check(plant.terminal_voltage(x, 1.5) > plant.ocv(x.soc), "charging voltage above OCV",
        plant.terminal_voltage(x, 1.5), plant.ocv(x.soc));

  // 2. Closed loop: CC-CV on scenario S1 (SOC 0.10 to 0.80).
  krbms::SimRequest req;
  req.cell = cell;
  req.scenario = krbms::builtin_scenario("S1");
  req.method = "cccv";
  const krbms::SimResult r = krbms::simulate(req);
  const double q_true_ah = cell.q_fresh_ah * req.scenario.soh;
  const double counted = req.scenario.soc0 + r.record.throughput_ah / q_true_ah;
  check(r.record.reached_80, "CC-CV reached 80 % SOC", r.record.reached_80, 1);
  check(std::fabs(r.record.final_soc - counted) < 1e-9, "CC-CV final SOC = SOC0 + Ah / Q", r.record.final_soc, counted);
  check(r.record.t80_s > 1800.0 && r.record.t80_s < 14400.0, "CC-CV time to 80 % [s] (0.7 C-h at <= 1 C: > 42 min)",
        r.record.t80_s, 2520.0);

  // 3. TOML round trip of a cell with a changed capacity.
  krbms::CellParams mine = cell;
  mine.name = "mine";
  mine.q_fresh_ah = 3.125;
  const krbms::CellParams back = krbms::parse_cell_toml(krbms::cell_to_toml(mine), "mine.toml");
  check(back.q_fresh_ah == 3.125, "TOML round trip of Q_fresh [Ah]", back.q_fresh_ah, 3.125);
  check(back.r0_ohm == cell.r0_ohm, "TOML round trip of R0 [Ohm]", back.r0_ohm, cell.r0_ohm);
  return failures == 0 ? 0 : 1;
}
