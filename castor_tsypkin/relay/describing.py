r"""The classical baseline beside the exact cycles: harmonic balance with the relay's
describing function.

A sinusoid ``y = a sin(omega t)`` at the relay input gives, to the first harmonic, the
output ``N(a) a sin(...)`` with the describing function ``N(a)`` of the relay
(:meth:`~castor_tsypkin.relay.shapes.Relay.describing_function`).  The loop
``y = G(p) e^{-p tau} w`` then balances where

.. math::

    G(i\omega) e^{-i\omega\tau}\, N(a) = -1 .

* Two-position relay (levels ``+-d``, hysteresis ``eps``): ``-1/N(a) = -(pi/(4d))
  (sqrt(a^2 - eps^2) + i eps)``, so ``omega`` solves ``Im G e^{-i omega tau} = -pi eps /
  (4 d)`` (the one-harmonic Tsypkin locus, ``N = 1``) and
  ``a = sqrt((4 d Re G / pi)^2 + eps^2)``: :func:`crossing_df_cycles`.
* Three-position relay (dead zone ``Delta``): without hysteresis ``N(a) = (4d/(pi a))
  sqrt(1 - (Delta/a)^2)`` is real, so ``omega`` is a crossing of the negative real axis
  and ``|G| N(a) = 1``, i.e. ``a^4 - k^2 a^2 + k^2 Delta^2 = 0`` with ``k = 4 d |G| /
  pi``: two amplitudes ``a^2 = (k^2 -+ sqrt(k^4 - 4 k^2 Delta^2))/2`` where
  ``k >= 2 Delta``, none below (the dead zone kills the first-harmonic balance).  With
  hysteresis the phase of ``N(a)``, ``-atan((on - off)/(sqrt(a^2 - off^2) +
  sqrt(a^2 - on^2)))``, increases monotonically with ``a``; at each frequency it fixes
  ``a``, and the magnitude condition is solved in ``omega``:
  :func:`harmonic_balance_cycles`.

Stability by Loeb's criterion on ``Phi(omega, a) = G(i omega) e^{-i omega tau} +
1/N(a) = U + i V``: the balance is stable when
``U_a V_omega - U_omega V_a > 0`` (for the two-position relay this is (47),
``d Im G / d omega > 0``).  Asymmetric levels or a constant input shift the mean of the
relay input, which a describing function of the amplitude alone cannot carry: there is
no baseline for those shapes.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from .._protocol import json_ready
from .kinds import ANALYSES, loop_kind
from .system import RelaySystem

__all__ = ["DescribingFunctionCycle", "crossing_df_cycles", "harmonic_balance_cycles",
           "loop_frequency_response", "describing_function_note", "state_space_df_cycles"]


@dataclass(frozen=True)
class DescribingFunctionCycle:
    """One harmonic balance ``G(i omega) e^{-i omega tau} N(a) = -1``.

    Attributes
    ----------
    omega : float
        Angular frequency [rad/s].
    frequency_hz, period_s : float
        The same in Hz and as a period [s].
    amplitude : float
        Amplitude ``a`` of the sinusoid at the relay input [units of y].
    re_F : float
        ``Re G(i omega) e^{-i omega tau}`` there (the one-harmonic locus).
    stable : bool
        Loeb's criterion (module docstring).
    """

    omega: float
    amplitude: float
    re_F: float
    stable: bool

    @property
    def frequency_hz(self) -> float:
        """Frequency [Hz]."""
        return self.omega / (2 * np.pi)

    @property
    def period_s(self) -> float:
        """Period [s]."""
        return 2 * np.pi / self.omega

    @property
    def tsypkin_stable(self) -> bool:
        """The same as :attr:`stable` (the name of (47) on the locus crossings)."""
        return self.stable

    def to_dict(self) -> dict:
        """JSON-ready record: ``frequency_hz``, ``period_s``, ``re_F``,
        ``tsypkin_stable`` (Loeb, = (47) for the two-position relay) and
        ``amplitude_output`` (the DF amplitude ``a``)."""
        return json_ready({"frequency_hz": self.frequency_hz, "period_s": self.period_s,
                           "re_F": self.re_F, "tsypkin_stable": self.stable,
                           "amplitude_output": self.amplitude})

    def __str__(self):
        return (f"DF balance at {self.frequency_hz:.6g} Hz, amplitude {self.amplitude:.6g}, "
                f"{'stable' if self.stable else 'unstable'} (Loeb)")


def loop_frequency_response(rs: RelaySystem, omega):
    """``G(i omega) e^{-i omega tau}`` from the state-space form (complex array).

    Parameters
    ----------
    rs : RelaySystem
    omega : array_like
        Frequencies [rad/s].

    Returns
    -------
    ndarray of complex
    """
    w = np.atleast_1d(np.asarray(omega, float))
    n = rs.n_states
    M = 1j * w[:, None, None] * np.eye(n)[None] - rs.A[None]
    rhs = np.broadcast_to(rs.B.astype(complex)[:, None], (w.size, n, 1))
    with np.errstate(all="ignore"):
        out = np.linalg.solve(M, rhs)[..., 0] @ rs.C
    return out * np.exp(-1j * w * rs.delay)


def crossing_df_cycles(rs: RelaySystem, band_hz):
    """The describing-function balances of a symmetric two-position relay: the crossings
    of the one-harmonic locus (``N = 1``) with ``Im F = -pi eps/(4d)``, each with its
    amplitude ``a = sqrt((4 d Re F / pi)^2 + eps^2)`` and (47) as its stability.

    Parameters
    ----------
    rs : RelaySystem
    band_hz : (float, float)

    Returns
    -------
    list of DescribingFunctionCycle
    """
    search = ANALYSES[("two_position", rs.delay > 0)].crossings
    d, eps = rs.relay_height, rs.hysteresis
    out = []
    for c in search(rs, band_hz, 1):
        a = float(np.hypot(4.0 * d * c.re_F / np.pi, eps))
        out.append(DescribingFunctionCycle(omega=c.omega, amplitude=a, re_F=c.re_F,
                                           stable=c.tsypkin_stable))
    return out


def state_space_df_cycles(rs: RelaySystem, band_hz):
    """The describing-function balances of a delay-free symmetric relay, from
    ``G(i omega)`` of the state-space form (no python-control): the two-position ones
    (:func:`crossing_df_cycles`'s conditions) or, with a dead zone,
    :func:`harmonic_balance_cycles`.

    The crossings of ``Im G(i omega) = -pi eps/(4d)`` are bracketed on the grid of the
    locus crossing search (:func:`~castor_tsypkin.relay.crossings.crossing_grid`, which
    resolves the undamped poles, never sampled), refined by Brent's method and kept where
    ``Re G < 0`` (the balance with ``-1/N(a)``, which has a negative real part).

    Parameters
    ----------
    rs : RelaySystem
    band_hz : (float, float)

    Returns
    -------
    list of DescribingFunctionCycle
    """
    if rs.relay.three_position:
        return harmonic_balance_cycles(rs, band_hz)
    return [DescribingFunctionCycle(omega=w, amplitude=float(np.hypot(
        4.0 * rs.relay_height * re / np.pi, rs.hysteresis)), re_F=re, stable=st)
        for w, re, st in _n1_crossings(rs, band_hz)]


def _n1_crossings(rs, band_hz):
    """``(omega, Re G, d Im G/d omega > 0)`` where ``Im G(i omega)`` (state space, delay
    included) crosses ``-pi eps/(4d)`` in the band with ``Re G < 0``."""
    from .crossings import crossing_grid
    from .locus import crossing_level

    lo, hi = 2 * np.pi * np.asarray(band_hz, float)
    grid, poles = crossing_grid(rs, lo, hi, 1)
    if rs.delay > 0:
        grid = np.union1d(grid, np.linspace(lo, hi, int(min(2e5, max(
            2, np.ceil((hi - lo) * rs.delay / np.pi * 24))))))
    level = crossing_level(rs)
    F = loop_frequency_response(rs, grid)
    g = F.imag - level
    ok = np.isfinite(g)
    gap = np.searchsorted(poles, grid)
    out = []

    def fim(w):
        return float(loop_frequency_response(rs, [w])[0].imag) - level

    idx = np.flatnonzero(ok[:-1] & ok[1:] & (gap[:-1] == gap[1:])
                         & (np.sign(g[:-1]) * np.sign(g[1:]) < 0))
    for i in idx:
        w = brentq(fim, grid[i], grid[i + 1], xtol=1e-300, rtol=4 * np.finfo(float).eps,
                   maxiter=200)
        dw = 1e-6 * w
        Gm, G0, Gp = loop_frequency_response(rs, [w - dw, w, w + dw])
        # the balance needs Re G < 0: -1/N(a) = -(pi/(4d)) (sqrt(a^2 - eps^2) + i eps)
        if not (np.isfinite(G0) and G0.real < 0):
            continue
        out.append((float(w), float(G0.real), bool((Gp.imag - Gm.imag) / (2 * dw) > 0)))
    return out


def _inv_N(relay, a):
    """``1/N(a)`` of a symmetric relay (complex; ``a >= on``)."""
    return 1.0 / relay.describing_function(a)


def _loeb(rs, relay, omega, a):
    """Loeb's criterion at a balance (central differences, 1e-6 relative steps)."""
    dw, da = 1e-6 * omega, 1e-6 * a
    Gp, Gm = loop_frequency_response(rs, [omega + dw, omega - dw])
    Phi_w = (Gp - Gm) / (2 * dw)
    on = relay.thresholds[0]
    lo = max(a - da, on)
    Phi_a = (_inv_N(relay, a + da) - _inv_N(relay, lo)) / (a + da - lo)
    return bool(Phi_a.real * Phi_w.imag - Phi_w.real * Phi_a.imag > 0)


def harmonic_balance_cycles(rs: RelaySystem, band_hz, points_per_decade=400):
    """The describing-function balances of a symmetric relay with a dead zone (the
    three-position baseline; see the module docstring).  ``[]`` for asymmetric levels or
    a constant input (no describing function of the amplitude alone).

    Parameters
    ----------
    rs : RelaySystem
    band_hz : (float, float)
    points_per_decade : int
        Log-spaced frequencies bracketing the phase / magnitude conditions.

    Returns
    -------
    list of DescribingFunctionCycle
        Sorted by frequency, then amplitude.
    """
    relay = rs.relay
    if not (relay.is_symmetric and rs.input == 0.0):
        return []
    on, off = relay.thresholds
    d = relay.high
    if on == off:
        # real N(a): the crossings of the negative real axis, two amplitudes each
        out = []
        for omega, re_F, _ in _n1_crossings(rs.with_relay(dead_zone=0.0), band_hz):
            if not re_F < 0:
                continue
            k = 4.0 * d * abs(re_F) / np.pi
            disc = k ** 4 - 4.0 * k * k * on * on
            if disc < 0:
                continue
            for sgn in (-1.0, 1.0):
                a = float(np.sqrt(0.5 * (k * k + sgn * np.sqrt(disc))))
                if a >= on:
                    out.append(DescribingFunctionCycle(omega=omega, amplitude=a, re_F=re_F,
                                                       stable=_loeb(rs, relay, omega, a)))
        return sorted(out, key=lambda c: (c.omega, c.amplitude))
    # hysteresis: the phase of N fixes a at each omega; solve the magnitude in omega
    lo, hi = 2 * np.pi * np.asarray(band_hz, float)
    grid = np.geomspace(lo, hi, max(64, int(points_per_decade * np.log10(hi / lo))))
    if rs.delay > 0:
        grid = np.union1d(grid, np.linspace(lo, hi, int(min(2e5, (hi - lo) * rs.delay * 8))))
    gap = on - off
    phi0 = -np.arctan2(gap, np.sqrt(max(on * on - off * off, 0.0)))

    def amplitude(w):
        """``a`` with arg N(a) = arg(-1/G(i w)), or nan when out of reach."""
        G = loop_frequency_response(rs, [w])[0]
        req = np.angle(-1.0 / G) if G != 0 else np.nan
        if not (phi0 < req < 0):
            return np.nan, G
        t = -np.tan(req)            # gap / (sqrt(a^2 - off^2) + sqrt(a^2 - on^2)) = t

        def f(a):
            return np.sqrt(a * a - off * off) + np.sqrt(a * a - on * on) - gap / t

        a_hi = max(on, 1.0)
        while f(a_hi) < 0:
            a_hi *= 2.0
        return brentq(f, on, a_hi, xtol=1e-15 * a_hi, rtol=4 * np.finfo(float).eps), G

    def mag(w):
        a, G = amplitude(w)
        if not np.isfinite(a):
            return np.nan
        return abs(G) * abs(relay.describing_function(a)) - 1.0

    vals = np.array([mag(w) for w in grid])
    out = []
    ok = np.isfinite(vals)
    for i in np.flatnonzero(ok[:-1] & ok[1:] & (np.sign(vals[:-1]) * np.sign(vals[1:]) < 0)):
        w = brentq(mag, grid[i], grid[i + 1], xtol=1e-300, rtol=4 * np.finfo(float).eps, maxiter=200)
        a, G = amplitude(w)
        out.append(DescribingFunctionCycle(omega=float(w), amplitude=float(a),
                                           re_F=float(G.real),
                                           stable=_loeb(rs, relay, w, a)))
    return out


def describing_function_note(rs: RelaySystem):
    """Why a loop has no describing-function baseline, or ``None``.

    Parameters
    ----------
    rs : RelaySystem

    Returns
    -------
    str or None
    """
    if loop_kind(rs).symmetric:
        return None
    return ("no describing-function baseline: asymmetric levels or a constant input bias "
            "the relay input, which a describing function of the amplitude alone cannot "
            "carry")
