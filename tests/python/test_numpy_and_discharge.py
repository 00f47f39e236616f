"""NumPy scalars as arguments, the vectorised Cell.ocv / EcmModel.ocv, and
Plant discharge (issue 18, docs/python.md)."""
import math

import numpy as np
import pytest

import krbms


# ---- NumPy integer and float scalars wherever ints and floats are taken

@pytest.mark.parametrize("itype", [np.int64, np.int32, np.uint64, np.uint8])
def test_numpy_integers_are_ints_for_trial_seed_and_base_seed(itype):
    ref = krbms.simulate("RW9", "S5", "kdo", trial=3, base_seed=7, trace=False)
    got = krbms.simulate("RW9", "S5", "kdo", trial=itype(3), base_seed=itype(7), trace=False)
    assert got.metrics == ref.metrics
    assert krbms.simulate("RW9", "S5", "cccv", seed=itype(5), trace=False).metrics["seed"] == 5
    assert krbms.trial_seed(itype(7), "RW9", "S5", itype(3)) == krbms.trial_seed(7, "RW9", "S5", 3)


def test_numpy_scalars_in_grid_method_params_scenario_and_plant():
    ref = krbms.grid(["RW9"], ["S5"], ["kr"], trials=2, base_seed=1, kr_window=30, kr_lambda=0.5, dataframe=False)
    got = krbms.grid(["RW9"], ["S5"], ["kr"], trials=np.int64(2), base_seed=np.uint32(1),
                     kr_window=np.int16(30), kr_lambda=np.float32(0.5), dataframe=False)
    assert got.runs == ref.runs
    # A NumPy float where a float is taken: the same scenario as with the Python float.
    assert krbms.Scenario(soh=np.float64(0.9), t_amb_c=np.int64(5)) == krbms.Scenario(soh=0.9, t_amb_c=5.0)
    p, q = krbms.Plant("RW9", "S5", seed=np.int64(4)), krbms.Plant("RW9", "S5", seed=4)
    assert p.step(np.float64(1.25)).v_volt == q.step(1.25).v_volt
    assert krbms.Plant("RW9", "S5", trial=np.int8(2)).seed == krbms.Plant("RW9", "S5", trial=2).seed
    assert krbms.Cell("RW9", r0_ohm=np.float64(0.01)) == krbms.Cell("RW9", r0_ohm=0.01)
    m = krbms.Measurement(time_s=np.int64(2), v_volt=np.float64(3.7), i_amp=np.float64(1.5), temp_c=np.int32(25),
                          soc=np.float64(0.5))
    assert (m.time_s, m.v_volt, m.i_amp, m.temp_c, m.soc) == (2.0, 3.7, 1.5, 25.0, 0.5)
    a = krbms.Controller("kr", "RW9", "S5", kr_lambda=np.float64(0.5), kr_window=np.int64(20))
    b = krbms.Controller("kr", "RW9", "S5", kr_lambda=0.5, kr_window=20)
    assert a(m) == b(m)


def test_bools_and_floats_are_still_not_ints():
    for bad in [True, np.bool_(True), 3.0, np.float64(3.0)]:
        with pytest.raises(TypeError, match="trial must be an int"):
            krbms.simulate("RW9", "S5", "cccv", trial=bad, trace=False)
    with pytest.raises(TypeError, match="kr_window must be an int"):
        krbms.method_params(kr_window=np.bool_(True))
    with pytest.raises(TypeError, match="soh must be a number, got bool_"):
        krbms.Scenario(soh=np.bool_(True))
    with pytest.raises(krbms.UsageError, match=r"trial = -1: must be an integer in \[0, 2\*\*64\)"):
        krbms.simulate("RW9", "S5", "cccv", trial=np.int64(-1), trace=False)


# ---- vectorised OCV

def test_cell_ocv_of_an_array_equals_the_scalar_loop():
    cell = krbms.Cell("RW9")
    soc = np.array([[-0.2, 0.0, 0.05, 0.5], [0.731, 1.0, 1.3, np.nan]])
    v = cell.ocv(soc)
    assert isinstance(v, np.ndarray) and v.shape == soc.shape and v.dtype == np.float64
    want = np.array([[cell.ocv(float(x)) for x in row] for row in soc])
    np.testing.assert_array_equal(v, want)  # NaN where the scalar gives NaN, extrapolated ends
    # By hand, inside the table: linear interpolation between two grid points.
    s, y = cell.ocv_soc, cell.ocv_v_volt
    mid = 0.5 * (s[3] + s[4])
    assert cell.ocv(np.array([mid]))[0] == pytest.approx(0.5 * (y[3] + y[4]), rel=1e-12)
    assert cell.ocv([0.2, 0.4]).tolist() == [cell.ocv(0.2), cell.ocv(0.4)]
    assert type(cell.ocv(np.float64(0.5))) is float and cell.ocv(np.float64(0.5)) == cell.ocv(0.5)
    assert type(cell.ocv(np.array(0.5))) is float
    assert cell.ocv(np.arange(3)).tolist() == [cell.ocv(0), cell.ocv(1), cell.ocv(2)]  # integer dtype


def test_model_ocv_of_an_array_equals_the_scalar_loop():
    m = krbms.believed_model("RW9", "S5")
    soc = np.linspace(-0.1, 1.1, 25)
    np.testing.assert_array_equal(m.ocv(soc), [m.ocv(float(x)) for x in soc])


def test_ocv_refuses_what_is_not_numbers():
    cell = krbms.Cell("RW9")
    with pytest.raises(TypeError, match="Cell.ocv: soc must be numbers, got an array of dtype bool"):
        cell.ocv(np.array([True, False]))
    with pytest.raises(TypeError, match=r"Cell.ocv: soc\[1\] must be a number, got str"):
        cell.ocv([0.5, "x"])
    with pytest.raises(TypeError, match="Cell.ocv: soc must be a number, got str"):
        cell.ocv("0.5")


# ---- discharge

def test_charge_only_plant_refuses_a_discharge_current():
    plant = krbms.Plant("RW9", "S5", seed=0)
    assert not plant.allow_discharge
    with pytest.raises(ValueError, match=r"^Plant.step: current = -2 A is a discharge \(krbms: charge positive\), "
                                         r"but this Plant is charge-only.*allow_discharge=True"):
        plant.step(-2.0)
    assert plant.steps_taken == 0 and plant.time_s == 0.0  # nothing applied


def test_discharge_lowers_soc_by_the_coulomb_count():
    plant = krbms.Plant("RW9", "S5", seed=0, allow_discharge=True)
    soc0, q, dt = plant.soc, plant.capacity_ah, plant.scenario.dt_s
    v_rest = plant.v_true_volt
    for _ in range(100):
        m = plant.step(-2.0)
    assert plant.soc == pytest.approx(soc0 - 2.0 * 100 * dt / (3600.0 * q), rel=1e-12)
    assert plant.current_a == -2.0 and m.i_amp == pytest.approx(-2.0, abs=0.1)  # the sensor reads it (noisy)
    # Discharging pulls the terminal voltage below the OCV by I*R0 + the RC voltages.
    r0 = plant.resistances["r0_ohm"]
    assert plant.v_true_volt == pytest.approx(plant.cell.ocv(plant.soc) - 2.0 * r0 + plant.v1_volt + plant.v2_volt,
                                              rel=1e-12)
    assert plant.v_true_volt < v_rest and plant.v1_volt < 0.0
    # Then charging back at +2 A for as long returns to the starting SOC.
    for _ in range(100):
        plant.step(2.0)
    assert plant.soc == pytest.approx(soc0, abs=1e-12)
    assert plant.invalid_current_steps == 0
    with pytest.raises(TypeError, match="allow_discharge must be a bool"):
        krbms.Plant("RW9", "S5", allow_discharge=1)


def test_solid_diffusion_shows_in_the_plant_state_and_relaxes():
    # A cell with solid diffusion (docs/assumptions.md A49): charging puts the
    # surface ahead of the mean, discharging behind it, and the voltage the
    # plant reports carries OCV(surface) - OCV(mean); a paper cell shows none.
    cell = krbms.Cell("RW9", diff_tau_s=1200.0, diff_gain=0.5)
    plant = krbms.Plant(cell, "S1", seed=0, allow_discharge=True)
    for _ in range(300):
        plant.step(1.5)
    assert plant.surface_soc > plant.soc and plant.diff_volt > 0.0
    assert plant.diff_volt == pytest.approx(cell.ocv(plant.surface_soc) - cell.ocv(plant.soc), rel=1e-9)
    assert plant.state["diff_volt"] == plant.diff_volt
    for _ in range(600):
        plant.step(-1.5)
    assert plant.surface_soc < plant.soc and plant.diff_volt < 0.0
    plain = krbms.Plant("RW9", "S1", seed=0)
    for _ in range(50):
        plain.step(1.5)
    assert plain.diff_volt == 0.0 and plain.surface_soc == plain.soc
