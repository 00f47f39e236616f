// krbms.EcmModel and krbms.ChargeContext: what a controller is given for a
// charge; believed_model() and charge_context().
#include "common.hpp"

namespace krbms_py {

void bind_model(py::module_& m) {
  py::class_<EcmModel<double>>(m, "EcmModel", guarded_metaclass(), "The controller's (mismatched) 2-RC model of the cell (immutable).")
      .def_property_readonly("r0_ohm", [](const EcmModel<double>& e) { return e.r0_ohm; }, "believed R_int [Ohm]")
      .def_property_readonly("r1_ohm", [](const EcmModel<double>& e) { return e.r1_ohm; })
      .def_property_readonly("c1_farad", [](const EcmModel<double>& e) { return e.c1_farad; })
      .def_property_readonly("r2_ohm", [](const EcmModel<double>& e) { return e.r2_ohm; })
      .def_property_readonly("c2_farad", [](const EcmModel<double>& e) { return e.c2_farad; })
      .def_property_readonly("q_ah", [](const EcmModel<double>& e) { return e.q_ah; }, "believed capacity [Ah]")
      .def_property_readonly("ocv_soc", [](const EcmModel<double>& e) { return to_array(e.ocv.x, static_cast<std::size_t>(e.ocv.n)); })
      .def_property_readonly("ocv_v_volt", [](const EcmModel<double>& e) { return to_array(e.ocv.y, static_cast<std::size_t>(e.ocv.n)); })
      .def("ocv",
           [](const EcmModel<double>& e, const py::object& soc) {
             return map_numbers(soc, "EcmModel.ocv: soc", [&e](double x) { return e.ocv(x); });
           },
           py::arg("soc"),
           "ocv(soc) -> float, or an array for an array (or list) of SOC values\n\n"
           "The controllers' OCV(SOC) [V]: linear interpolation y[lo] + t (y[hi] - y[lo]),\n"
           "t = (soc - x[lo]) / (x[hi] - x[lo]), held constant outside the table (NaN -> first point).")
      .def("__repr__", [](const EcmModel<double>& e) {
        return "krbms.EcmModel(r0_ohm=" + fmt_num(e.r0_ohm) + ", r1_ohm=" + fmt_num(e.r1_ohm) + ", c1_farad=" +
               fmt_num(e.c1_farad) + ", r2_ohm=" + fmt_num(e.r2_ohm) + ", c2_farad=" + fmt_num(e.c2_farad) +
               ", q_ah=" + fmt_num(e.q_ah) + ", " + std::to_string(e.ocv.n) + " OCV points)";
      });
  py::class_<ChargeContext<double>>(m, "ChargeContext", guarded_metaclass(), "Fixed facts of one charge every controller is given (immutable).")
      .def_property_readonly("v_target_volt", [](const ChargeContext<double>& c) { return c.v_target_volt; })
      .def_property_readonly("i_max_amp", [](const ChargeContext<double>& c) { return c.i_max_amp; },
                             "charger limit = CC target [A]")
      .def_property_readonly("dt_s", [](const ChargeContext<double>& c) { return c.dt_s; })
      .def_property_readonly("soh_est", [](const ChargeContext<double>& c) { return c.soh_est; }, "the BMS's SOH estimate")
      .def("__repr__", [](const ChargeContext<double>& c) {
        return "krbms.ChargeContext(v_target_volt=" + fmt_num(c.v_target_volt) + ", i_max_amp=" + fmt_num(c.i_max_amp) +
               ", dt_s=" + fmt_num(c.dt_s) + ", soh_est=" + fmt_num(c.soh_est) + ")";
      });
  m.def("believed_model", [](const py::object& cell, const py::object& scenario) {
    return krbms::believed_model(to_cell(cell), to_scenario(scenario));
  }, py::arg("cell"), py::arg("scenario"),
        "The ECM every model-based built-in controller is given for this cell and scenario (mismatched).");
  m.def("charge_context", [](const py::object& cell, const py::object& scenario, const std::string& method) {
    const CellParams c = to_cell(cell);
    const Scenario s = to_scenario(scenario);
    return method.empty() ? krbms::charge_context(c, s) : krbms::method_charge_context(c, s, method);
  }, py::arg("cell"), py::arg("scenario"), py::arg("method") = std::string(),
        "V_target, I_max, dt and the SOH estimate of this charge. I_max is the scenario's current ceiling, or "
        "for method='cccv' its CC target.");
}

}  // namespace krbms_py
