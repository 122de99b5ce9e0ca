"""Compiled event kernel of :class:`~castor_tsypkin.relay.filippov.FilippovFlow`.

One segment of the event-exact flow (the start-point shift, the Taylor terms of a step,
the bracketed Newton root, the Padé exponential) and the ``advance`` loop, compiled with
numba.  This is the package's only implementation; an independent numpy version of the
same algorithm lives with the tests as an oracle (``tests/oracles/numpy_flow.py``):
``tests/test_kernel.py`` runs both on the same motions and compares every event.  The
numerics are the same; only the summation order of the small matrix products differs,
so event times agree to rounding (~1e-15 s over a well-conditioned run), not bit for bit.

Also here, each with its numpy oracle in ``tests/oracles``: the statistics of a periodic
orbit (``orbits.orbit_statistics``), the Jacobian of a chain of segments
(``FilippovFlow.segment_jacobian``) and the peak of ``y`` that sets a section level
(``orbits._level_from_run``).  With ``NUMBA_DISABLE_JIT=1`` the same functions run as
plain Python.

Why compiled: a segment in numpy costs ~150 us, nearly all of it numpy call overhead on
5-element vectors; the periodic-orbit search of a paper case runs ~300 of them.  Here a
segment costs a few microseconds.

Encoding (shared with :mod:`.filippov`)
----------------------------------------
mode index ``mi``: 0 for mode +1, 1 for mode -1, 2 for sliding (mode 0).
guard kinds: 0 section, 1 diverged, 2 relay, 3 exit_up, 4 exit_dn.
end codes: the index in ``END_KINDS`` (0 switch, 1 enter_sliding, 2 exit_sliding,
3 section, 4 end, 5 diverged, 6 zeno); -1 means "mode inconsistent with the state" (the
caller raises a ``ValueError`` naming the guard).
"""
from __future__ import annotations

import math
import os
from typing import NamedTuple

import numpy as np

try:                                    # pragma: no cover - exercised by the import
    import numba
    HAVE_NUMBA = True
except ImportError:                     # pragma: no cover
    numba = None
    HAVE_NUMBA = False

__all__ = ["HAVE_NUMBA", "ModePack", "GuardPack", "LoopPack", "advance_compiled", "phi_compiled",
           "stats_compiled", "taylor_terms_compiled", "newton_orbit_compiled",
           "end_of_run_compiled",
           "is_compiled", "END_SWITCH", "END_ENTER", "END_EXIT", "END_SECTION", "END_END",
           "END_DIVERGED", "END_ZENO", "END_INCONSISTENT"]


class ModePack(NamedTuple):
    """The data of the three modes, stacked (index 0: mode +1, 1: mode -1, 2: sliding;
    ``FilippovFlow._pack_modes``)."""
    stacks: np.ndarray          # (3, K + 1, n + 1, n + 1) step maps Phi(j dt)
    taylors: np.ndarray         # (3, tmax, n + 1, n + 1) Taylor terms of aug dt
    ntay: np.ndarray            # (3,) int64: how many of them (0: none)
    augs: np.ndarray            # (3, n + 1, n + 1) augmented matrices [[M, b], [0, 0]]
    Ms: np.ndarray              # (3, n, n)
    bs: np.ndarray              # (3, n)
    dt: float                   # grid step [s]
    K: int                      # grid steps per block


class GuardPack(NamedTuple):
    """The affine guards ``G x + k`` of every mode, stacked by mode (at most 6 rows;
    ``FilippovFlow._pack_guards``): rows, constants, their derivatives along the field,
    kind codes, priorities, must-stay-positive flags, section flags, row 1-norms and
    the number of rows of each mode."""
    Gs: np.ndarray
    ks: np.ndarray
    Gds: np.ndarray
    kds: np.ndarray
    kinds: np.ndarray
    prios: np.ndarray
    poss: np.ndarray
    secs: np.ndarray
    absGs: np.ndarray
    ngs: np.ndarray


class LoopPack(NamedTuple):
    """The constants of the relay loop the event loop needs."""
    can_slide: bool             # C B > 0 and no hysteresis
    CA: np.ndarray              # C A (the exit guards of sliding)
    dCB: float                  # d C B
    C: np.ndarray
    B: np.ndarray
    CB: float                   # C B (1 where it is 0: never divided by then)
    max_switches: int           # the Zeno guard: events ...
    zeno_window: float          # ... within this window [s]


def _packs(modes_pack, guards_pack, can_slide, CA, dCB, C, B, CB, max_switches,
           zeno_window):
    """The three packs with the scalar fields of the types the kernels are compiled for
    (one specialisation)."""
    stacks, taylors, ntay, augs, Ms, bs, dt, K = modes_pack
    return (ModePack(stacks, taylors, ntay, augs, Ms, bs, float(dt), int(K)),
            GuardPack(*guards_pack),
            LoopPack(bool(can_slide), CA, float(dCB), C, B, float(CB), int(max_switches),
                     float(zeno_window)))


END_SWITCH, END_ENTER, END_EXIT, END_SECTION, END_END, END_DIVERGED, END_ZENO = range(7)
END_INCONSISTENT = -1

# Flags and small integers passed between kernels as typed scalars, not literals: numba
# compiles a separate specialisation of the callee for every literal argument (a second
# _advance for the constant "no event limit", a second _root and _newton for the
# constant flags: ~8 s of the first compile), with the same machine arithmetic.
_TRUE = np.bool_(True)
_FALSE = np.bool_(False)
_ROW0 = np.int64(0)
_ROW1 = np.int64(1)
_NO_CAP = np.int64(-1)

_SURFACE_RTOL = 1e-12
_TAU0_LEVELS = (1e-6, 1e-4, 1e-2)
_TIE_RTOL = 1e-10
_EPS4 = 4 * np.finfo(float).eps
_PADE13 = np.array((64764752532480000.0, 32382376266240000.0, 7771770303897600.0,
                    1187353796428800.0, 129060195264000.0, 10559470521600.0, 670442572800.0,
                    33522128640.0, 1323241920.0, 40840800.0, 960960.0, 16380.0, 182.0, 1.0))
_THETA13 = 5.371920351148152


def _njit(fn):
    if numba is None:                   # pragma: no cover
        return fn
    # error_model='numpy': a division by zero gives inf/nan as in numpy (no exception)
    return numba.njit(cache=True, nogil=True, error_model="numpy")(fn)


# ---------------------------------------------------------------- one cache key
def _kernel_sources():
    """The kernel modules' files: every compiled function's machine code depends on
    all of them (a kernel inlines the functions it calls from the other modules)."""
    here = os.path.dirname(os.path.abspath(__file__))
    return tuple(os.path.join(here, f) for f in _KERNEL_MODULES)


#: the modules whose functions are compiled together (see :func:`_install_cache_key`)
_KERNEL_MODULES = ("_kernel.py", "_follow_kernel.py", "_cycles_kernel.py")


def _install_cache_key():
    """Key numba's on-disk cache of every kernel module on the source of *all* of them.

    numba keys each module's cache on that module's own source only, so a kernel that
    calls a function of another kernel module keeps running its old machine code after
    that other module was edited (and can crash).  The locators below are numba's own
    (in-tree ``__pycache__``, then the user-wide cache directory) with the source stamp
    replaced by a hash of all kernel modules: an edit of any of them invalidates every
    kernel's cache.  Functions of other files are left to numba's locators.
    """
    try:
        from numba.core import caching
    except ImportError:                 # pragma: no cover
        return
    base = getattr(caching, "CacheImpl", None) or getattr(caching, "_CacheImpl", None)
    # numba >= 0.61 names them without the leading underscore
    locs = [getattr(caching, name, None) or getattr(caching, "_" + name, None) for name in
            ("UserProvidedCacheLocator", "InTreeCacheLocator", "UserWideCacheLocator")]
    if base is None or None in locs:    # pragma: no cover - numba internals changed
        return
    sources = _kernel_sources()

    class _KernelStamp:
        """Mixin: the source stamp of a kernel function is the hash of every kernel
        module (their files' content)."""

        @classmethod
        def from_function(cls, py_func, py_file):
            if os.path.abspath(py_file) not in sources:
                return None
            return super().from_function(py_func, py_file)

        def get_source_stamp(self):
            import hashlib

            h = hashlib.sha256()
            for path in sources:
                with open(path, "rb") as fh:
                    h.update(fh.read())
            return h.hexdigest()

    new = [type(f"Kernel{loc.__name__}", (_KernelStamp, loc), {}) for loc in locs]
    if not any(c.__name__.startswith("Kernel") for c in base._locator_classes):
        base._locator_classes = new + list(base._locator_classes)


_install_cache_key()


# ---------------------------------------------------------------- small linear algebra
@_njit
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


@_njit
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


@_njit
def _mv(A, x):
    n, m = A.shape
    out = np.empty(n)
    for i in range(n):
        s = 0.0
        for k in range(m):
            s += A[i, k] * x[k]
        out[i] = s
    return out


@_njit
def _dot(a, b, n):
    s = 0.0
    for i in range(n):
        s += a[i] * b[i]
    return s


@_njit
def _dot_row(A, i, x, n):
    """``_dot(A[i], x, n)`` without the slice."""
    s = 0.0
    for q in range(n):
        s += A[i, q] * x[q]
    return s


@_njit
def _dot_rows(A, i, X, r, n):
    """``_dot(A[i], X[r], n)`` without the slices."""
    s = 0.0
    for q in range(n):
        s += A[i, q] * X[r, q]
    return s


@_njit
def _maxabs_row(X, r, n):
    """``_maxabs(X[r], n)`` without the slice."""
    m = 0.0
    for i in range(n):
        v = abs(X[r, i])
        if v > m:
            m = v
    return m


@_njit
def _maxabs(x, n):
    m = 0.0
    for i in range(n):
        v = abs(x[i])
        if v > m:
            m = v
    return m


@_njit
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


@_njit
def _comb(P, c0, c1, c2, c3):
    """``c0 I + c1 A^2 + c2 A^4 + c3 A^6`` from the stack ``P``."""
    n = P.shape[1]
    out = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            out[i, j] = c0 * P[0, i, j] + c1 * P[1, i, j] + c2 * P[2, i, j] + c3 * P[3, i, j]
    return out


@_njit
def _expm(M):
    """Padé(13) with scaling and squaring (the algorithm of ``filippov._expm``)."""
    n = M.shape[0]
    nrm = 0.0
    for j in range(n):
        s = 0.0
        for i in range(n):
            s += abs(M[i, j])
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
    # powers I, A^2, A^4, A^6 of A = M / 2^sq as one stack
    A = np.empty((n, n))
    f = 0.5 ** sq
    for i in range(n):
        for j in range(n):
            A[i, j] = M[i, j] * f
    P = np.zeros((4, n, n))
    for i in range(n):
        P[0, i, i] = 1.0
    _mm_into(A, A, P[1])
    _mm_into(P[1], P[1], P[2])
    _mm_into(P[2], P[1], P[3])
    b = _PADE13
    W1 = _comb(P, 0.0, b[9], b[11], b[13])
    W2 = _comb(P, b[1], b[3], b[5], b[7])
    U = _mm(A, _mm(P[3], W1) + W2)
    Z1 = _comb(P, 0.0, b[8], b[10], b[12])
    Z2 = _comb(P, b[0], b[2], b[4], b[6])
    V = _mm(P[3], Z1) + Z2
    R = _solve(V - U, V + U)
    for _ in range(sq):
        R = _mm(R, R)
    return R


@_njit
def _phi(stack, aug, dt, t):
    """``expm(aug t)`` as in ``_Mode.phi``: direct up to one grid step, beyond it the
    extended-precision powers of the step times the remainder's exponential."""
    if t <= dt * (1 + 1e-12):
        return _expm(aug * t)
    k = int(t // dt)
    r = t - k * dt
    P = _stack_power(stack, k)
    if r > 0:
        return _mm(P, _expm(aug * r))
    return P


@_njit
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


#: ``expm(aug t)`` of a mode (see ``_Mode.phi``), compiled: ``(stack, aug, dt, t)``
phi_compiled = _phi


@_njit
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


@_njit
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


@_njit
def _poly_state(V, nt, u, out):
    n1 = V.shape[1]
    for i in range(n1):
        out[i] = V[0, i]
    w = 1.0
    for j in range(1, nt):
        w *= u
        for i in range(n1):
            out[i] += w * V[j, i]


@_njit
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


# ---------------------------------------------------------------- root of one guard
@_njit
def _horner(C, r, nc, u):
    """``(p(u), p'(u))`` of the polynomial with coefficients ``C[r, :nc]`` (highest
    power first)."""
    p = 0.0
    dp = 0.0
    for i in range(nc):
        dp = dp * u + p
        p = p * u + C[r, i]
    return p, dp


@_njit
def _flow_state(u, stack, aug, dt, xa, h, n):
    P = _phi(stack, aug, dt, u * h)
    return _mv(P, xa)


@_njit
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


@_njit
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


@_njit
def _g_val(u, stack, aug, dt, xa, h, c, kc, n):
    """``g`` at ``u`` on the exact flow."""
    xs = _flow_state(u, stack, aug, dt, xa, h, n)
    return _dot(c, xs, n) + kc


@_njit
def _secant_start(lo, hi, f_lo, f_hi):
    if f_hi != f_lo:
        u = lo - f_lo * (hi - lo) / (f_hi - f_lo)
    else:
        u = 0.5 * (lo + hi)
    if not (lo < u < hi):
        u = 0.5 * (lo + hi)
    return u


@_njit
def _newton_step(it, u, f, df, lo, hi, neg_lo, width, before, xtol):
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


@_njit
def _newton(deriv, lo, hi, f_lo, f_hi, xtol, use_poly, cw, nc, stack, aug, M, bvec, dt,
            xa, h, c, kc, n):
    """``roots.newton_bracketed`` in the bracket: the zero of ``g`` (``deriv`` False:
    on ``(g, g')``) or of ``g'`` (``deriv`` True: on ``(g', g'')``), from the Taylor
    polynomial (``use_poly``: the coefficients of ``g`` in ``cw[0, :nc]``, of ``g'`` in
    ``cw[1, :nc]``) or from the exact flow.

    The polynomial is evaluated here, not through a helper that takes the flow's arrays:
    each array a call takes costs an atomic reference-count pair, more than a Horner
    evaluation (perf: NRT_incref/decref at a third of the kernel's time before)."""
    u = _secant_start(lo, hi, f_lo, f_hi)
    neg_lo = f_lo < 0
    width = hi - lo
    before = np.nan
    row = 1 if deriv else 0
    for it in range(100):
        if use_poly:
            f, df = _horner(cw, row, nc, u)
        elif deriv:
            f, df = _gd_gdd(u, stack, aug, M, bvec, dt, xa, h, c, kc, n)
        else:
            f, df = _g_gd(u, stack, aug, M, bvec, dt, xa, h, c, kc, n)
        done, u_new, lo, hi, width = _newton_step(it, u, f, df, lo, hi, neg_lo, width,
                                                  before, xtol)
        if done:
            return u_new
        before = u
        u = u_new
    return u


@_njit
def _root(V, nt, stack, aug, M, bvec, dt, xa, h, c, kc, u_lo, crossing, tol, n, out, cw):
    """First zero of ``c x(s) + kc`` on ``[u_lo h, h]`` (``FilippovFlow._root``).

    Returns ``s`` (``-1.0`` for none) and writes the augmented state there to ``out``.
    ``cw``: scratch for the coefficients of ``g`` (row 0) and ``g'`` (row 1) of the
    step's Taylor polynomial, ``(2, 60)``.
    """
    xtol = 1e-16 * dt / h
    use_poly = nt > 0
    nc = nt
    ndc = max(nt - 1, 0)
    if use_poly:
        for j in range(nt):
            s = 0.0
            for i in range(n):
                s += V[j, i] * c[i]
            cw[0, nt - 1 - j] = s       # highest power first
        cw[0, nt - 1] += kc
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
            d_lo = _gd_gdd(u_lo, stack, aug, M, bvec, dt, xa, h, c, kc, n)[0]
            d_hi = _gd_gdd(1.0, stack, aug, M, bvec, dt, xa, h, c, kc, n)[0]
        if not (d_lo < 0 < d_hi):
            return -1.0
        ue = _newton(_TRUE, u_lo, 1.0, d_lo, d_hi, xtol, use_poly, cw, ndc, stack, aug, M,
                     bvec, dt, xa, h, c, kc, n)
        ge = (_horner(cw, _ROW0, nc, ue)[0] if use_poly
              else _g_val(ue, stack, aug, dt, xa, h, c, kc, n))
        if not (ge < -tol):
            return -1.0
        lo = u_lo
        hi = ue
    g_lo = (_horner(cw, _ROW0, nc, lo)[0] if use_poly
            else _g_val(lo, stack, aug, dt, xa, h, c, kc, n))
    if g_lo < 0:
        u = lo
    else:
        g_hi = (_horner(cw, _ROW0, nc, hi)[0] if use_poly
                else _g_val(hi, stack, aug, dt, xa, h, c, kc, n))
        if g_hi >= 0:
            if not crossing:
                return -1.0
            u = hi
        else:
            u = _newton(_FALSE, lo, hi, g_lo, g_hi, xtol, use_poly, cw, nc, stack, aug, M,
                        bvec, dt, xa, h, c, kc, n)
    if use_poly:
        _poly_state(V, nt, u, out)
    else:
        res = _flow_state(u, stack, aug, dt, xa, h, n)
        for i in range(out.size):
            out[i] = res[i]
    return u * h


# ---------------------------------------------------------------- one segment
@_njit
def _event(mode, kind, can_slide, CA, dCB, x, n):
    """(end code, next mode) of a guard hit (``FilippovFlow._event``)."""
    if kind == 0:
        return END_SECTION, mode
    if kind == 1:
        return END_DIVERGED, 0
    if kind == 3:
        return END_EXIT, 1
    if kind == 4:
        return END_EXIT, -1
    if can_slide and abs(_dot(CA, x, n)) < dCB:
        return END_ENTER, 0
    return END_SWITCH, -mode


#: rows of the stacked scratch of :func:`_segment` (see :func:`_work`); module constants
#: are compile-time constants to numba, so ``gf[_GF_G0, i]`` costs what ``gf[1, i]`` does
_GF_SCALE, _GF_G0, _GF_ST_TAU, _GF_ST_G, _GF_ST_D, _GF_FR_T, _GF_ABS_GD = range(7)
_GB_ST_HAS, _GB_ON, _GB_FR_OK = range(3)
_GX_ST, _GX_FR = range(2)
_V1_XA, _V1_XS, _V1_ROOT = range(3)
_VV_FIRST, _VV_LOCAL, _VV_EVENT = range(3)
_TG_TAU, _TG_XMAX = range(2)
_GD_G, _GD_D = range(2)


@_njit
def _work(n, K, ngmax):
    """Scratch arrays of :func:`_segment`, allocated once per ``advance`` call, stacked
    by shape: ``gf`` the per-guard floats (rows: scale, g at the start, shifted start
    time, g and g' there, root time, |Gd|_1), ``gb`` the per-guard flags (shifted start
    found, still on the surface, root found), ``gx`` the per-guard states (shifted
    start, root), ``v1`` the augmented states (block start, shifted start, root), ``VV``
    Taylor terms (first step, local state, event step), ``Xg`` the grid states, ``tg``
    the grid times and max|x|, ``GD`` the grid values of g and g', ``d_known`` which g'
    are formed, ``cw`` the coefficients of a root's polynomial."""
    n1 = n + 1
    return (np.zeros((7, ngmax)), np.zeros((3, ngmax), dtype=np.bool_),
            np.zeros((2, ngmax, n1)), np.zeros((3, n1)), np.zeros((3, 60, n1)),
            np.zeros((K + 2, n1)), np.zeros((2, K + 2)), np.zeros((2, K + 2, ngmax)),
            np.zeros((K + 2, ngmax), dtype=np.bool_), np.zeros((2, 60)))


#: grid points of a block whose states and guards are formed at a time: the scan for
#: an event stops at the first step that has one, so the rest of a 32-step block (half
#: of it on average) need not be computed; the values are the same either way
_CHUNK = 8


@_njit
def _segment(mode, mi, x, t_start, t_end, mp, gp, lp, n, x_out, work):
    """One segment; returns (t1, end, next_mode, bad_guard, bad_value); ``x_out`` <- x1.
    ``work``: the scratch arrays of :func:`_work`, stacked by shape."""
    stacks, taylors, ntay, augs, Ms, bs, dt, K = mp
    Gs, ks, Gds, kds, kinds, prios, poss, secs, absGs, ngs = gp
    can_slide, CA, dCB = lp.can_slide, lp.CA, lp.dCB
    gf, gb, gx, v1, VV, Xg, tg, GD, d_known, cw = work
    n1 = n + 1
    stack = stacks[mi]
    taylor = taylors[mi]
    nty = ntay[mi]
    aug = augs[mi]
    M = Ms[mi]
    bvec = bs[mi]
    ng = ngs[mi]
    G = Gs[mi]
    k = ks[mi]
    Gd = Gds[mi]
    kd = kds[mi]
    kind = kinds[mi]
    prio = prios[mi]
    pos = poss[mi]
    sec = secs[mi]
    absG = absGs[mi]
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
                            end, nxt = _event(mode, kind[i], can_slide, CA, dCB, gx[_GX_ST, i], n)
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
                r = _root(VV[_VV_EVENT], nt, stack, aug, M, bvec, dt, Xg[j], hstep, G[i], k[i],
                          u_lo, cross, tol, n, v1[_V1_ROOT], cw)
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
                end, nxt = _event(mode, kind[sel], can_slide, CA, dCB, gx[_GX_FR, sel], n)
                return t_start + gf[_GF_FR_T, sel], end, nxt, -1, 0.0
        # no event in the block: the scan has formed every grid point (m >= 2)
        for i in range(n1):
            v1[_V1_XA, i] = Xg[m - 1, i]
        tau = tg[_TG_TAU, m - 1]


# ---------------------------------------------------------------- the advance loop
@_njit
def _zeno(recent, n_events, t1, max_switches, zeno_window):
    """Record the ``n_events``-th event time ``t1``; True if the run is Zeno.

    As the deque of ``advance``: with e_N the N-th event time, Zeno when
    N > max_switches and e_N - e_{N - max_switches + 1} < zeno_window.  ``recent`` is a
    ring buffer of the last max_switches times: e_N at (N-1) % ms, e_{N-ms+1} at N % ms.
    """
    recent[(n_events - 1) % max_switches] = t1
    return n_events > max_switches and t1 - recent[n_events % max_switches] < zeno_window


@_njit
def _next_start(end, x1, C, B, CB, n, x):
    """``x`` <- the start of the next segment after an event at ``x1``: on entering
    sliding the state is put exactly on ``y = 0`` along ``B`` (sliding moves on the
    surface)."""
    if end == END_ENTER:
        cy = _dot(C, x1, n) / CB
        for i in range(n):
            x[i] = x1[i] - B[i] * cy
    else:
        for i in range(n):
            x[i] = x1[i]


@_njit
def _advance(x0, mode0, t_end, mp, gp, lp, max_events):
    """The ``advance`` loop: the arrays of its segments
    ``(n_seg, modes, t0s, t1s, X0, X1, ends, nexts, bad_i, bad_v)``."""
    K = mp.K
    C, B, CB, max_switches, zeno_window = lp.C, lp.B, lp.CB, lp.max_switches, lp.zeno_window
    n = x0.size
    cap = 64
    modes = np.empty(cap, dtype=np.int64)
    t0s = np.empty(cap)
    t1s = np.empty(cap)
    X0 = np.empty((cap, n))
    X1 = np.empty((cap, n))
    ends = np.empty(cap, dtype=np.int64)
    nexts = np.empty(cap, dtype=np.int64)
    recent = np.empty(max_switches)
    x = x0.copy()
    mode = mode0
    t = 0.0
    n_seg = 0
    n_events = 0
    x1 = np.empty(n)
    bad_i = -1
    bad_v = 0.0
    work = _work(n, K, gp.Gs.shape[1])
    while True:
        mi = 0 if mode == 1 else (1 if mode == -1 else 2)
        t1, end, nxt, bad_i, bad_v = _segment(mode, mi, x, t, t_end, mp, gp, lp, n, x1, work)
        if n_seg == cap:
            cap *= 2
            modes = _grow_1(modes, cap)
            nexts = _grow_1(nexts, cap)
            ends = _grow_1(ends, cap)
            t0s = _grow_1(t0s, cap)
            t1s = _grow_1(t1s, cap)
            X0 = _grow_2(X0, cap)
            X1 = _grow_2(X1, cap)
        modes[n_seg] = mode
        t0s[n_seg] = t
        t1s[n_seg] = t1
        for i in range(n):
            X0[n_seg, i] = x[i]
            X1[n_seg, i] = x1[i]
        ends[n_seg] = end
        nexts[n_seg] = nxt
        n_seg += 1
        if end == END_INCONSISTENT or end > END_EXIT:
            break
        n_events += 1
        if _zeno(recent, n_events, t1, max_switches, zeno_window):
            ends[n_seg - 1] = END_ZENO
            break
        if max_events >= 0 and n_events >= max_events:
            break
        _next_start(end, x1, C, B, CB, n, x)
        mode = nxt
        t = t1
    return (n_seg, modes[:n_seg], t0s[:n_seg], t1s[:n_seg], X0[:n_seg], X1[:n_seg],
            ends[:n_seg], nexts[:n_seg], bad_i, bad_v)


@_njit
def _run_end(x0, mode0, t_end, mp, gp, lp, work, recent, x, x1):
    """The end of :func:`_advance` (no event limit) without storing its segments, for
    return-map iterations: ``(mode, t1, end, bad_i, bad_v)`` of the last segment, whose
    end state is written to ``x1``.  ``work`` (:func:`_work`), ``recent``
    (``max_switches``) and ``x`` (``n``) are scratch."""
    C, B, CB, max_switches, zeno_window = lp.C, lp.B, lp.CB, lp.max_switches, lp.zeno_window
    n = x0.size
    for i in range(n):
        x[i] = x0[i]
    mode = mode0
    t = 0.0
    n_events = 0
    while True:
        mi = 0 if mode == 1 else (1 if mode == -1 else 2)
        t1, end, nxt, bad_i, bad_v = _segment(mode, mi, x, t, t_end, mp, gp, lp, n, x1, work)
        if end == END_INCONSISTENT or end > END_EXIT:
            return mode, t1, end, bad_i, bad_v
        n_events += 1
        if _zeno(recent, n_events, t1, max_switches, zeno_window):
            return mode, t1, END_ZENO, bad_i, bad_v
        _next_start(end, x1, C, B, CB, n, x)
        mode = nxt
        t = t1


@_njit
def _end_of_run(x0, mode0, t_end, mp, gp, lp):
    """:func:`_run_end` with its scratch: ``(x1, mode, t1, end, bad_i, bad_v)``."""
    n = x0.size
    x1 = np.empty(n)
    mode, t1, end, bad_i, bad_v = _run_end(
        x0, mode0, t_end, mp, gp, lp, _work(n, mp.K, gp.Gs.shape[1]),
        np.empty(lp.max_switches), np.empty(n), x1)
    return x1, mode, t1, end, bad_i, bad_v


def end_of_run_compiled(x0, mode0, t_end, modes_pack, guards_pack, can_slide, CA, dCB, C, B,
                        CB, max_switches, zeno_window):
    """The end of the compiled ``advance`` loop (no event limit) without its segments:
    ``(x1, mode, t1, end, bad_i, bad_v)`` of the last segment."""
    mp, gp, lp = _packs(modes_pack, guards_pack, can_slide, CA, dCB, C, B, CB, max_switches,
                        zeno_window)
    return _end_of_run(x0, int(mode0), float(t_end), mp, gp, lp)


@_njit
def _grow_1(a, cap):
    """``a`` copied into a new array of length ``cap``."""
    out = np.empty(cap, dtype=a.dtype)
    for i in range(a.size):
        out[i] = a[i]
    return out


@_njit
def _grow_2(a, cap):
    out = np.empty((cap, a.shape[1]))
    for i in range(a.shape[0]):
        for j in range(a.shape[1]):
            out[i, j] = a[i, j]
    return out


def advance_compiled(x0, mode0, t_end, modes_pack, guards_pack, can_slide, CA, dCB, C, B,
                     CB, max_switches, zeno_window, max_events):
    """Run the compiled ``advance`` loop; the arrays of the segments it produced."""
    mp, gp, lp = _packs(modes_pack, guards_pack, can_slide, CA, dCB, C, B, CB, max_switches,
                        zeno_window)
    return _advance(x0, int(mode0), float(t_end), mp, gp, lp,
                    int(max_events) if max_events is not None else -1)


def is_compiled() -> bool:
    """Whether numba's on-disk cache holds fresh machine code for every compiled kernel.

    The first run after installing (or after editing a kernel module) compiles them;
    later runs load them (~0.3 s).  Used by the CLI to say so before a long silent
    pause.  A cache index written for other sources (stale, see
    :func:`_install_cache_key`) counts as missing, as numba ignores it.
    """
    if not HAVE_NUMBA:
        return True
    from . import _cycles_kernel as ck
    from . import _follow_kernel as fk

    for disp in (_advance, _end_of_run, _stats, _seg_jacobian, _peak_y, _taylor_terms,
                 _newton_orbit, fk._follow_steps, fk._approach_steps, fk._settle_return,
                 ck.build_core, ck.modal_waveform,
                 ck.locus_sums, ck.refine_crossings):
        if disp.signatures:
            continue
        try:
            if not disp._cache._cache_file._load_index():
                return False
        except AttributeError:          # pragma: no cover - numba internals changed
            return True
    return True


# ---------------------------------------------------------------- orbit statistics
@_njit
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


@_njit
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
                r = _root(V, nt, stacks[mi], augs[mi], M, bvec, dt, X[a], h, c,
                          flip * dconst, 0.0, _TRUE, 0.0, n, xs, cw)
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
            Ez = _expm(Z)
            for i in range(n):
                acc = 0.0
                for q in range(n):
                    acc += Ez[i, n1 + q] * x0s[si, q]
                acc += Ez[i, n1 + n]
                integral[i] += acc
    return best_max, best_min, integral


def stats_compiled(mode_idx, taus, x0s, modes_pack, rows, rho):
    """``_stats`` on packed mode data (see ``FilippovFlow._pack_modes``)."""
    stacks, taylors, ntay, augs, Ms, bs, dt, K = modes_pack
    return _stats(np.ascontiguousarray(mode_idx, dtype=np.int64),
                  np.ascontiguousarray(taus, dtype=float),
                  np.ascontiguousarray(x0s, dtype=float),
                  ModePack(stacks, taylors, ntay, augs, Ms, bs, float(dt), int(K)),
                  np.ascontiguousarray(rows, dtype=float), float(rho))


# ---------------------------------------------------------------- Jacobian, peak of y
@_njit
def _field(M, bvec, x, n):
    out = np.empty(n)
    for i in range(n):
        s = bvec[i]
        for q in range(n):
            s += M[i, q] * x[q]
        out[i] = s
    return out


@_njit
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


@_njit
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


@_njit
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


taylor_terms_compiled = _taylor_terms


# ---------------------------------------------------------------- Newton on a return map
#: statuses of :func:`_newton_orbit`
NEWTON_OK, NEWTON_NO_RETURN, NEWTON_MODE, NEWTON_NOT_CONVERGED, NEWTON_INCONSISTENT, \
    NEWTON_TANGENT = range(6)


@_njit
def _newton_orbit(x0, mode0, level, symmetric, t_max, max_iter, rtol, normal, mp, gp, lp,
                  Pproj):
    """Newton on the exact return map of the section ``normal . x = level`` (crossed
    upwards): the port of ``orbits._newton`` with its map ``orbits._map``.

    The guards ``gp`` are those of the section the map ends on: ``normal
    . x = -level`` crossed downwards for the half-period map with the symmetry
    (``symmetric``: ``P(x) = -phi(x)``), the section itself for the full-period map.
    Each step solves ``[J - I; normal] dx = [-r; 0]`` in the least-squares sense (as
    numpy's ``lstsq`` with its default cut-off), damps it to 0.3 of the orbit size and
    projects the iterate back onto the section.

    Returns ``(status, x, J, it, res, last_end, bad_i, bad_v, segments)``: ``status``
    one of the ``NEWTON_*`` codes; ``x`` the last iterate, ``J`` the Jacobian of the
    map there, ``segments`` the arrays of the last map's ``advance`` (as
    :func:`_advance`).
    """
    n = x0.size
    x = x0.copy()
    scale = max(_maxabs(x, n), 1e-300)
    nn = _dot(normal, normal, n)
    sgn = -1.0 if symmetric else 1.0
    want = -mode0 if symmetric else mode0
    M = np.zeros((n + 1, n))
    rhs = np.zeros(n + 1)
    J = np.eye(n)
    res = np.inf
    rcond = 2.220446049250313e-16 * (n + 1)
    it = 0
    while True:
        it += 1
        segs = _advance(x, mode0, t_max, mp, gp, lp, _NO_CAP)
        n_seg = segs[0]
        modes = segs[1]
        ends = segs[6]
        last_end = ends[n_seg - 1]
        if last_end == END_INCONSISTENT:
            return (NEWTON_INCONSISTENT, x, J, it, res, last_end, segs[8], segs[9], segs)
        if last_end != END_SECTION:
            return (NEWTON_NO_RETURN, x, J, it, res, last_end, -1, 0.0, segs)
        if modes[n_seg - 1] != want:
            return (NEWTON_MODE, x, J, it, res, last_end, -1, 0.0, segs)
        mis = np.empty(n_seg, dtype=np.int64)
        nmis = np.empty(n_seg, dtype=np.int64)
        taus = np.empty(n_seg)
        nexts = segs[7]
        for i in range(n_seg):
            m = modes[i]
            mis[i] = 0 if m == 1 else (1 if m == -1 else 2)
            if ends[i] <= END_SECTION:
                nx = nexts[i]
                nmis[i] = 0 if nx == 1 else (1 if nx == -1 else 2)
            else:
                nmis[i] = 0
            taus[i] = segs[3][i] - segs[2][i]
        Jm, jst = _seg_jacobian(mis, taus, segs[5], ends, nmis, normal, modes[0] == 0,
                                Pproj, mp, lp.C, lp.CA)
        if jst != 0:
            return (NEWTON_TANGENT, x, J, it, res, last_end, -1, 0.0, segs)
        x1 = segs[5][n_seg - 1]
        r = np.empty(n)
        for i in range(n):
            r[i] = sgn * x1[i] - x[i]
            for q in range(n):
                J[i, q] = sgn * Jm[i, q]
        res = _maxabs(r, n) / scale
        if res < rtol:
            return (NEWTON_OK, x, J, it, res, last_end, -1, 0.0, segs)
        if it >= max_iter:
            return (NEWTON_NOT_CONVERGED, x, J, it, res, last_end, -1, 0.0, segs)
        for i in range(n):
            for q in range(n):
                M[i, q] = J[i, q]
            M[i, i] -= 1.0
            M[n, i] = normal[i]
            rhs[i] = -r[i]
        rhs[n] = 0.0
        dx = np.linalg.lstsq(M, rhs, rcond)[0]
        step = _maxabs(dx, n) / scale
        if step > 0.3:
            for i in range(n):
                dx[i] *= 0.3 / step
        for i in range(n):
            x[i] = x[i] + dx[i]
        off = (level - _dot(normal, x, n)) / nn
        for i in range(n):
            x[i] = x[i] + normal[i] * off


def newton_orbit_compiled(x0, mode0, level, symmetric, t_max, max_iter, rtol, normal,
                          modes_pack, guards_pack, can_slide, CA, dCB, C, B, CB,
                          max_switches, zeno_window, Pproj):
    """Run :func:`_newton_orbit` with the packed mode and guard arrays."""
    mp, gp, lp = _packs(modes_pack, guards_pack, can_slide, CA, dCB, C, B, CB, max_switches,
                        zeno_window)
    return _newton_orbit(np.array(x0, dtype=float), int(mode0), float(level), bool(symmetric),
                         float(t_max), int(max_iter), float(rtol),
                         np.array(normal, dtype=float), mp, gp, lp, Pproj)
