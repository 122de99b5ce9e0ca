"""Helpers shared by the benchmarks: a wall-clock timer, and the scipy baseline.

The baseline is a Filippov simulation with ``solve_ivp``.  It uses terminal events on
the switching surface and on the sliding-exit conditions, and it restarts at every
event.  It is the same baseline for the ``predict`` and the ``simulate`` benchmarks.
"""
from __future__ import annotations

import time

import numpy as np

__all__ = ["timeit", "solve_ivp_filippov"]


def timeit(fn, repeats):
    """(median, min) wall time [s] of ``fn()`` over ``repeats`` runs, after one warm-up."""
    fn()
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts)), float(np.min(ts))


def solve_ivp_filippov(sysm, x0, t_end, rtol=1e-10, atol=1e-12, max_step=1e-3,
                       method="DOP853", dense_output=False):
    """Filippov run with ``solve_ivp`` and terminal events, restarted at each event.

    Returns
    -------
    x_end : ndarray
        State at ``t_end``.
    events : list of (float, str)
        ``(time [s], kind)``: ``"switch"``, ``"enter_sliding"`` or ``"exit_sliding"``.
    pieces : list of (t0, t1, OdeSolution or None)
        One per integration stretch; the dense solution only with ``dense_output``.
    """
    from scipy.integrate import solve_ivp

    A, B, C, d = sysm.A, sysm.B, sysm.C, sysm.relay_height
    CB = float(C @ B)
    CA = C @ A
    S = A - np.outer(B, CA) / CB
    t, x = 0.0, np.array(x0, dtype=float)
    y = C @ x
    mode = 1 if y > 0 else (-1 if y < 0 else 0)
    pieces, events = [], []
    while t < t_end:
        if mode == 0:
            def rhs(tt, xx):
                return S @ xx

            def up(tt, xx):
                return d * CB - CA @ xx

            def dn(tt, xx):
                return d * CB + CA @ xx

            up.terminal = dn.terminal = True
            up.direction = dn.direction = -1
            evs = [up, dn]
        else:
            def rhs(tt, xx, r=mode):
                return A @ xx - r * d * B

            def sw(tt, xx):
                return C @ xx

            sw.terminal = True
            sw.direction = -mode
            evs = [sw]
        sol = solve_ivp(rhs, (t, t_end), x, method=method, rtol=rtol, atol=atol,
                        max_step=max_step, events=evs, dense_output=dense_output)
        hit = [(te[0], k) for k, te in enumerate(sol.t_events) if te.size]
        if not hit:
            pieces.append((t, t_end, sol.sol))
            return sol.y[:, -1], events, pieces
        te, k = min(hit)
        xe = sol.y_events[k][0]
        pieces.append((t, te, sol.sol))
        if mode == 0:
            events.append((te, "exit_sliding"))
            mode = 1 if k == 0 else -1
        elif abs(CA @ xe) < d * CB:
            events.append((te, "enter_sliding"))
            mode = 0
            xe = xe - B * (C @ xe) / CB   # project onto the surface
        else:
            events.append((te, "switch"))
            mode = -mode
        t, x = te, xe
    return x, events, pieces
