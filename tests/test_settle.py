"""``simulate(duration="steady")`` and the warning on an unsettled fixed-length run.

Reference: the Piiroinen-Kuznetsov loop's stable orbit, T = 5.961837 s, found by Newton
on the exact return map (the census), a method independent of the simulator's
periodicity test.
"""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from castor_tsypkin import paper_case, predict, simulate, tf_relay_system
from castor_tsypkin.relay.filippov import FilippovFlow
from castor_tsypkin.relay.settle import STEADY_CAP_S, run_until_steady

PK = ([1, -2, 1], [1, 3.5, 627.5, 625])


def test_steady_duration_runs_until_periodic_and_says_so():
    rs = tf_relay_system(*PK)
    short = simulate(rs, initial="small")                     # the default 20 s
    assert not short.steady.periodic
    assert any(n.startswith("warning: the run has not settled") for n in short.notes)
    assert short.stopped_by is None
    res = simulate(rs, initial="small", duration="steady")
    assert res.stopped_by == "periodic" and res.steady.periodic
    assert 20.0 < res.duration_s <= STEADY_CAP_S
    assert any("until the periodicity test passed" in n for n in res.notes)
    orbit = [a for a in predict(rs, band_hz=None).attractors if a.periodic]
    assert len(orbit) == 1
    # both exact to rounding; the simulator's test passes at 1e-6
    assert res.steady.period_s == pytest.approx(orbit[0].period_s, rel=1e-6)
    assert res.steady.period_s == pytest.approx(5.961837, abs=5e-7)
    assert not any(n.startswith("warning") for n in res.notes)


def test_steady_duration_stops_at_the_cap_for_non_periodic_motion():
    """Case 15 is not periodic (the census: quasi-periodic or chaotic): the run stops at
    the cap (40 s here, to keep the test short) and says so; the one run is continuous
    (its segments join end to start)."""
    rs = paper_case(15).relay_system()
    flow = FilippovFlow(rs)
    x0 = np.array([1e-5, 0.0, 1e-5, 0.0])
    segs, t, st, why = run_until_steady(flow, x0, cap_s=40.0)
    assert why == "cap" and t == pytest.approx(40.0)
    assert st is not None and not st.periodic
    joins = [(a, b) for a, b in zip(segs[:-1], segs[1:]) if a.end == "end"]
    assert joins                                   # 20 s, then extended to 40 s
    for a, b in joins:
        assert a.t1 == b.t0 and np.array_equal(a.x1, b.x0)


def test_cli_duration_steady_json():
    out = subprocess.run([sys.executable, "-m", "castor_tsypkin", "simulate", "--tf", "1 -2 1",
                          "1 3.5 627.5 625", "--duration", "steady", "--json"],
                         capture_output=True, text=True, check=True).stdout
    d = json.loads(out)
    assert d["steady_stop"] == "periodic" and d["steady"]["periodic"]
    assert d["steady"]["period_s"] == pytest.approx(5.961837, abs=5e-7)
