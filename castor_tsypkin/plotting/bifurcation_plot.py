"""Plot of a :class:`~castor_tsypkin.relay.continuation.BifurcationDiagram`.

Each branch is drawn against the parameter: stable stretches solid, unstable dashed,
one colour per branch kind.  Bifurcations are marked and labelled.  By default a
second panel shows the frequency, and ``sliding=True`` adds one with the sliding share.
Nothing here calls ``plt.show()``.
"""
from __future__ import annotations

import numpy as np

from ._result import PlotResult

__all__ = ["bifurcation_plot", "study_bifurcation_plot", "mark_bifurcation_curves"]

_COLOURS = {"symmetric_cycle": "tab:blue", "symmetric_orbit": "tab:green",
            "asymmetric_orbit": "tab:red", "doubled_orbit": "tab:purple"}
_MARKERS = {"fold": ("o", "F"), "pitchfork": ("D", "P"), "period_doubling": ("s", "PD"),
            "neimark_sacker": ("^", "NS"), "grazing_sliding": ("v", "GS"),
            "one_switch_loss": ("X", "1S"), "sliding_segment_birth": ("<", "SB"),
            "sliding_segment_death": (">", "SD"), "crossing_sliding": ("*", "CS")}
_YLABEL = {"amplitude_deg": "theta amplitude [deg]", "amplitude_output": "amplitude of y",
           "frequency_hz": "frequency [Hz]", "sliding_percent": "sliding [%]",
           "mean_deg": "theta mean [deg]"}


def _runs(points, y):
    """Consecutive stretches of equal stability: ``[(stable, xs, ys), ...]``, each
    stretch sharing its first point with the end of the one before (no gaps)."""
    out = []
    start = 0
    for i in range(1, len(points) + 1):
        if i == len(points) or points[i].stable != points[start].stable:
            seg = points[max(start - 1, 0):i] if start > 0 else points[start:i]
            out.append((points[start].stable, [p.value for p in seg],
                        [getattr(p, y) for p in seg]))
            start = i
    return out


def _draw(ax, diagram, y, label_bifs=True):
    lines = []
    seen = set()
    for br in diagram.branches:
        col = _COLOURS.get(br.kind, "k")
        for stable, xs, ys in _runs(br.points, y):
            if any(v is None for v in ys):
                continue
            key = (br.kind, stable)
            lab = None
            if key not in seen:
                seen.add(key)
                lab = f"{br.kind.replace('_', ' ')}, {'stable' if stable else 'unstable'}"
            (ln,) = ax.plot(xs, ys, "-" if stable else "--", color=col, lw=1.6 if stable else 1.1,
                            label=lab)
            lines.append(ln)
    marks = []
    for b in diagram.bifurcations:
        if y == "frequency_hz":
            yv = b.frequency_hz
        elif y == "amplitude_deg":
            yv = b.amplitude_deg
        elif y == "amplitude_output":
            yv = b.amplitude_output
        else:
            yv = None
        if yv is None:
            continue
        m, short = _MARKERS.get(b.type, ("o", b.type))
        marks.append(ax.plot([b.value], [yv], m, color="k", ms=6, mfc="none")[0])
        if label_bifs:
            ax.annotate(short, (b.value, yv), textcoords="offset points", xytext=(4, 4),
                        fontsize=7)
    ax.set_ylabel(_YLABEL.get(y, y))
    ax.grid(True, alpha=0.3)
    return lines, marks


def bifurcation_plot(diagram, ax=None, y="amplitude_deg", frequency=True, sliding=False,
                     title=None, overlay=None, ymax=None):
    """Draw a bifurcation diagram.

    Parameters
    ----------
    diagram : BifurcationDiagram
    ax : matplotlib Axes or sequence of Axes, optional
        One Axes: only the ``y`` panel is drawn on it.  A sequence: the ``y``, frequency
        and (with ``sliding``) sliding panels, in that order.  Omitted: a new figure.
    y : str
        Point attribute of the main panel (``"amplitude_deg"``, ``"amplitude_output"``,
        ``"mean_deg"``, ...); ``amplitude_deg`` falls back to ``amplitude_output`` for a
        loop that is not a castor.
    frequency, sliding : bool
        Panels drawn when a new figure is made.
    title : str, optional
    overlay : dict, optional
        Markers drawn on top, e.g. simulations: ``{"value": [...], "amplitude_deg":
        [...], "frequency_hz": [...], "label": "simulation"}``.
    ymax : float, optional
        Upper limit of the main panel (large unstable cycles would otherwise flatten
        the rest).

    Returns
    -------
    PlotResult
        ``axes``: the panels; ``artists``: ``lines`` (the branch lines) and ``markers``
        (the bifurcation marks).
    """
    import matplotlib.pyplot as plt

    if y == "amplitude_deg" and not diagram.castor:
        y = "amplitude_output"
    if ax is None:
        panels = 1 + bool(frequency) + bool(sliding)
        fig, axes = plt.subplots(panels, 1, sharex=True, figsize=(8, 2.6 + 2.2 * panels))
        axes = list(np.atleast_1d(axes))
    elif isinstance(ax, (list, tuple, np.ndarray)):
        axes = list(ax)
        fig = axes[0].figure
    else:
        axes = [ax]
        fig = ax.figure
    quantities = [y, "frequency_hz", "sliding_percent"][:len(axes)]
    if not frequency and len(axes) > 1:
        quantities = [y, "sliding_percent"][:len(axes)]
    lines, marks = [], []
    for i, (a, q) in enumerate(zip(axes, quantities)):
        ln, mk = _draw(a, diagram, q, label_bifs=(i == 0))
        lines += ln
        marks += mk
        if overlay is not None and q in overlay:
            a.plot(overlay["value"], overlay[q], "k+", ms=8, mew=1.2,
                   label=overlay.get("label", "simulation") if i == 0 else None)
    if ymax is not None:
        axes[0].set_ylim(0.0, ymax)
    unit = f" [{diagram.unit}]" if diagram.unit else ""
    axes[-1].set_xlabel(f"{diagram.name}{unit}")
    axes[0].legend(fontsize=7, loc="best")
    if title is None:
        title = f"Bifurcation diagram: {diagram.label}" if diagram.label else "Bifurcation diagram"
    axes[0].set_title(title, fontsize=10)
    return PlotResult(fig, tuple(axes), {"lines": lines, "markers": marks})


def study_bifurcation_plot(sr, start=None):
    """The bifurcation diagrams of a parameter study (one column per series), with the
    study's simulations overlaid as markers.

    Parameters
    ----------
    sr : castor_tsypkin.studies.parameter_studies.StudyResult
        With ``sr.diagrams`` filled in.
    start : str, optional
        Which simulations to overlay (default the study's first start).

    Returns
    -------
    PlotResult
    """
    import matplotlib.pyplot as plt

    s = sr.study
    start = start or s.starts[0]
    labels = [lab for _c, lab in s.series if lab in sr.diagrams]
    fig, axes = plt.subplots(2, max(len(labels), 1), sharex="col", squeeze=False,
                             figsize=(6.5 * max(len(labels), 1), 7.5))
    for j, lab in enumerate(labels):
        d = sr.diagrams[lab]
        S = sr.simulation.get((lab, start))
        overlay = None
        sim_max = 0.0
        if S is not None:
            amp = np.where(np.asarray(S.periodic, bool), S.amplitude_deg, np.nan)
            overlay = {"value": sr.values, "amplitude_deg": amp,
                       "frequency_hz": np.where(np.isfinite(amp), S.frequency_hz, np.nan),
                       "label": f"simulation ({start} start, periodic runs)"}
            if np.isfinite(amp).any():
                sim_max = float(np.nanmax(amp))
        stable = [p.amplitude_deg for b in d.branches for p in b.points
                  if p.stable and p.amplitude_deg is not None]
        top = max(max(stable, default=0.0), sim_max)
        ymax = 1.6 * top if top > 0 else None
        bifurcation_plot(d, ax=[axes[0, j], axes[1, j]], overlay=overlay, ymax=ymax,
                         title=f"({s.key}) {lab}")
        if s.log:
            axes[1, j].set_xscale("log")
        fmax = max([p.frequency_hz for b in d.branches for p in b.points if p.stable]
                   + [1.0])
        axes[1, j].set_ylim(0.0, 1.4 * fmax)
    fig.tight_layout()
    return PlotResult(fig, tuple(axes.ravel()), {})


def mark_bifurcation_curves(ax, curves, x_name):
    """Mark the bifurcation curves of
    :func:`castor_tsypkin.studies.design_maps.bifurcation_curves` on a 2-D map whose
    horizontal axis is ``x_name``; returns the artists.

    Parameters
    ----------
    ax : matplotlib Axes
        The axes of the map.
    curves : dict
        ``{"row": name, "along": name, "points": {type: [(row value, value), ...]}}``.
    x_name : str
        The name of the map's horizontal axis.

    Returns
    -------
    list of Line2D
        One marker line per type with points, in the order of ``curves["points"]``.
    """
    arts = []
    for kind, pts in curves["points"].items():
        if not pts:
            continue
        pts = sorted(pts)
        rows = np.array([p[0] for p in pts])
        vals = np.array([p[1] for p in pts])
        xs, ys = (rows, vals) if curves["row"] == x_name else (vals, rows)
        m, short = _MARKERS.get(kind, ("o", kind))
        arts.append(ax.plot(xs, ys, m, color="w", mec="k", ms=7,
                            label=f"{kind.replace('_', ' ')} (continuation per row)")[0])
    if arts:
        ax.legend(loc="upper right", fontsize=7, framealpha=0.8)
    return arts
