"""Every relay shape: the exact cycle (time domain), the locus conditions (closed-form
Fourier sums over the poles) and an independent simulation to steady state agree;
the identities of the mean motion; rest in the dead band; the describing-function
baseline; the classical relay through the general machinery.

The simulation is :mod:`tests.oracles.ivp_relay`: scipy's ``solve_ivp`` (DOP853,
``rtol=1e-12``, ``atol=1e-14``) restarted at every relay switch, with its own relay
logic and a queue of the delayed plant-input switches; it shares nothing with the cycle
code but the matrices.
"""
import numpy as np
import pytest
from oracles.ivp_queue import simulate_ivp, steady_cycle

from castor_tsypkin.analysis.prediction import predict
from castor_tsypkin.relay import pulses as PU
from castor_tsypkin.relay.delay import simulate_delayed
from castor_tsypkin.relay.shapes import Relay
from castor_tsypkin.relay.system import tf_relay_system

#: (id, num, den, (high, low, dead zone, hysteresis), input R, delay tau).  Distinct
#: real poles (a diagonalisable A) where the two computations are to be independent;
#: 30/((p+1)(p+2)(p+3)) has |G| = 1/2 at its phase crossover, so a dead zone of 0.1
#: leaves oscillations (the DF gives 4 d |G| / pi = 0.64 > 2 Delta).
SHAPES = [
    ("dead_zone", [30], [1, 6, 11, 6], (1.0, -1.0, 0.1, 0.0), 0.0, 0.0),
    ("dead_zone_hysteresis", [30], [1, 6, 11, 6], (1.0, -1.0, 0.1, 0.05), 0.0, 0.0),
    ("asymmetric_levels", [30], [1, 6, 11, 6], (2.0, -1.0, 0.0, 0.05), 0.0, 0.0),
    ("constant_input", [30], [1, 6, 11, 6], (1.0, -1.0, 0.0, 0.05), 0.3, 0.0),
    ("asymmetric_dead_zone", [30], [1, 6, 11, 6], (2.0, -1.0, 0.1, 0.05), 0.0, 0.0),
    ("dead_zone_and_input", [30], [1, 6, 11, 6], (1.0, -1.0, 0.1, 0.05), 1.5, 0.0),
    ("dead_zone_delay", [2], [1, 3, 2], (1.0, -1.0, 0.1, 0.05), 0.0, 0.3),
    ("asymmetric_delay", [2], [1, 3, 2], (1.5, -1.0, 0.0, 0.05), 0.2, 0.5),
    ("integrator_input", [1], [1, 1, 0], (1.0, -1.0, 0.0, 0.1), 0.3, 0.0),
]


def _system(num, den, relay, R, tau):
    return tf_relay_system(num, den, relay=Relay(*relay), input=R, delay=tau)


@pytest.fixture(scope="module", params=SHAPES, ids=[s[0] for s in SHAPES])
def shape(request):
    name, num, den, relay, R, tau = request.param
    rs = _system(num, den, relay, R, tau)
    cycles = PU.pulse_cycles(rs)
    stable = [c for c in cycles if c.valid and c.orbitally_stable]
    assert stable, f"{name}: no stable cycle among {[str(c) for c in cycles]}"
    return name, rs, relay, cycles, stable[0]


def _simulate_from(rs, relay, cyc, periods=40, kick=1e-3):
    """The ivp simulation from the cycle's own start, kicked by ``kick`` relative, with
    the cycle's past (its pending input switches); returns the last period."""
    resp = cyc.cycle_response()
    P, tau = resp.period, rs.delay
    hist = []
    for q in range(int(np.floor(-tau / P)) - 1, 1):
        for j, tj in enumerate(resp.t_switch):
            if -tau < tj + q * P <= 0.0:
                hist.append((tj + q * P + tau, cyc.pattern.levels[j]))
    sw = simulate_ivp(rs.A, rs.B, rs.C, relay[0], relay[1], relay[2], relay[3], rs.input,
                      tau, np.asarray(cyc.x0) * (1 + kick), periods * P,
                      cyc.pattern.levels[0], history=hist, u0=resp.level_w(-tau))
    return steady_cycle(sw, cyc.pattern.levels[0])


def test_cycle_locus_conditions_and_simulation_agree(shape):
    name, rs, relay, cycles, cyc = shape
    P = cyc.period_s
    # (b) the locus conditions, solved on their own from a start 1e-3 off (Newton on the
    # closed-form Fourier sums): the same durations.  1e-10 of the period: both are
    # polished to ~1e-15 relative, the sums lose a few digits to cancellation.
    kern = None
    if cyc.candidate.kernel.size:
        kern = PU.switching_residuals(rs, cyc.pattern, cyc.candidate.durations,
                                      np.zeros(1), method="frequency")[0]
    d_b, _, ok = PU.solve_pattern(rs, cyc.pattern, cyc.candidate.durations * (1 + 1e-3),
                                  kern, method="frequency")
    assert ok
    assert np.max(np.abs(d_b - cyc.candidate.durations)) <= 1e-10 * P
    # both computations' residuals at the solution of (a): at rounding level
    assert cyc.locus_residual <= 1e-12
    # the simulation to steady state: 40 periods from a kick of 1e-3 on a cycle whose
    # largest multiplier is below 0.2 leave 0.2^40 ~ 1e-28 of the kick; what remains is
    # the ivp event location (~1e-12 relative): period to 1e-8, pieces to 1e-7
    assert max(cyc.multipliers) < 0.5
    P_sim, d_sim = _simulate_from(rs, relay, cyc)
    assert P_sim == pytest.approx(P, rel=1e-8, abs=0)
    assert np.max(np.abs(d_sim - cyc.durations)) <= 1e-7 * P


def test_mean_output_is_static_gain_times_mean_relay_output(shape):
    """``A mean(x) + B mean(w) = 0`` over a period: ``mean y = G(0) mean w``.  The mean
    of ``y`` is the exact integral of the waveform (no use of this identity); 1e-10 of
    the output scale covers the integrals' rounding."""
    name, rs, relay, cycles, cyc = shape
    if np.linalg.matrix_rank(rs.A) < rs.n_states:
        # an integrator: the mean relay output vanishes (the mean condition) and the
        # mean of y is where the cycle puts it: the relay input's mean, R - mean y, is
        # the same as the cycle's own e offset
        assert cyc.mean_relay_output == pytest.approx(0.0, abs=1e-12)
        return
    K = float(-rs.C @ np.linalg.solve(rs.A, rs.B))
    scale = max(abs(cyc.mean_output), cyc.amplitude_output)
    assert abs(cyc.mean_output - K * cyc.mean_relay_output) <= 1e-10 * scale


@pytest.mark.parametrize("name,num,den,relay,R,tau", [s for s in SHAPES if s[5] > 0],
                         ids=[s[0] for s in SHAPES if s[5] > 0])
def test_delayed_simulator_every_shape(name, num, den, relay, R, tau):
    """The package's delayed event simulator (a third computation) settles on the exact
    cycle: ``duration='steady'`` runs until the periodicity test passes (1e-6: the
    section states repeat to 1e-6, so the period to ~1e-9)."""
    rs = _system(num, den, relay, R, tau)
    cyc = [c for c in PU.pulse_cycles(rs) if c.valid and c.orbitally_stable][0]
    sim = simulate_delayed(rs, cyc.x0 * (1 + 1e-3), "steady", history=cyc)
    assert sim.stopped_by == "periodic" and sim.steady.periodic
    assert sim.steady.period_s == pytest.approx(cyc.period_s, rel=1e-8)
    assert sim.steady.amplitude_output == pytest.approx(cyc.amplitude_output, rel=1e-6)
    assert sim.steady.mean_output == pytest.approx(cyc.mean_output, rel=1e-6, abs=1e-9)


def test_multipliers_against_the_return_map_by_differences():
    """The Floquet multipliers of an asymmetric delay-free cycle (saltation matrices)
    against the eigenvalues of the return map to the switch into ``high``, by central
    differences of the package's event simulator (steps 1e-6: the map's second
    derivative leaves errors ~1e-6 relative on the Jacobian, hence 1e-4 on the
    multipliers)."""
    rs = _system([30], [1, 6, 11, 6], (2.0, -1.0, 0.0, 0.05), 0.0, 0.0)
    cyc = [c for c in PU.pulse_cycles(rs) if c.valid][0]
    x0 = np.asarray(cyc.x0, float)
    n = rs.n_states
    C = np.asarray(rs.C)
    # coordinates on the section C x = C x0: a basis of the plane
    Q = np.linalg.svd(C[None, :])[2][1:].T

    def ret(z):
        # one period of the event simulator from the section point x0 + Q z, the relay
        # at high: the state at the next switch into high (the relay event near P; the
        # sample times include every event)
        sim = simulate_delayed(rs, x0 + Q @ z, 1.5 * cyc.period_s,
                               level=cyc.pattern.levels[0], dt=cyc.period_s / 2000)
        t_sw = next(t for t, kind in sim.events
                    if kind == "relay" and abs(t - cyc.period_s) < 0.2 * cyc.period_s)
        k = int(np.argmin(np.abs(sim.t - t_sw)))
        return Q.T @ (sim.x[k] - x0)

    h = 1e-6 * float(np.max(np.abs(x0)))
    J = np.column_stack([(ret(h * e) - ret(-h * e)) / (2 * h) for e in np.eye(n - 1)])
    fd = np.sort(np.abs(np.linalg.eigvals(J)))
    assert fd == pytest.approx(cyc.multipliers, rel=1e-4, abs=1e-7)


def test_classical_relay_through_the_general_machinery():
    """With levels (d, -d), no dead zone and R = 0 the asymmetric two-position solver
    finds the symmetric cycle: the high and low times are the half period of the
    locus crossing, and the amplitude is the classical cycle's (both to 1e-10)."""
    rs = tf_relay_system([1], [1, 3, 3, 1], relay_height=1.3, hysteresis=0.05)
    lc = [c for c in predict(rs, band_hz=None).limit_cycles if c.valid][0]
    pat = PU.Pattern("two_position", (1.3, -1.3), (0.05, -0.05), (1, -1))
    d, _, ok = PU.solve_pattern(rs, pat, np.array([0.45, 0.55]) * lc.period_s)
    assert ok
    assert d == pytest.approx([lc.period_s / 2] * 2, rel=1e-10)
    cyc = PU.build_pulse_cycle(rs, PU.PulseCandidate(pat, d, np.empty(0), True))
    assert cyc.amplitude_output == pytest.approx(lc.amplitude_output, rel=1e-10)
    assert cyc.multipliers == pytest.approx(lc.multipliers, rel=1e-8, abs=1e-12)


def test_delayed_multipliers_match_the_symmetric_delayed_cycle():
    """The general return map with pending switches against the symmetric delayed
    cycle's own map (:func:`delayed_multipliers`): the same multipliers to 1e-8."""
    rs = tf_relay_system([1], [1, 3, 3, 1], hysteresis=0.05, delay=0.5)
    lc = [c for c in predict(rs, band_hz=None).limit_cycles if c.valid][0]
    h = lc.half_period_s
    pat = PU.Pattern("two_position", (1.0, -1.0), (0.05, -0.05), (1, -1))
    d, _, ok = PU.solve_pattern(rs, pat, np.array([h, h]) * (1 + 1e-3))
    cyc = PU.build_pulse_cycle(rs, PU.PulseCandidate(pat, d, np.empty(0), ok))
    assert cyc.period_s == pytest.approx(lc.period_s, rel=1e-12)
    assert cyc.multipliers == pytest.approx(lc.multipliers, rel=1e-8, abs=1e-12)


# --------------------------------------------------------------------------- rest
def test_dead_zone_kills_the_oscillation_only_rest():
    """A dead zone wider than the DF allows (Delta = 0.4 > 4 d |G(i w_u)| / (2 pi) =
    0.32): no cycle in the band, the relay rests at 0 (the origin, A Hurwitz, e = 0
    inside the band), and the simulation from a large start settles there."""
    rs = _system([30], [1, 6, 11, 6], (1.0, -1.0, 0.4, 0.0), 0.0, 0.0)
    pred = predict(rs, band_hz=None)
    assert pred.limit_cycles == [] or not any(c.valid for c in pred.limit_cycles)
    assert [a.kind for a in pred.attractors] == ["rest"]
    assert pred.describing_function == []
    # from y = -2 (e = 2, the relay at high): it switches, then holds 0 for good
    C = np.asarray(rs.C, float)
    sw = simulate_ivp(rs.A, rs.B, C, 1.0, -1.0, 0.4, 0.0, 0.0, 0.0, -2.0 * C / (C @ C),
                      200.0, 1.0)
    assert sw and sw[-1][1] == 0.0 and sw[-1][0] < 100.0


def test_stable_cycle_and_rest_coexist():
    """The dead zone of ``dead_zone_hysteresis``: a stable cycle, an invalid one
    between, and the rest at 0; from a small start the motion rests, from the cycle it
    stays (the package's event simulator)."""
    rs = _system([30], [1, 6, 11, 6], (1.0, -1.0, 0.1, 0.05), 0.0, 0.0)
    pred = predict(rs, band_hz=None)
    kinds = sorted(a.kind for a in pred.attractors)
    assert kinds == ["rest", "symmetric"]
    stable = [c for c in pred.limit_cycles if c.valid and c.orbitally_stable]
    assert len(stable) == 1
    small = simulate_delayed(rs, "small", "steady")
    assert small.stopped_by == "rest" and small.switches == 0
    on = simulate_delayed(rs, stable[0].x0 * (1 + 1e-3), "steady", history=stable[0])
    assert on.steady.period_s == pytest.approx(stable[0].period_s, rel=1e-8)


# ------------------------------------------------------------------------ DF baseline
def test_dead_zone_describing_function_two_amplitudes():
    """Without hysteresis: at the phase crossover (sqrt(11) rad/s for (p+1)(p+2)(p+3))
    the balance ``|G| N(a) = 1`` has two roots; the larger is Loeb-stable."""
    rs = _system([30], [1, 6, 11, 6], (1.0, -1.0, 0.1, 0.0), 0.0, 0.0)
    pred = predict(rs, band_hz=None)
    df = pred.describing_function
    assert len(df) == 2
    for c in df:
        assert c.omega == pytest.approx(np.sqrt(11.0), rel=1e-12)
        N = rs.relay.describing_function(c.amplitude)
        assert abs(N) * 0.5 == pytest.approx(1.0, rel=1e-12)       # |G(i w_u)| = 1/2
    small, large = sorted(df, key=lambda c: c.amplitude)
    assert not small.stable and large.stable


def test_dead_zone_and_hysteresis_describing_function_balances():
    """With hysteresis the balance is complex: ``G(i w) N(a) = -1`` to 1e-10 at the
    solution (the phase fixes ``a``, the magnitude is solved in ``w``)."""
    from castor_tsypkin.relay.describing import loop_frequency_response

    rs = _system([2], [1, 3, 2], (1.0, -1.0, 0.1, 0.05), 0.0, 0.3)
    df = predict(rs, band_hz=None).describing_function
    assert df
    for c in df:
        G = loop_frequency_response(rs, [c.omega])[0]
        assert abs(G * rs.relay.describing_function(c.amplitude) + 1.0) <= 1e-10


# ------------------------------------------------------------------------ prediction
def test_prediction_json_keys_for_every_shape():
    """Every cycle of every shape carries the contract's keys; asymmetric cycles their
    times and means, three-position cycles their pulse width."""
    import json

    from castor_tsypkin.relay.cycles import CYCLE_KEYS

    for _name, num, den, relay, R, tau in SHAPES[:6]:
        d = predict(_system(num, den, relay, R, tau), band_hz=None).to_dict()
        json.dumps(d)
        for c in d["limit_cycles"]:
            assert set(CYCLE_KEYS) <= set(c)
            assert c["period_s"] > 0 and c["high_time_s"] is not None
            if relay[2] > 0:
                assert c["pulse_width_s"] is not None
            assert c["mean_output"] is not None and c["mean_relay_output"] is not None


# ------------------------------------------------------------------ continuation (folds)
def test_fold_of_the_three_position_family_in_the_dead_zone():
    """The stable and the unstable three-position cycles of 30/((p+1)(p+2)(p+3)) merge
    as the dead zone grows: the continuation locates the fold, and pointwise solves
    (the pulse-train scan at fixed Delta) check it on both sides: two cycles at
    ``Delta_f - delta`` whose periods differ like ``sqrt(delta)`` (the saddle-node
    normal form: the ratio of the separations at 4 delta and delta is 2, within 2 %),
    none at ``Delta_f + delta``.  ``delta = 1e-4`` (3e-4 relative): a fold misplaced by
    more than ~1e-6 would break the square-root law at this distance."""
    from castor_tsypkin.studies.continuation import continuation

    rs = tf_relay_system([30], [1, 6, 11, 6], dead_zone=0.1)
    diagram = continuation(rs, "dead_zone", (0.1, 0.4), steps=12)
    folds = diagram.of_type("fold")
    assert len(folds) == 1 and len(diagram.branches) == 1
    br = diagram.branches[0]
    stab = [p.stable for p in br.points]
    assert any(stab) and not all(stab)          # the stable and the unstable cycles
    d_f = folds[0].value
    # the DF estimate of the fold, 4 d |G| / pi = 2 Delta: 1/pi = 0.318; the exact fold
    # lies within a few percent of it
    assert d_f == pytest.approx(1.0 / np.pi, rel=0.05)
    sep = {}
    for delta in (1e-4, 4e-4):
        c = PU.pulse_candidates(rs.with_relay(dead_zone=d_f - delta), (0.45, 0.6))
        assert len(c) == 2
        sep[delta] = abs(c[0].period_s - c[1].period_s)
        assert 1 / c[0].period_s < folds[0].frequency_hz * 1.01
    assert sep[4e-4] / sep[1e-4] == pytest.approx(2.0, rel=0.02)
    assert PU.pulse_candidates(rs.with_relay(dead_zone=d_f + 1e-4), (0.45, 0.6)) == []


@pytest.mark.parametrize("name,span", [("input", (0.0, 0.4)), ("relay_high", (1.0, 1.6)),
                                       ("relay_low", (-1.0, -1.5))])
def test_continuation_in_the_relay_parameters(name, span):
    """The two-position cycle of 30/((p+1)(p+2)(p+3)) with hysteresis followed in the
    input and the levels: the point at the end of the range is the cycle a pointwise
    solve finds there (period to 1e-10: both solve the same conditions to rounding)."""
    from castor_tsypkin.studies.continuation import continuation, family_of

    rs = tf_relay_system([30], [1, 6, 11, 6], hysteresis=0.05)
    diagram = continuation(rs, name, span, steps=6)
    assert diagram.branches and diagram.bifurcations == []
    end = [p for p in diagram.branches[0].points if p.value == pytest.approx(span[1])]
    assert end
    family, _, _ = family_of(rs, name)
    pts = [c for c in PU.pulse_cycles(family(span[1])) if c.valid]
    assert end[0].period_s == pytest.approx(pts[0].period_s, rel=1e-10)
