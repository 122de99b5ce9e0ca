r"""Numeric domains and cost estimates of the relay computations, in one place.

Every input of the package has a domain: the values for which the computation can give
a correct answer in double precision, in memory and in time.  The checks live here and
are called where the inputs meet (the :class:`~castor_tsypkin.relay.system.RelaySystem`
and the entry points of the analyses, and the CLI's parsers), so that the API and the
command line give the same one-line ``ValueError``, with the physical reason.

Domains
-------
* **order** of the loop: at most :data:`MAX_STATES` states (its ``n x n`` matrices are
  held several times; 5000 states: 200 MB each);
* **rates**: the entries of ``A`` at most :data:`MAX_RATE` [1/s] (their squares, in the
  exponentials and the locus derivatives, must stay finite), and so must the relay's
  own rate ``d |C B| / eps`` under hysteresis and the delay's ``1/tau``;
* **times**: a delay at most :data:`MAX_TIME_S`; a run no longer than :data:`MAX_GRID_STEPS`
  grid steps (beyond ``2^53`` steps, ``t + dt`` rounds to ``t``);
* **frequency bands** that double precision resolves for the loop
  (:func:`resolvable_band_hz`): within :data:`RESOLVE_RATIO` (``1/sqrt(eps)``) of the
  loop's own frequency scales, and, for a loop with a growing mode of rate ``g``, no
  half period ``1/(2 f)`` so long that ``e^{g/(2f)}`` overflows (``g / (2 f) <=``
  :data:`LN_MAX`);
* **pending switches** of a delayed cycle (``m = floor(tau/h)``, the dimension of its
  return map): at most :data:`MAX_PENDING`; the switches a delayed simulation keeps: at
  most :data:`MAX_DELAYED_EVENTS`.

Costs
-----
:func:`prediction_cost`, :func:`crossing_search_cost`, :func:`simulation_cost`,
:func:`delayed_prediction_cost` and :func:`continuation_cost` estimate, from the inputs
alone and before any work, the seconds a computation takes (one core of the 2-core
machine the constants were measured on, see :data:`SECONDS`).  They are estimates to a
factor of a few: enough to tell a second from an hour.  The CLI refuses a command whose
estimate exceeds its limit unless ``--force`` is given.
"""
from __future__ import annotations

import math
import sys
from dataclasses import dataclass

import numpy as np

__all__ = [
    "Cost", "MAX_STATES", "MAX_RATE", "MAX_TIME_S", "MAX_GRID_STEPS", "RESOLVE_RATIO",
    "LN_MAX", "MAX_PENDING", "MAX_DELAYED_EVENTS", "SECONDS", "check_order", "check_rates",
    "check_relay_rates", "check_delay_domain", "frequency_scales", "resolvable_band_hz",
    "check_band_for", "check_grid_steps", "crossing_search_cost", "prediction_cost",
    "simulation_cost", "delayed_prediction_cost", "continuation_cost", "check_time",
    "order_cost",
    "pending_switches", "describe_seconds", "check_delayed_run", "check_simulation_domain",
    "MAX_SWEEP_POINTS", "MAX_CONTINUATION_STEPS", "check_sweep_size", "check_continuation_steps",
]

#: most states a loop may have: its n x n matrices (A, the eigenvectors, the exponentials
#: of the kernels) are held several times over; 5000 states are 200 MB a matrix
MAX_STATES = 5000
#: largest rate [1/s] of a loop (entries of A, the relay rate d|CB|/eps, 1/tau): its
#: square, which the exponentials and the locus derivatives form, stays below 1e300
MAX_RATE = 1e150
#: longest time [s] accepted as a delay or a measured period (1/MAX_RATE to MAX_RATE)
MAX_TIME_S = 1e150
#: a run may have at most this many grid steps: beyond 2^53 ~ 9e15 steps the time
#: t + dt rounds back to t in double precision
MAX_GRID_STEPS = 2.0 ** 53
#: 1/sqrt(machine epsilon) ~ 6.7e7: a band end further than this from the loop's own
#: frequency scales carries no digit of the loop's dynamics (the locus is its
#: low- or high-frequency limit to rounding)
RESOLVE_RATIO = 1.0 / math.sqrt(np.finfo(float).eps)
#: ln of the largest double (709.78): e^x overflows above it
LN_MAX = math.log(sys.float_info.max)
#: most relay switches a delayed cycle may have pending (its return map has dimension
#: n + m; 10000: an 800 MB matrix, and an eigenvalue problem of hours)
MAX_PENDING = 10_000
#: most events (relay and input switches) a delayed simulation keeps: each is a piece
#: of the exact solution held in memory (~0.5 kB): 1e7 events are ~5 GB
MAX_DELAYED_EVENTS = 10_000_000

#: most grid points of a parameter study (a sweep): each keeps its records (~1 kB), so
#: 1e7 points are ~10 GB (and, at ~3 ms a point and core, about 4 h)
MAX_SWEEP_POINTS = 10_000_000
#: most continuation steps: a branch keeps up to 20 * steps points each way
MAX_CONTINUATION_STEPS = 1_000_000

#: measured unit costs [s] on the 2-core CI machine (AMD EPYC, shared: the load inflates
#: them by up to ten times, so they are set between the quiet and the loaded figures;
#: benchmarks/bench_costs.py prints each estimate beside the measured time):
#:
#: * ``eig``: eigendecomposition and condition number of an n x n matrix, per n^3
#:   (300 states: 0.09 s at load 3; 800 states: 25 s at load 10);
#: * ``grid``: one frequency of the exact crossing grid, per mode;
#: * ``harmonic``: one (frequency, harmonic) term of the truncated locus (python-control
#:   evaluation), per state;
#: * ``sample``: one sample of a cycle's half period (its one-switch check), per state^2;
#: * ``crossing``: the fixed cost of one crossing of a prediction (its cycle, checks,
#:   orbit search and census share; case 5 from 0.006 Hz, 1400 crossings: 2 s);
#: * ``step``/``event``: one grid step / one mode change of the Filippov simulation
#:   (case 5, 2000 s: 1e6 steps, 58 000 changes, 26 s);
#: * ``dstep``/``devent``: one grid step / one event of the delayed simulator (pure
#:   Python, one matrix exponential per event);
#: * ``dgrid``: one frequency of the delayed crossing grid; ``dcrossing``: the root
#:   search and build of one delayed cycle besides its return map (``eig`` of
#:   dimension n + m);
#: * ``point``: one point of a continued branch (the cycle, its tests and multipliers);
#:   ``dpoint``: one of a delayed loop (relay/delayed_continuation.py: its cycle built
#:   with matrix exponentials; 1/(p+1) e^{-0.5p}, 145 points: 10 s of CPU at load 5).
SECONDS = {"eig": 1e-8, "grid": 2e-7, "harmonic": 1e-6, "sample": 6e-9, "crossing": 1e-3,
           "step": 1e-6, "event": 4e-4, "dstep": 5e-6, "devent": 5e-4, "dgrid": 2e-5,
           "dcrossing": 5e-3, "point": 2e-3, "dpoint": 0.05}


@dataclass(frozen=True)
class Cost:
    """An estimated cost.

    Attributes
    ----------
    seconds : float
        Estimated wall time [s] (``inf`` when it overflows).
    detail : str
        What dominates it, for the one line the CLI prints (``"8077 cycles of up to
        2.5e5 samples each"``).
    """

    seconds: float
    detail: str

    def __add__(self, other):
        if other is None:
            return self
        parts = [p for p in (self.detail, other.detail) if p]
        main = self.detail if self.seconds >= other.seconds else other.detail
        return Cost(self.seconds + other.seconds, main if len(parts) > 1 else "".join(parts))

    def __str__(self):
        return f"about {describe_seconds(self.seconds)} ({self.detail})"


def describe_seconds(seconds) -> str:
    """A duration in the unit that reads best: s, min, h, days or years.

    Parameters
    ----------
    seconds : float
        Duration [s] (``inf`` reads "forever").

    Returns
    -------
    str

    Examples
    --------
    >>> describe_seconds(40), describe_seconds(720), describe_seconds(11160)
    ('40 s', '12 min', '3.1 h')
    >>> describe_seconds(7.3e11)
    '2.3e+04 years'
    """
    s = float(seconds)
    if not math.isfinite(s):
        return "forever (beyond the range of double precision)"
    if s < 120:
        return f"{s:.0f} s" if s >= 1 else f"{s:.2g} s"
    if s < 7200:
        return f"{s / 60:.0f} min"
    if s < 86400 * 3:
        return f"{s / 3600:.1f} h"
    days = s / 86400
    if days < 3650:
        return f"{days:.0f} days"
    return f"{days / 365.25:.2g} years"


def _g(x) -> str:
    return f"{x:.3g}"


# ------------------------------------------------------------------ the loop itself
def check_order(n, what="the loop"):
    """``ValueError`` when a loop of ``n`` states is beyond :data:`MAX_STATES` (checked
    before its matrices are allocated).

    Parameters
    ----------
    n : int
        Number of states of the loop.
    what : str, optional
        How the message names the loop.

    Raises
    ------
    ValueError
        If ``n > MAX_STATES``; the message gives the memory of one ``n x n`` matrix and
        the time of its eigendecomposition.

    Examples
    --------
    >>> check_order(4)
    >>> check_order(10 ** 6)
    Traceback (most recent call last):
    ...
    ValueError: the loop has 1000000 states, more than the 5000 a loop may have: ...
    """
    if n > MAX_STATES:
        gb = 8.0 * n * n / 1e9
        raise ValueError(f"{what} has {n} states, more than the {MAX_STATES} a loop may "
                         f"have: each of its {n} x {n} matrices takes {gb:.3g} GB and its "
                         f"eigendecomposition about {describe_seconds(SECONDS['eig'] * n ** 3)}")


def check_rates(A, what="A"):
    """``ValueError`` for entries of the state matrix beyond :data:`MAX_RATE` [1/s].

    Parameters
    ----------
    A : array_like
        State matrix [1/s] (may be empty).
    what : str, optional
        How the message names the matrix.

    Raises
    ------
    ValueError
        If the largest ``|A_ij|`` exceeds :data:`MAX_RATE`.
    """
    top = float(np.max(np.abs(A))) if np.size(A) else 0.0
    if top > MAX_RATE:
        raise ValueError(f"the loop's rates reach {top:.3g} 1/s (largest entry of {what}): "
                         f"they must stay below {MAX_RATE:g} 1/s so that their squares, "
                         f"in the exponentials and the locus derivatives, are finite in "
                         f"double precision; rescale the time unit")


#: smallest output scale ``d |B| |C|`` of a loop: below it the squares of its outputs
#: (energies, error norms) underflow double precision
MIN_LOOP_SCALE = 1e-150


def check_relay_rates(rs):
    """``ValueError`` for a relay rate ``d |C B| / eps`` (hysteresis ``eps > 0``) or a
    delay rate ``1/tau`` beyond :data:`MAX_RATE`, or an output scale ``d |B| |C|`` below
    :data:`MIN_LOOP_SCALE`.

    Parameters
    ----------
    rs : RelaySystem
        The loop; ``d`` is the smaller relay level magnitude ``min(high, -low)`` for the
        output scale and the larger one for the relay rate.

    Raises
    ------
    ValueError
        If ``d |B| |C| < MIN_LOOP_SCALE`` (``relay_height`` too small), if the relay rate
        exceeds :data:`MAX_RATE` (``hysteresis`` too small), or if the delay is outside
        its domain (:func:`check_delay_domain`).
    """
    gain = float(np.max(np.abs(rs.B)) * np.max(np.abs(rs.C)))
    d_min = min(rs.relay.high, -rs.relay.low)
    if not d_min * gain >= MIN_LOOP_SCALE:
        raise ValueError(f"relay_height must be at least {MIN_LOOP_SCALE / gain:.3g} for this "
                         f"loop (|B| |C| = {gain:.3g}), got {d_min:g} [units of w]: outputs "
                         f"of order d |B| |C| below {MIN_LOOP_SCALE:g} have squares that "
                         f"underflow double precision; rescale the units")
    eps = rs.relay.hysteresis
    if eps > 0 and rs.CB != 0:
        d = max(rs.relay.high, -rs.relay.low)
        rate = d * abs(rs.CB) / eps
        if not rate <= MAX_RATE:
            raise ValueError(f"hysteresis must be at least {d * abs(rs.CB) / MAX_RATE:.3g} "
                             f"(or 0) for this loop, got {eps:g} [units of y]: the relay "
                             f"switches about every eps/(d |C B|) = {eps / (d * abs(rs.CB)):.3g}"
                             f" s, a rate above {MAX_RATE:g} 1/s that double precision "
                             f"cannot follow")
    check_delay_domain(rs.delay)


def check_delay_domain(tau):
    """``ValueError`` for a delay outside ``[1/MAX_RATE, MAX_TIME_S]`` (0 is no delay).

    Parameters
    ----------
    tau : float
        Dead time [s].

    Raises
    ------
    ValueError
        If ``0 < tau < 1/MAX_RATE`` or ``tau > MAX_TIME_S``.
    """
    if tau == 0:
        return
    if tau < 1.0 / MAX_RATE:
        raise ValueError(f"delay must be 0 or at least {1 / MAX_RATE:g} s, got {tau:g} [s]: "
                         f"its rate 1/tau would exceed {MAX_RATE:g} 1/s, whose square is "
                         f"not finite in double precision")
    if tau > MAX_TIME_S:
        raise ValueError(f"delay must be at most {MAX_TIME_S:g} s, got {tau:g} [s]: the "
                         f"frequencies of its cycles, about 1/(2 tau), would fall below "
                         f"{1 / MAX_TIME_S:g} Hz, whose square is not a normal double")


def check_time(name, value, unit="s"):
    """``ValueError`` for a time beyond :data:`MAX_TIME_S` (an inverse problem's input or
    output).

    Parameters
    ----------
    name : str
        The parameter's name, for the message.
    value : float
        The time.
    unit : str, optional
        Its unit, for the message.

    Returns
    -------
    float
        ``value``, unchanged.

    Raises
    ------
    ValueError
        If ``|value| > MAX_TIME_S`` or ``value`` is NaN.

    Examples
    --------
    >>> check_time("period", 2.5)
    2.5
    """
    if not abs(value) <= MAX_TIME_S:
        raise ValueError(f"{name} must be at most {MAX_TIME_S:g} {unit}, got {value:g} "
                         f"[{unit}]: beyond it the rates 1/t of the computation fall below "
                         f"{1 / MAX_TIME_S:g} 1/{unit}, whose square is no normal double")
    return value


# ------------------------------------------------------------------ frequency domain
def _eig_magnitudes(rs):
    lam = rs.eigenvalues
    mags = np.abs(lam)
    top = float(np.max(mags)) if mags.size else 0.0
    return lam, mags[mags > 1e-12 * max(top, 1e-300)]


def frequency_scales(rs):
    """The loop's slowest and fastest frequency scales and the largest growth rate of its
    modes.

    The scales are the non-zero pole magnitudes; the fast one also covers the relay rate
    ``d |C B| / eps`` under hysteresis and ``1/tau`` for a delay (both widen the range
    either way).  A loop with every pole at the origin (``1/p^2``) has no time scale of
    its own: 1 rad/s is used (as :func:`~castor_tsypkin.relay.crossings.default_band_hz`
    does).

    Parameters
    ----------
    rs : RelaySystem
        The loop.

    Returns
    -------
    w_slow, w_fast : float
        Slowest and fastest frequency scale [rad/s].
    growth : float
        Largest real part of the poles [1/s], 0 if no mode grows (a real part at rounding
        level of ``w_fast``, an undamped pair, counts as no growth).
    """
    lam, mags = _eig_magnitudes(rs)
    if mags.size:
        slow, fast = float(np.min(mags)), float(np.max(mags))
    else:
        slow = fast = 1.0
    if rs.hysteresis > 0 and rs.CB != 0:
        rate = rs.relay_height * abs(rs.CB) / rs.hysteresis
        slow, fast = min(slow, rate), max(fast, rate)
    if rs.delay > 0:
        slow, fast = min(slow, 1.0 / rs.delay), max(fast, 1.0 / rs.delay)
    growth = float(np.max(lam.real)) if lam.size else 0.0
    # a growth at rounding level of the fastest mode (an undamped pair) is no growth
    if growth <= 1e-9 * max(fast, 1e-300):
        growth = 0.0
    return slow, fast, growth


def resolvable_band_hz(rs):
    """The frequencies double precision resolves for ``rs``.

    ``hi = RESOLVE_RATIO w_fast / (2 pi)``; ``lo`` is the larger of
    ``w_slow / (2 pi RESOLVE_RATIO)`` and, for a growing mode of rate ``g``,
    ``g / (2 LN_MAX)`` (the half period's growth ``e^{g h}`` stays finite).  See the module
    docstring and :func:`frequency_scales`.

    Parameters
    ----------
    rs : RelaySystem
        The loop.

    Returns
    -------
    (float, float)
        ``(lo, hi)`` [Hz].
    """
    return _resolvable(*rs.frequency_scales)


def _resolvable(slow, fast, growth):
    """:func:`resolvable_band_hz` from the loop's :func:`frequency_scales`."""
    lo = slow / (2 * np.pi * RESOLVE_RATIO)
    if growth > 0:
        lo = max(lo, growth / (2 * LN_MAX))
    return float(lo), float(fast * RESOLVE_RATIO / (2 * np.pi))


def check_band_for(rs, band_hz):
    """``check_band(band_hz)``, then ``ValueError`` if the band leaves
    :func:`resolvable_band_hz` of ``rs`` (the reason in the message).

    Parameters
    ----------
    rs : RelaySystem
        The loop.
    band_hz : (float, float)
        ``(fmin, fmax)`` [Hz].

    Returns
    -------
    (float, float)
        The band [Hz].

    Raises
    ------
    ValueError
        If the band is malformed (:func:`~castor_tsypkin.relay.crossings.check_band`),
        ``fmin`` is below the resolvable band, ``fmax`` above it, or, for a delayed loop,
        ``fmax`` puts more than :data:`MAX_PENDING` switches pending (``2 fmax tau``).
    """
    from .crossings import check_band

    lo, hi = check_band(band_hz)
    slow, fast, growth = rs.frequency_scales
    rlo, rhi = _resolvable(slow, fast, growth)
    if lo < rlo:
        if growth > 0 and rlo == growth / (2 * LN_MAX):
            why = (f"over the half period 1/(2 fmin) = {_g(0.5 / lo)} s its fastest growing "
                   f"mode (rate {_g(growth)} 1/s) grows by e^({_g(growth)} x {_g(0.5 / lo)})"
                   f", beyond the largest double (e^{LN_MAX:.1f})")
        else:
            why = (f"the half period 1/(2 fmin) spans more than {RESOLVE_RATIO:.2g} of the "
                   f"loop's slowest time scale (1/{_g(slow)} s), where its modes have "
                   f"decayed below rounding and the locus is constant to the last digit")
        raise ValueError(f"fmin must be at least {_g(rlo)} Hz for this loop, got fmin="
                         f"{lo:g} Hz: {why}")
    if rs.delay > 0:
        m = rs.delay * 2 * hi              # tau omega / pi, unrounded (may be inf)
        if m > MAX_PENDING:
            fm = MAX_PENDING / (2 * rs.delay)
            raise ValueError(f"fmax must be at most {_g(fm)} Hz for this delay, got fmax="
                             f"{hi:g} Hz: a cycle there has m = 2 fmax tau = {_g(m)} relay "
                             f"switches pending, and its return map (dimension n + m) is "
                             f"beyond the {MAX_PENDING} pending switches that fit in memory "
                             f"and time")
    if hi > rhi:
        raise ValueError(f"fmax must be at most {_g(rhi)} Hz for this loop, got fmax={hi:g} "
                         f"Hz: the half period 1/(2 fmax) is below 1/{RESOLVE_RATIO:.2g} of "
                         f"the loop's fastest time scale (1/{_g(fast)} s), where the locus "
                         f"terms that depend on the loop fall below the rounding of its "
                         f"leading one")
    return lo, hi


# ------------------------------------------------------------------ time domain
#: shortest run [s]: its output grid (a fraction 1e-6 of it) and its rates stay normal
MIN_DURATION_S = 1.0 / MAX_RATE


def check_grid_steps(duration, dt, what="duration"):
    """``ValueError`` for a run shorter than :data:`MIN_DURATION_S` or of more than
    :data:`MAX_GRID_STEPS` grid steps ``dt``.

    Parameters
    ----------
    duration : float
        Length of the run [s].
    dt : float
        Grid step [s].
    what : str, optional
        How the message names the duration (the parameter's name).

    Raises
    ------
    ValueError
        If ``duration < MIN_DURATION_S`` or ``duration / dt > MAX_GRID_STEPS``.
    """
    if duration < MIN_DURATION_S:
        raise ValueError(f"{what} must be at least {MIN_DURATION_S:g} s, got {duration:g} "
                         f"[s]: the grid of a shorter run (a fraction of it) and the rate "
                         f"1/{what} leave the normal range of double precision")
    steps = duration / dt
    if not steps <= MAX_GRID_STEPS:
        raise ValueError(f"{what} must be at most {_g(MAX_GRID_STEPS * dt)} s for this loop, "
                         f"got {duration:g} [s]: that is "
                         f"{_g(steps) if math.isfinite(steps) else 'more than 1e308'} steps of its grid "
                         f"dt = {_g(dt)} s, beyond 2^53, where t + dt rounds to t in double "
                         f"precision")


def check_delayed_run(rs, duration, dt):
    """``ValueError`` for a delayed simulation beyond its domain: more grid steps than
    :data:`MAX_GRID_STEPS`, or more events than fit in memory (up to two, a relay and an
    input switch, per ``tau`` of the run: :data:`MAX_DELAYED_EVENTS`).

    Parameters
    ----------
    rs : RelaySystem
        The delayed loop (``rs.delay > 0``).
    duration : float
        Length of the run [s].
    dt : float
        Grid step [s].

    Raises
    ------
    ValueError
        If the run has too many grid steps (:func:`check_grid_steps`) or too many events.
    """
    check_grid_steps(duration, dt)
    tau = rs.delay
    if tau <= 0:       # the event simulator of a delay-free loop: no pending switches
        return
    events = 2.0 * duration / tau
    if events > MAX_DELAYED_EVENTS:
        longest = MAX_DELAYED_EVENTS * tau / 2.0
        raise ValueError(f"duration must be at most {_g(longest)} s with the delay "
                         f"{tau:g} s, got {duration:g} [s]: the relay can switch about "
                         f"every tau, so the run would hold up to {_g(events)} switches, "
                         f"more than the {MAX_DELAYED_EVENTS:.0e} that fit in memory (each "
                         f"is a piece of the exact solution)")


def check_sweep_size(counts, what="the sweep"):
    """``ValueError`` when a grid of ``counts`` points per axis (checked before any
    array is allocated) exceeds :data:`MAX_SWEEP_POINTS`.

    Parameters
    ----------
    counts : iterable of int
        Number of points along each axis.
    what : str, optional
        How the message names the grid.

    Returns
    -------
    int
        The total number of points.

    Raises
    ------
    ValueError
        If the product of ``counts`` exceeds :data:`MAX_SWEEP_POINTS`.

    Examples
    --------
    >>> check_sweep_size([20, 30])
    600
    """
    total = 1.0
    for c in counts:
        total *= float(c)
    if total > MAX_SWEEP_POINTS:
        raise ValueError(f"{what} has {_g(total)} points, more than the "
                         f"{MAX_SWEEP_POINTS:.0e} that fit: each point keeps its records "
                         f"(~1 kB, so {_g(total * 1e3 / 2 ** 30)} GiB), and at ~3 ms a point "
                         f"it would run {describe_seconds(total * 3e-3 / 2)} on 2 cores")
    return int(total)


def check_continuation_steps(steps):
    """``ValueError`` for more than :data:`MAX_CONTINUATION_STEPS` steps.

    Parameters
    ----------
    steps : int
        Continuation steps asked for.

    Raises
    ------
    ValueError
        If ``steps > MAX_CONTINUATION_STEPS``.
    """
    if steps > MAX_CONTINUATION_STEPS:
        raise ValueError(f"steps must be at most {MAX_CONTINUATION_STEPS}, got {steps}: a "
                         f"branch keeps up to 20 * steps points each way (each a cycle or "
                         f"an orbit with its tests), which would not fit in memory")


def pending_switches(tau, omega):
    """``m = floor(tau omega / pi)``: relay switches pending (beyond the last) in a
    delayed cycle of frequency ``omega``.

    Parameters
    ----------
    tau : float
        Dead time [s].
    omega : float
        Cycle frequency [rad/s].

    Returns
    -------
    int
        ``m``; the cycle's return map has dimension ``n + m``.

    Examples
    --------
    >>> import math
    >>> pending_switches(1.0, 2.5 * math.pi)
    2
    """
    return math.floor(tau * omega / math.pi)


# ------------------------------------------------------------------ cost estimates
def _locus_pole_counts(rs, lo, hi, kmax=math.inf):
    """``(count, samples)``: locus poles ``omega_n/k`` (odd ``k <= kmax``) in
    ``[lo, hi]`` rad/s, and the sum over them of the half-period samples of the cycle
    between two poles (``max(64, pi rho / (0.2 omega))``), in closed form."""
    from .locus import UNDAMPED_RTOL

    lam = rs.eigenvalues
    mag = np.maximum(np.abs(lam), 1e-300)
    rho = float(np.max(np.abs(lam))) if lam.size else 0.0
    und = (np.abs(lam.real) <= UNDAMPED_RTOL * mag) & (lam.imag > 0)
    count = 0.0
    samples = 0.0
    for wn in np.unique(lam.imag[und]):
        k1 = min(wn / lo, kmax)
        k0 = max(1.0, wn / hi)
        if k1 < k0:
            continue
        c = max(0.0, (k1 - k0) / 2 + 1)
        count += c
        # samples ~ pi rho k / (0.2 wn) at the crossing between the poles wn/k, wn/(k+2):
        # sum over odd k from k0 to k1 ~ (pi rho / (0.2 wn)) (k1^2 - k0^2) / 4
        samples += max(64.0 * c, math.pi * rho / (0.2 * wn) * (k1 * k1 - k0 * k0) / 4)
    return count, samples


def order_cost(n) -> Cost:
    """Estimated cost of the eigendecomposition (and its condition number) of a loop of
    ``n`` states, which every analysis starts with (before anything else is computed).

    Parameters
    ----------
    n : int
        Number of states.

    Returns
    -------
    Cost
        ``SECONDS["eig"] n^3`` seconds.
    """
    return Cost(SECONDS["eig"] * float(n) ** 3,
                f"the eigendecomposition of a {n}-state loop, O(n^3)")


def crossing_search_cost(rs, band_hz, harmonics="exact") -> Cost:
    """Estimated cost of the crossing search of ``rs`` in ``band_hz``.

    The eigendecomposition, then the grid of locus frequencies (at least 64, 160 a
    decade, and 12 more per locus pole in the band) and, for a truncated locus, about 40
    evaluations per bracket of the refinement, each of ``N`` harmonics.

    Parameters
    ----------
    rs : RelaySystem
        The loop.
    band_hz : (float, float)
        ``(fmin, fmax)`` [Hz].
    harmonics : int or "exact", optional
        Number of harmonics of the locus, or ``"exact"`` for the closed form.

    Returns
    -------
    Cost
        Estimated seconds and what dominates them.
    """
    from .locus import parse_harmonics

    N = parse_harmonics(harmonics)
    lo, hi = 2 * np.pi * band_hz[0], 2 * np.pi * band_hz[1]
    n = rs.n_states
    kmax = math.inf if N == "exact" else 2 * N - 1
    poles, _ = _locus_pole_counts(rs, lo, hi, kmax)
    decades = max(math.log10(hi / lo), 1e-3)
    points = max(64.0, 160.0 * decades) + 12.0 * poles
    eig = SECONDS["eig"] * n ** 3
    if N == "exact":
        sec = eig + points * n * SECONDS["grid"]
        return Cost(sec, f"a {n}-state loop, {points:.3g} locus frequencies")
    # the grid, and about 40 evaluations per bracket in the refinement
    terms = (points + 40.0 * (poles + n)) * N
    sec = eig + terms * max(1.0, n / 4) * SECONDS["harmonic"]
    return Cost(sec, f"{N} harmonics at {points:.3g} frequencies")


def prediction_cost(rs, band_hz, harmonics="exact", crossings=None) -> Cost:
    """Estimated cost of :func:`~castor_tsypkin.analysis.predict` of a delay-free loop:
    the crossing search, then a cycle per crossing (its samples) and the fixed cost of a
    crossing (checks, orbit, census).

    Parameters
    ----------
    rs : RelaySystem
        The loop.
    band_hz : (float, float)
        ``(fmin, fmax)`` [Hz].
    harmonics : int or "exact", optional
        Number of harmonics of the locus, or ``"exact"``.
    crossings : iterable of float, optional
        The crossing frequencies [rad/s] found, if the search has run: the cycle part is
        then exact; else it is estimated from the locus poles in the band.

    Returns
    -------
    Cost
        Estimated seconds (:func:`crossing_search_cost` plus the cycles).
    """
    cost = crossing_search_cost(rs, band_hz, harmonics)
    lo, hi = 2 * np.pi * band_hz[0], 2 * np.pi * band_hz[1]
    rho = float(np.max(np.abs(rs.eigenvalues))) if rs.n_states else 0.0
    n = rs.n_states
    if crossings is not None:
        w = np.asarray(list(crossings), float)
        count = float(w.size)
        samples = float(np.sum(np.maximum(64.0, np.pi * rho / (0.2 * w)))) if w.size else 0.0
    else:
        count, samples = _locus_pole_counts(rs, lo, hi)
        count += n
        samples += 64.0 * n
    sec = count * SECONDS["crossing"] + samples * n * n * SECONDS["sample"]
    return cost + Cost(sec, f"{count:.0f} crossing(s), {samples:.3g} cycle samples")


def searched_prediction_cost(rs, band_hz, harmonics="exact") -> Cost:
    """:func:`prediction_cost` of a classical loop with the crossings that its search
    finds in ``band_hz`` (Hz): call it once :func:`crossing_search_cost` has been
    checked (the search is then bounded)."""
    from .crossings import symmetric_crossings

    found = symmetric_crossings(rs, band_hz, harmonics)
    return prediction_cost(rs, band_hz, harmonics, [c.omega for c in found])


def delayed_prediction_cost(rs, band_hz, harmonics="exact") -> Cost:
    """Estimated cost of the prediction of a delayed loop in ``band_hz``: the grid
    (linear in ``tau (w_hi - w_lo)``), about one crossing per pending-switch count
    ``m`` from 0 to ``M`` and the return map of dimension ``n + m`` of each.

    Parameters
    ----------
    rs : RelaySystem
        The delayed loop (``rs.delay > 0``).
    band_hz : (float, float)
        ``(fmin, fmax)`` [Hz].
    harmonics : int or "exact", optional
        Number of harmonics of the locus, or ``"exact"``.

    Returns
    -------
    Cost
        Estimated seconds (:func:`crossing_search_cost` plus the delayed cycles, their
        return maps and the census).
    """
    tau = rs.delay
    n = rs.n_states
    lo, hi = 2 * np.pi * band_hz[0], 2 * np.pi * band_hz[1]
    base = crossing_search_cost(rs, band_hz, harmonics)
    n_lin = min(200_000.0, (hi - lo) * tau / np.pi * 24)
    m_lo, m_hi = pending_switches(tau, lo), pending_switches(tau, hi)
    count = 2.0 * (m_hi - m_lo + 1)
    # sum over m of (n + m)^3, twice (one or two crossings per m)
    a, b = n + m_lo, n + m_hi
    cubes = 2.0 * (b ** 4 - a ** 4) / 4 + 2.0 * a ** 3
    # the census follows up to 4 cycles for 25 periods (4 events a period, a grid of at
    # least 1000 steps): relay/delayed_census.py
    follows = min(4.0, count) * min(2.0, 100 * SECONDS["devent"] + 1000 * SECONDS["dstep"])
    sec = (n_lin * n * SECONDS["dgrid"] + count * SECONDS["dcrossing"]
           + cubes * SECONDS["eig"] + follows)
    return base + Cost(sec, f"about {count:.3g} delayed cycles with up to {m_hi + 1} input "
                            f"switches pending")


def _simulation_grid(rs, duration):
    """``(dt, rate)``: the grid step [s] the simulator of ``rs`` uses for a run of
    ``duration`` s (delay-free: ``0.2 / rho``; delayed: ``min(duration/1000, 0.05/rho,
    tau/20)``) and the fastest rate of its motion [1/s] (pole or relay rate)."""
    lam = rs.eigenvalues
    rho = float(np.max(np.abs(lam))) if lam.size else 0.0
    rate = rho
    if rs.hysteresis > 0 and rs.CB != 0:
        rate = max(rate, rs.relay_height * abs(rs.CB) / rs.hysteresis)
    if rs.delay > 0:
        cands = [duration / 1000.0, rs.delay / 20.0]
        if rho > 0:
            cands.append(0.05 / rho)
        return min(cands), rate
    return (0.2 / rho if rho > 0 else 1.0), rate


def check_simulation_domain(rs, duration):
    """The domain of a simulation of ``duration`` s, before it starts: at most
    :data:`MAX_GRID_STEPS` grid steps, and for a delayed loop at most
    :data:`MAX_DELAYED_EVENTS` switches (:func:`check_delayed_run`).

    Parameters
    ----------
    rs : RelaySystem
        The loop.
    duration : float
        Length of the run [s].

    Raises
    ------
    ValueError
        If the run leaves its domain (:func:`check_grid_steps`,
        :func:`check_delayed_run`).
    """
    dt, _ = _simulation_grid(rs, duration)
    if rs.delay > 0:
        check_delayed_run(rs, duration, dt)
    else:
        check_grid_steps(duration, dt)


def simulation_cost(rs, duration) -> Cost:
    """Estimated cost of a simulation of ``duration`` seconds.

    Delay-free: ``duration / dt`` grid steps (``dt = 0.2 / rho``) and about
    ``duration rho_s / pi`` mode changes (``rho_s`` the fastest pole or relay rate: a
    change per half period of the fastest motion; case 5: 32 1/s estimated, 29 measured).
    Delayed: the grid ``dt = min(duration/1000, 0.05/rho, tau/20)`` and up to two events
    (a relay and an input switch) per ``tau`` (after a relay switch the plant input
    changes only ``tau`` later, so the relay switches about every ``tau`` at most).

    Parameters
    ----------
    rs : RelaySystem
        The loop.
    duration : float
        Length of the run [s].

    Returns
    -------
    Cost
        Estimated seconds, the eigendecomposition included.
    """
    n = rs.n_states
    dt, rate = _simulation_grid(rs, duration)
    eig = SECONDS["eig"] * n ** 3
    if rs.delay > 0:
        steps = duration / dt
        # a relay switch, then its input switch tau later: up to two events per tau
        events = 2.0 * duration / rs.delay + 2.0
        sec = eig + steps * max(1.0, n / 4) * SECONDS["dstep"] + events * SECONDS["devent"]
        return Cost(sec, f"{_g(steps)} grid steps of {_g(dt)} s and about {_g(events)} "
                         f"switches of the delayed loop")
    steps = duration / dt
    events = duration * max(rate, 1e-300) / math.pi
    sec = eig + steps * max(1.0, n * n / 16) * SECONDS["step"] + events * SECONDS["event"]
    return Cost(sec, f"{_g(steps)} grid steps of {_g(dt)} s and about {_g(events)} mode "
                     f"changes")


def continuation_cost(rs, steps, branches=1, census=4) -> Cost:
    """Estimated cost of a continuation: every branch (and the census values) traced
    with at least ``steps`` points each way, each point a cycle or an orbit.

    Parameters
    ----------
    rs : RelaySystem
        The loop at the start of the continuation.
    steps : int
        Points each branch takes each way.
    branches : int, optional
        Number of branches traced (at least 1 is counted).
    census : int, optional
        Number of census values (each costs about 50 points and an eigendecomposition).

    Returns
    -------
    Cost
        Estimated seconds (a delayed loop's points cost more: their cycles are built
        with matrix exponentials).
    """
    n = rs.n_states
    pts = 2.0 * steps * max(1, branches) + (census + 2) * 50
    # a delayed point builds its cycle with matrix exponentials (~0.05 s, benchmarks)
    per = SECONDS["dpoint"] if rs.delay > 0 else SECONDS["point"]
    sec = pts * per * max(1.0, n / 4) + (census + 2) * SECONDS["eig"] * n ** 3
    return Cost(sec, f"{max(1, branches)} branch(es) of at least {steps} points each way")
