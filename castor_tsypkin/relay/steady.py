"""Steady-state analysis of a Filippov simulation: period, amplitude, offset, sliding.

The period is found from a Poincaré section made of the run's own events: the states at
successive events of one kind (the same ``(mode before, mode after)`` pair, e.g. every
entry into sliding from the ``+1`` side).  With ``X_i`` those states, the period is
``t_L - t_{L-m}`` for the smallest ``m >= 1`` such that ``X_L`` and ``X_{L-m}`` coincide;
this handles asymmetric orbits (``m = 1`` at one event kind out of several) and
period-doubled ones (``m = 2``).  A repeat after ``m > 1`` counts only if every shorter
repeat misses by at least 1e-3 relative: a motion still converging to a one-loop cycle
with rotating multipliers can repeat ten times better after ten loops than after one,
and is reported as not converged rather than as a ten-loop orbit.  The measures are
then taken over the largest *whole* number of periods inside the last
``steady_fraction`` of the run that repeat to ``1e-3 periodic_rtol`` (at least the last
one; the start of the window may still be transient), which starts and ends at events,
so every quantity is computed from whole segments of the exact flow:

* extrema: the derivative's sign at sub-steps of at most ``dt``, refined by Brent's method on the derivative of the
  exact (Taylor-polynomial) flow between samples, plus the segment ends;
* the time average: the exact integral of each segment from the exponential of the
  block matrix ``[[aug, I], [0, 0]]``;
* sliding time and the number of mode changes, from the segments.

``periodic`` is true when ``max_k |X_L - X_{L-m}|_k / scale_k <= periodic_rtol``
(default 1e-6), ``scale_k`` the largest ``|x_k|`` at those events.  The simulation
itself is exact to round-off (~1e-13 relative over a run), so mismatches at 1e-6 are
convergence, not error; on a stable cycle with largest multiplier ``mu`` the states
converge like ``mu^k``, so a 1e-6 mismatch leaves the amplitude within about
``1e-6 / (1 - |mu|)`` of the limit: the 1e-6 agreement the limit-cycle code targets.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np
from scipy.linalg import expm

from .._protocol import html_table, json_ready
from .system import MeasuresAsAttributes, display_measures

__all__ = ["SteadyState", "analyse_steady"]

_EVENTS = ("switch", "enter_sliding", "exit_sliding")
#: smallest relative miss of the shorter repeats for a multi-loop (period-m) orbit
_SUBHARMONIC_MIN = 1e-3
#: the analysed periods repeat to this fraction of ``periodic_rtol``
_WINDOW_RTOL = 1e-3


@dataclass
class SteadyState(MeasuresAsAttributes):
    """Steady oscillation measured over a whole number of periods at the end of a run.

    Attributes
    ----------
    periodic : bool
        The state repeats after one period to ``periodic_rtol`` (converged).
    mismatch : float
        ``max_k |X_L - X_{L-m}|_k / scale_k`` at the section (relative, per component).
    period_s : float
        Period [s].
    frequency_hz : float
        ``1 / period_s`` [Hz].
    n_periods : int
        Number of whole periods analysed.
    t_start_s, t_end_s : float
        The analysed interval [s] (both are event times).
    amplitude_output, peak_output, mean_output : float
        Half peak-to-peak, max ``|y|`` and time average of the relay input ``y``.
    measures : dict
        The display measures of the system's ``display`` states
        (:func:`~castor_tsypkin.relay.system.display_measures`; castor:
        ``amplitude_deg``, ``peak_deg``, ``mean_deg`` of theta and ``delta_amplitude_m``,
        ``delta_peak_m``, ``delta_mean_m``).  Each is also an attribute
        (``steady.amplitude_deg``) and a key of :meth:`to_dict`.
    sliding_percent : float
        Percentage of the time spent sliding.
    switches_per_period : float
        Mode changes (switch, entry into and exit from sliding) per period.
    events_per_period : int
        ``m`` times the number of section events per repeat (for reference).
    section_event : str
        The event kind used as Poincaré section, e.g. ``"+1->0"``.
    """

    periodic: bool
    mismatch: float
    period_s: float
    frequency_hz: float
    n_periods: int
    t_start_s: float
    t_end_s: float
    amplitude_output: float
    peak_output: float
    mean_output: float
    sliding_percent: float
    switches_per_period: float
    section_event: str
    periodic_rtol: float
    measures: dict = field(default_factory=dict)
    #: the system's ``display`` items the measures come from (for ``__str__``)
    display: tuple = field(default=(), repr=False)

    def to_dict(self) -> dict:
        """JSON-ready dict (the ``steady`` of ``simulate --json``): the fields, then the
        display measures (castor: ``amplitude_deg``, ...); a non-finite number (none is
        expected) would be ``None``."""
        d = asdict(self)
        d.pop("display")
        d.update(d.pop("measures"))
        return json_ready(d)

    def _repr_html_(self):
        rows = [("periodic", self.periodic), ("mismatch", self.mismatch),
                ("frequency [Hz]", self.frequency_hz), ("period [s]", self.period_s),
                ("periods analysed", self.n_periods),
                ("interval [s]", [self.t_start_s, self.t_end_s])]
        rows += [(k, v) for k, v in self.measures.items()]
        rows += [("output amplitude", self.amplitude_output),
                 ("output peak", self.peak_output), ("output mean", self.mean_output),
                 ("sliding [%]", self.sliding_percent),
                 ("mode changes per period", self.switches_per_period),
                 ("section", self.section_event)]
        return html_table("SteadyState", rows)

    def __str__(self):
        lines = [f"steady state over {self.n_periods} period(s), "
                 f"t = {self.t_start_s:.4f} .. {self.t_end_s:.4f} s "
                 f"({'periodic' if self.periodic else 'NOT converged'}, mismatch "
                 f"{self.mismatch:.2e}, tol {self.periodic_rtol:.0e})",
                 f"  frequency        {self.frequency_hz:.6g} Hz (period {self.period_s:.6g} s)"]
        for i, (nm, (unit, _)) in enumerate(self.display):
            pre = "" if i == 0 else f"{nm}_"
            m = self.measures
            if i == 0:
                lines += [f"  {nm} amplitude  {m[f'amplitude_{unit}']:.6g} {unit} "
                          "(half peak-to-peak)",
                          f"  {nm} peak       {m[f'peak_{unit}']:.6g} {unit}",
                          f"  {nm} mean       {m[f'mean_{unit}']:.4g} {unit}"]
            else:
                lines.append(f"  {nm} amplitude  {m[f'{pre}amplitude_{unit}']:.4g} {unit}")
        lines += [f"  output amplitude {self.amplitude_output:.6g} (peak {self.peak_output:.6g}, "
                  f"mean {self.mean_output:.3g})",
                  f"  sliding          {self.sliding_percent:.4g} % of the time",
                  f"  mode changes     {self.switches_per_period:.4g} per period "
                  f"(section: {self.section_event})"]
        return "\n".join(lines)


def _poly_extremum(a):
    """Interior extremum value on [0, 1] of the polynomial ``a`` (lowest power first),
    by Brent's method on its derivative (called when the derivative changes sign)."""
    from scipy.optimize import brentq  # here: scipy.optimize costs ~0.15 s to import

    pa = a[::-1].copy()
    pda = np.polyder(pa)
    ue = brentq(lambda u: float(np.polyval(pda, u)), 0.0, 1.0, xtol=1e-15, rtol=8.9e-16)
    return float(np.polyval(pa, ue))


def _measure(flow, seg, rows):
    """Extrema of ``rows @ x`` and ``int x dt`` over one segment, on the exact flow.

    The segment is marched in sub-steps of at most ``dt``; on each sub-step the exact
    flow is its Taylor polynomial (:meth:`.linear.LinearMode.taylor_terms`), so the extrema come
    from Brent's method on the polynomial's derivative and the integral is
    ``h sum_j V_j / (j + 1)``.  Where the series is not safe ``expm`` is used instead
    (the block matrix ``[[aug, I], [0, 0]]`` gives the integral).
    """
    md = flow.linear_mode(seg.mode)
    n = flow.n
    T = seg.t1 - seg.t0
    k = rows.shape[0]
    vals = [[float(r @ seg.x0), float(r @ seg.x1)] for r in rows]
    integ = np.zeros(n)
    if T <= 0:
        return [(min(v), max(v)) for v in vals], integ
    m = max(1, int(np.ceil(T / flow.dt)))
    h = T / m
    xa = np.append(seg.x0, 1.0)
    for _ in range(m):
        V = md.taylor_terms(xa, h)
        if V is None:
            n1 = n + 1
            big = np.zeros((2 * n1, 2 * n1))
            big[:n1, :n1] = md.aug
            big[:n1, n1:] = np.eye(n1)
            E = expm(big * h)
            integ += (E[:n1, n1:] @ xa)[:n]
            us = np.linspace(0.0, 1.0, 33)
            Xs = np.array([(expm(md.aug * u * h) @ xa)[:n] for u in us])
            for i in range(k):
                vals[i].extend((Xs @ rows[i]).tolist())
            xa = E[:n1, :n1] @ xa
            continue
        coeff = V[:, :n] @ rows.T          # (terms, k): Taylor coefficients of rows @ x
        ends = coeff.sum(axis=0)
        d0 = coeff[1]
        d1 = (np.arange(coeff.shape[0])[:, None] * coeff).sum(axis=0)
        for i in range(k):
            vals[i].append(float(ends[i]))
            if d0[i] * d1[i] < 0:
                vals[i].append(_poly_extremum(coeff[:, i]))
        integ += h * (V[:, :n] / np.arange(1, V.shape[0] + 1)[:, None]).sum(axis=0)
        xa = V.sum(axis=0)
    return [(min(v), max(v)) for v in vals], integ


def _crossing_period(flow, segments, row, level, fallback):
    """Mean time between upward crossings of ``row . x = level`` over ``segments``.

    Used only for runs that have not converged, where it measures the dominant
    oscillation; samples are half the kernel's grid step (0.1 rad of the fastest mode)
    apart, and crossings are located by linear interpolation.
    """
    h = 0.5 * flow.dt
    ups = []
    for sg in segments:
        tau = sg.t1 - sg.t0
        if tau <= 0:
            continue
        m = int(max(4, np.ceil(tau / h)))
        ts = np.linspace(0.0, tau, m + 1)
        v = np.asarray(flow.flow(sg.mode, sg.x0, ts)) @ row - level
        k = np.flatnonzero((v[:-1] < 0) & (v[1:] >= 0))
        ups.extend(sg.t0 + ts[k] - v[k] * (ts[k + 1] - ts[k]) / (v[k + 1] - v[k]))
    if len(ups) < 2:
        return fallback
    return (ups[-1] - ups[0]) / (len(ups) - 1)


def analyse_steady(flow, segments, steady_fraction=0.3, periodic_rtol=1e-6):
    """Steady-state measures from the last part of a run.

    Parameters
    ----------
    flow : FilippovFlow
        The kernel that produced ``segments``.
    segments : list of Segment
        One run (``advance`` from ``t = 0``); it should end with ``"end"``.
    steady_fraction : float, default 0.3
        The analysis uses the last ``steady_fraction`` of the run (at least one period).
    periodic_rtol : float, default 1e-6
        Tolerance of the periodicity test (see the module docstring).

    Returns
    -------
    SteadyState or None
        ``None`` when the run is not analysable: it stopped early (diverged, Zeno), or
        it has fewer than three mode changes, or no event kind repeats inside the
        analysed part (for example a motion that slides to rest).
    """
    if not segments or segments[-1].end != "end":
        return None
    if not (0 < steady_fraction <= 1):
        raise ValueError(f"steady_fraction must be in (0, 1], got {steady_fraction!r}")
    t_run = segments[-1].t1
    t_win = t_run * (1.0 - steady_fraction)
    ev = [i for i, s in enumerate(segments) if s.end in _EVENTS]
    if len(ev) < 3:
        return None
    sig_last = (segments[ev[-1]].mode, segments[ev[-1]].next_mode)
    same = [i for i in ev if (segments[i].mode, segments[i].next_mode) == sig_last]
    same_win = [i for i in same if segments[i].t1 >= t_win]
    if len(same_win) < 2:
        return None
    X = np.array([segments[i].x1 for i in same_win])
    T = np.array([segments[i].t1 for i in same_win])
    # per-component scale: the component's size at the section, floored at 1e-3 of the
    # largest component so that a component that is zero there by construction (y = 0 on
    # a switching section, x1 = y for a --tf loop) does not turn rounding into mismatch
    scale = np.max(np.abs(X), axis=0)
    scale = np.maximum(scale, 1e-3 * max(float(np.max(scale)), 1e-300))
    L = len(same_win) - 1
    mism = [float(np.max(np.abs(X[L] - X[L - m]) / scale)) for m in range(1, L + 1)]
    good = [m for m in range(1, L + 1) if mism[m - 1] <= periodic_rtol]
    if good and good[0] > 1 and min(mism[:good[0] - 1]) < _SUBHARMONIC_MIN:
        # a repeat after m > 1 events of the kind is a genuine multi-loop orbit only if
        # the shorter repeats miss by a macroscopic amount; a motion still converging
        # to a cycle whose multipliers rotate (a complex pair of modulus 0.976 in case
        # 19 at 8.93 Hz) missed by 7.8e-6 after one loop and by 7.5e-7 after ten at
        # 40 s: not a ten-loop orbit but an unconverged one-loop orbit
        good = []
    if good:
        m = good[0]
        periodic = True
    else:
        # not converged (a slow transient, or a quasi-periodic / irregular motion): no
        # repeat length can be trusted; analyse the whole window and take the period of
        # the dominant oscillation from the upward crossings of the output's mean below
        m = 1
        periodic = False
    p = L // m
    if periodic:
        # whole periods only as far back as the motion repeats to 1e-3 periodic_rtol
        # (or to the last loop's miss, if larger): the start of the window may still be
        # transient (case 3: a 7.20 Hz transient before the 7.57 Hz orbit), and its loops
        # are not periods of the orbit; within the window the measures are converged to
        # ~1e-9 for the default tolerance
        tight = max(_WINDOW_RTOL * periodic_rtol, mism[m - 1])
        k = 1
        while k < p and float(np.max(np.abs(X[L] - X[L - (k + 1) * m]) / scale)) <= tight:
            k += 1
        p = k
    period = (T[L] - T[L - p * m]) / p
    i_a = same_win[L - p * m]
    i_b = same_win[L]
    win = segments[i_a + 1: i_b + 1]
    t_a, t_b = segments[i_a].t1, segments[i_b].t1
    span = t_b - t_a
    C = np.asarray(flow.system.C, dtype=float)
    display = list(flow.system.display.items())
    idx = [flow.system.state_names.index(nm) for nm, _ in display]
    rows = np.array([C] + [np.eye(flow.n)[i] for i in idx])
    lo = np.full(len(rows), np.inf)
    hi = np.full(len(rows), -np.inf)
    integ = np.zeros(flow.n)
    sliding = 0.0
    changes = 0
    for s in win:
        ext, part = _measure(flow, s, rows)
        for i, (a, b) in enumerate(ext):
            lo[i] = min(lo[i], a)
            hi[i] = max(hi[i], b)
        integ += part
        if flow.is_sliding(s.mode):
            sliding += s.t1 - s.t0
        if s.end in _EVENTS:
            changes += 1
    mean = integ / span
    if not periodic:
        # the dominant oscillation of the first display state (castor: theta), else y
        row = rows[1] if display else C
        period = _crossing_period(flow, win, row, float(row @ mean), period)
        p = max(1, int(round(span / period)))
    lo_y, hi_y = lo[0], hi[0]
    names = {m: f"{m:+d}" if m else "0" for m in flow.modes}
    out = SteadyState(
        periodic=periodic, mismatch=mism[m - 1], period_s=float(period),
        frequency_hz=float(1.0 / period), n_periods=int(p), t_start_s=float(t_a),
        t_end_s=float(t_b), amplitude_output=0.5 * (hi_y - lo_y),
        peak_output=max(abs(hi_y), abs(lo_y)), mean_output=float(C @ mean),
        sliding_percent=100.0 * sliding / span, switches_per_period=changes / p,
        section_event=f"{names[sig_last[0]]}->{names[sig_last[1]]}",
        periodic_rtol=periodic_rtol)
    if display:
        names = [nm for nm, _ in display]
        out.measures = display_measures(
            flow.system, dict(zip(names, hi[1:])), dict(zip(names, lo[1:])),
            {nm: mean[i] for nm, i in zip(names, idx)})
    out.display = tuple(display)
    return out
