// krbms.Controller: a built-in controller stepped from Python; the dicts of
// its steps and counters.
#include "common.hpp"

#include <memory>

#include "krbms/sim/controller_factory.hpp"

namespace krbms_py {

StepKeys g_keys{};

void intern_step_keys() {
  g_keys = {PyUnicode_InternFromString("current_a"), PyUnicode_InternFromString("i_k_a"),
            PyUnicode_InternFromString("r_a"),       PyUnicode_InternFromString("ek_v"),
            PyUnicode_InternFromString("soc_obs"),   PyUnicode_InternFromString("flags")};
  if (!g_keys.current_a || !g_keys.i_k_a || !g_keys.r_a || !g_keys.ek_v || !g_keys.soc_obs || !g_keys.flags)
    throw py::error_already_set();
}

namespace {

py::dict step_dict(const krbms::StepResult<double>& s) {
  py::dict d;
  auto put = [&](PyObject* k, const py::object& v) {
    if (PyDict_SetItem(d.ptr(), k, v.ptr()) != 0) throw py::error_already_set();
  };
  put(g_keys.current_a, py::float_(s.current_a));
  put(g_keys.i_k_a, py::float_(s.i_k_a));
  put(g_keys.r_a, py::float_(s.r_a));
  put(g_keys.ek_v, py::float_(s.ek_v));
  put(g_keys.soc_obs, py::float_(s.soc_obs));
  put(g_keys.flags, py::int_(s.flags));
  return d;
}

py::dict counters_dict(const krbms::ControllerCounters& c) {
  py::dict d;
  d["steps"] = c.steps;
  d["refits"] = c.refits;
  d["refit_failures"] = c.refit_failures;
  d["bad_inputs"] = c.bad_inputs;
  return d;
}

/// A built-in controller stepped from Python (krbms.Controller).
struct PyBuiltinController {
  std::string method;
  bool f32 = false;
  std::unique_ptr<krbms::Controller<double>> d;
  std::unique_ptr<krbms::Controller<float>> f;

  krbms::StepResult<double> step(const Measurement<double>& m) {
    if (d) return d->step(m);
    const krbms::StepResult<float> r = f->step(krbms::convert_measurement<float>(m));
    krbms::StepResult<double> o;
    o.current_a = r.current_a;
    o.i_k_a = r.i_k_a;
    o.r_a = r.r_a;
    o.ek_v = r.ek_v;
    o.soc_obs = r.soc_obs;
    o.flags = r.flags;
    return o;
  }
  void reset() {
    if (d) d->reset();
    else f->reset();
  }
  krbms::ControllerCounters counters() const { return d ? d->counters() : f->counters(); }
};

std::unique_ptr<PyBuiltinController> make_builtin(const std::string& method, const py::object& cell,
                                                  const py::object& scenario, bool float32, const Tuning& t) {
  const CellParams c = to_cell(cell);
  const Scenario s = to_scenario(scenario);
  krbms::validate(s, "scenario " + krbms::clip_input(s.id));
  krbms::validate(c, where_cell(c));
  krbms::validate_pair(c, s, "scenario " + krbms::clip_input(s.id));
  // Configured as simulate() configures its controller: the believed model,
  // the method's charge context and krbms::controller_params (the sensor
  // model the BMS knows: noise_known), all from the one request.
  krbms::SimRequest req;
  req.cell = c;
  req.scenario = s;
  req.method = method;
  req.params = t.params();
  const EcmModel<double> model = krbms::believed_model(req.cell, req.scenario);
  const ChargeContext<double> ctx = krbms::method_charge_context(req.cell, req.scenario, req.method);
  const krbms::MethodParams<double> params = krbms::controller_params(req);
  auto out = std::make_unique<PyBuiltinController>();
  out->method = method;
  out->f32 = float32;
  if (float32)
    out->f = krbms::make_controller<float>(method, krbms::convert_model<float>(model),
                                           krbms::convert_context<float>(ctx), krbms::convert_params<float>(params));
  else
    out->d = krbms::make_controller<double>(method, model, ctx, params);
  return out;
}

}  // namespace

void bind_controller(py::module_& m) {
  py::class_<PyBuiltinController>(m, "Controller", guarded_metaclass(),
                                  "A built-in controller to step from Python (its own loop or a Plant).\n"
                                  "Calling it is step(): usable as simulate(..., controller=krbms.Controller(...)).")
      .def(py::init([](const std::string& method, const py::object& cell, const py::object& scenario, bool float32,
                       const py::kwargs& params) {
             return make_builtin(method, cell, scenario, float32, tuning_of(params, "Controller()"));
           }),
           py::arg("method"), py::arg("cell"), py::arg("scenario"), py::kw_only(), py::arg("float32") = false,
           "Controller(method, cell, scenario, *, float32=False, **method_params)\n\n"
           "The built-in `method` configured for this cell and scenario, as simulate() configures it\n"
           "(believed_model, charge_context, and the sensor noise the BMS is configured with: the scenario's\n"
           "noise_known scales the ekf and kdo sensor sigmas by noise_scale). The oracle needs the plant and\n"
           "is refused (UsageError).")
      .def("step", [](PyBuiltinController& c, const Measurement<double>& x) { return step_dict(c.step(x)); },
           py::arg("measurement"),
           "One control period: a dict current_a, i_k_a, r_a, ek_v, soc_obs, flags. Never raises.")
      .def("__call__", [](PyBuiltinController& c, const Measurement<double>& x) { return step_dict(c.step(x)); },
           py::arg("measurement"))
      .def("reset", &PyBuiltinController::reset, "Back to the state before the first step.")
      .def("counters", [](const PyBuiltinController& c) { return counters_dict(c.counters()); },
           "steps, refits, refit_failures, bad_inputs since the last reset.")
      .def_readonly("method", &PyBuiltinController::method)
      .def("__repr__", [](const PyBuiltinController& c) {
        return "krbms.Controller('" + c.method + "'" + (c.f32 ? ", float32=True" : "") + ")";
      });
}

}  // namespace krbms_py
