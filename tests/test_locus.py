"""Tests of the Tsypkin locus engine, its crossings, the locus plot and the ``locus`` command.

Every expected value comes from a source independent of the code under test (a closed
form, python-control, a direct ODE integration, the asymptotic tail of the harmonic
sums, the truncation facts in ``shared/design/MODEL-NOTES.md``); each tolerance is
justified where it is used.
"""
from __future__ import annotations

import json
import struct
import warnings

import control
import numpy as np
import pytest
import scipy.linalg as sla
from scipy.integrate import quad_vec, solve_ivp

from castor_tsypkin.castor import paper_case
from castor_tsypkin.relay import RelaySystem, tf_relay_system
from castor_tsypkin.relay.crossings import locus_crossings
from castor_tsypkin.relay.locus import (
    _exact_expm,
    _exact_modal,
    _modal_for,
    exact_locus,
    locus_poles,
    switching_bound,
    truncated_locus,
    tsypkin_locus,
)

TWO_PI = 2 * np.pi


def castor(n) -> RelaySystem:
    """Castor relay loop of paper case ``n`` (B = u, C = q, d = 1)."""
    return paper_case(n).relay_system()


def undamped_omega(rs) -> float:
    """The undamped pole ``omega_n`` [rad/s] of a castor (the +i omega_n eigenvalue)."""
    lam = np.linalg.eigvals(rs.A)
    return float(np.max(lam.imag))


def random_stable_tf(seed=3) -> RelaySystem:
    """Relative-degree-one stable plant: 2 real poles, 1 damped pair, 3 real zeros."""
    rng = np.random.default_rng(seed)
    p = -rng.uniform(0.5, 5, 2)
    wn, z = rng.uniform(1, 10), rng.uniform(0.1, 0.7)
    den = np.polymul(np.poly(p), [1, 2 * z * wn, wn ** 2])
    num = np.poly(-rng.uniform(0.5, 5, 3)) * rng.uniform(1, 5)
    return tf_relay_system(num, den)


def richardson(rs, w, N):
    """``2 F_{2N} - F_N`` (removes the 1/N term of the truncation error) and its change."""
    F1 = truncated_locus(rs, w, N)[0]
    F2 = truncated_locus(rs, w, 2 * N)[0]
    F4 = truncated_locus(rs, w, 4 * N)[0]
    R1, R2 = 2 * F2 - F1, 2 * F4 - F2
    return R2, np.abs(R2 - R1)


# ---------------------------------------------------------------------- exact vs sums
# Frequencies [Hz] well away from the locus poles omega_n/(2 pi k) (16.2 Hz/k for case 5,
# 16.6 Hz/k for case 1): omega_n/omega = 2.7, 1.9, 1.35, 0.65 are far from odd integers.
F_TEST_HZ = np.array([6.0, 8.7, 12.0, 25.0])


@pytest.mark.parametrize("make", [lambda: castor(5), lambda: castor(1), random_stable_tf],
                         ids=["case5", "case1-jordan-expm", "random-tf"])
def test_exact_vs_truncated_error_is_order_one_over_n(make):
    rs = make()
    w = TWO_PI * F_TEST_HZ
    F_ex, sing = exact_locus(rs, w)
    assert not sing.any()
    Ns = [100, 200, 400, 800]
    err = np.array([F_ex - truncated_locus(rs, w, N)[0] for N in Ns])
    # The tail of (44) beyond k = 2N-1: G(i k w) = CB/(ikw) + CAB/(ikw)^2 + O(k^-3), and
    # sum_{odd k > 2N} 1/k^2 = 1/(4N) + O(N^-3), so
    #   F_exact - F_N = -CAB/(4 N w^2) - i CB/(4 N w) + O(N^-2).
    lead = -(rs.C @ rs.A @ rs.B) / (4 * w ** 2) - 1j * rs.CB / (4 * w)
    rel = np.array([np.abs(N * e / lead - 1).max() for N, e in zip(Ns, err)])
    # relative remainder is O(1/N): below 1e-3 at N = 100, and it quarters per doubling
    # because it is the O(N^-2) term over the O(N^-1) term ... times N, i.e. O(N^-2).
    assert rel[0] < 1e-3
    assert np.all((rel[:-1] / rel[1:] > 3.5) & (rel[:-1] / rel[1:] < 4.5))
    # hence the error itself halves per doubling; deviation from 2 is O(1/N) ~ 1e-4 here
    ratio = np.abs(err[:-1]) / np.abs(err[1:])
    assert np.all(np.abs(ratio - 2.0) < 1e-3)


def test_case1_uses_expm_path_and_case5_modal():
    # case 1 (alpha = 0) has a Jordan block at 0: the modal formula must not be trusted
    assert not _modal_for(castor(1)).ok
    assert _modal_for(castor(5)).ok


@pytest.mark.parametrize("make", [lambda: castor(5), random_stable_tf,
                                  lambda: tf_relay_system([1, 1], [1, -0.5, 3, -2])],
                         ids=["case5", "random-tf", "unstable"])
def test_modal_and_expm_paths_agree(make):
    rs = make()
    md = _modal_for(rs)
    assert md.ok
    w = TWO_PI * np.geomspace(0.5, 60, 400)
    # Near a locus pole both formulas lose digits like eps/dist (the conditioning of
    # I + e^{Ah}); at 7.8e-6 relative from a case-5 pole the expm path is off by 9e-10
    # (checked against 40-digit mpmath).  Keep points at least 1e-3 relative away from
    # every pole omega_n/k; there the two double-precision formulas agree to 1e-10.
    wn = np.abs(np.linalg.eigvals(rs.A).imag)
    wn = wn[wn > 0]
    k = np.arange(1, 2001, 2)
    far = np.array([wn.size == 0 or np.min(np.abs(np.outer(x * k, 1 / wn) - 1)) > 1e-3
                    for x in w])
    w = w[far]
    assert w.size > 300
    a = _exact_modal(md, w)
    b = _exact_expm(rs, w)
    assert np.all(np.isfinite(a)) and np.all(np.isfinite(b))
    assert np.max(np.abs(a - b) / np.abs(b)) < 1e-10


def _mp_reference(rs, omega, dps=40):
    """Exact locus at one omega [rad/s] from 40-digit mpmath expm of the augmented matrix."""
    mp = pytest.importorskip("mpmath").mp
    with mp.workdps(dps):
        n = rs.n_states
        om = mp.mpf(float(omega))
        h = mp.pi / om
        M = mp.zeros(n + 1, n + 1)
        for i in range(n):
            for j in range(n):
                M[i, j] = mp.mpf(float(rs.A[i, j])) * h
            M[i, n] = mp.mpf(float(rs.B[i])) * h
        E = mp.expm(M)
        x0 = mp.lu_solve(mp.eye(n) + E[0:n, 0:n], E[0:n, n])
        C = [mp.mpf(float(c)) for c in rs.C]
        CA = [mp.fsum(C[i] * mp.mpf(float(rs.A[i, j])) for i in range(n)) for j in range(n)]
        re = mp.fsum(CA[j] * x0[j] for j in range(n)) / om
        im = mp.fsum(C[j] * x0[j] for j in range(n))
        return complex(-(mp.pi / 4) * re), complex(-(mp.pi / 4) * im).real


@pytest.mark.parametrize("case", [1, 5])
def test_exact_locus_against_multiprecision_reference(case):
    rs = castor(case)
    w = TWO_PI * np.array([1.3, 4.1, 8.7475, 20.0, 35.0])
    F = exact_locus(rs, w)[0]
    for x, f in zip(w, F):
        re, im = _mp_reference(rs, x)
        ref = complex(re.real, im)
        # double precision, points >= 1e-2 relative from any locus pole: 1e-10 relative
        assert abs(f - ref) <= 1e-10 * abs(ref)


# ------------------------------------------------------------------ first-order plant
def test_first_order_plant_with_hysteresis_closed_form():
    K, T, d, eps = 2.0, 0.5, 1.5, 0.4
    rs = tf_relay_system([K], [T, 1], relay_height=d, hysteresis=eps)
    cr = locus_crossings(rs, (1e-3, 1e3))
    assert len(cr) == 1
    c = cr[0]
    # y' = (-y + K w)/T, w = -d from y = +eps down to y = -eps:
    #   -eps = -K d + (eps + K d) e^{-h/T}  =>  period 2h = 2 T ln((K d + eps)/(K d - eps)).
    period = 2 * T * np.log((K * d + eps) / (K * d - eps))
    # Brent refines omega to 1e-12 relative; allow 1e-10
    assert c.period_s == pytest.approx(period, rel=1e-10)
    assert c.tsypkin_stable
    # Known series sum_{k odd} 1/(1 + k^2 a^2) = pi/(4a) tanh(pi/(2a)), a = omega T, gives
    #   Re F = (pi K/(4 a)) tanh(pi/(2a)),  Im F = -(pi K/4) tanh(pi/(2a)).
    w = np.geomspace(0.05, 200, 500)
    a = w * T
    F = tsypkin_locus(rs, w).F
    np.testing.assert_allclose(F.imag, -(np.pi * K / 4) * np.tanh(np.pi / (2 * a)),
                               rtol=1e-12, atol=0)  # closed form vs closed form: rounding
    np.testing.assert_allclose(F.real, (np.pi * K / (4 * a)) * np.tanh(np.pi / (2 * a)),
                               rtol=1e-12, atol=0)
    # at the crossing Re F > 0 (not on the negative axis) but below lambda = pi K/(4 T w)
    a0 = c.omega * T
    assert c.re_F == pytest.approx((np.pi * K / (4 * a0)) * np.tanh(np.pi / (2 * a0)),
                                   rel=1e-10)
    assert not c.on_negative_real_axis
    assert c.re_F < c.bound == pytest.approx(np.pi * K / (4 * T * c.omega), rel=1e-12)
    # without hysteresis Im F < 0 everywhere: no crossing, and that is [] not an error
    assert locus_crossings(rs.with_relay(hysteresis=0.0), (1e-3, 1e3)) == []


# ---------------------------------------------------------------- truncation facts
@pytest.mark.parametrize("harmonics, expected, tol", [
    (3, 8.15, 0.005), (10, 8.58, 0.005), (100, 8.73, 0.005), ("exact", 8.7475, 0.00005)])
def test_case5_truncation_facts(harmonics, expected, tol):
    # MODEL-NOTES: 8.15 Hz (N=3), 8.58 (N=10), 8.73 (N=100), 8.7475 (exact); the
    # tolerance is half a unit of the last digit the notes state.
    cr = [c for c in locus_crossings(castor(5), (1, 40), harmonics) if 7.5 < c.frequency_hz < 10]
    assert len(cr) == 1
    assert abs(cr[0].frequency_hz - expected) <= tol
    assert cr[0].on_negative_real_axis and cr[0].tsypkin_stable


def test_case5_fundamental_alone_has_no_crossing_near_8_7_hz():
    cr = locus_crossings(castor(5), (1, 40), 1)
    assert [c for c in cr if 6 < c.frequency_hz < 12] == []
    assert len(cr) >= 1  # it does find the low-frequency DF solution (4.38 Hz)


# ------------------------------------------------------------ describing function
def _df_intersections(G, d, omega, amplitudes):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = control.describing_function_response(
            G, control.relay_hysteresis_nonlinearity(d, 0), amplitudes, omega=omega,
            warn_nyquist=False)
    # python-control's refinement can wander to a spurious point with a < 0 or outside
    # the omega range: keep the physical ones
    return [(a, w) for a, w in (r.intersections or [])
            if a > 0 and omega.min() <= w <= omega.max()]


def test_n1_equals_python_control_describing_function():
    d = 1.5
    G = control.tf([1], [1, 3, 2, 0])  # 1/(p (p+1) (p+2))
    rs = tf_relay_system([1], [1, 3, 2, 0], relay_height=d)
    (cr,) = locus_crossings(rs, (0.01, 10), 1)
    (a_pc, w_pc), = _df_intersections(G, d, np.geomspace(0.1, 10, 2000),
                                       np.linspace(0.05, 2, 400))
    # Relay DF N(a) = 4d/(pi a); G(iw) N(a) = -1  <=>  Im G = 0 and a = -4 d Re G/(pi),
    # i.e. Im F_1 = 0 and a = -4 d Re F_1 / pi.  python-control refines with
    # scipy.optimize.minimize (default tolerances, ~1e-6 relative), hence 1e-5.
    assert cr.omega == pytest.approx(w_pc, rel=1e-5)
    assert -4 * d * cr.re_F / np.pi == pytest.approx(a_pc, rel=1e-5)
    # and both equal the textbook answer w = sqrt(2), Re G = -1/6, a = 4 d/(6 pi)
    assert cr.omega == pytest.approx(np.sqrt(2), rel=1e-12)
    assert -4 * d * cr.re_F / np.pi == pytest.approx(4 * d / (6 * np.pi), rel=1e-12)


def test_case5_describing_function_misses_the_8_7_hz_cycle():
    rs = castor(5)
    omega = TWO_PI * np.geomspace(1, 40, 1500)
    df = _df_intersections(rs.tf, 1.0, omega, np.geomspace(1e-3, 10, 200))
    f_df = sorted(w / TWO_PI for _, w in df)
    assert f_df and not any(6 < f < 12 for f in f_df)
    # the DF solution is our N = 1 crossing (same tolerance as above)
    ours = locus_crossings(rs, (1, 40), 1)
    assert len(ours) == len(f_df)
    for c, f in zip(ours, f_df):
        assert c.frequency_hz == pytest.approx(f, rel=1e-5)
    exact = [c for c in locus_crossings(rs, (1, 40)) if 6 < c.frequency_hz < 12]
    assert len(exact) == 1 and exact[0].frequency_hz == pytest.approx(8.7475, abs=5e-5)


# --------------------------------------------------------------- symmetry / scaling
def test_relay_height_only_moves_level():
    rs = castor(5)
    w = TWO_PI * np.geomspace(1, 40, 300)
    base = tsypkin_locus(rs, w)
    for d, eps in [(0.3, 0.0), (4.0, 0.0), (2.0, 0.01)]:
        r = tsypkin_locus(rs, w, relay_height=d, hysteresis=eps)
        np.testing.assert_array_equal(r.F, base.F)  # F does not depend on d or eps
        assert r.level == pytest.approx(-np.pi * eps / (4 * d), rel=1e-15)
    # with eps = 0 the crossings do not depend on d at all
    f1 = [c.omega for c in locus_crossings(rs, (1, 40))]
    f2 = [c.omega for c in locus_crossings(rs, (1, 40), relay_height=7.0)]
    assert f1 == f2


def test_amplitude_scales_with_d_and_matches_direct_integration():
    rs = castor(5)
    (c,) = [c for c in locus_crossings(rs, (1, 40)) if c.frequency_hz > 8]
    h = np.pi / c.omega
    A, B, C = rs.A, rs.B, rs.C
    # Gamma(h) B = int_0^h e^{As} B ds by adaptive quadrature (independent of the
    # augmented-matrix expm inside the core); quad_vec tolerance 1e-13 relative
    GB = quad_vec(lambda s: sla.expm(A * s) @ B, 0, h, epsrel=1e-13, epsabs=0)[0]
    E = sla.expm(A * h)
    F = exact_locus(rs, np.array([c.omega]))[0][0]
    for d in (1.0, 3.0):
        x0 = d * np.linalg.solve(np.eye(4) + E, GB)
        # locus: y(0) = -(4 d/pi) Im F; the whole x0 scales with d
        assert C @ x0 == pytest.approx(-(4 * d / np.pi) * F.imag, abs=1e-12 * d)
        # and x0 really starts a symmetric orbit: w = -d on (0, h) takes x0 to -x0
        sol = solve_ivp(lambda t, x: A @ x - B * d, (0, h), x0, method="DOP853",
                        rtol=1e-12, atol=1e-14)
        # DOP853 at rtol 1e-12 over ~2 cycles of the 16 Hz mode: 1e-8 of |x0|
        assert np.max(np.abs(sol.y[:, -1] + x0)) < 1e-8 * np.max(np.abs(x0))


@pytest.mark.parametrize("factor", [0.1, 2.5])
def test_time_scaling_multiplies_every_crossing_frequency(factor):
    rs = castor(5)
    base = locus_crossings(rs, (1, 40))
    scaled = locus_crossings(rs.scaled_time(factor), (factor, 40 * factor))
    assert len(scaled) == len(base) == 8
    for a, b in zip(base, scaled):
        # G_c(p) = G(p/c): F_c(w) = F(w/c) exactly; both refined to 1e-12 relative
        assert b.omega == pytest.approx(factor * a.omega, rel=1e-10)
        assert b.re_F == pytest.approx(a.re_F, rel=1e-9)


# ---------------------------------------------------------------------- singularities
@pytest.mark.parametrize("case", [5, 1])
def test_exactly_at_a_locus_pole_is_singular_inf_and_silent(case):
    rs = castor(case)
    wn = undamped_omega(rs)
    w = wn / np.array([1.0, 3.0, 5.0, 7.0, 9.0])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        F, sing = exact_locus(rs, w)
        assert sing.all() and np.all(np.isinf(F.real)) and np.all(np.isinf(F.imag))
        r = tsypkin_locus(rs, w)
        assert r.singular.all() and not np.isfinite(r.F).any()
        Ft, st = truncated_locus(rs, w, 3)  # k <= 5: poles at wn/1, wn/3, wn/5 only
        np.testing.assert_array_equal(st, [True, True, True, False, False])
        assert not np.isfinite(Ft[:3]).any() and np.isfinite(Ft[3:]).all()
        # a grid through many poles: every value is either inf+singular or finite
        grid = np.concatenate([w, TWO_PI * np.geomspace(1, 40, 2000)])
        F, sing = exact_locus(rs, grid)
        assert np.all(np.isfinite(F) != sing)


@pytest.mark.parametrize("case", [1, 5])
def test_crossings_are_never_locus_poles(case):
    rs = castor(case)
    wn = undamped_omega(rs)
    k = np.arange(1, 401, 2)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        cr = locus_crossings(rs, (1, 40))
    assert cr
    for c in cr:
        assert np.min(np.abs(c.omega / (wn / k) - 1)) > 1e-6
        assert np.isfinite(c.re_F)


def test_case5_crossings_satisfy_45_and_empty_band():
    rs = castor(5)
    cr = locus_crossings(rs, (1, 40))
    w = np.array([c.omega for c in cr])
    F = exact_locus(rs, w)[0]
    # omega refined to 1e-12 relative and |d Im F/d omega| < 1 s/rad here: |Im F| << 1e-9
    assert np.all(np.abs(F.imag) < 1e-9)
    assert np.all(F.real < switching_bound(rs, w))
    assert all(c.re_F < c.bound for c in cr)
    # the highest-frequency crossing of case 5 is 8.7475 Hz; above it nothing
    assert locus_crossings(rs, (10, 40)) == []


# --------------------------------------------- integrators, unstable, non-minimal
@pytest.mark.parametrize("make, band_hz", [
    (lambda: tf_relay_system([1], [1, 1, 0]), (0.05, 5)),                 # 1/(p(p+1))
    (lambda: castor(1), (1, 40)),                                         # 1/p^2 block
    (lambda: tf_relay_system([1, 1], np.polymul([1, -0.5], [1, 1, 4])), (0.05, 5)),
], ids=["integrator", "case1-double-integrator", "unstable"])
def test_exact_locus_vs_richardson_extrapolated_sums(make, band_hz):
    rs = make()
    w = TWO_PI * np.geomspace(*band_hz, 23)
    if rs.n_states == 4:  # case 1: stay 1e-2 relative away from its locus poles
        wn = undamped_omega(rs)
        k = np.arange(1, 200, 2)
        w = w[[np.min(np.abs(x * k / wn - 1)) > 1e-2 for x in w]]
    F_ex, sing = exact_locus(rs, w)
    assert not sing.any()
    R, change = richardson(rs, w, 1000)
    # the Richardson values (N = 1000, 2000, 4000) have an O(N^-2) error; the error of the
    # finer one is about a third of its change from the coarser one, and sums of 4000
    # terms carry ~1e-13 relative rounding
    err = np.abs(F_ex - R)
    assert np.all(err <= change + 1e-12 * np.abs(F_ex))
    assert np.max(err / np.abs(F_ex)) < 1e-6


def test_non_minimal_realisation_matches_minimal():
    # (p+2)/((p+2)(p+1)(p+3)): a cancelled stable pair
    big = tf_relay_system([1, 2], np.polymul([1, 2], [1, 4, 3]))
    small = tf_relay_system([1], [1, 4, 3])
    w = TWO_PI * np.geomspace(0.01, 10, 200)
    a, b = exact_locus(big, w)[0], exact_locus(small, w)[0]
    # same G(p) exactly; the realisations differ by one dropped mode: rounding only
    np.testing.assert_allclose(a, b, rtol=1e-10)
    assert [c.omega for c in locus_crossings(big, (0.01, 10), hysteresis=0.1)] == \
        pytest.approx([c.omega for c in locus_crossings(small, (0.01, 10), hysteresis=0.1)],
                      rel=1e-10)
    # and via a state-space realisation with an unobservable extra mode
    ss = RelaySystem(sla.block_diag(small.A, [[-7.0]]), np.r_[small.B, 1.0],
                     np.r_[small.C, 0.0])
    np.testing.assert_allclose(exact_locus(ss, w)[0], b, rtol=1e-10)


def test_non_minimal_cancelled_undamped_pair_is_not_a_pole():
    big = tf_relay_system([1, 0, 4], np.polymul([1, 0, 4], [1, 1]))  # (p^2+4)/((p^2+4)(p+1))
    small = tf_relay_system([1], [1, 1])
    w = np.array([2.0, 2.0 / 3.0])  # omega_n/k for the cancelled pole i*2
    F, sing = exact_locus(big, w)
    assert not sing.any()
    np.testing.assert_allclose(F, exact_locus(small, w)[0], rtol=1e-10)


# ------------------------------------------------------------------ all paper cases
@pytest.mark.parametrize("case", range(1, 26))
def test_every_paper_case_has_valid_exact_crossings(case):
    rs = castor(case)
    cr = locus_crossings(rs, (1, 40))
    assert cr, f"case {case}: no crossing in 1-40 Hz"
    w = np.array([c.omega for c in cr])
    F, sing = exact_locus(rs, w)
    assert not sing.any()
    # same argument as for case 5: omega to 1e-12 relative, moderate slopes
    assert np.all(np.abs(F.imag) < 1e-9)
    assert all(c.re_F < c.bound and np.isfinite(c.re_F) for c in cr)
    assert all(np.isclose(c.period_s * c.frequency_hz, 1.0, rtol=1e-14) for c in cr)


# ------------------------------------------------------------------------------ plot
def test_locus_plot_breaks_at_poles_and_marks_crossings(monkeypatch):
    import matplotlib.pyplot as plt

    from castor_tsypkin.plotting.locus_plot import locus_segments

    monkeypatch.setattr(plt, "show", lambda *a, **k: pytest.fail("plt.show() called"))
    rs = castor(5)
    wn = undamped_omega(rs)
    w = np.concatenate([TWO_PI * np.geomspace(1, 40, 800), wn / np.array([1, 3, 5])])
    r = tsypkin_locus(rs, w)
    cr = locus_crossings(rs, (1, 40))
    art = r.plot(crossings=cr)  # LocusResponse.plot -> locus_plot
    x, y = art.artists["locus"].get_data()
    x, y = np.asarray(x, float), np.asarray(y, float)
    # no inf plotted: masked; and at least one NaN break per pole in the band
    assert np.all(np.isfinite(x) == np.isfinite(y))
    assert not np.isinf(x).any()
    n_poles = locus_poles(rs, (w.min(), w.max())).size
    assert np.isnan(x).sum() >= n_poles
    # no drawn segment straddles a pole: consecutive finite points share a pole gap
    ws, _ = locus_segments(r)
    poles = locus_poles(rs, (w.min(), w.max()))
    fin = np.isfinite(ws)
    pair = fin[:-1] & fin[1:] & np.isfinite(x[:-1]) & np.isfinite(x[1:])
    gaps = np.searchsorted(poles, np.where(fin, ws, 0))
    assert np.all(gaps[:-1][pair] == gaps[1:][pair])
    assert len(art.artists["crossings"]) == len(cr)
    assert all(m.get_markerfacecolor() != "white" for m in art.artists["crossings"])  # all stable
    assert art.artists["inset"] is not None and art.info["linthresh"] > 0
    assert art.ax.get_xlabel().startswith("Re F") and art.ax.get_ylabel() == "Im F"
    assert "case 5" in art.ax.get_title()
    assert any("8.748 Hz" in t.get_text() for t in art.artists["annotations"])


def test_locus_plot_validity_markers_and_hysteresis_line():
    from types import SimpleNamespace as NS

    from castor_tsypkin.plotting.locus_plot import locus_plot

    rs = tf_relay_system([1], [1, 3, 2, 0], relay_height=2, hysteresis=0.05)
    r = tsypkin_locus(rs, np.geomspace(0.05, 10, 400), harmonics=5)
    objs = [NS(omega=1.2, frequency_hz=0.19, re_F=-0.22, tsypkin_stable=True, valid=True,
               sliding_at_switch=False),
            NS(omega=3.0, frequency_hz=0.48, re_F=-0.05, tsypkin_stable=False, valid=False,
               sliding_at_switch=True)]
    art = locus_plot(r, objs, view="linear", inset=False)
    assert art.artists["level"] is not None
    assert art.artists["level"].get_ydata()[0] == pytest.approx(-np.pi * 0.05 / 8)
    m_ok, m_bad = art.artists["crossings"]
    assert m_ok.get_marker() != m_bad.get_marker()
    assert m_bad.get_markerfacecolor() == "white"  # unstable: open
    assert m_bad.get_markeredgecolor() != m_ok.get_markeredgecolor()  # sliding: red edge
    labels = [t.get_text() for t in art.artists["legend"].get_texts()]
    assert any("sliding" in s for s in labels) and any("valid" in s for s in labels)
    assert "N = 5" in art.ax.get_title()


# ------------------------------------------------------------------------------- CLI
def _png_size(path):
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    assert data[12:16] == b"IHDR"
    return struct.unpack(">II", data[16:24]), len(data)


def test_cli_locus_writes_png(run_cli, tmp_path):
    out = tmp_path / "case5.png"
    status, stdout, err = run_cli(["locus", "--case", 5, "--points", 600, "-o", out])
    assert status == 0, err
    (wpx, hpx), nbytes = _png_size(out)
    assert wpx >= 600 and hpx >= 400 and nbytes > 20_000
    out2 = tmp_path / "tf.png"
    status, _, err = run_cli(["locus", "--tf", "1", "1 3 2 0", "--hysteresis", "0.05",
                              "--fmin", 0.05, "--fmax", 2, "--harmonics", 3, "-o", out2,
                              "--view", "linear"])
    assert status == 0, err
    assert _png_size(out2)[1] > 10_000


def test_cli_locus_json(run_cli):
    status, out, err = run_cli(["locus", "--case", 5, "--json"])
    assert status == 0, err
    doc = json.loads(out)
    assert set(doc) >= {"case", "harmonics", "band_hz", "crossings"}
    assert doc["case"] == 5 and doc["harmonics"] == "exact" and doc["band_hz"] == [1.0, 40.0]
    keys = {"frequency_hz", "omega_rad_s", "period_s", "re_F", "bound", "tsypkin_stable",
            "on_negative_real_axis"}
    assert len(doc["crossings"]) == 8
    assert all(keys <= set(c) for c in doc["crossings"])
    top = doc["crossings"][-1]
    assert top["frequency_hz"] == pytest.approx(8.7475, abs=5e-5)
    assert top["period_s"] == pytest.approx(1 / top["frequency_hz"], rel=1e-14)
    status, out, _ = run_cli(["locus", "--tf", "1", "1 1", "--json"])
    assert status == 0 and json.loads(out)["crossings"] == [] and json.loads(out)["case"] is None
    status, out, _ = run_cli(["locus", "--case", 5, "--harmonics", 3, "--json"])
    assert json.loads(out)["harmonics"] == 3


@pytest.mark.parametrize("argv", [
    ["--case", 5, "--fmin", 5, "--fmax", 5],
    ["--case", 5, "--fmin", 10, "--fmax", 2],
    ["--case", 5, "--fmin", -1],
    ["--case", 5, "--fmin", 0],
    ["--case", 5, "--fmax", "nan"],
    ["--case", 5, "--harmonics", 0],
    ["--case", 5, "--harmonics", -3],
    ["--case", 5, "--harmonics", 2.5],
    ["--case", 5, "--harmonics", "many"],
    ["--tf", "1 2 3", "1 1"],          # improper
    ["--tf", "1 1", "1 1"],            # not strictly proper
    ["--tf", "1", "0 0 0"],            # all-zero denominator
    ["--tf", "1", "5"],                # constant denominator
    ["--tf", "a", "1 1"],              # non-numeric
    ["--tf", "1", "1,x"],
    ["--tf", "1", "1 1", "--relay-height", 0],
    ["--tf", "1", "1 1", "--relay-height", -2],
    ["--tf", "1", "1 1", "--hysteresis", -0.1],
    ["--case", 99],
    ["--case", 5, "--points", 3],
    ["--case", 5, "--points", "x"],
    ["--case", 5, "--view", "polar"],
    [],                                # no system
])
def test_cli_locus_bad_input_exit_2(run_cli, argv, tmp_path):
    status, out, err = run_cli(["locus", *argv, "--json"])
    assert status == 2
    assert "Traceback" not in err and "Traceback" not in out
    assert len(err.strip().splitlines()) == 1 and "error" in err


def test_cli_locus_needs_an_output(run_cli, tmp_path):
    status, _, err = run_cli(["locus", "--case", 5])
    assert status == 2 and len(err.strip().splitlines()) == 1
    status, _, err = run_cli(["locus", "--case", 5, "-o", tmp_path / "x.jpg"])
    assert status == 2 and len(err.strip().splitlines()) == 1
