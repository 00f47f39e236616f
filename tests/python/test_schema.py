"""The schema: one name per parameter in Python, the CLI and TOML; the same ranges."""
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
