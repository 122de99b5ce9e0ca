"""Independent reference numerics shared by the test files.

Nothing here uses the package's own evaluation paths.  ``G(s)`` is a plain dense solve,
the Tsypkin sums are explicit loops, and the half-period closure integrates with
scipy's ``solve_ivp``.  That is what makes them usable as a second method.
"""
from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

__all__ = ["G_of", "sums", "half_period_closure"]


def G_of(rs, s):
    """``C (sI - A)^-1 B`` at the complex points ``s`` (numpy only)."""
    n = rs.n_states
    s = np.atleast_1d(s)
    M = s[:, None, None] * np.eye(n) - rs.A[None]
    return np.linalg.solve(M, np.broadcast_to(rs.B, (s.size, n))[..., None])[..., 0] @ rs.C


def sums(rs, w, N):
    """Truncated Tsypkin sums (44) over k = 1, 3, ..., 2N-1, computed here."""
    k = np.arange(1, 2 * N, 2, dtype=float)
    out = np.empty(np.size(w), complex)
    for i, wi in enumerate(np.atleast_1d(w)):
        g = G_of(rs, 1j * k * wi)
        out[i] = g.real.sum() + 1j * (g.imag / k).sum()
    return out


def half_period_closure(rs, omega, x0):
    """``|x(T/2) + x(0)| / |x(0)|`` with ``x' = A x - d B`` integrated by solve_ivp."""
    h = np.pi / omega
    d = rs.relay_height
    sol = solve_ivp(lambda t, x: rs.A @ x - d * rs.B, (0, h), x0, method="DOP853",
                    rtol=1e-12, atol=1e-14 * max(np.max(np.abs(x0)), 1e-300))
    return float(np.max(np.abs(sol.y[:, -1] + x0)) / np.max(np.abs(x0)))
