# ruff: noqa: E501  (generated expressions, one per line)
"""Numbers of the castor model without sympy: GENERATED, do not edit.

Written by ``python tools/generate_numeric.py`` from the sympy derivation
(:func:`castor_tsypkin.castor.symbolic.numeric_module_source`); a test checks that
this file is what the derivation gives today.  :func:`model_values` is the derivation's
expressions for the coefficients (23)/(25), ``q^T u`` and the numerators and
denominator of G and GH, in the parameters (``alpha`` in rad, ``t_prime`` = t' in m),
unnormalised; :func:`castor_tsypkin.castor.model_numbers.numeric` packs them as
:meth:`~castor_tsypkin.castor.symbolic.CastorDerivation.numeric` does.
"""
from __future__ import annotations

from math import sin

__all__ = ["model_values", "COEFFICIENT_NAMES"]

#: names of the coefficients, in the order :func:`model_values` returns them first
COEFFICIENT_NAMES = ('a', 'b', 'c', 'l', 'm', 'n', 'd', 'e')


def model_values(I_s, I_wo, M_s, M_w, k, alpha, s, v, mu, R, g, h, t_prime):
    """The derivation's expressions (see the module docstring); alpha in rad.

    Parameters
    ----------
    I_s, I_wo, M_s, M_w, k, alpha, s, v, mu, R, g, h, t_prime : float
        The castor parameters in SI units, the rake ``alpha`` in rad and the trail
        ``t_prime`` in m.

    Returns
    -------
    list of float
        The 21 values that :func:`castor_tsypkin.castor.model_numbers.pack` packs: the
        coefficients a, b, c, l, m, n, d, e; ``q^T u``; the numerators of G (3) and GH (4);
        the common denominator (5).
    """
    return [(-R*sin(alpha) + k*s)/(I_s + I_wo),
        (M_s*g*h + R*s + R*t_prime)*sin(alpha)/(I_s + I_wo),
        R*mu*(-s - t_prime)/(I_s + I_wo),
        (-I_s*k - I_wo*k + M_w*R*s*sin(alpha) - M_w*k*s**2)/(M_w*(I_s + I_wo)),
        (I_s*M_w*g - I_s*R + I_wo*M_w*g - I_wo*R - M_s*M_w*g*h*s - M_w*R*s**2 - M_w*R*s*t_prime)*sin(alpha)/(M_w*(I_s + I_wo)),
        R*mu*(I_s + I_wo + M_w*s**2 + M_w*s*t_prime)/(M_w*(I_s + I_wo)),
        t_prime/v,
        1/v,
        -R*mu*t_prime*(-s - t_prime)/(v*(I_s + I_wo)) + R*mu*(I_s + I_wo + M_w*s**2 + M_w*s*t_prime)/(M_w*v*(I_s + I_wo)),
        -R*mu*(-s - t_prime)/(I_s + I_wo),
        0,
        R*mu*(-s - t_prime)*(-I_s*k - I_wo*k + M_w*R*s*sin(alpha) - M_w*k*s**2)/(M_w*(I_s + I_wo)**2) - R*mu*(-R*sin(alpha) + k*s)*(I_s + I_wo + M_w*s**2 + M_w*s*t_prime)/(M_w*(I_s + I_wo)**2),
        -R*mu*t_prime*(-s - t_prime)/(v*(I_s + I_wo)) + R*mu*(I_s + I_wo + M_w*s**2 + M_w*s*t_prime)/(M_w*v*(I_s + I_wo)),
        -R*mu*(-s - t_prime)/(I_s + I_wo),
        R*mu*t_prime*(-s - t_prime)*(-I_s*k - I_wo*k + M_w*R*s*sin(alpha) - M_w*k*s**2)/(M_w*v*(I_s + I_wo)**2) - R*mu*t_prime*(-R*sin(alpha) + k*s)*(I_s + I_wo + M_w*s**2 + M_w*s*t_prime)/(M_w*v*(I_s + I_wo)**2) + R*mu*(-s - t_prime)*(I_s*M_w*g - I_s*R + I_wo*M_w*g - I_wo*R - M_s*M_w*g*h*s - M_w*R*s**2 - M_w*R*s*t_prime)*sin(alpha)/(M_w*v*(I_s + I_wo)**2) - R*mu*(M_s*g*h + R*s + R*t_prime)*(I_s + I_wo + M_w*s**2 + M_w*s*t_prime)*sin(alpha)/(M_w*v*(I_s + I_wo)**2),
        R*mu*(-s - t_prime)*(-I_s*k - I_wo*k + M_w*R*s*sin(alpha) - M_w*k*s**2)/(M_w*(I_s + I_wo)**2) - R*mu*(-R*sin(alpha) + k*s)*(I_s + I_wo + M_w*s**2 + M_w*s*t_prime)/(M_w*(I_s + I_wo)**2),
        1,
        0,
        -(M_s*g*h + R*s + R*t_prime)*sin(alpha)/(I_s + I_wo) - (-I_s*k - I_wo*k + M_w*R*s*sin(alpha) - M_w*k*s**2)/(M_w*(I_s + I_wo)),
        0,
        -(-R*sin(alpha) + k*s)*(I_s*M_w*g - I_s*R + I_wo*M_w*g - I_wo*R - M_s*M_w*g*h*s - M_w*R*s**2 - M_w*R*s*t_prime)*sin(alpha)/(M_w*(I_s + I_wo)**2) + (M_s*g*h + R*s + R*t_prime)*(-I_s*k - I_wo*k + M_w*R*s*sin(alpha) - M_w*k*s**2)*sin(alpha)/(M_w*(I_s + I_wo)**2)]
