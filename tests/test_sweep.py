"""Sweeps: batched results equal predict() point by point, executors equal serial,
aliases, plots and the CLI contract.

The reference everywhere is the public serial API (predict / simulate), an independent
code path from the batched kernel in castor_tsypkin.studies.sweep.
"""
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pytest

from castor_tsypkin.analysis.prediction import predict
from castor_tsypkin.castor import paper_case
from castor_tsypkin.cli import main
from castor_tsypkin.relay.simulation import simulate
from castor_tsypkin.studies import sweep
from castor_tsypkin.studies.sweep import parse_axis_spec, point_changes

GRID = {"k": [3e4, 1e5, 6e5], "alpha_deg": [0.0, 12.0, 25.0], "v": [15.0, 35.0]}


@pytest.fixture(scope="module")
def serial():
    return sweep(paper_case(5), GRID, executor="serial", chunk_size=5)


def _arrays_equal(a, b):
    for k in ("has_oscillation", "kind", "frequency_hz", "amplitude_deg", "n_crossings",
              "n_stable_cycles", "simple", "sliding_at_switch", "max_multiplier",
              "tsypkin_frequency_hz", "tsypkin_amplitude_deg"):
        x, y = getattr(a, k), getattr(b, k)
        assert np.array_equal(x, y, equal_nan=x.dtype.kind == "f"), k
    assert a.crossings.tolist() == b.crossings.tolist()


def test_batched_equals_predict_point_by_point(serial):
    # 18 points incl. alpha = 0 (defective A: serial fallback) and modal points
    assert serial.shape == (3, 3, 2)
    for i in range(serial.size):
        p = serial.params(i)
        ref = predict(p, sliding_orbits=False).limit_cycles
        got = serial.crossings.ravel()[i]
        assert len(got) == len(ref)
        for lc, rec in zip(ref, got):
            # both refine the same root to 1e-12 relative: 1e-10 leaves a 100x margin
            assert rec["frequency_hz"] == pytest.approx(lc.frequency_hz, rel=1e-10)
            # extremes refined to the stationary point by both: round-off level
            assert rec["amplitude_deg"] == pytest.approx(
                np.degrees(lc.state_amplitude("theta")), rel=1e-8)
            for key in ("simple", "sliding_at_switch", "switch_direction_ok",
                        "orbitally_stable", "tsypkin_stable", "valid"):
                assert rec[key] == getattr(lc, key), key
            if lc.multipliers is not None:
                assert rec["max_multiplier"] == pytest.approx(np.max(lc.multipliers),
                                                              rel=1e-7, abs=1e-12)


def test_thread_executor_equals_serial(serial):
    with ThreadPoolExecutor(2) as ex:
        par = sweep(paper_case(5), GRID, executor=ex, chunk_size=5)
    _arrays_equal(serial, par)


def test_process_executor_equals_serial(serial):
    with ProcessPoolExecutor(2) as ex:
        par = sweep(paper_case(5), GRID, executor=ex, chunk_size=4)
    _arrays_equal(serial, par)


def test_default_process_pool_equals_serial(serial):
    par = sweep(paper_case(5), GRID, chunk_size=7)   # several chunks -> 2-worker pool
    _arrays_equal(serial, par)


def test_dask_local_cluster_equals_serial(serial):
    """A real cluster: a dask.distributed LocalCluster of two worker *processes* (each
    unpickles the chunks and runs the kernels itself), through Client.get_executor().
    dask[distributed] is the 'cluster' extra that .ci/run installs: if it is missing
    this test fails rather than skips."""
    from dask.distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, processes=True, threads_per_worker=1,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        assert len(client.scheduler_info()["workers"]) == 2
        par = sweep(paper_case(5), GRID, executor=client.get_executor(), chunk_size=5)
        # the chunks ran in the worker processes, not in this one
        ran = client.run(lambda: __import__("sys").modules.get("castor_tsypkin.studies.sweep")
                         is not None)
    assert len(ran) == 2 and all(ran.values())
    _arrays_equal(serial, par)


def test_orbits_match_predict_sliding_orbit():
    res = sweep(paper_case(5), {"v": [20.0]}, what="orbits", executor="serial")
    orb = [lc for lc in predict(paper_case(5)).limit_cycles if lc.frequency_hz > 8][0].sliding_orbit
    assert res.kind[0] == 3
    assert res.frequency_hz[0] == pytest.approx(orb.frequency_hz, rel=1e-9)
    assert res.amplitude_deg[0] == pytest.approx(np.degrees(orb.amplitude("theta")), rel=1e-9)
    assert res.sliding_percent[0] == pytest.approx(orb.sliding_percent, rel=1e-9)


def test_simulate_matches_simulate():
    kw = {"initial": "small", "duration": 6.0}
    res = sweep(paper_case(5), {"mu": [0.5]}, what="simulate", simulate_kwargs=kw,
                executor="serial")
    st = simulate(paper_case(5).replace(mu=0.5), **kw).steady
    assert res.amplitude_deg[0] == st.amplitude_deg
    assert res.frequency_hz[0] == st.frequency_hz
    assert res.has_oscillation[0]


def test_v_does_not_move_tsypkin_crossings(serial):
    # time-reversal symmetry of the undamped model (lead's note): identical crossings
    # (the *selected* oscillation may differ: the sliding test (32) depends on v, and so
    # does the inequality Re F < lambda of (45), lambda = pi q^T u / (4 omega) with
    # q^T u ~ 1/v; the zeros of Im F do not, so one crossing set contains the other)
    for i in range(3):
        for j in range(3):
            a, b = (serial.crossings[i, j, m] for m in (0, 1))
            small, big = sorted((a, b), key=len)
            for r in small:
                match = [q for q in big if abs(q["frequency_hz"] - r["frequency_hz"])
                         <= 1e-9 * r["frequency_hz"]]
                assert len(match) == 1
                assert match[0]["amplitude_deg"] == pytest.approx(r["amplitude_deg"], rel=1e-7)


def test_aliases():
    base = paper_case(5)
    assert point_changes(base, {"t_prime": 0.1}) == {"t_prime_m": 0.1}
    ch = point_changes(base, {"alpha_const_trail": 0.0})
    # case 1 has s = -0.07678 (Fig. 7, printed to 5 digits); t' of case 5 = 0.0767855
    assert ch["s"] == pytest.approx(paper_case(1).s, abs=1e-5)
    q = base.replace(**ch)
    assert q.t_prime == pytest.approx(base.t_prime, rel=1e-12)
    ch = point_changes(base, {"t_prime_via_s": 0.20357})
    assert ch["s"] == pytest.approx(paper_case(15).s, abs=1e-5)
    ch = point_changes(base, {"M_w_with_I_wo": 20.0})
    assert ch == {"M_w": 20.0, "I_wo": pytest.approx(paper_case(20).I_wo)}


@pytest.mark.parametrize("name,spec,msg", [
    ("kk", "1:2:3", "unknown sweep parameter"),
    ("k", "1:2", "expected LO:HI:COUNT"),
    ("k", "1:2:0", "COUNT must be"),
    ("k", "1:2:2.5", "COUNT must be"),
    ("k", "0:2:3:log", "log axis"),
    ("k", "a:2:3", "must be numbers"),
])
def test_axis_spec_errors(name, spec, msg):
    with pytest.raises(ValueError, match=msg):
        parse_axis_spec(name, spec)


def test_api_errors():
    with pytest.raises(ValueError, match="known parameters are"):
        sweep(paper_case(5), {"kk": [1]})
    with pytest.raises(ValueError, match="what must be"):
        sweep(paper_case(5), {"k": [1e5]}, what="nope")
    with pytest.raises(ValueError, match="k must be > 0"):
        sweep(paper_case(5), {"k": [-1.0]})


@pytest.mark.parametrize("argv", [
    ["sweep", "--case", "5", "--param", "kk", "1:2:3"],
    ["sweep", "--case", "5", "--param", "k", "1:2"],
    ["sweep", "--case", "5", "--param", "k", "1:2:0"],
    ["sweep", "--case", "5", "--param", "k", "0:2:3:log"],
    ["sweep", "--case", "26", "--param", "k", "1e4:1e5:2"],
])
def test_cli_bad_input(argv, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("castor-tsypkin: error:")
    if "kk" in argv:
        assert "alpha_deg" in err and "t_prime" in err


def test_cli_json_and_plot(tmp_path, capsys):
    import json

    png = tmp_path / "s.png"
    assert main(["sweep", "--case", "5", "--param", "k", "5e4:2e5:3:log", "--json",
                 "--workers", "1", "-o", str(png)]) == 0
    cap = capsys.readouterr()
    d = json.loads(cap.out)
    assert d["shape"] == [3] and len(d["frequency_hz"]) == 3
    assert "sweep:" in cap.err       # progress on stderr
    assert png.stat().st_size > 1000


def test_plots_return_artists(serial):
    one = sweep(paper_case(5), {"k": [5e4, 1e5, 3e5]}, executor="serial")
    fig, ax = plt.subplots()
    art = one.plot(ax=ax)
    assert art.artists["amplitude"].get_xdata().size == 3 and "[N/m]" in ax.get_xlabel()
    plt.close(fig)
    two = sweep(paper_case(5), {"k": [5e4, 1e5], "alpha_deg": [10.0, 25.0]}, executor="serial")
    fig, ax = plt.subplots()
    art = two.plot(ax=ax)
    assert art.artists["mesh"] is not None and art.artists["colorbar"] is not None
    assert "[deg]" in ax.get_ylabel()
    plt.close(fig)
    d = two.to_dict()
    assert d["shape"] == [2, 2] and "amplitude_deg" in d
    assert "Sweep of case 5" in str(two)
