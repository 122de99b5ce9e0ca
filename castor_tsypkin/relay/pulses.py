r"""Exact periodic cycles of every relay shape: the plant driven by a periodic pulse train.

A cycle of a relay loop is a periodic relay output ``w(t)``, piecewise constant on the
*pieces* of a switching :class:`Pattern`, whose switches happen where the relay input
``e = R - y`` reaches the right thresholds in the right directions.  The plant input is
``u(t) = w(t - tau)``.  For each shape the unknowns and conditions are (``t = 0`` at
the switch into the first piece):

* **two-position, asymmetric** (unequal levels or ``R != 0``): pieces ``high``, ``low``;
  the high time and the low time, with ``e(0) = +eps`` rising (low -> high) and
  ``e(t_high) = -eps`` falling;
* **three-position, symmetric** (levels ``+-d``, ``R = 0``): pieces ``+d, 0, -d, 0``,
  half-wave antisymmetric (``w(t + h) = -w(t)``); the half period ``h`` and the pulse
  width ``theta``, with ``e(0) = +on`` rising and ``e(theta) = +off`` falling;
* **three-position, asymmetric**: the durations of the ``high, 0, low, 0`` pieces, with
  ``e = +on`` rising, ``+off`` falling, ``-on`` falling and ``-off`` rising at their
  starts; and the one-sided pulse trains ``high, 0`` (``+on`` rising, ``+off`` falling)
  and ``low, 0`` (``-on`` falling, ``-off`` rising) where only one side switches.

Two independent computations of the same conditions (they agree to rounding; tested):

(a) **Time domain** (:func:`switching_residuals` with ``method="time"``).  With the
    piece maps ``x -> e^{A d_i} x + Gamma(d_i) B w_i`` the periodic response to ``w``
    starts from

    .. math:: (I - e^{AP})\, x_w(0) = \sum_i e^{A(P - t_{i+1})}\Gamma(d_i) B w_i

    (``(I + e^{Ah}) x_w(0) = ...`` over the first half for a half-wave symmetric
    pattern).  A singular ``A`` (an integrator) makes ``I - e^{AP}`` singular: the
    system is bordered with the right and left kernels ``K``, ``L`` of ``A``,
    ``[[I - e^{AP}, L^T], [K^T, 0]] [x; mu] = [r; c]``, where the kernel coordinates
    ``c`` of the state are one more unknown each and ``mu = L r = P (L B) mean(w)``
    one more condition: the mean relay output must vanish.  With a dead time the plant
    state is ``x(t) = x_w(t - tau)``.

(b) **Frequency domain, the locus conditions** (``method="frequency"``).  The same
    switching conditions written with the exact (``N -> infinity``) Fourier sums
    ``y(t) = sum_k W_k G(i k Omega) e^{-i k Omega tau} e^{i k Omega t}`` of the relay
    output's harmonics ``W_k``, summed in closed form over the poles of ``G`` (the
    modal residues ``r_j``, as :mod:`castor_tsypkin.relay.locus` does for the
    symmetric locus).  Each pole contributes the scalar (anti)periodic response

    .. math:: z_j(s) = \frac{e^{\lambda_j s}}{\rho - e^{\lambda_j L}}
              \sum_i w_i e^{\lambda_j (L - b_i)} (b_i - a_i)\,\varphi_1(\lambda_j(b_i - a_i))
              + \int_0^s e^{\lambda_j (s - u)} w(u)\, du

    (``rho = +1`` over a period ``L = P``, ``-1`` over a half period; the equivalent
    backward form for unstable poles), and ``y = sum_j r_j z_j``.  A pole at the origin
    contributes ``int_0^s w`` plus an unknown constant ``kappa`` (the integrator's
    level), with the condition ``mean(w) = 0``.  For a defective or ill-conditioned
    ``A`` the closed form is evaluated in matrix form, which coincides with (a).

Cycles in a band (:func:`pulse_candidates`).  For the two-unknown patterns the period
(or half period) is scanned; at each one the other unknown (the fraction of the period
at the first level) is found by a bracketed root of the first condition, the roots are
linked from one period to the next, the sign changes of the second condition along them
bracket the cycles, and Newton on both conditions (time domain) polishes each.  With an
integrator the mean condition fixes the fraction, and the kernel coordinate enters the
first condition linearly.  The four-piece asymmetric three-position cycles are continued
(Newton in the asymmetry, levels and input from the symmetric relay to the given ones)
from the symmetric three-position cycles of the loop with the relay made symmetric.

Each candidate becomes a :class:`PulseCycle` (:func:`build_pulse_cycles`): its validity
(the relay input stays inside the band of each level between switches and crosses only
the intended threshold, in the right direction; sliding at a switch where ``on == off``
and the new level's field pushes the relay input back, delay-free loops only), its
Floquet multipliers (:func:`pulse_multipliers`: the return map of the plant state and
of the switch times whose input switch is still pending, with the trivial multiplier 1
of the time shift deflated; without delay the product of ``e^{A d_i}`` and the
saltation matrices ``S = I + (f^+ - f^-) C/(C f^-)``), its exact extremes and means,
and its waveforms.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from .._protocol import html_table
from . import linear
from .cycles import RelayCycle, Waveforms
from .locus import modal_data
from .roots import chandrupatla
from .shapes import Relay
from .system import RelaySystem

__all__ = [
    "Pattern", "patterns_for", "PulseCandidate", "PulseCycle", "pulse_candidates",
    "build_pulse_cycles", "build_pulse_cycle", "switching_residuals", "solve_pattern",
    "pulse_multipliers", "periodic_start", "pulse_cycles", "batched_residuals",
    "state_kernel",
]

#: relative step at which Newton on the switching conditions stops
NEWTON_RTOL = 1e-14
#: a candidate is kept when its conditions hold to this fraction of the output scale
RESIDUAL_RTOL = 1e-9
#: relative tolerance of the validity checks (the relay input against its thresholds)
VALIDITY_RTOL = 1e-9
#: periods per decade of the scans
PER_DECADE = 120
#: fractions of the period scanned per period (Chebyshev points, dense at both ends)
N_FRACTIONS = 96


# ------------------------------------------------------------------ flows
# every exponential comes from the one linear-mode flow, relay/linear.py
flow_map = linear.flow_map
expm_batch = linear.expm_batch
_phi1 = linear.phi1


def _flow_batch(A, b, t):
    """``(e^{A t_k}, Gamma(t_k) b)`` for a 1-D array of times (batched exponentials)."""
    n = A.shape[0]
    E = expm_batch(np.multiply.outer(np.asarray(t, float), linear.augmented(A, b)))
    return E[:, :n, :n], E[:, :n, n]


def _integral_row(A, b, row, x, t):
    """``int_0^t row . x(s) ds`` along ``x' = A x + b`` from ``x`` (exact: the flow of
    the state with its integral appended, ``q' = row . x``)."""
    n = A.shape[0]
    M = np.zeros((n + 1, n + 1))
    M[:n, :n] = A
    M[n, :n] = row
    E, g = flow_map(M, np.append(b, 0.0), t)
    return float(E[n, :n] @ x + g[n])


# ------------------------------------------------------------------ patterns
@dataclass(frozen=True)
class Pattern:
    """A switching pattern: the relay output over one period, piece by piece.

    Attributes
    ----------
    name : str
        ``"two_position"`` (high, low), ``"three_position"`` (the half-wave symmetric
        +d, 0, -d, 0), ``"three_position_asymmetric"`` (high, 0, low, 0),
        ``"pulse_high"`` (high, 0) or ``"pulse_low"`` (low, 0).
    levels : tuple of float
        Relay output on each piece of the period [units of w].
    thresholds : tuple of float
        Relay input ``e`` at the switch into each piece [units of y].
    directions : tuple of int
        ``+1`` where ``e`` rises through it, ``-1`` where it falls.
    half_wave : bool
        The second half of the period is the first one negated (the unknowns are the
        durations of the first half).
    """

    name: str
    levels: tuple
    thresholds: tuple
    directions: tuple
    half_wave: bool = False

    @property
    def pieces(self) -> int:
        """Pieces per period."""
        return len(self.levels)

    @property
    def n_free(self) -> int:
        """Durations that are unknowns (the first half of a half-wave pattern)."""
        return self.pieces // 2 if self.half_wave else self.pieces


def patterns_for(rs: RelaySystem) -> list:
    """The switching patterns a loop's relay can follow (see the module docstring).

    Parameters
    ----------
    rs : RelaySystem

    Returns
    -------
    list of Pattern
        Two-position: ``[two_position]``; three-position: the symmetric half-wave
        pattern (symmetric relay, ``R = 0``) or the four-piece asymmetric one, and the
        one-sided pulse trains (for a symmetric relay without input only the high one:
        the low one is its mirror image).
    """
    relay = rs.relay
    hi, lo = relay.high, relay.low
    if not relay.three_position:
        eps = relay.hysteresis
        return [Pattern("two_position", (hi, lo), (eps, -eps), (1, -1))]
    on, off = relay.thresholds
    out = []
    out.append(Pattern("pulse_high", (hi, 0.0), (on, off), (1, -1)))
    if relay.is_symmetric and rs.input == 0.0:
        # the low pulse train is the mirror image (x -> -x) of the high one
        return [Pattern("three_position", (hi, 0.0, lo, 0.0), (on, off, -on, -off),
                        (1, -1, -1, 1), half_wave=True)] + out
    out.append(Pattern("pulse_low", (lo, 0.0), (-on, -off), (-1, 1)))
    return [Pattern("three_position_asymmetric", (hi, 0.0, lo, 0.0),
                    (on, off, -on, -off), (1, -1, -1, 1))] + out


def _stay_band(relay, level):
    """``(lo, hi)``: the relay holds ``level`` while ``lo < e < hi``."""
    on, off = relay.thresholds
    if relay.three_position:
        if level > 0:
            return off, np.inf
        if level < 0:
            return -np.inf, -off
        return -on, on
    eps = relay.hysteresis
    return (-eps, np.inf) if level > 0 else (-np.inf, eps)


# ------------------------------------------------------------------ loop data
class _Loop:
    """What the computations need of one loop, once: matrices, the kernels of ``A`` and
    the modal terms of (b)."""

    def __init__(self, rs: RelaySystem):
        self.rs = rs
        self.A = np.asarray(rs.A, float)
        self.B = np.asarray(rs.B, float)
        self.C = np.asarray(rs.C, float)
        self.n = rs.n_states
        U, sv, Vt = np.linalg.svd(self.A)
        tol = 1e-12 * max(float(sv[0]), 1e-300) if sv.size else 0.0
        rank = int(np.count_nonzero(sv > tol))
        # the kernels, each vector with its largest entry positive: the same basis for
        # the nearby loops of a family (the kernel coordinate is continued)
        self.K = _signed(Vt[rank:].T.copy())  # right kernel (n, k)
        self.L = _signed(U[:, rank:].copy()).T  # left kernel (k, n)
        self.k = self.K.shape[1]
        self.CK = self.C @ self.K
        self.LB = self.L @ self.B
        # one integrator that the relay output drives and the output sees (else the
        # periodic patterns are not posed: a drifting or a free, unseen level)
        self.kernel_ok = bool(self.k == 0 or (
            self.k == 1 and np.all(np.abs(self.CK) > 1e-10 * np.linalg.norm(self.C))
            and np.all(np.abs(self.LB) > 1e-10 * np.linalg.norm(self.B))))
        md = modal_data(rs)
        self.modal = bool(md.ok)
        self.modal_flow = bool(linear.propagator(self.A).modal)
        if self.modal:
            lam = np.asarray(md.k_lam, complex)
            wr = np.asarray(md.k_r, complex) * np.asarray(md.k_w, float)
            big = max(float(np.max(np.abs(lam))), 1e-300) if lam.size else 1.0
            zero = np.abs(lam) <= 1e-10 * big
            self.zero_r = float(np.sum(wr[zero]).real)
            self.n_zero = int(np.count_nonzero(zero))
            self.lam, self.wr = lam[~zero], wr[~zero]
            self.stable = self.lam.real <= 0


def _signed(M):
    """The columns of ``M`` with their largest-modulus entry made positive."""
    for j in range(M.shape[1]):
        i = int(np.argmax(np.abs(M[:, j])))
        if M[i, j] < 0:
            M[:, j] = -M[:, j]
    return M


@lru_cache(maxsize=128)
def _loop(rs: RelaySystem) -> _Loop:
    return _Loop(rs)


def _full_durations(pattern, free):
    """All piece durations of the period from the free ones (shape ``(..., pieces)``)."""
    free = np.asarray(free, float)
    return np.concatenate([free, free], axis=-1) if pattern.half_wave else free


# ------------------------------------------------------------------ (a) time domain
def periodic_start(rs: RelaySystem, pattern: Pattern, durations, kernel=None):
    """The periodic response of the plant to the relay output of ``pattern``.

    Parameters
    ----------
    rs : RelaySystem
    pattern : Pattern
    durations : array_like
        The ``pattern.n_free`` free piece durations [s].
    kernel : array_like, optional
        The kernel coordinates ``c`` of the state (one per integrator; periodic patterns
        of a loop with a singular ``A`` only).

    Returns
    -------
    x0 : ndarray
        ``x_w(0)``: the state at the switch into the first piece of the response to
        ``w`` (without the delay shift).
    starts : list of ndarray
        ``x_w`` at the start of every piece of the window (the half period of a
        half-wave pattern, else the period).
    mu : ndarray
        The mean condition ``L r`` (empty without integrators or for a half-wave
        pattern): zero for a periodic state.
    """
    lp = _loop(rs)
    d = np.asarray(durations, float)
    levels = pattern.levels[:pattern.n_free]
    maps = [flow_map(lp.A, lp.B, di) for di in d]
    E = np.eye(lp.n)
    r = np.zeros(lp.n)
    for (Ei, gi), w in zip(maps, levels):
        E = Ei @ E
        r = Ei @ r + gi * w
    if pattern.half_wave:
        x0 = np.linalg.solve(np.eye(lp.n) + E, -r)      # x(h) = E x0 + r = -x0
        mu = np.empty(0)
    elif lp.k == 0:
        x0 = np.linalg.solve(np.eye(lp.n) - E, r)
        mu = np.empty(0)
    else:
        n, k = lp.n, lp.k
        Mb = np.zeros((n + k, n + k))
        Mb[:n, :n] = np.eye(n) - E
        Mb[:n, n:] = lp.L.T
        Mb[n:, :n] = lp.K.T
        c = np.zeros(k) if kernel is None else np.asarray(kernel, float).reshape(k)
        sol = np.linalg.solve(Mb, np.concatenate([r, c]))
        x0, mu = sol[:n], sol[n:]
    starts = [x0]
    for (Ei, gi), w in zip(maps, levels):
        starts.append(Ei @ starts[-1] + gi * w)
    return x0, starts, mu


class _Response:
    """The time-domain periodic response of one pattern and set of durations."""

    def __init__(self, rs, pattern, durations, kernel=None):
        self.rs, self.pattern = rs, pattern
        self.lp = _loop(rs)
        self.free = np.asarray(durations, float)
        self.x0, self.starts, self.mu = periodic_start(rs, pattern, self.free, kernel)
        self.win = float(np.sum(self.free))
        self.period = 2 * self.win if pattern.half_wave else self.win
        self.win_t = np.concatenate([[0.0], np.cumsum(self.free)[:-1]])
        self.win_levels = np.asarray(pattern.levels[:pattern.n_free], float)
        full = _full_durations(pattern, self.free)
        self.durations = full
        self.t_switch = np.concatenate([[0.0], np.cumsum(full)[:-1]])

    def _locate(self, s, side=+1):
        """``(piece, offset, sign)`` of the time ``s`` (any real) in the window; at a
        switch ``side = +1`` takes the piece after it, ``-1`` the one before."""
        s = float(np.mod(s, self.period))
        if s >= self.period:
            s = 0.0
        if side < 0 and s == 0.0:
            s = self.period
        sign = 1.0
        if self.pattern.half_wave and (s > self.win or (s == self.win and side > 0)):
            s -= self.win
            sign = -1.0
        k = int(np.searchsorted(self.win_t, s, side="right" if side > 0 else "left")) - 1
        k = min(max(k, 0), self.free.size - 1)
        return k, s - self.win_t[k], sign

    def state_w(self, s):
        """``x_w(s)``: the periodic response to ``w`` at time ``s``."""
        k, ds, sign = self._locate(s)
        if ds == 0.0:
            return sign * self.starts[k]
        E, g = flow_map(self.lp.A, self.lp.B, ds)
        return sign * (E @ self.starts[k] + g * self.win_levels[k])

    def level_w(self, s, side=+1):
        """The relay output at ``s`` (right limit; ``side=-1`` the left limit)."""
        k, _, sign = self._locate(s, side)
        return sign * self.win_levels[k]

    def state(self, t):
        """The plant state ``x(t) = x_w(t - tau)``."""
        return self.state_w(t - self.rs.delay)

    def residuals(self):
        """The switching conditions of the free switches, then the mean condition."""
        rs, pat = self.rs, self.pattern
        out = []
        for i in range(pat.n_free):
            x = self.state(self.t_switch[i])
            out.append(rs.input - float(self.lp.C @ x) - pat.thresholds[i])
        return np.concatenate([out, self.mu])


# ------------------------------------------------------------------ (b) frequency domain
def _modal_window(lam, a, b, lv, L, rho, s):
    """``z(s)`` of the modes ``lam`` for pieces ``[a, b)`` of levels ``lv`` in a window of
    length ``L`` (``rho = +1`` periodic, ``-1`` antiperiodic); ``a``, ``b`` (G, p), ``L``
    (G,), ``s`` (G, q) in ``[0, L)``; returns (G, q, M)."""
    lam = lam[None, None, None, :]
    A = a[:, None, :, None]
    Bq = b[:, None, :, None]
    S = s[:, :, None, None]
    Lq = L[:, None, None, None]
    W = np.asarray(lv, float)[None, None, :, None]
    out = np.zeros((s.shape[0], s.shape[1], lam.shape[-1]), complex)
    stable = lam.real[0, 0, 0] <= 0
    with np.errstate(all="ignore"):
        if np.any(stable):
            lm = lam[..., stable]
            c = np.minimum(Bq, S)
            dur = np.maximum(c - A, 0.0)
            I_s = np.sum(W * np.exp(lm * (S - c)) * dur * _phi1(lm * dur), axis=2)
            dL = Bq - A
            I_L = np.sum(W * np.exp(lm * (Lq - Bq)) * dL * _phi1(lm * dL), axis=2)
            zf = np.exp(lm[:, :, 0] * S[:, :, 0]) * I_L / (rho - np.exp(lm[:, :, 0] * Lq[:, :, 0])) + I_s
            out[..., stable] = zf
        if np.any(~stable):
            lm = lam[..., ~stable]
            ap = np.maximum(A, S)
            durb = np.maximum(Bq - ap, 0.0)
            J_s = np.sum(W * np.exp(lm * (S - ap)) * durb * _phi1(-lm * durb), axis=2)
            dL = Bq - A
            It = np.sum(W * np.exp(-lm * A) * dL * _phi1(-lm * dL), axis=2)
            l2 = lm[:, :, 0]
            zb = (rho * np.exp(l2 * (S[:, :, 0] - Lq[:, :, 0])) * It
                  / (rho * np.exp(-l2 * Lq[:, :, 0]) - 1.0) - J_s)
            out[..., ~stable] = zb
    return out


def _fd_conditions(rs, pattern, D, kappa=None):
    """The switching conditions by the closed-form Fourier sums (modal), for many
    duration vectors ``D`` (G, n_free) at once; ``kappa`` (G,) the integrator level."""
    lp = _loop(rs)
    D = np.atleast_2d(np.asarray(D, float))
    G, p = D.shape
    L = D.sum(axis=1)
    P = 2 * L if pattern.half_wave else L
    rho = -1.0 if pattern.half_wave else 1.0
    b = np.cumsum(D, axis=1)
    a = b - D
    full = _full_durations(pattern, D)
    t_sw = np.cumsum(full, axis=1) - full
    s = (t_sw[:, :pattern.n_free] - rs.delay) % P[:, None]
    sign = np.ones_like(s)
    if pattern.half_wave:
        second = s >= L[:, None]
        s = np.where(second, s - L[:, None], s)
        sign = np.where(second, -1.0, 1.0)
    lv = pattern.levels[:p]
    z = _modal_window(lp.lam, a, b, lv, L, rho, s)
    y = sign * np.real(z @ lp.wr)
    if lp.n_zero and not pattern.half_wave:
        # the integrator: int_0^s w plus its unknown level kappa
        dur = np.maximum(np.minimum(b[:, None, :], s[:, :, None]) - a[:, None, :], 0.0)
        y = y + lp.zero_r * np.sum(dur * np.asarray(lv, float)[None, None, :], axis=2)
        y = y + (np.zeros(G) if kappa is None else np.asarray(kappa, float))[:, None]
    elif lp.n_zero:
        # antiperiodic: the closed form holds at lambda = 0 (1/(rho - 1) = -1/2)
        dur = np.maximum(np.minimum(b[:, None, :], s[:, :, None]) - a[:, None, :], 0.0)
        I_s = np.sum(dur * np.asarray(lv, float)[None, None, :], axis=2)
        I_L = np.sum(D * np.asarray(lv, float)[None, :], axis=1)
        y = y + sign * lp.zero_r * (I_s - 0.5 * I_L[:, None])
    res = rs.input - y - np.asarray(pattern.thresholds[:pattern.n_free], float)[None, :]
    if lp.n_zero and not pattern.half_wave:
        res = np.column_stack([res, D @ np.asarray(lv, float)])
    return res


def _td_conditions(rs, pattern, D, C=None):
    """The switching conditions in the time domain (batched exponentials) for many
    duration vectors ``D`` (G, n_free) and kernel coordinates ``C`` (G, k)."""
    with np.errstate(all="ignore"):
        return _td_conditions_raw(rs, pattern, D, C)


def _td_conditions_raw(rs, pattern, D, C=None):
    lp = _loop(rs)
    D = np.atleast_2d(np.asarray(D, float))
    G, p = D.shape
    n, k = lp.n, lp.k
    lv = np.asarray(pattern.levels[:p], float)
    maps = [_flow_batch(lp.A, lp.B, D[:, i]) for i in range(p)]
    E = np.broadcast_to(np.eye(n), (G, n, n)).copy()
    r = np.zeros((G, n))
    for (Ei, gi), w in zip(maps, lv):
        E = Ei @ E
        r = np.einsum("gij,gj->gi", Ei, r) + gi * w
    mu = None
    if pattern.half_wave:
        x0 = np.linalg.solve(np.eye(n)[None] + E, -r[..., None])[..., 0]
    elif k == 0:
        x0 = np.linalg.solve(np.eye(n)[None] - E, r[..., None])[..., 0]
    else:
        Mb = np.zeros((G, n + k, n + k))
        Mb[:, :n, :n] = np.eye(n)[None] - E
        Mb[:, :n, n:] = lp.L.T[None]
        Mb[:, n:, :n] = lp.K.T[None]
        c = np.zeros((G, k)) if C is None else np.asarray(C, float).reshape(G, k)
        sol = np.linalg.solve(Mb, np.concatenate([r, c], axis=1)[..., None])[..., 0]
        x0, mu = sol[:, :n], sol[:, n:]
    starts = [x0]
    for (Ei, gi), w in zip(maps, lv):
        starts.append(np.einsum("gij,gj->gi", Ei, starts[-1]) + gi * w)
    starts = np.stack(starts[:-1], axis=1)              # (G, p, n)
    L = D.sum(axis=1)
    P = 2 * L if pattern.half_wave else L
    full = _full_durations(pattern, D)
    t_sw = np.cumsum(full, axis=1) - full
    win_t = np.cumsum(D, axis=1) - D
    res = np.empty((G, pattern.n_free))
    for i in range(pattern.n_free):
        s = (t_sw[:, i] - rs.delay) % P
        sign = np.ones(G)
        if pattern.half_wave:
            second = s >= L
            s = np.where(second, s - L, s)
            sign = np.where(second, -1.0, 1.0)
        kk = np.clip(np.sum(win_t <= s[:, None], axis=1) - 1, 0, p - 1)
        ds = s - win_t[np.arange(G), kk]
        Es, gs = _flow_batch(lp.A, lp.B, ds)
        xs = np.einsum("gij,gj->gi", Es, starts[np.arange(G), kk]) + gs * lv[kk][:, None]
        res[:, i] = rs.input - sign * (xs @ lp.C) - pattern.thresholds[i]
    if mu is not None:
        res = np.column_stack([res, mu])
    return res


def switching_residuals(rs: RelaySystem, pattern: Pattern, durations, kernel=None,
                        method="time"):
    """The switching conditions of ``pattern`` at ``durations``: zero at a cycle.

    Parameters
    ----------
    rs : RelaySystem
    pattern : Pattern
    durations : array_like
        The free piece durations [s].
    kernel : float or array_like, optional
        With an integrator and a periodic pattern: the kernel coordinate ``c`` of the
        state (``method="time"``) or the integrator's output level ``kappa`` [units of y]
        (``method="frequency"``).
    method : {"time", "frequency"}
        (a) the time-domain periodic response, or (b) the closed-form Fourier sums over
        the poles of ``G e^{-p tau}`` (module docstring).

    Returns
    -------
    ndarray
        ``R - y(t_i) - thr_i`` for the free switches [units of y], then the mean
        condition with an integrator.
    """
    D = np.asarray(durations, float)[None, :]
    kern = None if kernel is None else np.atleast_1d(np.asarray(kernel, float))[None, :]
    if method == "time":
        return _td_conditions(rs, pattern, D, kern)[0]
    if method == "frequency":
        if not _loop(rs).modal:
            # defective or ill-conditioned A: the matrix form of the closed form
            return _td_conditions(rs, pattern, D, kern)[0]
        return _fd_conditions(rs, pattern, D, None if kern is None else kern[:, 0])[0]
    raise ValueError(f"method must be 'time' or 'frequency', got {method!r}")


def batched_residuals(rs: RelaySystem, pattern: Pattern, durations, kernel=None):
    """:func:`switching_residuals` (time domain) for many duration vectors at once.

    Parameters
    ----------
    rs : RelaySystem
    pattern : Pattern
    durations : array_like, shape (G, n_free)
    kernel : array_like, shape (G, k), optional

    Returns
    -------
    ndarray, shape (G, n_free + k)
    """
    return _td_conditions(rs, pattern, durations, kernel)


def state_kernel(rs: RelaySystem) -> np.ndarray:
    """The right kernel ``K`` (n, k) of ``A`` the kernel coordinates ``c = K^T x`` of a
    periodic pattern refer to (each column with its largest entry positive).

    Parameters
    ----------
    rs : RelaySystem

    Returns
    -------
    ndarray, shape (n, k)
        ``k = 0`` for a nonsingular ``A``.
    """
    return _loop(rs).K.copy()


# ------------------------------------------------------------------ Newton
def _unknowns(rs, pattern):
    """Number of kernel unknowns of ``pattern`` for ``rs`` (0 or 1)."""
    lp = _loop(rs)
    return 0 if pattern.half_wave else lp.k


def solve_pattern(rs: RelaySystem, pattern: Pattern, durations, kernel=None,
                  method="time", max_iter=60):
    """Newton on the switching conditions of ``pattern`` from ``durations``.

    The Jacobian is a central difference (step ``1e-7`` of the period for the durations,
    ``1e-7`` of the output scale for the kernel unknown), all columns evaluated in one
    batched call; the step is halved until every duration stays positive and the
    residual does not grow.  It stops when the step is below :data:`NEWTON_RTOL` of the
    period.

    Parameters
    ----------
    rs : RelaySystem
    pattern : Pattern
    durations : array_like
        Start: the free piece durations [s].
    kernel : float, optional
        Start of the kernel unknown (see :func:`switching_residuals`).
    method : {"time", "frequency"}
    max_iter : int

    Returns
    -------
    durations : ndarray
    kernel : ndarray
        Empty without an integrator.
    converged : bool
    """
    nf = pattern.n_free
    nk = _unknowns(rs, pattern)
    u = np.concatenate([np.asarray(durations, float),
                        np.zeros(nk) if kernel is None else np.atleast_1d(kernel)[:nk]])
    lp = _loop(rs)
    if method == "frequency" and lp.modal:
        def many(U):
            return _fd_conditions(rs, pattern, U[:, :nf], U[:, nf] if nk else None)
    else:
        def many(U):
            return _td_conditions(rs, pattern, U[:, :nf], U[:, nf:] if nk else None)
    converged = False
    F = many(u[None])[0]
    # the residuals are at rounding level below this (units of y)
    lv = max(abs(v) for v in pattern.levels)
    fscale = max(max(abs(t) for t in pattern.thresholds), abs(rs.input),
                 float(np.linalg.norm(lp.C) * np.linalg.norm(lp.B)) * lv
                 * float(np.sum(u[:nf])), 1e-300)
    tiny = 1e-13 * fscale
    for _ in range(max_iter):
        if not np.all(np.isfinite(F)):
            break
        norm0 = float(np.linalg.norm(F))
        P = float(np.sum(u[:nf]))
        steps = np.concatenate([np.full(nf, 1e-7 * P),
                                np.full(nk, 1e-7 * max(float(np.max(np.abs(u[nf:]),
                                                                  initial=0.0)), 1.0))])
        U = np.repeat(u[None], 2 * u.size, axis=0)
        for j in range(u.size):
            U[2 * j, j] += steps[j]
            U[2 * j + 1, j] -= steps[j]
        FF = many(U)
        J = (FF[0::2] - FF[1::2]).T / (2 * steps)[None, :]
        if not np.all(np.isfinite(J)):
            break
        try:
            du = -np.linalg.solve(J, F)
        except np.linalg.LinAlgError:
            du = -np.linalg.lstsq(J, F, rcond=None)[0]
        lam, accepted = 1.0, False
        for _ in range(12):
            cand = u + lam * du
            if np.all(cand[:nf] > 0):
                Fc = many(cand[None])[0]
                if np.all(np.isfinite(Fc)) and float(np.linalg.norm(Fc)) < norm0:
                    accepted = True
                    break
            lam *= 0.5
        if not accepted:
            # no step decreases the residual: converged if it is at rounding level
            converged = norm0 <= tiny
            break
        small = np.all(np.abs(lam * du[:nf]) <= NEWTON_RTOL * 10 * P) and (
            nk == 0 or np.all(np.abs(lam * du[nf:]) <= 1e-13 * max(
                float(np.max(np.abs(cand[nf:]))), 1.0)))
        u, F = cand, Fc
        if small or float(np.linalg.norm(F)) <= 1e-3 * tiny:
            converged = bool(float(np.linalg.norm(F)) <= 1e3 * tiny)
            break
    return u[:nf], u[nf:], converged


# ------------------------------------------------------------------ candidates
@dataclass(frozen=True)
class PulseCandidate:
    """A solution of the switching conditions of one pattern (before the checks).

    Attributes
    ----------
    pattern : Pattern
    durations : ndarray
        The free piece durations [s].
    kernel : ndarray
        The kernel coordinates of the state (empty without an integrator).
    converged : bool
        Newton converged and the conditions hold to :data:`RESIDUAL_RTOL`.
    origin : str
        How it was found (``"scan"`` or ``"continued from the symmetric relay"``).
    """

    pattern: Pattern
    durations: np.ndarray
    kernel: np.ndarray
    converged: bool
    origin: str = "scan"

    @property
    def period_s(self) -> float:
        """Period [s]."""
        return float(np.sum(_full_durations(self.pattern, self.durations)))


def _cheb(n):
    j = np.arange(n)
    return 0.5 * (1 - np.cos(np.pi * (j + 0.5) / n))


def _period_grid(rs, band_hz, half_wave):
    """Window lengths (the period, or the half period) scanned for ``band_hz``."""
    f_lo, f_hi = band_hz
    P_lo, P_hi = 1.0 / f_hi, 1.0 / f_lo
    n = max(64, int(PER_DECADE * np.log10(P_hi / P_lo)))
    P = np.geomspace(P_lo, P_hi, n)
    if rs.delay > 0:
        # the delay turns the conditions by tau/P: 24 samples per unit of tau/P
        n_lin = int(min(20000, np.ceil(24 * rs.delay * (f_hi - f_lo))))
        if n_lin >= 2:
            P = np.union1d(P, 1.0 / np.linspace(f_lo, f_hi, n_lin))
    return P / 2 if half_wave else P


def _conditions_many(rs, pattern, D, kern=None):
    """Batched conditions: (b) when the modal form applies (fast), else (a)."""
    if _loop(rs).modal:
        return _fd_conditions(rs, pattern, D, kern)
    return _td_conditions(rs, pattern, D, None if kern is None else kern[:, None])


def _scan_two(rs, pattern, band_hz):
    """Start points ``(durations, kernel)`` of the two-duration pattern in the band."""
    lp = _loop(rs)
    Lg = _period_grid(rs, band_hz, pattern.half_wave)
    w0, w1 = pattern.levels[0], pattern.levels[1]
    periodic_kernel = (not pattern.half_wave) and lp.k > 0
    starts = []
    if periodic_kernel:
        # mean(w) = 0 fixes the fraction; the kernel unknown shifts y uniformly, so the
        # first condition gives it, and the second is scanned along the period
        if not (w0 * w1 < 0):
            return [], False
        f = -w1 / (w0 - w1)
        D = np.column_stack([f * Lg, (1 - f) * Lg])
        base = _conditions_many(rs, pattern, D, np.zeros(Lg.size) if lp.modal else None)
        # y enters the conditions as -y; the kernel unknown adds s (y units) to y,
        # res_i(s) = res_i(0) - s * gain
        gain = 1.0 if lp.modal else float(lp.CK[0])
        shift = base[:, 0] / gain
        g2 = base[:, 1] - shift * gain
        ok = np.isfinite(g2)
        for i in np.flatnonzero(ok[:-1] & ok[1:] & (np.sign(g2[:-1]) * np.sign(g2[1:]) < 0)):
            t = g2[i] / (g2[i] - g2[i + 1])
            Li = Lg[i] + t * (Lg[i + 1] - Lg[i])
            starts.append((np.array([f * Li, (1 - f) * Li]), None))
        return starts, lp.modal
    fr = _cheb(N_FRACTIONS)
    LL, FF = np.meshgrid(Lg, fr, indexing="ij")
    D = np.column_stack([(FF * LL).ravel(), ((1 - FF) * LL).ravel()])
    res = _conditions_many(rs, pattern, D)
    g1 = res[:, 0].reshape(LL.shape)
    g2 = res[:, 1].reshape(LL.shape)
    # roots of the first condition in the fraction, at every period
    ok = np.isfinite(g1[:, :-1]) & np.isfinite(g1[:, 1:])
    ii, jj = np.nonzero(ok & (np.sign(g1[:, :-1]) * np.sign(g1[:, 1:]) < 0))
    if ii.size == 0:
        return [], False
    a, b = fr[jj], fr[jj + 1]
    Lr = Lg[ii]

    def g1_at(f, idx):
        Dq = np.column_stack([f * Lr[idx], (1 - f) * Lr[idx]])
        return _conditions_many(rs, pattern, Dq)[:, 0]

    froot = chandrupatla(g1_at, a, b, g1[ii, jj], g1[ii, jj + 1], rtol=1e-12)
    Dq = np.column_stack([froot * Lr, (1 - froot) * Lr])
    g2r = _conditions_many(rs, pattern, Dq)[:, 1]
    # link the roots from one period to the next (in order, where their counts agree;
    # else each to the nearest root within four fraction steps); roots left unlinked
    # are born or die in a fold of the first condition's zero line between the two
    # periods, and two neighbouring ones of opposite sign of the second condition
    # bracket a cycle near that fold
    by_period = {}
    for k, i in enumerate(ii):
        by_period.setdefault(int(i), []).append(k)
    step = 4.0 / N_FRACTIONS

    def add(k, m, t=None):
        if not (np.isfinite(g2r[k]) and np.isfinite(g2r[m])):
            return
        if np.sign(g2r[k]) * np.sign(g2r[m]) < 0:
            t = g2r[k] / (g2r[k] - g2r[m]) if t is None else t
            Li = Lr[k] + t * (Lr[m] - Lr[k])
            fi = froot[k] + t * (froot[m] - froot[k])
            starts.append((np.array([fi * Li, (1 - fi) * Li]), None))

    for i in range(Lg.size - 1):
        here, there = by_period.get(i, []), by_period.get(i + 1, [])
        if len(here) == len(there):
            pairs = list(zip(here, there))
        else:
            pairs, used = [], set()
            for k in here:
                free = [q for q in there if q not in used]
                if not free:
                    break
                m = min(free, key=lambda q: abs(froot[q] - froot[k]))
                if abs(froot[m] - froot[k]) <= step:
                    pairs.append((k, m))
                    used.add(m)
        for k, m in pairs:
            add(k, m)
        linked = {k for k, _ in pairs} | {m for _, m in pairs}
        for side in (here, there):
            loose = sorted((q for q in side if q not in linked), key=lambda q: froot[q])
            for k, m in zip(loose[:-1], loose[1:]):
                add(k, m, t=0.5)
    return starts, False


def _dedupe(cands):
    out = []
    for c in cands:
        P = c.period_s
        if any(o.pattern == c.pattern and np.allclose(o.durations, c.durations, rtol=1e-8,
                                                      atol=1e-10 * P) for o in out):
            continue
        out.append(c)
    return out


def _polish(rs, pattern, d0, kern0, kernel_is_level, origin="scan"):
    """Newton (time domain) from a scan point; ``None`` if it does not converge."""
    lp = _loop(rs)
    nk = _unknowns(rs, pattern)
    c0 = None
    if nk:
        # the first condition is linear in the kernel coordinate (y shifts by (C K) c):
        # start from the c that satisfies it at the scan point
        base = switching_residuals(rs, pattern, d0, np.zeros(nk))
        c0 = np.atleast_1d(base[0] / lp.CK[0])
    d, c, ok = solve_pattern(rs, pattern, d0, c0)
    if not ok:
        return None
    res = switching_residuals(rs, pattern, d, c if nk else None)
    scale = max(abs(rs.input), max(abs(t) for t in pattern.thresholds),
                float(np.max(np.abs(_Response(rs, pattern, d, c if nk else None).x0)))
                * float(np.linalg.norm(lp.C)), 1e-300)
    if not np.all(np.abs(res) <= RESIDUAL_RTOL * scale) or np.any(d <= 0):
        return None
    return PulseCandidate(pattern, d, c, True, origin)


def _symmetric_relay_system(rs):
    rel = rs.relay
    sym = Relay.symmetric(rel.height, hysteresis=rel.hysteresis, dead_zone=rel.dead_zone)
    return rs.with_relay(relay=sym).with_input(0.0)


def _continue_asymmetric(rs, pattern, band_hz):
    """Four-piece asymmetric cycles continued from the symmetric relay's cycles."""
    rs0 = _symmetric_relay_system(rs)
    sym = patterns_for(rs0)[0]
    out = []
    rel = rs.relay
    d_half = rel.height
    for cand in _pattern_candidates(rs0, sym, band_hz):
        th, rest = cand.durations
        d = np.array([th, rest, th, rest])
        c = None
        if _unknowns(rs, pattern):
            x0 = _Response(rs0, sym, cand.durations).x0
            c = _loop(rs).K.T @ x0
        lam, step, ok = 0.0, 0.25, True
        while lam < 1.0:
            nxt = min(1.0, lam + step)
            hi = d_half + nxt * (rel.high - d_half)
            lo = -d_half + nxt * (rel.low + d_half)
            rl = Relay(hi, lo, rel.dead_zone, rel.hysteresis)
            rsl = rs.with_relay(relay=rl).with_input(nxt * rs.input)
            pl = Pattern(pattern.name, (hi, 0.0, lo, 0.0), pattern.thresholds,
                         pattern.directions)
            dn, cn, conv = solve_pattern(rsl, pl, d, c)
            if conv and np.all(dn > 0):
                d, c, lam = dn, cn, nxt
                step = min(0.5, 2 * step)
            else:
                step *= 0.5
                if step < 1e-4:
                    ok = False
                    break
        if ok:
            p = _polish(rs, pattern, d, c, False, origin="continued from the symmetric relay")
            if p is not None:
                out.append(p)
    return out


def _pattern_candidates(rs, pattern, band_hz):
    """The candidates of one pattern in the band."""
    if pattern.n_free == 2:
        starts, is_level = _scan_two(rs, pattern, band_hz)
        out = []
        for d0, k0 in starts:
            p = _polish(rs, pattern, d0, k0, is_level)
            if p is not None:
                f = 1.0 / p.period_s
                if band_hz[0] * (1 - 1e-9) <= f <= band_hz[1] * (1 + 1e-9):
                    out.append(p)
        return _dedupe(out)
    return _dedupe(_continue_asymmetric(rs, pattern, band_hz))


def pulse_candidates(rs: RelaySystem, band_hz, harmonics="exact"):
    """Every solution of the switching conditions of the loop's patterns in a band.

    Parameters
    ----------
    rs : RelaySystem
    band_hz : (float, float)
        Checked band [Hz].
    harmonics : "exact"
        The conditions are exact (accepted for the registry's interface).

    Returns
    -------
    list of PulseCandidate
        Sorted by frequency.
    """
    lp = _loop(rs)
    out = []
    for pat in patterns_for(rs):
        if not pat.half_wave and lp.k and not lp.kernel_ok:
            continue
        out.extend(_pattern_candidates(rs, pat, band_hz))
    return sorted(out, key=lambda c: -c.period_s)


# ------------------------------------------------------------------ multipliers
def pulse_multipliers(rs: RelaySystem, response) -> np.ndarray:
    r"""Nontrivial Floquet multipliers of a pulse-train cycle (moduli, ascending).

    The return map over one period acts on the plant-state perturbation ``xi`` at
    ``t = 0+`` and the perturbations ``dt`` of the relay switches in ``(-tau, 0]``, whose
    input switches are still pending.  Between events ``xi`` follows ``e^{A t}``; at a
    relay switch at ``T`` (nominal state velocity ``f = A x(T) + B u(T)``) the switch
    moves by ``dt = -C xi / (C f)`` (so that ``C x`` still meets its threshold); at the
    input switch of a relay switch, ``tau`` later, ``xi`` gains ``-B (w_new - w_old) dt``.
    Without delay both happen at once and compose to the saltation matrix
    ``S = I + (f^+ - f^-) C / (C f^-)``.  With a delay the switch at ``t = 0`` is among
    the pending ones and its ``dt`` is tied to ``xi`` by the switching condition, so the
    map acts on that hyperplane.  The time shift of the whole cycle is the multiplier 1
    (direction ``(-f(0+), 1, ..., 1)``), deflated; the other ``n - 1`` (no delay) or
    ``n + p - 2`` are returned, as :func:`~castor_tsypkin.relay.delay.delayed_multipliers`
    counts them for the symmetric cycle.

    Parameters
    ----------
    rs : RelaySystem
    response : object
        A cycle's periodic response (what :class:`PulseCycle` keeps).

    Returns
    -------
    ndarray
    """
    lp = _loop(rs)
    n = lp.n
    tau = rs.delay
    P = response.period
    T = response.t_switch
    lv = np.asarray(response.pattern.levels, float)
    m = T.size
    # relay switches with time r in (-tau, P]: (r, jump of the relay output)
    events = []
    q_min = int(np.floor(-tau / P)) - 1
    for q in range(q_min, 2):
        for j in range(m):
            r = T[j] + q * P
            if -tau < r <= P * (1 + 1e-15):
                events.append((r, lv[j] - lv[j - 1]))
    events.sort()
    pending0 = [e for e in events if e[0] <= 0.0]
    p = len(pending0)
    dim = n + p
    X = np.zeros((n, dim))
    X[:, :n] = np.eye(n)
    dts = {}
    for i, e in enumerate(pending0):
        row = np.zeros(dim)
        row[n + i] = 1.0
        dts[e[0]] = row
    # the event list over (0, P]: relay switches, and input switches tau after
    timeline = []
    for r, jump in events:
        if r > 0.0:
            timeline.append((r, 0, r, jump))                # relay switch
        if 0.0 < r + tau <= P * (1 + 1e-15):
            timeline.append((r + tau, 1, r, jump))          # its input switch
    timeline.sort(key=lambda ev: (ev[0], ev[1]))
    t = 0.0
    for time, kind, r, jump in timeline:
        if time > t:
            E, _ = flow_map(lp.A, np.zeros(n), time - t)
            X = E @ X
            t = time
        if kind == 0:
            x = response.state(r)
            u = response.level_w(r - tau, side=-1)
            f = lp.A @ x + lp.B * u
            dts[r] = -(lp.C @ X) / float(lp.C @ f)
        else:
            X = X - np.outer(lp.B * jump, dts[r])
    if t < P:
        E, _ = flow_map(lp.A, np.zeros(n), P - t)
        X = E @ X
    Mmap = np.zeros((dim, dim))
    Mmap[:n] = X
    for i, e in enumerate(pending0):
        # the relay switch one period later plays the part of this pending one
        key = min(dts, key=lambda rr: abs(rr - (e[0] + P)))
        Mmap[n + i] = dts[key]
    x0p = response.state(0.0)
    u0 = response.level_w(-tau, side=+1)
    f0 = lp.A @ x0p + lp.B * u0
    v = np.concatenate([-f0, np.ones(p)])
    # with a delay the switch at t = 0 is one of the pending ones, and its time is tied
    # to the state by the switching condition C (xi + f dt_0) = 0, which the map keeps:
    # the map acts on that hyperplane (else a structural zero multiplier)
    basis = np.eye(dim)
    zero = [i for i, e in enumerate(pending0) if e[0] == 0.0]
    if zero:
        row = np.zeros(dim)
        row[:n] = lp.C
        row[n + zero[0]] = float(lp.C @ f0)
        basis = np.linalg.svd(row[None, :])[2][1:].T
    if basis.shape[1] <= 1:
        return np.empty(0)
    Q, _ = np.linalg.qr(np.column_stack([v, basis]))
    Q = Q[:, :basis.shape[1]]
    R = Q.T @ Mmap @ Q
    return np.sort(np.abs(np.linalg.eigvals(R[1:, 1:])))


# ------------------------------------------------------------------ the cycles
def _segments(resp):
    """The stretches of one period ``[0, P)`` with a constant plant input: ``(a, b, u,
    level, piece)`` with ``u`` the plant input, ``level`` the relay output and ``piece``
    the index of the relay's piece."""
    P, tau = resp.period, resp.rs.delay
    T = resp.t_switch
    cuts = np.concatenate([T, np.mod(T + tau, P), [P]])
    cuts = np.unique(np.clip(cuts, 0.0, P))
    out = []
    for a, b in zip(cuts[:-1], cuts[1:]):
        if b - a <= 1e-15 * P:
            continue
        mid = 0.5 * (a + b)
        piece = int(np.searchsorted(T, mid, side="right")) - 1
        out.append((float(a), float(b), float(resp.level_w(mid - tau)),
                    float(resp.pattern.levels[piece]), piece))
    return out


def _steps(lp, span):
    rho = float(np.max(np.abs(lp.rs.eigenvalues))) if lp.n else 0.0
    # 0.2 rad of the fastest mode per step (as the symmetric cycles), at least 16
    return int(max(16, np.ceil(span * rho / 0.2)))


def _samples(lp, resp, seg, count=None):
    """Exact states on a uniform grid of one stretch: ``(ts, X)`` (absolute times)."""
    a, b, u, _, _ = seg
    n = count if count is not None else _steps(lp, b - a)
    ts = np.linspace(0.0, b - a, n + 1)
    X = linear.affine_flow(lp.A, lp.B * u, resp.state(a), ts)
    return a + ts, np.atleast_2d(X)


def _refine_zero(lp, x_a, u, fun_row, const, t_lo, t_hi):
    """Root in ``(t_lo, t_hi)`` (offsets from the stretch start, where the state is
    ``x_a``) of ``fun_row . x + const`` along the exact flow, bracketed."""
    from scipy.optimize import brentq

    if lp.modal_flow:
        fd = linear.propagator(lp.A).scalar(x_a, lp.B * u, fun_row)

        def f(t):
            return fd(t)[0] + const
    else:
        x_of = linear.propagator(lp.A).local(x_a, lp.B * u)

        def f(t):
            return float(fun_row @ x_of(t)) + const

    fa, fb = f(t_lo), f(t_hi)
    if fa == 0.0:
        return t_lo
    if fb == 0.0 or fa * fb > 0:
        return t_hi
    return brentq(f, t_lo, t_hi, xtol=1e-15 * max(t_hi, 1e-300), rtol=4 * np.finfo(float).eps, maxiter=200)


def _stationary_values(lp, x_a, u, ts, X, row):
    """Values of ``row . x`` at the interior stationary points of the samples (refined on
    the exact flow)."""
    drow = row @ lp.A
    dconst = float(row @ lp.B) * u
    dv = X @ drow + dconst
    vals = []
    t0 = ts[0]
    x_of = None
    for i in np.flatnonzero(np.sign(dv[:-1]) * np.sign(dv[1:]) < 0):
        tz = _refine_zero(lp, x_a, u, drow, dconst, ts[i] - t0, ts[i + 1] - t0)
        if x_of is None:
            x_of = linear.propagator(lp.A).local(x_a, lp.B * u)
        vals.append((t0 + tz, float(row @ x_of(tz))))
    return vals


@dataclass(eq=False)
class PulseCycle(RelayCycle):
    """An exact cycle of a relay loop of any shape: a periodic pulse train of the relay
    output and the plant's periodic response to it (module docstring).

    ``t = 0`` is the switch into the first piece of the pattern (the switch to ``high``,
    or to ``low`` for the one-sided ``pulse_low`` train).

    Attributes
    ----------
    system : RelaySystem
    candidate : PulseCandidate
        The solution of the switching conditions it was built from.
    x0 : ndarray
        The plant state at ``t = 0``.
    amplitude_output : float
        Half the peak-to-peak of ``y`` over the period [units of y].
    peak_output : float
        ``max |y|`` over the period.
    output_range : (float, float)
        ``(min y, max y)``.
    simple : bool
        Between switches the relay input stays inside the band of the relay's level:
        the relay switches once per piece, as the pattern says.
    first_sign_change_s : float or None
        The first time where it leaves that band when not simple.
    switch_direction_ok : bool
        At every switch the relay input crosses its threshold in the pattern's direction.
    sliding_at_switch : bool
        At some switch (``on == off``, no delay) the new level's field pushes the relay
        input back across the threshold: sliding starts there, the pulse train does not
        exist.
    switch_margin : float
        The smallest slope of the relay input right after a switch, in the direction of
        the switch (units of y per s); negative where sliding starts.
    multipliers : ndarray or None
        Nontrivial Floquet multipliers (moduli, ascending) of a valid cycle.
    orbitally_stable : bool or None
    locus_residual : float
        The largest residual of the frequency-domain conditions (b) at the time-domain
        solution (a), relative to the output scale: the agreement of the two.
    pending_switches : int
        Input switches pending just after the switch at ``t = 0`` (delayed loops).
    input_switch_s : float
        Time after ``t = 0`` of the first plant-input switch [s].
    notes : list of str
    """

    system: RelaySystem
    candidate: PulseCandidate
    x0: np.ndarray
    amplitude_output: float
    peak_output: float
    output_range: tuple
    simple: bool
    first_sign_change_s: float | None
    switch_direction_ok: bool
    sliding_at_switch: bool
    switch_margin: float
    multipliers: np.ndarray | None
    orbitally_stable: bool | None
    locus_residual: float
    pending_switches: int
    input_switch_s: float
    notes: list = field(default_factory=list)
    sliding_orbit: object | None = None
    unstable_sliding_orbit: object | None = None
    _mean_y: float = 0.0
    _mean_w: float = 0.0
    _state_max: dict = field(default_factory=dict)
    _state_min: dict = field(default_factory=dict)
    _state_mean: dict = field(default_factory=dict)
    _response: object = field(default=None, repr=False)

    # ---------------------------------------------------------------- times
    @property
    def pattern(self) -> Pattern:
        """The switching pattern."""
        return self.candidate.pattern

    @property
    def durations(self) -> np.ndarray:
        """The durations of every piece of the period [s]."""
        return _full_durations(self.pattern, self.candidate.durations)

    @property
    def period_s(self) -> float:
        """Period [s]."""
        return float(np.sum(self.durations))

    @property
    def frequency_hz(self) -> float:
        """Frequency [Hz]."""
        return 1.0 / self.period_s

    @property
    def omega(self) -> float:
        """Angular frequency [rad/s]."""
        return 2 * np.pi / self.period_s

    @property
    def harmonics(self):
        """``"exact"``: the cycle is computed exactly."""
        return "exact"

    @property
    def switches_per_period(self) -> int:
        """Relay switches per period."""
        return self.pattern.pieces

    def _time_at(self, sign):
        lv = np.asarray(self.pattern.levels, float)
        return float(np.sum(self.durations[np.sign(lv) == sign]))

    @property
    def high_time_s(self) -> float:
        """Time per period at the ``high`` level [s]."""
        return self._time_at(1.0)

    @property
    def low_time_s(self) -> float:
        """Time per period at the ``low`` level [s]."""
        return self._time_at(-1.0)

    @property
    def pulse_width_s(self):
        """Width of the first pulse [s] (three-position relays: the high pulse, or the
        low one of a ``pulse_low`` train); ``None`` for a two-position relay."""
        return float(self.durations[0]) if self.system.relay.three_position else None

    @property
    def mean_output(self) -> float:
        """Time average of ``y`` over the period (exact integral)."""
        return self._mean_y

    @property
    def mean_relay_output(self) -> float:
        """Time average of the relay output ``w`` over the period."""
        return self._mean_w

    @property
    def valid(self) -> bool:
        """Converged, simple, right directions and no sliding: the cycle exists."""
        return bool(self.candidate.converged and self.simple and self.switch_direction_ok
                    and not self.sliding_at_switch)

    @property
    def input_before_switch(self) -> float:
        """The plant input just before ``t = 0``."""
        return float(self._response.level_w(-self.system.delay, side=-1))

    def cycle_response(self):
        """The periodic response the cycle is built on (``state(t)``, ``state_w(s)``,
        ``level_w(s, side)``, ``t_switch``, ``period``, ``durations``): what
        :func:`pulse_multipliers` and the delayed simulator's cycle history read."""
        return self._response

    # ---------------------------------------------------------------- states
    def state_extremes(self, name):
        """``(max, min)`` of the state ``name`` over the period (exact)."""
        return self._state_max[name], self._state_min[name]

    def state_amplitude(self, name):
        """Half the peak-to-peak of the state ``name`` over the period."""
        hi, lo = self.state_extremes(name)
        return 0.5 * (hi - lo)

    def state_means(self) -> dict:
        """Time average of every state over the period (exact integrals)."""
        return dict(self._state_mean)

    def waveforms(self, n_points=401, method=None):
        """Exact waveforms over one period from ``t = 0``.

        ``w`` is the relay output; ``plant_input`` is ``w(t - tau)``.

        Parameters
        ----------
        n_points : int
            Samples, at least 2.
        method : {None, "exact"}

        Returns
        -------
        Waveforms
        """
        count = int(n_points) if isinstance(n_points, (int, np.integer)) else None
        if count is None or count < 2:
            raise ValueError(f"n_points must be an integer >= 2 (samples per period), got "
                             f"{n_points!r}")
        if method not in (None, "exact"):
            raise ValueError(f"method must be 'exact' for a pulse-train cycle, got "
                             f"{method!r}")
        resp, lp = self._response, _loop(self.system)
        P = resp.period
        t = np.linspace(0.0, P, count)
        X = np.empty((count, lp.n))
        for seg in _segments(resp):
            a, b, u = seg[0], seg[1], seg[2]
            sel = (t >= a) & ((t < b) | ((b >= P) & (t <= P)))
            if np.any(sel):
                X[sel] = np.atleast_2d(linear.affine_flow(lp.A, lp.B * u, resp.state(a),
                                                          t[sel] - a))
        w = np.array([resp.level_w(tt) for tt in t])
        u = np.array([resp.level_w(tt - self.system.delay) for tt in t])
        return Waveforms(t, X, X @ lp.C, w, "exact", self.system.state_names,
                         plant_input=u)

    # ---------------------------------------------------------------- output
    def describe_times(self) -> str:
        """One line: the pattern and its piece durations."""
        d = ", ".join(f"{x:.6g}" for x in self.durations)
        return (f"{self.pattern.name} pattern, pieces {d} s; mean output "
                f"{self.mean_output:.6g}, mean relay output {self.mean_relay_output:.6g}")

    def _extra_dict(self) -> dict:
        return {"pattern": self.pattern.name,
                "durations_s": [float(v) for v in self.durations],
                "peak_output": self.peak_output, "locus_residual": self.locus_residual}

    def __str__(self):
        mult = self.multipliers_text()
        return (f"{self.frequency_hz:9.5g} Hz  period={self.period_s:.8g} s  "
                f"{self.pattern.name}  amplitude={self.amplitude_output:.6g}  "
                f"mean={self.mean_output:.6g}  valid={self.valid}  multipliers=[{mult}]")

    def _repr_html_(self):
        d = self.to_dict()
        return html_table(f"PulseCycle of {self.system.name or 'relay loop'}",
                          [(k, d[k]) for k in ("pattern", "frequency_hz", "period_s",
                                               "durations_s", "amplitude_output",
                                               "mean_output", "mean_relay_output", "simple",
                                               "switch_direction_ok", "sliding_at_switch",
                                               "multipliers", "orbitally_stable")],
                          notes=self.notes)


def build_pulse_cycle(rs: RelaySystem, candidate: PulseCandidate) -> PulseCycle:
    """Checks, multipliers, extremes and means of the cycle of ``candidate``.

    Parameters
    ----------
    rs : RelaySystem
    candidate : PulseCandidate

    Returns
    -------
    PulseCycle
    """
    lp = _loop(rs)
    pat = candidate.pattern
    nk = _unknowns(rs, pat)
    resp = _Response(rs, pat, candidate.durations, candidate.kernel if nk else None)
    P, tau = resp.period, rs.delay
    relay = rs.relay
    segs = _segments(resp)
    names = list(rs.state_names)
    # ---- samples, extremes, means
    ymax, ymin = -np.inf, np.inf
    smax = np.full(lp.n, -np.inf)
    smin = np.full(lp.n, np.inf)
    ints = np.zeros(lp.n)
    int_y = 0.0
    samples = []
    for seg in segs:
        ts, X = _samples(lp, resp, seg)
        samples.append((seg, ts, X))
        x_a = X[0]
        y = X @ lp.C
        vals = [v for _, v in _stationary_values(lp, x_a, seg[2], ts, X, lp.C)]
        ymax = max(ymax, float(y.max()), *vals) if vals else max(ymax, float(y.max()))
        ymin = min(ymin, float(y.min()), *vals) if vals else min(ymin, float(y.min()))
        span = seg[1] - seg[0]
        int_y += _integral_row(lp.A, lp.B * seg[2], lp.C, x_a, span)
        for i in range(lp.n):
            row = np.eye(lp.n)[i]
            sv = [v for _, v in _stationary_values(lp, x_a, seg[2], ts, X, row)]
            smax[i] = max(smax[i], float(X[:, i].max()), *sv) if sv else max(smax[i], float(X[:, i].max()))
            smin[i] = min(smin[i], float(X[:, i].min()), *sv) if sv else min(smin[i], float(X[:, i].min()))
            ints[i] += _integral_row(lp.A, lp.B * seg[2], row, x_a, span)
    mean_w = float(np.dot(resp.durations, pat.levels)) / P
    # ---- validity: inside the level's band between switches
    e_scale = max(abs(rs.input - ymin), abs(rs.input - ymax),
                  max(abs(t) for t in pat.thresholds), 1e-300)
    tol = VALIDITY_RTOL * e_scale
    first = None
    for seg, ts, X in samples:
        lo, hi = _stay_band(relay, seg[3])
        e = rs.input - X @ lp.C
        ends = np.isin(np.round(ts, 14), np.round(resp.t_switch, 14)) | (ts >= P * (1 - 1e-13))
        margin = np.minimum(e - lo, hi - e)
        stat = _stationary_values(lp, X[0], seg[2], ts, X, lp.C)
        bad_t = [float(t) for t, m, end in zip(ts, margin, ends) if m < -tol and not end]
        for t, yv in stat:
            ev = rs.input - yv
            if min(ev - lo, hi - ev) < -tol:
                bad_t.append(t)
        if bad_t:
            tb = min(bad_t)
            # the first exit of the band, refined on the exact flow
            k = int(np.searchsorted(ts, tb, side="left"))
            t_lo = ts[max(k - 1, 0)]
            e_lo = rs.input - float(_eval(lp, X[0], seg, t_lo) @ lp.C)
            bound, sgn = (lo, 1.0) if e_lo - lo < hi - e_lo else (hi, -1.0)
            if np.isfinite(bound):
                tz = _refine_zero(lp, X[0], seg[2], -sgn * lp.C, sgn * (rs.input - bound),
                                  t_lo - seg[0], tb - seg[0])
                tb = seg[0] + tz
            first = tb if first is None else min(first, tb)
    simple = first is None
    # ---- directions before each switch, sliding after it
    direction_ok = True
    sliding = False
    margins = []
    yd_scale = e_scale / P
    for j, tj in enumerate(resp.t_switch):
        x = resp.state(tj)
        u_before = resp.level_w(tj - tau, side=-1)
        u_after = resp.level_w(tj - tau, side=+1)
        de_before = -float(lp.C @ (lp.A @ x + lp.B * u_before))
        de_after = -float(lp.C @ (lp.A @ x + lp.B * u_after))
        dr = pat.directions[j]
        if not dr * de_before > 1e-9 * yd_scale:
            direction_ok = False
        margins.append(dr * de_after)
        lo, hi = _stay_band(relay, pat.levels[j])
        on_edge = (pat.thresholds[j] == lo) if dr > 0 else (pat.thresholds[j] == hi)
        if tau == 0 and on_edge and dr * de_after < 0:
            sliding = True
    notes = []
    if sliding:
        notes.append("sliding starts at a switch (the new level's field pushes the relay "
                     "input back across its threshold): the pulse train does not exist")
    elif not simple:
        notes.append(f"the relay input leaves the band of its level at t = {first:.6g} s "
                     "before the pattern's next switch: the relay would switch there")
    if candidate.origin != "scan":
        notes.append(f"found by continuation: {candidate.origin}")
    if pat.name == "pulse_high" and relay.is_symmetric and rs.input == 0.0:
        notes.append("its mirror image x -> -x, the low pulse train, is a cycle too")
    # ---- delay bookkeeping
    pending = 0
    if tau > 0:
        for tj in resp.t_switch:
            q = np.arange(int(np.floor(-tau / P)) - 1, 2)
            r = tj + q * P
            pending += int(np.count_nonzero((r > -tau) & (r <= 0.0)))
    inp = np.mod(resp.t_switch + tau, P)
    inp = inp[inp > 1e-15 * P]
    input_switch = float(inp.min()) if inp.size else 0.0
    if tau > 0 and tau > min(resp.durations):
        notes.append(f"delay longer than a piece: {pending} input switches pending after "
                     f"the switch at t = 0 (tau/P = {tau / P:.4g})")
    # ---- the two computations of the conditions
    D = candidate.durations
    if lp.modal:
        kap = None
        if nk:
            # the integrator's output level kappa of (b): y(0) - (the rest of (b))
            base = _fd_conditions(rs, pat, D[None, :], np.zeros(1))[0]
            kap = np.array([base[0]])
        fres = _fd_conditions(rs, pat, D[None, :], kap)[0]
    else:
        fres = _td_conditions(rs, pat, D[None, :], candidate.kernel[None, :] if nk else None)[0]
    locus_residual = float(np.max(np.abs(fres[:pat.n_free]))) / e_scale
    # ---- multipliers of a valid cycle
    mult = stable = None
    cand_ok = candidate.converged
    if cand_ok and simple and direction_ok and not sliding:
        mult = pulse_multipliers(rs, resp)
        stable = bool(np.all(mult < 1.0))
    return PulseCycle(
        system=rs, candidate=candidate, x0=resp.state(0.0),
        amplitude_output=0.5 * (ymax - ymin), peak_output=max(abs(ymax), abs(ymin)),
        output_range=(float(ymin), float(ymax)), simple=bool(simple),
        first_sign_change_s=first, switch_direction_ok=bool(direction_ok),
        sliding_at_switch=bool(sliding), switch_margin=float(min(margins)),
        multipliers=mult, orbitally_stable=stable, locus_residual=locus_residual,
        pending_switches=int(pending), input_switch_s=input_switch, notes=notes,
        _mean_y=int_y / P, _mean_w=mean_w,
        _state_max={nm: float(v) for nm, v in zip(names, smax)},
        _state_min={nm: float(v) for nm, v in zip(names, smin)},
        _state_mean={nm: float(v) / P for nm, v in zip(names, ints)},
        _response=resp)


def _eval(lp, x_a, seg, t):
    """The state at the absolute time ``t`` of a stretch that starts at ``x_a``."""
    return linear.propagator(lp.A).local(x_a, lp.B * seg[2])(t - seg[0])


def build_pulse_cycles(rs: RelaySystem, candidates, batched=True) -> list:
    """:func:`build_pulse_cycle` for every candidate, sorted by frequency.

    Parameters
    ----------
    rs : RelaySystem
    candidates : sequence of PulseCandidate
    batched : bool
        Accepted for the registry's interface (built one at a time).

    Returns
    -------
    list of PulseCycle
    """
    out = [build_pulse_cycle(rs, c) for c in candidates]
    return sorted(out, key=lambda c: c.frequency_hz)


def pulse_cycles(sys, band_hz=None):
    """Every exact cycle of a loop of any relay shape in a band (the candidates of
    :func:`pulse_candidates`, built by :func:`build_pulse_cycles`).

    Parameters
    ----------
    sys : RelaySystem or python-control LTI
    band_hz : (float, float), optional
        Default: the loop's default band.

    Returns
    -------
    list of PulseCycle
    """
    from .crossings import check_band, default_band_hz
    from .system import as_relay_system

    rs = as_relay_system(sys)
    band = check_band(default_band_hz(rs) if band_hz is None else band_hz)
    return build_pulse_cycles(rs, pulse_candidates(rs, band))
