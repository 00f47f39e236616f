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

std::string paper_lambda_to_toml(const PaperLambdaFit& f, const std::string& cell_set) {
  std::string o =
      "# krbms fit-paper --fit-lambda: K-R's ridge lambda (docs/assumptions.md A5, on the feature scales of A6) inferred\n"
      "# from the t80 column of the paper's Table 3 K-R rows (issue 31), on the cells of the set below. Regenerate with\n"
      "#   krbms fit-paper --fit-lambda --out data/paper_lambda.toml\n"
      "# after data/paper_fit.toml. The compiled default kr_lambda (include/krbms/control/kr_config.h) is `lambda`\n"
      "# (ctest Protocol.CompiledLambdaIsTheCheckedInFit).\n";
  o += fmt::format("cell_set = \"{}\"\ntrials = {}\nbase_seed = {}\nlog10_lo = {}\nlog10_hi = {}\nlog10_step = {}\n", cell_set,
                   f.options.trials, f.options.base_seed, exact(f.grid.log10_lo), exact(f.grid.log10_hi), exact(f.grid.log10_step));
  o += "# the lowest cost on the grid; the grid values around it with every row's t80 within 1 % (nan: none)\n";
  o += "lambda = " + exact(f.lambda) + "\n";
  auto num = [](double x) { return std::isnan(x) ? std::string("nan") : exact(x); };
  o += "within_lo = " + num(f.within_lo) + "\nwithin_hi = " + num(f.within_hi) + "\n";
  o += "\n# the profile: cost = sum ((twin - paper) / max(paper std, 10 s))^2 of t80 over the rows\n[profile]\n";
  std::string l, c, w;
  for (std::size_t k = 0; k < f.lambdas.size(); ++k) {
    l += (k ? ", " : "") + exact(f.lambdas[k]);
    c += (k ? ", " : "") + fmt::format("{:.6g}", f.costs[k]);
    w += (k ? ", " : "") + std::to_string(f.rows_within[k]);
  }
  o += "lambda = [" + l + "]\ncost = [" + c + "]\nrows_within = [" + w + "]\n";
  o += "\n# the rows at the best lambda: the paper's mean t80 and the twin's\n";
  for (std::size_t k = 0; k < f.rows.size(); ++k)
    o += fmt::format("[[row]]\ncell = \"{}\"\nscenario = \"{}\"\npaper_t80_s = {}\ntwin_t80_s = {:.6g}\n", f.cells[k],
                     f.rows[k].scenario, exact(f.rows[k].t80_s), f.twin[k].t80_s);
  return o;
}

}  // namespace krbms
