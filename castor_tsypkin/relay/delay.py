r"""Relay loops with a dead time: ``y = G(p) e^{-p tau} w``, ``w = -d relay(y)``.

The relay switches when ``y`` crosses its threshold (``+eps`` rising, ``-eps`` falling);
the plant input ``w`` follows ``tau`` seconds later.  Everything here is exact: the
locus in closed form, the cycles from the switching sequence with matrix exponentials,
and an event-driven simulator that keeps the pending input switches in a queue.

Locus with delay
----------------
Every odd harmonic of the relay output picks up ``e^{-j k omega tau}``:

.. math::

    F_\tau(\omega) = \sum_{k\,\mathrm{odd}} \mathrm{Re}\,[G(ik\omega)e^{-ik\omega\tau}]
        + i \sum_{k\,\mathrm{odd}} \tfrac{1}{k}\,\mathrm{Im}\,[G(ik\omega)e^{-ik\omega\tau}].

With the relay switching up at ``t = 0`` (``y = +eps`` rising; relay output ``+1``, so
``w = -d`` after the delay) the Fourier series give ``y(0) = -(4d/pi) Im F`` and
``y'(0) = -(4 d omega/pi) Re F``, so the conditions (45) read ``Im F = -pi eps/(4d)``
and ``Re F < 0``: for ``tau > 0`` the input does not jump at the relay switch (unless
``tau`` is a whole number of half periods), ``y'`` is continuous there and the bound
``lambda`` of (46) is 0.  Stability (47) is ``d Im F/d omega > 0`` as before.

The exact (N -> infinity) locus is the periodic response to the delayed square wave,
i.e. the delay-free periodic response evaluated at a shifted time.  With
``h = pi/omega``, ``m = floor(tau/h)`` and ``s = tau - m h`` the input on the half period
``[0, h)`` after the relay switch is ``w1 = d (-1)^m`` on ``[0, s)`` and ``-w1`` on
``[s, h)``; the half-wave symmetry ``x(h) = -x(0)`` gives

.. math::

    (I + e^{Ah})\,x(0) = w_1\,[\Gamma(h - s) - e^{A(h-s)}\Gamma(s)]\,B,\qquad
    \Gamma(t) = \int_0^t e^{Au}du,

which is valid for any ``tau``, also for ``tau`` longer than the half period (several
relay switches pending).  For a diagonalisable ``A`` with residues ``r_j`` this is the
partial-fraction form

.. math::

    y(0) = w_1 \sum_j r_j\,\frac{2 e^{\lambda_j(h-s)} - 1 - e^{\lambda_j h}}
                                {\lambda_j (1 + e^{\lambda_j h})},\qquad
    y'(0) = 2 w_1 \sum_j r_j\,\frac{e^{\lambda_j (h-s)}}{1 + e^{\lambda_j h}},

evaluated with ``expm1`` for slow modes and in the ``e^{-lambda h}`` form for unstable
ones; for defective or ill-conditioned ``A`` the matrix form above is used.  At
``tau = 0`` it is the tanh formula of :mod:`castor_tsypkin.relay.locus`.

Exact cycles
------------
:func:`build_delayed_cycle` solves ``C x(0; h) = eps`` for the half period in the time
domain (matrix exponentials of the augmented matrix ``[[A, B], [0, 0]]``), so the locus
and the cycle are two computations of the same orbit.  The cycle is real when ``y``
stays above ``-eps`` on ``(0, h)`` (one relay switch per half period) and rises through
``+eps`` at the switch.  Its Floquet multipliers come from the linearised return map at
the relay switches, whose state holds the plant state and the times of the
``floor(tau/h) + 1`` pending input switches (see :func:`delayed_multipliers`).
Sliding cannot occur for ``tau > 0``: a relay switch only schedules an input switch
``tau`` later, so no motion can stay on the switching surface; fast switching is a
finite-frequency cycle with several switches pending.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla
from scipy.optimize import brentq

from .._protocol import json_ready
from . import linear
from .crossings import LocusCrossing, check_band, crossing_grid
from .cycles import Waveforms, _CrossingCycle
from .kinds import check_supported
from .locus import (
    LocusResponse,
    _check_omega,
    _modal_for,
    _singular_mask,
    _truncated_sums,
    parse_harmonics,
)
from .simulation import _run_text
from .steady import SteadyState
from .system import RelaySystem, _finite_positive, as_relay_system

__all__ = [
    "check_delay", "delayed_locus", "exact_delayed_locus", "truncated_delayed_locus",
    "delayed_crossings", "delayed_start", "DelayedLimitCycle", "build_delayed_cycle",
    "delayed_limit_cycles", "delayed_multipliers", "simulate_delayed",
    "DelayedSimulationResult", "DelayedPrediction", "predict_delayed",
    "fopdt_relay_cycle", "delayed_default_band", "iter_delayed_crossings",
]

#: relative tolerance of the refined crossings and half periods
OMEGA_RTOL = 1e-13
#: largest number of frequencies of the crossing-search grid
_GRID_MAX = 200_000
_NOTE_NO_SLIDING = ("delay > 0: sliding cannot occur (a relay switch only schedules an "
                    "input switch tau later)")


def check_delay(delay) -> float:
    """Validate a dead time [s]: a finite number ``>= 0``.

    Raises
    ------
    ValueError
        Naming ``delay``, the value and the unit [s].
    """
    return _finite_positive("delay", delay, "s", allow_zero=True)


def _system(sys, delay=None, relay_height=None, hysteresis=None) -> RelaySystem:
    return as_relay_system(sys, relay_height, hysteresis, delay=delay)


# --------------------------------------------------------------------- helpers
def _split(tau, h):
    """``(m, s)`` with ``tau = m h + s``, ``0 <= s < h`` (arrays)."""
    h = np.asarray(h, float)
    m = np.floor(tau / h)
    s = tau - m * h
    # rounding: s may come out as h or slightly negative
    over = s >= h
    m = np.where(over, m + 1, m)
    s = np.where(over, s - h, s)
    s = np.where(s < 0, 0.0, s)
    return m, s


# --------------------------------------------------------------------- the locus
def _start_modal(md, h, tau, d):
    """``(y(0), y'(0), w1, s)`` at the relay switch from the partial fractions."""
    m, s = _split(tau, h)
    w1 = d * np.where(m % 2 == 0, 1.0, -1.0)
    lam, r, wt = md.k_lam, md.k_r, md.k_w
    H = np.multiply.outer(h, lam)
    S = np.multiply.outer(h - s, lam)
    unstable = (lam.real > 0)[None, :] & (H.real > 1.0)
    with np.errstate(all="ignore"):
        # stable/slow form: [2(h-s) phi1(lam(h-s)) - h phi1(lam h)] / (1 + e^{lam h})
        den = 1.0 + np.exp(np.where(unstable, 0.0, H))
        hs = np.multiply.outer(h - s, np.ones(lam.size))
        hh = np.multiply.outer(h, np.ones(lam.size))
        ya = (2.0 * hs * linear.phi1(S) - hh * linear.phi1(H)) / den
        da = np.exp(np.where(unstable, 0.0, S)) / den
        # unstable form: divide by e^{lam h}
        Hn = np.where(unstable, H, 0.0)
        Sn = np.where(unstable, np.multiply.outer(s, lam), 0.0)
        en = np.exp(-Hn)
        lam_b = np.broadcast_to(lam, H.shape)
        yb = (2.0 * np.exp(-Sn) - en - 1.0) / (np.where(unstable, lam_b, 1.0) * (en + 1.0))
        db = np.exp(-Sn) / (en + 1.0)
    yt = np.where(unstable, yb, ya)
    dt = np.where(unstable, db, da)
    y0 = w1 * (yt @ (r * wt)).real
    dy = 2.0 * w1 * ((dt @ (r * wt)).real)
    return y0, dy, w1, s


def delayed_start(rs: RelaySystem, omega, tau=None):
    """State at the upward relay switch of the symmetric cycle at ``omega`` (rad/s).

    Matrix exponentials of the augmented matrix (no modal form): the time-domain
    counterpart of the locus formula.

    Returns
    -------
    x0 : ndarray
        ``x(0)`` with ``y(0) = C x(0)``.
    w1 : float
        Input on ``[0, s)`` (``d (-1)^m``); ``-w1`` on ``[s, h)``.
    s : float
        Time after the relay switch of the input switch in the first half period [s].
    m : int
        ``floor(tau/h)``: the pending input switches at ``t = 0+`` are ``m + 1``.
    """
    tau = rs.delay if tau is None else tau
    h = float(np.pi / omega)
    m, s = _split(tau, h)
    m, s = int(m), float(s)
    d = rs.relay_height
    w1 = d * (1.0 if m % 2 == 0 else -1.0)
    n = rs.n_states
    B = np.asarray(rs.B, float)
    Eh, _ = linear.flow_map(rs.A, B, h)
    Ehs, ghs = linear.flow_map(rs.A, B, h - s)
    _, gs = linear.flow_map(rs.A, B, s)
    rhs = w1 * (ghs - Ehs @ gs)
    x0 = np.linalg.solve(np.eye(n) + Eh, rhs)
    return x0, w1, s, m


def exact_delayed_locus(sys, omega, delay=None):
    """Exact (N -> infinity) Tsypkin locus of the loop with dead time.

    Parameters
    ----------
    sys : RelaySystem or python-control LTI
    omega : array_like
        Frequencies [rad/s], > 0.
    delay : float, optional
        Dead time [s]; default the system's own.

    Returns
    -------
    F : ndarray of complex
        ``inf + inf j`` where singular.
    singular : ndarray of bool
    """
    rs = _system(sys, delay)
    w = _check_omega(omega)
    tau = rs.delay
    d = 1.0
    singular = _singular_mask(rs, w)
    F = np.full(w.shape, complex(np.inf, np.inf))
    good = ~singular
    if np.any(good):
        wg = w[good]
        h = np.pi / wg
        md = _modal_for(rs)
        if md.ok:
            y0, dy, w1, s = _start_modal(md, h, tau, d)
        else:
            # defective or ill-conditioned A: the matrix form, batched over omega
            m, s = _split(tau, h)
            w1 = np.where(m % 2 == 0, 1.0, -1.0)
            n = rs.n_states
            M = linear.augmented(rs.A, np.asarray(rs.B, float))
            Eh = linear.expm_batch(h[:, None, None] * M[None])
            Ehs = linear.expm_batch((h - s)[:, None, None] * M[None])
            Es = linear.expm_batch(s[:, None, None] * M[None])
            rhs = w1[:, None] * (Ehs[:, :n, n] - np.einsum("kij,kj->ki", Ehs[:, :n, :n],
                                                            Es[:, :n, n]))
            with np.errstate(all="ignore"):
                x0 = np.linalg.solve(np.eye(n)[None] + Eh[:, :n, :n], rhs[..., None])[..., 0]
            y0 = x0 @ rs.C
            dy = x0 @ rs.CA + w1 * rs.CB
        # at s == 0 the input jumps at the switch: the Fourier sum gives the mean slope
        dy = np.where(s == 0, dy - w1 * rs.CB, dy)
        F[good] = -(np.pi / (4.0 * d)) * (dy / wg + 1j * y0)
    bad = good & ~np.isfinite(F)
    if np.any(bad):
        singular = singular | bad
        F[bad] = complex(np.inf, np.inf)
    return F, singular


def truncated_delayed_locus(sys, omega, harmonics, delay=None):
    """Tsypkin locus with delay summed over the first ``N`` odd harmonics.

    Each term is ``G(ik omega) e^{-ik omega tau}`` (``G`` from python-control).
    ``N = 1`` is the describing-function locus ``G(i omega) e^{-i omega tau}``.
    """
    rs = _system(sys, delay)
    N = parse_harmonics(harmonics)
    if N == "exact":
        return exact_delayed_locus(rs, omega)
    return _truncated_sums(rs, _check_omega(omega), N, delay=rs.delay)


def delayed_locus(sys, omega, harmonics="exact", delay=None, relay_height=None,
                  hysteresis=None) -> LocusResponse:
    """:class:`~castor_tsypkin.relay.locus.LocusResponse` of the loop with dead time
    (what :func:`~castor_tsypkin.relay.locus.tsypkin_locus` returns for ``delay > 0``)."""
    rs = _system(sys, delay, relay_height, hysteresis)
    N = parse_harmonics(harmonics)
    F, sing = (exact_delayed_locus(rs, omega) if N == "exact"
               else truncated_delayed_locus(rs, omega, N))
    level = -np.pi * rs.hysteresis / (4.0 * rs.relay_height)
    return LocusResponse(_check_omega(omega), F, sing, N, rs, level)


def delayed_bound(rs: RelaySystem, omega):
    """``lambda(omega)`` of (46) with delay: 0, except where ``tau`` is a whole number of
    half periods (the input then jumps at the relay switch): ``pi C B / (4 omega)``."""
    omega = np.asarray(omega, float)
    _, s = _split(rs.delay, np.pi / omega)
    return np.where(s == 0, np.pi * rs.CB / (4.0 * omega), 0.0)


# --------------------------------------------------------------------- crossings
def _search_grid(rs, lo, hi, N):
    base, poles = crossing_grid(rs, lo, hi, N)
    tau = rs.delay
    # tau/h = tau omega / pi changes by 1/24 between samples: the locus turns by about
    # pi/24 per harmonic between samples
    n_lin = int(min(_GRID_MAX, np.ceil((hi - lo) * tau / np.pi * 24)))
    grid = np.union1d(base, np.linspace(lo, hi, max(n_lin, 2)))
    return grid, poles


def delayed_crossings(sys, band_hz=(1.0, 40.0), harmonics="exact", delay=None,
                      relay_height=None, hysteresis=None):
    """Crossings of the delayed locus with ``Im F = -pi eps/(4d)`` that satisfy (45).

    Returns
    -------
    list of LocusCrossing
        Sorted by frequency.  ``bound`` is :func:`delayed_bound` (0 for ``tau > 0``
        except at whole numbers of half periods).
    """
    rs = _system(sys, delay, relay_height, hysteresis)
    return list(iter_delayed_crossings(rs, band_hz, harmonics))


def iter_delayed_crossings(rs: RelaySystem, band_hz, harmonics="exact"):
    """The crossings of :func:`delayed_crossings`, each refined only when asked for
    (ascending frequency): :func:`~castor_tsypkin.relay.autotune.relay_autotune` stops
    at the first stable cycle."""
    from .domains import check_band_for

    rs = as_relay_system(rs)
    lo_hz, hi_hz = check_band_for(rs, band_hz)
    N = parse_harmonics(harmonics)
    lo, hi = 2 * np.pi * lo_hz, 2 * np.pi * hi_hz
    level = -np.pi * rs.hysteresis / (4.0 * rs.relay_height)

    def evaluate(w):
        w = np.atleast_1d(np.asarray(w, float))
        return (exact_delayed_locus(rs, w) if N == "exact"
                else truncated_delayed_locus(rs, w, N))

    grid, poles = _search_grid(rs, lo, hi, N)
    F, sing = evaluate(grid)
    g = F.imag - level
    ok = np.isfinite(g) & ~sing
    gap = np.searchsorted(poles, grid)
    # rounding level of each sample against its own size (the locus spans decades: at a
    # short delay the cycle's |F| is 1e-12 of the band's largest)
    noise = 1e-12 * np.where(ok, np.abs(F), 0.0)
    sg = np.where(np.abs(g) > noise, np.sign(g), 0.0)
    idx = np.flatnonzero(ok & (sg != 0))
    j = np.flatnonzero((gap[idx[:-1]] == gap[idx[1:]]) & (sg[idx[:-1]] * sg[idx[1:]] < 0))

    def gfun(w):
        return float(evaluate(w)[0].imag[0]) - level

    for a, b in zip(grid[idx[j]], grid[idx[j + 1]]):
        try:
            w = brentq(gfun, a, b, xtol=1e-300, rtol=4 * np.finfo(float).eps, maxiter=200)
        except ValueError:
            continue
        dw = 1e-6 * w
        Fw, sw = evaluate(np.array([w, w - dw, w + dw]))
        if np.any(sw) or not np.all(np.isfinite(Fw)):
            continue
        # one-sided difference across a point where tau/h is whole would see a jump in
        # Re F only; Im F is continuous, so the central difference is fine
        slope = float((Fw[2].imag - Fw[1].imag) / (2 * dw))
        re = float(Fw[0].real)
        bound = float(delayed_bound(rs, w))
        if not re < bound:
            continue
        yield LocusCrossing(
            omega=float(w), frequency_hz=float(w) / (2 * np.pi), period_s=2 * np.pi / float(w),
            re_F=re, bound=bound, on_negative_real_axis=bool(re < 0), slope=slope,
            tsypkin_stable=bool(slope > 0), harmonics=N)


# --------------------------------------------------------------------- cycles
def _half_period_residual(rs, h):
    x0, _, _, _ = delayed_start(rs, np.pi / h)
    return float(rs.C @ x0) - rs.hysteresis


def _refine_half_period(rs, h_guess):
    """The time-domain half period near ``h_guess`` (same number of pending switches)."""
    tau = rs.delay
    m0, _ = _split(tau, h_guess)
    # bracket within the interval of h with the same m = floor(tau/h)
    lo_lim = tau / (m0 + 1) if tau > 0 else 0.0
    hi_lim = tau / m0 if (tau > 0 and m0 > 0) else np.inf
    f0 = _half_period_residual(rs, h_guess)
    if f0 == 0.0:
        return h_guess, True
    for rel in (1e-9, 1e-7, 1e-5, 1e-3):
        a = max(h_guess * (1 - rel), lo_lim * (1 + 1e-15))
        b = min(h_guess * (1 + rel), hi_lim * (1 - 1e-15))
        fa, fb = _half_period_residual(rs, a), _half_period_residual(rs, b)
        if fa * fb <= 0:
            return brentq(lambda hh: _half_period_residual(rs, hh), a, b, xtol=1e-300,
                          rtol=4 * np.finfo(float).eps, maxiter=200), True
    return h_guess, False


def _half_samples(rs, x0, w1, s, h, n=None):
    """Exact samples of the first half period (both sides of the input switch)."""
    if n is None:
        n = 128   # brackets only: the extremes are refined on the exact flow
    ta = np.linspace(0.0, s, max(2, int(np.ceil(n * s / h)) + 1)) if s > 0 else np.zeros(1)
    Xa = _uniform(rs, w1, x0, ta)
    xs = linear.augmented_flow(rs.A, w1 * rs.B, x0, s) if s > 0 else x0
    tb = np.linspace(0.0, h - s, max(2, int(np.ceil(n * (h - s) / h)) + 1))
    Xb = _uniform(rs, -w1, xs, tb)
    return (ta, Xa, w1), (s + tb, Xb, -w1)


def _uniform(rs, w, x0, ts):
    """Samples of the exact flow on a uniform grid ``ts`` (from 0) by powers of one step
    map; used for brackets only (the extremes are refined on the exact flow)."""
    X = np.empty((ts.size, rs.n_states))
    X[0] = x0
    if ts.size > 1:
        Phi, gam = linear.flow_map(rs.A, w * np.asarray(rs.B, float), ts[1] - ts[0])
        for k in range(1, ts.size):
            X[k] = Phi @ X[k - 1] + gam
    return X


def _extremes(rs, pieces, row, drow, dconst):
    """Max and min of ``row x`` over the pieces: samples, ends and zeros of the slope
    refined by Brent's method on the exact flow."""
    vals = []
    for ts, X, w in pieces:
        v = X @ row
        vals.extend([v.min(), v.max()])
        if ts.size < 2:
            continue
        dv = X @ drow + w * dconst
        k = np.flatnonzero(np.sign(dv[:-1]) * np.sign(dv[1:]) < 0)
        for i in k:
            xa = X[i]
            ta = ts[i]

            def dfun(u, xa=xa, w=w):
                return float(linear.augmented_flow(rs.A, w * rs.B, xa, u) @ drow + w * dconst)

            try:
                u = brentq(dfun, 0.0, ts[i + 1] - ta, xtol=1e-16, maxiter=100)
            except ValueError:
                continue
            vals.append(float(linear.augmented_flow(rs.A, w * rs.B, xa, u) @ row))
    return max(vals), min(vals)


def delayed_multipliers(rs: RelaySystem, x0, h, w1, s, m):
    r"""Nontrivial Floquet multipliers of the symmetric delayed cycle (moduli, ascending).

    Linearised return map at the relay switches.  The state after relay switch ``k``
    (at ``t_k``) is the plant-state perturbation ``xi_k`` at the nominal ``t_k`` and the
    perturbations ``dt_{k-1}, ..., dt_{k-m}`` of the earlier relay switches whose input
    switch is still pending (``dt_k = -C xi_k / y'(t_k)`` follows from the switching
    condition ``C x(t_k + dt_k) = eps``).  Over one half period the input switch of relay
    switch ``k - m`` falls at ``t_k + s``, and moving it by ``dt`` adds
    ``e^{A(h-s)} B (w_before - w_after) dt`` to ``xi_{k+1}``:

    .. math::

        \xi_{k+1} = e^{Ah}\xi_k + e^{A(h-s)} B\,\Delta w_k\, dt_{k-m},\qquad
        dt_{k+1} = -C\xi_{k+1} / y'(t_{k+1}).

    The product of the two half-period maps has the time-shift multiplier 1 (direction
    ``(-x'(t_k), 1, ..., 1)``), which is deflated; the remaining ``n + m - 1`` are
    returned.  Without delay (``m = 0``, ``s = 0``) this is the ``n - 1`` multipliers
    of the delay-free cycle.
    """
    n = rs.n_states
    A, B, C = rs.A, np.asarray(rs.B, float), np.asarray(rs.C, float)
    Eh = sla.expm(A * h)
    Ehs = sla.expm(A * (h - s)) @ B
    # nominal derivative at the relay switch: input w1 on [0, s)
    w_at0 = w1 if s > 0 else -w1
    xdot0 = A @ x0 + B * w_at0
    ydot0 = float(C @ xdot0)
    dim = n + m

    def half_map(sign):
        # state (xi_k, dt_{k-1}, ..., dt_{k-m}); sign = +1 on the first half period
        J = np.zeros((dim, dim))
        # T = (dt_k, dt_{k-1}, ..., dt_{k-m}) as rows of a (m+1, dim) matrix
        T = np.zeros((m + 1, dim))
        T[0, :n] = -C / (sign * ydot0)
        for i in range(1, m + 1):
            T[i, n + i - 1] = 1.0
        dw = sign * 2.0 * w1
        J[:n, :n] = Eh
        J[:n, :] += np.outer(Ehs * dw, T[m])
        if m > 0:
            J[n:, :] = T[:m]
        return J

    P = half_map(-1.0) @ half_map(1.0)
    v = np.concatenate([-xdot0, np.ones(m)])
    Q, _ = np.linalg.qr(np.column_stack([v, np.eye(dim)]))
    Q = Q[:, :dim]
    R = Q.T @ P @ Q
    if dim <= 1:
        return np.empty(0)
    mult = np.linalg.eigvals(R[1:, 1:])
    return np.sort(np.abs(mult))


@dataclass(eq=False)
class DelayedLimitCycle(_CrossingCycle):
    """A symmetric limit cycle of a relay loop with dead time.

    Attributes
    ----------
    system : RelaySystem
        The loop (``system.delay`` is the dead time).
    crossing : LocusCrossing
        The locus crossing it was started from.
    half_period_s : float
        Half period solved in the time domain from ``C x(0; h) = eps`` [s].
    x0 : ndarray
        State at the upward relay switch ``t = 0``.
    input_switch_s : float
        Time after the relay switch at which the plant input switches [s].
    w1 : float
        Plant input on ``[0, input_switch_s)`` (``d (-1)^m``); ``-w1`` until ``h``.
    pending_switches : int
        Input switches pending just after a relay switch (``floor(tau/h) + 1``).
    amplitude_output : float
        ``max |y|`` over the period (= half peak-to-peak: the cycle is symmetric).
    simple : bool
        ``y > -eps`` inside the first half period: one relay switch per half period.
    first_sign_change_s : float or None
        First time in ``(0, h)`` where ``y`` reaches ``-eps`` (refined on the exact
        flow) when not simple: the relay would switch there.
    switch_direction_ok : bool
        ``y'(0) > 0``: ``y`` rises through ``+eps`` at the switch.
    switch_margin : float
        ``y'(0)`` (units of y per s).
    sliding_at_switch : bool
        Always False for ``tau > 0`` (kept for the interface of delay-free cycles).
    multipliers : ndarray or None
        Nontrivial Floquet multipliers (moduli, ascending) for a valid cycle.
    orbitally_stable : bool or None
    notes : list of str
    """

    system: RelaySystem
    crossing: LocusCrossing
    half_period_s: float
    x0: np.ndarray
    input_switch_s: float
    w1: float
    pending_switches: int
    amplitude_output: float
    simple: bool
    first_sign_change_s: float | None
    switch_direction_ok: bool
    switch_margin: float
    multipliers: np.ndarray | None
    orbitally_stable: bool | None
    notes: list = field(default_factory=list)
    sliding_at_switch: bool = False

    @property
    def delay(self):
        """Dead time [s]."""
        return self.system.delay

    @property
    def input_before_switch(self) -> float:
        """The plant input just before the upward relay switch: ``w1`` (on ``[s - h, 0)``
        the input is ``-(-w1)``, and it switches only ``s`` after the relay)."""
        return float(self.w1)

    @property
    def period_s(self):
        """Period ``2 h`` [s] from the time-domain solve."""
        return 2.0 * self.half_period_s

    @property
    def omega(self):
        """Angular frequency [rad/s]."""
        return np.pi / self.half_period_s

    @property
    def frequency_hz(self):
        """Frequency [Hz]."""
        return 1.0 / self.period_s

    @property
    def harmonics(self):
        return "exact"

    @property
    def valid(self):
        """Simple and rising through the threshold: the cycle exists."""
        return bool(self.simple and self.switch_direction_ok)

    def waveforms(self, n_points=401, method=None):
        """Exact waveforms over one period (``t = 0`` at the upward relay switch).

        ``w`` is the plant input (the delayed relay output)."""
        count = int(n_points) if isinstance(n_points, (int, np.integer)) else None
        if count is None or count < 2:
            raise ValueError(f"n_points must be an integer >= 2 (samples per period), got "
                             f"{n_points!r}")
        if method not in (None, "exact"):
            raise ValueError(f"method must be 'exact' for a delayed cycle, got {method!r}")
        rs = self.system
        h, s, w1 = self.half_period_s, self.input_switch_s, self.w1
        t = np.linspace(0.0, 2 * h, count)
        first = t < h
        u = np.where(first, t, t - h)
        xs = linear.augmented_flow(rs.A, w1 * rs.B, self.x0, s)
        X = np.empty((t.size, rs.n_states))
        a = u < s
        if np.any(a):
            X[a] = linear.augmented_flow(rs.A, w1 * rs.B, self.x0, u[a])
        if np.any(~a):
            X[~a] = linear.augmented_flow(rs.A, -w1 * rs.B, xs, u[~a] - s)
        X[~first] *= -1.0
        w = np.where(u < s, w1, -w1) * np.where(first, 1.0, -1.0)
        return Waveforms(t, X, X @ rs.C, w, "exact", rs.state_names)

    def to_dict(self) -> dict:
        """JSON-ready summary."""
        return {
            "frequency_hz": self.frequency_hz, "omega_rad_s": self.omega,
            "period_s": self.period_s, "delay_s": self.delay, "re_F": self.re_F,
            "amplitude_output": self.amplitude_output,
            "tsypkin_stable": self.tsypkin_stable, "simple": self.simple,
            "first_sign_change_s": self.first_sign_change_s,
            "switch_direction_ok": self.switch_direction_ok,
            "sliding_at_switch": False, "switch_margin": self.switch_margin,
            "pending_switches": self.pending_switches,
            "input_switch_s": self.input_switch_s,
            "multipliers": None if self.multipliers is None else
            [float(v) for v in self.multipliers],
            "orbitally_stable": self.orbitally_stable, "valid": self.valid,
            "notes": list(self.notes),
        }

    def __str__(self):
        mult = self._multipliers_text()
        return (f"{self.frequency_hz:9.5g} Hz  period={self.period_s:.8g} s  "
                f"|y|max={self.amplitude_output:.6g}  (47) "
                f"{'stable' if self.tsypkin_stable else 'unstable'}  simple={self.simple}  "
                f"pending={self.pending_switches}  multipliers=[{mult}]")

    def _repr_html_(self):
        rows = "".join(f"<tr><td>{k}</td><td>{v}</td></tr>" for k, v in self.to_dict().items())
        return f"<table><caption>delayed limit cycle</caption>{rows}</table>"


def build_delayed_cycle(rs: RelaySystem, crossing: LocusCrossing) -> DelayedLimitCycle:
    """Exact cycle of the delayed loop at a locus crossing (see the module docstring)."""
    rs = as_relay_system(rs)
    eps = rs.hysteresis
    h, refined = _refine_half_period(rs, np.pi / crossing.omega)
    x0, w1, s, m = delayed_start(rs, np.pi / h)
    pieces = _half_samples(rs, x0, w1, s, h)
    ymax, ymin = _extremes(rs, pieces, rs.C, rs.CA, rs.CB)
    amp = max(abs(ymax), abs(ymin))
    # one switch per half period: y > -eps on (0, h) (the end point is the next switch)
    first = None
    scale = max(amp, 1e-300)
    for j, (ts, X, w) in enumerate(pieces):
        y = X @ rs.C
        inner = (ts > 0) if j == 0 else (ts < h * (1 - 1e-9))
        bad = np.flatnonzero(inner & (y + eps <= -1e-9 * scale))
        if bad.size:
            i = int(bad[0])
            first = float(ts[i])
            if i > 0 and y[i - 1] + eps > 0:
                # the first crossing of -eps, refined on the exact flow
                xa, t_a = X[i - 1], float(ts[i - 1])

                def cross(u, xa=xa, w=w):
                    return float(linear.augmented_flow(rs.A, w * rs.B, xa, u) @ rs.C) + eps

                first = t_a + brentq(cross, 0.0, float(ts[i]) - t_a, xtol=1e-15,
                                     maxiter=200)
            break
    if first is None and ymin < -eps - 1e-9 * scale:
        # the refined minimum dips below -eps between samples
        first = float("nan")
    w_at0 = w1 if s > 0 else -w1
    slope = float(rs.CA @ x0 + w_at0 * rs.CB)
    if s == 0:
        slope = float(rs.CA @ x0)   # mean of both sides at a coincident input switch
    direction_ok = slope > 0
    simple = first is None
    notes = [_NOTE_NO_SLIDING] if rs.delay > 0 else []
    if not refined:
        notes.append("the time-domain half period found no sign change within 1e-3 of the "
                     "locus crossing; the crossing's half period is used")
    if m > 0:
        notes.append(f"delay longer than the half period: {m + 1} input switches pending "
                     f"after each relay switch (tau/h = {rs.delay / h:.4g})")
    mult = stable = None
    if simple and direction_ok:
        mult = delayed_multipliers(rs, x0, h, w1, s, m)
        stable = bool(np.all(mult < 1.0))
    return DelayedLimitCycle(
        system=rs, crossing=crossing, half_period_s=float(h), x0=x0, input_switch_s=s,
        w1=w1, pending_switches=m + 1, amplitude_output=float(amp), simple=bool(simple),
        first_sign_change_s=first, switch_direction_ok=bool(direction_ok),
        switch_margin=slope, multipliers=mult, orbitally_stable=stable, notes=notes)


def delayed_limit_cycles(sys, band_hz=(1.0, 40.0), delay=None, relay_height=None,
                         hysteresis=None):
    """Every exact cycle at a crossing of the exact delayed locus in ``band_hz``."""
    rs = _system(sys, delay, relay_height, hysteresis)
    return [build_delayed_cycle(rs, c) for c in delayed_crossings(rs, band_hz)]


@dataclass(eq=False)
class DelayedPrediction:
    """Every limit cycle of a delayed relay loop in a band (``predict`` with delay).

    Attributes
    ----------
    system : RelaySystem
    band_hz : (float, float)
    limit_cycles : list of DelayedLimitCycle
    df_cycles : list of LocusCrossing
        Crossings of the describing-function locus ``G(i w) e^{-i w tau}`` (N = 1).
    attractors : list of Attractor
        Where the motion from each cycle goes
        (:func:`~castor_tsypkin.relay.delayed_census.delayed_census`).
    """

    system: RelaySystem
    band_hz: tuple
    limit_cycles: list
    df_cycles: list
    attractors: list = field(default_factory=list)

    def to_dict(self) -> dict:
        """JSON-ready summary."""
        return {"system": self.system.name, "delay_s": self.system.delay,
                "relay_height": self.system.relay_height,
                "hysteresis": self.system.hysteresis, "band_hz": list(self.band_hz),
                "harmonics": "exact",
                "limit_cycles": [c.to_dict() for c in self.limit_cycles],
                "describing_function": [
                    {"frequency_hz": c.frequency_hz, "period_s": c.period_s,
                     "re_F": c.re_F, "tsypkin_stable": c.tsypkin_stable}
                    for c in self.df_cycles],
                "attractors": [a.to_dict() for a in self.attractors],
                "notes": [_NOTE_NO_SLIDING]}

    def __str__(self):
        lines = [f"limit cycles of {self.system.name or 'relay loop'} "
                 f"(delay {self.system.delay:g} s) in {self.band_hz[0]:g}-"
                 f"{self.band_hz[1]:g} Hz, exact delayed locus:"]
        lines += [f"  {c}" + ("" if c.valid else "  (not a real cycle)")
                  for c in self.limit_cycles] or ["  none"]
        lines.append("describing function (N = 1): " + (", ".join(
            f"{c.frequency_hz:.5g} Hz" for c in self.df_cycles) or "none"))
        lines += [f"attractor: {a.summary()}" for a in self.attractors]
        lines.append(f"note: {_NOTE_NO_SLIDING}")
        return "\n".join(lines)

    def _repr_html_(self):
        return "<pre>" + str(self) + "</pre>"

    def plot(self, ax=None, **kwargs):
        """The exact delayed locus with the cycles marked."""
        from ..plotting.locus_plot import locus_plot

        lo, hi = 2 * np.pi * np.asarray(self.band_hz)
        grid, _ = _search_grid(self.system, lo, hi, "exact")
        grid = np.union1d(grid[:: max(1, grid.size // 20000)], np.geomspace(lo, hi, 2000))
        resp = delayed_locus(self.system, grid)
        return locus_plot(resp, self.limit_cycles, ax=ax, **kwargs)


def delayed_default_band(sys):
    """:func:`~castor_tsypkin.relay.crossings.default_band_hz`, with the upper end raised
    to at least ``2/tau`` Hz: a relay cycle with delay can be faster than every pole
    (its half period is at least comparable to ``tau``; the ultimate frequency of a
    FOPDT process is below ``1/(2 tau)`` Hz)."""
    from .crossings import default_band_hz

    rs = as_relay_system(sys)
    lo, hi = default_band_hz(rs)
    if rs.delay > 0:
        tau = rs.delay
        hi = max(hi, 2.0 / tau)
        # a delay long against the plant: the fundamental cycle (half period above tau,
        # frequency below 1/(2 tau) Hz) is inside the band, and the band stops at about
        # 20 pending switches (the cycles with m pending lie near (2m + 1)/(4 tau) Hz)
        lo = min(lo, 0.05 / tau)
        hi = min(hi, max(10.0 / tau, 10.0 * lo))
    return lo, hi


def predict_delayed(sys, band_hz=None, delay=None, relay_height=None, hysteresis=None,
                    census=True):
    """Exact cycles and the DF crossings of a delayed loop in ``band_hz`` (Hz; default
    :func:`delayed_default_band`), and with ``census`` where the motion from each cycle
    goes (:func:`~castor_tsypkin.relay.delayed_census.delayed_census`; without it,
    ``attractors`` lists the stable cycles only)."""
    from .delayed_census import delayed_census

    rs = _system(sys, delay, relay_height, hysteresis)
    check_supported(rs, "the delayed prediction")
    band = check_band(delayed_default_band(rs) if band_hz is None else band_hz)
    cycles = [build_delayed_cycle(rs, c) for c in delayed_crossings(rs, band)]
    df = delayed_crossings(rs, band, harmonics=1)
    atts = delayed_census(rs, cycles if census else [c for c in cycles
                                                      if c.valid and c.orbitally_stable])
    return DelayedPrediction(rs, band, cycles, df, atts)


# --------------------------------------------------------------------- closed forms
def fopdt_relay_cycle(K, T, L, d=1.0, eps=0.0):
    r"""Period and amplitude of the relay oscillation of ``K e^{-Ls}/(Ts + 1)``.

    Derivation (``K d > eps``, ``K > 0``).  Let the relay switch up at ``t = 0``,
    ``y(0) = eps`` rising: the input is still ``+d`` until ``t = L``, so ``y`` keeps
    rising towards ``K d`` and peaks at ``t = L``:

    .. math:: a = y(L) = K d - (K d - \varepsilon) e^{-L/T}.

    Then the input is ``-d`` and ``y = -K d + (a + K d) e^{-(t-L)/T}`` falls to ``-eps``
    at the next relay switch ``t = h``:
    ``h = L + T \ln\frac{a + K d}{K d - \varepsilon}
    = L + T \ln\frac{2 K d - (K d - \varepsilon) e^{-L/T}}{K d - \varepsilon}``.
    The period is ``2h`` and the amplitude (max ``|y|``, the half peak-to-peak) is
    ``a``.  For ``eps = 0``: ``2h = 2 T \ln(2 e^{L/T} - 1)`` and
    ``a = K d (1 - e^{-L/T})``, evaluated as ``2 L + 2 T log1p(-expm1(-L/T))`` and
    ``-K d expm1(-L/T)``: exact to rounding for every ``L/T`` (the direct form overflows
    above ``L/T = 709`` and loses digits at small ``L/T``: at ``L/T = 1e-12`` it gives
    ``4.00036e-12 T`` for ``4 T L/T - 2 T (L/T)^2 = 3.999999999998e-12 T``).

    Returns
    -------
    period_s, amplitude : float
    """
    Kd = K * d
    if not Kd > eps:
        raise ValueError(f"K d must exceed the hysteresis eps, got K d = {Kd} and eps = {eps}")
    if eps == 0:
        return 2.0 * L + 2.0 * T * np.log1p(-np.expm1(-L / T)), Kd * (-np.expm1(-L / T))
    a = Kd - (Kd - eps) * np.exp(-L / T)
    h = L + T * np.log1p((a + eps) / (Kd - eps))
    return 2.0 * h, a


# --------------------------------------------------------------------- simulation
@dataclass(eq=False)
class DelayedSimulationResult:
    """Result of :func:`simulate_delayed` (the interface of ``SimulationResult``).

    Attributes
    ----------
    t, x, y, w : ndarray
        Sample times [s] (a uniform grid plus every event), exact states, relay input
        and plant input ``w`` (the delayed relay output).
    events : list of (float, str)
        ``(time [s], kind)``: ``"relay"`` (relay switches), ``"input"`` (the plant input
        switches ``tau`` later), and the stop of a diverged/zeno run.
    status : str
        ``"ok"``, ``"diverged"`` or ``"zeno"``.
    status_time : float
        Time [s] the run stopped.
    switches : int
        Number of relay switches.
    duration_s : float
    initial_state : ndarray
    initial_label : str
    steady : SteadyState or None
        Steady oscillation of the last ``steady_fraction`` of the run; the section is the
        upward relay switch (state and pending input-switch ages compared).
    system : RelaySystem
    grid_step_s : float
        Step of the crossing detection [s].
    relay_switch_times, relay_switch_states : ndarray
        Times [s] and states of the upward relay switches (the Poincaré section).
    notes : list of str
    stopped_by : str or None
        With ``duration="steady"``: why the run stopped (``"periodic"``, ``"cap"``,
        ``"diverged"``, ``"zeno"``), as ``SimulationResult.stopped_by``; else ``None``.
    """

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    w: np.ndarray
    events: list
    status: str
    status_time: float
    switches: int
    duration_s: float
    initial_state: np.ndarray
    initial_label: str
    steady: object
    system: RelaySystem
    grid_step_s: float
    relay_switch_times: np.ndarray
    relay_switch_states: np.ndarray
    notes: list = field(default_factory=list)
    stopped_by: str | None = None

    def to_dict(self) -> dict:
        """Summary as a JSON-ready dict (no time series; ``simulate --json``)."""
        return json_ready({
            "case": None, "system": self.system.name, "delay_s": self.system.delay,
            "status": self.status, "status_time_s": self.status_time,
            "duration_s": self.duration_s, "initial": self.initial_label,
            "initial_state": [float(v) for v in self.initial_state],
            "switches": self.switches, "sliding_possible": False,
            "grid_step_s": self.grid_step_s,
            "steady": None if self.steady is None else self.steady.to_dict(),
            "steady_stop": self.stopped_by,
            "notes": list(self.notes),
            "events_count": len(self.events),
        })

    def plot(self, ax=None, **kwargs):
        """Plot ``y`` and the plant input ``w`` against time; see
        :func:`castor_tsypkin.plotting.simulation_plot.delayed_simulation_plot`."""
        from ..plotting.simulation_plot import delayed_simulation_plot

        return delayed_simulation_plot(self, ax=ax, **kwargs)

    def __str__(self):
        return _run_text(self, f"event-exact simulation of {self.system.name or 'relay loop'} "
                               f"with delay {self.system.delay:g} s", "relay switches")

    def _repr_html_(self):
        return "<pre>" + str(self) + "</pre>"


def _default_dt(rs, duration):
    rho = float(np.max(np.abs(rs.eigenvalues)))
    cands = [duration / 1000.0]
    if rho > 0:
        cands.append(0.05 / rho)
    if rs.delay > 0:
        cands.append(rs.delay / 20.0)
    return float(min(cands))


def _resolve_initial_delayed(initial, rs):
    n = rs.n_states
    if isinstance(initial, str):
        key = initial.strip().lower()
        if key == "small":
            x0 = np.zeros(n)
            x0[0] = 1e-5
            return x0, "small"
        raise ValueError(f"initial must be 'small' or {n} numbers (states of the loop), "
                         f"got {initial!r}")
    try:
        arr = np.array(initial, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f"initial must be {n} numbers (states of the loop), got "
                         f"{initial!r}") from None
    if arr.size != n or not np.all(np.isfinite(arr)):
        raise ValueError(f"initial must be {n} finite numbers (states of the loop), got "
                         f"{initial!r}")
    return arr, "user"


def simulate_delayed(sys, initial="small", duration=None, *, delay=None, relay_height=None,
                     hysteresis=None, dt=None, output_step=None, divergence_limit=None,
                     max_switches=200, zeno_window_s=None, steady_fraction=0.3,
                     periodic_rtol=1e-6, history=None):
    """Event-exact simulation of a relay loop with dead time.

    Between events the input is constant and the state follows the exact flow
    (matrix exponential of the augmented matrix from the last event).  The relay
    crossings are bracketed on a grid of step ``dt`` (exact step maps) and refined by
    Brent's method on the exact flow; each relay switch puts an input switch ``tau``
    later into a queue, which is delivered exactly at its time.

    Parameters
    ----------
    sys : RelaySystem or python-control LTI
    initial : "small" or array_like
        ``"small"``: ``1e-5`` in the first state.  Or the ``n`` states at ``t = 0``.
    duration : float, optional
        Simulated time [s]; default 20 s.
    delay : float, optional
        Dead time [s]; default the system's.
    dt : float, optional
        Grid step of the crossing detection [s]; default the smallest of
        ``duration/1000``, ``0.05/rho(A)`` and ``delay/20``.  Two crossings closer than
        about ``dt`` (a graze) can be missed.
    history : {+1, -1}, DelayedLimitCycle or None
        Relay state for ``t < 0`` (the input is ``-d history`` on ``[0, tau)``); default
        the sign of ``y(0)`` (``+1`` at ``y(0) = 0``).  A cycle gives its own past: the
        relay has just switched up at ``t = 0`` and the cycle's pending input switches
        are queued (start from ``cycle.x0``, or near it, to follow that cycle).
    divergence_limit : float, optional
        Bound on ``|y|``; default ``1e6 max(1, |x0|_inf)``: status ``"diverged"``.
    max_switches, zeno_window_s
        More than ``max_switches`` relay switches within ``zeno_window_s`` (default
        ``10 dt``) stop the run with status ``"zeno"``.
    steady_fraction, periodic_rtol
        As :func:`castor_tsypkin.relay.simulation.simulate`.

    Returns
    -------
    DelayedSimulationResult
    """
    rs = _system(sys, delay, relay_height, hysteresis)
    check_supported(rs, "the delayed simulator")
    if duration is None:
        duration = 20.0
    if isinstance(duration, (bool, np.bool_)) or isinstance(duration, str):
        raise ValueError(f"duration must be a number of seconds or 'steady', got "
                         f"{duration!r} [s]")
    duration = _finite_positive("duration", duration, "s")
    x0, label = _resolve_initial_delayed(initial, rs)
    tau = rs.delay
    d, eps = rs.relay_height, rs.hysteresis
    dt = _default_dt(rs, duration) if dt is None else _finite_positive("dt", dt, "s")
    from .domains import check_delayed_run

    check_delayed_run(rs, duration, dt)
    flow = linear.InputFlow(rs.A, rs.B, dt)
    C = np.asarray(rs.C, float)
    lim = (1e6 * max(1.0, float(np.max(np.abs(x0)))) if divergence_limit is None
           else _finite_positive("divergence_limit", divergence_limit, "units of y"))
    zeno_window = 10 * dt if zeno_window_s is None else _finite_positive(
        "zeno_window_s", zeno_window_s, "s")
    y0 = float(C @ x0)
    queue = deque()              # (time, new input)
    if isinstance(history, DelayedLimitCycle):
        # the cycle's own past: the relay has just switched up at t = 0 and the input
        # switches of the relay switches at 0, -h, ..., -m h are pending
        r = 1.0
        w = history.w1
        hc, sc = history.half_period_s, history.input_switch_s
        for j in range(history.pending_switches):
            queue.append((sc + j * hc, -history.w1 if j % 2 == 0 else history.w1))
        label = label + ", cycle history"
    else:
        if history is None:
            r = 1.0 if y0 >= 0 else -1.0
        elif history in (1, -1):
            r = float(history)
        else:
            raise ValueError(f"history must be +1, -1 (relay state before t = 0) or a "
                             f"DelayedLimitCycle, got {history!r}")
        w = -d * r
    t, x = 0.0, x0.copy()
    segs = []                    # (t0, x0, w, t1)
    events = []
    sw_t, sw_x, sw_age = [], [], []
    relay_times = deque()
    status = "ok"
    recent = deque()
    while t < duration:
        t_next = queue[0][0] if queue else np.inf
        horizon = min(t_next, duration)
        thr = eps if r < 0 else -eps      # r = -1 waits for y rising to +eps
        sgn = 1.0 if r < 0 else -1.0
        # step along the grid until the crossing or the horizon
        ta, xa = t, x
        hit = None
        diverged = False
        while True:
            tb = ta + dt
            if tb >= horizon:
                xb = flow.at(x, w, horizon - t)
                tb = horizon
            else:
                xb = flow.Phi @ xa + flow.Gam * w
            fa = sgn * (float(C @ xa) - thr)
            fb = sgn * (float(C @ xb) - thr)
            if fa < 0 <= fb or (fa == 0 and fb > 0 and ta > t):
                hit = (ta, xa, tb)
                break
            if abs(float(C @ xb)) > lim:
                diverged = True
                hit = None
                tb_div, xb_div = tb, xb
                break
            if tb >= horizon:
                break
            ta, xa = tb, xb
        if diverged:
            segs.append((t, x, w, tb_div))
            t, x = tb_div, xb_div
            status = "diverged"
            events.append((t, "diverged"))
            break
        if hit is not None:
            t_lo, x_lo, t_hi = hit

            def f(u, x_lo=x_lo, w=w, sgn=sgn, thr=thr):
                return sgn * (float(C @ flow.at(x_lo, w, u)) - thr)

            span = t_hi - t_lo
            if f(0.0) >= 0:
                u = 0.0
            elif f(span) < 0:
                # the grid sample was at the threshold to rounding, the exact flow from
                # x_lo not quite: the crossing is at the end of the step
                u = span
            else:
                u = brentq(f, 0.0, span, xtol=1e-15, rtol=4 * np.finfo(float).eps,
                           maxiter=200)
            t_sw = t_lo + u
            x_sw = flow.at(x, w, t_sw - t)   # from the segment start, in one step
            segs.append((t, x, w, t_sw))
            t, x = t_sw, x_sw
            r = -r
            events.append((t, "relay"))
            relay_times.append(t)
            queue.append((t + tau, -d * r))
            if r > 0:   # upward switch: the Poincare section
                while relay_times and relay_times[0] <= t - tau:
                    relay_times.popleft()
                sw_t.append(t)
                sw_x.append(x.copy())
                sw_age.append([t - s for s in relay_times][::-1])
            recent.append(t)
            while recent and recent[0] < t - zeno_window:
                recent.popleft()
            if len(recent) > max_switches:
                status = "zeno"
                events.append((t, "zeno"))
                break
            continue
        # reached the horizon: an input switch or the end
        x_h = flow.at(x, w, horizon - t)
        segs.append((t, x, w, horizon))
        t, x = horizon, x_h
        if queue and queue[0][0] <= t:
            _, w = queue.popleft()
            events.append((t, "input"))
    t_samp, X, W = _sample_delayed(flow, segs, duration if output_step is None else None,
                                   output_step)
    steady = None
    notes = [_NOTE_NO_SLIDING] if tau > 0 else []
    if status == "ok":
        steady = _steady_delayed(rs, flow, segs, np.array(sw_t), sw_x, sw_age, duration,
                                 steady_fraction, periodic_rtol)
    return DelayedSimulationResult(
        t=t_samp, x=X, y=X @ C, w=W, events=events, status=status, status_time=float(t),
        switches=sum(1 for e in events if e[1] == "relay"), duration_s=duration,
        initial_state=x0, initial_label=label, steady=steady, system=rs, grid_step_s=dt,
        relay_switch_times=np.array(sw_t), relay_switch_states=np.array(sw_x).reshape(-1, rs.n_states),
        notes=notes)


def _sample_delayed(flow, segs, duration, output_step):
    if output_step is None:
        output_step = duration / 2000.0
    output_step = _finite_positive("output_step", output_step, "s")
    ts, xs, ws = [], [], []
    for t0, x0, w, t1 in segs:
        if t1 <= t0:
            continue
        grid = np.arange(np.ceil(t0 / output_step), np.floor(t1 / output_step) + 1) * output_step
        grid = grid[(grid > t0) & (grid < t1)]
        loc = np.concatenate([[0.0], grid - t0])
        X = linear.augmented_flow(flow.A, w * flow.B, x0, loc) if loc.size > 1 else x0[None]
        ts.append(t0 + loc)
        xs.append(X.reshape(-1, flow.n))
        ws.append(np.full(loc.size, w))
    t0, x0, w, t1 = segs[-1]
    ts.append([t1])
    xs.append(flow.at(x0, w, t1 - t0)[None])
    ws.append([w])
    return np.concatenate(ts), np.vstack(xs), np.concatenate(ws)


def _steady_delayed(rs, flow, segs, sw_t, sw_x, sw_age, duration, steady_fraction,
                    periodic_rtol):
    """Steady state from the upward relay switches (state and pending ages)."""
    if sw_t.size < 3:
        return None
    t_from = duration * (1.0 - steady_fraction)
    L = sw_t.size - 1
    n = rs.n_states
    feats = [np.concatenate([x, np.asarray(ages, float)]) for x, ages in zip(sw_x, sw_age)]
    # the plant state is compared against its largest component at the last sections
    # (one scale for all: y itself is ~0 there), the pending-switch ages against the
    # period
    x_scale = max(float(np.max(np.abs(np.asarray(sw_x[-4:])))),
                  max(float(np.max(np.abs(sg[1]))) for sg in segs[-8:]), 1e-300)
    best = None
    for mrep in (1, 2):
        if L - mrep < 0:
            continue
        a, b = feats[L], feats[L - mrep]
        if a.size != b.size:
            continue
        t_scale = max(float(sw_t[L] - sw_t[L - mrep]), 1e-300)
        mis = max(float(np.max(np.abs(a[:n] - b[:n]))) / x_scale,
                  float(np.max(np.abs(a[n:] - b[n:]), initial=0.0)) / t_scale)
        if best is None or mis < best[1] * 1e-3:
            best = (mrep, mis)
        if mis <= periodic_rtol:
            break
    if best is None:
        return None
    mrep, mis = best
    period = float(sw_t[L] - sw_t[L - mrep])
    # whole periods inside the window
    k = mrep
    while L - k - mrep >= 0 and sw_t[L - k - mrep] >= t_from:
        k += mrep
    t_start, t_end = float(sw_t[L - k]), float(sw_t[L])
    n_per = k // mrep
    ymax, ymin, integral = -np.inf, np.inf, 0.0
    C = np.asarray(rs.C, float)
    for t0, x0, w, t1 in segs:
        a0, a1 = max(t0, t_start), min(t1, t_end)
        if a1 <= a0:
            continue
        xa = flow.at(x0, w, a0 - t0) if a0 > t0 else x0
        span = a1 - a0
        steps = max(2, int(np.ceil(span / flow.dt)) + 1)
        ts = np.linspace(0.0, span, steps)
        X = linear.augmented_flow(rs.A, w * rs.B, xa, ts)
        hi, lo = _extremes(rs, [(ts, X, w)], C, rs.CA, rs.CB)
        ymax, ymin = max(ymax, hi), min(ymin, lo)
        # exact integral of y over the piece: block exponential [[A, Bw, 0],[0,0,0],[C,0,0]]
        Mi = np.zeros((n + 2, n + 2))
        Mi[:n, :n] = rs.A
        Mi[:n, n] = w * rs.B
        Mi[n + 1, :n] = C
        E = sla.expm(Mi * span)
        integral += float(E[n + 1, :n] @ xa + E[n + 1, n])
    if not np.isfinite(ymax):
        return None
    span = t_end - t_start
    return SteadyState(
        periodic=bool(mis <= periodic_rtol), mismatch=mis, period_s=period,
        frequency_hz=1.0 / period, n_periods=int(n_per), t_start_s=t_start, t_end_s=t_end,
        amplitude_output=0.5 * (ymax - ymin), peak_output=max(abs(ymax), abs(ymin)),
        mean_output=integral / span, sliding_percent=0.0,
        switches_per_period=float(2 * mrep), section_event="relay up (y rising through +eps)",
        periodic_rtol=periodic_rtol)
