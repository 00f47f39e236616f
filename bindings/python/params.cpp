// Method parameters given as keywords (Tuning) and krbms.method_params().
#include "common.hpp"

namespace krbms_py {

Tuning tuning_of(const py::kwargs& kw, const char* fn) {
  static const std::pair<const char*, const char*> kAliases[] = {
      {"ridge_lambda", "kr_lambda"}, {"mpc_rate", "mpc_rate_limit_a_per_s"}, {"cccv_gain", "cccv_gain_a_per_v"}};
  Tuning t;
  std::vector<std::pair<std::string, std::string>> choices;
  for (const auto& [k, v] : kw) {
    std::string key = py::cast<std::string>(k);
    if (v.is_none()) continue;
    if (key == "kr_raw_ik") {
      if (!is_bool(v)) throw py::type_error(std::string(fn) + ": kr_raw_ik must be a bool, got " + type_name(v));
      if (PyObject_IsTrue(v.ptr()) == 1) t.p.kr.saturate_ik_first = false;
      continue;
    }
    for (const auto& [alias, name] : kAliases)
      if (key == alias) key = name;
    if (!set_field(t.p, key, v, fn, choices))
      throw py::type_error(std::string(fn) + " got an unexpected keyword argument '" + py::cast<std::string>(k) +
                           "' (method parameters: " + schema_fields_text<krbms::MethodParams<double>>() +
                           "; also ridge_lambda, mpc_rate, cccv_gain, kr_raw_ik)");
    if (key == "mpc_gain" || key == "mpc_rate_limit_a_per_s") t.mpc_given = true;
  }
  return t;
}

void bind_params(py::module_& m) {
  m.def(
      "method_params", [](const py::kwargs& kw) { return schema_dict(tuning_of(kw, "method_params()").params()); },
      "method_params(**method_params) -> dict: every method parameter, the defaults with the given ones\n"
      "applied (what simulate() would use; the MPC tuning of grid() aside).");
}

}  // namespace krbms_py
