// Figures with gnuplot (Debian gnuplot-nox): each figure is written as a
// data file and a script beside the PNG and SVG, so it can be re-rendered or
// restyled by hand. Reporters only: they format what they are given.
#pragma once
#include <string>
#include <vector>

namespace krbms {

struct Series {
  std::string title;
  std::vector<double> x, y, err;  ///< err empty: no error bars
  bool y2 = false;                ///< plot against the right axis
  std::string style = "linespoints";
};

struct LinePlot {
  std::string title, xlabel, ylabel, y2label;
  std::vector<Series> series;
  bool yzero = false;  ///< draw the y = 0 line
  double yref = 0;     ///< a horizontal reference line at this y when yref_on
  bool yref_on = false;
  std::string yref_title;
};

struct BarPlot {
  std::string title, ylabel;
  std::string xlabel;          ///< the x-axis title (none when empty)
  bool log_y = false;          ///< logarithmic y axis; values below log_y_min are drawn at it
  double log_y_min = 0.1;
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
/// fails or is missing (the message says which file and why).
void render(const std::string& dir, const std::string& stem, const LinePlot& p);
void render(const std::string& dir, const std::string& stem, const BarPlot& p);
void render(const std::string& dir, const std::string& stem, const PanelPlot& p);

/// True when `path` starts with the PNG signature / is an SVG document.
bool is_png_file(const std::string& path);
bool is_svg_file(const std::string& path);

}  // namespace krbms
