"""The castor model's numbers without sympy (``castor/_numeric.py``) and H(p) = GH/G.

``_numeric.py`` is generated from the sympy derivation; these tests check that it is
up to date and that it gives the derivation's numbers, for the 25 paper cases and for
random castors around them.
"""
from __future__ import annotations

import math
import pathlib

import numpy as np
import pytest
import sympy as sp

from castor_tsypkin.castor import _numeric, derive_model, model_numbers, paper_case
from castor_tsypkin.castor.symbolic import numeric_module_source

# _numeric and derive_model().numeric evaluate the same rational expressions in
# double precision; the only difference is the order of the terms (the symbol t' is
# renamed t_prime, and sympy prints sums in name order), so they differ by rounding
# of a few operations: measured <= 2e-16 of each vector's largest entry over the paper
# cases.  rtol 1e-12 plus 1e-12 of the largest entry leaves room for the cancellation
# in the constant term of det(pI - A) (b l - a m) and is far below any physical change.
RTOL = 1e-12


def _random_castors(count, seed):
    """Paper cases with every Fig. 7 quantity scaled by a factor in [0.7, 1.3]."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(count):
        p = paper_case(int(rng.integers(1, 26)))
        ch = {nm: getattr(p, nm) * float(rng.uniform(0.7, 1.3))
              for nm in ("I_s", "I_wo", "M_s", "M_w", "k", "s", "v", "mu", "R", "h")}
        ch["alpha_deg"] = float(rng.uniform(5.0, 40.0))
        out.append(p.replace(name=f"random {i}", **ch))
    return out


def _close(ours, ref):
    ours, ref = np.asarray(ours, float), np.asarray(ref, float)
    assert ours.shape == ref.shape
    np.testing.assert_allclose(ours, ref, rtol=RTOL, atol=RTOL * np.abs(ref).max())


def test_generated_module_is_current():
    """The file is what the derivation prints today (else run tools/generate_numeric.py)."""
    path = pathlib.Path(_numeric.__file__)
    assert path.read_text() == numeric_module_source()


@pytest.mark.parametrize("params", [paper_case(n) for n in range(1, 26)]
                         + _random_castors(20, seed=8), ids=lambda p: p.name)
def test_numeric_equals_the_sympy_derivation(params):
    ours = model_numbers.numeric(params)
    ref = derive_model().numeric(params)
    assert ours["t_prime_m"] == ref["t_prime_m"]
    _close(list(ours["coefficients"].values()), list(ref["coefficients"].values()))
    assert list(ours["coefficients"]) == list(ref["coefficients"])
    assert ours["qTu"] == pytest.approx(ref["qTu"], rel=RTOL)
    for key in ("G", "GH", "H"):
        for part in ("num", "den"):
            _close(ours[key][part], ref[key][part])


@pytest.mark.parametrize("n", [1, 5, 19])
def test_numeric_against_exact_substitution(n):
    """Independent of both double-precision routes: the derivation's expressions
    substituted exactly and evaluated to 30 digits (rel 1e-12 as above)."""
    D = derive_model()
    params = paper_case(n)
    vals = dict(zip((D.symbols[nm] for nm in ("I_s", "I_wo", "M_s", "M_w", "k", "alpha", "s",
                                              "v", "mu", "R", "g", "h", "t_prime")),
                    D.parameter_values(params)))
    exact = [float(sp.sympify(x).subs(vals).evalf(30)) for x in D._numeric_exprs()]
    ours = _numeric.model_values(*D.parameter_values(params))
    for group in (slice(0, 8), slice(9, 12), slice(12, 16), slice(16, 21)):
        _close(ours[group], exact[group])


def test_symbolic_G_times_H_is_GH():
    D = derive_model()
    assert sp.simplify(D.G * D.H - D.GH) == 0
    # and H is not trivially GH: it has G's numerator as its denominator
    assert sp.simplify(D.H * D.G / D.GH - 1) == 0 and sp.degree(sp.denom(D.H), D.p) == 2


def _resolvent(params, w):
    """(e1^T x, q^T x) for x = (jw I - A)^-1 u, by a linear solve (second method)."""
    x = np.linalg.solve(1j * w * np.eye(4) - params.A, params.u)
    return x[0], params.q @ x


@pytest.mark.parametrize("n", range(1, 26))
def test_H_tf_times_G_tf_is_GH_tf(n):
    """G(jw) H(jw) = GH(jw) with python-control's objects, and H(jw) against the
    ratio q^T x / e1^T x from a linear solve.  The solve's error is ~eps * cond(jwI - A)
    (< 1e5 on this grid, away from the poles), so rel 1e-9."""
    params = paper_case(n)
    G, GH, H = params.G_tf(), params.GH_tf(), params.H_tf()
    poles = np.abs(np.linalg.eigvals(params.A))
    for f_hz in (0.7, 3.3, 11.0, 29.0):
        w = 2 * math.pi * f_hz
        if np.min(np.abs(poles - w)) < 0.05 * w:  # too near a resonance to compare
            continue
        g, gh, h = complex(G(1j * w)), complex(GH(1j * w)), complex(H(1j * w))
        assert g * h == pytest.approx(gh, rel=1e-9)
        x0, y = _resolvent(params, w)
        assert h == pytest.approx(y / x0, rel=1e-9)
        assert gh == pytest.approx(y, rel=1e-9)


def test_H_undefined_when_G_vanishes(monkeypatch):
    """A G numerator that is exactly zero gives H = None in the numbers, and H_tf says
    so with a ValueError instead of a transfer function full of NaN."""
    p = paper_case(5)
    vals = list(_numeric.model_values(*derive_model().parameter_values(p)))
    vals[9:12] = [0.0, 0.0, 0.0]
    zero = model_numbers.pack(vals, p)
    assert zero["H"] is None and zero["G"]["num"] == [0.0, 0.0, 0.0]
    monkeypatch.setattr(model_numbers, "numeric", lambda params: zero)
    with pytest.raises(ValueError, match=r"H\(p\) = GH\(p\)/G\(p\) is undefined"):
        p.H_tf()


def test_H_with_a_degenerate_G_numerator():
    """Case 1 has t' = -s, so c = 0 and G's numerator is the constant -a n (times -1):
    H's denominator drops to degree 0 and is made monic by that constant."""
    p = paper_case(1)
    assert p.c == 0.0
    num = model_numbers.numeric(p)
    assert num["H"]["den"] == [1.0]
    g0 = num["G"]["num"][-1]
    np.testing.assert_allclose(num["H"]["num"], np.array(num["GH"]["num"]) / g0, rtol=1e-15)
