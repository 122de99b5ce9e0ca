"""The one compiled driver of the event-exact flow: every job Python asks of the flow
kernels goes through :func:`_flow_job`, selected by a job flag, with a fixed layout of
arguments and results.

Why one driver: numba links the machine code of every function a compiled function
calls into that function's own module and optimises the whole module again, so each
separate entry point that runs the event loop (the ``advance`` loop, Newton on the
return map, the follow loop) used to optimise and emit the segment code of
:func:`.events._segment` once more: ~60 % of the first ``predict`` after installing.
Here the job bodies (:func:`.events._advance`, :func:`.maps._newton_orbit`,
:func:`.maps._follow_steps`, :func:`.maps._stats`, :func:`.maps._peak_y`) are inlined into
the one driver and the segment code is linked into it once.

The Python functions below are the flow's entry points (they keep the signatures the
flow, :mod:`..filippov` and :mod:`..returnmap`, call): each packs its arguments into the
driver's layout and unpacks the results.

Layout
------
``_flow_job(job, x, mode0, want, fs, ints, fv, iv1, iv2, iv3, A, B, mode_data,
guard_data, loop_data)``: ``fs`` four floats and ``ints`` four integers (tuples), ``x``
and ``fv`` float vectors, ``iv1..3`` integer vectors, ``A`` and ``B`` float matrices,
and the packs of :func:`.packs.kernel_packs`.  It returns ``(status, oi, of, OA, OB,
n_seg, modes, t0s, t1s, X0, X1, ends, nexts)``: a status, an integer and a float vector,
two float matrices and the segment arrays of the last run (empty for the jobs that run
no flow).
"""
from __future__ import annotations

import numpy as np

from .events import _advance
from .jit import _inline, _njit, first_use
from .linalg import _dot, _maxabs
from .maps import (
    FOLLOW_CAP,
    NEWTON_OK,
    _follow_update,
    _limit_rows,
    _newton_update,
    _peak_y,
    _seg_jacobian,
    _stats,
    _with_ks,
)
from .packs import _named

__all__ = ["advance_compiled", "end_of_run_compiled", "newton_orbit_compiled",
           "follow_steps", "stats_compiled", "seg_jacobian_compiled", "peak_y_compiled",
           "JOBS"]

#: the jobs of :func:`_flow_job`
JOB_ADVANCE, JOB_NEWTON, JOB_FOLLOW, JOB_STATS, JOB_JACOBIAN, JOB_PEAK = range(6)
JOBS = ("advance", "newton", "follow", "stats", "jacobian", "peak")

# placeholders of the arguments a job does not use (writable: numba compiles another
# specialisation for read-only arrays)
_F1 = np.zeros(0)
_F2 = np.zeros((0, 0))
_I1 = np.zeros(0, dtype=np.int64)


@_inline
def _no_run(n):
    """The segment arrays of a job that runs no flow."""
    return (0, np.zeros(0, dtype=np.int64), np.zeros(0), np.zeros(0), np.zeros((0, n)),
            np.zeros((0, n)), np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64))


@_njit
def _flow_job(job, x, mode0, want, fs, ints, fv, iv1, iv2, iv3, A, B, mode_data,
              guard_data, loop_data):
    mp, gp, lp = _named(mode_data, guard_data, loop_data)
    n = x.size
    # ---- the jobs that run the flow: one advance loop below, each pass one run.  They
    # come first: numba types the calls in source order, and the segment code, which
    # ``warmup`` compiles here, before the segment Jacobians its helper compiles
    if job <= JOB_FOLLOW:
        newton = job == JOB_NEWTON
        follow = job == JOB_FOLLOW
        # where the next run starts (the advance job's run leaves its start as it is)
        xw = x if job == JOB_ADVANCE else x.copy()
        mode = mode0
        t_run = fs[1] if newton else fs[0]
        cap = ints[0] if job == JOB_ADVANCE else -1
        keep = (ints[1] != 0) if job == JOB_ADVANCE else newton
        # Newton on the return map (see ``returnmap.ReturnMap.newton``): the section level,
        # the symmetry, the tolerance, the section normal fv and the sliding projection A
        level, rtol, symmetric, max_iter = fs[0], fs[2], ints[0] != 0, ints[1]
        scale = max(_maxabs(xw, n), 1e-300)
        nn = _dot(fv, fv, n) if newton else 1.0
        sgn = -1.0 if symmetric else 1.0
        if newton:                    # the scratch of the jobs, only where they run
            Mb = np.zeros((n + 1, n + 1))
            rhs = np.zeros((n + 1, 1))
            J = np.eye(n)
        res = np.inf
        it = 0
        # the follow loop (see ``returnmap.ReturnMap.iterate``): its settings and its state
        # fv = [prev, r_old, r_last, n_r, last_try, t_done, t_cap], known orbits A, iv1
        limit_from_x = follow and ints[0] != 0
        f_scale, newton_below, need_marks = fs[1], fs[2], ints[1] != 0
        if follow:
            Px = np.zeros(n)
            xs = np.zeros(n)
        kk = gp.F3.copy() if limit_from_x else gp.F3
        guards = _with_ks(gp, kk)
        m1 = mode
        t1 = 0.0
        status = FOLLOW_CAP if follow else NEWTON_OK
        while True:
            if follow:
                if not fv[5] < fv[6]:           # the time done against the budget
                    status = FOLLOW_CAP
                    break
                if limit_from_x:
                    _limit_rows(kk, guards.I4, guards.ngs, xw, n)
            it += 1
            seg = _advance(xw, mode, t_run, mp, guards, lp, cap, keep)
            if job == JOB_ADVANCE:
                oi = np.zeros(1, dtype=np.int64)
                of = np.zeros(1)
                oi[0] = seg[8]
                of[0] = seg[9]
                return (0, oi, of, np.zeros((0, 0)), np.zeros((0, 0)), seg[0], seg[1], seg[2],
                        seg[3], seg[4], seg[5], seg[6], seg[7])
            if newton:
                status, last_end, bad_i, bad_v, res = _newton_update(
                    seg, xw, J, Mb, rhs, fv, A, want, it, level, rtol, max_iter, sgn, scale,
                    nn, res, mp, lp)
                if status >= 0:
                    oi = np.zeros(3, dtype=np.int64)
                    oi[0] = it
                    oi[1] = last_end
                    oi[2] = bad_i
                    of = np.zeros(n + 2)
                    for i in range(n):
                        of[i] = xw[i]
                    of[n] = res
                    of[n + 1] = bad_v
                    return (status, oi, of, J, np.zeros((0, 0)), seg[0], seg[1], seg[2],
                            seg[3], seg[4], seg[5], seg[6], seg[7])
                continue
            # ---- follow: one return of the map, then the period's bookkeeping
            status, m1, t1 = _follow_update(seg, xw, Px, xs, fv, f_scale, newton_below,
                                            need_marks, A, iv1)
            if status >= 0:
                break
            mode = m1
        # the follow job's end (its state is in fv)
        oi = np.zeros(2, dtype=np.int64)
        oi[0] = mode
        oi[1] = m1
        of = np.zeros(2 * n + 1)
        for i in range(n):
            of[i] = xw[i]
            of[n + i] = Px[i]
        of[2 * n] = t1
        r = _no_run(n)
        return (status, oi, of, np.zeros((0, 0)), np.zeros((0, 0)), r[0], r[1], r[2], r[3], r[4],
                r[5], r[6], r[7])
    # ---- the jobs that run no flow
    if job == JOB_STATS:
        best_max, best_min, integral = _stats(iv1, fv, A, mp, B, fs[0])
        nr = best_max.size
        OA = np.zeros((2, nr))
        for j in range(nr):
            OA[0, j] = best_max[j]
            OA[1, j] = best_min[j]
        r = _no_run(A.shape[1])
        return (0, np.zeros(0, dtype=np.int64), integral, OA, np.zeros((0, 0)), r[0], r[1],
                r[2], r[3], r[4], r[5], r[6], r[7])
    if job == JOB_JACOBIAN:
        J, status = _seg_jacobian(iv1, fv, A, iv2, iv3, x, ints[0] != 0, B, mp, lp.V3[1],
                                  lp.V3[0])
        r = _no_run(n)
        return (status, np.zeros(0, dtype=np.int64), np.zeros(0), J, np.zeros((0, 0)), r[0],
                r[1], r[2], r[3], r[4], r[5], r[6], r[7])
    # JOB_PEAK
    of = np.zeros(1)
    of[0] = _peak_y(iv1, fv, A, mp.stacks, mp.augs, mp.dt, x)
    r = _no_run(n)
    return (0, np.zeros(0, dtype=np.int64), of, np.zeros((0, 0)), np.zeros((0, 0)), r[0], r[1],
            r[2], r[3], r[4], r[5], r[6], r[7])


def _writable(a, dtype=float):
    """``a`` as a C-contiguous writable array of ``dtype`` (a copy only where needed)."""
    a = np.ascontiguousarray(a, dtype=dtype)
    return a if a.flags.writeable else a.copy()


# ---------------------------------------------------------------- the entry points
def advance_compiled(x0, mode0, t_end, packs, max_events):
    """The ``advance`` loop: ``(n_seg, modes, t0s, t1s, X0, X1, ends, nexts, bad_i,
    bad_v)`` of the segments it produced (:func:`.events._advance`)."""
    first_use()
    out = _flow_job(JOB_ADVANCE, _writable(x0), int(mode0), 0,
                    (float(t_end), 0.0, 0.0, 0.0),
                    (int(max_events) if max_events is not None else -1, 1, 0, 0),
                    _F1, _I1, _I1, _I1, _F2, _F2, *packs)
    return out[5:] + (int(out[1][0]), float(out[2][0]))


def end_of_run_compiled(x0, mode0, t_end, packs):
    """The end of the ``advance`` loop (no event limit) without its segments: ``(x1,
    mode, t1, end, bad_i, bad_v)`` of the last segment."""
    first_use()
    out = _flow_job(JOB_ADVANCE, _writable(x0), int(mode0), 0,
                    (float(t_end), 0.0, 0.0, 0.0), (-1, 0, 0, 0),
                    _F1, _I1, _I1, _I1, _F2, _F2, *packs)
    return out[10][0], out[6][0], out[8][0], out[11][0], int(out[1][0]), float(out[2][0])


def newton_orbit_compiled(x0, mode0, want, level, symmetric, t_max, max_iter, rtol,
                          normal, packs, Pproj):
    """Newton on the exact return map (:func:`.maps._newton_orbit`): ``(status, x, J, it,
    res, last_end, bad_i, bad_v, segments)``, ``segments`` the arrays of the last map's
    ``advance`` (as :func:`advance_compiled`)."""
    first_use()
    x = np.array(x0, dtype=float)
    n = x.size
    out = _flow_job(JOB_NEWTON, x, int(mode0), int(want),
                    (float(level), float(t_max), float(rtol), 0.0),
                    (int(bool(symmetric)), int(max_iter), 0, 0),
                    np.array(normal, dtype=float), _I1, _I1, _I1, _writable(Pproj), _F2,
                    *packs)
    status, oi, of, J = out[:4]
    return (int(status), of[:n].copy(), J, int(oi[0]), float(of[n]), int(oi[1]),
            int(oi[2]), float(of[n + 1]), out[5:])


def follow_steps(x0, mode0, t_ret, packs, limit_from_x, scale, newton_below, need_marks,
                 marks_x, marks_mode, state):
    """The follow loop (:func:`.maps._follow_steps`).

    ``state``: float array ``[prev, r_old, r_last, n_r, last_try, t_done, t_cap]`` of the
    follow loop (the last move, the last two move ratios and how many of them there are,
    the move at the last Newton try, the time done and the budget [s]), updated in
    place.  Returns ``(status, x, Px, mode, mode_P, t_run)``: the ``FOLLOW_*`` status,
    the iterate and its mode, and (``FOLLOW_DECIDE``) its image ``Px`` on the section,
    the mode there and the time to it [s].
    """
    first_use()
    x = np.array(x0, dtype=float)
    n = x.size
    out = _flow_job(JOB_FOLLOW, x, int(mode0), 0,
                    (float(t_ret), float(scale), float(newton_below), 0.0),
                    (int(bool(limit_from_x)), int(bool(need_marks)), 0, 0),
                    state, _writable(marks_mode, np.int64), _I1, _I1,
                    _writable(marks_x).reshape(-1, n), _F2, *packs)
    status, oi, of = out[:3]
    return int(status), of[:n].copy(), of[n:2 * n].copy(), int(oi[0]), int(oi[1]), float(of[2 * n])


def stats_compiled(mode_idx, taus, x0s, packs, rows, rho):
    """Extremes of every row of ``rows`` and the time integral of the state over a chain
    of segments (:func:`.maps._stats`): ``(best_max, best_min, integral)``."""
    first_use()
    x0s = _writable(x0s)
    out = _flow_job(JOB_STATS, np.zeros(x0s.shape[1]), 0, 0, (float(rho), 0.0, 0.0, 0.0),
                    (0, 0, 0, 0), _writable(taus), _writable(mode_idx, np.int64), _I1, _I1,
                    x0s, _writable(rows), *packs)
    OA = out[3]
    return OA[0].copy(), OA[1].copy(), out[2]


def seg_jacobian_compiled(mode_idx, taus, x1s, ends, next_idx, normal, start_sliding,
                          Pproj, packs):
    """``d x_end / d x0`` of a chain of segments (:func:`.maps._seg_jacobian`): ``(J,
    status)``."""
    first_use()
    out = _flow_job(JOB_JACOBIAN, np.array(normal, dtype=float), 0, 0,
                    (0.0, 0.0, 0.0, 0.0), (int(bool(start_sliding)), 0, 0, 0),
                    _writable(taus), _writable(mode_idx, np.int64),
                    _writable(ends, np.int64), _writable(next_idx, np.int64),
                    _writable(x1s), _writable(Pproj), *packs)
    return out[3], int(out[0])


def peak_y_compiled(mode_idx, taus, x0s, packs, row):
    """The largest ``row . x`` at a quarter, half and three quarters of every segment
    (:func:`.maps._peak_y`)."""
    first_use()
    out = _flow_job(JOB_PEAK, _writable(row), 0, 0, (0.0, 0.0, 0.0, 0.0), (0, 0, 0, 0),
                    _writable(taus), _writable(mode_idx, np.int64), _I1, _I1,
                    _writable(x0s), _F2, *packs)
    return float(out[2][0])
