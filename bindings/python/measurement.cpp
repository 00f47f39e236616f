// krbms.Measurement: one step's sensor readings.
#include "common.hpp"

namespace krbms_py {

namespace {

std::string repr_measurement(const Measurement<double>& m) {
  return "krbms.Measurement(time_s=" + fmt_num(m.time_s) + ", v_volt=" + fmt_num(m.v_volt) +
         ", i_amp=" + fmt_num(m.i_amp) + ", temp_c=" + fmt_num(m.temp_c) + ", soc=" + fmt_num(m.soc) + ")";
}

}  // namespace

void bind_measurement(py::module_& m) {
  py::class_<Measurement<double>>(m, "Measurement", guarded_metaclass(),
                                  "One step's sensor readings (immutable): what a controller sees. At step n,\n"
                                  "time_s = n dt; v_volt, i_amp, temp_c are read while the previous step's current\n"
                                  "still flows; soc is the BMS's noisy SOC estimate.")
      .def(py::init([](double time_s, double v_volt, double i_amp, double temp_c, double soc) {
             Measurement<double> x;
             x.time_s = time_s;
             x.v_volt = v_volt;
             x.i_amp = i_amp;
             x.temp_c = temp_c;
             x.soc = soc;
             return x;
           }),
           py::kw_only(), py::arg("time_s") = 0.0, py::arg("v_volt") = 0.0, py::arg("i_amp") = 0.0,
           py::arg("temp_c") = 0.0, py::arg("soc") = 0.0)
      .def_property_readonly("time_s", [](const Measurement<double>& x) { return x.time_s; }, "time [s]")
      .def_property_readonly("v_volt", [](const Measurement<double>& x) { return x.v_volt; }, "terminal voltage [V]")
      .def_property_readonly("i_amp", [](const Measurement<double>& x) { return x.i_amp; },
                             "current [A], charge positive")
      .def_property_readonly("temp_c", [](const Measurement<double>& x) { return x.temp_c; }, "cell temperature [degC]")
      .def_property_readonly("soc", [](const Measurement<double>& x) { return x.soc; }, "SOC estimate")
      .def("__repr__", &repr_measurement);
}

}  // namespace krbms_py
