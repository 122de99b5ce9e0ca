r"""The exact flow of one linear mode ``x' = M x + b``: the package's only implementation.

Every analysis of a relay loop integrates, between two switches, an affine ODE with a
constant input; this module is where that flow is computed, for the cycles, the delayed
loop, the Filippov kernels and the steady-state analysis alike.

* **The augmented matrix.**  ``e^{Mt}`` and ``Gamma(t) b = int_0^t e^{Ms} ds\, b`` are
  the blocks of one exponential, ``expm([[M, b], [0, 0]] t) = [[e^{Mt}, Gamma(t) b],
  [0, 1]]`` (:func:`augmented`, :func:`flow_map`), which handles a singular or defective
  ``M`` (an integrator, the sliding matrix, paper case 1's Jordan block at 0) exactly.
* **The phi function** ``phi1(z) = (e^z - 1)/z`` (so ``Gamma(t) = t phi1(M t)``), with
  ONE series cut-off, :data:`PHI1_SERIES_CUTOFF`: below it the Taylor series to
  :data:`PHI1_SERIES_TERMS` terms (truncation below ``1e-2^8/9! < 3e-22``, far under
  rounding), above it ``(e^z - 1)/z`` (cancellation error at most ``eps/|z| <= 2.2e-14``
  relative).  :func:`phi1` is the batched numpy face of the kernels' scalar
  ``_numba.linalg._phi1``, which uses the same cut-off and coefficients.
* **The modal fast path** (:class:`Propagator`): where the eigenvectors of ``M`` are
  well conditioned (condition below :data:`MODAL_COND_MAX`),
  ``x(t) = V [e^{lambda t} c0 + t phi1(lambda t) cb]`` batched over times; otherwise
  exponentials of the augmented matrix (:func:`augmented_flow`, powers of one step map
  on a uniform grid).
* **The extended-precision step maps** of the Filippov flow (:class:`LinearMode`):
  ``Phi(j dt)``, ``j = 0..K``, formed in long double as powers of one exponential
  (:func:`expm_extended`, :func:`powers_extended`) and rounded once, and the balanced
  Taylor terms of one grid step (:func:`taylor_stack`).  They are what the compiled
  event kernel steps with.

The compiled kernels (:mod:`._numba.linalg`: the Padé exponential ``_phi``, the Taylor
terms, the Krylov terms of a step) are the implementation; the functions here that need
them call them, so Python and the kernels run the same code.
"""
from __future__ import annotations

import cmath

import numpy as np
import scipy.linalg as sla
from scipy.linalg.lapack import dgebal, dgeev

from ._numba import linalg as _linalg
from .roots import newton_bracketed

__all__ = [
    "PHI1_SERIES_CUTOFF", "PHI1_SERIES_TERMS", "MODAL_COND_MAX", "augmented", "phi1",
    "phi1_scalar", "flow_map", "affine_flow", "augmented_flow", "expm_batch",
    "expm_extended", "powers_extended", "taylor_stack", "taylor_terms", "Propagator",
    "propagator", "LinearMode", "InputFlow", "clear_caches", "eigenvalues",
    "refine_stationary", "tanhc",
]

#: below this ``|z|`` the phi function is its Taylor series (the one cut-off)
PHI1_SERIES_CUTOFF = _linalg.PHI1_SERIES_CUTOFF
#: the coefficients ``1/(k+1)!`` of that series, lowest power first
PHI1_SERIES_TERMS = _linalg.PHI1_SERIES_TERMS
#: the eigenvector condition number below which the modal fast path is used
MODAL_COND_MAX = 1e7


def eigenvalues(M):
    """``np.linalg.eigvals(M)`` of a small real matrix by LAPACK ``dgeev`` directly.

    The same routine and the same values (tested bit for bit), at a third of the time of
    numpy's wrapper (~5 against 15 us for 4x4; a prediction takes several).  Falls back to
    numpy if LAPACK reports a failure.  (Eigenvectors are left to numpy: its ``eig``
    rounds them differently in the last digit.)

    Parameters
    ----------
    M : array_like, shape (n, n)
        A real matrix.

    Returns
    -------
    ndarray, shape (n,)
        The eigenvalues, real (float) when every one is, as numpy returns them, complex
        otherwise.

    Examples
    --------
    >>> eigenvalues([[0.0, 1.0], [-2.0, -3.0]])
    array([-1., -2.])
    """
    wr, wi, _, _, info = dgeev(np.asarray(M, dtype=float), compute_vl=0, compute_vr=0)
    if info != 0:
        return np.linalg.eigvals(M)
    return wr + 1j * wi if np.count_nonzero(wi) else wr


def augmented(M, b):
    """The augmented matrix ``[[M, b], [0, 0]]`` of ``x' = M x + b``.

    Parameters
    ----------
    M : array_like, shape (n, n)
        Mode matrix [1/s].
    b : array_like, shape (n,)
        Constant input of the mode [units of x / s].

    Returns
    -------
    ndarray, shape (n+1, n+1)

    Examples
    --------
    >>> augmented([[0.0, 1.0], [-2.0, -3.0]], [0.0, 1.0])
    array([[ 0.,  1.,  0.],
           [-2., -3.,  1.],
           [ 0.,  0.,  0.]])
    """
    M = np.asarray(M, dtype=float)
    n = M.shape[0]
    out = np.zeros((n + 1, n + 1))
    out[:n, :n] = M
    out[:n, n] = b
    return out


def phi1(z, ez=None):
    """``(e^z - 1)/z`` elementwise (``1`` at ``0``), real or complex, any shape.

    Below :data:`PHI1_SERIES_CUTOFF` in modulus the series ``sum_k z^k/(k+1)!`` to
    :data:`PHI1_SERIES_TERMS` terms.

    Parameters
    ----------
    z : array_like
        Arguments (real or complex).
    ez : array_like, optional
        ``e^z`` if the caller has it (the modal flows form it anyway).

    Returns
    -------
    ndarray
        ``phi1(z)``, of the shape and dtype of ``(e^z - 1)/z``.

    Examples
    --------
    >>> phi1(np.array([0.0, 1e-12, 1.0]))
    array([1.        , 1.        , 1.71828183])
    """
    z = np.asarray(z)
    if ez is None:
        ez = np.exp(z)
    with np.errstate(all="ignore"):
        out = (ez - 1.0) / z
    small = np.abs(z) < PHI1_SERIES_CUTOFF
    if np.any(small):
        zs = z[small] if out.ndim else z
        acc = PHI1_SERIES_TERMS[-1]
        for c in PHI1_SERIES_TERMS[-2::-1]:
            acc = acc * zs + c
        if out.ndim:
            out[small] = acc
        else:
            out = np.asarray(acc, dtype=out.dtype)
    return out


def phi1_scalar(z, e=None):
    """:func:`phi1` of one Python number, in scalar arithmetic (a few hundred ns,
    against microseconds for the array version).

    Parameters
    ----------
    z : float or complex
        The argument.
    e : float or complex, optional
        ``e^z`` if known.

    Returns
    -------
    float or complex
        ``(e^z - 1)/z`` (the series below :data:`PHI1_SERIES_CUTOFF`).  ``e^z`` is
        :func:`cmath.exp` when not given, so above the cut-off the value is complex
        even for a real ``z`` unless a real ``e`` is passed.

    Examples
    --------
    >>> phi1_scalar(1.0)
    (1.718281828459045+0j)
    >>> phi1_scalar(1.0, e=np.e)
    1.718281828459045
    """
    if abs(z) < PHI1_SERIES_CUTOFF:
        acc = PHI1_SERIES_TERMS[-1]
        for c in PHI1_SERIES_TERMS[-2::-1]:
            acc = acc * z + c
        return acc
    if e is None:
        e = cmath.exp(z)
    return (e - 1.0) / z


def tanhc(z):
    """``tanh(z)/z`` elementwise (``1`` at ``0``).

    The series ``1 - z^2/3 + 2 z^4/15`` below ``|z| = 1e-4`` (truncation
    ``17 z^6/315 < 6e-26``): the modal form of the symmetric start,
    ``(I + e^{Ah})^{-1} Gamma(h) = V diag(h/2 tanhc(lambda h/2)) V^-1``.

    Parameters
    ----------
    z : array_like
        Arguments (real or complex).

    Returns
    -------
    ndarray
        ``tanh(z)/z``, of the shape and dtype of ``z``.

    Examples
    --------
    >>> tanhc(np.array([0.0, 1.0]))
    array([1.        , 0.76159416])
    """
    z = np.asarray(z)
    out = np.empty_like(z)
    small = np.abs(z) < 1e-4
    zs = z[small]
    out[small] = 1.0 - zs * zs / 3.0 + 2.0 * zs ** 4 / 15.0
    zl = z[~small]
    out[~small] = np.tanh(zl) / zl
    return out


def flow_map(M, b, t):
    """``(e^{M t}, Gamma(t) b)`` from one exponential of the augmented matrix.

    ``x(t) = e^{Mt} x0 + Gamma(t) b`` along ``x' = M x + b``.

    Parameters
    ----------
    M : array_like, shape (n, n)
        Mode matrix [1/s].
    b : array_like, shape (n,)
        Constant input of the mode.
    t : float or array_like of float
        Time [s], a scalar or a 1-D array of ``k`` times.

    Returns
    -------
    E : ndarray
        ``e^{M t}``: shape ``(n, n)`` for a scalar ``t``, ``(k, n, n)`` otherwise.
    g : ndarray
        ``Gamma(t) b = int_0^t e^{M s} ds b``: shape ``(n,)`` or ``(k, n)``.

    Examples
    --------
    >>> E, g = flow_map([[-1.0]], [1.0], np.log(2.0))
    >>> float(E[0, 0]), float(g[0])
    (0.5, 0.5)
    """
    Ma = augmented(M, b)
    n = Ma.shape[0] - 1
    if np.ndim(t) == 0:
        E = sla.expm(Ma * float(t))
        return E[:n, :n], E[:n, n]
    ts = np.asarray(t, dtype=float).reshape(-1)
    E = sla.expm(np.multiply.outer(ts, Ma))
    return E[:, :n, :n], E[:, :n, n]


def affine_flow(A, b, x0, t):
    """Exact solution of ``x' = A x + b`` from ``x0`` at times ``t``.

    Modal (:class:`Propagator`) where the eigenvectors of ``A`` are well conditioned,
    else from exponentials of the augmented matrix, so any ``A`` (singular, defective,
    unstable) is handled exactly.

    Parameters
    ----------
    A : array_like, shape (n, n)
        Mode matrix [1/s].
    b : array_like, shape (n,)
        Constant input.
    x0 : array_like, shape (n,)
        State at ``t = 0``.
    t : float or array_like of float
        Time [s], a scalar or 1-D.

    Returns
    -------
    ndarray
        Shape ``(n,)`` for a scalar ``t``, ``(len(t), n)`` otherwise.

    Examples
    --------
    >>> x = affine_flow([[0.0, 1.0], [0.0, 0.0]], [0.0, 1.0], [0.0, 0.0], 2.0)
    >>> np.allclose(x, [2.0, 2.0])      # x1 = t^2/2, x2 = t (a double integrator)
    True
    """
    return propagator(A).affine(x0, b, t)


def augmented_flow(A, b, x0, t, block=32):
    """:func:`affine_flow` from exponentials of ``[[A, b], [0, 0]]`` (any ``A``).

    A uniform grid of at least 8 times ``t_k = t_0 + k h`` uses the powers of one
    exponential, ``Phi(h)^j`` for ``j < block`` applied to the state at the start of each
    block (the rounding error grows like ``k`` units in the last place, as in
    :meth:`LinearMode.uniform`); other times one exponential each.

    Parameters
    ----------
    A : array_like, shape (n, n)
        Mode matrix [1/s].
    b : array_like, shape (n,)
        Constant input.
    x0 : array_like, shape (n,)
        State at ``t = 0``.
    t : float or array_like of float
        Time [s], a scalar or 1-D.
    block : int, optional
        Number of powers of the step map formed for a uniform grid.

    Returns
    -------
    ndarray
        Shape ``(n,)`` for a scalar ``t``, ``(len(t), n)`` otherwise.
    """
    A = np.asarray(A, dtype=float)
    n = A.shape[0]
    scalar = np.ndim(t) == 0
    ts = np.atleast_1d(np.asarray(t, dtype=float))
    M = augmented(A, b)
    xa = np.append(np.asarray(x0, float), 1.0)
    m = ts.size
    if m >= 8:
        h = (ts[-1] - ts[0]) / (m - 1)
        if h > 0 and np.allclose(np.diff(ts), h, rtol=1e-9, atol=0):
            step = sla.expm(M * h)
            P = np.empty((block, n + 1, n + 1))
            P[0] = np.eye(n + 1)
            for j in range(1, block):
                P[j] = step @ P[j - 1]
            big = step @ P[-1]
            cur = sla.expm(M * ts[0]) @ xa if ts[0] != 0 else xa
            out = np.empty((m, n + 1))
            i = 0
            while i < m:
                k = min(block, m - i)
                out[i:i + k] = P[:k] @ cur
                i += k
                cur = big @ cur
            return out[:, :n]
    E = sla.expm(M[None] * ts[:, None, None])
    X = E[:, :n, :n] @ np.asarray(x0, float) + E[:, :n, n]
    return X[0] if scalar else X


def expm_batch(M):
    """``expm`` of a stack of small matrices in batched numpy operations.

    Scaling to a 1-norm <= 1/2 and a Taylor polynomial of degree 18 (remainder below
    ``0.5^19/19! < 1e-22`` relative), then squaring back; each matrix keeps its own
    number of squarings.  scipy's ``expm`` loops over a stack in Python, which made
    the locus of a defective ``A`` (e.g. 1/(s+1)^3) 20x slower.

    Parameters
    ----------
    M : array_like, shape (k, m, m)
        The matrices.

    Returns
    -------
    ndarray, shape (k, m, m)
        Their exponentials.

    Examples
    --------
    >>> E = expm_batch(np.array([[[0.0]], [[1.0]]]))
    >>> np.allclose(E[:, 0, 0], [1.0, np.e])
    True
    """
    M = np.asarray(M, float)
    k, m, _ = M.shape
    norm = np.max(np.sum(np.abs(M), axis=1), axis=1)
    sq = np.maximum(0, np.ceil(np.log2(np.maximum(norm, 1e-300) / 0.5))).astype(int)
    X = M * np.ldexp(1.0, -sq)[:, None, None]
    eye = np.broadcast_to(np.eye(m), X.shape)
    E = eye + X / 18.0
    for j in range(17, 0, -1):
        E = eye + np.matmul(X, E) / j
    for step in range(int(sq.max(initial=0))):
        sel = sq > step
        E[sel] = np.matmul(E[sel], E[sel])
    return E


# ------------------------------------------------------------------ extended precision
def expm_extended(M, terms=30, balance=None):
    """``expm(M)`` in ``np.longdouble``.

    Scaling-only balancing (``D^-1 M D``, ``D`` a diagonal of powers of two: exact),
    scaling to a 1-norm ``<= 1/4``, a Taylor polynomial in Horner form, squaring, and
    ``D (.) D^-1``.  The degree is the first whose remainder bound ``b^(m+1) / (m+1)! /
    (1 - b/(m+2))`` (``b`` the scaled norm) is below ``2^-72 (1 - b)``, 1/500 of the
    long-double epsilon relative to ``|e^B| >= 1 - b`` (at most ``terms``).  Balancing
    brings the castor's step matrix from a 1-norm of ~34 to ~0.3, so one squaring instead
    of eight, which is both cheaper and more accurate (the squarings of a non-normal
    matrix amplify its rounding).  Where long double is plain double this is a
    double-precision exponential, as accurate as Padé(13).

    Parameters
    ----------
    M : array_like, shape (n, n)
        The matrix (e.g. an augmented mode matrix times the grid step).
    terms : int, optional
        Largest number of Taylor terms.
    balance : tuple, optional
        The output of LAPACK's scaling-only ``dgebal`` of ``M`` (as float), if the
        caller has it (:class:`LinearMode` balances the same matrix for its Taylor terms).

    Returns
    -------
    ndarray of np.longdouble, shape (n, n)
    """
    Md = np.asarray(M, dtype=float)
    n = Md.shape[0]
    if n == 0:
        return np.zeros((0, 0), dtype=np.longdouble)
    _, lo, hi, ps, info = (dgebal(Md, scale=1, permute=0) if balance is None
                           else balance)
    d = np.ones(n)
    if info == 0:
        d[lo:hi + 1] = ps[lo:hi + 1]
    dl = d.astype(np.longdouble)
    A = np.asarray(M, dtype=np.longdouble) * (dl[None, :] / dl[:, None])
    nrm = float(np.abs(A).sum(axis=0).max())
    sq = max(0, int(np.ceil(np.log2(nrm / 0.25)))) if nrm > 0.25 else 0
    A = A / (np.longdouble(2) ** sq)
    b = nrm / 2.0 ** sq
    tiny = 2.0 ** -72 * (1.0 - b)
    m, term = 1, b
    while m < terms - 1:
        # term = b^m / m!; the bound on the rest after degree m
        nxt = term * b / (m + 1)
        if nxt / max(1.0 - b / (m + 2), 1e-300) <= tiny:
            break
        m += 1
        term = nxt
    eye = np.eye(n, dtype=np.longdouble)
    # A / j for every j in one operation: Horner is then a product and a sum a degree
    Aj = A[None, :, :] / np.arange(1, m + 1, dtype=np.longdouble)[:, None, None]
    R = eye + Aj[m - 1]
    T = np.empty_like(R)
    for j in range(m - 2, -1, -1):
        # R <- Aj[j] R + I in place (the same operations as "Aj[j] @ R + eye")
        np.matmul(Aj[j], R, out=T)
        np.add(T, eye, out=R)
    for _ in range(sq):
        R = R @ R
    return R * (dl[:, None] / dl[None, :])


def powers_extended(step, K):
    """``step^j``, ``j = 0..K``, as a stack in the precision of ``step`` (long double).

    By doubling, ``step^(h + j) = step^h step^j`` for ``j = 1..h`` in one batched
    product per doubling (6 products for K = 32, against 32 one at a time).

    Parameters
    ----------
    step : ndarray, shape (m, m)
        The one-step map (its dtype is kept).
    K : int
        Highest power.

    Returns
    -------
    ndarray, shape (K+1, m, m)
        ``P[j] = step^j`` (``P[0]`` the identity).
    """
    n1 = step.shape[0]
    P = np.empty((K + 1, n1, n1), dtype=step.dtype)
    P[0] = np.eye(n1, dtype=step.dtype)
    if K >= 1:
        P[1] = step
    h = 1
    while h < K:
        m = min(h, K - h)
        P[h + 1:h + m + 1] = np.matmul(P[h], P[1:m + 1])
        h += m
    return P


def taylor_stack(Mh, max_terms=40, balance=None):
    """Taylor terms ``(Mh)^j / j!`` as a stack, computed in a balanced basis.

    The powers are formed from the diagonally balanced matrix ``D^-1 Mh D`` (whose norm
    is ~``rho dt`` even when ``Mh`` is far from normal, e.g. 0.3 against 34 for the
    castor) and scaled back, so rounding errors stay relative to each state's natural
    size; the series is cut when two consecutive balanced terms fall below 1e-18.
    The terms are formed by the compiled loop (``_numba.linalg._taylor_terms``).

    Parameters
    ----------
    Mh : array_like, shape (m, m)
        Mode matrix times the step [dimensionless].
    max_terms : int, optional
        Largest number of terms.
    balance : tuple, optional
        The output of ``dgebal`` of ``Mh``, if the caller has it.

    Returns
    -------
    ndarray, shape (nterms, m, m), or None
        The terms, ``None`` if the balanced 1-norm exceeds 2 (then the caller uses
        Krylov terms or exponentials).
    """
    # scipy.linalg.matrix_balance(Mh, permute=False, separate=True), without its
    # wrapper (~12 us of a 15 us call): LAPACK's scaling-only balance
    Bm, lo, hi, ps, info = (dgebal(np.asarray(Mh, dtype=float), scale=1, permute=0)
                            if balance is None else balance)
    if info < 0:                                            # pragma: no cover
        raise ValueError(f"dgebal: illegal argument {-info}")
    sc = np.ones(Mh.shape[0])
    sc[lo:hi + 1] = ps[lo:hi + 1]
    if np.linalg.norm(Bm, 1) > 2.0:
        return None
    T = _linalg.taylor_terms_compiled(np.ascontiguousarray(Bm, dtype=float), max_terms)
    return T * (sc[None, :, None] / sc[None, None, :])


def taylor_terms(aug, xa, h):
    """Taylor terms ``V_j = (h aug)^j xa / j!`` of the exact flow over ``[0, h]``.

    ``(x(u h), 1) = sum_j V_j u^j`` for ``u`` in ``[0, 1]``.  For a step of at most
    0.2 rad of the fastest mode the terms decay like ``0.2^j / j!`` and 12-16 of them
    give the flow to round-off; they are added until the last two fall below 1e-18 of
    the largest.  The compiled ``_numba.linalg._krylov`` (the event kernel's) forms them.

    Parameters
    ----------
    aug : array_like, shape (n+1, n+1)
        Augmented mode matrix (:func:`augmented`) [1/s].
    xa : array_like, shape (n+1,)
        Augmented state ``(x0, 1)``.
    h : float
        Step [s].

    Returns
    -------
    ndarray, shape (nterms, n+1), or None
        The terms ``V_j``; ``None`` if they show transient growth (non-normal
        amplification beyond 1e4) or do not converge within 60, in which case the caller
        uses exponentials.
    """
    aug = np.ascontiguousarray(aug, dtype=float)
    xa = np.ascontiguousarray(xa, dtype=float)
    V = np.empty((60, xa.size))
    nt = _linalg.krylov_compiled(aug, xa, float(h), V)
    return V[:nt] if nt > 0 else None


# ------------------------------------------------------------------ the modal path
class Propagator:
    """Exact affine flows ``x' = A x + b`` of one matrix ``A`` (modal when well
    conditioned: :attr:`modal`).

    Parameters
    ----------
    A : (n, n) array_like
    eig : tuple, optional
        ``(eigenvalues, eigenvectors, condition number of the eigenvectors)`` if known.
    """

    def __init__(self, A, eig=None):
        self.A = np.array(A, float)
        if eig is None:
            lam, V = np.linalg.eig(self.A)
            cond = np.linalg.cond(V)
        else:
            lam, V, cond = eig
        self.modal = bool(np.isfinite(cond) and cond < MODAL_COND_MAX)
        if self.modal:
            self.lam, self.V, self.Vinv = lam, V, np.linalg.inv(V)
            # sample grids need one member of each complex-conjugate pair only: for a
            # real A, LAPACK returns conjugate eigenvalues with conjugate eigenvectors,
            # so for real x0 and b the partner's term is the conjugate (weight 2)
            up, lo = lam.imag > 0, lam.imag < 0
            if np.count_nonzero(up) == np.count_nonzero(lo):
                keep = np.flatnonzero(~lo)
            else:
                keep = np.arange(lam.size)
                up = np.zeros(lam.size, bool)
            self._lam_k = lam[keep]
            self._Vinv_k = self.Vinv[keep]
            self._VwT = (V[:, keep] * np.where(up[keep], 2.0, 1.0)).T
            #: ``(eigenvalues, rows of V^-1, weighted columns of V)`` of one member of
            #: each conjugate pair, complex and contiguous, for the compiled kernels
            self.compiled_modes = (np.ascontiguousarray(self._lam_k, complex),
                                   np.ascontiguousarray(self._Vinv_k, complex),
                                   np.ascontiguousarray(self._VwT, complex))

    def local(self, x0, b):
        """Cheap exact ``s -> x(s)`` from ``x0`` for repeated scalar evaluation."""
        if not self.modal:
            return lambda s: self.affine(x0, b, float(s))
        lam, V = self.lam, self.V
        c0 = self.Vinv @ x0
        cb = self.Vinv @ b

        def x_of(s):
            z = lam * s
            ez = np.exp(z)
            return (V @ (ez * c0 + s * phi1(z, ez) * cb)).real

        return x_of

    def scalar(self, x0, b, row):
        """Exact ``s -> (row . x(s), row . x'(s))`` along ``x' = A x + b`` from ``x0``.

        Modal systems only.  With ``c0 = V^-1 x0``, ``cb = V^-1 b`` and ``w = row V``,
        ``row . x(s) = Re sum_k w_k (e^{lambda_k s} c0_k + s phi1(lambda_k s) cb_k)`` and
        ``row . x'(s) = Re sum_k w_k e^{lambda_k s} (lambda_k c0_k + cb_k)``, evaluated
        in scalar complex arithmetic (a few microseconds for a handful of modes, against
        tens for the array expression).
        """
        wv = np.asarray(row, float) @ self.V
        a = (wv * (self.Vinv @ x0)).tolist()
        c = (wv * (self.Vinv @ b)).tolist()
        terms = list(zip(self.lam.tolist(), a, c))
        cexp = cmath.exp
        p1 = phi1_scalar

        def f(s):
            val = 0j
            der = 0j
            for lam, ak, ck in terms:
                z = lam * s
                e = cexp(z)
                val += e * ak + s * p1(z, e) * ck
                der += e * (lam * ak + ck)
            return val.real, der.real

        return f

    def affine(self, x0, b, t):
        """``x(t)`` along ``x' = A x + b`` from ``x0``: ``(n,)`` for scalar ``t``,
        ``(len(t), n)`` for a 1-D array."""
        if self.modal and np.ndim(t) == 0:
            return self.local(x0, b)(float(t))
        scalar = np.ndim(t) == 0
        ts = np.atleast_1d(np.asarray(t, float))
        if self.modal:
            c0 = self._Vinv_k @ x0
            cb = self._Vinv_k @ b
            z = np.multiply.outer(ts, self._lam_k)
            ez = np.exp(z)
            phi = phi1(z, ez)
            phi *= ts[:, None]
            phi *= cb
            ez *= c0
            ez += phi
            X = (ez @ self._VwT).real
        else:
            X = augmented_flow(self.A, b, x0, ts)
        return X[0] if scalar else X


_PROPAGATORS: dict = {}


def propagator(A) -> Propagator:
    """The :class:`Propagator` of ``A``, cached by content (the cache holds up to 512
    matrices and is then cleared).

    Parameters
    ----------
    A : array_like, shape (n, n)
        Mode matrix [1/s].

    Returns
    -------
    Propagator
        The same object for equal matrices.
    """
    A = np.asarray(A, float)
    key = (A.shape, A.tobytes())
    prop = _PROPAGATORS.get(key)
    if prop is None:
        if len(_PROPAGATORS) > 512:
            _PROPAGATORS.clear()
        prop = _PROPAGATORS[key] = Propagator(A)
    return prop


def clear_caches():
    """Forget the cached propagators (for benchmarks that time a cold start)."""
    _PROPAGATORS.clear()


def refine_stationary(A, b, xk, dt, drow, dconst, x_hi=None):
    """Root in ``(0, dt)`` of ``f'(s) = drow @ x(s) + dconst`` along the exact flow
    ``x' = A x + b`` from ``xk``, where ``f'`` changes sign over the step.

    Secant start, then safeguarded Newton with the exact ``f''``; every iterate uses
    the exact flow, so the result is exact to rounding (``|ds| < 1e-14 dt``).  For a
    diagonalisable ``A`` the iterates use the scalar modal expression
    (:meth:`Propagator.scalar`), otherwise the Taylor polynomial of the augmented flow
    over the step (:func:`taylor_terms`); the returned state is exact too.

    Parameters
    ----------
    A : array_like, shape (n, n)
        Mode matrix [1/s].
    b : array_like, shape (n,)
        Constant input of the mode.
    xk : array_like, shape (n,)
        State at the start of the step.
    dt : float
        Step [s].
    drow : array_like, shape (n,)
        Row of ``f'`` (the derivative of a switching function) on the state.
    dconst : float
        Constant part of ``f'``.
    x_hi : array_like, shape (n,), optional
        State at the end of the step, if known.

    Returns
    -------
    s : float
        The root [s].
    x : ndarray
        The state there.
    """
    prop = propagator(A)
    if x_hi is None:
        x_hi = prop.affine(xk, b, float(dt))
    f_lo = float(drow @ xk) + dconst
    f_hi = float(drow @ x_hi) + dconst
    V = None
    if prop.modal:
        fd = prop.scalar(xk, b, drow)

        def f_and_d(s):
            v, d = fd(s)
            return v + dconst, d
    else:
        V = taylor_terms(augmented(A, b), np.append(np.asarray(xk, float), 1.0), dt)
        if V is not None:
            # f'(u dt) as a polynomial in u (the exact flow to rounding over the step)
            coef = (V @ np.append(np.asarray(drow, float), 0.0))[::-1].tolist()
            coef[-1] += dconst
            dcoef = [c * (len(coef) - 1 - i) / dt for i, c in enumerate(coef[:-1])]

            def f_and_d(s):
                u = s / dt
                v = 0.0
                d = 0.0
                for c in coef:
                    v = v * u + c
                for c in dcoef:
                    d = d * u + c
                return v, d
        else:
            d2row = drow @ A
            d2c = float(drow @ b)
            x_of = prop.local(xk, b)

            def f_and_d(s):
                x = x_of(s)
                return float(drow @ x) + dconst, float(d2row @ x) + d2c
    s = newton_bracketed(f_and_d, 0.0, dt, f_lo, f_hi, 1e-14 * dt)
    if not prop.modal and V is not None:
        w = (s / dt) ** np.arange(V.shape[0])
        return s, (w @ V)[:-1]
    return s, prop.affine(xk, b, s)


# ------------------------------------------------------------------ one mode of the flow
class LinearMode:
    """One mode ``x' = M x + b`` of the event-exact flow, with its grid step maps.

    Parameters
    ----------
    M : (n, n) ndarray
    b : (n,) ndarray
    dt : float
        The grid step [s].
    K : int
        Grid steps per block: the step maps ``Phi(j dt)``, ``j = 0..K``, are formed.

    Attributes
    ----------
    M, b, dt
    aug : ndarray
        ``[[M, b], [0, 0]]``.
    stack : ndarray, shape (K + 1, n + 1, n + 1)
        ``Phi(j dt) = expm(aug j dt)``, formed in extended precision (long double, a
        64-bit mantissa on x86) as powers of one exponential and rounded once: they are
        applied at every grid step of every segment, so any error in them is systematic
        and would accumulate along a run like a frequency error (case 5, 5 s: 2e-13 s
        on the event times with double-precision exponentials).
    taylor : ndarray or None
        The Taylor terms of ``aug dt`` (:func:`taylor_stack`), ``None`` where their
        balanced norm is too large.
    """

    def __init__(self, M, b, dt, K):
        self.M = M
        self.b = b
        self.dt = dt
        self.aug = augmented(M, b)
        Mh = self.aug * dt
        # one scaling-only balance of the step matrix for both (dgebal does not
        # overwrite its input: scipy passes a copy)
        bal = dgebal(Mh, scale=1, permute=0)
        step = expm_extended(Mh, balance=bal)
        self.stack = powers_extended(step, K).astype(float)
        self._cache = {}
        self.taylor = taylor_stack(Mh, balance=bal)

    def mirrored(self):
        """The mode of the opposite input, ``x' = M x - b``, from this one.

        With ``D = diag(1, ..., 1, -1)`` its augmented matrix is ``D aug D``, so its
        exponentials, their powers and its Taylor terms are ``D (.) D``: every entry is
        this mode's up to sign, exactly (each is a sum of the same products, whose signs
        all flip together; balancing depends only on magnitudes).  This halves the set-up
        of a flow (the extended-precision step maps are its slowest part).
        """
        new = object.__new__(type(self))
        new.M = self.M
        new.b = -self.b
        new.dt = self.dt
        n = self.M.shape[0]
        d = np.ones(n + 1)
        d[n] = -1.0
        D2 = d[:, None] * d[None, :]
        new.aug = self.aug * D2
        new.stack = self.stack * D2
        new._cache = {}
        new.taylor = None if self.taylor is None else self.taylor * D2
        return new

    def field(self, x):
        """``M x + b`` (``x`` of shape ``(n,)`` or ``(k, n)``)."""
        return np.asarray(x, dtype=float) @ self.M.T + self.b

    def phi(self, t):
        """Augmented exponential ``expm(aug t)``.

        Up to one grid step directly; beyond, as ``Phi(dt)^k expm(aug r)`` with
        ``t = k dt + r`` and the extended-precision powers of :attr:`stack` (a direct
        Pade approximant of a long step loses accuracy in the squarings, by the
        non-normality of the castor's matrix: 1e-11 relative on delta' over 0.05 s).
        """
        return _linalg.phi_compiled(self.stack, self.aug, self.dt, float(t))

    def powers(self, h, count=64):
        """``expm(aug h)^j`` for ``j = 0..count-1`` (cached by ``h``)."""
        key = (float(h), count)
        P = self._cache.get(key)
        if P is None:
            step = self.phi(h)
            n1 = step.shape[0]
            P = np.empty((count, n1, n1))
            P[0] = np.eye(n1)
            for j in range(1, count):
                P[j] = step @ P[j - 1]
            if len(self._cache) > 8:
                self._cache.clear()
            self._cache[key] = P
        return P

    def taylor_terms(self, xa, h):
        """:func:`taylor_terms` of this mode from the augmented state ``xa`` over ``h``."""
        return taylor_terms(self.aug, xa, h)

    def local_state(self, xa, s):
        """Augmented state at local time ``s`` from ``xa`` (Taylor terms up to one grid
        step, ``expm`` beyond or as the fallback)."""
        if s == 0:
            return np.array(xa, dtype=float)
        if s <= self.dt * (1 + 1e-12):
            V = self.taylor_terms(xa, s)
            if V is not None:
                return V.sum(axis=0)
        return self.phi(s) @ xa

    def uniform(self, xa, t0, h, m, chunk=64):
        """Augmented states at ``t0 + k h``, ``k = 0..m-1``, from ``xa`` at 0: powers of
        one exponential applied in chunks (error growth ~ count * eps)."""
        P = self.powers(h, chunk)
        out = np.empty((m, xa.size))
        cur = self.local_state(xa, t0) if t0 != 0 else xa
        i = 0
        while i < m:
            k = min(chunk, m - i)
            out[i:i + k] = P[:k] @ cur
            i += k
            if i < m:
                cur = P[1] @ out[i - 1]
        return out

    def flow(self, x0, t):
        """Exact state ``x(t)`` from ``x0`` (``t`` scalar or 1-D array, s): ``(n,)`` or
        ``(len(t), n)``.  Uniformly spaced arrays use powers of one exponential."""
        xa = np.append(np.asarray(x0, dtype=float), 1.0)
        t = np.asarray(t, dtype=float)
        n = xa.size - 1
        if t.ndim == 0:
            return (self.phi(float(t)) @ xa)[:n]
        t = t.reshape(-1)
        m = t.size
        if m == 0:
            return np.empty((0, n))
        if m >= 3:
            h = (t[-1] - t[0]) / (m - 1)
            if h > 0 and np.allclose(np.diff(t), h, rtol=1e-9, atol=0):
                return self.uniform(xa, t[0], h, m)[:, :n]
        return np.array([(self.phi(ti) @ xa)[:n] for ti in t])


class InputFlow:
    """The exact flow of ``x' = A x + B w`` for a constant scalar input ``w`` that
    changes from one stretch to the next (the delayed loop's plant), with the step maps
    of one grid step ``dt``.

    Attributes
    ----------
    n : int
    dt : float
        The grid step [s].
    Phi, Gam : ndarray
        ``e^{A dt}`` and ``Gamma(dt) B``: one grid step is ``Phi x + Gam w``.
    """

    def __init__(self, A, B, dt):
        self.A = np.asarray(A, dtype=float)
        self.B = np.asarray(B, dtype=float)
        self.n = self.A.shape[0]
        self.dt = dt
        self.Phi, self.Gam = flow_map(self.A, self.B, dt)

    def at(self, x, w, t):
        """``x(t) = e^{At} x + Gamma(t) B w``."""
        E, g = flow_map(self.A, self.B, t)
        return E @ x + g * w
