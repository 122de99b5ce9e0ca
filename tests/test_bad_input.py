"""The bad-input catalogue (issue 7, item 3), end to end through the CLI and the API.

Every item is run through every command that takes the argument:

* CLI: ``castor_tsypkin.cli.main`` in-process (``run_cli``): exit status 2, exactly one
  non-empty line on stderr, no traceback;
* API: the function a Python user would call raises ``ValueError`` or ``TypeError``
  whose text is the CLI line (after the ``castor-tsypkin: error:`` prefix and, for
  argparse-level type errors, the ``argument --opt:`` prefix);
* the message names the parameter, the value and the unit where there is one.

Commands that are not built yet (``sweep``, ``paper``) are skipped cleanly, and so is a
command whose parser does not take the option being tested.
"""
from __future__ import annotations

import importlib.util
import re

import control
import numpy as np
import pytest

from castor_tsypkin.castor import CastorParameters, paper_case
from castor_tsypkin.relay.crossings import check_band
from castor_tsypkin.relay.system import tf_relay_system

PREFIX = "castor-tsypkin: error: "

#: every command of the CLI that may take system/analysis arguments
ALL_COMMANDS = ("cases", "derive", "locus", "predict", "simulate", "sweep", "paper")
#: extra arguments a command needs to do anything at all (locus needs an output)
EXTRA = {"locus": ["--json"],
         "sweep": ["--param", "v", "15:25:2", "--workers", "1", "--json"]}

CASE5_TOML = """\
name = "case 5 from a test file"
I_s = 0.125
I_wo = 0.540
M_s = 10
M_w = 10
k = 1e5
alpha_deg = 25
s = 0.05
v = 20
mu = 1
R = 1250
g = 9.8
h = 0
"""


def _options(command):
    """Option strings of ``command``'s parser, or None if the command is not built."""
    if importlib.util.find_spec(f"castor_tsypkin.commands.{command}") is None:
        return None
    from castor_tsypkin.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    p = sub.choices.get(command)
    return None if p is None else set(p._option_string_actions)


def _commands_with(option):
    """pytest params: every command, skipped where it is missing or lacks ``option``."""
    out = []
    for c in ALL_COMMANDS:
        opts = _options(c)
        if opts is None:
            out.append(pytest.param(c, marks=pytest.mark.skip(
                reason=f"command {c!r} not built yet")))
        elif option not in opts:
            continue  # the command does not take the argument: nothing to test
        else:
            out.append(c)
    return out


def cli_error(run_cli, argv):
    """Run the CLI, check the contract, return the message after the prefix."""
    status, out, err = run_cli(argv)
    assert "Traceback" not in err and "Traceback" not in out
    lines = err.splitlines()
    assert status == 2, (argv, status, err)
    assert len(lines) == 1 and lines[0].strip(), err
    assert lines[0].startswith(PREFIX), lines[0]
    return lines[0][len(PREFIX):]


def api_error(fn, *args, **kwargs):
    with pytest.raises((ValueError, TypeError)) as info:
        fn(*args, **kwargs)
    return str(info.value)


def _one_line(text):
    return " ".join(str(text).split())


def _command_argv(command, system_args):
    return [command, *system_args, *EXTRA.get(command, [])]


def _maybe_skip_other_requirements(msg, command):
    # a future command (sweep/paper) may need arguments this file does not know about
    if command in ("sweep", "paper") and ("required" in msg or "unrecognized" in msg):
        pytest.skip(f"{command} needs other arguments: {msg}")


# =============================================================== parameters (TOML)
#: (id, TOML line replacing the `key = ...` line, key, expected fragments of the message)
PARAM_CASES = [
    ("non-numeric", 'k = "abc"', "k", ["k must be a number", "'abc'", "[N/m]"]),
    ("bool", "k = true", "k", ["k must be a number", "True", "[N/m]"]),
    ("nan", "k = nan", "k", ["k must be finite", "nan", "[N/m]"]),
    ("inf", "v = inf", "v", ["v must be finite", "inf", "[m/s]"]),
    ("-inf", "R = -inf", "R", ["R must be finite", "-inf", "[N]"]),
    ("negative-M_w", "M_w = -10", "M_w", ["M_w must be > 0", "-10", "[kg]"]),
    ("negative-M_s", "M_s = -1", "M_s", ["M_s must be >= 0", "-1", "[kg]"]),
    ("negative-I_s", "I_s = -0.125", "I_s", ["I_s must be > 0", "-0.125", "[kg m^2]"]),
    ("negative-I_wo", "I_wo = -0.54", "I_wo", ["I_wo must be > 0", "-0.54", "[kg m^2]"]),
    ("zero-I_wo", "I_wo = 0", "I_wo", ["I_wo must be > 0", "0", "[kg m^2]"]),
    ("k-zero", "k = 0", "k", ["k must be > 0", "0", "[N/m]"]),
    ("k-negative", "k = -1e5", "k", ["k must be > 0", "-100000", "[N/m]"]),
    ("v-zero", "v = 0", "v", ["v must be > 0", "0", "[m/s]"]),
    ("v-negative", "v = -20", "v", ["v must be > 0", "-20", "[m/s]"]),
    ("alpha-90", "alpha_deg = 90", "alpha_deg", ["alpha_deg", "< 90", "90", "[deg]"]),
    ("alpha-120", "alpha_deg = 120", "alpha_deg", ["alpha_deg", "< 90", "120", "[deg]"]),
    ("alpha-negative", "alpha_deg = -5", "alpha_deg", ["alpha_deg", "0 <=", "-5", "[deg]"]),
]


def _toml_with(line, key):
    text, n = re.subn(rf"^{re.escape(key)} = .*$", line, CASE5_TOML, flags=re.M)
    assert n == 1
    return text


def _value_of(line):
    import tomllib

    return tomllib.loads(line)[line.split("=")[0].strip()]


@pytest.mark.parametrize("command", _commands_with("--params"))
@pytest.mark.parametrize("cid,line,key,fragments", PARAM_CASES, ids=[c[0] for c in PARAM_CASES])
def test_bad_parameter_in_file(run_cli, tmp_path, command, cid, line, key, fragments):
    path = tmp_path / f"{cid}.toml"
    path.write_text(_toml_with(line, key))
    msg = cli_error(run_cli, _command_argv(command, ["--params", path]))
    _maybe_skip_other_requirements(msg, command)
    for frag in fragments:
        assert frag in msg, (frag, msg)
    # API, file route: the same text
    assert msg == _one_line(api_error(CastorParameters.from_toml, path))
    # API, constructor route (what a sweep over a field does): the same text
    assert msg == _one_line(api_error(paper_case(5).replace, **{key: _value_of(line)}))


@pytest.mark.parametrize("command", _commands_with("--params"))
def test_unknown_toml_key(run_cli, tmp_path, command):
    path = tmp_path / "unknown.toml"
    path.write_text(CASE5_TOML + "speed = 20\n")
    msg = cli_error(run_cli, _command_argv(command, ["--params", path]))
    _maybe_skip_other_requirements(msg, command)
    assert "unknown parameter(s) speed" in msg and str(path) in msg
    assert "known parameters are I_s, I_wo" in msg  # says what would have been right
    assert msg == _one_line(api_error(CastorParameters.from_toml, path))
    # the constructor route names the key too
    assert "speed" in api_error(paper_case(5).replace, speed=20)


@pytest.mark.parametrize("command", _commands_with("--params"))
@pytest.mark.parametrize("text,fragment", [
    (CASE5_TOML.replace("R = 1250", "R = = 1250"), "malformed TOML"),
    (CASE5_TOML.replace("k = 1e5", "k = 1e5\nk = 2"), "malformed TOML"),   # duplicate key
    ("[castor]\n" + CASE5_TOML, "unknown parameter(s) castor"),             # nested table
    ("", "missing parameter(s) I_s, I_wo"),                                 # empty file
    (CASE5_TOML.replace("v = 20\n", ""), "missing parameter(s) v"),
], ids=["syntax", "duplicate", "table", "empty", "missing-key"])
def test_malformed_toml(run_cli, tmp_path, command, text, fragment):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    msg = cli_error(run_cli, _command_argv(command, ["--params", path]))
    _maybe_skip_other_requirements(msg, command)
    assert fragment in msg and str(path) in msg
    assert msg == _one_line(api_error(CastorParameters.from_toml, path))


@pytest.mark.parametrize("command", _commands_with("--params"))
def test_binary_file(run_cli, tmp_path, command):
    path = tmp_path / "binary.toml"
    path.write_bytes(b"\xff\xfe\x00k = 1")
    msg = cli_error(run_cli, _command_argv(command, ["--params", path]))
    _maybe_skip_other_requirements(msg, command)
    assert "malformed TOML" in msg
    assert msg == _one_line(api_error(CastorParameters.from_toml, path))


@pytest.mark.parametrize("command", _commands_with("--params"))
def test_missing_file(run_cli, tmp_path, command):
    path = tmp_path / "does_not_exist.toml"
    msg = cli_error(run_cli, _command_argv(command, ["--params", path]))
    _maybe_skip_other_requirements(msg, command)
    assert msg == f"no such file: {path}"
    # API: by design (documented in CastorParameters.from_toml) a missing file is the
    # standard FileNotFoundError, an OSError, naming the same path
    with pytest.raises(FileNotFoundError) as info:
        CastorParameters.from_toml(path)
    assert info.value.filename == str(path)


@pytest.mark.parametrize("command", _commands_with("--params"))
def test_directory_instead_of_file(run_cli, tmp_path, command):
    msg = cli_error(run_cli, _command_argv(command, ["--params", tmp_path]))
    _maybe_skip_other_requirements(msg, command)
    assert str(tmp_path) in msg


# ================================================================= --tf
TF_CASES = [
    ("improper", "1 0 0", "1 1", ["improper", "numerator degree 2", "denominator degree 1"]),
    ("not-strictly-proper", "1 1", "1 2", ["not strictly proper", "numerator degree 1",
                                            "denominator degree 1"]),
    ("constant-over-constant", "1", "2", ["denominator is a constant"]),
    ("all-zero-den", "1", "0 0 0", ["denominator is all zero"]),
    ("all-zero-den-commas", "1", "0,0", ["denominator is all zero"]),
    ("all-zero-num", "0 0", "1 1 1", ["numerator is all zero"]),
    ("non-numeric-num", "1 x", "1 1 1", ["numerator", "'x'", "not a number"]),
    ("non-numeric-den", "1", "1,a,1", ["denominator", "'a'", "not a number"]),
    ("nan-den", "1", "1 nan 1", ["denominator", "'nan'", "not finite"]),
    ("inf-num", "1e400", "1 1", ["numerator", "'1e400'", "not finite"]),
    ("empty-num", "", "1 1", ["numerator is empty"]),
]


@pytest.mark.parametrize("command", _commands_with("--tf"))
@pytest.mark.parametrize("cid,num,den,fragments", TF_CASES, ids=[c[0] for c in TF_CASES])
def test_bad_tf(run_cli, command, cid, num, den, fragments):
    msg = cli_error(run_cli, _command_argv(command, ["--tf", num, den]))
    _maybe_skip_other_requirements(msg, command)
    for frag in fragments:
        assert frag in msg, (frag, msg)
    assert msg == _one_line(api_error(tf_relay_system, num, den))


@pytest.mark.parametrize("num,den", [([1, 0, 0], [1, 1]), ([1, 1], [1, 2])],
                         ids=["improper", "not-strictly-proper"])
def test_bad_tf_python_control_objects(num, den):
    """The analysis API takes python-control objects: the same messages come out."""
    from castor_tsypkin.analysis.prediction import predict
    from castor_tsypkin.relay.crossings import locus_crossings
    from castor_tsypkin.relay.simulation import simulate

    ref = api_error(tf_relay_system, num, den)
    G = control.tf(num, den)
    for fn in (lambda: predict(G, band_hz=(0.1, 10)), lambda: locus_crossings(G, (0.1, 10)),
               lambda: simulate(G, initial="small", duration=1.0)):
        assert api_error(fn) == ref
    # a state-space model with feed-through is rejected with its own message
    ss = control.tf2ss(control.tf([1, 1], [1, 2]))
    assert "feed-through" in api_error(predict, ss)


def test_not_a_system_is_a_type_error():
    from castor_tsypkin.analysis.prediction import predict

    with pytest.raises(TypeError, match="sys must be a RelaySystem"):
        predict("case 5")


# ========================================================= relay height / hysteresis
RELAY_CASES = [
    ("--relay-height", "0", "relay_height", ["relay_height must be > 0", "0", "[units of w]"]),
    ("--relay-height", "-1", "relay_height", ["relay_height must be > 0", "-1", "[units of w]"]),
    ("--relay-height", "nan", "relay_height", ["relay_height must be finite", "nan"]),
    ("--hysteresis", "-0.1", "hysteresis", ["hysteresis must be >= 0", "-0.1", "[units of y]"]),
    ("--hysteresis", "inf", "hysteresis", ["hysteresis must be finite", "inf", "[units of y]"]),
]


@pytest.mark.parametrize("command", _commands_with("--relay-height"))
@pytest.mark.parametrize("opt,value,name,fragments", RELAY_CASES,
                         ids=[f"{c[0]}={c[1]}" for c in RELAY_CASES])
def test_bad_relay(run_cli, command, opt, value, name, fragments):
    msg = cli_error(run_cli, _command_argv(command, ["--tf", "1", "1 3 3 1", opt, value]))
    _maybe_skip_other_requirements(msg, command)
    for frag in fragments:
        assert frag in msg, (frag, msg)
    assert msg == _one_line(api_error(tf_relay_system, "1", "1 3 3 1",
                                      **{name: float(value)}))
    # the castor path (--case with --relay-height) gives the same message
    msg2 = cli_error(run_cli, _command_argv(command, ["--case", "5", opt, value]))
    assert msg2 == msg


@pytest.mark.parametrize("command", _commands_with("--relay-height"))
@pytest.mark.parametrize("opt,name,unit", [("--relay-height", "relay_height", "units of w"),
                                           ("--hysteresis", "hysteresis", "units of y")])
def test_non_numeric_relay(run_cli, command, opt, name, unit):
    msg = cli_error(run_cli, _command_argv(command, ["--tf", "1", "1 3 3 1", opt, "abc"]))
    _maybe_skip_other_requirements(msg, command)
    api = api_error(tf_relay_system, "1", "1 3 3 1", **{name: "abc"})
    assert api == f"{name} must be a number, got 'abc' [{unit}]"
    assert msg == f"argument {opt}: {api}"


# ================================================================= bands
BAND_CASES = [
    ("fmin>fmax", ["--fmin", "10", "--fmax", "5"], (10.0, 5.0),
     ["fmin must be below fmax", "fmin=10 Hz", "fmax=5 Hz"]),
    ("fmin=fmax", ["--fmin", "5", "--fmax", "5"], (5.0, 5.0),
     ["fmin must be below fmax", "fmin=5 Hz", "fmax=5 Hz"]),
    ("fmin>default-fmax", ["--fmin", "50"], (50.0, 40.0), ["fmin=50 Hz", "fmax=40 Hz"]),
    ("fmin=0", ["--fmin", "0"], (0.0, 40.0), ["fmin must be > 0", "0", "[Hz]"]),
    ("fmin<0", ["--fmin", "-1"], (-1.0, 40.0), ["fmin must be > 0", "-1", "[Hz]"]),
    ("fmax=0", ["--fmax", "0"], (1.0, 0.0), ["fmax must be > 0", "0", "[Hz]"]),
    ("fmax<0", ["--fmin", "-3", "--fmax", "-2"], (-3.0, -2.0), ["fmin must be > 0", "[Hz]"]),
    ("fmin=nan", ["--fmin", "nan"], (float("nan"), 40.0), ["fmin must be finite", "nan", "[Hz]"]),
    ("fmax=inf", ["--fmax", "inf"], (1.0, float("inf")), ["fmax must be finite", "inf", "[Hz]"]),
]


@pytest.mark.parametrize("command", _commands_with("--fmin"))
@pytest.mark.parametrize("cid,args,band,fragments", BAND_CASES, ids=[c[0] for c in BAND_CASES])
def test_bad_band(run_cli, command, cid, args, band, fragments):
    from castor_tsypkin.analysis.prediction import predict
    from castor_tsypkin.relay.crossings import locus_crossings

    msg = cli_error(run_cli, _command_argv(command, ["--case", "5", *args]))
    _maybe_skip_other_requirements(msg, command)
    for frag in fragments:
        assert frag in msg, (frag, msg)
    assert msg == _one_line(api_error(check_band, band))
    assert msg == _one_line(api_error(predict, paper_case(5), band_hz=band))
    assert msg == _one_line(api_error(locus_crossings, paper_case(5), band))


@pytest.mark.parametrize("command", [c for c in _commands_with("--tf")
                                     if c in _commands_with("--fmin")])
def test_bad_band_tf(run_cli, command):
    """The --tf route validates the band the same way (its default band differs)."""
    msg = cli_error(run_cli, _command_argv(command, ["--tf", "1", "1 3 3 1", "--fmin", "0"]))
    _maybe_skip_other_requirements(msg, command)
    assert msg == "fmin must be > 0, got 0.0 [Hz]"


@pytest.mark.parametrize("command", _commands_with("--fmin"))
@pytest.mark.parametrize("opt", ["--fmin", "--fmax"])
def test_non_numeric_band(run_cli, command, opt):
    msg = cli_error(run_cli, _command_argv(command, ["--case", "5", opt, "abc"]))
    _maybe_skip_other_requirements(msg, command)
    name = opt[2:]
    band = ("abc", 40.0) if name == "fmin" else (1.0, "abc")
    api = api_error(check_band, band)
    assert api == f"{name} must be a number, got 'abc' [Hz]"
    assert msg == f"argument {opt}: {api}"


def test_band_not_a_pair():
    assert "band_hz must be a pair (lo, hi) in Hz" in api_error(check_band, 5.0)
    assert "band_hz must be a pair" in api_error(check_band, (1, 2, 3))


# ================================================================= harmonics
HARMONICS = ["0", "-3", "2.5", "1e-3", "abc", "nan", "inf-", "", "true"]


@pytest.mark.parametrize("command", _commands_with("--harmonics"))
@pytest.mark.parametrize("value", HARMONICS)
def test_bad_harmonics(run_cli, command, value):
    from castor_tsypkin.analysis.prediction import predict
    from castor_tsypkin.relay.locus import tsypkin_locus

    msg = cli_error(run_cli, _command_argv(command, ["--case", "5", "--harmonics", value]))
    _maybe_skip_other_requirements(msg, command)
    assert msg == f"harmonics must be a positive integer or 'exact', got {value!r}"
    # the API names the option and the value too (the exact text is checked below)
    for fn, args in ((predict, ()), (tsypkin_locus, ([50.0],))):
        api = _one_line(api_error(fn, paper_case(5), *args, harmonics=value))
        assert api.startswith("harmonics must be a positive integer or 'exact', got ")
        assert value.strip() in api or _float_repr(value) in api


def _float_repr(text):
    try:
        return repr(float(text))
    except ValueError:
        return text


@pytest.mark.parametrize("value", HARMONICS)
def test_bad_harmonics_same_text_as_cli(run_cli, value):
    from castor_tsypkin.analysis.prediction import predict

    msg = cli_error(run_cli, ["predict", "--case", "5", "--harmonics", value])
    assert msg == _one_line(api_error(predict, paper_case(5), harmonics=value))


@pytest.mark.parametrize("value", [0, -1, 2.5, float("nan"), True, None, [3]])
def test_bad_harmonics_api_numbers(value):
    """Numbers (not strings) from Python: the message names the option and the value."""
    from castor_tsypkin.analysis.prediction import predict

    msg = api_error(predict, paper_case(5), harmonics=value)
    assert msg.startswith("harmonics must be a positive integer or 'exact', got ")
    assert msg.endswith(repr(value))


# ================================================================= simulation
DURATIONS = [("0", 0.0, ["duration must be > 0", "0", "[s]"]),
             ("-1", -1.0, ["duration must be > 0", "-1", "[s]"]),
             ("nan", float("nan"), ["duration", "nan", "[s]"]),
             ("inf", float("inf"), ["duration", "inf", "[s]"])]


@pytest.mark.parametrize("command", _commands_with("--duration"))
@pytest.mark.parametrize("text,value,fragments", DURATIONS, ids=[d[0] for d in DURATIONS])
def test_bad_duration(run_cli, command, text, value, fragments):
    from castor_tsypkin.relay.simulation import simulate

    for system in (["--case", "5"], ["--tf", "1", "1 3 3 1"]):
        msg = cli_error(run_cli, _command_argv(command, [*system, "--duration", text]))
        _maybe_skip_other_requirements(msg, command)
        for frag in fragments:
            assert frag in msg, (frag, msg)
        assert msg == _one_line(api_error(simulate, paper_case(5), duration=value))


@pytest.mark.parametrize("command", _commands_with("--duration"))
def test_non_numeric_duration_names_parameter_and_value(run_cli, command):
    msg = cli_error(run_cli, _command_argv(command, ["--case", "5", "--duration", "abc"]))
    assert "duration" in msg and "'abc'" in msg
    from castor_tsypkin.relay.simulation import simulate

    api = api_error(simulate, paper_case(5), duration="abc")
    assert api == "duration must be a number of seconds or 'steady', got 'abc' [s]"
    assert msg == api  # the CLI hands the text to the API, one message for both


def test_non_numeric_duration_has_unit(run_cli):
    msg = cli_error(run_cli, ["simulate", "--case", "5", "--duration", "abc"])
    assert "[s]" in msg


CASTOR_UNITS = "theta [rad], theta' [rad/s], delta [m], delta' [m/s]"
INITIALS = [
    ("too-short", "0.1,0,0.01", ["initial must have 4 entries", CASTOR_UNITS, "got 3"]),
    ("too-long", "0.1,0,0.01,0,5", ["initial must have 4 entries", "got 5"]),
    ("empty-list", ",,,", ["initial must have 4 entries", "got 0"]),
    ("non-numeric", "0.1,0,x,0", ["initial must be 4 numbers", CASTOR_UNITS, "'x'"]),
    ("words", "a b c d", ["initial must be 4 numbers", "'a'"]),
    ("nan", "nan,0,0,0", ["initial must be finite", "nan"]),
    ("overflow", "1e400,0,0,0", ["initial must be finite", "inf"]),
    ("unknown-word", "foo", ["initial must be 'paper', 'small' or 4 numbers", "'foo'"]),
    ("blank", "", ["initial must be 'paper', 'small' or 4 numbers", "''"]),
]


@pytest.mark.parametrize("command", _commands_with("--initial"))
@pytest.mark.parametrize("cid,text,fragments", INITIALS, ids=[i[0] for i in INITIALS])
def test_bad_initial_state(run_cli, command, cid, text, fragments):
    from castor_tsypkin.relay.simulation import simulate

    msg = cli_error(run_cli, _command_argv(command, ["--case", "5", "--initial", text]))
    _maybe_skip_other_requirements(msg, command)
    for frag in fragments:
        assert frag in msg, (frag, msg)
    assert msg == _one_line(api_error(simulate, paper_case(5), initial=text, duration=1.0))


@pytest.mark.parametrize("command", _commands_with("--initial"))
def test_bad_initial_state_generic_loop(run_cli, command):
    from castor_tsypkin.relay.simulation import simulate

    msg = cli_error(run_cli, _command_argv(command, ["--tf", "1", "1 3 3 1", "--initial",
                                                     "1,2"]))
    assert msg == "initial must have 3 entries (3 states of the loop), got 2: ['1', '2']"
    assert msg == api_error(simulate, tf_relay_system("1", "1 3 3 1"), initial="1,2")
    # 'paper' has no meaning for a generic loop
    msg = cli_error(run_cli, _command_argv(command, ["--tf", "1", "1 3 3 1", "--initial",
                                                     "paper"]))
    assert msg.startswith("initial='paper' needs a paper castor case")
    assert msg == _one_line(api_error(simulate, tf_relay_system("1", "1 3 3 1"),
                                      initial="paper"))


@pytest.mark.parametrize("value", [[0.1, 0, 0.01], np.zeros((2, 2, 2)), [0.1, "x", 0, 0],
                                   [np.nan, 0, 0, 0], object()])
def test_bad_initial_state_api_arrays(value):
    from castor_tsypkin.relay.simulation import simulate

    msg = api_error(simulate, paper_case(5), initial=value, duration=1.0)
    assert msg.startswith("initial must ")
    assert CASTOR_UNITS in msg


# ================================================================= --case
CASES_OUT = ["0", "26", "-1", "100"]


@pytest.mark.parametrize("command", _commands_with("--case"))
@pytest.mark.parametrize("value", CASES_OUT)
def test_case_out_of_range(run_cli, command, value):
    msg = cli_error(run_cli, _command_argv(command, ["--case", value]))
    _maybe_skip_other_requirements(msg, command)
    assert msg == f"no paper case {value}; cases are 1–25"
    assert msg == api_error(paper_case, int(value))


@pytest.mark.parametrize("command", _commands_with("--case"))
@pytest.mark.parametrize("value", ["abc", "2.5"])
def test_case_not_an_integer(run_cli, command, value):
    msg = cli_error(run_cli, _command_argv(command, ["--case", value]))
    assert "--case" in msg and repr(value) in msg
    # the API names the value too
    assert "no paper case" in api_error(paper_case, value if value == "abc" else float(value))


# ================================================================= sanity of the harness
def test_good_input_passes_the_same_harness(run_cli, tmp_path):
    """The contract checks above can fail: a good file gives status 0 and no stderr."""
    path = tmp_path / "good.toml"
    path.write_text(CASE5_TOML)
    status, out, err = run_cli(["derive", "--params", path, "--json"])
    assert status == 0 and err == "" and '"qTu"' in out
    status, out, err = run_cli(["predict", "--tf", "1", "1 3 3 1", "--fmin", "0.05",
                                "--fmax", "1", "--json"])
    assert status == 0 and err == ""
