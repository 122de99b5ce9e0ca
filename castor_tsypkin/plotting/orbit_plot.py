"""One period of a Filippov periodic orbit (bang-bang and sliding segments) and the
waveforms of a symmetric cycle."""
from __future__ import annotations

import numpy as np

from ._result import PlotResult

__all__ = ["orbit_plot", "waveforms_plot"]


def _series(names, x, y, output_name, states):
    """``[(label, values)]``: theta in degrees when there is a theta state, else ``y``."""
    names = list(names)
    if states is None:
        states = ["theta"] if "theta" in names else []
    out = []
    for st in states:
        i = names.index(st) if isinstance(st, str) else int(st)
        v = x[:, i]
        out.append(("theta [deg]", np.degrees(v)) if names[i] == "theta" else (names[i], v))
    return out or [(output_name, y)]


def orbit_plot(orbit, ax=None, states=None, n_points=801):
    """Plot one period of a :class:`~castor_tsypkin.relay.orbits.PeriodicOrbit`.

    Each segment is sampled on its own exact flow
    (:meth:`~castor_tsypkin.relay.orbits.PeriodicOrbit.samples`), so the curve passes
    exactly through the segment ends; sliding stretches are shaded.

    Parameters
    ----------
    orbit : PeriodicOrbit
    ax : matplotlib Axes, optional
    states : sequence of str or int, optional
        States to draw (default theta [deg] for a castor, else the relay input ``y``).
    n_points : int
        About this many samples over the period (at least 2 per segment).

    Returns
    -------
    PlotResult
        ``artists``: ``lines`` (Line2D per state, time in ms from the section) and
        ``sliding`` (the shaded sliding stretches).
    """
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(8, 4))
    rs = orbit.system
    t0 = orbit.segments[0].t0
    t, X = orbit.samples(n_points)
    lines = []
    for label, v in _series(rs.state_names, X, X @ rs.C, rs.output_name, states):
        lines += ax.plot(1e3 * t, v, label=label)
    shades = [ax.axvspan(1e3 * (s.t0 - t0), 1e3 * (s.t1 - t0), color="tab:orange",
                         alpha=0.15, lw=0)
              for s in orbit.segments if s.mode == 0 and s.t1 > s.t0]
    ax.axhline(0, color="k", lw=0.5)
    ax.set_xlabel("time since the section [ms]")
    ax.set_title(f"{rs.name or 'relay loop'}: periodic orbit at {orbit.frequency_hz:.4f} Hz, "
                 f"{orbit.sliding_percent:.3g} % sliding "
                 f"({'stable' if orbit.orbitally_stable else 'unstable'})")
    ax.legend(loc="upper right", fontsize="small")
    return PlotResult(ax.figure, (ax,), {"lines": lines, "sliding": shades})


def waveforms_plot(waveforms, ax=None, states=None, output_name="y"):
    """Plot :class:`~castor_tsypkin.relay.cycles.Waveforms` over their period.

    Parameters
    ----------
    waveforms : Waveforms
    ax : matplotlib Axes, optional
    states : sequence of str or int, optional
        States to draw (default theta [deg] when there is one, else ``y``).
    output_name : str
        Label of ``y``.

    Returns
    -------
    PlotResult
        ``axes``: the state axes and the twin axes of the relay output.  ``artists``:
        ``lines`` (Line2D per state against time in ms) and ``relay`` (``w``).
    """
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(8, 4))
    wf = waveforms
    t_ms = 1e3 * wf.t
    lines = []
    for label, v in _series(wf.state_names, wf.x, wf.y, output_name, states):
        lines += ax.plot(t_ms, v, label=f"{label} ({wf.method})")
    ax2 = ax.twinx()
    relay = ax2.step(t_ms, wf.w, where="post", color="0.6", lw=1, label="relay output w")[0]
    ax2.set_ylabel("relay output w")
    ax.set_xlabel("time since upward switch [ms]")
    ax.axhline(0, color="k", lw=0.5)
    ax.legend(loc="upper right")
    return PlotResult(ax.figure, (ax, ax2), {"lines": lines, "relay": relay})
