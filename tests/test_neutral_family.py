"""Neutral families from the structure of the loop (issue 30, item 6).

A ``G(p)`` even in ``p`` makes ``Im F = 0`` at every frequency: a continuum of closed
orbits, reported as a ``neutral_family`` attractor with the frequencies where its
symmetric cycles are valid.  Checked against closed forms and against the simulation:
the period of a closed orbit started from its own initial state.
"""
from __future__ import annotations

import numpy as np
import pytest
from contract import strict_json

from castor_tsypkin.analysis.prediction import predict
from castor_tsypkin.relay.census import _undamped_pair_family, neutral_family
from castor_tsypkin.relay.neutral import is_even, neutral_families
from castor_tsypkin.relay.simulation import simulate
from castor_tsypkin.relay.system import tf_relay_system


@pytest.mark.parametrize("num,den,even", [
    ("11", "1 0 1", True),            # undamped pair
    ("1", "1 0 0", True),             # double integrator
    ("1", "1 0 0 0 0", True),         # 1/p^4
    ("1 0 2", "1 0 5 0 4", True),     # (p^2+2)/((p^2+1)(p^2+4))
    ("1", "1 0.1 1", False),          # damped pair
    ("1", "1 3 3 1", False),
    ("1", "1 1 0", False),            # integrator and a lag
    ("1 0", "1 0 1", False),          # p/(p^2+1) is odd, not even
])
def test_evenness_is_read_from_the_structure(num, den, even):
    """``C A^k B = 0`` for every even ``k`` exactly when ``G(-p) = G(p)``: checked
    against the polynomials themselves (num(-p) den(p) = num(p) den(-p))."""
    rs = tf_relay_system(num, den)
    n = np.poly1d([float(c) for c in num.split()])
    d = np.poly1d([float(c) for c in den.split()])
    neg = np.poly1d([-1.0, 0.0])
    cross = n(neg) * d - n * d(neg)
    assert is_even(rs) == even == bool(np.allclose(cross.coeffs, 0.0))


def test_undamped_pair_agrees_with_its_closed_form():
    """11/(p^2+1): the general search gives the closed form's [w0/(2 pi), None] (the
    lower edge is the locus pole at w0, taken exactly)."""
    rs = tf_relay_system([11], [1, 0, 1])
    fams = neutral_families(rs)
    assert len(fams) == 1
    assert fams[0].frequency_range_hz == _undamped_pair_family(rs).frequency_range_hz
    assert fams[0].frequency_range_hz == [pytest.approx(1 / (2 * np.pi), rel=1e-15), None]
    # the neutral direction: the family's multiplier is 1 to rounding
    assert fams[0].multipliers == [pytest.approx(1.0, abs=1e-12)]


@pytest.mark.parametrize("K,d,A", [(1.0, 1.0, 0.5), (3.0, 2.0, 4.0)])
def test_double_integrator_family_against_the_simulation(K, d, A):
    """K/p^2 under a relay of height d: ``y'' = -K d sgn(y)`` keeps ``y'^2/2 + K d |y|``,
    so from the peak ``y = A`` (``y' = 0``) it falls to 0 in ``sqrt(2 A/(K d))``: the
    period is ``4 sqrt(2 A/(K d))`` (closed form).  The prediction reports the family
    over every frequency ([0, None]); the simulation from that initial state closes its
    orbit with that period (to 1e-9: the event times are refined to ~1e-13 s, and the
    steady state's period is the mean over whole periods)."""
    rs = tf_relay_system([K], [1, 0, 0], relay_height=d)
    pred = predict(rs, band_hz=None)
    fams = [a for a in pred.attractors if a.kind == "neutral_family"]
    assert pred.limit_cycles == [] and len(fams) == 1
    assert fams[0].frequency_range_hz == [0.0, None]
    x0 = np.linalg.solve(np.vstack([rs.C, rs.C @ rs.A]), [A, 0.0])     # y = A, y' = 0
    T = 4.0 * np.sqrt(2.0 * A / (K * d))
    st = simulate(rs, initial=x0, duration=20 * T).steady
    assert st is not None and st.periodic
    assert st.period_s == pytest.approx(T, rel=1e-9)
    assert st.amplitude_output == pytest.approx(A, rel=1e-9)


def test_negative_gain_pair_has_a_family_below_w0():
    """-11/(p^2+1) (K d < 0): ``y'' + y = 11 sgn(y)``.  From ``y = 0`` with ``y' = v``
    the half period is ``(2/w0)(pi - atan(v w0/(|K| d)))`` (closed form, the arc about
    the centre ``|K| d/w0^2``), so the family covers (w0/(4 pi), w0/(2 pi)) Hz; the search
    finds exactly these edges (both are locus poles, w0/2 and w0) and the simulation's
    period from that start is the closed form's (the old special case said no family)."""
    rs = tf_relay_system([-11], [1, 0, 1])
    fams = neutral_families(rs)
    assert len(fams) == 1
    lo, hi = fams[0].frequency_range_hz
    assert lo == pytest.approx(1 / (4 * np.pi), rel=1e-15)
    assert hi == pytest.approx(1 / (2 * np.pi), rel=1e-15)
    v = 2.0
    x0 = np.linalg.solve(np.vstack([rs.C, rs.C @ rs.A]), [1e-12, v])
    T = 2 * 2.0 * (np.pi - np.arctan(v / 11.0))
    st = simulate(rs, initial=x0, duration=20 * T).steady
    assert st.periodic and st.period_s == pytest.approx(T, rel=1e-9)
    assert lo < st.frequency_hz < hi


def test_a_member_of_a_fourth_order_family_closes_on_itself():
    """1/((p^2+1)(p^2+4)): valid between its locus poles at w = 1 and 2 rad/s (the
    search's edges, exact).  A member in the middle, simulated from its own start x0,
    repeats with its own period: it is a closed orbit (a second method for the cycle
    the search built)."""
    from castor_tsypkin.relay.crossings import LocusCrossing
    from castor_tsypkin.relay.cycles import build_limit_cycle
    from castor_tsypkin.relay.locus import exact_locus

    rs = tf_relay_system([1], [1, 0, 5, 0, 4])
    (fam,) = neutral_families(rs)
    assert fam.frequency_range_hz == [pytest.approx(1 / (2 * np.pi), rel=1e-15),
                                      pytest.approx(2 / (2 * np.pi), rel=1e-15)]
    w = 1.5
    F, _ = exact_locus(rs, [w])
    cr = LocusCrossing(omega=w, frequency_hz=w / (2 * np.pi), period_s=2 * np.pi / w,
                       re_F=float(F[0].real), bound=0.0, on_negative_real_axis=True,
                       slope=0.0, tsypkin_stable=False, harmonics="exact")
    lc = build_limit_cycle(rs, cr)
    assert lc.valid
    st = simulate(rs, initial=lc.x0, duration=10 * lc.period_s).steady
    assert st.periodic and st.period_s == pytest.approx(lc.period_s, rel=1e-9)


def test_no_family_where_there_is_none():
    assert neutral_family(tf_relay_system([1], [1, 0.1, 1])) is None          # damped
    assert neutral_family(tf_relay_system([11], [1, 0, 1], hysteresis=0.1)) is None
    assert neutral_family(tf_relay_system([11], [1, 0, 1], delay=0.1)) is None
    assert neutral_families(tf_relay_system([1], [1, 3, 3, 1])) == []


def test_predict_reports_the_double_integrator_family(run_cli):
    """``predict --tf 1 "1 0 0"``: formerly neither the attractor nor a note."""
    status, out, err = run_cli(["predict", "--tf", "1", "1 0 0", "--json"])
    assert status == 0 and err == ""
    d = strict_json(out)
    fams = [a for a in d["attractors"] if a["kind"] == "neutral_family"]
    assert len(fams) == 1 and fams[0]["frequency_range_hz"] == [0.0, None]
    assert "even in p" in fams[0]["notes"][0]
    status, out, err = run_cli(["predict", "--tf", "1", "1 0 0"])
    assert status == 0 and "neutral family" in out
