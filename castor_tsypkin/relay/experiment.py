r"""A measured relay experiment: reading the log and what it says about the run.

The log of a relay experiment has the time ``t`` [s], the process output ``y`` and the
relay output ``u`` (the command the relay sent; the process's dead time lies between
``u`` and ``y``), all deviation variables around the operating point, with the relay
acting on ``e = -y``.  For a two-position relay with levels ``high > 0 > low`` and the
hysteresis ``eps`` this means

* ``u`` leaves ``low`` for ``high`` when ``y`` falls through ``-eps``;
* ``u`` leaves ``high`` for ``low`` when ``y`` rises through ``+eps``;

(a three-position relay with the dead zone ``Delta``: ``0 -> high`` when ``y`` falls
through ``-(Delta + eps)``, ``high -> 0`` when it rises through ``-(Delta - eps)``, and
mirrored on the other side).

:func:`read_relay_log` reads the CSV (standard library), :func:`analyse_relay_log` finds

* the relay levels from the values of ``u`` (two or three levels; the middle one 0),
  the dead zone from the values of ``y`` at the switches, and the hysteresis that the
  switches suggest (to check the ``hysteresis`` the user gives);
* the switch times *between* samples: ``y`` is interpolated at the threshold (a cubic
  through the four samples around the crossing), not read off the sample where ``u``
  steps;
* the whole periods after the transient (from one ``high -> low`` switch to the next;
  the last periods whose length and swing agree with the last one's to 2 %);
* the diagnostics: the periods used, their spread (convergence), the noise level and
  whether the band is wide enough for it (``eps > 3 sigma``), the bias and asymmetry of
  the relay and of the oscillation, with one warning for each problem.

A log that cannot be used raises one ``ValueError`` that says why (time not increasing,
a NaN, fewer than two whole periods, more levels in ``u`` than a relay has, a constant
``y``, ...).
"""
from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field

import numpy as np

from .._protocol import json_ready
from .shapes import Relay

__all__ = ["RelayLog", "read_relay_log", "LogAnalysis", "analyse_relay_log",
           "relay_log_from_arrays", "noise_sigma"]

#: relative agreement of a period (length and swing) with the last one for it to count
#: as settled (the transient is dropped before)
SETTLED_RTOL = 0.02
#: spread of the used periods (length, swing) above which the run is "not converged" [%]
CONVERGED_SPREAD_PERCENT = 1.0
#: the band must exceed this many noise standard deviations
BAND_SIGMAS = 3.0


@dataclass(frozen=True)
class RelayLog:
    """The samples of a relay experiment.

    Attributes
    ----------
    t : ndarray
        Time [s], strictly increasing.
    y : ndarray
        Process output (deviation variable) [units of y].
    u : ndarray
        Relay output (deviation variable) [units of u].
    source : str
        Where it came from (a file name or ``"arrays"``).
    """

    t: np.ndarray
    y: np.ndarray
    u: np.ndarray
    source: str = "arrays"

    @property
    def n_samples(self) -> int:
        return int(self.t.size)


def _check_arrays(t, y, u, source, rows=None):
    """Validate the three columns; ``rows`` maps sample index -> CSV line number."""
    t, y, u = (np.asarray(v, float).reshape(-1) for v in (t, y, u))
    if not (t.size == y.size == u.size):
        raise ValueError(f"log {source}: t, y and u must have the same length, got "
                         f"{t.size}, {y.size}, {u.size}")
    if t.size < 8:
        raise ValueError(f"log {source}: needs at least 8 samples, got {t.size}")
    bad = ~(np.isfinite(t) & np.isfinite(y) & np.isfinite(u))
    if np.any(bad):
        i = int(np.flatnonzero(bad)[0])
        where = f"line {rows[i]}" if rows is not None else f"sample {i}"
        raise ValueError(f"log {source}: {int(bad.sum())} row(s) with NaN or infinite "
                         f"values, the first at {where} (t={t[i]!r}, y={y[i]!r}, "
                         f"u={u[i]!r})")
    dt = np.diff(t)
    if np.any(dt <= 0):
        i = int(np.flatnonzero(dt <= 0)[0])
        where = f"line {rows[i + 1]}" if rows is not None else f"sample {i + 1}"
        raise ValueError(f"log {source}: time t must increase, but t = {t[i + 1]:g} s at "
                         f"{where} follows t = {t[i]:g} s")
    span = float(np.max(y) - np.min(y))
    if not span > 1e-12 * max(1.0, float(np.max(np.abs(y)))):
        raise ValueError(f"log {source}: y is constant ({y[0]:g}): the relay experiment "
                         "did not oscillate")
    return t, y, u


def relay_log_from_arrays(t, y, u, source="arrays") -> RelayLog:
    """A :class:`RelayLog` from three arrays (validated as :func:`read_relay_log` does).

    Parameters
    ----------
    t : array_like
        Time [s], strictly increasing.
    y : array_like
        Process output [units of y].
    u : array_like
        Relay output [units of u].
    source : str, optional
        Where the samples came from, for the messages and the log.

    Returns
    -------
    RelayLog

    Raises
    ------
    ValueError
        For arrays of unequal length, fewer than 8 samples, NaN or infinite values, a
        time that does not increase, or a constant ``y``.
    """
    t, y, u = _check_arrays(t, y, u, source)
    return RelayLog(t, y, u, source)


def read_relay_log(path, columns=("t", "y", "u")) -> RelayLog:
    """Read a relay experiment from a CSV file with a header row.

    Parameters
    ----------
    path : str or path-like
    columns : (str, str, str)
        The names of the time [s], output and relay-output columns (default
        ``t, y, u``); matched after stripping blanks, case-sensitively.

    Returns
    -------
    RelayLog

    Raises
    ------
    ValueError
        A missing column, a value that is not a number, a NaN row, time that does not
        increase, a constant ``y`` (one line naming the file and the line).
    OSError
        When the file cannot be read.
    """
    names = [str(c).strip() for c in columns]
    if len(names) != 3:
        raise ValueError(f"columns must name three columns (time, output, relay output), "
                         f"got {columns!r}")
    src = str(path)
    with open(path, newline="") as f:
        reader = csv.reader(f)
        header = None
        for row in reader:
            if row and any(c.strip() for c in row) and not row[0].lstrip().startswith("#"):
                header = [c.strip() for c in row]
                break
        if header is None:
            raise ValueError(f"log {src}: the file is empty (no header row)")
        missing = [n for n in names if n not in header]
        if missing:
            raise ValueError(f"log {src}: no column {', '.join(map(repr, missing))} in the "
                             f"header {header} (name the columns with --columns T Y U)")
        idx = [header.index(n) for n in names]
        vals, lines = [], []
        for row in reader:
            if not row or not any(c.strip() for c in row) or row[0].lstrip().startswith("#"):
                continue
            line = reader.line_num
            rec = []
            for k, n in zip(idx, names):
                text = row[k].strip() if k < len(row) else ""
                try:
                    rec.append(float(text) if text else math.nan)
                except ValueError:
                    raise ValueError(f"log {src}: line {line}, column {n!r}: {text!r} is "
                                     "not a number") from None
            vals.append(rec)
            lines.append(line)
    if not vals:
        raise ValueError(f"log {src}: no data rows after the header")
    a = np.array(vals, float)
    t, y, u = _check_arrays(a[:, 0], a[:, 1], a[:, 2], src, rows=lines)
    return RelayLog(t, y, u, src)


def noise_sigma(y) -> float:
    """Standard deviation of white measurement noise on a smooth sampled signal.

    The fourth differences ``y[k+2] - 4 y[k+1] + 6 y[k] - 4 y[k-1] + y[k-2]`` of white
    noise have the standard deviation ``sqrt(70) sigma``; those of the smooth signal
    are ``y'''' dt^4`` (second differences would read ``y'' dt^2``, about 1e-5 of the
    amplitude at a few hundred samples a period, as noise).  The median absolute
    deviation (times 1.4826, the normal consistency factor) ignores the few large ones
    at the kinks of the waveform.

    Parameters
    ----------
    y : array_like
        Uniformly sampled signal.

    Returns
    -------
    float
        The estimate [units of y]; 0 for fewer than 9 samples.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> t = np.linspace(0.0, 10.0, 5001)
    >>> s = noise_sigma(np.sin(t) + 0.01 * rng.standard_normal(t.size))
    >>> bool(abs(s - 0.01) < 5e-4)     # 5001 samples: the estimate is good to ~2 %
    True
    """
    y = np.asarray(y, float)
    if y.size < 9:
        return 0.0
    d4 = y[4:] - 4.0 * y[3:-1] + 6.0 * y[2:-2] - 4.0 * y[1:-3] + y[:-4]
    mad = float(np.median(np.abs(d4 - np.median(d4))))
    return 1.4826 * mad / math.sqrt(70.0)


def _levels(u, source):
    """The distinct relay levels of ``u`` (clustered at 1e-6 of the swing)."""
    swing = float(np.max(u) - np.min(u))
    if not swing > 0:
        raise ValueError(f"log {source}: u is constant ({u[0]:g}): the relay never "
                         "switched")
    tol = 1e-6 * max(swing, float(np.max(np.abs(u))))
    s = np.sort(u)
    starts = np.concatenate([[0], np.flatnonzero(np.diff(s) > tol) + 1])
    levels = [float(np.median(s[a:b])) for a, b in zip(starts, list(starts[1:]) + [s.size])]
    if len(levels) > 3:
        shown = ", ".join(f"{v:g}" for v in levels[:6]) + (", ..." if len(levels) > 6 else "")
        raise ValueError(f"log {source}: u takes {len(levels)} levels ({shown}); a relay has "
                         "two (two-position) or three (with a dead zone, the middle one 0)")
    lab = np.searchsorted(np.array(levels) - tol, u, side="right") - 1
    return levels, lab, tol


@dataclass(eq=False)
class LogAnalysis:
    """What a relay log says: the relay, the switches, the whole periods, diagnostics.

    Attributes
    ----------
    log : RelayLog
    relay : Relay
        Levels from ``u``; the dead zone from the switches; the hysteresis given.
    hysteresis_from_log : float or None
        The hysteresis the switch levels of ``y`` suggest (``None`` without switches
        of both directions).
    switch_times : ndarray
        Relay switch times [s] (interpolated between samples), all directions.
    switch_kinds : ndarray of str
        ``"to_high"``, ``"to_low"``, ``"to_zero"`` for each switch.
    period_starts : ndarray
        Times [s] of the ``-> low`` switches that bound the whole periods used.
    periods_s : ndarray
        Their lengths [s].
    low_durations_s, high_durations_s : ndarray
        Per period: time the relay spent low, high (two-position) [s].
    swings : ndarray
        Per period: half the peak-to-peak of ``y``.
    y_mean, u_mean : float
        Means over the whole periods used (exact integrals of the linear interpolant of
        ``y``; ``u`` from the switch times).
    noise_sigma : float
        :func:`noise_sigma` of ``y``.
    warnings : list of str
    """

    log: RelayLog
    relay: Relay
    hysteresis_from_log: float | None
    switch_times: np.ndarray
    switch_kinds: np.ndarray
    period_starts: np.ndarray
    periods_s: np.ndarray
    low_durations_s: np.ndarray
    high_durations_s: np.ndarray
    swings: np.ndarray
    y_mean: float
    u_mean: float
    noise_sigma: float
    transient_periods: int
    warnings: list = field(default_factory=list)

    # ----------------------------------------------------------------- summaries
    @property
    def n_periods(self) -> int:
        return int(self.periods_s.size)

    @property
    def period_s(self) -> float:
        """Mean length of the whole periods used [s]."""
        return float(np.mean(self.periods_s))

    @property
    def t_start(self) -> float:
        return float(self.period_starts[0])

    @property
    def t_end(self) -> float:
        return float(self.period_starts[-1])

    @property
    def low_duration_s(self) -> float:
        return float(np.mean(self.low_durations_s))

    @property
    def high_duration_s(self) -> float:
        return float(np.mean(self.high_durations_s))

    @property
    def amplitude(self) -> float:
        """Mean half peak-to-peak of ``y`` over the periods used."""
        return float(np.mean(self.swings))

    def window(self):
        """The samples ``(t, y)`` inside the whole periods used."""
        t, y = self.log.t, self.log.y
        sel = (t >= self.t_start) & (t <= self.t_end)
        return t[sel], y[sel]

    def spread_percent(self, values, last=5):
        v = np.asarray(values, float)[-last:]
        return float(100.0 * (v.max() - v.min()) / abs(np.mean(v)))

    @property
    def period_spread_percent(self) -> float:
        return self.spread_percent(self.periods_s)

    @property
    def amplitude_spread_percent(self) -> float:
        return self.spread_percent(self.swings)

    def drift_percent(self, values):
        """Change of the mean from the first to the second half of the periods used
        [%], and three standard errors of that change (the jitter of the values)."""
        v = np.asarray(values, float)
        h = v.size // 2
        a, b = v[:h], v[v.size - h:]
        drift = 100.0 * (np.mean(b) - np.mean(a)) / abs(np.mean(v))
        se = 100.0 * np.std(v, ddof=1) * math.sqrt(2.0 / max(h, 1)) / abs(np.mean(v)) \
            if v.size > 2 else 0.0
        return float(drift), float(3.0 * se)

    @property
    def converged(self) -> bool:
        """No drift of the period or the swing between the two halves of the periods
        used beyond :data:`CONVERGED_SPREAD_PERCENT` / 5 (period) or
        :data:`CONVERGED_SPREAD_PERCENT` (swing) and three standard errors of their
        jitter (noise spreads single periods; a transient moves the mean)."""
        ok = True
        for vals, lim in ((self.periods_s, 0.2 * CONVERGED_SPREAD_PERCENT),
                          (self.swings, CONVERGED_SPREAD_PERCENT)):
            drift, se3 = self.drift_percent(vals)
            ok &= abs(drift) <= max(lim, se3)
        return bool(ok)

    @property
    def band_ok(self) -> bool:
        """The relay's band exceeds :data:`BAND_SIGMAS` noise standard deviations."""
        return bool(self.relay.hysteresis > BAND_SIGMAS * self.noise_sigma)

    def to_dict(self) -> dict:
        """The ``diagnostics`` of the log (JSON-ready; the fit residual is added by the
        identification)."""
        r = self.relay
        return json_ready({
            "source": self.log.source, "samples": self.log.n_samples,
            "sample_step_s": float(np.median(np.diff(self.log.t))),
            "relay": {"high": r.high, "low": r.low, "dead_zone": r.dead_zone,
                      "hysteresis": r.hysteresis,
                      "hysteresis_from_log": self.hysteresis_from_log},
            "periods_used": self.n_periods, "transient_periods": self.transient_periods,
            "t_start_s": self.t_start, "t_end_s": self.t_end,
            "periods_s": [float(v) for v in self.periods_s],
            "period_s": self.period_s,
            "low_duration_s": self.low_duration_s, "high_duration_s": self.high_duration_s,
            "amplitude": self.amplitude,
            "period_spread_percent": self.period_spread_percent,
            "amplitude_spread_percent": self.amplitude_spread_percent,
            "period_drift_percent": self.drift_percent(self.periods_s)[0],
            "amplitude_drift_percent": self.drift_percent(self.swings)[0],
            "converged": self.converged,
            "noise_sigma": self.noise_sigma,
            "band_sigmas": (r.hysteresis / self.noise_sigma if self.noise_sigma > 0
                            else None),
            "band_ok": self.band_ok,
            "relay_bias": r.bias, "relay_asymmetry": r.bias / r.height,
            "duty_cycle_high": self.high_duration_s / self.period_s,
            "y_mean": self.y_mean, "u_mean": self.u_mean,
            "warnings": list(self.warnings),
        })


def _crossing_ls(t, y, k, thr, rising, width):
    """Noisy log: the crossing of ``thr`` by the least-squares quadratic through the
    ``width`` samples before the step of ``u`` at ``k`` and two after (the waveform is
    smooth before a relay switch: the last input switch lies a half period minus the
    dead time back).  The quadratic averages the noise over the window."""
    lo, hi = max(0, k - width), min(t.size, k + 2)
    tt = t[lo:hi] - t[k]
    c = np.polyfit(tt, y[lo:hi] - thr, 2)
    roots = np.roots(c)
    roots = roots[np.isreal(roots)].real
    slope_sign = 1.0 if rising else -1.0
    ok = [r for r in roots if tt[0] <= r <= tt[-1]
          and slope_sign * np.polyval(np.polyder(c), r) > 0]
    if not ok:
        return None
    r = min(ok, key=lambda v: abs(v - 0.5 * (t[k - 1] - t[k])))
    return float(t[k] + r), float(abs(np.polyval(np.polyder(c), r)))


def _crossing(t, y, k, thr, rising):
    """Time of the crossing of ``thr`` by ``y`` closest before the ``u`` step at sample
    ``k`` (``u[k-1] != u[k]``): the sample interval is searched in ``[k-3, k]`` (the
    last one where ``y - thr`` changes sign in the expected direction; noise can make
    it cross more than once), and refined by the cubic through the four samples around
    it.  Without a sign change there the middle of the step interval is used."""
    n = t.size
    f = (y - thr) if rising else (thr - y)
    cand = [j for j in range(max(0, k - 3), min(k, n - 1) + 1)
            if j + 1 < n and f[j] < 0 <= f[j + 1]]
    if not cand:
        return 0.5 * (t[k - 1] + t[k]), False, abs(y[k] - y[k - 1]) / (t[k] - t[k - 1])
    j = cand[-1]
    slope = abs(f[j + 1] - f[j]) / (t[j + 1] - t[j])
    lo, hi = max(0, j - 1), min(n, j + 3)
    if hi - lo < 4:
        lo, hi = max(0, hi - 4), min(n, lo + 4)
    tt, ff = t[lo:hi] - t[j], f[lo:hi]
    # linear first, then Newton on the interpolating cubic (Lagrange form via polyfit)
    span = t[j + 1] - t[j]
    s = span * (-f[j]) / (f[j + 1] - f[j])
    if hi - lo == 4:
        c = np.polyfit(tt / span, ff, 3)
        dc = np.polyder(c)
        x = s / span
        for _ in range(20):
            fx, dx = np.polyval(c, x), np.polyval(dc, x)
            if dx == 0:
                break
            step = fx / dx
            x -= step
            if abs(step) < 1e-15:
                break
        if 0.0 <= x <= 1.0:
            s = x * span
    return float(t[j] + s), True, float(slope)


def _switches(log, levels, lab):
    """The steps of ``u``: ``(kind, y rising?, sample k)`` for each, and ``y`` at the
    step (the mean of the samples on either side: the threshold to half a sample)."""
    y = log.y
    k_steps = np.flatnonzero(np.diff(lab) != 0) + 1
    three = len(levels) == 3
    kinds, yvals = [], []
    for k in k_steps:
        a, b = levels[lab[k - 1]], levels[lab[k]]
        if three and a != 0.0:
            kind = "to_zero"
        else:
            kind = "to_high" if b > a else "to_low"
        # the relay acts on e = -y: to_high when y falls, to_low when y rises; the
        # switches to zero leave high when y rises, leave low when y falls
        rising = kind == "to_low" or (kind == "to_zero" and a > 0)
        yvals.append(0.5 * (y[k - 1] + y[k]))
        kinds.append((kind, rising, int(k)))
    return kinds, np.array(yvals)


def analyse_relay_log(log: RelayLog, hysteresis=0.0) -> LogAnalysis:
    """Analyse a relay log: relay, switches, whole periods after the transient.

    Parameters
    ----------
    log : RelayLog
    hysteresis : float
        The relay's band ``eps >= 0`` [units of y] (the noise band it used).

    Returns
    -------
    LogAnalysis

    Raises
    ------
    ValueError
        For a log that cannot be used: levels of ``u`` not straddling 0, more than three
        levels, a three-position relay whose middle level is not 0, switches of ``u``
        that do not alternate, fewer than two whole periods after the transient.
    """
    src = log.source
    eps = float(hysteresis)
    if not (math.isfinite(eps) and eps >= 0):
        raise ValueError(f"hysteresis must be a finite number >= 0, got {hysteresis!r} "
                         "[units of y]")
    levels, lab, tol = _levels(log.u, src)
    high, low = levels[-1], levels[0]
    if not (high > 0 > low):
        raise ValueError(f"log {src}: the relay levels of u must straddle 0 (deviation "
                         f"variables around the operating point), got {low:g} and {high:g}")
    three = len(levels) == 3
    if three and abs(levels[1]) > 1e-6 * (high - low):
        raise ValueError(f"log {src}: the middle level of a three-position relay must be 0 "
                         f"in deviation variables, got {levels[1]:g}")
    if three:
        levels[1] = 0.0
    t, y = log.t, log.y
    kinds, y_at = _switches(log, levels, lab)
    if len(kinds) < 5:
        raise ValueError(f"log {src}: fewer than two whole periods (u switches "
                         f"{len(kinds)} times)")
    warnings = []
    # the switch levels of y: the hysteresis (two-position) and the dead zone
    eps_log = None
    dead_zone = 0.0
    kind_names = np.array([k[0] for k in kinds])
    if three:
        onsets = np.abs(y_at[kind_names != "to_zero"])
        offsets = np.abs(y_at[kind_names == "to_zero"])
        if onsets.size and offsets.size:
            on, off = float(np.mean(onsets)), float(np.mean(offsets))
            dead_zone = 0.5 * (on + off)
            eps_log = 0.5 * (on - off)
        else:
            dead_zone = float(np.mean(np.abs(y_at))) - eps
    else:
        up = y_at[kind_names == "to_low"]      # y rising through +eps
        dn = y_at[kind_names == "to_high"]     # y falling through -eps
        if up.size and dn.size:
            eps_log = 0.5 * (float(np.mean(up)) - float(np.mean(dn)))
    relay = Relay(high=high, low=low, dead_zone=max(dead_zone, 0.0), hysteresis=eps)
    # the switch levels read at the step are the thresholds to half a sample step of y
    # (plus the noise)
    resolution = 0.5 * float(np.max(np.abs(np.diff(y)))) + 3.0 * noise_sigma(y)
    if eps_log is not None and abs(eps_log - eps) > resolution:
        warnings.append(f"the switch levels of y suggest a hysteresis of {eps_log:.4g}, "
                        f"but {eps:g} was given (--hysteresis): the switch times are "
                        "interpolated at the given band")
    # the switch times between the samples, at the thresholds of the given relay
    on, off = relay.thresholds
    times, slopes = [], []
    n_fallback = 0
    sigma0 = noise_sigma(y)
    swing0 = 0.5 * float(np.max(y) - np.min(y))
    # a noisy log (noise above 1e-6 of the swing): the least-squares crossing over a
    # window of 4 % of the mean half period (at least 5 samples)
    noisy = sigma0 > 1e-6 * swing0
    half_samples = (t[-1] - t[0]) / max(len(kinds), 1) / float(np.median(np.diff(t)))
    width = int(max(5, round(0.04 * half_samples)))
    for (kind, rising, k) in kinds:
        if not three:
            thr = eps if kind == "to_low" else -eps
        elif kind == "to_high":
            thr = -on
        elif kind == "to_low":
            thr = on
        else:   # to zero: leaving high as y rises through -off, low as y falls through +off
            thr = -off if rising else off
        got = _crossing_ls(t, y, k, thr, rising, width) if noisy else None
        if got is not None:
            tk, ok, sl = got[0], True, got[1]
        else:
            tk, ok, sl = _crossing(t, y, k, thr, rising)
        n_fallback += not ok
        times.append(tk)
        slopes.append(sl)
    times = np.array(times)
    if n_fallback > 0.1 * times.size:
        warnings.append(f"{n_fallback} of {times.size} switches: y did not cross its "
                        "threshold next to the step of u (noise, or a hysteresis unlike the "
                        "relay's): their times are the middle of the step interval")
    # whole periods: between consecutive "to_low" switches (y rising through +thr)
    starts_idx = np.flatnonzero(kind_names == "to_low")
    if starts_idx.size < 3:
        raise ValueError(f"log {src}: fewer than two whole periods (the relay switched to "
                         f"low {starts_idx.size} times)")
    # each period must hold the full switching sequence of the relay
    per_len = 2 if not three else 4
    ok_seq = np.diff(starts_idx) == per_len
    starts = times[starts_idx]
    P = np.diff(starts)
    lows, highs, swings = [], [], []
    for j in range(P.size):
        a, b = starts[j], starts[j + 1]
        inside = (t >= a) & (t <= b)
        yy = y[inside]
        swings.append(0.5 * (float(np.max(yy)) - float(np.min(yy))) if yy.size else np.nan)
        sw = starts_idx[j]
        if not three:
            t_up = times[sw + 1] if sw + 1 < times.size else np.nan
            lows.append(t_up - a)
            highs.append(b - t_up)
        else:
            seg = times[sw:sw + 4]
            lows.append(seg[1] - seg[0] if seg.size > 1 else np.nan)
            highs.append(seg[3] - seg[2] if seg.size > 3 else np.nan)
    swings, lows, highs = map(np.array, (swings, lows, highs))
    # drop the transient: the first period always (the relay's start is not a switch
    # of the cycle), then keep the last periods whose length agrees with the settled
    # one (the median of the last half) within 4 standard deviations of the period
    # jitter: from the spread of the last half and, as a floor, from the noise of y at
    # the switches (sigma / |y'| per switch time); never more than SETTLED_RTOL
    good = ok_seq & np.isfinite(swings)
    last = P.size - 1
    while last >= 0 and not good[last]:
        last -= 1
    sigma_all = noise_sigma(y)
    tail = P[max(1, last - (last // 2)):last + 1] if last >= 1 else P[-1:]
    P_ref = float(np.median(tail))
    jitter = 1.4826 * float(np.median(np.abs(tail - P_ref))) if tail.size >= 3 else 0.0
    slope_med = float(np.median(np.abs(slopes))) if slopes else 0.0
    floor = (2.0 * sigma_all / slope_med) if slope_med > 0 else 0.0
    tol = min(SETTLED_RTOL * P_ref, max(4.0 * max(jitter, floor), 1e-9 * P_ref))
    first = last
    while first - 1 >= 1 and good[first - 1] and abs(P[first - 1] - P_ref) <= tol:
        first -= 1
    n_used = last - first + 1 if last >= 1 else 0
    if n_used < 2:
        raise ValueError(f"log {src}: fewer than two whole periods after the transient "
                         f"({max(n_used, 0)} settled of {P.size} found; periods "
                         f"{', '.join(f'{v:.4g}' for v in P[-4:])} s)")
    sel = slice(first, last + 1)
    a, b = float(starts[first]), float(starts[last + 1])
    # means over the whole periods: y by the exact integral of its linear interpolant
    tt = np.concatenate([[a], t[(t > a) & (t < b)], [b]])
    yy = np.interp(tt, t, y)
    y_mean = float(np.trapezoid(yy, tt) / (b - a)) if hasattr(np, "trapezoid") else \
        float(np.trapz(yy, tt) / (b - a))
    if not three:
        u_mean = float((high * np.sum(highs[sel]) + low * np.sum(lows[sel])) / (b - a))
    else:
        uu = np.asarray([levels[i] for i in lab])
        inside = (t >= a) & (t < b)
        u_mean = float(np.mean(uu[inside]))
    sigma = noise_sigma(y[(t >= a) & (t <= b)])
    res = LogAnalysis(
        log=log, relay=relay, hysteresis_from_log=eps_log, switch_times=times,
        switch_kinds=kind_names, period_starts=starts[first:last + 2],
        periods_s=P[sel], low_durations_s=lows[sel], high_durations_s=highs[sel],
        swings=swings[sel], y_mean=y_mean, u_mean=u_mean, noise_sigma=sigma,
        transient_periods=int(first), warnings=warnings)
    if not res.converged:
        warnings.append(f"the run has not converged: from the first to the second half of "
                        f"the periods used the period moves by "
                        f"{res.drift_percent(res.periods_s)[0]:+.3g} % and the swing by "
                        f"{res.drift_percent(res.swings)[0]:+.3g} % (spread "
                        f"{res.period_spread_percent:.3g} % and "
                        f"{res.amplitude_spread_percent:.3g} %)")
    if n_used < 3:
        warnings.append(f"only {n_used} whole periods after the transient: the spread and "
                        "the noise level rest on few periods")
    if sigma > 0 and not res.band_ok:
        warnings.append(f"the band is too narrow for the noise: hysteresis {eps:g} <= "
                        f"{BAND_SIGMAS:g} sigma = {BAND_SIGMAS * sigma:.3g} (noise sigma "
                        f"{sigma:.3g}): the relay may chatter at its switches")
    return res
