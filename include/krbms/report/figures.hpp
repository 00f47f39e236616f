// Figures with gnuplot (Debian gnuplot-nox): each figure is written as a
// data file and a script beside the PNG and SVG, so it can be re-rendered or
// restyled by hand. Reporters only: they format what they are given.
//
// Every label is drawn as written: the terminals are set `noenhanced`, so
// gnuplot's enhanced-text markup ('_' subscript, '^' superscript, '@', '&',
// '{}') is never interpreted (gnuplot 5 manual, "enhanced text mode"); a
// method name such as KR_no_cross or a fault id such as stuck_v reads as is.
#pragma once
#include <limits>
#include <string>
#include <vector>

namespace krbms {

struct Series {
  std::string title;
  std::vector<double> x, y, err;  ///< err empty: no error bars
  bool y2 = false;                ///< plot against the right axis
  std::string style = "linespoints";
  std::vector<double> xerr;       ///< empty: no horizontal error bars (with err: both)
  int color = -1;                 ///< index into the palette; -1: the series' own index
  int point = -1;                 ///< gnuplot point type; -1: the series' own index's
};

struct LinePlot {
  std::string title, xlabel, ylabel, y2label;
  std::vector<Series> series;
  bool yzero = false;  ///< draw the y = 0 line
  double yref = 0;     ///< a horizontal reference line at this y when yref_on
  bool yref_on = false;
  std::string yref_title;
  bool yref_both = false;  ///< the reference line at +yref and at -yref (a band), one key entry
  bool key = true;         ///< draw the key (a stack of panels draws it once, on its first panel)
  /// Axis ranges; NaN: gnuplot's autoscale.
  double xmin = std::numeric_limits<double>::quiet_NaN(), xmax = std::numeric_limits<double>::quiet_NaN();
  double ymin = std::numeric_limits<double>::quiet_NaN(), ymax = std::numeric_limits<double>::quiet_NaN();
};

struct BarPlot {
  std::string title, ylabel;
  std::string xlabel;          ///< the x-axis title (none when empty)
  bool log_y = false;          ///< logarithmic y axis; values below log_y_min are drawn at it,
  double log_y_min = 0.1;      ///< as a short bar: the axis starts at log_y_min / 2
  double yref = 0;             ///< a dashed horizontal reference line when yref_title is set
  std::string yref_title;
  std::vector<std::string> categories;
  std::vector<std::string> series;
  std::vector<std::vector<double>> values;  ///< [series][category]
  std::vector<std::vector<double>> errors;  ///< same shape, or empty
};

/// Several line plots stacked vertically sharing the x axis (trajectories).
struct PanelPlot {
  std::string title;
  std::vector<LinePlot> panels;
};

/// Each writes DIR/STEM.{dat,gp,png,svg}; throws InputError when gnuplot
/// fails or is missing (the message says which file and why), or when an
/// axis has no title (every figure titles both axes, with the unit).
void render(const std::string& dir, const std::string& stem, const LinePlot& p);
void render(const std::string& dir, const std::string& stem, const BarPlot& p);
void render(const std::string& dir, const std::string& stem, const PanelPlot& p);

/// The gnuplot commands that draw `p` from the data file `dat` (what
/// render() puts in STEM.gp between the terminal settings), and the data it
/// reads: so the scripts can be checked without running gnuplot.
std::string plot_commands(const LinePlot& p, const std::string& dat);
std::string plot_commands(const BarPlot& p, const std::string& dat);
std::string plot_commands(const PanelPlot& p, const std::string& dat);
std::string plot_data(const LinePlot& p);
std::string plot_data(const BarPlot& p);
std::string plot_data(const PanelPlot& p);

/// The lines that open the script of every figure: the terminal (PNG or
/// SVG), always `noenhanced`, and its output file.
std::string terminal_commands(bool svg, const std::string& size, const std::string& output);

/// True when `path` starts with the PNG signature / is an SVG document.
bool is_png_file(const std::string& path);
bool is_svg_file(const std::string& path);

}  // namespace krbms
