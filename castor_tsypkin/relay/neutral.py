r"""Neutral families of closed orbits, found from the structure of the linear part.

A relay loop ``w = -d sgn(y)`` (no hysteresis, no delay, symmetric relay) around a
``G(p)`` that is **even in p**, ``G(-p) = G(p)``, is reversible: the motion run backwards
in time is again a motion.  Then ``G(j omega)`` is real at every frequency, the exact
Tsypkin locus has ``Im F = 0`` at every frequency, and (45) holds everywhere: every
frequency is a candidate symmetric cycle, and where the candidate is a real cycle (one
switch per half period, the right switch direction, no sliding) the loop has a
*continuum* of closed orbits, each neutral (multiplier 1 along the family).  The locus
shows no crossing, since no sign change can be bracketed.

:func:`is_even` tests the structure: ``G(p) = sum_k C A^k B / p^{k+1}``, so ``G`` is even
exactly when every even Markov parameter ``C A^{2j} B`` vanishes (``j < n`` suffices, by
Cayley-Hamilton).  :func:`neutral_families` then finds the frequencies where the
symmetric cycles are valid, on the locus grid of the loop's own band
(:func:`~castor_tsypkin.relay.crossings.default_band_hz`, the locus poles as
breakpoints): each edge of a valid stretch is a locus pole (where the cycle's start
``x0`` is infinite), exactly, or else it is located by bisection on the validity to
``1e-12`` relative.  Beyond the band:

* a loop with every pole at the origin (``K/p^2``, ``K/p^4``: ``A`` nilpotent) has no
  time scale, so validity at one frequency is validity at all: ``[0, None]``;
* at high frequency a relative-degree-two ``G`` is ``C A B / p^2``, the double
  integrator, whose cycles are valid at every frequency when ``d C A B > 0``: a stretch
  valid at the band's top goes on to ``None`` (no upper bound); likewise at low frequency
  a ``G`` with a double pole at 0 (``K/p^2`` times a ``G_0`` with ``G_0(0) > 0``) goes down
  to 0.  Other ends are the band's, with a note.

Examples: ``K/(p^2 + w0^2)``, ``K d > 0``: valid above ``w0/(2 pi)`` (the closed form:
the half period ``(2/w0) arccos(K d/(K d + w0^2 A))`` runs from 0 to ``pi/w0``);
``K/p^2``: every frequency, the period ``4 sqrt(2 A/(K d))`` for the peak ``A``.
"""
from __future__ import annotations

import numpy as np

from .system import RelaySystem

__all__ = ["is_even", "neutral_families", "EVEN_RTOL"]

#: an even Markov parameter counts as zero below this share of the largest one (the
#: relative size at which a pole counts as undamped, locus.UNDAMPED_RTOL)
EVEN_RTOL = 1e-9
#: most states for which the structure is tested (2n Markov parameters)
MAX_STATES = 60
#: density of the validity scan: frequencies per decade, and per gap between locus poles
GRID_PER_DECADE, GRID_PER_GAP = 40, 4
#: relative width to which an edge that is no locus pole is located
EDGE_RTOL = 1e-12


def _markov(rs: RelaySystem):
    """``C A^k B / s^k`` for ``k = 0 .. 2n-1`` (``s`` the largest pole magnitude, or the
    norm of ``A``, so that the powers neither overflow nor underflow)."""
    A, B, C = rs.A, np.asarray(rs.B, float), np.asarray(rs.C, float)
    s = float(np.max(np.abs(rs.eigenvalues))) if rs.n_states else 0.0
    if not s > 0:
        s = float(np.linalg.norm(A)) or 1.0
    out = []
    v = B.copy()
    for _ in range(2 * rs.n_states):
        out.append(float(C @ v))
        v = (A @ v) / s
    return np.array(out)


def is_even(rs: RelaySystem) -> bool:
    """``G(p)`` of ``rs`` is even in ``p`` (every even Markov parameter vanishes, to
    :data:`EVEN_RTOL` of the largest); ``False`` for more than :data:`MAX_STATES`.

    Parameters
    ----------
    rs : RelaySystem
        The loop.

    Returns
    -------
    bool

    Examples
    --------
    >>> from castor_tsypkin.relay.system import tf_relay_system
    >>> is_even(tf_relay_system([1], [1, 0, 4])), is_even(tf_relay_system([1], [1, 1, 4]))
    (True, False)
    """
    if rs.n_states > MAX_STATES:
        return False
    m = _markov(rs)
    top = float(np.max(np.abs(m)))
    return bool(top > 0 and np.max(np.abs(m[0::2])) <= EVEN_RTOL * top)


def _relative_degree(m, top):
    nz = np.flatnonzero(np.abs(m) > EVEN_RTOL * top)
    return int(nz[0]) + 1 if nz.size else None


def _validity(rs, omegas):
    """Whether the symmetric candidate at each frequency [rad/s] is a real cycle."""
    from .crossings import LocusCrossing
    from .cycles import build_limit_cycles
    from .locus import exact_locus

    omegas = np.asarray(omegas, float)
    F, sing = exact_locus(rs, omegas)
    ok = ~sing & np.isfinite(F)
    out = np.zeros(omegas.size, bool)
    idx = np.flatnonzero(ok)
    crs = []
    for i in idx:
        w = float(omegas[i])
        bound = float(np.pi * rs.CB / (4.0 * w))
        re = float(F[i].real)
        crs.append(LocusCrossing(omega=w, frequency_hz=w / (2 * np.pi), period_s=2 * np.pi / w,
                                 re_F=re, bound=bound, on_negative_real_axis=bool(re < 0),
                                 slope=0.0, tsypkin_stable=False, harmonics="exact"))
    cycles = build_limit_cycles(rs, crs) if crs else []
    for i, cr, lc in zip(idx, crs, cycles):
        out[i] = bool(cr.re_F < cr.bound and lc.valid)
    return out, dict(zip(idx.tolist(), cycles))


def _edge(rs, a, b, valid_a, poles):
    """The frequency [rad/s] between ``a`` and ``b`` where the validity changes: a locus
    pole between them (exact), else bisection to 1e-12 relative."""
    between = poles[(poles > a) & (poles < b)]
    if between.size:
        return float(between[0] if valid_a is False else between[-1])
    lo, hi = a, b
    for _ in range(60):
        if hi - lo <= EDGE_RTOL * hi:
            break
        mid = np.sqrt(lo * hi)
        v, _ = _validity(rs, [mid])
        if bool(v[0]) == valid_a:
            lo = mid
        else:
            hi = mid
    return float(lo if valid_a else hi)


def neutral_families(rs: RelaySystem) -> list:
    """The neutral families of ``rs`` (see the module docstring), as ``Attractor``
    records of kind ``neutral_family``: one per frequency stretch where the symmetric
    cycles are valid, with ``frequency_range_hz = [lo, hi]`` (``hi = None``: no upper
    bound), the multipliers of the family's middle member, and a note with the reason.

    Parameters
    ----------
    rs : RelaySystem
        The loop.

    Returns
    -------
    list of Attractor
        Empty for a loop whose ``G`` is not even, with hysteresis or a delay, or with an
        asymmetric or three-position relay.
    """
    from .census import Attractor
    from .crossings import crossing_grid, default_band_hz
    from .kinds import loop_kind

    kind = loop_kind(rs)
    if kind.shape != "two_position" or kind.delayed or rs.hysteresis != 0:
        return []
    if not is_even(rs):
        return []
    m = _markov(rs)
    top = float(np.max(np.abs(m)))
    rel = _relative_degree(m, top)
    lam = rs.eigenvalues
    nilpotent = bool(np.all(np.abs(lam) <= 1e-12 * max(1.0, float(np.linalg.norm(rs.A)))))
    lo_hz, hi_hz = default_band_hz(rs)
    if nilpotent:
        # no time scale: G(p/c) = c^r G(p), so the cycle at one frequency is the scaled
        # cycle at any other
        grid, poles = np.array([1.0]), np.empty(0)
    else:
        from .cycles import system_propagator

        # a defective or ill-conditioned A builds each cycle with matrix exponentials
        # (~20 ms): a coarser scan
        dense = system_propagator(rs).modal
        grid, poles = crossing_grid(rs, 2 * np.pi * lo_hz, 2 * np.pi * hi_hz, "exact",
                                    per_decade=GRID_PER_DECADE if dense else 10,
                                    per_gap=GRID_PER_GAP if dense else 2)
    poles = np.asarray(poles, float)
    valid, cycles = _validity(rs, grid)
    if not valid.any():
        return []
    d = rs.relay_height
    # high-frequency limit: G ~ (C A B)/p^2 (relative degree 2), a double integrator
    hf_ok = rel == 2 and d * float(rs.C @ rs.A @ rs.B) > 0
    # low-frequency limit: a double pole at 0 with G p^2 -> K0, d K0 > 0
    lf_ok = False
    mags = np.abs(lam)
    zero = mags <= 1e-9 * max(float(np.max(mags)), 1e-300)
    if np.count_nonzero(zero) == 2 and not zero.all():
        # G p^2 at a p far below every other pole (sign only: the solve's condition
        # number ~ (scale/p)^2 = 1e8 leaves digits enough)
        p = 1e-4 * float(np.min(mags[~zero]))
        x = np.linalg.solve(p * np.eye(rs.n_states) - rs.A, np.asarray(rs.B, float))
        lf_ok = bool(d * float(rs.C @ x) * p * p > 0)
    out = []
    i = 0
    nv = valid.size
    while i < nv:
        if not valid[i]:
            i += 1
            continue
        j = i
        while j + 1 < nv and valid[j + 1]:
            j += 1
        notes = []
        if nilpotent:
            w_lo, w_hi = 0.0, None
            notes.append("every pole at the origin: the loop has no time scale, so its "
                         "cycles are valid at every frequency")
        else:
            if i > 0:
                w_lo = _edge(rs, float(grid[i - 1]), float(grid[i]), False, poles)
            elif lf_ok:
                w_lo = 0.0
            else:
                w_lo = float(grid[0])
                notes.append(f"valid down to the lower end of the loop's band, "
                             f"{lo_hz:.6g} Hz (not searched below)")
            if j < nv - 1:
                w_hi = _edge(rs, float(grid[j]), float(grid[j + 1]), True, poles)
            elif hf_ok:
                w_hi = None
            else:
                w_hi = float(grid[-1])
                notes.append(f"valid up to the upper end of the loop's band, {hi_hz:.6g} Hz "
                             f"(not searched above)")
        mid = cycles.get((i + j) // 2)
        mult = None
        if mid is not None and mid.multipliers is not None:
            mult = [float(v) for v in mid.multipliers]
        f_lo = w_lo / (2 * np.pi)
        f_hi = None if w_hi is None else w_hi / (2 * np.pi)
        a = Attractor(kind="neutral_family", frequency_range_hz=[float(f_lo), f_hi],
                      multipliers=mult if mult is not None else [1.0], sliding_percent=0.0,
                      switches_per_period=2.0)
        span = f"{f_lo:.6g}-{'inf' if f_hi is None else f'{f_hi:.6g}'} Hz"
        a.notes.append(f"G(p) is even in p (C A^k B = 0 for every even k): Im G(j omega) = 0, "
                       f"so Im F = 0 and every frequency is a candidate; the symmetric "
                       f"cycles are valid at {span}, a continuum of neutral closed orbits "
                       f"(the motion is reversible), none isolated, so the locus shows no "
                       f"crossing")
        a.notes.extend(notes)
        out.append(a)
        i = j + 1
    return out
