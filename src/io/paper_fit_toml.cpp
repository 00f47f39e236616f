#include "krbms/io/paper_fit_toml.hpp"

#include <cmath>
#include <fmt/format.h>

namespace krbms {

namespace {

std::string exact(double x) { return std::isfinite(x) ? fmt::format("{:.17g}", x) : (x > 0 ? "inf" : "-inf"); }

}  // namespace

std::string paper_fit_to_toml(const PaperFit& f, const std::vector<CellParams>& cells) {
  std::string o =
      "# krbms fit-paper: the values the paper's twin does not publish (R0, R1, C1, R2, C2, m*cp), fitted per cell\n"
      "# to the CC-CV and K-only rows of its Table 3 (docs/assumptions.md A40). Regenerate with\n"
      "#   krbms fit-paper --out data/paper_fit.toml\n"
      "# The built-in cell set \"paper-fit\" is the literature cells with these six values (cmake/paper_fit.cmake\n"
      "# reads the first six keys of each cell table at configure time).\n";
  o += fmt::format("trials = {}\nbase_seed = {}\nmax_evaluations = {}\nxtol_rel = {}\n", f.options.trials,
                   f.options.base_seed, f.options.max_evaluations, exact(f.options.xtol_rel));
  for (std::size_t k = 0; k < f.cells.size(); ++k) {
    const PaperFitCell& c = f.cells[k];
    const CellParams fitted = apply_paper_fit(cells[k], c.value);
    o += "\n[" + c.cell + "]\n";
    o += "r0_ohm = " + exact(fitted.r0_ohm) + "\n";
    o += "r1_ohm = " + exact(fitted.r1_ohm) + "\n";
    o += "c1_farad = " + exact(fitted.c1_farad) + "\n";
    o += "r2_ohm = " + exact(fitted.r2_ohm) + "\n";
    o += "c2_farad = " + exact(fitted.c2_farad) + "\n";
    o += "cp_j_per_kg_k = " + exact(fitted.cp_j_per_kg_k) + "\n";
    o += "# the fit, in its own parameters (tau = R C, heat capacity = m cp): value, relative 1-sigma, start, bounds\n";
    for (int p = 0; p < kPaperFitParams; ++p) {
      const auto i = static_cast<std::size_t>(p);
      o += fmt::format("fit.{} = {{ value = {}, rel_sigma = {}, start = {}, lower = {}, upper = {} }}\n", kPaperFitNames[i],
                       exact(c.value[i]), exact(c.rel_sigma[i]), exact(c.start[i]), exact(c.lower[i]), exact(c.upper[i]));
    }
    o += "fit.cost = " + exact(c.cost) + "\n";
    o += fmt::format("fit.residuals = {}\nfit.evaluations = {}\n", c.residuals, c.evaluations);
    std::string b;
    for (const auto& n : c.at_bound) b += (b.empty() ? "\"" : ", \"") + n + "\"";
    o += "fit.at_bound = [" + b + "]\n";
  }
  return o;
}

}  // namespace krbms
