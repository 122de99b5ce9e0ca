"""Compiled return-map iteration of ``orbits._follow`` (the escape from an unstable
orbit, and the settling from a candidate, period by period).

:func:`follow_steps` iterates the exact Filippov return map of one section in one
compiled call, with the per-period bookkeeping of ``orbits._follow`` (the move, its
ratios, the reset of the last Newton try and the jump along a steady escape), and hands
control back at the first period that needs a decision in Python: a Newton try, a
known orbit nearby, the first slow period while the known orbits are not yet placed on
the section, a return that fails, or the end of the time budget.  That period itself is
not processed: the caller runs its loop body on it, as without this kernel, so the
iteration (every state, move and decision) is the same bit for bit
(``tests/test_orbits.py`` checks the two loops against each other).

Why: a period costs ~20 us of flow in the compiled event kernel, and as much again of
call overhead and bookkeeping when it is driven from Python one return at a time;
an escape runs 15-40 periods.

numba's on-disk cache of this module is keyed on the source of every kernel module
(``_kernel._install_cache_key``), so editing ``_kernel.py`` invalidates it too.
"""
from __future__ import annotations

import numpy as np

from ._kernel import (
    END_END,
    END_ENTER,
    END_EXIT,
    END_INCONSISTENT,
    END_SECTION,
    END_SWITCH,
    GuardPack,
    _advance,
    _maxabs,
    _njit,
    _packs,
    _peak_y,
    _run_end,
    _work,
)

__all__ = [
    "FOLLOW_CAP",
    "FOLLOW_DECIDE",
    "FOLLOW_FAIL",
    "FOLLOW_INCONSISTENT",
    "approach_steps",
    "follow_steps",
    "settle_return",
]

#: why :func:`follow_steps` returned: a period needs a decision; the motion did not
#: return to the section; the start mode is inconsistent with the state; the time
#: budget is spent
FOLLOW_DECIDE, FOLLOW_FAIL, FOLLOW_INCONSISTENT, FOLLOW_CAP = range(4)


@_njit
def _maxabs_diff(a, b, n):
    m = 0.0
    for i in range(n):
        v = abs(a[i] - b[i])
        m = max(m, v)
    return m


@_njit
def _scratch(x0, K, ng, max_switches, ks, limit_from_x):
    """The state, image and scratch arrays of a return-map loop, and its guard
    constants (a copy where the divergence rows follow the state)."""
    n = x0.size
    kk = ks.copy() if limit_from_x else ks
    return x0.copy(), np.empty(n), np.empty(n), _work(n, K, ng), np.empty(max_switches), kk


@_njit
def _limit_rows(kk, kinds, ngs, x, n):
    """``FilippovFlow._limit`` without a set bound, into the divergence rows (kind 1) of
    the guard constants ``kk``: ``1e6 max(1, max|x|)``."""
    lim = 1e6 * max(1.0, _maxabs(x, n))
    for a in range(kinds.shape[0]):
        for g in range(ngs[a]):
            if kinds[a, g] == 1:
                kk[a, g] = lim


@_njit
def _return_once(x, mode, t_ret, mp, gp, lp, limit_from_x, work, recent, xs, Px):
    """One return of the motion from ``x`` (relay ``mode``) to the section of the guards
    ``gp``, its end state into ``Px``: ``(mode, t, end)`` of :func:`_run_end`; with
    ``limit_from_x`` the divergence rows of ``gp.ks`` follow ``x`` first."""
    if limit_from_x:
        _limit_rows(gp.ks, gp.kinds, gp.ngs, x, x.size)
    m1, t1, end, _, _ = _run_end(x, mode, t_ret, mp, gp, lp, work, recent, xs, Px)
    return m1, t1, end


@_njit
def _with_ks(gp, kk):
    """The guards ``gp`` with the constants ``kk``."""
    return GuardPack(gp.Gs, kk, gp.Gds, gp.kds, gp.kinds, gp.prios, gp.poss, gp.secs,
                     gp.absGs, gp.ngs)


@_njit
def _follow_steps(x0, mode0, t_ret, mp, gp, lp, limit_from_x, scale, newton_below,
                  need_marks, marks_x, marks_mode, state):
    n = x0.size
    mode = mode0
    x, Px, xs, work, recent, kk = _scratch(x0, mp.K, gp.Gs.shape[1], lp.max_switches, gp.ks,
                                           limit_from_x)
    gk = _with_ks(gp, kk)
    prev, r_old, r_last, n_r, last_try, t_done, t_cap = (state[0], state[1], state[2],
                                                          state[3], state[4], state[5],
                                                          state[6])
    m1 = mode
    t1 = 0.0
    status = FOLLOW_CAP
    while t_done < t_cap:
        m1, t1, end = _return_once(x, mode, t_ret, mp, gk, lp, limit_from_x, work, recent,
                                   xs, Px)
        if end == END_INCONSISTENT:
            status = FOLLOW_INCONSISTENT
            break
        if end != END_SECTION:
            status = FOLLOW_FAIL
            break
        move = _maxabs_diff(Px, x, n) / scale
        decide = need_marks and move < 0.1
        for j in range(marks_mode.size):
            if marks_mode[j] == m1 and _maxabs_diff(Px, marks_x[j], n) < 0.05 * scale:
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
            status = FOLLOW_DECIDE
            break
        # a period without a decision: the rest of the loop body of orbits._follow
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
                        xs[i] = c * (Px[i] - x[i])
                        size = max(size, abs(xs[i]))
                    size = size / scale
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
            x[i] = Px[i]
        mode = m1
    state[0] = prev
    state[1] = r_old
    state[2] = r_last
    state[3] = n_r
    state[4] = last_try
    state[5] = t_done
    return status, x, Px, mode, m1, t1


def follow_steps(x0, mode0, t_ret, modes_pack, guards_pack, can_slide, CA, dCB, C, B, CB,
                 max_switches, zeno_window, limit_from_x, scale, newton_below, need_marks,
                 marks_x, marks_mode, state):
    """Run :func:`_follow_steps` with the packed mode and guard arrays.

    ``state``: float array ``[prev, r_old, r_last, n_r, last_try, t_done, t_cap]`` of the
    loop of ``orbits._follow`` (the last move, the last two move ratios and how many of
    them there are, the move at the last Newton try, the time done and the budget [s]),
    updated in place.  Returns ``(status, x, Px, mode, mode_P, t_run)``: the ``FOLLOW_*``
    status, the iterate and its mode, and (``FOLLOW_DECIDE``) its image ``Px`` on the
    section, the mode there and the time to it [s].
    """
    mp, gp, lp = _packs(modes_pack, guards_pack, can_slide, CA, dCB, C, B, CB, max_switches,
                        zeno_window)
    return _follow_steps(np.array(x0, dtype=float), int(mode0), float(t_ret), mp, gp, lp,
                         bool(limit_from_x), float(scale), float(newton_below),
                         bool(need_marks), marks_x, marks_mode, state)


@_njit
def _approach_steps(x0, mode0, x_fixed, periods, t_ret, mp, gp, lp, limit_from_x):
    n = x0.size
    mode = mode0
    x, Px, xs, work, recent, kk = _scratch(x0, mp.K, gp.Gs.shape[1], lp.max_switches, gp.ks,
                                           limit_from_x)
    gk = _with_ks(gp, kk)
    d = _maxabs_diff(x, x_fixed, n)
    got = APPROACH_YES
    for _ in range(periods):
        m1, t1, end = _return_once(x, mode, t_ret, mp, gk, lp, limit_from_x, work, recent,
                                   xs, Px)
        if end == END_INCONSISTENT:
            got = APPROACH_INCONSISTENT
            break
        if end != END_SECTION:
            got = APPROACH_NO
            break
        d_new = _maxabs_diff(Px, x_fixed, n)
        if not d_new < d:
            got = APPROACH_YES if d_new == 0.0 else APPROACH_NO
            break
        d = d_new
        for i in range(n):
            x[i] = Px[i]
        mode = m1
    return got


#: results of :func:`approach_steps`
APPROACH_NO, APPROACH_YES, APPROACH_INCONSISTENT = range(3)


def approach_steps(x0, mode0, x_fixed, periods, t_ret, modes_pack, guards_pack, can_slide,
                   CA, dCB, C, B, CB, max_switches, zeno_window, limit_from_x):
    """``orbits._approaches`` in one compiled call: whether ``periods`` returns of the
    motion from ``x0`` (relay ``mode0``) to the section of ``guards_pack`` each come
    closer (max-norm) to ``x_fixed``.  ``APPROACH_NO``, ``APPROACH_YES``, or
    ``APPROACH_INCONSISTENT`` (the start mode does not fit the state: the caller raises
    the numpy kernel's error)."""
    mp, gp, lp = _packs(modes_pack, guards_pack, can_slide, CA, dCB, C, B, CB, max_switches,
                        zeno_window)
    return _approach_steps(np.array(x0, dtype=float), int(mode0),
                           np.array(x_fixed, dtype=float), int(periods), float(t_ret),
                           mp, gp, lp, bool(limit_from_x))


#: results of :func:`settle_return`: the start is found; anything else (a run that
#: ended, slid for good, has no positive excursion, or does not return), which the
#: caller redoes in Python for its fallbacks and messages
SETTLE_OK, SETTLE_PYTHON = range(2)


@_njit
def _settle_return(x0, mode0, T, settle_periods, max_events, t_ret, mp, g_none, g_sec0,
                   sec_sign, lp, limit_from_x):
    n = x0.size
    x_start = np.zeros(n)
    C = lp.C
    (n_seg, modes, t0s, t1s, X0, X1, ends, nexts, _, _) = _advance(
        x0, mode0, settle_periods * T, mp, g_none, lp, max_events)
    e = ends[n_seg - 1]
    if e == END_END or e == END_SECTION:
        after = modes[n_seg - 1]
    elif e == END_SWITCH or e == END_ENTER or e == END_EXIT:
        after = nexts[n_seg - 1]
    else:
        return SETTLE_PYTHON, x_start, 0, 0.0          # diverged, zeno, inconsistent
    t_last = t1s[n_seg - 1]
    if modes[n_seg - 1] == 0 and t_last - t0s[n_seg - 1] >= T:
        return SETTLE_PYTHON, x_start, 0, 0.0
    # the level: half the peak of y at three interior points of the late segments
    t_from = min((settle_periods - 1) * T, 0.5 * t_last)
    n_late = 0
    for i in range(n_seg):
        if t1s[i] > t_from:
            n_late += 1
    if n_late == 0:
        return SETTLE_PYTHON, x_start, 0, 0.0
    mis = np.empty(n_late, dtype=np.int64)
    taus = np.empty(n_late)
    x0s = np.empty((n_late, n))
    j = 0
    for i in range(n_seg):
        if t1s[i] > t_from:
            mis[j] = 0 if modes[i] == 1 else (1 if modes[i] == -1 else 2)
            taus[j] = t1s[i] - t0s[i]
            for q in range(n):
                x0s[j, q] = X0[i, q]
            j += 1
    ymax = _peak_y(mis, taus, x0s, mp.stacks, mp.augs, mp.dt, C)
    if not ymax > 0:
        return SETTLE_PYTHON, x_start, 0, 0.0
    scale = 0.0
    for i in range(n_seg + 1):
        acc = 0.0
        for q in range(n):
            v = X0[i, q] if i < n_seg else X1[n_seg - 1, q]
            acc += abs(v) * abs(C[q])
        scale = max(scale, acc)
    if not ymax > 1e-9 * scale:
        return SETTLE_PYTHON, x_start, 0, 0.0
    level = 0.5 * ymax
    # the return to the section C x = level crossed upwards (the guards of offset 0,
    # patched as FilippovFlow._pack_guards does)
    ks = g_sec0.ks
    kk = ks.copy()
    for a in range(kk.shape[0]):
        for g in range(kk.shape[1]):
            kk[a, g] = ks[a, g] - sec_sign[a, g] * level
    x_end = X1[n_seg - 1].copy()
    m1, t1, end = _return_once(x_end, after, t_ret, mp, _with_ks(g_sec0, kk), lp,
                               limit_from_x, _work(n, mp.K, g_sec0.Gs.shape[1]),
                               np.empty(lp.max_switches), np.empty(n), x_start)
    if end != END_SECTION:
        return SETTLE_PYTHON, x_start, 0, 0.0
    return SETTLE_OK, x_start, m1, level


def settle_return(x0, mode0, T, settle_periods, max_events, t_ret, modes_pack, guards_none,
                  guards_sec0, sec_sign, can_slide, CA, dCB, C, B, CB, max_switches,
                  zeno_window, limit_from_x):
    """The start of ``orbits._find`` in one compiled call: the settling run of
    ``settle_periods`` periods ``T`` [s] from ``x0`` (at most ``max_events`` mode
    changes), the section level (half the peak of ``y`` over its last period, as
    ``orbits._level_from_run``) and the return to that section (at most ``t_ret`` s).
    ``guards_none``: the packed guards without a section; ``guards_sec0`` and
    ``sec_sign``: those of ``C x = 0`` crossed upwards, whose offset is patched in.
    Returns ``(status, x_start, mode, level)``; with ``SETTLE_PYTHON`` the caller runs
    the Python path (same numbers; its fallbacks and errors)."""
    mp, g_none, lp = _packs(modes_pack, guards_none, can_slide, CA, dCB, C, B, CB,
                            max_switches, zeno_window)
    return _settle_return(np.array(x0, dtype=float), int(mode0), float(T), int(settle_periods),
                          int(max_events), float(t_ret), mp, g_none, GuardPack(*guards_sec0),
                          sec_sign, lp, bool(limit_from_x))
