// A Python callable run as a controller inside krbms::simulate's loop
// (simulate(..., controller=f)).
#include <algorithm>
#include <cmath>
#include <iterator>
#include <memory>
#include <optional>
#include <stdexcept>

#include "common.hpp"

namespace krbms_py {

namespace {

/// Runs a Python callable inside krbms::simulate's loop. step() is noexcept
/// (the Controller interface): a Python exception or an unusable return value
/// is stored, the remaining steps apply 0 A without calling Python, and
/// rethrow_if_failed() raises it once simulate() has returned.
class PyController final : public PythonController {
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

  bool failed() const override { return error_.has_value() || !message_.empty(); }

  void rethrow_if_failed() override {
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

}  // namespace

std::unique_ptr<PythonController> make_python_controller(py::object fn) {
  return std::make_unique<PyController>(std::move(fn));
}

}  // namespace krbms_py
