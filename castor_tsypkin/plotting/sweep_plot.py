"""Plot of a :class:`~castor_tsypkin.studies.sweep.SweepResult`.

* 1-D sweep: theta amplitude [deg] (left axis) and frequency [Hz] (right axis) against
  the parameter; points without an oscillation are marked on the axis as crosses.
* 2-D sweep: a map of the amplitude (colour), with the points without an oscillation
  hatched on grey; axes labelled with units (log axis when the values are geometric).

Nothing here calls ``plt.show()``.
"""
from __future__ import annotations

import numpy as np

from ..studies.sweep import AXIS_UNITS
from ._result import PlotResult

__all__ = ["sweep_plot", "axis_label"]

_LABELS = {
    "k": "lateral stiffness k", "v": "forward speed v", "alpha_deg": "rake angle alpha",
    "alpha_const_trail": "rake angle alpha (t' constant)", "t_prime": "trail t'",
    "t_prime_m": "trail t'", "t_prime_via_s": "trail t' (via offset s)", "mu": "friction mu",
    "R": "wheel load R", "g": "gravity g", "h": "fork c.g. offset h", "I_s": "fork inertia I_s",
    "I_wo": "wheel inertia I_wo", "M_w": "wheel mass M_w", "M_s": "fork mass M_s",
    "M_w_with_I_wo": "wheel mass M_w (I_wo scaled)", "s": "offset s", "rw_plus_rt": "r_w + r_t",
}


def axis_label(name) -> str:
    """Readable axis label with unit, e.g. ``"lateral stiffness k [N/m]"``.

    Parameters
    ----------
    name : str
        A sweep axis name.

    Returns
    -------
    str

    Examples
    --------
    >>> axis_label("k")
    'lateral stiffness k [N/m]'
    """
    return f"{_LABELS.get(name, name)} [{AXIS_UNITS.get(name, '-')}]"


def _is_log(vals):
    vals = np.asarray(vals, float)
    if vals.size < 3 or np.any(vals <= 0):
        return False
    r = vals[1:] / vals[:-1]
    return bool(np.allclose(r, r[0], rtol=1e-6) and abs(r[0] - 1) > 1e-3
                and not np.allclose(np.diff(vals), np.diff(vals)[0], rtol=1e-6))


def sweep_plot(result, ax=None, quantity="amplitude_deg", title=None, cmap="viridis"):
    """Draw a sweep.

    Parameters
    ----------
    result : SweepResult
    ax : matplotlib Axes, optional
        Created (with a new figure) when omitted.
    quantity : str
        2-D maps: the array shown in colour (``"amplitude_deg"`` or ``"frequency_hz"``).
    title : str, optional
        Default: the base castor's name and what was computed.
    cmap : str
        Colour map of 2-D maps.

    Returns
    -------
    PlotResult
        1-D: ``axes`` ``(ax, twin)``, ``artists`` ``{"amplitude", "frequency", "none"}``
        (Line2D; ``none`` marks the points without oscillation, or is None).  2-D:
        ``axes`` ``(ax, colour-bar axes)``, ``artists`` ``{"mesh", "colorbar", "hatch"}``
        (``hatch``: the markers of the points without oscillation, or None).
    """
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(8, 5))
    names = result.names
    what = {"predict": "exact Tsypkin prediction", "orbits": "prediction with sliding orbits",
            "simulate": "Filippov simulation"}[result.what]
    if title is None:
        title = f"{result.base.name or 'castor'}: {what}"
    if len(names) == 1:
        x = result.axes[names[0]]
        osc = result.has_oscillation
        a = np.where(osc, result.amplitude_deg, np.nan)
        f = np.where(osc, result.frequency_hz, np.nan)
        la, = ax.plot(x, a, "o-", color="tab:blue", label="theta amplitude [deg]")
        ax2 = ax.twinx()
        lf, = ax2.plot(x, f, "s--", color="tab:red", label="frequency [Hz]")
        none = ax.plot(x[~osc], np.zeros((~osc).sum()), "kx", ms=9,
                       label="no oscillation")[0] if np.any(~osc) else None
        ax.set_xlabel(axis_label(names[0]))
        ax.set_ylabel("theta amplitude [deg]", color="tab:blue")
        ax2.set_ylabel("frequency [Hz]", color="tab:red")
        if _is_log(x):
            ax.set_xscale("log")
        ax.set_ylim(bottom=0)
        handles = [la, lf] + ([none] if none is not None else [])
        ax.legend(handles=handles, loc="best", fontsize=9)
        ax.set_title(title)
        ax.grid(True, alpha=0.3)
        return PlotResult(ax.figure, (ax, ax2), {"amplitude": la, "frequency": lf,
                                                 "none": none})
    if len(names) != 2:
        raise ValueError(f"sweep_plot draws 1-D and 2-D sweeps, got {len(names)} axes")
    xn, yn = names
    x, y = result.axes[xn], result.axes[yn]
    Z = np.where(result.has_oscillation, getattr(result, quantity), np.nan).T
    ax.set_facecolor("0.85")
    mesh = ax.pcolormesh(x, y, np.ma.masked_invalid(Z), shading="nearest", cmap=cmap)
    none = ~result.has_oscillation.T
    hatch = None
    if np.any(none):
        Xc, Yc = np.meshgrid(x, y)
        hatch = ax.plot(Xc[none], Yc[none], "x", color="0.35", ms=8,
                        label="no stable oscillation predicted (|theta| <= 30 deg)")[0]
        ax.legend(loc="upper left", fontsize=8, framealpha=0.8)
    cb = ax.figure.colorbar(mesh, ax=ax)
    cb.set_label({"amplitude_deg": "theta amplitude [deg]",
                  "frequency_hz": "frequency [Hz]"}.get(quantity, quantity))
    ax.set_xlabel(axis_label(xn))
    ax.set_ylabel(axis_label(yn))
    if _is_log(x):
        ax.set_xscale("log")
    if _is_log(y):
        ax.set_yscale("log")
    ax.set_title(title + "\n(grey with x: no stable small-angle oscillation predicted)")
    return PlotResult(ax.figure, (ax, cb.ax), {"mesh": mesh, "colorbar": cb, "hatch": hatch})
