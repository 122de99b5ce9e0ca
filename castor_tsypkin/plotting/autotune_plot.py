"""Plot of a relay autotuning experiment: the exact relay oscillation and the Nyquist
curve of ``G(i w) e^{-i w tau}`` with the true and the DF ultimate points."""
from __future__ import annotations

import numpy as np

from ._result import PlotResult

__all__ = ["autotune_plot"]


def autotune_plot(result, ax=None, n_points=801):
    """Draw an :class:`~castor_tsypkin.relay.autotune.AutotuneResult`.

    Parameters
    ----------
    result : AutotuneResult
    ax : matplotlib Axes or a pair of Axes, optional
        One axes: the Nyquist curve only; a pair: waveform and Nyquist curve; none: a
        new figure with both.
    n_points : int
        Samples of the waveform over one period.

    Returns
    -------
    PlotResult
        ``figure``, ``axes`` and the drawn artists (``lines``).
    """
    import matplotlib.pyplot as plt

    from ..relay.autotune import _G

    if ax is None:
        fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    elif np.ndim(ax) == 0:
        axes = [None, ax]
        fig = ax.figure
    else:
        axes = list(ax)
        fig = axes[0].figure
    lines = []
    rs = result.system
    if axes[0] is not None:
        wf = result.cycle.waveforms(n_points)
        lines += axes[0].plot(wf.t, wf.y, label=f"{rs.output_name} (exact cycle)")
        lines += axes[0].step(wf.t, wf.w / rs.relay_height * result.amplitude_output,
                              where="post", color="0.6", lw=1,
                              label="plant input w (scaled)")
        axes[0].set_xlabel("time since upward relay switch [s]")
        axes[0].set_ylabel(rs.output_name)
        axes[0].set_title(f"relay oscillation: P = {result.period_s:.5g} s, "
                          f"a = {result.amplitude_output:.5g}")
        axes[0].legend(fontsize=8)
    axn = axes[1]
    wu = result.ultimate_omega if np.isfinite(result.ultimate_omega) else 2 * np.pi / result.period_s
    w = np.geomspace(wu / 30, wu * 3, 1500)
    G = _G(rs, w)
    lines += axn.plot(G.real, G.imag, label="G(iw) e^{-iw tau}")
    if np.isfinite(result.ultimate_gain):
        lines += axn.plot([-1 / result.ultimate_gain], [0], "ko", label="true -1/Ku")
    lines += axn.plot([-1 / result.df_ultimate_gain], [0], "rx", ms=9,
                      label=f"DF -1/Ku ({result.df_gain_error_percent:+.1f} %)")
    axn.axhline(0, color="k", lw=0.5)
    axn.axvline(0, color="k", lw=0.5)
    axn.set_xlabel("Re")
    axn.set_ylabel("Im")
    axn.set_title("ultimate point: true vs describing function")
    axn.legend(fontsize=8)
    return PlotResult(fig, tuple(axes), {"lines": lines})
