r"""Process models identified from a relay experiment by the exact cycle conditions.

Three models, each ``y = G(s) e^{-Ls} u`` with the relay output ``u`` (levels
``high = d1 > 0 > low = -d2``, hysteresis ``eps``, acting on ``e = -y``):

* FOPDT ``K e^{-Ls}/(T s + 1)``; * SOPDT ``K e^{-Ls}/((T1 s + 1)(T2 s + 1))``,
  ``T1 >= T2``; * IFOPDT ``K e^{-Ls}/s``.

Their relay cycles, with ``t = 0`` at the switch to ``low`` (``y = +eps`` rising):

FOPDT, exact and in closed form for any levels
    The input is still ``d1`` until ``L`` (one switch pending: every half period is
    longer than ``L``), so ``y`` peaks at ``t = L``, falls through ``-eps`` at ``t1``
    (the relay switches to ``high``), reaches its minimum ``t1 + L`` and rises back to
    ``+eps`` at the period ``P = t1 + t2``.  With ``q = e^{-L/T}``,
    ``A1 = K d1 - eps`` and ``A2 = K d2 - eps``:

    .. math::

        y_{max} = K d_1 - A_1 q,\quad y_{min} = -K d_2 + A_2 q,\quad
        t_1 = L + T\ln\frac{y_{max} + K d_2}{A_2},\quad
        t_2 = L + T\ln\frac{K d_1 - y_{min}}{A_1}.

    With ``X = e^{L/T}`` and ``S = K (d1 + d2)`` the half periods read
    ``e^{t1/T} = (S X - A1)/A2`` and ``e^{t2/T} = (S X - A2)/A1``; eliminating ``X``,

    .. math:: A_2\,(e^{t_1/T} - 1) = A_1\,(e^{t_2/T} - 1),

    one equation for ``T`` (its root is unique: ``ln(A2 expm1(t1/T)) - ln(A1
    expm1(t2/T))`` is monotone in ``1/T``, and a root exists iff ``A2 t1 < A1 t2`` for
    ``t1 > t2``, mirrored for ``t1 < t2``), then ``L = T ln((A2 e^{t1/T} + A1)/S)``.
    The mean of ``y`` over a period is ``K`` times the mean of ``u`` (the static gain,
    the delay does not change a mean), so a biased relay gives ``K`` from the log and
    the two half periods give ``T`` and ``L`` (:func:`fopdt_from_half_periods`).  A
    symmetric relay makes the equation an identity (``t1 = t2``, ``A1 = A2``): ``K``,
    ``T`` and ``L`` then come from the whole waveform.

IFOPDT, closed form
    ``y`` is piecewise linear with the slopes ``K d1`` and ``-K d2``:
    ``y_max = eps + K d1 L``, ``y_min = -eps - K d2 L``,
    ``t1 = L + (2 eps + K d1 L)/(K d2)``, ``t2 = L + (2 eps + K d2 L)/(K d1)`` (so
    ``d1 t2 = d2 t1``: the mean input is zero), ``P = t1 + t2``.  With the peak-to-peak
    ``p = y_max - y_min = 2 eps + K L (d1 + d2)``:

    .. math:: K = \frac{(d_1 + d_2)\,p}{d_1 d_2 P},\qquad
              L = \frac{p - 2\varepsilon}{K (d_1 + d_2)},

    for a symmetric relay ``P = 4L + 4 eps/(K d)`` and ``a = eps + K d L``.

SOPDT
    The toolkit's own exact delayed cycle
    (:func:`~castor_tsypkin.relay.delay.delayed_start`: the half-wave-symmetric
    periodic solution of the relay loop, solved for the half period ``C x(0) = eps``);
    for a biased relay the asymmetric delayed cycle of
    :mod:`~castor_tsypkin.relay.pulses` (Newton on its two switching conditions).

Three-position relays (dead zone ``Delta``), every model
    Thresholds ``on = Delta + eps`` and ``off = Delta - eps``.  The toolkit's pulse
    train (:func:`three_position_cycle`: ``pulses.solve_pattern`` on the half-wave
    ``+d, 0, -d, 0`` pattern or the four-piece ``high, 0, low, 0`` one);
    the IFOPDT start in closed form (:func:`ifopdt_from_three_position`), the FOPDT start
    from the integrated differential equation; the waveform fit adds the dead zone.

Identification (:func:`identify_relay_log`) fits the exact periodic waveform of the
candidate model to every sample of the whole periods by least squares (the model's
parameters and one time shift), started from the closed forms above; ``auto`` fits
every model that applies and takes the simplest one whose residual is within 10 % (and
one noise standard deviation) of the best, and says why.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla
from scipy.optimize import brentq, least_squares

from .._protocol import json_ready
from .shapes import Relay
from .system import RelaySystem, tf_relay_system

__all__ = ["FOPDTModel", "SOPDTModel", "IFOPDTModel", "ModelCycle", "model_cycle",
           "fopdt_cycle", "ifopdt_cycle", "sopdt_cycle", "three_position_cycle",
           "three_position_durations", "ifopdt_from_three_position",
           "fopdt_from_half_periods",
           "ifopdt_from_cycle", "Identification", "identify_relay_log", "MODELS"]

#: the candidate models of ``--model``
MODELS = ("fopdt", "sopdt", "ifopdt")
#: ``auto`` takes the simplest model whose RMS residual is within this factor of the best
AUTO_RESIDUAL_FACTOR = 1.10


# --------------------------------------------------------------------- the models
@dataclass(frozen=True)
class FOPDTModel:
    """First-order process with dead time ``K e^{-L s}/(T s + 1)``.

    Attributes
    ----------
    K : float
        Static gain (units of y per unit of u).
    T : float
        Time constant [s].
    L : float
        Dead time [s].
    """

    K: float
    T: float
    L: float
    kind = "fopdt"

    @property
    def num_den(self):
        return [self.K], [self.T, 1.0]

    def relay_system(self, relay_height=1.0, hysteresis=0.0, *, relay=None) -> RelaySystem:
        """The relay loop around this process."""
        return _relay_system(self, relay_height, hysteresis, relay)

    def frequency_response(self, w):
        """``G(i w) e^{-i w L}`` (closed form)."""
        s = 1j * np.asarray(w, float)
        return self.K * np.exp(-s * self.L) / (self.T * s + 1.0)

    def to_dict(self) -> dict:
        return {"model": "fopdt", "K": self.K, "T_s": self.T, "L_s": self.L}

    def __str__(self):
        return f"FOPDT K={self.K:.8g}, T={self.T:.8g} s, L={self.L:.8g} s"


@dataclass(frozen=True)
class SOPDTModel:
    """Second-order process with dead time ``K e^{-L s}/((T1 s + 1)(T2 s + 1))``,
    ``T1 >= T2 > 0`` (the two time constants are swapped on construction if needed).

    Attributes
    ----------
    K : float
        Static gain (units of y per unit of u).
    T1, T2 : float
        Time constants [s], the larger first.
    L : float
        Dead time [s].

    Examples
    --------
    >>> print(SOPDTModel(K=1.0, T1=0.5, T2=2.0, L=0.3))
    SOPDT K=1, T1=2 s, T2=0.5 s, L=0.3 s
    """

    K: float
    T1: float
    T2: float
    L: float
    kind = "sopdt"

    def __post_init__(self):
        if self.T2 > self.T1:
            t1, t2 = self.T2, self.T1
            object.__setattr__(self, "T1", t1)
            object.__setattr__(self, "T2", t2)

    @property
    def num_den(self):
        return [self.K], [self.T1 * self.T2, self.T1 + self.T2, 1.0]

    def relay_system(self, relay_height=1.0, hysteresis=0.0, *, relay=None) -> RelaySystem:
        return _relay_system(self, relay_height, hysteresis, relay)

    def frequency_response(self, w):
        s = 1j * np.asarray(w, float)
        return self.K * np.exp(-s * self.L) / ((self.T1 * s + 1.0) * (self.T2 * s + 1.0))

    def to_dict(self) -> dict:
        return {"model": "sopdt", "K": self.K, "T1_s": self.T1, "T2_s": self.T2,
                "L_s": self.L}

    def __str__(self):
        return (f"SOPDT K={self.K:.8g}, T1={self.T1:.8g} s, T2={self.T2:.8g} s, "
                f"L={self.L:.8g} s")


@dataclass(frozen=True)
class IFOPDTModel:
    """Integrating process with dead time ``K e^{-L s}/s``.

    Attributes
    ----------
    K : float
        Gain [units of y per unit of u and per s].
    L : float
        Dead time [s].
    """

    K: float
    L: float
    kind = "ifopdt"

    @property
    def num_den(self):
        return [self.K], [1.0, 0.0]

    def relay_system(self, relay_height=1.0, hysteresis=0.0, *, relay=None) -> RelaySystem:
        return _relay_system(self, relay_height, hysteresis, relay)

    def frequency_response(self, w):
        s = 1j * np.asarray(w, float)
        return self.K * np.exp(-s * self.L) / s

    def to_dict(self) -> dict:
        return {"model": "ifopdt", "K": self.K, "L_s": self.L}

    def __str__(self):
        return f"IFOPDT K={self.K:.8g} /s, L={self.L:.8g} s"


def _relay_system(model, relay_height, hysteresis, relay):
    num, den = model.num_den
    if relay is None:
        return tf_relay_system(num, den, relay_height=relay_height, hysteresis=hysteresis,
                               delay=model.L, name=str(model))
    return tf_relay_system(num, den, relay=relay, delay=model.L, name=str(model))


# --------------------------------------------------------------------- model cycles
@dataclass(frozen=True)
class ModelCycle:
    """The relay cycle of a model (``t = 0`` at the switch to ``low``, ``y = +eps``
    rising).

    Attributes
    ----------
    period_s, low_s, high_s : float
        Period and the time the relay spends low (``t1``) and high (``t2``) [s].
    y_max, y_min : float
    evaluate : callable
        ``evaluate(tau)`` -> ``y`` at the times ``tau`` (taken modulo the period).
    durations : tuple or None
        Three-position cycles: the free piece durations of the toolkit's pattern
        (:func:`three_position_durations`), the start of the next solve.
    relay : Relay or None
        The relay the cycle was computed for (three-position cycles).
    """

    period_s: float
    low_s: float
    high_s: float
    y_max: float
    y_min: float
    evaluate: object
    durations: tuple | None = None
    relay: Relay | None = None

    @property
    def guess(self):
        """The start of the next solve of a nearby model's cycle."""
        return self.durations if self.durations is not None else (self.low_s, self.high_s)

    def __call__(self, tau):
        return self.evaluate(np.mod(np.asarray(tau, float), self.period_s))


def _levels(relay: Relay):
    if relay.dead_zone > 0:
        raise ValueError("the model cycles take a two-position relay (dead_zone = 0), got "
                         f"dead_zone = {relay.dead_zone:g} [units of y]")
    return relay.high, -relay.low, relay.hysteresis


def fopdt_cycle(model: FOPDTModel, relay: Relay) -> ModelCycle:
    """The exact relay cycle of a FOPDT process, in closed form (module docstring).

    Parameters
    ----------
    model : FOPDTModel
        The process.
    relay : Relay
        A two-position relay: levels ``d1 = high``, ``d2 = -low`` and hysteresis ``eps``.

    Returns
    -------
    ModelCycle
        Period, low and high times, extremes of ``y`` and its exact waveform.

    Raises
    ------
    ValueError
        When ``K d1 <= eps`` or ``K d2 <= eps`` (the relay never switches back), or the
        relay has a dead zone.

    Examples
    --------
    The symmetric cycle is :func:`~castor_tsypkin.relay.delay.fopdt_relay_cycle`'s:

    >>> from castor_tsypkin.relay.shapes import Relay
    >>> c = fopdt_cycle(FOPDTModel(K=1.0, T=1.0, L=1.0), Relay())
    >>> round(c.period_s, 12), round(c.y_max, 12)
    (2.97976025129, 0.632120558829)
    """
    K, T, L = model.K, model.T, model.L
    d1, d2, eps = _levels(relay)
    A1, A2 = K * d1 - eps, K * d2 - eps
    if not (A1 > 0 and A2 > 0 and T > 0 and L >= 0):
        raise ValueError(f"no relay cycle of {model}: needs K d1 > eps and K d2 > eps "
                         f"(K d1 = {K * d1:g}, K d2 = {K * d2:g}, eps = {eps:g})")
    q = math.exp(-L / T)
    ymax = K * d1 - A1 * q
    ymin = -K * d2 + A2 * q
    t1 = L + T * math.log((ymax + K * d2) / A2)
    t2 = L + T * math.log((K * d1 - ymin) / A1)
    P = t1 + t2

    def evaluate(tau):
        y = np.empty_like(tau)
        a = tau < L
        b = (tau >= L) & (tau < t1 + L)
        c = tau >= t1 + L
        y[a] = K * d1 + (eps - K * d1) * np.exp(-tau[a] / T)
        y[b] = -K * d2 + (ymax + K * d2) * np.exp(-(tau[b] - L) / T)
        y[c] = K * d1 + (ymin - K * d1) * np.exp(-(tau[c] - t1 - L) / T)
        return y

    return ModelCycle(P, t1, t2, ymax, ymin, evaluate)


def ifopdt_cycle(model: IFOPDTModel, relay: Relay) -> ModelCycle:
    """The exact relay cycle of an integrating process with dead time (closed form): ``y``
    ramps at ``K d1`` and ``-K d2``, and overshoots the thresholds ``+-eps`` by the ramp
    over the dead time.

    Parameters
    ----------
    model : IFOPDTModel
        The process.
    relay : Relay
        A two-position relay: levels ``d1 = high``, ``d2 = -low`` and hysteresis ``eps``.

    Returns
    -------
    ModelCycle

    Raises
    ------
    ValueError
        When ``K <= 0`` or ``L < 0``, when ``eps = 0`` and ``L = 0`` (no period), or the
        relay has a dead zone.

    Examples
    --------
    >>> from castor_tsypkin.relay.shapes import Relay
    >>> c = ifopdt_cycle(IFOPDTModel(K=2.0, L=0.5), Relay(hysteresis=0.1))
    >>> round(c.period_s, 12), round(c.y_max - c.y_min, 12)
    (2.2, 2.2)
    """
    K, L = model.K, model.L
    d1, d2, eps = _levels(relay)
    if not (K > 0 and L >= 0):
        raise ValueError(f"no relay cycle of {model}: needs K > 0 and L >= 0")
    ymax = eps + K * d1 * L
    ymin = -eps - K * d2 * L
    t1 = L + (2 * eps + K * d1 * L) / (K * d2)
    t2 = L + (2 * eps + K * d2 * L) / (K * d1)
    if not t1 + t2 > 0:
        raise ValueError(f"no relay cycle of {model} with eps = 0 and L = 0")

    def evaluate(tau):
        y = np.empty_like(tau)
        a = tau < L
        b = (tau >= L) & (tau < t1 + L)
        c = tau >= t1 + L
        y[a] = eps + K * d1 * tau[a]
        y[b] = ymax - K * d2 * (tau[b] - L)
        y[c] = ymin + K * d1 * (tau[c] - t1 - L)
        return y

    return ModelCycle(t1 + t2, t1, t2, ymax, ymin, evaluate)


#: samples of the exact flow per half period for the Hermite interpolation of the SOPDT
#: cycle (y is C^1 there, y'' jumps at the input switch, which is a grid point: the
#: cubic Hermite error is (h/n)^4 |y''''|/384, below 1e-10 of the amplitude)
_SOPDT_GRID = 256


def _sample_piece(A, B, C, x_start, w, span, count):
    """Samples ``(t, x, y, y')`` of ``x' = A x + B w`` from ``x_start`` over ``span``:
    a uniform grid by powers of one step map (exact to rounding) and graded nodes
    right after the start (a fast lag after a switch)."""
    n = A.shape[0]
    M = np.zeros((n + 1, n + 1))
    M[:n, :n] = A
    M[:n, n] = w * B
    from .linear import expm_batch

    ts = np.linspace(0.0, span, count)
    E = expm_batch((M * (ts[1] - ts[0]))[None])[0]
    Phi, gam = E[:n, :n], E[:n, n]
    X = np.empty((count, n))
    X[0] = x_start
    for k in range(1, count):
        X[k] = Phi @ X[k - 1] + gam
    tg = span * np.geomspace(1e-5, 1.0, 40)[:-1]
    tg = tg[tg < ts[1]]
    if tg.size:
        Eg = expm_batch(np.multiply.outer(tg, M))
        Xg = Eg[:, :n, :n] @ x_start + Eg[:, :n, n]
        ts = np.concatenate([ts[:1], tg, ts[1:]])
        X = np.vstack([X[:1], Xg, X[1:]])
    return ts, X, X @ C, X @ (C @ A) + w * float(C @ B)


def _hermite(ts, yv, dy_right, dy_left):
    """Cubic Hermite interpolant on the nodes ``ts`` with the slopes on either side
    (``dy_right[j]`` at the start of interval ``j``, ``dy_left[j + 1]`` at its end)."""
    def evaluate(u):
        j = np.clip(np.searchsorted(ts, u, side="right") - 1, 0, ts.size - 2)
        dt = ts[j + 1] - ts[j]
        x = (u - ts[j]) / dt
        h00 = (1 + 2 * x) * (1 - x) ** 2
        h10 = x * (1 - x) ** 2
        h01 = x * x * (3 - 2 * x)
        h11 = x * x * (x - 1)
        return h00 * yv[j] + h10 * dt * dy_right[j] + h01 * yv[j + 1] + h11 * dt * dy_left[j + 1]
    return evaluate


def _pulse_train_cycle(model, relay, pattern, durations, kernel=None):
    """The model's cycle for the relay output of a pulse-train ``pattern`` at the
    solved ``durations`` (free pieces; ``kernel`` the integrator's coordinate of a
    periodic pattern): the plant state is the periodic response ``x_w``
    (:func:`~castor_tsypkin.relay.pulses.periodic_start`) delayed by ``L``, sampled
    by exact step maps over every piece of the period and Hermite-interpolated;
    ``t = 0`` at the switch to ``low``."""
    from .pulses import periodic_start

    rs = model.relay_system(relay=relay)
    free = np.asarray(durations, float)
    x0, _, _ = periodic_start(rs, pattern, free, kernel)
    full = np.concatenate([free, free]) if pattern.half_wave else free
    levels = np.asarray(pattern.levels, float)
    if pattern.half_wave:
        levels = np.concatenate([levels[:free.size], -levels[:free.size]])
    P = float(np.sum(full))
    A, B, C = rs.A, np.asarray(rs.B, float), np.asarray(rs.C, float)
    ts, yv, dR, dL = [np.zeros(0)], [np.zeros(0)], [np.zeros(0)], [np.zeros(0)]
    x, t0 = x0, 0.0
    for k, (span, w) in enumerate(zip(full, levels)):
        count = max(8, int(round(2 * _SOPDT_GRID * span / P)))
        tk, Xk, yk, dk = _sample_piece(A, B, C, x, w, span, count)
        first = 0 if k == 0 else 1
        ts.append(t0 + tk[first:])
        yv.append(yk[first:])
        if k:
            dR[-1][-1] = dk[0]                       # the new level's slope at the switch
        dR.append(dk[first:].copy())
        dL.append(dk[first:])                        # the old level's at the piece's end
        x, t0 = Xk[-1], t0 + span
    ts, yv, dR, dL = (np.concatenate(v) for v in (ts, yv, dR, dL))
    ev = _hermite(ts, yv, dR, dL)
    # the switch to low: the start of the first piece at the level low
    k_low = int(np.flatnonzero(levels == relay.low)[0])
    t_low = float(np.sum(full[:k_low]))
    L = model.L

    def evaluate(tau):
        # tau = 0 at the switch to low (pattern time t_low), where the plant state is
        # x_w(t_low + tau - L)
        return ev(np.mod(tau + t_low - L, P))

    t_hi = float(np.sum(full[levels == relay.high]))
    t_lo = float(np.sum(full[levels == relay.low]))
    return ModelCycle(P, t_lo, t_hi, float(np.max(yv)), float(np.min(yv)), evaluate,
                      durations=tuple(float(v) for v in free) if relay.three_position
                      else None, relay=relay if relay.three_position else None)


def _sopdt_biased_cycle(model, relay, guess):
    """The SOPDT cycle of a biased relay: the toolkit's asymmetric pulse-train cycle
    (:func:`~castor_tsypkin.relay.pulses.solve_pattern`, Newton on the two switching
    conditions, from the guessed low and high times; the plant state is the periodic
    response ``x_w`` to the relay output, delayed by ``L``)."""
    from .pulses import patterns_for, solve_pattern

    rs = model.relay_system(relay=relay)
    pat = next(p for p in patterns_for(rs) if p.name == "two_position")
    if np.ndim(guess):
        t_low, t_high = (float(v) for v in guess)
    else:
        t_low = t_high = 0.5 * float(guess)
    dur, _, ok = solve_pattern(rs, pat, [t_high, t_low])
    if not ok or not np.all(np.asarray(dur) > 0):
        raise ValueError(f"no biased relay cycle of {model} near the times {t_low:g} s low "
                         f"and {t_high:g} s high")
    return _pulse_train_cycle(model, relay, pat, dur)


def three_position_durations(low_s, gap_after_low_s, high_s, gap_after_high_s,
                             relay: Relay):
    """The free piece durations of the toolkit's three-position pattern for ``relay``
    (:func:`~castor_tsypkin.relay.pulses.patterns_for`) from the four times of a
    measured period: the symmetric relay's half-wave pattern ``(theta, gap)`` (the
    means of the two pulse widths and of the two gaps), else ``(high pulse, gap after
    it, low pulse, gap after it)``.

    Parameters
    ----------
    low_s, gap_after_low_s, high_s, gap_after_high_s : float
        The low pulse's width, the gap (output 0) after it, the high pulse's width and
        the gap after it, of one measured period [s].
    relay : Relay
        The three-position relay of the log.

    Returns
    -------
    tuple of float
        The pattern's free piece durations [s]: two for a symmetric relay, else four.
    """
    if relay.is_symmetric:
        return (0.5 * (low_s + high_s), 0.5 * (gap_after_low_s + gap_after_high_s))
    return (high_s, gap_after_high_s, low_s, gap_after_low_s)


def three_position_cycle(model, relay: Relay, durations) -> ModelCycle:
    """The toolkit's exact delayed cycle of any of the three models for a three-position
    relay: Newton on the switching conditions of the pulse train
    (:func:`~castor_tsypkin.relay.pulses.solve_pattern`; ``+d, 0, -d, 0`` half-wave
    symmetric for a symmetric relay, else ``high, 0, low, 0`` with the integrator's
    mean condition for the IFOPDT) from the guessed ``durations``
    (:func:`three_position_durations`), then the exact periodic waveform.

    Parameters
    ----------
    model : FOPDTModel, SOPDTModel or IFOPDTModel
        The process.
    relay : Relay
        A three-position relay (dead zone > 0).
    durations : array_like
        The guessed free piece durations of the pattern [s]
        (:func:`three_position_durations`).

    Returns
    -------
    ModelCycle
        The exact periodic relay cycle: its period, times and waveform ``y(t)``.

    Raises
    ------
    ValueError
        When Newton finds no pulse train near the guess (or one with a piece of zero
        length).
    """
    from .pulses import patterns_for, solve_pattern

    rs = model.relay_system(relay=relay)
    pat = patterns_for(rs)[0]
    guess = np.asarray(durations, float).reshape(-1)
    if guess.size != pat.n_free:
        raise ValueError(f"durations must hold the {pat.n_free} free piece durations of "
                         f"the {pat.name} pattern, got {guess.size} [s]")
    dur, kern, ok = solve_pattern(rs, pat, guess)
    if not ok or not np.all(np.asarray(dur) > 0):
        raise ValueError(f"no three-position relay cycle of {model} near the piece "
                         f"durations {', '.join(f'{v:.4g}' for v in guess)} s")
    return _pulse_train_cycle(model, relay, pat, dur, kern if kern.size else None)


def _secant(f, h0, lo_lim, iters=12):
    """Secant iteration for ``f(h) = 0`` from ``h0`` (the fit moves the model a little
    at a time, so the last half period is a close start); ``None`` if it does not
    settle to rounding inside ``h > lo_lim`` (the caller then brackets)."""
    a, b = h0, h0 * (1.0 + 1e-6)
    fa, fb = f(a), f(b)
    for _ in range(iters):
        if fb == fa:
            break
        c = b - fb * (b - a) / (fb - fa)
        if not (c > lo_lim) or abs(c / h0 - 1.0) > 0.2:
            return None
        a, fa = b, fb
        b, fb = c, f(c)
        if abs(b - a) <= 4e-15 * b or fb == 0.0:
            return b
    return None


def sopdt_cycle(model: SOPDTModel, relay: Relay, period_guess) -> ModelCycle:
    """The toolkit's exact delayed cycle of a SOPDT process.

    The half period ``h`` solves ``C x0(h) = eps`` with ``x0`` from
    :func:`~castor_tsypkin.relay.delay.delayed_start` (the half-wave-symmetric
    periodic solution of the loop), on the branch with one input switch pending
    (``h > L``), from ``period_guess / 2`` (secant steps, else a bracket walked outwards
    from the guess).  The waveform is the exact flow sampled on a grid (with graded
    nodes after the input switch) and interpolated by cubic Hermite pieces.

    A biased relay takes the asymmetric cycle (:func:`_sopdt_biased_cycle`); then
    ``period_guess`` may be the pair of the low and high times.

    Parameters
    ----------
    model : SOPDTModel
        The process.
    relay : Relay
        A two-position relay.
    period_guess : float or (float, float)
        Start of the search [s] (a pair is summed for a symmetric relay).

    Returns
    -------
    ModelCycle

    Raises
    ------
    ValueError
        When no cycle is found near the guess, or the relay has a dead zone.
    """
    from .delay import delayed_start

    d1, d2, eps = _levels(relay)
    if abs(d1 - d2) > 1e-12 * (d1 + d2):
        return _sopdt_biased_cycle(model, relay, period_guess)
    if np.ndim(period_guess):
        period_guess = float(np.sum(period_guess))
    rs = model.relay_system(relay=Relay.symmetric(d1, hysteresis=eps))
    C = np.asarray(rs.C, float)

    def f(h):
        x0, _, _, _ = delayed_start(rs, math.pi / h)
        return float(C @ x0) - eps

    h0 = max(0.5 * float(period_guess), model.L * (1 + 1e-9))
    lo_lim = model.L * (1 + 1e-12)
    h = _secant(f, h0, lo_lim)
    if h is None:
        f0 = f(h0)
        bracket = None
        # walk outwards from the guess until the residual changes sign (nearest root)
        for fac in (1.01, 1.03, 1.1, 1.2, 1.4, 1.7, 2.0, 2.5, 3.2, 4.0):
            for hb in (h0 * fac, max(h0 / fac, lo_lim)):
                fb = f(hb)
                if f0 == 0.0 or f0 * fb < 0:
                    bracket = (min(h0, hb), max(h0, hb))
                    break
            if bracket is not None:
                break
        if bracket is None:
            raise ValueError(f"no relay cycle of {model} near the period "
                             f"{period_guess:g} s")
        h = h0 if f0 == 0.0 else brentq(f, *bracket, xtol=1e-300,
                                        rtol=4 * np.finfo(float).eps, maxiter=200)
    x0, w1, s, m = delayed_start(rs, math.pi / h)
    A, B = rs.A, np.asarray(rs.B, float)
    n = A.shape[0]
    M = np.zeros((n + 1, n + 1))
    M[:n, :n] = A

    def piece(x_start, w, span, count):
        # samples of the exact flow by powers of one step map (exact to rounding)
        ts = np.linspace(0.0, span, count)
        M[:n, n] = w * B
        E = sla.expm(M * (ts[1] - ts[0]))
        Phi, gam = E[:n, :n], E[:n, n]
        X = np.empty((count, n))
        X[0] = x_start
        for k in range(1, count):
            X[k] = Phi @ X[k - 1] + gam
        # the fast lag (small T2) right after an input switch: graded extra nodes
        tg = span * np.geomspace(1e-5, 1.0, 40)[:-1]
        tg = tg[tg < ts[1]]
        if tg.size:
            # one expm each (scipy's stacked expm was 1000x slower per matrix here)
            Xg = np.array([E[:n, :n] @ x_start + E[:n, n]
                           for E in (sla.expm(M * tk) for tk in tg)])
            ts = np.concatenate([ts[:1], tg, ts[1:]])
            X = np.vstack([X[:1], Xg, X[1:]])
        return ts, X

    n1 = max(2, int(math.ceil(_SOPDT_GRID * s / h)) + 1) if s > 0 else 1
    if s > 0:
        ta, Xa = piece(x0, w1, s, n1)
        xs = Xa[-1]
    else:
        ta, Xa, xs = np.zeros(1), x0[None], x0
    tb, Xb = piece(xs, -w1, h - s, max(2, _SOPDT_GRID - n1 + 2))
    ts = np.concatenate([ta, s + tb[1:]]) if s > 0 else tb
    X = np.vstack([Xa, Xb[1:]]) if s > 0 else Xb
    W = np.concatenate([np.full(ta.size, w1), np.full(tb.size - 1, -w1)]) if s > 0 else \
        np.full(tb.size, -w1)
    yv = X @ C
    dy = X @ rs.CA + W * rs.CB
    # left limits of the slope at the input switch (w1 before it): one grid node, two
    # sides; the Hermite pieces take the side of their interval
    dy_left = dy.copy()
    if s > 0:
        dy_left[ta.size - 1] = float(Xa[-1] @ rs.CA + w1 * rs.CB)
    amp = max(float(np.max(yv)), -float(np.min(yv)))   # half-wave symmetric
    P = 2.0 * h

    def evaluate(tau):
        half = tau >= h
        u = np.where(half, tau - h, tau)
        j = np.clip(np.searchsorted(ts, u, side="right") - 1, 0, ts.size - 2)
        dt = ts[j + 1] - ts[j]
        x = (u - ts[j]) / dt
        h00 = (1 + 2 * x) * (1 - x) ** 2
        h10 = x * (1 - x) ** 2
        h01 = x * x * (3 - 2 * x)
        h11 = x * x * (x - 1)
        y = (h00 * yv[j] + h10 * dt * dy[j] + h01 * yv[j + 1] + h11 * dt * dy_left[j + 1])
        return np.where(half, -y, y)

    return ModelCycle(P, h, h, amp, -amp, evaluate)


def model_cycle(model, relay: Relay, period_guess=None) -> ModelCycle:
    """The exact relay cycle of any of the three models (see the module docstring).

    Parameters
    ----------
    model : FOPDTModel, SOPDTModel or IFOPDTModel
        The process.
    relay : Relay
        The relay: two positions (levels and hysteresis), or three (with a dead zone).
    period_guess : float or (float, float) or tuple, optional
        Start of the SOPDT period search [s] (or the pair of the low and high times of a
        biased relay); default ``2 (2 L + T1 + T2)``.  For a three-position relay, the
        pattern's free piece durations [s] (:func:`three_position_cycle`).  The
        two-position FOPDT and IFOPDT cycles have closed forms.

    Returns
    -------
    ModelCycle

    Raises
    ------
    TypeError
        For another kind of model.
    ValueError
        If the model has no relay cycle (see :func:`fopdt_cycle`, :func:`ifopdt_cycle`,
        :func:`sopdt_cycle`, :func:`three_position_cycle`).
    """
    if relay.three_position:
        if period_guess is None:
            h = 2.0 * model.L + getattr(model, "T", 0.0) + getattr(model, "T1", 0.0)
            period_guess = three_position_durations(0.6 * h, 0.4 * h, 0.6 * h, 0.4 * h,
                                                    relay)
        return three_position_cycle(model, relay, period_guess)
    if isinstance(model, FOPDTModel):
        return fopdt_cycle(model, relay)
    if isinstance(model, IFOPDTModel):
        return ifopdt_cycle(model, relay)
    if isinstance(model, SOPDTModel):
        if period_guess is None:
            period_guess = 2.0 * (2.0 * model.L + model.T1 + model.T2)
        # a pair: the low and high times of the guess
        return sopdt_cycle(model, relay, period_guess)
    raise TypeError(f"model must be a FOPDTModel, SOPDTModel or IFOPDTModel, got "
                    f"{type(model).__name__}")


# --------------------------------------------------------------------- closed forms
def fopdt_from_half_periods(K, low_s, high_s, relay: Relay) -> FOPDTModel:
    """``T`` and ``L`` of a FOPDT process from the two half periods of its biased relay
    cycle and its static gain ``K`` (the closed form of the module docstring).

    Parameters
    ----------
    K : float
        Static gain (> 0; from the means of ``y`` and ``u`` over whole periods).
    low_s, high_s : float
        Times the relay spends low (``t1``) and high (``t2``) in a period [s].
    relay : Relay
        Two-position, unequal levels.

    Returns
    -------
    FOPDTModel
        ``K`` as given, ``T`` the root of the half-period equation, ``L`` from it.

    Raises
    ------
    ValueError
        When no FOPDT process has these half periods (no root), or the relay is
        symmetric (the equation is then an identity).
    """
    d1, d2, eps = _levels(relay)
    t1, t2 = float(low_s), float(high_s)
    A1, A2 = K * d1 - eps, K * d2 - eps
    if not (K > 0 and A1 > 0 and A2 > 0):
        raise ValueError(f"static_gain K = {K:g} gives no cycle with levels {d1:g}, "
                         f"{-d2:g} and hysteresis {eps:g}")
    if relay.is_symmetric or abs(t1 - t2) <= 1e-9 * (t1 + t2):
        raise ValueError("the half periods of a symmetric relay cycle do not determine "
                         "T and L (the relay must be biased)")

    def g(b):
        return (math.log(A2 * math.expm1(t1 * b)) - math.log(A1 * math.expm1(t2 * b)))

    # g(0+) = ln(A2 t1 / (A1 t2)); g is monotone in b = 1/T towards +-inf
    g0 = math.log(A2 * t1 / (A1 * t2))
    if (t1 > t2 and not g0 < 0) or (t1 < t2 and not g0 > 0):
        raise ValueError(f"no FOPDT process has the half periods low {t1:g} s and high "
                         f"{t2:g} s with K = {K:g} (needs A2 t1 < A1 t2 for t1 > t2)")
    lo, hi = 1e-12 / max(t1, t2), 1.0 / max(t1, t2)
    while g(hi) * g0 > 0:
        hi *= 2.0
        if hi > 1e6 / min(t1, t2):
            raise ValueError("no FOPDT time constant found for these half periods")
    b = brentq(g, lo, hi, xtol=1e-300, rtol=4 * np.finfo(float).eps, maxiter=400)
    T = 1.0 / b
    X = (A2 * math.exp(t1 / T) + A1) / (K * (d1 + d2))
    return FOPDTModel(float(K), float(T), float(T * math.log(X)))


def ifopdt_from_cycle(period_s, peak_to_peak, relay: Relay) -> IFOPDTModel:
    """``K`` and ``L`` of ``K e^{-Ls}/s`` from the period and the peak-to-peak of its relay
    cycle (closed form of the module docstring): ``K = (d1 + d2) p / (d1 d2 P)`` and
    ``L = (p - 2 eps) / (K (d1 + d2))``.

    Parameters
    ----------
    period_s : float
        Period ``P`` of the cycle [s].
    peak_to_peak : float
        Peak-to-peak ``p`` of ``y`` [units of y].
    relay : Relay
        The two-position relay of the experiment.

    Returns
    -------
    IFOPDTModel

    Raises
    ------
    ValueError
        When no integrating process fits (``K <= 0`` or ``L < 0``), or the relay has a
        dead zone.

    Examples
    --------
    The inverse of :func:`ifopdt_cycle`:

    >>> from castor_tsypkin.relay.shapes import Relay
    >>> relay = Relay(hysteresis=0.1)
    >>> c = ifopdt_cycle(IFOPDTModel(K=2.0, L=0.5), relay)
    >>> print(ifopdt_from_cycle(c.period_s, c.y_max - c.y_min, relay))
    IFOPDT K=2 /s, L=0.5 s
    """
    d1, d2, eps = _levels(relay)
    P, p = float(period_s), float(peak_to_peak)
    K = (d1 + d2) * p / (d1 * d2 * P)
    L = (p - 2 * eps) / (K * (d1 + d2))
    if not (K > 0 and L >= 0):
        raise ValueError(f"no integrating process has the period {P:g} s and the "
                         f"peak-to-peak {p:g} with hysteresis {eps:g}")
    return IFOPDTModel(float(K), float(L))


def _fopdt_symmetric_guess(h, a, L, relay):
    """FOPDT from a half period ``h``, amplitude ``a`` and dead time ``L`` (symmetric
    relay): ``K d (1 - q) = a - eps q``, ``h - L = T ln((a + K d)/(K d - eps))``."""
    d = relay.height
    eps = relay.hysteresis

    def Kd_of(T):
        q = math.exp(-L / T)
        return (a - eps * q) / (-math.expm1(-L / T))

    def g(T):
        Kd = Kd_of(T)
        return L + T * math.log((a + Kd) / (Kd - eps)) - h

    Ts = np.geomspace(1e-3, 1e3, 121) * max(h, 1e-9)
    vals = []
    for T in Ts:
        try:
            vals.append(g(T))
        except (ValueError, ZeroDivisionError, OverflowError):
            vals.append(np.nan)
    vals = np.array(vals)
    ok = np.flatnonzero(np.isfinite(vals[:-1]) & np.isfinite(vals[1:])
                        & (np.sign(vals[:-1]) * np.sign(vals[1:]) < 0))
    T = brentq(g, Ts[ok[0]], Ts[ok[0] + 1]) if ok.size else h
    return FOPDTModel(float(Kd_of(T) / d), float(T), float(L))


# --------------------------------------------------------------------- the fit
@dataclass(eq=False)
class Identification:
    """The model identified from a relay log.

    Attributes
    ----------
    model : FOPDTModel, SOPDTModel or IFOPDTModel
    method : str
        How: the closed form it started from and the waveform fit.
    fit_residual : float
        RMS of ``y - y_model`` over the whole periods [units of y].
    fit_residual_relative : float
        ``fit_residual`` over the amplitude.
    time_shift_s : float
        The model cycle's shift [s] against the start of each whole period or of the
        first (``alignment``).
    candidates : dict
        Per model tried: ``{"identified": ..., "fit_residual": ...}`` or
        ``{"error": ...}``.
    reason : str
        Why this model (``auto``) or that it was asked for.
    closed_form : dict or None
        The closed-form estimate the fit started from.
    cycle : ModelCycle
        The model's cycle (for the plots).
    """

    model: object
    method: str
    fit_residual: float
    fit_residual_relative: float
    time_shift_s: float
    candidates: dict
    reason: str
    closed_form: dict | None
    cycle: ModelCycle
    alignment: str = "global"
    notes: list = field(default_factory=list)

    def model_output(self, t, period_starts):
        """The model's ``y`` at the times ``t`` as the fit compared it: from the start
        of each whole period (``alignment = "per period"``) or of the first
        (``"global"``), shifted by ``time_shift_s``."""
        t = np.asarray(t, float)
        st = np.asarray(period_starts, float)
        if self.alignment == "per period":
            j = np.clip(np.searchsorted(st, t, side="right") - 1, 0, st.size - 2)
            ref = st[j]
        else:
            ref = st[0]
        return self.cycle(t - ref - self.time_shift_s)

    @property
    def dead_zone(self):
        """The dead zone the waveform fit found (three-position logs), else ``None``
        [units of y]."""
        return None if self.cycle.relay is None else float(self.cycle.relay.dead_zone)

    def to_dict(self) -> dict:
        return json_ready({"identified": self.model.to_dict(), "method": self.method,
                           "dead_zone_fitted": self.dead_zone,
                           "fit_residual": self.fit_residual,
                           "fit_residual_relative": self.fit_residual_relative,
                           "time_shift_s": self.time_shift_s, "alignment": self.alignment,
                           "reason": self.reason,
                           "closed_form": self.closed_form, "candidates": self.candidates})


_PARAMS = {"fopdt": ("K", "T", "L"), "sopdt": ("K", "T1", "T2", "L"), "ifopdt": ("K", "L")}
_CLASSES = {"fopdt": FOPDTModel, "sopdt": SOPDTModel, "ifopdt": IFOPDTModel}


def _make(kind, p):
    return _CLASSES[kind](*[float(v) for v in p])


def _measured_guess(analysis, relay):
    """The start of the model cycle's solve from the log: the low and high times
    (two-position), or the pattern's piece durations (three-position,
    :func:`three_position_durations` of the mean pulse widths and gaps)."""
    if not relay.three_position:
        return (analysis.low_duration_s, analysis.high_duration_s)
    return three_position_durations(*_pulses_and_gaps(analysis), relay)


def _pulses_and_gaps(analysis):
    """Mean ``(low pulse, gap after it, high pulse, gap after it)`` [s] over the whole
    periods of a three-position log (each period: to low, to zero, to high, to zero)."""
    times = analysis.switch_times
    rows = []
    for a in analysis.period_starts[:-1]:
        i = int(np.argmin(np.abs(times - a)))
        rows.append(np.diff(times[i:i + 5]))
    return tuple(float(v) for v in np.mean(rows, axis=0))


def _fit(kind, start, analysis, t, y, t_ref, shift0=0.0, relay=None):
    """Least-squares fit of the exact periodic waveform of ``kind`` to ``(t, y)``.

    Each sample is compared at its time since the start of its own whole period
    (``t_ref``, the measured switch times to low), so a model period that differs a
    little from the log's costs the ends of the periods only, not a phase drift over
    the whole log (which made the problem stiff).  The parameters are the logarithms of
    the model's (all > 0) and one time shift common to all periods; the residual is
    ``(y_model(t - t_ref - shift) - y)/a``.

    A three-position relay adds the logarithm of its dead zone (started from ``relay``,
    default the log's): the log gives the dead zone only to the step of ``y`` between
    two samples (the switch levels of ``y``), the waveform to rounding (its kinks are
    the input switches, a dead time after the relay's, where ``y`` is at the
    thresholds).
    """
    relay = analysis.relay if relay is None else relay
    three = relay.three_position
    npar = len(start)
    a = max(analysis.amplitude, 1e-300)
    P0 = analysis.period_s
    x0 = np.concatenate([np.log(np.maximum(start, 1e-12)),
                         [math.log(relay.dead_zone)] if three else [], [shift0]])
    bad = np.full(t.size, 10.0)
    g0 = _measured_guess(analysis, relay)
    state = {"P": g0}

    def relay_of(x):
        if not three:
            return relay
        return Relay(relay.high, relay.low, dead_zone=float(np.exp(x[npar])),
                     hysteresis=relay.hysteresis)

    def cycle_of(x):
        m = _make(kind, np.exp(x[:npar]))
        cyc = model_cycle(m, relay_of(x), state["P"])
        state["P"] = cyc.guess
        return m, cyc

    def resid(x):
        try:
            _, cyc = cycle_of(x)
        except (ValueError, FloatingPointError, OverflowError, ZeroDivisionError):
            return bad
        r = (cyc(t - t_ref - x[-1]) - y) / a
        return r if np.all(np.isfinite(r)) else bad

    # bounds: every time between 1e-4 and 1e4 periods (a lag far below the sampling is
    # a lag the log cannot see; it also keeps the exponentials of the cycle clear of
    # subnormal numbers), the gain within 1e8 of the start
    lo = np.log(np.r_[start[0] * 1e-8, np.full(npar - 1, 1e-4 * P0)])
    hi = np.log(np.r_[start[0] * 1e8, np.full(npar - 1, 1e4 * P0)])
    if three:   # the dead zone within a factor 2 of the start (the switch levels of y)
        lo = np.r_[lo, x0[npar] - math.log(2.0)]
        hi = np.r_[hi, x0[npar] + math.log(2.0)]
    x0[:-1] = np.clip(x0[:-1], lo + 1e-9, hi - 1e-9)
    with np.errstate(all="ignore"):
        sol = least_squares(resid, x0, method="trf", xtol=1e-12, ftol=1e-12, gtol=1e-12,
                            max_nfev=40 * x0.size, bounds=(np.r_[lo, -0.25 * P0],
                                                           np.r_[hi, 0.25 * P0]),
                            x_scale=np.r_[np.ones(x0.size - 1), 0.01 * P0])
    state["P"] = g0
    m, cyc = cycle_of(sol.x)
    r = cyc(t - t_ref - sol.x[-1]) - y
    return m, float(np.sqrt(np.mean(r * r))), float(sol.x[-1]), cyc, int(sol.nfev)


def _starts(kind, analysis, fopdt_fit=None):
    """Closed-form starts of the fit; returns ``(list of parameter vectors, closed-form
    dict or None)``.  The SOPDT starts from the fitted FOPDT ``fopdt_fit``."""
    relay = analysis.relay
    P = analysis.period_s
    t, y = analysis.window()
    pp = float(np.max(y) - np.min(y))
    if relay.three_position and kind != "sopdt":
        return _three_position_start(kind, analysis)
    if kind == "ifopdt":
        m = ifopdt_from_cycle(P, pp, relay)
        return [np.array([m.K, max(m.L, 1e-3 * P)])], {**m.to_dict(),
                                                        "from": "period and peak-to-peak"}
    if kind == "sopdt":
        fo = fopdt_fit
        out = []
        for frac in (0.5, 0.2, 0.8):
            # spread the FOPDT lag over two lags (Skogestad's half rule read backwards:
            # T = T1 + T2/2, L = L2 + T2/2)
            T2 = frac * max(fo.L, 1e-3 * P)
            out.append(np.array([fo.K, max(fo.T - 0.5 * T2, T2), T2,
                                 max(fo.L - 0.5 * T2, 1e-3 * P)]))
        return out, None
    # the time from the switch to low to the peak of y: the dead time of a FOPDT
    lags = []
    for a, b in zip(analysis.period_starts[:-1], analysis.period_starts[1:]):
        sel = (t >= a) & (t < b)
        if np.any(sel):
            lags.append(float(t[sel][np.argmax(y[sel])] - a))
    L0 = max(float(np.median(lags)) if lags else 0.1 * P, 1e-3 * P)
    closed = fo = None
    if not relay.is_symmetric and analysis.u_mean != 0:
        K = analysis.y_mean / analysis.u_mean
        try:
            fo = fopdt_from_half_periods(K, analysis.low_duration_s,
                                         analysis.high_duration_s, relay)
            closed = {**fo.to_dict(), "from": "K from the means of y and u, T and L from "
                                              "the half periods"}
        except (ValueError, OverflowError):
            fo = None
    if fo is None:
        fo = _fopdt_symmetric_guess(0.5 * P, 0.5 * pp, min(L0, 0.45 * P), relay)
        closed = {**fo.to_dict(), "from": "half period, amplitude and the time to the "
                                          "peak (symmetric relay)"}
    return [np.array([fo.K, fo.T, max(fo.L, 1e-3 * P)])], closed


def ifopdt_from_three_position(low_s, gap_after_low_s, high_s, gap_after_high_s,
                               relay: Relay) -> IFOPDTModel:
    r"""``K`` and ``L`` of ``K e^{-Ls}/s`` from the pulse widths and gaps of its
    three-position relay cycle (closed form).

    ``y`` is piecewise linear (slopes ``K d1``, 0, ``-K d2``).  A cycle needs every gap
    shorter than ``L``: after the low pulse ends (``y`` falling through ``+off``) the
    input stays low for ``L`` and ``y`` must reach ``-on`` before it goes to zero, so
    the gap is ``z_l = 2 Delta/(K d2)`` (``z_h = 2 Delta/(K d1)`` mirrored).  The low
    pulse starts at ``y = +on`` rising with the input still high for ``L - z_h``, so
    ``y_max = on + K d1 (L - z_h)``, and it ends at ``y = +off`` falling,
    ``L + (y_max - off)/(K d2)`` later:

    .. math:: K = \frac{2\Delta}{d_2 z_l} = \frac{2\Delta}{d_1 z_h},\qquad
              L = \frac{d_2\theta_l + d_1 z_h - 2\varepsilon/K}{d_1 + d_2}

    (and mirrored from ``theta_h``; both are averaged).  For a symmetric relay the
    half period is ``h = theta + z = 2L + 2 eps/(K d)``: the period ``4L + 4 eps/(K d)``
    of the two-position relay, whatever the dead zone.

    Parameters
    ----------
    low_s, gap_after_low_s, high_s, gap_after_high_s : float
        The low pulse's width ``theta_l``, the gap ``z_l`` after it, the high pulse's
        width ``theta_h`` and the gap ``z_h`` after it, of one measured period [s].
    relay : Relay
        The three-position relay (levels ``d1 = high``, ``d2 = -low``, dead zone
        ``Delta``, hysteresis ``eps``).

    Returns
    -------
    IFOPDTModel
        ``K`` [units of y per unit of w per s] and ``L`` [s].

    Raises
    ------
    ValueError
        For times that no integrating process gives (``K <= 0``, ``L`` not above the
        gaps).
    """
    d1, d2 = relay.high, -relay.low
    dz, eps = relay.dead_zone, relay.hysteresis
    if not (dz > 0 and gap_after_low_s > 0 and gap_after_high_s > 0):
        raise ValueError(f"a three-position relay (dead_zone > 0) and gaps > 0 are needed, "
                         f"got dead_zone = {dz:g} [units of y] and gaps "
                         f"{gap_after_low_s:g}, {gap_after_high_s:g} s")
    K = 0.5 * (2 * dz / (d2 * gap_after_low_s) + 2 * dz / (d1 * gap_after_high_s))
    L = 0.5 * ((d2 * low_s + d1 * gap_after_high_s - 2 * eps / K)
               + (d1 * high_s + d2 * gap_after_low_s - 2 * eps / K)) / (d1 + d2)
    if not (K > 0 and L > max(gap_after_low_s, gap_after_high_s)):
        raise ValueError(f"no integrating process has the three-position cycle with pulses "
                         f"{low_s:g}, {high_s:g} s and gaps {gap_after_low_s:g}, "
                         f"{gap_after_high_s:g} s (K = {K:g}, L = {L:g} s)")
    return IFOPDTModel(float(K), float(L))


def _relay_output(analysis, t):
    """The relay output of the log at the times ``t``, from the interpolated switch
    times and the kinds of the switches (the level after each)."""
    r = analysis.relay
    after = np.array([{"to_low": r.low, "to_high": r.high}.get(k, 0.0)
                      for k in analysis.switch_kinds])
    j = np.searchsorted(analysis.switch_times, t, side="right") - 1
    return np.where(j >= 0, after[np.maximum(j, 0)], 0.0)


def _fopdt_equation_error(analysis, K=None, n_delays=48):
    """A FOPDT start from the integrated differential equation ``T y' + y = K w(t - L)``
    over the whole periods: for each dead time on a grid over ``(0, P/2)`` the linear
    least squares of ``y(t) - y(t0) = (K/T) int w - (1/T) int y`` (``K`` given, or
    fitted with ``T``), the grid point with the smallest residual kept."""
    t, y = analysis.window()
    Iy = np.concatenate([[0.0], np.cumsum(0.5 * (y[1:] + y[:-1]) * np.diff(t))])
    Y = y - y[0]
    best = None
    for L in np.linspace(0.01, 0.5, n_delays) * analysis.period_s:
        w = _relay_output(analysis, t - L)
        Iw = np.concatenate([[0.0], np.cumsum(0.5 * (w[1:] + w[:-1]) * np.diff(t))])
        if K is None:
            M = np.column_stack([Iw, -Iy])
            coef, *_ = np.linalg.lstsq(M, Y, rcond=None)
            if not coef[1] > 0:
                continue
            b, KK = coef[1], coef[0] / coef[1]
        else:
            g = K * Iw - Iy
            b, KK = float(g @ Y / (g @ g)), K
            if not b > 0:
                continue
        r = float(np.sum((Iw * KK * b - b * Iy - Y) ** 2))
        if best is None or r < best[0]:
            best = (r, KK, 1.0 / b, L)
    if best is None:
        raise ValueError("no first-order process fits the integrated log (the relay "
                         "output does not drive y like a lag)")
    return FOPDTModel(float(best[1]), float(best[2]), float(best[3]))


def _three_position_start(kind, analysis):
    """Starts of the FOPDT and IFOPDT fits of a three-position log."""
    relay = analysis.relay
    pg = _pulses_and_gaps(analysis)
    if kind == "ifopdt":
        m = ifopdt_from_three_position(*pg, relay)
        return [np.array([m.K, m.L])], {
            **m.to_dict(), "from": "K from the gaps between the pulses (y crosses the "
                                   "dead zone at the slope K d), L from the pulse widths"}
    biased = not relay.is_symmetric and abs(analysis.u_mean) > 1e-9 * relay.height
    K = analysis.y_mean / analysis.u_mean if biased else None
    if K is not None and not K > 0:
        K = None
    fo = _fopdt_equation_error(analysis, K)
    how = ("K from the means of y and u (biased relay), T and L" if K is not None
           else "K, T and L (symmetric relay: the means carry no gain)")
    return [np.array([fo.K, fo.T, fo.L])], {
        **fo.to_dict(), "from": f"{how} by least squares on the integrated equation "
                                "T y' + y = K u(t - L), L on a grid"}


def _fit_kind(kind, analysis, fopdt_fit=None):
    t, y = analysis.window()
    starts = analysis.period_starts
    j = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, starts.size - 2)
    t_ref = starts[j]
    p0s, closed = _starts(kind, analysis, fopdt_fit)
    best = None
    # a start is good enough when its residual is at the noise (the further starts are
    # for a fit that stopped in a poor local minimum)
    enough = 1.5 * analysis.noise_sigma + 1e-6 * analysis.amplitude
    for p0 in p0s:
        m, rms, shift, cyc, _ = _fit(kind, p0, analysis, t, y, t_ref)
        if best is None or rms < best[1]:
            best = (m, rms, shift, cyc, "per period")
        if best[1] <= enough:
            break
    # then one time axis for the whole log (the least-squares estimate for white noise
    # on y: the switch times read from a noisy y add their own noise to the per-period
    # alignment); kept when it fits better, i.e. when the log's periods do not jitter
    m, rms, shift, cyc, _ = best
    p_start = np.array([getattr(m, name) for name in _PARAMS[kind]])
    g = _fit(kind, p_start, analysis, t, y, np.full(t.size, analysis.t_start), shift,
             relay=cyc.relay)
    if g[1] < rms:
        best = g[:4] + ("global",)
    return best + (closed,)


def identify_relay_log(analysis, model="auto") -> Identification:
    """Identify a process model from an analysed relay log.

    Parameters
    ----------
    analysis : LogAnalysis
        From :func:`~castor_tsypkin.relay.experiment.analyse_relay_log`.
    model : {"auto", "fopdt", "sopdt", "ifopdt"}

    Returns
    -------
    Identification

    Raises
    ------
    ValueError
        For an unknown model, or a model whose fit finds no
        cycle like the log's.
    """
    key = str(model).strip().lower()
    if key not in MODELS + ("auto",):
        raise ValueError(f"model must be one of fopdt, sopdt, ifopdt, auto, got {model!r}")
    kinds = MODELS if key == "auto" else (key,)
    if key == "sopdt":      # the SOPDT starts from the fitted FOPDT
        kinds = ("fopdt", "sopdt")
    cands, fits = {}, {}
    for kind in kinds:
        try:
            fo = fits["fopdt"][0] if "fopdt" in fits else None
            if kind == "sopdt" and fo is None:
                raise ValueError("the SOPDT fit starts from the FOPDT fit, which failed")
            m, rms, shift, cyc, align, closed = _fit_kind(kind, analysis, fo)
        except ValueError as exc:
            if key != "auto":
                raise
            cands[kind] = {"error": str(exc)}
            continue
        fits[kind] = (m, rms, shift, cyc, closed, align)
        cands[kind] = {"identified": m.to_dict(), "fit_residual": rms}
    if not fits:
        raise ValueError("no model could be fitted to the log: " + "; ".join(
            f"{k}: {v['error']}" for k, v in cands.items()))
    a = max(analysis.amplitude, 1e-300)
    if key == "auto":
        best = min(fits, key=lambda k: fits[k][1])
        r_best = fits[best][1]
        limit = AUTO_RESIDUAL_FACTOR * r_best + analysis.noise_sigma * 0.1 + 1e-9 * a
        order = sorted(fits, key=lambda k: (len(_PARAMS[k]), fits[k][1]))
        chosen = next(k for k in order if fits[k][1] <= limit)
        rest = ", ".join(f"{k} {fits[k][1] / a:.3g}" for k in fits)
        reason = (f"auto: {chosen} is the simplest model whose RMS fit residual is within "
                  f"{AUTO_RESIDUAL_FACTOR:g} x the best ({rest}, relative to the amplitude "
                  f"{a:.4g})")
    else:
        chosen = key
        reason = f"{key} was asked for (--model {key})"
    m, rms, shift, cyc, closed, align = fits[chosen]
    method = {"fopdt": "exact FOPDT relay cycle (closed form), least-squares waveform fit",
              "ifopdt": "exact IFOPDT relay cycle (closed form), least-squares waveform fit",
              "sopdt": "the toolkit's exact delayed relay cycle, least-squares waveform "
                       "fit"}[chosen]
    if analysis.relay.three_position:
        method = (f"the toolkit's exact delayed three-position relay cycle (pulse train) of "
                  f"the {chosen.upper()} model, least-squares waveform fit of the model and "
                  f"the dead zone")
    return Identification(model=m, method=method, fit_residual=rms,
                          fit_residual_relative=rms / a, time_shift_s=shift,
                          candidates=cands, reason=reason, closed_form=closed, cycle=cyc,
                          alignment=align)
