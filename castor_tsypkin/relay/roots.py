"""Bracketed root finding shared by the locus, the limit cycles, the Filippov kernel
and the sweeps.

* :func:`newton_bracketed`: one root of a scalar function with its derivative;
* :func:`newton_bracketed_batch`: many such roots at once (array operations);
* :func:`chandrupatla`: many roots at once without derivatives.

Every method keeps a bracket with a sign change, so it cannot leave it or fail to
converge; Newton's quadratic convergence does the work where it applies.
"""
from __future__ import annotations

import numpy as np

__all__ = ["chandrupatla", "newton_bracketed", "newton_bracketed_batch"]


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


def newton_bracketed(f_and_d, lo, hi, f_lo, f_hi, xtol, max_iter=100):
    """Root of a scalar ``f`` on ``[lo, hi]``, where ``f(lo)`` and ``f(hi)`` differ in sign.

    Parameters
    ----------
    f_and_d : callable
        ``u -> (f(u), f'(u))``.
    lo, hi, f_lo, f_hi : float
        The bracket and the values of ``f`` at its ends.
    xtol : float
        Absolute tolerance on the root (four units in the last place of ``u`` are added).
    max_iter : int

    Returns
    -------
    float
        Newton's method from the secant point, safeguarded by bisection: a step that
        leaves the current bracket, or a bracket that has not halved within two
        iterations, is replaced by the midpoint.  Stops when the Newton step is below
        the tolerance (returning the corrected point), when the bracket is that small,
        or when an iterate repeats the one before last (the rounding floor of ``f``,
        where Newton flips between two neighbouring points).
    """
    from ._numba.events import newton_step, secant_start

    # the steps are the compiled event kernel's own (events._newton runs the same loop on
    # a guard), so the method is written once
    u = secant_start(float(lo), float(hi), float(f_lo), float(f_hi))
    neg_lo = bool(f_lo < 0)
    width = float(hi) - float(lo)
    lo, hi = float(lo), float(hi)
    before = np.nan
    for it in range(max_iter):
        f, df = f_and_d(u)
        done, u_new, lo, hi, width = newton_step(it, u, float(f), float(df), lo, hi, neg_lo,
                                                  width, before, float(xtol))
        if done:
            return u_new
        before, u = u, u_new
    return u


def newton_bracketed_batch(fun, lo, hi, f_lo, f_hi, tol, ftol=0.0, max_iter=60):
    """Roots of ``fun`` in the brackets ``[lo_j, hi_j]`` (sign change), all at once.

    Secant start; Newton steps that leave the shrinking bracket become bisections
    (targets just beyond an end are clipped to it, so a root at an end converges in a
    step or two); an element stops when its Newton correction or its bracket is below
    ``tol_j`` (plus four units in the last place of ``s``), or when ``|f| <= ftol_j``, the
    rounding floor of ``f`` (below it Newton only flips between neighbouring points).
    An element whose ends have the same sign (rounding-level ends) takes the end with the
    smaller ``|f|``.

    Parameters
    ----------
    fun : callable
        ``fun(s, idx) -> (f, f')`` at the points ``s`` of the still-active elements
        ``idx``.
    lo, hi : array_like
        The brackets.
    f_lo, f_hi : array_like
        ``f`` at their ends.
    tol : float or array_like
        Tolerance on the root, per element or one for all.
    ftol : float or array_like, optional
        Rounding floor of ``|f|``.
    max_iter : int, optional
        Iterations at most.

    Returns
    -------
    ndarray
        The roots, one per bracket.

    Examples
    --------
    >>> r = newton_bracketed_batch(lambda s, idx: (s * s - 2.0, 2.0 * s), [1.0, -2.0],
    ...                            [2.0, -1.0], [-1.0, 2.0], [2.0, -1.0], 1e-15)
    >>> bool(np.allclose(r, [2 ** 0.5, -(2 ** 0.5)], rtol=1e-15, atol=0.0))
    True
    """
    lo = np.array(lo, float)
    hi = np.array(hi, float)
    f_lo = np.asarray(f_lo, float)
    f_hi = np.asarray(f_hi, float)
    tol = np.broadcast_to(np.asarray(tol, float), lo.shape)
    ftol = np.broadcast_to(np.asarray(ftol, float), lo.shape)
    with np.errstate(all="ignore"):
        s = lo - f_lo * (hi - lo) / (f_hi - f_lo)
    s = np.where((s > lo) & (s < hi), s, 0.5 * (lo + hi))
    neg_lo = f_lo < 0
    # no sign change (rounding-level ends): the end with the smaller |f|
    same = (f_lo < 0) == (f_hi < 0)
    s = np.where(same, np.where(np.abs(f_lo) <= np.abs(f_hi), lo, hi), s)
    act = np.flatnonzero(~same)
    for _ in range(max_iter):
        if act.size == 0:
            break
        f1, f2 = fun(s[act], act)
        left = (f1 < 0) == neg_lo[act]
        lo[act] = np.where(left, s[act], lo[act])
        hi[act] = np.where(left, hi[act], s[act])
        with np.errstate(all="ignore"):
            step = -f1 / f2
        # the tolerance cannot be finer than the spacing of doubles at s
        tl = tol[act] + 4 * np.finfo(float).eps * np.abs(s[act])
        done = ((np.abs(f1) <= ftol[act]) | (np.abs(step) <= tl)
                | (hi[act] - lo[act] <= tl))
        s_new = s[act] + np.where(done, 0.0, step)
        la, ha = lo[act], hi[act]
        # a Newton target just beyond an end of the bracket (a root at the end itself, up
        # to rounding) is clipped to that end; one further beyond means bisection
        width = ha - la
        s_new = np.where((s_new > ha) & (s_new < ha + width), ha, s_new)
        s_new = np.where((s_new < la) & (s_new > la - width), la, s_new)
        bad = ~done & (~(s_new >= la) | ~(s_new <= ha) | ~np.isfinite(s_new))
        s_new = np.where(bad, 0.5 * (la + ha), s_new)
        # clipped onto the end that was just evaluated: the root is there
        done |= s_new == s[act]
        s[act] = np.where(f1 == 0, s[act], s_new)
        act = act[~done]
    return s
