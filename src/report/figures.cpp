#include "krbms/report/figures.hpp"

#include <cmath>
#include <fmt/format.h>
#include <fstream>

#include "krbms/sim/error.hpp"
#include "krbms/io/atomic_file.hpp"
#include "krbms/io/gnuplot.hpp"
#include "krbms/io/toml_io.hpp"

namespace krbms {

namespace {

std::string quote(const std::string& s) {
  std::string r = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') r += '\\';
    r += c;
  }
  return r + "\"";
}

std::string num(double v) { return std::isfinite(v) ? fmt::format("{:.9g}", v) : "NaN"; }

/// Colours that stay distinguishable in print (Okabe & Ito 2008 palette).
const char* kColors[] = {"#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#000000", "#F0E442"};

std::string line_data(const LinePlot& p) {
  std::string d;
  for (const auto& s : p.series) {
    d += "# " + s.title + "\n";
    for (size_t k = 0; k < s.x.size(); ++k)
      d += num(s.x[k]) + " " + num(s.y[k]) + (s.err.empty() ? "" : " " + num(s.err[k])) + "\n";
    d += "\n\n";
  }
  return d;
}

std::string line_commands(const LinePlot& p, const std::string& dat, size_t index_offset) {
  std::string g;
  g += "set title " + quote(p.title) + "\nset xlabel " + quote(p.xlabel) + "\nset ylabel " + quote(p.ylabel) + "\n";
  g += "set grid\nset key outside right top box\n";
  bool any_y2 = false;
  for (const auto& s : p.series) any_y2 |= s.y2;
  if (any_y2) g += "set y2label " + quote(p.y2label) + "\nset y2tics\nset ytics nomirror\n";
  else g += "unset y2label\nunset y2tics\nset ytics mirror\n";
  std::string plot = "plot ";
  for (size_t k = 0; k < p.series.size(); ++k) {
    const Series& s = p.series[k];
    const std::string idx = std::to_string(k + index_offset);
    const std::string color = kColors[k % 8];
    if (k) plot += ", \\\n     ";
    if (!s.err.empty()) {
      plot += quote(dat) + " index " + idx + " using 1:2:3 with yerrorbars lc rgb " + quote(color) + " pt 7 notitle, \\\n     ";
    }
    plot += quote(dat) + " index " + idx + " using 1:2 " + (s.y2 ? "axes x1y2 " : "") + "with " + s.style +
            " lw 2 lc rgb " + quote(color) + " pt 7 title " + quote(s.title);
  }
  if (p.yzero) plot += ", \\\n     0 with lines lc rgb \"#777777\" dt 2 notitle";
  if (p.yref_on)
    plot += ", \\\n     " + num(p.yref) + " with lines lc rgb \"#cc0000\" dt 3 lw 2 title " + quote(p.yref_title);
  return g + plot + "\n";
}

void draw(const std::string& dir, const std::string& stem, const std::string& body, const std::string& size) {
  // One gnuplot process draws both files: the PNG, then the SVG after a `reset`.
  const std::string base = dir + "/" + stem;
  run_gnuplot(base + ".gp", {base + ".png", base + ".svg"}, [&](const std::vector<std::string>& out) {
    return "set terminal pngcairo size " + size + " font \"Sans,10\"\nset output " + quote(out[0]) + "\n" + body +
           "unset output\nreset\nset terminal svg size " + size + " font \"Sans,10\"\nset output " + quote(out[1]) +
           "\n" + body + "unset output\n";
  });
}

}  // namespace

void render(const std::string& dir, const std::string& stem, const LinePlot& p) {
  if (p.series.empty()) throw InputError(dir + "/" + stem + ": a plot with no data");
  const std::string dat = dir + "/" + stem + ".dat";
  write_file_atomic(dat, line_data(p));
  draw(dir, stem, line_commands(p, dat, 0), "900,560");
}

void render(const std::string& dir, const std::string& stem, const BarPlot& p) {
  if (p.categories.empty() || p.series.empty()) throw InputError(dir + "/" + stem + ": a bar chart with no data");
  const std::string dat = dir + "/" + stem + ".dat";
  std::string d = "category";
  for (const auto& s : p.series) d += " " + quote(s) + " err";
  d += "\n";
  for (size_t c = 0; c < p.categories.size(); ++c) {
    d += quote(p.categories[c]);
    for (size_t s = 0; s < p.series.size(); ++s)
      d += " " + num(p.log_y ? std::max(p.values[s][c], p.log_y_min) : p.values[s][c]) + " " +
           num(p.errors.empty() ? 0.0 : p.errors[s][c]);
    d += "\n";
  }
  write_file_atomic(dat, d);
  std::string g = "set title " + quote(p.title) + "\nset ylabel " + quote(p.ylabel) + "\n";
  g += "set style data histogram\nset style histogram errorbars gap 1 lw 1\nset style fill solid 0.85 border -1\n";
  g += "set boxwidth 0.9\nset grid ytics\nset key outside right top box\nset xtics rotate by -30 nomirror\n";
  g += "set termoption noenhanced\n";  // method names (KR_linear) and ids keep their '_'

  if (!p.xlabel.empty()) g += "set xlabel " + quote(p.xlabel) + "\n";
  g += p.log_y ? "set logscale y\nset yrange [" + num(p.log_y_min) + ":*]\n" : "set yrange [0:*]\n";
  g += "set datafile columnheaders\n";  // the header line is not a bar group of its own
  bool negative = false;
  for (const auto& v : p.values)
    for (double x : v) negative |= x < 0;
  if (negative && !p.log_y) g += "set yrange [*:*]\n";
  std::string plot = "plot ";
  for (size_t s = 0; s < p.series.size(); ++s) {
    if (s) plot += ", \\\n     ";
    const std::string col = std::to_string(2 + 2 * s), ecol = std::to_string(3 + 2 * s);
    plot += quote(dat) + " using " + col + ":" + ecol + (s == 0 ? ":xtic(1)" : "") + " lc rgb " + quote(kColors[s % 8]) +
            " title " + quote(p.series[s]);
  }
  if (!p.yref_title.empty())  // a level line across the chart, in the key
    plot += ", \\\n     " + num(p.yref) + " with lines dt 2 lw 2 lc rgb \"black\" title " + quote(p.yref_title);
  const std::string width = std::to_string(std::max<size_t>(900, 60 * p.categories.size() * std::max<size_t>(1, p.series.size() / 2)));
  draw(dir, stem, g + plot + "\n", width + ",560");
}

void render(const std::string& dir, const std::string& stem, const PanelPlot& p) {
  const std::string dat = dir + "/" + stem + ".dat";
  std::string data, body;
  size_t offset = 0;
  body += "set multiplot layout " + std::to_string(p.panels.size()) + ",1 title " + quote(p.title) + "\n";
  for (const auto& panel : p.panels) {
    data += line_data(panel);
    body += line_commands(panel, dat, offset);
    offset += panel.series.size();
  }
  body += "unset multiplot\n";
  write_file_atomic(dat, data);
  draw(dir, stem, body, "1000," + std::to_string(260 * p.panels.size()));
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
