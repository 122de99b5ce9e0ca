"""The return map of a section and what is built on it: the statistics of a periodic
orbit (``orbits.orbit_statistics``), the Jacobian of a chain of segments (saltation
matrices; ``FilippovFlow.segment_jacobian``), the peak of ``y`` that sets a section
level (``orbits._level_from_run``), Newton on the return map (``orbits.newton_orbit``),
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
from .linalg import _dot, _expm, _field, _krylov, _maxabs, _mm, _mv, _phi, _phi_taylor
from .packs import (
    _TRUE,
    END_ENTER,
    END_EXIT,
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


@_inline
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
        # exact time integral (see orbits._step_integral): over each of the m sample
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


@_inline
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
def _limit_rows(kk, kinds, ngs, x, n):
    """``FilippovFlow._limit`` without a set bound, into the divergence rows (kind 1) of
    the guard constants ``kk``: ``1e6 max(1, max|x|)``."""
    lim = 1e6 * max(1.0, _maxabs(x, n))
    for a in range(kinds.shape[0]):
        for g in range(ngs[a]):
            if kinds[a, g] == 1:
                kk[a, g] = lim


@_inline
def _with_ks(gp, kk):
    """The guards ``gp`` with the constants ``kk``."""
    return GuardPack(gp.Gs, kk, gp.Gds, gp.kds, gp.kinds, gp.prios, gp.poss, gp.secs,
                     gp.absGs, gp.ngs, gp.targets, gp.slides)
