"""to_pandas() and plot() on SimResult, ProtocolResult and GridResult (issue 30 item 10).

The frames must hold exactly the arrays and rows the results hold (units in the
column names), the figures must draw exactly the trace's values and the grid's
means (recomputed here from the runs, not read back from the summary), and a
missing pandas or matplotlib must give an ImportError naming the Debian package.
"""
import math
import re
import sys

import numpy as np
import pytest

import krbms

# Column names carry their unit as a suffix; these are dimensionless by nature.
UNIT = re.compile(r"_(s|V|A|C|ohm|Ah|mV|discharge_positive)$")
UNITLESS = {"soc_true", "soc_obs", "soc_meas", "est_soc", "est_gate", "flags", "step"}


@pytest.fixture(scope="module")
def charge():
    return krbms.simulate("RW9", "S5", "kr", seed=4)


@pytest.fixture(scope="module")
def small_grid():
    return krbms.grid(["RW9", "RW3"], ["S1", "S5"], ["konly", "kr"], trials=4, tune_mpc=False, dataframe=False)


def block(monkeypatch, *names):
    """Makes `import name` fail in this test, whether or not the package is installed."""
    for n in names:
        for loaded in [m for m in sys.modules if m == n or m.startswith(n + ".")]:
            monkeypatch.delitem(sys.modules, loaded)
        monkeypatch.setitem(sys.modules, n, None)


pd = pytest.importorskip("pandas")


def test_sim_to_pandas_is_the_trace_with_units_in_the_names(charge):
    df = charge.to_pandas()
    assert list(df.columns) == list(charge.trace)
    assert len(df) == charge.metrics["steps"] == len(charge.trace["time_s"])
    for name in df.columns:
        assert name in UNITLESS or UNIT.search(name), f"column {name} names no unit"
        np.testing.assert_array_equal(df[name].to_numpy(), charge.trace[name])
    assert df["flags"].dtype == np.uint32
    assert df.attrs == charge.metrics
    # The frame is a copy: changing it leaves the result alone.
    df.loc[0, "v_true_V"] = -1.0
    assert charge.trace["v_true_V"][0] != -1.0


def test_sim_to_pandas_without_a_trace_or_pandas_says_why(charge, monkeypatch):
    r = krbms.simulate("RW9", "S5", "kr", seed=4, trace=False)
    with pytest.raises(ValueError, match="trace=False"):
        r.to_pandas()
    block(monkeypatch, "pandas")
    with pytest.raises(ImportError, match="python3-pandas"):
        charge.to_pandas()


def test_protocol_to_pandas():
    p = krbms.Protocol("Charge at 1C until 4.2 V; Rest for 2 minutes")
    r = p.run("RW9", "S1", seed=2)
    df = r.to_pandas()
    assert list(df.columns) == list(r.trace)
    for name in df.columns:
        assert name in UNITLESS or UNIT.search(name), name
        np.testing.assert_array_equal(df[name].to_numpy(), r.trace[name])
    assert sorted(set(df["step"])) == [0, 1]
    assert df.attrs == {"seed": r.seed}


def test_grid_to_pandas_holds_every_table(small_grid):
    runs = small_grid.to_pandas()
    assert isinstance(runs, pd.DataFrame) and len(runs) == len(small_grid.runs) == 2 * 2 * 2 * 4
    assert runs.to_dict("records") == small_grid.runs
    for table in ("tests", "summary"):
        got, want = small_grid.to_pandas(table).to_dict("records"), getattr(small_grid, table)
        assert len(got) == len(want) > 0
        for g, w in zip(got, want):
            assert g.keys() == w.keys()
            assert all(g[k] == w[k] or (isinstance(w[k], float) and math.isnan(w[k]) and math.isnan(g[k]))
                       for k in w), (g, w)
    with pytest.raises(ValueError, match="runs, tests, summary"):
        small_grid.to_pandas("run")
    # Built as DataFrames, the same values.
    g = krbms.grid(["RW9"], ["S5"], ["konly", "kr"], trials=2, tune_mpc=False, dataframe=True)
    assert g.to_pandas().equals(g.runs) and g.to_pandas() is not g.runs


def test_plot_without_matplotlib_names_the_package(charge, small_grid, monkeypatch):
    block(monkeypatch, "matplotlib")
    with pytest.raises(ImportError, match="python3-matplotlib"):
        charge.plot()
    with pytest.raises(ImportError, match="python3-matplotlib"):
        small_grid.plot()


def test_grid_plot_refuses_an_unknown_metric(small_grid):
    with pytest.raises(ValueError, match="no metric 'ov'.*ov_mV"):
        small_grid.plot("ov")


@pytest.fixture
def plt():
    mpl = pytest.importorskip("matplotlib")
    mpl.use("Agg")
    import matplotlib.pyplot as plt
    yield plt
    plt.close("all")


def test_sim_plot_draws_the_trace(charge, plt, tmp_path):
    out = tmp_path / "charge.png"
    fig = charge.plot(path=out)
    av, ai = fig.axes
    lines = {ln.get_label(): ln for ln in av.get_lines()}
    np.testing.assert_array_equal(lines["true V [V]"].get_ydata(), charge.trace["v_true_V"])
    np.testing.assert_array_equal(lines["measured V [V]"].get_ydata(), charge.trace["v_meas_V"])
    assert list(lines["limit 4.20 V"].get_ydata()) == [4.2, 4.2]
    cur = {ln.get_label(): ln for ln in ai.get_lines()}
    np.testing.assert_array_equal(cur["current I [A]"].get_ydata(), charge.trace["current_A"])
    np.testing.assert_array_equal(cur["R correction r [A]"].get_ydata(), charge.trace["r_A"])
    lo, hi = av.get_ylim()
    assert lo <= min(charge.trace["v_meas_V"]) and hi >= max(charge.trace["v_meas_V"]) and hi >= 4.2
    assert "_" not in av.get_ylabel() + ai.get_xlabel()
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_sim_plot_leaves_out_what_a_method_does_not_have(plt):
    # CC-CV has no correction (r = 0 throughout): only the current is drawn.
    fig = krbms.simulate("RW9", "S1", "cccv", seed=1).plot()
    assert [ln.get_label() for ln in fig.axes[1].get_lines()] == ["current I [A]"]


def test_grid_plot_bars_are_the_run_means(small_grid, plt):
    fig, ax = plt.subplots()
    assert small_grid.plot("ov_mV", ax=ax) is fig
    from matplotlib.container import BarContainer
    bars = [b for c in ax.containers if isinstance(c, BarContainer) for b in c]
    # Means recomputed from the runs, one bar per (cell, scenario, method).
    want = {}
    for r in small_grid.runs:
        want.setdefault((r["cell"], r["scenario"], r["method"]), []).append(r["ov_mV"])
    assert len(bars) == len(want) == 8
    heights = sorted(b.get_height() for b in bars)
    expected = sorted(sum(v) / len(v) for v in want.values())
    assert all(math.isclose(h, e, rel_tol=1e-12, abs_tol=1e-12) for h, e in zip(heights, expected))
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["konly", "kr"]
    assert ax.get_ylabel() == "mean overshoot OV [mV]" and "_" not in ax.get_title()
    # Every bar is labelled with its value, so a 0 bar does not look like missing data.
    texts = sorted(float(t.get_text()) for t in ax.texts)
    assert len(texts) == 8 and all(math.isclose(t, e, rel_tol=5e-3, abs_tol=1e-9) for t, e in zip(texts, expected))  # 3 digits
