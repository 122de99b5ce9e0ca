r"""Design maps of case 5 (production practice): does a wobble exist, and how large is it.

Two planes, both computed with :func:`~castor_tsypkin.studies.sweep.sweep` and
``what="orbits"`` (the Filippov orbit is needed: in this undamped model the Tsypkin
cycle does not depend on ``v``; the sliding-aware orbit does):

* ``(k, v)``: lateral stiffness [N/m] (log axis) against forward speed [m/s];
* ``(alpha, t')``: rake angle [deg] against perpendicular trail [m], the trail set
  through the offset ``s = (r_w + r_t) sin(alpha) - t'`` (eq. 6).

:func:`stiffness_summary` turns the (k, v) map into the numbers the report quotes: per
speed, the amplitude at the paper's k = 1e4, 1e5 and at the stiffest k, the stiffness
above which no oscillation is left, and the reduction factor for a five times stiffer
fork (the paper's leading-link fork).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .sweep import sweep

__all__ = ["DesignMap", "kv_map", "alpha_trail_map", "stiffness_summary", "MAP_GRIDS",
           "bifurcation_curves", "CURVE_TYPES"]

#: (full, quick) grid sizes of the two maps
MAP_GRIDS = {"kv": ((14, 8), (5, 4)), "alpha_t": ((9, 8), (4, 4))}


@dataclass(eq=False)
class DesignMap:
    """A 2-D design map.

    Attributes
    ----------
    name : str
        ``"kv"`` or ``"alpha_t"``.
    result : SweepResult
        The sweep (``what="orbits"``) over the two axes.
    title : str
    """

    name: str
    result: object
    title: str


def kv_map(quick=False, executor=None, progress=None, base_case=5):
    """Oscillation and amplitude of case 5 over stiffness ``k`` and speed ``v``.

    Parameters
    ----------
    quick : bool
        A reduced grid.
    executor : concurrent.futures.Executor, optional
        Runs the sweep's chunks (default: serial).
    progress : None, True or callable(done, total), optional
        The sweep's progress report (:func:`~castor_tsypkin.studies.sweep.sweep`):
        ``True`` prints progress lines on stderr.
    base_case : int
        The paper case the map varies.

    Returns
    -------
    DesignMap
    """
    from ..castor import paper_case

    nk, nv = MAP_GRIDS["kv"][1 if quick else 0]
    ks = np.geomspace(1e4, 1e6, nk)
    vs = np.linspace(5.0, 40.0, nv)
    res = sweep(paper_case(base_case), {"k": ks, "v": vs}, what="orbits",
                executor="serial" if executor is None else executor, chunk_size=2,
                progress=progress)
    return DesignMap("kv", res, f"case {base_case}: lateral stiffness k vs speed v")


def alpha_trail_map(quick=False, executor=None, progress=None, base_case=5):
    """Oscillation and amplitude of case 5 over rake ``alpha`` and trail ``t'``.

    Parameters
    ----------
    quick : bool
        A reduced grid.
    executor : concurrent.futures.Executor, optional
        Runs the sweep's chunks (default: serial).
    progress : None, True or callable(done, total), optional
        The sweep's progress report (:func:`~castor_tsypkin.studies.sweep.sweep`):
        ``True`` prints progress lines on stderr.
    base_case : int
        The paper case the map varies.

    Returns
    -------
    DesignMap
    """
    from ..castor import paper_case

    na, nt = MAP_GRIDS["alpha_t"][1 if quick else 0]
    alphas = np.linspace(5.0, 30.0, na)
    tps = np.linspace(0.04, 0.20, nt)
    res = sweep(paper_case(base_case), {"alpha_deg": alphas, "t_prime_via_s": tps},
                what="orbits", executor="serial" if executor is None else executor,
                chunk_size=2, progress=progress)
    return DesignMap("alpha_t", res, f"case {base_case}: rake angle alpha vs trail t'")


def stiffness_summary(kv: DesignMap) -> dict:
    """What the (k, v) map says about lateral stiffness.

    Parameters
    ----------
    kv : DesignMap
        The map of :func:`kv_map`.

    Returns
    -------
    dict
        ``k`` (N/m), ``v`` (m/s), ``amplitude_deg`` (k x v, NaN where no oscillation),
        ``cure_k`` (per speed: smallest k on the grid from which on no oscillation is
        left, NaN if it persists to the stiffest k), ``ratio_5x`` (per speed: amplitude
        at the grid k nearest 5e5 divided by that at 1e5 -- the five times stiffer fork),
        and ``text``, a paragraph with the numbers.
    """
    r = kv.result
    ks, vs = r.axes["k"], r.axes["v"]
    amp = np.where(r.has_oscillation, r.amplitude_deg, np.nan)
    cure = np.full(vs.size, np.nan)
    for j in range(vs.size):
        osc = r.has_oscillation[:, j]
        for i in range(ks.size):
            if not np.any(osc[i:]):
                cure[j] = ks[i]
                break
    i1 = int(np.argmin(np.abs(np.log(ks / 1e5))))
    i5 = int(np.argmin(np.abs(np.log(ks / 5e5))))
    i0 = 0
    ratio = amp[i5] / amp[i1]
    lines = []
    for j, v in enumerate(vs):
        a0, a1, a5, aN = amp[i0, j], amp[i1, j], amp[i5, j], amp[-1, j]
        lines.append(
            f"v = {v:.3g} m/s: {_deg(a0)} at k = {ks[i0]:.3g}, {_deg(a1)} at k = "
            f"{ks[i1]:.3g}, {_deg(a5)} at k = {ks[i5]:.3g} N/m (x{ks[i5] / ks[i1]:.2g} stiffer: "
            f"ratio {_f(ratio[j], 'n/a')}), {_deg(aN)} at k = {ks[-1]:.3g}; "
            + (f"no oscillation from k = {cure[j]:.3g} N/m" if np.isfinite(cure[j])
               else "an oscillation persists up to the stiffest k"))
    none_low = int(np.sum(~r.has_oscillation[0]))
    text = ("Per speed (theta amplitude; 'none' = no stable small-angle oscillation "
            "predicted): " + "; ".join(lines) + ". "
            + (f"At the softest k the map shows no bounded oscillation at {none_low} of "
               f"{vs.size} speeds (amplitude beyond the 30 deg small-angle limit or no "
               f"stable orbit). " if none_low else ""))
    return {"k": ks, "v": vs, "amplitude_deg": amp, "cure_k": cure, "ratio_5x": ratio,
            "i_1e5": i1, "i_5e5": i5, "text": text}


def _f(x, missing="none"):
    return missing if not np.isfinite(x) else f"{x:.3g}"


def _deg(x):
    return "none" if not np.isfinite(x) else f"{x:.3g} deg"


#: bifurcations marked on a design map: where an oscillation changes stability
CURVE_TYPES = ("pitchfork", "fold", "period_doubling", "neimark_sacker")


def _row_points(base, row, rv, along, span, steps, census, types, doubling):
    """``[(type, row value, value)]``: the bifurcations of ``types`` of one row of a
    map, on branches that are stable somewhere (module level: it runs in workers)."""
    from dataclasses import replace

    from .continuation import continuation
    from .sweep import point_changes

    base = replace(base, **point_changes(base, {row: float(rv)}))
    # the sliding-segment changes are not curves of the map: not located
    d = continuation(base, along, span, steps=steps, census=census, doubling=doubling,
                     segments=False)
    return [(b.type, float(rv), float(b.value)) for b in d.bifurcations
            if b.type in types and b.branch >= 0
            and any(p.stable for p in d.branches[b.branch].points)]


def bifurcation_curves(dm: DesignMap, along=None, steps=40, types=CURVE_TYPES, census=2,
                       doubling=True, executor=None):
    """The bifurcation curves of a two-parameter map, row by row.

    For every value of one axis (a *row*) a one-parameter continuation
    (:func:`~castor_tsypkin.studies.continuation.continuation`) runs along the other
    axis, ``along`` (default the map's second axis), over the map's range; the
    bifurcations of ``types`` it locates on branches that carry a stable oscillation
    somewhere are collected.  ``steps`` and ``census`` are passed to the continuation
    (a coarse ``steps`` only spaces the points: each bifurcation is still located to
    1e-8); with ``doubling=False`` no orbit of twice the period is followed from a
    period doubling (its location is still collected, the cascade's are not).  With an
    ``executor`` (a process pool) the rows run in parallel, with the same result.

    Returns
    -------
    dict
        ``{"row": name, "along": name, "points": {type: [(row value, value), ...]}}``;
        a curve is the set of points of one type (a row may contribute several), in
        the order of the rows.

    Parameters
    ----------
    dm : DesignMap
        The map (its grid gives the rows and the range of ``along``).
    along : str, optional
        The axis continued along (default: the map's second axis).
    steps : int
        Continuation steps per row.
    types : tuple of str
        The bifurcation types collected.
    census : int
        Census values inside the range where new branches are looked for.
    doubling : bool
        Follow the orbits of twice the period born at period doublings.
    executor : concurrent.futures.Executor, optional
        Runs the rows in parallel (default: one after the other).
    """
    r = dm.result
    names = r.names
    along = along or names[1]
    if along not in names:
        raise ValueError(f"along must be one of the map's axes {names}, got {along!r}")
    row = names[0] if along == names[1] else names[1]
    vals = np.asarray(r.axes[along], float)
    span = (float(vals.min()), float(vals.max()))
    rows = [float(rv) for rv in np.asarray(r.axes[row], float)]
    args = [(r.base, row, rv, along, span, steps, census, tuple(types), doubling)
            for rv in rows]
    if executor is None:
        found = [_row_points(*a) for a in args]
    else:
        found = list(executor.map(_row_points, *zip(*args)))
    out = {t: [] for t in types}
    for pts in found:
        for kind, rv, value in pts:
            out[kind].append((rv, value))
    return {"row": row, "along": along, "points": out}
