"""What the explorer page shows, computed without Panel: the state of one page
(:class:`Session`), the views it computes through the public API, and the background
:class:`Worker` that runs the slow parts.

A parameter change is checked and computed at once (:meth:`Session.set_text`: the locus,
its crossings and the cycle table of ``predict(..., sliding_orbits=False,
census=False)``, about a millisecond for a castor); the slow parts (the full prediction
with the sliding orbits and the census, the truncated locus, a simulation) are jobs
tagged with the generation of the parameters they were computed for, and a page applies
one only while that generation is still the one it shows.
"""
from __future__ import annotations

import threading
from dataclasses import dataclass, field

import numpy as np

from .parameters import Parameter, as_loop, build_loop, parameter_table, parse_value

__all__ = ["Session", "FastView", "FullView", "TruncatedView", "SimulationView", "Row",
           "Worker", "same_orbit", "crossing_class", "cycle_rows", "locus_curve", "row_waveform",
           "row_start", "simulate_row", "display_series", "format_value", "amplitude_label",
           "fast_prediction", "full_view", "truncated_view", "LOCUS_POINTS",
           "SAME_ORBIT_RTOL"]

#: frequencies (log-spaced over the band) at which the page draws a locus
LOCUS_POINTS = 2000


def format_value(value) -> str:
    """The text a field shows for ``value``.

    Parameters
    ----------
    value : float

    Returns
    -------
    str
        10 significant digits, without trailing zeros (``100000``, ``0.125``).
    """
    return f"{float(value):.10g}"


# ------------------------------------------------------------------ pure views
def locus_curve(loop, harmonics="exact", points=LOCUS_POINTS):
    """The Tsypkin locus of ``loop`` over its band, as the page draws it.

    Parameters
    ----------
    loop : Loop
    harmonics : "exact" or int
        The exact locus, or the one truncated to that many odd harmonics.
    points : int
        Frequencies, log-spaced over the band.

    Returns
    -------
    frequency_hz : ndarray
    F : ndarray of complex
        The locus (:func:`~castor_tsypkin.relay.locus.tsypkin_locus`), with NaN breaks at
        its poles (:func:`~castor_tsypkin.plotting.locus_plot.locus_segments`).
    level : float
        ``Im F`` of the crossings, ``-pi eps / (4 d)``.
    """
    from ..plotting.locus_plot import locus_segments
    from ..relay.locus import tsypkin_locus

    lo, hi = loop.band_hz
    omega = 2 * np.pi * np.geomspace(lo, hi, int(points))
    resp = tsypkin_locus(loop.system, omega, harmonics=harmonics)
    w, F = locus_segments(resp)
    return w / (2 * np.pi), F, float(resp.level)


def crossing_class(cycle) -> str:
    """What a checked crossing is, in a few words.

    Parameters
    ----------
    cycle : LimitCycle or DelayedLimitCycle

    Returns
    -------
    str
        ``"stable cycle"`` or ``"unstable cycle"`` (a valid symmetric cycle, by its
        Floquet multipliers), ``"sliding at the switch (32)"``, ``"not simple (extra
        switch)"`` or ``"wrong switch direction"``: the checks of
        :class:`~castor_tsypkin.relay.cycles.LimitCycle`.
    """
    if cycle.valid:
        return {True: "stable cycle", False: "unstable cycle"}.get(cycle.orbitally_stable,
                                                                   "cycle")
    if cycle.sliding_at_switch:
        return "sliding at the switch (32)"
    if not cycle.simple:
        return "not simple (extra switch)"
    return "wrong switch direction"


@dataclass(frozen=True)
class Row:
    """One line of the table of checked cycles and orbits.

    Attributes
    ----------
    key : str
        Stable name of the row within one prediction (``"cycle 3"``, ``"orbit 1"``).
    kind : str
        ``"cycle"`` (a locus crossing) or ``"orbit"`` (a Filippov periodic orbit).
    label : str
        What it is (:func:`crossing_class`, or ``"asymmetric sliding orbit"``...).
    frequency_hz : float
    amplitude : float
        Of the first display state in its unit (castor: theta in degrees), else ``y``.
    stability : str
        ``"stable"``, ``"unstable"`` or ``"-"`` (no Floquet multipliers: not a cycle).
    tsypkin : str
        Condition (47) at the crossing (``""`` for an orbit).
    sliding : str
        ``"no"``, ``"starts at the switch (32)"`` or the share of the period sliding.
    origin : str
        For an orbit, the crossings it was found from.
    source : object
        The ``LimitCycle`` / ``PeriodicOrbit`` itself.
    """

    key: str
    kind: str
    label: str
    frequency_hz: float
    amplitude: float
    stability: str
    tsypkin: str
    sliding: str
    origin: str = ""
    source: object = field(default=None, repr=False, compare=False)


def _amplitude_key(rs):
    if rs.display:
        unit = next(iter(rs.display.values()))[0]
        return f"amplitude_{unit}"
    return "amplitude_output"


def amplitude_label(rs) -> str:
    """Heading of the amplitude column.

    Parameters
    ----------
    rs : RelaySystem

    Returns
    -------
    str
        The first display state's (castor: ``theta amplitude [deg]``), else ``max |y|``.
    """
    if rs.display:
        name, (unit, _) = next(iter(rs.display.items()))
        return f"{name} amplitude [{unit}]"
    return f"max |{rs.output_name}|"


def cycle_rows(prediction) -> list:
    """The table rows of a prediction.

    Parameters
    ----------
    prediction : Prediction

    Returns
    -------
    list of Row
        Each crossing's cycle in frequency order, then each distinct sliding orbit
        (:func:`same_orbit`) in the order the crossings found them, with the crossings
        it was found from.
    """
    rs = prediction.system
    key = _amplitude_key(rs)
    rows = []
    for i, lc in enumerate(prediction.limit_cycles):
        d = lc.to_dict()
        stab = {True: "stable", False: "unstable"}.get(lc.orbitally_stable, "-")
        sliding = "starts at the switch (32)" if lc.sliding_at_switch else "no"
        rows.append(Row(f"cycle {i}", "cycle", crossing_class(lc), float(lc.frequency_hz),
                        d.get(key, d["amplitude_output"]), stab,
                        "stable" if lc.tsypkin_stable else "unstable", sliding, source=lc))
    orbits = []      # [(orbit, [crossing frequencies])], one entry per distinct orbit
    for lc in prediction.limit_cycles:
        for attr in ("sliding_orbit", "unstable_sliding_orbit"):
            orb = getattr(lc, attr, None)
            if orb is None:
                continue
            seen = next((o for o in orbits if same_orbit(o[0], orb)), None)
            if seen is None:
                orbits.append((orb, [lc.frequency_hz]))
            elif lc.frequency_hz not in seen[1]:
                seen[1].append(lc.frequency_hz)
    for j, (orb, origin) in enumerate(orbits):
        d = orb.to_dict()
        sym = "symmetric" if orb.symmetric else "asymmetric"
        rows.append(Row(f"orbit {j}", "orbit", f"{sym} sliding orbit",
                        float(orb.frequency_hz), d.get(key, d["amplitude_output"]),
                        "stable" if orb.orbitally_stable else "unstable", "",
                        f"{orb.sliding_percent:.1f} % of the period",
                        "from " + ", ".join(f"{f:.4f}" for f in origin) + " Hz", source=orb))
    return rows


#: relative agreement of the period and amplitude of one orbit found from two crossings:
#: each search ends with Newton at a fixed-point residual ~1e-12 (the orbits of case 5
#: found from 4.342 and 8.7475 Hz agree to ~1e-15), while distinct orbits of a loop differ
#: at the percent level
SAME_ORBIT_RTOL = 1e-8


def same_orbit(a, b) -> bool:
    """Whether two periodic orbits are one orbit found twice.

    Parameters
    ----------
    a, b : PeriodicOrbit

    Returns
    -------
    bool
        The same symmetry, and period, output amplitude and output mean equal to
        :data:`SAME_ORBIT_RTOL` (the mean relative to the amplitude).
    """
    if a is b:
        return True
    tol = SAME_ORBIT_RTOL
    scale = max(a.amplitude_output, b.amplitude_output)
    return (a.symmetric == b.symmetric
            and abs(a.period_s - b.period_s) <= tol * max(a.period_s, b.period_s)
            and abs(a.amplitude_output - b.amplitude_output) <= tol * scale
            and abs(a.output_mean - b.output_mean) <= tol * scale)


def display_series(rs, x, y):
    """What the page plots of a motion.

    Parameters
    ----------
    rs : RelaySystem
    x : ndarray, shape (m, n)
        States.
    y : ndarray, shape (m,)
        Relay input ``y = C x``.

    Returns
    -------
    label : str
    values : ndarray
        The first display state in its unit (castor: ``theta [deg]``), else ``y``.
    """
    if rs.display:
        name, (unit, factor) = next(iter(rs.display.items()))
        return f"{name} [{unit}]", factor * x[:, list(rs.state_names).index(name)]
    return rs.output_name, y


def row_waveform(row, periods=2):
    """The exact waveform of a table row, repeated over a number of periods.

    Parameters
    ----------
    row : Row
    periods : float
        How many periods (rounded up) from the start of the row's waveform.

    Returns
    -------
    t : ndarray
        Time [s] from the start: the upward switch of a cycle
        (:meth:`~castor_tsypkin.relay.cycles.LimitCycle.waveforms`), the section of an
        orbit (:meth:`~castor_tsypkin.relay.orbits.PeriodicOrbit.samples`).
    values : ndarray
    label : str
        As :func:`display_series`.
    """
    src = row.source
    rs = src.system
    if row.kind == "orbit":
        t, x = src.samples(801)
        y = x @ np.asarray(rs.C)
    else:
        wf = src.waveforms(401)
        t, x, y = wf.t, wf.x, wf.y
    label, v = display_series(rs, x, y)
    T = float(src.period_s)
    n = max(1, int(np.ceil(periods)))
    tt = np.concatenate([t + k * T for k in range(n)])
    vv = np.tile(v, n)
    return tt, vv, label


def row_start(row):
    """The state a row's waveform starts from.

    Parameters
    ----------
    row : Row

    Returns
    -------
    ndarray
        The state at ``t = 0`` of :func:`row_waveform`.
    """
    src = row.source
    return np.array(src.segments[0].x0 if row.kind == "orbit" else src.x0, float)


@dataclass(frozen=True)
class FastView:
    """What a parameter change shows at once.

    Attributes
    ----------
    generation : int
        The parameter set it belongs to.
    loop : Loop
    prediction : Prediction
        Without the sliding orbits and the census.
    rows : list of Row
    frequency_hz, F, level
        The exact locus (:func:`locus_curve`).
    """

    generation: int
    loop: object
    prediction: object
    rows: list
    frequency_hz: np.ndarray
    F: np.ndarray
    level: float

    @property
    def spurious(self) -> list:
        """``(LimitCycle, reason)`` of the crossings that are rounding artefacts."""
        return list(getattr(self.prediction, "spurious", []))


@dataclass(frozen=True)
class FullView:
    """The full prediction of one parameter set.

    Attributes
    ----------
    generation : int
    prediction : Prediction
        With the sliding orbits and the census.
    rows : list of Row
        The cycles and the distinct orbits.
    attractors : list of str or None
        One summary line per attractor; ``None`` where the loop has no census (a loop
        with delay).
    """

    generation: int
    prediction: object
    rows: list
    attractors: list | None


@dataclass(frozen=True)
class TruncatedView:
    """The locus truncated to ``harmonics`` odd harmonics, for one parameter set.

    Attributes
    ----------
    generation : int
    harmonics : int
    frequency_hz : ndarray
    F : ndarray of complex
        The truncated locus, NaN at its poles.
    crossings : list of (float, float)
        ``(frequency_hz, re_F)`` of each of its crossings
        (:func:`~castor_tsypkin.relay.crossings.locus_crossings`).
    """

    generation: int
    harmonics: int
    frequency_hz: np.ndarray
    F: np.ndarray
    crossings: list


@dataclass(frozen=True)
class SimulationView:
    """An event-exact simulation from the start of a row's waveform.

    Attributes
    ----------
    generation : int
    row_key : str
        The row it started from.
    t : ndarray
        Time [s].
    values : ndarray
        As :func:`display_series`.
    label : str
    summary : list of str
        The status, the end of the run and the notes of the
        :class:`~castor_tsypkin.relay.simulation.SimulationResult`.
    """

    generation: int
    row_key: str
    t: np.ndarray
    values: np.ndarray
    label: str
    summary: list


def fast_prediction(loop):
    """``predict`` without the sliding orbits and the census (about a millisecond for
    a castor).

    Parameters
    ----------
    loop : Loop

    Returns
    -------
    Prediction
    """
    from ..analysis.prediction import predict

    return predict(loop.system, band_hz=loop.band_hz, sliding_orbits=False, census=False)


def full_view(loop, generation) -> FullView:
    """The full ``predict`` of ``loop``: the sliding orbits and the census.

    Parameters
    ----------
    loop : Loop
    generation : int
        The parameter set ``loop`` belongs to.

    Returns
    -------
    FullView
    """
    from ..analysis.prediction import predict

    pred = predict(loop.system, band_hz=loop.band_hz)
    atts = getattr(pred, "attractors", None)
    return FullView(generation, pred, cycle_rows(pred),
                    None if atts is None else [a.summary() for a in atts])


def truncated_view(loop, harmonics, generation) -> TruncatedView:
    """The truncated locus of ``loop`` and its crossings.

    Parameters
    ----------
    loop : Loop
    harmonics : int
        Odd harmonics kept.
    generation : int

    Returns
    -------
    TruncatedView
    """
    from ..relay.crossings import locus_crossings

    f, F, _ = locus_curve(loop, harmonics)
    cr = locus_crossings(loop.system, loop.band_hz, harmonics=harmonics)
    return TruncatedView(generation, harmonics, f, F,
                         [(float(c.frequency_hz), float(c.re_F)) for c in cr])


def simulate_row(loop, row, duration, generation) -> SimulationView:
    """Simulate ``loop`` from the start of a row's waveform.

    Parameters
    ----------
    loop : Loop
    row : Row
        Its start state (:func:`row_start`) is the initial state.
    duration : float
        Simulated time [s].
    generation : int

    Returns
    -------
    SimulationView

    Raises
    ------
    ValueError
        From :func:`~castor_tsypkin.relay.simulation.simulate` (a bad duration, a relay
        shape it does not take).
    """
    from ..relay.simulation import simulate

    res = simulate(loop.system, initial=row_start(row), duration=duration)
    label, v = display_series(loop.system, res.x, res.y)
    lines = [f"status {res.status}" + (f" at {res.status_time:.4g} s" if res.status != "ok"
                                       else f", {duration:g} s, {res.switches} mode changes")]
    st = res.steady
    if st is not None:
        amp = f"|{loop.system.output_name}| amplitude {st.amplitude_output:.4g}"
        if loop.system.display:
            name, (unit, _) = next(iter(loop.system.display.items()))
            amp = f"{name} amplitude {st.measures[f'amplitude_{unit}']:.4g} {unit}"
        lines.append(f"end of the run: {st.frequency_hz:.4f} Hz, {amp}"
                     + ("" if st.periodic else " (not settled)"))
    lines += list(res.notes)
    return SimulationView(generation, row.key, np.asarray(res.t), np.asarray(v), label, lines)


# ------------------------------------------------------------------ one page's state
class Session:
    """The parameters of one explorer page and the views computed for them.

    Parameters
    ----------
    source : CastorParameters, RelaySystem or python-control LTI
    band_hz : (float, float), optional
        Default 1-40 Hz for a castor, else the loop's default band.

    Attributes
    ----------
    table : tuple of Parameter
        The fields (:func:`~castor_tsypkin.explorer.parameters.parameter_table`).
    texts : dict
        What each field shows (the typed text, also a bad one).
    values : dict
        The last valid value of each field.
    errors : dict
        name -> message, for the fields whose text is not valid now.
    generation : int
        Counts the valid parameter sets; the views carry it.
    view : FastView
        The view of the current parameters.
    """

    def __init__(self, source, band_hz=None):
        self.base = as_loop(source, band_hz)
        self.table = parameter_table(self.base)
        self._by_name = {p.name: p for p in self.table}
        self.values = {p.name: p.value for p in self.table}
        self.texts = {p.name: format_value(p.value) for p in self.table}
        self.errors = {}
        self.generation = 0
        self.loop = build_loop(self.base, self.table, self.values)
        self.view = self._fast(self.loop, 0)

    def parameter(self, name) -> Parameter:
        """The row of field ``name``."""
        try:
            return self._by_name[name]
        except KeyError:
            raise ValueError(f"unknown parameter {name!r}; the fields are "
                             f"{', '.join(self._by_name)}") from None

    @staticmethod
    def _fast(loop, generation) -> FastView:
        pred = fast_prediction(loop)
        f, F, level = locus_curve(loop)
        return FastView(generation, loop, pred, cycle_rows(pred), f, F, level)

    def set_text(self, name, text) -> FastView:
        """Field ``name`` now reads ``text``: check it, build the loop, compute the fast
        view and make it current.

        Raises
        ------
        ValueError
            For a bad value (not a number, out of range, or a loop the analysis
            refuses): the message names the parameter, the value and the unit.  The
            valid parameters and their view stay as they were; :attr:`errors` holds the
            message until the field gets a valid value.
        """
        p = self.parameter(name)
        self.texts[name] = text
        try:
            values = dict(self.values, **{name: parse_value(p, text)})
            loop = build_loop(self.base, self.table, values)
            view = self._fast(loop, self.generation + 1)
        except ValueError as exc:
            self.errors[name] = " ".join(str(exc).split())
            raise
        self.errors.pop(name, None)
        self.values, self.loop, self.view = values, loop, view
        self.generation = view.generation
        return view

    def current(self, generation) -> bool:
        """Whether a view of ``generation`` belongs to the current parameters."""
        return generation == self.generation


# ------------------------------------------------------------------ the slow parts
class Worker:
    """One daemon thread that runs the newest job of each kind.

    Parameters
    ----------
    name : str
        Name of the thread.

    ``submit(kind, job, done)`` runs ``job()`` and then ``done(result, error)`` in the
    thread; a job submitted while an older one of the same kind still waits replaces
    it (a running job finishes, and its ``done`` is told; the page drops a stale
    result by its generation).  Kinds run in the order first submitted.
    """

    def __init__(self, name="castor-tsypkin explorer"):
        self._name = name
        self._pending = {}
        self._cv = threading.Condition()
        self._thread = None
        self._closed = False
        self._busy = False

    def submit(self, kind, job, done):
        with self._cv:
            if self._closed:
                return
            self._pending[kind] = (job, done)
            if self._thread is None:
                self._thread = threading.Thread(target=self._run, name=self._name, daemon=True)
                self._thread.start()
            self._cv.notify()

    def idle(self) -> bool:
        """No job waiting or running."""
        with self._cv:
            return not self._pending and not self._busy

    def close(self):
        """Drop the waiting jobs and end the thread after the running one."""
        with self._cv:
            self._closed = True
            self._pending.clear()
            self._cv.notify()

    def _run(self):
        while True:
            with self._cv:
                while not self._pending and not self._closed:
                    self._cv.wait()
                if self._closed:
                    return
                kind = next(iter(self._pending))
                job, done = self._pending.pop(kind)
                self._busy = True
            try:
                try:
                    result, error = job(), None
                except Exception as exc:  # noqa: BLE001 - reported on the page
                    result, error = None, exc
                done(result, error)
            finally:
                with self._cv:
                    self._busy = False
