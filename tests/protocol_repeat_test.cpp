// "Repeat N times [with ageing x % SOH per cycle | per Ah]: ...; End repeat"
// (issue 30 item 10; sim/protocol.hpp RepeatBlock, docs/protocols.md
// "Repeat"): the block parsed and unrolled, written back by text(), run
// exactly as the same steps written out by hand, and the SOH carried between
// cycles -- each cycle's SOH and the SOC a fixed charge adds checked against
// Coulomb counting on the aged capacity, derived here.
#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "krbms/sim/builtin_cells.hpp"
#include "krbms/sim/error.hpp"
#include "krbms/sim/protocol.hpp"

namespace krbms {
namespace {

SimRequest request(const char* scen = "S1") {
  SimRequest r;
  r.cell = builtin_cell("RW9");
  r.scenario = builtin_scenario(scen);
  r.base_seed = 11;
  r.trial = 1;
  return r;
}

std::string error_of(const std::string& text) {
  try {
    parse_protocol(text);
  } catch (const InputError& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(ProtocolRepeat, TheBlockIsUnrolledWithItsCyclesAndWrittenBackOnce) {
  const Protocol p = parse_protocol("Rest for 1 minute; Repeat 3 times: Charge at 1 A for 2 minutes; "
                                    "Rest for 1 minute; End repeat; Discharge at 1C for 1 minute");
  ASSERT_EQ(p.steps.size(), 1u + 3u * 2u + 1u);
  ASSERT_EQ(p.repeats.size(), 1u);
  EXPECT_EQ(p.repeats[0].times, 3u);
  EXPECT_EQ(p.repeats[0].soh_loss_per_cycle, 0.0);
  const std::vector<std::uint32_t> cycles = {0, 1, 1, 2, 2, 3, 3, 0};
  for (std::size_t k = 0; k < p.steps.size(); ++k) {
    EXPECT_EQ(p.steps[k].cycle, cycles[k]) << k;
    EXPECT_EQ(p.steps[k].repeat, cycles[k] ? 1u : 0u) << k;
  }
  EXPECT_EQ(p.steps[5].text, "Charge at 1 A for 2 minutes");
  EXPECT_EQ(p.steps[5].kind, StepKind::kCharge);
  EXPECT_EQ(p.text(), "Rest for 1 minute; Repeat 3 times: Charge at 1 A for 2 minutes; Rest for 1 minute; "
                      "End repeat; Discharge at 1C for 1 minute");
  // text() parses back to the same protocol.
  const Protocol q = parse_protocol(p.text());
  ASSERT_EQ(q.steps.size(), p.steps.size());
  for (std::size_t k = 0; k < p.steps.size(); ++k) {
    EXPECT_EQ(q.steps[k].text, p.steps[k].text);
    EXPECT_EQ(q.steps[k].cycle, p.steps[k].cycle);
  }
  // One step a line, the block open to the end of the text, "end" in any case.
  const Protocol f = parse_protocol("repeat 2 TIMES:\nRest for 1 s\nrest for 2 s");
  EXPECT_EQ(f.steps.size(), 4u);
  EXPECT_EQ(f.steps[3].cycle, 2u);
  EXPECT_EQ(parse_protocol("Repeat 2 times: Rest for 1 s; END REPEAT; Rest for 3 s").steps.size(), 3u);
  EXPECT_EQ(parse_protocol("Repeat 1 time: Rest for 1 s").steps.size(), 1u);
}

TEST(ProtocolRepeat, AgeingRatesAreReadInSohPoints) {
  const Protocol a = parse_protocol("Repeat 10 times with ageing 0.5 % SOH per cycle: Rest for 1 s");
  EXPECT_DOUBLE_EQ(a.repeats[0].soh_loss_per_cycle, 0.005);
  EXPECT_EQ(a.repeats[0].soh_loss_per_ah, 0.0);
  const Protocol b = parse_protocol("Repeat 10 times with aging 2% SOH per Ah: Rest for 1 s");
  EXPECT_DOUBLE_EQ(b.repeats[0].soh_loss_per_ah, 0.02);
  EXPECT_EQ(b.text(), "Repeat 10 times with aging 2% SOH per Ah: Rest for 1 s; End repeat");
}

TEST(ProtocolRepeat, MalformedBlocksAreRefusedWithTheirReason) {
  EXPECT_NE(error_of("Repeat 0 times: Rest for 1 s").find("whole number from 1 to 100000"), std::string::npos);
  EXPECT_NE(error_of("Repeat 2.5 times: Rest for 1 s").find("'2.5'"), std::string::npos);
  EXPECT_NE(error_of("Repeat -3 times: Rest for 1 s").find("whole number"), std::string::npos);
  EXPECT_NE(error_of("Repeat 100001 times: Rest for 1 s").find("whole number"), std::string::npos);
  EXPECT_NE(error_of("Repeat 3 times Rest for 1 s").find("expected ':'"), std::string::npos);
  EXPECT_NE(error_of("Repeat 3 tims: Rest for 1 s").find("expected 'times'"), std::string::npos);
  EXPECT_NE(error_of("Repeat 3 times: Rest for 1 s; Repeat 2 times: Rest for 1 s").find("Repeat inside a Repeat"),
            std::string::npos);
  EXPECT_NE(error_of("Rest for 1 s; End repeat").find("without a 'Repeat'"), std::string::npos);
  EXPECT_NE(error_of("Repeat 3 times:; End repeat; Rest for 1 s").find("the repeat has no step"), std::string::npos);
  EXPECT_NE(error_of("Repeat 3 times with ageing 0.5 % SOH per cycel: Rest for 1 s").find("did you mean 'cycle'"),
            std::string::npos);
  EXPECT_NE(error_of("Repeat 3 times with ageing 0.5 % SOH per week: Rest for 1 s").find("expected 'cycle' or 'Ah'"),
            std::string::npos);
  EXPECT_NE(error_of("Repeat 3 times with ageing 100 % SOH per cycle: Rest for 1 s").find("below 100 %"),
            std::string::npos);
  EXPECT_NE(error_of("Repeat 3 times with ageing 0.5 SOH per cycle: Rest for 1 s").find("in % SOH"), std::string::npos);
  EXPECT_NE(error_of("Repeat 3 times: Chrage at 1C for 1 s").find("did you mean 'Charge'"), std::string::npos);
  // Unrolled, at most 100000 steps.
  EXPECT_NE(error_of("Repeat 60000 times: Rest for 1 s; Rest for 2 s").find("more than 100000 steps"), std::string::npos);
  // parse_step alone says a Repeat belongs to a protocol.
  EXPECT_THROW(parse_step("Repeat 3 times: Rest for 1 s", "x"), InputError);
}

TEST(ProtocolRepeat, WithoutAgeingItRunsExactlyTheStepsWrittenOut) {
  const SimRequest b = request();
  const ProtocolResult rep =
      run_protocol(b, parse_protocol("Repeat 3 times: Charge at 1C for 5 minutes; Rest for 2 minutes; End repeat"), true);
  const ProtocolResult out = run_protocol(
      b, parse_protocol("Charge at 1C for 5 minutes; Rest for 2 minutes; Charge at 1C for 5 minutes; Rest for 2 minutes; "
                        "Charge at 1C for 5 minutes; Rest for 2 minutes"),
      true);
  ASSERT_EQ(rep.steps.size(), out.steps.size());
  for (std::size_t k = 0; k < rep.steps.size(); ++k) {
    EXPECT_EQ(rep.steps[k].end_v_meas_volt, out.steps[k].end_v_meas_volt) << k;
    EXPECT_EQ(rep.steps[k].charge_ah, out.steps[k].charge_ah) << k;
    EXPECT_EQ(rep.steps[k].soh, b.scenario.soh);
    EXPECT_EQ(rep.steps[k].cycle, k / 2 + 1);
  }
  ASSERT_EQ(rep.trace.size(), out.trace.size());
  for (std::size_t k = 0; k < rep.trace.size(); ++k) ASSERT_EQ(rep.trace[k].v_true_volt, out.trace[k].v_true_volt) << k;
  EXPECT_EQ(rep.final_soh, b.scenario.soh);
}

TEST(ProtocolRepeat, AgeingPerCycleLowersTheCapacityTheNextCycleCharges) {
  SimRequest b = request();
  const double loss = 0.02, q_fresh = b.cell.q_fresh_ah, soh0 = b.scenario.soh;
  const ProtocolResult r = run_protocol(
      b, parse_protocol("Repeat 4 times with ageing 2 % SOH per cycle: Charge at 1 A for 10 minutes; Rest for 1 minute"), true);
  ASSERT_EQ(r.steps.size(), 8u);
  for (std::size_t c = 0; c < 4; ++c) {
    const StepSummary& charge = r.steps[2 * c];
    const double soh = soh0 - loss * static_cast<double>(c);
    EXPECT_NEAR(charge.soh, soh, 1e-15) << c;
    EXPECT_EQ(r.steps[2 * c + 1].soh, charge.soh);
    // 1 A for 600 s is 1/6 Ah whatever the SOH; it adds (1/6) / (Q_fresh SOH_c) of SOC.
    EXPECT_NEAR(charge.charge_ah, 600.0 / 3600.0, 1e-12);
    const double soc_start = c == 0 ? b.scenario.soc0 : r.steps[2 * c - 1].end_soc_true;
    EXPECT_NEAR(charge.end_soc_true - soc_start, (600.0 / 3600.0) / (q_fresh * soh), 1e-12) << c;
  }
  EXPECT_NEAR(r.final_soh, soh0 - 4 * loss, 1e-15);
}

TEST(ProtocolRepeat, AgeingPerAhFollowsTheThroughputOfEachCycle) {
  SimRequest b = request();
  // |I| throughput a cycle: 1 A x 600 s + 0.5 A x 600 s = 0.25 Ah; 2 % SOH per Ah: 0.005 a cycle.
  const ProtocolResult r = run_protocol(
      b, parse_protocol("Repeat 3 times with ageing 2 % SOH per Ah: Charge at 1 A for 10 minutes; "
                        "Discharge at 0.5 A for 10 minutes; End repeat; Rest for 1 minute"));
  ASSERT_EQ(r.steps.size(), 7u);
  for (std::size_t c = 0; c < 3; ++c) EXPECT_NEAR(r.steps[2 * c].soh, b.scenario.soh - 0.005 * c, 1e-12) << c;
  EXPECT_NEAR(r.steps[6].soh, b.scenario.soh - 0.015, 1e-12);
  EXPECT_EQ(r.steps[6].cycle, 0u);
  EXPECT_NEAR(r.final_soh, b.scenario.soh - 0.015, 1e-12);
}

TEST(ProtocolRepeat, AControllerStepRunsOnTheAgedCell) {
  SimRequest b = request("S3");
  const ProtocolResult r = run_protocol(
      b, parse_protocol("Repeat 2 times with ageing 10 % SOH per cycle: Charge with kdo until 60 % SOC; "
                        "Discharge at 1C until 20 % SOC"));
  ASSERT_EQ(r.records.size(), 2u);
  // Coulomb counting on the second, aged cycle: the SOC the controller adds is its charge over Q_fresh x 0.9 SOH0.
  const double soh2 = b.scenario.soh - 0.1;
  EXPECT_NEAR(r.steps[2].soh, soh2, 1e-15);
  const double gained = r.steps[2].end_soc_true - r.steps[1].end_soc_true;
  EXPECT_NEAR(gained, r.records[1].throughput_ah / (b.cell.q_fresh_ah * soh2), 1e-9);
  EXPECT_GT(r.records[1].throughput_ah, 0.1);
}

TEST(ProtocolRepeat, AgeingPastWhatTheCellCanRunIsRefusedBeforeTheRun) {
  SimRequest b = request("S5");  // SOH 0.8
  try {
    run_protocol(b, parse_protocol("Repeat 100 times with ageing 1 % SOH per cycle: Rest for 1 s"));
    FAIL() << "no error";
  } catch (const InputError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("Repeat ageing takes SOH from 0.8 to"), std::string::npos) << m;
  }
  // Per Ah the loss is known only as it runs: refused at the cycle that goes too far, naming it.
  try {
    run_protocol(b, parse_protocol("Repeat 50 times with ageing 90 % SOH per Ah: Charge at 1 A for 10 minutes; "
                                   "Discharge at 1 A for 10 minutes"));
    FAIL() << "no error";
  } catch (const InputError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("after cycle"), std::string::npos) << m;
    EXPECT_NE(m.find("which this cell cannot run"), std::string::npos) << m;
  }
}

}  // namespace
}  // namespace krbms
