"""krbms.Protocol: PyBaMM's Experiment phrasing parsed and run (docs/protocols.md)."""
import json
import math

import numpy as np
import pytest

import krbms
from conftest import run_cli


def test_parses_the_pybamm_phrasing_from_a_string_or_a_list():
    text = "Charge at 1C until 4.2 V; Hold at 4.2 V until C/20; Rest for 10 minutes"
    p = krbms.Protocol(text)
    q = krbms.Protocol(["Charge at 1C until 4.2 V", "Hold at 4.2 V until C/20", "Rest for 10 minutes"])
    assert len(p) == 3 and p.steps == q.steps and str(p) == text
    cc, cv, rest = p.steps
    assert (cc["kind"], cc["set"], cc["value"]) == ("charge", "c_rate", 1.0)
    assert cc["until"] == [{"quantity": "voltage_V", "compare": ">=", "value": 4.2, "text": "4.2 V"}]
    assert (cv["kind"], cv["value"]) == ("hold", 4.2)
    assert cv["until"][0]["quantity"] == "c_rate" and cv["until"][0]["value"] == pytest.approx(0.05)
    assert rest["until"][0] == {"quantity": "time_s", "compare": ">=", "value": 600.0, "text": "for 10 minutes"}


def test_a_misspelt_word_raises_input_error_quoting_it():
    with pytest.raises(krbms.InputError, match="'Chrage'"):
        krbms.Protocol("Chrage at 1C until 4.2 V")
    with pytest.raises(krbms.InputError, match="'minuts'"):
        krbms.Protocol(["Rest for 10 minuts"])
    with pytest.raises(TypeError):
        krbms.Protocol(42)


def test_charge_hold_rest_physics_from_the_trace():
    p = krbms.Protocol("Charge at 1C until 4.2 V; Hold at 4.2 V until C/20; Rest for 10 minutes")
    r = p.run("RW9", "S1", seed=3)
    t = r.trace
    step, i, v = t["step"], t["current_A"], t["v_true_V"]
    dt = 1.0
    one_c = krbms.Cell("RW9").q_fresh_ah
    # CC: 1 C throughout; its charge is the integral of the trace's current.
    assert np.all(i[step == 0] == pytest.approx(one_c))
    assert r.steps[0]["charge_ah"] == pytest.approx(i[step == 0].sum() * dt / 3600, abs=1e-12)
    assert np.all(t["v_meas_V"][step == 0][1:] < 4.2) and r.steps[0]["end_v_meas_V"] >= 4.2
    # CV: the true voltage at 4.20 V; ends once the measured current is below C/20.
    assert np.abs(v[step == 1][1:] - 4.2).max() < 1e-6
    assert abs(r.steps[1]["end_i_meas_A"]) < one_c / 20 and r.steps[1]["end_reason"] == "until C/20"
    # Rest: no current, the voltage falls monotonically.
    assert np.all(i[step == 2] == 0.0) and np.all(np.diff(v[step == 2][1:]) <= 0)


def test_pybamm_sign_negates_the_trace_currents():
    p = krbms.Protocol("Discharge at 1 A for 1 minute")
    k = p.run("RW9", "S1", seed=1).trace
    y = p.run("RW9", "S1", seed=1, sign="pybamm").trace
    assert np.all(k["current_A"] == -1.0)
    np.testing.assert_array_equal(y["current_A_discharge_positive"], -k["current_A"])


def test_controller_step_is_simulate_and_the_cli_agrees():
    p = krbms.Protocol("Charge with kr until 80 % SOC")
    r = p.run("RW9", "S5", seed=9)
    s = krbms.simulate("RW9", "S5", "kr", seed=9)
    assert r.records[0] == s.metrics
    out = json.loads(run_cli("simulate", "--protocol", "Charge with kr until 80 % SOC", "--seed", "9", "--json").stdout)
    assert out["steps"][0]["record"]["t80_s"] == s.metrics["t80_s"]
    assert out["steps"][0]["end_reason"] == r.steps[0]["end_reason"] == "stop rule"


def test_grid_takes_a_protocol_as_text_or_object():
    kw = dict(cells=["RW9"], scenarios=["S3"], methods=["konly", "kdo"], trials=2, tune_mpc=False, dataframe=False)
    plain = krbms.grid(**kw).runs
    by_text = krbms.grid(protocol="Charge with kdo until 80 % SOC", **kw).runs
    by_object = krbms.grid(protocol=krbms.Protocol(["Charge with kdo until 80 % SOC"]), **kw).runs
    # The one controller step runs each grid method (its name in the step only labels it): the plain grid's runs.
    assert by_text == by_object == plain and len(plain) == 4
    with pytest.raises(krbms.InputError, match="Chrage"):
        krbms.grid(protocol="Chrage with kdo until 80 % SOC", **kw)
    with pytest.raises(TypeError):
        krbms.grid(protocol=3, **kw)


def test_repeat_with_ageing_in_python_and_the_cli():
    text = "Repeat 3 times with ageing 1 % SOH per cycle: Charge at 1 A for 10 minutes; Rest for 1 minute; End repeat"
    p = krbms.Protocol(text.split("; "))  # a list of steps: the header and 'End repeat' are items too
    assert str(p) == text and len(p) == 6
    assert [s["cycle"] for s in p.steps] == [1, 1, 2, 2, 3, 3]
    r = p.run("RW9", "S1", seed=5)
    soh0 = krbms.Scenario("S1").soh
    assert [s["cycle"] for s in r.steps] == [1, 1, 2, 2, 3, 3]
    assert [round(s["soh"], 12) for s in r.steps] == [round(soh0 - 0.01 * (k // 2), 12) for k in range(6)]
    assert math.isclose(r.final_soh, soh0 - 0.03, abs_tol=1e-12)
    out = json.loads(run_cli("simulate", "--protocol", text, "--scenario", "S1", "--seed", "5", "--json").stdout)
    assert [s["cycle"] for s in out["steps"]] == [1, 1, 2, 2, 3, 3]
    assert [s["soh"] for s in out["steps"]] == [s["soh"] for s in r.steps]
    assert out["final_soh"] == r.final_soh
    table = run_cli("simulate", "--protocol", text, "--scenario", "S1", "--seed", "5").stdout
    assert "cycle    SOH as written" in table and "SOH 1.0000 at the start, 0.9700 after the last step" in table
    # Without a Repeat the JSON has neither key.
    plain = json.loads(run_cli("simulate", "--protocol", "Rest for 2 s", "--json").stdout)
    assert "final_soh" not in plain and "cycle" not in plain["steps"][0]
    err = run_cli("simulate", "--protocol", "Repeat 0 times: Rest for 1 s", check=False)
    assert err.returncode == 3 and "whole number from 1 to 100000" in err.stderr
