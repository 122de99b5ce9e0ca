"""The event-exact flow, its periodic orbits and the census on every relay shape: dead
zone with and without hysteresis, asymmetric levels, a constant input, sliding on the
dead-zone thresholds, and the rest of the dead band.

The reference is ``oracles.ivp_relay``: ``scipy.integrate.solve_ivp`` (DOP853,
``rtol = 1e-12``, ``atol = 1e-14``) restarted at every switch, with the relay's rules
written out there, independent of the package's switching table, exponentials and root
finder.
"""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from oracles.ivp_relay import IvpRelay, package_code
from relay_shapes import SHAPES, shape_start, shape_system
from scipy.linalg import expm

from castor_tsypkin.relay import census
from castor_tsypkin.relay.filippov import EVENT_KINDS, FilippovFlow
from castor_tsypkin.relay.orbits import find_periodic_orbit
from castor_tsypkin.relay.system import tf_relay_system

#: event times: DOP853 at rtol 1e-12 keeps the state to ~1e-12 relative per unit time,
#: which moves a transversal switch by ~1e-12 / |y'| s; over the 30 s runs below the
#: two simulations were measured to agree to <= 2e-11 s (27 events).  1e-8 s leaves a
#: margin of 500 and still catches any misplaced event (the shortest segments last
#: ~1e-1 s) or a wrong transition (compared exactly)
T_TOL_S = 1e-8


def _named(rs, code):
    """The oracle's name of the package's mode ``code``."""
    on = rs.relay.thresholds[0]
    names = {1: "low", -1: "high", 2: "dead", 0: f"slide@{rs.input!r}",
             3: f"slide@{rs.input + on!r}", -3: f"slide@{rs.input - on!r}"}
    return names[code]


@pytest.mark.parametrize("name", list(SHAPES))
def test_flow_agrees_with_solve_ivp_restarted_at_every_switch(name):
    """Every event of a 30 s run from the same start: the same transitions (mode
    before, mode after, kind) and the same times to :data:`T_TOL_S`; the final states
    to 1e-9 of the run's size (the same accuracy carried 30 s)."""
    rs = shape_system(name)
    flow = FilippovFlow(rs)
    x0 = shape_start(rs)
    m0 = flow.initial_mode(x0)
    segs = flow.advance(x0, m0, 30.0)
    events, x_end, m_end = IvpRelay(rs).run(x0, _named(rs, m0), 30.0)
    ours = [s for s in segs if s.end in EVENT_KINDS]
    assert len(ours) == len(events) >= 10
    for s, e in zip(ours, events):
        assert (s.mode, s.next_mode, s.end) == (package_code(rs, e.before),
                                                package_code(rs, e.after), e.kind)
        assert abs(s.t1 - e.t) <= T_TOL_S
    scale = max(float(np.abs(s.x1).max()) for s in segs)
    assert np.max(np.abs(segs[-1].x1 - x_end)) <= 1e-9 * scale
    assert segs[-1].mode == package_code(rs, m_end)


@pytest.mark.parametrize("name", ["sliding_on_thresholds", "sliding_on_thresholds_levels",
                                  "sliding_on_thresholds_input"])
def test_sliding_on_either_dead_zone_threshold(name):
    """The cycle of the relative-degree-one loop slides on both thresholds
    ``e = -+Delta`` (modes +3 and -3).  On each sliding segment, at interior points of
    the exact flow: ``y`` stays on its surface ``R +- Delta`` (to 1e-12 of the state:
    the sliding matrix keeps ``C x`` constant exactly, up to rounding), the equivalent
    control ``w_eq = -C A x / (C B)`` lies strictly between the two adjacent levels, and
    the sliding field equals ``A x + B w_eq`` (the identity behind ``(I - B C/(C B)) A``);
    at the end of the segment ``w_eq`` has reached the level of the mode it leaves
    into (to 1e-9 of the level scale: the exit time is a root of that guard)."""
    rs = shape_system(name)
    flow = FilippovFlow(rs)
    rel = rs.relay
    dz = rel.dead_zone
    levels = {1: rel.low, -1: rel.high, 2: 0.0}
    sides = {3: (1, 2), -3: (2, -1)}           # the levels above / below each surface
    surface = {3: rs.input + dz, -3: rs.input - dz}
    x0 = shape_start(rs)
    segs = flow.advance(x0, flow.initial_mode(x0), 40.0)
    seen = {3: 0, -3: 0}
    wscale = max(abs(rel.high), abs(rel.low))
    for s in segs:
        if s.mode not in seen or s.end != "exit_sliding":
            continue
        seen[s.mode] += 1
        above, below = sides[s.mode]
        X = flow.flow(s.mode, s.x0, np.linspace(0.0, s.t1 - s.t0, 9)[1:-1])
        size = max(float(np.abs(X).max()), 1e-300)
        assert np.max(np.abs(X @ rs.C - surface[s.mode])) <= 1e-12 * size
        w_eq = -(X @ rs.CA) / rs.CB
        assert np.all(levels[above] < w_eq) and np.all(w_eq < levels[below])
        f = flow.vector_field(s.mode, X)
        assert np.allclose(f, X @ rs.A.T + np.outer(w_eq, rs.B), rtol=0, atol=1e-12 * size)
        w_end = -float(rs.CA @ s.x1) / rs.CB
        assert s.next_mode in (above, below)
        assert abs(w_end - levels[s.next_mode]) <= 1e-9 * wscale
    assert seen[3] >= 2 and seen[-3] >= 2


@pytest.mark.parametrize("name", ["dead_zone", "dead_zone_hysteresis", "asymmetric_levels",
                                  "constant_input", "dead_zone_levels_input",
                                  "sliding_on_thresholds", "sliding_on_thresholds_levels",
                                  "sliding_on_thresholds_input"])
def test_periodic_orbit_of_each_shape_is_the_simulated_cycle(name):
    """Newton on the exact return map (the half-period map with the mirror symmetry
    where the loop has it, the full-period map otherwise) from a settled state: a
    stable orbit whose period the independent simulation repeats.  From the orbit's
    section point solve_ivp's events recur after exactly one period, to 1e-8 (measured
    <= 7e-13 s: both exact to their tolerances; 1e-8 is the issue's bar for periods),
    and at the orbit's own event times (1e-8 s).  Its exact mean satisfies the
    equilibrium identity of a period, ``A mean(x) + B mean(w) = 0``: the part of
    ``A mean(x)`` off the direction of ``B`` vanishes (to 1e-10 of ``|A| |x|``)."""
    rs = shape_system(name)
    flow = FilippovFlow(rs)
    x0 = shape_start(rs)
    run = flow.run(x0, flow.initial_mode(x0), 60.0)
    orb = find_periodic_orbit(rs, run.x_end, 3.0, settle_periods=2, flow=flow)
    assert orb.orbitally_stable
    assert orb.symmetric == (flow.symmetric and rs.relay.is_symmetric)
    m0 = orb.segments[0].mode
    events, _, _ = IvpRelay(rs).run(orb.x_section, _named(rs, m0), 4 * orb.period_s)
    ts = np.array([e.t for e in events])
    k = sum(1 for s in orb.segments if s.end in EVENT_KINDS)
    assert ts.size >= 3 * k
    T = orb.period_s
    assert np.max(np.abs(ts[k:2 * k] - ts[:k] - T)) <= 1e-8 * T
    ours = [s.t1 for s in orb.segments if s.end in EVENT_KINDS]
    assert np.max(np.abs(ts[:k] - ours)) <= T_TOL_S
    Am = rs.A @ orb.state_mean
    b = rs.B / np.linalg.norm(rs.B)
    off = Am - b * (b @ Am)
    assert np.linalg.norm(off) <= 1e-10 * np.abs(rs.A).max() * np.abs(orb.state_max).max()


# ------------------------------------------------------------------ the dead band
def _dead_zone_lag(K, dz, **kw):
    """``K / (s + 1)^3`` with a three-position relay of levels +-1 and dead zone ``dz``.
    The describing function ``(4/(pi a)) sqrt(1 - (dz/a)^2)`` peaks at ``2/(pi dz)``
    (``a = dz sqrt 2``) and the plant's gain at its -180 deg frequency ``sqrt 3`` is
    ``K/8``: an oscillation needs ``K/(4 pi dz) >= 1``."""
    return tf_relay_system([K], [1.0, 3.0, 3.0, 1.0], dead_zone=dz, **kw)


def test_dead_zone_kills_the_oscillation_the_census_reports_rest():
    """``K = 2``, ``dz = 0.5``: ``K/(4 pi dz) = 0.32``, no oscillation.  The census of
    the loop (no crossing to follow) is the rest of the dead band alone, with its
    reason; the motion from a small and from a large start comes to rest there
    (``follow_flow``), and so does the independent simulation: its events stop, and at
    the end the relay input lies inside the band with the state near 0 (the Hurwitz
    ``A`` of the band, ``x' = A x``)."""
    rs = _dead_zone_lag(2.0, 0.5)
    flow = FilippovFlow(rs)
    atts = census.attractor_census(rs, [])
    assert [a.kind for a in atts] == ["rest"]
    assert "stable equilibrium x = 0" in atts[0].notes[0]
    for x0 in (np.array([0.0, 0.0, 0.2]), np.array([0.0, 0.0, 2.0])):
        assert census.follow_flow(flow, rs, x0, flow.initial_mode(x0), 3.6) == ("rest", None)
        events, x_end, mode = IvpRelay(rs).run(x0, _named(rs, flow.initial_mode(x0)), 60.0)
        assert mode == "dead" and (not events or events[-1].t < 30.0)
        assert abs(rs.input - float(rs.C @ x_end)) < 0.5
        assert np.abs(x_end).max() < 1e-6 * max(1.0, np.abs(x0).max())


@pytest.mark.parametrize("kw", [{}, {"hysteresis": 0.05}, {"input": 0.1}])
def test_rest_and_a_stable_cycle_coexist(kw):
    """``K = 20``, ``dz = 0.2``: ``K/(4 pi dz) = 8``, a stable cycle, while the dead band
    still holds the stable rest ``x = 0`` (``|R| < on``).  A small start comes to rest,
    a large one reaches the cycle (its period repeated by the independent simulation
    to 1e-8); the census of that cycle's crossing reports both, the cycle beside the
    rest."""
    rs = _dead_zone_lag(20.0, 0.2, **kw)
    flow = FilippovFlow(rs)
    small, large = np.array([0.0, 0.0, 0.015]), np.array([0.0, 0.0, 0.15])
    assert census.follow_flow(flow, rs, small, flow.initial_mode(small), 3.6)[0] == "rest"
    kind, (orb, loops) = census.follow_flow(flow, rs, large, flow.initial_mode(large), 3.6)
    assert kind == "periodic" and loops == 1 and orb.orbitally_stable
    m0 = orb.segments[0].mode
    events, _, _ = IvpRelay(rs).run(orb.x_section, _named(rs, m0), 3 * orb.period_s)
    k = sum(1 for s in orb.segments if s.end in EVENT_KINDS)
    ts = np.array([e.t for e in events])
    assert np.max(np.abs(ts[k:2 * k] - ts[:k] - orb.period_s)) <= 1e-8 * orb.period_s
    # a crossing as a cycle analysis hands it to the census: a valid stable cycle at
    # the switch state of the orbit (the fields the census reads)
    seg = next(s for s in orb.segments if s.end == "switch")
    lc = SimpleNamespace(system=rs, valid=True, orbitally_stable=True, x0=seg.x1,
                         period_s=orb.period_s, frequency_hz=orb.frequency_hz,
                         sliding_orbit=None, unstable_sliding_orbit=None, notes=[])
    atts = census.attractor_census(rs, [lc])
    assert [a.kind for a in atts] == ["asymmetric" if kw.get("input") else "symmetric",
                                      "rest"]
    assert atts[0].period_s == pytest.approx(orb.period_s, rel=1e-9)
    assert atts[0].reached_from == [pytest.approx(orb.frequency_hz)]
    assert "stable equilibrium x = 0" in atts[1].notes[0]


def test_no_rest_where_the_input_lies_outside_the_band():
    """``|R| >= on``: at ``x = 0`` the relay would be on, so the dead band holds no
    equilibrium of its own (no rest is reported)."""
    assert census.dead_band_rest(_dead_zone_lag(2.0, 0.5, input=0.6)) is None
    assert census.dead_band_rest(_dead_zone_lag(2.0, 0.5, input=0.4)) is not None
    # a two-position relay has no dead band
    assert census.dead_band_rest(tf_relay_system([2.0], [1.0, 3.0, 3.0, 1.0])) is None


def test_an_integrating_loop_rests_on_the_kernel_of_a():
    """``1 / (s (s + 1))`` with a dead zone: in the band ``x' = A x`` converges to a point
    of the kernel of ``A`` (the integrator's state), a line of stable equilibria with
    every relay input in the band.  The predicted limit point equals ``e^{A t} x`` for a
    long ``t`` (scipy's exponential, 60 s: the other mode decays by e^-60; to 1e-12),
    and the census follows a motion there to ``rest``."""
    rs = tf_relay_system([1.0], [1.0, 1.0, 0.0], dead_zone=0.3)
    note = census.dead_band_rest(rs)
    assert note is not None and "line of stable equilibria" in note
    x = np.array([0.4, -0.7])
    lim = census.dead_band_limit(rs, x)
    assert np.allclose(lim, expm(rs.A * 60.0) @ x, rtol=0, atol=1e-12)
    flow = FilippovFlow(rs)
    x0 = np.array([0.0, 0.5])
    kind, _ = census.follow_flow(flow, rs, x0, flow.initial_mode(x0), 6.0)
    assert kind == "rest"
    # a double integrator's zero eigenvalue is defective: the band's motion drifts
    assert census.dead_band_rest(tf_relay_system([1.0], [1.0, 0.0, 0.0],
                                                 dead_zone=0.3)) is None


@pytest.mark.parametrize("name", ["sliding_on_thresholds", "sliding_on_thresholds_levels"])
def test_attach_sliding_orbits_on_a_new_shape(name):
    """A crossing whose simple cycle is invalid (as a cycle analysis hands it over: the
    fields ``attach_sliding_orbits`` reads) gets the Filippov orbit its motion settles
    on: the same orbit as Newton from a settled state (period to 1e-9: both solve the
    same fixed point to 1e-12), stable, found with the half-period map only where the
    loop has the mirror symmetry."""
    from castor_tsypkin.relay.orbits import attach_sliding_orbits

    rs = shape_system(name)
    flow = FilippovFlow(rs)
    x0 = shape_start(rs)
    run = flow.run(x0, flow.initial_mode(x0), 60.0)
    ref = find_periodic_orbit(rs, run.x_end, 3.0, settle_periods=2, flow=flow)
    lc = SimpleNamespace(system=rs, valid=False, x0=run.x_end, period_s=ref.period_s,
                         sliding_orbit=None, unstable_sliding_orbit=None, notes=[])
    attach_sliding_orbits(lc, flow=flow)
    orb = lc.sliding_orbit
    assert orb is not None and orb.orbitally_stable, lc.notes
    assert orb.period_s == pytest.approx(ref.period_s, rel=1e-9)
    assert orb.symmetric == flow.symmetric
