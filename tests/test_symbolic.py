"""The sympy derivation: (20) -> (21)-(23), (35), (16), and G, GH of (38)-(39).

All identities here are exact: ``sympy.simplify(lhs - rhs) == 0``.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp

from castor_tsypkin.castor import derive_model, paper_case
from castor_tsypkin.castor.symbolic import EQ23, EQ35, PARAMETER_SYMBOL_NAMES


@pytest.fixture(scope="module")
def D():
    return derive_model()


def test_cached():
    assert derive_model() is derive_model()


@pytest.mark.parametrize("name", ["a", "b", "c", "l", "m", "n", "d", "e"])
def test_solving_20_gives_23_exactly(D, name):
    assert sp.simplify(D.coefficients[name] - EQ23[name]) == 0


def test_accelerations_are_linear_in_the_coefficients(D):
    C = D.coefficients
    th = C["a"] * D.delta + C["b"] * D.theta + C["c"] * D.eps
    de = C["l"] * D.delta + C["m"] * D.theta + C["n"] * D.eps
    assert sp.simplify(D.accelerations["theta_ddot"] - th) == 0
    assert sp.simplify(D.accelerations["delta_ddot"] - de) == 0


def test_solution_satisfies_20(D):
    sub = {D.theta_ddot: D.accelerations["theta_ddot"], D.delta_ddot: D.accelerations["delta_ddot"]}
    for eq in D.equations_of_motion:
        assert sp.simplify((eq.lhs - eq.rhs).subs(sub)) == 0


def test_gravity_lever_arm_gives_the_m_of_23(D):
    """MODEL-NOTES: m = (g - R/M_w) sin(alpha) - s b (the printed (20b) would not)."""
    P = D.symbols
    m_notes = (P["g"] - P["R"] / P["M_w"]) * sp.sin(P["alpha"]) - P["s"] * EQ23["b"]
    assert sp.simplify(D.coefficients["m"] - m_notes) == 0


def test_printed_20b_differs(D):
    """Control: (20b) as printed (gravity force without lever arm) gives another m."""
    P = D.symbols
    eq20a, eq20b = D.equations_of_motion
    sa = sp.sin(P["alpha"])
    grav = P["M_w"] * P["g"] * D.theta * sa
    printed = sp.Eq(eq20b.lhs, eq20b.rhs - P["s"] * grav + grav)
    sol = sp.solve([eq20a, printed], [D.theta_ddot, D.delta_ddot], dict=True)[0]
    m_printed = sp.diff(sol[D.delta_ddot], D.theta)
    assert sp.simplify(m_printed - EQ23["m"]) != 0


def test_eq35(D):
    assert sp.simplify(D.physical(D.qTu) - EQ35) == 0


def test_vertical_axis_recovers_16(D):
    """alpha = 0 and t' = t = -s in (20) give (16) (I_w of (16) is I_wo)."""
    P = D.symbols
    t = sp.Symbol("t", positive=True)
    sub = {P["alpha"]: 0, P["t_prime"]: t, P["s"]: -t}
    thdd, dedd, de, eps = D.theta_ddot, D.delta_ddot, D.delta, D.eps
    I = P["I_s"] + P["I_wo"]
    k, M_w, mu, R = P["k"], P["M_w"], P["mu"], P["R"]
    eq16 = (sp.Eq(I * thdd, -t * k * de),
            sp.Eq(M_w * t ** 2 * thdd - M_w * t * dedd, t * k * de - mu * R * t * eps))
    for e20, e16 in zip(D.equations_of_motion, eq16):
        assert sp.simplify((e20.lhs - e20.rhs).subs(sub) - (e16.lhs - e16.rhs)) == 0
    # and the accelerations solved from (16) equal the derived ones at alpha = 0, t' = -s
    sol16 = sp.solve(eq16, [thdd, dedd], dict=True)[0]
    assert sp.simplify(D.accelerations["theta_ddot"].subs(sub) - sol16[thdd]) == 0
    assert sp.simplify(D.accelerations["delta_ddot"].subs(sub) - sol16[dedd]) == 0


def test_A_u_q(D):
    C = D.coefficient_symbols
    a, b, c, l, m, n, d, e = (C[x] for x in "abclmnde")
    assert D.A == sp.Matrix([[0, 1, 0, 0], [b, 0, a, 0], [0, 0, 0, 1], [m, 0, l, 0]])
    assert D.u == sp.Matrix([0, -c, 0, -n])
    assert D.q == sp.Matrix([1, d, 0, -e])


def test_transfer_functions_against_a_direct_solve(D):
    """Second route: solve (pI - A) X = u with sympy's LU instead of the adjugate."""
    p = D.p
    X = (p * sp.eye(4) - D.A).LUsolve(D.u)
    assert sp.simplify(D.G - X[0]) == 0
    assert sp.simplify(D.GH - (D.q.T * X)[0, 0]) == 0


def test_alpha_beta_hand_derived(D):
    """Coefficients worked out by hand from p^2 theta = b theta + a delta - c w and
    p^2 delta = m theta + l delta - n w, with sigma = theta + d p theta - e p delta."""
    C = D.coefficient_symbols
    a, b, c, l, m, n, d, e = (C[x] for x in "abclmnde")
    hand_den = (b * l - a * m, -(b + l), 1)
    assert [sp.expand(x - y) for x, y in zip(D.alpha_i, hand_den)] == [0, 0, 0]
    hand_G = (c * l - a * n, -c)
    hand_GH = (c * l - a * n, d * (c * l - a * n) - e * (n * b - m * c), -c, e * n - c * d)
    assert [sp.expand(x - y) for x, y in zip(D.beta_G, hand_G)] == [0, 0]
    assert [sp.expand(x - y) for x, y in zip(D.beta_GH, hand_GH)] == [0, 0, 0, 0]


def test_structure_38_39(D):
    p = D.p
    num, den = sp.fraction(sp.together(D.G))
    assert sp.Poly(num, p).degree() == 2 and sp.Poly(num, p).coeff_monomial(p) == 0  # even
    dpoly = sp.Poly(den, p)
    assert dpoly.degree() == 4 and dpoly.LC() == 1
    assert dpoly.coeff_monomial(p) == 0 and dpoly.coeff_monomial(p ** 3) == 0
    # GH: cubic numerator with leading coefficient q^T u
    assert sp.expand(D.beta_GH[3] - D.qTu) == 0


def test_numeric_matches_substitution(D):
    """numeric() (lambdified once) vs exact substitution with sympy's evalf."""
    params = paper_case(5)
    vals = dict(zip((D.symbols[nm] for nm in PARAMETER_SYMBOL_NAMES),
                    D.parameter_values(params)))
    num = D.numeric(params)
    for nm in "abclmnde":
        exact = float(D.coefficients[nm].subs(vals).evalf(30))
        assert num["coefficients"][nm] == pytest.approx(exact, rel=1e-13)  # a few ulps
    assert num["qTu"] == pytest.approx(float(EQ35.subs(vals).evalf(30)), rel=1e-13)
    assert vals[D.symbols["alpha"]] == pytest.approx(math.radians(25.0), rel=1e-15)


def test_numeric_shapes_and_monic(D):
    num = D.numeric(paper_case(5))
    assert len(num["G"]["num"]) == 3 and len(num["GH"]["num"]) == 4
    assert len(num["G"]["den"]) == 5 and num["G"]["den"][0] == 1.0
    assert num["GH"]["den"] == num["G"]["den"]


def test_stray_symbol_is_named(D):
    zeta = sp.Symbol("zeta")
    with pytest.raises(ValueError, match="stray symbol.*zeta"):
        D.lambdify([D.symbols["v"] * zeta])
    # a coefficient symbol not substituted is also stray
    with pytest.raises(ValueError, match="stray symbol.*a"):
        D.lambdify([D.qTu + D.coefficient_symbols["a"]])


def test_lambdify_accepts_parameter_expressions(D):
    f = D.lambdify([EQ35])
    vals = D.parameter_values(paper_case(5))
    assert np.isfinite(f(*vals)[0])


def test_text_and_latex(D):
    txt = D.text()
    assert "q^T u" in txt and "G(p)" in txt and "alpha_1" in txt
    tex = D.latex()
    assert "\\frac" in tex and "\\beta_4^{GH}" in tex
