r"""Continuation of the exact cycles of any relay shape in one parameter, and their folds.

The cycles of :mod:`castor_tsypkin.relay.pulses` solve ``F(u, p) = 0``: ``u`` the piece
durations of the switching pattern (and the kernel coordinate of an integrator), ``F``
the switching conditions of the loop ``family(p)`` in the time domain.  Each family is
traced on the full period (the four-piece pattern of a three-position relay even where
the relay is symmetric, so the parameter may break the symmetry) by pseudo-arclength
continuation in ``z = (u / P0, (p - p0) / |p1 - p0|)``: the tangent is the null vector
of the central-difference Jacobian ``[F_u, F_p]``, the predictor steps along it, the
corrector is Newton on ``F = 0`` and ``t . (z - z_pred) = 0``, the step grows by 1.4
after an easy correction and halves after a failed one.

A **fold** (saddle-node) is where the branch turns back in ``p``: the ``p``-component of
the tangent changes sign between two points (the tangents oriented along the branch).
It is located on the chord between them (Brent's method in the chord parameter, each
value a corrected point on the hyperplane normal to the chord) to ``1e-12`` of the
step.  A branch stops at the ends of the range, when a piece duration reaches zero (the
pattern changes), when the corrector fails at the smallest step, or after
``max_points``.  Every point is a full cycle (:class:`~castor_tsypkin.relay.pulses.PulseCycle`):
validity, multipliers and stability are reported along the branch.

The result is a :class:`~castor_tsypkin.relay.continuation.BifurcationDiagram` with
branches of kind ``"pulse_cycle"`` and bifurcations of type ``"fold"``.
"""
from __future__ import annotations

import time

import numpy as np
from scipy.optimize import brentq

from . import pulses as PU
from .continuation import Bifurcation, BifurcationDiagram, Branch, BranchPoint, check_span
from .crossings import check_band, default_band_hz
from .system import RelaySystem

__all__ = ["continue_pulse_family", "full_pattern", "BRANCH_KIND"]

#: the kind of the branches traced here
BRANCH_KIND = "pulse_cycle"
#: relative step of the central differences of the Jacobian
_FD = 1e-7


def full_pattern(rs: RelaySystem, name: str) -> PU.Pattern:
    """The pattern ``name`` of ``rs`` over the whole period (the half-wave symmetric
    three-position pattern as its four pieces).

    Parameters
    ----------
    rs : RelaySystem
    name : str
        A :class:`~castor_tsypkin.relay.pulses.Pattern` name.

    Returns
    -------
    Pattern
    """
    rel = rs.relay
    on, off = rel.thresholds
    if name in ("three_position", "three_position_asymmetric"):
        return PU.Pattern("three_position_asymmetric", (rel.high, 0.0, rel.low, 0.0),
                          (on, off, -on, -off), (1, -1, -1, 1))
    for pat in PU.patterns_for(rs):
        if pat.name == name:
            return pat
    raise ValueError(f"the relay of this loop has no {name!r} pattern")


def _full_seed(rs, cand):
    """``(pattern name, u)`` on the full period from a candidate."""
    d = np.asarray(cand.durations, float)
    kern = np.asarray(cand.kernel, float)
    if cand.pattern.half_wave:
        d = np.concatenate([d, d])
        K = PU.state_kernel(rs)
        if K.shape[1]:
            x0 = PU.periodic_start(rs, cand.pattern, cand.durations)[0]
            kern = K.T @ x0
    return cand.pattern.name, np.concatenate([d, kern])


class _Family:
    def __init__(self, family, name):
        self.family, self.name = family, name
        self.cache = {}

    def system(self, p):
        rs = self.cache.get(p)
        if rs is None:
            if len(self.cache) > 64:
                self.cache.clear()
            rs = self.cache[p] = self.family(float(p))
        return rs

    def pattern(self, p):
        return full_pattern(self.system(p), self.name)

    def residual(self, z_many, P0, span):
        """``F`` at many ``z`` (rows) at once where they share ``p``, else one by one."""
        out = []
        for z in np.atleast_2d(z_many):
            u, p = z[:-1] * P0, z[-1] * span[1] + span[0]
            rs = self.system(p)
            pat = self.pattern(p)
            nf = pat.n_free
            nk = u.size - nf
            out.append(PU.batched_residuals(rs, pat, u[None, :nf],
                                            u[None, nf:] if nk else None)[0])
        return np.array(out)


def _jacobian(fam, z, P0, span):
    m = z.size
    steps = np.full(m, _FD)
    Z = np.repeat(z[None], 2 * m, axis=0)
    for j in range(m):
        Z[2 * j, j] += steps[j]
        Z[2 * j + 1, j] -= steps[j]
    FF = fam.residual(Z, P0, span)
    return (FF[0::2] - FF[1::2]).T / (2 * steps)[None, :]


def _tangent(J, prev=None):
    t = np.linalg.svd(J)[2][-1]
    if prev is not None and float(t @ prev) < 0:
        t = -t
    return t / np.linalg.norm(t)


def _correct(fam, z_pred, t, P0, span, max_iter=12, tol=1e-13):
    """Newton on ``F(z) = 0``, ``t . (z - z_pred) = 0``; ``None`` if it fails."""
    z = z_pred.copy()
    nu = z.size - 1
    for _ in range(max_iter):
        F = fam.residual(z, P0, span)[0]
        if not np.all(np.isfinite(F)):
            return None
        J = _jacobian(fam, z, P0, span)
        G = np.concatenate([F, [float(t @ (z - z_pred))]])
        M = np.vstack([J, t[None, :]])
        try:
            dz = -np.linalg.solve(M, G)
        except np.linalg.LinAlgError:
            return None
        z = z + dz
        if np.any(z[:nu] <= 0):
            return None
        if float(np.max(np.abs(dz))) <= tol:
            F = fam.residual(z, P0, span)[0]
            scale = max(1.0, float(np.max(np.abs(z[:nu]))))
            return z if np.all(np.isfinite(F)) and float(np.max(np.abs(F))) <= 1e-10 * scale \
                else None
    return None


def _point(fam, z, P0, span):
    u, p = z[:-1] * P0, z[-1] * span[1] + span[0]
    rs = fam.system(p)
    pat = fam.pattern(p)
    nf = pat.n_free
    cand = PU.PulseCandidate(pat, u[:nf], u[nf:], True, "continuation")
    cyc = PU.build_pulse_cycle(rs, cand)
    deg = next(iter(rs.display.items()), None)
    amp_deg = mean_deg = None
    if deg is not None and deg[1][0] == "deg":
        amp_deg = float(deg[1][1] * cyc.state_amplitude(deg[0]))
        mean_deg = float(deg[1][1] * cyc.state_means()[deg[0]])
    mult = cyc.multipliers if cyc.multipliers is not None else np.array([])
    return BranchPoint(
        value=float(p), frequency_hz=cyc.frequency_hz, amplitude_output=cyc.amplitude_output,
        amplitude_deg=amp_deg, mean_deg=mean_deg, sliding_percent=0.0,
        multipliers=np.asarray(mult, float), stable=bool(cyc.valid and cyc.orbitally_stable),
        valid=bool(cyc.valid), u=u.copy(), period_s=cyc.period_s, system=rs, cycle=cyc)


def _trace(fam, z0, P0, span, direction, ds_max, max_points):
    """Points ``z`` from ``z0`` along the branch; ``(zs, tangents, status)``."""
    zs = [z0]
    J = _jacobian(fam, z0, P0, span)
    t = _tangent(J)
    if t[-1] * direction < 0:
        t = -t
    ts = [t]
    ds = 0.25 * ds_max
    status = "max_points"
    while len(zs) < max_points:
        z_pred = zs[-1] + ds * ts[-1]
        z_new = _correct(fam, z_pred, ts[-1], P0, span)
        if z_new is None:
            ds *= 0.5
            if ds < 1e-6 * ds_max:
                status = "corrector failed"
                break
            continue
        pv = z_new[-1]
        if not (-1e-12 <= pv <= 1 + 1e-12):
            # land on the end of the range: the point at the end value, at fixed p
            end = 1.0 if pv > 1 else 0.0
            frac = (end - zs[-1][-1]) / (pv - zs[-1][-1])
            z_pred = zs[-1] + frac * (z_new - zs[-1])
            e = np.zeros_like(z_pred)
            e[-1] = 1.0
            z_end = _correct(fam, z_pred, e, P0, span)
            if z_end is not None:
                zs.append(z_end)
                ts.append(_tangent(_jacobian(fam, z_end, P0, span), ts[-1]))
            status = "end of range"
            break
        t_new = _tangent(_jacobian(fam, z_new, P0, span), ts[-1])
        zs.append(z_new)
        ts.append(t_new)
        nu = z_new.size - 1
        d = z_new[:nu] * P0
        if np.any(d[:fam.pattern(pv * span[1] + span[0]).n_free] <= 1e-9 * float(np.sum(d))):
            status = "a piece vanished (the pattern changes)"
            break
        ds = min(ds_max, 1.4 * ds)
    return zs, ts, status


def _corrected(sig, fam, za, chord, n, P0, span):
    """The corrected point at ``sigma = sig`` of the chord from ``za`` (direction ``n``)."""
    z = _correct(fam, za + sig * chord, n, P0, span)
    if z is None:
        raise RuntimeError("the corrector failed on the chord")
    return z


def _fold_test(sig, fam, za, chord, n, P0, span, ta):
    """The tangent's p-component at the corrected point ``sig`` of the chord."""
    z = _corrected(sig, fam, za, chord, n, P0, span)
    return float(_tangent(_jacobian(fam, z, P0, span), ta)[-1])


def _locate_fold(fam, za, zb, P0, span, ta):
    """The fold between ``za`` and ``zb`` (where the tangent's p-component vanishes).

    The family goes to Brent as an argument, not in a closure (scipy's ``brentq`` keeps
    its function in a reference cycle: a closure's family would stay alive until the
    cyclic garbage collector runs)."""
    chord = zb - za
    n = chord / np.linalg.norm(chord)
    args = (fam, za, chord, n, P0, span, ta)
    ga, gb = _fold_test(0.0, *args), _fold_test(1.0, *args)
    if ga * gb > 0:
        raise RuntimeError("no sign change of dp/ds on the chord")
    sig = brentq(_fold_test, 0.0, 1.0, args=args, xtol=1e-12, rtol=4 * np.finfo(float).eps,
                 maxiter=100)
    return _corrected(sig, fam, za, chord, n, P0, span)


def continue_pulse_family(family, span, *, band_hz=None, steps=100, max_points=None,
                          name="p", unit="", label="", **unused) -> BifurcationDiagram:
    """Trace every cycle family of a relay loop of any shape over a parameter range, and
    locate its folds (module docstring).

    Parameters
    ----------
    family : callable
        ``value -> RelaySystem``; every value of the range gives the same relay shape
        (the same patterns).
    span : (float, float)
        Start and stop values.
    band_hz : (float, float), optional
        Band of the cycles searched at the start; default the start loop's default band.
    steps : int, default 100
        The largest step is ``1/steps`` of the range (in the scaled arclength).
    max_points : int, optional
        Largest number of points per branch direction (default ``20 * steps``).
    name, unit, label : str
        For reports.
    **unused
        Options of the classical continuation this one does not take (``census``, ...).

    Returns
    -------
    BifurcationDiagram
        Branches of kind ``"pulse_cycle"``, bifurcations of type ``"fold"``.

    Raises
    ------
    ValueError
        For a range that is not two different finite numbers, or ``steps < 2``.
    """
    p0, p1, steps = check_span(span, steps, name, unit)
    t_start = time.perf_counter()
    rs0 = family(p0)
    band = check_band(band_hz if band_hz is not None else default_band_hz(rs0))
    scale = (p0, p1 - p0)
    max_points = max_points or 20 * int(steps)
    ds_max = 1.0 / int(steps)
    branches, bifs, notes = [], [], []
    traced = []              # (scaled points, P0) of every branch, for the duplicate test
    seeds = PU.pulse_candidates(rs0, band)
    if not seeds:
        notes.append(f"no cycle of the relay's patterns at {name} = {p0:g} in "
                     f"{band[0]:g}-{band[1]:g} Hz")
    for cand in seeds:
        pname, u0 = _full_seed(rs0, cand)
        fam = _Family(family, pname)
        P0 = float(np.sum(u0[:full_pattern(rs0, pname).n_free]))
        z0 = np.concatenate([u0 / P0, [0.0]])
        if any(_on_branch(zs_b, P0_b, z0, P0) for zs_b, P0_b in traced):
            continue
        zs, ts, status = _trace(fam, z0, P0, scale, +1, ds_max, max_points)
        back_zs, back_ts, back_status = _trace(fam, z0, P0, scale, -1, ds_max, max_points)
        # the branch in order of the arclength: backwards (reversed), then forwards
        allz = back_zs[::-1] + zs[1:]
        allt = [-t for t in back_ts[::-1]] + ts[1:]
        pts = [_point(fam, z, P0, scale) for z in allz]
        br = Branch(kind=BRANCH_KIND, points=pts, status=[back_status, status],
                    origin=f"{cand.pattern.name} cycle at {name} = {p0:g}")
        traced.append((allz, P0))
        branches.append(br)
        i_branch = len(branches) - 1
        for k in range(len(allz) - 1):
            if allt[k][-1] * allt[k + 1][-1] < 0:
                try:
                    zf = _locate_fold(fam, allz[k], allz[k + 1], P0, scale, allt[k])
                except (RuntimeError, ValueError, np.linalg.LinAlgError) as exc:
                    notes.append(f"a fold between {name} = {pts[k].value:.6g} and "
                                 f"{pts[k + 1].value:.6g} could not be located: {exc}")
                    continue
                pf = _point(fam, zf, P0, scale)
                bifs.append(Bifurcation(type="fold", value=pf.value, branch=i_branch,
                                        frequency_hz=pf.frequency_hz,
                                        amplitude_deg=pf.amplitude_deg,
                                        amplitude_output=pf.amplitude_output,
                                        detail=f"{pname} cycles: the branch turns back"))
    return BifurcationDiagram(name=name, span=(p0, p1), branches=branches,
                              bifurcations=bifs, castor=bool(rs0.display), unit=unit,
                              label=label, elapsed_s=time.perf_counter() - t_start,
                              notes=notes)


def _on_branch(zs, P0_b, z0, P0):
    """``z0`` (scaled by ``P0``) is a point of a branch traced as ``zs`` (scaled by
    ``P0_b``)."""
    u = z0[:-1] * P0
    for z in zs:
        if z.size == z0.size and abs(z[-1] - z0[-1]) <= 1e-9 and np.allclose(
                z[:-1] * P0_b, u, rtol=1e-6, atol=1e-9 * float(np.sum(u))):
            return True
    return False
