"""The castor model's numbers without sympy: the generated expressions of
:mod:`._numeric` (``model_values``) packed as
:meth:`~castor_tsypkin.castor.symbolic.CastorDerivation.numeric` returns them.

This part is written by hand; ``_numeric.py`` holds only what the derivation prints
(``tools/generate_numeric.py``).
"""
from __future__ import annotations

import math

from ._numeric import COEFFICIENT_NAMES, model_values

__all__ = ["numeric", "pack"]


def numeric(params) -> dict:
    """The model's numbers for ``params`` (see ``CastorDerivation.numeric``).

    Parameters
    ----------
    params : CastorParameters

    Returns
    -------
    dict
        As :func:`pack` returns it.
    """
    vals = model_values(params.I_s, params.I_wo, params.M_s, params.M_w, params.k,
                        math.radians(params.alpha_deg), params.s, params.v, params.mu,
                        params.R, params.g, params.h, params.t_prime)
    return pack([float(x) for x in vals], params)


def _trim(coeffs):
    """Coefficients without exactly-zero leading entries (at least one kept)."""
    i = 0
    while i < len(coeffs) - 1 and coeffs[i] == 0.0:
        i += 1
    return list(coeffs[i:])


def pack(vals, params) -> dict:
    """The dict of ``numeric`` from the 21 values of :func:`model_values`.

    G and GH share the monic denominator ``det(pI - A)``.  ``H = GH/G`` is GH's
    numerator over G's, made monic by G's leading non-zero coefficient (for
    ``t' + s = 0``, so ``c = 0``, G's numerator drops to degree 0).  ``"H"`` is
    ``None`` when G's numerator is identically zero (then ``GH/G`` is undefined).

    Parameters
    ----------
    vals : sequence of float
        The 21 values of :func:`~castor_tsypkin.castor._numeric.model_values`.
    params : CastorParameters
        The parameters they were computed for (for ``t_prime_m``).

    Returns
    -------
    dict
        ``t_prime_m`` [m], ``qTu`` [1/s], ``coefficients`` (``{name: value}``), and
        ``G``, ``GH`` and ``H``, each ``{"num": [...], "den": [...]}`` highest power first
        (``H`` may be ``None``, see above).
    """
    coeff = dict(zip(COEFFICIENT_NAMES, vals[:8]))
    qtu = vals[8]
    g_num, gh_num, den = vals[9:12], vals[12:16], vals[16:21]
    lead = den[0]
    den = [x / lead for x in den]
    out = {
        "t_prime_m": float(params.t_prime),
        "qTu": qtu,
        "coefficients": coeff,
        "G": {"num": [x / lead for x in g_num], "den": list(den)},
        "GH": {"num": [x / lead for x in gh_num], "den": list(den)},
    }
    h_den = _trim(g_num)
    if h_den[0] == 0.0:
        out["H"] = None
    else:
        out["H"] = {"num": [x / h_den[0] for x in gh_num], "den": [x / h_den[0] for x in h_den]}
    return out
