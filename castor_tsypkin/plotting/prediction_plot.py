"""Plot of a :class:`~castor_tsypkin.analysis.prediction.Prediction`: the locus over the
band with every limit cycle marked by (47), validity and sliding."""
from __future__ import annotations

import numpy as np

__all__ = ["prediction_plot"]


def prediction_plot(prediction, ax=None, points=4000, **kwargs):
    """Draw the Tsypkin locus of ``prediction`` and mark its limit cycles.

    Parameters
    ----------
    prediction : Prediction
    ax : matplotlib Axes, optional
    points : int
        Frequencies (log-spaced over the band) at which the locus is drawn.
    **kwargs
        Passed to :func:`~castor_tsypkin.plotting.locus_plot.locus_plot`.

    Returns
    -------
    PlotResult
        As returned by :func:`~castor_tsypkin.plotting.locus_plot.locus_plot`.
    """
    from ..relay.locus import tsypkin_locus
    from .locus_plot import locus_plot

    lo, hi = prediction.band_hz
    omega = 2 * np.pi * np.geomspace(lo, hi, int(points))
    resp = tsypkin_locus(prediction.system, omega, harmonics=prediction.harmonics)
    return locus_plot(resp, crossings=prediction.limit_cycles, ax=ax, **kwargs)
