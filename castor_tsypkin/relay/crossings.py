"""Crossings of the Tsypkin locus with the line ``Im F = -pi eps / (4 d)`` (eq. 45).

:func:`locus_crossings` brackets every crossing on a grid that resolves the locus poles
(``omega_n / k`` for every undamped pole and odd ``k``; the grid never straddles one,
so a pole, where ``Im F`` changes sign through infinity, is never reported), refines
all brackets at once (Newton with the analytic slope for a diagonalisable ``A``,
Chandrupatla's method otherwise) to ``1e-12`` relative in ``omega`` and judges each
crossing by (45)-(47).

The names keep the two stages apart: a :class:`LocusCrossing` is a solution of (45), a
*candidate*; :func:`~castor_tsypkin.relay.cycles.build_limit_cycle` turns it into a
checked :class:`~castor_tsypkin.relay.cycles.LimitCycle` (what ``Prediction.limit_cycles``
holds).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._protocol import html_table, json_ready
from ._numba import modal as _modal
from .kinds import analysis_for, loop_kind
from .locus import (
    UNDAMPED_RTOL,
    crossing_level,
    exact_evaluator,
    exact_locus,
    locus_poles,
    modal_data,
    parse_harmonics,
    singular_mask,
    truncated_locus,
)
from .roots import chandrupatla
from .system import RelaySystem, as_relay_system, finite_positive

__all__ = ["LocusCrossing", "locus_crossings", "check_band", "crossing_grid",
           "default_band_hz", "plant_band_hz", "symmetric_crossings"]

#: relative tolerance on omega of the refined crossings
OMEGA_RTOL = 1e-12


@dataclass(frozen=True)
class LocusCrossing:
    """One solution of (45): a candidate symmetric limit cycle.

    Attributes
    ----------
    omega : float
        Angular frequency in rad/s.
    frequency_hz : float
        Frequency in Hz.
    period_s : float
        Period ``2 pi / omega`` in s.
    re_F : float
        ``Re F`` at the crossing.
    bound : float
        ``lambda = pi C B / (4 omega)`` of (46); (45) requires ``re_F < bound``.
    on_negative_real_axis : bool
        ``re_F < 0`` (the paper's reading of (45), with ``lambda = 0``).
    slope : float
        ``d Im F / d omega`` at the crossing (s/rad).
    tsypkin_stable : bool
        Condition (47): ``slope > 0``.
    harmonics : "exact" or int
        Locus used.
    """

    omega: float
    frequency_hz: float
    period_s: float
    re_F: float
    bound: float
    on_negative_real_axis: bool
    slope: float
    tsypkin_stable: bool
    harmonics: object

    def to_dict(self) -> dict:
        """JSON-ready record (the ``crossings`` of ``castor-tsypkin locus --json``)."""
        return json_ready({
            "frequency_hz": self.frequency_hz, "omega_rad_s": self.omega,
            "period_s": self.period_s, "re_F": self.re_F, "bound": self.bound,
            "tsypkin_stable": self.tsypkin_stable,
            "on_negative_real_axis": self.on_negative_real_axis, "slope": self.slope,
            "harmonics": self.harmonics})

    def __str__(self):
        h = "exact locus" if self.harmonics == "exact" else f"N = {self.harmonics}"
        return (f"LocusCrossing at {self.frequency_hz:.6g} Hz ({h}): Re F = {self.re_F:.6g} "
                f"(bound {self.bound:.4g}), (47) "
                f"{'stable' if self.tsypkin_stable else 'unstable'}, slope {self.slope:.4g} s/rad")

    def _repr_html_(self):
        return html_table("LocusCrossing", [
            ("frequency [Hz]", self.frequency_hz), ("omega [rad/s]", self.omega),
            ("period [s]", self.period_s), ("Re F", self.re_F), ("bound (46)", self.bound),
            ("d Im F / d omega [s/rad]", self.slope),
            ("(47) Tsypkin-stable", self.tsypkin_stable), ("locus", self.harmonics)])


def check_band(band_hz):
    """Validate a frequency band and return it as floats.

    Parameters
    ----------
    band_hz : (float, float)
        ``(fmin, fmax)`` [Hz], both finite and positive, ``fmin < fmax``.

    Returns
    -------
    (float, float)

    Raises
    ------
    ValueError
        For anything but a pair, a bad end (named ``fmin`` or ``fmax``) or
        ``fmin >= fmax``.

    Examples
    --------
    >>> check_band([0.1, 10])
    (0.1, 10.0)
    >>> check_band((5, 1))
    Traceback (most recent call last):
    ...
    ValueError: fmin must be below fmax, got fmin=5 Hz >= fmax=1 Hz
    """
    try:
        lo, hi = band_hz
    except (TypeError, ValueError):
        raise ValueError(f"band_hz must be a pair (lo, hi) in Hz, got {band_hz!r}") from None
    lo = finite_positive("fmin", lo, "Hz")
    hi = finite_positive("fmax", hi, "Hz")
    if lo >= hi:
        raise ValueError(f"fmin must be below fmax, got fmin={lo:g} Hz >= fmax={hi:g} Hz")
    return lo, hi


def default_band_hz(sys):
    """The band (Hz) searched by default for a generic loop of this kind:
    :func:`plant_band_hz` for a delay-free loop,
    :func:`~castor_tsypkin.relay.delay.delayed_default_band` for a loop with delay.

    Parameters
    ----------
    sys : RelaySystem or python-control LTI

    Returns
    -------
    (float, float)
        ``(lo, hi)`` [Hz].
    """
    rs = as_relay_system(sys)
    return analysis_for(rs).default_band(rs)


def plant_band_hz(sys):
    """A band that brackets the dynamics of a generic delay-free loop.

    From a hundredth of the slowest non-zero pole magnitude to ten times the fastest,
    in Hz (``[0.01, 10]`` rad/s scaled by 1/2pi when every pole is at the origin).  With
    hysteresis ``eps`` and ``C B != 0`` the band also covers a hundredth to ten times the
    relay's own rate ``d |C B| / eps`` [rad/s]: at high frequency ``G ~ C B / p``, whose
    cycle under hysteresis has the half period ``2 eps / (d |C B|)`` (the integrator
    ``K/p``: ``omega = pi K d / (2 eps)``, however far from the poles).  The band is then
    clipped to what double precision resolves for the loop
    (:func:`~castor_tsypkin.relay.domains.resolvable_band_hz`) unless that leaves nothing.

    Parameters
    ----------
    sys : RelaySystem or python-control LTI
        The loop, or its plant.

    Returns
    -------
    (float, float)
        ``(lo, hi)`` [Hz].
    """
    rs = as_relay_system(sys)
    mags = np.abs(rs.eigenvalues)
    mags = mags[mags > 1e-12 * max(np.max(mags), 1e-300)]
    if mags.size == 0:
        lo, hi = 0.01, 10.0
    else:
        lo, hi = 0.01 * np.min(mags), 10.0 * np.max(mags)
    if rs.hysteresis > 0 and rs.CB != 0:
        rate = rs.relay_height * abs(rs.CB) / rs.hysteresis
        if np.isfinite(rate) and rate > 0:
            lo, hi = min(lo, 0.01 * rate), max(hi, 10.0 * rate)
    # never beyond what double precision resolves for the loop (a growing mode)
    from .domains import resolvable_band_hz

    rlo, rhi = resolvable_band_hz(rs)
    lo_hz, hi_hz = max(lo / (2 * np.pi), rlo), min(hi / (2 * np.pi), rhi)
    if not lo_hz < hi_hz:
        lo_hz, hi_hz = lo / (2 * np.pi), hi / (2 * np.pi)
    return float(lo_hz), float(hi_hz)


def _quasi_poles(rs: RelaySystem, lo, hi, kmax):
    """``(omega_p, relative width)`` for lightly damped poles seen by odd harmonics."""
    lam = rs.eigenvalues
    out = []
    for z in lam:
        if z.imag <= 0:
            continue
        zeta = abs(z.real) / abs(z)
        if zeta <= UNDAMPED_RTOL or zeta > 0.2:
            continue
        k = np.arange(1, int(min(kmax, z.imag / lo)) + 2, 2)
        wp = z.imag / k
        wp = wp[(wp > lo) & (wp < hi)]
        out.extend((w, zeta) for w in wp)
    return out


def _grid_parts(rs, lo, hi, harmonics, per_decade):
    """``(poles, n_base, extra)`` of :func:`crossing_grid`: the locus poles in the band,
    the size of the log-spaced base and the points around lightly damped poles."""
    N = parse_harmonics(harmonics)
    poles = locus_poles(rs, (lo, hi), N)
    kmax = 2 * N - 1 if N != "exact" else np.inf
    ndec = max(np.log10(hi / lo), 1e-3)
    n_base = max(64, int(per_decade * ndec))
    extra = []
    for wp, zeta in _quasi_poles(rs, lo, hi, kmax):
        f = np.array([-8, -4, -2, -1, -0.5, 0, 0.5, 1, 2, 4, 8]) * zeta
        extra.append(wp * (1 + f))
    return poles, n_base, extra


def crossing_grid(rs: RelaySystem, lo, hi, harmonics, per_decade=160, per_gap=12):
    """Sample frequencies and the singular breakpoints between them.

    Parameters
    ----------
    rs : RelaySystem
        The loop.
    lo, hi : float
        The band [rad/s].
    harmonics : int or "exact"
        Odd harmonics of the locus, or ``"exact"`` (which locus poles there are).
    per_decade : int, optional
        Base samples per decade.
    per_gap : int, optional
        Extra samples between consecutive locus poles.

    Returns
    -------
    grid : ndarray
        Sorted frequencies [rad/s] strictly between consecutive breakpoints.
    poles : ndarray
        Locus poles in the band [rad/s] (never sampled).
    """
    poles, n_base, extra = _grid_parts(rs, lo, hi, harmonics, per_decade)
    # compiled (tested against the numpy oracle tests/oracles/numpy_cycles.py)
    extra = np.concatenate(extra) if extra else np.empty(0)
    return (np.unique(_modal.assemble_grid(float(lo), float(hi), n_base,
                                           np.asarray(poles, float), int(per_gap), extra)),
            poles)


def locus_crossings(sys, band_hz=(1.0, 40.0), harmonics="exact", relay_height=None,
                    hysteresis=None):
    """Every crossing of the Tsypkin locus that satisfies (45) in a band.

    Parameters
    ----------
    sys : RelaySystem, CastorParameters or strictly proper SISO python-control LTI
    band_hz : (float, float)
        Frequency band in Hz.
    harmonics : "exact" or int
        Locus to use (``N`` odd harmonics, or the exact limit).
    relay_height : float, optional
        Relay height ``d > 0`` (default: the system's, 1 for the castor).
    hysteresis : float, optional
        Hysteresis half-width ``eps >= 0`` in units of ``y`` (default: the system's).

    Returns
    -------
    list of LocusCrossing
        Sorted by frequency; empty if there is no crossing in the band.
    """
    rs = as_relay_system(sys, relay_height, hysteresis)
    search = analysis_for(rs).crossings
    if search is None:
        kind = loop_kind(rs)
        raise ValueError(f"the crossings of the Tsypkin locus are the cycles of a symmetric "
                         f"two-position relay; this loop is {kind.shape.replace('_', ' ')} "
                         f"({rs.relay}{f', input R = {rs.input:g}' if rs.input else ''}): "
                         "its cycles come from predict()")
    return search(rs, check_band(band_hz), parse_harmonics(harmonics))


def symmetric_crossings(rs: RelaySystem, band_hz, harmonics):
    """:func:`locus_crossings` of a delay-free loop.

    Parameters
    ----------
    rs : RelaySystem
    band_hz : (float, float)
        Checked band [Hz] (:func:`check_band`).
    harmonics : "exact" or int
        Parsed.

    Returns
    -------
    list of LocusCrossing
    """
    from .domains import check_band_for

    lo_hz, hi_hz = check_band_for(rs, band_hz)
    N = harmonics
    lo, hi = 2 * np.pi * lo_hz, 2 * np.pi * hi_hz
    level = crossing_level(rs)

    def evaluate(w):
        return exact_locus(rs, w) if N == "exact" else truncated_locus(rs, w, N)

    grid, poles = crossing_grid(rs, lo, hi, N)
    md = modal_data(rs) if N == "exact" else None
    if md is not None and md.ok:
        # what exact_locus does, without its argument checks: the grid is finite, > 0
        # and clear of the poles by construction
        sing = singular_mask(rs, grid)
        re_g, im_g = md.sums(grid)
        F = re_g + 1j * im_g
        bad = ~sing & ~np.isfinite(F)
        sing = sing | bad
        F[sing] = complex(np.inf, np.inf)
    else:
        F, sing = evaluate(grid)
    if N == "exact":
        def g_many(w):
            # grid points and brackets avoid the poles (only the non-modal path calls it)
            return exact_evaluator(rs)(np.asarray(w, float)).imag
    else:
        def g_many(w):
            return truncated_locus(rs, np.asarray(w, float), N)[0].imag
    g = F.imag - level
    ok = np.isfinite(g) & ~sing
    # pole index of each sample: a sign change between samples in different gaps goes
    # through infinity and is not a crossing
    gap = np.searchsorted(poles, grid)

    # a sign change is trusted only if both samples stand clear of rounding: for a G that
    # is even in p (a conservative loop, e.g. 1/p^2) Im F vanishes identically and its
    # samples are pure rounding noise, which must not be reported as crossings
    fin = np.abs(F[ok])
    noise = 1e-12 * (float(np.max(fin.real + np.abs(fin.imag))) if fin.size else 0.0)
    lo_i, hi_i = _modal.sign_brackets(g, ok, gap, float(noise))
    if md is not None and md.ok and lo_i.size:
        # all brackets at once: safeguarded Newton with the analytic d Im F / d omega
        w, re, slope = _refine_modal(md, grid[lo_i], grid[hi_i], g[lo_i], g[hi_i], level)
        sing = singular_mask(rs, w)
        keep = np.isfinite(re) & np.isfinite(slope) & ~sing
        found = [(float(a), float(b), float(c)) for a, b, c in zip(w[keep], re[keep],
                                                                   slope[keep])]
    elif lo_i.size:
        # all brackets at once (one batched evaluation per iteration): Chandrupatla's
        # inverse quadratic interpolation, to OMEGA_RTOL / 10 like the modal path
        def fun(w, idx):
            return g_many(w) - level

        roots = chandrupatla(fun, grid[lo_i], grid[hi_i], g[lo_i], g[hi_i],
                             rtol=0.1 * OMEGA_RTOL)
        dw = 1e-6 * roots
        Fw, sw = evaluate(np.concatenate([roots, roots - dw, roots + dw]))
        m = roots.size
        F0, Fm, Fp = Fw[:m], Fw[m:2 * m], Fw[2 * m:]
        bad = sw[:m] | sw[m:2 * m] | sw[2 * m:] | ~np.isfinite(F0) | ~np.isfinite(Fm) \
            | ~np.isfinite(Fp)
        slope = (Fp.imag - Fm.imag) / (2 * dw)
        found = [(float(w), float(f.real), float(sl))
                 for w, f, sl, b in zip(roots, F0, slope, bad) if not b]
    else:
        found = []
    out = []
    seen = set()
    for w, re, slope in sorted(found):
        if w in seen:
            continue
        seen.add(w)
        bound = float(np.pi * rs.CB / (4.0 * w))      # switching_bound, eq. (46)
        if not re < bound:
            continue
        out.append(LocusCrossing(
            omega=w, frequency_hz=w / (2 * np.pi), period_s=2 * np.pi / w,
            re_F=re, bound=bound, on_negative_real_axis=bool(re < 0), slope=slope,
            tsypkin_stable=bool(slope > 0), harmonics=N))
    return out


def _refine_modal(md, a, b, g_a, g_b, level, max_iter=100):
    """Roots of ``Im F(omega) = level`` in the brackets ``[a_i, b_i]``, all at once.

    ``Im F = -(pi/4) Re sum_k r_k (h/2) tanhc(lambda_k h/2)`` with ``h = pi/omega``
    (:func:`castor_tsypkin.relay.locus._exact_modal`), whose derivative is exact:
    ``d Im F/d omega = (pi^2 / (8 omega^2)) Re sum_k r_k sech^2(lambda_k h/2)``.
    Newton starts from the secant of the bracketing samples ``g_a``, ``g_b``
    (``Im F - level`` there); steps that leave the current bracket are replaced by
    bisection, and the
    bracket shrinks with every evaluation, so each root converges (quadratically once
    Newton takes over) to ``OMEGA_RTOL / 10`` relative, the tolerance Brent's method
    is given on the scalar path.

    Returns
    -------
    omega, re_F, slope : ndarray
        Roots [rad/s], ``Re F`` there and ``d Im F / d omega`` there [s/rad].
    """
    # compiled (tested against the numpy oracle tests/oracles/numpy_cycles.py)
    return _modal.refine_crossings(np.asarray(a, float), np.asarray(b, float),
                                           np.asarray(g_a, float), np.asarray(g_b, float),
                                           float(level), OMEGA_RTOL * 0.1, md.k_lam, md.k_r,
                                           md.k_w, int(max_iter))
