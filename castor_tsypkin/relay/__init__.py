"""Generic relay-loop analysis: Tsypkin locus, limit cycles, Filippov simulation.

Nothing in this sub-package knows about castors; it works on a :class:`RelaySystem`.
"""
from .autotune import AutotuneResult, FOPDTModel, identify_fopdt, relay_autotune
from .crossings import LocusCrossing, locus_crossings
from .cycles import LimitCycle, Waveforms, build_limit_cycle, build_limit_cycles
from .delay import (
    DelayedLimitCycle,
    DelayedPrediction,
    DelayedSimulationResult,
    delayed_crossings,
    delayed_locus,
    predict_delayed,
    simulate_delayed,
)
from .filippov import FilippovFlow, Section, Segment
from .locus import LocusResponse, exact_locus, truncated_locus, tsypkin_locus
from .orbits import PeriodicOrbit, attach_sliding_orbits, find_periodic_orbit
from .simulation import DEFAULT_DURATION_S, SimulationResult, simulate
from .steady import SteadyState, analyse_steady
from .system import RelaySystem, as_relay_system, parse_coefficients, tf_relay_system

__all__ = [
    "RelaySystem", "as_relay_system", "parse_coefficients", "tf_relay_system",
    "tsypkin_locus", "LocusResponse", "exact_locus", "truncated_locus",
    "locus_crossings", "LocusCrossing", "LimitCycle", "Waveforms", "build_limit_cycle",
    "build_limit_cycles",
    "PeriodicOrbit", "find_periodic_orbit", "attach_sliding_orbits",
    "FilippovFlow", "Section", "Segment", "simulate", "SimulationResult", "DEFAULT_DURATION_S",
    "SteadyState", "analyse_steady",
    "delayed_locus", "delayed_crossings", "DelayedLimitCycle", "DelayedPrediction",
    "predict_delayed", "simulate_delayed", "DelayedSimulationResult",
    "relay_autotune", "AutotuneResult", "identify_fopdt", "FOPDTModel",
]
