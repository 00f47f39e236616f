"""Errors: the CLI's messages as krbms exceptions; failing Python controllers
raise krbms.ControllerError, never crash."""
import re

import pytest

import krbms
from conftest import cli_error, run_cli


def check_same(exc_info, code, msg):
    """The Python exception carries the CLI's message and its class matches the exit code."""
    assert str(exc_info.value) == msg
    assert isinstance(exc_info.value, {2: krbms.UsageError, 3: krbms.InputError}[code])
    assert isinstance(exc_info.value, (ValueError, krbms.Error))


@pytest.mark.parametrize("cli_args,call", [
    (["--method", "nope"], lambda: krbms.simulate("RW9", "S5", "nope")),
    (["--cell", "RW99"], lambda: krbms.simulate("RW99", "S5", "kr")),
    (["--scenario", "S9"], lambda: krbms.simulate("RW9", "S9", "kr")),
    (["--method", "kr_frozen"], lambda: krbms.simulate("RW9", "S5", "kr_frozen")),
], ids=["method", "cell", "scenario", "kr_frozen"])
def test_errors_have_the_cli_messages(cli_args, call):
    code, msg = cli_error("simulate", *cli_args)
    with pytest.raises(krbms.Error) as e:
        call()
    check_same(e, code, msg)


@pytest.mark.parametrize("cli_args,call", [
    (["--method", "kr", "--lambda", "-1"], lambda: krbms.simulate("RW9", "S5", "kr", ridge_lambda=-1)),
    (["--method", "mpc", "--mpc-gain", "5"], lambda: krbms.simulate("RW9", "S5", "mpc", mpc_gain=5)),
], ids=["lambda", "mpc_gain"])
def test_out_of_range_tuning_is_refused_by_both(cli_args, call):
    # The CLI refuses these at parse time (a usage error naming the flag and
    # its range); the library refuses the same values when the controller is
    # configured, with its own message.
    p = run_cli("simulate", *cli_args, check=False)
    assert p.returncode == 2, (p.returncode, p.stderr)
    assert cli_args[-2] in p.stderr and "must be a finite number in" in p.stderr, p.stderr
    with pytest.raises(krbms.Error, match="out of range"):
        call()


def test_unknown_names_list_the_known_ones():
    with pytest.raises(krbms.UsageError, match=re.escape("unknown method 'nope' (methods: cccv, mpc, konly, kr,")):
        krbms.simulate("RW9", "S5", "nope")
    with pytest.raises(krbms.UsageError, match=re.escape("unknown cell 'x' (built-in cells: RW9, RW3, RW20, RW13, RW26)")):
        krbms.Cell("x")
    with pytest.raises(krbms.UsageError, match=re.escape("unknown scenario 'S2' (built-in scenarios: S1, S3, S5)")):
        krbms.Scenario("S2")
    with pytest.raises(krbms.UsageError, match="^method oracle needs the true plant"):
        krbms.Controller("oracle", "RW9", "S5")


@pytest.mark.parametrize("content,kind", [
    ("q_fresh_ah = 2.0\nr0_ohm = -0.03\n", "cell"),                    # required keys missing
    ("q_fresh_ah = 2.0\nr0_ohm = 0.03\nbogus = 1\n", "cell"),           # unknown key
    ("q_fresh_ah = = 2\n", "cell"),                                      # syntax error
    ('base = "S5"\nsoh = 1.5\n', "scenario"),                          # out of range, with the line
    ('base = "S5"\nbelief = "psychic"\n', "scenario"),
    ('base = "S7"\n', "scenario"),
])
def test_bad_toml_files_have_the_cli_messages(tmp_path, content, kind):
    f = tmp_path / f"bad_{kind}.toml"
    f.write_text(content)
    code, msg = cli_error("simulate", f"--{kind}-file", f)
    with pytest.raises(krbms.Error) as e:
        (krbms.Cell if kind == "cell" else krbms.Scenario).from_toml(str(f))
    check_same(e, code, msg)
    assert str(f) in msg or "unknown scenario" in msg


def test_missing_file():
    code, msg = cli_error("simulate", "--cell-file", "/nonexistent/cell.toml")
    with pytest.raises(krbms.InputError) as e:
        krbms.Cell.from_toml("/nonexistent/cell.toml")
    check_same(e, code, msg)
    assert msg == "/nonexistent/cell.toml: cannot open file for reading (No such file or directory)"


def test_scenario_keywords_name_the_field_and_value():
    # Same field/value/problem text as the CLI override; the prefix names the scenario instead of "command line".
    _, cli_msg = cli_error("simulate", "--soh", "2")
    assert cli_msg == "command line: soh = 2: must be in (0, 1.2]"
    with pytest.raises(krbms.InputError, match=re.escape("scenario S5: soh = 2: must be in (0, 1.2]")):
        krbms.Scenario("S5", soh=2)
    with pytest.raises(krbms.InputError, match=re.escape("scenario S1: horizon_s = 0.5: must be at least one step")):
        krbms.Scenario("S1").replace(horizon_s=0.5)
    with pytest.raises(krbms.InputError, match=re.escape('scenario S5: belief = "x": must be "fresh_reference", "aged_reference" or "true_condition"')):
        krbms.Scenario("S5", belief="x")
    with pytest.raises(krbms.InputError, match=re.escape("cell RW9: r0_ohm = -1: must be in [1e-05, 10]")):
        krbms.Cell("RW9", r0_ohm=-1)
    with pytest.raises(krbms.InputError, match=re.escape("cell RW9: ocv.soc has 2 points but ocv.v_volt has 51")):
        krbms.Cell("RW9").replace(ocv_soc=[0, 1])
    with pytest.raises(TypeError, match=r"unexpected keyword argument 'sohh' \(fields: id, name, t_amb_c, soh"):
        krbms.Scenario("S5", sohh=0.8)
    with pytest.raises(TypeError, match="Scenario\\(\\): soh must be a number, got str"):
        krbms.Scenario("S5", soh="0.8")
    with pytest.raises(krbms.UsageError, match=re.escape("seed = -1: must be an integer in [0, 2**64)")):
        krbms.simulate("RW9", "S5", "kr", seed=-1)


def test_wrong_argument_combinations_are_type_errors():
    with pytest.raises(TypeError, match="not both"):
        krbms.simulate("RW9", "S5", "kr", controller=lambda m: 0.0)
    with pytest.raises(TypeError, match="needs a method"):
        krbms.simulate("RW9", "S5")
    with pytest.raises(TypeError, match="pass a Python controller as controller="):
        krbms.simulate("RW9", "S5", lambda m: 0.0)
    with pytest.raises(TypeError, match="controller must be callable"):
        krbms.simulate("RW9", "S5", controller=3)
    with pytest.raises(TypeError, match="cell must be a krbms.Cell or the name"):
        krbms.simulate(9, "S5", "kr")
    with pytest.raises(krbms.UsageError, match="double"):
        krbms.simulate("RW9", "S5", controller=lambda m: 0.0, float32=True)


SHORT = krbms.Scenario("S5", horizon_s=100)


def test_a_raising_controller_gives_a_controller_error_with_the_cause():
    calls = []

    def ctrl(m):
        calls.append(m.time_s)
        if m.time_s >= 7:
            return 1 / 0
        return 1.0

    with pytest.raises(krbms.ControllerError) as e:
        krbms.simulate("RW9", SHORT, controller=ctrl, seed=0)
    assert str(e.value) == "the controller raised ZeroDivisionError at step 7 (t = 7 s): division by zero"
    assert isinstance(e.value.__cause__, ZeroDivisionError) and isinstance(e.value, RuntimeError)
    assert calls == [float(k) for k in range(8)]  # not called again after the error
    # The module is fine afterwards.
    assert krbms.simulate("RW9", SHORT, "kr").metrics["steps"] == 100


@pytest.mark.parametrize("value,text", [
    (float("nan"), "returned current = NaN: the current must be a finite number [A]"),
    (float("inf"), "returned current = +Inf: the current must be a finite number [A]"),
    ("1.0", "returned a str: expected a number (the current [A]) or a dict with 'current_a'"),
    (None, "returned a NoneType: expected a number"),
    ({"current": 1.0}, "returned a dict without 'current_a'"),
    ({"current_a": 1.0, "rr_a": 0.0}, "returned a dict with unknown key 'rr_a'"),
    ({"current_a": float("nan")}, "returned 'current_a' = NaN: the current must be a finite number [A]"),
])
def test_unusable_return_values_give_a_clear_error(value, text):
    def ctrl(m):
        return value if m.time_s >= 3 else 0.5

    with pytest.raises(krbms.ControllerError) as e:
        krbms.simulate("RW9", SHORT, controller=ctrl, seed=0)
    assert str(e.value).startswith("the controller at step 3 (t = 3 s) " + text)


def test_errors_in_reset_and_counters_are_reported():
    class BadReset:
        def reset(self):
            raise ValueError("no reset today")

        def __call__(self, m):
            return 0.0

    with pytest.raises(krbms.ControllerError, match=r"^the controller raised ValueError in reset\(\): no reset today$"):
        krbms.simulate("RW9", SHORT, controller=BadReset())

    class BadCounters:
        def __call__(self, m):
            return 0.0

        def counters(self):
            return {"refits": -1}

    with pytest.raises(krbms.ControllerError, match=re.escape("counters()['refits'] = -1: must be an integer")):
        krbms.simulate("RW9", SHORT, controller=BadCounters())


def test_keyboard_interrupt_in_a_controller_passes_through():
    def ctrl(m):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        krbms.simulate("RW9", SHORT, controller=ctrl)


def test_cli_exit_codes_are_the_documented_ones():
    assert run_cli("simulate", "--method", "nope", check=False).returncode == 2
    assert run_cli("simulate", "--soh", "2", check=False).returncode == 3
