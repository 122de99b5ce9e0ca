"""The return map of a section and what is built on it: the statistics of a periodic
orbit (``orbits.orbit_statistics``), the Jacobian of a chain of segments (saltation
matrices; ``FilippovFlow.segment_jacobian``), the peak of ``y`` that sets a section
level (``orbits._level_from_run``), Newton on the return map (``orbits._newton``),
and the loop of ``orbits._follow``.

Each of the first three has its numpy oracle in ``tests/oracles``.  :func:`follow_steps`
iterates the exact Filippov return map of one section in one compiled call, with the
per-period bookkeeping of ``orbits._follow`` (the move, its ratios, the reset of the last
Newton try and the jump along a steady escape), and hands control back at the first
period that needs a decision in Python: a Newton try, a known orbit nearby, the first
slow period while the known orbits are not yet placed on the section, a return that
fails, or the end of the time budget.  That period itself is not processed: the caller
runs its loop body on it, so the iteration (every state, move and decision) is the same
bit for bit (``tests/test_orbits.py`` checks the two loops against each other).  Why: a
period costs ~20 us of flow in the compiled event kernel, and as much again of call
overhead and bookkeeping when it is driven from Python one return at a time; an escape
runs 15-40 periods.  The other loops of returns (the settling start of an orbit search,
the approach test) run a few periods from Python: compiled, each would be one more
kernel that emits the whole event loop again on the first run (~2.5 s each).
"""
from __future__ import annotations

import math

import numpy as np

from .events import _root
from .jit import _inline, _internal
from .linalg import _dot, _expm, _field, _krylov, _maxabs, _mm, _mv, _phi, _phi_taylor, _solve
from .packs import (
    _TRUE,
    CODE_OFFSET,
    END_ENTER,
    END_EXIT,
    END_INCONSISTENT,
    END_SECTION,
    END_SWITCH,
    GuardPack,
    RootFlow,
)

__all__ = [
    "FOLLOW_CAP",
    "FOLLOW_DECIDE",
    "FOLLOW_FAIL",
    "FOLLOW_INCONSISTENT",
    "NEWTON_OK",
    "NEWTON_NO_RETURN",
    "NEWTON_MODE",
    "NEWTON_NOT_CONVERGED",
    "NEWTON_INCONSISTENT",
    "NEWTON_TANGENT",
]


# ---------------------------------------------------------------- orbit statistics
@_inline
def _samples(stack, taylor, nt, aug, dt, x0, tau, rho, n):
    """The states at ``m + 1`` equally spaced points of a segment (as
    ``orbits.orbit_statistics``: ``m = max(8, ceil(tau rho / 0.1))``), augmented; the
    sample step's exponential from the mode's Taylor terms (:func:`_phi_taylor`)."""
    m = max(8, int(math.ceil(tau * rho / 0.1)))
    h = tau / m
    P = _phi_taylor(stack, taylor, nt, aug, dt, h)
    n1 = n + 1
    X = np.empty((m + 1, n1))
    for i in range(n):
        X[0, i] = x0[i]
    X[0, n] = 1.0
    for k in range(1, m + 1):
        for i in range(n1):
            s = 0.0
            for q in range(n1):
                s += P[i, q] * X[k - 1, q]
            X[k, i] = s
    return X, h


@_internal
def _stats(mis, taus, x0s, mp, rows, rho):
    """Extremes of every row of ``rows`` (the states, then ``y``) and the time integral
    of the state over a chain of segments; the port of ``orbits.orbit_statistics``.

    Returns ``(best_max, best_min, integral)``.
    """
    stacks, taylors, ntay, augs, Ms, bs, dt = (mp.stacks, mp.taylors, mp.ntay, mp.augs, mp.Ms,
                                               mp.bs, mp.dt)
    nseg = mis.size
    n = x0s.shape[1]
    nr = rows.shape[0]
    n1 = n + 1
    best_max = np.full(nr, -np.inf)
    best_min = np.full(nr, np.inf)
    integral = np.zeros(n)
    V = np.empty((60, n1))
    xs = np.empty(n1)
    drow = np.empty(n)
    cw = np.zeros((2, 60))
    for si in range(nseg):
        tau = taus[si]
        if tau <= 0:
            continue
        mi = mis[si]
        M = Ms[mi]
        bvec = bs[mi]
        X, h = _samples(stacks[mi], taylors[mi], ntay[mi], augs[mi], dt, x0s[si], tau, rho,
                        n)
        m1 = X.shape[0]
        for j in range(nr):
            for k in range(m1):
                v = _dot(rows[j], X[k], n)
                if v > best_max[j]:
                    best_max[j] = v
                if v < best_min[j]:
                    best_min[j] = v
            # every interior stationary point, refined on the exact flow (see
            # orbits.orbit_statistics)
            for q in range(n):
                acc = 0.0
                for i in range(n):
                    acc += rows[j, i] * M[i, q]
                drow[q] = acc
            dconst = _dot(rows[j], bvec, n)
            d1 = _dot(drow, X[0], n) + dconst
            for a in range(m1 - 1):
                d0 = d1
                d1 = _dot(drow, X[a + 1], n) + dconst
                if d0 == 0 or d1 == 0 or (d0 > 0) == (d1 > 0):
                    continue
                # the root of the derivative in the step, written as a guard that goes
                # from >= 0 to < 0
                flip = 1.0 if d0 > 0 else -1.0
                c = flip * drow
                nt = _krylov(augs[mi], X[a], h, V)
                r = _root(V, nt, RootFlow(stacks[mi], augs[mi], M, bvec, dt, X[a], h, c,
                                          flip * dconst, n), 0.0, _TRUE, 0.0, xs, cw)
                if r < 0:
                    continue
                v = _dot(rows[j], xs, n)
                if d0 > 0:
                    if v > best_max[j]:
                        best_max[j] = v
                else:
                    if v < best_min[j]:
                        best_min[j] = v
        # exact time integral (see tests/oracles/numpy_flow._step_integral): over each of the m sample
        # steps, int_0^h e^(aug s) ds = dt sum_j T_j u^(j+1) / (j + 1), u = h / dt, from
        # the mode's Taylor terms T_j of aug dt, applied to the sum of the step starts
        nt = ntay[mi]
        u = h / dt
        if nt > 0 and u <= 1.0:
            ssum = np.zeros(n1)
            for k in range(m1 - 1):
                for i in range(n1):
                    ssum[i] += X[k, i]
            T = taylors[mi]
            # Horner in u over the terms, highest first: w = sum_j c_j T_j ssum
            w = np.zeros(n)
            for jj in range(nt - 1, -1, -1):
                cj = 1.0 / (jj + 1)
                for i in range(n):
                    acc = 0.0
                    for q in range(n1):
                        acc += T[jj, i, q] * ssum[q]
                    w[i] = w[i] * u + cj * acc
            for i in range(n):
                integral[i] += dt * u * w[i]
        else:
            # one exponential of [[M_aug, I], [0, 0]] tau
            nz = 2 * n1
            Z = np.zeros((nz, nz))
            aug = augs[mi]
            for i in range(n1):
                for q in range(n1):
                    Z[i, q] = aug[i, q] * tau
                Z[i, n1 + i] = tau
            Ez = _expm(Z, 1.0)
            for i in range(n):
                acc = 0.0
                for q in range(n):
                    acc += Ez[i, n1 + q] * x0s[si, q]
                acc += Ez[i, n1 + n]
                integral[i] += acc
    return best_max, best_min, integral


# ---------------------------------------------------------------- Jacobian, peak of y
@_inline
def _rank1_update(J, u, row, den):
    """``J <- (I + u row^T / den) J`` in place."""
    n = J.shape[0]
    rJ = np.zeros(n)
    for q in range(n):
        acc = 0.0
        for k in range(n):
            acc += row[k] * J[k, q]
        rJ[q] = acc / den
    for i in range(n):
        for q in range(n):
            J[i, q] += u[i] * rJ[q]


@_internal
def _seg_jacobian(mis, taus, x1s, ends, nmis, normal, start_sliding, Pproj, mp, C, CA):
    """``d x_end / d x0`` of a chain of segments (``FilippovFlow.segment_jacobian``).

    ``ends`` are end codes, ``nmis`` the mode indices after each event.  Returns
    ``(J, status)``: status 0, or 1 when the motion is tangent to an event surface
    (index of the segment in ``J[0, 0]`` is not used; the caller raises).
    """
    stacks, taylors, ntay, augs, Ms, bs, dt = (mp.stacks, mp.taylors, mp.ntay, mp.augs, mp.Ms,
                                               mp.bs, mp.dt)
    n = x1s.shape[1]
    nseg = mis.size
    J = np.zeros((n, n))
    if start_sliding:
        for i in range(n):
            for q in range(n):
                J[i, q] = Pproj[i, q]
    else:
        for i in range(n):
            J[i, i] = 1.0
    for si in range(nseg):
        mi = mis[si]
        # the state block of the segment's transition matrix
        J = _mm(_phi_taylor(stacks[mi], taylors[mi], ntay[mi], augs[mi], dt,
                            taus[si])[:n, :n], J)
        e = ends[si]
        x = x1s[si]
        if e == END_SWITCH or e == END_ENTER or e == END_EXIT:
            # saltation S = I + (fa - fb) grad^T / (grad . fb)
            fb = _field(Ms[mi], bs[mi], x, n)
            fa = _field(Ms[nmis[si]], bs[nmis[si]], x, n)
            grad = C if e != END_EXIT else CA
            den = _dot(grad, fb, n)
            if den == 0:
                return J, 1
            _rank1_update(J, fa - fb, grad, den)
        elif e == END_SECTION:
            # section projection I - f n^T / (n . f)
            f = _field(Ms[mi], bs[mi], x, n)
            den = _dot(normal, f, n)
            if den == 0:
                return J, 1
            _rank1_update(J, -f, normal, den)
    return J, 0


@_internal
def _peak_y(mis, taus, x0s, stacks, augs, dt, C):
    """The largest ``y = C x`` at a quarter, half and three quarters of every segment
    (one exponential of a quarter segment per segment, applied three times)."""
    n = x0s.shape[1]
    best = -np.inf
    xa = np.empty(n + 1)
    for si in range(mis.size):
        mi = mis[si]
        for i in range(n):
            xa[i] = x0s[si, i]
        xa[n] = 1.0
        P = _phi(stacks[mi], augs[mi], dt, 0.25 * taus[si])
        xs = xa
        for _ in range(3):
            xs = _mv(P, xs)
            y = _dot(C, xs, n)
            if y > best:
                best = y
    return best


# ---------------------------------------------------------------- Newton on a return map
#: statuses of Newton on the return map (the newton job of :func:`.driver._flow_job`)
NEWTON_OK, NEWTON_NO_RETURN, NEWTON_MODE, NEWTON_NOT_CONVERGED, NEWTON_INCONSISTENT, \
    NEWTON_TANGENT = range(6)


# ---------------------------------------------------------------- the follow loops

#: why the follow job of :func:`.driver._flow_job` returned: a period needs a decision; the motion did not
#: return to the section; the start mode is inconsistent with the state; the time
#: budget is spent
FOLLOW_DECIDE, FOLLOW_FAIL, FOLLOW_INCONSISTENT, FOLLOW_CAP = range(4)


@_inline
def _maxabs_diff(a, b, n):
    m = 0.0
    for i in range(n):
        v = abs(a[i] - b[i])
        m = max(m, v)
    return m


@_inline
def _scratch(x0, ks, limit_from_x):
    """The state and image of a return-map loop, and its guard constants (a copy where
    the divergence rows follow the state)."""
    kk = ks.copy() if limit_from_x else ks
    return x0.copy(), np.empty(x0.size), kk


@_inline
def _limit_rows(F3, I4, ngs, x, n):
    """``FilippovFlow._limit`` without a set bound, into the divergence rows (kind 1) of
    the guard constants ``F3[:, 0]``: ``1e6 max(1, max|x|)``."""
    lim = 1e6 * max(1.0, _maxabs(x, n))
    for a in range(I4.shape[0]):
        for g in range(ngs[a]):
            if I4[a, 0, g] == 1:
                F3[a, 0, g] = lim


@_inline
def _with_ks(gp, F3):
    """The guards ``gp`` with the constants ``F3`` (:class:`.packs.GuardPack`)."""
    return GuardPack(gp.G2, F3, gp.I4, gp.B2, gp.ngs)


# ---------------------------------------------------------------- steps of the flow jobs
@_internal
def _newton_update(seg, xw, J, Mb, rhs, normal, Pproj, want, it, level, rtol, max_iter, sgn,
                   scale, nn, res, mp, lp):
    """One step of Newton on the exact return map of the section ``normal . x = level``
    after the map's run ``seg`` (the arrays of :func:`.events._advance`) from ``xw``
    (the newton job of :func:`.driver._flow_job`; see ``returnmap.ReturnMap.newton``).

    The map must end on the section in the relay mode ``want``; its Jacobian (the
    segment Jacobian, with the sign ``sgn`` of the symmetry) goes into ``J``.  Unless
    the residual is below ``rtol`` (relative to ``scale``) or ``it`` reached
    ``max_iter``, the bordered system ``[[J - I, normal], [normal^T, 0]] [dx; lam] =
    [-r; 0]`` gives the step (in the scratch ``Mb``, ``rhs``), damped to 0.3 of the orbit
    size, and ``xw`` moves by it and back onto the section (``nn = normal . normal``).

    Returns ``(status, last_end, bad_i, bad_v, res)``: a ``NEWTON_*`` status (-1: go on
    from the updated ``xw``), the run's last end code, the inconsistent guard and its
    value, and the residual (``res`` as given where the step did not reach it).
    """
    n = xw.size
    n_seg = seg[0]
    modes = seg[1]
    ends = seg[6]
    last_end = ends[n_seg - 1]
    bad_i = -1
    bad_v = 0.0
    status = -1
    if last_end == END_INCONSISTENT:
        status = NEWTON_INCONSISTENT
        bad_i = seg[8]
        bad_v = seg[9]
    elif last_end != END_SECTION:
        status = NEWTON_NO_RETURN
    elif modes[n_seg - 1] != want:
        status = NEWTON_MODE
    else:
        mis = np.empty(n_seg, dtype=np.int64)
        nmis = np.empty(n_seg, dtype=np.int64)
        taus = np.empty(n_seg)
        nexts = seg[7]
        for i in range(n_seg):
            mis[i] = lp.index_of[modes[i] + CODE_OFFSET]
            if ends[i] <= END_SECTION:
                nmis[i] = lp.index_of[nexts[i] + CODE_OFFSET]
            else:
                nmis[i] = 0
            taus[i] = seg[3][i] - seg[2][i]
        Jm, jst = _seg_jacobian(mis, taus, seg[5], ends, nmis, normal, lp.is_slide[mis[0]],
                                Pproj, mp, lp.V3[1], lp.V3[0])
        if jst != 0:
            status = NEWTON_TANGENT
        else:
            x1 = seg[5][n_seg - 1]
            r = np.empty(n)
            for i in range(n):
                r[i] = sgn * x1[i] - xw[i]
                for q in range(n):
                    J[i, q] = sgn * Jm[i, q]
            res = _maxabs(r, n) / scale
            if res < rtol:
                status = NEWTON_OK
            elif it >= max_iter:
                status = NEWTON_NOT_CONVERGED
            else:
                for i in range(n):
                    for q in range(n):
                        Mb[i, q] = J[i, q]
                    Mb[i, i] -= 1.0
                    Mb[i, n] = normal[i]
                    Mb[n, i] = normal[i]
                    rhs[i, 0] = -r[i]
                Mb[n, n] = 0.0
                rhs[n, 0] = 0.0
                dx = _solve(Mb, rhs)[:n, 0]
                if not np.isfinite(_maxabs(dx, n)):
                    status = NEWTON_NOT_CONVERGED
                else:
                    step = _maxabs(dx, n) / scale
                    if step > 0.3:
                        for i in range(n):
                            dx[i] *= 0.3 / step
                    for i in range(n):
                        xw[i] = xw[i] + dx[i]
                    off = (level - _dot(normal, xw, n)) / nn
                    for i in range(n):
                        xw[i] = xw[i] + normal[i] * off
    return status, last_end, bad_i, bad_v, res


@_internal
def _follow_update(seg, xw, Px, xs, fv, f_scale, newton_below, need_marks, marks_x,
                   marks_mode):
    """The bookkeeping of one period of the follow loop (the follow job of
    :func:`.driver._flow_job`; ``orbits.follow_motion`` and
    ``returnmap.ReturnMap.iterate``) after the return ``seg`` from ``xw``: its image
    into ``Px``, then either a decision (a Newton try, a known orbit ``marks_x`` in its
    mode ``marks_mode`` nearby, the first slow period while ``need_marks``, a failed
    return) or the rest of the loop body: the move ratios, the jump along a steady
    escape (``xs`` its scratch), and ``xw`` <- ``Px``.  ``fv`` is the loop's state
    ``[prev, r_old, r_last, n_r, last_try, t_done, t_cap]``, updated in place when the
    period needs no decision.

    Returns ``(status, m1, t1)``: a ``FOLLOW_*`` status (-1: go on), the image's relay
    mode and the return's time [s].
    """
    n = xw.size
    X1 = seg[5]
    for i in range(n):
        Px[i] = X1[0, i]
    m1 = seg[1][0]
    t1 = seg[3][0]
    end = seg[6][0]
    if end == END_INCONSISTENT:
        return FOLLOW_INCONSISTENT, m1, t1
    if end != END_SECTION:
        return FOLLOW_FAIL, m1, t1
    prev, r_old, r_last, n_r, last_try, t_done = fv[0], fv[1], fv[2], fv[3], fv[4], fv[5]
    move = _maxabs_diff(Px, xw, n) / f_scale
    decide = need_marks and move < 0.1
    for j in range(marks_mode.size):
        if marks_mode[j] == m1 and _maxabs_diff(Px, marks_x[j], n) < 0.05 * f_scale:
            decide = True
    q_now = move / prev if (np.isfinite(prev) and prev > 0) else np.inf
    q_last = r_last if n_r > 0 else np.inf
    steady = (0.05 < q_now < 0.95 and 0.05 < q_last < 0.95
              and abs(q_now - q_last) < 0.2 * q_now)
    threshold = 5 * newton_below if steady else newton_below
    lt = np.inf if move > 4 * last_try else last_try
    if move < threshold and q_now < 1 and move < 0.5 * lt:
        decide = True
    if decide:
        return FOLLOW_DECIDE, m1, t1
    # a period without a decision: the rest of the loop body of orbits.follow_motion
    t_done += t1
    last_try = lt
    if np.isfinite(prev) and prev > 0:
        r_old = r_last
        r_last = move / prev
        n_r = min(n_r + 1, 2)
        if n_r == 2:
            lo = min(r_old, r_last)
            hi = max(r_old, r_last)
            if lo > 1.02 and hi < 1.5 * lo and move < 0.1:
                qq = (r_old + r_last) / 2
                c = qq / (qq - 1.0)
                size = 0.0
                for i in range(n):
                    xs[i] = c * (Px[i] - xw[i])
                    size = max(size, abs(xs[i]))
                size = size / f_scale
                if size > 0.1:
                    f = 0.1 / size
                    for i in range(n):
                        xs[i] = xs[i] * f
                for i in range(n):
                    Px[i] = Px[i] + xs[i]
                n_r = 0
                move = np.inf
    prev = move
    for i in range(n):
        xw[i] = Px[i]
    fv[0] = prev
    fv[1] = r_old
    fv[2] = r_last
    fv[3] = n_r
    fv[4] = last_try
    fv[5] = t_done
    return -1, m1, t1
