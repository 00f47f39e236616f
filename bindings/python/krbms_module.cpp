// Python bindings of krbms (issue 9): the module `krbms`, one translation unit
// over the library. Guide: docs/python.md.
//
// - Values (Cell, Scenario, EcmModel, ChargeContext, Measurement) are
//   immutable copies of the C++ structs; replace(**fields) gives a validated copy.
// - simulate() runs the library's closed loop (krbms::simulate). A Python
//   controller runs inside that same loop through SimRequest::controller, so a
//   Python K-only sees exactly the readings the built-in K-only sees.
// - Library errors keep their messages (the text the CLI prints after
//   "krbms: "): InputError and UsageError become krbms.InputError /
//   krbms.UsageError (both ValueError); a failing Python controller becomes
//   krbms.ControllerError (RuntimeError), chained to the original exception.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "krbms/sim/error.hpp"
#include "krbms/study/grid.hpp"
#include "krbms/sim/methods.hpp"
#include "krbms/sim/scenario.hpp"
#include "krbms/sim/simulate.hpp"
#include "krbms/io/toml_io.hpp"
#include "krbms/sim/builtin_cells.hpp"
#include "krbms/sim/plant.hpp"
#include "krbms/base/rng.hpp"
#include "krbms/sim/sensors.hpp"
#include "krbms/sim/validate.hpp"
#include "krbms/sim/schema.hpp"

#ifndef KRBMS_VERSION
#define KRBMS_VERSION "0.0.0"
#endif

namespace py = pybind11;

namespace {

using krbms::CellParams;
using krbms::ChargeContext;
using krbms::EcmModel;
using krbms::InputError;
using krbms::Measurement;
using krbms::Scenario;
using krbms::UsageError;

// Exception types, created at import (krbms.Error and its subclasses).
PyObject* g_error = nullptr;
PyObject* g_input_error = nullptr;
PyObject* g_usage_error = nullptr;
PyObject* g_controller_error = nullptr;

[[noreturn]] void raise_controller_error(const std::string& msg) {
  PyErr_SetString(g_controller_error, msg.c_str());
  throw py::error_already_set();
}

std::string type_name(const py::handle& h) { return py::str(py::type::handle_of(h).attr("__name__")); }

std::string fmt_num(double v) { return krbms::format_value(v); }

/// A Python number as a double; TypeError naming `what` otherwise (bool and str are refused).
double to_number(const py::handle& v, const std::string& what) {
  if (PyBool_Check(v.ptr()) || PyUnicode_Check(v.ptr()) || PyBytes_Check(v.ptr()))
    throw py::type_error(what + " must be a number, got " + type_name(v));
  const double d = PyFloat_AsDouble(v.ptr());
  if (d == -1.0 && PyErr_Occurred()) {
    PyErr_Clear();
    throw py::type_error(what + " must be a number, got " + type_name(v));
  }
  return d;
}

std::string to_string(const py::handle& v, const std::string& what) {
  if (!PyUnicode_Check(v.ptr())) throw py::type_error(what + " must be a str, got " + type_name(v));
  return py::cast<std::string>(v);
}

std::vector<double> to_vector(const py::handle& v, const std::string& what) {
  // Lists, tuples, NumPy arrays: anything iterable of numbers but a string.
  if (PyUnicode_Check(v.ptr()) || !py::isinstance<py::iterable>(v))
    throw py::type_error(what + " must be a sequence of numbers, got " + type_name(v));
  std::vector<double> out;
  std::size_t k = 0;
  for (const py::handle el : py::reinterpret_borrow<py::iterable>(v))
    out.push_back(to_number(el, what + "[" + std::to_string(k++) + "]"));
  return out;
}

/// A non-negative integer below 2^64 (seeds, trials); UsageError otherwise.
std::uint64_t to_u64(const py::handle& v, const std::string& what) {
  if (PyBool_Check(v.ptr()) || !PyLong_Check(v.ptr()))
    throw py::type_error(what + " must be an int, got " + type_name(v));
  const unsigned long long x = PyLong_AsUnsignedLongLong(v.ptr());
  if (x == static_cast<unsigned long long>(-1) && PyErr_Occurred()) {
    PyErr_Clear();
    throw UsageError(what + " = " + std::string(py::str(v)) + ": must be an integer in [0, 2**64)");
  }
  return static_cast<std::uint64_t>(x);
}

py::array_t<double> to_array(const double* p, std::size_t n) {
  py::array_t<double> a(static_cast<py::ssize_t>(n));
  std::copy(p, p + n, a.mutable_data());
  return a;
}

// ---------------------------------------------------------------- cells

const std::vector<std::string>& cell_number_fields() {
  static const std::vector<std::string> f = {"q_fresh_ah", "r0_ohm", "r1_ohm", "c1_farad", "r2_ohm",
                                             "c2_farad", "mass_kg", "cp_j_per_kg_k", "ha_w_per_k",
                                             "ea_j_per_mol", "t_ref_k", "r0_growth_at_soh80",
                                             "rrc_growth_at_soh80", "soh_min", "soh_max"};
  return f;
}

double* cell_number(CellParams& c, const std::string& k) {
  if (k == "q_fresh_ah") return &c.q_fresh_ah;
  if (k == "r0_ohm") return &c.r0_ohm;
  if (k == "r1_ohm") return &c.r1_ohm;
  if (k == "c1_farad") return &c.c1_farad;
  if (k == "r2_ohm") return &c.r2_ohm;
  if (k == "c2_farad") return &c.c2_farad;
  if (k == "mass_kg") return &c.mass_kg;
  if (k == "cp_j_per_kg_k") return &c.cp_j_per_kg_k;
  if (k == "ha_w_per_k") return &c.ha_w_per_k;
  if (k == "ea_j_per_mol") return &c.ea_j_per_mol;
  if (k == "t_ref_k") return &c.t_ref_k;
  if (k == "r0_growth_at_soh80") return &c.r0_growth_at_soh80;
  if (k == "rrc_growth_at_soh80") return &c.rrc_growth_at_soh80;
  if (k == "soh_min") return &c.soh_min;
  if (k == "soh_max") return &c.soh_max;
  return nullptr;
}

std::string cell_fields_text() {
  std::string s = "name, source";
  for (const auto& f : cell_number_fields()) s += ", " + f;
  return s + ", ocv_soc, ocv_v_volt";
}

std::string where_cell(const CellParams& c) { return c.name.empty() ? "cell" : "cell " + c.name; }

CellParams apply_cell_fields(CellParams c, const py::kwargs& kw, const char* fn) {
  for (const auto& [k, v] : kw) {
    const std::string key = py::cast<std::string>(k);
    if (double* p = cell_number(c, key)) *p = to_number(v, std::string(fn) + ": " + key);
    else if (key == "name") c.name = to_string(v, std::string(fn) + ": name");
    else if (key == "source") c.source = to_string(v, std::string(fn) + ": source");
    else if (key == "ocv_soc") c.ocv.soc = to_vector(v, std::string(fn) + ": ocv_soc");
    else if (key == "ocv_v_volt") c.ocv.v_volt = to_vector(v, std::string(fn) + ": ocv_v_volt");
    else
      throw py::type_error(std::string(fn) + " got an unexpected keyword argument '" + key +
                           "' (fields: " + cell_fields_text() + ")");
  }
  krbms::validate(c, where_cell(c));
  return c;
}

py::dict cell_dict(const CellParams& c) {
  py::dict d;
  d["name"] = c.name;
  for (const auto& f : cell_number_fields()) d[f.c_str()] = *cell_number(const_cast<CellParams&>(c), f);
  d["ocv_soc"] = c.ocv.soc;
  d["ocv_v_volt"] = c.ocv.v_volt;
  d["source"] = c.source;
  return d;
}

CellParams to_cell(const py::handle& h) {
  if (py::isinstance<CellParams>(h)) return py::cast<CellParams>(h);
  if (PyUnicode_Check(h.ptr())) return krbms::builtin_cell(py::cast<std::string>(h));
  throw py::type_error("cell must be a krbms.Cell or the name of a built-in cell, got " + type_name(h));
}

// ------------------------------------------------------------ scenarios

// Scenario and method-parameter keywords come from the schema
// (include/krbms/sim/schema.hpp): the names of the TOML keys and CLI flags.

template <class T>
std::string schema_fields_text() {
  std::string s;
  for (const auto& f : krbms::schema::fields<T>()) s += (s.empty() ? "" : ", ") + f.name;
  return s;
}

/// Sets the field named `key` from a Python value (choices are kept in `choices`
/// and applied afterwards, when the object's id is known).
struct PySetter {
  const std::string& key;
  const py::handle& v;
  const std::string& fn;
  std::vector<std::pair<std::string, std::string>>& choices;
  bool found = false;
  bool is(const char* n) {
    if (found || key != n) return false;
    return found = true;
  }
  std::string what() const { return fn + ": " + key; }
  template <class M>
  void number(const char* n, M& m, const char*, krbms::schema::Range, const char*) {
    if (is(n)) m = static_cast<M>(to_number(v, what()));
  }
  template <class M>
  void integer(const char* n, M& m, const char*, krbms::schema::Range r, const char*) {
    if (!is(n)) return;
    if (PyBool_Check(v.ptr()) || !PyLong_Check(v.ptr())) throw py::type_error(what() + " must be an int, got " + type_name(v));
    // Checked before it is narrowed to the member's type.
    double d = PyLong_AsDouble(v.ptr());
    if (d == -1.0 && PyErr_Occurred()) {
      PyErr_Clear();
      d = krbms::schema::kInf;  // beyond a double: out of every range
    }
    if (!r.contains(d))
      throw InputError(what() + " = " + std::string(py::str(v)) + ": must be in " +
                       krbms::schema::range_text(r, krbms::format_value));
    if constexpr (std::is_same_v<M, std::uint64_t>) m = to_u64(v, what());
    else m = static_cast<M>(PyLong_AsLongLong(v.ptr()));
  }
  void flag(const char* n, bool& m, const char*) {
    if (!is(n)) return;
    if (!PyBool_Check(v.ptr())) throw py::type_error(what() + " must be a bool, got " + type_name(v));
    m = v.ptr() == Py_True;
  }
  template <class M, std::size_t N>
  void choice(const char* n, M&, const krbms::schema::Choice<M> (&)[N], const char*) {
    if (is(n)) choices.emplace_back(key, to_string(v, what()));
  }
  void text(const char* n, std::string& m, const char*) {
    if (is(n)) m = to_string(v, what());
  }
  void numbers(const char* n, std::vector<double>& m, const char*, const char*) {
    if (is(n)) m = to_vector(v, what());
  }
};

/// Applies a choice given by its text; InputError "<where>: <field> = \"x\": must be \"a\" or \"b\"".
struct PyChoiceSetter {
  const std::string& key;
  const std::string& value;
  const std::string& where;
  template <class... A>
  void number(A&&...) {}
  template <class... A>
  void integer(A&&...) {}
  template <class... A>
  void flag(A&&...) {}
  template <class... A>
  void text(A&&...) {}
  template <class... A>
  void numbers(A&&...) {}
  template <class M, std::size_t N>
  void choice(const char* n, M& m, const krbms::schema::Choice<M> (&c)[N], const char*) {
    if (key != n) return;
    std::string known;
    for (std::size_t k = 0; k < N; ++k) {
      if (value == c[k].text) {
        m = c[k].value;
        return;
      }
      known += std::string(k == 0 ? "" : k + 1 == N ? " or " : ", ") + "\"" + c[k].text + "\"";
    }
    throw InputError(where + ": " + key + " = \"" + value + "\": must be " + known);
  }
};

/// Every field as a dict, in schema order.
struct PyDictWriter {
  py::dict& d;
  template <class M>
  void number(const char* n, const M& m, const char*, krbms::schema::Range, const char*) { d[n] = static_cast<double>(m); }
  template <class M>
  void integer(const char* n, const M& m, const char*, krbms::schema::Range, const char*) { d[n] = m + 0; }
  void flag(const char* n, const bool& m, const char*) { d[n] = m; }
  template <class M, std::size_t N>
  void choice(const char* n, const M& m, const krbms::schema::Choice<M> (&c)[N], const char*) {
    for (const auto& x : c)
      if (x.value == m) d[n] = x.text;
  }
  void text(const char* n, const std::string& m, const char*) { d[n] = m; }
  void numbers(const char* n, const std::vector<double>& m, const char*, const char*) { d[n] = m; }
};

template <class T>
py::dict schema_dict(const T& x) {
  py::dict d;
  krbms::schema::describe(x, PyDictWriter{d});
  return d;
}

/// Sets one keyword on x; false when `key` is not a field of T.
template <class T>
bool set_field(T& x, const std::string& key, const py::handle& v, const std::string& fn,
               std::vector<std::pair<std::string, std::string>>& choices) {
  PySetter set{key, v, fn, choices};
  krbms::schema::describe(x, set);
  return set.found;
}

std::string belief_text(const Scenario& s) {
  return s.belief == krbms::BeliefReference::kFreshReference ? "fresh_reference" : "true_condition";
}

Scenario apply_scenario_fields(Scenario s, const py::kwargs& kw, const char* fn) {
  std::vector<std::pair<std::string, std::string>> choices;
  for (const auto& [k, v] : kw) {
    const std::string key = py::cast<std::string>(k);
    if (!set_field(s, key, v, fn, choices))
      throw py::type_error(std::string(fn) + " got an unexpected keyword argument '" + key +
                           "' (fields: " + schema_fields_text<Scenario>() + ")");
  }
  if (s.id.empty()) s.id = "custom";
  const std::string where = "scenario " + s.id;
  for (const auto& [key, value] : choices) krbms::schema::describe(s, PyChoiceSetter{key, value, where});
  krbms::validate(s, where);
  return s;
}

py::dict scenario_dict(const Scenario& s) { return schema_dict(s); }

Scenario to_scenario(const py::handle& h) {
  if (py::isinstance<Scenario>(h)) return py::cast<Scenario>(h);
  if (PyUnicode_Check(h.ptr())) return krbms::builtin_scenario(py::cast<std::string>(h));
  throw py::type_error("scenario must be a krbms.Scenario or the id of a built-in scenario, got " + type_name(h));
}

// ---------------------------------------------------- method parameters

/// Method parameters given as keywords (the schema names, as the CLI's flags
/// and the TOML keys), plus the names older versions had: ridge_lambda,
/// mpc_rate, cccv_gain, kr_raw_ik. None: the default.
struct Tuning {
  krbms::MethodParams<double> p;
  bool mpc_given = false;  ///< mpc_gain or mpc_rate_limit_a_per_s given: the grid does not tune the MPC
  const krbms::MethodParams<double>& params() const { return p; }
};

Tuning tuning_of(const py::kwargs& kw, const char* fn) {
  static const std::pair<const char*, const char*> kAliases[] = {
      {"ridge_lambda", "kr_lambda"}, {"mpc_rate", "mpc_rate_limit_a_per_s"}, {"cccv_gain", "cccv_gain_a_per_v"}};
  Tuning t;
  std::vector<std::pair<std::string, std::string>> choices;
  for (const auto& [k, v] : kw) {
    std::string key = py::cast<std::string>(k);
    if (v.is_none()) continue;
    if (key == "kr_raw_ik") {
      if (!PyBool_Check(v.ptr())) throw py::type_error(std::string(fn) + ": kr_raw_ik must be a bool, got " + type_name(v));
      if (v.ptr() == Py_True) t.p.kr.saturate_ik_first = false;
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

// ------------------------------------------------------------- records

py::dict record_dict(const krbms::RunRecord& r) {
  py::dict d;
  d["cell"] = r.cell;
  d["scenario"] = r.scenario;
  d["method"] = r.method;
  d["trial"] = r.trial;
  d["seed"] = r.seed;
  d["t80_s"] = r.t80_s;
  d["reached_80"] = r.reached_80;
  d["ov_mV"] = r.ov_mv;
  d["rmse_mV"] = r.rmse_mv;
  d["throughput_ah"] = r.throughput_ah;
  d["final_soc"] = r.final_soc;
  d["peak_temp_c"] = r.peak_temp_c;
  d["time_above_s"] = r.time_above_s;
  d["mean_abs_r_a"] = r.mean_abs_r_a;
  d["max_abs_r_a"] = r.max_abs_r_a;
  d["refits"] = r.refits;
  d["refit_failures"] = r.refit_failures;
  d["bad_inputs"] = r.bad_inputs;
  d["steps"] = r.steps;
  d["invalid_current_steps"] = r.invalid_current_steps;
  return d;
}

const std::vector<std::string>& trace_columns() {
  static const std::vector<std::string> c = {"time_s", "v_true_V", "v_meas_V", "current_A", "i_k_A",
                                             "r_A",    "ek_V",     "soc_true", "soc_obs",   "temp_C"};
  return c;
}

py::dict trace_dict(const std::vector<krbms::TraceRow>& tr) {
  using krbms::TraceRow;
  static constexpr double TraceRow::*kMembers[] = {&TraceRow::time_s,    &TraceRow::v_true_volt, &TraceRow::v_meas_volt,
                                                   &TraceRow::current_a, &TraceRow::i_k_a,       &TraceRow::r_a,
                                                   &TraceRow::ek_v,      &TraceRow::soc_true,    &TraceRow::soc_obs,
                                                   &TraceRow::temp_c};
  py::dict d;
  const auto& names = trace_columns();
  for (std::size_t c = 0; c < names.size(); ++c) {
    py::array_t<double> a(static_cast<py::ssize_t>(tr.size()));
    double* p = a.mutable_data();
    for (std::size_t k = 0; k < tr.size(); ++k) p[k] = tr[k].*kMembers[c];
    d[names[c].c_str()] = a;
  }
  return d;
}

/// The keys of a controller step's dict, interned once at import (a
/// controller's dict is built or read every step).
struct StepKeys {
  PyObject *current_a, *i_k_a, *r_a, *ek_v, *soc_obs, *flags;
};
StepKeys g_keys{};

void intern_step_keys() {
  g_keys = {PyUnicode_InternFromString("current_a"), PyUnicode_InternFromString("i_k_a"),
            PyUnicode_InternFromString("r_a"),       PyUnicode_InternFromString("ek_v"),
            PyUnicode_InternFromString("soc_obs"),   PyUnicode_InternFromString("flags")};
  if (!g_keys.current_a || !g_keys.i_k_a || !g_keys.r_a || !g_keys.ek_v || !g_keys.soc_obs || !g_keys.flags)
    throw py::error_already_set();
}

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

/// A simulate() result: metrics and (optionally) the trace.
struct PyResult {
  py::dict metrics;
  py::object trace;  ///< dict of column -> ndarray, or None
};

// ------------------------------------------------- the Python controller

/// Runs a Python callable inside krbms::simulate's loop. step() is noexcept
/// (the Controller interface): a Python exception or an unusable return value
/// is stored, the remaining steps apply 0 A without calling Python, and
/// rethrow_if_failed() raises it once simulate() has returned.
class PyController final : public krbms::Controller<double> {
 public:
  explicit PyController(py::object fn) : fn_(std::move(fn)) {
    if (py::hasattr(fn_, "reset")) reset_ = fn_.attr("reset");
    if (py::hasattr(fn_, "counters")) counters_fn_ = fn_.attr("counters");
  }

  void reset() noexcept override {
    n_ = 0;
    counters_ = {};
    if (!reset_ || failed()) return;
    try {
      reset_();
    } catch (py::error_already_set& e) {
      store(std::move(e), "reset()");
    } catch (const std::exception& e) {
      message_ = std::string("the controller's reset() failed: ") + e.what();
    }
  }

  krbms::StepResult<double> step(const Measurement<double>& m) noexcept override {
    krbms::StepResult<double> out;
    ++counters_.steps;
    const std::uint64_t n = n_++;
    if (failed()) return out;
    try {
      const py::object r = fn_(m);
      read_result(r, m, out);
    } catch (py::error_already_set& e) {
      store(std::move(e), at(n, m));
      out = {};
    } catch (const std::exception& e) {
      message_ = "the controller " + at(n, m) + " " + e.what();
      out = {};
    }
    return out;
  }

  krbms::ControllerCounters counters() const noexcept override {
    krbms::ControllerCounters c = counters_;
    if (!counters_fn_ || failed()) return c;
    try {
      const py::object r = counters_fn_();
      const py::dict d = py::cast<py::dict>(r);
      auto get = [&](const char* k, std::uint32_t& dst) {
        if (d.contains(k)) dst = static_cast<std::uint32_t>(to_u64(d[k], std::string("counters()['") + k + "']"));
      };
      get("refits", c.refits);
      get("refit_failures", c.refit_failures);
      get("bad_inputs", c.bad_inputs);
    } catch (py::error_already_set& e) {
      store(std::move(e), "counters()");
    } catch (const std::exception& e) {
      message_ = std::string("the controller's counters() failed: ") + e.what();
    }
    return c;
  }

  bool failed() const { return error_.has_value() || !message_.empty(); }

  void rethrow_if_failed() {
    if (error_) {
      // KeyboardInterrupt, SystemExit and other non-Exception errors pass unchanged.
      if (!error_->matches(PyExc_Exception)) throw *error_;
      const std::string msg = "the controller raised " + type_name(error_->value()) + " " + where_ + ": " +
                              std::string(py::str(error_->value()));
      py::raise_from(*error_, g_controller_error, msg.c_str());
      throw py::error_already_set();
    }
    if (!message_.empty()) raise_controller_error(message_);
  }

 private:
  static std::string at(std::uint64_t n, const Measurement<double>& m) {
    return "at step " + std::to_string(n) + " (t = " + fmt_num(m.time_s) + " s)";
  }

  void store(py::error_already_set&& e, const std::string& where) const {
    error_ = std::move(e);
    where_ = where == "reset()" || where == "counters()" ? "in " + where : where;
  }

  static double current_of(const py::handle& v, const char* key) {
    double d;
    try {
      d = to_number(v, "current");
    } catch (const py::type_error&) {
      throw std::runtime_error(std::string("returned ") + (key ? std::string("'") + key + "' = " : "") + "a " +
                               type_name(v) + ": expected a number (the current [A]) or a dict with 'current_a'");
    }
    if (!std::isfinite(d))
      throw std::runtime_error(std::string("returned ") + (key ? std::string("'") + key + "' = " : "current = ") +
                               fmt_num(d) + ": the current must be a finite number [A]");
    return d;
  }

  static void read_result(const py::object& r, const Measurement<double>& m, krbms::StepResult<double>& out) {
    if (PyDict_Check(r.ptr())) {
      PyObject* d = r.ptr();
      PyObject* cur = PyDict_GetItem(d, g_keys.current_a);  // borrowed; no error set
      if (!cur) throw std::runtime_error("returned a dict without 'current_a'");
      out.current_a = current_of(cur, "current_a");
      out.i_k_a = out.current_a;
      out.soc_obs = m.soc;
      Py_ssize_t known = 1 + (PyDict_GetItem(d, g_keys.flags) ? 1 : 0);
      const std::pair<PyObject*, double*> fields[] = {
          {g_keys.i_k_a, &out.i_k_a}, {g_keys.r_a, &out.r_a}, {g_keys.ek_v, &out.ek_v}, {g_keys.soc_obs, &out.soc_obs}};
      for (const auto& [key, dst] : fields)
        if (PyObject* v = PyDict_GetItem(d, key)) {
          *dst = to_number(v, "'" + std::string(py::str(key)) + "'");
          ++known;
        }
      if (PyDict_Size(d) != known) {
        for (const auto& item : py::reinterpret_borrow<py::dict>(r)) {
          const py::handle k = item.first;
          const bool ok = PyUnicode_Check(k.ptr()) &&
                          (PyObject_RichCompareBool(k.ptr(), g_keys.current_a, Py_EQ) == 1 ||
                           PyObject_RichCompareBool(k.ptr(), g_keys.flags, Py_EQ) == 1 ||
                           std::any_of(std::begin(fields), std::end(fields), [&](const auto& f) {
                             return PyObject_RichCompareBool(k.ptr(), f.first, Py_EQ) == 1;
                           }));
          if (!ok)
            throw std::runtime_error("returned a dict with unknown key " + std::string(py::repr(k)) +
                                     " (keys: current_a, i_k_a, r_a, ek_v, soc_obs, flags)");
        }
      }
      return;
    }
    out.current_a = current_of(r, nullptr);
    out.i_k_a = out.current_a;
    out.soc_obs = m.soc;
  }

  py::object fn_, reset_, counters_fn_;
  std::uint64_t n_ = 0;
  krbms::ControllerCounters counters_{};
  mutable std::optional<py::error_already_set> error_;
  mutable std::string where_, message_;
};

// ----------------------------------------------------------- simulate

std::uint64_t seed_or(const py::object& seed) { return seed.is_none() ? 0 : to_u64(seed, "seed"); }

PyResult py_simulate(const py::object& cell, const py::object& scenario, const py::object& method,
                     const py::object& controller, const py::object& seed, const py::object& base_seed,
                     const py::object& trial, bool float32, bool trace, const py::object& label,
                     const Tuning& tuning) {
  krbms::SimRequest req;
  req.cell = to_cell(cell);
  req.scenario = to_scenario(scenario);
  req.base_seed = to_u64(base_seed, "base_seed");
  req.trial = to_u64(trial, "trial");
  if (!seed.is_none()) req.noise_seed = seed_or(seed);
  req.scalar = float32 ? krbms::Scalar::kFloat : krbms::Scalar::kDouble;
  req.params = tuning.params();
  req.record_trace = trace;
  std::unique_ptr<PyController> pyc;
  if (!controller.is_none()) {
    if (!method.is_none())
      throw py::type_error("simulate() takes a built-in method or controller=, not both");
    if (!PyCallable_Check(controller.ptr()))
      throw py::type_error("controller must be callable (measurement -> current), got " + type_name(controller));
    if (float32) throw UsageError("float32 applies to the built-in controllers; a Python controller runs in double");
    req.method = label.is_none() ? "python" : to_string(label, "label");
    pyc = std::make_unique<PyController>(controller);
    req.controller = pyc.get();
  } else {
    if (method.is_none()) throw py::type_error("simulate() needs a method (a name from krbms.methods()) or controller=");
    if (!PyUnicode_Check(method.ptr())) {
      if (PyCallable_Check(method.ptr()))
        throw py::type_error("method must be the name of a built-in method; pass a Python controller as controller=");
      throw py::type_error("method must be a str (a name from krbms.methods()), got " + type_name(method));
    }
    if (!label.is_none()) throw py::type_error("label= names a Python controller's runs; the built-in methods have theirs");
    req.method = py::cast<std::string>(method);
  }
  krbms::SimResult res;
  if (pyc) {
    res = krbms::simulate(req);  // holds the GIL: the controller is Python
    pyc->rethrow_if_failed();
  } else {
    py::gil_scoped_release release;
    res = krbms::simulate(req);
  }
  PyResult out;
  out.metrics = record_dict(res.record);
  out.trace = trace ? py::object(trace_dict(res.trace)) : py::object(py::none());
  return out;
}

// --------------------------------------------------------- controllers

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
  krbms::validate(s, "scenario " + s.id);
  krbms::validate(c, where_cell(c));
  const EcmModel<double> model = krbms::believed_model(c, s);
  const ChargeContext<double> ctx = krbms::charge_context(c, s);
  auto out = std::make_unique<PyBuiltinController>();
  out->method = method;
  out->f32 = float32;
  if (float32)
    out->f = krbms::make_controller<float>(method, krbms::convert_model<float>(model),
                                           krbms::convert_context<float>(ctx), krbms::convert_params<float>(t.params()));
  else
    out->d = krbms::make_controller<double>(method, model, ctx, t.params());
  return out;
}

// -------------------------------------------------------------- plant

/// The twin, its charger clamp and its sensors, stepped from Python
/// (krbms.Plant): the same operations, in the same order, as simulate().
class PyPlant {
 public:
  PyPlant(const CellParams& cell, const Scenario& sc)
      : cell_(cell), sc_(validated(sc)), plant_(cell_, krbms::plant_conditions(sc_)),
        ctx_(krbms::charge_context(cell_, sc_)), noise_(krbms::sensor_noise(sc_)),
        a_th_(plant_.thermal_decay(sc_.dt_s)), rng_(0) {}

  Measurement<double> reset(const py::object& seed, const py::object& base_seed, const py::object& trial) {
    const std::uint64_t b = to_u64(base_seed, "base_seed"), k = to_u64(trial, "trial");
    seed_ = seed.is_none() ? krbms::trial_seed(b, cell_.name, sc_.id, k) : seed_or(seed);
    rng_ = krbms::Rng(seed_);
    x_ = plant_.initial_state(sc_.soc0);
    rx_ = plant_.resistances(x_.temp_k, x_.time_s);
    i_prev_ = 0.0;
    invalid_ = 0;
    steps_taken_ = 0;
    return read();
  }

  Measurement<double> step(double current) {
    if (!std::isfinite(current)) krbms::fail_field("Plant.step", "current", current, "must be a finite number [A]");
    double i = current;
    if (i < 0.0 || i > ctx_.i_max_amp) {
      ++invalid_;  // simulate()'s charger clamp, counted like invalid_current_steps
      i = std::clamp(i, 0.0, ctx_.i_max_amp);
    }
    plant_.step(x_, i, sc_.dt_s, rx_, a_th_);
    rx_ = plant_.resistances(x_.temp_k, x_.time_s);
    i_prev_ = i;
    ++steps_taken_;
    return read();
  }

  const CellParams& cell() const { return cell_; }
  const Scenario& scenario() const { return sc_; }
  const ChargeContext<double>& context() const { return ctx_; }
  const krbms::PlantState& state() const { return x_; }
  const Measurement<double>& measurement() const { return last_; }
  double v_true() const { return v_true_; }
  double current() const { return i_prev_; }
  std::uint64_t seed() const { return seed_; }
  std::uint32_t invalid() const { return invalid_; }
  std::uint64_t steps_taken() const { return steps_taken_; }
  std::uint32_t horizon_steps() const {
    return static_cast<std::uint32_t>(std::floor(sc_.horizon_s / sc_.dt_s + 1e-9));
  }
  double capacity_ah() const { return plant_.capacity_ah(); }
  krbms::Resistances resistances() const { return rx_; }

 private:
  static Scenario validated(const Scenario& s) {
    krbms::validate(s, "scenario " + s.id);
    return s;
  }
  Measurement<double> read() {
    v_true_ = plant_.terminal_voltage(x_, i_prev_, rx_);
    const krbms::TrueReading truth{x_.time_s, v_true_, i_prev_, x_.temp_k - krbms::phys::kCelsiusToKelvin, x_.soc};
    last_ = krbms::measure(truth, noise_, rng_);
    return last_;
  }

  CellParams cell_;
  Scenario sc_;
  krbms::TheveninPlant plant_;
  ChargeContext<double> ctx_;
  krbms::SensorNoise noise_;
  double a_th_;
  krbms::Rng rng_;
  krbms::PlantState x_{};
  krbms::Resistances rx_{};
  double i_prev_ = 0.0, v_true_ = 0.0;
  Measurement<double> last_{};
  std::uint64_t seed_ = 0, steps_taken_ = 0;
  std::uint32_t invalid_ = 0;
};

// --------------------------------------------------------------- grid

/// A grid run: records, paired tests, summaries and the MPC tuning.
struct PyGridResult {
  py::object runs, tests, summary;
  py::dict mpc_tuning;
};

py::object table(std::vector<py::dict>& rows, const std::vector<std::string>& cols, const py::object& dataframe) {
  py::list l;
  for (auto& r : rows) l.append(r);
  bool want = false;
  py::object pd;
  if (dataframe.is_none()) {
    try {
      pd = py::module_::import("pandas");
      want = true;
    } catch (py::error_already_set& e) {
      if (!e.matches(PyExc_ImportError)) throw;
    }
  } else if (py::cast<bool>(dataframe)) {
    pd = py::module_::import("pandas");  // ImportError when asked for and missing
    want = true;
  }
  if (!want) return std::move(l);
  return pd.attr("DataFrame")(l, py::arg("columns") = cols);
}

PyGridResult py_grid(const py::object& cells, const py::object& scenarios, const py::object& methods,
                     const py::object& trials, const py::object& base_seed, unsigned threads,
                     const py::object& compare, bool tune_mpc, const py::object& heldout_trials,
                     const py::object& dataframe, const py::object& progress, const Tuning& tuning) {
  krbms::GridConfig cfg;
  auto seq = [](const py::object& o, const char* what) {
    if (PyUnicode_Check(o.ptr()) || !py::isinstance<py::iterable>(o))
      throw py::type_error(std::string(what) + " must be a list, got " + type_name(o));
    return py::reinterpret_borrow<py::iterable>(o);
  };
  if (cells.is_none()) for (const auto& n : krbms::builtin_cell_names()) cfg.cells.push_back(krbms::builtin_cell(n));
  else for (const py::handle h : seq(cells, "cells")) cfg.cells.push_back(to_cell(h));
  if (scenarios.is_none()) cfg.scenarios = krbms::builtin_scenarios();
  else for (const py::handle h : seq(scenarios, "scenarios")) cfg.scenarios.push_back(to_scenario(h));
  if (methods.is_none()) cfg.methods = krbms::main_grid_methods();
  else for (const py::handle h : seq(methods, "methods")) cfg.methods.push_back(to_string(h, "methods[]"));
  cfg.trials = to_u64(trials, "trials");
  if (cfg.trials < 1) throw UsageError("grid: trials must be >= 1");
  cfg.base_seed = to_u64(base_seed, "base_seed");
  cfg.threads = threads;
  cfg.params = tuning.params();
  for (const py::handle h : seq(compare, "compare")) {
    if (PyUnicode_Check(h.ptr())) {
      const std::string c = py::cast<std::string>(h);
      const auto colon = c.find(':');
      if (colon == std::string::npos) throw UsageError("compare '" + c + "': expected A:B");
      cfg.compare.emplace_back(c.substr(0, colon), c.substr(colon + 1));
    } else {
      const auto p = py::cast<std::vector<std::string>>(h);
      if (p.size() != 2) throw UsageError("compare: each pair must be (A, B) or 'A:B'");
      cfg.compare.emplace_back(p[0], p[1]);
    }
  }
  const std::uint64_t heldout = to_u64(heldout_trials, "heldout_trials");
  if (heldout < 1) throw UsageError("grid: heldout_trials must be >= 1");
  if (!progress.is_none() && !PyCallable_Check(progress.ptr()))
    throw py::type_error("progress must be callable (done, total), got " + type_name(progress));
  krbms::validate(cfg);

  // The library calls progress from this (the calling) thread while its
  // workers run: there the GIL is taken back to see Ctrl-C and to call the
  // user's progress; an error stops the grid and is raised afterwards.
  std::atomic<bool> cancel{false};
  std::optional<py::error_already_set> error;
  auto make_progress = [&](const char* stage) -> krbms::Progress {
    return [&, stage](std::size_t done, std::size_t total) {
      py::gil_scoped_acquire gil;
      if (error) return;
      try {
        if (PyErr_CheckSignals() != 0) throw py::error_already_set();
        if (!progress.is_none()) progress(done, total, stage);
      } catch (py::error_already_set& e) {
        error = std::move(e);
        cancel.store(true);
      }
    };
  };

  krbms::MpcTuning tu;
  std::vector<krbms::RunRecord> runs;
  const bool has_mpc = std::find(cfg.methods.begin(), cfg.methods.end(), "mpc") != cfg.methods.end();
  try {
    py::gil_scoped_release release;
    if (has_mpc && tune_mpc && !tuning.mpc_given) {
      tu = krbms::tune_mpc(cfg.cells, cfg.base_seed, heldout, cfg.threads, make_progress("mpc_tuning"));
      cfg.params.mpc.gain = tu.gain;
      cfg.params.mpc.rate_limit_a_per_s = tu.rate_limit_a_per_s;
    } else {
      tu.gain = cfg.params.mpc.gain;
      tu.rate_limit_a_per_s = cfg.params.mpc.rate_limit_a_per_s;
    }
    if (!cancel.load()) runs = krbms::run_grid(cfg, make_progress("grid"), &cancel);
  } catch (const InputError&) {
    if (!error) throw;
  }
  if (error) throw *error;

  std::vector<py::dict> run_rows, test_rows, summary_rows;
  for (const auto& r : runs) run_rows.push_back(record_dict(r));
  for (const auto& t : krbms::paired_tests(runs, cfg)) {
    py::dict d;
    d["cell"] = t.cell;
    d["scenario"] = t.scenario;
    d["method_a"] = t.method_a;
    d["method_b"] = t.method_b;
    d["metric"] = t.metric;
    d["n"] = t.t.n;
    d["mean_a"] = t.t.mean_a;
    d["mean_b"] = t.t.mean_b;
    d["mean_diff"] = t.t.mean_diff;
    d["sd_diff"] = t.t.sd_diff;
    d["t"] = t.t.t;
    d["p"] = t.t.p;
    d["cohen_d"] = t.t.cohen_d;
    d["rel_change_pct"] = t.t.rel_change_pct;
    test_rows.push_back(d);
  }
  for (const auto& s : krbms::summarize_runs(runs, cfg)) {
    py::dict d;
    d["cell"] = s.cell;
    d["scenario"] = s.scenario;
    d["method"] = s.method;
    d["metric"] = s.metric;
    d["n"] = s.s.n;
    d["mean"] = s.s.mean;
    d["std"] = s.s.std;
    d["ci95_lo"] = s.s.ci95_lo;
    d["ci95_hi"] = s.s.ci95_hi;
    d["min"] = s.s.min;
    d["max"] = s.s.max;
    summary_rows.push_back(d);
  }
  std::vector<std::string> run_cols = {"cell", "scenario", "method", "trial", "seed"};
  for (const auto& m : krbms::metric_names()) run_cols.push_back(m);
  PyGridResult out;
  out.runs = table(run_rows, run_cols, dataframe);
  out.tests = table(test_rows,
                    {"cell", "scenario", "method_a", "method_b", "metric", "n", "mean_a", "mean_b", "mean_diff",
                     "sd_diff", "t", "p", "cohen_d", "rel_change_pct"},
                    dataframe);
  out.summary = table(summary_rows, {"cell", "scenario", "method", "metric", "n", "mean", "std", "ci95_lo", "ci95_hi",
                                     "min", "max"},
                      dataframe);
  out.mpc_tuning["tuned"] = tu.tuned;
  out.mpc_tuning["gain"] = tu.gain;
  out.mpc_tuning["rate_limit_a_per_s"] = tu.rate_limit_a_per_s;
  out.mpc_tuning["feasible"] = tu.feasible;
  out.mpc_tuning["s1_ov_mV"] = tu.s1_ov_mv;
  out.mpc_tuning["s1_t80_s"] = tu.s1_t80_s;
  out.mpc_tuning["cccv_t80_s"] = tu.cccv_t80_s;
  out.mpc_tuning["heldout_base_seed"] = tu.heldout_base_seed;
  out.mpc_tuning["heldout_trials"] = tu.heldout_trials;
  return out;
}

std::string repr_measurement(const Measurement<double>& m) {
  return "krbms.Measurement(time_s=" + fmt_num(m.time_s) + ", v_volt=" + fmt_num(m.v_volt) +
         ", i_amp=" + fmt_num(m.i_amp) + ", temp_c=" + fmt_num(m.temp_c) + ", soc=" + fmt_num(m.soc) + ")";
}

}  // namespace

PYBIND11_MODULE(krbms, m) {
  m.doc() =
      "krbms: lithium-ion charging control under model mismatch (K-R, Pasupuleti 2026).\n\n"
      "The 2-RC Thevenin digital twin, its sensors and controllers (CC-CV, MPC, K-only,\n"
      "K-R and variants, K-OF, oracle), one closed-loop charge (simulate), the Monte-Carlo\n"
      "grid (grid), Python controllers in the same loop, and a steppable Plant.\n"
      "Guide: docs/python.md. Same seed -> bit-identical results.";
  m.attr("__version__") = KRBMS_VERSION;
  intern_step_keys();

  // Exceptions: krbms.Error; InputError/UsageError are also ValueError,
  // ControllerError is also RuntimeError.
  g_error = PyErr_NewExceptionWithDoc("krbms.Error", "Base class of every error krbms raises.", nullptr, nullptr);
  {
    py::tuple b1 = py::make_tuple(py::handle(g_error), py::handle(PyExc_ValueError));
    g_input_error = PyErr_NewExceptionWithDoc(
        "krbms.InputError",
        "A parameter, file or value that is not acceptable; the message names the field (and file) and the value. "
        "The CLI exits with 3 on these.",
        b1.ptr(), nullptr);
    g_usage_error = PyErr_NewExceptionWithDoc(
        "krbms.UsageError", "An unknown name (cell, scenario, method) or a bad combination of arguments. The CLI "
        "exits with 2 on these.", b1.ptr(), nullptr);
    py::tuple b2 = py::make_tuple(py::handle(g_error), py::handle(PyExc_RuntimeError));
    g_controller_error = PyErr_NewExceptionWithDoc(
        "krbms.ControllerError",
        "A Python controller raised, or returned something other than a finite current; the original exception "
        "is chained as __cause__.",
        b2.ptr(), nullptr);
  }
  if (!g_error || !g_input_error || !g_usage_error || !g_controller_error) throw py::error_already_set();
  m.attr("Error") = py::handle(g_error);
  m.attr("InputError") = py::handle(g_input_error);
  m.attr("UsageError") = py::handle(g_usage_error);
  m.attr("ControllerError") = py::handle(g_controller_error);
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const InputError& e) {
      PyErr_SetString(g_input_error, e.what());
    } catch (const UsageError& e) {
      PyErr_SetString(g_usage_error, e.what());
    }
  });

  // ---- listings
  m.def("cells", [] { return krbms::builtin_cell_names(); },
        "Names of the built-in cells in the paper's order: ['RW9', 'RW3', 'RW20', 'RW13'].");
  m.def("scenarios", [] {
    std::vector<std::string> v;
    for (const auto& s : krbms::builtin_scenarios()) v.push_back(s.id);
    return v;
  }, "Ids of the built-in scenarios: ['S1', 'S3', 'S5'].");
  m.def("methods", [] {
    std::vector<std::string> v;
    for (const auto& i : krbms::methods()) v.push_back(i.name);
    return v;
  }, "Names of the built-in methods (controllers) in table order, as `krbms list` prints them.");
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

  // ---- Cell
  py::class_<CellParams>(m, "Cell", "A cell of the digital twin (immutable). Units are in the field names.")
      .def(py::init([](const py::object& base, const py::kwargs& kw) {
             CellParams c;
             if (!base.is_none()) c = krbms::builtin_cell(to_string(base, "Cell(): base"));
             return apply_cell_fields(c, kw, "Cell()");
           }),
           py::arg("base") = py::none(),
           "Cell(base=None, **fields)\n\n"
           "A built-in cell (Cell('RW9')), optionally with fields replaced (Cell('RW9', r0_ohm=0.08)), or a\n"
           "cell from fields alone (every required field then needed). Validated: InputError names the field.\n"
           "Fields: name, source, q_fresh_ah, r0_ohm, r1_ohm, c1_farad, r2_ohm, c2_farad, mass_kg,\n"
           "cp_j_per_kg_k, ha_w_per_k, ea_j_per_mol, t_ref_k, r0_growth_at_soh80, rrc_growth_at_soh80,\n"
           "soh_min, soh_max, ocv_soc, ocv_v_volt.")
      .def_static("from_toml", &krbms::load_cell_toml, py::arg("path"),
                  "A cell from a TOML file (the format of `krbms cell RW9`); errors name the file, line and key.")
      .def_static("from_toml_string", &krbms::parse_cell_toml, py::arg("text"), py::arg("file") = "<string>",
                  "A cell from TOML text; `file` names it in error messages.")
      .def("to_toml", &krbms::cell_to_toml, "The cell as TOML that from_toml reads back exactly.")
      .def("to_dict", &cell_dict, "Every field as a dict (OCV table as lists).")
      .def("replace", [](const CellParams& c, const py::kwargs& kw) { return apply_cell_fields(c, kw, "Cell.replace()"); },
           "A validated copy with the given fields replaced.")
      .def_property_readonly("name", [](const CellParams& c) { return c.name; })
      .def_property_readonly("source", [](const CellParams& c) { return c.source; })
      .def_property_readonly("q_fresh_ah", [](const CellParams& c) { return c.q_fresh_ah; }, "fresh capacity [Ah]")
      .def_property_readonly("r0_ohm", [](const CellParams& c) { return c.r0_ohm; }, "R_int at t_ref, fresh [Ohm]")
      .def_property_readonly("r1_ohm", [](const CellParams& c) { return c.r1_ohm; })
      .def_property_readonly("c1_farad", [](const CellParams& c) { return c.c1_farad; })
      .def_property_readonly("r2_ohm", [](const CellParams& c) { return c.r2_ohm; })
      .def_property_readonly("c2_farad", [](const CellParams& c) { return c.c2_farad; })
      .def_property_readonly("mass_kg", [](const CellParams& c) { return c.mass_kg; })
      .def_property_readonly("cp_j_per_kg_k", [](const CellParams& c) { return c.cp_j_per_kg_k; })
      .def_property_readonly("ha_w_per_k", [](const CellParams& c) { return c.ha_w_per_k; })
      .def_property_readonly("ea_j_per_mol", [](const CellParams& c) { return c.ea_j_per_mol; })
      .def_property_readonly("t_ref_k", [](const CellParams& c) { return c.t_ref_k; })
      .def_property_readonly("r0_growth_at_soh80", [](const CellParams& c) { return c.r0_growth_at_soh80; })
      .def_property_readonly("rrc_growth_at_soh80", [](const CellParams& c) { return c.rrc_growth_at_soh80; })
      .def_property_readonly("soh_min", [](const CellParams& c) { return c.soh_min; })
      .def_property_readonly("soh_max", [](const CellParams& c) { return c.soh_max; })
      .def_property_readonly("ocv_soc", [](const CellParams& c) { return to_array(c.ocv.soc.data(), c.ocv.soc.size()); },
                             "OCV table SOC grid (a copy)")
      .def_property_readonly("ocv_v_volt",
                             [](const CellParams& c) { return to_array(c.ocv.v_volt.data(), c.ocv.v_volt.size()); },
                             "OCV table voltages [V] (a copy)")
      .def("ocv", [](const CellParams& c, double soc) { return krbms::ocv_at(c.ocv, soc); }, py::arg("soc"),
           "The plant's OCV(SOC) [V]: linear interpolation, end segments extrapolated.")
      .def(py::pickle([](const CellParams& c) { return cell_dict(c); },
                      [](const py::dict& d) { return apply_cell_fields(CellParams{}, py::kwargs(d), "Cell()"); }))
      .def("__eq__", [](const CellParams& a, const py::object& b) {
        return py::isinstance<CellParams>(b) && cell_dict(a).equal(cell_dict(py::cast<CellParams>(b)));
      })
      .def("__repr__", [](const CellParams& c) {
        return "krbms.Cell('" + c.name + "': Q " + fmt_num(c.q_fresh_ah) + " Ah, R0 " + fmt_num(c.r0_ohm) +
               " Ohm, " + std::to_string(c.ocv.soc.size()) + " OCV points)";
      });

  // ---- the schema
  m.def(
      "schema",
      [](const std::string& what) {
        const std::vector<krbms::schema::FieldInfo>* fs = nullptr;
        if (what == "scenario") fs = &krbms::schema::fields<Scenario>();
        else if (what == "method") fs = &krbms::schema::fields<krbms::MethodParams<double>>();
        else throw UsageError("schema: unknown struct '" + what + "' (scenario, method)");
        static const char* kinds[] = {"number", "integer", "flag", "choice", "text", "numbers"};
        py::list out;
        for (const auto& f : *fs) {
          py::dict d;
          d["name"] = f.name;
          d["kind"] = kinds[static_cast<int>(f.kind)];
          d["unit"] = f.unit;
          d["doc"] = f.doc;
          if (f.kind == krbms::schema::Kind::kNumber || f.kind == krbms::schema::Kind::kInteger) {
            d["lo"] = f.range.lo;
            d["hi"] = f.range.hi;
            d["lo_open"] = f.range.lo_open;
            d["hi_open"] = f.range.hi_open;
          }
          if (f.kind == krbms::schema::Kind::kChoice) d["choices"] = f.choices;
          out.append(d);
        }
        return out;
      },
      py::arg("what"),
      "schema(what) -> list of dicts: the fields of 'scenario' or 'method' (parameters) with name, kind,\n"
      "unit, doc and, for numbers, lo, hi, lo_open, hi_open. The names are the keywords, TOML keys and,\n"
      "with '_' written '-', the CLI flags.");
  m.def(
      "method_params", [](const py::kwargs& kw) { return schema_dict(tuning_of(kw, "method_params()").params()); },
      "method_params(**method_params) -> dict: every method parameter, the defaults with the given ones\n"
      "applied (what simulate() would use; the MPC tuning of grid() aside).");

  // ---- Scenario
  py::class_<Scenario>(m, "Scenario", "A charging scenario (immutable).")
      .def(py::init([](const py::object& base, const py::kwargs& kw) {
             Scenario s;
             if (!base.is_none()) s = krbms::builtin_scenario(to_string(base, "Scenario(): base"));
             return apply_scenario_fields(s, kw, "Scenario()");
           }),
           py::arg("base") = py::none(),
           "Scenario(base=None, **fields)\n\n"
           "A built-in scenario (Scenario('S5')), with fields replaced (Scenario('S5', soh=0.7), like the\n"
           "CLI's --soh; the id stays 'S5' so the trial seeds are the CLI's), or from fields alone (id\n"
           "'custom' unless given). Fields (the scenario TOML keys): id, name, t_amb_c, soh, mismatch, c_rate,\n"
           "soc0, horizon_s, dt_s, noise_scale, r0_drift_frac, belief ('fresh_reference' | 'true_condition'),\n"
           "c_rate_base ('fresh' | 'aged'). Validated: InputError 'scenario <id>: <field> = <value>: <problem>'.")
      .def_static("from_toml", &krbms::load_scenario_toml, py::arg("path"),
                  "A scenario from a TOML file (optional base = \"S5\"); errors name the file, line and key.")
      .def_static("from_toml_string", &krbms::parse_scenario_toml, py::arg("text"), py::arg("file") = "<string>",
                  "A scenario from TOML text; `file` names it in error messages.")
      .def("to_dict", &scenario_dict, "Every field as a dict.")
      .def("to_toml", &krbms::scenario_to_toml, "Every field as a scenario TOML file (Scenario.from_toml_string reads it back).")
      .def("replace", [](const Scenario& s, const py::kwargs& kw) { return apply_scenario_fields(s, kw, "Scenario.replace()"); },
           "A validated copy with the given fields replaced.")
      .def_property_readonly("id", [](const Scenario& s) { return s.id; })
      .def_property_readonly("name", [](const Scenario& s) { return s.name; })
      .def_property_readonly("t_amb_c", [](const Scenario& s) { return s.t_amb_c; }, "ambient [degC]")
      .def_property_readonly("soh", [](const Scenario& s) { return s.soh; }, "true state of health")
      .def_property_readonly("mismatch", [](const Scenario& s) { return s.mismatch; },
                             "believed resistances = (1 - mismatch) x true reference")
      .def_property_readonly("c_rate", [](const Scenario& s) { return s.c_rate; }, "CC target = I_max [C]")
      .def_property_readonly("soc0", [](const Scenario& s) { return s.soc0; })
      .def_property_readonly("horizon_s", [](const Scenario& s) { return s.horizon_s; }, "simulated window [s]")
      .def_property_readonly("dt_s", [](const Scenario& s) { return s.dt_s; }, "control period [s]")
      .def_property_readonly("noise_scale", [](const Scenario& s) { return s.noise_scale; })
      .def_property_readonly("r0_drift_frac", [](const Scenario& s) { return s.r0_drift_frac; })
      .def_property_readonly("belief", &belief_text)
      .def_property_readonly("c_rate_base", [](const Scenario& s) { return s.c_rate_on_fresh_capacity ? "fresh" : "aged"; })
      .def(py::pickle([](const Scenario& sc) { return scenario_dict(sc); },
                      [](const py::dict& d) { return apply_scenario_fields(Scenario{}, py::kwargs(d), "Scenario()"); }))
      .def("__eq__", [](const Scenario& a, const py::object& b) {
        return py::isinstance<Scenario>(b) && scenario_dict(a).equal(scenario_dict(py::cast<Scenario>(b)));
      })
      .def("__repr__", [](const Scenario& s) {
        return "krbms.Scenario('" + s.id + "', t_amb_c=" + fmt_num(s.t_amb_c) + ", soh=" + fmt_num(s.soh) +
               ", mismatch=" + fmt_num(s.mismatch) + ", c_rate=" + fmt_num(s.c_rate) + ", soc0=" + fmt_num(s.soc0) +
               ", horizon_s=" + fmt_num(s.horizon_s) + ", noise_scale=" + fmt_num(s.noise_scale) +
               ", r0_drift_frac=" + fmt_num(s.r0_drift_frac) + ")";
      });

  // ---- believed model and charge context
  py::class_<EcmModel<double>>(m, "EcmModel", "The controller's (mismatched) 2-RC model of the cell (immutable).")
      .def_property_readonly("r0_ohm", [](const EcmModel<double>& e) { return e.r0_ohm; }, "believed R_int [Ohm]")
      .def_property_readonly("r1_ohm", [](const EcmModel<double>& e) { return e.r1_ohm; })
      .def_property_readonly("c1_farad", [](const EcmModel<double>& e) { return e.c1_farad; })
      .def_property_readonly("r2_ohm", [](const EcmModel<double>& e) { return e.r2_ohm; })
      .def_property_readonly("c2_farad", [](const EcmModel<double>& e) { return e.c2_farad; })
      .def_property_readonly("q_ah", [](const EcmModel<double>& e) { return e.q_ah; }, "believed capacity [Ah]")
      .def_property_readonly("ocv_soc", [](const EcmModel<double>& e) { return to_array(e.ocv.x, static_cast<std::size_t>(e.ocv.n)); })
      .def_property_readonly("ocv_v_volt", [](const EcmModel<double>& e) { return to_array(e.ocv.y, static_cast<std::size_t>(e.ocv.n)); })
      .def("ocv", [](const EcmModel<double>& e, double soc) { return e.ocv(soc); }, py::arg("soc"),
           "The controllers' OCV(SOC) [V]: linear interpolation y[lo] + t (y[hi] - y[lo]),\n"
           "t = (soc - x[lo]) / (x[hi] - x[lo]), held constant outside the table (NaN -> first point).")
      .def("__repr__", [](const EcmModel<double>& e) {
        return "krbms.EcmModel(r0_ohm=" + fmt_num(e.r0_ohm) + ", r1_ohm=" + fmt_num(e.r1_ohm) + ", c1_farad=" +
               fmt_num(e.c1_farad) + ", r2_ohm=" + fmt_num(e.r2_ohm) + ", c2_farad=" + fmt_num(e.c2_farad) +
               ", q_ah=" + fmt_num(e.q_ah) + ", " + std::to_string(e.ocv.n) + " OCV points)";
      });
  py::class_<ChargeContext<double>>(m, "ChargeContext", "Fixed facts of one charge every controller is given (immutable).")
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
  m.def("charge_context", [](const py::object& cell, const py::object& scenario) {
    return krbms::charge_context(to_cell(cell), to_scenario(scenario));
  }, py::arg("cell"), py::arg("scenario"), "V_target, I_max, dt and the SOH estimate of this charge.");

  // ---- Measurement
  py::class_<Measurement<double>>(m, "Measurement",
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

  // ---- simulate
  py::class_<PyResult>(m, "SimResult", "One charge: metrics (dict) and trace (dict of NumPy arrays, or None).")
      .def_readonly("metrics", &PyResult::metrics,
                    "The run record, the keys and values of `krbms simulate --json`: cell, scenario, method, trial,\n"
                    "seed, t80_s, reached_80, ov_mV, rmse_mV, throughput_ah, final_soc, peak_temp_c, time_above_s,\n"
                    "mean_abs_r_a, max_abs_r_a, refits, refit_failures, bad_inputs, steps, invalid_current_steps.")
      .def_readonly("trace", &PyResult::trace,
                    "One float64 array per column of `--trace out.csv`, one value per step: time_s, v_true_V,\n"
                    "v_meas_V, current_A, i_k_A, r_A, ek_V, soc_true, soc_obs, temp_C. None when trace=False.")
      .def("__repr__", [](const PyResult& r) {
        const auto& d = r.metrics;
        return "krbms.SimResult(" + std::string(py::str(d["cell"])) + " " + std::string(py::str(d["scenario"])) + " " +
               std::string(py::str(d["method"])) + ", seed " + std::string(py::str(d["seed"])) + ": t80 " +
               fmt_num(py::cast<double>(d["t80_s"])) + " s, OV " + fmt_num(py::cast<double>(d["ov_mV"])) + " mV)";
      });
  m.def(
      "simulate",
      [](const py::object& cell, const py::object& scenario, const py::object& method, const py::object& controller,
         const py::object& seed, const py::object& base_seed, const py::object& trial, bool float32, bool trace,
         const py::object& label, const py::kwargs& params) {
        return py_simulate(cell, scenario, method, controller, seed, base_seed, trial, float32, trace, label,
                           tuning_of(params, "simulate()"));
      },
      py::arg("cell"), py::arg("scenario"), py::arg("method") = py::none(), py::kw_only(),
      py::arg("controller") = py::none(), py::arg("seed") = py::none(), py::arg("base_seed") = 0,
      py::arg("trial") = 0, py::arg("float32") = false, py::arg("trace") = true, py::arg("label") = py::none(),
      "simulate(cell, scenario, method=None, *, controller=None, seed=None, base_seed=0, trial=0,\n"
      "         float32=False, trace=True, label=None, **method_params) -> SimResult\n\n"
      "One closed-loop charge, exactly `krbms simulate` with the same arguments.\n"
      "cell: a Cell or a built-in name; scenario: a Scenario or a built-in id; method: a built-in method.\n"
      "controller: instead of method, a Python callable measurement -> current [A] (or a dict with\n"
      "  'current_a' and optionally 'i_k_a', 'r_a', 'ek_v', 'soc_obs'), run in the same loop; its reset()\n"
      "  and counters() are called when it has them. Its runs are labelled `label` (default 'python').\n"
      "seed: the sensor-noise seed itself (--seed); None: trial_seed(base_seed, cell, scenario, trial).\n"
      "float32: single-precision built-in controller (--float). method_params: any name of\n"
      "krbms.schema('method') (kr_lambda=1.0, mpc_gain=0.5, ...; the CLI's --kr-lambda, ...); the older\n"
      "ridge_lambda, mpc_rate, cccv_gain, kr_raw_ik are accepted too. Raises InputError / UsageError with the\n"
      "CLI's messages, ControllerError when a Python controller raises or returns a non-finite current.");

  // ---- Controller
  py::class_<PyBuiltinController>(m, "Controller",
                                  "A built-in controller to step from Python (its own loop or a Plant).\n"
                                  "Calling it is step(): usable as simulate(..., controller=krbms.Controller(...)).")
      .def(py::init([](const std::string& method, const py::object& cell, const py::object& scenario, bool float32,
                       const py::kwargs& params) {
             return make_builtin(method, cell, scenario, float32, tuning_of(params, "Controller()"));
           }),
           py::arg("method"), py::arg("cell"), py::arg("scenario"), py::kw_only(), py::arg("float32") = false,
           "Controller(method, cell, scenario, *, float32=False, **method_params)\n\n"
           "The built-in `method` configured for this cell and scenario, as simulate() configures it\n"
           "(believed_model, charge_context). The oracle needs the plant and is refused (UsageError).")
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

  // ---- Plant
  py::class_<PyPlant>(m, "Plant",
                      "The digital twin with its charger clamp and sensors, stepped from Python. The same\n"
                      "operations in the same order as simulate(): a loop\n"
                      "    m = plant.reset(seed)\n"
                      "    for _ in range(plant.horizon_steps): m = plant.step(controller(m))\n"
                      "feeds a controller exactly the readings simulate() would.")
      .def(py::init([](const py::object& cell, const py::object& scenario, const py::object& seed,
                       const py::object& base_seed, const py::object& trial) {
             auto p = std::make_unique<PyPlant>(to_cell(cell), to_scenario(scenario));
             p->reset(seed, base_seed, trial);
             return p;
           }),
           py::arg("cell"), py::arg("scenario"), py::kw_only(), py::arg("seed") = py::none(),
           py::arg("base_seed") = 0, py::arg("trial") = 0,
           "Plant(cell, scenario, *, seed=None, base_seed=0, trial=0): built and reset (see reset()).")
      .def("reset", &PyPlant::reset, py::arg("seed") = py::none(), py::kw_only(), py::arg("base_seed") = 0,
           py::arg("trial") = 0,
           "reset(seed=None, *, base_seed=0, trial=0) -> Measurement\n\n"
           "Back to t = 0 (SOC soc0, at rest, ambient temperature, no current) with the sensor noise of `seed`\n"
           "(None: trial_seed(base_seed, cell, scenario, trial), as simulate()); returns the t = 0 reading.")
      .def("step", &PyPlant::step, py::arg("current"),
           "step(current) -> Measurement\n\n"
           "Applies `current` [A] over [t, t + dt] (zero-order hold) and returns the reading at t + dt.\n"
           "Non-finite: InputError. Outside [0, I_max]: clamped like simulate()'s charger and counted in\n"
           "invalid_current_steps.")
      .def_property_readonly("measurement", &PyPlant::measurement, "The latest reading.")
      .def_property_readonly("time_s", [](const PyPlant& p) { return p.state().time_s; }, "true time [s]")
      .def_property_readonly("soc", [](const PyPlant& p) { return p.state().soc; }, "true SOC")
      .def_property_readonly("v1_volt", [](const PyPlant& p) { return p.state().v1_volt; }, "fast RC voltage [V]")
      .def_property_readonly("v2_volt", [](const PyPlant& p) { return p.state().v2_volt; }, "slow RC voltage [V]")
      .def_property_readonly("temp_k", [](const PyPlant& p) { return p.state().temp_k; }, "true cell temperature [K]")
      .def_property_readonly("temp_c", [](const PyPlant& p) { return p.state().temp_k - krbms::phys::kCelsiusToKelvin; },
                             "true cell temperature [degC]")
      .def_property_readonly("v_true_volt", &PyPlant::v_true,
                             "true terminal voltage now, with current_a flowing (what the last reading measured)")
      .def_property_readonly("current_a", &PyPlant::current, "the current applied over the last step [A]")
      .def_property_readonly("state", [](const PyPlant& p) {
        py::dict d;
        d["time_s"] = p.state().time_s;
        d["soc"] = p.state().soc;
        d["v1_volt"] = p.state().v1_volt;
        d["v2_volt"] = p.state().v2_volt;
        d["temp_k"] = p.state().temp_k;
        return d;
      }, "The true state as a dict: time_s, soc, v1_volt, v2_volt, temp_k.")
      .def_property_readonly("resistances", [](const PyPlant& p) {
        py::dict d;
        d["r0_ohm"] = p.resistances().r0_ohm;
        d["r1_ohm"] = p.resistances().r1_ohm;
        d["r2_ohm"] = p.resistances().r2_ohm;
        return d;
      }, "The true resistances now (temperature, ageing and drift applied).")
      .def_property_readonly("capacity_ah", &PyPlant::capacity_ah, "true capacity = Q_fresh x SOH [Ah]")
      .def_property_readonly("seed", &PyPlant::seed, "the sensor-noise seed of this charge")
      .def_property_readonly("steps_taken", &PyPlant::steps_taken, "steps since reset()")
      .def_property_readonly("horizon_steps", &PyPlant::horizon_steps, "steps in the scenario's window (simulate's count)")
      .def_property_readonly("invalid_current_steps", &PyPlant::invalid, "clamped currents since reset()")
      .def_property_readonly("cell", &PyPlant::cell)
      .def_property_readonly("scenario", &PyPlant::scenario)
      .def_property_readonly("context", &PyPlant::context, "the ChargeContext (V_target, I_max, dt, SOH estimate)")
      .def_property_readonly("believed_model", [](const PyPlant& p) { return krbms::believed_model(p.cell(), p.scenario()); },
                             "the EcmModel the built-in controllers are given for this charge")
      .def("__repr__", [](const PyPlant& p) {
        return "krbms.Plant(" + p.cell().name + ", " + p.scenario().id + ", seed " + std::to_string(p.seed()) + ": t " +
               fmt_num(p.state().time_s) + " s, SOC " + fmt_num(p.state().soc) + ", V " + fmt_num(p.v_true()) + " V)";
      });

  // ---- grid
  py::class_<PyGridResult>(m, "GridResult",
                           "A grid: runs, tests and summary (pandas DataFrames when pandas is importable, else\n"
                           "lists of dicts) and the MPC tuning (dict).")
      .def_readonly("runs", &PyGridResult::runs, "one row per run, the columns of runs.csv")
      .def_readonly("tests", &PyGridResult::tests, "paired t-tests, the columns of tests.csv")
      .def_readonly("summary", &PyGridResult::summary, "per (cell, scenario, method, metric), the columns of summary.csv")
      .def_readonly("mpc_tuning", &PyGridResult::mpc_tuning, "the MPC tuning of config.json (tuned False: not searched)")
      .def("__repr__", [](const PyGridResult& g) {
        return "krbms.GridResult(" + std::to_string(py::len(g.runs)) + " runs, " + std::to_string(py::len(g.tests)) +
               " tests)";
      });
  m.def(
      "grid",
      [](const py::object& cells, const py::object& scenarios, const py::object& methods, const py::object& trials,
         const py::object& base_seed, unsigned threads, const py::object& compare, bool tune_mpc,
         const py::object& heldout_trials, const py::object& dataframe, const py::object& progress,
         const py::kwargs& params) {
        return py_grid(cells, scenarios, methods, trials, base_seed, threads, compare, tune_mpc, heldout_trials,
                       dataframe, progress, tuning_of(params, "grid()"));
      },
      py::arg("cells") = py::none(), py::arg("scenarios") = py::none(), py::arg("methods") = py::none(),
      py::kw_only(), py::arg("trials") = 20, py::arg("base_seed") = 0, py::arg("threads") = 0,
      py::arg("compare") = py::list(), py::arg("tune_mpc") = true, py::arg("heldout_trials") = 3,
      py::arg("dataframe") = py::none(), py::arg("progress") = py::none(),
      "grid(cells=None, scenarios=None, methods=None, *, trials=20, base_seed=0, threads=0, compare=[],\n"
      "     tune_mpc=True, heldout_trials=3, dataframe=None, progress=None, **method_params) -> GridResult\n\n"
      "The Monte-Carlo grid of `krbms grid` (defaults: the 4 built-in cells, S1 S3 S5, cccv mpc konly kr,\n"
      "20 trials; base_seed is the CLI's --seed). cells / scenarios may hold names or Cell / Scenario\n"
      "objects. compare: extra paired tests, ('A', 'B') or 'A:B'. The MPC is tuned on held-out seeds as in\n"
      "the CLI unless tune_mpc=False or mpc_gain / mpc_rate_limit_a_per_s is given. dataframe: None = pandas when\n"
      "importable, True = require pandas, False = lists of dicts. progress(done, total, stage) is called\n"
      "about every 50 ms; Ctrl-C stops the grid (KeyboardInterrupt). The GIL is released while it runs.");
}
