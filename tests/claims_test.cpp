// The claim rules (study/claims), the experiment tables (report) and JSON
// (io) on hand-built typed results: each rule met and not met, with the
// expected verdicts worked out from the rule's text.
#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>

#include "krbms/io/experiment_json.hpp"
#include "krbms/report/experiment_tables.hpp"
#include "krbms/study/claims.hpp"

namespace krbms {
namespace {

SweepRow sweep_row(const std::string& cell, const std::string& base, const std::string& id, double level,
                   double ov_diff_mV, double p) {
  SweepRow r;
  r.cell = cell;
  r.scenario = id;
  r.base_scenario = base;
  r.level = level;
  r.ov_a_mV = 50 + ov_diff_mV;
  r.ov_b_mV = 50;
  r.ov_diff_mV = ov_diff_mV;
  r.ov_p = p;
  r.t80_a_s = 2500;
  r.t80_b_s = 2000;
  r.t80_p = 1e-9;
  r.mean_abs_r_a = 0.25;
  r.max_abs_r_a = 0.5;
  return r;
}

int supporting(const Claim& c) {
  int n = 0;
  for (const auto& r : c.rows) n += r.supports;
  return n;
}

TEST(Claims, VerdictOfCountsCases) {
  EXPECT_EQ(verdict_of(0, 0), "not tested");
  EXPECT_EQ(verdict_of(3, 3), "supported");
  EXPECT_EQ(verdict_of(0, 3), "not supported");
  EXPECT_EQ(verdict_of(1, 3), "mixed");
}

TEST(Claims, C4NeedsLag1AboveHalfAndLag60OutsideTheBand) {
  ResidualResult r;
  ResidualRow row;
  row.cell = "RW9";
  row.scenario = "S5";
  row.acf.assign(kResidualMaxLag + 1, 0.0);
  row.acf[0] = 1.0;
  row.acf[1] = 0.6;
  row.acf[60] = -0.2;  // |lag-60| = 0.2 > band 0.05
  row.band = 0.05;
  r.rows.push_back(row);
  EXPECT_EQ(claim_c4(&r).verdict, "supported");
  r.rows[0].acf[1] = 0.4;  // lag 1 not above 0.5
  const Claim c = claim_c4(&r);
  EXPECT_EQ(c.verdict, "not supported");
  ASSERT_EQ(c.rows.size(), 1u);
  EXPECT_EQ(c.rows[0].table, "residual/table.md");
  EXPECT_DOUBLE_EQ(*c.rows[0].lag1, 0.4);
  r.rows[0].acf[1] = 0.9;
  r.rows[0].acf[60] = 0.01;  // inside the band
  EXPECT_EQ(claim_c4(&r).verdict, "not supported");
  const Claim none = claim_c4(nullptr);
  EXPECT_EQ(none.verdict, "not tested");
  EXPECT_FALSE(none.ran);
}

TEST(Claims, C5ToleranceIsTwoMillivoltsOrFivePercentOfKrFull) {
  AblationResult a;
  AblationRow small;  // KR_full 30 mV: tolerance max(2, 1.5) = 2 mV
  small.cell = "RW9";
  small.scenario = "S1";
  small.ov_mV.kr = 30;
  small.t80_s.kr = 2000;  // t80 tolerance 20 s
  small.kr_vs_linear_ov_diff_mV = -1.9;
  small.kr_vs_linear_ov_p = 0.2;
  small.kr_vs_linear_t80_diff_s = 19;
  AblationRow big = small;  // KR_full 100 mV: tolerance 5 mV
  big.scenario = "S5";
  big.ov_mV.kr = 100;
  big.kr_vs_linear_ov_diff_mV = 4.5;
  a.rows = {small, big};
  EXPECT_EQ(claim_c5(&a).verdict, "supported");
  a.rows[0].kr_vs_linear_ov_diff_mV = -2.1;  // beyond 2 mV at 30 mV
  Claim c = claim_c5(&a);
  EXPECT_EQ(c.verdict, "mixed");
  EXPECT_FALSE(c.rows[0].supports);
  EXPECT_TRUE(c.rows[1].supports);
  a.rows[0].kr_vs_linear_ov_diff_mV = 0;
  a.rows[1].kr_vs_linear_t80_diff_s = 21;  // beyond 1 % of 2000 s
  c = claim_c5(&a);
  EXPECT_EQ(c.verdict, "mixed");
  EXPECT_FALSE(c.rows[1].supports);
  // A missing test is no evidence of a match.
  a.rows[1].kr_vs_linear_t80_diff_s.reset();
  EXPECT_FALSE(claim_c5(&a).rows[1].supports);
}

TEST(Claims, C6AllowsTwoMillivoltsOrTenPercentOfOnline) {
  CrosscellResult x;
  CrosscellSplit sp;
  sp.split = 2;
  CrosscellRow near;  // online 20 mV: frozen may lose max(2, 2) = 2 mV
  near.cell = "RW9";
  near.scenario = "S3";
  near.ov_b_mV = 20;
  near.ov_a_mV = 21.5;
  near.ov_p = 0.5;
  CrosscellRow far = near;  // online 50 mV: 5 mV allowed, 6 lost
  far.scenario = "S5";
  far.ov_b_mV = 50;
  far.ov_a_mV = 56;
  sp.rows = {near, far};
  x.splits = {sp};
  const Claim c = claim_c6(&x);
  EXPECT_EQ(c.verdict, "mixed");
  EXPECT_EQ(supporting(c), 1);
  EXPECT_EQ(c.rows[0].table, "crosscell/split2/tests.csv");
  EXPECT_DOUBLE_EQ(*c.rows[1].ov_frozen_mV, 56);
  x.splits[0].rows[1].ov_a_mV = 40;  // frozen better than online
  EXPECT_EQ(claim_c6(&x).verdict, "supported");
}

TEST(Claims, C7NeedsTheReductionStrictlyIncreasingWithTheMismatch) {
  MismatchResult m;
  // RW9 S3: reductions 1, 5, 10 mV over 10, 25, 50 %; RW20 S3: 4, 4, 9 (not strictly increasing).
  m.rows = {sweep_row("RW9", "S3", "S3-m10", 0.10, -1, 1e-4), sweep_row("RW9", "S3", "S3", 0.25, -5, 1e-5),
            sweep_row("RW9", "S3", "S3-m50", 0.50, -10, 1e-6), sweep_row("RW20", "S3", "S3-m10", 0.10, -4, 1e-4),
            sweep_row("RW20", "S3", "S3", 0.25, -4, 1e-4), sweep_row("RW20", "S3", "S3-m50", 0.50, -9, 1e-4)};
  const Claim c = claim_c7(&m);
  EXPECT_EQ(c.verdict, "mixed");
  ASSERT_EQ(c.rows.size(), 2u);
  // Cases are (cell, base scenario) in name order: RW20 before RW9.
  EXPECT_EQ(c.rows[0].cell, "RW20");
  EXPECT_FALSE(c.rows[0].supports);
  EXPECT_EQ(c.rows[1].cell, "RW9");
  EXPECT_TRUE(c.rows[1].supports);
  EXPECT_NE(c.evidence.find("RW9 S3: reduction 10 %: 1.0, 25 %: 5.0, 50 %: 10.0 mV"), std::string::npos) << c.evidence;
  EXPECT_EQ(c.evidence.rfind("1 of 2 cases meet the rule (", 0), 0u) << c.evidence;
  EXPECT_NE(c.evidence.find("RW20 S3: reduction 10 %: 4.0, 25 %: 4.0, 50 %: 9.0 mV ✗"), std::string::npos) << c.evidence;
}

TEST(Claims, C8AndC9ReadOnlyTheTopLevelInS3AndS5) {
  NoiseResult n;
  n.rows = {sweep_row("RW9", "S1", "S1-n4", 4.0, +3, 1e-6),    // S1: not a case
            sweep_row("RW9", "S3", "S3-n2", 2.0, +3, 1e-6),    // not the top level
            sweep_row("RW9", "S3", "S3-n4", 4.0, -8, 1e-5),    // benefit, p < 1e-3
            sweep_row("RW9", "S5", "S5-n4", 4.0, -8, 0.01)};   // benefit, p too large
  const Claim c = claim_c8(&n);
  ASSERT_EQ(c.rows.size(), 2u);
  EXPECT_EQ(c.verdict, "mixed");
  EXPECT_EQ(c.rows[0].scenario, "S3-n4");
  EXPECT_TRUE(c.rows[0].supports);
  EXPECT_FALSE(c.rows[1].supports);
  EXPECT_EQ(c.rows[0].table, "noise/tests.csv");
  n.rows[3].ov_p = 1e-4;
  EXPECT_EQ(claim_c8(&n).verdict, "supported");
  DriftResult d;
  d.rows = {sweep_row("RW3", "S5", "S5-d30", kDriftTopFrac, +2, 1e-8), sweep_row("RW3", "S5", "S5", 0.0, -9, 1e-8)};
  const Claim c9 = claim_c9(&d);
  ASSERT_EQ(c9.rows.size(), 1u);  // only the +30 % level
  EXPECT_EQ(c9.verdict, "not supported");
  EXPECT_EQ(claim_c9(nullptr).verdict, "not tested");
}

TEST(Claims, C10AndC10tJudgeEachGateOnItsOwnRows) {
  GatingResult g;
  GatingRow s1;
  s1.cell = "RW9";
  s1.scenario = "S1";
  s1.t80_konly_s = 2000;
  s1.gated.t80_s = 2010;  // +0.5 %: regression removed
  s1.tuned.t80_s = 2040;  // +2 %: not removed
  GatingRow s3;
  s3.cell = "RW9";
  s3.scenario = "S3";
  s3.ov_konly_mV = 90;
  s3.ov_kr_mV = 50;  // K-R's reduction: -40 mV, half of it -20
  s3.gated.vs_konly_ov_diff_mV = -10;  // keeps less than half
  s3.gated.vs_konly_ov_p = 1e-8;
  s3.tuned.vs_konly_ov_diff_mV = -25;  // keeps more than half
  s3.tuned.vs_konly_ov_p = 1e-8;
  g.rows = {s1, s3};
  const Claim c10 = claim_c10(&g), c10t = claim_c10t(g);
  EXPECT_EQ(c10.id, "C10");
  EXPECT_EQ(c10t.id, "C10t");
  ASSERT_EQ(c10.rows.size(), 2u);
  EXPECT_TRUE(c10.rows[0].supports);
  EXPECT_FALSE(c10.rows[1].supports);
  EXPECT_FALSE(c10t.rows[0].supports);
  EXPECT_TRUE(c10t.rows[1].supports);
  EXPECT_DOUBLE_EQ(*c10t.rows[0].t80_diff_s, 40);
  g.rows[1].tuned.vs_konly_ov_p = 0.01;  // not significant
  EXPECT_EQ(claim_c10t(g).verdict, "not supported");
  g.rows[0].tuned.t80_s = 1990;
  g.rows[1].tuned.vs_konly_ov_p = 1e-4;
  EXPECT_EQ(claim_c10t(g).verdict, "supported");
}

TEST(Claims, EvaluateClaimsFindsExperimentsByTypeAndAddsC10tOnlyWithGating) {
  GridConfig grid;  // no cells: C1-C3 have no cases
  std::vector<ExperimentResult> exps;
  auto c = evaluate_claims(grid, {}, exps);
  ASSERT_EQ(c.size(), 10u);
  for (const auto& x : c) EXPECT_EQ(x.verdict, "not tested") << x.id;
  EXPECT_EQ(c[9].id, "C10");
  EXPECT_FALSE(c[9].ran);
  MismatchResult m;
  m.rows = {sweep_row("RW9", "S3", "S3-m10", 0.10, -1, 1e-4), sweep_row("RW9", "S3", "S3-m50", 0.50, -10, 1e-6)};
  NoiseResult n;  // same rows, another experiment: must not be read as the mismatch sweep
  n.rows = {sweep_row("RW9", "S3", "S3-n1", 0.10, -10, 1e-4), sweep_row("RW9", "S3", "S3-n4", 0.50, -1, 1e-6)};
  exps.push_back(n);
  exps.push_back(m);
  exps.push_back(GatingResult{});
  c = evaluate_claims(grid, {}, exps);
  ASSERT_EQ(c.size(), 11u);
  EXPECT_EQ(c[6].id, "C7");
  EXPECT_EQ(c[6].verdict, "supported");
  EXPECT_EQ(c[10].id, "C10t");
}

TEST(ClaimsJson, RowsCarryTheirOwnNumbersAndUnrunClaimsHaveNullData) {
  MismatchResult m;
  m.rows = {sweep_row("RW9", "S3", "S3-m10", 0.10, -1, 1e-4), sweep_row("RW9", "S3", "S3-m50", 0.50, -10, 1e-6)};
  const auto j = claims_json({claim_c7(&m), claim_c4(nullptr)});
  ASSERT_EQ(j.size(), 2u);
  EXPECT_EQ(j[0]["verdict"], "supported");
  ASSERT_EQ(j[0]["data"].size(), 1u);
  const auto& row = j[0]["data"][0];
  EXPECT_EQ(row.size(), 4u);  // table, cell, scenario, supports: C7 reads no single number
  EXPECT_EQ(row["table"], "mismatch/table.md");
  EXPECT_EQ(row["supports"], true);
  EXPECT_TRUE(j[1]["data"].is_null());
  EXPECT_EQ(j[1]["evidence"], "residual experiment not run");
}

TEST(ExperimentTables, SweepRowFormatsEachColumn) {
  SweepResult r;
  r.field_label = "mismatch";
  r.rows = {sweep_row("RW9", "S3", "S3-m50", 0.5, -10.04, 2.5e-5)};
  const std::string t = table_md(r);
  EXPECT_EQ(t.substr(0, t.find('\n')),
            "| cell | scenario | mismatch | OV K-only [mV] | OV K-R [mV] | K-R − K-only [mV] | p | t80 K-only [s] | "
            "t80 K-R [s] | mean abs R [A] |");
  EXPECT_NE(t.find("| RW9 | S3 | 0.5 | 50.0 | 40.0 | -10.0 | 2.5e-05 | 2000 | 2500 | 0.250 |\n"), std::string::npos) << t;
}

TEST(ExperimentJson, SweepLevelsKeepEveryContrastFieldAndNullForNonFinite) {
  SweepResult r;
  r.field_label = "noise scale";
  r.rows = {sweep_row("RW9", "S5", "S5-n4", 4.0, -3, std::nan(""))};
  const auto j = results_json(r);
  EXPECT_EQ(j["field"], "noise scale");
  ASSERT_EQ(j["levels"].size(), 1u);
  const auto& l = j["levels"][0];
  EXPECT_EQ(l.size(), 13u);
  EXPECT_EQ(l["base_scenario"], "S5");
  EXPECT_EQ(l["level"].get<double>(), 4.0);
  EXPECT_EQ(l["ov_diff_mV"].get<double>(), -3.0);
  EXPECT_TRUE(l["ov_p"].is_null());
}

}  // namespace
}  // namespace krbms
