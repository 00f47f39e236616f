#include "krbms/report/figures.hpp"

#include <algorithm>
#include <cmath>
#include <fmt/format.h>
#include <fstream>

#include "krbms/sim/error.hpp"
#include "krbms/io/atomic_file.hpp"
#include "krbms/io/gnuplot.hpp"
#include "krbms/io/toml_io.hpp"

namespace krbms {

namespace {

/// A string in a data file (bar charts: the column headers and the xtic
/// labels, read by gnuplot as data, never as code): double-quoted, with the
/// characters that would end the string or the line replaced.
std::string data_string(const std::string& s) {
  std::string r = "\"";
  for (char c : s) {
    const unsigned char u = static_cast<unsigned char>(c);
    r += c == '"' ? '\'' : (u < 0x20 || u == 0x7f) ? ' ' : c;
  }
  return r + "\"";
}

std::string num(double v) { return std::isfinite(v) ? fmt::format("{:.9g}", v) : "NaN"; }

/// Colours that stay distinguishable in print (Okabe & Ito 2008 palette; its
/// yellow #F0E442, unreadable as a thin line on white, replaced by Tol's wine #882255), then Tol's
/// olive #999933 and grey #BBBBBB (Tol 2021, "muted"), so a bar plot of 9 or 10 methods repeats no colour.
const char* kColors[] = {"#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00",
                         "#56B4E9", "#000000", "#882255", "#999933", "#BBBBBB"};
constexpr std::size_t kNColors = sizeof(kColors) / sizeof(kColors[0]);
/// Series k of a line plot: its own dash pattern and a width that narrows
/// with k, so lines drawn on top of each other stay visible as bands.
const int kDash[] = {1, 2, 4, 5, 2, 1, 4, 2};
const double kWidth[] = {5.0, 4.0, 3.4, 2.9, 2.5, 2.1, 1.8, 1.6};
/// Reference lines (a limit, a band, zero): grey, never a series' colour.
const char* kRefStyle = " with lines lc rgb '#555555' lw 1.5";
const int kPoint[] = {7, 5, 9, 11, 13, 15, 6, 4};

std::string range(const char* axis, double lo, double hi) {
  return std::string("set ") + axis + "range [" + (std::isfinite(lo) ? num(lo) : "*") + ":" +
         (std::isfinite(hi) ? num(hi) : "*") + "]\n";
}

/// The smallest "nice" step (1, 2, 2.5 or 5 x 10^k) of at least `raw`.
double nice_step(double raw) {
  if (!(raw > 0) || !std::isfinite(raw)) return 1.0;
  const double p = std::pow(10.0, std::floor(std::log10(raw)));
  for (const double m : {1.0, 2.0, 2.5, 5.0, 10.0})
    if (m * p >= raw * (1 - 1e-12)) return m * p;
  return 10.0 * p;
}

/// [lo, lo + n step] covering [a, b] with a nice step, for n intervals.
struct Ticks {
  double lo, step;
};
Ticks ticks_for(double a, double b, int n) {
  if (!(b > a)) b = a + 1.0;
  double step = nice_step((b - a) / n);
  for (int k = 0; k < 8; ++k) {  // floor(a / step) may push the top below b: the next nice step
    const double lo = std::floor(a / step + 1e-9) * step;
    if (lo + n * step >= b - 1e-12 * std::fabs(b)) return {lo, step};
    step = nice_step(step * 1.0001);
  }
  return {std::floor(a / step) * step, step};
}

/// The data extent [lo, hi] of one axis's series (error bars included), and
/// of the reference lines drawn against the left axis.
std::pair<double, double> extent(const LinePlot& p, bool y2) {
  double lo = INFINITY, hi = -INFINITY;
  for (const Series& s : p.series) {
    if (s.y2 != y2) continue;
    for (std::size_t k = 0; k < s.y.size(); ++k) {
      const double e = k < s.err.size() && std::isfinite(s.err[k]) ? s.err[k] : 0.0;
      if (!std::isfinite(s.y[k])) continue;
      lo = std::min(lo, s.y[k] - e);
      hi = std::max(hi, s.y[k] + e);
    }
  }
  if (!y2 && p.yref_on) {
    lo = std::min(lo, p.yref_both ? -p.yref : p.yref);
    hi = std::max(hi, p.yref);
  }
  if (!y2 && p.yzero) lo = std::min(lo, 0.0), hi = std::max(hi, 0.0);
  return {lo, hi};
}

/// Both y axes with the same number of intervals, so that every grid line
/// is a tick of the left and of the right axis (issue 30 item 8: the dual
/// axes of Figures 12 and 13 did not line up). A range the plot sets is
/// kept as the left axis's.
std::string aligned_y_axes(const LinePlot& p) {
  constexpr int kIntervals = 6;
  auto [lo1, hi1] = extent(p, false);
  if (std::isfinite(p.ymin)) lo1 = p.ymin;
  if (std::isfinite(p.ymax)) hi1 = p.ymax;
  const auto [lo2, hi2] = extent(p, true);
  if (!std::isfinite(lo1) || !std::isfinite(hi1) || !std::isfinite(lo2) || !std::isfinite(hi2)) return "";
  Ticks t1{lo1, (hi1 - lo1) / kIntervals};
  if (!std::isfinite(p.ymin) || !std::isfinite(p.ymax)) t1 = ticks_for(lo1, hi1, kIntervals);
  const Ticks t2 = ticks_for(lo2, hi2, kIntervals);
  return "set yrange [" + num(t1.lo) + ":" + num(t1.lo + kIntervals * t1.step) + "]\nset ytics " + num(t1.step) +
         "\nset y2range [" + num(t2.lo) + ":" + num(t2.lo + kIntervals * t2.step) + "]\nset y2tics " + num(t2.step) + "\n";
}

void require_axis_titles(const std::string& what, const std::string& x, const std::string& y) {
  if (x.empty() || y.empty()) throw InputError(what + ": every figure titles both axes (with the unit)");
}

}  // namespace

std::string terminal_commands(bool svg, const std::string& size, const std::string& output) {
  return std::string("set terminal ") + (svg ? "svg" : "pngcairo") + " noenhanced size " + size +
         " font 'Sans,10'\nset output " + gnuplot_path(output) + "\n";
}

std::string plot_data(const LinePlot& p) {
  std::string d;
  for (const auto& s : p.series) {
    std::string comment = s.title;  // a comment line: a line break in a title would start a data line
    for (char& c : comment)
      if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f) c = ' ';
    d += "# " + comment + "\n";
    for (size_t k = 0; k < s.x.size(); ++k)
      d += num(s.x[k]) + " " + num(s.y[k]) + (s.err.empty() ? "" : " " + num(s.err[k])) +
           (s.xerr.empty() ? "" : " " + num(s.xerr[k])) + "\n";
    d += "\n\n";
  }
  return d;
}

namespace {

std::string line_commands(const LinePlot& p, const std::string& dat, size_t index_offset) {
  require_axis_titles(dat + ": " + p.title, p.xlabel, p.ylabel);
  std::string g;
  g += "set title " + gnuplot_string(p.title) + "\nset xlabel " + gnuplot_string(p.xlabel) + "\nset ylabel " + gnuplot_string(p.ylabel) + "\n";
  // Key samples of 6 characters: long enough to tell the dash patterns apart (issue 30 item 8).
  g += p.key ? "set grid\nset key outside right top box samplen 6\n" : "set grid\nunset key\n";
  g += range("x", p.xmin, p.xmax) + range("y", p.ymin, p.ymax);
  bool any_y2 = false;
  for (const auto& s : p.series) any_y2 |= s.y2;
  if (any_y2) g += "set y2label " + gnuplot_string(p.y2label) + "\nset y2tics\nset ytics nomirror\n" + aligned_y_axes(p);
  else g += "unset y2label\nunset y2tics\nset ytics mirror\n";
  std::string plot = "plot ";
  for (size_t k = 0; k < p.series.size(); ++k) {
    const Series& s = p.series[k];
    const std::string idx = std::to_string(k + index_offset);
    const std::string color = gnuplot_string(kColors[(s.color >= 0 ? static_cast<size_t>(s.color) : k) % kNColors]);
    const std::string point = std::to_string(s.point >= 0 ? s.point : kPoint[k % 8]);
    const std::string axes = s.y2 ? "axes x1y2 " : "";
    if (k) plot += ", \\\n     ";
    if (!s.err.empty() || !s.xerr.empty()) {
      const std::string cols = !s.err.empty() && !s.xerr.empty() ? "1:2:4:3 with xyerrorbars"
                               : !s.err.empty()                  ? "1:2:3 with yerrorbars"
                                                                 : "1:2:3 with xerrorbars";
      plot += gnuplot_path(dat) + " index " + idx + " using " + cols + " " + axes + "lc rgb " + color + " pt " + point +
              " notitle, \\\n     ";
    }
    const bool lines = s.style.find("lines") != std::string::npos;
    plot += gnuplot_path(dat) + " index " + idx + " using 1:2 " + axes + "with " + s.style + " lc rgb " + color +
            (lines ? " dt " + std::to_string(kDash[k % 8]) + " lw " + num(kWidth[k % 8]) : "") + " pt " + point +
            " title " + gnuplot_string(s.title);
  }
  if (p.yzero) plot += ", \\\n     0 with lines lc rgb '#777777' dt 2 notitle";
  if (p.yref_on) {
    plot += ", \\\n     " + num(p.yref) + kRefStyle + " title " + gnuplot_string(p.yref_title);
    if (p.yref_both) plot += ", \\\n     " + num(-p.yref) + kRefStyle + " notitle";
  }
  return g + plot + "\n";
}

void draw(const std::string& dir, const std::string& stem, const std::string& body, const std::string& size) {
  // One gnuplot process draws both files: the PNG, then the SVG after a `reset`.
  const std::string base = dir + "/" + stem;
  run_gnuplot(base + ".gp", {base + ".png", base + ".svg"}, [&](const std::vector<std::string>& out) {
    return terminal_commands(false, size, out[0]) + body + "unset output\nreset\n" + terminal_commands(true, size, out[1]) +
           body + "unset output\n";
  });
}

std::string bar_width(const BarPlot& p) {
  const size_t w = 60 * p.categories.size() * std::max<size_t>(1, p.series.size() / 2);
  return std::to_string(std::clamp<size_t>(w, 900, 2400));
}

std::string panel_size(const PanelPlot& p) { return "1000," + std::to_string(260 * p.panels.size()); }

}  // namespace

std::string plot_commands(const LinePlot& p, const std::string& dat) {
  if (p.series.empty()) throw InputError(dat + ": a plot with no data");
  return line_commands(p, dat, 0);
}

std::string plot_data(const BarPlot& p) {
  std::string d = "category";
  for (const auto& s : p.series) d += " " + data_string(s) + " err";
  d += "\n";
  for (size_t c = 0; c < p.categories.size(); ++c) {
    d += data_string(p.categories[c]);
    for (size_t s = 0; s < p.series.size(); ++s)
      d += " " + num(p.log_y ? std::max(p.values[s][c], p.log_y_min) : p.values[s][c]) + " " +
           num(p.errors.empty() ? 0.0 : p.errors[s][c]);
    d += "\n";
  }
  return d;
}

std::string plot_commands(const BarPlot& p, const std::string& dat) {
  if (p.categories.empty() || p.series.empty()) throw InputError(dat + ": a bar chart with no data");
  require_axis_titles(dat + ": " + p.title, p.xlabel, p.ylabel);
  std::string g = "set title " + gnuplot_string(p.title) + "\nset xlabel " + gnuplot_string(p.xlabel) + "\nset ylabel " + gnuplot_string(p.ylabel) + "\n";
  g += "set style data histogram\nset style histogram errorbars gap 1 lw 1\nset style fill solid 0.85 border -1\n";
  // Tick labels at -30 degrees unless they would overlap: many long labels
  // (Figures 6 and 15, issue 30 item 8) stand upright, read from below.
  std::size_t longest = 0;
  for (const auto& c : p.categories) longest = std::max(longest, c.size());
  const bool upright = p.categories.size() * std::min<std::size_t>(longest, 12) > 60;
  g += std::string("set boxwidth 0.9\nset grid ytics\nset key outside right top box\n") +
       (upright ? "set xtics rotate by 90 right nomirror\n" : "set xtics rotate by -30 nomirror\n");
  // A log axis starts at half the floor, so a value drawn at the floor is a short bar, not none.
  g += p.log_y ? "set logscale y\nset yrange [" + num(p.log_y_min / 2) + ":*]\n" : "set yrange [0:*]\n";
  g += "set datafile columnheaders\n";  // the header line is not a bar group of its own
  bool negative = false;
  for (const auto& v : p.values)
    for (double x : v) negative |= x < 0;
  if (negative && !p.log_y) g += "set yrange [*:*]\n";
  std::string plot = "plot ";
  for (size_t s = 0; s < p.series.size(); ++s) {
    if (s) plot += ", \\\n     ";
    const std::string col = std::to_string(2 + 2 * s), ecol = std::to_string(3 + 2 * s);
    plot += gnuplot_path(dat) + " using " + col + ":" + ecol + (s == 0 ? ":xtic(1)" : "") + " lc rgb " + gnuplot_string(kColors[s % kNColors]) +
            " title " + gnuplot_string(p.series[s]);
  }
  if (!p.yref_title.empty())  // a level line across the chart, in the key
    plot += ", \\\n     " + num(p.yref) + " with lines dt 2 lw 2 lc rgb 'black' title " + gnuplot_string(p.yref_title);
  return g + plot + "\n";
}

std::string plot_data(const PanelPlot& p) {
  std::string data;
  for (const auto& panel : p.panels) data += plot_data(panel);
  return data;
}

std::string plot_commands(const PanelPlot& p, const std::string& dat) {
  if (p.panels.empty()) throw InputError(dat + ": a panel figure with no panels");
  std::string body;
  size_t offset = 0;
  body += "set multiplot layout " + std::to_string(p.panels.size()) + ",1 title " + gnuplot_string(p.title) + "\n";
  // The same plot area in every panel, so their time axes line up.
  body += "set lmargin at screen 0.08\nset rmargin at screen 0.77\n";
  for (const auto& panel : p.panels) {
    if (panel.series.empty()) throw InputError(dat + ": a panel with no data");
    body += line_commands(panel, dat, offset);
    offset += panel.series.size();
  }
  return body + "unset multiplot\n";
}

void render(const std::string& dir, const std::string& stem, const LinePlot& p) {
  const std::string dat = dir + "/" + stem + ".dat";
  const std::string body = plot_commands(p, dat);
  write_file_atomic(dat, plot_data(p));
  draw(dir, stem, body, "900,560");
}

void render(const std::string& dir, const std::string& stem, const BarPlot& p) {
  const std::string dat = dir + "/" + stem + ".dat";
  const std::string body = plot_commands(p, dat);
  write_file_atomic(dat, plot_data(p));
  draw(dir, stem, body, bar_width(p) + ",560");
}

void render(const std::string& dir, const std::string& stem, const PanelPlot& p) {
  const std::string dat = dir + "/" + stem + ".dat";
  const std::string body = plot_commands(p, dat);
  write_file_atomic(dat, plot_data(p));
  draw(dir, stem, body, panel_size(p));
}

bool is_png_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  unsigned char sig[8] = {};
  in.read(reinterpret_cast<char*>(sig), 8);
  const unsigned char png[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
  return in.gcount() == 8 && std::equal(sig, sig + 8, png);
}

bool is_svg_file(const std::string& path) {
  std::ifstream in(path);
  std::string head(512, '\0');
  in.read(head.data(), 512);
  head.resize(static_cast<size_t>(in.gcount()));
  return head.find("<svg") != std::string::npos;
}

}  // namespace krbms
