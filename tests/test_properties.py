"""Property-based tests (hypothesis) on random relay loops (issue 7, item 5).

The loops are ``y = G(p) w``, ``w = -d relay(y)`` with a strictly proper rational ``G`` of
order 2-4 built from random *stable* poles (real, or complex pairs with damping >= 0.05)
and random real zeros (fewer than the poles), a random gain sign and size, a random
relay height and, for some properties, a hysteresis.  Every property is checked with
numerics that do not go through the project's locus, flow or cycle code:

* truncated sums (44) computed here from ``C (sI - A)^-1 B`` and extrapolated by
  Richardson (``2 F_2N - F_N``; the tail is ``c/N + O(1/N^2)``);
* the half period integrated by scipy ``solve_ivp`` (DOP853, rtol 1e-12);
* the simulator's own switching states compared with the predicted ``x0``.

Example counts are bounded and runs derandomised, so the file runs in well under 60 s.
"""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from reference import G_of, half_period_closure, sums

from castor_tsypkin.analysis.prediction import predict
from castor_tsypkin.relay.crossings import default_band_hz
from castor_tsypkin.relay.locus import exact_locus
from castor_tsypkin.relay.simulation import simulate
from castor_tsypkin.relay.system import tf_relay_system

SETTINGS = dict(deadline=10_000, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])


# ------------------------------------------------------------------ random relay loops
@st.composite
def stable_poles(draw, order):
    poles = []
    while len(poles) < order:
        if order - len(poles) >= 2 and draw(st.booleans()):
            wn = draw(st.floats(0.3, 5.0))
            zeta = draw(st.floats(0.05, 0.95))
            re, im = -zeta * wn, wn * np.sqrt(1 - zeta ** 2)
            poles += [complex(re, im), complex(re, -im)]
        else:
            poles.append(complex(-draw(st.floats(0.2, 5.0)), 0.0))
    # keep the poles apart, so that the canonical realisation is well conditioned
    p = np.array(poles)
    assume(np.min(np.abs(p[:, None] - p[None, :]) + np.eye(len(p)) * 10) > 0.05)
    return p


@st.composite
def relay_loops(draw, max_zeros=None, hysteresis=True):
    order = draw(st.integers(2, 4))
    poles = draw(stable_poles(order))
    nz_max = order - 1 if max_zeros is None else min(order - 1, max_zeros)
    zeros = [draw(st.floats(-5.0, 5.0)) for _ in range(draw(st.integers(0, nz_max)))]
    assume(all(abs(z) > 0.05 for z in zeros))
    gain = draw(st.floats(0.5, 5.0)) * draw(st.sampled_from([1.0, -1.0]))
    den = np.real(np.poly(poles))
    num = gain * np.real(np.poly(zeros)) if zeros else np.array([gain])
    d = draw(st.floats(0.5, 3.0))
    eps = draw(st.sampled_from([0.0, 0.0, 0.05, 0.2])) if hysteresis else 0.0
    # hysteresis in units of y: relative to the size of y, about d |G(0)|
    eps *= d * abs(num[-1] / den[-1])
    return tf_relay_system(num, den, relay_height=d, hysteresis=eps)


# ------------------------------------------------------------------ independent numerics






def band(rs):
    return default_band_hz(rs)


# =========================================================================== properties
@settings(max_examples=100, **SETTINGS)
@given(rs=relay_loops(hysteresis=False), u=st.lists(st.floats(0, 1), min_size=3, max_size=3))
def test_exact_locus_is_the_limit_of_truncated_sums(rs, u):
    pmag = np.abs(rs.eigenvalues)
    lo, hi = 0.05 * pmag.min(), 10 * pmag.max()          # rad/s
    w = lo * (hi / lo) ** np.array(u)
    F, sing = exact_locus(rs, w)
    assert not sing.any()          # stable poles: the locus has no poles
    F1, F2 = np.empty_like(F), np.empty_like(F)
    for i, wi in enumerate(w):
        # enough harmonics to be in the asymptotic regime k w >> |poles|, where the tail
        # is c/N + O(1/N^2)
        N = int(max(1000, np.ceil(100 * pmag.max() / wi)))
        F1[i], F2[i] = sums(rs, wi, N)[0], sums(rs, wi, 2 * N)[0]
    R = 2 * F2 - F1
    scale = np.abs(F) + np.abs(G_of(rs, 1j * w))
    # Richardson leaves O(1/N^2) of the scale (measured on 200 derandomised examples:
    # median 4e-9, worst 3.3e-6 for the most lightly damped poles); 1e-5 is the bound
    assert np.all(np.abs(F - R) <= 1e-5 * scale)
    # the raw sum converges like 1/N: |F_N - F_inf| <= ~2 |F_N - F_2N| (exactly 2 for a
    # pure c/N tail; measured 1.1-2.00007 on 200 examples), so 2.5 bounds it
    assert np.all(np.abs(F - F1) <= 2.5 * np.abs(F1 - F2) + 1e-12 * scale)


@settings(max_examples=100, **SETTINGS)
@given(rs=relay_loops())
def test_every_crossing_is_an_exact_symmetric_periodic_solution(rs):
    pred = predict(rs, band_hz=band(rs), sliding_orbits=False)
    assume(pred.limit_cycles)
    for lc in pred.limit_cycles[:4]:
        x0 = lc.x0
        # switching condition y(0) = eps, relative to the size of the terms of C x0
        scale = np.abs(rs.C).sum() * np.max(np.abs(x0))
        assert abs(rs.C @ x0 - rs.hysteresis) <= 1e-9 * scale
        # x(T/2) = -x(0) by an independent integrator (rtol 1e-12; a half period is
        # at most a few hundred steps: 1e-8)
        assert half_period_closure(rs, lc.omega, x0) < 1e-8


@settings(max_examples=80, **SETTINGS)
@given(rs=relay_loops(), c=st.floats(0.2, 5.0), f=st.floats(0.1, 10.0))
def test_relay_height_scales_amplitudes_and_time_scales_frequencies(rs, c, f):
    b = band(rs)
    base = predict(rs, band_hz=b, sliding_orbits=False).limit_cycles
    assume(base)
    # relay height c d (and the hysteresis scaled with it, since the crossing condition
    # involves eps/d): the same frequencies, every amplitude times c (linearity)
    tall = predict(rs.with_relay(c * rs.relay_height, c * rs.hysteresis), band_hz=b,
                   sliding_orbits=False).limit_cycles
    assert len(tall) == len(base)
    for a, t in zip(base, tall):
        # crossings are refined to 1e-12 relative in omega
        assert t.omega == pytest.approx(a.omega, rel=1e-10)
        assert t.amplitude_output == pytest.approx(c * a.amplitude_output, rel=1e-8)
        np.testing.assert_allclose(t.x0, c * a.x0, rtol=1e-8,
                                   atol=1e-10 * c * np.max(np.abs(a.x0)))
    # time compressed by f: G(p) -> G(p/f); every frequency times f, amplitudes of y kept
    fast = predict(rs.scaled_time(f), band_hz=(f * b[0], f * b[1]),
                   sliding_orbits=False).limit_cycles
    assert len(fast) == len(base)
    for a, t in zip(base, fast):
        assert t.omega == pytest.approx(f * a.omega, rel=1e-10)
        assert t.amplitude_output == pytest.approx(a.amplitude_output, rel=1e-8)


@settings(max_examples=60, **SETTINGS)
@given(rs=relay_loops(hysteresis=False), seed=st.integers(0, 2 ** 31 - 1))
def test_simulation_started_nearby_converges_to_a_stable_simple_cycle(rs, seed):
    cycles = predict(rs, band_hz=band(rs), sliding_orbits=False).limit_cycles
    good = [lc for lc in cycles if lc.valid and lc.orbitally_stable
            and np.max(lc.multipliers) < 0.7]
    assume(good)
    lc = good[0]
    rho = float(np.max(lc.multipliers))
    # start 1e-3 (relative) away from the cycle's switching state, on the surface side
    # where the relay output is +1 (y slightly above eps)
    rng = np.random.default_rng(seed)
    scale = np.max(np.abs(lc.x0))
    x_start = lc.x0 + 1e-3 * scale * rng.standard_normal(rs.n_states)
    periods = int(np.ceil(np.log(1e-9) / np.log(rho))) + 2       # rho^n <= 1e-9
    periods = min(max(periods, 5), 60)
    res = simulate(rs, initial=x_start, duration=periods * lc.period_s)
    assert res.status == "ok"
    # upward switches are the ends of the -1 segments (relay output -1 -> +1)
    ups = [s for s in res.segments if s.end == "switch" and s.mode == -1]
    assert len(ups) >= periods - 2
    # the perturbation decays like rho^n (Floquet); after `periods` periods what is left
    # is rho^(periods-2) * 1e-3 <= 1e-9 of the orbit size, plus round-off: 1e-7
    err = np.max(np.abs(ups[-1].x1 - lc.x0)) / scale
    assert err < 1e-7
    # the time between the last two upward switches is the period
    assert ups[-1].t1 - ups[-2].t1 == pytest.approx(lc.period_s, rel=1e-7)
