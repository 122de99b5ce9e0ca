"""Figures of the paper report: parameter studies, Fig. 11 small multiples, design maps.

Nothing here calls ``plt.show()``; every function returns a :class:`PlotResult`.
"""
from __future__ import annotations

import numpy as np

from ._result import PlotResult
from .sweep_plot import _is_log

__all__ = ["study_plot", "fig11_grid", "delta_plot", "fig10_plot"]

_COLORS = ("tab:blue", "tab:green", "tab:purple")


def study_plot(sr, fig=None):
    """Amplitude and frequency against the parameter of one study (prediction + simulation).

    Parameters
    ----------
    sr : StudyResult
    fig : matplotlib Figure, optional

    Returns
    -------
    PlotResult
        ``axes``: amplitude and frequency axes; ``artists``: ``lines`` (every Line2D).
    """
    import matplotlib.pyplot as plt

    s = sr.study
    if fig is None:
        fig = plt.figure(figsize=(11, 4.6))
    axa, axf = fig.subplots(1, 2)
    x = sr.values
    for ci, (_case, lab) in enumerate(s.series):
        col = _COLORS[ci % len(_COLORS)]
        P = sr.prediction[lab]
        osc = P.has_oscillation
        axa.plot(x, np.where(osc, P.amplitude_deg, np.nan), "-", color=col, lw=2,
                 label=f"{lab}: predicted orbit")
        axf.plot(x, np.where(osc, P.frequency_hz, np.nan), "-", color=col, lw=2,
                 label=f"{lab}: predicted orbit")
        axa.plot(x, np.where(osc, P.tsypkin_amplitude_deg, np.nan), ":", color=col,
                 label=f"{lab}: Tsypkin cycle (exact)")
        axf.plot(x, np.where(osc, P.tsypkin_frequency_hz, np.nan), ":", color=col,
                 label=f"{lab}: Tsypkin cycle (exact)")
        for start, mk in (("large", "o"), ("small", "^")):
            if (lab, start) not in sr.simulation:
                continue
            S = sr.simulation[(lab, start)]
            ok = S.has_oscillation
            st = "theta0 = 0.2 rad" if start == "large" else "theta0 = 1e-5"
            axa.plot(x[ok], S.amplitude_deg[ok], mk, mfc="none", color=col, ms=7,
                     label=f"{lab}: simulation ({st})")
            axf.plot(x[ok], S.frequency_hz[ok], mk, mfc="none", color=col, ms=7,
                     label=f"{lab}: simulation ({st})")
            if np.any(~ok):
                axa.plot(x[~ok], np.zeros((~ok).sum()), "x", color=col, ms=8,
                         label=f"{lab}: simulation diverged / none")
    byval = {}
    for case, v in s.paper_points:
        byval.setdefault(v, []).append(str(case))
    for v, cases in byval.items():
        for ax in (axa, axf):
            ax.axvline(v, color="0.6", lw=0.8, ls="--", zorder=0)
        axa.annotate(",".join(cases), (v, 1.0), xycoords=("data", "axes fraction"),
                     ha="center", va="bottom", fontsize=8, color="0.3")
    for ax in (axa, axf):
        ax.set_xlabel(s.label)
        if _is_log(x) or s.log:
            ax.set_xscale("log")
        ax.grid(True, alpha=0.3)
    axa.set_ylabel("theta amplitude (half peak-to-peak) [deg]")
    axf.set_ylabel("frequency [Hz]")
    axa.set_ylim(bottom=0)
    axa.legend(fontsize=7, loc="best")
    fig.suptitle(f"({s.key}) {s.title} -- paper cases marked by number; verdict: {sr.agrees}",
                 fontsize=11)
    fig.tight_layout()
    return PlotResult(fig, (axa, axf), {"lines": list(axa.get_lines()) + list(axf.get_lines())})


def fig11_grid(sims, fig=None, ncols=3, max_time_s=None):
    """Small multiples of theta(t) [deg] for several simulations (Fig. 11 analogue).

    Parameters
    ----------
    sims : dict of int -> SimulationResult
        Case number -> run.
    fig : matplotlib Figure, optional
    ncols : int
    max_time_s : float, optional
        Right end of the time axes [s].

    Returns
    -------
    PlotResult
        ``axes``: one per case (in the order of ``sims``); ``artists``: ``lines``, the
        theta [deg] Line2D of each case.
    """
    import matplotlib.pyplot as plt

    cases = list(sims)
    nrows = int(np.ceil(len(cases) / ncols))
    if fig is None:
        fig = plt.figure(figsize=(4.2 * ncols, 2.5 * nrows))
    axes = np.atleast_1d(fig.subplots(nrows, ncols, squeeze=False)).ravel()
    lines = []
    for ax, n in zip(axes, cases):
        r = sims[n]
        lines += ax.plot(r.t, np.degrees(r.x[:, 0]), lw=0.7, color="tab:blue")
        st = r.steady
        if r.status != "ok":
            info = f"{r.status} at {r.status_time:.2f} s"
        elif st is not None:
            info = f"{st.amplitude_deg:.2f} deg, {st.frequency_hz:.2f} Hz, {st.sliding_percent:.0f}% sl."
        else:
            info = "no steady state"
        ax.set_title(f"case {n}: {info}", fontsize=9)
        ax.set_xlabel("time t [s]", fontsize=8)
        ax.set_ylabel("theta [deg]", fontsize=8)
        ax.tick_params(labelsize=7)
        if max_time_s:
            ax.set_xlim(0, max_time_s)
        ax.grid(True, alpha=0.3)
    for ax in axes[len(cases):]:
        ax.set_visible(False)
    fig.tight_layout()
    return PlotResult(fig, tuple(axes[:len(cases)]), {"lines": lines})


def delta_plot(sim, ax=None, max_time_s=None):
    """theta(t) [deg] and delta(t) [mm] of one run (case 6 in the paper's Fig. 11).

    Parameters
    ----------
    sim : SimulationResult
        A castor simulation.
    ax : matplotlib Axes, optional
        Axes for theta (default: a new figure); delta goes on a twin axis.
    max_time_s : float, optional
        Draw up to this time only.

    Returns
    -------
    PlotResult
        ``axes``: theta axes and the twin delta axes; ``artists``: ``theta``, ``delta``
        (Line2D).
    """
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(10, 4))
    l1, = ax.plot(sim.t, np.degrees(sim.x[:, 0]), lw=0.8, color="tab:blue", label="theta [deg]")
    ax2 = ax.twinx()
    l2, = ax2.plot(sim.t, 1e3 * sim.x[:, 2], lw=0.8, color="tab:red", label="delta [mm]")
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("steering angle theta [deg]", color="tab:blue")
    ax2.set_ylabel("lateral wheel deflection delta [mm]", color="tab:red")
    if max_time_s:
        ax.set_xlim(0, max_time_s)
    name = f"case {sim.case}" if sim.case is not None else (sim.system.name or "castor")
    ax.set_title(f"{name}: theta(t) and delta(t) from the paper's start")
    ax.legend(handles=[l1, l2], loc="upper right")
    ax.grid(True, alpha=0.3)
    return PlotResult(ax.figure, (ax, ax2), {"theta": l1, "delta": l2})


def fig10_plot(rows, ax=None):
    """Amplitude vs frequency of the Fig. 10 cases: paper theory/simulation and ours.

    Parameters
    ----------
    rows : list of dict
        As built by :func:`castor_tsypkin.studies.paper.fig10_rows`.

    Returns
    -------
    PlotResult
        ``artists``: one Line2D of markers per series (``paper_theory``, ``paper_sim``,
        ``trunc``, ``exact``, ``orbit``, ``sim``).
    """
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(8, 5.5))
    series = [("paper_theory", "paper theory", "s", "tab:gray"),
              ("paper_sim", "paper simulation", "D", "black"),
              ("trunc", f"ours, locus truncated at N = {rows[0]['trunc']['N']}", "v",
               "tab:orange"),
              ("exact", "ours, exact Tsypkin", "o", "tab:blue"),
              ("orbit", "ours, sliding orbit", "P", "tab:green"),
              ("sim", "ours, simulation (1e-5 start)", "x", "tab:red")]
    arts = {}
    for key, lab, mk, col in series:
        f = [r[key]["frequency_hz"] for r in rows]
        a = [r[key]["amplitude_deg"] for r in rows]
        arts[key] = ax.plot(f, a, mk, color=col, ms=8, mfc="none" if mk != "x" else col,
                            label=lab)[0]
        for r, fi, ai in zip(rows, f, a):
            if key == "exact" and fi is not None:
                ax.annotate(str(r["case"]), (fi, ai), textcoords="offset points",
                            xytext=(5, 4), fontsize=8, color=col)
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("theta amplitude [deg]")
    ax.set_title("Fig. 10 cases 1, 2, 3, 5, 10: paper vs ours")
    ax.legend(fontsize=8)
    ax.grid(True, alpha=0.3)
    return PlotResult(ax.figure, (ax,), arts)
