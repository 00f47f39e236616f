// Internal to the Python module `krbms` (bindings/python): what its files
// share. One file per bound class or topic, each with its bind_* function;
// module.cpp calls them in the order the names appear in the module.
//
//   module.cpp            PYBIND11_MODULE: the module's doc and version, then the bind_* calls
//   errors.cpp            krbms.Error, InputError, UsageError, ControllerError; C++ -> Python translation
//   convert.cpp           Python values -> C++ (to_number, to_u64, ...), type_name, fmt_num
//   functions.cpp         cells(), scenarios(), methods(), method_info(), metric_names(), paired_t_test(), trial_seed()
//   cell.cpp              krbms.Cell
//   schema.cpp            keywords <-> schema fields (Scenario, MethodParams); krbms.schema()
//   params.cpp            method parameters given as keywords (Tuning); krbms.method_params()
//   scenario.cpp          krbms.Scenario
//   model.cpp             krbms.EcmModel, krbms.ChargeContext; believed_model(), charge_context()
//   measurement.cpp       krbms.Measurement
//   simulate.cpp          krbms.SimResult, krbms.simulate(); the run record and trace as Python values
//   python_controller.cpp a Python callable run inside simulate()'s loop
//   controller.cpp        krbms.Controller (a built-in controller stepped from Python)
//   plant.cpp             krbms.Plant
//   grid.cpp              krbms.GridResult, krbms.grid()
#pragma once
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "krbms/sim/error.hpp"
#include "krbms/sim/methods.hpp"
#include "krbms/sim/protocol.hpp"
#include "krbms/sim/scenario.hpp"
#include "krbms/sim/simulate.hpp"
#include "krbms/sim/text.hpp"

namespace py = pybind11;

namespace krbms_py {

using krbms::CellParams;
using krbms::ChargeContext;
using krbms::EcmModel;
using krbms::InputError;
using krbms::Measurement;
using krbms::Scenario;
using krbms::UsageError;

// ---- the bindings, in module order
void bind_errors(py::module_& m);
void bind_functions(py::module_& m);
void bind_cell(py::module_& m);
void bind_schema(py::module_& m);
void bind_params(py::module_& m);
void bind_scenario(py::module_& m);
void bind_model(py::module_& m);
void bind_measurement(py::module_& m);
void bind_simulate(py::module_& m);
void bind_controller(py::module_& m);
void bind_plant(py::module_& m);
void bind_grid(py::module_& m);
void bind_protocol(py::module_& m);  // protocol.cpp: krbms.Protocol, krbms.ProtocolResult
void bind_results(py::module_& m);   // results.cpp: to_pandas() and plot() on the result classes (results.py)
/// A protocol argument: None (no protocol), a krbms.Protocol, a str or a list of str steps (parsed; errors name `where`).
std::shared_ptr<const krbms::Protocol> protocol_arg(const py::object& protocol, const std::string& where);

// ---- errors.cpp
/// krbms.ControllerError, created by bind_errors.
extern PyObject* g_controller_error;
[[noreturn]] void raise_controller_error(const std::string& msg);

// ---- convert.cpp
std::string type_name(const py::handle& h);
std::string fmt_num(double v);
/// A Python or NumPy number as a double; TypeError naming `what` otherwise (bool, numpy.bool_ and str are refused).
double to_number(const py::handle& v, const std::string& what);
/// True for bool and numpy.bool_.
bool is_bool(const py::handle& v);
/// A Python int or NumPy integer scalar as a Python int; an empty object for anything else (bool included).
py::object as_int(const py::handle& v);
std::string to_string(const py::handle& v, const std::string& what);
std::vector<double> to_vector(const py::handle& v, const std::string& what);
/// A non-negative int or NumPy integer below 2^64 (seeds, trials); TypeError (bool too), UsageError out of range.
std::uint64_t to_u64(const py::handle& v, const std::string& what);
py::array_t<double> to_array(const double* p, std::size_t n);
/// f applied to a number (-> float), to each element of a NumPy array of
/// integers or floats (-> a float64 array of its shape; a 0-d array -> float) or
/// of a list/tuple of numbers (-> a 1-d array). TypeError naming `what` for
/// anything else (bool arrays, strings, bools).
py::object map_numbers(const py::object& x, const std::string& what, const std::function<double(double)>& f);
/// (functools.partial(type(self), **fields), ()): a pickle reduction that
/// works at every protocol and validates the fields when loaded (issue 19).
py::tuple reduce_by_fields(const py::object& self, const py::dict& fields);
/// The metaclass of every krbms class (issue 19): with guard_new(), an object
/// exists only through a constructor call (or as a return value); Cls.__new__(Cls)
/// raises TypeError instead of giving an object whose C++ value was never
/// constructed (its methods read uninitialised memory).
py::metaclass guarded_metaclass();
/// Installs the guarded __new__ on a class made with guarded_metaclass().
void guard_new(const py::handle& cls);
std::uint64_t seed_or(const py::object& seed);

// ---- cell.cpp, scenario.cpp
std::string where_cell(const CellParams& c);
/// A krbms.Cell or the name of a built-in cell.
CellParams to_cell(const py::handle& h);
/// A krbms.Scenario or the id of a built-in scenario.
Scenario to_scenario(const py::handle& h);

// ---- schema.cpp: defined there for T = Scenario, krbms::MethodParams<double> and CellParams
/// A schema name as Python spells it (keyword, attribute, dict key): '.' written '_' (ocv.soc: ocv_soc).
std::string py_name(const std::string& schema_name);
/// The fields' Python names, comma-separated.
template <class T>
std::string schema_fields_text();
/// Every field as a dict, in schema order, under its Python name.
template <class T>
py::dict schema_dict(const T& x);
/// A read-only property per schema field (Scenario, Cell): every field is an
/// attribute, equal to to_dict()[name] (a NumPy copy for a list of numbers).
template <class T>
void add_schema_properties(py::class_<T>& cls);
/// Sets one keyword on x; false when `key` (a Python name) is not a field of
/// T. Choices are kept in `choices` (schema name, text), to be applied by
/// set_choice once the object's id is known.
template <class T>
bool set_field(T& x, const std::string& key, const py::handle& v, const std::string& fn,
               std::vector<std::pair<std::string, std::string>>& choices);
/// Sets every keyword on x: the fields' Python names and the older names of
/// the schema's alias table (schema::aliases<T>(), the CLI's too: ridge_lambda,
/// kr_raw_ik=True, ambient_c, ...); None is skipped when skip_none. Returns
/// the Python names of the fields set. TypeError for an unknown keyword
/// (listing `fields_label`: the fields and the aliases) and for a field given
/// under two spellings.
template <class T>
std::vector<std::string> set_fields(T& x, const py::kwargs& kw, const std::string& fn, const std::string& fields_label,
                                    bool skip_none, std::vector<std::pair<std::string, std::string>>& choices);
/// Applies a choice given by its text; InputError "<where>: <field> = \"x\": must be \"a\" or \"b\"".
template <class T>
void set_choice(T& x, const std::string& key, const std::string& value, const std::string& where);

// ---- params.cpp
/// Method parameters given as keywords (the schema names, as the CLI's flags
/// and the TOML keys), plus the names older versions had: ridge_lambda,
/// mpc_rate, cccv_gain, kr_raw_ik. None: the default.
struct Tuning {
  krbms::MethodParams<double> p;
  bool mpc_given = false;  ///< mpc_gain or mpc_rate_limit_a_per_s given: the grid does not tune the MPC
  const krbms::MethodParams<double>& params() const { return p; }
};

Tuning tuning_of(const py::kwargs& kw, const char* fn);

// ---- simulate.cpp
py::dict record_dict(const krbms::RunRecord& r);

// ---- python_controller.cpp
/// A Python callable run inside krbms::simulate's loop. step() is noexcept
/// (the Controller interface): a Python exception or an unusable return value
/// is stored, the remaining steps apply 0 A without calling Python, and
/// rethrow_if_failed() raises it once simulate() has returned.
class PythonController : public krbms::Controller<double> {
 public:
  virtual void rethrow_if_failed() = 0;
  /// The callable raised (KeyboardInterrupt included): simulate() stops early.
  virtual bool failed() const = 0;
};
std::unique_ptr<PythonController> make_python_controller(py::object fn);

// ---- simulate.cpp
/// The request of one charge from simulate()'s and Protocol.run()'s common
/// arguments (cell, scenario, noise seed or schedule, precision, parameters).
krbms::SimRequest charge_request(const py::object& cell, const py::object& scenario, const py::object& seed,
                                 const py::object& base_seed, const py::object& trial, bool float32,
                                 const Tuning& tuning);

// ---- controller.cpp
/// The keys of a controller step's dict, interned once at import (a
/// controller's dict is built or read every step).
struct StepKeys {
  PyObject *current_a, *i_k_a, *r_a, *ek_v, *soc_obs, *flags;
};
extern StepKeys g_keys;
void intern_step_keys();

}  // namespace krbms_py
