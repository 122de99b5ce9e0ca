r"""Symmetric relay limit cycles: waveforms, validity checks and orbital stability.

A crossing of the Tsypkin locus (:mod:`.crossings`) fixes the frequency of a candidate
symmetric oscillation.  Here the candidate is built explicitly.  The relay output is
``r = +1`` on ``(0, h)`` and ``-1`` on ``(h, 2h)``, with ``h = T/2``, so ``w = -d r``.

* **Exact waveform.** With ``w = -d`` on ``(0, h)``,
  ``x(t) = e^{At} x0 - d Gamma(t) B`` and ``x(t + h) = -x(t)``.  The start is
  ``x0 = d (I + e^{Ah})^{-1} Gamma(h) B`` and ``Gamma(t) = int_0^t e^{As} ds``, taken
  from one exponential of the augmented matrix, so singular ``A`` is handled.
* **Harmonic waveform** (eq. 42):
  ``x(t) = -(4d/pi) sum_{k odd <= 2N-1} (1/k) Im[(ik omega I - A)^{-1} B e^{ik omega t}]``.

Validity, as in the paper's sect. 9 plus the checks it left out:

* ``simple``: ``y = C x`` stays above ``-eps`` on the open half period, so the relay
  switches once per half period.  Interior sign changes and dips are found on a grid
  fine enough for the fastest mode, each dip is refined by root-finding ``y'``, and the
  first zero of ``y`` itself (``first_sign_change_s``) by Newton on the exact flow.
* ``switch_direction_ok``: ``y'(0-) = C A x0 + d C B > 0``, so ``y`` really rises
  through ``+eps`` at the switch.
* ``sliding_at_switch``: eq. (32), ``|C A x0| < d C B`` with ``eps = 0``.  The margin is
  ``switch_margin = C A x0 - d C B``, which is ``q^T A x - q^T u`` for the castor and
  the slope ``y'(0+)`` just after the switch.

:func:`build_limit_cycles` does all the crossings of a loop at once in modal
coordinates (a diagonalisable ``A``, exact locus) and :func:`build_limit_cycle` one at a
time with matrix exponentials (any ``A``); they agree to rounding.

Orbital stability of a simple, non-sliding cycle: the Jacobian of the half-period
switching map is ``W = (I - v C / (C v)) e^{Ah}``, where ``v = -A x0 - d B`` is the
velocity just before the switch at ``h``.  By symmetry the full-period map has
Jacobian ``W^2``.  Its eigenvalues are the Floquet multipliers, apart from the
structural zero that comes from the section.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from .._protocol import html_table, json_ready
from . import linear
from ._numba import modal as _modal
from .crossings import LocusCrossing
from .kinds import analysis_for
from .roots import newton_bracketed
from .system import RelaySystem

__all__ = [
    "RelayCycle", "CYCLE_KEYS", "LimitCycle", "Waveforms", "symmetric_cycle",
    "symmetric_cycles", "build_limit_cycle", "build_limit_cycles", "symmetric_start",
    "exact_waveform",
    "harmonic_waveform", "half_period_jacobian", "half_period_map", "affine_flow",
]


def _real_omega(omega):
    """Reject a complex ``omega`` (numpy would silently drop its imaginary part)."""
    if isinstance(omega, complex) or np.iscomplexobj(omega):
        raise ValueError(f"omega must be real [rad/s], got the complex value {omega!r}")
    return omega


# ------------------------------------------------------------------------ flows
def affine_flow(A, b, x0, t):
    """Exact solution of ``x' = A x + b`` from ``x0`` at times ``t`` (scalar or 1-D):
    :func:`castor_tsypkin.relay.linear.affine_flow` (modal where the eigenvectors of
    ``A`` are well conditioned, else exponentials of ``[[A, b], [0, 0]]``).

    Parameters
    ----------
    A : array_like, shape (n, n)
        Mode matrix [1/s].
    b : array_like, shape (n,)
        Constant input.
    x0 : array_like, shape (n,)
        State at ``t = 0``.
    t : float or array_like of float
        Time [s].

    Returns
    -------
    ndarray
        Shape ``(n,)`` for a scalar ``t``, ``(len(t), n)`` otherwise.
    """
    return linear.affine_flow(A, b, x0, t)


@lru_cache(maxsize=256)
def system_propagator(rs: RelaySystem) -> linear.Propagator:
    """The :class:`~castor_tsypkin.relay.linear.Propagator` of ``rs.A``, built once per
    system from its eigendecomposition (cached per system object)."""
    return linear.Propagator(rs.A, rs.eigendecomposition)


def symmetric_start(rs: RelaySystem, omega):
    """``x0 = d (I + e^{Ah})^{-1} Gamma(h) B``, the state at the upward switch of the
    symmetric cycle at ``omega`` (``h = pi / omega``).

    Parameters
    ----------
    rs : RelaySystem
        The loop.
    omega : float
        Cycle frequency [rad/s].

    Returns
    -------
    x0 : ndarray
    E : ndarray
        ``e^{Ah}`` (needed by the stability formula).

    Raises
    ------
    ValueError
        For a complex ``omega``.
    """
    _real_omega(omega)
    n = rs.n_states
    h = np.pi / omega
    E, gam = linear.flow_map(rs.A, rs.B, h)
    x0 = rs.relay_height * np.linalg.solve(np.eye(n) + E, gam)
    return x0, E


def _grid_steps(rs: RelaySystem, h, min_steps=64):
    rho = float(np.max(np.abs(rs.eigenvalues))) if rs.n_states else 0.0
    # 0.2 rad of the fastest mode per step: between two samples a mode turns by at most
    # 0.2 rad, so y' has at most one zero per step unless modes beat on a finer scale
    return int(max(min_steps, np.ceil(h * rho / 0.2)))


def _half_period_samples(rs: RelaySystem, x0, h, steps):
    """Exact states at ``t_k = k h / steps`` (k = 0..steps) under ``w = -d``."""
    ts = np.linspace(0.0, h, steps + 1)
    return ts, affine_flow(rs.A, -rs.relay_height * rs.B, x0, ts)


@dataclass(frozen=True)
class Waveforms:
    """Periodic waveforms over one period.

    Attributes
    ----------
    t : ndarray
        Times in s, from 0 (upward switch) to one period.
    x : ndarray, shape (len(t), n)
        States.
    y : ndarray
        Relay input ``y = C x`` (``sigma`` for the castor).
    w : ndarray
        Relay output ``w`` (``-d`` on the first half period, ``+d`` on the second; for a
        :class:`~castor_tsypkin.relay.delay.DelayedLimitCycle` the plant input, the
        relay output ``tau`` later).
    method : str
        ``"exact"`` or ``"harmonic N"``.
    state_names : tuple of str
    plant_input : ndarray or None
        The plant input ``w(t - tau)`` where it differs from ``w`` (the pulse-train
        cycles of a delayed loop give ``w`` as the relay output and this as the delayed
        one), else ``None``.
    """

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    w: np.ndarray
    method: str
    state_names: tuple = ()
    plant_input: np.ndarray | None = None

    def state(self, name):
        """Waveform of the state called ``name``."""
        return self.x[:, list(self.state_names).index(name)]

    def _names(self):
        return list(self.state_names) or [f"x{i + 1}" for i in range(self.x.shape[1])]

    def to_dict(self) -> dict:
        """JSON-ready samples: ``t_s``, ``y``, ``w``, ``states`` (one list per state name)
        and ``method``."""
        return json_ready({"method": self.method, "t_s": self.t, "y": self.y, "w": self.w,
                           "states": {n: self.x[:, i] for i, n in enumerate(self._names())}})

    def plot(self, ax=None, **kwargs):
        """Plot the waveforms; see :func:`castor_tsypkin.plotting.orbit_plot.waveforms_plot`.

        Returns
        -------
        PlotResult
        """
        from ..plotting.orbit_plot import waveforms_plot

        return waveforms_plot(self, ax=ax, **kwargs)

    def __str__(self):
        period = float(self.t[-1] - self.t[0]) if self.t.size else 0.0
        peaks = ", ".join(f"{n} {np.max(np.abs(self.x[:, i])):.4g}"
                          for i, n in enumerate(self._names()))
        return (f"Waveforms ({self.method}): {self.t.size} samples over {period:.6g} s; "
                f"max |y| {np.max(np.abs(self.y)):.4g}; max |x|: {peaks}")

    def _repr_html_(self):
        rows = [("method", self.method), ("samples", int(self.t.size)),
                ("period [s]", float(self.t[-1] - self.t[0])),
                ("max |y| (samples)", float(np.max(np.abs(self.y))))]
        rows += [(f"max |{n}| (samples)", float(np.max(np.abs(self.x[:, i]))))
                 for i, n in enumerate(self._names())]
        return html_table("Waveforms", rows)


def exact_waveform(rs: RelaySystem, omega, n_points=401, x0=None):
    """Exact periodic waveforms of the symmetric cycle at ``omega``, sampled uniformly
    over one period from the upward switch.

    Parameters
    ----------
    rs : RelaySystem
        The loop.
    omega : float
        Cycle frequency [rad/s].
    n_points : int, optional
        Number of samples over the period (both ends included).
    x0 : array_like, optional
        State at the upward switch; default :func:`symmetric_start`.

    Returns
    -------
    Waveforms
        ``method`` ``"exact"``; ``w`` is ``-d`` on the first half period, ``+d`` on
        the second.

    Raises
    ------
    ValueError
        For a complex ``omega``.
    """
    _real_omega(omega)
    h = np.pi / omega
    if x0 is None:
        x0, _ = symmetric_start(rs, omega)
    prop = system_propagator(rs)
    if prop.modal:
        # compiled (tested against the numpy oracle tests/oracles/numpy_cycles.py)
        t, X, y, w = _modal.symmetric_waveform(
            int(n_points), float(h), np.asarray(x0, float), *prop.compiled_modes,
            -rs.relay_height * np.asarray(rs.B, float), np.asarray(rs.C, float),
            float(rs.relay_height))
        return Waveforms(t, X, y, w, "exact", rs.state_names)
    t = np.linspace(0.0, 2 * h, int(n_points))
    first = t < h
    b = -rs.relay_height * np.asarray(rs.B, float)
    # two uniform grids (powers of one exponential each)
    X = np.empty((t.size, rs.n_states))
    X[first] = prop.affine(x0, b, t[first])
    X[~first] = -prop.affine(x0, b, t[~first] - h)
    w = np.where(first, -rs.relay_height, rs.relay_height)
    return Waveforms(t, X, X @ rs.C, w, "exact", rs.state_names)


def harmonic_waveform(rs: RelaySystem, omega, harmonics, n_points=401):
    """Waveforms from the harmonic sums (42) with ``N`` odd harmonics.

    The harmonic state vectors ``(ik omega I - A)^{-1} B`` come from one eigen-solve;
    the sum is accumulated over blocks of harmonics, so memory stays bounded for
    large ``N``.

    Parameters
    ----------
    rs : RelaySystem
        The loop.
    omega : float
        Cycle frequency [rad/s].
    harmonics : int
        ``N``: the harmonics ``k = 1, 3, ..., 2N - 1`` are summed.
    n_points : int, optional
        Number of samples over the period.

    Returns
    -------
    Waveforms
        ``method`` ``"harmonic N"``.

    Raises
    ------
    ValueError
        For a complex ``omega``.
    """
    _real_omega(omega)
    N = int(harmonics)
    k = np.arange(1, 2 * N, 2, dtype=float)
    V = _harmonic_vectors(rs, omega, k)
    h = np.pi / omega
    t = np.linspace(0.0, 2 * h, int(n_points))
    X = np.zeros((t.size, rs.n_states))
    block = max(1, 2_000_000 // max(t.size, 1))
    for start in range(0, k.size, block):
        kk = k[start:start + block]
        phase = np.exp(1j * np.multiply.outer(t, kk) * omega)  # (T, K)
        X += np.imag(phase @ (V[start:start + block] / kk[:, None]))
    X *= -(4 * rs.relay_height / np.pi)
    w = np.where(t < h, -rs.relay_height, rs.relay_height)
    return Waveforms(t, X, X @ rs.C, w, f"harmonic {N}", rs.state_names)


def _harmonic_vectors(rs: RelaySystem, omega, k):
    """``(i k omega I - A)^{-1} B`` for every harmonic ``k`` (rows)."""
    n = rs.n_states
    lam, Vm = np.linalg.eig(rs.A)
    if np.isfinite(np.linalg.cond(Vm)) and np.linalg.cond(Vm) < 1e7:
        cb = np.linalg.solve(Vm, rs.B.astype(complex))
        return (cb[None, :] / (1j * omega * k[:, None] - lam[None, :])) @ Vm.T
    eye = np.eye(n)
    return np.array([np.linalg.solve(1j * kk * omega * eye - rs.A, rs.B) for kk in k])


def _harmonic_start(rs: RelaySystem, omega, harmonics):
    """State at t = 0 from the harmonic sums (the Fourier series converges there)."""
    k = np.arange(1, 2 * int(harmonics), 2, dtype=float)
    V = _harmonic_vectors(rs, omega, k)
    return -(4 * rs.relay_height / np.pi) * np.imag(V / k[:, None]).sum(axis=0)


# ---------------------------------------------------------------- stability
def half_period_jacobian(rs: RelaySystem, omega, x0=None, E=None):
    """``W = (I - v C/(C v)) e^{Ah}``, the Jacobian of the half-period switching map,
    with ``v = -A x0 - d B`` the velocity just before the switch.

    Parameters
    ----------
    rs : RelaySystem
        The loop.
    omega : float
        Cycle frequency [rad/s].
    x0, E : ndarray, optional
        The start state and ``e^{Ah}`` (:func:`symmetric_start`), if known (both are
        needed, else both are recomputed).

    Returns
    -------
    ndarray, shape (n, n)

    Raises
    ------
    ValueError
        For a complex ``omega``.
    """
    _real_omega(omega)
    if x0 is None or E is None:
        x0, E = symmetric_start(rs, omega)
    v = -rs.A @ x0 - rs.relay_height * rs.B
    Cv = float(rs.C @ v)
    P = np.eye(rs.n_states) - np.outer(v, rs.C) / Cv
    return P @ E


def half_period_map(rs: RelaySystem, x, h_guess):
    """The exact half-period map: flow with ``w = -d`` from ``x`` (on ``y = +eps``) to
    the next downward crossing of ``y = -eps`` near ``h_guess``, then negate.

    Used to check :func:`half_period_jacobian` by finite differences.  The crossing is
    looked for in ``[0.7, 1.3] h_guess`` (61 samples, then Brent).

    Parameters
    ----------
    rs : RelaySystem
        The loop.
    x : array_like, shape (n,)
        State on ``y = +eps``.
    h_guess : float
        Expected half period [s].

    Returns
    -------
    x_next : ndarray
        The negated state at the crossing.
    t : float
        The time of the crossing [s].

    Raises
    ------
    RuntimeError
        If no downward crossing lies near ``h_guess``.
    """
    from scipy.optimize import brentq  # here: scipy.optimize costs ~0.15 s to import

    b = -rs.relay_height * rs.B
    eps = rs.hysteresis

    def g(t):
        return float(rs.C @ affine_flow(rs.A, b, x, t)) + eps

    a, c = 0.7 * h_guess, 1.3 * h_guess
    ts = np.linspace(a, c, 61)
    vals = [g(t) for t in ts]
    for i in range(60):
        if vals[i] > 0 >= vals[i + 1]:
            t = brentq(g, ts[i], ts[i + 1], xtol=1e-15 * h_guess, rtol=1e-15)
            return -affine_flow(rs.A, b, x, t), t
    raise RuntimeError("no downward crossing near the expected half period")


def _multipliers(W):
    ev = np.linalg.eigvals(W)
    full = np.sort(np.abs(ev) ** 2)
    return full[1:]  # drop the structural zero of the switching section


# ------------------------------------------------------------------ checks
def _zero_in_step(rs, x_k, w, level, sign, t_a, t_b, f_a, f_b, dt):
    """Root in ``[t_a, t_b]`` of ``sign*(y - level)`` along the exact flow from ``x_k``
    (the state at ``t_a``), where it falls from ``f_a > 0`` to ``f_b < 0``."""
    b = w * rs.B
    prop = system_propagator(rs)
    if prop.modal:
        fy = prop.scalar(x_k, b, rs.C)

        def f_and_d(s):
            v, d = fy(s)
            return sign * (v - level), sign * d
    else:
        x_of = prop.local(x_k, b)

        def f_and_d(s):
            x = x_of(s)
            return (sign * (float(rs.C @ x) - level),
                    sign * (float(rs.CA @ x) + rs.CB * w))
    return t_a + newton_bracketed(f_and_d, 0.0, t_b - t_a, f_a, f_b, 1e-14 * dt)


def _dips(rs, ts, X, w, level, sign):
    """First time in (0, h) where ``sign*(y - level)`` becomes <= 0, located exactly.

    Candidates: the first interior sample below ``-tol`` and every dip between samples
    (``f'`` from < 0 to > 0 inside a step, low enough to reach zero).  The zero itself is
    then found by Newton on the exact flow, in the step before the negative sample or
    between the step start and the dip's minimum; it is the step start when ``f`` is
    already at rounding level there (e.g. the switching instant itself).
    """
    y = X @ rs.C
    f = sign * (y - level)
    yd = sign * (X @ rs.CA + rs.CB * w)  # derivative of f
    scale = max(np.max(np.abs(y)), abs(level), 1e-300)
    tol = 1e-10 * scale
    dt = ts[1] - ts[0]
    b = w * rs.B
    found = []
    # interior samples (exclude both switching instants)
    neg = np.flatnonzero(f[1:-1] < -tol)
    if neg.size:
        k = 1 + int(neg[0])
        if f[k - 1] > tol:
            found.append(_zero_in_step(rs, X[k - 1], w, level, sign, ts[k - 1], ts[k],
                                       f[k - 1], f[k], dt))
        else:
            found.append(float(ts[k - 1]))
    # a dip between samples: f' goes from < 0 to > 0 inside a step, and the step's
    # samples are low enough for the dip to reach zero (the dip below the lower sample
    # is at most |f'| dt / 2 for a step this short)
    cand = np.flatnonzero((yd[:-1] < 0) & (yd[1:] > 0)
                          & (np.minimum(f[:-1], f[1:]) <= 0.5 * dt * np.maximum(
                              np.abs(yd[:-1]), np.abs(yd[1:])) + tol))
    for k in cand:
        if found and ts[k] >= found[0]:
            break
        s, xs = linear.refine_stationary(rs.A, b, X[k], dt, rs.CA, rs.CB * w, X[k + 1])
        tm = ts[k] + s
        if tm <= ts[0] + 1e-9 * dt or tm >= ts[-1] - 1e-9 * dt:
            continue
        f_min = sign * (float(rs.C @ xs) - level)
        if f_min < -tol:
            if f[k] > tol:
                found.append(_zero_in_step(rs, X[k], w, level, sign, ts[k], tm, f[k],
                                           f_min, dt))
            else:
                found.append(float(ts[k]))
            break
    return min(found) if found else None


def _extreme_abs(rs, ts, X, w, row, drow, dconst):
    """max |row . x(t)| over samples, refined at interior extrema of ``row . x``."""
    vals = X @ row
    der = X @ drow + dconst
    av = np.abs(vals)
    best = float(np.max(av))
    dt = ts[1] - ts[0]
    b = w * rs.B
    # only extrema whose neighbouring samples come close to the sampled maximum can beat
    # it: between samples |row.x| exceeds the larger sample by at most |der| dt / 2
    slack = 0.5 * dt * np.maximum(np.abs(der[:-1]), np.abs(der[1:]))
    cand = np.flatnonzero((np.sign(der[:-1]) * np.sign(der[1:]) < 0)
                          & (np.maximum(av[:-1], av[1:]) + slack >= best))
    for k in cand:
        _, xs = linear.refine_stationary(rs.A, b, X[k], dt, drow, dconst, X[k + 1])
        best = max(best, abs(float(row @ xs)))
    return best


#: the keys of every cycle's :meth:`RelayCycle.to_dict`, in order (the display amplitude
#: keys of the loop, e.g. the castor's ``amplitude_deg``, follow ``amplitude_output``)
CYCLE_KEYS = (
    "shape", "frequency_hz", "omega_rad_s", "period_s", "delay_s", "re_F", "bound",
    "amplitude_output", "amplitude_deg", "delta_amplitude_m", "tsypkin_stable", "simple",
    "first_sign_change_s", "switch_direction_ok", "sliding_at_switch", "switch_margin",
    "pending_switches", "input_switch_s", "high_time_s", "low_time_s", "pulse_width_s",
    "mean_output", "mean_relay_output", "equivalent_gain", "multipliers",
    "orbitally_stable", "valid", "sliding_orbit", "unstable_sliding_orbit", "notes")


class RelayCycle:
    """The interface every exact cycle of a relay loop meets.

    :class:`LimitCycle` (the symmetric two-position cycle at a locus crossing),
    :class:`~castor_tsypkin.relay.delay.DelayedLimitCycle` (the same with a dead time)
    and :class:`~castor_tsypkin.relay.pulses.PulseCycle` (every other relay shape) carry
    ``system``, ``x0`` (the state at ``t = 0``), ``period_s``, ``frequency_hz``,
    ``omega``, ``amplitude_output``, ``simple``, ``first_sign_change_s``,
    ``switch_direction_ok``, ``sliding_at_switch``, ``switch_margin``, ``multipliers``,
    ``orbitally_stable``, ``valid``, ``notes`` and ``waveforms()``; the rest has
    defaults here (and ``pending_switches`` 0, ``input_switch_s`` 0, ``sliding_orbit``
    and ``unstable_sliding_orbit`` ``None`` where a cycle has no such attribute).
    :meth:`to_dict` gives every cycle the same keys (:data:`CYCLE_KEYS`), ``None`` where
    a quantity is not defined for the cycle.
    """

    __slots__ = ()

    def _crossing_value(self, name):
        crossing = getattr(self, "crossing", None)
        return None if crossing is None else getattr(crossing, name)

    @property
    def re_F(self):
        """Re F at the locus crossing (``None`` for a cycle not built at one)."""
        return self._crossing_value("re_F")

    @property
    def tsypkin_stable(self):
        """Condition (47) at the locus crossing (``None`` for a cycle not built at one)."""
        return self._crossing_value("tsypkin_stable")

    @property
    def bound(self):
        """The bound ``lambda`` of (46) at the locus crossing, or ``None``."""
        return self._crossing_value("bound")

    @property
    def shape(self) -> str:
        """The relay shape of the loop (:data:`~castor_tsypkin.relay.kinds.SHAPES`)."""
        from .kinds import loop_kind

        return loop_kind(self.system).shape

    @property
    def delay_s(self) -> float:
        """Dead time of the loop [s]."""
        return float(self.system.delay)

    @property
    def high_time_s(self):
        """Time per period at the ``high`` level [s] (two-position relays; half the
        period of a symmetric cycle)."""
        return None if self.system.relay.three_position else 0.5 * self.period_s

    @property
    def low_time_s(self):
        """Time per period at the ``low`` level [s] (two-position relays; half the
        period of a symmetric cycle)."""
        return None if self.system.relay.three_position else 0.5 * self.period_s

    @property
    def pulse_width_s(self):
        """Width of one output pulse [s] (three-position relays)."""
        return None

    @property
    def mean_output(self):
        """Time average of the relay input's plant output ``y`` over a period."""
        return 0.0

    @property
    def mean_relay_output(self):
        """Time average of the relay output ``w`` over a period."""
        return 0.0

    @property
    def equivalent_gain(self):
        """Boiko's equivalent gain ``k_n = -1/(2 Re J(Omega))`` of a symmetric
        two-position cycle (:func:`~castor_tsypkin.relay.lprs.equivalent_gain`): how the
        mean relay output follows a slow mean relay input; ``None`` for the other shapes,
        where Boiko's LPRS is not defined."""
        from .kinds import loop_kind

        if loop_kind(self.system).shape != "two_position":
            return None
        from .lprs import equivalent_gain

        return equivalent_gain(self.system, self.omega)

    def display_amplitudes(self) -> dict:
        """The amplitudes of the system's ``display`` states in their display units:
        ``amplitude_<unit>`` for the first, ``<name>_amplitude_<unit>`` for the others."""
        out = {}
        for i, (nm, (unit, factor)) in enumerate(self.system.display.items()):
            # factor * x as np.degrees rounds it (castor numbers bit-identical)
            out[f"{'' if i == 0 else nm + '_'}amplitude_{unit}"] = float(
                factor * self.state_amplitude(nm))
        return out

    def to_dict(self) -> dict:
        """JSON-ready record (one of the ``limit_cycles`` of ``predict --json``): the keys
        :data:`CYCLE_KEYS` (and the display amplitudes of the loop), ``None`` where a
        quantity is not defined for this cycle (``re_F``, ``bound`` and
        ``tsypkin_stable`` of a cycle not found at a locus crossing; ``pulse_width_s``
        of a two-position relay; ``multipliers`` and ``orbitally_stable`` of a cycle
        that is not valid)."""
        d = {"shape": self.shape, "frequency_hz": self.frequency_hz,
             "omega_rad_s": self.omega, "period_s": self.period_s, "delay_s": self.delay_s,
             "re_F": self.re_F, "bound": self.bound,
             "amplitude_output": self.amplitude_output, "amplitude_deg": None,
             "delta_amplitude_m": None}
        d.update(self.display_amplitudes())
        d.update({
            "tsypkin_stable": self.tsypkin_stable, "simple": self.simple,
            "first_sign_change_s": getattr(self, "first_sign_change_s", None),
            "switch_direction_ok": self.switch_direction_ok,
            "sliding_at_switch": self.sliding_at_switch, "switch_margin": self.switch_margin,
            "pending_switches": getattr(self, "pending_switches", 0),
            "input_switch_s": getattr(self, "input_switch_s", 0.0),
            "high_time_s": self.high_time_s, "low_time_s": self.low_time_s,
            "pulse_width_s": self.pulse_width_s, "mean_output": self.mean_output,
            "mean_relay_output": self.mean_relay_output,
            "equivalent_gain": self.equivalent_gain,
            "multipliers": None if self.multipliers is None else
            [float(m) for m in self.multipliers],
            "orbitally_stable": self.orbitally_stable, "valid": self.valid,
            "sliding_orbit": None, "unstable_sliding_orbit": None,
            "notes": list(self.notes)})
        for key in ("sliding_orbit", "unstable_sliding_orbit"):
            orb = getattr(self, key, None)
            if orb is not None:
                d[key] = orb.to_dict()
                for nm in ("amplitude_deg", "mean_deg", "peak_deg"):  # the JSON contract:
                    d[key].setdefault(nm, None)                        # null for a --tf loop
        d.update(self._extra_dict())
        return json_ready(d)

    def _extra_dict(self) -> dict:
        """Keys a kind of cycle adds to :meth:`to_dict`."""
        return {}

    def plot(self, ax=None, **kwargs):
        """Plot the waveforms; see :func:`castor_tsypkin.plotting.cycle_plot.limit_cycle_plot`.

        Returns
        -------
        PlotResult
        """
        from ..plotting.cycle_plot import limit_cycle_plot

        return limit_cycle_plot(self, ax=ax, **kwargs)

    @property
    def switch_slope(self) -> float:
        """``y'`` just before the upward switch at ``t = 0`` (units of y per s): the
        relay input's slope as it reaches its threshold.  The switch is transversal
        where this is not at rounding level."""
        x0 = np.asarray(self.x0, dtype=float)
        rs = self.system
        return float(rs.CA @ x0 + self.input_before_switch * rs.CB)

    @property
    def input_before_switch(self) -> float:
        """The plant input ``w`` just before the upward switch (``+d`` without delay: the
        relay output is ``-1`` on the half period before it)."""
        return float(self.system.relay_height)

    def multipliers_text(self) -> str:
        """The multipliers for ``__str__``: ``-`` where there are none."""
        return ("-" if self.multipliers is None
                else ", ".join(f"{m:.4g}" for m in self.multipliers))


_CrossingCycle = RelayCycle


@dataclass(eq=False)
class LimitCycle(RelayCycle):
    """A symmetric limit cycle predicted at a crossing of the Tsypkin locus.

    Attributes
    ----------
    system : RelaySystem
        The loop.
    crossing : LocusCrossing
        The locus crossing it was built from.
    omega, frequency_hz, period_s, re_F, tsypkin_stable, harmonics
        Copied from :attr:`crossing` (rad/s, Hz, s, -, (47), locus used).
    x0 : ndarray
        State at the upward switch ``t = 0`` (exact flow, or harmonic sums for a
        truncated locus).
    amplitude_output : float
        ``max |y|`` over the period (relay input; ``sigma`` for the castor).
    state_amplitudes : ndarray
        ``max |x_i|`` over the period for every state (computed on first use, exact).
    simple : bool
        The relay input keeps its sign inside each half period.
    first_sign_change_s : float or None
        Time after the upward switch of the first interior sign change when not simple.
    switch_direction_ok : bool
        ``y'(0-) > 0``: the relay input rises through the threshold at the switch.
    sliding_at_switch : bool
        Eq. (32) holds at the switch: sliding motion starts there.
    switch_margin : float
        ``C A x0 - d C B`` (``q^T A x - q^T u``); negative means sliding starts.
    multipliers : ndarray or None
        Floquet multipliers of the full period (absolute values, ascending, the
        structural zero removed) for a simple, non-sliding cycle; else ``None``.
    orbitally_stable : bool or None
        All multipliers inside the unit circle; ``None`` where multipliers are.
    sliding_orbit, unstable_sliding_orbit : PeriodicOrbit or None
        Filled in by :func:`castor_tsypkin.relay.orbits.attach_sliding_orbits`.
    """

    system: RelaySystem
    crossing: LocusCrossing
    x0: np.ndarray
    amplitude_output: float
    _amplitude_source: object = field(repr=False)
    simple: bool = False
    first_sign_change_s: float | None = None
    switch_direction_ok: bool = False
    sliding_at_switch: bool = False
    switch_margin: float = float("nan")
    multipliers: np.ndarray | None = None
    orbitally_stable: bool | None = None
    sliding_orbit: object | None = None
    unstable_sliding_orbit: object | None = None
    notes: list = field(default_factory=list)

    # convenience copies of the crossing
    @property
    def omega(self):
        """Angular frequency in rad/s."""
        return self.crossing.omega

    @property
    def frequency_hz(self):
        """Frequency in Hz."""
        return self.crossing.frequency_hz

    @property
    def period_s(self):
        """Period in s."""
        return self.crossing.period_s

    @property
    def harmonics(self):
        """Locus used for the crossing (``"exact"`` or N)."""
        return self.crossing.harmonics

    @property
    def valid(self):
        """Simple, right switch direction and no sliding: the symmetric cycle exists."""
        return bool(self.simple and self.switch_direction_ok and not self.sliding_at_switch)

    def _amplitude(self, i):
        cache = self.__dict__.setdefault("_amp_cache", {})
        if i not in cache:
            src = self._amplitude_source
            if isinstance(src, np.ndarray):          # harmonic sums: precomputed
                cache[i] = float(src[i])
            else:                                     # exact: refine on the samples
                rs = self.system
                ts, X, w = src
                cache[i] = _extreme_abs(rs, ts, X, w, np.eye(rs.n_states)[i], rs.A[i],
                                        w * rs.B[i])
        return cache[i]

    def state_amplitude(self, name):
        """``max |x_name|`` over the period (exact for the exact locus)."""
        return self._amplitude(list(self.system.state_names).index(name))

    @property
    def state_amplitudes(self):
        """``max |x_i|`` over the period for every state."""
        return np.array([self._amplitude(i) for i in range(self.system.n_states)])

    def waveforms(self, n_points=401, method=None):
        """Waveforms over one period.

        Parameters
        ----------
        n_points : int
            Number of samples over the period, at least 2 (the first at the upward
            switch, the last one period later).
        method : {"exact", "harmonic"} or None
            ``None`` uses the harmonic sums for a truncated locus, the exact flow otherwise.
        """
        try:
            count = int(n_points)
        except (TypeError, ValueError):
            count = None
        if count is None or count != n_points or count < 2:
            raise ValueError(f"n_points must be an integer >= 2 (samples per period), got "
                             f"{n_points!r}")
        if method is None:
            method = "exact" if self.harmonics == "exact" else "harmonic"
        if method == "exact":
            # the exact start when the cycle has it (exact locus), else recomputed
            x0 = self.x0 if self.harmonics == "exact" else None
            return exact_waveform(self.system, self.omega, n_points, x0=x0)
        if method == "harmonic":
            N = 1000 if self.harmonics == "exact" else self.harmonics
            return harmonic_waveform(self.system, self.omega, N, n_points)
        raise ValueError(f"method must be 'exact' or 'harmonic', got {method!r}")

    def _repr_html_(self):
        d = self.to_dict()
        rows = [("frequency [Hz]", d["frequency_hz"]), ("Re F", d["re_F"]),
                ("bound (46)", d["bound"]), ("max |y|", d["amplitude_output"])]
        if d["amplitude_deg"] is not None:
            rows += [("theta amplitude [deg]", d["amplitude_deg"]),
                     ("delta amplitude [m]", d["delta_amplitude_m"])]
        rows += [("(47) Tsypkin-stable", d["tsypkin_stable"]), ("simple", d["simple"]),
                 ("switch direction ok", d["switch_direction_ok"]),
                 ("sliding at switch (32)", d["sliding_at_switch"]),
                 ("switch margin", d["switch_margin"]), ("multipliers", d["multipliers"]),
                 ("orbitally stable", d["orbitally_stable"])]
        for key in ("sliding_orbit", "unstable_sliding_orbit"):
            orb = getattr(self, key)
            if orb is not None:
                rows.append((key.replace("_", " "), orb.summary()))
        return html_table(f"LimitCycle of {self.system.name or 'relay loop'}", rows,
                          notes=self.notes)

    def __str__(self):
        mult = self.multipliers_text()
        return (f"{self.frequency_hz:9.4f} Hz  |y|max={self.amplitude_output:.4g}  "
                f"(47) {'stable' if self.tsypkin_stable else 'unstable'}  "
                f"simple={self.simple} sliding={self.sliding_at_switch} "
                f"margin={self.switch_margin:+.4g}  multipliers=[{mult}]")


def build_limit_cycle(rs: RelaySystem, crossing: LocusCrossing) -> "RelayCycle":
    """Waveform, checks and stability of the symmetric cycle at ``crossing``, built one
    at a time (the cycle builder of the loop's kind,
    :func:`~castor_tsypkin.relay.kinds.analysis_for`: a :class:`LimitCycle`, or a
    :class:`~castor_tsypkin.relay.delay.DelayedLimitCycle` for a loop with delay).

    Parameters
    ----------
    rs : RelaySystem
    crossing : LocusCrossing

    Returns
    -------
    RelayCycle
    """
    return analysis_for(rs).cycles(rs, [crossing], batched=False)[0]


def symmetric_cycle(rs: RelaySystem, crossing: LocusCrossing) -> LimitCycle:
    """:func:`build_limit_cycle` of a delay-free loop (matrix exponentials, any ``A``).

    Parameters
    ----------
    rs : RelaySystem
    crossing : LocusCrossing

    Returns
    -------
    LimitCycle
    """
    omega = crossing.omega
    h = np.pi / omega
    d = rs.relay_height
    eps = rs.hysteresis
    N = crossing.harmonics
    x0_exact, E = symmetric_start(rs, omega)
    if N == "exact":
        x0 = x0_exact
        steps = _grid_steps(rs, h)
        ts, X = _half_period_samples(rs, x0, h, steps)
        w = -d
        first = _dips(rs, ts, X, w, -eps, +1.0)
        amps = (ts, X, w)
        amp_y = _extreme_abs(rs, ts, X, w, rs.C, rs.CA, w * rs.CB)
    else:
        # the paper's method: everything from the harmonic sums with the locus' N
        x0 = _harmonic_start(rs, omega, N)
        # 16 samples per period of the highest harmonic, but at most ~2e7 terms in all:
        # beyond a few hundred harmonics the state waveforms (relative degree >= 1) are
        # smooth at the sampling scale and 801 samples resolve their peaks
        n_pts = int(min(max(801, 16 * (2 * N - 1) + 1), max(801, 2e7 // N)))
        wf = harmonic_waveform(rs, omega, N, n_points=n_pts)
        half = wf.t <= h
        yh = wf.y[half]
        scale = max(np.max(np.abs(wf.y)), 1e-300)
        interior = yh[1:-1] + eps
        bad = np.flatnonzero(interior < -1e-6 * scale)
        first = float(wf.t[half][1:-1][bad[0]]) if bad.size else None
        amps = np.max(np.abs(wf.x), axis=0)
        amp_y = float(np.max(np.abs(wf.y)))
    slope_before = float(rs.CA @ x0 + d * rs.CB)   # y'(0-)
    margin = float(rs.CA @ x0 - d * rs.CB)          # y'(0+)
    direction_ok = slope_before > 0
    sliding = bool(eps == 0 and rs.CB > 0 and abs(float(rs.CA @ x0)) < d * rs.CB)
    if sliding and first is None:
        first = 0.0  # y leaves the threshold on the wrong side right after the switch
    simple = first is None
    multipliers = None
    stable = None
    if simple and not sliding and direction_ok:
        W = half_period_jacobian(rs, omega, x0, E)
        multipliers = _multipliers(W)
        stable = bool(np.all(multipliers < 1.0))
    return LimitCycle(
        system=rs, crossing=crossing, x0=x0, amplitude_output=float(amp_y),
        _amplitude_source=amps, simple=bool(simple),
        first_sign_change_s=first, switch_direction_ok=bool(direction_ok),
        sliding_at_switch=sliding, switch_margin=margin, multipliers=multipliers,
        orbitally_stable=stable)


# ------------------------------------------------------------- batched build

def build_limit_cycles(rs: RelaySystem, crossings) -> list:
    """The cycles at many crossings (or candidates) of one loop: the cycle builder of the
    loop's kind (:func:`~castor_tsypkin.relay.kinds.analysis_for`).

    Parameters
    ----------
    rs : RelaySystem
    crossings : sequence
        The candidates of the loop's kind (locus crossings for the two-position relay).

    Returns
    -------
    list of RelayCycle
        In the order of ``crossings``.
    """
    return analysis_for(rs).cycles(rs, list(crossings))


def symmetric_cycles(rs: RelaySystem, crossings, batched=True) -> list:
    """:func:`symmetric_cycle` for many crossings of one delay-free loop, vectorised.

    For the exact locus on a diagonalisable ``A`` (eigenvector condition below 1e7)
    every crossing is handled in one pass of array operations in modal coordinates:

    * the start ``x0 = d V diag(tanh(lambda h/2)/lambda) V^-1 B`` (the closed form of
      ``d (I + e^{Ah})^-1 Gamma(h) B``);
    * exact samples of every state and of ``y`` on the same grid as the serial build
      (0.2 rad of the fastest mode per step, at least 64 steps per half period);
    * the one-switch check, where every interior sign change of ``y`` and every dip of
      ``y`` between samples is located by safeguarded Newton on the exact modal
      expression (the same candidates as the serial :func:`_dips`);
    * the peak ``|x_i|`` and ``|y|``, refined at every interior stationary point whose
      neighbouring samples can beat the sampled maximum (as :func:`_extreme_abs`);
    * ``W = (I - v C/(C v)) e^{Ah}`` and its eigenvalues for the valid cycles.

    The result equals the serial build to rounding (tested for every paper case).
    Other loops (defective ``A``, a truncated locus) use the serial build per crossing.

    Parameters
    ----------
    rs : RelaySystem
        The delay-free loop.
    crossings : iterable of LocusCrossing
        Its locus crossings.
    batched : bool, optional
        ``False`` builds each cycle on its own (:func:`symmetric_cycle`).

    Returns
    -------
    list of LimitCycle
        In the order of ``crossings``; the state amplitudes are already computed.
    """
    crossings = list(crossings)
    if not crossings:
        return []
    prop = system_propagator(rs)
    if not batched or not prop.modal or any(c.harmonics != "exact" for c in crossings):
        return [symmetric_cycle(rs, c) for c in crossings]
    n = rs.n_states
    d = rs.relay_height
    eps = rs.hysteresis
    lam, V, Vinv = prop.lam, prop.V, prop.Vinv
    omega = np.array([c.omega for c in crossings])
    m = omega.size
    h = np.pi / omega
    # compiled (tested against the numpy oracle tests/oracles/numpy_cycles.py)
    rho = float(np.abs(rs.eigenvalues).max())
    x0, first_change, best = _modal.build_core(
        omega, *prop.compiled_modes, np.asarray(rs.B, float), np.asarray(rs.C, float),
        float(d), float(eps), rho)
    # --- switch conditions and multipliers
    ca_x0 = x0 @ rs.CA
    slope_before = ca_x0 + d * rs.CB
    margin = ca_x0 - d * rs.CB
    direction_ok = slope_before > 0
    sliding = (eps == 0) & (rs.CB > 0) & (np.abs(ca_x0) < d * rs.CB)
    simple = np.isnan(first_change) & ~sliding
    first_change = np.where(sliding & np.isnan(first_change), 0.0, first_change)
    has_mult = simple & ~sliding & direction_ok
    mult = [None] * m
    stable = [None] * m
    if np.any(has_mult):
        mi = np.flatnonzero(has_mult)
        E = np.einsum("ij,mj,jk->mik", V, np.exp(np.multiply.outer(h[mi], lam)), Vinv).real
        vv = -x0[mi] @ rs.A.T - d * rs.B
        Cv = vv @ rs.C
        P = np.eye(n)[None] - vv[:, :, None] * rs.C[None, None, :] / Cv[:, None, None]
        ev = np.linalg.eigvals(P @ E)
        full = np.sort(np.abs(ev) ** 2, axis=1)[:, 1:]
        ok = (full < 1.0).all(axis=1).tolist()
        for j, i in enumerate(mi.tolist()):
            mult[i] = full[j]
            stable[i] = ok[j]
    out = []
    for i, c in enumerate(crossings):
        fc = first_change[i]
        out.append(LimitCycle(
            system=rs, crossing=c, x0=x0[i], amplitude_output=float(best[i, 0]),
            _amplitude_source=best[i, 1:].copy(), simple=bool(simple[i]),
            first_sign_change_s=None if np.isnan(fc) else float(fc),
            switch_direction_ok=bool(direction_ok[i]), sliding_at_switch=bool(sliding[i]),
            switch_margin=float(margin[i]), multipliers=mult[i], orbitally_stable=stable[i]))
    return out
