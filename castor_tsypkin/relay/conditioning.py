"""Conditioning of a relay loop's realisation: balancing, and a precision check.

A transfer function of high order given by its coefficients (``--tf``) is realised in
controllable canonical form, whose matrix can span dozens of decades (poles 1..30:
entries up to 2.7e32).  :func:`balanced` applies LAPACK's ``dgebal`` scaling
(``scipy.linalg.matrix_balance``, powers of two: exact, the transfer function is
unchanged bit for bit in exact arithmetic) to ``A``, ``B`` and ``C``.

Even balanced, the exponentials such a matrix needs may have no correct digit left.
:func:`locus_precision` measures it with a second method: the exact locus depends only on
``G`` (a scalar), so the *transposed* realisation ``(A^T, C^T, B^T)`` gives the same
locus in exact arithmetic; the relative difference of the two at the crossings found
estimates the error of either there.  :func:`check_precision` turns a difference above
:data:`LOCUS_RTOL` into one ``ValueError`` line instead of a list of meaningless
crossings (the degree-30 plant of poles 1..30: differences of order 1, and 67 spurious
"cycles" of amplitude ~1e-33).
"""
from __future__ import annotations

import numpy as np

__all__ = ["balanced", "locus_precision", "check_precision", "unresolved_from_hz", "LOCUS_RTOL",
           "BALANCE_ORDER", "CHECK_ORDER"]

#: the realisation of a --tf loop of at least this order is balanced
BALANCE_ORDER = 8
#: relative disagreement of the two realisations' loci above which the loop is refused
LOCUS_RTOL = 1e-6
#: states from which the precision check runs (below it the realisations agree to ~1e-13)
CHECK_ORDER = 8


def balanced(A, B, C):
    """``(D^-1 A D, D^-1 B, C D)`` with ``D`` the power-of-two scaling of ``dgebal``
    (scipy's ``matrix_balance`` without permutation): the same ``G(p)``, exactly, with
    better-conditioned states.

    Parameters
    ----------
    A : array_like, shape (n, n)
        State matrix [1/s].
    B, C : array_like, shape (n,)
        Input and output vectors.

    Returns
    -------
    A, B, C : ndarray
        The balanced realisation.

    Examples
    --------
    >>> A, B, C = balanced([[0.0, 1e4], [-1e-4, -1.0]], [0.0, 1.0], [1.0, 0.0])
    >>> float(C @ B), float(C @ A @ B)     # the Markov parameters are unchanged
    (0.0, 10000.0)
    """
    from scipy.linalg import matrix_balance

    A = np.asarray(A, float)
    _, (s, _perm) = matrix_balance(A, permute=False, separate=True)
    s = np.asarray(s, float)
    return A * s[None, :] / s[:, None], np.asarray(B, float) / s, np.asarray(C, float) * s


def _transposed(rs):
    from .system import RelaySystem

    At, Bt, Ct = balanced(np.asarray(rs.A).T, rs.C, rs.B)
    return RelaySystem(At, Bt, Ct, relay_height=rs.relay_height, hysteresis=rs.hysteresis,
                       name=rs.name)


def locus_precision(rs, omega):
    """Relative differences, per frequency ``omega``, of the exact locus of ``rs`` and of
    its transposed realisation (the same ``G``): a measure of the digits the locus has
    lost to the conditioning of the realisation.

    Parameters
    ----------
    rs : RelaySystem
        The loop.
    omega : float or array_like
        Frequencies [rad/s].

    Returns
    -------
    ndarray
        ``|F - F_t| / max(|F|, |F_t|)`` per frequency (0 where both vanish, ``inf``
        where one is not finite).
    """
    from .locus import exact_locus

    w = np.atleast_1d(np.asarray(omega, float))
    with np.errstate(all="ignore"):
        F, _ = exact_locus(rs, w)
        Fa, _ = exact_locus(_transposed(rs), w)
        scale = np.maximum(np.abs(F), np.abs(Fa))
        rel = np.where(scale > 0, np.abs(F - Fa) / np.where(scale > 0, scale, 1.0), 0.0)
    rel[~(np.isfinite(F) & np.isfinite(Fa))] = np.inf
    return rel


def check_precision(rs, crossings):
    """Raise ``ValueError`` (one line) if the exact locus of ``rs`` at any of the
    ``crossings`` has lost more than :data:`LOCUS_RTOL` relative precision
    (:func:`locus_precision`): the crossing may then be spurious.  Loops of fewer than
    :data:`CHECK_ORDER` states are not checked (their realisations agree to ~1e-13).

    Parameters
    ----------
    rs : RelaySystem
        The loop.
    crossings : sequence of LocusCrossing
        Its crossings (:class:`~castor_tsypkin.relay.crossings.LocusCrossing`).

    Raises
    ------
    ValueError
        If the loop is too ill-conditioned at a crossing (the worst one named, in Hz).
    """
    if rs.n_states < CHECK_ORDER or not crossings:
        return
    w = np.array([c.omega for c in crossings])
    rel = locus_precision(rs, w)
    bad = ~(rel <= LOCUS_RTOL)
    if np.any(bad):
        i = int(np.argmax(np.where(np.isfinite(rel), rel, np.finfo(float).max)))
        raise ValueError(
            f"the loop of order {rs.n_states} is too ill-conditioned for double precision: "
            f"at {int(bad.sum())} of its {len(crossings)} locus crossings two realisations "
            f"of the same G(p) differ by up to {rel[i]:.2g} (relative, at "
            f"{w[i] / (2 * np.pi):.4g} Hz; limit {LOCUS_RTOL:g}), so the crossings cannot "
            "be trusted; give the plant as a better-conditioned state-space model (for "
            "example a cascade of first- and second-order sections)")


def unresolved_from_hz(rs, band_hz, floor=1e-12, n=400):
    """The lowest frequency of ``band_hz`` where the exact locus of ``rs`` falls below
    ``floor`` times its largest magnitude in the band, else ``None``.

    The crossing search treats sign changes of ``Im F`` below ``1e-12`` of the locus'
    scale as rounding noise (:func:`~castor_tsypkin.relay.crossings.locus_crossings`), so
    crossings above that frequency are not resolved in double precision: a high-order
    lag, whose ``|G|`` spans tens of decades over the band, can have real ones there.

    Parameters
    ----------
    rs : RelaySystem
        The loop.
    band_hz : (float, float)
        ``(fmin, fmax)`` [Hz].
    floor : float, optional
        Relative magnitude below which the locus counts as unresolved.
    n : int, optional
        Number of frequencies of the (geometric) scan.

    Returns
    -------
    float or None
        The frequency [Hz], ``None`` if the locus stays above ``floor`` (or is nowhere
        finite).
    """
    from .locus import exact_locus

    lo, hi = band_hz
    w = 2 * np.pi * np.geomspace(lo, hi, n)
    with np.errstate(all="ignore"):
        F, _ = exact_locus(rs, w)
    mag = np.abs(F)
    ok = np.isfinite(mag)
    if not ok.any():
        return None
    small = ok & (mag < floor * float(np.max(mag[ok])))
    return float(w[np.argmax(small)] / (2 * np.pi)) if small.any() else None

