"""Generic relay-loop analysis: Tsypkin locus, limit cycles, Filippov simulation.

Nothing in this sub-package knows about castors; it works on a :class:`RelaySystem`.
"""
from .autotune import (
    AutotuneResult,
    FOPDTModel,
    LogAutotuneResult,
    identify_fopdt,
    relay_autotune,
    relay_autotune_log,
)
from .crossings import LocusCrossing, locus_crossings
from .cycles import LimitCycle, RelayCycle, Waveforms, build_limit_cycle, build_limit_cycles
from .delay import (
    DelayedLimitCycle,
    DelayedSimulationResult,
    delayed_crossings,
    delayed_locus,
    simulate_delayed,
)
from .filippov import FilippovFlow, Section, Segment
from .kinds import LoopKind, analysis_for, loop_kind
from .locus import LocusResponse, exact_locus, truncated_locus, tsypkin_locus
from .orbits import PeriodicOrbit, attach_sliding_orbits, find_periodic_orbit
from .simulation import DEFAULT_DURATION_S, SimulationResult, simulate
from .steady import SteadyState, analyse_steady
from .system import Relay, RelaySystem, as_relay_system, parse_coefficients, tf_relay_system

__all__ = [
    "RelaySystem", "as_relay_system", "parse_coefficients", "tf_relay_system",
    "tsypkin_locus", "LocusResponse", "exact_locus", "truncated_locus",
    "locus_crossings", "LocusCrossing", "LimitCycle", "Waveforms", "build_limit_cycle",
    "build_limit_cycles",
    "PeriodicOrbit", "find_periodic_orbit", "attach_sliding_orbits",
    "FilippovFlow", "Section", "Segment", "simulate", "SimulationResult", "DEFAULT_DURATION_S",
    "SteadyState", "analyse_steady",
    "delayed_locus", "delayed_crossings", "DelayedLimitCycle",
    "simulate_delayed", "DelayedSimulationResult", "RelayCycle", "Relay", "LoopKind",
    "loop_kind", "analysis_for",
    "relay_autotune", "AutotuneResult", "identify_fopdt", "FOPDTModel",
    "relay_autotune_log", "LogAutotuneResult",
]
