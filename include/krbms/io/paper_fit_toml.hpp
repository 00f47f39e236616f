// The fitted cell set of `krbms fit-paper` as TOML (data/paper_fit.toml is
// its checked-in output; CMake reads the cell values from it into the
// built-in "paper-fit" cells, cmake/paper_fit.cmake).
#pragma once
#include <string>

#include "krbms/study/fit_paper.hpp"

namespace krbms {

/// One table per cell: the cell-file keys of the fitted values (r0_ohm,
/// r1_ohm, c1_farad, r2_ohm, c2_farad, cp_j_per_kg_k), then the fit's
/// diagnostics (relative 1-sigma, bounds hit, cost, evaluations).
std::string paper_fit_to_toml(const PaperFit& f, const std::vector<CellParams>& cells);

/// The lambda fit of `krbms fit-paper --fit-lambda` (data/paper_lambda.toml):
/// the settings, `lambda` (the compiled default of kr_lambda must equal it),
/// the range with every row within 1 %, the whole profile and the rows.
std::string paper_lambda_to_toml(const PaperLambdaFit& f, const std::string& cell_set);

}  // namespace krbms
