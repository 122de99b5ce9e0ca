"""Every command over a table of extreme values (issue 30, "Done when").

Each numeric option of each command gets +-0, the smallest normal and subnormal
doubles, 1e308, NaN, +-inf, huge counts and tiny steps.  Whatever the value, the command
answers (status 0: its JSON is strict, no NaN/Infinity, every null with its reason; its
stderr holds no message) or refuses in one line (status 2, no traceback).  The runs are
in-process (``run_cli``) and use small loops, so that the values which pass do little
work; none may hang (the suite's ``--durations`` lists them).
"""
from __future__ import annotations

import pytest
from contract import assert_answer

FLOATS = ["0", "-0", "2.2250738585072014e-308", "-1e-308", "5e-324", "1e308", "-1e308",
          "nan", "inf", "-inf"]
COUNTS = ["0", "-1", "2.5", "1e12", "1e308", "nan", "inf"]

PLAIN = ["--tf", "1", "1 3 3 1"]
DELAYED = ["--tf", "1", "1 1", "--delay", "0.5"]

#: (id, argv before the value, option, values, argv after the value); the option is
#: None where the value is spliced into the argv itself ({} in the argv)
TABLE = [
    # ---- locus
    *[("locus", ["locus", *PLAIN, "--json"], opt, FLOATS, [])
      for opt in ("--fmin", "--fmax", "--hysteresis", "--relay-height", "--delay", "--input",
                  "--dead-zone")],
    ("locus", ["locus", *PLAIN, "--json"], "--harmonics", COUNTS + ["1000001"], []),
    ("locus", ["locus", *PLAIN, "--json"], "--points", COUNTS + ["15", "2000001"], []),
    # ---- predict: a --tf loop, the castor, a delayed loop
    *[("predict", ["predict", *PLAIN, "--no-census", "--json"], opt, FLOATS, [])
      for opt in ("--fmin", "--fmax", "--hysteresis", "--relay-height", "--delay", "--input",
                  "--dead-zone")],
    ("predict", ["predict", *PLAIN, "--no-census", "--json"], "--harmonics",
     COUNTS + ["1000001"], []),
    *[("predict-castor", ["predict", "--case", "5", "--no-census", "--json"], opt, FLOATS, [])
      for opt in ("--fmin", "--fmax", "--hysteresis", "--relay-height")],
    *[("predict-delay", ["predict", *DELAYED, "--no-census", "--json"], opt, FLOATS, [])
      for opt in ("--fmin", "--fmax", "--hysteresis")],
    ("predict-tf-num", ["predict", "--tf"], None, FLOATS, ["1 3 3 1", "--json"]),
    ("predict-tf-den", ["predict", "--tf", "1", "1 3 3"], None, FLOATS, ["--json"]),
    ("predict-case", ["predict", "--case"], None, COUNTS, ["--json"]),
    # ---- simulate
    *[("simulate", ["simulate", *PLAIN, "--duration", "2", "--json"], opt, FLOATS, [])
      for opt in ("--hysteresis", "--relay-height", "--delay")],
    ("simulate", ["simulate", *PLAIN, "--json"], "--duration", FLOATS + ["1e-9", "steady"], []),
    ("simulate-delay", ["simulate", *DELAYED, "--json"], "--duration", FLOATS, []),
    ("simulate-initial", ["simulate", *PLAIN, "--duration", "2", "--json", "--initial"], None,
     [f"{v},0,0" for v in FLOATS], []),
    # ---- sweep (a castor): the axis, its count, the band, the workers
    ("sweep-count", ["sweep", "--case", "5", "--workers", "1", "--json", "--param", "v"], None,
     [f"15:25:{c}" for c in COUNTS], []),
    ("sweep-lo", ["sweep", "--case", "5", "--workers", "1", "--json", "--param", "v"], None,
     [f"{v}:25:2" for v in FLOATS], []),
    *[("sweep", ["sweep", "--case", "5", "--workers", "1", "--json", "--param", "v", "15:25:2"],
       opt, FLOATS, []) for opt in ("--fmin", "--fmax")],
    ("sweep-workers", ["sweep", "--case", "5", "--json", "--param", "v", "15:25:2"],
     "--workers", ["0", "-1", "1e308", "nan"], []),
    # ---- continue: both ends of the range, the steps, the band
    ("continue-start", ["continue", *PLAIN, "--steps", "3", "--json", "--param",
                        "relay_height"], None, [f"{v}:1.2" for v in FLOATS], []),
    ("continue-stop", ["continue", *PLAIN, "--steps", "3", "--json", "--param",
                       "relay_height"], None, [f"1:{v}" for v in FLOATS], []),
    ("continue-steps", ["continue", *PLAIN, "--json", "--param", "relay_height", "1:1.2"],
     "--steps", COUNTS + ["1", "10000000"], []),
    *[("continue", ["continue", *PLAIN, "--steps", "3", "--json", "--param", "relay_height",
                    "1:1.2"], opt, FLOATS, []) for opt in ("--fmin", "--fmax")],
    # ---- autotune: a delayed process, and the measured experiment
    *[("autotune", ["autotune", *DELAYED, "--json"], opt, FLOATS, [])
      for opt in ("--fmin", "--fmax", "--hysteresis", "--relay-height")],
    ("autotune-period", ["autotune", "--measured-amplitude", "0.39", "--static-gain", "1",
                         "--json", "--measured-period"], None, FLOATS, []),
    ("autotune-amplitude", ["autotune", "--measured-period", "1.66", "--static-gain", "1",
                            "--json", "--measured-amplitude"], None, FLOATS, []),
    ("autotune-gain", ["autotune", "--measured-period", "1.66", "--measured-amplitude",
                       "0.39", "--json", "--static-gain"], None, FLOATS, []),
    # ---- paper (only values it refuses: a valid one would compute the whole report)
    ("paper-workers", ["paper", "--quick", "--workers"], None, ["0", "-1", "1e308", "nan"], []),
    # ---- cases, derive
    ("cases", ["cases", "--json", "--case"], None, COUNTS, []),
    ("derive", ["derive", "--json", "--case"], None, COUNTS, []),
]

CASES = []
for cid, before, opt, values, after in TABLE:
    for v in values:
        argv = [*before, *([opt] if opt else []), v, *after]
        CASES.append(pytest.param(argv, id=f"{cid}{' ' + opt if opt else ''}={v}"))


@pytest.mark.parametrize("argv", CASES)
def test_extreme_value(run_cli, argv):
    status, out, err = run_cli(argv)
    assert_answer(status, out, err, json_out="--json" in argv)


def test_non_finite_numbers_become_null_with_their_reason():
    """``json_ready`` (every --json output goes through it): NaN and +-inf become null,
    and the same object says why, for a value and for an item of a list."""
    import json
    import math

    from castor_tsypkin._protocol import NULL_REASONS, json_ready

    d = json_ready({"a": 1.0, "b": math.nan, "c": [1.0, math.inf], "d": {"e": -math.inf},
                    "z": None})
    text = json.dumps(d, allow_nan=False)               # strict: no NaN/Infinity token
    assert d["b"] is None and d["c"] == [1.0, None] and d["z"] is None
    assert set(d[NULL_REASONS]) == {"b", "c[1]"}
    assert d[NULL_REASONS]["b"].startswith("nan") and "+inf" in d[NULL_REASONS]["c[1]"]
    assert d["d"][NULL_REASONS] == {"e": d["d"][NULL_REASONS]["e"]}
    assert "-inf" in d["d"][NULL_REASONS]["e"]
    assert json.loads(text) == d


def test_a_command_whose_result_holds_nan_prints_null_and_why(run_cli, monkeypatch):
    """A result with undefined numbers (no phase crossover: the true ultimate point is
    NaN) gives strict JSON whose nulls carry their reasons in the same object."""
    from contract import strict_json, walk

    import castor_tsypkin.relay.autotune as at

    monkeypatch.setattr(at, "ultimate_point", lambda *a, **k: (float("nan"),) * 3)
    status, out, err = run_cli(["autotune", "--tf", "1", "1 1", "--delay", "0.5", "--json"])
    assert status == 0
    reasons = {k for obj in walk(strict_json(out)) for k in obj.get("null_reasons", {})}
    assert "ultimate_gain" in reasons
