"""Python controllers in simulate()'s loop, krbms.Controller and krbms.Plant."""
import math

import numpy as np
import pytest

import krbms
from konly_reference import PyKOnly

COLUMNS = ["time_s", "v_true_V", "v_meas_V", "current_A", "i_k_A", "r_A", "ek_V", "soc_true", "soc_obs", "temp_C"]


@pytest.mark.parametrize("cell,scen,seed", [("RW9", "S5", 0), ("RW3", "S3", 11), ("RW20", "S1", 5)])
def test_python_konly_reproduces_the_builtin_konly_trace(cell, scen, seed):
    # The earlier protocol and cells: there the K step regulates for most of the window.
    cell, scen = krbms.Cell(cell, cell_set="literature"), krbms.Scenario(scen, scenario_set="fixed-window")
    ref = krbms.simulate(cell, scen, "konly", seed=seed)
    ctrl = PyKOnly(krbms.believed_model(cell, scen), krbms.charge_context(cell, scen))
    py = krbms.simulate(cell, scen, controller=ctrl, seed=seed)
    i = ref.trace["current_A"]
    i_max = krbms.charge_context(cell, scen).i_max_amp
    # Not a vacuous comparison: the K step regulates (neither pinned at I_max nor at 0 throughout).
    assert (i < 0.9 * i_max).sum() > 100 and (i > 0.1 * i_max).sum() > 100
    for col in ["time_s", "v_true_V", "v_meas_V", "current_A", "ek_V", "soc_true", "soc_obs", "temp_C"]:
        np.testing.assert_allclose(py.trace[col], ref.trace[col], rtol=1e-12, atol=1e-12, err_msg=col)
    for k in ["t80_s", "ov_mV", "rmse_mV", "throughput_ah", "final_soc", "peak_temp_c", "time_above_s"]:
        assert py.metrics[k] == pytest.approx(ref.metrics[k], rel=1e-12, abs=1e-12), k
    assert py.metrics["method"] == "python" and py.metrics["seed"] == ref.metrics["seed"]


def test_a_slightly_wrong_python_konly_is_detected():
    # The comparison above has teeth: 1 % more believed R0 changes the trace.
    cell, scen = krbms.Cell("RW9", cell_set="literature"), krbms.Scenario("S5", scenario_set="fixed-window")
    ref = krbms.simulate(cell, scen, "konly", seed=0)
    ctrl = PyKOnly(krbms.believed_model(cell, scen), krbms.charge_context(cell, scen), r0_scale=1.01)
    py = krbms.simulate(cell, scen, controller=ctrl, seed=0)
    assert np.max(np.abs(py.trace["current_A"] - ref.trace["current_A"])) > 1e-3


@pytest.mark.parametrize("method", ["kr", "mpc", "cccv", "kof", "kr_gated"])
def test_builtin_controller_through_the_python_callback_is_bit_identical(method):
    ref = krbms.simulate("RW9", "S5", method, seed=3)
    py = krbms.simulate("RW9", "S5", controller=krbms.Controller(method, "RW9", "S5"), seed=3, label=method)
    for col in COLUMNS:
        assert np.array_equal(py.trace[col], ref.trace[col]), col
    assert py.metrics == ref.metrics  # counters() reported too: refits, bad_inputs


def test_float32_controller_matches_float_simulate():
    ref = krbms.simulate("RW9", "S5", "kr", seed=1, float32=True)
    py = krbms.simulate("RW9", "S5", controller=krbms.Controller("kr", "RW9", "S5", float32=True), seed=1, label="kr")
    assert py.metrics == ref.metrics
    assert np.array_equal(py.trace["current_A"], ref.trace["current_A"])


def test_controller_reset_makes_a_reused_controller_repeatable():
    ctrl = PyKOnly(krbms.believed_model("RW9", "S5"), krbms.charge_context("RW9", "S5"))
    a = krbms.simulate("RW9", "S5", controller=ctrl, seed=2)
    b = krbms.simulate("RW9", "S5", controller=ctrl, seed=2)
    assert np.array_equal(a.trace["current_A"], b.trace["current_A"])


def test_measurement_fields_and_timing():
    seen = []

    def ctrl(m):
        seen.append(m)
        return 1.0 if m.time_s < 100 else 0.5

    r = krbms.simulate("RW9", krbms.Scenario("S5", horizon_s=600), controller=ctrl, seed=4)
    assert len(seen) == 600 == r.metrics["steps"]
    t = np.array([m.time_s for m in seen])
    assert np.array_equal(t, np.arange(600.0))
    v_noise = np.array([m.v_volt for m in seen]) - r.trace["v_true_V"]
    assert v_noise.std() == pytest.approx(0.002, rel=0.15)  # spec 3: sigma_V = 2 mV
    # The current read at step n is the one applied over step n - 1, with sigma_I = 50 mA.
    i_meas = np.array([m.i_amp for m in seen])
    assert i_meas[0] == pytest.approx(0.0, abs=0.25)
    assert np.mean(i_meas[1:101]) == pytest.approx(1.0, abs=0.02)
    assert np.mean(i_meas[102:]) == pytest.approx(0.5, abs=0.02)
    assert np.array_equal(r.trace["current_A"][:100], np.full(100, 1.0))
    assert all(isinstance(m, krbms.Measurement) for m in seen[:3])
    with pytest.raises(AttributeError):
        seen[0].v_volt = 1.0


def test_out_of_range_currents_are_clamped_and_counted():
    i_max = krbms.charge_context("RW9", "S5").i_max_amp
    hi = krbms.simulate("RW9", krbms.Scenario("S5", horizon_s=50), controller=lambda m: 1e3, seed=0)
    assert np.all(hi.trace["current_A"] == i_max)
    assert hi.metrics["invalid_current_steps"] == 50
    lo = krbms.simulate("RW9", krbms.Scenario("S5", horizon_s=50), controller=lambda m: -1, seed=0)
    assert np.all(lo.trace["current_A"] == 0.0) and lo.metrics["throughput_ah"] == 0.0
    assert lo.metrics["invalid_current_steps"] == 50


def test_dict_results_fill_the_trace_columns():
    r = krbms.simulate("RW9", krbms.Scenario("S5", horizon_s=20), seed=0,
                       controller=lambda m: {"current_a": 1.0, "i_k_a": 1.5, "r_a": -0.5, "ek_v": 0.01, "soc_obs": 0.3})
    assert np.all(r.trace["i_k_A"] == 1.5) and np.all(r.trace["r_A"] == -0.5)
    assert np.all(r.trace["ek_V"] == 0.01) and np.all(r.trace["soc_obs"] == 0.3)
    assert r.metrics["mean_abs_r_a"] == pytest.approx(0.5) and r.metrics["max_abs_r_a"] == 0.5


def test_plant_loop_reproduces_simulate():
    sc = krbms.Scenario("S5", stop="horizon")  # the Plant has no stop rule: the whole window
    plant = krbms.Plant("RW9", sc, seed=9)
    ctrl = krbms.Controller("konly", "RW9", sc)
    rows = []
    m = plant.measurement
    for _ in range(plant.horizon_steps):
        before = (plant.time_s, plant.v_true_volt, m.v_volt, plant.soc, plant.temp_c)
        i = ctrl(m)["current_a"]
        m = plant.step(i)
        rows.append(before + (i,))
    a = np.array(rows)
    ref = krbms.simulate("RW9", sc, "konly", seed=9)
    for k, col in enumerate(["time_s", "v_true_V", "v_meas_V", "soc_true", "temp_C", "current_A"]):
        assert np.array_equal(a[:, k], ref.trace[col]), col
    assert plant.soc == ref.metrics["final_soc"]
    assert plant.steps_taken == ref.metrics["steps"]
    # reset() replays the same charge; the default seed is the trial schedule.
    assert plant.reset(9).v_volt == ref.trace["v_meas_V"][0]
    assert krbms.Plant("RW9", "S5").seed == krbms.trial_seed(0, "RW9", "S5", 0)


def test_plant_step_follows_the_documented_model():
    # One step from rest under I, from the twin's equations (README / plant.hpp):
    # dSOC = I dt / (3600 Q_fresh SOH), V1' = (1 - exp(-dt / (R1 C1))) R1 I.
    cell, sc = krbms.Cell("RW3"), krbms.Scenario("S3", noise_scale=0.0)
    plant = krbms.Plant(cell, sc, seed=0)
    m0 = plant.measurement
    assert (m0.v_volt, m0.soc, m0.i_amp, m0.temp_c) == (plant.v_true_volt, plant.soc, 0.0, sc.t_amb_c)
    r = plant.resistances
    i = 0.7
    m1 = plant.step(i)
    assert plant.soc - sc.soc0 == pytest.approx(i * sc.dt_s / (3600 * cell.q_fresh_ah * sc.soh), rel=1e-12)
    assert plant.v1_volt == pytest.approx((1 - math.exp(-sc.dt_s / (r["r1_ohm"] * cell.c1_farad))) * r["r1_ohm"] * i,
                                          rel=1e-12)
    assert plant.current_a == i and m1.i_amp == i and m1.time_s == sc.dt_s
    # Noise-free sensors read the truth; R0 at 5 degC is above the fresh 25 degC value (Arrhenius).
    assert m1.v_volt == plant.v_true_volt and r["r0_ohm"] > cell.r0_ohm
    assert plant.v_true_volt == pytest.approx(cell.ocv(plant.soc) + i * plant.resistances["r0_ohm"] + plant.v1_volt
                                              + plant.v2_volt, rel=1e-12)


def test_plant_clamps_like_the_charger_and_refuses_nan():
    plant = krbms.Plant("RW9", "S5", seed=0)
    i_max = plant.context.i_max_amp
    plant.step(10 * i_max)
    assert plant.current_a == i_max and plant.invalid_current_steps == 1
    with pytest.raises(krbms.InputError, match=r"^Plant.step: current = NaN: must be a finite number \[A\]$"):
        plant.step(float("nan"))
    assert plant.steps_taken == 1


@pytest.mark.parametrize("method", ["kdo", "ekf"])
def test_controller_stepped_from_python_is_simulate_under_known_4x_noise(method):
    """Issue 26 item 3: krbms.Controller is configured as simulate() configures its controller, the
    sensor model the BMS knows included (noise_known: the kdo and ekf sigmas x noise_scale)."""
    sc = krbms.Scenario("S5", noise_scale=4.0, noise_known=True, stop="horizon", horizon_s=2400)
    ref = krbms.simulate("RW9", sc, method, seed=7)
    # Stepped from Python: the Plant's readings into the Controller, its currents back.
    plant = krbms.Plant("RW9", sc, seed=7)
    ctrl = krbms.Controller(method, "RW9", sc)
    rows = []
    m = plant.measurement
    for _ in range(plant.horizon_steps):
        before = (plant.time_s, plant.v_true_volt, m.v_volt)
        i = ctrl(m)["current_a"]
        m = plant.step(i)
        rows.append(before + (i,))
    a = np.array(rows)
    for k, col in enumerate(["time_s", "v_true_V", "v_meas_V", "current_A"]):
        assert np.array_equal(a[:, k], ref.trace[col]), col
    # The same controller in simulate()'s loop: every metric, OV included.
    via = krbms.simulate("RW9", sc, controller=krbms.Controller(method, "RW9", sc), seed=7, label=method)
    assert via.metrics == ref.metrics
    # The configuration matters here: with the nominal sensor model the currents are others.
    nominal = krbms.simulate("RW9", sc, controller=krbms.Controller(method, "RW9", sc.replace(noise_known=False)),
                             seed=7, label=method)
    assert not np.array_equal(nominal.trace["current_A"], ref.trace["current_A"])
