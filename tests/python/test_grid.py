"""krbms.grid gives the runs, paired tests and summary of `krbms grid`."""
import csv
import json
import math

import pytest

import krbms
from conftest import run_cli


def read_csv(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def same_value(py, text):
    if isinstance(py, str):
        return py == text
    if isinstance(py, bool):
        return float(py) == float(text)
    if isinstance(py, int):
        return py == int(text)
    if text in ("nan", "inf", "-inf"):
        return math.isnan(py) if text == "nan" else py == float(text)
    return py == float(text)  # %.17g round-trips exactly


def assert_rows_equal(py_rows, csv_rows):
    assert len(py_rows) == len(csv_rows) > 0
    for p, c in zip(py_rows, csv_rows):
        assert list(p) == list(c)
        for k in c:
            assert same_value(p[k], c[k]), (k, p[k], c[k])


def test_grid_equals_the_cli_grid(tmp_path):
    out = tmp_path / "g"
    run_cli("grid", "--cells", "RW9,RW3", "--scenarios", "S5,S1", "--methods", "konly,kr,cccv", "--trials", "3",
            "--seed", "4", "--compare", "konly:cccv", "--out", out)
    g = krbms.grid(["RW9", "RW3"], ["S5", "S1"], ["konly", "kr", "cccv"], trials=3, base_seed=4,
                   compare=["konly:cccv"], dataframe=False)
    assert_rows_equal(g.runs, read_csv(out / "runs.csv"))
    assert_rows_equal(g.tests, read_csv(out / "tests.csv"))
    assert_rows_equal(g.summary, read_csv(out / "summary.csv"))
    assert len(g.runs) == 2 * 2 * 3 * 3
    # K-R against each other method, then the extra pair; 6 metrics each.
    pairs = {(t["method_a"], t["method_b"]) for t in g.tests}
    assert pairs == {("kr", "konly"), ("kr", "cccv"), ("konly", "cccv")}
    assert g.mpc_tuning["tuned"] is False


def test_grid_with_mpc_tunes_like_the_cli(tmp_path):
    out = tmp_path / "g"
    run_cli("grid", "--cells", "RW20", "--scenarios", "S5", "--methods", "mpc,kr", "--trials", "2",
            "--heldout-trials", "1", "--out", out)
    g = krbms.grid(["RW20"], ["S5"], ["mpc", "kr"], trials=2, heldout_trials=1, dataframe=False)
    cfg = json.loads((out / "grid.json").read_text())["config"]["mpc_tuning"]
    for k in ["tuned", "gain", "rate_limit_a_per_s", "feasible", "s1_ov_mV", "s1_t80_s", "cccv_t80_s",
              "heldout_base_seed", "heldout_trials"]:
        assert g.mpc_tuning[k] == cfg[k], k
    assert g.mpc_tuning["tuned"] is True
    assert_rows_equal(g.runs, read_csv(out / "runs.csv"))


def test_the_jobs_grid_request_through_python_and_the_cli(tmp_path):
    # The request of tests/jobs_test.cpp JobsGrid.TheCliGridIsTheJob (C++ job vs CLI): the three front
    # ends give the same runs, paired tests and MPC tuning.
    out = tmp_path / "g"
    run_cli("grid", "--cells", "RW20,RW9", "--scenarios", "S5", "--methods", "mpc,kr,konly", "--trials", "2",
            "--seed", "3", "--heldout-trials", "1", "--compare", "konly:mpc", "--out", out)
    g = krbms.grid(["RW20", "RW9"], ["S5"], ["mpc", "kr", "konly"], trials=2, base_seed=3, heldout_trials=1,
                   compare=[("konly", "mpc")], dataframe=False)
    assert_rows_equal(g.runs, read_csv(out / "runs.csv"))
    assert_rows_equal(g.tests, read_csv(out / "tests.csv"))
    cfg = json.loads((out / "grid.json").read_text())["config"]
    assert g.mpc_tuning["tuned"] is True
    assert g.mpc_tuning["gain"] == cfg["mpc_tuning"]["gain"] == cfg["params"]["mpc_gain"]
    assert g.mpc_tuning["rate_limit_a_per_s"] == cfg["params"]["mpc_rate_limit_a_per_s"]
    # Given values are used as given, by both.
    given = krbms.grid(["RW9"], ["S5"], ["mpc"], trials=1, mpc_gain=0.4, dataframe=False)
    assert given.mpc_tuning["tuned"] is False and given.mpc_tuning["gain"] == 0.4
    with pytest.raises(krbms.UsageError, match="^compare 'konly': expected A:B$"):
        krbms.grid(["RW9"], ["S5"], ["konly"], trials=1, compare=["konly"])


def test_grid_rows_equal_simulate_and_do_not_depend_on_threads():
    a = krbms.grid(["RW9"], [krbms.Scenario("S3", horizon_s=2000)], ["kr", "konly"], trials=3, threads=1,
                   dataframe=False)
    b = krbms.grid(["RW9"], [krbms.Scenario("S3", horizon_s=2000)], ["kr", "konly"], trials=3, threads=2,
                   dataframe=False)
    assert a.runs == b.runs
    r = krbms.simulate("RW9", krbms.Scenario("S3", horizon_s=2000), "konly", trial=2, trace=False).metrics
    assert [x for x in a.runs if x["method"] == "konly" and x["trial"] == 2] == [r]


def test_progress_is_called_and_its_errors_stop_the_grid():
    seen = []
    krbms.grid(["RW9"], ["S5"], ["konly"], trials=2, dataframe=False,
               progress=lambda done, total, stage: seen.append((done, total, stage)))
    assert seen[-1] == (2, 2, "grid")

    def boom(done, total, stage):
        raise RuntimeError("stop here")

    with pytest.raises(RuntimeError, match="stop here"):
        krbms.grid(["RW9"], ["S5"], ["konly"], trials=4, dataframe=False, progress=boom)


def test_grid_errors_have_the_cli_messages():
    with pytest.raises(krbms.UsageError, match="^unknown method 'x' "):
        krbms.grid(["RW9"], ["S5"], ["x"], trials=1)
    with pytest.raises(krbms.UsageError, match="^grid: cell 'RW9' given twice$"):
        krbms.grid(["RW9", "RW9"], ["S5"], ["kr"], trials=1)
    with pytest.raises(krbms.UsageError, match="^grid: no methods$"):
        krbms.grid(["RW9"], ["S5"], [], trials=1)
    with pytest.raises(TypeError, match="cells must be a list"):
        krbms.grid("RW9", ["S5"], ["kr"], trials=1)


def test_dataframes_when_pandas_is_importable():
    try:
        import pandas as pd
    except ImportError:
        with pytest.raises(ImportError):
            krbms.grid(["RW9"], ["S5"], ["konly"], trials=1, dataframe=True)
        g = krbms.grid(["RW9"], ["S5"], ["konly"], trials=1)
        assert isinstance(g.runs, list) and isinstance(g.runs[0], dict)
        return
    g = krbms.grid(["RW9"], ["S5"], ["konly", "kr"], trials=2)
    assert isinstance(g.runs, pd.DataFrame) and isinstance(g.tests, pd.DataFrame)
    assert list(g.runs.columns) == ["cell", "scenario", "method", "trial", "seed"] + krbms.metric_names()
    lists = krbms.grid(["RW9"], ["S5"], ["konly", "kr"], trials=2, dataframe=False)
    assert g.runs.to_dict("records") == lists.runs


def test_ctrl_c_stops_a_running_grid():
    import os
    import signal
    import threading
    import time

    timer = threading.Timer(0.3, os.kill, (os.getpid(), signal.SIGINT))
    t0 = time.monotonic()
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            krbms.grid(None, None, ["kr"], trials=500, tune_mpc=False, dataframe=False)  # tens of seconds
    finally:
        timer.cancel()
    assert time.monotonic() - t0 < 5.0
