"""The attractor census of ``predict`` (castor_tsypkin.relay.census).

Independent references:
* the event-exact simulator run from the paper's small start (1e-5 in theta and delta)
  for 40 s, a second method (time stepping, no Newton, no census);
* closed forms: the sliding eigenvalues are the zeros of G; the period of the
  undamped relay loop y'' + w0^2 y = -K d sgn(y) is (4/w0) arccos(K d/(K d + w0^2 A));
* the CLI's JSON, checked against the Python result.
"""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from castor_tsypkin import paper_case, predict, simulate, tf_relay_system
from castor_tsypkin.relay.census import (
    KINDS,
    follow_flow,
    neutral_family,
    sliding_eigenvalues,
    unstable_directions,
)
from castor_tsypkin.relay.filippov import FilippovFlow

#: the attractor JSON keys the issue names (a contract)
KEYS = {"kind", "frequency_hz", "period_s", "amplitude_output", "amplitude_deg", "mean_deg",
        "delta_amplitude_m", "sliding_percent", "switches_per_period", "multipliers",
        "lyapunov_exponent", "reached_from"}


@pytest.fixture(scope="module")
def sims():
    """40 s simulations of the 25 paper cases from the small start (the reference)."""
    return {}


def _sim(sims, n):
    if n not in sims:
        sims[n] = simulate(paper_case(n), initial="small", duration=40.0)
    return sims[n]


@pytest.mark.parametrize("n", range(1, 26))
def test_the_simulated_attractor_of_every_paper_case_is_in_the_census(n, sims):
    """The attractor a 40 s simulation from the small start reaches is listed: periodic
    ones to 1e-6 in frequency and theta amplitude (the simulation's periodicity test is
    1e-6 and both are exact to rounding), the non-periodic case 15 by kind with its
    dominant frequency within 1 % and envelope within 2 % (the run's window sees a
    finite piece of the motion), and the diverging cases 16, 18 as divergence."""
    sim = _sim(sims, n)
    atts = predict(paper_case(n)).attractors
    assert atts and all(a.kind in KINDS for a in atts)
    if sim.status == "diverged":
        assert n in (16, 18)
        assert any(a.kind == "divergence" for a in atts)
        return
    st = sim.steady
    if n == 15:
        assert not st.periodic
        hit = [a for a in atts if a.kind in ("quasi_periodic", "chaotic")
               and abs(a.frequency_hz / st.frequency_hz - 1) <= 0.01
               and abs(a.amplitude_deg / st.amplitude_deg - 1) <= 0.02]
        assert hit and hit[0].multipliers is None and hit[0].lyapunov_exponent is not None
        return
    assert st.periodic
    hit = [a for a in atts if a.periodic
           and abs(a.frequency_hz / st.frequency_hz - 1) <= 1e-6
           and abs(a.amplitude_deg / st.amplitude_deg - 1) <= 1e-6]
    assert hit, [a.summary() for a in atts]
    a = hit[0]
    assert max(a.multipliers) < 1.0
    # sliding share and mode changes per period: the simulation counts them over whole
    # periods of the same orbit (the mean to 1e-6 of the amplitude, mirror images equal)
    assert a.sliding_percent == pytest.approx(st.sliding_percent, rel=1e-5, abs=1e-6)
    assert a.switches_per_period == st.switches_per_period
    assert abs(abs(a.mean_deg) - abs(st.mean_deg)) <= 1e-6 * st.amplitude_deg


def test_case_14_is_a_periodic_multi_loop_orbit(sims):
    """Case 14: every Tsypkin cycle is unstable; the motion settles on a 56-switch,
    1.634 s orbit (the 40 s simulation's steady state)."""
    st = _sim(sims, 14).steady
    a = [a for a in predict(paper_case(14)).attractors if a.kind == "multi_loop"]
    assert len(a) == 1
    a = a[0]
    assert a.period_s == pytest.approx(st.period_s, rel=1e-6)
    assert a.period_s == pytest.approx(1.634, abs=5e-4)      # the 1.634 s
    assert a.switches_per_period == 56 == st.switches_per_period
    assert a.amplitude_deg == pytest.approx(9.01, abs=5e-3)
    assert a.sliding_percent == pytest.approx(29.0, abs=0.1)
    assert a.loops > 1 and max(a.multipliers) < 1


def test_case_15_is_non_periodic_with_a_lyapunov_exponent():
    """Case 15: never periodic; kind decided by the exponent against three standard
    errors; 13.2 Hz and 9.67 deg (the issue's simulated values)."""
    a = [a for a in predict(paper_case(15)).attractors if a.kind in ("quasi_periodic",
                                                                     "chaotic")]
    assert len(a) == 1
    a = a[0]
    assert a.frequency_hz == pytest.approx(13.2, rel=0.01)
    assert a.amplitude_deg == pytest.approx(9.67, rel=0.02)
    lam, se = a.lyapunov_exponent, a.lyapunov_confidence
    assert np.isfinite(lam) and se > 0
    assert (a.kind == "chaotic") == (lam > 3 * se)
    d = a.to_dict()
    assert d["multipliers"] is None and d["kind"] in ("quasi_periodic", "chaotic")


PK = ([1, -2, 1], [1, 3.5, 627.5, 625])     # (s-1)^2 / ((s^2+2.5s+625)(s+1)), d = 1


def test_sliding_eigenvalues_are_the_zeros_of_the_loop():
    """Closed form: the sliding dynamics on y = 0 have the zeros of G as eigenvalues."""
    rs = tf_relay_system(*PK)
    assert np.allclose(np.sort_complex(sliding_eigenvalues(rs)), [1, 1], atol=1e-6)
    rs = tf_relay_system([1, 5, 6], [1, 3, 3, 1])             # zeros -2, -3
    assert np.allclose(np.sort(sliding_eigenvalues(rs).real), [-3, -2], atol=1e-9)


def test_piiroinen_kuznetsov_reports_the_stable_orbit_from_all_13_crossings():
    """The nosnoc example: the T = 5.961837 s orbit is reached from every crossing, none
    is "rest" (the sliding dynamics have eigenvalues {1, 1}), and a 60 s simulation from
    the 0.99397 Hz candidate (which once said "slides towards rest") settles on it."""
    pred = predict(tf_relay_system(*PK), band_hz=None)
    assert len(pred.limit_cycles) == 13
    assert not any(a.kind == "rest" for a in pred.attractors)
    hit = [a for a in pred.attractors if a.periodic
           and abs(a.period_s - 5.961837) <= 5e-7]
    assert len(hit) == 1
    assert sorted(hit[0].reached_from) == sorted(lc.frequency_hz for lc in pred.limit_cycles)
    assert not any("towards rest" in n for lc in pred.limit_cycles for n in lc.notes)
    lc = min(pred.limit_cycles, key=lambda c: abs(c.frequency_hz - 0.99397))
    st = simulate(pred.system, initial=lc.x0, duration=60.0).steady
    assert st.periodic and st.period_s == pytest.approx(hit[0].period_s, rel=1e-6)


def test_rest_only_where_sliding_is_stable():
    """G = (s+2)/((s+1)(s+3)): the sliding dynamics have the eigenvalue -2 (the zero), and
    the followed flow is "rest"; a 20 s simulation ends within 1e-6 of the origin.  The
    Piiroinen-Kuznetsov loop (zeros {1, 1}) started in sliding is not "rest"."""
    rs = tf_relay_system([1, 2], [1, 4, 3])
    assert np.allclose(sliding_eigenvalues(rs), [-2.0])
    flow = FilippovFlow(rs)
    x = np.array([1.0, -0.5])
    kind, _ = follow_flow(flow, rs, x, flow.initial_mode(x), 1.0)
    assert kind == "rest"
    sim = simulate(rs, initial=x, duration=20.0)
    assert np.abs(sim.x[-1]).max() < 1e-6
    rs = tf_relay_system(*PK)
    flow = FilippovFlow(rs)
    x = np.linalg.lstsq(np.vstack([rs.C, rs.C @ rs.A, rs.C @ rs.A @ rs.A]),
                        [0.0, 0.0, 1e-3], rcond=None)[0]        # on y = 0, y' = 0
    kind, res = follow_flow(flow, rs, x, 0, 1.0)
    assert kind != "rest"


def test_undamped_loop_reports_one_neutral_family():
    """11/(s^2+1): one neutral_family entry from 1/(2 pi) Hz up; the closed-form period
    (4/w0) arccos(K d/(K d + w0^2 A)) is checked against a simulation from y = A."""
    rs = tf_relay_system([11], [1, 0, 1])
    pred = predict(rs, band_hz=None)
    fam = [a for a in pred.attractors if a.kind == "neutral_family"]
    assert len(fam) == 1 and len(pred.attractors) == 1
    lo, hi = fam[0].frequency_range_hz
    assert lo == pytest.approx(1 / (2 * np.pi), rel=1e-12) and hi is None
    assert neutral_family(tf_relay_system([1], [1, 0.1, 1])) is None      # damped
    # K d < 0: a family too, below w0 (tests/test_neutral_family.py checks it against its
    # closed form and a simulation); the closed form above is for K d > 0 only
    assert neutral_family(tf_relay_system([-11], [1, 0, 1])).frequency_range_hz == [
        pytest.approx(1 / (4 * np.pi), rel=1e-12), pytest.approx(1 / (2 * np.pi), rel=1e-12)]
    # start at the peak A of y, with y' = 0
    A = 3.0
    x0 = np.linalg.lstsq(np.vstack([rs.C, rs.C @ rs.A]), [A, 0.0], rcond=None)[0]
    st = simulate(rs, initial=x0, duration=60.0).steady
    T = 4 * np.arccos(11 / (11 + A))
    assert st.periodic and st.period_s == pytest.approx(T, rel=1e-9)
    assert st.frequency_hz > lo


def test_spurious_crossings_are_not_limit_cycles():
    """1/((s+1)(s^2+1)): the 39 crossings at |Re F| ~ 1e-12 near the locus poles are
    listed apart, with the reason; the headline counts no limit cycle.  A 20 s
    simulation shows no periodic steady state (the issue: 11 switches, none)."""
    pred = predict(tf_relay_system([1], [1, 1, 1, 1]), band_hz=None)
    assert pred.limit_cycles == []
    assert len(pred.spurious) == 39
    assert all(abs(lc.re_F) < 1e-9 and "rounding" in why for lc, why in pred.spurious)
    assert "0 limit cycle(s)" in str(pred).splitlines()[0]
    d = pred.to_dict()
    assert d["limit_cycles"] == [] and len(d["spurious_crossings"]) == 39
    sim = simulate(pred.system, initial="small", duration=20.0)
    assert sim.steady is None or not sim.steady.periodic


def test_unstable_directions_are_a_fixed_documented_set():
    """Both signs of a real unstable eigenvector, four directions in the plane of a
    complex pair, each scaled so its largest component is +1; the same set whatever
    factor the eigenvectors come with (the matrix is rebuilt from scaled vectors)."""
    rng = np.random.default_rng(3)
    V = rng.normal(size=(4, 4))
    lam = np.array([-2.5, 0.3, 1.2 + 0.9j, 1.2 - 0.9j])
    Vc = V.astype(complex)
    Vc[:, 2] = V[:, 2] + 1j * V[:, 3]
    Vc[:, 3] = np.conj(Vc[:, 2])
    J = np.real(Vc @ np.diag(lam) @ np.linalg.inv(Vc))
    dirs, lams = unstable_directions(J)
    assert len(dirs) == 2 + 4
    assert lams[0] == pytest.approx(-2.5) and lams[1] == pytest.approx(1.2 + 0.9j)
    for d in dirs:
        assert np.abs(d).max() == pytest.approx(1.0)
    np.testing.assert_allclose(dirs[0], -dirs[1])
    v = V[:, 0] / V[:, 0][np.argmax(np.abs(V[:, 0]))]
    np.testing.assert_allclose(dirs[0], v, atol=1e-12)
    w = Vc[:, 2] * abs(Vc[np.argmax(np.abs(Vc[:, 2])), 2]) / Vc[np.argmax(np.abs(Vc[:, 2])), 2]
    np.testing.assert_allclose(dirs[2], w.real / np.abs(w.real).max(), atol=1e-10)
    np.testing.assert_allclose(dirs[3], -w.imag / np.abs(w.imag).max(), atol=1e-10)
    np.testing.assert_allclose(dirs[4], -dirs[2], atol=1e-12)


def test_predict_json_has_the_attractor_contract():
    """``predict --json``: a top-level ``attractors`` list with the issue's keys, the
    same as the Python result; the fractions of each crossing sum to 1 where every
    direction was followed to an attractor."""
    out = subprocess.run([sys.executable, "-m", "castor_tsypkin", "predict", "--case", "5",
                          "--json"], capture_output=True, text=True, check=True).stdout
    d = json.loads(out)
    pred = predict(paper_case(5))
    assert len(d["attractors"]) == len(pred.attractors)
    for rec, a in zip(d["attractors"], pred.attractors):
        assert KEYS <= set(rec)
        assert rec["kind"] == a.kind
        assert rec["reached_from"] == [float(f) for f in a.reached_from]
    shares = {}
    for a in pred.attractors:
        for f, q in zip(a.reached_from, a.reached_fraction):
            shares[f] = shares.get(f, 0.0) + q
    assert all(abs(q - 1.0) < 1e-12 for q in shares.values())
    assert set(shares) == {lc.frequency_hz for lc in pred.limit_cycles}


def test_sweep_orbits_reports_the_census_attractor_where_no_orbit_is_stable(sims):
    """Conclusion (vii)'s larger trail: case 5 with t' = 0.20357 m set through the offset
    is case 15, where no cycle or orbit is stable; the sweep point reports the census's
    non-periodic attractor (kind 5), which the 40 s simulation of case 15 from the small
    start confirms (dominant frequency 1 %, envelope 2 %, as above)."""
    from castor_tsypkin import sweep

    st = _sim(sims, 15).steady
    res = sweep(paper_case(5), {"t_prime_via_s": [0.20357]}, what="orbits",
                executor="serial")
    assert res.kind[0] == 5 and res.has_oscillation[0]
    assert res.frequency_hz[0] == pytest.approx(st.frequency_hz, rel=0.01)
    assert res.amplitude_deg[0] == pytest.approx(st.amplitude_deg, rel=0.02)


def test_attractor_plot_draws_one_period_of_the_orbit():
    """The plotted theta over one period spans twice the attractor's amplitude (exact
    extremes against 801 exact samples: the sampled peak-to-peak is below the exact one
    by at most (pi/800)^2/2 of the amplitude per extreme for a smooth peak; 1e-3)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    a = [a for a in predict(paper_case(5)).attractors if a.periodic][0]
    out = a.plot()
    v = out.artists["lines"][0].get_ydata()
    assert (v.max() - v.min()) / 2 == pytest.approx(a.amplitude_deg, rel=1e-3)
    assert (v.max() - v.min()) / 2 <= a.amplitude_deg * (1 + 1e-12)
    plt.close(out.figure)
    div = [a for a in predict(paper_case(5)).attractors if a.kind == "divergence"][0]
    out = div.plot()
    assert out.artists["lines"] == []
    plt.close(out.figure)


def test_census_off_keeps_the_prediction_and_lists_only_what_was_found():
    """``census=False`` is the prediction without following unstable motion: the same
    limit cycles and orbits (bit for bit: the census only reads them), and among the
    attractors only the stable orbit the search found (case 5: the asymmetric 7.3078 Hz
    orbit, which the full census also reports)."""
    full = predict(paper_case(5))
    bare = predict(paper_case(5), census=False)
    assert bare.to_dict()["limit_cycles"] == full.to_dict()["limit_cycles"]
    kinds = [(a.kind, round(a.frequency_hz, 6)) for a in bare.attractors]
    assert kinds == [("asymmetric", 7.307775)]
    assert kinds[0] in [(a.kind, round(a.frequency_hz, 6)) for a in full.attractors
                        if a.frequency_hz is not None]
