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
  command line; :mod:`castor_tsypkin.explorer`: the interactive page in the browser
  (:func:`explore`, the optional ``explore`` extra).
"""
# The public names are imported on first use (PEP 562), so that ``import castor_tsypkin``
# costs nothing and a command pays only for the layers it runs; python-control, sympy
# and matplotlib are imported only inside the functions that need them.
_LAZY = {
    "Prediction": "analysis.prediction", "predict": "analysis.prediction",
    "CastorParameters": "castor", "paper_case": "castor",
    "LimitCycle": "relay", "LocusCrossing": "relay", "LocusResponse": "relay",
    "PeriodicOrbit": "relay", "RelaySystem": "relay", "SimulationResult": "relay",
    "locus_crossings": "relay",
    "simulate": "relay", "tf_relay_system": "relay", "tsypkin_locus": "relay",
    "relay_autotune": "relay",
    "SweepResult": "studies", "sweep": "studies", "continuation": "studies.continuation",
    "explore": "explorer",
}


def __getattr__(name):
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_LAZY))


__version__ = "0.1.0"

__all__ = [
    "CastorParameters", "paper_case", "RelaySystem", "tf_relay_system", "tsypkin_locus",
    "LocusResponse", "locus_crossings", "LocusCrossing", "LimitCycle", "PeriodicOrbit",
    "predict", "Prediction", "relay_autotune", "continuation",
    "simulate", "SimulationResult", "sweep", "SweepResult", "explore", "__version__",
]
