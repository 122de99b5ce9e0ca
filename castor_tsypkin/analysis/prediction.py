"""``predict``: every limit cycle of a relay loop in a band, with the answers a user needs.

For each candidate (a crossing of the Tsypkin locus for the classical relay, a solution
of the switching conditions of the relay's pattern for the other shapes) this answers
three questions: what the oscillation looks like and how large it is (exact waveforms
and amplitudes), whether it is real (one switch per piece, switch directions, sliding),
and whether the motion settles on it (exact Floquet multipliers, and the Filippov
periodic orbit where sliding makes the symmetric cycle invalid).  How each kind of loop
(relay shape, delay) is analysed is chosen in one place,
:func:`castor_tsypkin.relay.kinds.analysis_for`; every kind gives one
:class:`Prediction`.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._protocol import html_table, json_ready
from ..relay.census import spurious_crossings
from ..relay.crossings import check_band
from ..relay.kinds import analysis_for, loop_kind
from ..relay.locus import parse_harmonics
from ..relay.system import RelaySystem, as_relay_system

__all__ = ["predict", "Prediction", "resolve_params_or_sys"]


def resolve_params_or_sys(params_or_sys, relay_height=None, hysteresis=None, *, relay=None,
                          input=None):
    """``(params or None, RelaySystem)`` for CastorParameters, RelaySystem or an LTI, with
    the relay and input overrides of :func:`~castor_tsypkin.relay.system.as_relay_system`.

    Parameters
    ----------
    params_or_sys : CastorParameters, RelaySystem or python-control LTI
        The loop.
    relay_height, hysteresis : float, optional
        Relay settings that replace the system's own (``None``: keep them).
    relay : Relay, optional
        A relay characteristic that replaces the system's own.
    input : float, optional
        A constant input ``R`` at the relay, which sees ``e = R - y``.

    Returns
    -------
    params : CastorParameters or None
        The castor parameters, ``None`` for a generic loop.
    system : RelaySystem
        The relay loop to analyse.

    Raises
    ------
    ValueError
        For a relay shape that ``predict`` does not handle yet.
    """
    params = params_or_sys if hasattr(params_or_sys, "relay_system") else None
    rs = as_relay_system(params_or_sys, relay_height, hysteresis, relay=relay, input=input)
    return params, rs


@dataclass(eq=False)
class Prediction:
    """Limit cycles predicted for one relay loop.

    Attributes
    ----------
    system : RelaySystem
        The loop analysed.
    params : CastorParameters or None
        The castor, when the loop is one (enables ``amplitude_deg`` etc.).
    harmonics : "exact" or int
        Locus used.
    band_hz : tuple of float
        Frequency band searched, in Hz.
    limit_cycles : list of RelayCycle
        One per candidate, sorted by frequency (spurious crossings excluded):
        :class:`~castor_tsypkin.relay.cycles.LimitCycle`,
        :class:`~castor_tsypkin.relay.delay.DelayedLimitCycle` or
        :class:`~castor_tsypkin.relay.pulses.PulseCycle`, all with the same
        ``to_dict()`` keys.
    attractors : list of Attractor
        Every distinct attractor the motion from the crossings reaches
        (:func:`~castor_tsypkin.relay.census.attractor_census`).
    spurious : list of (LimitCycle, str)
        Crossings that are rounding artefacts, with the reason
        (:func:`~castor_tsypkin.relay.census.spurious_crossings`).
    describing_function : list of DescribingFunctionCycle
        The classical baseline: the harmonic balances with the relay's describing
        function (:mod:`castor_tsypkin.relay.describing`).
    notes : list of str
        What the prediction could not resolve (a high-order loop: the part of the band
        where the locus is below rounding, :func:`~castor_tsypkin.relay.conditioning.unresolved_from_hz`;
        a delayed loop: no sliding).
    """

    system: RelaySystem
    params: object | None
    harmonics: object
    band_hz: tuple
    limit_cycles: list = field(default_factory=list)
    attractors: list = field(default_factory=list)
    spurious: list = field(default_factory=list)
    notes: list = field(default_factory=list)
    _describing_function: list | None = field(default=None, repr=False)

    @property
    def describing_function(self) -> list:
        """The classical baseline (see the class docstring), computed on first use: the
        harmonic balances take about a third of a prediction of case 5 without orbits
        (0.17 of 0.5 ms), which ``predict`` need not spend for a caller that does not
        read them."""
        if self._describing_function is None:
            self._describing_function = analysis_for(self.system).describing_function(
                self.system, self.band_hz)
        return self._describing_function

    @property
    def shape(self) -> str:
        """The relay shape of the loop (:data:`~castor_tsypkin.relay.kinds.SHAPES`)."""
        return loop_kind(self.system).shape

    @property
    def case(self):
        """Paper case number, or ``None``."""
        return self.params.case_number if self.params is not None else None

    @property
    def is_castor(self):
        """True when the loop is a castor (theta and delta amplitudes are available)."""
        return self.params is not None

    def to_dict(self) -> dict:
        """JSON-ready dictionary (``castor-tsypkin predict --json``).

        Each of ``limit_cycles`` is :meth:`LimitCycle.to_dict` (theta in degrees when the
        loop is a castor).
        """
        return json_ready({
            "case": self.case,
            "system": self.system.name,
            "shape": self.shape,
            "harmonics": self.harmonics,
            "band_hz": list(self.band_hz),
            "relay_height": self.system.relay_height,
            "hysteresis": self.system.hysteresis,
            "relay": self.system.relay.to_dict(),
            "input": self.system.input,
            "delay_s": self.system.delay,
            "limit_cycles": [lc.to_dict() for lc in self.limit_cycles],
            "attractors": [self._attractor_dict(a) for a in self.attractors],
            "spurious_crossings": [{"frequency_hz": lc.frequency_hz, "re_F": lc.re_F,
                                    "amplitude_output": lc.amplitude_output,
                                    "reason": why} for lc, why in self.spurious],
            "describing_function": [c.to_dict() for c in self.describing_function],
            "notes": list(self.notes),
        })

    def _repr_html_(self):
        d = self.to_dict()
        h = "exact locus" if self.harmonics == "exact" else f"N = {self.harmonics}"
        amp = "theta amplitude [deg]" if self.is_castor else "max |y|"
        body = [[c["frequency_hz"], c["amplitude_deg"] if self.is_castor else c["amplitude_output"],
                 c["tsypkin_stable"], c["simple"], c["sliding_at_switch"], c["switch_margin"],
                 None if c["multipliers"] is None else max(c["multipliers"], default=None),
                 c["orbitally_stable"],
                 None if c["sliding_orbit"] is None else c["sliding_orbit"]["frequency_hz"]]
                for c in d["limit_cycles"]]
        return html_table(
            f"Prediction for {self.system.name or 'relay loop'}",
            [("locus", h), ("band [Hz]", d["band_hz"]), ("relay height", d["relay_height"]),
             ("hysteresis", d["hysteresis"]), ("limit cycles", len(body)),
             ("attractors", "; ".join(f"{a['kind']} {a['frequency_hz']:.6g} Hz"
                                      if a.get("frequency_hz") is not None else a["kind"]
                                      for a in d["attractors"]) or "none")],
            header=["f [Hz]", amp, "(47) stable", "simple", "sliding (32)", "margin",
                    "max multiplier", "orbitally stable", "sliding orbit f [Hz]"],
            body=body,
            notes=[f"{c['frequency_hz']:.6g} Hz: {n}" for c in d["limit_cycles"]
                   for n in c["notes"]])

    def _attractor_dict(self, a) -> dict:
        d = a.to_dict()
        if self.is_castor:   # the JSON contract: the castor keys, null for rest/divergence
            for key in ("amplitude_deg", "mean_deg", "delta_amplitude_m"):
                d.setdefault(key, None)
        return d

    def plot(self, ax=None, **kwargs):
        """Tsypkin locus with every crossing marked (Fig. 9 analogue); returns a PlotResult."""
        from ..plotting.prediction_plot import prediction_plot

        return prediction_plot(self, ax=ax, **kwargs)

    def __str__(self):
        h = "exact locus" if self.harmonics == "exact" else f"N = {self.harmonics} odd harmonics"
        rs = self.system
        what = "" if rs.is_classic else f", {rs.relay}" + (
            f", input R = {rs.input:g}" if rs.input else "")
        if rs.delay > 0:
            what += f", delay {rs.delay:g} s"
        head = (f"Prediction for {rs.name or 'relay loop'} ({h}, "
                f"{self.band_hz[0]:g}-{self.band_hz[1]:g} Hz{what}): "
                f"{len(self.limit_cycles)} limit cycle(s)")
        tail = [f"  attractor: {a.summary()}" for a in self.attractors]
        tail += [f"  {lc.frequency_hz:9.4f} Hz: spurious crossing, not a limit cycle: {why}"
                 for lc, why in self.spurious]
        if self.describing_function or rs.is_classic is False or rs.delay > 0:
            tail.append("  describing function: " + (", ".join(
                f"{c.frequency_hz:.5g} Hz (a = {c.amplitude:.4g}, "
                f"{'stable' if c.stable else 'unstable'})"
                for c in self.describing_function) or "none"))
        tail += [f"  note: {n}" for n in self.notes]
        if not self.limit_cycles:
            if analysis_for(rs).crossings is None:
                why = "no cycle of the relay's switching patterns in the band"
            else:
                why = ("every crossing of (45) in the band is spurious" if self.spurious
                       else "no crossing of (45) in the band")
            return "\n".join([head + f"\n  ({why})"] + tail)
        amp = "theta deg" if self.is_castor else ("|y|max" if rs.is_classic else "y ampl.")
        lines = [head,
                 f"  {'f [Hz]':>9} {amp:>10} {'(47)':>8} {'simple':>6} {'slide':>5} "
                 f"{'margin':>9} {'max mult':>9} {'orbit':>8}  sliding orbit"]
        for lc in self.limit_cycles:
            a = (np.degrees(lc.state_amplitude("theta")) if self.is_castor
                 else lc.amplitude_output)
            mm = ("-" if lc.multipliers is None
                  else f"{np.max(lc.multipliers):.3g}" if len(lc.multipliers) else "none")
            ost = {None: "-", True: "stable", False: "unstable"}[lc.orbitally_stable]
            ts = {None: "-", True: "stable", False: "unstable"}[lc.tsypkin_stable]
            so = lc.sliding_orbit
            sot = "-" if so is None else so.summary()
            lines.append(
                f"  {lc.frequency_hz:9.4f} {a:10.4g} {ts:>8} "
                f"{str(lc.simple):>6} {str(lc.sliding_at_switch):>5} {lc.switch_margin:+9.3g} "
                f"{mm:>9} {ost:>8}  {sot}")
        for lc in self.limit_cycles:
            extra = lc.describe_times() if hasattr(lc, "describe_times") else None
            if extra:
                lines.append(f"  {lc.frequency_hz:9.4f} Hz: {extra}")
            uso = lc.unstable_sliding_orbit
            if uso is not None:
                lines.append(f"  {lc.frequency_hz:9.4f} Hz: unstable symmetric sliding orbit "
                             f"{uso.summary()}")
            for note in lc.notes:
                lines.append(f"  {lc.frequency_hz:9.4f} Hz: note: {note}")
        return "\n".join(lines + tail)


def predict(params_or_sys, harmonics="exact", band_hz=(1.0, 40.0), relay_height=None,
            hysteresis=None, sliding_orbits=True, census=True, *, relay=None,
            input=None) -> Prediction:
    """Predict every limit cycle of a relay loop in a frequency band.

    Parameters
    ----------
    params_or_sys : CastorParameters, RelaySystem or strictly proper SISO python-control LTI
    harmonics : "exact" or int, default "exact"
        Locus used for the crossings (``N`` odd harmonics reproduces the paper's method).
    band_hz : (float, float) or None, default (1, 40)
        Band in Hz; ``None`` means 1-40 Hz for a castor and
        :func:`~castor_tsypkin.relay.crossings.default_band_hz` for a generic loop.
    relay_height : float, optional
        Relay height ``d > 0``; default the system's own (1 for the castor).
    hysteresis : float, optional
        Hysteresis half-width ``eps >= 0``; default the system's own (0 for the castor).
    relay : Relay, optional
        The whole relay characteristic (not with ``relay_height``/``hysteresis``).
    input : float, optional
        Constant input ``R`` at the relay [units of y]; default the system's own (0).
    sliding_orbits : bool, default True
        Also compute the Filippov periodic orbit (bang-bang + sliding) where the simple
        cycle is invalid or sliding starts.  The crossings are searched from the highest
        frequency down, and the orbits found are shared between them (a search that
        reaches an orbit already found stops there; the result is the same orbit).
        With it (and ``census``), the motion from every crossing is followed to its
        attractor (``attractors``); without it, only the stable simple cycles are listed
        there.
    census : bool, default True
        Follow the motion from every unstable cycle and orbit to where it goes
        (:func:`~castor_tsypkin.relay.census.attractor_census`).  ``False`` lists in
        ``attractors`` only the stable cycles and orbits that the search found: the
        computation of a prediction without the census (case 5: ~0.7 ms without sliding
        orbits, ~3 ms with them, ~14 ms with the census, on a 2-core AMD EPYC: the
        performance page of the documentation).

    Returns
    -------
    Prediction
        For every kind of loop (relay shape, delay): its cycles, attractors and the
        describing-function baseline.

    Raises
    ------
    ValueError
        When the loop (of 8 states or more) is too ill-conditioned for the exact locus
        to be computed in double precision
        (:func:`~castor_tsypkin.relay.conditioning.check_precision`).

    Examples
    --------
    >>> from castor_tsypkin import paper_case, predict, tf_relay_system
    >>> pred = predict(paper_case(5))
    >>> wobble = pred.limit_cycles[-1]
    >>> f"{wobble.frequency_hz:.4f} Hz", wobble.simple, wobble.sliding_at_switch
    ('8.7475 Hz', False, True)
    >>> f"{wobble.sliding_orbit.frequency_hz:.4f} Hz", wobble.sliding_orbit.orbitally_stable
    ('7.3078 Hz', True)

    Any relay loop, with the band chosen from its poles:

    >>> pred = predict(tf_relay_system([1], [1, 3, 3, 1], relay_height=2.0, hysteresis=0.1),
    ...                band_hz=None)
    >>> [f"{lc.frequency_hz:.4f}" for lc in pred.limit_cycles]
    ['0.2313']
    """
    params, rs = resolve_params_or_sys(params_or_sys, relay_height, hysteresis, relay=relay,
                                       input=input)
    an = analysis_for(rs)          # how this kind of loop (shape, delay) is analysed
    if an.exact_only and parse_harmonics(harmonics) != "exact":
        kind = "a loop with delay" if rs.delay > 0 else f"a {rs.relay}"
        raise ValueError(f"harmonics must be 'exact' for {kind}, got {harmonics!r} [-]")
    if band_hz is None:
        band_hz = (1.0, 40.0) if params is not None else an.default_band(rs)
    band = check_band(band_hz)
    N = parse_harmonics(harmonics)
    candidates = an.candidates(rs, band, N)
    if an.precision_check:
        from ..relay.conditioning import check_precision

        check_precision(rs, candidates)  # one-line refusal instead of spurious crossings
    cycles = an.cycles(rs, candidates)
    spurious = []
    if an.spurious_check:
        cycles, spurious = spurious_crossings(cycles)
    attractors = an.attractors(rs, cycles, sliding_orbits=sliding_orbits, census=census)
    notes = an.notes(rs, band, cycles)
    return Prediction(system=rs, params=params, harmonics=N, band_hz=band, limit_cycles=cycles,
                      attractors=attractors, spurious=spurious, notes=notes)
