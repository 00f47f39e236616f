// The figures of krbms reproduce (issue 18 item 4): the gnuplot scripts and
// data they are drawn from, and the report's numbered captions.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <regex>
#include <set>
#include <unistd.h>

#include "krbms/io/toml_io.hpp"
#include "krbms/jobs/reproduce.hpp"
#include "krbms/report/experiment_figures.hpp"
#include "krbms/report/figures.hpp"
#include "krbms/report/paper_compare.hpp"
#include "krbms/sim/error.hpp"
#include "krbms/study/fault_campaign.hpp"
#include "krbms/study/robustness.hpp"

namespace krbms {
namespace {

namespace fs = std::filesystem;

std::vector<std::string> raw_lines(const std::string& text) {
  std::vector<std::string> v;
  size_t a = 0;
  while (a <= text.size()) {
    const size_t b = text.find('\n', a);
    v.push_back(text.substr(a, b == std::string::npos ? std::string::npos : b - a));
    if (b == std::string::npos) break;
    a = b + 1;
  }
  return v;
}

/// The quoted argument of `set xlabel '...'` (io/gnuplot.hpp: every string
/// single-quoted, '' for '), or "" when `line` is not that command.
std::string label_of(const std::string& line, const std::string& axis) {
  const std::string head = "set " + axis + " '";
  if (line.rfind(head, 0) != 0 || line.back() != '\'') return "";
  std::string l = line.substr(head.size(), line.size() - head.size() - 1);
  for (std::size_t at = l.find("''"); at != std::string::npos; at = l.find("''", at + 1)) l.erase(at, 1);
  return l;
}

bool has_unit(const std::string& label) {
  static const std::regex unit(R"(\[[^\]]+\]|\([^)]+\))");
  return std::regex_search(label, unit);
}

/// Every `plot` of a script is preceded (since the previous plot) by an
/// xlabel and a ylabel, each with a unit in brackets or parentheses; every
/// terminal is noenhanced and nothing switches enhanced text back on.
void expect_readable_script(const std::string& gp, const std::string& what) {
  std::string xl, yl;
  int plots = 0, terminals = 0;
  for (const std::string& line : raw_lines(gp)) {
    if (line.rfind("set terminal", 0) == 0) {
      ++terminals;
      EXPECT_NE(line.find(" noenhanced"), std::string::npos) << what << ": " << line;
    }
    EXPECT_EQ(std::regex_search(line, std::regex(R"((^|[^o])enhanced)")), false) << what << ": " << line;
    if (const std::string l = label_of(line, "xlabel"); !l.empty()) xl = l;
    if (const std::string l = label_of(line, "ylabel"); !l.empty()) yl = l;
    if (line.rfind("plot ", 0) == 0) {
      ++plots;
      EXPECT_TRUE(has_unit(xl)) << what << ": x axis '" << xl << "' before plot " << plots;
      EXPECT_TRUE(has_unit(yl)) << what << ": y axis '" << yl << "' before plot " << plots;
      xl.clear();
      yl.clear();
    }
  }
  EXPECT_GT(plots, 0) << what;
  EXPECT_EQ(terminals, 2) << what << ": one PNG and one SVG terminal";
}

TraceRow trace_row(double t, double v) {
  TraceRow r{};
  r.time_s = t;
  r.v_true_volt = v;
  r.current_a = 3.0;
  r.temp_c = 25.0;
  r.soc_true = 0.1 + t / 2000.0;
  return r;
}

TEST(Figures, TerminalsNeverInterpretEnhancedText) {
  for (bool svg : {false, true}) {
    const std::string t = terminal_commands(svg, "900,560", "a_b.png");
    EXPECT_NE(t.find("noenhanced"), std::string::npos) << t;
    EXPECT_NE(t.find("set output 'a_b.png'\n"), std::string::npos) << t;
  }
}

TEST(Figures, AnAxisWithoutTitleIsRefused) {
  LinePlot p;
  p.xlabel = "time [s]";
  p.series.push_back(Series{"a", {0, 1}, {0, 1}, {}, false, "lines", {}});
  EXPECT_THROW(plot_commands(p, "x.dat"), InputError);
  p.ylabel = "V [V]";
  EXPECT_NO_THROW(plot_commands(p, "x.dat"));
  BarPlot b;
  b.ylabel = "OV [mV]";
  b.categories = {"S1"};
  b.series = {"K-R"};
  b.values = {{1.0}};
  EXPECT_THROW(plot_commands(b, "x.dat"), InputError);
}

TEST(Figures, TrajectoryHasAMillivoltPanelOfVoltageMinus420AndDistinctLineStyles) {
  // Two methods; "kr" peaks at 4.2035 V at t = 100 s: 3.5 mV above 4.20 V.
  std::map<std::string, std::vector<TraceRow>> traces;
  for (int t = 0; t <= 200; ++t) {
    traces["S1/oracle"].push_back(trace_row(t, 4.10 + 0.0005 * t));
    const double v_kr = t < 100 ? 4.10 + 0.001 * t : t == 100 ? 4.2035 : 4.20 - 0.0001 * (t - 100);
    traces["S1/kr"].push_back(trace_row(t, v_kr));
  }
  const auto figs = trajectory_figures(traces);
  ASSERT_EQ(figs.size(), 1u);
  EXPECT_EQ(figs[0].stem, figure_stem("trajectory_S1"));
  const PanelPlot& pp = std::get<PanelPlot>(figs[0].plot);
  ASSERT_GE(pp.panels.size(), 2u);
  const LinePlot& z = pp.panels[1];  // the second panel: V − 4.20 V in mV
  EXPECT_NE(z.ylabel.find("4.20 V"), std::string::npos) << z.ylabel;
  EXPECT_NE(z.ylabel.find("[mV]"), std::string::npos) << z.ylabel;
  ASSERT_EQ(z.series.size(), 2u);
  EXPECT_EQ(z.series[0].title, "Oracle");  // drawn first (widest), underneath the others
  double peak = -1e9;
  for (double y : z.series[1].y) peak = std::max(peak, y);
  EXPECT_NEAR(peak, 3.5, 1e-9);  // every sample in the zoom: the peak is not skipped by the 5 s thinning
  // Zoomed: the y range spans the overshoot but not the 3.6-4.3 V scale.
  EXPECT_LE(z.ymin, 0);
  EXPECT_GE(z.ymax, 3.5);
  EXPECT_LE(z.ymax - z.ymin, 60);
  const std::string gp = plot_commands(pp, "t.dat");
  expect_readable_script(terminal_commands(false, "1,1", "a.png") + gp + terminal_commands(true, "1,1", "a.svg"), "trajectory");
  // The two methods' lines differ in colour, dash and width in every panel.
  std::set<std::string> styles;
  for (const std::string& line : raw_lines(gp)) {
    std::smatch m;
    if (std::regex_search(line, m, std::regex(R"(lc rgb '#[0-9A-Fa-f]{6}' dt \d+ lw [0-9.]+)"))) styles.insert(m.str(0));
  }
  EXPECT_EQ(styles.size(), 2u) << "one distinct style per method";
  // Issue 30 item 8: one key (the top panel's), with samples long enough to tell the dashes apart.
  std::size_t keys = 0, unset = 0;
  for (const std::string& line : raw_lines(gp)) {
    if (line.rfind("set key ", 0) == 0) {
      ++keys;
      EXPECT_NE(line.find("samplen 6"), std::string::npos) << line;
    }
    if (line == "unset key") ++unset;
  }
  EXPECT_EQ(keys, 1u);
  EXPECT_EQ(unset, pp.panels.size() - 1);
  // The full-scale voltage panel holds the highest sample with room above it.
  const LinePlot& v = pp.panels[0];
  double v_peak = 0;
  for (const Series& sv : v.series)
    for (double y : sv.y) v_peak = std::max(v_peak, y);
  EXPECT_DOUBLE_EQ(v_peak, 4.2035);
  EXPECT_GE(v.ymax, v_peak + 0.02);
}

// The peak of a trace between two 5 s samples is in the full-scale panel too.
TEST(Figures, TrajectoryFullScaleKeepsAPeakBetweenSamples) {
  std::map<std::string, std::vector<TraceRow>> traces;
  for (int t = 0; t <= 200; ++t) traces["S3/konly"].push_back(trace_row(t, t == 103 ? 4.431 : 4.0 + 0.001 * t));
  const auto figs = trajectory_figures(traces);
  const PanelPlot& pp = std::get<PanelPlot>(figs.at(0).plot);
  const Series& sv = pp.panels[0].series.at(0);
  EXPECT_NE(std::find(sv.x.begin(), sv.x.end(), 103.0), sv.x.end());
  EXPECT_GE(pp.panels[0].ymax, 4.431 + 0.02);
}

// Issue 30 item 8: the fault figure draws what each fault adds to a
// controller's worst overshoot, the largest over the controllers, not the
// raw worst overshoot (which K-only's fault-free 202 mV dominated).
TEST(Figures, FaultFigureDrawsTheOvershootEachFaultAdds) {
  FaultsResult f;
  f.config = default_faults_config(true);
  f.config.methods = {"konly", "kdo"};
  f.config.faults = {"none", "v_bias", "i_spike"};
  auto run = [&f](const char* method, const char* fault, bool sup, double ov) {
    FaultRunRecord r;
    r.cell = "RW9", r.scenario = "S1", r.method = method, r.fault = fault, r.supervised = sup;
    r.run.ov_mv = ov;
    f.runs.push_back(r);
  };
  for (const bool sup : {false, true}) {
    run("konly", "none", sup, 200.0);
    run("kdo", "none", sup, 1.0);
    run("konly", "v_bias", sup, sup ? 205.0 : 210.0);  // adds 10 (5 supervised)
    run("kdo", "v_bias", sup, sup ? 24.0 : 31.0);      // adds 30 (23 supervised): the worst
    run("konly", "i_spike", sup, 200.0);               // adds nothing
    run("kdo", "i_spike", sup, 1.0);
  }
  const BarPlot b = faults_figure(f);
  ASSERT_EQ(b.categories, (std::vector<std::string>{"v_bias", "i_spike"}));  // "none" adds 0 by definition
  ASSERT_EQ(b.values.size(), 2u);
  EXPECT_DOUBLE_EQ(b.values[0][0], 30.0);
  EXPECT_DOUBLE_EQ(b.values[1][0], 23.0);
  EXPECT_DOUBLE_EQ(b.values[0][1], 0.0);
  EXPECT_TRUE(b.log_y);  // a 0 is drawn as the stub at log_y_min, not left blank
  EXPECT_NE(b.xlabel.find("0 mV"), std::string::npos);
  // Without a "none" class: the raw worst overshoot, and the axis says so.
  f.config.faults = {"v_bias"};
  const BarPlot raw = faults_figure(f);
  EXPECT_DOUBLE_EQ(raw.values[0][0], 210.0);
  EXPECT_NE(raw.ylabel.find("above 4.20 V"), std::string::npos);
}

// Issue 30 item 8: the paper-vs-twin scatter encodes the scenario (shape) as
// well as the method (colour), with open markers so that cells on top of
// each other stay visible.
TEST(Figures, PaperVsTwinEncodesMethodByColourAndScenarioByShape) {
  std::vector<PaperComparison> rows;
  for (const char* m : {"cccv", "kr"})
    for (const char* sc : {"S1", "S3", "S5"})
      for (const char* cell : {"RW9", "RW3"}) {
        PaperComparison r;
        r.paper.method = m, r.paper.scenario = sc, r.paper.cell = cell;
        r.paper.ov_mv.mean = 10, r.ov_mv.mean = 12, r.paper.t80_s.mean = 2000, r.t80_s.mean = 2010;
        r.trials = 20;
        rows.push_back(r);
      }
  const auto figs = paper_compare_figures(rows);
  ASSERT_EQ(figs.size(), 2u);
  const LinePlot& p = std::get<LinePlot>(figs[0].plot);
  ASSERT_EQ(p.series.size(), 2u * 3u + 1u);  // (method, scenario) pairs and the identity line
  std::set<int> colours, points;
  std::map<std::string, std::set<int>> colour_of;
  for (std::size_t k = 0; k + 1 < p.series.size(); ++k) {
    const Series& s = p.series[k];
    EXPECT_EQ(s.x.size(), 2u) << s.title;  // one marker per cell
    colours.insert(s.color);
    points.insert(s.point);
    colour_of[s.title.substr(0, s.title.find(','))].insert(s.color);
  }
  EXPECT_EQ(colours.size(), 2u);  // one per method
  EXPECT_EQ(points.size(), 3u);   // one per scenario
  for (const auto& [method, c] : colour_of) EXPECT_EQ(c.size(), 1u) << method;
  for (int pt : points) EXPECT_TRUE(pt == 4 || pt == 6 || pt == 8) << pt;  // gnuplot's open square, circle, triangle
  EXPECT_EQ(colours.count(p.series.back().color), 0u);  // the identity line has a colour of its own
}

// Issue 30 item 8: many long category labels (Figure 6's 18 "RW20 S1 (split 1)")
// overlapped at -30 degrees; they stand upright, a few short ones stay slanted.
TEST(Figures, ManyLongBarLabelsStandUpright) {
  BarPlot b;
  b.title = "t";
  b.ylabel = "y [mV]";
  b.xlabel = "case";
  b.series = {"a"};
  b.values.assign(1, {});
  for (int k = 0; k < 18; ++k) {
    b.categories.push_back("RW20 S1 (split " + std::to_string(k) + ")");
    b.values[0].push_back(k);
  }
  EXPECT_NE(plot_commands(b, "b.dat").find("set xtics rotate by 90 right"), std::string::npos);
  b.categories.resize(3);
  b.values[0].resize(3);
  const std::string few = plot_commands(b, "b.dat");
  EXPECT_NE(few.find("set xtics rotate by -30"), std::string::npos);
  EXPECT_EQ(few.find("rotate by 90"), std::string::npos);
}

TEST(Figures, ResidualBandOnBothSidesAndEveryCell) {
  ResidualResult r;
  for (const char* cell : {"RW9", "RW3"})
    for (const char* sc : {"S1", "S5"}) {
      ResidualRow row;
      row.cell = cell;
      row.scenario = sc;
      row.acf = {1.0, 0.5, 0.25};
      row.band = 1.96 / std::sqrt(1600.0);  // 0.049
      r.rows.push_back(row);
    }
  const PanelPlot pp = residual_figure(r);
  ASSERT_EQ(pp.panels.size(), 2u);  // one per cell
  const std::string gp = plot_commands(pp, "r.dat");
  EXPECT_NE(gp.find("\n     0.049 with lines"), std::string::npos) << gp;
  EXPECT_NE(gp.find("\n     -0.049 with lines"), std::string::npos) << gp;
}

TEST(Figures, SweepKeepsTheClampLineInsideTheFrameWithSpread) {
  SohSweepResult r;
  for (const char* cell : {"RW9", "RW3"})
    for (double lv : {1.0, 0.8}) {
      SweepRow row{};
      row.cell = cell;
      row.base_scenario = "S5";
      row.level = lv;
      row.mean_abs_r_a = std::string(cell) == "RW9" ? 0.49 : 0.5;
      row.ov_diff_mV = std::string(cell) == "RW9" ? -10 : -14;
      r.rows.push_back(row);
    }
  const LinePlot p = sohsweep_figure(r);
  ASSERT_TRUE(p.yref_on);
  EXPECT_DOUBLE_EQ(p.yref, 0.5);
  EXPECT_GT(p.ymax, p.yref * 1.05);  // the clamp is not on the frame
  ASSERT_EQ(p.series.size(), 2u);
  ASSERT_EQ(p.series[1].err.size(), 2u);
  EXPECT_NEAR(p.series[1].err[0], std::sqrt(8.0), 1e-12);  // sd of {10, 14}, n - 1
  EXPECT_NE(p.yref_title.find("R_max"), std::string::npos);
}

/// The value after `key` ("set y2range [" -> lo, then hi) in a script.
std::pair<double, double> script_range(const std::string& gp, const std::string& key) {
  const std::size_t at = gp.rfind(key);
  if (at == std::string::npos) return {NAN, NAN};
  const std::size_t colon = gp.find(':', at);
  return {std::stod(gp.substr(at + key.size())), std::stod(gp.substr(colon + 1))};
}
double script_tic(const std::string& gp, const std::string& key) {
  const std::size_t at = gp.rfind(key);
  return at == std::string::npos ? NAN : std::stod(gp.substr(at + key.size()));
}

// Issue 30 item 8: a figure with two y axes gives both the same number of
// tick intervals, so that each grid line is a tick of both; the right axis
// holds its data (error bars included) and the left keeps the range the
// figure sets. Checked on a sweep whose right-axis data (5..61 mV with an
// sd of up to 40) the old autoscale put on an unrelated grid.
TEST(Figures, DualAxesShareTheirGridAndHoldTheirData) {
  LinePlot p;
  p.title = "t";
  p.xlabel = "x [-]";
  p.ylabel = "left [A]";
  p.y2label = "right [mV]";
  p.ymin = 0;
  p.ymax = 0.6;
  p.series.push_back(Series{"left", {1, 2, 3}, {0.49, 0.5, 0.48}, {0.01, 0.0, 0.01}, false, "linespoints", {}});
  p.series.push_back(Series{"right", {1, 2, 3}, {16.0, 9.0, 61.0}, {1.0, 40.0, 2.0}, true, "linespoints", {}});
  const std::string gp = plot_commands(p, "d.dat");
  const auto [lo1, hi1] = script_range(gp, "set yrange [");
  const auto [lo2, hi2] = script_range(gp, "set y2range [");
  const double t1 = script_tic(gp, "set ytics "), t2 = script_tic(gp, "set y2tics ");
  EXPECT_DOUBLE_EQ(lo1, 0.0);
  EXPECT_DOUBLE_EQ(hi1, 0.6);
  ASSERT_TRUE(t1 > 0 && t2 > 0) << gp;
  EXPECT_NEAR((hi1 - lo1) / t1, (hi2 - lo2) / t2, 1e-9) << gp;  // the same intervals on both sides
  EXPECT_NEAR((hi2 - lo2) / t2, std::round((hi2 - lo2) / t2), 1e-9);
  EXPECT_LE(lo2, 9.0 - 40.0);   // the lowest error bar
  EXPECT_GE(hi2, 9.0 + 40.0);   // the highest error bar
  EXPECT_GE(hi2, 61.0 + 2.0);
  // A one-axis figure is left to gnuplot's autoscale.
  p.series.pop_back();
  EXPECT_EQ(plot_commands(p, "d.dat").find("y2range"), std::string::npos);
}

TEST(Figures, RobustnessDrawsTheOracleAboveTheLogAxisFloor) {
  RobustnessResult r;
  r.trials = 3;
  for (const auto& m : robustness_methods()) {
    RobustnessClassRow row;
    row.mismatch = "clean";
    row.method = m;
    row.p95_ov_mV = m == "oracle" ? 0.0 : 7.0;
    r.classes.push_back(row);
  }
  const BarPlot b = robustness_figure(r);
  ASSERT_EQ(b.series.size(), robustness_methods().size());  // the oracle is not left out
  const std::string gp = plot_commands(b, "b.dat"), dat = plot_data(b);
  EXPECT_NE(dat.find("\"clean\" 0.1 0"), std::string::npos) << dat;  // the oracle at the floor...
  EXPECT_NE(gp.find("set yrange [0.05:*]"), std::string::npos) << gp;  // ...above the axis' bottom
  EXPECT_NE(robustness_codes_text().find("clean = "), std::string::npos);
}

TEST(Figures, NumberedInReportOrderWithUniqueStems) {
  std::set<std::string> stems;
  int last = 0;
  for (const auto& name : figure_order()) {
    const int n = figure_number(name);
    EXPECT_EQ(n, last + 1) << name;
    last = n;
    const std::string stem = figure_stem(name);
    EXPECT_EQ(stem.substr(0, 6), (n < 10 ? "fig0" : "fig") + std::to_string(n) + "_") << stem;
    EXPECT_TRUE(stems.insert(stem).second) << stem;
  }
  EXPECT_LT(figure_number("paper_vs_twin_ov"), figure_number("trajectory_S1"));
  EXPECT_LT(figure_number("trajectory_S5"), figure_number("crosscell"));
  EXPECT_LT(figure_number("robustness"), figure_number("faults"));
  EXPECT_EQ(figure_number("no such figure"), 0);
}

/// Every figure of a small reproduce run: its script, and the report's
/// numbers and captions in order of appearance.
TEST(Figures, ReproduceScriptsAreReadableAndTheReportNumbersThemInOrder) {
  ReproduceOptions o;
  o.out_dir = (fs::temp_directory_path() / ("krbms_figures_test_" + std::to_string(::getpid()))).string();
  fs::remove_all(o.out_dir);
  o.trials = 2;
  o.horizon_s = 1500;
  o.heldout_trials = 1;
  o.robustness_trials = 1;
  o.compare_cell_sets = false;
  const ReproduceResult r = reproduce(o);
  ASSERT_GE(r.figures.size(), figure_order().size());
  int trajectories = 0;
  for (const auto& f : r.figures) {
    const std::string stem = f.substr(8, f.size() - 12);  // figures/<stem>.png
    const std::string gp = read_text_file(o.out_dir + "/figures/" + stem + ".gp");
    expect_readable_script(gp, stem);
    if (stem.find("trajectory") != std::string::npos) {
      ++trajectories;
      EXPECT_NE(gp.find("set multiplot"), std::string::npos) << stem;
      EXPECT_NE(gp.find("set ylabel 'V − 4.20 V [mV]'"), std::string::npos) << stem;
    }
  }
  EXPECT_EQ(trajectories, 3);
  const std::string faults_gp = read_text_file(o.out_dir + "/figures/" + figure_stem("faults") + ".gp");
  EXPECT_NE(faults_gp.find("reduced campaign"), std::string::npos);

  const std::string report = read_text_file(o.out_dir + "/report.md");
  static const std::regex caption(R"(!\[Figure (\d+): [^\]]*\]\(figures/fig(\d+)_[^)]*\.png\)\n\n\*Figure (\d+)\.\* ([^\n]*))");
  int last = 0, shown = 0;
  for (auto it = std::sregex_iterator(report.begin(), report.end(), caption); it != std::sregex_iterator(); ++it) {
    const int n = std::stoi((*it)[1]);
    EXPECT_GT(n, last) << "Figure " << n << " after Figure " << last;
    last = n;
    ++shown;
    EXPECT_EQ(std::stoi((*it)[2]), n) << "the file's number";
    EXPECT_EQ(std::stoi((*it)[3]), n) << "the caption's number";
    const std::string text = (*it)[4];
    const std::string body = text.substr(0, text.rfind(" (also figures/"));
    int sentences = 0;
    for (size_t k = 0; k < body.size(); ++k)
      if (body[k] == '.' && (k + 1 == body.size() || body[k + 1] == ' ')) ++sentences;
    EXPECT_GE(sentences, 2) << "Figure " << n << ": " << body;
  }
  EXPECT_EQ(shown, static_cast<int>(r.figures.size())) << "every drawn figure is shown, numbered and captioned";
  fs::remove_all(o.out_dir);
}

}  // namespace
}  // namespace krbms
