"""One segment of the event-exact flow of
:class:`~castor_tsypkin.relay.filippov.FilippovFlow` and the ``advance`` loop.

The guards along a segment (their values and derivatives on the step grid), the
start-point shift off a surface, the bracketed Newton root of a guard (on the Taylor
polynomial of a step or on the flow itself), the mode change of an event, the Zeno
guard, and the loop over segments.  An independent numpy version of the same algorithm
lives with the tests as an oracle (``tests/oracles/numpy_flow.py``):
``tests/test_kernel.py`` runs both on the same motions and compares every event.  The
numerics are the same; only the summation order of the small matrix products differs,
so event times agree to rounding (~1e-15 s over a well-conditioned run), not bit for bit.

Why compiled: a segment in numpy costs ~150 us, nearly all of it numpy call overhead on
5-element vectors; the periodic-orbit search of a paper case runs ~300 of them.  Here a
segment costs a few microseconds.

Encoding (shared with :mod:`..filippov`): see :mod:`.packs`.
"""
from __future__ import annotations

import numpy as np

from .jit import _inline, _internal, _njit
from .linalg import (
    _EPS4,
    _dot,
    _dot_row,
    _dot_rows,
    _field,
    _flow_state,
    _horner,
    _local_state,
    _maxabs,
    _maxabs_row,
    _mv,
    _phi,
    _poly_state,
    _step_taylor,
)
from .packs import (
    _FALSE,
    _GB_FR_OK,
    _GB_ON,
    _GB_ST_HAS,
    _GD_D,
    _GD_G,
    _GF_ABS_GD,
    _GF_FR_T,
    _GF_G0,
    _GF_SCALE,
    _GF_ST_D,
    _GF_ST_G,
    _GF_ST_TAU,
    _GX_FR,
    _GX_ST,
    _ROW0,
    _ROW1,
    _TG_TAU,
    _TG_XMAX,
    _TRUE,
    _V1_ROOT,
    _V1_XA,
    _V1_XS,
    _VV_EVENT,
    _VV_FIRST,
    _VV_LOCAL,
    CODE_OFFSET,
    END_DIVERGED,
    END_END,
    END_ENTER,
    END_EXIT,
    END_INCONSISTENT,
    END_SECTION,
    END_SWITCH,
    END_ZENO,
    RootFlow,
    _work,
)

__all__ = ["secant_start", "newton_step"]

_SURFACE_RTOL = 1e-12
_TAU0_LEVELS = (1e-6, 1e-4, 1e-2)
_TIE_RTOL = 1e-10


# ---------------------------------------------------------------- root of one guard
@_inline
def _g_gd(u, stack, aug, M, bvec, dt, xa, h, c, kc, n):
    """``(g, dg/du)`` at ``u`` on the exact flow."""
    xs = _flow_state(u, stack, aug, dt, xa, h, n)
    s = 0.0
    for i in range(n):
        v = bvec[i]
        for q in range(n):
            v += M[i, q] * xs[q]
        s += c[i] * v
    return _dot(c, xs, n) + kc, s * h


@_inline
def _gd_gdd(u, stack, aug, M, bvec, dt, xa, h, c, kc, n):
    """``(dg/du, d2g/du2)`` at ``u`` on the exact flow."""
    v = _field(M, bvec, _flow_state(u, stack, aug, dt, xa, h, n), n)
    s2 = 0.0
    for i in range(n):
        s = 0.0
        for q in range(n):
            s += M[i, q] * v[q]
        s2 += c[i] * s
    return _dot(c, v, n) * h, s2 * h * h


@_inline
def _g_val(u, stack, aug, dt, xa, h, c, kc, n):
    """``g`` at ``u`` on the exact flow."""
    xs = _flow_state(u, stack, aug, dt, xa, h, n)
    return _dot(c, xs, n) + kc


@_inline
def secant_start(lo, hi, f_lo, f_hi):
    if f_hi != f_lo:
        u = lo - f_lo * (hi - lo) / (f_hi - f_lo)
    else:
        u = 0.5 * (lo + hi)
    if not (lo < u < hi):
        u = 0.5 * (lo + hi)
    return u


@_njit
def newton_step(it, u, f, df, lo, hi, neg_lo, width, before, xtol):
    """One step of ``roots.newton_bracketed`` after evaluating ``(f, df)`` at ``u``.

    Returns ``(done, u_next, lo, hi, width)``: ``u_next`` is the root when ``done``.
    """
    if f == 0.0:
        return True, u, lo, hi, width
    if (f < 0) == neg_lo:
        lo = u
    else:
        hi = u
    step = -f / df if df != 0.0 else np.inf
    tol = xtol + _EPS4 * abs(u)
    if abs(step) <= tol:
        return True, min(max(u + step, lo), hi), lo, hi, width
    u_new = u + step
    if not (lo <= u_new <= hi) or (it % 2 == 1 and hi - lo > 0.5 * width):
        u_new = 0.5 * (lo + hi)
    if it % 2 == 1:
        width = hi - lo
    if hi - lo <= tol or u_new == before:
        return True, u_new, lo, hi, width
    return False, u_new, lo, hi, width


@_internal
def _newton(deriv, lo, hi, f_lo, f_hi, xtol, use_poly, cw, nc, rf):
    """``roots.newton_bracketed`` in the bracket: the zero of ``g`` (``deriv`` False:
    on ``(g, g')``) or of ``g'`` (``deriv`` True: on ``(g', g'')``), from the Taylor
    polynomial (``use_poly``: the coefficients of ``g`` in ``cw[0, :nc]``, of ``g'`` in
    ``cw[1, :nc]``) or from the exact flow ``rf`` (a :class:`.packs.RootFlow`).

    The polynomial is evaluated here, not through a helper that takes the flow's arrays:
    each array a call takes costs an atomic reference-count pair, more than a Horner
    evaluation (perf: NRT_incref/decref at a third of the kernel's time before).  For the
    same reason the fields of ``rf`` are read where they are used, not unpacked into
    locals at the top (that made the event loop ~3 % slower: case 5, 2 s of sliding
    motion, 205 -> 210 us)."""
    u = secant_start(lo, hi, f_lo, f_hi)
    neg_lo = f_lo < 0
    width = hi - lo
    before = np.nan
    row = 1 if deriv else 0
    for it in range(100):
        if use_poly:
            f, df = _horner(cw, row, nc, u)
        elif deriv:
            f, df = _gd_gdd(u, rf.stack, rf.aug, rf.M, rf.bvec, rf.dt, rf.xa, rf.h, rf.c,
                            rf.kc, rf.n)
        else:
            f, df = _g_gd(u, rf.stack, rf.aug, rf.M, rf.bvec, rf.dt, rf.xa, rf.h, rf.c,
                          rf.kc, rf.n)
        done, u_new, lo, hi, width = newton_step(it, u, f, df, lo, hi, neg_lo, width,
                                                  before, xtol)
        if done:
            return u_new
        before = u
        u = u_new
    return u


@_internal
def _root(V, nt, rf, u_lo, crossing, tol, out, cw):
    """First zero of ``c x(s) + kc`` on ``[u_lo h, h]`` (``FilippovFlow._root``).

    Returns ``s`` (``-1.0`` for none) and writes the augmented state there to ``out``.
    ``cw``: scratch for the coefficients of ``g`` (row 0) and ``g'`` (row 1) of the
    step's Taylor polynomial, ``(2, 60)``; ``rf``: the flow of the step and the guard
    ``c x + kc`` (a :class:`.packs.RootFlow`).
    """
    xtol = 1e-16 * rf.dt / rf.h
    use_poly = nt > 0
    nc = nt
    ndc = max(nt - 1, 0)
    if use_poly:
        for j in range(nt):
            s = 0.0
            for i in range(rf.n):
                s += V[j, i] * rf.c[i]
            cw[0, nt - 1 - j] = s       # highest power first
        cw[0, nt - 1] += rf.kc
        deg = nt - 1
        for i in range(nt - 1):
            cw[1, i] = cw[0, i] * (deg - i)
    if crossing:
        lo = u_lo
        hi = 1.0
    else:
        if use_poly:
            d_lo = _horner(cw, _ROW1, ndc, u_lo)[0]
            d_hi = _horner(cw, _ROW1, ndc, 1.0)[0]
        else:
            d_lo = _gd_gdd(u_lo, rf.stack, rf.aug, rf.M, rf.bvec, rf.dt, rf.xa, rf.h, rf.c,
                           rf.kc, rf.n)[0]
            d_hi = _gd_gdd(1.0, rf.stack, rf.aug, rf.M, rf.bvec, rf.dt, rf.xa, rf.h, rf.c,
                           rf.kc, rf.n)[0]
        if not (d_lo < 0 < d_hi):
            return -1.0
        ue = _newton(_TRUE, u_lo, 1.0, d_lo, d_hi, xtol, use_poly, cw, ndc, rf)
        ge = (_horner(cw, _ROW0, nc, ue)[0] if use_poly
              else _g_val(ue, rf.stack, rf.aug, rf.dt, rf.xa, rf.h, rf.c, rf.kc,
                          rf.n))
        if not (ge < -tol):
            return -1.0
        lo = u_lo
        hi = ue
    g_lo = (_horner(cw, _ROW0, nc, lo)[0] if use_poly
            else _g_val(lo, rf.stack, rf.aug, rf.dt, rf.xa, rf.h, rf.c, rf.kc, rf.n))
    if g_lo < 0:
        u = lo
    else:
        g_hi = (_horner(cw, _ROW0, nc, hi)[0] if use_poly
                else _g_val(hi, rf.stack, rf.aug, rf.dt, rf.xa, rf.h, rf.c, rf.kc,
                            rf.n))
        if g_hi >= 0:
            if not crossing:
                return -1.0
            u = hi
        else:
            u = _newton(_FALSE, lo, hi, g_lo, g_hi, xtol, use_poly, cw, nc, rf)
    if use_poly:
        _poly_state(V, nt, u, out)
    else:
        res = _flow_state(u, rf.stack, rf.aug, rf.dt, rf.xa, rf.h, rf.n)
        for i in range(out.size):
            out[i] = res[i]
    return u * rf.h


# ---------------------------------------------------------------- one segment
@_inline
def _event(mi, gi, gp, sl_CA, sl_lo, sl_hi, x, n):
    """(end code, next mode index) of a hit of guard ``gi`` of mode ``mi``, read off the
    switching table: a section keeps the mode, an exit leaves sliding into the row's
    target, a relay threshold enters the row's sliding mode where the fields point
    against each other (``slide_lo < C A x < slide_hi``), else switches to its target."""
    I4 = gp.I4
    kind = I4[mi, 0, gi]
    if kind == 0:
        return END_SECTION, mi
    if kind == 1:
        return END_DIVERGED, 0
    if kind >= 3:
        return END_EXIT, I4[mi, 2, gi]
    sl = I4[mi, 3, gi]
    if sl >= 0:
        cax = _dot(sl_CA, x, n)
        if sl_lo[sl] < cax < sl_hi[sl]:
            return END_ENTER, sl
    return END_SWITCH, I4[mi, 2, gi]




#: of it on average) need not be computed; the values are the same either way
_CHUNK = 8


@_internal
def _segment(mi, x, t_start, t_end, mp, gp, sl_CA, sl_lo, sl_hi, n, x_out, work):
    """One segment of mode index ``mi``; returns (t1, end, next mode index, bad_guard,
    bad_value); ``x_out`` <- x1.
    ``work``: the scratch arrays of :func:`_work`, stacked by shape.

    One function on purpose (the package's longest): split into seven steps inlined
    into it (start check, shifted starts, block times, grid fill, the shifted starts'
    event, a step's guard roots, the earliest event), each step took its per-mode arrays
    from the packs again, a reference-count pair per array per call in the inner loops:
    the headline "simulate case 5 5 s" of ``benchmarks/bench_simulate.py`` went from
    0.60 to 2.06 ms and "predict case 5 with sliding orbits" from 3.8 to 6.7 ms
    (``run.py --against``, one run).  The views are taken once, below."""
    stacks, taylors, ntay, augs, Ms, bs, dt, K = mp
    G2, F3, I4, B2, ngs = gp
    gf, gb, gx, v1, VV, Xg, tg, GD, d_known, cw = work
    n1 = n + 1
    stack = stacks[mi]
    taylor = taylors[mi]
    nty = ntay[mi]
    aug = augs[mi]
    M = Ms[mi]
    bvec = bs[mi]
    ng = ngs[mi]
    G = G2[mi, 0]
    Gd = G2[mi, 1]
    k = F3[mi, 0]
    kd = F3[mi, 1]
    absG = F3[mi, 2]
    kind = I4[mi, 0]
    prio = I4[mi, 1]
    pos = B2[mi, 0]
    sec = B2[mi, 1]
    xmax = _maxabs(x, n)
    finite = True
    for i in range(n):
        if not np.isfinite(x[i]):
            finite = False
    for i in range(ng):
        gf[_GF_SCALE, i] = absG[i] * xmax + abs(k[i])
        gf[_GF_G0, i] = _dot_row(G, i, x, n) + k[i]
        a = 0.0
        for q in range(n):
            a += abs(Gd[i, q])
        gf[_GF_ABS_GD, i] = a
    div_bad = False
    for i in range(ng):
        if kind[i] == 1 and gf[_GF_G0, i] < 0:
            div_bad = True
    if div_bad or not finite:
        for i in range(n):
            x_out[i] = x[i]
        return t_start, END_DIVERGED, 0, -1, 0.0
    # ---- start points: guards on their surface at the start
    rem = t_end - t_start
    h0 = min(dt, rem)
    any_on = False
    for i in range(ng):
        gb[_GB_ST_HAS, i] = False
        gb[_GB_ON, i] = abs(gf[_GF_G0, i]) <= _SURFACE_RTOL * gf[_GF_SCALE, i]
        if gb[_GB_ON, i]:
            any_on = True
    for i in range(n):
        v1[_V1_XA, i] = x[i]
    v1[_V1_XA, n] = 1.0
    nt0 = -1                      # -1: no first-step terms computed
    if any_on:
        nt0 = _step_taylor(taylor, nty, aug, dt, v1[_V1_XA], h0, VV[_VV_FIRST])
        for lev_i in range(3):
            tau0 = _TAU0_LEVELS[lev_i] * dt
            if nt0 > 0 and tau0 <= h0:
                _poly_state(VV[_VV_FIRST], nt0, tau0 / h0, v1[_V1_XS])
            else:
                _local_state(stack, aug, dt, v1[_V1_XA], tau0, VV[_VV_LOCAL], v1[_V1_XS])
            xsm = _maxabs_row(v1, 1, n)
            still = False
            for i in range(ng):
                if not gb[_GB_ON, i]:
                    continue
                g = _dot_rows(G, i, v1, 1, n) + k[i]
                sc = absG[i] * xsm + abs(k[i])
                good = abs(g) > _SURFACE_RTOL * sc
                if good or lev_i == 2:
                    gb[_GB_ST_HAS, i] = True
                    gf[_GF_ST_TAU, i] = tau0
                    for q in range(n):
                        gx[_GX_ST, i, q] = v1[_V1_XS, q]
                    gf[_GF_ST_G, i] = g
                    gf[_GF_ST_D, i] = _dot_rows(Gd, i, v1, 1, n) + kd[i]
                if good:
                    gb[_GB_ON, i] = False
                else:
                    still = True
            if not still:
                break
    for i in range(ng):
        if pos[i] and gf[_GF_G0, i] < 0 and kind[i] != 1 and not gb[_GB_ST_HAS, i]:
            return t_start, END_INCONSISTENT, 0, i, gf[_GF_G0, i]
    # ---- march over blocks of grid steps
    tau = 0.0
    first_block = True
    while True:
        left = rem - tau
        if left <= 0:
            for i in range(n):
                x_out[i] = v1[_V1_XA, i]
            return t_start + rem, END_END, 0, -1, 0.0
        # the block: grid points 0..m-1 at taus, regular ones (stack powers of xa) up to
        # n_reg - 1, then at most one shorter remainder step to the end of the run
        nfull = min(K, int(left / dt))
        if nfull >= 1:
            n_reg = nfull + 1
            m = n_reg
            for j in range(n_reg):
                tg[_TG_TAU, j] = tau + dt * j
            if nfull < K and tau + nfull * dt < rem:
                tg[_TG_TAU, m] = rem
                m += 1
        else:
            n_reg = 1
            m = 2
            tg[_TG_TAU, 0] = tau
            tg[_TG_TAU, 1] = rem
        use_left = first_block and any_on
        first_block = False
        filled = 0
        for j in range(m - 1):
            while filled <= j + 1:
                # the next chunk of grid points: states, finiteness, guard values
                stop = min(filled + _CHUNK, m)
                for jj in range(filled, stop):
                    if jj < n_reg:
                        # explicit indices, no slices: each slice costs an atomic
                        # reference-count pair (about 12 % of the kernel's time here)
                        for i in range(n1):
                            acc = 0.0
                            for q in range(n1):
                                acc += stack[jj, i, q] * v1[_V1_XA, q]
                            Xg[jj, i] = acc
                    else:
                        P = _phi(stack, aug, dt, tg[_TG_TAU, jj] - tg[_TG_TAU, jj - 1])
                        last = _mv(P, Xg[jj - 1])
                        for i in range(n1):
                            Xg[jj, i] = last[i]
                    for i in range(n):
                        if not np.isfinite(Xg[jj, i]):
                            jb = max(jj - 1, 0)
                            for q in range(n):
                                x_out[q] = Xg[jb, q]
                            return t_start + tg[_TG_TAU, jb], END_DIVERGED, 0, -1, 0.0
                    xmj = 0.0
                    for q in range(n):
                        if abs(Xg[jj, q]) > xmj:
                            xmj = abs(Xg[jj, q])
                    tg[_TG_XMAX, jj] = xmj
                    for i in range(ng):
                        s = 0.0
                        for q in range(n):
                            s += G[i, q] * Xg[jj, q]
                        GD[_GD_G, jj, i] = s + k[i]
                        d_known[jj, i] = False      # g' formed only where a dip needs it
                if filled == 0 and use_left:
                    for i in range(ng):
                        if gb[_GB_ST_HAS, i]:
                            GD[_GD_G, 0, i] = gf[_GF_ST_G, i]
                            GD[_GD_D, 0, i] = gf[_GF_ST_D, i]
                            d_known[0, i] = True
                    # the field points out of the mode right away: event at tau0
                    for i in range(ng):
                        if gb[_GB_ST_HAS, i] and pos[i] and gf[_GF_ST_G, i] < 0:
                            for q in range(n):
                                x_out[q] = gx[_GX_ST, i, q]
                            end, nxt = _event(mi, i, gp, sl_CA, sl_lo, sl_hi, gx[_GX_ST, i], n)
                            return t_start + gf[_GF_ST_TAU, i], end, nxt, -1, 0.0
                filled = stop
            hstep = tg[_TG_TAU, j + 1] - tg[_TG_TAU, j]
            have = False
            found = False
            t_min = 0.0
            for i in range(ng):
                gb[_GB_FR_OK, i] = False
                Gl = GD[_GD_G, j, i]
                Gr = GD[_GD_G, j + 1, i]
                cross = (Gl >= 0) and (Gr < 0)
                dip = (Gl > 0) and (Gr >= 0)
                if dip:
                    # the derivatives g' = Gd x + kd at the two ends, formed only when the
                    # bound |g'| <= |Gd|_1 max|x| + |kd| cannot rule the dip out (the
                    # margin 1e-9 covers the rounding of g' and of reach below): the
                    # decision is the same as with g' formed at every grid point
                    bl = (abs(GD[_GD_D, j, i]) if d_known[j, i]
                          else gf[_GF_ABS_GD, i] * tg[_TG_XMAX, j] + abs(kd[i]))
                    br = (abs(GD[_GD_D, j + 1, i]) if d_known[j + 1, i]
                          else gf[_GF_ABS_GD, i] * tg[_TG_XMAX, j + 1] + abs(kd[i]))
                    if min(Gl, Gr) > (hstep * max(bl, br) + 1e-3 * gf[_GF_SCALE, i]) * (1 + 1e-9):
                        dip = False
                if dip:
                    for jj in (j, j + 1):
                        if not d_known[jj, i]:
                            s = 0.0
                            for q in range(n):
                                s += Gd[i, q] * Xg[jj, q]
                            GD[_GD_D, jj, i] = s + kd[i]
                            d_known[jj, i] = True
                    Dl = GD[_GD_D, j, i]
                    Dr = GD[_GD_D, j + 1, i]
                    dip = (Dl < 0) and (Dr > 0)
                if dip:
                    # a minimum inside the step cannot undercut the lower sample by more
                    # than h max|g'| (plus the beyond-quadratic part): see filippov
                    reach = hstep * max(-Dl, Dr) + 1e-3 * gf[_GF_SCALE, i]
                    dip = min(Gl, Gr) <= reach
                if sec[i] and cross:
                    # sections need a crossing beyond round-off (sliding keeps y ~ 0)
                    cross = max(abs(Gl), abs(Gr)) > _SURFACE_RTOL * gf[_GF_SCALE, i]
                if not (cross or dip):
                    continue
                if not have:
                    have = True
                    if (j == 0 and tau == 0.0 and nt0 >= 0
                            and abs(hstep - min(dt, rem)) <= 1e-15 * dt):
                        nt = nt0
                        for a in range(nt0):
                            for q in range(n1):
                                VV[_VV_EVENT, a, q] = VV[_VV_FIRST, a, q]
                    else:
                        nt = _step_taylor(taylor, nty, aug, dt, Xg[j], hstep, VV[_VV_EVENT])
                u_lo = (gf[_GF_ST_TAU, i] / hstep
                        if (j == 0 and use_left and gb[_GB_ST_HAS, i]) else 0.0)
                tol = _SURFACE_RTOL * gf[_GF_SCALE, i] if kind[i] == 0 else 0.0
                r = _root(VV[_VV_EVENT], nt,
                          RootFlow(stack, aug, M, bvec, dt, Xg[j], hstep, G[i], k[i], n),
                          u_lo, cross, tol, v1[_V1_ROOT], cw)
                if r < 0:
                    continue
                t_ev = tg[_TG_TAU, j] + r
                gb[_GB_FR_OK, i] = True
                gf[_GF_FR_T, i] = t_ev
                for q in range(n1):
                    gx[_GX_FR, i, q] = v1[_V1_ROOT, q]
                if not found or t_ev < t_min:
                    t_min = t_ev
                found = True
            if found:
                # ties within _TIE_RTOL dt of the earliest: the lowest priority number,
                # then the earlier time, then the first guard (min(ties, key=(prio, t)))
                sel = -1
                for i in range(ng):
                    if gb[_GB_FR_OK, i] and gf[_GF_FR_T, i] <= t_min + _TIE_RTOL * dt:
                        if (sel < 0 or prio[i] < prio[sel]
                                or (prio[i] == prio[sel] and gf[_GF_FR_T, i] < gf[_GF_FR_T, sel])):
                            sel = i
                for q in range(n):
                    x_out[q] = gx[_GX_FR, sel, q]
                end, nxt = _event(mi, sel, gp, sl_CA, sl_lo, sl_hi, gx[_GX_FR, sel], n)
                return t_start + gf[_GF_FR_T, sel], end, nxt, -1, 0.0
        # no event in the block: the scan has formed every grid point (m >= 2)
        for i in range(n1):
            v1[_V1_XA, i] = Xg[m - 1, i]
        tau = tg[_TG_TAU, m - 1]


# ---------------------------------------------------------------- the advance loop
@_inline
def _zeno(recent, n_events, t1, max_switches, zeno_window):
    """Record the ``n_events``-th event time ``t1``; True if the run is Zeno.

    As the deque of ``advance``: with e_N the N-th event time, Zeno when
    N > max_switches and e_N - e_{N - max_switches + 1} < zeno_window.  ``recent`` is a
    ring buffer of the last max_switches times: e_N at (N-1) % ms, e_{N-ms+1} at N % ms.
    """
    recent[(n_events - 1) % max_switches] = t1
    return n_events > max_switches and t1 - recent[n_events % max_switches] < zeno_window


@_inline
def _next_start(end, x1, lp, nxt, n, x):
    """``x`` <- the start of the next segment after an event at ``x1``: on entering
    the sliding mode ``nxt`` the state is put exactly on its surface ``y = c`` along
    ``B`` (sliding moves on the surface)."""
    if end == END_ENTER:
        B = lp.V3[2]
        cy = (_dot(lp.V3[1], x1, n) - lp.S3[2, nxt]) / lp.CB
        for i in range(n):
            x[i] = x1[i] - B[i] * cy
    else:
        for i in range(n):
            x[i] = x1[i]


@_inline
def _advance(x0, mode0, t_end, mp, gp, lp, max_events, keep):
    """The event loop: segment after segment from ``x0`` in relay mode ``mode0`` until
    ``t_end`` [s], a section or guard ends the run, or ``max_events`` mode changes (-1:
    no limit).  Returns the arrays of its segments ``(n_seg, modes, t0s, t1s, X0, X1,
    ends, nexts, bad_i, bad_v)``; with ``keep`` False only the last segment's row (for
    return-map iterations, which need the end of the run only).  The package's only
    event loop, inlined into :func:`.driver._flow_job` at its one call site (its
    segment, :func:`_segment`, is compiled once).  ``mp, gp, lp``: the named
    packs (:class:`.packs.ModePack`, ``GuardPack``, ``LoopPack``)."""
    K = mp.K
    max_switches, zeno_window = lp.max_switches, lp.zeno_window
    codes = lp.codes
    n = x0.size
    cap = 64 if keep else 1
    modes = np.empty(cap, dtype=np.int64)
    t0s = np.empty(cap)
    t1s = np.empty(cap)
    X0 = np.empty((cap, n))
    X1 = np.empty((cap, n))
    ends = np.empty(cap, dtype=np.int64)
    nexts = np.empty(cap, dtype=np.int64)
    recent = np.empty(max_switches)
    x = x0.copy()
    mi = lp.index_of[mode0 + CODE_OFFSET]
    t = 0.0
    n_seg = 0
    n_events = 0
    x1 = np.empty(n)
    bad_i = -1
    bad_v = 0.0
    work = _work(n, K, gp.G2.shape[2])
    r = 0
    while True:
        t1, end, nxt, bad_i, bad_v = _segment(mi, x, t, t_end, mp, gp, lp.V3[0], lp.S3[0],
                                              lp.S3[1], n, x1, work)
        if keep:
            r = n_seg
            if r == cap:
                cap *= 2
                modes = _grow_1(modes, cap)
                nexts = _grow_1(nexts, cap)
                ends = _grow_1(ends, cap)
                t0s = _grow_1(t0s, cap)
                t1s = _grow_1(t1s, cap)
                X0 = _grow_2(X0, cap)
                X1 = _grow_2(X1, cap)
        modes[r] = codes[mi]
        t0s[r] = t
        t1s[r] = t1
        for i in range(n):
            X0[r, i] = x[i]
            X1[r, i] = x1[i]
        ends[r] = end
        nexts[r] = codes[nxt] if end <= END_SECTION else 0
        n_seg += 1
        if end == END_INCONSISTENT or end > END_EXIT:
            break
        n_events += 1
        if _zeno(recent, n_events, t1, max_switches, zeno_window):
            ends[r] = END_ZENO
            break
        if max_events >= 0 and n_events >= max_events:
            break
        _next_start(end, x1, lp, nxt, n, x)
        mi = nxt
        t = t1
    m = r + 1
    return (m, modes[:m], t0s[:m], t1s[:m], X0[:m], X1[:m], ends[:m], nexts[:m], bad_i,
            bad_v)


@_inline
def _grow_1(a, cap):
    """``a`` copied into a new array of length ``cap``."""
    out = np.empty(cap, dtype=a.dtype)
    for i in range(a.size):
        out[i] = a[i]
    return out


@_inline
def _grow_2(a, cap):
    out = np.empty((cap, a.shape[1]))
    for i in range(a.shape[0]):
        for j in range(a.shape[1]):
            out[i, j] = a[i, j]
    return out
