"""The event-exact simulation of a relay loop (:func:`simulate`) and its result
(:class:`SimulationResult`): the motion from a named or given initial state, run by
:class:`~castor_tsypkin.relay.filippov.FilippovFlow` in pieces, sampled on a uniform grid
plus every event, with the steady state of its tail.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np

from .._protocol import html_table, json_ready
from .filippov import EVENT_KINDS, FilippovFlow
from .kinds import analysis_for
from .system import RelaySystem, as_relay_system

__all__ = ["SimulationResult", "simulate", "simulate_filippov", "DEFAULT_DURATION_S",
           "run_text"]

#: default run length [s]; see :func:`simulate`
DEFAULT_DURATION_S = 20.0
#: kernel grid steps (``FilippovFlow.dt``) per call of the event loop in :func:`simulate`:
#: a long run is integrated in pieces of this length, so that Python regains control
#: (to handle Ctrl-C, to drop what is not kept) at least this often; case 5: 197 s of
#: motion, ~0.1 s of computing.  A run shorter than one piece is one call, as before.
SIM_CHUNK_STEPS = 100_000
#: samples ``(t, x, y, mode)`` a :class:`SimulationResult` keeps at most (~56 MB for
#: four states): a longer run keeps the last ones, and its default output step is
#: coarsened to ``duration / (MAX_SAMPLES / 2)``
MAX_SAMPLES = 1_000_000
#: segments (and events) a :class:`SimulationResult` keeps at most, the last ones: the
#: steady-state analysis uses at most these (case 5: the last ~340 s, ~2900 periods)
MAX_SEGMENTS = 10_000


@dataclass(eq=False)
class SimulationResult:
    """Result of :func:`simulate`.

    Attributes
    ----------
    t : ndarray, shape (k,)
        Sample times [s]: a uniform output grid plus every event time.
    x : ndarray, shape (k, n)
        Exact states at ``t`` (castor: theta [rad], theta' [rad/s], delta [m], delta' [m/s]).
    y : ndarray, shape (k,)
        Relay input ``y = C x`` (castor: sigma).
    mode : ndarray of int, shape (k,)
        Mode code at each sample (+1 low, -1 high, 2 dead band, 0 and +-3 sliding:
        :mod:`.switching`; at an event time, the new mode).
    events : list of (float, str)
        ``(time [s], kind)`` of every mode change, and of the stop for diverged/zeno runs
        (the last :data:`MAX_SEGMENTS` of a longer run; ``switches`` counts them all).
    status : str
        ``"ok"``, ``"diverged"`` or ``"zeno"``.
    status_time : float
        Time [s] the run stopped (``duration_s`` when ``status == "ok"``).
    switches : int
        Number of mode changes (switches, entries into and exits from sliding).
    duration_s : float
        Requested duration [s].
    initial_state : ndarray
        The initial state.
    initial_label : str
        How the initial state was chosen ("paper", "small", "user", ...).
    steady : SteadyState or None
        Steady-state analysis of the last part of the run (``None`` if not analysable).
    segments : list of Segment
        The exact piecewise solution (a run of more than :data:`MAX_SEGMENTS` segments
        keeps the last :data:`MAX_SEGMENTS`, with a note: memory does not grow with the
        duration; ``t``/``x`` likewise keep at most :data:`MAX_SAMPLES` samples).
    system : RelaySystem
        The simulated loop (its ``display``, ``initial_states`` and ``label`` say how
        it is reported).
    case : int or None
        ``system.meta["case"]``: the paper case number when the producer gave one.
    flow : FilippovFlow
        The kernel used.
    notes : list of str
        Remarks (for example which default initial state was used).
    stopped_by : str or None
        With ``duration="steady"``: why the run stopped, ``"periodic"`` (the periodicity
        test passed), ``"cap"`` (it did not within the cap), ``"diverged"`` or ``"zeno"``;
        else ``None``.
    """

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    mode: np.ndarray
    events: list
    status: str
    status_time: float
    switches: int
    duration_s: float
    initial_state: np.ndarray
    initial_label: str
    steady: object
    segments: list
    system: RelaySystem
    case: int | None
    flow: "FilippovFlow"
    notes: list = field(default_factory=list)
    stopped_by: str | None = None

    def plot(self, ax=None, **kwargs):
        """Plot the run (see :func:`castor_tsypkin.plotting.simulation_plot.simulation_plot`,
        which takes ``states``).

        Returns
        -------
        PlotResult
        """
        from ..plotting.simulation_plot import simulation_plot

        return simulation_plot(self, ax=ax, **kwargs)

    def to_dict(self) -> dict:
        """Summary as a JSON-ready dict, no time series (``simulate --json``).

        ``steady`` is ``None`` when the end of the run is not analysable (see
        ``status`` and ``notes``); ``events_count`` is ``len(events)``.
        """
        st = None
        if self.steady is not None:
            st = self.steady.to_dict()
        return json_ready({
            "case": self.case,
            "system": self.system.name,
            "status": self.status,
            "status_time_s": self.status_time,
            "duration_s": self.duration_s,
            "initial": self.initial_label,
            "initial_state": [float(v) for v in self.initial_state],
            "switches": self.switches,
            "sliding_possible": bool(self.flow.can_slide),
            "grid_step_s": self.flow.dt,
            "steady": st,
            "steady_stop": self.stopped_by,
            "notes": list(self.notes),
            "events_count": len(self.events),
        })

    def _repr_html_(self):
        rows = [("system", self.system.name or "relay loop"), ("status", self.status),
                ("stopped at [s]", self.status_time), ("duration [s]", self.duration_s),
                ("initial state", f"{self.initial_label}: "
                 + ", ".join(f"{v:.4g}" for v in self.initial_state)),
                ("mode changes", self.switches)]
        st = self.steady
        if st is not None:
            rows += [("steady frequency [Hz]", st.frequency_hz),
                     ("steady output amplitude", st.amplitude_output)]
            rows += [(f"steady {k}", v) for k, v in st.measures.items()]
            rows += [("sliding [%]", st.sliding_percent), ("periodic", st.periodic)]
        return html_table("SimulationResult", rows, notes=self.notes)

    def __str__(self):
        name = self.system.name or "relay loop"
        extra = []
        if self.status == "diverged":
            lim = self.flow.divergence_bound(self.initial_state)
            what = (self.system.state_names[self.system.divergence_state]
                    if self.system.divergence_state is not None else self.system.output_name)
            note = self.system.divergence_note
            extra.append(f"  |{what}| passed the divergence limit {lim:g}"
                         + (f" {note}" if note else ""))
        return run_text(self, f"Filippov simulation of {name}", "mode changes", extra)


def run_text(run, title, switches_label, extra=()) -> str:
    """The ``__str__`` of a simulation result (:class:`SimulationResult`, and
    :class:`~castor_tsypkin.relay.delay.DelayedSimulationResult`): ``title``, the duration
    and start, the status, the switch count as ``switches_label``, the ``extra`` lines,
    then the steady state (or why there is none) and the notes.

    Parameters
    ----------
    run : SimulationResult or DelayedSimulationResult
        The result.
    title : str
        First words of the first line.
    switches_label : str
        How the switch count is labelled.
    extra : iterable of str, optional
        Lines after the switch count.

    Returns
    -------
    str
    """
    lines = [f"{title}: {run.duration_s:g} s from {run.initial_label} initial state "
             f"({', '.join(f'{v:.4g}' for v in run.initial_state)})",
             f"status: {run.status}" + (f" at t = {run.status_time:.6g} s"
                                        if run.status != "ok" else ""),
             f"{switches_label}: {run.switches}", *extra]
    if run.steady is not None:
        lines.append(str(run.steady))
    elif run.status == "ok":
        lines.append("steady state: not analysable (no repeating oscillation at the end)")
    lines.extend(f"note: {n}" for n in run.notes)
    return "\n".join(lines)


def _number_array(value, n, name, units):
    try:
        arr = np.array(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be {n} numbers ({units}), got {value!r}") from None
    if arr.size != n:
        raise ValueError(f"{name} must have {n} entries ({units}), got {arr.size}: {value!r}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite ({units}), got {arr.tolist()}")
    return arr


def _resolve_initial(initial, sysm):
    """(state, label, notes) for the ``initial`` argument of :func:`simulate`; the named
    starts come from ``sysm.initial_states`` (and ``initial_notes``)."""
    n = sysm.n_states
    units = sysm.state_description
    notes = []
    if isinstance(initial, str):
        key = initial.strip().lower()
        if key in sysm.initial_states:
            if key in sysm.initial_notes:
                notes.append(sysm.initial_notes[key])
            return np.array(sysm.initial_states[key], dtype=float), key, notes
        if key == "paper":
            raise ValueError("initial='paper' needs a paper castor case; for a generic loop "
                             "use initial='small' (1e-5 in the first state) or give the "
                             f"{n} initial states as numbers")
        if key == "small":
            x0 = np.zeros(n)
            x0[0] = 1e-5
            return x0, "small", notes
        if "," in initial or " " in initial.strip() or _is_number(initial):
            parts = [p for p in initial.replace(",", " ").split() if p]
            return _number_array(parts, n, "initial", units), "user", notes
        names = list(dict.fromkeys(("paper", "small", *sysm.initial_states)))
        named = ", ".join(repr(k) for k in names)
        raise ValueError(f"initial must be {named} or {n} numbers ({units}), "
                         f"got {initial!r}")
    return _number_array(initial, n, "initial", units), "user", notes


def _is_number(text):
    try:
        float(text)
        return True
    except ValueError:
        return False


def simulate(params_or_sys, initial="paper", duration=None, *, relay_height=None,
             hysteresis=None, output_step=None, divergence_limit=None, max_switches=200,
             zeno_window_s=None, steady_fraction=0.3, periodic_rtol=1e-6):
    """Exact Filippov simulation of a relay loop or castor, with steady-state analysis.

    Parameters
    ----------
    params_or_sys : CastorParameters, RelaySystem or python-control LTI
        The loop (see :func:`~castor_tsypkin.relay.system.as_relay_system`).
    initial : {"paper", "small"} or array_like, default "paper"
        A name of ``system.initial_states`` (castor: ``"paper"``, the case's Fig. 7
        start, cases 1-21: theta = 0.2 rad, delta = 0.01 m; 22-25: 1e-5; for a castor
        that is not a paper case the cases 1-21 start, noted in the result; ``"small"``,
        1e-5 in theta and delta).  Without such an entry ``"small"`` is 1e-5 in the
        first state and ``"paper"`` is an error.  Or the ``n`` states.
    duration : float or "steady", optional
        ``"steady"``: run until the periodicity test passes, 20 s first, then doubling up
        to 320 s (:func:`~castor_tsypkin.relay.settle.run_until_steady`); the result's
        ``stopped_by`` and a note say which happened.  A run of a fixed duration whose
        periodicity test fails carries a warning note.
        Else the simulated time [s], > 0.  Default :data:`DEFAULT_DURATION_S` = 20 s, measured:
        from the small start (1e-5) cases 1, 2, 3, 5, 11, 12 and 13 are periodic to 1e-6
        after 5-10 s (case 13: 20 s), and from the Fig. 7 start cases 2, 3, 5 and 12
        after 5-10 s.  Some runs converge more slowly (case 10 from either start, the
        large starts of cases 1 and 11: slow drifts of theta, because those loops have a
        pole at or near 0); their ``steady.periodic`` is then ``False``.  The 20 s run
        costs well under a second.
    relay_height, hysteresis : float, optional
        Override the loop's relay height ``d`` and hysteresis ``eps``.
    output_step : float, optional
        Spacing [s] of the uniform output grid; default ``min(dt/4, duration/500)``, but
        at least ``duration / (MAX_SAMPLES / 2)``.  At most :data:`MAX_SAMPLES` samples
        and :data:`MAX_SEGMENTS` segments are kept (the last ones, with a note), so the
        memory of a run does not grow with its duration; the steady state is analysed
        on the kept segments.
    divergence_limit : float, optional
        Divergence bound (castor default 1 rad on theta; generic default on ``y``: ten
        times the bound ``d ||g||_1 + sup||C e^{At}|| |x0|`` of every motion when ``A``
        is Hurwitz, else ``1e6 max(1, |x0|_inf, d max|G(j omega)|)``; see the module
        docstring).
    max_switches : int, default 200
        Zeno guard: more than this many mode changes within ``zeno_window_s``.
    zeno_window_s : float, optional
        Zeno window [s], default the kernel's grid step ``0.2/rho``.
    steady_fraction : float, default 0.3
        Fraction of the run, at the end, used for the steady-state analysis.
    periodic_rtol : float, default 1e-6
        Tolerance of the periodicity test of the steady state.

    Returns
    -------
    SimulationResult
        (a :class:`~castor_tsypkin.relay.delay.DelayedSimulationResult`, with the same
        attributes for ``t``, ``x``, ``y``, ``events``, ``status``, ``steady`` and
        ``to_dict``, for a loop with ``delay > 0``)

    Raises
    ------
    ValueError
        For a non-positive or non-numeric duration or output step, or a bad initial state
        (the message names the parameter, the value and the unit).
    """
    sysm = as_relay_system(params_or_sys, relay_height=relay_height, hysteresis=hysteresis)
    if isinstance(duration, (bool, np.bool_)):   # float(True) would be 1 s
        raise ValueError(f"duration must be a number of seconds or 'steady', got "
                         f"{duration!r} [s]")
    # the simulator of the loop's kind: the Filippov flow, or the delayed event simulator
    return analysis_for(sysm).simulate(
        sysm, initial, duration, output_step=output_step, divergence_limit=divergence_limit,
        max_switches=max_switches, zeno_window_s=zeno_window_s,
        steady_fraction=steady_fraction, periodic_rtol=periodic_rtol)


def simulate_filippov(sysm, initial="paper", duration=None, *, output_step=None,
                      divergence_limit=None, max_switches=200, zeno_window_s=None,
                      steady_fraction=0.3, periodic_rtol=1e-6):
    """:func:`simulate` of a delay-free loop: the exact Filippov flow (the parameters are
    :func:`simulate`'s, which says more about each).

    Parameters
    ----------
    sysm : RelaySystem
        The delay-free loop.
    initial : {"paper", "small"} or array_like, optional
        A name of ``sysm.initial_states`` or the ``n`` states.
    duration : float or "steady", optional
        Simulated time [s], > 0 (default :data:`DEFAULT_DURATION_S`), or ``"steady"``:
        until the periodicity test passes (:func:`~castor_tsypkin.relay.settle.run_until_steady`).
    output_step : float, optional
        Spacing [s] of the uniform output grid.
    divergence_limit : float, optional
        Divergence bound [units of y; castor: rad of theta].
    max_switches : int, optional
        Zeno guard: more than this many mode changes within ``zeno_window_s``.
    zeno_window_s : float, optional
        Zeno window [s].
    steady_fraction : float, optional
        Fraction of the run, at the end, used for the steady-state analysis.
    periodic_rtol : float, optional
        Tolerance of the periodicity test.

    Returns
    -------
    SimulationResult

    Raises
    ------
    ValueError
        For a non-positive or non-numeric duration or output step, a run of too many
        grid steps, or a bad initial state.
    """
    until_steady = isinstance(duration, str) and duration.strip().lower() == "steady"
    case = sysm.meta.get("case")
    if duration is None or until_steady:
        duration = DEFAULT_DURATION_S
    try:
        duration = float(duration)
    except (TypeError, ValueError):
        raise ValueError(f"duration must be a number of seconds or 'steady', got "
                         f"{duration!r} [s]") from None
    if not (np.isfinite(duration) and duration > 0):
        raise ValueError(f"duration must be > 0, got {duration!r} [s]")
    x0, label, notes = _resolve_initial(initial, sysm)
    flow = FilippovFlow(sysm, divergence_limit=divergence_limit, max_switches=max_switches,
                        zeno_window_s=zeno_window_s)
    from .domains import check_grid_steps
    from .settle import STEADY_CAP_S

    check_grid_steps(STEADY_CAP_S if until_steady else duration, flow.dt)
    if output_step is None:
        output_step = max(min(flow.dt / 4, duration / 500), duration / (MAX_SAMPLES // 2))
    try:
        output_step = float(output_step)
    except (TypeError, ValueError):
        raise ValueError(f"output_step must be a number of seconds, got {output_step!r} [s]") \
            from None
    if not (np.isfinite(output_step) and output_step > 0):
        raise ValueError(f"output_step must be > 0, got {output_step!r} [s]")
    stopped_by = None
    if until_steady:
        from .settle import run_until_steady

        segs, duration, steady_run, stopped_by = run_until_steady(
            flow, x0, steady_fraction, periodic_rtol)
        output_step = min(output_step, flow.dt / 4, duration / 500)
        notes.append(_steady_note(stopped_by, duration))
        t, X, M = _sample(flow, segs, output_step)
        events = [(s.t1, s.end) for s in segs
                  if s.end in EVENT_KINDS or s.end in ("diverged", "zeno")]
        switches = sum(1 for s in segs if s.end in EVENT_KINDS)
    else:
        segs, (t, X, M), events, switches, dropped = _run_streamed(flow, x0, duration,
                                                                   output_step)
        if dropped:
            notes.append(f"long run: kept the last {len(segs)} of {dropped[0]} segments "
                         f"(from t = {segs[0].t0:.6g} s) and the last {t.size} samples "
                         f"(limits MAX_SEGMENTS = {MAX_SEGMENTS}, MAX_SAMPLES = {MAX_SAMPLES})")
    last = segs[-1]
    status = last.end if last.end in ("diverged", "zeno") else "ok"
    if last.end == "zeno":
        switches += 1       # the event that tripped the guard was a mode change
    steady = None
    if status == "ok":
        from .steady import analyse_steady

        steady = (steady_run if until_steady else
                  analyse_steady(flow, segs, steady_fraction=steady_fraction,
                                 periodic_rtol=periodic_rtol))
        if steady is not None and not steady.periodic and not until_steady:
            notes.append("warning: the run has not settled (the periodicity test failed), "
                         "so the steady numbers describe a transient; duration='steady' "
                         "(CLI --duration steady) runs until it settles")
    return SimulationResult(t=t, x=X, y=X @ np.asarray(sysm.C), mode=M, events=events,
                            status=status, status_time=float(last.t1), switches=switches,
                            duration_s=duration, initial_state=x0, initial_label=label,
                            steady=steady, segments=segs, system=sysm, case=case, flow=flow,
                            notes=notes, stopped_by=stopped_by)


def _steady_note(stopped_by, duration) -> str:
    """The note of a ``duration="steady"`` run: why it stopped after ``duration`` s."""
    return {"periodic": f"duration 'steady': ran {duration:g} s, until the periodicity "
                        f"test passed",
            "rest": f"duration 'steady': ran {duration:g} s, until the relay held one "
                    f"output and the motion settled (rest)",
            "cap": f"duration 'steady': the periodicity test did not pass within the cap "
                   f"of {duration:g} s (the motion has not settled, or is not "
                   f"periodic)"}.get(stopped_by, f"duration 'steady': the run ended: "
                                                 f"{stopped_by}")


def _run_streamed(flow, x0, duration, h):
    """``flow.advance`` from ``x0`` over ``duration`` in pieces of
    :data:`SIM_CHUNK_STEPS` grid steps, sampled on the grid ``k h`` as it goes, keeping
    the last :data:`MAX_SEGMENTS` segments and :data:`MAX_SAMPLES` samples.

    Returns ``(segments, (t, x, mode), events, switches, dropped)``; ``switches``
    counts every mode change of the run; ``dropped`` is ``None`` when everything was
    kept, else ``(segments of the run, samples kept)``.  Each piece restarts the Zeno
    guard's window (more than ``max_switches`` changes within ``zeno_window_s`` are
    still caught inside a piece).
    """

    chunk = SIM_CHUNK_STEPS * flow.dt
    kept = deque(maxlen=MAX_SEGMENTS)
    events = deque(maxlen=MAX_SEGMENTS)
    blocks = deque()
    n_samples = 0
    switches = 0
    n_segments = 0
    trimmed = False
    t_start, x, mode = 0.0, x0, flow.initial_mode(x0)
    while True:
        final = duration - t_start <= chunk * (1 + 1e-12)
        span = duration - t_start if final else chunk
        try:
            segs = flow.advance(x, mode, span)
        except ValueError:
            if t_start == 0.0:
                raise
            # the end state of a piece, rounded, may miss its mode's guards at rounding
            # level: go on in the mode the state itself selects
            segs = flow.advance(x, flow.initial_mode(x), span)
        if t_start:
            for sg in segs:
                sg.t0 += t_start
                sg.t1 += t_start
        last = segs[-1]
        stop = final or last.end != "end"
        t, X, M = _sample(flow, segs, h)
        if not stop:  # the next piece starts with this end state
            t, X, M = t[:-1], X[:-1], M[:-1]
        blocks.append((t, X, M))
        n_samples += t.size
        while n_samples > MAX_SAMPLES:
            bt, bX, bM = blocks[0]
            extra = n_samples - MAX_SAMPLES
            if bt.size <= extra:
                blocks.popleft()
                n_samples -= bt.size
            else:
                blocks[0] = (bt[extra:], bX[extra:], bM[extra:])
                n_samples -= extra
            trimmed = True
        for sg in segs:
            if sg.end in EVENT_KINDS or sg.end in ("diverged", "zeno"):
                events.append((sg.t1, sg.end))
            if sg.end in EVENT_KINDS:
                switches += 1
        n_segments += len(segs)
        kept.extend(segs)
        if stop:
            break
        t_start, x, mode = last.t1, last.x1, last.mode
    t = np.concatenate([b[0] for b in blocks])
    X = np.vstack([b[1] for b in blocks])
    M = np.concatenate([b[2] for b in blocks]).astype(int)
    return (list(kept), (t, X, M), list(events), switches,
            (n_segments, n_samples) if (trimmed or n_segments > len(kept)) else None)


def _sample(flow, segs, h):
    """Exact samples on the grid ``k h`` plus every segment start and the final state."""
    ts, xs, ms = [], [], []
    for s in segs:
        k0 = int(np.floor(s.t0 / h)) + 1
        k1 = int(np.ceil(s.t1 / h)) - 1
        ts.append(np.array([s.t0]))
        xs.append(s.x0.reshape(1, -1))
        ms.append(np.array([s.mode]))
        if k1 >= k0:
            grid = h * np.arange(k0, k1 + 1)
            grid = grid[(grid > s.t0) & (grid < s.t1)]
            if grid.size:
                loc = grid - s.t0
                if grid.size >= 3:
                    md = flow.linear_mode(s.mode)
                    Xg = md.uniform(np.append(s.x0, 1.0), loc[0], h, grid.size)[:, :flow.n]
                else:
                    Xg = flow.flow(s.mode, s.x0, loc).reshape(-1, flow.n)
                ts.append(grid)
                xs.append(Xg)
                ms.append(np.full(grid.size, s.mode))
    last = segs[-1]
    ts.append(np.array([last.t1]))
    xs.append(last.x1.reshape(1, -1))
    ms.append(np.array([last.mode]))
    return np.concatenate(ts), np.vstack(xs), np.concatenate(ms).astype(int)
