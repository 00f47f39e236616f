// krbms.Cell: a cell of the digital twin (krbms::CellParams), built from a
// built-in cell, keywords or TOML.
#include "common.hpp"
#include "krbms/io/toml_io.hpp"
#include "krbms/sim/builtin_cells.hpp"

namespace krbms_py {

namespace {

CellParams apply_cell_fields(CellParams c, const py::kwargs& kw, const char* fn) {
  std::vector<std::pair<std::string, std::string>> choices;  // a cell has none
  set_fields(c, kw, fn, "fields", false, choices);  // the schema's fields (ocv.soc as ocv_soc)
  krbms::validate(c, where_cell(c));
  return c;
}

/// Every field as a dict, from the schema, in the order of earlier versions
/// (source last).
py::dict cell_dict(const CellParams& c) {
  py::dict d = schema_dict(c);
  py::object source = d.attr("pop")("source");
  d["source"] = source;
  return d;
}

}  // namespace

std::string where_cell(const CellParams& c) { return c.name.empty() ? "cell" : "cell " + krbms::clip_input(c.name); }

CellParams to_cell(const py::handle& h) {
  if (py::isinstance<CellParams>(h)) return py::cast<CellParams>(h);
  if (PyUnicode_Check(h.ptr())) return krbms::builtin_cell(py::cast<std::string>(h));
  throw py::type_error("cell must be a krbms.Cell or the name of a built-in cell, got " + type_name(h));
}

void bind_cell(py::module_& m) {
  py::class_<CellParams> cls(m, "Cell", guarded_metaclass(), "A cell of the digital twin (immutable). Units are in the field names.");
  add_schema_properties(cls);  // every schema field, read-only (the OCV table as NumPy copies ocv_soc, ocv_v_volt)
  cls
      .def(py::init([](const py::object& base, const std::string& cell_set, const py::kwargs& kw) {
             CellParams c;
             if (!base.is_none()) c = krbms::builtin_cell(to_string(base, "Cell(): base"), cell_set);
             return apply_cell_fields(c, kw, "Cell()");
           }),
           py::arg("base") = py::none(), py::kw_only(), py::arg("cell_set") = std::string(krbms::kPaperFitCellSet),
           "Cell(base=None, *, cell_set='paper-fit', **fields)\n\n"
           "A built-in cell (Cell('RW9'); cell_set='literature' for published LCO values alone, docs/assumptions.md\n"
           "A40), optionally with fields replaced (Cell('RW9', r0_ohm=0.08)), or a\n"
           "cell from fields alone (every required field then needed). Validated: InputError names the field.\n"
           "Fields: name, source, q_fresh_ah, r0_ohm, r1_ohm, c1_farad, r2_ohm, c2_farad, mass_kg,\n"
           "cp_j_per_kg_k, ha_w_per_k, ea_j_per_mol, t_ref_k, r0_growth_at_soh80, rrc_growth_at_soh80,\n"
           "soh_min, soh_max, ocv_soc, ocv_v_volt (krbms.schema('cell')), each also a read-only attribute.")
      .def_static("from_toml", &krbms::load_cell_toml, py::arg("path"),
                  "A cell from a TOML file (the format of `krbms cell RW9`); errors name the file, line and key.")
      .def_static("from_toml_string", &krbms::parse_cell_toml, py::arg("text"), py::arg("file") = "<string>",
                  "A cell from TOML text; `file` names it in error messages.")
      .def("to_toml", &krbms::cell_to_toml, "The cell as TOML that from_toml reads back exactly.")
      .def("to_dict", &cell_dict, "Every field as a dict (OCV table as lists).")
      .def("replace", [](const CellParams& c, const py::kwargs& kw) { return apply_cell_fields(c, kw, "Cell.replace()"); },
           "A validated copy with the given fields replaced.")
      .def("ocv",
           [](const CellParams& c, const py::object& soc) {
             return map_numbers(soc, "Cell.ocv: soc", [&c](double x) { return krbms::ocv_at(c.ocv, x); });
           },
           py::arg("soc"),
           "ocv(soc) -> float, or an array for an array (or list) of SOC values\n\n"
           "The plant's OCV(SOC) [V]: linear interpolation, end segments extrapolated (NaN gives NaN).")
      // Pickled at every protocol as functools.partial(Cell, **fields)(): the
      // fields are validated again on loading (issue 19; protocols 0 and 1
      // cannot rebuild a pybind11 object from __getstate__).
      .def("__reduce_ex__", [](const py::object& self, int) { return reduce_by_fields(self, cell_dict(py::cast<CellParams>(self))); })
      .def("__reduce__", [](const py::object& self) { return reduce_by_fields(self, cell_dict(py::cast<CellParams>(self))); })
      .def("__eq__", [](const CellParams& a, const py::object& b) {
        return py::isinstance<CellParams>(b) && cell_dict(a).equal(cell_dict(py::cast<CellParams>(b)));
      })
      .def("__repr__", [](const CellParams& c) {
        return "krbms.Cell('" + c.name + "': Q " + fmt_num(c.q_fresh_ah) + " Ah, R0 " + fmt_num(c.r0_ohm) +
               " Ohm, " + std::to_string(c.ocv.soc.size()) + " OCV points)";
      });
}

}  // namespace krbms_py
