"""The orbit solver of twice the period (``relay.doubling``) and branch switching at
period doublings.

Checked against identities of the one-loop orbit (a period-1 orbit is also a fixed
point of two passes of its return map, with twice the period and, by the chain rule,
the squares of its multipliers), and, at a real period doubling of case 5 with a soft
fork, against pointwise solves made here: the compiled one-pass Newton of
``relay.orbits`` for the multipliers on either side, and a plain two-pass Newton on the
exact return map for the doubled orbit.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from castor_tsypkin import paper_case
from castor_tsypkin.relay import continuation as C
from castor_tsypkin.relay import orbits as O
from castor_tsypkin.relay.doubling import DoubledSolver
from castor_tsypkin.relay.filippov import FilippovFlow
from castor_tsypkin.studies.continuation import continuation, family_of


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


# ------------------------------------------------- a real period doubling: soft fork
#: case 5 with a soft fork, k = 10^4.5 N/m: its asymmetric sliding orbit (the wobble's
#: symmetry-broken member) has a multiplier -1 near v = 8.33 and 11.38 m/s, with a stable
#: orbit of twice the period in between (a period-doubling bubble)
K_SOFT = 10 ** 4.5


def _soft(v):
    return replace(paper_case(5), k=K_SOFT, v=float(v)).relay_system()


@pytest.fixture(scope="module")
def soft():
    return continuation(replace(paper_case(5), k=K_SOFT), "v", (5.0, 12.0), steps=30,
                        census=1, kinds=("asymmetric_orbit",))


def _one_pass_newton(rs, x, level, mode, T):
    """The asymmetric orbit at ``rs`` from ``x``: the compiled Newton of .orbits on the
    exact return map (not the continuation's corrector)."""
    flow = FilippovFlow(rs)
    x, J, _, _, _ = O._newton(flow, rs, np.asarray(x, float), level, False, 4 * T, 30, mode)
    return x, np.linalg.eigvals(J)


def _two_pass_newton(rs, x, level, mode, T):
    """A fixed point of two passes of the exact return map by a plain Newton written
    here (not relay.doubling): ``(x, state after one pass)``, or ``None``."""
    flow = FilippovFlow(rs)
    C = rs.C
    n = rs.n_states
    Pi = np.eye(n) - np.outer(C, C) / (C @ C)
    x = np.asarray(x, float)
    for _ in range(40):
        x1, J1, _ = O._map(flow, rs, x, level, False, 4 * T, mode)
        x2, J2, _ = O._map(flow, rs, x1, level, False, 4 * T, mode)
        r = x2 - x
        if np.abs(r).max() <= 1e-13 * np.abs(x).max():
            return x, x1
        M = np.vstack([(J2 @ J1 - np.eye(n)) @ Pi, C[None, :]])
        dx = np.linalg.lstsq(M, -np.concatenate([r, [C @ x - level]]), rcond=None)[0]
        x = x + dx
    return None


def test_period_doubling_located_and_switched(soft):
    pds = [b for b in soft.of_type("period_doubling")
           if soft.branches[b.branch].kind == "asymmetric_orbit"]
    assert len(pds) == 2
    pd = pds[0]
    prim = soft.branches[pd.branch]
    near = min(prim.points, key=lambda q: abs(q.value - pd.value))
    # independent: the one-pass multiplier nearest -1, from the compiled pointwise Newton
    # at 1e-3 m/s either side, lies on opposite sides of -1 (it moves by ~0.2 per m/s,
    # so 1e-3 puts it ~2e-4 from -1, far above the ~1e-10 of a Jacobian's eigenvalues)
    side = {}
    for dv in (-1e-3, 1e-3):
        rs = _soft(pd.value + dv)
        _, ev = _one_pass_newton(rs, near.u, near.level, near.mode, near.period_s)
        lam = ev[np.argmin(np.abs(ev + 1.0))]
        assert abs(lam.imag) < 1e-9
        side[dv] = lam.real < -1.0
    assert side[-1e-3] != side[1e-3]
    inside = 1e-3 if side[1e-3] else -1e-3       # where the one-pass orbit flips

    dbl = [b for b in soft.branches if b.kind == "doubled_orbit"
           and b.origin == f"period doubling of branch [{pd.branch}]"]
    assert len(dbl) == 1
    pts = dbl[0].points
    # the doubled orbit exists on one side only: every point of its branch whose two
    # passes are clearly apart (gap > 1e-4 of the orbit size) lies on the side of this
    # period doubling where the one-pass orbit flips.  Nearer the doubling the passes
    # merge (gap ~ 0.16 sqrt|v - v_pd|), the two-pass multiplier tends to +1 and a
    # point's parameter is fixed only to about its residual over the gap: measured, the
    # points with gaps of 1e-6 to 6e-6 lie 5e-9 to 1.4e-8 m/s on either side of the
    # located value, an outcome of rounding.  Those stay within 1e-6 m/s of one of the
    # two doublings (at 1e-4 the square-root law puts them ~4e-7 from it)
    well = [q for q in pts if q.tests["gap"] > 1e-4]
    assert len(well) >= 10
    assert all((q.value - pd.value) * np.sign(inside) > 0 for q in well)
    assert all(min(abs(q.value - b.value) for b in pds) < 1e-6
               for q in pts if q.tests["gap"] <= 1e-4)
    # ... and pointwise: the plain two-pass Newton finds it at its branch point nearest
    # 1e-3 on that side (one pass does not close it: the gap grows like the square root
    # of the distance, ~5e-3 there; 1e-4 is far above the ~1e-11 a solve that collapses
    # onto the one-pass orbit leaves), while at 1e-3 on the other side the same solve
    # from the same start falls back on the one-pass orbit (gap < 1e-9) or fails
    q0 = min(pts, key=lambda q: abs(q.value - pd.value))
    q1 = min(pts, key=lambda q: abs(q.value - pd.value - inside))
    assert 0 < (q1.value - pd.value) * np.sign(inside) <= 1e-3
    for v in (q1.value, pd.value - inside):
        got = _two_pass_newton(_soft(v), q1.u, q1.level, q1.mode, near.period_s)
        gap = (np.inf if got is None else
               np.abs(got[1] - got[0]).max() / np.abs(got[0]).max())
        assert (gap > 1e-4) if v == q1.value else (got is None or gap < 1e-9), (v, gap)
    # a genuine period-2 orbit: one pass does not close it, and near the doubling its
    # period is twice the one-pass orbit's (the two periods agree to O(distance) there:
    # 1e-4 relative at the point nearest the doubling, which is within 1e-6 m/s of it)
    assert all(q.tests["gap"] > 1e-6 for q in pts)
    assert abs(q0.value - pd.value) < 1e-6
    T_pd = 1.0 / pd.frequency_hz
    assert q0.period_s == pytest.approx(2 * T_pd, rel=1e-4)
    # its points equal a pointwise two-pass solve at their values (from a start 1e-6
    # off).  Both Newtons stop at ~1e-13 relative; the fixed point is conditioned by
    # 1 / (1 - mu) for the two-pass multiplier mu, which is +1 at the doubling itself,
    # so the points with mu <= 0.99 are compared (the interior of the bubble; the step
    # halving piles points up next to the two doublings): conditioning <= 100, 1e-11,
    # far inside 1e-8
    good = [q for q in pts if q.multipliers.max() <= 0.99]
    assert len(good) >= 10                   # the interior of the bubble
    for q in good[:: max(1, len(good) // 6)]:
        got = _two_pass_newton(_soft(q.value), q.u * (1 + 1e-6), q.level, q.mode,
                               q.period_s / 2)
        assert got is not None
        assert np.abs(got[0] - q.u).max() <= 1e-8 * np.abs(q.u).max()
