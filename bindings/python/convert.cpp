// Python values to C++: numbers, strings, sequences, seeds; TypeError or
// UsageError naming the argument otherwise.
#include <algorithm>

#include "common.hpp"
#include "krbms/sim/validate.hpp"

namespace krbms_py {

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

std::uint64_t seed_or(const py::object& seed) { return seed.is_none() ? 0 : to_u64(seed, "seed"); }

py::tuple reduce_by_fields(const py::object& self, const py::dict& fields) {
  const py::object partial = py::module_::import("functools").attr("partial");
  return py::make_tuple(partial(self.get_type(), **fields), py::tuple());
}

namespace {

thread_local bool t_constructing = false;  ///< set by the metaclass's __call__, taken by __new__

extern "C" PyObject* guarded_meta_call(PyObject* type, PyObject* args, PyObject* kwargs) {
  PyTypeObject* base = py::detail::get_internals().default_metaclass;
  const bool saved = t_constructing;
  t_constructing = true;
  PyObject* r = base->tp_call(type, args, kwargs);
  t_constructing = saved;
  return r;
}

extern "C" PyObject* guarded_new(PyTypeObject* type, PyObject* args, PyObject* kwargs) {
  if (!t_constructing) {
    const std::string n = type->tp_name;  // "krbms.Cell"
    const std::string msg = n + " objects are made by calling " + n + "(...), not " + n.substr(n.rfind('.') + 1) +
                            ".__new__() (it would leave the C++ value unconstructed)";
    PyErr_SetString(PyExc_TypeError, msg.c_str());
    return nullptr;
  }
  t_constructing = false;
  return py::detail::pybind11_object_new(type, args, kwargs);
}

}  // namespace

py::metaclass guarded_metaclass() {
  static PyObject* meta = [] {
    PyTypeObject* base = py::detail::get_internals().default_metaclass;
    static PyType_Slot slots[] = {{Py_tp_call, reinterpret_cast<void*>(&guarded_meta_call)}, {0, nullptr}};
    static PyType_Spec spec = {"krbms._GuardedType", 0, 0, Py_TPFLAGS_DEFAULT, slots};
    PyObject* bases = PyTuple_Pack(1, reinterpret_cast<PyObject*>(base));
    PyObject* t = PyType_FromSpecWithBases(&spec, bases);
    Py_DECREF(bases);
    if (!t) throw py::error_already_set();
    return t;  // kept for the life of the interpreter
  }();
  return py::metaclass(py::handle(meta));
}

void guard_new(const py::handle& cls) {
  auto* t = reinterpret_cast<PyTypeObject*>(cls.ptr());
  t->tp_new = &guarded_new;
  PyType_Modified(t);
}

}  // namespace krbms_py
