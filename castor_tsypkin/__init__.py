"""castor_tsypkin: limit cycles of relay feedback loops, built around castor wobble.

Layers (each imports only the ones above it):

* :mod:`castor_tsypkin.castor`: the castor physics.  It holds the parameters, the
  paper's cases and the sympy model, and produces a generic relay loop.
* :mod:`castor_tsypkin.relay`: analysis of any relay loop ``y = G(p) w``,
  ``w = -d relay(y)``.  It covers the Tsypkin locus, limit cycles, Filippov
  periodic orbits and the Filippov simulation.
* :mod:`castor_tsypkin.analysis` and :mod:`castor_tsypkin.studies`: prediction
  reports, sweeps and the reproduction of the paper.
* :mod:`castor_tsypkin.plotting` and :mod:`castor_tsypkin.cli`: pictures and the
  command line.
"""
from .analysis.prediction import Prediction, predict
from .castor import CastorParameters, paper_case
from .relay import (
                    LimitCycle,
                    LocusResponse,
                    PeriodicOrbit,
                    RelaySystem,
                    SimulationResult,
                    limit_cycles,
                    simulate,
                    tf_relay_system,
                    tsypkin_locus,
)
from .studies import SweepResult, sweep
from .studies.continuation import continuation

__version__ = "0.1.0"

__all__ = [
    "CastorParameters", "paper_case", "RelaySystem", "tf_relay_system", "tsypkin_locus",
    "LocusResponse", "limit_cycles", "LimitCycle", "PeriodicOrbit", "predict", "Prediction",
    "simulate", "SimulationResult", "sweep", "SweepResult", "continuation", "__version__",
]
