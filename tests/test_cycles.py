"""Limit cycles built at the locus crossings: exactness, validity flags, stability.

Independent sources used here:
* the exact flow itself (the symmetric solution must close: x(T/2) = -x(0));
* the harmonic sums (42), which must converge to the exact waveform;
* finite differences of the exact half-period map, for the Jacobian formula;
* a physical identity of the undamped castor (time-reversal symmetry): the crossing
  frequencies and theta amplitudes do not depend on v;
* closed forms for the first-order plant with hysteresis.
"""
from __future__ import annotations

import json

import numpy as np
import pytest

from castor_tsypkin.analysis import predict
from castor_tsypkin.castor import paper_case
from castor_tsypkin.relay import tf_relay_system
from castor_tsypkin.relay.crossings import LocusCrossing, locus_crossings
from castor_tsypkin.relay.cycles import (
    affine_flow,
    build_limit_cycle,
    exact_waveform,
    half_period_jacobian,
    half_period_map,
    harmonic_waveform,
)
from castor_tsypkin.relay.locus import exact_locus, switching_bound

CASES = range(1, 26)


@pytest.fixture(scope="module")
def predictions():
    return {n: predict(paper_case(n), sliding_orbits=False) for n in CASES}


@pytest.mark.parametrize("n", CASES)
def test_every_crossing_closes_exactly(n, predictions):
    """x(T/2) = -x(0) and y(0) = 0 for the exact symmetric solution at each crossing."""
    pred = predictions[n]
    rs = pred.system
    assert pred.limit_cycles, "every paper case has at least one crossing in 1-40 Hz"
    for lc in pred.limit_cycles:
        h = np.pi / lc.omega
        xh = affine_flow(rs.A, -rs.B, lc.x0, h)
        scale = np.max(np.abs(lc.x0))
        # closure is a linear solve of a well-conditioned system: rounding level
        assert np.max(np.abs(xh + lc.x0)) < 1e-10 * scale
        # switching condition: y(0) = 0 to the 1e-12 relative omega refinement times
        # |dy0/domega| * omega, which is O(|y|max): allow 1e-9 of the output amplitude
        assert abs(rs.C @ lc.x0) < 1e-9 * lc.amplitude_output
        # and the crossing satisfies (45) with the corrected lambda of (46)
        assert lc.re_F < switching_bound(rs, lc.omega)


def test_case5_headline_numbers(predictions):
    """Case 5: the 8.7475 Hz cycle (notes), 2.4 deg (paper theory column: 2.5 deg at its
    truncated 8.7 Hz), and sliding starts at the switch (the paper simulates 50 % sliding)."""
    lc = [c for c in predictions[5].limit_cycles if abs(c.frequency_hz - 8.75) < 0.1][0]
    assert lc.frequency_hz == pytest.approx(8.7475, abs=5e-5)  # notes give 4 decimals
    # the paper's 2.5 deg is rounded to 0.1 deg and came from truncated sums: 0.1 deg
    assert np.degrees(lc.state_amplitude("theta")) == pytest.approx(2.5, abs=0.1)
    assert lc.sliding_at_switch and not lc.simple and lc.switch_margin < 0
    assert lc.multipliers is None and lc.orbitally_stable is None


def test_undamped_castor_cycles_do_not_depend_on_speed(predictions):
    """Time-reversal identity: for the undamped model the periodic response to an odd
    square wave is odd about the switch, so theta(0) = delta(0) = 0 and y(0) = 0 reduces
    to t' theta'(0) = delta'(0), independent of v.  Cases 11, 5, 12, 13 differ only in v."""
    ref = predictions[5]
    for n in (11, 12, 13):
        other = predictions[n]
        fa = [c.frequency_hz for c in ref.limit_cycles]
        fb = [c.frequency_hz for c in other.limit_cycles]
        assert fb == pytest.approx(fa, rel=1e-10)  # both refined to 1e-12 in omega
        for a, b in zip(ref.limit_cycles, other.limit_cycles):
            assert b.state_amplitude("theta") == pytest.approx(a.state_amplitude("theta"),
                                                               rel=1e-8)
            assert abs(a.x0[0]) < 1e-10 * np.max(np.abs(a.x0))
            assert abs(a.x0[2]) < 1e-10 * np.max(np.abs(a.x0))
    # ... but the sliding test (32) does depend on v
    assert ref.limit_cycles[-1].switch_margin != pytest.approx(
        predictions[13].limit_cycles[-1].switch_margin, rel=1e-3)


@pytest.mark.parametrize("n", [1, 5, 19])
def test_harmonic_waveforms_converge_to_exact(n):
    """theta has relative degree 2 in G, so the sums (42) converge like 1/N^2; y = sigma
    has relative degree 1 and converges like 1/N away from the jumps."""
    rs = paper_case(n).relay_system()
    lc = build_limit_cycle(rs, locus_crossings(rs)[-1])
    ex = exact_waveform(rs, lc.omega, 257)
    errs = []
    for N in (25, 100, 400):
        hw = harmonic_waveform(rs, lc.omega, N, 257)
        errs.append(np.max(np.abs(hw.x[:, 0] - ex.x[:, 0])) / np.max(np.abs(ex.x[:, 0])))
    # each 4x in N should cut the error ~16x; demand at least 8x (pre-asymptotic slack)
    assert errs[1] < errs[0] / 8 and errs[2] < errs[1] / 8
    assert errs[2] < 1e-4


def _simple_cycles(n):
    rs = paper_case(n).relay_system()
    cyc = [build_limit_cycle(rs, c) for c in locus_crossings(rs)]
    return rs, [c for c in cyc if c.multipliers is not None]


@pytest.mark.parametrize("n", [5, 19, 1])
def test_jacobian_formula_matches_finite_differences(n):
    """W = (I - v C/(C v)) e^{Ah} against central differences of the exact map, on
    directions inside the section y = 0 (the map is only defined there)."""
    rs, cyc = _simple_cycles(n)
    assert cyc
    lc = cyc[-1]
    h = np.pi / lc.omega
    W = half_period_jacobian(rs, lc.omega)
    x0 = lc.x0
    e = 1e-7 * np.max(np.abs(x0))
    rng = np.random.default_rng(n)
    for _ in range(3):
        dx = rng.standard_normal(rs.n_states)
        dx -= rs.C * (rs.C @ dx) / (rs.C @ rs.C)
        dx *= e / np.max(np.abs(dx))
        xp, _ = half_period_map(rs, x0 + dx, h)
        xm, _ = half_period_map(rs, x0 - dx, h)
        fd = (xp - xm) / 2
        an = -W @ dx
        # central differences: truncation O(kappa e^2) and rounding ~1e-15/e = 1e-8.
        # Near grazing (small switch margin, case 19's 3.83 Hz cycle has +0.22) the
        # switching time is very curved: measured kappa ~ 1e5 relative, so at e = 1e-7
        # the truncation is ~1e-9; 1e-5 of |W| |dx| leaves a wide margin for both
        tol = 1e-5 * np.linalg.norm(W, 2) * np.linalg.norm(dx)
        assert np.linalg.norm(fd - an) < tol
        # and the fixed point itself closes
    xm0, th = half_period_map(rs, x0, h)
    assert np.max(np.abs(xm0 - x0)) < 1e-10 * np.max(np.abs(x0))
    assert th == pytest.approx(h, rel=1e-12)


def test_flags_true_and_false():
    """Each validity flag is exercised both ways."""
    rs = paper_case(5).relay_system()
    cyc = {round(c.frequency_hz, 1): c for c in
           (build_limit_cycle(rs, x) for x in locus_crossings(rs))}
    slide, plain = cyc[8.7], cyc[2.9]
    assert slide.sliding_at_switch and not slide.simple
    assert plain.simple and not plain.sliding_at_switch and plain.switch_margin > 0
    assert plain.switch_direction_ok and plain.orbitally_stable is False
    # orbitally stable: the third-order lag 1/(p+1)^3 under a relay (classic stable cycle)
    lag = tf_relay_system([1], [1, 3, 3, 1])
    (c,) = [build_limit_cycle(lag, x) for x in locus_crossings(lag, (0.01, 2))]
    assert c.simple and c.orbitally_stable is True and np.max(c.multipliers) < 1
    # wrong switch direction: a root of Im F with Re F above lambda (not a crossing of
    # (45), so locus_crossings drops it; built by hand it must be flagged)
    w = 2 * np.pi * np.geomspace(0.01, 2, 4000)
    F, _ = exact_locus(lag, w)
    idx = np.flatnonzero(np.sign(F.imag[:-1]) != np.sign(F.imag[1:]))
    bad = [i for i in idx if F.real[i] > switching_bound(lag, w[i])]
    if bad:
        i = bad[0]
        cr = LocusCrossing(w[i], w[i] / 2 / np.pi, 2 * np.pi / w[i], F.real[i],
                           float(switching_bound(lag, w[i])), False, 0.0, False, "exact")
        assert not build_limit_cycle(lag, cr).switch_direction_ok
    else:  # construct one: the mirror of a valid cycle has the direction reversed
        cr = LocusCrossing(c.omega, c.frequency_hz, c.period_s, c.re_F, c.crossing.bound,
                           True, 0.0, True, "exact")
        lc = build_limit_cycle(lag.with_relay(relay_height=1.0), cr)
        lc_neg = build_limit_cycle(
            tf_relay_system([-1], [1, 3, 3, 1]), cr)
        assert lc.switch_direction_ok and not lc_neg.switch_direction_ok


def test_first_order_hysteresis_cycle_closed_form():
    """K/(Tp+1) with hysteresis: T0 = 2T ln((Kd+eps)/(Kd-eps)), amplitude eps, and the
    single multiplier is exp(-T0/T) ... for a 1-state loop there is no nontrivial one."""
    K, T, d, eps = 2.0, 0.5, 1.5, 0.4
    rs = tf_relay_system([K / T], [1, 1 / T], relay_height=d, hysteresis=eps)
    (cr,) = locus_crossings(rs, (0.01, 100))
    T0 = 2 * T * np.log((K * d + eps) / (K * d - eps))
    assert cr.period_s == pytest.approx(T0, rel=1e-10)
    lc = build_limit_cycle(rs, cr)
    # y peaks at the switching threshold: amplitude eps exactly (exponential relaxation)
    assert lc.amplitude_output == pytest.approx(eps, rel=1e-9)
    assert lc.simple and lc.multipliers is not None and lc.multipliers.size == 0


def test_relay_height_scales_amplitudes_not_frequencies():
    rs = paper_case(19).relay_system()
    a = [build_limit_cycle(rs, c) for c in locus_crossings(rs)]
    b = [build_limit_cycle(rs.with_relay(relay_height=3.0), c)
         for c in locus_crossings(rs.with_relay(relay_height=3.0))]
    assert [x.frequency_hz for x in b] == pytest.approx([x.frequency_hz for x in a], rel=1e-10)
    for x, y in zip(a, b):
        assert y.state_amplitudes == pytest.approx(3 * x.state_amplitudes, rel=1e-9)
        if x.multipliers is not None:  # the map is homogeneous: same multipliers
            assert y.multipliers == pytest.approx(x.multipliers, rel=1e-7)


def test_truncated_prediction_uses_harmonic_sums():
    """With N harmonics the cycle is the paper's: x0 and amplitudes from the sums (42)."""
    rs = paper_case(5).relay_system()
    (cr,) = [c for c in locus_crossings(rs, harmonics=3) if c.frequency_hz > 8]
    assert cr.frequency_hz == pytest.approx(8.15, abs=0.01)  # notes: ~8.15 Hz with N = 3
    lc = build_limit_cycle(rs, cr)
    hw = harmonic_waveform(rs, cr.omega, 3, 4001)
    assert lc.state_amplitude("theta") == pytest.approx(np.max(np.abs(hw.x[:, 0])), rel=1e-3)


def test_predict_cli_json_contract(run_cli):
    status, out, err = run_cli(["predict", "--case", "5", "--json", "--no-sliding-orbits"])
    assert status == 0, err
    d = json.loads(out)
    assert d["case"] == 5 and d["harmonics"] == "exact" and d["band_hz"] == [1.0, 40.0]
    keys = {"frequency_hz", "omega_rad_s", "period_s", "re_F", "amplitude_output",
            "amplitude_deg", "delta_amplitude_m", "tsypkin_stable", "simple",
            "sliding_at_switch", "switch_margin", "multipliers", "orbitally_stable",
            "sliding_orbit", "unstable_sliding_orbit"}
    assert d["limit_cycles"] and all(keys <= set(c) for c in d["limit_cycles"])
    f = [c["frequency_hz"] for c in d["limit_cycles"]]
    assert f == sorted(f)
    top = d["limit_cycles"][-1]
    assert top["frequency_hz"] == pytest.approx(8.7475, abs=5e-5)
    assert top["multipliers"] is None and top["sliding_at_switch"] is True


def test_predict_cli_tf_and_table(run_cli):
    status, out, err = run_cli(["predict", "--tf", "1", "1 3 3 1", "--no-sliding-orbits"])
    assert status == 0, err
    assert "limit cycle" in out and "0.27" in out
    status, out, err = run_cli(["predict", "--tf", "1", "1 3 3 1", "--json",
                                "--no-sliding-orbits"])
    d = json.loads(out)
    assert d["case"] is None
    (c,) = d["limit_cycles"]
    assert c["amplitude_deg"] is None and c["orbitally_stable"] is True


@pytest.mark.parametrize("argv", [
    ["predict", "--case", "26"],
    ["predict", "--case", "5", "--fmin", "5", "--fmax", "2"],
    ["predict", "--case", "5", "--fmin", "-1"],
    ["predict", "--case", "5", "--harmonics", "0"],
    ["predict", "--case", "5", "--harmonics", "2.5"],
    ["predict", "--tf", "1 2", "1 1"],
    ["predict", "--tf", "1", "0 0"],
    ["predict", "--tf", "x", "1 1"],
    ["predict", "--tf", "1", "1 1", "--relay-height", "0"],
    ["predict", "--tf", "1", "1 1", "--hysteresis", "-0.1"],
])
def test_predict_cli_bad_input(run_cli, argv):
    status, out, err = run_cli(argv)
    assert status == 2
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in err and "error" in lines[0]


def test_cycle_and_prediction_plots_return_artists(tmp_path):
    pred = predict(paper_case(5), sliding_orbits=False)
    art = pred.plot()
    assert art.artists["crossings"] is not None and art.ax.get_xlabel()
    lc = pred.limit_cycles[-1]
    out = lc.plot(compare_harmonics=3)
    # exact theta and its N = 3 harmonic sum, on a time axis in ms
    assert len(out.artists["lines"]) == 2 and "ms" in out.ax.get_xlabel()
    y_exact = out.artists["lines"][0].get_ydata()
    assert np.max(np.abs(y_exact)) == pytest.approx(np.degrees(lc.state_amplitude("theta")),
                                                     rel=1e-3)  # 801 samples vs refined max
    out.figure.savefig(tmp_path / "cycle.png")
    assert (tmp_path / "cycle.png").stat().st_size > 10_000


def test_prediction_report_is_readable():
    text = str(predict(paper_case(5)))
    lines = text.splitlines()
    assert lines[0].startswith("Prediction for case 5") and "8 limit cycle" in lines[0]
    assert any("8.7475" in ln and "sliding" in ln for ln in lines)
    assert "asymmetric" in text  # the settled orbit of the wobble cycle is asymmetric


def test_predict_cli_plot_writes_png(run_cli, tmp_path):
    out = tmp_path / "cycles.png"
    status, _, err = run_cli(["predict", "--case", "13", "--no-sliding-orbits", "--plot", out])
    assert status == 0, err
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 20_000
