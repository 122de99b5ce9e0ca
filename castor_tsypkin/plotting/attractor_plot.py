"""One attractor of the census: the waveform over one period of a periodic attractor."""
from __future__ import annotations

import numpy as np

from ._result import PlotResult

__all__ = ["attractor_plot"]


def attractor_plot(attractor, ax=None, n_points=801):
    """Plot ``attractor`` (a :class:`~castor_tsypkin.relay.census.Attractor`).

    A periodic attractor with its Filippov orbit: theta [deg] (castor) or ``y`` over one
    period, from the exact flow of the orbit's segments, sliding stretches marked.
    Other kinds (non-periodic, rest, divergence, neutral family): their summary as text.

    Parameters
    ----------
    attractor : Attractor
        One entry of ``Prediction.attractors``.
    ax : matplotlib Axes, optional
        Axes to draw on (default: a new figure).
    n_points : int
        Samples of the orbit's waveform over one period.

    Returns
    -------
    PlotResult
        ``artists``: ``lines`` (list of Line2D; empty for the text-only kinds).
    """
    import matplotlib.pyplot as plt

    from ..relay.filippov import FilippovFlow
    from ..relay.simulation import _sample

    if ax is None:
        _, ax = plt.subplots(figsize=(7, 3.5))
    lines = []
    orb = attractor.orbit
    if orb is None:
        ax.text(0.5, 0.5, attractor.summary(), ha="center", va="center", wrap=True,
                transform=ax.transAxes)
        ax.set_axis_off()
        return PlotResult(ax.figure, (ax,), {"lines": lines})
    rs = orb.system
    flow = FilippovFlow(rs)
    t, X, M = _sample(flow, orb.segments, orb.period_s / (n_points - 1))
    t = t - t[0]
    if "theta" in rs.state_names:
        v = np.degrees(X[:, list(rs.state_names).index("theta")])
        label = "theta [deg]"
    else:
        v = X @ np.asarray(rs.C, float)
        label = rs.output_name or "y"
    lines += ax.plot(t, v, lw=1.4, label=label)
    sl = np.ma.masked_where(M != 0, v)
    lines += ax.plot(t, sl, lw=3.0, alpha=0.5, label="sliding")
    ax.set_xlabel("t [s]")
    ax.set_ylabel(label)
    ax.set_title(f"{attractor.kind}: {attractor.frequency_hz:.6g} Hz, "
                 f"{attractor.sliding_percent:.1f}% sliding", fontsize=10)
    ax.legend(fontsize=8, loc="upper right")
    return PlotResult(ax.figure, (ax,), {"lines": lines})
