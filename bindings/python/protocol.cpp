// krbms.Protocol and krbms.ProtocolResult: a charge protocol parsed from the
// text `krbms simulate --protocol` takes (PyBaMM's phrasing; docs/protocols.md)
// and its run on the twin.
#include <memory>
#include <optional>

#include "common.hpp"
#include "krbms/sim/protocol.hpp"

namespace krbms_py {

namespace {

using krbms::Protocol;
using krbms::ProtocolResult;
using krbms::SignConvention;

const char* quantity_name(krbms::Quantity q) {
  switch (q) {
    case krbms::Quantity::kVoltage: return "voltage_V";
    case krbms::Quantity::kCurrent: return "current_A";
    case krbms::Quantity::kCRate: return "c_rate";
    case krbms::Quantity::kSoc: return "soc";
    case krbms::Quantity::kTemperature: return "temperature_C";
    case krbms::Quantity::kTime: return "time_s";
  }
  return "?";
}

const char* compare_name(krbms::Compare c) {
  switch (c) {
    case krbms::Compare::kAtLeast: return ">=";
    case krbms::Compare::kAtMost: return "<=";
    case krbms::Compare::kMagnitudeBelow: return "|x| <";
    case krbms::Compare::kMagnitudeAbove: return "|x| >";
    case krbms::Compare::kCrossing: return "crossing";
  }
  return "?";
}

const char* set_name(krbms::SetPoint s) {
  switch (s) {
    case krbms::SetPoint::kNone: return "";
    case krbms::SetPoint::kCRate: return "c_rate";
    case krbms::SetPoint::kCurrent: return "current_A";
    case krbms::SetPoint::kPower: return "power_W";
  }
  return "?";
}

py::dict step_dict(const krbms::ProtocolStep& s) {
  py::dict d;
  d["text"] = s.text;
  d["kind"] = krbms::to_string(s.kind);
  d["set"] = set_name(s.set);
  d["value"] = s.value;
  d["method"] = s.method;
  d["drive_cycle"] = s.drive ? py::object(py::str(s.drive->path)) : py::object(py::none());
  py::list until;
  for (const auto& u : s.until) {
    py::dict c;
    c["quantity"] = quantity_name(u.what);
    c["compare"] = compare_name(u.cmp);
    c["value"] = u.value;
    c["text"] = u.text;
    until.append(c);
  }
  d["until"] = until;
  d["cycle"] = s.cycle;  // its Repeat cycle, 0 outside one
  return d;
}

/// A protocol's text: one str (steps separated by ';' or new lines) or a list of steps.
std::string protocol_text(const py::handle& steps) {
  if (PyUnicode_Check(steps.ptr())) return py::cast<std::string>(steps);
  if (py::isinstance<py::list>(steps) || py::isinstance<py::tuple>(steps)) {
    std::string text;
    for (const auto& s : steps) {
      if (!PyUnicode_Check(s.ptr())) throw py::type_error("a protocol step must be a str, got " + type_name(s));
      const std::string t = py::cast<std::string>(s);
      if (t.find(';') != std::string::npos || t.find('\n') != std::string::npos)
        throw InputError("protocol step \"" + t + "\": one step per list item (no ';' or new line)");
      text += t + "\n";
    }
    return text;
  }
  throw py::type_error("a protocol is a str or a list of str (PyBaMM's Experiment steps), got " + type_name(steps));
}

struct PyProtocol {
  Protocol p;
};

struct PyProtocolResult {
  py::list steps, records;
  py::object trace;
  std::uint64_t seed = 0;
  double final_soh = 1.0;
};

py::dict trace_dict(const ProtocolResult& r, SignConvention sign) {
  const bool pybamm = sign == SignConvention::kPybamm;
  const double s = pybamm ? -1.0 : 1.0;
  const std::size_t n = r.trace.size();
  py::array_t<std::uint32_t> step(static_cast<py::ssize_t>(n));
  std::vector<py::array_t<double>> cols;
  for (int c = 0; c < 8; ++c) cols.emplace_back(static_cast<py::ssize_t>(n));
  for (std::size_t k = 0; k < n; ++k) {
    const auto& t = r.trace[k];
    step.mutable_data()[k] = t.step;
    const double v[8] = {t.time_s, s * t.current_a + 0.0, t.v_true_volt, t.v_meas_volt, s * t.i_meas_a + 0.0,
                         t.soc_true, t.soc_meas, t.temp_c};
    for (int c = 0; c < 8; ++c) cols[static_cast<std::size_t>(c)].mutable_data()[k] = v[c];
  }
  static const char* const names[2][8] = {
      {"time_s", "current_A", "v_true_V", "v_meas_V", "i_meas_A", "soc_true", "soc_meas", "temp_C"},
      {"time_s", "current_A_discharge_positive", "v_true_V", "v_meas_V", "i_meas_A_discharge_positive", "soc_true",
       "soc_meas", "temp_C"}};
  py::dict d;
  d["step"] = step;
  for (int c = 0; c < 8; ++c) d[names[pybamm ? 1 : 0][c]] = cols[static_cast<std::size_t>(c)];
  return d;
}

PyProtocolResult run(const PyProtocol& self, const py::object& cell, const py::object& scenario,
                     const py::object& seed, const py::object& base_seed, const py::object& trial, bool float32,
                     bool trace, const std::string& sign_text, const Tuning& tuning) {
  const SignConvention sign = krbms::parse_sign_convention(sign_text, "sign");
  krbms::SimRequest req = charge_request(cell, scenario, seed, base_seed, trial, float32, tuning);
  std::optional<py::error_already_set> signal_error;  // Ctrl-C, as simulate()
  auto poll = [&signal_error]() {
    py::gil_scoped_acquire gil;
    if (PyErr_CheckSignals() == 0) return false;
    signal_error.emplace();
    return true;
  };
  req.interrupted = krbms::InterruptPoll::of(poll);
  ProtocolResult r;
  try {
    py::gil_scoped_release release;
    r = krbms::run_protocol(req, self.p, trace);
  } catch (const InputError&) {
    if (!signal_error) throw;
  }
  if (signal_error) throw *signal_error;
  PyProtocolResult out;
  out.seed = r.seed;
  out.final_soh = r.final_soh;
  for (const auto& s : r.steps) {
    py::dict d;
    d["step"] = s.index + 1;
    d["text"] = s.text;
    d["kind"] = krbms::to_string(s.kind);
    d["start_s"] = s.start_s;
    d["duration_s"] = s.duration_s;
    d["intervals"] = s.intervals;
    d["charge_ah"] = s.charge_ah;
    d["energy_wh"] = s.energy_wh;
    d["end_reason"] = s.end_reason;
    d["end_v_true_V"] = s.end_v_true_volt;
    d["end_v_meas_V"] = s.end_v_meas_volt;
    d["end_i_meas_A"] = s.end_i_meas_a;
    d["end_soc_true"] = s.end_soc_true;
    d["end_soc_meas"] = s.end_soc_meas;
    d["end_temp_C"] = s.end_temp_c;
    d["cycle"] = s.cycle;  // 0 outside a Repeat
    d["soh"] = s.soh;
    d["record"] = s.record >= 0 ? py::object(record_dict(r.records[static_cast<std::size_t>(s.record)]))
                                : py::object(py::none());
    out.steps.append(d);
  }
  for (const auto& rec : r.records) out.records.append(record_dict(rec));
  out.trace = trace ? py::object(trace_dict(r, sign)) : py::object(py::none());
  return out;
}

}  // namespace

std::shared_ptr<const Protocol> protocol_arg(const py::object& protocol, const std::string& where) {
  if (protocol.is_none()) return nullptr;
  if (py::isinstance<PyProtocol>(protocol)) return std::make_shared<const Protocol>(protocol.cast<const PyProtocol&>().p);
  return std::make_shared<const Protocol>(krbms::parse_protocol(protocol_text(protocol), where));
}

void bind_protocol(py::module_& m) {
  py::class_<PyProtocolResult>(m, "ProtocolResult", guarded_metaclass(),
                               "A protocol run: steps (list of dict), records (the controller steps' run records),\n"
                               "trace (dict of NumPy arrays, or None), seed.")
      .def_readonly("steps", &PyProtocolResult::steps,
                    "One dict per step, the keys of `krbms simulate --protocol ... --json`: step, text, kind,\n"
                    "start_s, duration_s, intervals, charge_ah (krbms sign), energy_wh, end_reason, end_v_true_V,\n"
                    "end_v_meas_V, end_i_meas_A, end_soc_true, end_soc_meas, end_temp_C, record (or None); cycle (its\n"
                    "Repeat cycle, 0 outside one) and soh (the SOH it ran at).")
      .def_readonly("records", &PyProtocolResult::records, "The controller steps' run records (SimResult.metrics keys).")
      .def_readonly("trace", &PyProtocolResult::trace,
                    "The columns of the protocol trace CSV, one value per control interval (None when trace=False).")
      .def_readonly("seed", &PyProtocolResult::seed)
      .def_readonly("final_soh", &PyProtocolResult::final_soh, "The SOH after the last step (lower when a Repeat aged the cell).")
      .def("__repr__", [](const PyProtocolResult& r) {
        return "krbms.ProtocolResult(" + std::to_string(py::len(r.steps)) + " steps, seed " + std::to_string(r.seed) + ")";
      });
  py::class_<PyProtocol>(m, "Protocol", guarded_metaclass(),
                         "A charge protocol in PyBaMM's Experiment phrasing (docs/protocols.md).")
      .def(py::init([](const py::object& steps, const std::string& sign) {
             krbms::ProtocolParseOptions opt;
             opt.drive_sign = krbms::parse_sign_convention(sign, "sign");
             return PyProtocol{krbms::parse_protocol(protocol_text(steps), "protocol", opt)};
           }),
           py::arg("steps"), py::kw_only(), py::arg("sign") = "krbms",
           "Protocol(steps, *, sign='krbms')\n\n"
           "steps: one str, steps separated by ';' or new lines ('#' comments), or a list of str, one step each\n"
           "(\"Charge at 1C until 4.2 V\", \"Hold at 4.2 V until C/20\", \"Rest for 10 minutes\",\n"
           "\"Charge with kr until 80 % SOC\", \"Run cycle.csv for 30 minutes or until 3.2 V\").\n"
           "sign: the current sign of drive-cycle CSV files: 'krbms' (charge positive) or 'pybamm'\n"
           "(discharge positive). Raises InputError quoting the word that failed.")
      .def_static(
          "from_file",
          [](const std::string& path, const std::string& sign) {
            return PyProtocol{krbms::load_protocol_file(path, krbms::parse_sign_convention(sign, "sign"))};
          },
          py::arg("path"), py::kw_only(), py::arg("sign") = "krbms",
          "A protocol file (`--protocol-file`): one step a line, '#' comments; drive-cycle paths relative to it.")
      .def_property_readonly("steps",
                             [](const PyProtocol& p) {
                               py::list l;
                               for (const auto& s : p.p.steps) l.append(step_dict(s));
                               return l;
                             },
                             "The parsed steps: text, kind, set, value (SI), method, drive_cycle, until "
                             "[{quantity, compare, value, text}].")
      .def("__len__", [](const PyProtocol& p) { return p.p.steps.size(); })
      .def("__str__", [](const PyProtocol& p) { return p.p.text(); })
      .def("__repr__", [](const PyProtocol& p) { return "krbms.Protocol(\"" + p.p.text() + "\")"; })
      .def(
          "run",
          [](const PyProtocol& self, const py::object& cell, const py::object& scenario, const py::object& seed,
             const py::object& base_seed, const py::object& trial, bool float32, bool trace, const std::string& sign,
             const py::kwargs& params) {
            return run(self, cell, scenario, seed, base_seed, trial, float32, trace, sign,
                       tuning_of(params, "Protocol.run()"));
          },
          py::arg("cell"), py::arg("scenario"), py::kw_only(), py::arg("seed") = py::none(), py::arg("base_seed") = 0,
          py::arg("trial") = 0, py::arg("float32") = false, py::arg("trace") = true, py::arg("sign") = "krbms",
          "run(cell, scenario, *, seed=None, base_seed=0, trial=0, float32=False, trace=True, sign='krbms',\n"
          "    **method_params) -> ProtocolResult\n\n"
          "Exactly `krbms simulate --protocol ...` with the same arguments: the scenario gives the start\n"
          "(soc0, ambient, SOH), dt, the sensors and 1 C; a controller step runs as simulate() does.\n"
          "sign: the current columns of the trace, 'krbms' (charge positive) or 'pybamm' (discharge positive).");
}

}  // namespace krbms_py
