// Method parameters given as keywords (Tuning) and krbms.method_params().
#include "common.hpp"

namespace krbms_py {

Tuning tuning_of(const py::kwargs& kw, const char* fn) {
  Tuning t;
  std::vector<std::pair<std::string, std::string>> choices;  // MethodParams has no choices
  // The schema names and the aliases of the one table the CLI reads too (schema::aliases).
  for (const std::string& f : set_fields(t.p, kw, fn, "method parameters", true, choices))
    if (f == "mpc_gain" || f == "mpc_rate_limit_a_per_s") t.mpc_given = true;
  return t;
}

void bind_params(py::module_& m) {
  m.def(
      "method_params", [](const py::kwargs& kw) { return schema_dict(tuning_of(kw, "method_params()").params()); },
      "method_params(**method_params) -> dict: every method parameter, the defaults with the given ones\n"
      "applied (what simulate() would use; the MPC tuning of grid() aside).");
}

}  // namespace krbms_py
