"""Waveforms of a predicted limit cycle (exact flow and harmonic sums)."""
from __future__ import annotations

import numpy as np

from ._result import PlotResult

__all__ = ["limit_cycle_plot"]


def limit_cycle_plot(cycle, ax=None, states=None, n_points=801, compare_harmonics=None):
    """Plot the waveforms of ``cycle`` over one period.

    Parameters
    ----------
    cycle : LimitCycle
    ax : matplotlib Axes, optional
    states : sequence of str, optional
        State names to draw (default ``theta`` for a castor, else the output ``y``).
    n_points : int
        Samples over the period.
    compare_harmonics : int, optional
        Also draw the harmonic-sum waveform (42) with this many odd harmonics, dashed.

    Returns
    -------
    PlotResult
        ``axes``: the state axes and the twin axes of the relay output.  ``artists``:
        ``lines`` (list of Line2D: time in ms, the state, theta in degrees) and
        ``relay`` (Line2D of ``w`` on the twin axes).
    """
    import matplotlib.pyplot as plt

    from ..relay.cycles import harmonic_waveform

    if ax is None:
        _, ax = plt.subplots(figsize=(8, 4.5))
    rs = cycle.system
    wf = cycle.waveforms(n_points, method="exact")
    names = list(states) if states else (["theta"] if "theta" in rs.state_names else [])
    lines = []
    t_ms = 1e3 * wf.t
    for nm in names:
        v = wf.state(nm)
        label = nm
        if nm == "theta":
            v = np.degrees(v)
            label = "theta [deg]"
        lines += ax.plot(t_ms, v, label=f"{label} (exact)")
        if compare_harmonics:
            hw = harmonic_waveform(rs, cycle.omega, compare_harmonics, n_points)
            hv = hw.state(nm)
            lines += ax.plot(t_ms, np.degrees(hv) if nm == "theta" else hv, "--",
                             label=f"{label} ({hw.method})")
    if not names:
        lines += ax.plot(t_ms, wf.y, label=f"{rs.output_name} (exact)")
    ax2 = ax.twinx()
    relay = ax2.step(t_ms, wf.w, where="post", color="0.6", lw=1, label="relay output w")[0]
    ax2.set_ylabel("relay output w")
    ax.set_xlabel("time since upward switch [ms]")
    ax.set_ylabel("state")
    ax.set_title(f"{rs.name or 'relay loop'}: cycle at {cycle.frequency_hz:.4f} Hz "
                 f"(simple={cycle.simple}, sliding at switch={cycle.sliding_at_switch})")
    ax.axhline(0, color="k", lw=0.5)
    ax.legend(loc="upper right")
    return PlotResult(ax.figure, (ax, ax2), {"lines": lines, "relay": relay})
