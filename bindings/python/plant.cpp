// krbms.Plant: the digital twin with its charger clamp and sensors, stepped
// from Python.
#include <algorithm>
#include <cmath>
#include <memory>

#include "common.hpp"
#include "krbms/base/rng.hpp"
#include "krbms/sim/limits.hpp"
#include "krbms/sim/plant.hpp"
#include "krbms/sim/sensors.hpp"
#include "krbms/sim/validate.hpp"

namespace krbms_py {

namespace {

/// The twin, its charger clamp and its sensors, stepped from Python
/// (krbms.Plant): the same operations, in the same order, as simulate().
class PyPlant {
 public:
  PyPlant(const CellParams& cell, const Scenario& sc, bool allow_discharge)
      : allow_discharge_(allow_discharge), cell_(cell), sc_(validated(cell, sc)), plant_(cell_, krbms::plant_conditions(sc_)),
        ctx_(krbms::charge_context(cell_, sc_)), noise_(krbms::sensor_noise(sc_)),
        a_th_(plant_.thermal_decay(sc_.dt_s)), rng_(0) {}

  Measurement<double> reset(const py::object& seed, const py::object& base_seed, const py::object& trial) {
    const std::uint64_t b = to_u64(base_seed, "base_seed"), k = to_u64(trial, "trial");
    seed_ = seed.is_none() ? krbms::trial_seed(b, cell_.name, sc_.id, k) : seed_or(seed);
    rng_ = krbms::Rng(seed_);
    x_ = plant_.initial_state(sc_.soc0);
    rx_ = plant_.resistances(x_);
    i_prev_ = 0.0;
    invalid_ = 0;
    steps_taken_ = 0;
    return read();
  }

  Measurement<double> step(double current) {
    if (!std::isfinite(current)) krbms::fail_field("Plant.step", "current", current, "must be a finite number [A]");
    double i = current;
    // krbms's sign convention: charge positive, discharge negative.
    if (i < 0.0 && !allow_discharge_)
      throw InputError("Plant.step: current = " + fmt_num(i) +
                       " A is a discharge (krbms: charge positive), but this Plant is charge-only like "
                       "simulate()'s charger; make it with Plant(cell, scenario, allow_discharge=True) to "
                       "apply negative currents");
    if (i > ctx_.i_max_amp) {
      ++invalid_;  // simulate()'s charger clamp, counted like invalid_current_steps
      i = ctx_.i_max_amp;
    }
    // issue 25: a discharge within the current every krbms step may ask of a cell, and the state physical after it.
    const double limit = krbms::limits::kMaxCurrentCRate * krbms::one_c_a(cell_, sc_);
    if (!(std::fabs(i) <= limit))
      throw InputError("Plant.step: current = " + fmt_num(i) + " A is more than " +
                       fmt_num(krbms::limits::kMaxCurrentCRate) + " C of cell " + krbms::clip_input(cell_.name) + " (" +
                       fmt_num(limit) + " A; include/krbms/sim/limits.hpp)");
    plant_.step(x_, i, sc_.dt_s, rx_, a_th_);
    if (!krbms::TheveninPlant::physical(x_))
      krbms::TheveninPlant::fail_unphysical(x_, "Plant.step (cell " + krbms::clip_input(cell_.name) + ", scenario " +
                                                    krbms::clip_input(sc_.id) + ")");
    rx_ = plant_.resistances(x_);
    i_prev_ = i;
    ++steps_taken_;
    return read();
  }

  bool allow_discharge() const { return allow_discharge_; }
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
  static Scenario validated(const CellParams& c, const Scenario& s) {
    krbms::validate(s, "scenario " + krbms::clip_input(s.id));
    krbms::validate_pair(c, s, "scenario " + krbms::clip_input(s.id));
    return s;
  }
  Measurement<double> read() {
    v_true_ = plant_.terminal_voltage(x_, i_prev_, rx_);
    const krbms::TrueReading truth{x_.time_s, v_true_, i_prev_, x_.temp_k - krbms::phys::kCelsiusToKelvin, x_.soc};
    last_ = krbms::measure(truth, noise_, rng_);
    return last_;
  }

  bool allow_discharge_;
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

}  // namespace

void bind_plant(py::module_& m) {
  py::class_<PyPlant>(m, "Plant", guarded_metaclass(),
                      "The digital twin with its charger clamp and sensors, stepped from Python. The same\n"
                      "operations in the same order as simulate(): a loop\n"
                      "    m = plant.reset(seed)\n"
                      "    for _ in range(plant.horizon_steps): m = plant.step(controller(m))\n"
                      "feeds a controller exactly the readings simulate() would.")
      .def(py::init([](const py::object& cell, const py::object& scenario, const py::object& seed,
                       const py::object& base_seed, const py::object& trial, const py::object& allow_discharge) {
             if (!is_bool(allow_discharge))
               throw py::type_error("Plant: allow_discharge must be a bool, got " + type_name(allow_discharge));
             auto p = std::make_unique<PyPlant>(to_cell(cell), to_scenario(scenario),
                                                PyObject_IsTrue(allow_discharge.ptr()) == 1);
             p->reset(seed, base_seed, trial);
             return p;
           }),
           py::arg("cell"), py::arg("scenario"), py::kw_only(), py::arg("seed") = py::none(),
           py::arg("base_seed") = 0, py::arg("trial") = 0, py::arg("allow_discharge") = false,
           "Plant(cell, scenario, *, seed=None, base_seed=0, trial=0, allow_discharge=False): built and reset\n"
           "(see reset()). allow_discharge=True: step() also applies negative (discharge) currents.")
      .def("reset", &PyPlant::reset, py::arg("seed") = py::none(), py::kw_only(), py::arg("base_seed") = 0,
           py::arg("trial") = 0,
           "reset(seed=None, *, base_seed=0, trial=0) -> Measurement\n\n"
           "Back to t = 0 (SOC soc0, at rest, ambient temperature, no current) with the sensor noise of `seed`\n"
           "(None: trial_seed(base_seed, cell, scenario, trial), as simulate()); returns the t = 0 reading.")
      .def("step", &PyPlant::step, py::arg("current"),
           "step(current) -> Measurement\n\n"
           "Applies `current` [A] over [t, t + dt] (zero-order hold) and returns the reading at t + dt.\n"
           "Sign: charge positive, discharge negative (SOC changes by current * dt / (3600 * capacity_ah)).\n"
           "Non-finite: InputError. Above I_max: clamped like simulate()'s charger and counted in\n"
           "invalid_current_steps. Negative: InputError (ValueError) unless made with allow_discharge=True,\n"
           "then applied as given.")
      .def_property_readonly("measurement", &PyPlant::measurement, "The latest reading.")
      .def_property_readonly("time_s", [](const PyPlant& p) { return p.state().time_s; }, "true time [s]")
      .def_property_readonly("soc", [](const PyPlant& p) { return p.state().soc; }, "true SOC")
      .def_property_readonly("v1_volt", [](const PyPlant& p) { return p.state().v1_volt; }, "fast RC voltage [V]")
      .def_property_readonly("v2_volt", [](const PyPlant& p) { return p.state().v2_volt; }, "slow RC voltage [V]")
      .def_property_readonly("hyst_volt", [](const PyPlant& p) { return p.state().hyst_volt; },
                             "hysteresis voltage M h [V] (0 for a cell without hysteresis)")
      .def_property_readonly("diff_volt", [](const PyPlant& p) { return p.state().diff_volt; },
                             "solid-diffusion overpotential OCV(surface SOC) - OCV(SOC) [V] (0 for a cell without it)")
      .def_property_readonly("surface_soc", [](const PyPlant& p) { return p.state().soc + p.state().diff_offset; },
                             "the particle's surface SOC (equal to soc for a cell without solid diffusion)")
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
        d["hyst_volt"] = p.state().hyst_volt;
        d["diff_volt"] = p.state().diff_volt;
        d["temp_k"] = p.state().temp_k;
        return d;
      }, "The true state as a dict: time_s, soc, v1_volt, v2_volt, hyst_volt, diff_volt, temp_k.")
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
      .def_property_readonly("invalid_current_steps", &PyPlant::invalid, "clamped currents (above I_max) since reset()")
      .def_property_readonly("allow_discharge", &PyPlant::allow_discharge, "whether step() applies negative currents")
      .def_property_readonly("cell", &PyPlant::cell)
      .def_property_readonly("scenario", &PyPlant::scenario)
      .def_property_readonly("context", &PyPlant::context, "the ChargeContext (V_target, I_max, dt, SOH estimate)")
      .def_property_readonly("believed_model", [](const PyPlant& p) { return krbms::believed_model(p.cell(), p.scenario()); },
                             "the EcmModel the built-in controllers are given for this charge")
      .def("__repr__", [](const PyPlant& p) {
        return "krbms.Plant(" + p.cell().name + ", " + p.scenario().id + ", seed " + std::to_string(p.seed()) + ": t " +
               fmt_num(p.state().time_s) + " s, SOC " + fmt_num(p.state().soc) + ", V " + fmt_num(p.v_true()) + " V)";
      });
}

}  // namespace krbms_py
