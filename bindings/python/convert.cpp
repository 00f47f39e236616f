// Python values to C++: numbers, strings, sequences, seeds; TypeError or
// UsageError naming the argument otherwise.
#include <algorithm>
#include <cstring>
#include <functional>

#include "common.hpp"
#include "krbms/sim/validate.hpp"

namespace krbms_py {

std::string type_name(const py::handle& h) { return py::str(py::type::handle_of(h).attr("__name__")); }

std::string fmt_num(double v) { return krbms::format_value(v); }

bool is_bool(const py::handle& v) {
  if (PyBool_Check(v.ptr())) return true;
  // numpy.bool_ (NumPy 1.x) / numpy.bool (2.x): not a subclass of bool, but a truth value all the same.
  const char* n = Py_TYPE(v.ptr())->tp_name;
  return std::strcmp(n, "numpy.bool_") == 0 || std::strcmp(n, "numpy.bool") == 0;
}

/// A Python int, or a NumPy integer scalar (anything with __index__ but a bool),
/// as a new reference to a Python int; an empty object when it is neither.
py::object as_int(const py::handle& v) {
  if (is_bool(v)) return py::object();
  if (PyLong_Check(v.ptr())) return py::reinterpret_borrow<py::object>(v);
  if (!PyIndex_Check(v.ptr())) return py::object();  // float, str, ...: refused, not truncated
  PyObject* i = PyNumber_Index(v.ptr());
  if (!i) {
    PyErr_Clear();
    return py::object();
  }
  return py::reinterpret_steal<py::object>(i);
}

/// A Python number (int, float, NumPy integer or float scalar) as a double;
/// TypeError naming `what` otherwise (bool, numpy.bool_ and str are refused).
double to_number(const py::handle& v, const std::string& what) {
  if (is_bool(v) || PyUnicode_Check(v.ptr()) || PyBytes_Check(v.ptr()))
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

/// A non-negative integer below 2^64 (seeds, trials): an int or a NumPy
/// integer scalar; TypeError for other types (bool included), UsageError out of range.
std::uint64_t to_u64(const py::handle& v, const std::string& what) {
  const py::object i = as_int(v);
  if (!i) throw py::type_error(what + " must be an int, got " + type_name(v));
  const unsigned long long x = PyLong_AsUnsignedLongLong(i.ptr());
  if (x == static_cast<unsigned long long>(-1) && PyErr_Occurred()) {
    PyErr_Clear();
    throw UsageError(what + " = " + std::string(py::str(v)) + ": must be an integer in [0, 2**64)");
  }
  return static_cast<std::uint64_t>(x);
}

py::object map_numbers(const py::object& x, const std::string& what, const std::function<double(double)>& f) {
  if (py::isinstance<py::array>(x)) {
    const auto a = py::reinterpret_borrow<py::array>(x);
    const char kind = a.dtype().kind();
    if (kind != 'i' && kind != 'u' && kind != 'f')
      throw py::type_error(what + " must be numbers, got an array of dtype " + std::string(py::str(a.dtype())));
    if (a.ndim() == 0) return py::float_(f(py::cast<double>(a.attr("item")())));
    const auto in = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(a);
    if (!in) throw py::error_already_set();
    py::array_t<double> out(std::vector<py::ssize_t>(a.shape(), a.shape() + a.ndim()));
    const double* src = in.data();
    double* dst = out.mutable_data();
    for (py::ssize_t k = 0; k < in.size(); ++k) dst[k] = f(src[k]);
    return std::move(out);
  }
  if (PyList_Check(x.ptr()) || PyTuple_Check(x.ptr())) {
    const std::vector<double> v = to_vector(x, what);
    py::array_t<double> out(static_cast<py::ssize_t>(v.size()));
    for (std::size_t k = 0; k < v.size(); ++k) out.mutable_data()[k] = f(v[k]);
    return std::move(out);
  }
  return py::float_(f(to_number(x, what)));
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
