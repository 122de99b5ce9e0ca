"""Compiled modal kernels of the locus and the limit cycles (diagonalisable ``A``).

* :func:`locus_sums`, :func:`refine_crossings`: ``locus._Modal.sums`` and
  ``crossings._refine_modal``; :func:`assemble_grid`, :func:`sign_brackets`: the sample
  grid and the sign-change brackets of ``crossings.limit_cycles``;
* :func:`symmetric_waveform`, :func:`modal_waveform`: ``cycles.exact_waveform``;
* :func:`build_core`: the core of :func:`castor_tsypkin.relay.cycles.build_limit_cycles`.

The build is a port of the batched numpy build, cycle by cycle in scalar complex arithmetic: the
exact start ``x0``, the exact samples of ``y`` and of every state on the serial build's
grid, the one-switch check (first interior sign change of ``y + eps``, in-step dips
located by safeguarded Newton on the exact modal expression) and the peaks of ``|y|``
and ``|x_i|`` refined at interior stationary points.  The batched numpy version is the
tests' oracle (``tests/oracles/numpy_cycles.py``; ``tests/test_kernel.py`` compares the
two on every paper case); the switch conditions and multipliers stay in numpy.
"""
from __future__ import annotations

import cmath
import math

import numpy as np

from .jit import _internal, _njit, entry
from .linalg import _mv, _phi1
from .packs import _TRUE

__all__ = ["build_core", "modal_waveform", "symmetric_waveform", "locus_sums",
           "refine_crossings", "assemble_grid", "sign_brackets"]

_EPS4 = 4 * np.finfo(float).eps
#: modal_waveform recomputes e^{lam t} directly every this many samples
_ANCHOR = 16


@_internal
def _cexp(z):
    """``e^z``; a real exponential when ``z`` is real (a third of the cost)."""
    if z.imag == 0.0:
        return complex(math.exp(z.real), 0.0)
    return cmath.exp(z)


@_internal
def _val_der(s, lam, c0, beta, w):
    """``(Re sum w (e^{lam s} c0 + s phi1(lam s) beta), Re sum w e^{lam s}(lam c0 + beta))``."""
    v = 0.0
    d = 0.0
    for j in range(lam.size):
        z = lam[j] * s
        e = _cexp(z)
        p1 = _phi1(z, e)
        v += (w[j] * (e * c0[j] + s * p1 * beta[j])).real
        d += (w[j] * e * (lam[j] * c0[j] + beta[j])).real
    return v, d


@_internal
def _der_der2(s, lam, c0, beta, w):
    """``(f'(s), f''(s))`` of the row ``w``."""
    d = 0.0
    d2 = 0.0
    for j in range(lam.size):
        e = _cexp(lam[j] * s)
        P = (lam[j] * c0[j] + beta[j]) * w[j]
        d += (e * P).real
        d2 += (e * lam[j] * P).real
    return d, d2


#: the ``kind`` of :func:`_nbb` as typed scalars (a literal 0 and 1 compiled it twice)
_ZERO_OF_F = np.int64(0)
_ZERO_OF_DF = np.int64(1)


@_internal
def _nbb(kind, lo, hi, f_lo, f_hi, tol, ftol, shift, lam, c0, beta, w):
    """Scalar form of ``roots.newton_bracketed_batch``.

    ``kind`` 0: the zero of ``f + shift`` (``f, f'`` from :func:`_val_der`); 1: the zero
    of ``f'`` (from :func:`_der_der2`).
    """
    s = lo - f_lo * (hi - lo) / (f_hi - f_lo)
    if not (s > lo and s < hi):
        s = 0.5 * (lo + hi)
    neg_lo = f_lo < 0
    if (f_lo < 0) == (f_hi < 0):
        return lo if abs(f_lo) <= abs(f_hi) else hi
    for _ in range(60):
        if kind == 0:
            f1, f2 = _val_der(s, lam, c0, beta, w)
            f1 += shift
        else:
            f1, f2 = _der_der2(s, lam, c0, beta, w)
        if (f1 < 0) == neg_lo:
            lo = s
        else:
            hi = s
        step = -f1 / f2
        tl = tol + _EPS4 * abs(s)
        done = (abs(f1) <= ftol) or (abs(step) <= tl) or (hi - lo <= tl)
        s_new = s if done else s + step
        width = hi - lo
        if s_new > hi and s_new < hi + width:
            s_new = hi
        if s_new < lo and s_new > lo - width:
            s_new = lo
        bad = (not done) and (not (s_new >= lo) or not (s_new <= hi)
                              or not math.isfinite(s_new))
        if bad:
            s_new = 0.5 * (lo + hi)
        if s_new == s:
            done = True
        if f1 != 0:
            s = s_new
        if done:
            break
    return s


@_njit
def _build_core(omegas, lam, Vinv, VwT, B, C, d, eps, rho):
    """``(x0, first_change, best)`` of every cycle (see ``cycles.build_limit_cycles``).

    ``lam``, ``Vinv`` hold one member of each complex-conjugate pair and ``VwT`` the
    matching eigenvector columns, transposed and doubled for the pairs (the partner's
    term is the conjugate of the member's: the states are real), as
    ``cycles._Propagator``.  ``first_change`` is NaN where ``y + eps`` keeps its sign
    inside the half period; ``best[i]`` holds the peaks of ``|y|`` and then of every
    ``|x_k|``.
    """
    m = omegas.size
    nk = lam.size
    n = VwT.shape[1]
    nr = n + 1
    x0s = np.zeros((m, n))
    first = np.full(m, np.nan)
    best = np.zeros((m, nr))
    cB = np.zeros(nk, dtype=np.complex128)
    for j in range(nk):
        acc = 0j
        for q in range(n):
            acc += Vinv[j, q] * B[q]
        cB[j] = acc
    beta = -d * cB
    # rows: y, then every state, in modal coordinates (weights included)
    WR = np.zeros((nr, nk), dtype=np.complex128)
    for j in range(nk):
        acc = 0j
        for q in range(n):
            acc += C[q] * VwT[j, q]
        WR[0, j] = acc
        for r in range(n):
            WR[r + 1, j] = VwT[j, r]
    c0 = np.zeros(nk, dtype=np.complex128)
    fz = np.zeros(nk, dtype=np.complex128)
    for i in range(m):
        h = math.pi / omegas[i]
        for j in range(nk):
            zq = lam[j] * (h / 2)
            if abs(zq) < 1e-4:
                fz[j] = (h / 2) * (1.0 - zq * zq / 3.0)
            else:
                fz[j] = cmath.tanh(zq) / lam[j]
        for r in range(n):
            acc = 0.0
            for j in range(nk):
                acc += (VwT[j, r] * (fz[j] * cB[j])).real
            x0s[i, r] = d * acc
        for j in range(nk):
            acc = 0j
            for q in range(n):
                acc += Vinv[j, q] * x0s[i, q]
            c0[j] = acc
        steps = max(64, int(math.ceil(h * rho / 0.2)))
        dt = h / steps
        T = steps + 1
        vals = np.empty((T, nr))
        ders = np.empty((T, nr))
        tk = np.empty(T)
        xi = np.empty(nk, dtype=np.complex128)
        xid = np.empty(nk, dtype=np.complex128)
        # e^{lam t} advanced by one factor per sample, recomputed directly every
        # _ANCHOR samples (as modal_waveform): rounding stays at a few ulps
        fac = np.empty(nk, dtype=np.complex128)
        ek = np.empty(nk, dtype=np.complex128)
        for j in range(nk):
            fac[j] = _cexp(dt * lam[j])
        for k in range(T):
            t = k * dt
            tk[k] = t
            for j in range(nk):
                z = t * lam[j]
                if k % _ANCHOR == 0:
                    ek[j] = _cexp(z)
                else:
                    ek[j] = ek[j] * fac[j]
                e = ek[j]
                p1 = _phi1(z, e)
                xi[j] = e * c0[j] + t * p1 * beta[j]
                xid[j] = e * (lam[j] * c0[j] + beta[j])
            for r in range(nr):
                a = 0.0
                b = 0.0
                for j in range(nk):
                    a += (xi[j] * WR[r, j]).real
                    b += (xid[j] * WR[r, j]).real
                vals[k, r] = a
                ders[k, r] = b
        dscale = np.empty(nr)
        for r in range(nr):
            mx = 0.0
            for k in range(T):
                if abs(ders[k, r]) > mx:
                    mx = abs(ders[k, r])
            dscale[r] = max(mx, 1e-300)
        # --- the one-switch check on y: f = y + eps must stay > 0 inside (0, h)
        ymax = 0.0
        for k in range(T):
            if abs(vals[k, 0]) > ymax:
                ymax = abs(vals[k, 0])
        scale = max(max(ymax, abs(eps)), 1e-300)
        tol = 1e-10 * scale
        w0 = WR[0]
        fc = np.nan
        for k in range(1, T - 1):
            if vals[k, 0] + eps < -tol:
                i0 = k - 1
                f0 = vals[i0, 0] + eps
                if f0 > tol:
                    fc = _nbb(_ZERO_OF_F, tk[i0], tk[k], f0, vals[k, 0] + eps, 1e-14 * dt,
                              1e-15 * scale, eps, lam, c0, beta, w0)
                else:
                    fc = tk[i0]
                break
        # dips between samples (f' from < 0 to > 0 inside a step, low enough to reach 0)
        for k in range(T - 1):
            fa = vals[k, 0] + eps
            fb = vals[k + 1, 0] + eps
            da = ders[k, 0]
            db = ders[k + 1, 0]
            if not (da < 0 and db > 0):
                continue
            if not (min(fa, fb) <= 0.5 * dt * max(abs(da), abs(db)) + tol):
                continue
            ts = _nbb(_ZERO_OF_DF, tk[k], tk[k + 1], da, db, 1e-14 * dt, 1e-15 * dscale[0], 0.0,
                      lam, c0, beta, w0)
            fmin = _val_der(ts, lam, c0, beta, w0)[0] + eps
            if ts > 1e-9 * dt and ts < h - 1e-9 * dt and fmin < -tol:
                z0 = _nbb(_ZERO_OF_F, tk[k], ts, fa, fmin, 1e-14 * dt, 1e-15 * scale, eps, lam, c0,
                          beta, w0)
                if not (fa > tol):
                    z0 = tk[k]
                if not (fc <= z0):
                    fc = z0
        first[i] = fc
        # --- peaks of |y| and |x_k|: sampled maximum, refined at stationary points
        for r in range(nr):
            mx = 0.0
            for k in range(T):
                if abs(vals[k, r]) > mx:
                    mx = abs(vals[k, r])
            best[i, r] = mx
        for r in range(nr):
            sampled = best[i, r]
            w = WR[r]
            for k in range(T - 1):
                da = ders[k, r]
                db = ders[k + 1, r]
                if not (np.sign(da) * np.sign(db) < 0):
                    continue
                slack = 0.5 * dt * max(abs(da), abs(db))
                if not (max(abs(vals[k, r]), abs(vals[k + 1, r])) + slack >= sampled):
                    continue
                ts = _nbb(_ZERO_OF_DF, tk[k], tk[k + 1], da, db, 1e-14 * dt, 1e-15 * dscale[r], 0.0,
                          lam, c0, beta, w)
                v = abs(_val_der(ts, lam, c0, beta, w)[0])
                if v > best[i, r]:
                    best[i, r] = v
    return x0s, first, best


@_internal
def modal_waveform(t, h, x0, lam, Vinv, VwT, bvec):
    """Exact states at the times ``t`` (ascending) of a symmetric cycle: ``x(t)`` from
    ``x0`` under ``x' = A x + b`` on the first half period, ``-x(t - h)`` on the second
    (as ``cycles.exact_waveform``), in modal coordinates.

    ``lam``, ``Vinv`` hold one member of each complex-conjugate pair and ``VwT`` the
    matching eigenvector columns, transposed and doubled for the pairs (the partner's
    term is the conjugate), as ``linear.Propagator``.  The times must be
    equally spaced (a ``linspace``): ``e^{lam t}`` is advanced by one factor per sample
    and recomputed directly every ``_ANCHOR`` (16) samples and at the half period.
    """
    nk = lam.size
    n = VwT.shape[1]
    c0 = np.zeros(nk, dtype=np.complex128)
    cb = np.zeros(nk, dtype=np.complex128)
    for j in range(nk):
        a = 0j
        b = 0j
        for q in range(n):
            a += Vinv[j, q] * x0[q]
            b += Vinv[j, q] * bvec[q]
        c0[j] = a
        cb[j] = b
    X = np.empty((t.size, n))
    xi = np.empty(nk, dtype=np.complex128)
    e = np.empty(nk, dtype=np.complex128)
    r = np.empty(nk, dtype=np.complex128)
    step = t[1] - t[0] if t.size > 1 else 0.0
    for j in range(nk):
        r[j] = _cexp(lam[j] * step)
    half_prev = -1
    since = 0
    for k in range(t.size):
        s = t[k]
        sign = 1.0
        half = 0
        if s >= h:
            s = s - h
            sign = -1.0
            half = 1
        # e^{lam s}: direct every ANCHOR samples and after the half-period wrap, else
        # one factor e^{lam step} per sample (rounding grows by < ANCHOR ulp)
        if half != half_prev or since >= _ANCHOR:
            for j in range(nk):
                e[j] = _cexp(lam[j] * s)
            since = 0
        else:
            for j in range(nk):
                e[j] = e[j] * r[j]
        since += 1
        half_prev = half
        for j in range(nk):
            xi[j] = e[j] * c0[j] + s * _phi1(lam[j] * s, e[j]) * cb[j]
        for q in range(n):
            acc = 0.0
            for j in range(nk):
                acc += VwT[j, q].real * xi[j].real - VwT[j, q].imag * xi[j].imag
            X[k, q] = sign * acc
    return X


# ---------------------------------------------------------------- the exact locus
@_internal
def _locus_one(w, lam, r, weight, want_d):
    """``(Re F, Im F, d Im F / d omega)`` at one ``omega`` (see ``locus._Modal.sums``)."""
    half_h = math.pi / (2.0 * w)
    s_t = 0.0
    s_tc = 0.0
    s_d = 0.0
    for j in range(lam.size):
        z = lam[j] * half_h
        if z.imag == 0.0:
            t = complex(math.tanh(z.real), 0.0)     # a real mode: real tanh, cheaper
        else:
            t = cmath.tanh(z)
        if abs(z) < 1e-4:
            tc = 1.0 - z * z / 3.0 + 2.0 * z ** 4 / 15.0
        else:
            tc = t / z
        s_t += weight[j] * (t * r[j]).real
        s_tc += weight[j] * (tc * r[j]).real
        if want_d:
            s_d += weight[j] * ((1.0 - t * t) * r[j]).real
    re = -(math.pi / 4.0) * s_t / w
    im = -(math.pi / 4.0) * half_h * s_tc
    return re, im, (math.pi ** 2 / (8.0 * w * w)) * s_d


@_njit
def _locus_sums(omega, lam, r, weight, want_d):
    """``Re F``, ``Im F`` and (if ``want_d``) ``d Im F / d omega`` of the exact locus at
    every ``omega`` [rad/s]: ``locus._Modal.sums`` for the modes ``lam`` with residues
    ``r`` (``weight`` 2 for one member of a conjugate pair, 1 otherwise)."""
    m = omega.size
    re = np.empty(m)
    im = np.empty(m)
    d = np.zeros(m)
    for i in range(m):
        a, b, c = _locus_one(omega[i], lam, r, weight, want_d)
        re[i] = a
        im[i] = b
        d[i] = c
    return re, im, d


@_njit
def _refine_crossings(a, b, g_a, g_b, level, rtol, lam, r, weight, max_iter):
    """Roots of ``Im F = level`` in the brackets ``[a_i, b_i]``: the scalar form of
    ``crossings._refine_modal`` (regula falsi start, Newton with the exact
    ``d Im F / d omega``, bisection when a step leaves the shrinking bracket, to
    ``rtol`` relative).  Returns ``(omega, Re F, d Im F / d omega)`` at the roots."""
    m = a.size
    w_out = np.empty(m)
    re_out = np.empty(m)
    d_out = np.empty(m)
    for i in range(m):
        lo = a[i]
        hi = b[i]
        s_lo = np.sign(g_a[i])
        w = lo - g_a[i] * (hi - lo) / (g_b[i] - g_a[i])
        if not (w > lo and w < hi):
            w = 0.5 * (lo + hi)
        tol = rtol * lo
        re, im, dim = _locus_one(w, lam, r, weight, _TRUE)
        for _ in range(max_iter):
            g = im - level
            if np.sign(g) == s_lo:
                lo = w
            elif g != 0:
                hi = w
            newton = -g / dim
            done = g == 0 or abs(newton) <= tol or hi - lo <= tol
            if done:
                break
            w_new = w + newton
            if not (w_new > lo) or not (w_new < hi) or not math.isfinite(w_new):
                w_new = 0.5 * (lo + hi)
            w = w_new
            re, im, dim = _locus_one(w, lam, r, weight, _TRUE)
        re, im, dim = _locus_one(w, lam, r, weight, _TRUE)
        w_out[i] = w
        re_out[i] = re
        d_out[i] = dim
    return w_out, re_out, d_out


@_njit
def _symmetric_waveform(n_points, h, x0, lam, Vinv, VwT, bvec, C, d):
    """``(t, x, y, w)`` of ``cycles.exact_waveform`` in one call: the times of
    ``numpy.linspace(0, 2 h, n_points)``, the states by :func:`modal_waveform` (for an
    odd ``n_points``, whose middle sample is ``t = h``, the first half only, mirrored),
    the relay input ``y = C x`` and the relay output ``w`` (``-d``, then ``+d``)."""
    t = np.empty(n_points)
    if n_points > 1:
        step = 2.0 * h / (n_points - 1)
        for k in range(n_points):
            t[k] = k * step
        t[n_points - 1] = 2.0 * h
    elif n_points == 1:
        t[0] = 0.0
    m = (n_points - 1) // 2
    if n_points >= 3 and (n_points - 1) % 2 == 0:
        # t_m = h: the second half is the mirror image of the first, x(t + h) = -x(t)
        # (its times agree with t_k - h to rounding of t, ~1e-16 s)
        Xh = modal_waveform(t[:m], h, x0, lam, Vinv, VwT, bvec)
        n = Xh.shape[1]
        X = np.empty((n_points, n))
        for k in range(m):
            for q in range(n):
                X[k, q] = Xh[k, q]
        for k in range(m, n_points):
            for q in range(n):
                X[k, q] = -X[k - m, q]
    else:
        X = modal_waveform(t, h, x0, lam, Vinv, VwT, bvec)
    y = _mv(X, C)
    w = np.empty(n_points)
    for k in range(n_points):
        w[k] = -d if t[k] < h else d
    return t, X, y, w


# ---------------------------------------------------------------- the crossing search
@_njit
def _assemble_grid(lo, hi, n_base, poles, per_gap, extra):
    """The sample frequencies of ``crossings.crossing_grid``: ``n_base`` log-spaced points
    over ``[lo, hi]`` (the edges exact), ``per_gap`` Chebyshev-like points in every gap
    between consecutive breakpoints (``lo``, the ``poles``, ``hi``) and the ``extra``
    points; those outside the band or within 1e-9 (relative) of a pole are dropped.  The
    rest is returned unsorted, with repeats: the caller sorts it (``np.unique``; numba's
    ``np.sort`` was ~1 s of the first compile)."""
    n_gap = poles.size + 1
    pts = np.empty(n_base + n_gap * per_gap + extra.size)
    a = math.log(lo)
    step = (math.log(hi) - a) / (n_base - 1)
    for i in range(n_base):
        pts[i] = math.exp(a + i * step)
    pts[0] = lo
    pts[n_base - 1] = hi
    m = n_base
    for g in range(n_gap):
        ea = lo if g == 0 else poles[g - 1]
        eb = hi if g == n_gap - 1 else poles[g]
        for j in range(1, per_gap + 1):
            t = 0.5 * (1 - math.cos(math.pi * (j / (per_gap + 1))))
            pts[m] = ea + (eb - ea) * t
            m += 1
    for i in range(extra.size):
        pts[m] = extra[i]
        m += 1
    keep = np.empty(m)
    k = 0
    for i in range(m):
        p = pts[i]
        if not (p >= lo and p <= hi):
            continue
        near = False
        for q in range(poles.size):
            if abs(p - poles[q]) <= 1e-9 * p:
                near = True
                break
        if not near:
            keep[k] = p
            k += 1
    return keep[:k]


@_njit
def _sign_brackets(g, ok, gap, noise):
    """Consecutive trusted samples (``ok`` and ``|g| > noise``) in the same gap between
    poles where ``g`` changes sign: the index pairs ``(lo_i, hi_i)`` (as
    ``crossings.limit_cycles``; a sample at a root itself is skipped over)."""
    m = g.size
    lo_i = np.empty(m, dtype=np.int64)
    hi_i = np.empty(m, dtype=np.int64)
    nb = 0
    prev = -1
    prev_s = 0.0
    for i in range(m):
        if not ok[i] or not (abs(g[i]) > noise):
            continue
        s = 1.0 if g[i] > 0 else -1.0
        if prev >= 0 and gap[prev] == gap[i] and prev_s * s < 0:
            lo_i[nb] = prev
            hi_i[nb] = i
            nb += 1
        prev = i
        prev_s = s
    return lo_i[:nb], hi_i[:nb]


# the Python entry points (the first call runs jit.FIRST_USE)
build_core = entry(_build_core)
locus_sums = entry(_locus_sums)
refine_crossings = entry(_refine_crossings)
symmetric_waveform = entry(_symmetric_waveform)
assemble_grid = entry(_assemble_grid)
sign_brackets = entry(_sign_brackets)
