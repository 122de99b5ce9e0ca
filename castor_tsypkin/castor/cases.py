"""The paper's cases as data: Fig. 7 (parameters), the initial conditions of section 6
and the published Fig. 10 values.

Fig. 7 has no trail column; every case uses the default ``r_w + r_t = 0.3 m`` so that
``t' = (r_w + r_t) sin(alpha) - s`` (eq. 6) gives 0.07678 m for cases 1-13 and 16-21,
0.15 m for case 14 and about 0.2036 m for case 15 (see the theory page of the docs).  ``t'`` is derived,
not typed in.
"""
from __future__ import annotations

from types import MappingProxyType

import numpy as np

from .parameters import CastorParameters

__all__ = ["FIG7_ROWS", "REPEATS", "PAPER_CASES", "FIG10", "paper_case", "initial_condition",
           "case_numbers"]

#: Fig. 7, rows 1-21 as printed: I_s [kg m^2], I_wo [kg m^2], M_s [kg], M_w [kg],
#: k [N/m], alpha [deg], s [m], v [m/s], mu [-], R [N], g [m/s^2], h [m]
FIG7_ROWS = MappingProxyType({
    1: (0.125, 0.540, 10, 10, 1e5, 0, -0.07678, 20, 1, 1250, 9.8, 0),
    2: (0.125, 0.540, 10, 10, 1e5, 10, -0.02468, 20, 1, 1250, 9.8, 0),
    3: (0.125, 0.540, 10, 10, 1e5, 14.83, 0, 20, 1, 1250, 9.8, 0),
    4: (0.125, 0.540, 10, 10, 1e5, 20, 0.02583, 20, 1, 1250, 9.8, 0),
    5: (0.125, 0.540, 10, 10, 1e5, 25, 0.05000, 20, 1, 1250, 9.8, 0),
    6: (0.125, 0.540, 10, 10, 1e5, 25, 0.05000, 20, 1, 1250, 9.8, 0.05000),
    7: (0.125, 0.540, 10, 10, 1e5, 25, 0.05000, 20, 1, 1250, 0, 0),
    8: (0.125, 0.540, 10, 10, 1e5, 25, 0.05000, 20, 0.5, 1250, 9.8, 0),
    9: (0.125, 0.540, 10, 10, 1e5, 25, 0.05000, 20, 1, 2500, 9.8, 0),
    10: (0.125, 0.540, 10, 10, 1e5, 25, 0.05000, 20, 1, 625, 9.8, 0),
    11: (0.125, 0.540, 10, 10, 1e5, 25, 0.05000, 10, 1, 1250, 9.8, 0),
    12: (0.125, 0.540, 10, 10, 1e5, 25, 0.05000, 30, 1, 1250, 9.8, 0),
    13: (0.125, 0.540, 10, 10, 1e5, 25, 0.05000, 40, 1, 1250, 9.8, 0),
    14: (0.125, 0.540, 10, 10, 1e5, 0, -0.15000, 20, 1, 1250, 9.8, 0),
    15: (0.125, 0.540, 10, 10, 1e5, 25, -0.07678, 20, 1, 1250, 9.8, 0),
    16: (0.125, 0.540, 10, 10, 1e4, 0, -0.07678, 20, 1, 1250, 9.8, 0),
    17: (0.125, 0.540, 10, 10, 1e6, 0, -0.07678, 20, 1, 1250, 9.8, 0),
    18: (0.125, 0.540, 10, 10, 1e4, 25, 0.05000, 20, 1, 1250, 9.8, 0),
    19: (0.125, 0.540, 10, 10, 1e6, 25, 0.05000, 20, 1, 1250, 9.8, 0),
    20: (0.125, 1.080, 10, 20, 1e5, 25, 0.05000, 20, 1, 1250, 9.8, 0),
    21: (0.250, 0.540, 20, 10, 1e5, 25, 0.05000, 20, 1, 1250, 9.8, 0),
})

#: cases 22-25 repeat the velocity scan 11, 5, 12, 13 from an infinitesimal start
REPEATS = MappingProxyType({22: 11, 23: 5, 24: 12, 25: 13})

_FIELDS = ("I_s", "I_wo", "M_s", "M_w", "k", "alpha_deg", "s", "v", "mu", "R", "g", "h")
_LARGE_IC = (0.2, 0.0, 0.01, 0.0)     # cases 1-21: theta [rad], theta' [rad/s], delta [m], delta' [m/s]
_SMALL_IC = (1e-5, 0.0, 1e-5, 0.0)    # cases 22-25


def case_numbers() -> tuple:
    """All case numbers, 1-25.

    Returns
    -------
    tuple of int
    """
    return tuple(range(1, 26))


def _check_case(n) -> int:
    if isinstance(n, bool):
        raise ValueError(f"no paper case {n!r}; cases are 1–25")
    try:
        k = int(n)
    except (TypeError, ValueError):
        raise ValueError(f"no paper case {n!r}; cases are 1–25") from None
    if k != n or not 1 <= k <= 25:
        raise ValueError(f"no paper case {n}; cases are 1–25")
    return k


def _build(n):
    row = FIG7_ROWS[REPEATS.get(n, n)]
    return CastorParameters(**dict(zip(_FIELDS, (float(x) for x in row))), name=f"case {n}")


#: case number -> :class:`CastorParameters` (name ``"case n"``), read-only mapping
PAPER_CASES = MappingProxyType({n: _build(n) for n in case_numbers()})


def paper_case(n) -> CastorParameters:
    """Parameters of paper case ``n`` (Fig. 7; 22-25 repeat 11, 5, 12 and 13).

    Raises
    ------
    ValueError
        ``"no paper case 26; cases are 1–25"`` for an unknown number.

    Parameters
    ----------
    n : int
        Case number, 1-25.

    Returns
    -------
    CastorParameters
        The parameters in SI units (rake angle in degrees), named ``"case n"``.

    Examples
    --------
    >>> p = paper_case(5)
    >>> p.alpha_deg, p.v, round(p.t_prime, 5)
    (25.0, 20.0, 0.07679)
    """
    return PAPER_CASES[_check_case(n)]


def initial_condition(n) -> np.ndarray:
    """Initial state ``(theta [rad], theta' [rad/s], delta [m], delta' [m/s])`` of case ``n``.

    ``(0.2, 0, 0.01, 0)`` for cases 1-21 and ``(1e-5, 0, 1e-5, 0)`` for 22-25 (section 6).
    A fresh array is returned.

    Parameters
    ----------
    n : int
        Case number, 1-25.

    Returns
    -------
    ndarray, shape (4,)

    Examples
    --------
    >>> initial_condition(5).tolist(), initial_condition(23).tolist()
    ([0.2, 0.0, 0.01, 0.0], [1e-05, 0.0, 1e-05, 0.0])
    """
    k = _check_case(n)
    return np.array(_SMALL_IC if k in REPEATS else _LARGE_IC, dtype=float)


#: Fig. 10 ("infinitesimal initial conditions"): published theory and simulation values;
#: case -> plain dict (JSON-ready); the outer mapping is read-only
FIG10 = MappingProxyType({
    1: {"theory_amplitude_deg": 4.4, "sim_amplitude_deg": 4.5, "theory_frequency_hz": 8.2,
        "sim_frequency_hz": 8.5, "sim_sliding_percent": 21.0},
    2: {"theory_amplitude_deg": 4.1, "sim_amplitude_deg": 4.4, "theory_frequency_hz": 8.7,
        "sim_frequency_hz": 8.5, "sim_sliding_percent": 20.0},
    3: {"theory_amplitude_deg": 3.6, "sim_amplitude_deg": 4.1, "theory_frequency_hz": 8.6,
        "sim_frequency_hz": 8.1, "sim_sliding_percent": 22.0},
    5: {"theory_amplitude_deg": 2.5, "sim_amplitude_deg": 3.0, "theory_frequency_hz": 8.7,
        "sim_frequency_hz": 8.1, "sim_sliding_percent": 50.0},
    10: {"theory_amplitude_deg": 2.0, "sim_amplitude_deg": 3.0, "theory_frequency_hz": 8.8,
         "sim_frequency_hz": 8.2, "sim_sliding_percent": 5.0},
})
