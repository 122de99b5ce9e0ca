"""The public batch API (relay/batch.py) against the per-system relay API.

The reference is :func:`locus_crossings` + :func:`build_limit_cycle` called loop by loop:
an independent code path (per-system modal form, Newton refinement of each crossing with
the exact derivative, the cycle built and checked one at a time).
"""
from __future__ import annotations

import numpy as np
import pytest

from castor_tsypkin.castor import paper_case
from castor_tsypkin.relay import build_limit_cycle, locus_crossings, tf_relay_system
from castor_tsypkin.relay.batch import BatchCrossings, ModalBatch, batch_checks, batch_crossings

BAND = (1.0, 40.0)


def _random_castors(count, seed):
    """Paper cases with the Fig. 7 quantities scaled by factors in [0.7, 1.3]."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(count):
        p = paper_case(int(rng.integers(2, 26)))
        ch = {nm: getattr(p, nm) * float(rng.uniform(0.7, 1.3))
              for nm in ("I_s", "I_wo", "M_s", "M_w", "k", "v", "mu", "R", "h")}
        ch["alpha_deg"] = float(rng.uniform(10.0, 35.0))
        out.append(p.replace(name=f"random {i}", **ch).relay_system())
    return out


@pytest.fixture(scope="module")
def castors():
    systems = _random_castors(20, seed=17)
    batch = ModalBatch(systems)
    assert batch.ok.all()  # a random castor has distinct, well-separated modes
    return systems, batch


def _pairs(systems, batch, band):
    """Per loop: the batched crossings (indices into the result) and the reference."""
    cr = batch_crossings(batch, np.arange(len(systems)), band)
    assert isinstance(cr, BatchCrossings)
    for p, rs in enumerate(systems):
        yield p, rs, np.flatnonzero(cr.point == p), locus_crossings(rs, band), cr


def test_batched_crossings_equal_locus_crossings(castors):
    systems, batch = castors
    total = 0
    for _, _, mine, ref, cr in _pairs(systems, batch, BAND):
        assert len(mine) == len(ref)
        total += len(ref)
        for i, c in zip(mine, ref):
            # both refine the same root of Im F to 1e-12 relative (Chandrupatla here,
            # Newton with the exact derivative there): 1e-10 leaves a 100x margin
            assert cr.omega[i] == pytest.approx(c.omega, rel=1e-10)
            # Re F at roots 1e-12 apart, |dRe F/d omega| omega / |Re F| < 1e2: 1e-9
            assert cr.re_F[i] == pytest.approx(c.re_F, rel=1e-9)
            assert cr.bound[i] == pytest.approx(c.bound, rel=1e-10)
            # central difference (step 1e-6 omega) against the exact derivative: its
            # rounding error is eps times the size of the modal terms of Im F (which
            # cancel at a crossing) over the step, measured up to 3e-6 relative here;
            # 1e-4.  Only the sign enters a verdict (47), and that is compared exactly
            assert cr.slope[i] == pytest.approx(c.slope, rel=1e-4)
            assert (cr.slope[i] > 0) == c.tsypkin_stable
    assert total >= 20   # the test compares something: every castor has crossings


def test_batched_checks_equal_build_limit_cycle(castors):
    systems, batch = castors
    cr = batch_crossings(batch, np.arange(len(systems)), BAND)
    names = systems[0].state_names
    states = (names.index("theta"), names.index("delta"))
    chk = batch_checks(batch, cr.point, cr.omega, states=states)
    assert chk["amp_states"].shape == (cr.point.size, 2)
    compared = 0
    for _, rs, mine, ref, _ in _pairs(systems, batch, BAND):
        for i, c in zip(mine, ref):
            lc = build_limit_cycle(rs, c)
            # extremes refined to the stationary point by both routes: round-off level
            # (rel 1e-8, as tests/test_sweep.py)
            assert chk["amp_states"][i, 0] == pytest.approx(lc.state_amplitude("theta"), rel=1e-8)
            assert chk["amp_states"][i, 1] == pytest.approx(lc.state_amplitude("delta"), rel=1e-8)
            assert chk["amp_out"][i] == pytest.approx(lc.amplitude_output, rel=1e-8)
            # C A x0 - d C B: x0 from the modal closed form vs the augmented exponential
            assert chk["margin"][i] == pytest.approx(lc.switch_margin, rel=1e-8,
                                                     abs=1e-10 * abs(rs.CB))
            assert bool(chk["direction"][i]) == lc.switch_direction_ok
            assert bool(chk["sliding"][i]) == lc.sliding_at_switch
            if chk["fallback"][i]:
                continue           # too close to call on the grid: build_limit_cycle decides
            compared += 1
            assert bool(chk["simple"][i]) == lc.simple
            assert bool(chk["has_mult"][i]) == (lc.multipliers is not None)
            if lc.multipliers is not None:
                # eigenvalues of the same saltation-corrected half-period map, built
                # two ways: rel 1e-7 (as tests/test_sweep.py)
                assert chk["max_mult"][i] == pytest.approx(np.max(lc.multipliers), rel=1e-7,
                                                           abs=1e-12)
                assert bool(chk["stable"][i]) == lc.orbitally_stable
    assert compared >= 20


def test_batch_of_generic_loops():
    """Loops that are not castors: G = K/((p + 1)(p + 2)(p + 3)) for a few gains K.
    One crossing each (3.26 rad/s, near the first-harmonic estimate sqrt(11)), as
    locus_crossings finds it (tolerances as above).  F is linear in K, so the crossing
    frequency does not depend on K: a physical identity the three loops must share."""
    systems = [tf_relay_system([k], [1, 6, 11, 6]) for k in (0.5, 1.0, 2.0)]
    batch = ModalBatch(systems)
    assert batch.ok.all()
    cr = batch_crossings(batch, [0, 1, 2], (0.05, 2.0))
    chk = batch_checks(batch, cr.point, cr.omega)
    assert chk["amp_states"].shape == (cr.point.size, 0)
    for p, rs in enumerate(systems):
        ref = locus_crossings(rs, (0.05, 2.0))
        sel = np.flatnonzero(cr.point == p)
        assert len(ref) == sel.size >= 1
        np.testing.assert_allclose(cr.omega[sel], [c.omega for c in ref], rtol=1e-10)
        assert cr.omega[sel] == pytest.approx(cr.omega[cr.point == 0], rel=1e-10)
        for i, c in zip(sel, ref):
            assert chk["amp_out"][i] == pytest.approx(build_limit_cycle(rs, c).amplitude_output,
                                                      rel=1e-8)


def test_batch_rejects_mixed_state_dimensions():
    with pytest.raises(ValueError, match="same number of states"):
        ModalBatch([paper_case(5).relay_system(), tf_relay_system([1], [1, 1])])


def test_batch_crossings_rejects_ill_conditioned_points():
    """Case 1 has a Jordan block at 0 (defective A): no modal form, so no batch."""
    batch = ModalBatch([paper_case(1).relay_system(), paper_case(5).relay_system()])
    assert not batch.ok[0] and batch.ok[1]
    with pytest.raises(ValueError, match="use locus_crossings"):
        batch_crossings(batch, [0, 1], BAND)
