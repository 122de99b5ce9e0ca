"""Small dense linear algebra of the kernels: products, the 1-norm, a solve, the Padé
exponential, the step maps ``Phi(t)`` from a stack of grid powers, the Taylor terms of a
step and the Horner evaluation of a root's polynomial.

Written as loops over the (n + 1)-element augmented states: at n = 5 a numpy call costs
more than the arithmetic.
"""
from __future__ import annotations

import math

import numpy as np

from .jit import _inline, _internal, _njit, entry

_EPS4 = 4 * np.finfo(float).eps
_PADE13 = np.array((64764752532480000.0, 32382376266240000.0, 7771770303897600.0,
                    1187353796428800.0, 129060195264000.0, 10559470521600.0, 670442572800.0,
                    33522128640.0, 1323241920.0, 40840800.0, 960960.0, 16380.0, 182.0, 1.0))
_THETA13 = 5.371920351148152

#: the one series cut-off of the phi function ``phi1(z) = (e^z - 1)/z``: below it the
#: series ``sum_k z^k/(k+1)!`` to the 8 terms of :data:`PHI1_SERIES_TERMS` (truncation
#: below ``0.01^8/9! < 3e-22``), above it ``(e^z - 1)/z`` (cancellation at most
#: ``eps/|z| <= 2.2e-14`` relative); ``relay.linear.phi1`` is its batched numpy face
PHI1_SERIES_CUTOFF = 1e-2
PHI1_SERIES_TERMS = (1.0, 1.0 / 2, 1.0 / 6, 1.0 / 24, 1.0 / 120, 1.0 / 720, 1.0 / 5040,
                     1.0 / 40320)

__all__ = ["phi_compiled", "taylor_terms_compiled", "krylov_compiled",
           "PHI1_SERIES_CUTOFF", "PHI1_SERIES_TERMS"]


@_inline
def _phi1(z, e):
    """``(e^z - 1)/z`` of one complex ``z`` whose exponential ``e`` the caller has
    formed; the series below :data:`PHI1_SERIES_CUTOFF` (see there)."""
    if abs(z) < PHI1_SERIES_CUTOFF:
        acc = z * 0.0 + PHI1_SERIES_TERMS[7]
        for k in range(6, -1, -1):
            acc = acc * z + PHI1_SERIES_TERMS[k]
        return acc
    return (e - 1.0) / z


# ---------------------------------------------------------------- small linear algebra
@_internal
def _mm(A, B):
    n, m = A.shape
    p = B.shape[1]
    out = np.zeros((n, p))
    for i in range(n):
        for k in range(m):
            a = A[i, k]
            if a != 0.0:
                for j in range(p):
                    out[i, j] += a * B[k, j]
    return out


@_internal
def _mm_into(A, B, out):
    n, m = A.shape
    p = B.shape[1]
    for i in range(n):
        for j in range(p):
            out[i, j] = 0.0
        for k in range(m):
            a = A[i, k]
            if a != 0.0:
                for j in range(p):
                    out[i, j] += a * B[k, j]


@_inline
def _mv(A, x):
    n, m = A.shape
    out = np.empty(n)
    for i in range(n):
        s = 0.0
        for k in range(m):
            s += A[i, k] * x[k]
        out[i] = s
    return out


@_inline
def _dot(a, b, n):
    s = 0.0
    for i in range(n):
        s += a[i] * b[i]
    return s


@_inline
def _dot_row(A, i, x, n):
    """``_dot(A[i], x, n)`` without the slice."""
    s = 0.0
    for q in range(n):
        s += A[i, q] * x[q]
    return s


@_inline
def _dot_rows(A, i, X, r, n):
    """``_dot(A[i], X[r], n)`` without the slices."""
    s = 0.0
    for q in range(n):
        s += A[i, q] * X[r, q]
    return s


@_inline
def _maxabs_row(X, r, n):
    """``_maxabs(X[r], n)`` without the slice."""
    m = 0.0
    for i in range(n):
        v = abs(X[r, i])
        if v > m:
            m = v
    return m


@_inline
def _maxabs(x, n):
    m = 0.0
    for i in range(n):
        v = abs(x[i])
        if v > m:
            m = v
    return m


@_internal
def _solve(A, B):
    """``A^-1 B`` by Gaussian elimination with partial pivoting (LAPACK's ``gesv``
    algorithm; ``A`` is the well-conditioned Padé denominator)."""
    n = A.shape[0]
    p = B.shape[1]
    A = A.copy()
    X = B.copy()
    for c in range(n):
        piv = c
        big = abs(A[c, c])
        for r in range(c + 1, n):
            if abs(A[r, c]) > big:
                big = abs(A[r, c])
                piv = r
        if piv != c:
            for j in range(n):
                tmp = A[c, j]
                A[c, j] = A[piv, j]
                A[piv, j] = tmp
            for j in range(p):
                tmp = X[c, j]
                X[c, j] = X[piv, j]
                X[piv, j] = tmp
        d = A[c, c]
        for r in range(c + 1, n):
            f = A[r, c] / d
            if f != 0.0:
                for j in range(c + 1, n):
                    A[r, j] -= f * A[c, j]
                for j in range(p):
                    X[r, j] -= f * X[c, j]
    for c in range(n - 1, -1, -1):
        d = A[c, c]
        for j in range(p):
            s = X[c, j]
            for q in range(c + 1, n):
                s -= A[c, q] * X[q, j]
            X[c, j] = s / d
    return X


@_internal
def _comb(P, c0, c1, c2, c3):
    """``c0 I + c1 A^2 + c2 A^4 + c3 A^6`` from the stack ``P``."""
    n = P.shape[1]
    out = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            out[i, j] = c0 * P[0, i, j] + c1 * P[1, i, j] + c2 * P[2, i, j] + c3 * P[3, i, j]
    return out


@_internal
def _expm(M, t):
    """``expm(M t)`` by Padé(13) with scaling and squaring (the algorithm of
    ``filippov._expm``).  Written as loops into a few arrays, without array expressions
    (``aug * t``, ``V + U``): each of those compiles to a broadcasting loop nest, and
    this function's code is optimised and emitted again in every kernel that calls it
    (the first ``predict`` after installing compiles ~20 of them)."""
    n = M.shape[0]
    nrm = 0.0
    for j in range(n):
        s = 0.0
        for i in range(n):
            s += abs(M[i, j] * t)
        if s > nrm:
            nrm = s
    R = np.zeros((n, n))
    if nrm == 0.0:
        for i in range(n):
            R[i, i] = 1.0
        return R
    sq = 0
    if nrm > _THETA13:
        sq = max(0, int(math.ceil(math.log2(nrm / _THETA13))))
    # powers I, A^2, A^4, A^6 of A = M t / 2^sq as one stack
    A = np.empty((n, n))
    f = 0.5 ** sq
    for i in range(n):
        for j in range(n):
            A[i, j] = (M[i, j] * t) * f
    P = np.zeros((4, n, n))
    for i in range(n):
        P[0, i, i] = 1.0
    _mm_into(A, A, P[1])
    _mm_into(P[1], P[1], P[2])
    _mm_into(P[2], P[1], P[3])
    b = _PADE13
    # U = A (A^6 W1 + W2), V = A^6 Z1 + Z2: both products land in R, then
    # R <- (V - U)^-1 (V + U)
    W = _comb(P, 0.0, b[9], b[11], b[13])
    _mm_into(P[3], W, R)
    W = _comb(P, b[1], b[3], b[5], b[7])
    for i in range(n):
        for j in range(n):
            W[i, j] += R[i, j]
    U = _mm(A, W)
    W = _comb(P, 0.0, b[8], b[10], b[12])
    _mm_into(P[3], W, R)
    W = _comb(P, b[0], b[2], b[4], b[6])
    for i in range(n):
        for j in range(n):
            v = R[i, j] + W[i, j]
            A[i, j] = v - U[i, j]
            W[i, j] = v + U[i, j]
    R = _solve(A, W)
    for _ in range(sq):
        R = _mm(R, R)
    return R


@_njit
def _phi(stack, aug, dt, t):
    """``expm(aug t)`` as in ``_Mode.phi``: direct up to one grid step, beyond it the
    extended-precision powers of the step times the remainder's exponential."""
    if t <= dt * (1 + 1e-12):
        return _expm(aug, t)
    k = int(t // dt)
    r = t - k * dt
    P = _stack_power(stack, k)
    if r > 0:
        return _mm(P, _expm(aug, r))
    return P


@_internal
def _stack_power(stack, k):
    """``Phi(dt)^k`` from the stack of ``Phi(j dt)``, ``j = 0..K``: a copy of entry
    ``k mod K`` times ``k // K`` factors of the last."""
    K = stack.shape[0] - 1
    if k % K:
        P = stack[k % K].copy()
    else:
        P = np.eye(stack.shape[1])
    for _ in range(k // K):
        P = _mm(stack[K], P)
    return P


#: ``expm(aug t)`` of a mode (see ``linear.LinearMode.phi``), compiled: ``(stack, aug, dt,
#: t)``
phi_compiled = entry(_phi)


@_internal
def _phi_taylor(stack, taylor, nt, aug, dt, t):
    """``expm(aug t)`` as :func:`_phi`, with the exponential of the part of ``t`` up to
    one grid step ``u dt`` summed from the mode's Taylor terms, ``sum_j T_j u^j``
    (``T_j = (aug dt)^j / j!``, formed in a balanced basis and cut below rounding for
    ``u <= 1``: see ``filippov._taylor_stack``) instead of a scaled Pade approximant:
    the same matrix to rounding at a fifth of the cost.  Without Taylor terms
    (``nt == 0``) it is :func:`_phi`."""
    if nt == 0:
        return _phi(stack, aug, dt, t)
    n1 = aug.shape[0]
    if t <= dt:
        k = 0
        r = t
    else:
        k = int(t // dt)
        r = t - k * dt
    R = np.empty((n1, n1))
    u = r / dt
    for i in range(n1):
        for q in range(n1):
            R[i, q] = taylor[nt - 1, i, q]
    for j in range(nt - 2, -1, -1):
        for i in range(n1):
            for q in range(n1):
                R[i, q] = R[i, q] * u + taylor[j, i, q]
    if k == 0:
        return R
    return _mm(_stack_power(stack, k), R)


@_njit
def _krylov(aug, xa, h, V):
    """Taylor terms ``(h aug)^j xa / j!`` into ``V`` (60 rows); returns the count, or 0
    when the terms show transient growth or do not converge (see ``_krylov``)."""
    n1 = xa.size
    nt = 18
    for i in range(n1):
        V[0, i] = xa[i]
    Mh = aug * h
    for j in range(1, nt):
        for i in range(n1):
            s = 0.0
            for k in range(n1):
                s += Mh[i, k] * V[j - 1, k]
            V[j, i] = s / j
    while True:
        peak = 0.0
        for j in range(nt):
            m = _maxabs(V[j], n1)
            if m > peak:
                peak = m
        if (_maxabs(V[nt - 1], n1) <= 1e-18 * peak
                and _maxabs(V[nt - 2], n1) <= 1e-18 * peak):
            break
        if nt >= 60:
            return 0
        for i in range(n1):
            s = 0.0
            for k in range(n1):
                s += Mh[i, k] * V[nt - 1, k]
            V[nt, i] = s / nt
        nt += 1
    tot = 0.0
    for i in range(n1):
        s = 0.0
        for j in range(nt):
            s += V[j, i]
        if abs(s) > tot:
            tot = abs(s)
    if peak > 1e4 * max(tot, 1e-300):
        return 0
    return nt


#: the Taylor terms of one step of the flow, compiled: ``(aug, xa, h, V) -> count``
krylov_compiled = entry(_krylov)


@_internal
def _step_taylor(taylor, ntay, aug, dt, xa, h, V):
    """Taylor terms of a step of length ``h`` into ``V``; the count (0: none)."""
    n1 = xa.size
    if ntay > 0 and abs(h - dt) <= 1e-12 * dt:
        for j in range(ntay):
            for i in range(n1):
                s = 0.0
                for k in range(n1):
                    s += taylor[j, i, k] * xa[k]
                V[j, i] = s
        return ntay
    return _krylov(aug, xa, h, V)


@_inline
def _poly_state(V, nt, u, out):
    n1 = V.shape[1]
    for i in range(n1):
        out[i] = V[0, i]
    w = 1.0
    for j in range(1, nt):
        w *= u
        for i in range(n1):
            out[i] += w * V[j, i]


@_internal
def _local_state(stack, aug, dt, xa, s, Vtmp, out):
    n1 = xa.size
    if s == 0:
        for i in range(n1):
            out[i] = xa[i]
        return
    if s <= dt * (1 + 1e-12):
        nt = _krylov(aug, xa, s, Vtmp)
        if nt > 0:
            for i in range(n1):
                acc = 0.0
                for j in range(nt):
                    acc += Vtmp[j, i]
                out[i] = acc
            return
    P = _phi(stack, aug, dt, s)
    for i in range(n1):
        acc = 0.0
        for k in range(n1):
            acc += P[i, k] * xa[k]
        out[i] = acc




@_inline
def _horner(C, r, nc, u):
    """``(p(u), p'(u))`` of the polynomial with coefficients ``C[r, :nc]`` (highest
    power first)."""
    p = 0.0
    dp = 0.0
    for i in range(nc):
        dp = dp * u + p
        p = p * u + C[r, i]
    return p, dp


@_inline
def _flow_state(u, stack, aug, dt, xa, h, n):
    P = _phi(stack, aug, dt, u * h)
    return _mv(P, xa)




# ---------------------------------------------------------------- flow set-up
@_njit
def _taylor_terms(Bm, max_terms):
    """The Taylor terms ``Bm^j / j!``, ``j = 0..``, of a (balanced) step matrix, cut when
    two consecutive terms have a 1-norm below 1e-18; the port of the loop of
    ``filippov._taylor_stack``."""
    n1 = Bm.shape[0]
    out = np.zeros((max_terms, n1, n1))
    for i in range(n1):
        out[0, i, i] = 1.0
    small = 0
    count = max_terms
    for j in range(1, max_terms):
        T = _mm(out[j - 1], Bm)
        nrm = 0.0
        for c in range(n1):
            s = 0.0
            for r in range(n1):
                T[r, c] /= j
                s += abs(T[r, c])
            if s > nrm:
                nrm = s
        # element by element: an array assignment would compile numba's shape-mismatch
        # message (its string formatting: ~5 s of the first compile)
        for r in range(n1):
            for c in range(n1):
                out[j, r, c] = T[r, c]
        if nrm < 1e-18:
            small += 1
            if small >= 2:
                count = j + 1
                break
        else:
            small = 0
    return out[:count].copy()


taylor_terms_compiled = entry(_taylor_terms)


@_inline
def _field(M, bvec, x, n):
    out = np.empty(n)
    for i in range(n):
        s = bvec[i]
        for q in range(n):
            s += M[i, q] * x[q]
        out[i] = s
    return out
