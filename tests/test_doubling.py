"""The orbit solver of twice the period (``relay.doubling``), used for branch switching
at period doublings.

Checked against identities of the one-loop orbit: a period-1 orbit is also a fixed
point of two passes of its return map, with twice the period and, by the chain rule,
the squares of its multipliers.
"""
from __future__ import annotations

import numpy as np
import pytest

from castor_tsypkin import paper_case
from castor_tsypkin.relay import continuation as C
from castor_tsypkin.relay.doubling import DoubledSolver
from castor_tsypkin.studies.continuation import family_of


@pytest.fixture(scope="module")
def asym20():
    """The asymmetric sliding orbit of case 5 at v = 20 m/s, as a branch point."""
    fn, _, _ = family_of(paper_case(5), "v")
    d = C.continue_family(fn, (19.5, 20.5), steps=4, census=0, band_hz=(1.0, 40.0),
                          values=(20.0,), detect=False)
    br = [b for b in d.branches if b.kind == "asymmetric_orbit"][0]
    pt = [p for p in br.points if p.value == 20.0][0]
    return C._Family(fn, (19.5, 20.5)), pt


def test_two_passes_of_a_period_one_orbit(asym20):
    fam, pt = asym20
    s = DoubledSolver(fam, pt.level, pt.mode, 2.0 * pt.period_s)
    # from a start displaced by 1e-6 of the orbit's size the two-pass Newton comes back
    # to the period-1 orbit (it is the only fixed point of P o P nearby: no multiplier
    # of P is -1 here)
    q = s.solve_at(pt.u * (1.0 + 1e-6), pt.value)
    scale = float(np.abs(pt.u).max())
    # both Newton solves stop at 1e-12 relative residual; the orbit's multipliers are
    # below 0.5, so the fixed point is conditioned to within a factor ~2: 1e-10
    assert np.abs(q.u - pt.u).max() <= 1e-10 * scale
    # one pass closes it: the gap is the residual level, not an orbit of period two
    assert q.tests["gap"] < 1e-10
    assert q.period_s == pytest.approx(2.0 * pt.period_s, rel=1e-10)
    # chain rule: the Jacobian of two passes at a fixed point is J^2, whose eigenvalues
    # are the squares (1e-9: eigenvalues of products of 4x4 matrices of norm ~1)
    np.testing.assert_allclose(np.sort(q.multipliers), np.sort(pt.multipliers ** 2),
                               rtol=1e-9)
    # det(J^2 - I) = det(J - I) det(J + I): the fold test of two passes is the product
    # of the one-pass fold and period-doubling tests (determinants of ~1 entries: 1e-8)
    assert q.tests["fold"] == pytest.approx(pt.tests["fold"] * pt.tests["pd"], rel=1e-8)
