r"""One-parameter continuation of the cycles of a relay loop with a dead time.

A delayed loop has no sliding and no Filippov orbits, so its branches are those of its
symmetric cycles: the solutions of the exact delayed Tsypkin condition
``Im F_tau(omega; p) = -pi eps / (4 d)`` (:func:`~.delay.exact_delayed_locus`), each point
built exactly (:func:`~.delay.build_delayed_cycle`: the time-domain half period, the
one-switch check and the Floquet multipliers of the return map with its pending
switches).

The continuation is in the natural parameter: on the grid of ``steps + 1`` values of the
range, each branch's next frequency is predicted by the secant of its last two points
and solved by Brent's method in the nearest bracket of a sign change (searched within
:data:`BRACKET_RTOL`, then twice and four times that, of the prediction); a step that
finds none is halved up to :data:`MAX_HALVINGS` times before the branch ends there
(``"lost"``: a fold, where the branch turns back, or the band's end).  Branches are
seeded at the crossings of the start and stop values and of ``census`` interior values,
and a seed on a branch already traced is dropped.

Changes along a branch are located by bisection on the parameter to 1e-10 of the
range: ``one_switch_loss`` where the cycle stops (or starts) being valid (one switch per
half period, the right switch direction), and a stability change where a multiplier
modulus crosses 1 (reported as ``stability_change``: only the moduli of the delayed
return map are computed, so the kind of the crossing, +1, -1 or a complex pair, is not
classified).
"""
from __future__ import annotations

import time

import numpy as np
from scipy.optimize import brentq

__all__ = ["continue_delayed", "BRACKET_RTOL", "MAX_HALVINGS"]

#: relative half-width of the first bracket around the predicted frequency
BRACKET_RTOL = 0.02
#: halvings of a step that found no crossing, before the branch ends
MAX_HALVINGS = 4
#: two points are the same cycle within this relative frequency difference
SAME_RTOL = 1e-6


def _g(rs, w):
    from .delay import exact_delayed_locus

    level = -np.pi * rs.hysteresis / (4.0 * rs.relay_height)
    F, sing = exact_delayed_locus(rs, np.atleast_1d(np.asarray(w, float)))
    return np.where(sing, np.nan, F.imag - level)


def _solve(rs, w_pred, band):
    """The crossing nearest ``w_pred`` [rad/s] inside ``band`` [rad/s], or ``None``."""
    lo_b, hi_b = band
    for width in (BRACKET_RTOL, 2 * BRACKET_RTOL, 4 * BRACKET_RTOL):
        lo, hi = max(lo_b, w_pred * (1 - width)), min(hi_b, w_pred * (1 + width))
        if not lo < hi:
            return None
        ws = np.linspace(lo, hi, 41)
        g = _g(rs, ws)
        ok = np.isfinite(g)
        idx = np.flatnonzero(ok[:-1] & ok[1:] & (np.sign(g[:-1]) * np.sign(g[1:]) < 0))
        if idx.size:
            i = idx[np.argmin(np.abs(0.5 * (ws[idx] + ws[idx + 1]) - w_pred))]
            return brentq(lambda w: float(_g(rs, w)[0]), ws[i], ws[i + 1], xtol=1e-300,
                          rtol=4 * np.finfo(float).eps, maxiter=200)
    return None


def _point(rs, w, p):
    """The exact delayed cycle at ``omega = w`` as a :class:`~.continuation.BranchPoint`."""
    from .continuation import BranchPoint
    from .crossings import LocusCrossing
    from .delay import build_delayed_cycle, delayed_bound, exact_delayed_locus

    dw = 1e-6 * w
    F, _ = exact_delayed_locus(rs, np.array([w, w - dw, w + dw]))
    re, slope = float(F[0].real), float((F[2].imag - F[1].imag) / (2 * dw))
    bound = float(delayed_bound(rs, w))
    cr = LocusCrossing(omega=w, frequency_hz=w / (2 * np.pi), period_s=2 * np.pi / w,
                       re_F=re, bound=bound, on_negative_real_axis=bool(re < 0), slope=slope,
                       tsypkin_stable=bool(slope > 0), harmonics="exact")
    lc = build_delayed_cycle(rs, cr)
    valid = bool(lc.valid and re < bound)
    mult = np.asarray(lc.multipliers if lc.multipliers is not None else [], float)
    return BranchPoint(value=float(p), frequency_hz=lc.frequency_hz,
                       amplitude_output=lc.amplitude_output, amplitude_deg=None, mean_deg=None,
                       sliding_percent=0.0, multipliers=mult,
                       stable=bool(valid and lc.orbitally_stable), valid=valid,
                       u=np.array([w]), period_s=lc.period_s, system=rs, cycle=lc)


def _trace(family, grid, k0, w0, band, direction):
    """Points from grid index ``k0`` (frequency ``w0``) towards ``direction``; returns
    ``(points, status)``."""
    pts = []
    ws = [w0]
    ps = [grid[k0]]
    k = k0
    while 0 <= k + direction < grid.size:
        target = grid[k + direction]
        p_prev = ps[-1]
        step = target - p_prev
        for attempt in range(MAX_HALVINGS + 1):
            p = target if attempt == 0 else p_prev + step     # the grid value exactly
            if len(ws) >= 2 and ps[-1] != ps[-2]:
                w_pred = ws[-1] + (ws[-1] - ws[-2]) * (p - ps[-1]) / (ps[-1] - ps[-2])
            else:
                w_pred = ws[-1]
            try:
                rs = family(p)
                w = _solve(rs, max(w_pred, 1e-300), band)
            except ValueError:
                w = None
            if w is not None:
                break
            step /= 2
        else:
            return pts, "lost"
        pts.append(_point(rs, w, p))
        ws.append(w)
        ps.append(p)
        if p == target:
            k += direction
    return pts, "end"


def _on_branch(branches, p, w):
    for br in branches:
        for q in br.points:
            if q.value == p and abs(q.u[0] / w - 1) <= SAME_RTOL * 10:
                return True
    return False


def _locate(family, a, b, key, band):
    """Bisection on the parameter between points ``a``, ``b`` of a branch where
    ``key(point)`` differs; returns the point at the change (to 1e-10 of the step)."""
    lo, hi = a, b
    for _ in range(40):
        if abs(hi.value - lo.value) <= 1e-10 * max(abs(b.value - a.value), 1e-300):
            break
        p = 0.5 * (lo.value + hi.value)
        w_pred = 0.5 * (lo.u[0] + hi.u[0])
        try:
            rs = family(p)
            w = _solve(rs, w_pred, band)
        except ValueError:
            w = None
        if w is None:
            break
        mid = _point(rs, w, p)
        if key(mid) == key(lo):
            lo = mid
        else:
            hi = mid
    return hi


def continue_delayed(family, span, *, band_hz=None, steps=100, census=4, name="p", unit="",
                     label=""):
    """Trace every symmetric cycle of a family of delayed relay loops over ``span``.

    Parameters
    ----------
    family : callable
        ``value -> RelaySystem`` with a delay ``> 0``.
    span : (float, float)
        Start and stop values.
    band_hz : (float, float), optional
        Band of the crossings [Hz]; default :func:`~.delay.delayed_default_band` of the
        start system.
    steps : int, default 100
        Intervals of the parameter grid.
    census : int, default 4
        Interior values where crossings are searched for new branches.
    name, unit, label : str
        For the report.

    Returns
    -------
    BifurcationDiagram
    """
    from .continuation import Bifurcation, BifurcationDiagram, Branch
    from .crossings import check_band
    from .delay import delayed_crossings, delayed_default_band

    t0 = time.perf_counter()
    p0, p1 = (float(v) for v in span)
    rs0 = family(p0)
    band = check_band(band_hz if band_hz is not None else delayed_default_band(rs0))
    wband = (2 * np.pi * band[0], 2 * np.pi * band[1])
    grid = np.linspace(p0, p1, int(steps) + 1)
    seeds = sorted({0, grid.size - 1} | {int(round(i * (grid.size - 1) / (census + 1)))
                                        for i in range(1, census + 1)})
    branches, notes, bifs = [], [], []
    for k in seeds:
        p = grid[k]
        try:
            crossings = delayed_crossings(family(p), band)
        except ValueError as exc:
            notes.append(f"census at {name} = {p:g}: {exc}")
            continue
        for cr in crossings:
            if _on_branch(branches, p, cr.omega):
                continue
            seed = _point(family(p), cr.omega, p)
            fwd, st_f = _trace(family, grid, k, cr.omega, wband, +1)
            bwd, st_b = _trace(family, grid, k, cr.omega, wband, -1)
            pts = bwd[::-1] + [seed] + fwd
            branches.append(Branch(kind="symmetric_cycle", points=pts, status=[st_b, st_f],
                                   origin="census"))
    for i, br in enumerate(branches):
        for a, b in zip(br.points[:-1], br.points[1:]):
            for kind, key in (("one_switch_loss", lambda q: q.valid),
                              ("stability_change", lambda q: q.stable)):
                if key(a) != key(b) and (kind == "one_switch_loss" or (a.valid and b.valid)):
                    at = _locate(family, a, b, key, wband)
                    bifs.append(Bifurcation(type=kind, value=at.value, branch=i,
                                            frequency_hz=at.frequency_hz, amplitude_deg=None,
                                            amplitude_output=at.amplitude_output,
                                            detail="" if kind == "one_switch_loss" else
                                            "a multiplier modulus crosses 1"))
    notes.append("delayed loop: branches of the exact delayed cycles in the natural "
                 "parameter (no sliding, no Filippov orbits); a stability change is located "
                 "but its kind (+1, -1, complex pair) is not classified")
    bifs.sort(key=lambda b: (b.branch, b.value))
    return BifurcationDiagram(name=name, span=(p0, p1), branches=branches, bifurcations=bifs,
                              castor=False, unit=unit, label=label,
                              elapsed_s=time.perf_counter() - t0, notes=notes)

