// krbms.simulate() and krbms.SimResult: one closed-loop charge with a built-in
// method or a Python controller; the run record and the trace as Python values.
#include <algorithm>
#include <memory>
#include <optional>

#include "common.hpp"
#include "krbms/jobs/charge_jobs.hpp"
#include "krbms/report/records.hpp"

namespace krbms_py {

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
  d["end_s"] = r.end_s;
  d["peak_to_end_s"] = r.peak_to_end_s;
  d["ended_rising"] = r.ended_rising;
  d["refits"] = r.refits;
  d["refit_failures"] = r.refit_failures;
  d["bad_inputs"] = r.bad_inputs;
  d["steps"] = r.steps;
  d["invalid_current_steps"] = r.invalid_current_steps;
  return d;
}

namespace {

py::dict trace_dict(const std::vector<krbms::TraceRow>& tr) {
  // The columns of the CLI's trace CSV (report/records.hpp), each a NumPy
  // array: float64, NaN where the controller does not estimate a quantity;
  // flags as uint32 (StepFlag bits).
  py::dict d;
  const auto& names = krbms::trace_columns();
  for (std::size_t c = 0; c < names.size(); ++c) {
    const std::vector<double> v = krbms::trace_column(tr, c);
    if (names[c] == "flags") {
      py::array_t<std::uint32_t> a(static_cast<py::ssize_t>(tr.size()));
      for (std::size_t k = 0; k < tr.size(); ++k) a.mutable_data()[k] = tr[k].flags;
      d[names[c].c_str()] = a;
      continue;
    }
    py::array_t<double> a(static_cast<py::ssize_t>(v.size()));
    std::copy(v.begin(), v.end(), a.mutable_data());
    d[names[c].c_str()] = a;
  }
  return d;
}

/// A simulate() result: metrics and (optionally) the trace.
struct PyResult {
  py::dict metrics;
  py::object trace;  ///< dict of column -> ndarray, or None
};

}  // namespace

krbms::SimRequest charge_request(const py::object& cell, const py::object& scenario, const py::object& seed,
                                 const py::object& base_seed, const py::object& trial, bool float32,
                                 const Tuning& tuning) {
  krbms::SimRequest req;
  req.cell = to_cell(cell);
  req.scenario = to_scenario(scenario);
  req.base_seed = to_u64(base_seed, "base_seed");
  req.trial = to_u64(trial, "trial");
  if (!seed.is_none()) req.noise_seed = seed_or(seed);
  req.scalar = float32 ? krbms::Scalar::kFloat : krbms::Scalar::kDouble;
  req.params = tuning.params();
  return req;
}

namespace {

PyResult py_simulate(const py::object& cell, const py::object& scenario, const py::object& method,
                     const py::object& controller, const py::object& seed, const py::object& base_seed,
                     const py::object& trial, bool float32, bool trace, const py::object& label,
                     const Tuning& tuning) {
  krbms::SimRequest req = charge_request(cell, scenario, seed, base_seed, trial, float32, tuning);
  req.record_trace = trace;
  std::unique_ptr<PythonController> pyc;
  if (!controller.is_none()) {
    if (!method.is_none())
      throw py::type_error("simulate() takes a built-in method or controller=, not both");
    if (!PyCallable_Check(controller.ptr()))
      throw py::type_error("controller must be callable (measurement -> current), got " + type_name(controller));
    if (float32) throw UsageError("float32 applies to the built-in controllers; a Python controller runs in double");
    req.method = label.is_none() ? "python" : to_string(label, "label");
    pyc = make_python_controller(controller);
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
  // Ctrl-C: every 4096 steps the GIL is taken back to run Python's signal
  // handlers; a KeyboardInterrupt (or any error they raise) stops the charge
  // and is raised here (issue 19).
  std::optional<py::error_already_set> signal_error;
  auto poll = [&signal_error, &pyc]() {
    if (pyc && pyc->failed()) return true;  // its error (a KeyboardInterrupt too) is raised below
    py::gil_scoped_acquire gil;
    if (PyErr_CheckSignals() == 0) return false;
    signal_error.emplace();
    return true;
  };
  req.interrupted = krbms::InterruptPoll::of(poll);
  krbms::SimResult res;
  try {
    if (pyc) {
      res = krbms::run_simulate_job(req);  // holds the GIL: the controller is Python
      pyc->rethrow_if_failed();
    } else {
      py::gil_scoped_release release;
      res = krbms::run_simulate_job(req);
    }
  } catch (const InputError&) {
    if (pyc) pyc->rethrow_if_failed();
    if (!signal_error) throw;
  }
  if (signal_error) throw *signal_error;
  PyResult out;
  out.metrics = record_dict(res.record);
  out.trace = trace ? py::object(trace_dict(res.trace)) : py::object(py::none());
  return out;
}

}  // namespace

void bind_simulate(py::module_& m) {
  py::class_<PyResult>(m, "SimResult", guarded_metaclass(), "One charge: metrics (dict) and trace (dict of NumPy arrays, or None).")
      .def_readonly("metrics", &PyResult::metrics,
                    "The run record, the keys and values of `krbms simulate --json`: cell, scenario, method, trial,\n"
                    "seed, t80_s, reached_80, ov_mV, rmse_mV, throughput_ah, final_soc, peak_temp_c, time_above_s,\n"
                    "mean_abs_r_a, max_abs_r_a, end_s, peak_to_end_s, ended_rising, refits, refit_failures, bad_inputs, steps, invalid_current_steps.")
      .def_readonly("trace", &PyResult::trace,
                    "One array per column of `--trace out.csv`, one value per step: time_s, v_true_V,\n"
                    "v_meas_V, current_A, i_k_A, r_A, ek_V, soc_true, soc_obs, temp_C, flags (uint32 StepFlag bits,\n"
                    "the supervisor's included), and what the controller estimates inside (NaN where it does not):\n"
                    "est_soc, est_v_rc1_V, est_v_rc2_V, est_r0_ohm, est_r_extra_ohm, est_offset_V, est_gate. Float64\n"
                    "but flags. None when trace=False.")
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
}

}  // namespace krbms_py
