"""Linear part of the castor loop in python-control, from either route.

:func:`linear_part` bundles the python-control objects of one castor; the coefficients
of the transfer functions come from the sympy derivation, and
:func:`control_coefficients` gives python-control's own ``ss2tf`` conversion of
``(A, u, q)`` for cross-checking.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["LinearPart", "linear_part", "control_coefficients"]


@dataclass(frozen=True)
class LinearPart:
    """python-control objects of one castor.

    Attributes
    ----------
    ss : control.StateSpace
        ``(A, u, q^T, 0)``: input ``w = -eps'``, output ``sigma``.
    G, GH : control.TransferFunction
        ``e1^T (pI - A)^-1 u`` and ``q^T (pI - A)^-1 u`` (coefficients from sympy).
    """

    ss: object
    G: object
    GH: object


def linear_part(params) -> LinearPart:
    """The :class:`LinearPart` of ``params`` (a :class:`CastorParameters`).

    Parameters
    ----------
    params : CastorParameters

    Returns
    -------
    LinearPart
        The state-space model and the transfer functions G and GH.
    """
    return LinearPart(params.state_space(), params.G_tf(), params.GH_tf())


def control_coefficients(params, output="GH"):
    """``(num, den)`` of python-control's ``ss2tf`` of ``(A, u, C)``, den monic.

    ``output="GH"`` uses ``C = q^T``; ``output="G"`` uses ``C = e1^T`` (theta).

    Parameters
    ----------
    params : CastorParameters
    output : {"GH", "G"}
        The output: ``q^T x`` (the relay input) or ``theta``.

    Returns
    -------
    num, den : ndarray
        Coefficients, highest power first, divided by the leading one of ``den``.
    """
    import control

    if output == "GH":
        C = params.q.reshape(1, -1)
    elif output == "G":
        C = np.array([[1.0, 0.0, 0.0, 0.0]])
    else:
        raise ValueError(f"output must be 'G' or 'GH', got {output!r}")
    tf = control.ss2tf(control.ss(params.A, params.u.reshape(-1, 1), C, 0))
    num = np.atleast_1d(np.squeeze(tf.num[0][0])).astype(float)
    den = np.atleast_1d(np.squeeze(tf.den[0][0])).astype(float)
    return num / den[0], den / den[0]
