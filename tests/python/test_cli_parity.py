"""krbms.simulate gives exactly the metrics of `krbms simulate ... --json`."""
import csv

import numpy as np
import pytest

import krbms
from conftest import cli_json, run_cli

# (CLI arguments, the same request in Python)
CASES = [
    (["--cell", "RW9", "--scenario", "S5", "--method", "kr", "--seed", "0"],
     dict(cell="RW9", scenario="S5", method="kr", seed=0)),
    (["--cell", "RW3", "--scenario", "S3", "--method", "konly", "--seed", "7"],
     dict(cell="RW3", scenario="S3", method="konly", seed=7)),
    (["--cell", "RW20", "--scenario", "S1", "--method", "cccv", "--base-seed", "3", "--trial", "2"],
     dict(cell="RW20", scenario="S1", method="cccv", base_seed=3, trial=2)),
    (["--cell", "RW13", "--scenario", "S5", "--method", "mpc", "--mpc-gain", "0.5", "--mpc-rate", "0.2"],
     dict(cell="RW13", scenario="S5", method="mpc", mpc_gain=0.5, mpc_rate=0.2)),
    (["--cell", "RW9", "--scenario", "S1", "--method", "recommended", "--seed", "12345678901234567890"],
     dict(cell="RW9", scenario="S1", method="recommended", seed=12345678901234567890)),
    (["--cell", "RW9", "--scenario", "S5", "--method", "oracle"],
     dict(cell="RW9", scenario="S5", method="oracle")),
    (["--cell", "RW3", "--scenario", "S5", "--method", "kr_linear", "--float", "--seed", "1"],
     dict(cell="RW3", scenario="S5", method="kr_linear", float32=True, seed=1)),
    (["--cell", "RW9", "--scenario", "S5", "--method", "kr", "--lambda", "1.0", "--kr-raw-ik", "--cccv-gain", "9"],
     dict(cell="RW9", scenario="S5", method="kr", ridge_lambda=1.0, kr_raw_ik=True, cccv_gain=9.0)),
    (["--cell", "RW20", "--scenario", "S3", "--method", "kr_gated", "--soh", "0.9", "--ambient-c", "10",
      "--mismatch", "0.2", "--c-rate", "0.7", "--soc0", "0.3", "--horizon-s", "3000", "--noise-scale", "2",
      "--drift", "0.3"],
     dict(cell="RW20", scenario=krbms.Scenario("S3", soh=0.9, t_amb_c=10, mismatch=0.2, c_rate=0.7, soc0=0.3,
                                                horizon_s=3000, noise_scale=2, r0_drift_frac=0.3),
          method="kr_gated")),
]


@pytest.mark.parametrize("args,kw", CASES, ids=[" ".join(a[:6]) for a, _ in CASES])
def test_simulate_metrics_equal_the_cli(args, kw):
    expected = cli_json(*args)
    got = krbms.simulate(**kw, trace=False).metrics
    assert set(got) == set(expected)
    for k, v in expected.items():
        assert got[k] == v, k  # exact: JSON doubles round-trip
        assert type(got[k]) is type(v) or isinstance(v, float), k
    assert got["steps"] > 0


def test_cell_and_scenario_files_equal_the_cli(tmp_path):
    cell_file = tmp_path / "rw3.toml"
    run_cli("cell", "RW3", "--out", cell_file)
    text = cell_file.read_text().replace('name = "RW3"', 'name = "mine"')
    r0 = krbms.Cell("RW3").r0_ohm * 1.1  # a changed resistance: the file cell differs from the built-in
    lines = [f"r0_ohm = {r0!r}" if ln.startswith("r0_ohm") else ln for ln in text.splitlines()]
    cell_file.write_text("\n".join(lines) + "\n")
    scen_file = tmp_path / "s.toml"
    scen_file.write_text('base = "S5"\nid = "S5-cold"\nt_amb_c = 10.0\nbelief = "true_condition"\n'
                         'c_rate_base = "aged"\nhorizon_s = 4000\n')
    expected = cli_json("--cell-file", cell_file, "--scenario-file", scen_file, "--method", "kof", "--seed", "5")
    cell, sc = krbms.Cell.from_toml(str(cell_file)), krbms.Scenario.from_toml(str(scen_file))
    assert cell.name == "mine" and cell.r0_ohm == r0 and sc.id == "S5-cold" and sc.belief == "true_condition"
    got = krbms.simulate(cell, sc, "kof", seed=5).metrics
    assert got == expected
    assert got != krbms.simulate("RW3", sc, "kof", seed=5).metrics


def test_trace_equals_the_cli_trace_csv(tmp_path):
    out = tmp_path / "trace.csv"
    run_cli("simulate", "--cell", "RW9", "--scenario", "S5", "--method", "kr", "--seed", "2", "--trace", out)
    with open(out) as f:
        rows = list(csv.reader(f))
    # An empty field: a quantity the controller does not estimate (NaN in Python).
    header = rows[0]
    data = np.array([[float(x) if x else np.nan for x in r] for r in rows[1:]])
    tr = krbms.simulate("RW9", "S5", "kr", seed=2).trace
    assert list(tr) == header
    for k, col in enumerate(header):
        want = np.uint32 if col == "flags" else np.float64
        assert tr[col].dtype == want and tr[col].shape == (len(data),), col
        # the CSV's 4 and 6 decimals; the estimates' 9 significant digits
        tol = 5.01e-5 if col == "temp_C" else 5.01e-7 if not col.startswith("est_") else 1e-9
        np.testing.assert_allclose(tr[col], data[:, k], rtol=1e-8, atol=tol, err_msg=col)
    # K-R estimates SOC and the RC voltages with its observer, no resistance, no offset, no gate.
    assert np.isfinite(tr["est_soc"]).all() and np.isnan(tr["est_r0_ohm"]).all() and np.isnan(tr["est_gate"]).all()


def test_trace_is_consistent_with_the_metrics():
    r = krbms.simulate("RW13", "S3", "kr", seed=8)
    tr, m = r.trace, r.metrics
    assert np.array_equal(tr["time_s"], np.arange(m["steps"], dtype=float))
    # throughput = sum(I dt) / 3600 with dt = 1 s
    assert np.sum(tr["current_A"]) / 3600 == pytest.approx(m["throughput_ah"], rel=1e-12)
    assert m["max_abs_r_a"] == np.max(np.abs(tr["r_A"])) and m["mean_abs_r_a"] == pytest.approx(np.mean(np.abs(tr["r_A"])))
    # OV is the peak of V_true above 4.2 V at the interval ends: at least what the step starts show.
    assert m["ov_mV"] >= (np.max(tr["v_true_V"]) - 4.2) * 1000 - 1e-9
    assert m["peak_temp_c"] >= np.max(tr["temp_C"])
    # t80 lies in the step where the true SOC crosses 0.8.
    n = int(np.argmax(tr["soc_true"] >= 0.8))
    assert tr["time_s"][n - 1] <= m["t80_s"] <= tr["time_s"][n]


def test_same_seed_is_bit_identical_and_seeds_differ():
    a, b = krbms.simulate("RW9", "S5", "kr", seed=3), krbms.simulate("RW9", "S5", "kr", seed=3)
    c = krbms.simulate("RW9", "S5", "kr", seed=4)
    assert a.metrics == b.metrics and all(np.array_equal(a.trace[k], b.trace[k], equal_nan=True) for k in a.trace)
    assert not np.array_equal(a.trace["v_meas_V"], c.trace["v_meas_V"])
    # Default seed: the trial schedule, as in the CLI.
    assert krbms.simulate("RW9", "S5", "kr", trace=False).metrics["seed"] == krbms.trial_seed(0, "RW9", "S5", 0)
    assert krbms.simulate("RW9", "S5", "kr", trace=False).trace is None
