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
from .crossings import LocusCrossing, crossing_grid
from .cycles import RelayCycle, Waveforms
from .locus import (
    LocusResponse,
    check_omega,
    modal_data,
    parse_harmonics,
    singular_mask,
    truncated_sums,
)
from .settle import STEADY_CAP_S
from .simulation import run_text
from .steady import SteadyState
from .system import RelaySystem, as_relay_system, finite_positive

__all__ = [
    "check_delay", "delayed_locus", "exact_delayed_locus", "truncated_delayed_locus",
    "delayed_crossings", "delayed_start", "DelayedLimitCycle", "build_delayed_cycle",
    "delayed_limit_cycles", "delayed_multipliers", "simulate_delayed",
    "DelayedSimulationResult", "fopdt_relay_cycle", "delayed_default_band",
    "iter_delayed_crossings", "delayed_locus_values", "delayed_bound", "build_delayed_cycles",
]

#: relative tolerance of the refined crossings and half periods
OMEGA_RTOL = 1e-13
#: largest number of frequencies of the crossing-search grid
_GRID_MAX = 200_000
NOTE_NO_SLIDING = ("delay > 0: sliding cannot occur (a relay switch only schedules an "
                   "input switch tau later)")
_NOTE_NO_SLIDING = NOTE_NO_SLIDING


def check_delay(delay) -> float:
    """Validate a dead time [s]: a finite number ``>= 0``.

    Parameters
    ----------
    delay : float
        Dead time [s].

    Returns
    -------
    float
        ``float(delay)``.

    Raises
    ------
    ValueError
        Naming ``delay``, the value and the unit [s].

    Examples
    --------
    >>> check_delay(0.25)
    0.25
    >>> check_delay(-1)
    Traceback (most recent call last):
    ...
    ValueError: delay must be >= 0, got -1.0 [s]
    """
    return finite_positive("delay", delay, "s", allow_zero=True)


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
    """State at the upward relay switch of the symmetric cycle at ``omega``.

    Matrix exponentials of the augmented matrix (no modal form): the time-domain
    counterpart of the locus formula.

    Parameters
    ----------
    rs : RelaySystem
        The loop.
    omega : float
        Cycle frequency [rad/s]; the half period is ``h = pi / omega``.
    tau : float, optional
        Dead time [s]; default ``rs.delay``.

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
    w = check_omega(omega)
    tau = rs.delay
    d = 1.0
    singular = singular_mask(rs, w)
    F = np.full(w.shape, complex(np.inf, np.inf))
    good = ~singular
    if np.any(good):
        wg = w[good]
        h = np.pi / wg
        md = modal_data(rs)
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


def delayed_locus_values(rs: RelaySystem, omega, harmonics):
    """``(F, singular)`` of the loop with dead time at the checked frequencies ``omega``
    [rad/s]: :func:`exact_delayed_locus` for ``harmonics == "exact"``, else the sums over
    ``N`` odd harmonics.

    Parameters
    ----------
    rs : RelaySystem
    omega : ndarray
        Checked frequencies [rad/s].
    harmonics : "exact" or int

    Returns
    -------
    F : ndarray of complex
    singular : ndarray of bool
    """
    if harmonics == "exact":
        return exact_delayed_locus(rs, omega)
    return truncated_sums(rs, omega, harmonics, delay=rs.delay)


def truncated_delayed_locus(sys, omega, harmonics, delay=None):
    """Tsypkin locus with delay summed over the first ``N`` odd harmonics.

    Each term is ``G(ik omega) e^{-ik omega tau}`` (``G`` from python-control).
    ``N = 1`` is the describing-function locus ``G(i omega) e^{-i omega tau}``.

    Parameters
    ----------
    sys : RelaySystem or python-control LTI
        The loop, or its plant.
    omega : array_like
        Frequencies [rad/s], > 0.
    harmonics : int or "exact"
        Odd harmonics summed; ``"exact"`` gives :func:`exact_delayed_locus`.
    delay : float, optional
        Dead time [s]; default the system's own.

    Returns
    -------
    F : ndarray of complex
        The locus (``inf + inf j`` where singular).
    singular : ndarray of bool
        The frequencies where a term is singular (a pole of ``G`` on a harmonic).
    """
    rs = _system(sys, delay)
    N = parse_harmonics(harmonics)
    if N == "exact":
        return exact_delayed_locus(rs, omega)
    return truncated_sums(rs, check_omega(omega), N, delay=rs.delay)


def delayed_locus(sys, omega, harmonics="exact", delay=None, relay_height=None,
                  hysteresis=None) -> LocusResponse:
    """:class:`~castor_tsypkin.relay.locus.LocusResponse` of the loop with dead time
    (what :func:`~castor_tsypkin.relay.locus.tsypkin_locus` returns for ``delay > 0``).

    Parameters
    ----------
    sys : RelaySystem or python-control LTI
        The loop, or its plant.
    omega : array_like
        Frequencies [rad/s], > 0.
    harmonics : int or "exact", optional
        Odd harmonics summed (:func:`truncated_delayed_locus`), or ``"exact"`` for the
        closed form (:func:`exact_delayed_locus`).
    delay : float, optional
        Dead time [s]; default the system's own.
    relay_height : float, optional
        Relay height ``d`` [units of w] for a plant given alone.
    hysteresis : float, optional
        Hysteresis half-width ``eps`` [units of y] for a plant given alone.

    Returns
    -------
    LocusResponse
        The locus, its singular frequencies and the crossing level
        ``-pi eps / (4 d)``.

    Raises
    ------
    ValueError
        For a frequency that is not finite and positive, or a bad relay or delay.
    """
    rs = _system(sys, delay, relay_height, hysteresis)
    N = parse_harmonics(harmonics)
    F, sing = (exact_delayed_locus(rs, omega) if N == "exact"
               else truncated_delayed_locus(rs, omega, N))
    level = -np.pi * rs.hysteresis / (4.0 * rs.relay_height)
    return LocusResponse(check_omega(omega), F, sing, N, rs, level)


def delayed_bound(rs: RelaySystem, omega):
    """``lambda(omega)`` of (46) with delay: 0, except where ``tau`` is a whole number of
    half periods (the input then jumps at the relay switch): ``pi C B / (4 omega)``.

    Parameters
    ----------
    rs : RelaySystem
    omega : array_like
        [rad/s]

    Returns
    -------
    ndarray
    """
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

    Parameters
    ----------
    sys : RelaySystem or python-control LTI
        The loop, or its plant.
    band_hz : (float, float), optional
        ``(fmin, fmax)`` [Hz] searched.
    harmonics : int or "exact", optional
        Odd harmonics of the locus, or ``"exact"``.
    delay : float, optional
        Dead time [s]; default the system's own.
    relay_height : float, optional
        Relay height ``d`` [units of w] for a plant given alone.
    hysteresis : float, optional
        Hysteresis half-width ``eps`` [units of y] for a plant given alone.

    Returns
    -------
    list of LocusCrossing
        Sorted by frequency.  ``bound`` is :func:`delayed_bound` (0 for ``tau > 0``
        except at whole numbers of half periods).

    Raises
    ------
    ValueError
        For a band outside the domain of the loop
        (:func:`~castor_tsypkin.relay.domains.check_band_for`).
    """
    rs = _system(sys, delay, relay_height, hysteresis)
    return list(iter_delayed_crossings(rs, band_hz, harmonics))


def iter_delayed_crossings(rs: RelaySystem, band_hz, harmonics="exact"):
    """The crossings of :func:`delayed_crossings`, each refined only when asked for
    (ascending frequency): :func:`~castor_tsypkin.relay.autotune.relay_autotune` stops
    at the first stable cycle.

    Parameters
    ----------
    rs : RelaySystem
        The delayed loop.
    band_hz : (float, float)
        ``(fmin, fmax)`` [Hz].
    harmonics : int or "exact", optional
        Odd harmonics of the locus, or ``"exact"``.

    Yields
    ------
    LocusCrossing
        The next crossing by frequency with ``Re F`` below :func:`delayed_bound`.

    Raises
    ------
    ValueError
        For a band outside the domain of the loop (raised at the first ``next``).
    """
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

    Parameters
    ----------
    rs : RelaySystem
        The loop.
    x0 : array_like, shape (n,)
        State at the upward relay switch (:func:`delayed_start`).
    h : float
        Half period [s].
    w1 : float
        Input on ``[0, s)`` [units of w].
    s : float
        Time of the input switch after the relay switch [s].
    m : int
        ``floor(tau / h)``.

    Returns
    -------
    ndarray
        The ``n + m - 1`` moduli, ascending (empty when ``n + m <= 1``).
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
class DelayedLimitCycle(RelayCycle):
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
    sliding_orbit: object | None = None
    unstable_sliding_orbit: object | None = None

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

    def __str__(self):
        mult = self.multipliers_text()
        return (f"{self.frequency_hz:9.5g} Hz  period={self.period_s:.8g} s  "
                f"|y|max={self.amplitude_output:.6g}  (47) "
                f"{'stable' if self.tsypkin_stable else 'unstable'}  simple={self.simple}  "
                f"pending={self.pending_switches}  multipliers=[{mult}]")

    def _repr_html_(self):
        rows = "".join(f"<tr><td>{k}</td><td>{v}</td></tr>" for k, v in self.to_dict().items())
        return f"<table><caption>delayed limit cycle</caption>{rows}</table>"


def build_delayed_cycle(rs: RelaySystem, crossing: LocusCrossing) -> DelayedLimitCycle:
    """Exact cycle of the delayed loop at a locus crossing (see the module docstring).

    The half period is refined on the time-domain switching condition, the state at the
    switch is :func:`delayed_start`, and the samples of the half period check that the
    relay input crosses ``-eps`` only at its end (a simple cycle) and that the switch is
    upward; the multipliers (:func:`delayed_multipliers`) are computed for a simple cycle
    with a correct switch direction only.

    Parameters
    ----------
    rs : RelaySystem
        The delayed loop.
    crossing : LocusCrossing
        A crossing of its locus (:func:`delayed_crossings`).

    Returns
    -------
    DelayedLimitCycle
        The cycle; ``multipliers`` and ``orbitally_stable`` are ``None`` where it is not
        simple or its switch direction is wrong; its notes say when the delay exceeds the
        half period or the refinement kept the crossing's half period.
    """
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


def build_delayed_cycles(rs: RelaySystem, crossings, batched=True) -> list:
    """:func:`build_delayed_cycle` at every crossing.

    Parameters
    ----------
    rs : RelaySystem
    crossings : sequence of LocusCrossing
    batched : bool
        Accepted for the interface of :func:`~castor_tsypkin.relay.cycles.symmetric_cycles`
        (the delayed cycles are built one at a time).

    Returns
    -------
    list of DelayedLimitCycle
    """
    return [build_delayed_cycle(rs, c) for c in crossings]


def delayed_limit_cycles(sys, band_hz=(1.0, 40.0), delay=None, relay_height=None,
                         hysteresis=None):
    """Every exact cycle at a crossing of the exact delayed locus in ``band_hz``.

    Parameters
    ----------
    sys : RelaySystem or python-control LTI
        The loop, or its plant.
    band_hz : (float, float), optional
        ``(fmin, fmax)`` [Hz].
    delay : float, optional
        Dead time [s]; default the system's own.
    relay_height : float, optional
        Relay height ``d`` [units of w] for a plant given alone.
    hysteresis : float, optional
        Hysteresis half-width ``eps`` [units of y] for a plant given alone.

    Returns
    -------
    list of DelayedLimitCycle
        One per crossing (:func:`build_delayed_cycle`), by frequency.
    """
    rs = _system(sys, delay, relay_height, hysteresis)
    return [build_delayed_cycle(rs, c) for c in delayed_crossings(rs, band_hz)]


def delayed_default_band(sys):
    """:func:`~castor_tsypkin.relay.crossings.plant_band_hz`, with the upper end raised
    to at least ``2/tau`` Hz: a relay cycle with delay can be faster than every pole
    (its half period is at least comparable to ``tau``; the ultimate frequency of a
    FOPDT process is below ``1/(2 tau)`` Hz).

    Parameters
    ----------
    sys : RelaySystem or python-control LTI

    Returns
    -------
    (float, float)
        ``(lo, hi)`` [Hz].
    """
    from .crossings import plant_band_hz

    rs = as_relay_system(sys)
    lo, hi = plant_band_hz(rs)
    if rs.delay > 0:
        tau = rs.delay
        hi = max(hi, 2.0 / tau)
        # a delay long against the plant: the fundamental cycle (half period above tau,
        # frequency below 1/(2 tau) Hz) is inside the band, and the band stops at about
        # 20 pending switches (the cycles with m pending lie near (2m + 1)/(4 tau) Hz)
        lo = min(lo, 0.05 / tau)
        hi = min(hi, max(10.0 / tau, 10.0 * lo))
    return lo, hi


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

    Parameters
    ----------
    K : float
        Static gain [units of y per unit of w].
    T : float
        Time constant [s].
    L : float
        Dead time [s].
    d : float, optional
        Relay height [units of w].
    eps : float, optional
        Hysteresis half-width [units of y].

    Returns
    -------
    period_s : float
        Period ``2h`` [s].
    amplitude : float
        Amplitude ``a`` of ``y`` [units of y].

    Raises
    ------
    ValueError
        If ``K d <= eps`` (no oscillation).

    Examples
    --------
    >>> P, a = fopdt_relay_cycle(K=1.0, T=1.0, L=1.0)
    >>> bool(np.isclose(P, 2 * np.log(2 * np.e - 1))), bool(np.isclose(a, 1 - np.exp(-1)))
    (True, True)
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
        Times [s] and states of the relay switches of the Poincaré section (the upward
        switch of the classical relay; :meth:`_DelayedRun.section`).
    notes : list of str
    stopped_by : str or None
        For ``duration="steady"``: ``"periodic"``, ``"cap"``, ``"diverged"`` or
        ``"zeno"``.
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
            "stopped_by": self.stopped_by,
        })

    def plot(self, ax=None, **kwargs):
        """Plot ``y`` and the plant input ``w`` against time; see
        :func:`castor_tsypkin.plotting.simulation_plot.delayed_simulation_plot`."""
        from ..plotting.simulation_plot import delayed_simulation_plot

        return delayed_simulation_plot(self, ax=ax, **kwargs)

    def __str__(self):
        tau = self.system.delay
        return run_text(self, f"event-exact simulation of {self.system.name or 'relay loop'}"
                               + (f" with delay {tau:g} s" if tau > 0 else ""),
                         "relay switches")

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
        parts = initial.replace(",", " ").split()   # "0.05,0,0" from the command line
        try:
            initial = [float(p) for p in parts]
        except ValueError:
            raise ValueError(f"initial must be 'small' or {n} numbers (states of the "
                             f"loop), got {initial!r}") from None
    try:
        arr = np.array(initial, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f"initial must be {n} numbers (states of the loop), got "
                         f"{initial!r}") from None
    if arr.size != n or not np.all(np.isfinite(arr)):
        raise ValueError(f"initial must be {n} finite numbers (states of the loop), got "
                         f"{initial!r}")
    return arr, "user"


def relay_exits(relay, level):
    """How the relay leaves ``level``: ``[(threshold, direction, new level), ...]`` --
    the relay input ``e`` crossing ``threshold`` rising (``direction = +1``) or falling
    (``-1``) switches the output to ``new level``
    (:class:`~castor_tsypkin.relay.shapes.Relay`).

    Parameters
    ----------
    relay : Relay
    level : float
        One of ``relay.levels``.

    Returns
    -------
    list of (float, int, float)
    """
    on, off = relay.thresholds
    if relay.three_position:
        if level > 0:
            return [(off, -1, 0.0)]
        if level < 0:
            return [(-off, +1, 0.0)]
        return [(on, +1, relay.high), (-on, -1, relay.low)]
    eps = relay.hysteresis
    return [(-eps, -1, relay.low)] if level > 0 else [(eps, +1, relay.high)]


def _initial_level(relay, e0):
    """The relay output before ``t = 0`` from the relay input ``e0`` (two-position: high
    for ``e0 > 0``, low otherwise, i.e. the sign of ``y(0)`` for the classical loop;
    three-position: the level whose band holds ``e0``, 0 inside ``(-on, on)``)."""
    if relay.three_position:
        on = relay.thresholds[0]
        return relay.high if e0 > on else (relay.low if e0 < -on else 0.0)
    return relay.high if e0 > 0 else relay.low


class _DelayedRun:
    """The event-exact run of a relay loop with dead time, advanced in pieces (the
    ``"steady"`` duration extends one run)."""

    def __init__(self, rs, x0, dt, level, w, queue, lim, max_switches, zeno_window):
        self.rs, self.dt, self.lim = rs, dt, lim
        self.flow = linear.InputFlow(rs.A, rs.B, dt)
        self.C = np.asarray(rs.C, float)
        self.t, self.x = 0.0, np.asarray(x0, float).copy()
        self.level, self.w = float(level), float(w)
        self.queue = deque(queue)
        self.segs, self.events = [], []
        # every relay switch: (time, state, ages of the pending input switches, level)
        self.switch_log = []
        self.relay_times = deque()
        self.status = "ok"
        self.recent = deque()
        self.max_switches, self.zeno_window = max_switches, zeno_window

    def advance(self, t_end):
        """Run to ``t_end`` [s] (or until the run diverges or turns Zeno)."""
        rs, flow, C, dt = self.rs, self.flow, self.C, self.dt
        R, tau = rs.input, rs.delay
        while self.t < t_end and self.status == "ok":
            t, x, w = self.t, self.x, self.w
            t_next = self.queue[0][0] if self.queue else np.inf
            horizon = min(t_next, t_end)
            exits = relay_exits(rs.relay, self.level)
            # step along the grid until the first crossing or the horizon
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
                ya, yb = float(C @ xa), float(C @ xb)
                crossed = []
                for k, (thr, dirn, _) in enumerate(exits):
                    fa = dirn * ((R - ya) - thr)
                    fb = dirn * ((R - yb) - thr)
                    if fa < 0 <= fb or (fa == 0 and fb > 0 and ta > t):
                        crossed.append(k)
                if crossed:
                    hit = (ta, xa, tb, crossed)
                    break
                if abs(yb) > self.lim:
                    diverged = True
                    tb_div, xb_div = tb, xb
                    break
                if tb >= horizon:
                    break
                ta, xa = tb, xb
            if diverged:
                self.segs.append((t, x, w, tb_div))
                self.t, self.x = tb_div, xb_div
                self.status = "diverged"
                self.events.append((self.t, "diverged"))
                break
            if hit is not None:
                t_lo, x_lo, t_hi, crossed = hit
                span = t_hi - t_lo
                best = None
                for k in crossed:
                    thr, dirn, new = exits[k]

                    def f(u, x_lo=x_lo, w=w, dirn=dirn, thr=thr):
                        return dirn * ((R - float(C @ flow.at(x_lo, w, u))) - thr)

                    if f(0.0) >= 0:
                        u = 0.0
                    elif f(span) < 0:
                        # the grid sample was at the threshold to rounding, the exact
                        # flow from x_lo not quite: the crossing is at the end of the step
                        u = span
                    else:
                        u = brentq(f, 0.0, span, xtol=1e-15, rtol=4 * np.finfo(float).eps,
                                   maxiter=200)
                    if best is None or u < best[0]:
                        best = (u, new)
                u, new = best
                t_sw = t_lo + u
                x_sw = flow.at(x, w, t_sw - t)   # from the segment start, in one step
                self.segs.append((t, x, w, t_sw))
                self.t, self.x = t_sw, x_sw
                self.level = float(new)
                self.events.append((t_sw, "relay"))
                self.relay_times.append(t_sw)
                self.queue.append((t_sw + tau, self.level))
                while self.relay_times and self.relay_times[0] <= t_sw - tau:
                    self.relay_times.popleft()
                self.switch_log.append((t_sw, x_sw.copy(),
                                        [t_sw - q for q in self.relay_times][::-1],
                                        self.level))
                self.recent.append(t_sw)
                while self.recent and self.recent[0] < t_sw - self.zeno_window:
                    self.recent.popleft()
                if len(self.recent) > self.max_switches:
                    self.status = "zeno"
                    self.events.append((t_sw, "zeno"))
                    break
                continue
            # reached the horizon: an input switch or the end
            x_h = flow.at(x, w, horizon - t)
            self.segs.append((t, x, w, horizon))
            self.t, self.x = horizon, x_h
            if self.queue and self.queue[0][0] <= self.t:
                _, self.w = self.queue.popleft()
                self.events.append((self.t, "input"))

    def section(self):
        """The Poincaré section of the steady analysis: the switches into ``low`` (the
        classical loop's upward relay switch, ``y`` rising through ``+eps``), or into
        ``high`` where the run has fewer than three into ``low`` (a one-sided pulse
        train).  Returns ``(times, states, ages, label)``."""
        relay = self.rs.relay
        for target in (relay.low, relay.high):
            log = [s for s in self.switch_log if s[3] == target]
            if len(log) >= 3 or target == relay.high:
                break
        if self.rs.is_classic:
            label = "relay up (y rising through +eps)"
        else:
            thr, dirn = next((th, d) for lv in relay.levels
                             for th, d, new in relay_exits(relay, lv) if new == target)
            label = (f"relay switch to {target:g} (e {'rising' if dirn > 0 else 'falling'} "
                     f"through {thr:g})")
        return (np.array([s[0] for s in log]), [s[1] for s in log], [s[2] for s in log],
                label)


def simulate_delayed(sys, initial="small", duration=None, *, delay=None, relay_height=None,
                     hysteresis=None, dt=None, output_step=None, divergence_limit=None,
                     max_switches=200, zeno_window_s=None, steady_fraction=0.3,
                     periodic_rtol=1e-6, history=None, level=None):
    """Event-exact simulation of a relay loop with dead time, for every relay shape.

    Between events the plant input is constant and the state follows the exact flow
    (the exponential of the augmented matrix from the last event, :mod:`.linear`).  The
    relay switches where its input ``e = R - y`` crosses a threshold of its current level
    (:func:`relay_exits`: two levels with hysteresis, or three with a dead zone); the
    crossings are bracketed on a grid of step ``dt`` (exact step maps) and refined by
    Brent's method on the exact flow; each relay switch puts an input switch ``tau``
    later into a queue, which is delivered exactly at its time.

    Parameters
    ----------
    sys : RelaySystem or python-control LTI
    initial : "small" or array_like
        ``"small"``: ``1e-5`` in the first state.  Or the ``n`` states at ``t = 0``.
    duration : float or "steady", optional
        Simulated time [s]; default 20 s.  ``"steady"``: 20 s, then doubling up to
        320 s until the periodicity test passes (the result's ``stopped_by`` and a
        note say which happened).
    delay : float, optional
        Dead time [s]; default the system's.
    dt : float, optional
        Grid step of the crossing detection [s]; default the smallest of
        ``duration/1000``, ``0.05/rho(A)`` and ``delay/20``.  Two crossings closer than
        about ``dt`` (a graze) can be missed.
    history : {+1, -1}, DelayedLimitCycle, PulseCycle or None
        The relay before ``t = 0``: ``+1`` / ``-1`` the classical relay state (output
        ``-d`` / ``+d``); a cycle gives its own past (the relay has just made the cycle's
        switch at ``t = 0`` and its pending input switches are queued: start from
        ``cycle.x0``, or near it, to follow that cycle).  Default: :func:`_initial_level`
        of ``e(0)``.
    level : float, optional
        The relay output before ``t = 0`` (one of ``relay.levels``), instead of
        ``history``; the plant input on ``[0, tau)`` is the same.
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
    until_steady = isinstance(duration, str) and duration.strip().lower() == "steady"
    if isinstance(duration, (bool, np.bool_)) or (isinstance(duration, str)
                                                  and not until_steady):
        raise ValueError(f"duration must be a number of seconds or 'steady', got "
                         f"{duration!r} [s]")
    if duration is None or until_steady:
        duration = 20.0
    duration = finite_positive("duration", duration, "s")
    x0, label = _resolve_initial_delayed(initial, rs)
    tau = rs.delay
    relay = rs.relay
    dt = _default_dt(rs, duration) if dt is None else finite_positive("dt", dt, "s")
    from .domains import check_delayed_run

    check_delayed_run(rs, STEADY_CAP_S if until_steady else duration, dt)
    C = np.asarray(rs.C, float)
    lim = (1e6 * max(1.0, float(np.max(np.abs(x0)))) if divergence_limit is None
           else finite_positive("divergence_limit", divergence_limit, "units of y"))
    zeno_window = 10 * dt if zeno_window_s is None else finite_positive(
        "zeno_window_s", zeno_window_s, "s")
    y0 = float(C @ x0)
    queue = []                   # (time, new input)
    from .pulses import PulseCycle

    if isinstance(history, DelayedLimitCycle):
        # the cycle's own past: the relay has just switched up at t = 0 and the input
        # switches of the relay switches at 0, -h, ..., -m h are pending
        lev = -rs.relay_height
        w = history.w1
        hc, sc = history.half_period_s, history.input_switch_s
        for j in range(history.pending_switches):
            queue.append((sc + j * hc, -history.w1 if j % 2 == 0 else history.w1))
        label = label + ", cycle history"
    elif isinstance(history, PulseCycle):
        # the pulse train's past: the relay has just switched into its first piece, and
        # the input switches of the relay switches in (-tau, 0] are pending
        resp = history.cycle_response()
        lev = history.pattern.levels[0]
        w = resp.level_w(-tau, side=+1)
        P = resp.period
        for q in range(int(np.floor(-tau / P)) - 1, 1):
            for j, tj in enumerate(resp.t_switch):
                r = tj + q * P
                if -tau < r <= 0.0:
                    queue.append((r + tau, history.pattern.levels[j]))
        queue.sort()
        label = label + ", cycle history"
    else:
        if history is not None and level is not None:
            raise ValueError("give history or level, not both")
        if level is not None:
            lev = float(level)
            if lev not in relay.levels:
                raise ValueError(f"level must be one of the relay's levels "
                                 f"{relay.levels}, got {level!r} [units of w]")
        elif history is None:
            lev = (-rs.relay_height * (1.0 if y0 >= 0 else -1.0) if rs.is_classic
                   else _initial_level(relay, rs.input - y0))
        elif history in (1, -1) and relay.is_symmetric and not relay.three_position:
            lev = -rs.relay_height * float(history)
        else:
            raise ValueError(f"history must be +1, -1 (relay state before t = 0 of a "
                             f"symmetric two-position relay) or a cycle, got {history!r}")
        w = lev
    run = _DelayedRun(rs, x0, dt, lev, w, queue, lim, max_switches, zeno_window)
    stopped_by = None
    notes = [_NOTE_NO_SLIDING] if tau > 0 else []
    target = duration
    while True:
        run.advance(target)
        steady = None
        if run.status == "ok":
            sw_t, sw_x, sw_age, sec = run.section()
            steady = _steady_delayed(rs, run.flow, run.segs, sw_t, sw_x, sw_age, target,
                                     steady_fraction, periodic_rtol, sec,
                                     [q[0] for q in run.switch_log])
        if not until_steady:
            break
        if run.status != "ok":
            stopped_by = run.status
            break
        if steady is not None and steady.periodic:
            stopped_by = "periodic"
            break
        if steady is None and _at_rest(run, target * (1 - steady_fraction)):
            stopped_by = "rest"
            break
        if target >= STEADY_CAP_S:
            stopped_by = "cap"
            break
        target = min(2 * target, STEADY_CAP_S)
    duration = target
    if tau == 0:
        notes.append("delay-free event simulation without sliding (the Filippov flow does "
                     "not take this relay shape yet): a motion that slides stops as 'zeno'")
    if until_steady:
        notes.append({"periodic": f"duration 'steady': ran {duration:g} s, until the "
                                  f"periodicity test passed",
                      "rest": f"duration 'steady': ran {duration:g} s, until the relay "
                              f"stopped switching and the state decayed (rest)",
                      "cap": f"duration 'steady': the periodicity test did not pass within "
                             f"the cap of {duration:g} s (the motion has not settled, or "
                             f"is not periodic)"}.get(stopped_by, f"duration 'steady': the "
                                                                 f"run ended: {stopped_by}"))
    if run.status == "ok" and not relay_switches_after(run, duration * (1 - steady_fraction)):
        notes.append(f"rest: no relay switch in the last {steady_fraction * duration:g} s "
                     f"(the relay holds {run.level:g})")
    t_samp, X, W = _sample_delayed(run.flow, run.segs,
                                   duration if output_step is None else None, output_step)
    sw_t, sw_x, _, _ = run.section()
    return DelayedSimulationResult(
        t=t_samp, x=X, y=X @ C, w=W, events=run.events, status=run.status,
        status_time=float(run.t),
        switches=sum(1 for e in run.events if e[1] == "relay"), duration_s=duration,
        initial_state=x0, initial_label=label, steady=steady, system=rs, grid_step_s=dt,
        relay_switch_times=sw_t, relay_switch_states=np.array(sw_x).reshape(-1, rs.n_states),
        notes=notes, stopped_by=stopped_by)


def _at_rest(run, t_from):
    """No relay switch after ``t_from`` [s] and the state no larger at the end than at
    ``t_from``: the relay holds one level and the motion settles (rest)."""
    if relay_switches_after(run, t_from):
        return False
    seg = next((sg for sg in run.segs if sg[0] <= t_from < sg[3]), None)
    if seg is None:
        return False
    x_from = run.flow.at(seg[1], seg[2], t_from - seg[0])
    return float(np.max(np.abs(run.x))) <= float(np.max(np.abs(x_from)))


def relay_switches_after(run, t):
    """Number of relay switches of ``run`` after ``t`` [s]."""
    return sum(1 for s in run.switch_log if s[0] > t)


def _sample_delayed(flow, segs, duration, output_step):
    if output_step is None:
        output_step = duration / 2000.0
    output_step = finite_positive("output_step", output_step, "s")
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
                    periodic_rtol, section_event="relay up (y rising through +eps)",
                    relay_times=()):
    """Steady state from the switches of the section (state and pending ages)."""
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
        # exact integral of y over the piece: the flow of the state with its integral
        # appended (q' = C x)
        Mi = np.zeros((n + 1, n + 1))
        Mi[:n, :n] = rs.A
        Mi[n, :n] = C
        Ei, gi = linear.flow_map(Mi, np.append(w * np.asarray(rs.B, float), 0.0), span)
        integral += float(Ei[n, :n] @ xa + gi[n])
    if not np.isfinite(ymax):
        return None
    span = t_end - t_start
    return SteadyState(
        periodic=bool(mis <= periodic_rtol), mismatch=mis, period_s=period,
        frequency_hz=1.0 / period, n_periods=int(n_per), t_start_s=t_start, t_end_s=t_end,
        amplitude_output=0.5 * (ymax - ymin), peak_output=max(abs(ymax), abs(ymin)),
        mean_output=integral / span, sliding_percent=0.0,
        switches_per_period=float(2 * mrep) if rs.is_classic else float(
            per_period_switches(relay_times, t_start, t_end, n_per)),
        section_event=section_event, periodic_rtol=periodic_rtol)


def per_period_switches(relay_times, t_start, t_end, n_periods):
    """Relay switches per period: those at times in ``[t_start, t_end)`` [s] over
    ``n_periods`` periods."""
    count = sum(1 for t in relay_times if t_start <= t < t_end)
    return count / max(n_periods, 1)
