"""``predict``: every limit cycle of a relay loop in a band, with the answers a user needs.

For each crossing of the Tsypkin locus this answers three questions: what the
oscillation looks like and how large it is (exact waveforms and amplitudes), whether
it is real (one switch per half period, switch direction, sliding by (32)), and
whether the motion settles on it (exact Floquet multipliers, and the Filippov
periodic orbit where sliding makes the symmetric cycle invalid).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..relay.crossings import check_band, default_band_hz, limit_cycles
from ..relay.cycles import LimitCycle, build_limit_cycles
from ..relay.locus import parse_harmonics
from ..relay.system import RelaySystem, as_relay_system

__all__ = ["predict", "Prediction", "resolve_params_or_sys"]


def resolve_params_or_sys(params_or_sys, relay_height=None, hysteresis=None):
    """``(params or None, RelaySystem)`` for CastorParameters, RelaySystem or an LTI."""
    params = params_or_sys if hasattr(params_or_sys, "relay_system") else None
    rs = as_relay_system(params_or_sys, relay_height, hysteresis)
    return params, rs


def _case_number(params):
    name = getattr(params, "name", "") or ""
    if name.startswith("case "):
        try:
            return int(name.split()[1])
        except ValueError:
            return None
    return None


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
    limit_cycles : list of LimitCycle
        One per crossing, sorted by frequency.
    """

    system: RelaySystem
    params: object | None
    harmonics: object
    band_hz: tuple
    limit_cycles: list = field(default_factory=list)

    @property
    def case(self):
        """Paper case number, or ``None``."""
        return _case_number(self.params) if self.params is not None else None

    @property
    def is_castor(self):
        """True when the loop is a castor (theta and delta amplitudes are available)."""
        return self.params is not None

    def cycle_dict(self, lc: LimitCycle) -> dict:
        """The JSON record of one limit cycle (see the CLI contract)."""
        d = {
            "frequency_hz": lc.frequency_hz,
            "omega_rad_s": lc.omega,
            "period_s": lc.period_s,
            "re_F": lc.re_F,
            "bound": lc.crossing.bound,
            "amplitude_output": lc.amplitude_output,
            "amplitude_deg": None,
            "delta_amplitude_m": None,
            "tsypkin_stable": lc.tsypkin_stable,
            "simple": lc.simple,
            "switch_direction_ok": lc.switch_direction_ok,
            "sliding_at_switch": lc.sliding_at_switch,
            "switch_margin": lc.switch_margin,
            "multipliers": None if lc.multipliers is None else [float(m) for m in lc.multipliers],
            "orbitally_stable": lc.orbitally_stable,
            "sliding_orbit": None,
            "unstable_sliding_orbit": None,
            "notes": list(lc.notes),
        }
        if self.is_castor:
            d["amplitude_deg"] = float(np.degrees(lc.state_amplitude("theta")))
            d["delta_amplitude_m"] = lc.state_amplitude("delta")
        for key in ("sliding_orbit", "unstable_sliding_orbit"):
            orb = getattr(lc, key)
            if orb is not None:
                d[key] = orb.to_dict(castor=self.is_castor)
        return d

    def to_dict(self) -> dict:
        """JSON-ready dictionary (``castor-tsypkin predict --json``)."""
        return {
            "case": self.case,
            "system": self.system.name,
            "harmonics": self.harmonics,
            "band_hz": list(self.band_hz),
            "relay_height": self.system.relay_height,
            "hysteresis": self.system.hysteresis,
            "limit_cycles": [self.cycle_dict(lc) for lc in self.limit_cycles],
        }

    def plot(self, ax=None, **kwargs):
        """Tsypkin locus with every crossing marked (Fig. 9 analogue)."""
        from ..plotting.prediction_plot import prediction_plot

        return prediction_plot(self, ax=ax, **kwargs)

    def __str__(self):
        h = "exact locus" if self.harmonics == "exact" else f"N = {self.harmonics} odd harmonics"
        head = (f"Prediction for {self.system.name or 'relay loop'} ({h}, "
                f"{self.band_hz[0]:g}-{self.band_hz[1]:g} Hz): "
                f"{len(self.limit_cycles)} limit cycle(s)")
        if not self.limit_cycles:
            return head + "\n  (no crossing of (45) in the band)"
        amp = "theta deg" if self.is_castor else "|y|max"
        lines = [head,
                 f"  {'f [Hz]':>9} {amp:>10} {'(47)':>8} {'simple':>6} {'slide':>5} "
                 f"{'margin':>9} {'max mult':>9} {'orbit':>8}  sliding orbit"]
        for lc in self.limit_cycles:
            a = (np.degrees(lc.state_amplitude("theta")) if self.is_castor
                 else lc.amplitude_output)
            mm = "-" if lc.multipliers is None else f"{np.max(lc.multipliers):.3g}"
            ost = {None: "-", True: "stable", False: "unstable"}[lc.orbitally_stable]
            so = lc.sliding_orbit
            sot = "-" if so is None else so.summary(castor=self.is_castor)
            lines.append(
                f"  {lc.frequency_hz:9.4f} {a:10.4g} {('stable' if lc.tsypkin_stable else 'unstable'):>8} "
                f"{str(lc.simple):>6} {str(lc.sliding_at_switch):>5} {lc.switch_margin:+9.3g} "
                f"{mm:>9} {ost:>8}  {sot}")
        for lc in self.limit_cycles:
            uso = lc.unstable_sliding_orbit
            if uso is not None:
                lines.append(f"  {lc.frequency_hz:9.4f} Hz: unstable symmetric sliding orbit "
                             f"{uso.summary(castor=self.is_castor)}")
            for note in lc.notes:
                lines.append(f"  {lc.frequency_hz:9.4f} Hz: note: {note}")
        return "\n".join(lines)


def predict(params_or_sys, harmonics="exact", band_hz=(1.0, 40.0), relay_height=None,
            hysteresis=None, sliding_orbits=True) -> Prediction:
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
    sliding_orbits : bool, default True
        Also compute the Filippov periodic orbit (bang-bang + sliding) where the simple
        cycle is invalid or sliding starts.  The crossings are searched from the highest
        frequency down, and the orbits found are shared between them (a search that
        reaches an orbit already found stops there; the result is the same orbit).

    Returns
    -------
    Prediction

    Raises
    ------
    ValueError
        When the loop (of 8 states or more) is too ill-conditioned for the exact locus
        to be computed in double precision
        (:func:`~castor_tsypkin.relay.conditioning.check_precision`).
    """
    params, rs = resolve_params_or_sys(params_or_sys, relay_height, hysteresis)
    if band_hz is None:
        band_hz = (1.0, 40.0) if params is not None else default_band_hz(rs)
    band = check_band(band_hz)
    N = parse_harmonics(harmonics)
    crossings = limit_cycles(rs, band, harmonics=N)
    from ..relay.conditioning import check_precision

    check_precision(rs, crossings)  # one-line refusal instead of spurious crossings
    cycles = build_limit_cycles(rs, crossings)
    if sliding_orbits and any(not lc.valid for lc in cycles):
        from ..relay.filippov import FilippovFlow
        from ..relay.orbits import attach_sliding_orbits

        flow = FilippovFlow(rs)  # one kernel for every orbit of this loop
        known = []               # orbits found so far, shared between the crossings
        for lc in sorted(cycles, key=lambda c: -c.frequency_hz):
            attach_sliding_orbits(lc, flow=flow, known=known)
    return Prediction(system=rs, params=params, harmonics=N, band_hz=band, limit_cycles=cycles)
