// to_pandas() and plot() on krbms.SimResult, krbms.ProtocolResult and
// krbms.GridResult (issue 30 item 10). They are written in Python
// (bindings/python/results.py, embedded by CMake as results_py.inc) because
// they only reshape the results' NumPy arrays and dicts into pandas and
// matplotlib objects, which are imported when a method is first called.
#include "common.hpp"
#include <pybind11/eval.h>

#include "krbms/base/constants.hpp"

namespace krbms_py {

namespace {
#include "results_py.inc"  // const char kResultsPy[]: bindings/python/results.py
}  // namespace

void bind_results(py::module_& m) {
  py::dict ns;
  ns["__builtins__"] = py::module_::import("builtins");
  ns["__name__"] = "krbms._results";
  ns["_V_TARGET_V"] = krbms::paper::kVTarget_v;
  py::exec(kResultsPy, ns);
  const struct {
    const char* cls;
    const char* name;
    const char* fn;
  } methods[] = {{"SimResult", "to_pandas", "sim_to_pandas"},     {"SimResult", "plot", "sim_plot"},
                 {"ProtocolResult", "to_pandas", "protocol_to_pandas"}, {"GridResult", "to_pandas", "grid_to_pandas"},
                 {"GridResult", "plot", "grid_plot"}};
  for (const auto& x : methods) {
    py::object f = ns[x.fn];
    f.attr("__qualname__") = std::string(x.cls) + "." + x.name;
    f.attr("__module__") = "krbms";
    py::setattr(m.attr(x.cls), x.name, f);
  }
}

}  // namespace krbms_py
