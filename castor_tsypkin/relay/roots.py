"""Vectorised bracketed root finding shared by the locus and the sweeps."""
from __future__ import annotations

import numpy as np

__all__ = ["chandrupatla"]


def chandrupatla(f, a, b, fa, fb, rtol=1e-13, max_iter=100):
    """Vectorised bracketed root finding (Chandrupatla 1997), element-wise convergence.

    Parameters
    ----------
    f : callable
        ``f(x, idx)`` evaluates the functions of the still-active elements ``idx`` at
        ``x`` (arrays of the same length).
    a, b : array_like
        Bracket ends, with ``fa = f(a)`` and ``fb = f(b)`` of opposite signs.
    rtol : float
        Relative tolerance on the root.
    max_iter : int
        Iteration cap.

    Returns
    -------
    ndarray
        The roots.  Converged elements are frozen, so each result depends on its own
        bracket only (inverse quadratic interpolation, bisection where it fails).
    """
    a = np.array(a, float)
    b = np.array(b, float)
    fa = np.array(fa, float)
    fb = np.array(fb, float)
    c, fc = a.copy(), fa.copy()
    t = np.full(a.shape, 0.5)
    xtol = rtol * np.minimum(np.abs(a), np.abs(b))
    res = np.where(np.abs(fa) < np.abs(fb), a, b)
    act = np.arange(a.size)
    done0 = (fa == 0) | (fb == 0)
    res[done0] = np.where(fa[done0] == 0, a[done0], b[done0])
    act = act[~done0]
    eps = np.finfo(float).eps
    for _ in range(max_iter):
        if act.size == 0:
            break
        xt = a[act] + t[act] * (b[act] - a[act])
        ft = f(xt, act)
        same = np.sign(ft) == np.sign(fa[act])
        # shift the bracket
        ca = np.where(same, a[act], b[act])
        cfa = np.where(same, fa[act], fb[act])
        nb = np.where(same, b[act], a[act])
        nfb = np.where(same, fb[act], fa[act])
        c[act], fc[act] = ca, cfa
        b[act], fb[act] = nb, nfb
        a[act], fa[act] = xt, ft
        am, bm, cm = a[act], b[act], c[act]
        fam, fbm, fcm = fa[act], fb[act], fc[act]
        xm = np.where(np.abs(fam) < np.abs(fbm), am, bm)
        fm = np.where(np.abs(fam) < np.abs(fbm), fam, fbm)
        tol = 2 * eps * np.abs(xm) + 0.5 * xtol[act]
        with np.errstate(all="ignore"):
            tlim = tol / np.abs(bm - cm)
        fin = (tlim > 0.5) | (fm == 0) | ~np.isfinite(tlim)
        res[act[fin]] = xm[fin]
        with np.errstate(all="ignore"):
            xi = (am - bm) / (cm - bm)
            phi = (fam - fbm) / (fcm - fbm)
            iqi = (phi * phi < xi) & ((1 - phi) ** 2 < 1 - xi)
            tn = (fam / (fbm - fam) * fcm / (fbm - fcm)
                  + (cm - am) / (bm - am) * fam / (fcm - fam) * fbm / (fcm - fbm))
        tn = np.where(iqi & np.isfinite(tn), tn, 0.5)
        tn = np.clip(tn, tlim, 1 - tlim)
        t[act] = tn
        act = act[~fin]
    if act.size:
        res[act] = np.where(np.abs(fa[act]) < np.abs(fb[act]), a[act], b[act])
    return res
