r"""Periodic orbits of the Filippov system (bang-bang plus sliding), found by Newton.

Where the symmetric Tsypkin cycle is not a solution (sliding starts at the switch,
or the relay input changes sign inside a half period), the motion still settles on
a periodic orbit.  That orbit is made of bang-bang and sliding segments.  We find it
as a fixed point of an exact Poincare map, built on the event-exact kernel of
:mod:`.filippov`:

* section ``Sigma = {x : C x = c}`` crossed upwards, with ``c`` halfway up the seed's
  positive excursion of ``y``;
* symmetric orbits use the half-period map ``x -> -phi(x)``, where ``phi`` flows to
  the mirror section ``C x = -c`` crossed downwards; asymmetric orbits use the
  full-period map;
* the Jacobian is exact.  It is the product of saltation matrices and mode
  exponentials along the segments (:meth:`.filippov.FilippovFlow.segment_jacobian`),
  so Newton converges quadratically.

The seed is the Tsypkin candidate, run for a few periods of the Filippov dynamics
(:func:`attach_sliding_orbits` uses 2).  A stable symmetric orbit is accepted only if
the motion from the seed is seen to approach it (three returns each closer, from within
5 % of the orbit size; else it must come within 2 % and a quarter of its start
distance); otherwise that motion is followed, as below, to the stable orbit it does
settle on (near two stable orbits, two settling periods cannot tell which one the
candidate's motion reaches).  If the symmetric orbit Newton finds is
unstable, we kick the state by 30 % of the orbit size along its unstable direction
and iterate the exact return map period by period (a steady escape is sped up by
doubling the deviation along the move).  Once the motion contracts below 3 % of the
orbit size per period (15 % with Aitken's estimate of the fixed point as the start),
Newton on the full-period map finishes the job, and the orbit is accepted only if
two more periods of the motion approach it.  Orbits found at other crossings of the
same loop are reused when the motion comes near them (:func:`attach_sliding_orbits`,
``known``).  The orbit reached is typically one of a mirror-image pair of asymmetric
orbits, and it is the one a simulation settles on.  The unstable symmetric orbit is
kept as ``unstable_sliding_orbit``.  A search that fails (the motion diverges, slides
to rest, or finds no stable orbit within 160 periods) is recorded in the cycle's
``notes``.

Floquet multipliers: the eigenvalues of the full-period Jacobian, without the
structural zeros.  There is one zero for the section, and one more when the orbit
slides, because sliding removes the ``y`` direction.
"""
from __future__ import annotations

import weakref
from dataclasses import dataclass, field

import numpy as np

from .._protocol import html_table, json_ready
from .filippov import FilippovFlow, Run, Section, Segment
from .kinds import loop_kind
from .linear import eigenvalues
from .returnmap import (
    FOLLOW_CAP,
    FOLLOW_FAIL,
    FOLLOW_INCONSISTENT,
    NEWTON_RTOL,
    OrbitFailure,
    ReturnMap,
)
from .system import RelaySystem, display_measures

__all__ = ["PeriodicOrbit", "find_periodic_orbit", "attach_sliding_orbits", "orbit_statistics",
           "build_orbit", "mirrored_orbit", "canonical_orbit", "follow_motion",
           "known_on_section", "section_level", "label_symmetry", "same_orbit",
           "OrbitFailure", "KickDiverged", "NEWTON_RTOL", "SETTLE_MAX_EVENTS"]


@dataclass(eq=False)
class PeriodicOrbit:
    """A periodic orbit of the relay loop with its bang-bang and sliding segments.

    Attributes
    ----------
    system : RelaySystem
    x_section : ndarray
        State where the orbit crosses the section ``C x = c`` upwards.
    section_level : float
        ``c``.
    symmetric : bool
        ``x(t + T/2) = -x(t)`` (found with the half-period map).
    period_s : float
        Period in s.
    frequency_hz : float
        ``1 / period_s``.
    segments : list of Segment
        One full period of kernel segments, starting on the section.
    sliding_percent : float
        Share of the period spent sliding, in %.
    state_max, state_min, state_mean : ndarray
        Exact extreme values and time averages of every state over the period.
    output_max, output_min, output_mean : float
        The same for ``y``.
    multipliers : ndarray
        Nontrivial Floquet multipliers (absolute values, ascending).
    orbitally_stable : bool
        All multipliers inside the unit circle.
    newton_iterations : int
        Newton steps taken.
    residual : float
        Final relative fixed-point residual.
    return_jacobian : ndarray or None
        Exact Jacobian of the return map Newton solved at ``x_section`` (the half-period
        map with the symmetry for a symmetric orbit, else the full-period map); ``None``
        where the orbit was moved to another section.
    return_eigenvalues : ndarray or None
        Eigenvalues of ``return_jacobian`` (complex, unsorted; ``None`` with it).
    """

    system: RelaySystem
    x_section: np.ndarray
    section_level: float
    symmetric: bool
    period_s: float
    segments: list
    sliding_percent: float
    state_max: np.ndarray
    state_min: np.ndarray
    state_mean: np.ndarray
    output_max: float
    output_min: float
    output_mean: float
    multipliers: np.ndarray
    orbitally_stable: bool
    newton_iterations: int = 0
    residual: float = float("nan")
    notes: list = field(default_factory=list)
    return_jacobian: np.ndarray | None = field(default=None, repr=False)
    return_eigenvalues: np.ndarray | None = field(default=None, repr=False)

    @property
    def frequency_hz(self) -> float:
        """Frequency in Hz."""
        return 1.0 / self.period_s

    def amplitude(self, name) -> float:
        """Half peak-to-peak of the state ``name``."""
        i = list(self.system.state_names).index(name)
        return 0.5 * float(self.state_max[i] - self.state_min[i])

    def mean(self, name) -> float:
        """Time average of the state ``name``."""
        i = list(self.system.state_names).index(name)
        return float(self.state_mean[i])

    @property
    def amplitude_output(self) -> float:
        """Half peak-to-peak of ``y``."""
        return 0.5 * (self.output_max - self.output_min)

    def to_dict(self) -> dict:
        """JSON record: frequency, amplitude and mean of ``y``, sliding %, multipliers,
        stability and symmetry, and the display measures of the system's ``display``
        states (castor: ``amplitude_deg``, ``mean_deg``, ``peak_deg`` of theta, and
        ``delta_amplitude_m``, ...; see :func:`~castor_tsypkin.relay.system.display_measures`)."""
        d = {
            "frequency_hz": self.frequency_hz,
            "period_s": self.period_s,
            "sliding_percent": self.sliding_percent,
            "multipliers": [float(m) for m in self.multipliers],
            "orbitally_stable": self.orbitally_stable,
            "symmetric": self.symmetric,
            "amplitude_output": self.amplitude_output,
            "mean_output": self.output_mean,
            "segments_per_period": len(self.segments),
        }
        d.update(self.display_measures())
        return json_ready(d)

    def samples(self, n_points=801, flow=None):
        """Exact states over one period, from the section (``t = 0``).

        Each segment is sampled on its own exact flow
        (:meth:`~castor_tsypkin.relay.filippov.FilippovFlow.flow`), so the samples pass
        exactly through the segment ends (a switch or a sliding entry or exit).

        Parameters
        ----------
        n_points : int
            About this many samples over the period (at least 2 per segment).
        flow : FilippovFlow, optional
            The kernel of :attr:`system`, when the caller has one.

        Returns
        -------
        t : ndarray
            Times in s since the section, ``0`` to :attr:`period_s`.
        x : ndarray, shape (len(t), n)
            The states at ``t``.
        """
        from .filippov import FilippovFlow

        if flow is None:
            flow = FilippovFlow(self.system)
        t0 = self.segments[0].t0
        ts, xs = [], []
        for s in self.segments:
            m = max(2, int(np.ceil(n_points * (s.t1 - s.t0) / self.period_s)))
            t = np.linspace(0.0, s.t1 - s.t0, m)
            ts.append(s.t0 - t0 + t)
            xs.append(flow.flow(s.mode, s.x0, t))
        return np.concatenate(ts), np.concatenate(xs)

    def plot(self, ax=None, **kwargs):
        """Plot one period; see :func:`castor_tsypkin.plotting.orbit_plot.orbit_plot`.

        Returns
        -------
        PlotResult
        """
        from ..plotting.orbit_plot import orbit_plot

        return orbit_plot(self, ax=ax, **kwargs)

    def _repr_html_(self):
        d = self.to_dict()
        rows = [("frequency [Hz]", d["frequency_hz"]), ("period [s]", d["period_s"])]
        if d.get("amplitude_deg") is not None:
            rows += [("theta amplitude [deg]", d["amplitude_deg"]),
                     ("theta mean [deg]", d["mean_deg"]), ("theta peak [deg]", d["peak_deg"])]
        rows += [("output amplitude", d["amplitude_output"]),
                 ("output mean", d["mean_output"]), ("sliding [%]", d["sliding_percent"]),
                 ("symmetric", d["symmetric"]), ("orbitally stable", d["orbitally_stable"]),
                 ("multipliers", d["multipliers"]),
                 ("segments per period", d["segments_per_period"])]
        return html_table(f"PeriodicOrbit of {self.system.name or 'relay loop'}", rows,
                          notes=self.notes)

    def display_measures(self) -> dict:
        """:func:`~castor_tsypkin.relay.system.display_measures` of this orbit."""
        names = list(self.system.state_names)
        return display_measures(
            self.system, {nm: self.state_max[names.index(nm)] for nm in self.system.display},
            {nm: self.state_min[names.index(nm)] for nm in self.system.display},
            {nm: self.mean(nm) for nm in self.system.display})

    def summary(self) -> str:
        """One-line description (the first display state in its unit, else ``y``)."""
        if self.system.display:
            nm, (unit, factor) = next(iter(self.system.display.items()))
            a = (f"{factor * self.amplitude(nm):.4g} {unit}, "
                 f"mean {factor * self.mean(nm):+.3g} {unit}")
        else:
            a = f"|y| {self.amplitude_output:.4g}, mean {self.output_mean:+.3g}"
        st = "stable" if self.orbitally_stable else "unstable"
        sym = "symmetric" if self.symmetric else "asymmetric"
        return (f"{self.frequency_hz:.4f} Hz, {a}, {self.sliding_percent:.1f}% sliding, "
                f"{sym}, {st} (max mult {np.max(self.multipliers) if self.multipliers.size else 0:.3g})")

    def __str__(self):
        return "PeriodicOrbit: " + self.summary()


# --------------------------------------------------------------------- machinery
def _section(normal, level, direction):
    return Section.of(normal, level, direction)


def _return_point(flow, x, section, t_max, mode):
    """``(x, mode, t)`` where the motion from ``x`` in relay ``mode`` next reaches
    ``section``: one step of the full return map of its level
    (:meth:`.returnmap.ReturnMap.__call__`, without making the map object: the inner
    loop of the searches)."""
    end = flow.end_state(x, int(mode), float(t_max), section)
    if end.end != "section":
        raise OrbitFailure(f"the trajectory did not return to the section (ended: {end.end})")
    return end.x, end.mode, end.t


#: run the periods of :func:`follow_motion` that need no decision in one compiled call
#: (:meth:`.returnmap.ReturnMap.iterate`); ``False`` drives every period from Python,
#: one return at a time, as the reference the tests compare it with
_COMPILED_FOLLOW = True


class KickDiverged(OrbitFailure):
    """The perturbed motion left the divergence bound (the kick may have been too big).

    Parameters
    ----------
    *args
        The message, as for any exception.
    """


def _map(flow, rs, x, level, symmetric, t_max, mode=None):
    """``(P(x), J, segments)`` of the return map of ``C x = level`` (the half-period map
    with the symmetry when ``symmetric``): :meth:`.returnmap.ReturnMap.jacobian`."""
    return ReturnMap(flow, level, t_max, half=symmetric).jacobian(x, mode)


def _newton(flow, rs, x, level, symmetric, t_max, max_iter=30, mode=None):
    """Newton on the return map of the section ``C x = level`` from ``x`` (in relay
    ``mode``): ``(x, J, segments, iterations, residual)`` at the fixed point, else
    :class:`OrbitFailure` (:meth:`.returnmap.ReturnMap.newton`)."""
    return tuple(ReturnMap(flow, level, t_max, half=symmetric).newton(x, mode, max_iter))


#: mode changes after which the settling run before Newton stops (see find_periodic_orbit)
SETTLE_MAX_EVENTS = 200


def _mirror(flow, segs, shift_s=0.0):
    """The mirror image ``x -> -x`` of a chain of segments, ``shift_s`` later: modes and
    next modes mirrored (:meth:`~.filippov.FilippovFlow.mirror`: low and high swap),
    states negated, sections mirrored (``C x = -c`` crossed the other way).  With
    ``shift_s`` the half period, the mirror of a symmetric orbit's first half is its
    second half."""
    out = []
    mirror = flow.mirror
    for s in segs:
        sec = s.section
        if sec is not None:
            sec = _section(sec.normal, -sec.offset, -sec.direction)
        out.append(Segment(mirror(s.mode), s.t0 + shift_s, s.t1 + shift_s, -s.x0, -s.x1,
                           s.end, None if s.next_mode is None else mirror(s.next_mode), sec))
    return out


def orbit_statistics(flow, rs: RelaySystem, segments):
    """Period, sliding share, exact extremes and exact time averages over ``segments``
    (:meth:`~castor_tsypkin.relay.filippov.FilippovFlow.orbit_statistics`).

    Parameters
    ----------
    flow : FilippovFlow
        The exact flow.
    rs : RelaySystem
        The flow's system (unused: kept for the callers).
    segments : list of Segment
        One period of the orbit.

    Returns
    -------
    dict
        ``period_s``, ``sliding_percent``, ``state_max``, ``state_min``, ``state_mean``,
        ``output_max``, ``output_min``, ``output_mean``.
    """
    return flow.orbit_statistics(segments)


def build_orbit(flow, level, symmetric, fixed):
    """The :class:`PeriodicOrbit` of a fixed point of a return map.

    Parameters
    ----------
    flow : FilippovFlow
    level : float
        The section level ``C x = level``.
    symmetric : bool
        ``fixed`` is a fixed point of the half-period map with the symmetry.
    fixed : FixedPoint or tuple
        ``(x, J, segments, iterations, residual)``
        (:meth:`.returnmap.ReturnMap.newton`).

    Returns
    -------
    PeriodicOrbit
    """
    x, J, segs, it, res = fixed
    return _build(flow, flow.system, x, level, symmetric, J, segs, it, res)


def _build(flow, rs, x, level, symmetric, J, segs, it, res):
    full = segs + _mirror(flow, segs, segs[-1].t1) if symmetric else segs
    if symmetric:
        # x(t + T/2) = -x(t): the second half mirrors the first, so the extremes over the
        # period are max(max, -min) of the half, and the mean is zero
        half = flow.orbit_statistics(segs)
        hi = np.maximum(half["state_max"], -half["state_min"])
        yhi = max(half["output_max"], -half["output_min"])
        stats = dict(period_s=2 * half["period_s"], sliding_percent=half["sliding_percent"],
                     state_max=hi, state_min=-hi, state_mean=np.zeros(rs.n_states),
                     output_max=yhi, output_min=-yhi, output_mean=0.0)
    else:
        stats = flow.orbit_statistics(full)
    ev = eigenvalues(J)
    mags = np.sort(np.abs(ev) ** (2 if symmetric else 1))
    slides = any(flow.is_sliding(s.mode) for s in segs)
    trivial = 1 + (1 if slides else 0)
    mult = mags[trivial:]
    return PeriodicOrbit(
        system=rs, x_section=np.array(x), section_level=level, symmetric=symmetric,
        period_s=stats["period_s"], segments=full, sliding_percent=stats["sliding_percent"],
        state_max=stats["state_max"], state_min=stats["state_min"],
        state_mean=stats["state_mean"], output_max=stats["output_max"],
        output_min=stats["output_min"], output_mean=stats["output_mean"],
        multipliers=mult, orbitally_stable=bool(np.count_nonzero(mult < 1.0) == mult.size),
        newton_iterations=it, residual=res, return_jacobian=np.array(J),
        return_eigenvalues=ev)


def find_periodic_orbit(rs: RelaySystem, x_seed, period_guess_s, settle_periods=4,
                        symmetric=True, max_iter=30, flow=None):
    """Find the Filippov periodic orbit near a seed state.

    Parameters
    ----------
    rs : RelaySystem
    x_seed : ndarray
        A state near the orbit (e.g. the Tsypkin candidate's switching state).
    period_guess_s : float
        Expected period in s.
    settle_periods : int
        Periods of Filippov dynamics run from the seed before Newton starts.
    symmetric : bool
        Look for a symmetric orbit (half-period map) or any orbit (full-period map); a
        loop without the mirror symmetry (asymmetric levels, a constant input) is always
        searched with the full-period map.
    flow : FilippovFlow, optional
        Kernel of ``rs`` to reuse (built if omitted).

    Returns
    -------
    PeriodicOrbit

    Raises
    ------
    RuntimeError
        If the trajectory does not return to the section or Newton fails.
    """
    return _find(rs, x_seed, period_guess_s, settle_periods, symmetric, max_iter, flow)[0]


def _find(rs, x_seed, period_guess_s, settle_periods, symmetric, max_iter, flow):
    """:func:`find_periodic_orbit`, also returning where the motion from the seed first
    reached the section (Newton's start) and its relay mode."""
    flow = flow if flow is not None else FilippovFlow(rs)
    symmetric = bool(symmetric) and flow.symmetric
    T = float(period_guess_s)
    x = np.asarray(x_seed, float)
    x_start, mode, level = _settle(flow, rs, x, T, settle_periods)
    x, J, segs, it, res = _newton(flow, rs, x_start, level, symmetric, 4 * T, max_iter,
                                  mode)
    return _build(flow, rs, x, level, symmetric, J, segs, it, res), x_start, mode


def _settle(flow, rs, x, T, settle_periods):
    """``(x_start, mode, level)`` of :func:`_find`: where the motion from the seed ``x``,
    after settling, first crosses the section ``C x = level`` upwards, ``level`` taken
    from the settling run."""
    # settle for ``settle_periods`` periods of the seed, or SETTLE_MAX_EVENTS mode changes
    # if the motion is much faster than the seed (a 0.1 Hz crossing of a loop whose
    # motion is a 794 Hz bounce between the hysteresis thresholds: 16000 periods)
    run = flow.run(x, flow.initial_mode(x), settle_periods * T,
                   max_events=SETTLE_MAX_EVENTS)
    if run.end in ("diverged", "zeno"):
        raise OrbitFailure(f"the seed trajectory ended: {run.end}")
    x_end = run.x_end
    t_last = float(run.t1s[-1])
    if flow.is_sliding(int(run.modes[-1])) and t_last - float(run.t0s[-1]) >= T:
        # not "rest": sliding may be unstable (zeros of the loop in the right half
        # plane) and the motion leave the surface later; the census follows it on
        raise OrbitFailure("no periodic orbit found from the candidate: the settling run "
                           "ends inside a sliding segment longer than a period")
    # level: halfway up the positive excursion of y over the last period (or the last
    # half of a run cut short by the event cap); failing that, over the whole run, and
    # then over a run ten times longer: the motion from a candidate can slide through
    # the last seed period and oscillate at half the seed's frequency (case 5 at
    # k = 1e6 N/m, v = 5 m/s: a 27.5 Hz candidate, a 13.95 Hz orbit)
    try:
        level = section_level(flow, run, min((settle_periods - 1) * T, 0.5 * t_last))
    except OrbitFailure:
        try:
            level = section_level(flow, run, 0.0)
        except OrbitFailure:
            run = flow.run(x_end, run.mode_after, 10 * settle_periods * T,
                           max_events=SETTLE_MAX_EVENTS)
            if run.end in ("diverged", "zeno"):
                raise OrbitFailure(f"the seed trajectory ended: {run.end}") from None
            x_end = run.x_end
            level = section_level(flow, run, 0.5 * float(run.t1s[-1]))
    x_start, mode, _ = _return_point(flow, x_end, _section(rs.C, level, +1), 4 * T,
                                     run.mode_after)
    return x_start, mode, level


def section_level(flow, run, t_from):
    """A section level ``C x = level`` that the motion of ``run`` crosses upwards, from its
    part after ``t_from``: half the largest ``y`` for a loop with the mirror symmetry (its
    oscillations straddle ``y = 0``), else halfway between the smallest and largest ``y``.

    Only a section level is needed: any level that the orbit crosses upwards once per
    period will do.  The extremes are therefore estimated from the exact states at
    three interior points of each segment
    (:meth:`~castor_tsypkin.relay.filippov.FilippovFlow.peak_output`).  An excursion at
    rounding level (below 1e-9 of the scale of ``y``, ``sum_i |C_i x_i|`` at the segment
    ends: the motion slid, or stayed below zero, all that time) is no excursion.

    Parameters
    ----------
    flow : FilippovFlow
        The exact flow.
    run : Run or list of Segment
        The motion (:class:`~castor_tsypkin.relay.filippov.Run`).
    t_from : float
        Time [s] from which the motion counts.

    Returns
    -------
    float
        The level [units of y].

    Raises
    ------
    OrbitFailure
        The motion has no excursion of ``y``.
    """
    rs = flow.system
    run = Run.of_segments(run) if isinstance(run, list) else run
    ymax = flow.peak_output(run, t_from)
    ends = None
    if flow.symmetric:
        if ymax > 0:
            ends = np.vstack((run.X0, run.x_end))
            scale = float(np.max(np.abs(ends) @ np.abs(rs.C)))
            if ymax > 1e-9 * scale:
                return 0.5 * ymax
        raise OrbitFailure("the trajectory has no positive excursion of y")
    ymin = -flow.peak_output(run, t_from, sign=-1.0)
    if ymax > ymin:
        ends = np.vstack((run.X0, run.x_end))
        scale = float(np.max(np.abs(ends) @ np.abs(rs.C)))
        if ymax - ymin > 1e-9 * scale:
            return 0.5 * (ymax + ymin)
    raise OrbitFailure("the trajectory has no excursion of y")


def mirrored_orbit(flow, orbit: PeriodicOrbit) -> PeriodicOrbit:
    """The mirror image ``x -> -x`` of an orbit of a loop with the mirror symmetry
    (``flow.symmetric``): also an orbit, with the relay modes mirrored.

    Parameters
    ----------
    flow : FilippovFlow
        The exact flow (its mode mirror).
    orbit : PeriodicOrbit
        The orbit.

    Returns
    -------
    PeriodicOrbit
        A copy with the section point, the section level, the segments, the extremes and
        the means mirrored (maximum and minimum exchanged); period and multipliers are
        those of ``orbit``.
    """
    from dataclasses import replace

    return replace(orbit, x_section=-orbit.x_section, section_level=-orbit.section_level,
                   segments=_mirror(flow, orbit.segments), state_max=-orbit.state_min,
                   state_min=-orbit.state_max, state_mean=-orbit.state_mean,
                   output_max=-orbit.output_min, output_min=-orbit.output_max,
                   output_mean=-orbit.output_mean, notes=list(orbit.notes))


#: the canonical orbits made per flow (one flow per loop and per predict)
_CANONICAL = weakref.WeakKeyDictionary()


def canonical_orbit(flow, orbit: PeriodicOrbit) -> PeriodicOrbit:
    """Of an asymmetric orbit and its mirror image, the one with mean output ``>= 0``,
    on its own section (``y`` rising through half its peak, as :func:`find_periodic_orbit`
    puts it).  A loop without the mirror symmetry has no mirror pairs: the orbit as it
    is.

    Which member of the pair an escape reaches depends on the rounding of the kick
    direction, and an orbit recognised as the mirror of a known one comes as a mirrored
    copy (section below zero, crossed downwards); this gives one representation.  The
    mirror ``x -> -x`` maps the orbit onto an orbit exactly, so the period, extremes,
    mean and multipliers carry over; only the section point and the segments (one
    period from it) are recomputed.  The representations made are remembered per flow,
    so the same orbit reached again returns the same one (with ``orbit``'s notes).

    Parameters
    ----------
    flow : FilippovFlow
        The exact flow.
    orbit : PeriodicOrbit
        An asymmetric orbit.

    Returns
    -------
    PeriodicOrbit
        ``orbit`` itself if it already has a mean output ``>= 0`` and a positive
        section level (or the loop has no mirror symmetry), else the canonical copy.
    """
    from dataclasses import replace

    if not flow.symmetric:
        return orbit
    target = orbit if orbit.output_mean >= 0 else mirrored_orbit(flow, orbit)
    if target is orbit and orbit.section_level > 0:
        return orbit
    # the same orbit reached from another crossing of the loop: the representation made
    # then (the flow is one per loop and per predict)
    done = _CANONICAL.setdefault(flow, [])
    for canon in done:
        if same_orbit(orbit, canon, rtol=1e-9):
            return replace(canon, notes=list(orbit.notes))
    out = _canonical_section(flow, flow.system, orbit, target)
    done.append(out)
    return out


def _canonical_section(flow, rs, orbit, target):
    """``target`` (``orbit`` or its mirror image) on the section ``y = frac peak``
    crossed upwards, for the first ``frac`` that works (see :func:`_canonical`)."""
    from dataclasses import replace

    T = target.period_s
    peak = target.output_max
    if not peak > 0:
        return target
    # a level that y crosses upwards once per period: half the peak as a rule, but an
    # orbit with two humps above it (case 19 at 6.79 Hz) needs another
    for frac in (0.5, 0.7, 0.85, 0.3, 0.95, 0.15):
        level = frac * peak
        ret = ReturnMap(flow, level, 1.5 * T)
        try:
            x, mode, _ = ret(target.x_section, target.segments[0].mode)
            segs = ret.segments(x, mode)
        except OrbitFailure:
            continue
        scale = max(float(np.abs(x).max()), 1e-300)
        res = float(np.abs(segs[-1].x1 - x).max()) / scale
        if abs(segs[-1].t1 - T) <= 1e-6 * T and res <= 1e-8:
            return replace(target, x_section=np.array(x), section_level=level,
                           segments=segs, residual=max(res, target.residual),
                           notes=list(orbit.notes), return_jacobian=None,
                           return_eigenvalues=None)
    return target


def known_on_section(flow, known, sec):
    """Where each known orbit (and, in a loop with the mirror symmetry, the mirror of an
    asymmetric one) crosses the section ``sec`` (``C x = level`` crossed upwards).

    Parameters
    ----------
    flow : FilippovFlow
        The exact flow.
    known : iterable of PeriodicOrbit
        The orbits.
    sec : Section
        The section.

    Returns
    -------
    list of (ndarray, int, (PeriodicOrbit, bool))
        ``(state, relay mode, (orbit, mirrored))`` per crossing; ``mirrored`` tells
        whether the point is on the orbit's mirror image (made by :func:`mirrored_orbit`
        only if the motion is found to settle there).  An orbit whose ``y`` never
        reaches the level, or whose return fails, contributes nothing.
    """
    out = []
    for orb in known:
        mode0 = orb.segments[0].mode
        for flip in ((False,) if (orb.symmetric or not flow.symmetric) else (False, True)):
            # the mirror x -> -x: section point, relay mode and range of y negated
            lo, hi = ((-orb.output_max, -orb.output_min) if flip
                      else (orb.output_min, orb.output_max))
            if not lo < sec.offset < hi:
                continue                     # y never crosses the level on this orbit
            try:
                xk, mk, _ = _return_point(flow, -orb.x_section if flip else orb.x_section,
                                          sec, 1.5 * orb.period_s,
                                          flow.mirror(mode0) if flip else mode0)
            except (OrbitFailure, ValueError):
                continue
            out.append((xk, mk, (orb, flip)))
    return out


def _approaches(flow, x, x_fixed, sec, t_max, periods=2, mode=None):
    """True if ``periods`` returns of the motion from ``x`` (in relay ``mode``) to
    ``sec`` each come closer to the fixed point ``x_fixed`` of that return map."""
    d = float(np.abs(x - x_fixed).max())
    for _ in range(periods):
        try:
            x, mode, _ = _return_point(flow, x, sec, t_max, mode)
        except OrbitFailure:
            return False
        d_new = float(np.abs(x - x_fixed).max())
        if not d_new < d:
            return d_new == 0.0
        d = d_new
    return True


def _reaches(flow, x, x_fixed, sec, t_max, mode, target, max_periods):
    """True if, within ``max_periods`` returns to ``sec``, the motion from ``x`` comes
    within ``target`` (max-norm) of the fixed point ``x_fixed``."""
    for _ in range(max_periods):
        try:
            x, mode, _ = _return_point(flow, x, sec, t_max, mode)
        except OrbitFailure:
            return False
        if float(np.abs(x - x_fixed).max()) <= target:
            return True
    return False


def _settle_asymmetric(rs, orbit: PeriodicOrbit, max_periods=160, flow=None, kick=0.3,
                       newton_below=3e-2, known=(), branch=1.0):
    """Follow the unstable direction of ``orbit`` to a nearby stable orbit.

    The symmetric orbit is perturbed along the dominant eigenvector of its full-period
    Jacobian, by ``kick`` (30 %) of the orbit size, and the exact Filippov return map
    of a section ``y = level`` is iterated period by period (``level`` is half the
    peak of ``y`` over the last periods, re-taken whenever the motion stops crossing
    it).  Once one period moves the state by less than ``newton_below`` (3 %) of the
    orbit size and the motion is contracting (the move shrinks from one period to the
    next), Newton on the full-period map is tried; a failed try is repeated only after
    the move has halved.  The result is accepted if Newton converges to a stable
    orbit other than the symmetric one and two more periods of the motion bring the
    iterate closer to it each time (so it is the orbit the motion is approaching, not
    another attractor Newton jumped to); otherwise the iteration goes on, up to
    ``max_periods``.  A weak instability (multiplier 1.06 in case 3) needs many
    periods to leave the symmetric orbit.

    ``known`` orbits (found at other crossings of the same loop) are used twice: when
    the motion comes within 5 % of a known *stable* orbit on the section and two more
    periods bring it closer, that orbit (or its mirror image) is returned without a
    new Newton solve; while it is within 5 % of a known *unstable* orbit, no Newton is
    tried (Newton would return that orbit).
    """
    flow = flow if flow is not None else FilippovFlow(rs)
    T = orbit.period_s
    mode = orbit.segments[0].mode           # the relay mode at the section point
    J = orbit.return_jacobian if (orbit.symmetric or not flow.symmetric) else None
    if J is None:
        _, J, _ = _map(flow, rs, orbit.x_section, orbit.section_level, True, 4 * T, mode)
    # the full-period map: the half-period one squared where the orbit is symmetric
    ev, V = np.linalg.eig(J @ J if orbit.symmetric else J)
    i = int(np.abs(ev).argmax())
    v = np.real(V[:, i])
    v = v - rs.C * (rs.C @ v) / (rs.C @ rs.C)
    vmax = np.abs(v).max()
    if vmax == 0:
        raise OrbitFailure("no unstable direction to follow")
    scale = max(np.abs(orbit.x_section).max(), 1e-300)
    x = orbit.x_section + branch * kick * scale * v / vmax

    def reject(cand):
        # Newton came back to the symmetric orbit the motion is leaving
        return (abs(cand.period_s - orbit.period_s) < 1e-6 * orbit.period_s
                and abs(cand.state_mean @ cand.state_mean) < 1e-12 * scale ** 2)

    # the kick lies in the section plane of the orbit (C v = 0), so the motion starts on
    # that section: its level is the first one the iteration uses
    return follow_motion(flow, x, mode, T, scale, max_periods, newton_below, known,
                         reject, "the motion from near the unstable symmetric orbit",
                         level=orbit.section_level)


def _follow(flow, rs, x, mode, T, scale, max_periods, newton_below, known, reject, what,
            level=None):
    return follow_motion(flow, x, mode, T, scale, max_periods, newton_below, known, reject,
                         what, level)


def follow_motion(flow, x, mode, T, scale, max_periods, newton_below, known, reject, what,
                  level=None):
    """Iterate the exact return map from ``x`` (relay ``mode``) until the motion settles
    on a stable orbit, which Newton then solves (see :func:`_settle_asymmetric`, whose
    loop this is).

    If ``level`` is given and the motion from ``x`` first comes back to that section
    after at least half a period (it crosses it once a period), the iteration starts
    there.  Otherwise (an earlier return: the kick makes ``y`` wiggle about the level,
    and the motion can settle on an orbit that crosses it several times a period, whose
    return map never converges), and whenever the motion stops crossing the section, the
    level is half the peak of ``y`` over the second of two periods run first
    (:func:`section_level`).

    Parameters
    ----------
    flow : FilippovFlow
        The exact flow.
    x : array_like, shape (n,)
        Start state.
    mode : int
        Relay mode at ``x``.
    T : float
        Period scale [s].
    scale : float
        Orbit size the moves are measured against [units of x].
    max_periods : float
        Longest follow, in periods ``T``.
    newton_below : float
        Move per return, relative to ``scale``, below which Newton is tried.
    known : list of PeriodicOrbit
        Orbits found so far: a return near a stable one that approaches it is that orbit.
    reject : callable
        ``reject(candidate) -> bool``: a Newton result not to accept.
    what : str
        The motion, for the failure message.
    level : float, optional
        The section ``C x = level`` [units of y] that ``x`` lies on (an orbit's own
        section).

    Returns
    -------
    PeriodicOrbit

    Raises
    ------
    OrbitFailure
        No stable one-loop orbit within ``max_periods`` periods (:class:`KickDiverged`
        where the motion diverged).
    """
    rs = flow.system
    t_done = 0.0
    ratios = []
    sec = None
    prev = np.inf
    last_try = np.inf
    marks = None
    if level is not None:
        sec0 = _section(rs.C, level, +1)
        try:
            x1, m1, t1 = _return_point(flow, x, sec0, 4 * T, mode)
        except OrbitFailure:
            t1 = 0.0
        if t1 >= 0.5 * T:
            sec = sec0
            move = float(np.abs(x1 - x).max()) / scale
            if move >= 0.1 or not known:
                # the loop's first period, which decides nothing (no move ratio yet, and
                # no known orbit is looked for after a move this large): start after it
                t_done, prev, x, mode = t1, move, x1, m1
    while t_done < max_periods * T:
        if sec is None:
            run = flow.run(x, mode, 2 * T)
            if run.end in ("diverged", "zeno"):
                cls = KickDiverged if run.end == "diverged" else OrbitFailure
                raise cls(f"the perturbed trajectory ended: {run.end}")
            t_done += float(run.t1s[-1])
            level = section_level(flow, run, 0.5 * T)
            sec = _section(rs.C, level, +1)
            try:
                x, mode, t_first = _return_point(flow, run.x_end, sec, 4 * T,
                                                 run.mode_after)
            except OrbitFailure:
                # the motion rose to that level in the run but not again after it (it
                # is still changing): go on from the run's end with a new level
                x, mode = run.x_end, run.mode_after
                t_done += 4 * T
                sec = None
                continue
            t_done += t_first
            prev = np.inf
            marks = None                     # known orbits on this section: when needed
        if _COMPILED_FOLLOW:
            # the periods that need no decision run compiled (same states, bit for bit);
            # the one that does comes back here as (x, Px) and goes through the body
            status, x, mode, got = ReturnMap(flow, level, 4 * T).iterate(
                x, mode, scale=scale, newton_below=newton_below,
                need_marks=marks is None and bool(known), marks=marks, prev=prev,
                ratios=ratios, last_try=last_try, t_done=t_done, t_cap=max_periods * T)
            prev, ratios, last_try, t_done = got[:4]
            if status == FOLLOW_CAP:
                break
            if status == FOLLOW_INCONSISTENT:
                _return_point(flow, x, sec, 4 * T, mode)     # raises its ValueError
            if status == FOLLOW_FAIL:
                sec = None                   # the motion no longer reaches the level
                continue
            Px, mode, t_run = got[4:]
        else:
            try:
                Px, mode, t_run = _return_point(flow, x, sec, 4 * T, mode)
            except OrbitFailure:
                sec = None                   # the motion no longer reaches the level
                continue
        t_done += t_run
        move = float(np.abs(Px - x).max()) / scale
        near_unstable = False
        if marks is None and known and move < 0.1:
            # only a motion that has slowed down can be near a known orbit
            marks = known_on_section(flow, known, sec)
        for xk, mk, (ok, flip) in marks or ():
            if mk == mode and float(np.abs(Px - xk).max()) < 0.05 * scale:
                if not ok.orbitally_stable:
                    near_unstable = True
                elif _approaches(flow, Px, xk, sec, 4 * T, mode=mode):
                    return mirrored_orbit(flow, ok) if flip else ok
        q_now = move / prev if np.isfinite(prev) and prev > 0 else np.inf
        q_last = ratios[-1] if ratios else np.inf
        # a steady contraction (two equal ratios q < 1): Aitken's estimate of the fixed
        # point, Px + q/(1 - q) (Px - x), lets Newton start earlier and closer
        steady = (0.05 < q_now < 0.95 and 0.05 < q_last < 0.95
                  and abs(q_now - q_last) < 0.2 * q_now)
        start = Px
        threshold = newton_below
        if steady:
            start = Px + (q_now / (1.0 - q_now)) * (Px - x)
            threshold = 5 * newton_below
        if move > 4 * last_try:
            last_try = np.inf                # the motion has moved on since that try
        if (move < threshold and q_now < 1 and move < 0.5 * last_try
                and not near_unstable):
            last_try = move
            try:
                xn, Jn, segs_n, it, res = _newton(flow, rs, start, level, False, 4 * T,
                                                  mode=mode)
            except OrbitFailure:
                xn = None
            if xn is not None:
                cand = _build(flow, rs, xn, level, False, Jn, segs_n, it, res)
                if (not reject(cand) and cand.orbitally_stable
                        and _approaches(flow, Px, xn, sec, 4 * T, mode=mode)):
                    return cand
        if np.isfinite(prev) and prev > 0:
            ratios.append(move / prev)
            q = ratios[-2:]
            if len(q) == 2 and min(q) > 1.02 and max(q) < 1.5 * min(q) and move < 0.1:
                # a steady escape: the moves grow by q per period along the unstable
                # manifold, so the deviation from the unstable orbit is about
                # q move / (q - 1); double it, by at most 0.1 of the orbit size (the
                # move, and so the jump, lies in the section plane)
                qq = float(np.mean(q))
                jump = (qq / (qq - 1.0)) * (Px - x)
                size = float(np.abs(jump).max()) / scale
                if size > 0.1:
                    jump *= 0.1 / size
                Px = Px + jump
                ratios.clear()
                move = np.inf
        prev = move
        x = Px
    raise OrbitFailure(
        f"{what} did not settle on a one-loop periodic orbit within {max_periods} periods "
        f"(it may be quasi-periodic, chaotic or a multi-loop orbit; simulate to see)")


def _half_period_multiplier(orbit: PeriodicOrbit):
    """The dominant eigenvalue of a symmetric orbit's half-period map (with the
    symmetry), when it is real; else ``None``.  Negative: the instability breaks the
    symmetry and the two branches of the unstable direction are mirror images."""
    J = orbit.return_jacobian if orbit.symmetric else None
    if J is None:
        return None
    ev = orbit.return_eigenvalues
    if ev is None:
        ev = eigenvalues(J)
    lam = ev[int(np.abs(ev).argmax())]
    if abs(lam.imag) > 1e-12 * max(abs(lam), 1e-300):
        return None
    return float(lam.real)


def label_symmetry(orbit: PeriodicOrbit) -> None:
    """Set ``orbit.symmetric``: the flow may have come back to a symmetric orbit
    (``x(t + T/2) = -x(t)``: extremes mirror each other and the mean is zero, to 1e-7 of
    the orbit size; never for a loop without the mirror symmetry).

    Parameters
    ----------
    orbit : PeriodicOrbit
        The orbit; changed in place.
    """
    size = max(np.abs(orbit.state_max).max(), 1e-300)
    orbit.symmetric = (loop_kind(orbit.system).symmetric
                       and _close(orbit.state_max, -orbit.state_min, 1e-7 * size)
                       and _close(orbit.state_mean, 0.0, 1e-7 * size))


def same_orbit(a: PeriodicOrbit, b: PeriodicOrbit, rtol=1e-7) -> bool:
    """The same orbit, or mirror images (period, extremes and mean to ``rtol``).

    Parameters
    ----------
    a, b : PeriodicOrbit
        The orbits (``b`` sets the scales).
    rtol : float, optional
        Relative tolerance: on the period, and on the state maxima and means against
        ``b``'s range of states.

    Returns
    -------
    bool
    """
    if abs(a.period_s - b.period_s) > rtol * b.period_s:
        return False
    size = max(float((b.state_max - b.state_min).max()), 1e-300)
    tol = rtol * size
    same = _close(a.state_max, b.state_max, tol) and _close(a.state_mean, b.state_mean, tol)
    mirror = (_close(a.state_max, -b.state_min, tol)
              and _close(a.state_mean, -b.state_mean, tol))
    return bool(same or mirror)


def _close(a, b, atol) -> bool:
    """``np.allclose(a, b, rtol=0, atol=atol)`` for finite arrays, without its overhead
    (~20 us a call; a prediction makes dozens)."""
    ok = np.abs(np.subtract(a, b)) <= atol
    return bool(np.count_nonzero(ok) == ok.size)


def _far_apart(unstable: PeriodicOrbit, settled: PeriodicOrbit) -> bool:
    """The settled orbit differs from the unstable one by more than 10 % in period or
    30 % in the peak-to-peak of the output: not "the stable orbit nearby".

    Where they are this far apart the outcome of the escape can depend on the size of
    the kick: in a random castor (k = 7.29e5 N/m, alpha = 8.29 deg, s = 0.026 m,
    v = 15.5 m/s, mu = 0.968) the 30 % kick off a 1.44 Hz, 25.4 deg unstable orbit
    reaches a 1.94 Hz, 14.3 deg orbit, while a 1e-3 perturbation settles, after some
    100 s, on a 1.43 Hz, 25.7 deg asymmetric one (as does a 3 % kick).
    """
    if abs(settled.period_s / unstable.period_s - 1.0) > 0.1:
        return True
    pp_u = unstable.output_max - unstable.output_min
    pp_s = settled.output_max - settled.output_min
    return not (0.7 < pp_s / max(pp_u, 1e-300) < 1.0 / 0.7)


def _settled_from_seed(flow, rs, lc, orb, x_start, m_start, known):
    """The stable orbit the motion from the candidate settles on: ``orb`` (found by
    Newton from where the seed's motion first reached the section, ``x_start``) if three
    returns of that motion each come closer to it; otherwise the motion is followed
    (:func:`_follow`) to the stable orbit it does approach.  Near two stable orbits
    (a random castor: 11.81 and 11.59 Hz) two periods of settling are not enough to
    tell which one the motion from the candidate reaches, and Newton can take the
    other."""
    T = orb.period_s
    sec = _section(rs.C, orb.section_level, +1)
    scale = max(np.abs(orb.x_section).max(), 1e-300)
    d0 = float(np.abs(x_start - orb.x_section).max())
    if d0 <= 0.05 * scale and _approaches(flow, x_start, orb.x_section, sec, 4 * T,
                                          periods=3, mode=m_start):
        return orb
    # from farther away (a random castor: 151 % of the orbit size, where the motion came
    # closer for three periods and then settled on another orbit 50 % away), or where
    # the distance does not shrink every period (complex multipliers: the motion spirals
    # in, 0.976 in case 19 at 9.1 Hz): the motion must come within 2 % of the orbit size
    # and a quarter of its start distance, in at most three times the periods the
    # slowest multiplier needs for that (at most 200)
    target = min(0.25 * d0, 0.02 * scale)
    rho = float(np.max(orb.multipliers)) if len(orb.multipliers) else 0.0
    rho = min(max(rho, 1e-3), 0.999)
    need = 3 * int(np.ceil(np.log(max(target, 1e-300) / max(d0, 1e-300)) / np.log(rho)))
    if _reaches(flow, x_start, orb.x_section, sec, 4 * T, m_start, target,
                min(max(need, 6), 200)):
        return orb
    try:
        other = _follow(flow, rs, x_start, m_start, T, scale, 160, 3e-2, known,
                        lambda cand: False, "the motion from the candidate",
                        level=orb.section_level)
    except (RuntimeError, ValueError, np.linalg.LinAlgError) as exc:
        lc.notes.append(f"the motion from the candidate was not seen to approach the stable "
                        f"symmetric orbit Newton found, and following it failed: {exc}")
        return orb
    if same_orbit(other, orb):
        return orb
    label_symmetry(other)
    lc.notes.append(f"Newton from the candidate found another stable orbit, which the "
                    f"motion from the candidate does not settle on: {orb.summary()}")
    if not other.symmetric:
        other = canonical_orbit(flow, other)
    return other


def attach_sliding_orbits(lc, settle_periods=2, flow=None, known=None):
    """Fill ``lc.sliding_orbit`` / ``lc.unstable_sliding_orbit`` where needed.

    Done only when the symmetric Tsypkin cycle is invalid (not simple, wrong switch
    direction, or sliding at the switch).  The orbit reported as ``sliding_orbit`` is
    the one the motion settles on: the symmetric Filippov orbit if it is stable, else
    the stable orbit reached along its unstable direction, with the unstable symmetric
    orbit kept as ``unstable_sliding_orbit``.  A failure is recorded in ``lc.notes``,
    and so is an unstable orbit with two or more unstable multipliers, from which the
    motion can go to different places depending on the perturbation.  Of a mirror
    pair of asymmetric orbits (``x`` and ``-x``) the one with mean output ``>= 0`` is
    reported (:func:`canonical_orbit`).

    Parameters
    ----------
    lc : LimitCycle
        The symmetric cycle of a crossing; changed in place.
    settle_periods : int, optional
        Periods (of the cycle) the motion from the cycle's switch state is run before
        Newton on the return map starts.
    flow : FilippovFlow, optional
        The exact flow of ``lc.system`` (made if not given; a prediction passes one flow
        for all its crossings).
    known : list of PeriodicOrbit, optional
        Orbits found so far for this loop: an orbit the motion reaches that is one of
        them is reused, and new ones are appended.

    Returns
    -------
    LimitCycle
        ``lc`` itself.
    """
    if lc.valid:
        return lc
    rs = lc.system
    if flow is None:
        flow = FilippovFlow(rs)
    try:
        orb, x_start, m_start = _find(rs, lc.x0, lc.period_s, settle_periods, True, 30,
                                      flow)
    except (RuntimeError, ValueError, np.linalg.LinAlgError) as exc:
        # ValueError: the kernel refuses a state whose mode is ambiguous at rounding level
        # (tiny loops, |y| ~ 1e-14 at the seed); the search is abandoned, not the prediction
        lc.notes.append(f"sliding orbit: {exc}")
        return lc
    if known is None:
        known = []
    if orb.orbitally_stable:
        lc.sliding_orbit = _settled_from_seed(flow, rs, lc, orb, x_start, m_start, known)
        if all(lc.sliding_orbit is not k for k in known):
            known.append(lc.sliding_orbit)
        return lc
    lc.unstable_sliding_orbit = orb
    known.append(orb)
    n_unstable = int(np.count_nonzero(np.asarray(orb.multipliers) > 1.0))
    if n_unstable >= 2:
        # one unstable direction has two branches; in every paper case its half-period
        # multiplier is negative (symmetry-breaking), so the branches are mirror images
        # and the motion settles on one orbit or its mirror.  With a 2-D unstable
        # manifold (a complex pair, or two real multipliers as in cases 11 and 22 at
        # 2.13 Hz) the outcome can depend on the perturbation (case 9 at 4.35 Hz: along
        # some directions the motion diverges; case 19 at 6.79 Hz: the two branches of
        # the dominant direction, kicked by 1e-3, settle on 8.93 and 12.58 Hz).  Following
        # the other branch too was tried: in no paper case did it add an orbit, and it
        # made case 5 (58 -> 80 ms) and case 19 (0.78 -> 1.26 s) slower, so it is noted
        # instead
        lc.notes.append(
            f"the unstable symmetric sliding orbit has {n_unstable} unstable multipliers: "
            "the motion near it may settle elsewhere, or diverge, depending on the "
            "perturbation (simulate to check); a sliding_orbit reported here is where "
            "one branch of its dominant unstable direction leads")
    others = [k for k in known if k is not orb]
    try:
        try:
            other = _settle_asymmetric(rs, orb, flow=flow, known=others)
        except KickDiverged:
            # a kick of 30 % of a large orbit can carry the motion past the divergence
            # bound (case 11 at 2.13 Hz: a 43 deg orbit against a 57 deg bound); a
            # tenth of it follows the unstable direction more closely
            other = _settle_asymmetric(rs, orb, flow=flow, known=others, kick=0.03)
    except (RuntimeError, ValueError, np.linalg.LinAlgError) as exc:
        lc.notes.append(f"asymmetric orbit: {exc}")
        return lc
    if other.orbitally_stable:
        label_symmetry(other)
        if n_unstable == 1 and _far_apart(orb, other):
            # not "the stable orbit nearby": check with a kick of a tenth, which follows
            # the unstable direction more closely, and prefer its orbit if it differs
            try:
                near = _settle_asymmetric(rs, orb, flow=flow, known=others, kick=0.03)
            except (RuntimeError, ValueError, np.linalg.LinAlgError):
                near = None
            if near is not None and near.orbitally_stable and not same_orbit(near, other):
                label_symmetry(near)
                lc.notes.append(f"a kick of 30 % along the unstable direction leads to "
                                f"another orbit instead: {other.summary()}")
                other = near
            elif near is None or not near.orbitally_stable:
                lc.notes.append(
                    f"the sliding orbit ({other.frequency_hz:.4g} Hz) is far from the "
                    f"unstable symmetric one ({orb.frequency_hz:.4g} Hz) and a smaller kick "
                    "did not confirm it: smaller perturbations may settle elsewhere after "
                    "a long transient (simulate to check)")
        lam = _half_period_multiplier(orb)
        if n_unstable == 1 and lam is not None and lam > 1.0:
            # a positive half-period multiplier: the instability keeps the symmetry, so
            # the two branches of the unstable direction are not mirror images and can
            # lead to different orbits (a random castor: +5.83, one branch to a 1.79 Hz
            # asymmetric orbit, the other to a 2.21 Hz symmetric one); follow the other
            head = (f"the unstable symmetric sliding orbit's half-period multiplier is "
                    f"positive ({lam:.3g}), so its two unstable branches are not mirror "
                    f"images: ")
            tail = "; where the motion goes depends on the perturbation (simulate to check)"
            try:
                alt = _settle_asymmetric(rs, orb, flow=flow, known=others + [other],
                                         branch=-1.0)
            except (RuntimeError, ValueError, np.linalg.LinAlgError) as exc:
                lc.notes.append(head + f"along the other one, {exc}" + tail)
            else:
                if not alt.orbitally_stable:
                    lc.notes.append(head + "the other one reaches no stable orbit" + tail)
                elif not same_orbit(alt, other):
                    label_symmetry(alt)
                    lc.notes.append(head + "the other one leads to another orbit, "
                                    + alt.summary() + tail)
        if all(other is not k for k in known):
            known.append(other)
        if not other.symmetric:
            other = canonical_orbit(flow, other)
        lc.sliding_orbit = other
    else:
        lc.notes.append("no stable orbit found near the unstable symmetric sliding orbit")
    return lc
