// The module's functions that belong to no class: the built-in cells,
// scenarios and methods, method_info, metric_names, paired_t_test, trial_seed.
#include "common.hpp"
#include "krbms/base/rng.hpp"
#include "krbms/sim/builtin_cells.hpp"
#include "krbms/study/stats.hpp"

namespace krbms_py {

void bind_functions(py::module_& m) {
  m.def("cells", [] { return krbms::builtin_cell_names(); },
        "Names of the built-in cells in the paper's order: ['RW9', 'RW3', 'RW20', 'RW13'].");
  m.def("scenarios", [] {
    std::vector<std::string> v;
    for (const auto& s : krbms::builtin_scenarios()) v.push_back(s.id);
    return v;
  }, "Ids of the built-in scenarios: ['S1', 'S3', 'S5'].");
  m.def("methods", [] {
    std::vector<std::string> v;
    for (const auto& i : krbms::methods())
      if (i.name != "kr_frozen") v.push_back(i.name);  // needs offline weights: crosscell only (issue 19)
    return v;
  }, "Names of the built-in methods (controllers) in table order, as `krbms list` prints them\n"
     "(kr_frozen, which needs offline weights, runs only in the crosscell experiment).");
  m.def("method_info", [](const std::string& name) {
    const auto& i = krbms::method_info(name);
    py::dict d;
    d["name"] = i.name;
    d["label"] = i.label;
    d["description"] = i.description;
    d["needs_plant"] = i.needs_plant;
    return d;
  }, py::arg("name"), "A method's name, label (as the paper writes it), description and needs_plant (the oracle).\n"
                      "Raises UsageError for an unknown name.");
  m.def("metric_names", [] { return krbms::metric_names(); }, "The metric keys of a run, in runs.csv order.");
  m.def("paired_t_test", [](const std::vector<double>& a, const std::vector<double>& b) {
    if (a.size() != b.size())
      throw UsageError("paired_t_test: a has " + std::to_string(a.size()) + " values but b has " +
                       std::to_string(b.size()));
    const krbms::PairedTest t = krbms::paired_t_test(a, b);
    py::dict d;
    d["n"] = t.n;
    d["mean_a"] = t.mean_a;
    d["mean_b"] = t.mean_b;
    d["mean_diff"] = t.mean_diff;
    d["sd_diff"] = t.sd_diff;
    d["t"] = t.t;
    d["p"] = t.p;
    d["cohen_d"] = t.cohen_d;
    d["rel_change_pct"] = t.rel_change_pct;
    return d;
  }, py::arg("a"), py::arg("b"),
        "The grid's paired two-sided t-test of a against b (pairs on shared noise: same trial), as in\n"
        "tests.csv: n, mean_a, mean_b, mean_diff, sd_diff, t, p, cohen_d (d_z), rel_change_pct.\n"
        "n < 2: t, p, cohen_d NaN; identical samples: t 0, p 1.");
  m.def("trial_seed", [](const py::object& base_seed, const std::string& cell, const std::string& scenario,
                         const py::object& trial) {
    return krbms::trial_seed(to_u64(base_seed, "base_seed"), cell, scenario, to_u64(trial, "trial"));
  }, py::arg("base_seed"), py::arg("cell"), py::arg("scenario"), py::arg("trial"),
        "The sensor-noise seed of a trial: trial_seed(base_seed, cell name, scenario id, trial); never depends\n"
        "on the method, so every method of a trial reads the same noise.");
}

}  // namespace krbms_py
