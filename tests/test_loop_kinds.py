"""Every feature on every kind of loop (issue 30, item 5).

Each command runs over the loop kinds: plain, hysteresis, delay, integrator, undamped,
double integrator, and the new relay shapes (dead zone, asymmetric levels, constant
input).  It answers with strict JSON (status 0), or refuses in one line saying why
(status 2) exactly where this file expects it:

* ``GENUINE``: the loop has no such answer (``autotune`` of a loop whose closed orbits
  form a neutral family has no isolated oscillation to tune on), or the feature is
  defined for the symmetric two-position relay only (the locus crossings), or the input
  is not an experiment (``autotune`` with a constant input at the relay), and the
  command says so.

Every other pair answers, the relay shapes included.
"""
from __future__ import annotations

import pytest
from contract import assert_answer, assert_one_line_error, strict_json

KINDS = {
    "plain": ["--tf", "1", "1 3 3 1"],
    "hysteresis": ["--tf", "1", "1 3 3 1", "--hysteresis", "0.05"],
    "delay": ["--tf", "1", "1 1", "--delay", "0.5"],
    "integrator": ["--tf", "1", "1 2 1 0"],                 # 1/(p (p+1)^2)
    "undamped": ["--tf", "11", "1 0 1"],
    "double_integrator": ["--tf", "1", "1 0 0"],
    "dead_zone": ["--tf", "1", "1 3 3 1", "--dead-zone", "0.05"],
    "asymmetric": ["--tf", "1", "1 3 3 1", "--relay-levels", "1.5", "-1"],
    "input": ["--tf", "1", "1 3 3 1", "--input", "0.1"],
}
COMMANDS = {
    "locus": lambda k: ["locus", *k, "--json"],
    "predict": lambda k: ["predict", *k, "--json"],
    "simulate": lambda k: ["simulate", *k, "--duration", "steady", "--json"],
    "continue": lambda k: ["continue", *k, "--param", "relay_height", "1:1.2", "--steps", "3",
                           "--json"],
    "autotune": lambda k: ["autotune", *k, "--json"],
}
#: (command, kind) -> a fragment of the one-line reason: where there is genuinely no
#: answer, or the feature is not built for the kind
GENUINE = {
    ("autotune", "undamped"): "no stable relay oscillation",
    ("autotune", "double_integrator"): "no stable relay oscillation",
    # the locus crossings are the cycles of the symmetric two-position relay only; the
    # other shapes' cycles solve their switching conditions (predict)
    **{("locus", k): "its cycles come from predict()" for k in ("dead_zone", "asymmetric",
                                                                "input")},
    # the experiment's log is in deviation variables, the relay acting on e = -y: a
    # constant input at the relay is not an experiment (a biased one is the levels)
    ("autotune", "input"): "input must be 0 for the predicted experiment",
}


@pytest.mark.parametrize("kind", list(KINDS))
@pytest.mark.parametrize("command", list(COMMANDS))
def test_command_on_loop_kind(run_cli, command, kind):
    status, out, err = run_cli(COMMANDS[command](KINDS[kind]))
    if (command, kind) in GENUINE:
        assert_one_line_error(status, out, err, GENUINE[(command, kind)])
        return
    assert status == 0, err
    d = assert_answer(status, out, err, json_out=True)
    _check(command, kind, d)


def _check(command, kind, d):
    """What each answer must hold, beyond being strict JSON."""
    if command == "simulate":
        # --duration steady on every kind: it says how the run stopped
        assert d["steady_stop"] in ("periodic", "rest", "cap", "diverged", "zeno")
        if kind in ("plain", "hysteresis", "delay", "undamped", "double_integrator"):
            assert d["steady_stop"] == "periodic"
    if command == "predict":
        kinds = [a["kind"] for a in d["attractors"]]
        if kind in ("undamped", "double_integrator"):
            assert kinds == ["neutral_family"]
        elif kind in ("asymmetric", "input"):
            # unequal levels or an input: the oscillation has a non-zero mean
            assert "asymmetric" in kinds
        else:
            # the census on every loop (the delayed one included): the attractor the
            # relay loop settles on
            assert "symmetric" in kinds
    if command == "autotune":
        assert d["period_s"] > 0 and d["amplitude_output"] > 0


def test_delayed_census_matches_a_simulation(run_cli):
    """The census of 1/(p^2+0.1p+1) e^{-5.5p} follows its unstable cycles; every periodic
    attractor it reports is an oscillation the loop has: the simulation from a small
    start settles on one of them (frequency to 1e-6, the periodicity tolerance; the
    census's attractors are themselves steady states of runs of the same simulator from
    other starts, so a second start is the independent check)."""
    status, out, err = run_cli(["predict", "--tf", "1", "1 0.1 1", "--delay", "5.5", "--json"])
    assert status == 0
    atts = strict_json(out)["attractors"]
    assert {a["kind"] for a in atts} >= {"symmetric"}
    status, out, err = run_cli(["simulate", "--tf", "1", "1 0.1 1", "--delay", "5.5",
                                "--duration", "steady", "--json"])
    st = strict_json(out)["steady"]
    assert any(abs(a["frequency_hz"] / st["frequency_hz"] - 1) < 1e-6 for a in atts
               if a["frequency_hz"] is not None)
