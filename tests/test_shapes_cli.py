"""The relay options on the command line: every command that takes ``--relay-height``
takes ``--relay-levels``, ``--dead-zone`` and ``--input`` and gives a result or a
one-line reason (exit status 2, no traceback)."""
import json

import numpy as np
import pytest

TF = ["--tf", "30", "1,6,11,6"]
SHAPE_OPTIONS = [["--dead-zone", "0.1"], ["--dead-zone", "0.1", "--hysteresis", "0.05"],
                 ["--relay-levels", "2", "-1"], ["--input", "0.3", "--hysteresis", "0.05"],
                 ["--dead-zone", "0.1", "--hysteresis", "0.05", "--delay", "0.3"]]


@pytest.mark.parametrize("opts", SHAPE_OPTIONS, ids=lambda o: " ".join(o))
def test_predict_and_simulate_take_every_shape(run_cli, opts):
    status, out, err = run_cli(["predict", *TF, *opts, "--json"])
    assert status == 0, err
    d = json.loads(out)
    assert d["limit_cycles"] and all(c["period_s"] > 0 for c in d["limit_cycles"])
    assert d["relay"]["dead_zone"] == (0.1 if "--dead-zone" in opts else 0.0)
    stable = [c for c in d["limit_cycles"] if c["valid"] and c["orbitally_stable"]]
    assert stable
    status, out, err = run_cli(["simulate", *TF, *opts, "--json"])
    assert status == 0, err
    assert json.loads(out)["status"] == "ok"


def test_delayed_simulate_until_steady(run_cli):
    """``--duration steady`` for a delayed loop: the FOPDT relay cycle of period
    ``2 ln(2 e^{0.5} - 1)`` (closed form; 1e-9: the event simulator's switch times are
    exact to ~1e-15 s, the steady test passes at 1e-6 of the section states)."""
    status, out, err = run_cli(["simulate", "--tf", "1", "1 1", "--delay", "0.5",
                                "--duration", "steady", "--json"])
    assert status == 0, err
    d = json.loads(out)
    assert d["stopped_by"] == "periodic"
    assert d["steady"]["period_s"] == pytest.approx(2 * np.log(2 * np.exp(0.5) - 1), rel=1e-9)


@pytest.mark.parametrize("argv", [
    ["locus", *TF, "--dead-zone", "0.1", "--json"],
    ["continue", *TF, "--param", "dead_zone", "0:0.2", "--steps", "5"],
    ["autotune", "--tf", "1", "1,3,3,1", "--delay", "0.5", "--input", "0.2"],
    ["predict", *TF, "--relay-levels", "1", "1"],
    ["predict", *TF, "--dead-zone", "-0.1"],
], ids=lambda a: " ".join(a[:1] + a[-2:]))
def test_one_line_reason(run_cli, argv):
    status, out, err = run_cli(argv)
    assert status == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err


def test_continue_takes_the_new_parameters(run_cli):
    """``continue`` in the dead zone (the fold at 0.3286, tests/test_shapes.py) and in the
    input of a delayed loop: a diagram with its branch."""
    status, out, err = run_cli(["continue", *TF, "--dead-zone", "0.1", "--param", "dead_zone",
                                "0.1:0.4", "--steps", "10", "--json"])
    assert status == 0, err
    d = json.loads(out)
    assert [b["type"] for b in d["bifurcations"]] == ["fold"]
    status, out, err = run_cli(["continue", "--tf", "2", "1,3,2", "--delay", "0.5",
                                "--hysteresis", "0.05", "--param", "input", "0:0.2",
                                "--steps", "5", "--json"])
    assert status == 0, err
    assert json.loads(out)["branches"]


def test_symmetric_levels_are_the_relay_height(run_cli):
    """``--relay-levels D -D`` is ``--relay-height D``: the same prediction, key by key."""
    a = run_cli(["predict", *TF, "--relay-height", "1.5", "--hysteresis", "0.05", "--json"])
    b = run_cli(["predict", *TF, "--relay-levels", "1.5", "-1.5", "--hysteresis", "0.05",
                 "--json"])
    assert a[0] == b[0] == 0
    assert json.loads(a[1]) == json.loads(b[1])
