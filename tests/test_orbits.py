"""Sliding-aware periodic orbits (Filippov orbits found by Newton on the exact map).

Independent checks:
* the orbit is a fixed point of the exact return map, recomputed here from scratch with
  the kernel (``FilippovFlow.advance``), not with the Newton solver's own residual;
* its multipliers match a finite-difference Jacobian of that map;
* a long simulation (a second method: time stepping, no Newton) settles on the same
  orbit: frequency, amplitude, mean and sliding share agree to 1e-6 relative.
"""
from __future__ import annotations

import numpy as np
import pytest

from castor_tsypkin.analysis import predict
from castor_tsypkin.castor import paper_case
from castor_tsypkin.relay.filippov import FilippovFlow, Section, simulate
from castor_tsypkin.relay.orbits import find_periodic_orbit


@pytest.fixture(scope="module")
def wobble():
    """The wobble cycle (highest crossing in 1-40 Hz) of the Fig. 10 cases, with orbits."""
    out = {}
    for n in (1, 2, 3, 5, 12):
        pred = predict(paper_case(n))
        out[n] = pred.limit_cycles[-1]
    return out


@pytest.mark.parametrize("n", [1, 2, 3, 5, 12])
def test_wobble_cycle_is_replaced_by_a_stable_filippov_orbit(n, wobble):
    lc = wobble[n]
    assert lc.sliding_at_switch            # (32) holds: the simple cycle is invalid
    orb = lc.sliding_orbit
    assert orb is not None and orb.orbitally_stable
    assert 0 < orb.sliding_percent < 100
    assert orb.residual < 1e-11


@pytest.mark.parametrize("n", [1, 2, 3, 5, 12])
def test_orbit_is_a_fixed_point_of_the_exact_map(n, wobble):
    orb = wobble[n].sliding_orbit
    rs = orb.system
    flow = FilippovFlow(rs)
    x = orb.x_section
    sec = Section(rs.C, orb.section_level, +1)
    segs = flow.advance(x, flow.initial_mode(x), 3 * orb.period_s, section=sec)
    assert segs[-1].end == "section"
    T = segs[-1].t1
    # Newton stopped at 1e-12 relative; the kernel's event times are exact to ~1e-15 s
    assert np.max(np.abs(segs[-1].x1 - x)) < 1e-9 * np.max(np.abs(x))
    assert T == pytest.approx(orb.period_s, rel=1e-9)


def test_symmetric_and_asymmetric_orbits_where_the_paper_cases_need_them(wobble):
    """Cases 1, 2: the symmetric sliding orbit is stable.  Cases 3, 5, 12: it is
    unstable (kept as unstable_sliding_orbit) and a mirror pair of asymmetric orbits is
    stable; the reported one has a non-zero mean."""
    for n in (1, 2):
        assert wobble[n].sliding_orbit.symmetric and wobble[n].unstable_sliding_orbit is None
    for n in (3, 5, 12):
        lc = wobble[n]
        so, uso = lc.sliding_orbit, lc.unstable_sliding_orbit
        assert not so.symmetric and uso.symmetric and not uso.orbitally_stable
        assert abs(np.degrees(so.mean("theta"))) > 0.1
        assert np.max(uso.multipliers) > 1 > np.max(so.multipliers)


@pytest.mark.parametrize("n", [1, 5])
def test_multipliers_match_finite_differences(n, wobble):
    """Eigenvalues of a central-difference Jacobian of the full-period map on the
    section equal the reported multipliers (the structural zeros aside)."""
    orb = wobble[n].sliding_orbit
    rs = orb.system
    flow = FilippovFlow(rs)
    sec = Section(rs.C, orb.section_level, +1)
    x0 = orb.x_section
    scale = np.max(np.abs(x0))

    def P(x):
        segs = flow.advance(x, flow.initial_mode(x), 3 * orb.period_s, section=sec)
        assert segs[-1].end == "section"
        return segs[-1].x1

    nrm = rs.C / np.linalg.norm(rs.C)
    basis = np.linalg.svd(np.eye(rs.n_states) - np.outer(nrm, nrm))[0][:, :rs.n_states - 1]
    e = 1e-6 * scale
    J = np.column_stack([(P(x0 + e * b) - P(x0 - e * b)) / (2 * e) for b in basis.T])
    Jr = basis.T @ J                      # restricted to the section
    fd = np.sort(np.abs(np.linalg.eigvals(Jr)))
    ours = np.sort(orb.multipliers)
    # the sliding collapse gives one more (numerically ~1e-6 with differences) zero
    fd_nontrivial = fd[-ours.size:]
    # central differences on a piecewise-smooth map: O(e^2) + event-time rounding
    # (1e-15 s / e ~ 1e-9); multipliers are O(1): 1e-5 absolute
    assert fd_nontrivial == pytest.approx(ours, abs=1e-5)


@pytest.mark.parametrize("n", [1, 5, 12])
def test_orbit_equals_long_simulation(n, wobble):
    """The simulation from the small initial condition settles on the reported orbit
    (up to the mirror image) to 1e-6 relative: both are exact to rounding, and the run
    is long enough for the slowest multiplier (< 0.77 per period) to decay 1e-12."""
    orb = wobble[n].sliding_orbit
    sim = simulate(paper_case(n), initial="small", duration=30.0)
    st = sim.steady
    assert sim.status == "ok" and st is not None and st.periodic
    assert st.frequency_hz == pytest.approx(orb.frequency_hz, rel=1e-6)
    assert st.amplitude_deg == pytest.approx(np.degrees(orb.amplitude("theta")), rel=1e-6)
    assert abs(st.mean_deg) == pytest.approx(abs(np.degrees(orb.mean("theta"))),
                                             rel=1e-6, abs=1e-9)
    assert st.sliding_percent == pytest.approx(orb.sliding_percent, rel=1e-6)


def test_find_periodic_orbit_reports_failure_cleanly():
    """A seed whose trajectory diverges (case 18, k = 1e4) raises RuntimeError with a
    reason, instead of returning garbage."""
    rs = paper_case(18).relay_system()
    with pytest.raises(RuntimeError):
        find_periodic_orbit(rs, np.array([0.2, 0, 0.01, 0]), 0.3, settle_periods=20)
