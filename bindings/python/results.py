"""Result objects as a PyBaMM, progpy or MATLAB user expects them: to_pandas() and plot().

Attached by bindings/python/results.cpp to krbms.SimResult, krbms.ProtocolResult
and krbms.GridResult when the module loads (the file is compiled into the
module; CMake embeds it). pandas and matplotlib are imported only when a method
needs them (python3-pandas, python3-matplotlib); without them the method
raises ImportError naming the Debian package. _V_TARGET_V (4.20 V, the paper's
target voltage, kr-method.md) is set by the module.
"""
def _need(module, package, what):
    import importlib
    try:
        return importlib.import_module(module)
    except ImportError as e:
        raise ImportError(f"{what} needs {module.split('.')[0]} (Debian: apt-get install {package}); "
                          f"it is not importable here: {e}") from e


def _trace_frame(trace, metrics, what):
    if trace is None:
        raise ValueError(f"{what}: this result has no trace (it was run with trace=False); run it with trace=True")
    pd = _need("pandas", "python3-pandas", what)
    df = pd.DataFrame({name: trace[name] for name in trace})
    df.attrs.update(metrics)
    return df


def sim_to_pandas(self):
    """The trace as a pandas DataFrame, one row per control step.

    The columns are those of `krbms simulate --trace` with their units in
    their names (time_s, v_true_V, current_A, soc_true [-], temp_C, ...; see
    SimResult.trace); df.attrs holds the run record (SimResult.metrics).
    Needs pandas (python3-pandas); ValueError when run with trace=False."""
    return _trace_frame(self.trace, dict(self.metrics), "SimResult.to_pandas()")


def _new_figure(plt, rows, ax, what):
    if ax is None:
        fig, axes = plt.subplots(rows, 1, sharex=True, figsize=(7.0, 2.4 * rows + 0.6))
        return fig, list(axes) if rows > 1 else [axes]
    axes = list(ax) if isinstance(ax, (list, tuple)) else [ax]
    if len(axes) != rows:
        raise ValueError(f"{what}: ax must be {rows} matplotlib Axes (got {len(axes)})")
    return axes[0].figure, axes


def _finish(fig, path):
    if path is not None:
        fig.savefig(str(path), dpi=120)
    return fig


def sim_plot(self, ax=None, path=None):
    """Voltage and current against time, the way `krbms simulate --trace` records them.

    Top: the true and the measured terminal voltage [V] and the 4.20 V limit
    (the paper's target voltage, kr-method.md). Bottom: the applied current
    [A], its K part i_k and the R correction r (when r is not zero throughout).
    ax: two matplotlib Axes to draw into (else a new figure). path: also save
    the figure there (PNG by its suffix). Returns the matplotlib Figure.
    Needs matplotlib (python3-matplotlib); ValueError when run with trace=False."""
    what = "SimResult.plot()"
    if self.trace is None:
        raise ValueError(f"{what}: this result has no trace (it was run with trace=False); run it with trace=True")
    plt = _need("matplotlib.pyplot", "python3-matplotlib", what)
    import math
    tr, m = self.trace, self.metrics
    t = tr["time_s"]
    fig, (av, ai) = _new_figure(plt, 2, ax, what)
    av.plot(t, tr["v_meas_V"], color="0.6", linewidth=0.8, label="measured V [V]")
    av.plot(t, tr["v_true_V"], color="C0", linewidth=1.4, label="true V [V]")
    av.axhline(_V_TARGET_V, color="C3", linestyle="--", linewidth=1.0, label=f"limit {_V_TARGET_V:.2f} V")
    av.set_ylabel("voltage [V]")
    av.legend(loc="lower right", fontsize=8)
    ai.plot(t, tr["current_A"], color="C0", linewidth=1.4, label="current I [A]")
    # The K part and the correction only where the method has them (r != 0 somewhere;
    # with r == 0 everywhere the K part is the current itself).
    r = tr["r_A"]
    if any(math.isfinite(x) and x != 0.0 for x in r):
        ai.plot(t, tr["i_k_A"], color="C1", linewidth=0.9, linestyle="--", label="K part i_k [A]")
        ai.plot(t, r, color="C2", linewidth=0.9, linestyle="--", label="R correction r [A]")
    ai.set_ylabel("current [A]")
    ai.set_xlabel("time [s]")
    ai.legend(loc="best", fontsize=8)
    av.set_title(f"{m['cell']} {m['scenario']} {m['method']}, seed {m['seed']}: t80 {m['t80_s']:.0f} s, "
                 f"OV {m['ov_mV']:.1f} mV", fontsize=9)
    return _finish(fig, path)


def protocol_to_pandas(self):
    """The protocol trace as a pandas DataFrame, one row per control interval:
    step (the protocol step, 0-based), time_s, current_A, v_true_V, v_meas_V,
    i_meas_A, soc_true, soc_meas, temp_C (the PyBaMM sign adds
    _discharge_positive to the currents' names). df.attrs['seed'] is the run's
    seed. Needs pandas (python3-pandas); ValueError when run with trace=False."""
    return _trace_frame(self.trace, {"seed": self.seed}, "ProtocolResult.to_pandas()")


_GRID_TABLES = ("runs", "tests", "summary")
_METRIC_LABELS = {"ov_mV": "overshoot OV [mV]", "t80_s": "time to 80 % SOC t80 [s]",
                  "rmse_mV": "RMS of (true V - 4.20 V) [mV]", "peak_temp_c": "peak temperature [degC]",
                  "throughput_ah": "charge delivered [Ah]", "final_soc": "final SOC [-]",
                  "time_above_s": "time above 4.20 V [s]"}


def _metric_label(metric):
    """A metric's axis label without raw underscores (ov_mV: 'overshoot OV [mV]')."""
    if metric in _METRIC_LABELS:
        return _METRIC_LABELS[metric]
    for suffix, unit in (("_mV", "mV"), ("_s", "s"), ("_a", "A"), ("_ah", "Ah"), ("_c", "degC")):
        if metric.endswith(suffix):
            return f"{metric[:-len(suffix)].replace('_', ' ')} [{unit}]"
    return metric.replace("_", " ")


def grid_to_pandas(self, table="runs"):
    """One of the grid's tables as a pandas DataFrame: 'runs' (one row per
    charge, the columns of runs.csv; units in the names: t80_s, ov_mV,
    rmse_mV, ...), 'tests' (the paired tests, tests.csv) or 'summary'
    (summary.csv). The same values as GridResult.runs / .tests / .summary,
    whether or not those were built as DataFrames. Needs pandas."""
    what = "GridResult.to_pandas()"
    if table not in _GRID_TABLES:
        raise ValueError(f"{what}: table must be one of {', '.join(_GRID_TABLES)} (got {table!r})")
    pd = _need("pandas", "python3-pandas", what)
    rows = getattr(self, table)
    if isinstance(rows, pd.DataFrame):
        return rows.copy()
    return pd.DataFrame(list(rows))


def grid_plot(self, metric="ov_mV", ax=None, path=None):
    """The grid's mean of `metric` per method with its 95 % confidence
    interval (summary.csv's mean, ci95_lo, ci95_hi), one group of bars per
    (cell, scenario). metric: a column of runs (ov_mV, t80_s, rmse_mV, ...).
    ax: a matplotlib Axes (else a new figure); path: also save there.
    Returns the matplotlib Figure. Needs matplotlib."""
    what = "GridResult.plot()"
    summary = self.summary
    summary = summary.to_dict("records") if hasattr(summary, "to_dict") else list(summary)
    rows = [r for r in summary if r["metric"] == metric]
    if not rows:
        raise ValueError(f"{what}: no metric {metric!r} in this grid's summary (one of: "
                         f"{', '.join(sorted({r['metric'] for r in summary}))})")
    plt = _need("matplotlib.pyplot", "python3-matplotlib", what)
    groups, methods = [], []
    for r in rows:
        g = (r["cell"], r["scenario"])
        if g not in groups:
            groups.append(g)
        if r["method"] not in methods:
            methods.append(r["method"])
    by = {(r["cell"], r["scenario"], r["method"]): r for r in rows}
    fig, (a,) = _new_figure(plt, 1, ax, what)
    width = 0.8 / len(methods)
    for j, meth in enumerate(methods):
        xs, ys, lo, hi = [], [], [], []
        for i, g in enumerate(groups):
            r = by.get((g[0], g[1], meth))
            if r is None:
                continue
            xs.append(i - 0.4 + width * (j + 0.5))
            ys.append(r["mean"])
            lo.append(r["mean"] - r["ci95_lo"])
            hi.append(r["ci95_hi"] - r["mean"])
        bars = a.bar(xs, ys, width=width, yerr=[lo, hi], capsize=2, color=f"C{j % 10}", label=meth)
        a.bar_label(bars, fmt="%.3g", fontsize=7, padding=2)  # a 0 bar shows its 0, not nothing
    a.set_xticks(range(len(groups)))
    a.set_xticklabels([f"{c}\n{s}" for c, s in groups], fontsize=8)
    a.set_ylabel(f"mean {_metric_label(metric)}")
    a.set_title(f"{_metric_label(metric)}: mean and 95 % CI over the trials", fontsize=9)
    a.legend(fontsize=8)
    return _finish(fig, path)
