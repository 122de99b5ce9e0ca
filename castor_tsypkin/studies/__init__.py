"""Parameter sweeps, the paper's parameter studies (i)-(xi), design maps and the report.

* :mod:`.sweep` -- :func:`sweep` over a grid of castor parameters (batched exact locus,
  parallel chunks through any ``concurrent.futures.Executor``) -> :class:`SweepResult`.
* :mod:`.parameter_studies` -- one study per conclusion (i)-(xi) of the paper.
* :mod:`.design_maps` -- oscillation/amplitude maps of case 5 over (k, v) and (alpha, t').
* :mod:`.paper` -- the ``castor-tsypkin paper`` report (Markdown + HTML + PNG figures).

Computation only: plotting lives in :mod:`castor_tsypkin.plotting` and imports from here,
never the reverse (``SweepResult.plot`` imports the plotting module lazily).
"""
from .sweep import SWEEP_ALIASES, SweepResult, sweep, sweep_axis

__all__ = ["sweep", "SweepResult", "sweep_axis", "SWEEP_ALIASES"]
