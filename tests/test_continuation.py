"""Continuation of cycles and Filippov orbits (``relay.continuation``), bifurcations, the
CLI ``continue`` and the diagram object.

Every number is checked against an independent computation at the same parameter value:
``predict`` (its own orbit search from the Tsypkin candidates), a Newton solve of the
exact return map from a perturbed start, the crossing search of ``locus_crossings``, or the
exact locus evaluated by matrix exponentials.
"""
from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
import scipy.linalg as sla

from castor_tsypkin import paper_case, predict, tf_relay_system
from castor_tsypkin.relay import orbits as O
from castor_tsypkin.relay.continuation import BifurcationDiagram, continue_family
from castor_tsypkin.relay.crossings import locus_crossings
from castor_tsypkin.relay.cycles import build_limit_cycles
from castor_tsypkin.relay.filippov import FilippovFlow
from castor_tsypkin.studies.continuation import continuation

#: agreement of a traced point with a pointwise solve.  Both solve the same exact
#: equations to ~1e-12 relative (Newton residuals), so 1e-8 leaves four orders for the
#: conditioning of the unstable orbits (multipliers up to ~10)
RTOL = 1e-8


@pytest.fixture(scope="module")
def case5():
    # v = 20 m/s is case 5 itself: every branch through it has a point exactly there
    return continuation(paper_case(5), "v", (5.0, 45.0), values=(20.0,))


def _castor(v):
    return replace(paper_case(5), v=float(v))


def _orbits_of(pred):
    out = []
    for lc in pred.limit_cycles:
        for o in (lc.sliding_orbit, lc.unstable_sliding_orbit):
            if o is not None:
                out.append(o)
    return out


def test_asymmetric_branch_at_v20_is_predicts_orbit(case5):
    asym = [p for b in case5.branches if b.kind == "asymmetric_orbit" for p in b.points
            if p.value == 20.0]
    assert asym, "no asymmetric branch passes v = 20 m/s"
    orb = predict(paper_case(5)).limit_cycles[-1].sliding_orbit
    assert not orb.symmetric
    # the README and the Fig. 10 table: 7.3078 Hz, 3.796 deg
    assert round(orb.frequency_hz, 4) == 7.3078
    amp = np.degrees(orb.amplitude("theta"))
    assert round(amp, 3) == 3.796
    best = min(asym, key=lambda p: abs(p.frequency_hz - orb.frequency_hz))
    assert best.frequency_hz == pytest.approx(orb.frequency_hz, rel=RTOL)
    assert best.amplitude_deg == pytest.approx(amp, rel=RTOL)
    assert best.mean_deg == pytest.approx(np.degrees(orb.mean("theta")), rel=RTOL)
    assert best.sliding_percent == pytest.approx(orb.sliding_percent, rel=RTOL)
    assert best.stable and orb.orbitally_stable


def _pointwise(point, kind):
    """An independent solve at ``point.value``: predict's cycles and orbits, or a Newton
    solve of the exact return map started 1e-4 (relative) off the traced state."""
    pred = predict(_castor(point.value))
    if kind == "symmetric_cycle":
        return [(lc.frequency_hz, np.degrees(lc.state_amplitude("theta")))
                for lc in pred.limit_cycles]
    cands = [(o.frequency_hz, np.degrees(o.amplitude("theta"))) for o in _orbits_of(pred)]
    rs = _castor(point.value).relay_system()
    flow = FilippovFlow(rs)
    rng = np.random.default_rng(7)
    x = point.u * (1 + 1e-4 * rng.standard_normal(point.u.size))
    x = x + rs.C * (point.level - rs.C @ x) / (rs.C @ rs.C)
    xs, J, segs, it, res = O._newton(flow, rs, x, point.level, kind == "symmetric_orbit",
                                     4 * point.period_s, 40, point.mode)
    orb = O._build(flow, rs, xs, point.level, kind == "symmetric_orbit", J, segs, it, res)
    cands.append((orb.frequency_hz, np.degrees(orb.amplitude("theta"))))
    return cands


def test_twenty_random_points_equal_pointwise_solves(case5):
    pts = [(b.kind, p) for b in case5.branches for p in b.points]
    rng = np.random.default_rng(2026)
    picks = rng.choice(len(pts), size=20, replace=False)
    for i in picks:
        kind, p = pts[int(i)]
        cands = _pointwise(p, kind)
        ok = [abs(f / p.frequency_hz - 1) <= RTOL and abs(a / p.amplitude_deg - 1) <= RTOL
              for f, a in cands]
        assert any(ok), (kind, p.value, p.frequency_hz, p.amplitude_deg, cands)


def _pitchfork(case5):
    pf = [b for b in case5.of_type("pitchfork") if 20 < b.value < 40
          and case5.branches[b.branch].kind == "symmetric_orbit"]
    assert len(pf) == 1, [(b.value, b.frequency_hz) for b in case5.of_type("pitchfork")]
    return pf[0]


def _symmetric_near(case5, bif, v):
    """The symmetric orbit at ``v``, by Newton from the branch point nearest ``v``."""
    br = case5.branches[bif.branch]
    p = min(br.points, key=lambda q: abs(q.value - v))
    rs = _castor(v).relay_system()
    flow = FilippovFlow(rs)
    x = p.u + rs.C * (p.level - rs.C @ p.u) / (rs.C @ rs.C)
    xs, J, segs, it, res = O._newton(flow, rs, x, p.level, True, 4 * p.period_s, 40, p.mode)
    return O._build(flow, rs, xs, p.level, True, J, segs, it, res)


def test_pitchfork_confirmed_independently(case5):
    bif = _pitchfork(case5)
    lam = {}
    for side in (-1, 1):
        v = bif.value + side * 1e-3
        orb = _symmetric_near(case5, bif, v)
        ev = orb.return_eigenvalues
        real = ev[np.abs(ev.imag) < 1e-12]
        # the half-period multiplier nearest -1 (the symmetry-breaking one)
        lam[side] = float(real[np.argmin(np.abs(real.real + 1))].real)
    # on opposite sides of -1, each within ~1e-3 |d lambda/dv| of it
    assert (lam[-1] + 1) * (lam[1] + 1) < 0, lam
    assert max(abs(lam[-1] + 1), abs(lam[1] + 1)) < 1e-2
    # the asymmetric pair exists below the pitchfork and not above it: predict (its own
    # search from the Tsypkin candidate, following the escape from the unstable orbit)
    sides = {}
    for side in (-1, 1):
        pred = predict(_castor(bif.value + side * 1e-3))
        orb = pred.limit_cycles[-1].sliding_orbit
        sides[side] = orb
    below, above = sides[-1], sides[1]
    assert not below.symmetric and abs(below.mean("theta")) > 0
    assert below.frequency_hz == pytest.approx(bif.frequency_hz, rel=1e-3)
    # above: the motion settles on the symmetric orbit, which is stable there
    assert above.symmetric and above.orbitally_stable
    # and Newton on the full-period map, started off the symmetric orbit along the
    # critical eigenvector (by 1e-3 of its size, about the asymmetry of the orbit 1e-3
    # below), comes back to the symmetric orbit: no asymmetric fixed point nearby
    rs = _castor(bif.value + 1e-3).relay_system()
    flow = FilippovFlow(rs)
    sym = _symmetric_near(case5, bif, bif.value + 1e-3)
    ev, V = np.linalg.eig(sym.return_jacobian)
    vec = np.real(V[:, np.argmin(np.abs(ev + 1))])
    for sgn in (1, -1):
        x0 = sym.x_section + sgn * 1e-3 * np.abs(sym.x_section).max() * vec / np.abs(vec).max()
        x0 = x0 + rs.C * (sym.section_level - rs.C @ x0) / (rs.C @ rs.C)
        xs, J, segs, it, res = O._newton(flow, rs, x0, sym.section_level, False,
                                         4 * sym.period_s, 60, 1)
        full = O._build(flow, rs, xs, sym.section_level, False, J, segs, it, res)
        assert abs(full.mean("theta")) < 1e-9 * full.amplitude("theta")


def test_beyond_each_grazing_point_the_cycle_slides(case5):
    gr = case5.of_type("grazing_sliding")
    assert gr, "case 5 has grazing points (the low-frequency cycles start to slide)"
    span = 40.0
    for b in gr:
        verdict = {}
        for side in (-1, 1):
            v = b.value + side * 0.01 * span
            rs = _castor(v).relay_system()
            cycles = build_limit_cycles(rs, locus_crossings(rs, (1, 40)))
            lc = min(cycles, key=lambda c: abs(c.frequency_hz - b.frequency_hz))
            # the crossing frequencies do not depend on v (the castor is undamped)
            assert lc.frequency_hz == pytest.approx(b.frequency_hz, rel=1e-9)
            verdict[side] = lc.sliding_at_switch
        # on one side the cycle slides at the switch (no simple cycle on that branch),
        # on the other it does not
        assert verdict[-1] != verdict[1], (b.value, verdict)


def _expm_locus_im(rs, w):
    """Im F by the closed form -(pi/4) C M B with M = (I + e^{Ah})^-1 int_0^h e^{As} ds,
    from one exponential of the augmented matrix (not the modal tanh sums)."""
    n = rs.n_states
    h = np.pi / w
    Maug = np.zeros((n + 1, n + 1))
    Maug[:n, :n] = rs.A
    Maug[:n, n] = rs.B
    E = sla.expm(Maug * h)
    M = np.linalg.solve(np.eye(n) + E[:n, :n], E[:n, n])
    return -(np.pi / 4) * float(rs.C @ M)


def test_astrom_lag_in_hysteresis_equals_the_locus_cycles():
    rs = tf_relay_system("1", "1 3 3 1")
    d = continuation(rs, "hysteresis", (0.0, 0.3))
    assert [b.kind for b in d.branches] == ["symmetric_cycle"]
    pts = d.branches[0].points
    assert pts[0].value == 0.0 and pts[-1].value == 0.3
    for p in pts:
        eps = p.value
        w = 2 * np.pi * p.frequency_hz
        # condition (45) with hysteresis, closed form, to rounding of the exponential
        assert _expm_locus_im(rs, w) == pytest.approx(-np.pi * eps / 4, abs=1e-12)
        lc = locus_crossings(rs.with_relay(hysteresis=eps), (0.01, 2))
        assert len(lc) == 1
        assert p.frequency_hz == pytest.approx(lc[0].frequency_hz, rel=RTOL)
        cyc = build_limit_cycles(rs.with_relay(hysteresis=eps), lc)[0]
        assert p.amplitude_output == pytest.approx(cyc.amplitude_output, rel=RTOL)
        assert p.stable == bool(cyc.orbitally_stable)
        assert p.amplitude_deg is None and p.mean_deg is None
    # eps = 0: the classical answer of Astrom's relay test, omega = sqrt(3) (180 deg phase)
    assert pts[0].frequency_hz == pytest.approx(np.sqrt(3) / (2 * np.pi), rel=0.1)


def test_diagram_json_keys_and_plot(case5):
    d = case5.to_dict()
    json.dumps(d)
    assert {"branches", "bifurcations"} <= set(d)
    for b in d["branches"]:
        assert set(b) >= {"kind", "points"}
        for p in b["points"]:
            assert set(p) == {"value", "frequency_hz", "amplitude_output", "amplitude_deg",
                              "mean_deg", "sliding_percent", "multipliers", "stable"}
    for b in d["bifurcations"]:
        assert set(b) >= {"type", "value", "branch", "frequency_hz", "amplitude_deg"}
        assert 0 <= b["branch"] < len(d["branches"])
    assert "pitchfork" in str(case5)
    assert "<table>" in case5._repr_html_()
    out = case5.plot(sliding=True)
    assert len(out.axes) == 3
    styles = {ln.get_linestyle() for ln in out.artists["lines"]}
    assert styles == {"-", "--"}           # stable and unstable branches both drawn
    # every bifurcation marked in the amplitude and in the frequency panel
    n_amp = sum(b["amplitude_deg"] is not None for b in d["bifurcations"])
    assert n_amp == len(d["bifurcations"])
    assert len(out.artists["markers"]) == n_amp + len(d["bifurcations"])


def test_cli_continue_json(run_cli):
    status, out, err = run_cli(["continue", "--tf", "1", "1 3 3 1", "--param", "hysteresis",
                                "0:0.1", "--steps", "10", "--json"])
    assert status == 0, err
    d = json.loads(out)
    assert d["branches"][0]["kind"] == "symmetric_cycle"
    assert d["branches"][0]["points"][-1]["value"] == 0.1


@pytest.mark.parametrize("argv, text", [
    (["--case", "5", "--param", "speed", "5:45"], "unknown parameter 'speed'"),
    (["--case", "5", "--param", "v", "5:5"], "different finite numbers"),
    (["--case", "5", "--param", "v", "a:5"], "must be numbers"),
    (["--tf", "1", "1 3 3 1", "--param", "den7", "0:1"], "unknown parameter 'den7'"),
])
def test_cli_bad_input(run_cli, argv, text):
    status, out, err = run_cli(["continue"] + argv)
    assert status == 2
    assert err.startswith("castor-tsypkin: error: ") and text in err
    assert len(err.strip().splitlines()) == 1


def test_tf_coefficient_family():
    # continuing a denominator coefficient: each point is the locus cycle of that loop
    rs = tf_relay_system("1", "1 3 3 1")
    d = continuation(rs, "den3", (1.0, 2.0), steps=10)
    for p in d.branches[0].points[::3]:
        lc = locus_crossings(tf_relay_system("1", [1, 3, 3, p.value]), (0.01, 2))
        assert p.frequency_hz == pytest.approx(lc[0].frequency_hz, rel=RTOL)


def test_generic_family_needs_relay_systems():
    with pytest.raises(TypeError, match="RelaySystem"):
        continue_family(lambda v: 3.0, (0, 1))
    with pytest.raises(ValueError, match="different finite"):
        continue_family(lambda v: tf_relay_system("1", "1 3 3 1"), (1, 1))
    assert BifurcationDiagram.__doc__


def test_beyond_each_fold_no_cycle_on_that_branch():
    # a lightly damped loop whose locus bends back: continued in the hysteresis, its
    # cycle branch turns twice (two crossings of (45) meet and vanish at each fold)
    rs = tf_relay_system("1 0.2 1", "1 1.3 1.6 0.8 0.2")
    d = continuation(rs, "hysteresis", (0.0, 1.0), census=2)
    folds = d.of_type("fold")
    assert len(folds) == 2
    for b in folds:
        pts = d.branches[b.branch].points
        # the side of the fold the branch does not reach (checked against its points)
        near = [p.value for p in pts if abs(p.frequency_hz / b.frequency_hz - 1) < 0.05]
        beyond = 1 if max(near) <= b.value + 1e-9 else -1
        assert min(near) >= b.value - 1e-9 if beyond == -1 else True
        for side, count in ((beyond, 0), (-beyond, 2)):
            eps = b.value + side * 0.01
            cr = locus_crossings(rs.with_relay(hysteresis=eps), (0.001, 10))
            # 1 % of the range from a square-root fold puts the pair ~5 % either side of
            # the fold frequency; the next crossings of this loop are >= 30 % away
            close = [c.frequency_hz for c in cr if abs(c.frequency_hz / b.frequency_hz - 1) < 0.15]
            # beyond the fold: no crossing near it; before it: the pair, one either side
            assert len(close) == count, (b.value, side, [c.frequency_hz for c in cr])
            if count:
                assert min(close) < b.frequency_hz < max(close)


def test_study_verdict_quotes_the_pitchfork(case5):
    from castor_tsypkin.studies.parameter_studies import STUDIES, StudyResult, bifurcation_sentence

    study = next(s for s in STUDIES if s.key == "vi")
    sr = StudyResult(study=study, values=np.array([5.0, 45.0]), prediction={}, simulation={},
                     diagrams={"case 5": case5})
    text = bifurcation_sentence(sr)
    bif = _pitchfork(case5)
    # the symmetric orbit is stable above the pitchfork (predict: stable symmetric orbit
    # at v = 40, the asymmetric pair at v = 20), so the sentence says it becomes stable
    assert f"the symmetric orbit becomes stable at v = {bif.value:.6g} m/s (pitchfork" in text


def test_report_markdown_italics():
    from castor_tsypkin.studies.paper import markdown_to_html

    h = markdown_to_html("# Reproduction of *The Oscillations of a Flexible Castor*\n\n"
                         "Paper: *a claim*, 2*3 and **bold**.")
    assert "<h1>Reproduction of <i>The Oscillations of a Flexible Castor</i></h1>" in h
    assert "<i>a claim</i>" in h and "2*3" in h and "<b>bold</b>" in h
    assert "*The" not in h


def test_design_map_bifurcation_curves(case5):
    from castor_tsypkin import sweep
    from castor_tsypkin.plotting.bifurcation_plot import mark_bifurcation_curves
    from castor_tsypkin.plotting.sweep_plot import sweep_plot
    from castor_tsypkin.studies.design_maps import DesignMap, bifurcation_curves

    # a two-row (k, v) map around case 5 (k = 1e5 N/m is case 5 itself)
    res = sweep(paper_case(5), {"k": [1e5, 2e5], "v": [10.0, 40.0]}, what="predict",
                executor="serial")
    dm = DesignMap("kv", res, "test")
    curves = bifurcation_curves(dm, steps=30, census=1)
    assert curves["row"] == "k" and curves["along"] == "v"
    row = sorted(v for k, v in curves["points"]["pitchfork"] if k == 1e5)
    # the row k = 1e5 is case 5 over v = 10-40 with other steps: the same pitchforks of
    # the wobble orbit as the 5-45 m/s diagram, located to 1e-8 either way
    ref = sorted(b.value for b in case5.of_type("pitchfork") if 10 < b.value < 40
                 and any(p.stable for p in case5.branches[b.branch].points))
    assert len(row) == len(ref) == 2
    assert np.allclose(row, ref, rtol=0, atol=1e-8)
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    sweep_plot(res, ax=ax)
    arts = mark_bifurcation_curves(ax, curves, "k")
    # the first artist is the pitchfork curve, k on the horizontal axis, v vertical
    pts = sorted(curves["points"]["pitchfork"])
    assert np.array_equal(arts[0].get_xdata(), [k for k, _ in pts])
    assert np.array_equal(arts[0].get_ydata(), [v for _, v in pts])
