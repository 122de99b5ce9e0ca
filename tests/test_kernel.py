"""The compiled kernels against their numpy oracles (a second method).

``FilippovFlow`` runs the numba-compiled event kernel (``castor_tsypkin.relay._numba.events``);
``oracles.numpy_flow.NumpyFlow`` is the same algorithm written separately in numpy
(grid, guards, dips, start-point shifts, Newton roots, ties, Zeno and divergence), kept
with the tests as the oracle.  The compiled flow is checked against closed forms and
other integrators in ``test_filippov.py``.  Here every run is done by both, and every
segment must agree: same modes, ends and next modes, and the same event times and
states to rounding.

Tolerance: the kernels differ only in the summation order of small matrix-vector
products, a few ulp per product; from there the difference grows along the run with the
sensitivity of the flow.  That sensitivity was measured with the numpy kernel alone:
perturbing the start of a 3 s paper-case run by 1e-15 (relative, random) moves its event
times by up to 5.6e-13 s in case 5, but 3.9e-10 s in case 6 and 1.7e-9 s in case 17 (large
starts with long sliding transients).  The kernels differ by at most 2.4e-10 s (case 13)
and 6.8e-9 of the largest state: rounding carried by the flow, as large as a 1e-15
perturbation.  The bounds are 1e-8 s and 1e-6 of the run's largest state.  A missed or
extra event changes the segment count and the ends, which are compared exactly.
"""
from __future__ import annotations

import control
import numpy as np
import pytest
from oracles import numpy_cycles
from oracles.numpy_flow import (
    NumpyFlow,
    NumpyMode,
    newton_numpy,
    orbit_statistics_numpy,
    taylor_stack_numpy,
)
from relay_shapes import SHAPES, shape_start, shape_system
from scipy.linalg import expm

from castor_tsypkin.castor import initial_condition, paper_case
from castor_tsypkin.castor.cases import case_numbers
from castor_tsypkin.relay import _numba
from castor_tsypkin.relay.filippov import FilippovFlow, Section
from castor_tsypkin.relay.system import RelaySystem, as_relay_system, tf_relay_system

T_TOL_S = 1e-8
X_RTOL = 1e-6


def _called_from_a_kernel(kernel):
    """A compiled function that calls ``kernel``: the kernels that only other kernels
    call have no Python wrapper (``_numba.jit._internal``)."""
    import numba

    if not hasattr(kernel, "py_func"):          # NUMBA_DISABLE_JIT: plain Python
        return kernel
    return _CALLERS.setdefault(kernel, numba.njit(lambda *args: kernel(*args)))


_CALLERS: dict = {}


def both(system, **kw):
    return FilippovFlow(system, **kw), NumpyFlow(system, **kw)


def assert_same_run(a, b):
    assert len(a) == len(b), f"{len(a)} segments against {len(b)}"
    scale = max(max(np.max(np.abs(s.x1)) for s in b), max(np.max(np.abs(s.x0)) for s in b))
    for i, (p, q) in enumerate(zip(a, b)):
        assert (p.mode, p.end, p.next_mode) == (q.mode, q.end, q.next_mode), i
        assert (p.section is None) == (q.section is None), i
        assert abs(p.t0 - q.t0) <= T_TOL_S and abs(p.t1 - q.t1) <= T_TOL_S, i
        assert np.max(np.abs(p.x0 - q.x0)) <= X_RTOL * scale, i
        assert np.max(np.abs(p.x1 - q.x1)) <= X_RTOL * scale, i


def test_numba_is_installed_and_used():
    # numba is a dependency: the kernels must be compiled, not run as Python (~20x slower)
    assert _numba.HAVE_NUMBA
    assert hasattr(_numba.driver._flow_job, "signatures")


@pytest.mark.parametrize("n", case_numbers())
def test_paper_cases_from_the_paper_start(n):
    """Every paper case from its section-6 start for 3 s: bang-bang, sliding, sliding
    exits, divergence (cases 18-21 diverge from the large start)."""
    rs = paper_case(n).relay_system()
    fc, fn = both(rs)
    x0 = initial_condition(n)
    a = fc.advance(x0, fc.initial_mode(x0), 3.0)
    b = fn.advance(x0, fn.initial_mode(x0), 3.0)
    assert_same_run(a, b)


@pytest.mark.parametrize("n", [1, 5, 13])
def test_sections_and_event_caps(n):
    rs = paper_case(n).relay_system()
    fc, fn = both(rs)
    x0 = np.array([1e-3, 0.0, 1e-3, 0.0])
    for sec in (Section(rs.C, 1e-4, +1), Section(rs.C, -1e-4, -1), Section(rs.C, 0.0, 0)):
        a = fc.advance(x0, fc.initial_mode(x0), 2.0, section=sec)
        b = fn.advance(x0, fn.initial_mode(x0), 2.0, section=sec)
        assert a[-1].end == "section"
        assert_same_run(a, b)
    for cap in (1, 3, 17):
        a = fc.advance(x0, fc.initial_mode(x0), 2.0, max_events=cap)
        b = fn.advance(x0, fn.initial_mode(x0), 2.0, max_events=cap)
        assert sum(s.end in ("switch", "enter_sliding", "exit_sliding") for s in a) == cap
        assert_same_run(a, b)


def test_start_on_the_surface_and_in_sliding():
    rs = paper_case(5).relay_system()
    fc, fn = both(rs)
    # on y = 0 with (32) holding: the motion starts sliding
    x = np.array([1e-3, 0.0, 0.0, 0.0])
    x_on = x - rs.C * (rs.C @ x) / (rs.C @ rs.C)           # onto y = 0
    for x0 in (x_on, np.array([0.0, 0.0, 1e-4, 0.0])):
        m = fn.initial_mode(x0)
        assert fc.initial_mode(x0) == m
        assert_same_run(fc.advance(x0, m, 1.0), fn.advance(x0, m, 1.0))
    assert any(s.mode == 0 for s in fn.advance(x_on, fn.initial_mode(x_on), 1.0))


def test_hysteresis_zeno_and_divergence():
    # relay with hysteresis: a fast bounce between +-eps
    hy = tf_relay_system([2.0], [0.5, 1.0], relay_height=1.5, hysteresis=0.05)
    fc, fn = both(hy)
    assert_same_run(fc.advance([0.0], 1, 5.0), fn.advance([0.0], 1, 5.0))
    # y'' + y' = -sgn(y): Zeno, stopped by the guard
    ze = tf_relay_system([1], [1, 1, 0])
    fc, fn = both(ze, max_switches=50, zeno_window_s=1.0)
    a, b = fc.advance([1.0, 0.0], 1, 1e3), fn.advance([1.0, 0.0], 1, 1e3)
    assert a[-1].end == "zeno"
    assert_same_run(a, b)
    # an unstable plant leaves the bound
    un = tf_relay_system([1], [1, -1])
    fc, fn = both(un)
    a, b = fc.advance([3.0], 1, 100.0), fn.advance([3.0], 1, 100.0)
    assert a[-1].end == "diverged"
    assert_same_run(a, b)


def test_double_crossing_inside_one_step():
    # the dip test: y dips below 0 between two grid points (see test_filippov)
    d, R, tm = 1.0, 1.0001, 0.5
    sysm = RelaySystem([[0, 1], [-1, 0]], [0, 1], [-1, 0], relay_height=d)
    fc, fn = both(sysm, dt=0.2)
    x0 = np.array([-d + R * np.cos(-tm), -R * np.sin(-tm)])
    a, b = fc.advance(x0, 1, 3.0), fn.advance(x0, 1, 3.0)
    assert np.isclose(a[0].t1, tm - np.arccos(d / R), rtol=1e-12, atol=1e-14)
    assert_same_run(a, b)


def test_inconsistent_mode_raises_the_same_error():
    rs = paper_case(5).relay_system()
    fc, fn = both(rs)
    x0 = np.array([0.01, 0.0, 0.0, 0.0])          # y > 0, so mode -1 is wrong
    msgs = []
    for f in (fc, fn):
        with pytest.raises(ValueError, match="inconsistent with the state") as info:
            f.advance(x0, -1, 1.0)
        msgs.append(str(info.value))
    assert msgs[0] == msgs[1]


@pytest.mark.parametrize("seed", range(6))
def test_random_loops(seed):
    """Random transfer functions: 2-4 poles (some unstable), zeros, either gain sign."""
    rng = np.random.default_rng(100 + seed)
    npole = int(rng.integers(2, 5))
    poles = []
    while len(poles) < npole:
        if npole - len(poles) >= 2 and rng.random() < 0.6:
            wn, z = 10 ** rng.uniform(0, 1.5), rng.uniform(-0.05, 0.4)
            poles += [complex(-z * wn, wn * np.sqrt(1 - z * z)),
                      complex(-z * wn, -wn * np.sqrt(1 - z * z))]
        else:
            poles.append(-10 ** rng.uniform(-0.5, 1.5))
    den = np.real(np.poly(poles))
    nz = int(rng.integers(0, npole))
    num = np.real(np.poly(-10 ** rng.uniform(-0.5, 1.5, nz))) * rng.choice([-1, 1]) \
        * 10 ** rng.uniform(0, 2)
    eps = 0.0 if rng.random() < 0.6 else 0.02
    rs = tf_relay_system(num, den, hysteresis=eps)
    fc, fn = both(rs)
    x0 = rng.normal(size=rs.n_states) * 0.1
    m = fn.initial_mode(x0)
    assert_same_run(fc.advance(x0, m, 4.0, max_events=400),
                    fn.advance(x0, m, 4.0, max_events=400))


def test_compiled_exponential_against_scipy():
    rs = paper_case(1).relay_system()          # Jordan block at 0: defective A
    f = FilippovFlow(rs)
    for mode in (1, -1, 0):
        md = f._modes[mode]
        for t in (0.3 * f.dt, f.dt, 7.5 * f.dt, 40.25 * f.dt):
            ref = expm(md.aug * t)
            got = _numba.linalg.phi_compiled(md.stack, md.aug, f.dt, t)
            # Pade(13) and the long-double step powers: ~1e-14 relative (scipy's own
            # error on this non-normal matrix is of the same order)
            assert np.allclose(got, ref, rtol=1e-11, atol=1e-12 * np.max(np.abs(ref)))


@pytest.mark.parametrize("n", [1, 3, 5, 13])
def test_orbit_statistics_compiled_against_numpy(n):
    """Extremes (sampled, then refined by Newton on the exact flow) and exact means of
    every Filippov orbit of the case, by the compiled port and the numpy loops.  Both
    refine the same stationary points to rounding; measured agreement 2.9e-12 of the
    orbit's size, bound 1e-9."""
    from castor_tsypkin.analysis import predict
    from castor_tsypkin.relay.orbits import orbit_statistics

    orbits = [o for lc in predict(paper_case(n)).limit_cycles
              for o in (lc.sliding_orbit, lc.unstable_sliding_orbit) if o is not None]
    assert orbits
    for orb in orbits:
        rs = orb.system
        fc, fn = both(rs)
        a = orbit_statistics(fc, rs, orb.segments)
        b = orbit_statistics_numpy(fn, rs, orb.segments)
        size = float(np.max(np.abs(b["state_max"])))
        ysize = max(abs(b["output_max"]), abs(b["output_min"]))
        assert a["period_s"] == b["period_s"]
        assert a["sliding_percent"] == b["sliding_percent"]
        for key in ("state_max", "state_min", "state_mean"):
            assert np.max(np.abs(a[key] - b[key])) <= 1e-9 * size, key
        for key in ("output_max", "output_min", "output_mean"):
            assert abs(a[key] - b[key]) <= 1e-9 * ysize, key


@pytest.mark.parametrize("n", [1, 5, 13])
def test_segment_jacobian_compiled_against_numpy(n):
    """The chain rule through the events (transition matrices, saltation matrices,
    the section projection, the sliding projection at a sliding start) by both codes;
    the numpy one is checked against finite differences in test_filippov.py.  Same
    products in another order: agreement to rounding, bound 1e-10 of the largest entry
    (the Jacobians reach ~1e3 over a period of these non-normal matrices)."""
    rs = paper_case(n).relay_system()
    fc, fn = both(rs)
    x0 = np.array([1e-3, 0.0, 1e-3, 0.0])
    x_on = x0 - rs.C * (rs.C @ x0) / (rs.C @ rs.C)
    runs = [(x0, None, 0.5), (x0, Section(rs.C, 1e-4, +1), 2.0), (x_on, None, 0.3)]
    for x, sec, T in runs:
        segs = fn.advance(x, fn.initial_mode(x), T, section=sec)
        a, b = fc.segment_jacobian(segs), fn.segment_jacobian(segs)
        assert np.max(np.abs(a - b)) <= 1e-10 * np.max(np.abs(b))
    assert any(s.mode == 0 for s in fn.advance(x_on, fn.initial_mode(x_on), 0.3))


@pytest.mark.parametrize("name", list(SHAPES))
def test_relay_shapes_compiled_against_numpy(name):
    """Every relay shape (dead zone with and without hysteresis, asymmetric levels, a
    constant input, sliding on the dead-zone thresholds) by the table-driven kernel and
    by the numpy oracle, whose guards and transitions follow the relay's rules written
    out in the oracle: a 20 s run, a run to a section, runs capped at a few events, the
    Jacobian of the section run and the statistics of the whole run (bounds as above:
    rounding carried by the flow)."""
    rs = shape_system(name)
    fc, fn = both(rs)
    x0 = shape_start(rs)
    m = fn.initial_mode(x0)
    assert fc.initial_mode(x0) == m
    a, b = fc.advance(x0, m, 20.0), fn.advance(x0, m, 20.0)
    assert_same_run(a, b)
    assert len(a) >= 8
    level = 0.5 * (rs.input + max(float(rs.C @ s.x1) for s in b))
    sec = Section(rs.C, level, +1)
    a, b = fc.advance(x0, m, 20.0, section=sec), fn.advance(x0, m, 20.0, section=sec)
    assert b[-1].end == "section"
    assert_same_run(a, b)
    J_a, J_b = fc.segment_jacobian(b), fn.segment_jacobian(b)
    assert np.max(np.abs(J_a - J_b)) <= 1e-10 * np.max(np.abs(J_b))
    for cap in (1, 4):
        assert_same_run(fc.advance(x0, m, 20.0, max_events=cap),
                        fn.advance(x0, m, 20.0, max_events=cap))
    run = fn.advance(x0, m, 20.0)
    sa, sb = fc.orbit_statistics(run), orbit_statistics_numpy(fn, rs, run)
    size = float(np.max(np.abs(sb["state_max"])))
    assert sa["sliding_percent"] == pytest.approx(sb["sliding_percent"], rel=1e-12)
    for key in ("state_max", "state_min", "state_mean"):
        assert np.max(np.abs(sa[key] - sb[key])) <= 1e-9 * size, key


# ------------------------------------------------------------ locus and cycle build
def _modal_cases():
    from castor_tsypkin.relay.cycles import system_propagator

    return [n for n in case_numbers()
            if system_propagator(paper_case(n).relay_system()).modal]


@pytest.mark.parametrize("n", _modal_cases())
def test_cycle_build_compiled_against_numpy(n):
    """Start, first sign change and peaks of every cycle in 1-40 Hz: the compiled core
    against the batched numpy one (which test_cycles.py checks against the serial
    build with matrix exponentials).  Same formulas, scalar against array order:
    measured agreement 4e-16 on x0, 5e-14 on the peaks and 1.5e-14 of the half period
    on the sign change; bounds 1e-12 and 1e-10."""
    from castor_tsypkin.relay import cycles
    from castor_tsypkin.relay.crossings import locus_crossings

    rs = paper_case(n).relay_system()
    cr = locus_crossings(rs, (1, 40))
    assert cr
    got = cycles.build_limit_cycles(rs, cr)
    prop = cycles.system_propagator(rs)
    omega = np.array([c.omega for c in cr])
    x0, first, best = numpy_cycles.build_core_numpy(rs, prop.lam, prop.V, prop.Vinv, omega,
                                                    np.pi / omega)
    for i, a in enumerate(got):
        assert np.max(np.abs(a.x0 - x0[i])) <= 1e-12 * np.max(np.abs(x0[i]))
        sliding = abs(float(rs.CA @ x0[i])) < rs.relay_height * rs.CB
        assert a.simple == (bool(np.isnan(first[i])) and not sliding)
        if not np.isnan(first[i]):
            assert abs(a.first_sign_change_s - first[i]) <= 1e-10 * a.period_s
        assert a.amplitude_output == pytest.approx(best[i, 0], rel=1e-10)
        assert np.allclose(a.state_amplitudes, best[i, 1:], rtol=1e-10, atol=0)
        wa = a.waveforms(401)
        wb = numpy_cycles.exact_waveform_numpy(rs, a.omega, 401, x0=a.x0)
        # exact modal flow, both: 1.5e-14 of each state's size measured
        assert np.array_equal(wa.t, wb.t) and np.array_equal(wa.w, wb.w)
        assert np.all(np.abs(wa.x - wb.x) <= 1e-11 * np.max(np.abs(wb.x), axis=0))


def _bracket_inputs(rs, lo, hi):
    """The crossing search's inputs on its grid, as ``crossings.locus_crossings`` forms
    them for a modal loop: ``(grid, g, ok, gap, noise, md, level)``."""
    from castor_tsypkin.relay.crossings import crossing_grid
    from castor_tsypkin.relay.locus import _modal_for, exact_locus

    grid, poles = crossing_grid(rs, lo, hi, "exact")
    md = _modal_for(rs)
    if md.ok:
        re, im = md.sums(grid)
        F = re + 1j * im
        ok = np.isfinite(F)
    else:                                   # a defective A: the expm locus
        F, sing = exact_locus(rs, grid)
        ok = np.isfinite(F) & ~sing
    level = -np.pi * rs.hysteresis / (4.0 * rs.relay_height)
    g = F.imag - level
    noise = 1e-12 * float(np.max(np.abs(F.real[ok]) + np.abs(F.imag[ok])))
    return grid, g, ok, np.searchsorted(poles, grid), noise, md, level


@pytest.mark.parametrize("n", [2, 5, 13, 19])
def test_locus_and_crossings_compiled_against_numpy(n):
    """The exact locus on a 397-point grid (compiled up to 400 points) against numpy's
    vectorised sums, and the crossings of the negative real axis refined from the same
    brackets by the compiled Newton and by the numpy one.  The sums are the same
    formulas in another order (bound 1e-12 relative); the crossings are refined to
    1e-13 relative by both, and the bound 1e-11 allows the last Newton step to differ
    by rounding."""
    from castor_tsypkin.relay.crossings import _refine_modal
    from castor_tsypkin.relay.locus import _modal_for

    rs = paper_case(n).relay_system()
    md = _modal_for(rs)
    assert md.ok
    w = np.geomspace(2 * np.pi, 2 * np.pi * 40, 397)     # <= 400: the compiled sums
    for derivative in (False, True):
        a = md.sums(w, derivative=derivative)
        b = numpy_cycles.modal_sums_numpy(md, w, derivative=derivative)
        for x, y in zip(a, b):
            assert np.max(np.abs(x - y) / np.abs(y)) < 1e-12
    grid, g, ok, gap, noise, md, level = _bracket_inputs(rs, 2 * np.pi, 2 * np.pi * 40)
    lo_i, hi_i = _numba.modal.sign_brackets(g, ok, gap, noise)
    assert lo_i.size > 0
    args = (md, grid[lo_i], grid[hi_i], g[lo_i], g[hi_i], level)
    wa, ra, sa = _refine_modal(*args)
    wb, rb, sb = numpy_cycles.refine_modal_numpy(*args)
    assert np.allclose(wa, wb, rtol=1e-11, atol=0)
    assert np.allclose(ra, rb, rtol=1e-9, atol=0)
    assert np.allclose(sa, sb, rtol=1e-9, atol=0)


def test_first_run_notice_only_on_a_terminal(monkeypatch, capsys):
    """The CLI says on stderr that it compiles, but only to a terminal: a script that
    reads stderr (bad input: exactly one line) must not see the notice."""
    import io

    from castor_tsypkin import cli

    monkeypatch.setattr(_numba, "is_compiled", lambda: False)
    assert cli.main(["predict", "--case", "99"]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and "error" in err[0]

    class Tty(io.StringIO):
        def isatty(self):
            return True

    tty = Tty()
    monkeypatch.setattr("sys.stderr", tty)
    assert cli.main(["predict", "--case", "99"]) == 2
    lines = tty.getvalue().splitlines()
    assert len(lines) == 2 and "compiling" in lines[0] and "error" in lines[1]
    # commands that never run a kernel say nothing
    tty.truncate(0)
    tty.seek(0)
    assert cli.main(["cases", "--json"]) == 0
    assert "compiling" not in tty.getvalue()


def test_waveform_sample_count_is_checked():
    from castor_tsypkin.analysis import predict

    lc = predict(paper_case(5), sliding_orbits=False).limit_cycles[0]
    for bad in (1, 0, -5, 2.5, "x"):
        with pytest.raises(ValueError, match="n_points"):
            lc.waveforms(bad)
    w = lc.waveforms(2)
    assert w.t[0] == 0 and w.t[-1] == pytest.approx(lc.period_s, rel=1e-15)


def test_root_by_the_exact_flow_when_the_taylor_terms_are_refused():
    """When the Taylor terms of a step show transient growth the kernel finds event
    times on the exact flow (Pade exponentials) instead.  Both ways must give the same
    root: here a switch of case 5 found from the polynomial (nt > 0) and from the flow
    (nt = 0).  The roots are refined to 1e-16 dt; the bound 1e-13 dt allows the two
    evaluations of g to differ by rounding."""
    rs = paper_case(5).relay_system()
    f = FilippovFlow(rs)
    x0 = np.array([1e-3, 0.0, 1e-3, 0.0])
    seg = f.advance(x0, f.initial_mode(x0), 1.0, max_events=1)[0]
    assert seg.end in ("switch", "enter_sliding")
    md = f._modes[seg.mode]
    # the grid step that holds the event, from its start
    k = int(seg.t1 // f.dt)
    xa = md.phi(k * f.dt) @ np.append(seg.x0, 1.0)          # augmented state there
    h = f.dt
    c = seg.mode * np.asarray(rs.C, float)
    V = np.empty((60, rs.n_states + 1))
    nt = _numba.linalg._krylov(md.aug, xa, h, V)
    assert nt > 0
    out_poly = np.empty(rs.n_states + 1)
    out_flow = np.empty(rs.n_states + 1)
    rf = _numba.packs.RootFlow(md.stack, md.aug, md.M, md.b, f.dt, xa, h, c, 0.0, rs.n_states)
    cw = np.zeros((2, 60))                  # the kernel's scratch for the coefficients
    r_poly = _called_from_a_kernel(_numba.events._root)(V, nt, rf, 0.0, True, 0.0, out_poly,
                                                          cw)
    r_flow = _called_from_a_kernel(_numba.events._root)(V, 0, rf, 0.0, True, 0.0, out_flow, cw)
    assert r_poly > 0
    assert abs(r_poly - r_flow) <= 1e-13 * f.dt
    assert abs((k * f.dt + r_poly) - seg.t1) <= 1e-12 * f.dt
    assert np.allclose(out_poly, out_flow, rtol=1e-11, atol=1e-14)


@pytest.mark.parametrize("n", [1, 5, 19, "hysteresis"])
def test_section_offset_patch_equals_a_fresh_guard_build(n):
    """The packed guards of a section are built once per normal and direction and the
    offset is patched into the constants of its rows, and those of the other direction
    are derived by negating the section row; the result must equal a build from
    scratch exactly, signed zeros included (``0 - s offset`` is ``-s offset`` in IEEE
    arithmetic, and negation is exact)."""
    if n == "hysteresis":
        rs = as_relay_system(control.tf([1.0], [1.0, 2.0, 1.0, 0.5]), relay_height=1.0,
                             hysteresis=0.1)
    else:
        rs = paper_case(n).relay_system()
    for order in ((1, -1, 0), (-1, 1, 0)):
        f = FilippovFlow(rs)
        lim = 1.0
        for direction in order:
            for off in (0.013, -0.2, 0.0, 3.7e-5):
                sec = Section(rs.C, off, direction)
                patched = f._pack_guards(sec, lim)
                fresh, _ = f._pack_guards_build(sec, lim)
                for a, b in zip(patched, fresh):
                    assert np.array_equal(a, b)
                    if a.dtype.kind == "f":
                        assert np.array_equal(np.signbit(a), np.signbit(b))


def test_eig_small_is_numpys_eigvals():
    """``linear.eigenvalues`` (LAPACK dgeev directly) against ``np.linalg.eigvals``,
    which calls the same routine: identical values, real dtype exactly when numpy
    returns one, for random real 2x2..6x6 matrices over twelve decades (complex pairs
    included) and a matrix with a repeated eigenvalue."""
    from castor_tsypkin.relay.linear import eigenvalues

    rng = np.random.default_rng(3)
    mats = [rng.standard_normal((k, k)) * 10.0 ** rng.uniform(-6, 6)
            for k in (2, 3, 4, 5, 6) for _ in range(60)]
    mats.append(np.array([[2.0, 1.0], [0.0, 2.0]]))
    complex_seen = 0
    for M in mats:
        w = np.linalg.eigvals(M)
        got = eigenvalues(M)
        assert got.dtype == w.dtype and np.array_equal(got, w)
        complex_seen += w.dtype.kind == "c"
    assert complex_seen > 50


@pytest.mark.parametrize("band_hz", [(1.0, 40.0), (0.1, 100.0)])
def test_crossing_grid_and_brackets_compiled_against_numpy(band_hz):
    """The search grid (log-spaced base, Chebyshev points between the locus poles,
    points around lightly damped poles, none within 1e-9 of a pole) and the brackets of
    its sign changes, for every paper case: the compiled assembly and bracket scan
    against numpy.  The grids are the same formulas, so they agree to rounding (bound
    1e-14 relative); the brackets are integer indices of the same samples: equal."""
    from castor_tsypkin.relay.crossings import crossing_grid

    lo, hi = 2 * np.pi * band_hz[0], 2 * np.pi * band_hz[1]
    brackets = 0
    for n in case_numbers():
        rs = paper_case(n).relay_system()
        ga, pa = crossing_grid(rs, lo, hi, "exact")
        gb, pb = numpy_cycles.crossing_grid_numpy(rs, lo, hi, "exact")
        assert np.array_equal(pa, pb)
        assert ga.size == gb.size and np.all(np.diff(ga) > 0)
        assert np.max(np.abs(ga - gb) / gb) <= 1e-14
        _, g, ok, gap, noise, _, _ = _bracket_inputs(rs, lo, hi)
        a = _numba.modal.sign_brackets(g, ok, gap, noise)
        b = numpy_cycles.sign_brackets_numpy(g, ok, gap, noise)
        assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1]), n
        brackets += b[0].size
    assert brackets > 0


# ------------------------------------------------------------ flow set-up, Newton
@pytest.mark.parametrize("flow_class", [FilippovFlow, NumpyFlow])
def test_mirrored_relay_mode_equals_a_fresh_build(flow_class):
    """Mode -1 is built from mode +1 by sign flips (``D aug D``); it must equal a direct
    build of ``x' = A x + d B`` bit for bit (every sum has the same terms up to one
    common sign), for every paper case and a loop with hysteresis."""
    from castor_tsypkin.relay.linear import LinearMode

    systems = [paper_case(n).relay_system() for n in case_numbers()]
    systems.append(tf_relay_system([2.0], [1.0, 1.0, 4.0, 1.0], hysteresis=0.05))
    for rs in systems:
        f = flow_class(rs)
        md = f._modes[-1]
        mode_class = LinearMode if flow_class is FilippovFlow else NumpyMode
        ref = mode_class(rs.A, f.d * rs.B, f.dt, f.K)
        assert type(md) is mode_class
        assert np.array_equal(md.b, ref.b) and np.array_equal(md.aug, ref.aug)
        assert np.array_equal(md.stack, ref.stack)
        assert (md.taylor is None) == (ref.taylor is None)
        if ref.taylor is not None:
            assert np.array_equal(md.taylor, ref.taylor)


def test_compiled_taylor_terms_against_numpy():
    """The step's Taylor terms by the compiled loop and by numpy's matmul: the same
    products summed in another order, so rounding-level agreement (measured <= 3.6e-19
    of the largest term); bound 1e-15, and the same number of terms."""
    from castor_tsypkin.relay.linear import taylor_stack

    for n in case_numbers():
        f = FilippovFlow(paper_case(n))
        for md in f._modes.values():
            a = taylor_stack(md.aug * f.dt)
            b = taylor_stack_numpy(md.aug * f.dt)
            assert (a is None) == (b is None)
            if b is not None:
                assert a.shape == b.shape
                assert np.max(np.abs(a - b)) <= 1e-15 * np.max(np.abs(b))


@pytest.mark.parametrize("n", [1, 3, 5, 13])
def test_newton_on_the_return_map_compiled_against_numpy(n):
    """The compiled Newton loop (map, exact Jacobian, bordered least squares, damping,
    projection) and the numpy one, from the same start 0.2 % off each Filippov orbit of
    the case, with the half-period map (symmetric orbits) and the full-period map: the
    same iterations, and the same fixed point and Jacobian to rounding carried by the
    flow (measured <= 2e-13 / 2e-12 relative; bounds 1e-10 and 1e-8).  Where the numpy
    loop fails (case 5's unstable symmetric orbit under the full-period map: the motion
    leaves it and diverges), the compiled one must fail with the same message."""
    from castor_tsypkin.analysis import predict
    from castor_tsypkin.relay.returnmap import OrbitFailure, ReturnMap

    def newton_compiled(flow, rs, x, level, sym, t_max, max_iter, mode):
        return tuple(ReturnMap(flow, level, t_max, half=sym).newton(x, mode, max_iter))

    lc = next(lc for lc in predict(paper_case(n)).limit_cycles
              if lc.sliding_orbit is not None)
    done = 0
    for orb in (lc.sliding_orbit, lc.unstable_sliding_orbit):
        if orb is None:
            continue
        rs = orb.system
        fc, fn = both(rs)
        T = orb.period_s
        rng = np.random.default_rng(n)
        scale = np.max(np.abs(orb.x_section))
        x = orb.x_section + 2e-3 * scale * rng.standard_normal(rs.n_states)
        x = x + rs.C * (orb.section_level - rs.C @ x) / (rs.C @ rs.C)
        mode = orb.segments[0].mode
        for sym in ((True, False) if orb.symmetric else (False,)):
            args = (rs, x, orb.section_level, sym, 4 * T, 30, mode)
            try:
                b = newton_numpy(fn, *args)
            except OrbitFailure as exc:
                with pytest.raises(OrbitFailure) as info:
                    newton_compiled(fc, *args)
                assert str(info.value) == str(exc)
                continue
            a = newton_compiled(fc, *args)
            assert a[3] == b[3]
            assert np.max(np.abs(a[0] - b[0])) <= 1e-10 * scale
            assert np.max(np.abs(a[1] - b[1])) <= 1e-8 * np.max(np.abs(b[1]))
            assert_same_run(a[2], b[2])
            assert np.max(np.abs(a[0] - orb.x_section)) <= 1e-9 * scale
            done += 1
            # a failure is reported alike: one step is not enough from 0.2 % off
            for newton, flow in ((newton_compiled, fc), (newton_numpy, fn)):
                with pytest.raises(OrbitFailure, match="Newton did not converge"):
                    newton(flow, rs, x, orb.section_level, sym, 4 * T, 1, mode)
    assert done >= 1


def test_return_point_equals_the_end_of_the_segments():
    """The return map (no Segment objects: the compiled end of the run) ends where
    ``advance`` ends."""
    from castor_tsypkin.relay.returnmap import OrbitFailure, ReturnMap

    rs = paper_case(5).relay_system()
    f = FilippovFlow(rs)
    x0 = np.array([1e-2, 0.0, 1e-2, 0.0])
    ret = ReturnMap(f, 1e-3, 2.0)
    segs = ret.segments(x0, f.initial_mode(x0))
    x1, m1, t1 = ret(x0, f.initial_mode(x0))
    assert np.array_equal(x1, segs[-1].x1) and m1 == segs[-1].mode and t1 == segs[-1].t1
    with pytest.raises(OrbitFailure, match="did not return"):
        ReturnMap(f, 10.0, 0.5)(x0, f.initial_mode(x0))


@pytest.mark.parametrize("n", [5, 13])
def test_orbit_means_against_one_exponential_per_segment(n):
    """The exact time averages of every Filippov orbit of the case, summed from the
    modes' Taylor terms over the sample steps (compiled and numpy), against the
    independent formula: one exponential of the doubly augmented matrix
    ``[[M_aug, I], [0, 0]] tau`` per segment (scipy's expm).  Both are exact to
    rounding: measured agreement 1.1e-13 of the orbit's size at worst over the orbits
    of cases 1, 5, 13 and 19, bound 1e-12 (the samples carry up to ~150 products of
    rounding each, and the non-normal exponentials lose a few digits)."""
    from castor_tsypkin.analysis import predict
    from castor_tsypkin.relay.orbits import orbit_statistics

    orbits = [o for lc in predict(paper_case(n)).limit_cycles
              for o in (lc.sliding_orbit, lc.unstable_sliding_orbit) if o is not None]
    assert orbits
    for orb in orbits:
        rs = orb.system
        k = rs.n_states
        fc, fn = both(rs)
        integral = np.zeros(k)
        for s in orb.segments:
            aug = fc._modes[s.mode].aug
            Z = np.zeros((2 * k + 2, 2 * k + 2))
            Z[:k + 1, :k + 1] = aug
            Z[:k + 1, k + 1:] = np.eye(k + 1)
            Ez = expm(Z * (s.t1 - s.t0))
            integral += (Ez[:k + 1, k + 1:] @ np.append(s.x0, 1.0))[:k]
        mean = integral / orb.period_s
        size = float(np.max(np.abs(orb.state_max)))
        for got in (orbit_statistics(fc, rs, orb.segments)["state_mean"],
                    orbit_statistics_numpy(fn, rs, orb.segments)["state_mean"]):
            assert np.max(np.abs(got - mean)) <= 1e-12 * size


@pytest.mark.parametrize("n", [1, 5, 19])
def test_phi_taylor_against_extended_precision(n):
    """The transition matrices of the Jacobians (``_numba.linalg._phi_taylor``: the stack
    powers times the Taylor sum of the remainder) against the same matrices in long
    double (the exponential of the step and of the remainder by a 30-term series, the
    step raised to the power), column by column relative to the column's size, for
    times from 1e-5 to 60 grid steps of every mode.  Measured 3.5e-15 at worst (the
    scaled Pade remainder of ``_phi`` that it replaced: up to 1e-12, case 19); bound
    1e-13."""
    from castor_tsypkin.relay import _numba
    from castor_tsypkin.relay.linear import expm_extended

    rs = paper_case(n).relay_system()
    f = NumpyFlow(rs)
    for mode in (1, 0):
        md = f._modes[mode]
        assert md.taylor is not None
        ld = np.longdouble
        step = expm_extended(np.asarray(md.aug, ld) * ld(f.dt))
        for t in np.concatenate([np.linspace(1e-5, 1, 9), np.linspace(1.01, 60, 11)]) * f.dt:
            k = int(t // f.dt)
            r = t - k * f.dt
            ref = np.linalg.matrix_power(step, k) @ expm_extended(np.asarray(md.aug, ld) * ld(r))
            got = _called_from_a_kernel(_numba.linalg._phi_taylor)(
                md.stack, md.taylor, md.taylor.shape[0], md.aug, f.dt, t)
            col = np.abs(ref).max(axis=0).astype(float)
            assert np.max(np.abs(got - ref.astype(float)) / col) <= 1e-13, (mode, t / f.dt)


@pytest.mark.parametrize("n", [1, 5, 19])
def test_extended_step_exponential_against_mpmath(n):
    """The extended-precision step maps of the flow's modes (``linear.expm_extended``:
    balanced, scaled, Horner, squared, in long double) against mpmath's exponential at
    40 digits, rounded to double: measured exact (0 ulp) for these cases; bound 1e-16 of
    each column's size (a last-bit difference is allowed where long double is plain
    double)."""
    import mpmath

    from castor_tsypkin.relay.linear import expm_extended

    f = FilippovFlow(paper_case(n).relay_system())
    with mpmath.workdps(40):
        for mode in (1, 0):
            M = f._modes[mode].aug * f.dt
            ref = np.array(mpmath.expm(mpmath.matrix(M.tolist())).tolist(), dtype=float)
            got = expm_extended(M).astype(float)
            col = np.abs(ref).max(axis=0)
            assert np.max(np.abs(got - ref) / col) <= 1e-16


@pytest.mark.parametrize("n", ["hysteresis", 1, 5, 19, *SHAPES])
def test_packed_guards_equal_the_per_mode_guards(n):
    """``_pack_guards_build`` writes the guard rows of every mode of the switching table
    into stacked arrays (the shared rows once); they must equal
    ``NumpyFlow._build_guards``, the per-mode construction of the numpy oracle from the
    relay's rules, bit for bit (signed zeros included), and the section rows' signs."""
    if n == "hysteresis":
        rs = as_relay_system(control.tf([1.0], [1.0, 2.0, 1.0, 0.5]), relay_height=1.0,
                             hysteresis=0.1)
    elif n in SHAPES:
        rs = shape_system(n)
    else:
        rs = paper_case(n).relay_system()
    f = FilippovFlow(rs)
    fn = NumpyFlow(rs)
    code = {"section": 0, "diverged": 1, "relay": 2, "relay_on": 2, "relay_-on": 2,
            "exit_up": 3, "exit_dn": 4}
    assert set(f.modes) == set(fn._modes)
    for sec in (None, Section(rs.C, 0.013, +1), Section(rs.C, -0.2, -1),
                Section(rs.C, 0.0, 0), Section(np.arange(1.0, rs.n_states + 1), 3.7e-5, 0)):
        (G2, F3, I4, B2, ngs), sign = f._pack_guards_build(sec, 2.5)
        Gs, Gds, ks, kds, absGs = G2[:, 0], G2[:, 1], F3[:, 0], F3[:, 1], F3[:, 2]
        kinds, prios, poss, secs = I4[:, 0], I4[:, 1], B2[:, 0], B2[:, 1]
        for i, m in enumerate(f.modes):
            G, k, Gd, kd, kind, prio, pos = fn._build_guards(m, sec, 2.5)
            g = len(kind)
            assert ngs[i] == g
            for packed, ref in ((Gs, G), (ks, k), (Gds, Gd), (kds, kd)):
                assert np.array_equal(packed[i, :g], ref)
                assert np.array_equal(np.signbit(packed[i, :g]), np.signbit(ref))
                assert not np.any(packed[i, g:])
            assert kinds[i, :g].tolist() == [code[c] for c in kind]
            assert np.array_equal(prios[i, :g], prio) and np.array_equal(poss[i, :g], pos)
            assert secs[i, :g].tolist() == [c == "section" for c in kind]
            assert np.array_equal(absGs[i, :g], np.abs(G).sum(axis=1))
            want = [float(np.sign(G[r] @ sec.normal)) if kind[r] == "section" else 0.0
                    for r in range(g)]
            assert sign[i, :g].tolist() == want


_JIT_PROBE = """
import json
import numpy as np
from castor_tsypkin.castor import paper_case
from castor_tsypkin.relay import _numba
from castor_tsypkin.relay.filippov import FilippovFlow, Section

rs = paper_case(5).relay_system()
f = FilippovFlow(rs)
x0 = np.array([1e-3, 0.0, 1e-3, 0.0])
segs = f.advance(x0, f.initial_mode(x0), 0.3)
secs = f.advance(x0, f.initial_mode(x0), 1.0, section=Section(rs.C, 1e-4, +1))
print(json.dumps({
    "compiled": hasattr(_numba.driver._flow_job, "signatures"),
    "segs": [[s.mode, s.end, s.next_mode, s.t0, s.t1, s.x1.tolist()] for s in segs + secs],
    "J": f.segment_jacobian(secs).tolist(),
}))
"""


def test_kernels_run_as_python_when_jit_is_disabled():
    """``NUMBA_DISABLE_JIT=1`` runs the kernels as plain Python (nothing compiled), with
    the results of the compiled kernels: a sliding run of case 5 (bang-bang, entry into
    sliding, exits) and a return to a section with its Jacobian, in two subprocesses.
    The same operations in the same order on both sides, so the difference is the
    rounding of libm against LLVM's intrinsics (an ulp here and there), carried by the
    flow: case 5 moves event times by ~5e-13 s per 1e-15 of relative perturbation (see
    the module docstring), so the bounds are 1e-10 s and 1e-9 of the largest state and
    Jacobian entry; modes, ends and the segment count must be equal."""
    import json
    import os
    import subprocess
    import sys

    out = {}
    for jit in ("0", "1"):
        env = dict(os.environ, NUMBA_DISABLE_JIT=jit)
        proc = subprocess.run([sys.executable, "-c", _JIT_PROBE], env=env, capture_output=True,
                              text=True, timeout=600, check=True)
        out[jit] = json.loads(proc.stdout)
    assert out["0"]["compiled"] and not out["1"]["compiled"]
    a, b = out["0"]["segs"], out["1"]["segs"]
    assert len(a) == len(b) and len(a) >= 4
    assert any(s[1] == "enter_sliding" for s in a) and a[-1][1] == "section"
    scale = max(max(abs(v) for v in s[5]) for s in a)
    for p, q in zip(a, b):
        assert p[:3] == q[:3]
        assert abs(p[3] - q[3]) <= 1e-10 and abs(p[4] - q[4]) <= 1e-10
        assert np.max(np.abs(np.subtract(p[5], q[5]))) <= 1e-9 * scale
    Ja, Jb = np.array(out["0"]["J"]), np.array(out["1"]["J"])
    assert np.max(np.abs(Ja - Jb)) <= 1e-9 * np.max(np.abs(Ja))


def test_kernel_caches_share_one_key_over_every_kernel_module():
    """numba keys a module's on-disk cache on that module's file alone, but the kernels
    of ``_numba.maps`` and ``_numba.modal`` inline functions of ``_numba.linalg`` and
    ``_numba.events``: with file-only keys an edited ``linalg.py`` left their old machine
    code in use (the stale-cache crash the README used to warn about).  Every kernel's
    key must be the hash of all the ``.py`` files of ``relay/_numba/`` in sorted order
    (listed and hashed here independently with pathlib and hashlib), and so differ from
    numba's own file-only key of the same function."""
    import hashlib
    import pathlib

    from numba.core.caching import InTreeCacheLocator

    here = pathlib.Path(_numba.__file__).resolve().parent
    files = sorted(here.glob("*.py"))
    assert {f.name for f in files} >= {"__init__.py", "jit.py", "packs.py", "linalg.py",
                                       "events.py", "maps.py", "modal.py", "driver.py"}
    h = hashlib.sha256()
    for f in files:
        h.update(f.read_bytes())
    kernels = (_numba.driver._flow_job, _numba.linalg._taylor_terms, _numba.events._segment,
               _numba.maps._seg_jacobian, _numba.modal._build_core, _numba.packs._work)
    stamps = {d._cache._cache_file._source_stamp for d in kernels}
    assert stamps == {h.hexdigest()}
    own = InTreeCacheLocator(_numba.driver._flow_job.py_func,
                             _numba.driver.__file__).get_source_stamp()
    assert own != h.hexdigest()


def test_compile_progress_names_each_entry_kernel_once():
    """The CLI's compile progress (``_numba.report_compiles``) on numba's compile events:
    one line when an entry kernel starts compiling, none for an entry kernel compiled
    inside another (an entry kernel compiled inside the flow driver), none for other
    functions, and nothing once the context is left."""
    from numba.core import event

    said = []
    evs = [(_numba.driver._flow_job, "the flow (event loop, return map, orbit statistics)"),
           (_numba.linalg._krylov, None), (_numba.linalg._expm, None)]
    with _numba.report_compiles(said.append):
        for disp, _ in evs:
            event.start_event("numba:compile", data={"dispatcher": disp})
        for disp, _ in reversed(evs):
            event.end_event("numba:compile", data={"dispatcher": disp})
        event.start_event("numba:compile", data={"dispatcher": _numba.linalg._taylor_terms})
        event.end_event("numba:compile", data={"dispatcher": _numba.linalg._taylor_terms})
    event.start_event("numba:compile", data={"dispatcher": _numba.modal._build_core})
    event.end_event("numba:compile", data={"dispatcher": _numba.modal._build_core})
    assert said == ["compiling the flow (event loop, return map, orbit statistics) ...",
                    "compiling the Taylor steps ..."]
    # every kernel Python calls is in the registry (is_compiled asks each of them)
    assert set(_numba.entry_kernels()) >= {_numba.driver._flow_job, _numba.modal._build_core,
                                           _numba.linalg._taylor_terms}


def test_cli_runs_with_jit_disabled():
    """``castor-tsypkin predict`` under ``NUMBA_DISABLE_JIT=1`` (the kernels as Python,
    for debugging) answers as the compiled code does: case 13's eight crossings and
    checked cycles without the orbit search.  The cycles come from Newton on the closed
    forms, not from a long flow, so only libm's rounding against LLVM's intrinsics
    separates the two (~1e-15); the bound is 1e-12 relative.  (The CLI asked a plain
    function for numba's signatures and crashed before.)"""
    import json
    import os
    import subprocess
    import sys

    from castor_tsypkin.analysis import predict

    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    proc = subprocess.run([sys.executable, "-m", "castor_tsypkin", "predict", "--case", "13",
                           "--no-sliding-orbits", "--no-census", "--json"], env=env,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    got = json.loads(proc.stdout)["limit_cycles"]
    ref = predict(paper_case(13), sliding_orbits=False, census=False).limit_cycles
    assert len(got) == len(ref) == 8
    for g, r in zip(got, ref):
        assert g["frequency_hz"] == pytest.approx(r.frequency_hz, rel=1e-12)
        assert g["amplitude_output"] == pytest.approx(r.amplitude_output, rel=1e-12)
        assert g["tsypkin_stable"] == r.tsypkin_stable and g["simple"] == r.simple
