// krbms.Scenario: a charging scenario (krbms::Scenario), built from a
// built-in scenario, keywords (the schema's fields) or TOML.
#include "common.hpp"
#include "krbms/io/toml_io.hpp"

namespace krbms_py {

namespace {

Scenario apply_scenario_fields(Scenario s, const py::kwargs& kw, const char* fn) {
  std::vector<std::pair<std::string, std::string>> choices;
  set_fields(s, kw, fn, "fields", false, choices);  // the schema's fields and aliases (ambient_c, drift)
  if (s.id.empty()) s.id = "custom";
  const std::string where = "scenario " + krbms::clip_input(s.id);
  for (const auto& [key, value] : choices) set_choice(s, key, value, where);
  krbms::validate(s, where);
  return s;
}

py::dict scenario_dict(const Scenario& s) { return schema_dict(s); }

}  // namespace

Scenario to_scenario(const py::handle& h) {
  if (py::isinstance<Scenario>(h)) return py::cast<Scenario>(h);
  if (PyUnicode_Check(h.ptr())) return krbms::builtin_scenario(py::cast<std::string>(h));
  throw py::type_error("scenario must be a krbms.Scenario or the id of a built-in scenario, got " + type_name(h));
}

void bind_scenario(py::module_& m) {
  py::class_<Scenario> cls(m, "Scenario", guarded_metaclass(), "A charging scenario (immutable).");
  add_schema_properties(cls);  // every schema field, read-only: s.soh, s.stop, s.stop_current_c_rate, ...
  cls
      .def(py::init([](const py::object& base, const std::string& scenario_set, const py::kwargs& kw) {
             Scenario s;
             if (!base.is_none()) s = krbms::builtin_scenario(to_string(base, "Scenario(): base"), scenario_set);
             else krbms::builtin_scenarios(scenario_set);  // an unknown set is an error either way
             return apply_scenario_fields(s, kw, "Scenario()");
           }),
           py::arg("base") = py::none(), py::kw_only(), py::arg("scenario_set") = std::string(krbms::kPaperScenarioSet),
           "Scenario(base=None, *, scenario_set='paper', **fields)\n\n"
           "A built-in scenario (Scenario('S5'); scenario_set='fixed-window' for krbms's earlier protocol,\n"
           "docs/assumptions.md A11), with fields replaced (Scenario('S5', soh=0.7), like the CLI's --soh; the\n"
           "id stays 'S5' so the trial seeds are the CLI's), or from fields alone (id 'custom' unless given).\n"
           "Fields (the scenario TOML keys): id, name, t_amb_c, soh, mismatch, c_rate (CC-CV's CC target),\n"
           "i_max_c_rate (every other controller's ceiling), soc0, stop ('soc' | 'soc_hard' | 'horizon' | 'taper'), stop_soc,\n"
           "stop_current_c_rate, horizon_s, dt_s, noise_scale, r0_drift_frac, ocv_offset_v, ocv_tilt_v,\n"
           "capacity_belief_frac, soc_bias, temp_bias_c, v_sensor_bias_v, i_sensor_bias_a, i_sensor_gain_frac,\n"
           "actuator_gain_frac, noise_known, belief_cell (the mismatch classes of\n"
           "docs/near-oracle.md), belief ('fresh_reference' |\n"
           "'aged_reference' | 'true_condition'), c_rate_base ('fresh' | 'aged'), each also a read-only attribute (krbms.schema('scenario')).\n"
           "The older names ambient_c (t_amb_c) and drift (r0_drift_frac) are accepted as keywords.\n"
           "Validated: InputError 'scenario <id>: <field> = <value>: <problem>'.")
      .def_static("from_toml", &krbms::load_scenario_toml, py::arg("path"),
                  "A scenario from a TOML file (optional base = \"S5\"); errors name the file, line and key.")
      .def_static("from_toml_string", &krbms::parse_scenario_toml, py::arg("text"), py::arg("file") = "<string>",
                  "A scenario from TOML text; `file` names it in error messages.")
      .def("to_dict", &scenario_dict, "Every field as a dict.")
      .def("to_toml", &krbms::scenario_to_toml, "Every field as a scenario TOML file (Scenario.from_toml_string reads it back).")
      .def("replace", [](const Scenario& s, const py::kwargs& kw) { return apply_scenario_fields(s, kw, "Scenario.replace()"); },
           "A validated copy with the given fields replaced.")
      // Pickled at every protocol as functools.partial(Scenario, **fields)() (issue 19).
      .def("__reduce_ex__", [](const py::object& self, int) { return reduce_by_fields(self, scenario_dict(py::cast<Scenario>(self))); })
      .def("__reduce__", [](const py::object& self) { return reduce_by_fields(self, scenario_dict(py::cast<Scenario>(self))); })
      .def("__eq__", [](const Scenario& a, const py::object& b) {
        return py::isinstance<Scenario>(b) && scenario_dict(a).equal(scenario_dict(py::cast<Scenario>(b)));
      })
      .def("__repr__", [](const Scenario& s) {
        return "krbms.Scenario('" + s.id + "', t_amb_c=" + fmt_num(s.t_amb_c) + ", soh=" + fmt_num(s.soh) +
               ", mismatch=" + fmt_num(s.mismatch) + ", c_rate=" + fmt_num(s.c_rate) + ", soc0=" + fmt_num(s.soc0) +
               ", horizon_s=" + fmt_num(s.horizon_s) + ", noise_scale=" + fmt_num(s.noise_scale) +
               ", r0_drift_frac=" + fmt_num(s.r0_drift_frac) + ")";
      });
}

}  // namespace krbms_py
