"""Plots of relay autotuning: the exact relay oscillation and the Nyquist curve of
``G(i w) e^{-i w tau}`` with the true and the DF ultimate points; a measured log with
the identified model's cycle; the rules' exact closed-loop step responses."""
from __future__ import annotations

import numpy as np

from ._result import PlotResult

__all__ = ["autotune_plot", "autotune_log_plot", "tuning_response_plot"]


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

    from ..relay.autotune import frequency_response as _G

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


def tuning_response_plot(rule_responses, axes=None, true_plant=False):
    """The exact set-point and load-step responses of every rule.

    Parameters
    ----------
    rule_responses : dict
        ``(rule, type) -> (response on the model, response on the true plant or None)``
        (:func:`~castor_tsypkin.relay.tuning.rule_table`).
    axes : pair of Axes, optional
    true_plant : bool
        Draw the responses on the true plant (when there are any).

    Returns
    -------
    PlotResult
        ``artists["lines"]``.
    """
    import matplotlib.pyplot as plt

    if axes is None:
        fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    fig = axes[0].figure
    lines = []
    for (rule, typ), pair in rule_responses.items():
        r = pair[1] if (true_plant and pair[1] is not None) else pair[0]
        ls = "-" if typ == "PID" else "--"
        lab = f"{rule} {typ}"
        lines += axes[0].plot(r.t, r.y_setpoint, ls, lw=1, label=lab)
        lines += axes[1].plot(r.t, r.y_load, ls, lw=1, label=lab)
    tmax = min(max(p[0].t[-1] for p in rule_responses.values()),
               max(6 * (p[0].iae_setpoint if np.isfinite(p[0].iae_setpoint) else 1.0)
                   for p in rule_responses.values())) if rule_responses else 1.0
    for ax, title in zip(axes, ("unit set-point step", "unit load step at the input")):
        ax.set_xlim(0, tmax)
        ax.set_xlabel("time [s]")
        ax.set_ylabel("y")
        ax.set_title(title + (" (true plant)" if true_plant else " (identified model)"))
        ax.axhline(0, color="k", lw=0.5)
    axes[0].axhline(1, color="0.5", lw=0.5)
    axes[1].legend(fontsize=7, ncol=2)
    return PlotResult(fig, tuple(axes), {"lines": lines})


def autotune_log_plot(result, ax=None):
    """Draw a :class:`~castor_tsypkin.relay.autotune.LogAutotuneResult`: the log's
    whole periods with the identified model's exact cycle, and the rules' responses.

    Parameters
    ----------
    result : LogAutotuneResult
    ax : Axes or three Axes, optional
        One axes: the log and the model only; three: log, set-point and load responses.

    Returns
    -------
    PlotResult
        ``artists["lines"]``.
    """
    import matplotlib.pyplot as plt

    if ax is None:
        fig = plt.figure(figsize=(11, 7.5))
        gs = fig.add_gridspec(2, 2)
        axes = [fig.add_subplot(gs[0, :]), fig.add_subplot(gs[1, 0]),
                fig.add_subplot(gs[1, 1])]
    elif np.ndim(ax) == 0:
        axes = [ax]
        fig = ax.figure
    else:
        axes = list(ax)
        fig = axes[0].figure
    an, idn = result.analysis, result.identification
    t, y = an.window()
    lines = []
    lines += axes[0].plot(t, y, ".", ms=1.5, color="0.5", label="log y")
    starts = an.period_starts
    tt = np.linspace(t[0], t[-1], 4000)
    lines += axes[0].plot(tt, idn.model_output(tt, starts), lw=1,
                          label=f"exact cycle of {idn.model}")
    u = np.interp(t, an.log.t, an.log.u)
    lines += axes[0].step(t, u / an.relay.height * an.amplitude, where="post", lw=0.6,
                          color="0.7", label="relay output u (scaled)")
    axes[0].set_xlabel("t [s]")
    axes[0].set_ylabel("y")
    axes[0].set_title(f"{an.n_periods} whole periods; fit residual "
                      f"{100 * idn.fit_residual_relative:.2g} % of the amplitude")
    axes[0].legend(fontsize=7, loc="upper right")
    if len(axes) >= 3 and result.rule_responses:
        lines += tuning_response_plot(result.rule_responses, axes=axes[1:3]).artists["lines"]
    return PlotResult(fig, tuple(axes), {"lines": lines})
