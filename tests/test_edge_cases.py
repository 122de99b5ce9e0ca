"""Numerical edge cases (issue 7, item 4), each checked against an independent source.

Independent sources used here, none of which goes through the project's locus, flow or
cycle code:

* ``G(s) = C (sI - A)^-1 B`` by ``numpy.linalg.solve`` and the truncated sums (44)
  summed here, extrapolated to N -> infinity by Richardson (the tail is
  ``c/N + O(1/N^2)`` because the odd-harmonic tails of ``1/k^2`` are ``1/(4N) + O(N^-3)``);
* closed forms of the exact locus: for ``1/p^2`` (Im F = 0, Re F = -pi^2/(8 w^2)), for
  ``1/(p(p+1))`` (the tanh formula with residues 1 at 0 and -1 at -1), and for ``(p+1)/p^2``;
* periodic solutions integrated with scipy ``solve_ivp`` (DOP853, rtol 1e-12) over a
  half period, for the closure ``x(T/2) = -x(0)``;
* python-control's ``describing_function_response``;
* elementary mechanics for the relay double integrator (period ``4 sqrt(2a/d)``).
"""
from __future__ import annotations

import contextlib
import json
import time
import warnings

import control
import numpy as np
import pytest
from reference import G_of, half_period_closure, sums

from castor_tsypkin.analysis.prediction import predict
from castor_tsypkin.castor import paper_case
from castor_tsypkin.relay.crossings import locus_crossings
from castor_tsypkin.relay.locus import exact_locus, truncated_locus
from castor_tsypkin.relay.simulation import simulate
from castor_tsypkin.relay.system import tf_relay_system

TWO_PI = 2 * np.pi


# ----------------------------------------------------------------- independent helpers




def richardson(rs, w, N):
    """N -> infinity by one Richardson step on the O(1/N) tail: ``2 F_2N - F_N``."""
    return 2 * sums(rs, w, 2 * N) - sums(rs, w, N)




@contextlib.contextmanager
def no_warnings():
    """Turn every warning into an error inside the block."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        yield


def switching_residual(rs, x0):
    """``|C x0 - eps|`` relative to ``|C|_1 max|x0|`` (the size of the terms of ``C x``)."""
    return abs(rs.C @ x0 - rs.hysteresis) / (np.abs(rs.C).sum() * np.max(np.abs(x0)))


# ======================================================================= defective A
def test_case1_is_defective():
    A = paper_case(1).A
    lam = np.linalg.eigvals(A)
    # double eigenvalue 0 (alpha = 0 removes the pendulum terms b = m = 0) ...
    assert np.sum(np.abs(lam) < 1e-9) == 2
    # ... with a single eigenvector: rank(A) = 3, so A is not diagonalisable
    assert np.linalg.matrix_rank(A) == 3


def test_case1_exact_locus_is_the_limit_of_truncated_sums():
    rs = paper_case(1).relay_system()
    lam = np.linalg.eigvals(rs.A)
    wn = lam.imag.max()
    # frequencies well away (>= 2 %) from every locus pole wn / k: geometric midpoints
    # between consecutive poles, and two above the last one
    poles = wn / np.arange(1, 17, 2)
    w = np.concatenate([np.sqrt(poles[1:] * poles[:-1]), [1.5 * wn, 2.5 * wn]])
    kk = np.arange(1, 400, 2)
    assert np.min(np.abs(wn / np.outer(w, kk) - 1)) > 0.02
    F, sing = exact_locus(rs, w)
    assert not sing.any()
    R = richardson(rs, w, 4000)
    # Richardson from N = 4000 leaves O(1/N^2) ~ 1e-7 relative (measured spread of
    # 2 F_2N - F_N between N = 2000 and 4000 is < 2e-8); 1e-6 is the bound
    np.testing.assert_allclose(F, R, rtol=1e-6)
    # and the plain truncated sum is off by O(1/N): visibly worse at N = 10
    assert np.max(np.abs(sums(rs, w, 10) - F) / np.abs(F)) > 1e-3


def test_case1_predict_works_and_its_cycles_close():
    pred = predict(paper_case(1), sliding_orbits=False)
    assert pred.limit_cycles, "case 1 has crossings in 1-40 Hz"
    rs = pred.system
    for lc in pred.limit_cycles:
        assert np.all(np.isfinite(lc.x0)) and np.isfinite(lc.amplitude_output)
        # switching condition y(0) = eps = 0, relative to the size of the terms of C x
        assert switching_residual(rs, lc.x0) < 1e-9
        # closure by an independent integrator (rtol 1e-12 over a half period; 1e-8
        # leaves room for the accumulation over the ~1e3 steps of the slowest cycle)
        assert half_period_closure(rs, lc.omega, lc.x0) < 1e-8


# =================================================================== pure integrators
def test_double_integrator_locus_closed_form():
    rs = tf_relay_system("1", "1 0 0")
    w = np.geomspace(0.1, 100, 50)
    with no_warnings():
        F, sing = exact_locus(rs, w)
    assert not sing.any()
    # G(ikw) = -1/(k w)^2 is real: Im F = 0; Re F = -sum_odd 1/(k w)^2 = -pi^2/(8 w^2)
    np.testing.assert_allclose(F.real, -np.pi ** 2 / (8 * w ** 2), rtol=1e-12)
    assert np.max(np.abs(F.imag) / np.abs(F.real)) < 1e-12


def test_double_integrator_simulation_period():
    """x'' = -d sgn(x) from (a, 0): switches every 2 sqrt(2a/d), period 4 sqrt(2a/d)."""
    a, d = 0.3, 2.0
    rs = tf_relay_system("1", "1 0 0", relay_height=d)
    res = simulate(rs, initial=[a, 0.0], duration=5.0)
    assert res.status == "ok"
    t_sw = np.array([t for t, kind in res.events if kind == "switch"])
    first = np.sqrt(2 * a / d)
    # event times are root-found to ~1e-15 relative; 1e-12 s covers the accumulation
    # over ~10 switches
    np.testing.assert_allclose(t_sw, first + 2 * first * np.arange(t_sw.size), atol=1e-12)
    # the amplitude is conserved (the relay double integrator is conservative)
    assert np.max(np.abs(res.x[:, 0])) == pytest.approx(a, rel=1e-12)


def test_double_integrator_steady_frequency():
    """The steady analysis of a --tf loop whose first state is y itself (zero at the
    switching section): period 4 sqrt(2a/d) (closed form), and the third-order lag's
    simulated cycle equals the exact Tsypkin crossing (second method)."""
    a, d = 0.3, 2.0
    rs = tf_relay_system("1", "1 0 0", relay_height=d)
    res = simulate(rs, initial=[a, 0.0], duration=20.0)   # ~9 periods of 2.19 s
    assert res.steady.periodic
    # event times exact to ~1e-15 s: the period to 1e-9 relative is generous
    assert res.steady.frequency_hz == pytest.approx(1 / (4 * np.sqrt(2 * a / d)), rel=1e-9)
    lag = tf_relay_system("1", "1 3 3 1")
    st = simulate(lag, initial="small", duration=60.0).steady
    (cr,) = locus_crossings(lag, (0.01, 2.0))
    # the cycle is stable (multiplier 0.147 per period): after ~16 periods of settling
    # the state is within 0.147^16 ~ 1e-13 of it; 1e-8 on the frequency is generous
    assert st.periodic and st.frequency_hz == pytest.approx(cr.frequency_hz, rel=1e-8)


def test_integrator_with_lag_locus_closed_form_and_no_cycle(run_cli):
    """G = 1/(p(p+1)): F = -(pi/4)[tanh(h/2)/w + i (h/2 - tanh(h/2))], h = pi/w, from the
    partial-fraction tanh formula (residue 1 at 0, -1 at -1); Im F < 0: no crossing."""
    rs = tf_relay_system("1", "1 1 0")
    w = np.geomspace(0.05, 50, 40)
    h = np.pi / w
    ref = -(np.pi / 4) * (np.tanh(h / 2) / w + 1j * (h / 2 - np.tanh(h / 2)))
    F, sing = exact_locus(rs, w)
    assert not sing.any()
    # the closed form involves h/2 - tanh(h/2), which cancels for small h (large w):
    # compare against the magnitude of the terms (1e-12 of h/2)
    np.testing.assert_allclose(F.real, ref.real, rtol=1e-11)
    assert np.max(np.abs(F.imag - ref.imag) / (h / 2)) < 1e-12
    # the same from the sums computed here
    np.testing.assert_allclose(F[::8], richardson(rs, w[::8], 4000), rtol=1e-6)
    assert locus_crossings(rs, (0.001, 100)) == []
    status, out, err = run_cli(["predict", "--tf", "1", "1 1 0", "--fmin", "0.001",
                                "--fmax", "100", "--json"])
    assert status == 0 and err == "" and json.loads(out)["limit_cycles"] == []


def test_integrator_with_zero_slides_to_rest():
    """(p+1)/p^2: C B = 1 > 0, so the motion reaches y = 0 and slides on it; on the
    surface y = x1 + x1' = 0, hence x1 decays like exp(-t) (elementary)."""
    rs = tf_relay_system("1 1", "1 0 0")
    w = np.geomspace(0.1, 10, 20)
    F, _ = exact_locus(rs, w)
    # G(ikw) = -(1 + ikw)/(kw)^2: Re F = -pi^2/(8w^2), Im F = -sum 1/(k^2 w) = -pi^2/(8w)
    np.testing.assert_allclose(F.real, -np.pi ** 2 / (8 * w ** 2), rtol=1e-11)
    np.testing.assert_allclose(F.imag, -np.pi ** 2 / (8 * w), rtol=1e-11)
    assert locus_crossings(rs, (0.01, 100)) == []
    res = simulate(rs, initial=[0.5, 0.0], duration=6.0)
    assert res.status == "ok"
    kinds = [k for _, k in res.events]
    assert kinds == ["enter_sliding"]
    t_in = res.events[0][0]
    seg = res.segments[-1]
    assert seg.mode == 0
    x1_in = seg.x0[0]
    # exact exponential decay on the surface; 1e-10 relative (exact flow)
    assert res.x[-1, 0] == pytest.approx(x1_in * np.exp(-(6.0 - t_in)), rel=1e-10)
    assert abs(res.y[-1]) < 1e-12 * abs(x1_in)


# ======================================================== a frequency exactly at a pole
def test_frequency_exactly_at_a_locus_pole():
    p = paper_case(5)
    # undamped poles of G H from the sympy derivation (independent of A's eigenvalues)
    den = np.array(p.GH_tf().den[0][0], float)
    roots = np.roots(den)
    wn = np.sort(roots.imag[roots.imag > 1e-6])
    assert wn.size >= 1 and np.all(np.abs(roots.real[roots.imag > 1e-6]) < 1e-6 * wn[0])
    rs = p.relay_system()
    w_at = np.array([wn[0] / 3, wn[-1] / 5])           # k = 3 and k = 5 hit a pole
    w = np.concatenate([w_at, w_at * 1.01])
    with no_warnings():
        F, sing = exact_locus(rs, w)
        F3, sing3 = truncated_locus(rs, w, 3)   # k = 1, 3, 5
        F1, sing1 = truncated_locus(rs, w, 1)   # k = 1 only: no pole there
    assert sing.tolist() == [True, True, False, False]
    assert np.all(np.isinf(F[:2].real)) and np.all(np.isinf(F[:2].imag))
    assert np.all(np.isfinite(F[2:]))
    assert sing3.tolist() == [True, True, False, False]
    assert not sing1.any() and np.all(np.isfinite(F1))
    # no crossing is ever reported at a pole omega_n / k
    for c in locus_crossings(rs, (1, 40)):
        ratio = wn[:, None] / (c.omega * np.arange(1, 400, 2))[None, :]
        assert np.min(np.abs(ratio - 1)) > 1e-8


# ===================================================================== unstable plants
UNSTABLE = ("1", "1 4 1 -2")   # 1/((p+1)(p^2+3p-2)): a pole at +0.56


def test_unstable_plant_cycle_is_exact_and_attracts():
    rs = tf_relay_system(*UNSTABLE)
    assert np.max(np.linalg.eigvals(rs.A).real) > 0.5
    pred = predict(rs, band_hz=(0.01, 10))
    assert len(pred.limit_cycles) == 1
    (lc,) = pred.limit_cycles
    # the frequency from the sums computed here: bisection on Im of the Richardson sums
    lo, hi = 0.9 * lc.omega, 1.1 * lc.omega
    assert np.sign(richardson(rs, lo, 500)[0].imag) != np.sign(richardson(rs, hi, 500)[0].imag)
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if np.sign(richardson(rs, mid, 500)[0].imag) == np.sign(richardson(rs, lo, 500)[0].imag):
            lo = mid
        else:
            hi = mid
    # Richardson at N = 500 is good to ~1e-6 relative in F, hence ~1e-6 in omega
    assert lc.omega == pytest.approx(0.5 * (lo + hi), rel=1e-5)
    assert switching_residual(rs, lc.x0) < 1e-10
    assert half_period_closure(rs, lc.omega, lc.x0) < 1e-9
    assert lc.valid and lc.orbitally_stable
    # the unstable origin is left and the motion settles on the predicted cycle: compare
    # the state at the last upward switch with x0.  Period 7 s; the growth from 1e-5 at
    # rate 0.56/s takes ~20 s, leaving ~8 periods at multiplier 0.14 each: a residual
    # of 0.14^8 ~ 1e-7 of the orbit size, hence 1e-6
    res = simulate(rs, initial="small", duration=80.0)
    assert res.status == "ok"
    ups = [s for s in res.segments if s.end == "switch" and s.mode == -1]
    assert np.max(np.abs(ups[-1].x1 - lc.x0)) < 1e-6 * np.max(np.abs(lc.x0))


def test_unstable_castor_case_18():
    """Case 18: A has a real eigenvalue +10.1; the simple cycles are orbitally unstable
    (multipliers > 1) and the simulation diverges, as the paper's case 18 does."""
    p = paper_case(18)
    assert np.max(np.linalg.eigvals(p.A).real) > 10
    pred = predict(p, sliding_orbits=False)
    assert pred.limit_cycles
    for lc in pred.limit_cycles:
        assert half_period_closure(pred.system, lc.omega, lc.x0) < 1e-8
        if lc.multipliers is not None:
            assert lc.orbitally_stable is False and np.max(lc.multipliers) > 1
    res = simulate(p, initial="small", duration=20.0)
    assert res.status == "diverged" and res.status_time < 20.0
    assert np.max(np.abs(res.x[:, 0])) <= 1.0 + 1e-9   # stops at the 1 rad bound


def test_unstable_oscillatory_plant_has_no_cycle():
    """1/(p^2 - 0.5p + 4): Im G(iw) = 0.5 w / |4 - w^2 - 0.5iw|^2 > 0 for every w, so every
    term of Im F is positive: no crossing at any frequency."""
    rs = tf_relay_system("1", "1 -0.5 4")
    assert locus_crossings(rs, (0.001, 100)) == []
    w = np.geomspace(0.01, 600, 200)
    assert np.all(exact_locus(rs, w)[0].imag > 0)


def test_even_plant_reports_no_crossings():
    """G = 1/(p^2-1) and 1/p^2 are even in p: G(ikw) is real, so Im F = 0 identically
    (a conservative loop with a continuum of orbits, not isolated limit cycles).  The
    crossing search must not report rounding noise as crossings, nor crash."""
    for den in ("1 0 -1", "1 0 0"):
        rs = tf_relay_system("1", den)
        w = 2 * np.pi * np.geomspace(0.01, 10, 50)
        F, _ = exact_locus(rs, w)
        assert np.max(np.abs(F.imag)) < 1e-12 * np.max(np.abs(F))   # the premise
        assert predict(rs, band_hz=None).limit_cycles == []


# ============================================================ no crossing in the band
def test_no_crossing_is_an_empty_result(run_cli):
    """1/(p+1)^2: Im G(ikw) = -2kw/(1+k^2w^2)^2 < 0 for every k, so Im F < 0: no crossing."""
    rs = tf_relay_system("1", "1 2 1")
    assert locus_crossings(rs, (0.01, 100)) == []
    assert predict(rs, band_hz=(0.01, 100)).limit_cycles == []
    assert "no crossing" in str(predict(rs, band_hz=(0.01, 100)))
    for cmd in (["predict"], ["locus"]):
        status, out, err = run_cli([*cmd, "--tf", "1", "1 2 1", "--fmin", "0.01",
                                    "--fmax", "100", "--json"])
        assert status == 0 and err == ""
        rec = json.loads(out)
        assert rec.get("limit_cycles", rec.get("crossings")) == []
    # a castor band without crossings: case 5 has its last one at 8.7475 Hz
    assert locus_crossings(paper_case(5), (9.0, 40.0)) == []
    status, out, err = run_cli(["predict", "--case", "5", "--fmin", "9", "--fmax", "40",
                                "--json"])
    assert status == 0 and json.loads(out)["limit_cycles"] == []


# ===================================================================== extreme scales
@pytest.mark.parametrize("k", [1e2, 1e4, 1e6, 1e8])
@pytest.mark.parametrize("v", [0.5, 100.0])
def test_extreme_scales(k, v):
    p = paper_case(5).replace(k=k, v=v)
    pred = predict(p, sliding_orbits=False)
    rs = pred.system
    assert pred.limit_cycles
    for lc in pred.limit_cycles[::max(1, len(pred.limit_cycles) // 6)]:
        assert np.all(np.isfinite(lc.x0)) and np.isfinite(lc.amplitude_output)
        assert np.isfinite(lc.switch_margin)
        assert switching_residual(rs, lc.x0) < 1e-9
        # stiff (wheel mode up to 3e3 rad/s): solve_ivp at rtol 1e-12 over up to ~250
        # fast periods accumulates ~1e-9; 1e-7 bounds it
        assert half_period_closure(rs, lc.omega, lc.x0) < 1e-7
    t0 = time.perf_counter()
    res = simulate(p, initial="small", duration=0.5)
    assert res.status in ("ok", "diverged", "zeno")
    assert time.perf_counter() - t0 < 30


def test_extreme_scale_with_sliding_orbits():
    """k = 1e8 N/m, v = 0.5 m/s: every cycle in 1-3 Hz is built, and where the Filippov
    orbit search cannot proceed (|y| ~ 1e-14 at the seed) it says so in the cycle's notes
    instead of failing the whole prediction."""
    pred = predict(paper_case(5).replace(k=1e8, v=0.5), band_hz=(1, 3))
    assert pred.limit_cycles
    for lc in pred.limit_cycles:
        assert lc.valid or lc.sliding_orbit is not None or lc.unstable_sliding_orbit is not None \
            or lc.notes


# ================================================ describing function vs exact locus
def test_case5_describing_function_and_exact_locus_disagree():
    rs = paper_case(5).relay_system()
    omega = TWO_PI * np.geomspace(1, 40, 1500)
    r = control.describing_function_response(
        rs.tf, control.relay_hysteresis_nonlinearity(1.0, 0.0), np.geomspace(1e-3, 10, 200),
        omega=omega, warn_nyquist=False)
    df_hz = [w / TWO_PI for a, w in (r.intersections or []) if a > 0 and
             omega[0] <= w <= omega[-1]]
    # the classical answer: no oscillation between 6 and 12 Hz ...
    assert not any(6 < f < 12 for f in df_hz)
    # ... and its N = 1 sums computed here agree: Im of G(iw) keeps its sign on 6-12 Hz
    w = TWO_PI * np.linspace(6, 12, 400)
    g = G_of(rs, 1j * w)
    assert np.all(np.sign(g.imag) == np.sign(g.imag[0]))
    # the exact locus has one at 8.7475 Hz (MODEL-NOTES), and it is a true periodic
    # solution of the relay loop (independent integration), i.e. the DF misses it
    exact = [c for c in locus_crossings(rs, (6, 12))]
    assert len(exact) == 1 and exact[0].frequency_hz == pytest.approx(8.7475, abs=5e-5)
    lc = predict(rs, band_hz=(6, 12), sliding_orbits=False).limit_cycles[0]
    assert half_period_closure(rs, lc.omega, lc.x0) < 1e-9
    assert switching_residual(rs, lc.x0) < 1e-10


# ===================================================================== chattering / Zeno
@pytest.mark.parametrize("den", ["1 1 0", "1 2 1"], ids=["1/(p(p+1))", "1/(p+1)^2"])
def test_relative_degree_two_is_zeno_not_a_hang(den):
    """Relative degree two (C B = 0, C A B > 0): no sliding is possible, and the switching
    intervals shrink geometrically to an accumulation point at the origin in finite time
    (Johansson, Rantzer and Astrom, "Fast switches in relay feedback systems",
    Automatica 1999).  The simulator stops there with status "zeno": the honest answer,
    reached fast, instead of an endless run of ever shorter steps."""
    rs = tf_relay_system("1", den)
    assert rs.CB == 0 and rs.CA @ rs.B > 0
    t0 = time.perf_counter()
    res = simulate(rs, initial=[1.0, 0.0], duration=50.0)
    wall = time.perf_counter() - t0
    assert wall < 20
    assert res.status == "zeno" and res.status_time < 50.0
    t_sw = np.array([t for t, kind in res.events if kind == "switch"])
    gaps = np.diff(t_sw)
    # intervals shrink geometrically near the origin: the ratio of consecutive
    # intervals settles at a constant < 1 ...
    q = gaps[-50:][1:] / gaps[-50:][:-1]
    assert np.all(q < 1) and np.ptp(q) < 0.05
    # ... so the switches accumulate at t* = t_last + gap q/(1-q) (geometric series);
    # the guard stops the run before t*, once the switching is faster than its window
    t_star = t_sw[-1] + gaps[-1] * q[-1] / (1 - q[-1])
    assert t_sw[-1] <= res.status_time <= t_star
    assert gaps[-1] < res.flow.zeno_window_s
    # and the state has collapsed onto the origin
    assert np.max(np.abs(res.x[-1])) < 1e-3
    # no periodic orbit is claimed
    assert res.steady is None


@pytest.mark.parametrize("gain", [5.0, np.float64(-2.5), 3])
def test_scalar_numerator_is_a_constant_polynomial(gain):
    # a gain given as a bare number (as np.poly([]) * k returns) is the constant
    # polynomial [k]: the realisation equals the one from the one-element list exactly
    ref = tf_relay_system([gain], [1, 2, 3, 1])
    rs = tf_relay_system(gain, [1, 2, 3, 1])
    assert np.array_equal(rs.A, ref.A) and np.array_equal(rs.B, ref.B)
    assert np.array_equal(rs.C, ref.C)
