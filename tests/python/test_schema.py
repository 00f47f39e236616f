"""The schema: one name per parameter in Python, the CLI and TOML; the same ranges."""
import re

import numpy as np
import pytest

import krbms
from conftest import cli_json, run_cli


def flag(name):
    return "--" + name.replace("_", "-")


def test_every_method_parameter_is_a_keyword_with_the_cli_flag_of_the_same_name():
    fields = krbms.schema("method")
    defaults = krbms.method_params()
    assert [f["name"] for f in fields] == list(defaults)
    helptext = run_cli("simulate", "--help").stdout
    for f in fields:
        if f["kind"] != "numbers":  # the frozen weights are not a flag
            assert flag(f["name"]) in helptext, f["name"]
    assert krbms.method_params(kr_lambda=2.0)["kr_lambda"] == 2.0
    assert krbms.method_params(ridge_lambda=2.0)["kr_lambda"] == 2.0  # the older name
    assert krbms.method_params(kr_raw_ik=True)["kr_saturate_ik_first"] is False
    with pytest.raises(TypeError, match="unexpected keyword argument 'lambda_'"):
        krbms.method_params(lambda_=1.0)


def test_scenario_fields_round_trip_through_toml_and_dict():
    s = krbms.Scenario("S3", soh=0.9, belief="true_condition", c_rate_base="aged", r0_drift_frac=0.2)
    assert [f["name"] for f in krbms.schema("scenario")] == list(s.to_dict())
    assert krbms.Scenario.from_toml_string(s.to_toml()) == s
    assert krbms.Scenario(**s.to_dict()) == s


def test_new_names_give_the_results_of_the_old_ones():
    new = cli_json("--cell", "RW9", "--scenario", "S5", "--method", "kr", "--kr-lambda", "1.0",
                   "--kr-saturate-ik-first=false", "--cccv-gain-a-per-v", "9", "--t-amb-c", "10")
    old = cli_json("--cell", "RW9", "--scenario", "S5", "--method", "kr", "--lambda", "1.0", "--kr-raw-ik",
                   "--cccv-gain", "9", "--ambient-c", "10")
    assert new == old
    py = krbms.simulate("RW9", krbms.Scenario("S5", t_amb_c=10), "kr", kr_lambda=1.0, kr_saturate_ik_first=False,
                        cccv_gain_a_per_v=9.0, trace=False).metrics
    assert py == new


def test_an_integer_parameter_is_checked_before_it_is_narrowed():
    with pytest.raises(krbms.InputError, match=r"kr_feature_mask = 256: must be in \[0, 255\]"):
        krbms.method_params(kr_feature_mask=256)
    with pytest.raises(TypeError):
        krbms.method_params(kr_window=2.5)


@pytest.mark.parametrize("name,bad,good", [
    ("kr_lambda", 1.0000000000000002e6, 1e6),
    ("mpc_rate_limit_a_per_s", 1000.0000000000001, 1000.0),
    ("cccv_gain_a_per_v", 1000.0000000000001, 1000.0),
])
def test_upper_bounds_are_the_same_in_python_and_the_cli(name, bad, good):
    method = {"kr": "kr", "mp": "mpc", "cc": "cccv"}[name[:2]]
    p = run_cli("simulate", "--method", method, "--horizon-s", "10", flag(name), repr(bad), check=False)
    assert p.returncode == 2 and "must be a finite number in" in p.stderr, p.stderr
    with pytest.raises(krbms.InputError, match="out of range"):
        krbms.simulate("RW9", krbms.Scenario("S5", horizon_s=10), method, trace=False, **{name: bad})
    run_cli("simulate", "--method", method, "--horizon-s", "10", flag(name), repr(good))
    krbms.simulate("RW9", krbms.Scenario("S5", horizon_s=10), method, trace=False, **{name: good})


def test_mismatch_class_fields_are_keywords_and_cli_flags_with_the_same_result():
    """Issue 17: a mismatch class set from Python equals the CLI's, field by field and charge by charge."""
    kw = dict(ocv_offset_v=-0.02, capacity_belief_frac=0.1, soc_bias=-0.03, temp_bias_c=3.0, belief_cell="RW3")
    s = krbms.Scenario("S5", **kw)
    for k, v in kw.items():
        assert getattr(s, k) == v
    assert s.noise_known is True
    assert krbms.Scenario.from_toml_string(s.to_toml()) == s
    py = krbms.simulate("RW9", s, "recommended", trace=False).metrics
    cli = cli_json("--cell", "RW9", "--scenario", "S5", "--method", "recommended", "--ocv-offset-v", "-0.02",
                   "--capacity-belief-frac", "0.1", "--soc-bias", "-0.03", "--temp-bias-c", "3",
                   "--belief-cell", "RW3")
    assert py == cli
    with pytest.raises(krbms.InputError, match="belief_cell = 'RW99'"):
        krbms.Scenario("S1", belief_cell="RW99")


def _same(a, b):
    return np.array_equal(np.asarray(a), np.asarray(b)) if isinstance(a, np.ndarray) else a == b and type(a) is type(b)


@pytest.mark.parametrize("what,obj", [
    ("scenario", krbms.Scenario("S5")),
    ("scenario", krbms.Scenario("S3", stop="taper", stop_current_c_rate=0.1, soh=0.9, belief="true_condition",
                                c_rate_base="aged", noise_known=False, belief_cell="RW3", ocv_tilt_v=0.01)),
    ("scenario", krbms.Scenario("S1", scenario_set="fixed-window")),
    ("cell", krbms.Cell("RW9")),
    ("cell", krbms.Cell("RW3", cell_set="literature", r0_ohm=0.05, name="RW3-hot", source="a test")),
])
def test_every_schema_field_is_an_attribute_equal_to_to_dict(what, obj):
    """Issue 26 item 3: the properties come from the schema; none is missing or differs from to_dict()."""
    names = [f["name"] for f in krbms.schema(what)]
    d = obj.to_dict()
    assert sorted(d) == sorted(names)
    for name in names:
        v = getattr(obj, name)
        want = d[name]
        if isinstance(v, np.ndarray):
            assert v.tolist() == want, name
        else:
            assert v == want and type(v) is type(want), (name, v, want)
    with pytest.raises(AttributeError):
        setattr(obj, names[2], d[names[2]])  # read-only


def test_scenario_stop_fields_are_readable():
    s = krbms.Scenario("S5")
    assert s.stop == "soc" and s.stop_current_c_rate == 0.05
    assert krbms.Scenario("S5", scenario_set="fixed-window").stop == "horizon"
    assert krbms.Scenario("S5", stop="taper", stop_current_c_rate=0.2).stop_current_c_rate == 0.2


def _cli_aliases():
    """{older flag: field flag} from `krbms simulate --help`: every "alias of --x" line, and flags that
    exclude a schema flag of the same field (the flag aliases, --kr-raw-ik)."""
    text = run_cli("simulate", "--help").stdout
    out = {}
    for m in re.finditer(r"^  (--[a-z0-9-]+)[^\n]*?(?:\n\s+)?alias of (--[a-z0-9-]+)", text, re.M):
        out[m.group(1)] = m.group(2)
    return out, text


def test_one_alias_table_for_the_cli_and_python():
    """Every older name is the same in both front ends: a Python keyword and, with '_' written '-', a CLI
    flag, each setting the field it names (krbms.schema(...)['aliases'])."""
    cli_aliases, helptext = _cli_aliases()
    assert cli_aliases.get("--lambda") == "--kr-lambda" and cli_aliases.get("--ambient-c") == "--t-amb-c"
    py_aliases = {}
    for what in ("scenario", "method"):
        for f in krbms.schema(what):
            for a in f.get("aliases", []):
                py_aliases[a] = (what, f)
    assert {"lambda", "ridge_lambda", "mpc_rate", "cccv_gain", "kr_raw_ik", "ambient_c", "drift"} <= set(py_aliases)
    # Every Python alias is a CLI flag, every CLI "alias of" flag a Python alias of the same field.
    for a in py_aliases:
        assert flag(a) in helptext, a
    for older, field_flag in cli_aliases.items():
        name = older[2:].replace("-", "_")
        assert name in py_aliases, older
        assert flag(py_aliases[name][1]["name"]) == field_flag, older
    # Each sets its field in Python as the schema name does.
    for a, (what, f) in py_aliases.items():
        if what == "method":
            if f["kind"] == "flag":  # a flag alias: the other value of the field
                assert krbms.method_params(**{a: True})[f["name"]] is not krbms.method_params()[f["name"]], a
            else:
                v = (f["lo"] + f["hi"]) / 2 if np.isfinite(f["hi"]) else f["lo"] + 1.0
                assert krbms.method_params(**{a: v}) == krbms.method_params(**{f["name"]: v}), a
        else:
            v = (f["lo"] + f["hi"]) / 4
            assert krbms.Scenario("S5", **{a: v}) == krbms.Scenario("S5", **{f["name"]: v}), a
    # Two spellings of one field are refused in both.
    with pytest.raises(TypeError, match="multiple values for 'kr_lambda'"):
        krbms.method_params(kr_lambda=1.0, ridge_lambda=2.0)
    with pytest.raises(TypeError, match="multiple values for 't_amb_c'"):
        krbms.Scenario("S5", t_amb_c=10.0, ambient_c=11.0)
    assert run_cli("simulate", "--lambda", "1", "--ridge-lambda", "2", check=False).returncode == 2
    # The CLI's new spelling of Python's old keyword gives Python's result.
    assert cli_json("--method", "kr", "--ridge-lambda", "2.5") == \
        krbms.simulate("RW9", "S5", "kr", ridge_lambda=2.5, trace=False).metrics


def test_soh_outside_the_cells_data_needs_soh_extrapolate():
    """Issue 30 item 5 (docs/assumptions.md A43): S5's SOH 0.80 is below RW26's data; refused naming the
    field, and with soh_extrapolate=True the charge the CLI's --soh-extrapolate runs."""
    with pytest.raises(krbms.InputError, match=r"soh = 0\.8: must be within cell RW26's SOH range.*soh_extrapolate"):
        krbms.simulate("RW26", "S5", "konly")
    r = krbms.simulate("RW26", krbms.Scenario("S5", soh_extrapolate=True), "konly")
    cli = cli_json("--cell", "RW26", "--scenario", "S5", "--soh-extrapolate", "--method", "konly")
    assert (r.metrics["ov_mV"], r.metrics["t80_s"], r.metrics["seed"]) == (cli["ov_mV"], cli["t80_s"], cli["seed"])
