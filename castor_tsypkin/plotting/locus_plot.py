r"""Plot of a Tsypkin locus with its limit-cycle crossings (the paper's Fig. 9 analogue).

The locus of a relay loop spans decades: it runs off to infinity at every locus pole
(an odd harmonic on an undamped pole of ``G``) and shrinks like ``1/omega`` at high
frequency, while the crossings that matter sit within a few hundredths of the origin.
:func:`locus_plot` therefore offers

* a symmetric-log view (``view="symlog"``, the default): both axes are linear within
  ``|.| < linthresh`` and logarithmic outside, with ``linthresh`` chosen from the data
  (about the smallest ``|Re F|`` among the crossings);
* a linear inset zooming on the origin and the crossings nearest to it;
* line breaks at the locus poles: non-finite samples are masked, and the line is also
  cut between two samples on opposite sides of a pole, so no spurious segment joins
  ``+inf`` to ``-inf``.

Crossings are marked by (47): filled markers are Tsypkin-stable, open ones unstable.
When the crossing objects carry ``valid`` (for example "simple and not sliding") and
``sliding_at_switch``, invalid crossings get a square marker and crossings where
sliding starts at the switch a red edge; a legend lists the categories present.

Nothing here calls ``plt.show()``.
"""
from __future__ import annotations

import numpy as np

from ._result import PlotResult

__all__ = ["locus_plot", "choose_linthresh", "locus_segments"]

#: marker styles of the crossing categories
_VALID_MARKER = "o"
_INVALID_MARKER = "s"
_EDGE_NORMAL = "black"
_EDGE_SLIDING = "tab:red"
_LOCUS_COLOR = "tab:blue"
_AXIS_COLOR = "tab:orange"


def _harmonics_text(harmonics) -> str:
    if harmonics == "exact":
        return "exact locus (N \u2192 \u221e)"
    n = int(harmonics)
    last = 2 * n - 1
    return f"N = {n} odd harmonic{'s' if n != 1 else ''} (k = 1{'' if n == 1 else f'..{last}'})"


def locus_segments(response):
    """Locus values in frequency order with NaN gaps at poles and non-finite samples.

    Parameters
    ----------
    response : LocusResponse
        Output of :func:`castor_tsypkin.relay.locus.tsypkin_locus`.

    Returns
    -------
    omega : ndarray
        Sorted frequencies in rad/s (NaN where a break was inserted).
    F : ndarray of complex
        Locus values; ``nan + nan j`` at breaks, singular and non-finite samples.
    """
    order = np.argsort(response.omega, kind="stable")
    w = np.asarray(response.omega, float)[order]
    F = np.asarray(response.F, complex)[order].copy()
    bad = np.asarray(response.singular, bool)[order] | ~np.isfinite(F)
    F[bad] = complex(np.nan, np.nan)
    if w.size < 2:
        return w, F
    try:
        from ..relay.locus import locus_poles

        poles = locus_poles(response.system, (w[0], w[-1]), response.harmonics)
    except Exception:  # pragma: no cover - plotting must not fail on a pole query
        poles = np.empty(0)
    if poles.size:
        gap = np.searchsorted(poles, w)
        cut = np.flatnonzero(np.diff(gap) != 0) + 1
        w = np.insert(w, cut, np.nan)
        F = np.insert(F, cut, complex(np.nan, np.nan))
    return w, F


def choose_linthresh(response, crossings=()) -> float:
    """Linear threshold of the symmetric-log axes, from the data.

    About the smallest ``|Re F|`` among the crossings, rounded down to a power of ten
    (so that every crossing sits on or beyond the log part of the negative axis and
    crossings a decade apart stay a decade apart); without crossings, the 10th
    percentile of ``|F|`` over the finite samples.

    Parameters
    ----------
    response : LocusResponse
    crossings : sequence
        Objects with ``re_F``.

    Returns
    -------
    float
    """
    vals = [abs(float(c.re_F)) for c in crossings if np.isfinite(getattr(c, "re_F", np.nan))]
    vals = [v for v in vals if v > 0]
    if vals:
        ref = min(vals)
    else:
        F = np.asarray(response.F)
        mag = np.abs(F[np.isfinite(F)])
        mag = mag[mag > 0]
        ref = float(np.percentile(mag, 10)) if mag.size else 1.0
    return float(10.0 ** np.floor(np.log10(ref)))


def _crossing_style(c):
    stable = bool(getattr(c, "tsypkin_stable", False))
    valid = getattr(c, "valid", None)
    sliding = getattr(c, "sliding_at_switch", None)
    marker = _INVALID_MARKER if valid is False else _VALID_MARKER
    edge = _EDGE_SLIDING if sliding else _EDGE_NORMAL
    face = (_EDGE_SLIDING if sliding else "black") if stable else "white"
    return dict(marker=marker, markeredgecolor=edge, markerfacecolor=face,
                markeredgewidth=2.0 if sliding else 1.3, markersize=7, linestyle="none",
                zorder=6), stable, valid, sliding


def _legend_handles(crossings, level_label, have_level):
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], color=_LOCUS_COLOR, lw=1.4, label="Tsypkin locus F(\u03c9)"),
               Line2D([], [], color=_AXIS_COLOR, lw=4, alpha=0.6, label="negative real axis")]
    if have_level:
        handles.append(Line2D([], [], color="tab:green", lw=1.5, ls="--", label=level_label))
    seen = set()
    for c in crossings:
        style, stable, valid, sliding = _crossing_style(c)
        simple = getattr(c, "simple", None)
        key = (stable, valid, bool(sliding), simple)
        if key in seen:
            continue
        seen.add(key)
        words = ["stable (47)" if stable else "unstable (47)"]
        if valid is True:
            words.append("valid simple cycle")
        elif valid is False:
            if simple is False:
                words.append("not simple (extra switch)")
            if sliding:
                words.append("sliding starts at switch (32)")
            if simple is not False and not sliding:
                words.append("invalid")
        elif sliding:
            words.append("sliding starts at switch (32)")
        style = {k: v for k, v in style.items() if k not in ("zorder", "linestyle")}
        handles.append(Line2D([], [], linestyle="none", label=", ".join(words), **style))
    return handles


def _draw(ax, re, im, crossings, level, lim, annotate, fontsize):
    """Locus, axes lines and crossing markers on one axes; returns the artists."""
    art = {}
    (art["locus"],) = ax.plot(re, im, color=_LOCUS_COLOR, lw=1.4, zorder=3)
    art["negative_axis"] = ax.plot([-lim, 0.0], [0.0, 0.0], color=_AXIS_COLOR, lw=4,
                                   alpha=0.6, solid_capstyle="butt", zorder=2)[0]
    ax.axhline(0.0, color="0.6", lw=0.6, zorder=1)
    ax.axvline(0.0, color="0.6", lw=0.6, zorder=1)
    art["level"] = None
    if level != 0:
        art["level"] = ax.axhline(level, color="tab:green", lw=1.5, ls="--", zorder=2)
    art["crossings"] = []
    art["annotations"] = []
    for i, c in enumerate(crossings):
        style, *_ = _crossing_style(c)
        (m,) = ax.plot([c.re_F], [level], **style)
        art["crossings"].append(m)
        if annotate == "vertical":  # crowded main view: labels stand up, no overlap
            t = ax.annotate(f"{float(c.frequency_hz):.4g} Hz", (c.re_F, level),
                            xytext=(0, 9), textcoords="offset points", ha="center",
                            va="bottom", rotation=90, fontsize=fontsize, zorder=7,
                            bbox=dict(boxstyle="square,pad=0.1", fc="white", ec="none",
                                      alpha=0.8))
            art["annotations"].append(t)
        elif annotate:
            dy = 10 if i % 2 == 0 else -12
            t = ax.annotate(f"{float(c.frequency_hz):.4g} Hz", (c.re_F, level),
                            xytext=(0, dy), textcoords="offset points", ha="center",
                            va="bottom" if dy > 0 else "top", fontsize=fontsize, zorder=7)
            art["annotations"].append(t)
    return art


def locus_plot(response, crossings=None, ax=None, view="symlog", inset=True, title=None):
    """Plot a Tsypkin locus and mark its limit-cycle crossings (Fig. 9 analogue).

    Parameters
    ----------
    response : LocusResponse
        Locus to draw (``tsypkin_locus(...)``); ``response.level`` is the height
        ``-pi eps / (4 d)`` of the crossing line (0 without hysteresis).
    crossings : sequence, optional
        :class:`~castor_tsypkin.relay.crossings.LocusCrossing` objects, or any objects
        with ``omega`` [rad/s], ``frequency_hz`` [Hz], ``re_F`` and ``tsypkin_stable``,
        optionally ``valid`` (bool, e.g. simple and not sliding) and
        ``sliding_at_switch`` (bool).
    ax : matplotlib Axes, optional
        Axes to draw on; a new figure is created if omitted.
    view : {"symlog", "linear"}
        Symmetric-log axes (default) or plain linear axes clipped to the crossings.
    inset : bool
        Add a linear inset around the origin and the crossings nearest to it.
    title : str, optional
        Title; by default the system's name and the harmonics used.

    Returns
    -------
    PlotResult
        ``axes``: the main axes, then the inset if drawn.  ``artists``: ``locus``
        (Line2D), ``negative_axis``, ``level`` (or None), ``crossings`` (markers),
        ``annotations``, ``legend``, ``inset`` (Axes or None).  ``info``:
        ``linthresh`` (float, or None for the linear view).
    """
    import matplotlib.pyplot as plt

    if view not in ("symlog", "linear"):
        raise ValueError(f"view must be 'symlog' or 'linear', got {view!r}")
    crossings = list(crossings or [])
    crossings.sort(key=lambda c: float(c.omega))
    if ax is None:
        fig, ax = plt.subplots(figsize=(9.0, 6.5), layout="constrained")
    fig = ax.figure
    level = float(getattr(response, "level", 0.0))
    _, F = locus_segments(response)
    re, im = F.real, F.imag

    fin = np.isfinite(F)
    mag = np.abs(F[fin])
    cre = np.array([abs(float(c.re_F)) for c in crossings], float)
    # outer extent: enough to show the crossings and the bulk of the locus, but not the
    # excursions to infinity at the poles
    bulk = float(np.percentile(mag, 85)) if mag.size else 1.0
    lim = max(bulk, 3.0 * cre.max() if cre.size else 0.0, 4.0 * abs(level), 1e-12)
    lim = float(10.0 ** np.ceil(np.log10(lim)))

    art = _draw(ax, re, im, crossings, level, lim,
                annotate="vertical" if view == "symlog" else True, fontsize=8)
    linthresh = None
    if view == "symlog":
        linthresh = choose_linthresh(response, crossings)
        ax.set_xscale("symlog", linthresh=linthresh, linscale=0.5)
        ax.set_yscale("symlog", linthresh=linthresh, linscale=0.5)
        ax.set_xlim(-lim, lim)
        ax.set_ylim(-lim, lim)
        scale_note = f"symmetric-log axes, linear for |.| < {linthresh:g}"
    else:
        if cre.size:  # linear: frame the crossings, not the excursions to infinity
            lim = max(2.0 * float(cre.max()), 4.0 * abs(level))
        ax.set_xlim(-lim, 0.5 * lim)
        ax.set_ylim(-0.75 * lim, 0.75 * lim)
        scale_note = "linear axes"
    ax.set_xlabel(f"Re F  ({scale_note})")
    ax.set_ylabel("Im F")
    ax.grid(True, which="major", lw=0.4, alpha=0.6)

    system = getattr(response, "system", None)
    name = getattr(system, "name", "") or "relay loop"
    if title is None:
        title = f"Tsypkin locus: {name}\n{_harmonics_text(response.harmonics)}"
        w = np.asarray(response.omega, float)
        if w.size:
            title += (f", {w.min() / (2 * np.pi):.3g}\u2013{w.max() / (2 * np.pi):.3g} Hz")
    ax.set_title(title, fontsize=11)

    level_label = f"Im F = \u2212\u03c0\u03b5/(4d) = {level:.3g}"
    handles = _legend_handles(crossings, level_label, level != 0)
    art["legend"] = ax.legend(handles=handles, loc="upper left", fontsize=8, framealpha=0.9)

    art["inset"] = None
    if inset:
        art["inset"] = _inset(ax, re, im, crossings, level, cre, lim)
    axes = (ax,) if art["inset"] is None else (ax, art["inset"])
    return PlotResult(fig, axes, art, {"linthresh": linthresh})


def _inset(ax, re, im, crossings, level, cre, lim):
    """Linear zoom on the origin and the (up to three) crossings nearest to it."""
    if cre.size:
        near = np.sort(cre)[: min(3, cre.size)]
        half = 1.25 * float(near[-1])
    else:
        half = lim / 20.0
    half = max(half, 2.0 * abs(level), 1e-12)
    iax = ax.inset_axes([0.56, 0.06, 0.42, 0.36])
    close = [c for c in crossings if abs(float(c.re_F)) <= half]
    _draw(iax, re, im, close, level, half * 2, annotate=True, fontsize=7)
    iax.set_xlim(-half, 0.35 * half)
    iax.set_ylim(-0.6 * half, 0.6 * half)
    iax.tick_params(labelsize=7)
    iax.set_title("zoom near the origin (linear)", fontsize=8)
    iax.grid(True, lw=0.3, alpha=0.6)
    iax.set_facecolor("#fbfbfb")
    return iax
