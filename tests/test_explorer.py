"""The explorer without a browser: its parameter table, the page's state and views, the
latest-only worker, stale results, the CLI's errors and the package without Panel.

What the page shows must be what the API gives: the expected numbers here come from
direct calls of ``predict`` / ``locus_crossings`` on a loop built independently of the
explorer (``CastorParameters.replace``, ``tf_relay_system``); the browser tests
(test_explorer_browser.py) check that the page shows them.
"""
from __future__ import annotations

import os
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from castor_tsypkin import paper_case, predict, tf_relay_system
from castor_tsypkin.castor.parameters import PARAMETER_UNITS, CastorParameters
from castor_tsypkin.explorer.model import Session, Worker, cycle_rows, same_orbit
from castor_tsypkin.explorer.parameters import GROUPS, as_loop, build_loop, parameter_table

ROOT = Path(__file__).resolve().parents[1]
CASE5 = paper_case(5)


def _freqs(pred):
    return [lc.frequency_hz for lc in pred.limit_cycles]


# ------------------------------------------------------------------ the parameter table
def test_castor_table_is_the_castor_fields_then_relay_and_band():
    table = parameter_table(CASE5)
    names = [p.name for p in table]
    fields = [n for n in CastorParameters.field_names() if n not in ("t_prime_m", "name")]
    assert names == fields + ["relay_high", "relay_low", "hysteresis", "dead_zone", "input",
                              "fmin", "fmax"]
    assert [p.group for p in table] == sorted((p.group for p in table), key=GROUPS.index)
    for p in table[:len(fields)]:
        assert p.value == getattr(CASE5, p.name) and p.unit == PARAMETER_UNITS[p.name]
        # every castor field has a slider, and its range holds the value
        assert p.slider in ("log", "linear") and p.low <= p.value <= p.high
    by = {p.name: p for p in table}
    # the castor's classical relay: levels +-1, no hysteresis, dead zone or input
    assert [by[n].value for n in ("relay_high", "relay_low", "hysteresis", "dead_zone",
                                  "input")] == [1.0, -1.0, 0.0, 0.0, 0.0]
    # a zero has no natural range: no slider; the levels get a decade on their side of 0
    assert [by[n].slider for n in ("hysteresis", "dead_zone", "input")] == ["", "", ""]
    assert (by["relay_low"].slider, by["relay_low"].low, by["relay_low"].high) == ("log", -10.0, -0.1)
    assert (by["fmin"].value, by["fmax"].value) == (1.0, 40.0)


def test_tf_table_has_the_delay_and_no_castor_fields():
    rs = tf_relay_system("1", "1 3 3 1", relay_height=2.0, hysteresis=0.05, delay=0.3)
    by = {p.name: p for p in parameter_table(rs)}
    assert list(by) == ["relay_high", "relay_low", "hysteresis", "dead_zone", "input",
                        "delay", "fmin", "fmax"]
    assert [by[n].value for n in ("relay_high", "relay_low", "hysteresis", "delay")] == [
        2.0, -2.0, 0.05, 0.3]
    assert by["delay"].slider == "linear" and by["delay"].low == 0.0 and by["delay"].unit == "s"


def test_build_loop_applies_every_group():
    loop = as_loop(CASE5)
    table = parameter_table(loop)
    values = {p.name: p.value for p in table}
    values.update(k=2e5, relay_high=0.5, relay_low=-0.25, hysteresis=0.01, dead_zone=0.02,
                  input=0.1, fmin=2.0, fmax=30.0)
    new = build_loop(loop, table, values)
    assert new.params == CASE5.replace(k=2e5)
    expect = CASE5.replace(k=2e5).relay_system()
    np.testing.assert_array_equal(new.system.A, expect.A)
    from castor_tsypkin.relay.shapes import Relay

    assert new.system.relay == Relay(0.5, -0.25, dead_zone=0.02, hysteresis=0.01)
    assert new.system.input == 0.1
    assert new.band_hz == (2.0, 30.0)
    rs = tf_relay_system("1", "1 3 3 1", delay=0.3)
    t2 = parameter_table(rs)
    v2 = dict({p.name: p.value for p in t2}, delay=0.7)
    assert build_loop(rs, t2, v2).system.delay == 0.7


# ------------------------------------------------------------------ the page's state
def test_session_shows_the_fast_prediction_of_each_change():
    s = Session(CASE5)
    assert s.generation == 0
    assert [r.frequency_hz for r in s.view.rows] == _freqs(
        predict(CASE5, sliding_orbits=False, census=False))
    view = s.set_text("k", "1.5e5")
    assert s.generation == view.generation == 1 and s.values["k"] == 1.5e5
    # the crossings of an independently built castor with that stiffness
    expect = predict(CASE5.replace(k=1.5e5), sliding_orbits=False, census=False)
    assert [r.frequency_hz for r in view.rows] == _freqs(expect)
    assert [r.label for r in view.rows] == [
        "unstable cycle" if lc.valid else "sliding at the switch (32)"
        for lc in expect.limit_cycles]


@pytest.mark.parametrize("name, text, message", [
    ("k", "abc", "k must be a number, got 'abc' [N/m]"),
    ("k", "-5", "k must be > 0, got -5.0 [N/m]"),
    ("k", "1e999", "k must be finite, got '1e999' [N/m]"),
    ("alpha_deg", "95", "alpha_deg must satisfy 0 <= alpha_deg < 90, got 95.0 [deg]"),
    ("relay_high", "0", "relay levels must satisfy high > 0 > low, got high=0, low=-1 "
                        "[units of w]"),
    ("relay_low", "0.5", "relay levels must satisfy high > 0 > low, got high=1, low=0.5"),
    ("hysteresis", "-0.1", "hysteresis must be >= 0, got -0.1 [units of y]"),
    ("dead_zone", "-1", "dead_zone must be >= 0, got -1 [units of y]"),
    ("input", "x", "input must be a number, got 'x' [units of y]"),
    ("fmin", "50", "fmin must be below fmax"),
])
def test_a_bad_value_is_refused_with_the_api_message(name, text, message):
    s = Session(CASE5)
    before = (dict(s.values), s.generation, s.view)
    with pytest.raises(ValueError) as info:
        s.set_text(name, text)
    assert message in str(info.value)
    assert s.errors == {name: str(info.value)}
    assert (s.values, s.generation, s.view) == before      # nothing applied
    assert s.texts[name] == text                           # the field keeps what was typed
    s.set_text(name, str(before[0][name]))                 # a valid value clears it
    assert s.errors == {} and s.generation == 1


@pytest.mark.parametrize("name, text", [("relay_low", "-0.5"), ("dead_zone", "0.002"),
                                        ("input", "0.001")])
def test_every_relay_shape_is_analysed(name, text):
    """The relay shapes predict takes (asymmetric levels, a dead zone, an input): the
    field is applied and the fast view is the prediction of that loop."""
    s = Session(CASE5)
    view = s.set_text(name, text)
    assert s.errors == {} and s.generation == 1
    assert view.prediction.system.relay.to_dict() == s.loop.system.relay.to_dict()


def test_rows_list_each_distinct_orbit_once_with_its_crossings():
    """Case 5: the asymmetric 7.3078 Hz orbit is reached from both sliding crossings
    (4.342 and 8.7475 Hz); it is one row, found from both."""
    pred = predict(CASE5)
    rows = cycle_rows(pred)
    cyc = [r for r in rows if r.kind == "cycle"]
    orb = [r for r in rows if r.kind == "orbit"]
    assert [r.frequency_hz for r in cyc] == _freqs(pred)
    found = [lc.sliding_orbit for lc in pred.limit_cycles if lc.sliding_orbit is not None]
    found += [lc.unstable_sliding_orbit for lc in pred.limit_cycles
              if lc.unstable_sliding_orbit is not None]
    distinct = []
    for o in found:
        if not any(same_orbit(o, d) for d in distinct):
            distinct.append(o)
    assert len(orb) == len(distinct) == 3
    stable = [r for r in orb if r.stability == "stable"]
    assert len(stable) == 1 and stable[0].label == "asymmetric sliding orbit"
    assert stable[0].origin == "from 4.3420, 8.7475 Hz"
    # the attractor the census reports is that orbit
    att = [a for a in pred.attractors if a.kind == "asymmetric"]
    assert len(att) == 1 and abs(att[0].frequency_hz - stable[0].frequency_hz) < 1e-9


# ------------------------------------------------------------------ the worker
def test_worker_runs_only_the_newest_waiting_job_of_a_kind():
    w = Worker()
    gate = threading.Event()
    ran, done = [], []
    finished = threading.Event()

    def job(i):
        def run():
            if i == 0:
                gate.wait(5)
            ran.append(i)
            return i
        return run

    def record(result, error):
        done.append(result)
        if result == 3:
            finished.set()

    w.submit("full", job(0), record)
    time.sleep(0.05)                 # job 0 is running, blocked on the gate
    for i in (1, 2, 3):              # each replaces the one waiting before it
        w.submit("full", job(i), record)
    gate.set()
    assert finished.wait(5)
    assert ran == [0, 3] and done == [0, 3]
    w.close()


def test_worker_reports_an_error_and_goes_on():
    w = Worker()
    got = []
    ok = threading.Event()
    w.submit("a", lambda: 1 / 0, lambda r, e: got.append(type(e).__name__))
    w.submit("b", lambda: 7, lambda r, e: (got.append(r), ok.set()))
    assert ok.wait(5)
    assert got == ["ZeroDivisionError", 7]
    w.close()


# ------------------------------------------------------------------ the Panel app
pn = pytest.importorskip("panel")


def _wait(cond, timeout=60.0):
    t0 = time.monotonic()
    while not cond():
        assert time.monotonic() - t0 < timeout, "timed out"
        time.sleep(0.01)


def test_explore_returns_a_panel_object_that_renders():
    import castor_tsypkin
    from castor_tsypkin.explorer.app import ExplorerApp, ParamField

    app = castor_tsypkin.explore(CASE5)
    try:
        assert isinstance(app, ExplorerApp) and isinstance(app, pn.viewable.Viewer)
        root = pn.panel(app).get_root()        # the Bokeh models a notebook would show
        assert root is not None
        fields = {f.testid for f in app.fields.values()}
        assert {"k", "v", "s", "alpha_deg", "mu", "R", "M_w", "I_s", "relay_high",
                "relay_low", "hysteresis", "dead_zone", "input"} <= fields
        assert all(isinstance(f, ParamField) for f in app.fields.values())
        assert "8.7475 Hz" in app.crossings.object
    finally:
        app.close()


def test_a_stale_census_never_replaces_a_newer_one(monkeypatch):
    """The census of parameter set 1 finishes after set 2 was typed: the page drops it
    and shows set 2's."""
    from castor_tsypkin.explorer import app as app_mod

    gate = threading.Event()
    real = app_mod.full_view
    finished = []

    def slow_full_view(loop, generation):
        if generation == 1:
            gate.wait(30)
        out = real(loop, generation)
        finished.append(generation)
        return out

    monkeypatch.setattr(app_mod, "full_view", slow_full_view)
    app = app_mod.ExplorerApp(CASE5)
    try:
        _wait(lambda: 0 in finished and app._full is not None)
        app.set_value("k", 1.5e5)            # set 1: its census waits on the gate
        time.sleep(0.05)
        app.set_value("k", 1.2e5)            # set 2: waits behind set 1 in the worker
        gate.set()
        _wait(lambda: 2 in finished and app._full is not None)
        assert finished == [0, 1, 2]
        assert app._full.generation == 2 == app.session.generation
        expect = predict(CASE5.replace(k=1.2e5))
        assert [r.frequency_hz for r in app._full.rows if r.kind == "cycle"] == _freqs(expect)
        assert "parameter set 2" in app.crossings.object
    finally:
        app.close()


def test_bad_values_leave_the_page_on_the_last_valid_set():
    from castor_tsypkin.explorer.app import ExplorerApp

    app = ExplorerApp(CASE5)
    try:
        for i in range(100):
            app.set_value("k", f"-{i + 1}" if i % 2 else f"x{i}")
        assert "Not applied" in app.message.object and "k must be" in app.message.object
        assert app.fields["k"].invalid and app.session.generation == 0
        assert "8.7475 Hz" in app.crossings.object
        app.set_value("k", 1.5e5)
        f = max(_freqs(predict(CASE5.replace(k=1.5e5), sliding_orbits=False, census=False)))
        assert f"{f:.4f} Hz" in app.crossings.object
        assert not app.fields["k"].invalid and app.message.object.count("<li>") == 0
    finally:
        app.close()


def test_truncated_locus_crossings_are_those_of_locus_crossings():
    from castor_tsypkin import locus_crossings
    from castor_tsypkin.explorer.app import ExplorerApp

    app = ExplorerApp(CASE5)
    try:
        app.harmonics_field.text = "5"
        _wait(lambda: app._truncated is not None)
        expect = [c.frequency_hz for c in locus_crossings(CASE5, harmonics=5)]
        assert [c[0] for c in app._truncated.crossings] == expect
        assert ", ".join(f"{f:.4f}" for f in expect) in app.truncated.object
        app.harmonics_field.text = "0"
        assert "harmonics must be a positive integer" in app.message.object
    finally:
        app.close()


def test_simulation_from_the_stable_orbit_stays_on_it():
    """Two methods: the event-exact simulation started on the stable sliding orbit of
    case 5 ends on it (its steady frequency is the Newton orbit's)."""
    from castor_tsypkin.explorer.app import ExplorerApp

    app = ExplorerApp(CASE5)
    try:
        _wait(lambda: app._full is not None)
        key = next(r.key for r in app._full.rows if r.kind == "orbit" and r.stability == "stable")
        app.select.value = key
        orbit = app._selected_row().source
        app._on_simulate()
        _wait(lambda: app._simulation is not None)
        sim = app._simulation
        # 20 periods of the orbit from its own section state
        assert sim.row_key == key and abs(sim.t[-1] - 20 * orbit.period_s) < 1e-12
        f_sim = float(sim.summary[1].split("end of the run: ")[1].split(" Hz")[0])
        # the steady analysis measures the period from the last switch times of the
        # run (exact event roots), the orbit's from Newton: 1e-4 Hz is the 4-decimal
        # print of the summary line, far above their ~1e-9 disagreement
        assert abs(f_sim - orbit.frequency_hz) <= 1e-4
    finally:
        app.close()


# ------------------------------------------------------------------ the command line
def test_explore_without_panel_says_how_to_install_it(run_cli, monkeypatch):
    monkeypatch.setitem(sys.modules, "panel", None)     # "import panel" fails
    status, out, err = run_cli(["explore", "--case", "5", "--no-browser"])
    assert status == 2 and out == ""
    assert err.count("\n") == 1 and 'pip install "castor_tsypkin[explore]"' in err


@pytest.mark.parametrize("argv, words", [
    (["--case", "5", "--port", "70000"], "port must be an integer 0-65535"),
    (["--case", "5", "--port", "abc"], "port must be an integer"),
    (["--case", "99"], "case"),
    (["--case", "5", "--delay", "0.1"], "--delay needs a --tf loop"),
    (["--tf", "1", "1 1", "--relay-height", "-1"], "relay_height must be > 0"),
    (["--case", "5", "--fmin", "50"], "fmin must be below fmax"),
    (["--case", "5", "--dead-zone", "-0.1"], "dead_zone must be >= 0"),
    (["--case", "5", "--relay-levels", "1", "0.5"], "relay"),
])
def test_bad_command_line_is_one_line_and_status_2(run_cli, argv, words):
    status, out, err = run_cli(["explore", *argv, "--no-browser"])
    assert status == 2 and out == "" and err.count("\n") == 1, err
    assert words in err and "Traceback" not in err


def test_a_port_in_use_is_one_line_and_status_2(run_cli):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        status, out, err = run_cli(["explore", "--case", "5", "--no-browser", "--port", port])
    assert status == 2 and out == "" and err.count("\n") == 1
    assert f"port {port} is in use on 127.0.0.1" in err


def test_the_package_and_the_other_commands_work_without_panel():
    """In an interpreter where Panel (and Bokeh) cannot be imported: the package, the
    explorer's model and every other command import, predict runs, and
    ``castor_tsypkin.explore`` says how to install Panel."""
    code = "\n".join([
        "import sys",
        "sys.modules['panel'] = None; sys.modules['bokeh'] = None",
        "import castor_tsypkin",
        "from castor_tsypkin.cli import build_parser, main",
        "from castor_tsypkin.explorer.model import Session",
        "build_parser()",
        "assert main(['predict', '--case', '5', '--no-census', '--json']) == 0",
        "Session(castor_tsypkin.paper_case(5))",
        "try:",
        "    castor_tsypkin.explore(castor_tsypkin.paper_case(5))",
        "except ImportError as exc:",
        "    print('IMPORT-ERROR', exc)",
    ])
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env=env, cwd=ROOT, timeout=600)
    assert res.returncode == 0, res.stderr
    last = res.stdout.strip().splitlines()[-1]
    assert last.startswith("IMPORT-ERROR") and "castor_tsypkin[explore]" in last


def test_a_loop_with_delay_has_its_delay_field():
    """A ``--tf`` loop with dead time: the delay is a field; a new delay gives the
    exact delayed cycles of ``predict`` for a loop built with that delay, and the page
    lists the attractors of its census."""
    from castor_tsypkin.explorer.app import ExplorerApp

    rs = tf_relay_system("1", "1 3 3 1", delay=0.5)
    app = ExplorerApp(rs)
    try:
        assert "delay" in app.fields and app.fields["delay"].text == "0.5"
        app.set_value("delay", 0.3)
        band = app.session.loop.band_hz
        expect = predict(tf_relay_system("1", "1 3 3 1", delay=0.3), band_hz=band)
        assert [r.frequency_hz for r in app.session.view.rows] == _freqs(expect)
        assert f"{_freqs(expect)[0]:.4f} Hz" in app.crossings.object
        _wait(lambda: app._full is not None)
        # the census of the delayed loop (relay/delayed_census.py): its attractors, as
        # predict reports them
        import html

        assert html.escape(expect.attractors[0].summary()) in app.attractors.object
        app.set_value("delay", "-1")
        assert "delay must be &gt;= 0, got -1.0 [s]" in app.message.object   # HTML-escaped
    finally:
        app.close()
