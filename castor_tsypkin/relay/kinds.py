"""The one place that says what kind of relay loop a :class:`RelaySystem` is, and how
each kind is analysed.

A loop's kind is data: the relay's shape (two or three positions, symmetric or not,
with or without a constant input) and whether it has a dead time.  The analyses read
:func:`loop_kind` instead of testing the system's fields themselves, and
:func:`analysis_for` picks, from the registry :data:`ANALYSES` (like scipy's
``solve_ivp`` ``METHODS``), the functions that compute the locus, the candidates, the
cycles, the default band, the describing-function baseline, the attractors and the
simulation of that kind.  A new kind of loop is one more entry here, not one more
``if`` at every call site.

The entries name their functions as ``"module:function"`` (modules of
:mod:`castor_tsypkin.relay`), imported on first use: the registry sits below every
module it names.
"""
from __future__ import annotations

import functools
import importlib
from dataclasses import dataclass, fields

__all__ = ["LoopKind", "loop_kind", "SHAPES", "LoopAnalysis",
           "ANALYSES", "analysis_for"]

#: the relay shapes: two or three positions, with the output symmetric about zero
#: (symmetric levels and no input) or not
SHAPES = ("two_position", "two_position_asymmetric", "three_position",
          "three_position_asymmetric")


@dataclass(frozen=True)
class LoopKind:
    """What kind of relay loop a system is.

    Attributes
    ----------
    shape : str
        One of :data:`SHAPES`.  ``"two_position"`` is the classical loop
        ``w = -d sgn(y)`` with hysteresis; the ``_asymmetric`` shapes have unequal levels
        or a constant input ``R``, so that the oscillation is not half-wave symmetric.
    delayed : bool
        The loop has a dead time ``tau > 0``.
    """

    shape: str
    delayed: bool

    @property
    def symmetric(self) -> bool:
        """The oscillations of this loop can be half-wave symmetric."""
        return not self.shape.endswith("_asymmetric")

    @property
    def name(self) -> str:
        """``shape`` with ``+delay`` for a delayed loop."""
        return self.shape + ("+delay" if self.delayed else "")


def loop_kind(rs) -> LoopKind:
    """The :class:`LoopKind` of ``rs`` (a :class:`~castor_tsypkin.relay.system.RelaySystem`).

    Parameters
    ----------
    rs : RelaySystem

    Returns
    -------
    LoopKind
    """
    relay = rs.relay
    symmetric = relay.is_symmetric and rs.input == 0.0
    shape = "three_position" if relay.three_position else "two_position"
    if not symmetric:
        shape += "_asymmetric"
    return LoopKind(shape=shape, delayed=rs.delay > 0)


@functools.lru_cache(maxsize=None)
def _resolve(spec):
    """``"module:function"`` (a module of :mod:`castor_tsypkin.relay`) -> the function."""
    module, name = spec.split(":")
    return getattr(importlib.import_module(f"castor_tsypkin.relay.{module}"), name)


@dataclass(frozen=True)
class LoopAnalysis:
    """How one kind of loop is analysed: the functions each step uses.

    Every field but the flags names a function ``"module:function"``; reading the
    attribute of the same name without the trailing ``_spec`` (``analysis.locus``)
    imports and returns it.  The signatures are the same for every kind:

    Attributes
    ----------
    locus_spec : str
        ``(rs, omega, harmonics) -> (F, singular)``: the Tsypkin locus of the plant
        (``omega`` checked, rad/s; ``harmonics`` parsed).
    bound_spec : str
        ``(rs, omega) -> lambda``: the bound of (46) on ``Re F``.
    crossings_spec : str or None
        ``(rs, band_hz, harmonics) -> list of LocusCrossing``: the crossings of the
        locus with the line of (45).  ``None`` where the locus crossings are not the
        cycles of the loop (a three-position or an asymmetric relay).
    candidates_spec : str
        ``(rs, band_hz, harmonics) -> list``: the candidate cycles in a band.
    cycles_spec : str
        ``(rs, candidates) -> list of cycles`` (each a
        :class:`~castor_tsypkin.relay.cycles.RelayCycle`).
    default_band_spec : str
        ``(rs) -> (lo, hi)``: the band [Hz] searched when none is given.
    describing_function_spec : str
        ``(rs, band_hz) -> list of DescribingFunctionCycle``: the classical baseline.
    attractors_spec : str
        ``(rs, cycles, sliding_orbits, census) -> list of Attractor``: where the motion
        goes (orbits and census where the flow handles the loop).
    notes_spec : str
        ``(rs, band_hz, cycles) -> list of str``: what the prediction of this kind says
        about itself.
    simulate_spec : str
        ``(rs, initial, duration, **options) -> result``: the exact simulator.
    exact_only : bool
        The cycles are built exactly only (no truncated locus).
    precision_check : bool
        Run :func:`~castor_tsypkin.relay.conditioning.check_precision` on the candidates.
    spurious_check : bool
        Split off the rounding artefacts
        (:func:`~castor_tsypkin.relay.census.spurious_crossings`).
    cost_spec : str
        ``(rs, band_hz, harmonics) -> Cost``: the estimated cost of the prediction
        (:mod:`castor_tsypkin.relay.domains`), checked once the crossing search's own
        cost has been.
    continuation_spec : str
        ``(family, span, **options) -> BifurcationDiagram``: the continuation of the
        cycle families (the classical loop's Tsypkin cycles and Filippov orbits, or the
        pulse-train cycles of every other kind).
    """

    locus_spec: str
    bound_spec: str
    crossings_spec: str | None
    candidates_spec: str
    cycles_spec: str
    default_band_spec: str
    describing_function_spec: str
    attractors_spec: str
    notes_spec: str
    simulate_spec: str
    cost_spec: str = "domains:prediction_cost"
    continuation_spec: str = "pulse_continuation:continue_pulse_family"
    exact_only: bool = False
    precision_check: bool = False
    spurious_check: bool = False

    def __getattr__(self, name):
        # only called for names that are not fields: locus -> locus_spec, resolved
        spec_name = name + "_spec"
        if spec_name not in _SPEC_NAMES:
            raise AttributeError(f"LoopAnalysis has no attribute {name!r}")
        spec = getattr(self, spec_name)
        if spec is None:
            return None
        return _resolve(spec)


#: the fields of a LoopAnalysis that name a function
_SPEC_NAMES = frozenset(f.name for f in fields(LoopAnalysis) if f.name.endswith("_spec"))

_SYMMETRIC = LoopAnalysis(
    locus_spec="locus:symmetric_locus_values",
    bound_spec="locus:symmetric_bound",
    crossings_spec="crossings:symmetric_crossings",
    candidates_spec="crossings:symmetric_crossings",
    cycles_spec="cycles:symmetric_cycles",
    default_band_spec="crossings:plant_band_hz",
    describing_function_spec="describing:state_space_df_cycles",
    attractors_spec="outcomes:classic_attractors",
    notes_spec="outcomes:classic_notes",
    simulate_spec="simulation:simulate_filippov",
    cost_spec="domains:searched_prediction_cost",
    continuation_spec="continuation:continue_family",
    precision_check=True, spurious_check=True)

_DELAYED = LoopAnalysis(
    locus_spec="delay:delayed_locus_values",
    bound_spec="delay:delayed_bound",
    crossings_spec="delay:delayed_crossings",
    candidates_spec="delay:delayed_crossings",
    cycles_spec="delay:build_delayed_cycles",
    default_band_spec="delay:delayed_default_band",
    describing_function_spec="describing:crossing_df_cycles",
    attractors_spec="outcomes:delayed_attractors",
    notes_spec="outcomes:delayed_notes",
    simulate_spec="delay:simulate_delayed",
    cost_spec="domains:delayed_prediction_cost",
    continuation_spec="delayed_continuation:continue_delayed",
    exact_only=True)


def _pulse(delayed):
    """The pulse-train analysis of the shapes beyond the classical relay: exact cycles
    of every switching pattern the relay allows (:mod:`castor_tsypkin.relay.pulses`)."""
    base = _DELAYED if delayed else _SYMMETRIC
    return LoopAnalysis(
        locus_spec=base.locus_spec, bound_spec=base.bound_spec, crossings_spec=None,
        candidates_spec="pulses:pulse_candidates", cycles_spec="pulses:build_pulse_cycles",
        default_band_spec=base.default_band_spec,
        describing_function_spec="describing:harmonic_balance_cycles",
        # the Filippov flow takes every shape without delay: its orbits (where a cycle
        # slides or is invalid) and its census; with a delay the cycles themselves
        attractors_spec=("outcomes:delayed_attractors" if delayed
                         else "outcomes:classic_attractors"),
        notes_spec="outcomes:pulse_notes",
        simulate_spec="delay:simulate_delayed" if delayed else "simulation:simulate_filippov",
        cost_spec=base.cost_spec if delayed else "domains:prediction_cost",
        exact_only=True)


#: how each kind of loop, ``(shape, delayed)``, is analysed
ANALYSES = {
    ("two_position", False): _SYMMETRIC,
    ("two_position", True): _DELAYED,
    **{(shape, delayed): _pulse(delayed) for shape in SHAPES[1:] for delayed in (False, True)},
}


def analysis_for(rs) -> LoopAnalysis:
    """The :class:`LoopAnalysis` of ``rs``'s kind (:func:`loop_kind`).

    Parameters
    ----------
    rs : RelaySystem

    Returns
    -------
    LoopAnalysis

    Examples
    --------
    >>> from castor_tsypkin.relay.system import tf_relay_system
    >>> analysis_for(tf_relay_system([1], [1, 1], delay=0.5)).cycles_spec
    'delay:build_delayed_cycles'
    """
    kind = loop_kind(rs)
    return ANALYSES[(kind.shape, kind.delayed)]
