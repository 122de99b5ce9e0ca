"""Plot of a Filippov simulation: a state (theta in degrees for the castor) against time,
with the sliding stretches shaded and the stop of a diverged/Zeno run marked."""
from __future__ import annotations

from ._result import PlotResult

__all__ = ["simulation_plot", "delayed_simulation_plot"]


def simulation_plot(result, ax=None, states=None):
    """Plot a :class:`~castor_tsypkin.relay.simulation.SimulationResult`.

    Parameters
    ----------
    result : SimulationResult
    ax : matplotlib Axes, optional
        Axes to draw on (a new figure is made when omitted).
    states : sequence of int or str, optional
        States to draw (indices or names).  Default: theta [deg] for a castor, else the
        relay input ``y``.

    Returns
    -------
    PlotResult
        ``artists``: ``lines`` (Line2D per state against ``result.t``, then the stop
        line of a diverged/Zeno run) and ``sliding`` (the shaded sliding stretches).
        ``plt.show()`` is never called.
    """
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(8, 3.5))
    sysm = result.system
    names = list(sysm.state_names)
    lines = []
    display = dict(sysm.display)   # castor: theta in degrees

    def one(i):
        nm = names[i]
        if nm in display and i == names.index(next(iter(display))):
            unit, factor = display[nm]
            return (f"{nm} [{unit}]", factor * result.x[:, i])
        return (nm, result.x[:, i])

    if states is None:
        if display:
            series = [one(names.index(next(iter(display))))]
        else:
            series = [(sysm.output_name, result.y)]
    else:
        series = [one(names.index(st) if isinstance(st, str) else int(st)) for st in states]
    for label, values in series:
        lines.extend(ax.plot(result.t, values, lw=0.9, label=label))
    shades = []
    for s in result.segments:
        if s.mode == 0 and s.t1 > s.t0:
            shades.append(ax.axvspan(s.t0, s.t1, color="tab:orange", alpha=0.15, lw=0))
    if result.status != "ok":
        lines.append(ax.axvline(result.status_time, color="tab:red", ls="--",
                                label=f"{result.status} at {result.status_time:.3g} s"))
    ax.set_xlabel("t [s]")
    title = result.system.name or "relay loop"
    if result.steady is not None and display:
        unit = next(iter(display.values()))[0]
        title += (f": {result.steady.measures[f'amplitude_{unit}']:.3g} {unit}, "
                  f"{result.steady.frequency_hz:.3g} Hz, "
                  f"{result.steady.sliding_percent:.3g} % sliding")
    ax.set_title(title)
    ax.legend(loc="upper right", fontsize="small")
    return PlotResult(ax.figure, (ax,), {"lines": lines, "sliding": shades})


def delayed_simulation_plot(result, ax=None):
    """Plot a delayed run (:class:`~castor_tsypkin.relay.delay.DelayedSimulationResult`):
    the relay input ``y`` and, on a second axis, the plant input ``w`` (the relay output
    delayed by ``tau``).

    Parameters
    ----------
    result : DelayedSimulationResult
    ax : matplotlib Axes, optional
        Axes to draw on (default: a new figure).

    Returns
    -------
    PlotResult
        ``artists``: ``lines`` (the ``y`` line) and ``relay`` (the ``w`` step line).
    """
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(9, 4))
    line = ax.plot(result.t, result.y, label=result.system.output_name)[0]
    ax2 = ax.twinx()
    relay = ax2.step(result.t, result.w, where="post", color="0.6", lw=1, label="input w")[0]
    ax.set_xlabel("time [s]")
    ax.set_ylabel(result.system.output_name)
    ax2.set_ylabel("plant input w")
    ax.set_title(f"{result.system.name or 'relay loop'}: delay {result.system.delay:g} s, "
                 f"status {result.status}")
    return PlotResult(ax.figure, (ax, ax2), {"lines": [line], "relay": relay})
