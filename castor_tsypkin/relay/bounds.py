r"""Bounds on the motion of a relay loop, for the simulator's divergence check.

Every motion of the loop ``x' = A x - B u``, ``y = C x``, with a relay (or its Filippov
equivalent control while sliding) that keeps ``|u| <= d``, satisfies

.. math::

    |y(t)| \le |C e^{At} x_0| + d \int_0^t |g(s)|\,ds
           \le \kappa_C \|x_0\|_2 + d \|g\|_1 ,
    \qquad g(t) = C e^{At} B,\quad \kappa_C = \sup_{t \ge 0} \|C e^{At}\|_2 .

When ``A`` is Hurwitz both constants are finite and :func:`output_bound` returns them;
the simulator's default divergence limit on ``y`` is :data:`BOUND_MARGIN` times that
bound (so it scales with the loop's gain and the relay height, and a bounded motion never
reaches it).  ``||g||_1`` and ``kappa_C`` are evaluated on a uniform grid of
``e^{A h}`` powers out to ``e^{-40}`` of the slowest mode (exact samples; the trapezoid
rule and a sampled supremum are accurate to well within the margin), or, when that grid
would be too long (a lightly damped mode), by the modal bounds
``sum_i |r_i| / |Re lambda_i|`` and ``sum_i ||(C v_i) w_i^T||`` of a well-conditioned
eigenbasis.  Otherwise (``A`` not Hurwitz, or neither evaluation possible) the constants
are ``inf`` and the simulator keeps its generic rule, scaled by the loop's gain.
"""
from __future__ import annotations

import math

import numpy as np
import scipy.linalg as sla

__all__ = ["output_bound", "frequency_peak", "BOUND_MARGIN"]

#: the divergence limit is this multiple of the rigorous bound (margin for the sampled
#: evaluation of the bound; a bounded motion stays below the bound itself)
BOUND_MARGIN = 10.0
#: longest grid of e^{Ah} powers used for the sampled evaluation
_MAX_STEPS = 20_000
#: eigenvector conditioning up to which the modal bounds are used
_MODAL_COND = 1e8


def output_bound(A, B, C):
    """``(l1, kappa)``: ``||g||_1`` and ``sup_t ||C e^{At}||_2`` (``inf`` when unknown).

    For a Hurwitz ``A`` both are read off the sampled impulse response over
    ``(40 + 4 n) / alpha`` (``alpha`` the slowest decay rate; trapezoidal rule), or, when
    that needs too many steps, bounded from the modal form (well-conditioned
    eigenvectors only).

    Parameters
    ----------
    A : (n, n) array_like
    B, C : (n,) array_like
        ``g(t) = C e^{At} B`` is the impulse response of the linear part.

    Returns
    -------
    l1 : float
        ``int_0^inf |g(t)| dt``, ``inf`` when ``A`` is not Hurwitz or the bound is
        unknown.
    kappa : float
        ``sup_t ||C e^{At}||_2``, ``inf`` likewise.
    """
    A = np.asarray(A, float)
    B = np.asarray(B, float).reshape(-1)
    C = np.asarray(C, float).reshape(-1)
    n = A.shape[0]
    with np.errstate(all="ignore"):
        lam = np.linalg.eigvals(A)
    if not np.all(np.isfinite(lam)):
        return math.inf, math.inf
    alpha = float(np.min(-lam.real))
    if not alpha > 1e-12 * max(1.0, float(np.max(np.abs(lam)))):
        return math.inf, math.inf           # not Hurwitz: no finite bound
    rho = float(np.max(np.abs(lam)))
    T = (40.0 + 4.0 * n) / alpha
    h = min(T / 400.0, 0.1 / rho)
    steps = int(math.ceil(T / h))
    if steps <= _MAX_STEPS:
        E = sla.expm(A * h)
        g = np.empty(steps + 1)
        kap = 0.0
        row = C.copy()
        for k in range(steps + 1):
            g[k] = row @ B
            kap = max(kap, float(np.linalg.norm(row)))
            row = row @ E
            if not np.all(np.isfinite(row)):
                return math.inf, math.inf
        l1 = float(h * (np.abs(g).sum() - 0.5 * (abs(g[0]) + abs(g[-1]))))
        return l1, kap
    lam, V = np.linalg.eig(A)
    if not np.linalg.cond(V) < _MODAL_COND:
        return math.inf, math.inf
    W = np.linalg.inv(V)
    cv = C @ V
    r = cv * (W @ B)
    l1 = float(np.sum(np.abs(r) / (-lam.real)))
    kap = float(np.sum(np.abs(cv) * np.linalg.norm(W, axis=1)))
    return l1, kap


def frequency_peak(A, B, C, n_points=400):
    """``max |G(j omega)|`` on a log grid from ``1e-3 rho`` to ``1e3 rho`` (``rho`` the
    spectral radius of ``A``); poles on the imaginary axis give a large, finite value.  A scale of
    the loop's gain when ``A`` is not Hurwitz.

    Parameters
    ----------
    A : (n, n) array_like
    B, C : (n,) array_like
        State-space form of ``G``.
    n_points : int, optional
        Number of grid frequencies.

    Returns
    -------
    float
        The largest ``|G|`` on the grid (at least ``|C B| / rho``).
    """
    A = np.asarray(A, float)
    B = np.asarray(B, float).reshape(-1)
    C = np.asarray(C, float).reshape(-1)
    rho = float(np.max(np.abs(np.linalg.eigvals(A))))
    rho = rho if rho > 0 else 1.0
    n = A.shape[0]
    best = abs(float(C @ B)) / rho
    for w in np.geomspace(1e-3 * rho, 1e3 * rho, n_points):
        try:
            with np.errstate(all="ignore"):
                v = abs(complex(C @ np.linalg.solve(1j * w * np.eye(n) - A, B)))
        except np.linalg.LinAlgError:
            continue
        if np.isfinite(v):
            best = max(best, v)
    return best
