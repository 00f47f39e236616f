"""Listings, Cell and Scenario values, the believed model and the example."""
import os
import pathlib
import subprocess
import sys

import pytest

import krbms
from conftest import REPO, run_cli


def cli_listing():
    sections, cur = {}, None
    for line in run_cli("list").stdout.splitlines():
        if line.endswith(":") and not line.startswith(" "):
            cur = sections.setdefault(line[:-1].split()[0], [])  # "cells (--cell NAME, ...):" -> cells
        elif line.strip():
            cur.append(line.split()[0])
    return sections


def test_listings_equal_krbms_list():
    s = cli_listing()
    # krbms list: the four cells of each set (paper-fit, literature), then RW26; the scenarios of each set.
    assert krbms.cells() == ["RW9", "RW3", "RW20", "RW13"]
    assert s["cells"] == krbms.cells() * 2 + ["RW26"]
    assert krbms.scenarios() == ["S1", "S3", "S5"]
    assert s["scenarios"] == krbms.scenarios() * 2
    assert krbms.methods() == s["methods"]
    info = krbms.method_info("recommended")
    assert info["label"] == "K-AD (recommended)" and info["needs_plant"] is False
    assert krbms.method_info("oracle")["needs_plant"] is True


def test_builtin_scenarios_are_the_spec_table():
    # spec 4 (README): ambient, SOH, mismatch, CC target; the paper's protocol (paper-results.md):
    # SOC 0.1, a 1.5 C ceiling for every controller but CC-CV, a 4 h cap; the fixed-window set:
    # SOC 0.2, ceiling = CC target, windows 2 h, 3 h, 2 h.
    want = {"S1": (25.0, 1.00, 0.15, 1.0, 7200.0), "S3": (5.0, 1.00, 0.25, 0.5, 10800.0),
            "S5": (25.0, 0.80, 0.35, 1.0, 7200.0)}
    for sid, (t, soh, mm, c, h) in want.items():
        s = krbms.Scenario(sid)
        assert (s.id, s.t_amb_c, s.soh, s.mismatch, s.c_rate, s.horizon_s) == (sid, t, soh, mm, c, 14400.0)
        assert (s.soc0, s.i_max_c_rate, s.stop_soc, s.dt_s, s.noise_scale) == (0.1, 1.5, 0.8, 1.0, 1.0)
        f = krbms.Scenario(sid, scenario_set="fixed-window")
        assert (f.c_rate, f.i_max_c_rate, f.horizon_s, f.soc0) == (c, c, h, 0.2)


def test_cell_toml_round_trip_matches_the_cli(tmp_path):
    assert krbms.Cell("RW9").to_toml() == run_cli("cell", "RW9").stdout
    f = tmp_path / "rw13.toml"
    run_cli("cell", "RW13", "--out", f)
    c = krbms.Cell.from_toml(str(f))
    assert c == krbms.Cell("RW13") and c.to_dict() == krbms.Cell("RW13").to_dict()
    assert c != krbms.Cell("RW9")
    assert krbms.Cell.from_toml_string(c.to_toml()) == c


def test_values_are_immutable_and_replace_validates():
    s = krbms.Scenario("S5")
    t = s.replace(soh=0.7, id="S5b")
    assert (s.soh, t.soh, t.id, t.mismatch) == (0.8, 0.7, "S5b", s.mismatch)
    with pytest.raises(AttributeError):
        s.soh = 0.9
    c = krbms.Cell("RW9", r0_ohm=0.05, name="RW9-hot")
    assert (c.r0_ohm, c.name, c.q_fresh_ah) == (0.05, "RW9-hot", krbms.Cell("RW9").q_fresh_ah)
    custom = krbms.Scenario(t_amb_c=0.0, soh=0.9)
    assert custom.id == "custom" and custom.mismatch == 0.15  # defaults of a scenario file without base
    before = c.ocv_v_volt[0]
    ocv = c.ocv_v_volt
    ocv[0] = 0.0  # a copy: the cell is unchanged
    assert c.ocv_v_volt[0] == before > 2.0


def test_believed_model_and_context_follow_the_documented_rules():
    # README: believed resistances = (1 - mismatch) x true reference (fresh, T_ref); 1 C = Q_fresh.
    cell, sc = krbms.Cell("RW3"), krbms.Scenario("S5")
    m, ctx = krbms.believed_model(cell, sc), krbms.charge_context(cell, sc)
    for k in ["r0_ohm", "r1_ohm", "r2_ohm"]:
        assert getattr(m, k) == pytest.approx(getattr(cell, k) * (1 - sc.mismatch), rel=1e-15)
    assert (m.c1_farad, m.c2_farad, m.q_ah) == (cell.c1_farad, cell.c2_farad, cell.q_fresh_ah)
    assert list(m.ocv_soc) == list(cell.ocv_soc) and m.ocv(0.5) == pytest.approx(cell.ocv(0.5), rel=1e-15)
    assert (ctx.v_target_volt, ctx.i_max_amp, ctx.dt_s, ctx.soh_est) == (4.2, sc.i_max_c_rate * cell.q_fresh_ah, 1.0, 0.8)
    assert krbms.charge_context(cell, sc, method="cccv").i_max_amp == sc.c_rate * cell.q_fresh_ah
    assert krbms.charge_context(cell, sc.replace(c_rate_base="aged")).i_max_amp == pytest.approx(
        sc.i_max_c_rate * cell.q_fresh_ah * sc.soh)


def test_controller_steps_and_counts():
    c = krbms.Controller("kr", "RW9", "S5")
    out = c.step(krbms.Measurement(time_s=0, v_volt=3.7, i_amp=0, temp_c=25, soc=0.2))
    assert set(out) == {"current_a", "i_k_a", "r_a", "ek_v", "soc_obs", "flags"}
    assert 0 < out["current_a"] <= krbms.charge_context("RW9", "S5").i_max_amp
    bad = c.step(krbms.Measurement(time_s=1, v_volt=float("nan"), soc=0.2))
    assert bad["current_a"] == 0.0 and bad["flags"] & 1
    assert c.counters() == {"steps": 2, "refits": 0, "refit_failures": 0, "bad_inputs": 1}
    c.reset()
    assert c.counters()["steps"] == 0


def test_the_example_runs_without_plotting(tmp_path):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p))
    p = subprocess.run([sys.executable, str(REPO / "examples" / "python" / "compare_kr.py"), "--no-plot"],
                       capture_output=True, text=True, timeout=120, env=env, cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert "K-R" in p.stdout and "python" in p.stdout


def test_cells_and_scenarios_pickle():
    import pickle

    for v in [krbms.Cell("RW20", r0_ohm=0.04), krbms.Scenario("S3", soh=0.9, belief="true_condition")]:
        w = pickle.loads(pickle.dumps(v))
        assert w == v and type(w) is type(v)


def student_t_p_df4(t):
    """Two-sided p of Student t with 4 degrees of freedom in closed form: p = I_x(2, 1/2) with
    x = 4 / (4 + t^2), and I_x(2, 1/2) = 1 - 1.5 sqrt(1 - x) + 0.5 (1 - x)^1.5 (the beta integral done by hand)."""
    w = 1 - 4 / (4 + t * t)
    return 1 - 1.5 * w ** 0.5 + 0.5 * w ** 1.5


def test_paired_t_test_by_hand():
    a, b = [1, 2, 3, 4, 5], [0, 1, 1, 2, 2]
    t = krbms.paired_t_test(a, b)
    # d = 1 1 2 2 3: mean 1.8, sd sqrt(0.7), t = 1.8 / (sd / sqrt 5), d_z = 1.8 / sd
    sd = 0.7 ** 0.5
    assert (t["n"], t["mean_a"], t["mean_b"]) == (5, 3.0, 1.2)
    assert t["mean_diff"] == pytest.approx(1.8) and t["sd_diff"] == pytest.approx(sd)
    assert t["t"] == pytest.approx(1.8 / (sd / 5 ** 0.5)) and t["cohen_d"] == pytest.approx(1.8 / sd)
    assert t["p"] == pytest.approx(student_t_p_df4(t["t"]), rel=1e-9)
    assert t["rel_change_pct"] == pytest.approx(150.0)
    same = krbms.paired_t_test([1.0, 2.0], [1.0, 2.0])
    assert (same["t"], same["p"], same["cohen_d"]) == (0.0, 1.0, 0.0)
    with pytest.raises(krbms.UsageError, match="a has 2 values but b has 1"):
        krbms.paired_t_test([1, 2], [1])


def test_python_controller_runs_pair_with_the_grid_trials():
    # A controller compared over trials as the grid does: trial k reads the noise of the grid's trial k.
    from konly_reference import PyKOnly

    sc = krbms.Scenario("S5", horizon_s=2400)
    g = krbms.grid(["RW9"], [sc], ["kr", "konly"], trials=4, dataframe=False)
    ctrl = PyKOnly(krbms.believed_model("RW9", sc), krbms.charge_context("RW9", sc))
    mine = [krbms.simulate("RW9", sc, controller=ctrl, trial=k, trace=False).metrics["ov_mV"] for k in range(4)]
    kr = [r["ov_mV"] for r in sorted(g.runs, key=lambda r: r["trial"]) if r["method"] == "kr"]
    row = next(t for t in g.tests if t["method_b"] == "konly" and t["metric"] == "ov_mV")
    got = krbms.paired_t_test(kr, mine)
    assert got == {k: row[k] for k in got}  # the Python K-only is the built-in one: the grid's row exactly
