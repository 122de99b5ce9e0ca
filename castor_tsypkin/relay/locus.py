r"""The Tsypkin locus of a relay loop, truncated (eq. 44) and exact (N -> infinity).

For the loop ``y = G(p) w``, ``w = -d relay(y)`` the Tsypkin locus is (eq. 44)

.. math::

    F(\omega) = \sum_{k\,\mathrm{odd}} \mathrm{Re}\,G(ik\omega)
              + i \sum_{k\,\mathrm{odd}} \tfrac{1}{k}\,\mathrm{Im}\,G(ik\omega).

A symmetric oscillation with one switch per half period and relay output
``r = +1`` on ``(0, T/2)`` has, from (42), ``y(0) = -(4d/pi) Im F`` and
``(y'(0-) + y'(0+))/2 = -(4 d omega/pi) Re F``.  The relay switches up at ``t = 0``
when ``y`` rises through ``+eps``, so the conditions (45) become

* ``Im F(omega0) = -pi eps / (4 d)``  (``= 0`` without hysteresis), and
* ``y'(0-) > 0``, i.e. ``Re F(omega0) < lambda(omega0)``, with
  ``lambda = (pi / (4 omega0)) lim_{p->inf} p G(p) = pi C B / (4 omega0)``.

The second line is eq. (46) with the limit taken where it belongs: ``y'`` jumps by
``-2 d C B`` at the switch and the Fourier sum gives the mean of both sides, so the
one-sided slope before the switch is the mean plus ``d C B``.  (The scan prints
``p -> 0`` and ``= 0``; for a relative-degree-one plant such as the castor, ``C B =
q^T u > 0``, and integrators contribute nothing to the jump.)  Points on the negative
real axis always satisfy it; :attr:`LocusCrossing.on_negative_real_axis` says which
crossings lie there.  Stability (47): ``d Im F / d omega > 0`` at the crossing.

The *exact* locus sums all odd harmonics in closed form.  With ``h = pi/omega`` the
symmetric periodic solution starts from ``x0 = d (I + e^{Ah})^{-1} Gamma(h) B`` with
``Gamma(h) = int_0^h e^{As} ds``, and

.. math::

    F_\infty(\omega) = -\frac{\pi}{4}\left[\frac{C A M B}{\omega} + i\, C M B\right],
    \qquad M = (I + e^{Ah})^{-1}\Gamma(h) = f(A),\quad f(\lambda)=\frac{\tanh(\lambda h/2)}{\lambda}.

For a diagonalisable ``A`` with residues ``r_j`` this is the partial-fraction (tanh)
formula ``F = -(pi/4) sum_j r_j [tanh(z_j)/omega + i (h/2) tanh(z_j)/z_j]``,
``z_j = lambda_j h / 2``; for defective or ill-conditioned ``A`` (paper case 1 has a
Jordan block at 0) the matrix form is evaluated with batched matrix exponentials of
the augmented matrix ``[[A, B], [0, 0]] h``.  Both hold for integrators, unstable and
non-minimal plants.  The locus is infinite where an odd harmonic ``k omega`` hits an
undamped pole ``i omega_n``; those frequencies are reported in ``singular`` and carry
``inf`` values, never a finite garbage number.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import scipy.linalg as sla

from .._protocol import html_table, json_ready
from ._numba import modal as _modal
from .kinds import analysis_for
from .linear import tanhc as _tanhc
from .system import RelaySystem, as_relay_system

__all__ = [
    "tsypkin_locus", "LocusResponse", "exact_locus", "truncated_locus", "parse_harmonics",
    "locus_poles", "switching_bound", "exact_evaluator", "symmetric_locus_values",
    "symmetric_bound", "crossing_level", "check_omega", "modal_data", "singular_mask",
    "truncated_sums", "undamped_frequencies",
]

#: a pole counts as undamped (a true locus singularity) if |Re lambda| <= this * |lambda|
UNDAMPED_RTOL = 1e-9
#: a frequency is at a locus pole if |Im lambda / omega - k| <= this * k for an odd k
POLE_RTOL = 1e-10
#: eigenvector-matrix condition number above which the modal (tanh) formula is not trusted
MODAL_COND_MAX = 1e7
#: how many (omega, k) points one python-control call evaluates at most
_CHUNK = 2_000_000


#: largest number of odd harmonics accepted (the sums are vectorised over k; beyond this
#: the exact locus is the right tool and memory would run out)
MAX_HARMONICS = 1_000_000


def parse_harmonics(harmonics):
    """Validate ``harmonics``: ``"exact"`` or a positive integer ``N <= 10**6``.

    Parameters
    ----------
    harmonics : str, int or float
        ``"exact"`` (also ``"inf"``, ``"infinity"``, any case), or a whole number, as a
        number or a string.

    Returns
    -------
    "exact" or int

    Raises
    ------
    ValueError
        For anything else (naming the value), or ``N`` above :data:`MAX_HARMONICS`.

    Examples
    --------
    >>> parse_harmonics("Exact"), parse_harmonics("7"), parse_harmonics(3.0)
    ('exact', 7, 3)
    >>> parse_harmonics(0)
    Traceback (most recent call last):
    ...
    ValueError: harmonics must be a positive integer or 'exact', got 0
    """
    def bad():
        return ValueError(f"harmonics must be a positive integer or 'exact', got {harmonics!r}")

    if isinstance(harmonics, str):
        text = harmonics.strip().lower()
        if text in ("exact", "inf", "infinity"):
            return "exact"
        try:
            value = float(text)
        except ValueError:
            raise bad() from None
    elif isinstance(harmonics, bool) or harmonics is None:
        raise bad()
    else:
        try:
            value = float(harmonics)
        except (TypeError, ValueError):
            raise bad() from None
    if not np.isfinite(value) or value != int(value) or value <= 0:
        raise bad()
    if value > MAX_HARMONICS:
        raise ValueError(f"harmonics must be at most {MAX_HARMONICS} (use 'exact' for the "
                         f"N -> infinity locus), got {harmonics!r}")
    return int(value)


def check_omega(omega):
    """``omega`` as a 1-D float array, or ``ValueError`` naming it: non-numeric,
    complex (not silently cast to its real part), non-finite or <= 0.

    Parameters
    ----------
    omega : array_like
        Frequencies [rad/s].

    Returns
    -------
    ndarray
        1-D float array.

    Raises
    ------
    ValueError
        Naming ``omega``, the bad value and the unit.
    """
    try:
        raw = np.asarray(omega)
    except (TypeError, ValueError):
        raise ValueError(f"omega must be numeric [rad/s], got {omega!r}") from None
    if raw.dtype.kind == "c" or (raw.dtype.kind == "O" and any(
            isinstance(v, complex) or np.iscomplexobj(v) for v in raw.ravel().tolist())):
        raise ValueError(f"omega must be real [rad/s], got the complex value {omega!r}")
    try:
        w = np.asarray(omega, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"omega must be numeric [rad/s], got {omega!r}") from None
    w = np.atleast_1d(w)
    if w.ndim != 1:
        raise ValueError(f"omega must be a 1-D array [rad/s], got shape {w.shape}")
    bad = ~np.isfinite(w) | (w <= 0)
    if np.any(bad):
        raise ValueError(f"omega must be finite and > 0 [rad/s], got {w[bad][0]!r}")
    return w


_check_omega = check_omega


def _singular_mask(rs, omega, kmax=None):
    return singular_mask(rs, omega, kmax)


def _truncated_sums(rs, w, N, delay=0.0):
    return truncated_sums(rs, w, N, delay)


# --------------------------------------------------------------------------- poles
def undamped_frequencies(rs: RelaySystem) -> np.ndarray:
    """``omega_n > 0`` [rad/s] of the undamped poles of ``G`` (the locus poles' roots).

    Parameters
    ----------
    rs : RelaySystem

    Returns
    -------
    ndarray
        Read-only, ascending.
    """
    return _undamped_cached(rs)


def _undamped_frequencies(rs: RelaySystem) -> np.ndarray:
    """``omega_n > 0`` of the (numerically) undamped poles of ``G`` itself.

    Undamped eigenvalues of ``A`` that are uncontrollable or unobservable (a pole
    cancelled by a zero in a non-minimal realisation) are not poles of ``G`` and do not
    make the locus infinite; they are dropped by the PBH rank test.
    """
    return _undamped_cached(rs)


@lru_cache(maxsize=256)
def _undamped_cached(rs: RelaySystem) -> np.ndarray:
    md = _modal_for(rs)
    if md.ok:
        # diagonalisable A: a mode is a pole of G exactly when its residue
        # r_k = (C v_k)(w_k B) is non-zero, which is the PBH test mode by mode (the modes
        # with a negligible residue were dropped by _Modal)
        lam = md.lam
        mag = np.maximum(np.abs(lam), 1e-300)
        und = (np.abs(lam.real) <= UNDAMPED_RTOL * mag) & (lam.imag > 0)
        out = np.unique(lam.imag[und]).astype(float)
        out.setflags(write=False)
        return out
    lam = rs.eigenvalues
    mag = np.maximum(np.abs(lam), 1e-300)
    und = (np.abs(lam.real) <= UNDAMPED_RTOL * mag) & (lam.imag > 0)
    n = rs.n_states
    scale = max(np.linalg.norm(rs.A, 2), 1e-300)
    keep = []
    for z in np.unique(lam.imag[und]):
        M = rs.A - 1j * z * np.eye(n)
        ctrb = np.linalg.svd(np.column_stack([M, rs.B * scale / max(np.linalg.norm(rs.B), 1e-300)]),
                             compute_uv=False)[-1]
        obsv = np.linalg.svd(np.vstack([M, rs.C * scale / max(np.linalg.norm(rs.C), 1e-300)]),
                             compute_uv=False)[-1]
        if min(ctrb, obsv) > 1e-9 * scale:
            keep.append(z)
    out = np.array(keep, float)
    out.setflags(write=False)
    return out


def locus_poles(sys, band, harmonics="exact"):
    """Frequencies in ``band = (lo, hi)`` where the locus is infinite.

    They are ``omega_n / k`` for every undamped pole ``i omega_n`` of ``G`` and odd
    ``k`` (``k <= 2N - 1`` for a locus truncated at ``N`` harmonics).

    Parameters
    ----------
    sys : RelaySystem or python-control LTI
        The loop, or its plant.
    band : (float, float)
        ``(lo, hi)`` [rad/s].
    harmonics : int or "exact", optional
        Odd harmonics of the locus, or ``"exact"``.

    Returns
    -------
    ndarray
        The frequencies [rad/s], sorted and unique (empty if none).

    Examples
    --------
    >>> from castor_tsypkin.relay.system import tf_relay_system
    >>> locus_poles(tf_relay_system([1], [1, 0, 9]), (0.5, 4.0))   # 3/k, k = 1, 3, 5
    array([0.6, 1. , 3. ])
    """
    rs = as_relay_system(sys)
    harmonics = parse_harmonics(harmonics)
    lo, hi = band
    out = []
    for wn in _undamped_frequencies(rs):
        kmax = wn / lo
        if harmonics != "exact":
            kmax = min(kmax, 2 * harmonics - 1)
        kmin = max(1.0, wn / hi)
        k0 = int(np.ceil(kmin))
        if k0 % 2 == 0:
            k0 += 1
        if k0 > kmax:
            continue
        ks = np.arange(k0, int(np.floor(kmax)) + 1, 2)
        out.append(wn / ks)
    if not out:
        return np.empty(0)
    return np.unique(np.concatenate(out))


def singular_mask(rs: RelaySystem, omega, kmax=None):
    """True where some odd ``k omega`` (``k <= kmax``) equals an undamped pole.

    Parameters
    ----------
    rs : RelaySystem
    omega : ndarray
        Checked frequencies [rad/s].
    kmax : int, optional
        Largest odd harmonic (a truncated locus); default all.

    Returns
    -------
    ndarray of bool
    """
    mask = np.zeros(omega.shape, bool)
    for wn in _undamped_frequencies(rs):
        ratio = wn / omega
        k = 2.0 * np.floor(ratio / 2.0) + 1.0  # nearest odd integer below/at ...
        k = np.where(np.abs(ratio - k) <= np.abs(ratio - (k + 2.0)), k, k + 2.0)
        near = np.abs(ratio - k) <= POLE_RTOL * k
        if kmax is not None:
            near &= k <= kmax
        mask |= near
    return mask


def switching_bound(sys, omega):
    """``lambda(omega) = pi C B / (4 omega)`` of the corrected eq. (46).

    A crossing is a candidate limit cycle only if ``Re F < lambda``: then ``y`` really
    rises through the threshold just before the switch.

    Parameters
    ----------
    sys : RelaySystem or python-control LTI
        The loop, or its plant.
    omega : float or array_like
        Frequencies [rad/s], > 0.

    Returns
    -------
    float or ndarray
        ``lambda`` at ``omega`` (a float for a scalar ``omega``).
    """
    rs = as_relay_system(sys)
    w = _check_omega(omega)
    out = analysis_for(rs).bound(rs, w)
    return out if np.ndim(omega) else out[0]


def symmetric_bound(rs: RelaySystem, omega):
    """:func:`switching_bound` of a delay-free loop: ``pi C B / (4 omega)``.

    Parameters
    ----------
    rs : RelaySystem
    omega : ndarray
        Checked frequencies [rad/s].

    Returns
    -------
    ndarray
    """
    return np.pi * rs.CB / (4.0 * np.asarray(omega, float))


# --------------------------------------------------------------------------- exact
#: largest number of frequencies for which _Modal.sums uses the compiled loop
_COMPILED_SUMS_MAX = 400


class _Modal:
    """Residues and eigenvalues for the tanh formula (cached per system).

    ``G(p) = sum_k r_k / (p - lambda_k)`` for a diagonalisable ``A``.  Real modes and
    one member of each complex-conjugate pair are kept apart (the partner's term is the
    conjugate), so the sums below need real ``tanh`` for real modes and half the
    complex ones.

    Attributes
    ----------
    ok : bool
        ``A`` is diagonalisable with eigenvector condition number below
        ``MODAL_COND_MAX``.
    lam, r : ndarray of complex
        Every kept eigenvalue and its residue (uncontrollable or unobservable modes
        dropped).
    lam_real, r_real : ndarray of float
        The real modes.
    lam_pair, r_pair : ndarray of complex
        The modes with ``Im lambda > 0``; each stands for itself and its conjugate.
    """

    def __init__(self, rs: RelaySystem):
        lam, V, cond = rs.eigendecomposition
        self.ok = bool(np.isfinite(cond) and cond < MODAL_COND_MAX)
        if self.ok:
            left = np.linalg.solve(V, rs.B.astype(complex))
            r = (rs.C @ V) * left
            # drop modes that are uncontrollable or unobservable (non-minimal realisations):
            scale = max(np.abs(r).max(), 1e-300)
            keep = np.abs(r) > 1e-13 * scale
            self.lam = lam[keep]
            self.r = r[keep]
            # LAPACK returns real eigenvalues with an exactly zero imaginary part and
            # complex ones in exactly conjugate pairs
            real = self.lam.imag == 0
            self.lam_real = self.lam.real[real]
            self.r_real = self.r.real[real]
            self.lam_pair = self.lam[self.lam.imag > 0]
            self.r_pair = self.r[self.lam.imag > 0]
            # a complex mode without its partner (not from a real A) is summed alone
            lone = ~real & (self.lam.imag < 0)
            n_pos = int(np.count_nonzero(self.lam.imag > 0))
            self.paired = n_pos == int(np.count_nonzero(lone))
            # the same terms as flat arrays with weights, for the compiled sums
            if self.paired:
                self.k_lam = np.concatenate([self.lam_real, self.lam_pair]).astype(complex)
                self.k_r = np.concatenate([self.r_real, self.r_pair]).astype(complex)
                self.k_w = np.concatenate([np.ones(self.lam_real.size),
                                           np.full(self.lam_pair.size, 2.0)])
            else:
                self.k_lam = self.lam.astype(complex)
                self.k_r = self.r.astype(complex)
                self.k_w = np.ones(self.lam.size)

    def sums(self, omega, derivative=False):
        """``(Re F, Im F[, d Im F / d omega])`` of the exact locus at ``omega`` (rad/s).

        ``F = -(pi/4) [ (1/omega) sum_k r_k tanh(z_k) + j (h/2) sum_k r_k tanhc(z_k) ]``
        with ``z_k = lambda_k h/2``, ``h = pi/omega`` and ``tanhc(z) = tanh(z)/z``;
        ``d Im F/d omega = (pi^2/(8 omega^2)) sum_k r_k sech^2(z_k)`` because
        ``(h/2) tanhc(z_k) = tanh(z_k)/lambda_k``.  All sums are real.
        """
        w = np.asarray(omega, float)
        # compiled below ~400 frequencies (a crossing-search grid: 5.5 against 25 us at
        # 10 points), numpy's vectorised complex tanh above (0.53 against 1.0 ms at 1e4)
        if w.size <= _COMPILED_SUMS_MAX:
            wf = np.ascontiguousarray(w.reshape(-1))
            re, im, d = _modal.locus_sums(wf, self.k_lam, self.k_r, self.k_w,
                                                  bool(derivative))
            re, im, d = re.reshape(w.shape), im.reshape(w.shape), d.reshape(w.shape)
            return (re, im, d) if derivative else (re, im)
        return self._sums_numpy(w, derivative)

    def _sums_numpy(self, w, derivative):
        """:meth:`sums` by numpy's vectorised complex tanh (any grid size)."""
        half_h = np.pi / (2.0 * w)
        with np.errstate(all="ignore"):
            if self.paired:
                parts = ((self.lam_real, self.r_real, 1.0), (self.lam_pair, self.r_pair, 2.0))
            else:
                parts = ((self.lam, self.r, 1.0),)
            s_t = np.zeros(w.shape)
            s_tc = np.zeros(w.shape)
            s_d = np.zeros(w.shape) if derivative else None
            for lam, r, weight in parts:
                if lam.size == 0:
                    continue
                z = np.multiply.outer(half_h, lam)
                t = np.tanh(z)
                tc = _tanhc(z) if np.any(np.abs(z) < 1e-4) else t / z
                s_t += weight * (t @ r).real
                s_tc += weight * (tc @ r).real
                if derivative:
                    s_d += weight * ((1.0 - t * t) @ r).real
        re = -(np.pi / 4.0) * s_t / w
        im = -(np.pi / 4.0) * half_h * s_tc
        if derivative:
            return re, im, (np.pi ** 2 / (8.0 * w * w)) * s_d
        return re, im


@lru_cache(maxsize=256)
def modal_data(rs: RelaySystem) -> _Modal:
    """The modal data of ``rs`` (cached per system): eigenvalues ``lam`` and residues
    ``r`` of ``G(p) = sum_k r_k / (p - lam_k)`` with the uncontrollable and unobservable
    modes dropped; ``ok`` is false for a defective or ill-conditioned ``A`` (eigenvector
    condition number above :data:`MODAL_COND_MAX`), where the modal sums are not used.

    Parameters
    ----------
    rs : RelaySystem

    Returns
    -------
    object
        With ``ok``, ``lam``, ``r``, ``k_lam``, ``k_r``, ``k_w`` (the flat weighted
        terms: one member of each conjugate pair with weight 2) and ``sums(omega)``.
    """
    return _Modal(rs)


_modal_for = modal_data


def _exact_modal(md: _Modal, omega):
    re, im = md.sums(omega)
    return re + 1j * im


def _exact_expm(rs: RelaySystem, omega):
    n = rs.n_states
    h = np.pi / omega
    M = np.zeros((omega.size, n + 1, n + 1))
    M[:, :n, :n] = rs.A
    M[:, :n, n] = rs.B
    M *= h[:, None, None]
    E = sla.expm(M)
    lhs = np.eye(n)[None] + E[:, :n, :n]
    with np.errstate(all="ignore"):
        x0 = np.linalg.solve(lhs, E[:, :n, n][..., None])[..., 0]
    re = (x0 @ rs.CA) / omega
    im = x0 @ rs.C
    return -(np.pi / 4.0) * (re + 1j * im)


def exact_evaluator(rs: RelaySystem):
    """A fast ``omega -> F`` callable for hot loops (no validation, no singular mask).

    The caller guarantees finite ``omega > 0`` away from the locus poles; the crossing
    search does, because it never samples a pole.  The callable holds no state
    besides the cached modal data of ``rs``.

    Parameters
    ----------
    rs : RelaySystem
        The delay-free loop.

    Returns
    -------
    callable
        ``F(omega)``: an ndarray of complex, one value per frequency [rad/s] (modal
        closed form where the modal data are usable, else matrix exponentials).
    """
    md = _modal_for(rs)
    if md.ok:
        lam, r = md.lam, md.r
        small = np.abs(lam) == 0

        def one(w):
            half_h = np.pi / (2.0 * w)
            z = lam * half_h
            t = np.tanh(z)
            with np.errstate(all="ignore"):
                tc = t / z
            if small.any() or np.any(np.abs(z) < 1e-4):
                tc = np.where(np.abs(z) < 1e-4, 1.0 - z * z / 3.0 + 2.0 * z ** 4 / 15.0, tc)
            return -(np.pi / 4.0) * complex((t @ r).real / w, half_h * (tc @ r).real)

        def fast(w):
            w = np.asarray(w, float)
            if w.size == 1:
                return np.array([one(float(w.reshape(-1)[0]))])
            return _exact_modal(md, w)

        return fast
    return lambda w: _exact_expm(rs, np.atleast_1d(np.asarray(w, float)))


def exact_locus(sys, omega):
    """Exact (N -> infinity) Tsypkin locus values.

    Parameters
    ----------
    sys : RelaySystem, CastorParameters or python-control LTI
    omega : array_like
        Frequencies in rad/s (> 0), any order.

    Returns
    -------
    F : ndarray of complex
        Locus values; ``inf + inf j`` at the singular frequencies.
    singular : ndarray of bool
        True where an odd harmonic hits an undamped pole.
    """
    rs = as_relay_system(sys)
    return analysis_for(rs).locus(rs, _check_omega(omega), "exact")


def symmetric_locus_values(rs: RelaySystem, w, harmonics):
    """``(F, singular)`` of the delay-free loop at the checked frequencies ``w``
    [rad/s]: the exact locus for ``harmonics == "exact"``, else the sums over ``N`` odd
    harmonics (what :func:`exact_locus` and :func:`truncated_locus` return).

    Parameters
    ----------
    rs : RelaySystem
    w : ndarray
        Checked frequencies [rad/s] (:func:`check_omega`).
    harmonics : "exact" or int
        Parsed (:func:`parse_harmonics`).

    Returns
    -------
    F : ndarray of complex
    singular : ndarray of bool
    """
    if harmonics != "exact":
        return _truncated_sums(rs, w, harmonics)
    singular = _singular_mask(rs, w)
    F = np.full(w.shape, complex(np.inf, np.inf))
    good = ~singular
    if np.any(good):
        md = _modal_for(rs)
        F[good] = _exact_modal(md, w[good]) if md.ok else _exact_expm(rs, w[good])
    bad = good & ~np.isfinite(F)
    if np.any(bad):  # overflow very close to a pole: report as singular, not as garbage
        singular = singular | bad
        F[bad] = complex(np.inf, np.inf)
    return F, singular


# ----------------------------------------------------------------------- truncated
def truncated_locus(sys, omega, harmonics):
    """Tsypkin locus (44) summed over the first ``N`` odd harmonics ``k = 1, 3, ..., 2N-1``.

    ``G(i k omega)`` is evaluated with python-control (``sys(1j * w)``, which keeps the
    order of ``omega``), vectorised over ``omega`` and ``k``.

    Parameters
    ----------
    sys : RelaySystem or python-control LTI
        The loop, or its plant.
    omega : array_like
        Frequencies [rad/s], > 0.
    harmonics : int
        ``N`` (:func:`parse_harmonics`).

    Returns
    -------
    F : ndarray of complex
    singular : ndarray of bool
        Where a harmonic meets a pole of ``G``.

    Raises
    ------
    ValueError
        For a bad ``omega`` or ``harmonics``.
    """
    rs = as_relay_system(sys)
    N = parse_harmonics(harmonics)
    return analysis_for(rs).locus(rs, _check_omega(omega), N)


def truncated_sums(rs: RelaySystem, w, N, delay=0.0):
    """``(F, singular)``: the sums of :func:`truncated_locus` over ``k = 1, 3, ..., 2N-1``
    at the checked frequencies ``w`` [rad/s], each term times ``e^{-ik w delay}`` for a
    dead time ``delay > 0`` [s] (the delayed locus; no factor at ``delay = 0``).

    Parameters
    ----------
    rs : RelaySystem
    w : ndarray
        Checked frequencies [rad/s].
    N : int
        Odd harmonics summed.
    delay : float, default 0
        Dead time [s].

    Returns
    -------
    F : ndarray of complex
    singular : ndarray of bool
    """
    k = np.arange(1, 2 * N, 2, dtype=float)
    tf = rs.tf
    singular = _singular_mask(rs, w, kmax=2 * N - 1)
    F = np.full(w.shape, complex(np.inf, np.inf))
    idx = np.flatnonzero(~singular)
    rows = max(1, _CHUNK // k.size)
    for start in range(0, idx.size, rows):
        sel = idx[start:start + rows]
        kw = np.multiply.outer(w[sel], k)
        with np.errstate(all="ignore"):
            G = np.asarray(tf(1j * kw.ravel(), warn_infinite=False),
                           dtype=complex).reshape(kw.shape)
            if delay > 0:
                G = G * np.exp(-1j * kw * delay)
            F[sel] = G.real.sum(axis=1) + 1j * (G.imag / k).sum(axis=1)
    bad = ~singular & ~np.isfinite(F)
    if np.any(bad):
        singular = singular | bad
        F[bad] = complex(np.inf, np.inf)
    return F, singular


# ------------------------------------------------------------------------ response
@dataclass(frozen=True, eq=False)
class LocusResponse:
    """Tsypkin locus evaluated on a frequency grid.

    Attributes
    ----------
    omega : ndarray
        Frequencies in rad/s, in the order given.
    F : ndarray of complex
        Locus values ``F(omega)``; ``inf + inf j`` where :attr:`singular`.
    singular : ndarray of bool
        True where an odd harmonic sits on an undamped pole (the locus is infinite).
    harmonics : "exact" or int
        ``"exact"`` for the N -> infinity locus, else the number of odd harmonics.
    system : RelaySystem
        The relay loop.
    level : float
        Height of the line the crossings lie on: ``-pi eps / (4 d)`` (0 without hysteresis).
    """

    omega: np.ndarray
    F: np.ndarray
    singular: np.ndarray
    harmonics: object
    system: RelaySystem
    level: float

    @property
    def frequency_hz(self) -> np.ndarray:
        """Frequencies in Hz."""
        return self.omega / (2 * np.pi)

    @property
    def bound(self) -> np.ndarray:
        """``lambda(omega)`` of (46): crossings need ``Re F < lambda``."""
        return switching_bound(self.system, self.omega)

    def plot(self, ax=None, **kwargs):
        """Plot the locus; see :func:`castor_tsypkin.plotting.locus_plot.locus_plot`.

        Returns
        -------
        PlotResult
        """
        from ..plotting.locus_plot import locus_plot

        return locus_plot(self, ax=ax, **kwargs)

    def to_dict(self) -> dict:
        """JSON-ready samples: ``omega_rad_s``, ``frequency_hz``, ``re_F``, ``im_F``.

        ``re_F``/``im_F`` are ``None`` exactly where ``singular`` is true (an odd
        harmonic on an undamped pole: the locus is infinite there).
        """
        return json_ready({
            "system": self.system.name, "harmonics": self.harmonics, "level": self.level,
            "omega_rad_s": self.omega, "frequency_hz": self.frequency_hz,
            "re_F": self.F.real, "im_F": self.F.imag, "singular": self.singular})

    def _repr_html_(self):
        f = self.frequency_hz
        fin = np.isfinite(self.F)
        h = "exact (N -> inf)" if self.harmonics == "exact" else f"N = {self.harmonics}"
        rows = [("system", self.system.name or "relay loop"), ("locus", h),
                ("frequencies", int(self.omega.size)),
                ("band [Hz]", [float(f.min()), float(f.max())] if f.size else None),
                ("singular samples", int((~fin).sum())), ("crossing level Im F", self.level)]
        if fin.any():
            rows += [("min Re F", float(self.F.real[fin].min())),
                     ("max Re F", float(self.F.real[fin].max()))]
        return html_table("LocusResponse", rows)

    def __str__(self):
        h = "exact (N -> inf)" if self.harmonics == "exact" else f"N = {self.harmonics} odd harmonics"
        fin = np.isfinite(self.F)
        return (f"Tsypkin locus of {self.system.name or 'relay loop'}: {h}, "
                f"{self.omega.size} frequencies {self.frequency_hz.min():.4g}-"
                f"{self.frequency_hz.max():.4g} Hz, {int((~fin).sum())} singular")


def tsypkin_locus(sys, omega, harmonics="exact", relay_height=None, hysteresis=None):
    """Evaluate the Tsypkin locus of a relay loop.

    Parameters
    ----------
    sys : RelaySystem, CastorParameters, or strictly proper SISO python-control LTI
        Linear part ``G`` (for the castor ``G H = q^T (pI - A)^{-1} u``).
    omega : array_like
        Frequencies in rad/s.
    harmonics : "exact" or int, default "exact"
        Number ``N`` of odd harmonics, or ``"exact"`` for the closed-form limit.
    relay_height, hysteresis : float, optional
        Override the system's relay height ``d`` and hysteresis ``eps``; they only set
        :attr:`LocusResponse.level`.

    Returns
    -------
    LocusResponse
    """
    rs = as_relay_system(sys, relay_height, hysteresis)
    N = parse_harmonics(harmonics)
    w = _check_omega(omega)
    F, sing = analysis_for(rs).locus(rs, w, N)
    return LocusResponse(w, F, sing, N, rs, crossing_level(rs))


def crossing_level(rs: RelaySystem) -> float:
    """``-pi eps / (4 d)``: the height of the line (45) the symmetric two-position cycles
    cross (``d`` the half swing of the relay).

    Parameters
    ----------
    rs : RelaySystem

    Returns
    -------
    float
    """
    return -np.pi * rs.hysteresis / (4.0 * rs.relay_height)
