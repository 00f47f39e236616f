// krbms.Error and its subclasses, created at import, and the translation of
// the library's InputError / UsageError into them (messages unchanged).
#include <exception>

#include "common.hpp"

namespace krbms_py {

namespace {

// Exception types, created at import (krbms.Error and its subclasses).
PyObject* g_error = nullptr;
PyObject* g_input_error = nullptr;
PyObject* g_usage_error = nullptr;

}  // namespace

PyObject* g_controller_error = nullptr;

[[noreturn]] void raise_controller_error(const std::string& msg) {
  PyErr_SetString(g_controller_error, msg.c_str());
  throw py::error_already_set();
}

void bind_errors(py::module_& m) {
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
}

}  // namespace krbms_py
