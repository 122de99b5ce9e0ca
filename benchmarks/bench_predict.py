"""Benchmark of a full ``predict`` (issue 4, "Speed") against ``solve_ivp`` and ``simulate``.

* **predict**: :func:`castor_tsypkin.analysis.predict` of paper case 5 in 1-40 Hz with
  the exact locus: every crossing, exact waveforms and amplitudes, the validity checks
  (one switch, direction, sliding (32)), the (47) flag and the Floquet multipliers;
  once with ``sliding_orbits=False`` and once with the Filippov periodic orbits (the
  default).  Cases 1 and 13 are timed too, for information.  Median and minimum of
  repeated runs after one warm-up.
* **solve_ivp**: scipy ``solve_ivp`` simulating the same case for 5 s from the small
  start (theta = delta = 1e-5) at ``rtol = 1e-10`` (``atol = 1e-12``, so that ``rtol``
  governs: the states are ~1e-2), with a terminal event on the switching surface
  ``sigma = q^T x = 0``, restarted at every event.  An ODE solver cannot slide, so it
  is given the Filippov logic (sliding field ``(I - B C/(C B)) A x`` and exit events
  ``C A x = +-d C B``, entry by (32)); without it the run chatters and never finishes.
  Three settings are timed (they take 0.1-0.9 s): **RK45**, solve_ivp's default method
  (the issue names no method: this is the baseline of the targets; it runs nine times,
  each after a block of case-5 predicts, and the medians of both sides are compared, so
  that a load burst of this shared machine cannot fall on one side only; cases 1 and 13
  are also compared with their own RK45 run);
  **DOP853**, the high-order method a careful user would pick at this tolerance; and
  DOP853 with ``max_step = 1e-3 s`` (half our grid step, so that it cannot step over a
  short excursion of ``sigma``).  Every ratio is printed.
* **simulate to steady state**: our own exact :func:`simulate` of case 5 from the small
  start for 20 s (the documented default; case 5 is periodic to 1e-6 after 5-10 s),
  which is what a user would otherwise run to learn where the motion settles.

The timed call is a full prediction: ``predict`` plus the peak of every state of every
cycle and its exact waveforms (401 points), from a fresh :class:`RelaySystem` each
time and with the content-keyed propagator cache cleared, so nothing is reused from an
earlier call.

Targets (issue 4): predict <= 5 ms and >= 500x faster than the solve_ivp run (RK45)
without the sliding orbits; <= 20 ms and >= 150x with them.  If a target is missed the
report carries the top of a cProfile of the slow call.

Run ``python benchmarks/bench_predict.py [--quick] [--profile]``; ``--all-cases`` instead
times every paper case against its own solve_ivp run.
"""
from __future__ import annotations

import os

# Small (4x4, 5x5) matrices gain nothing from BLAS threads, and on this shared 2-core
# machine OpenBLAS threads that spin-wait for a busy core made predict 10-40x slower
# under load (case 1: 1.4 s instead of 40 ms).  One thread unless the user says otherwise;
# this must happen before numpy is imported.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse
import cProfile
import io
import pstats
import time

import numpy as np
from _common import solve_ivp_filippov, timeit

__all__ = ["run", "solve_ivp_filippov", "TARGETS"]

#: (max median ms, min speed-up vs solve_ivp)
TARGETS = {"no_sliding_orbits": (5.0, 500.0), "with_sliding_orbits": (20.0, 150.0)}
#: solve_ivp settings timed (rtol 1e-10, atol 1e-12, terminal events, restarts)
BASELINES = {"RK45": {"method": "RK45", "max_step": np.inf},
             "DOP853": {"method": "DOP853", "max_step": np.inf},
             "DOP853 max_step 1e-3": {"method": "DOP853", "max_step": 1e-3}}
#: the setting the targets are judged against: solve_ivp's default method
PRIMARY = "RK45"
#: runs of the PRIMARY baseline (median taken), each after a block of predicts; the
#: other settings run once.  Nine, not three: with three blocks the headline ratio moved
#: by up to +-15 % between runs minutes apart on this shared machine (144-184x with
#: orbits, 421-598x without), because a slow phase of a few seconds covered a whole
#: block of predicts; nine blocks (~5 s more) sample more of them
PRIMARY_RUNS = 9
SIM_DURATION_S = 5.0
STEADY_DURATION_S = 20.0


def _profile(fn, runs=20, top=12) -> str:
    fn()
    pr = cProfile.Profile()
    pr.enable()
    for _ in range(runs):
        fn()
    pr.disable()
    s = io.StringIO()
    pstats.Stats(pr, stream=s).sort_stats("cumulative").print_stats(top)
    return s.getvalue()


def _cycle_summary(pred):
    out = []
    for lc in pred.limit_cycles:
        rec = {"frequency_hz": lc.frequency_hz, "simple": lc.simple,
               "sliding_at_switch": lc.sliding_at_switch,
               "orbitally_stable": lc.orbitally_stable}
        so = lc.sliding_orbit
        if so is not None:
            rec["sliding_orbit_hz"] = so.frequency_hz
            rec["sliding_percent"] = so.sliding_percent
        out.append(rec)
    return out


def full_predict(params, sliding_orbits=True, census=False):
    """The timed call: predict, every state's peak and the exact waveforms, cold.

    The headline figures time the prediction without the attractor census
    (``census=False``): the same computation as before the census existed, so that
    ``run.py --against`` an older ref compares like with like.  The census (following the
    motion from every unstable cycle and orbit) is timed on its own row."""
    import inspect

    from castor_tsypkin.analysis.prediction import predict
    try:
        from castor_tsypkin.relay import linear
    except ImportError:                 # an older ref: the cache sat in cycles
        from castor_tsypkin.relay import cycles

        cycles._PROPAGATORS.clear()
    else:
        linear.clear_caches()
    kw = {"census": census} if "census" in inspect.signature(predict).parameters else {}
    pred = predict(params, sliding_orbits=sliding_orbits, **kw)
    for lc in pred.limit_cycles:
        _ = lc.state_amplitudes
        lc.waveforms(401)
    return pred


def bench_predict_cases(cases=(5, 1, 13), repeats=30):
    """Median/min time of the full predict with and without the sliding orbits, per case."""
    from castor_tsypkin.analysis.prediction import predict
    from castor_tsypkin.castor import paper_case

    out = {}
    for case in cases:
        p = paper_case(case)
        med0, min0 = timeit(lambda: full_predict(p, sliding_orbits=False), repeats)
        med1, min1 = timeit(lambda: full_predict(p), repeats)
        pred = predict(p)
        # this case's own baseline: solve_ivp (PRIMARY method) for 5 s from the small start
        t0 = time.perf_counter()
        _, ev, _ = solve_ivp_filippov(p.relay_system(), np.array([1e-5, 0.0, 1e-5, 0.0]),
                                      SIM_DURATION_S, **BASELINES[PRIMARY])
        t_ivp = time.perf_counter() - t0
        out[case] = {"no_sliding_median_s": med0, "no_sliding_min_s": min0,
                     "sliding_median_s": med1, "sliding_min_s": min1,
                     "solve_ivp_s": t_ivp, "solve_ivp_events": len(ev),
                     "ratio_no_sliding": t_ivp / med0, "ratio_sliding": t_ivp / med1,
                     "n_cycles": len(pred.limit_cycles), "cycles": _cycle_summary(pred)}
    return out


def bench_interleaved(case=5, blocks=None, per_block=10):
    """The headline measurement: ``blocks`` rounds of ``per_block`` full predicts
    without the sliding orbits, ``per_block`` with them and one solve_ivp run (PRIMARY
    method, 5 s from the small start), after one warm-up of each predict.

    Interleaving puts every baseline run in the same stretch of machine time as the
    predicts it is compared with: this shared machine has load bursts of a few seconds,
    which could otherwise fall on one side of the ratio only.  Returns the medians and
    minima of the predicts, every solve_ivp run and their median, in the keys of
    :func:`bench_predict_cases`.
    """
    from castor_tsypkin.analysis.prediction import predict
    from castor_tsypkin.castor import paper_case

    blocks = PRIMARY_RUNS if blocks is None else blocks
    p = paper_case(case)
    sysm = p.relay_system()
    x0 = np.array([1e-5, 0.0, 1e-5, 0.0])
    full_predict(p, sliding_orbits=False)
    full_predict(p)
    t0s, t1s, ivp = [], [], []
    for _ in range(blocks):
        for ts, so in ((t0s, False), (t1s, True)):
            for _ in range(per_block):
                t0 = time.perf_counter()
                full_predict(p, sliding_orbits=so)
                ts.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        x_end, ev, _ = solve_ivp_filippov(sysm, x0, SIM_DURATION_S, **BASELINES[PRIMARY])
        ivp.append(time.perf_counter() - t0)
    med0, med1, t_ivp = (float(np.median(t0s)), float(np.median(t1s)),
                         float(np.median(ivp)))
    pred = predict(p)
    return {"no_sliding_median_s": med0, "no_sliding_min_s": float(np.min(t0s)),
            "sliding_median_s": med1, "sliding_min_s": float(np.min(t1s)),
            "solve_ivp_s": t_ivp, "solve_ivp_runs_s": ivp, "solve_ivp_events": len(ev),
            "solve_ivp_x_end": x_end.tolist(),
            "ratio_no_sliding": t_ivp / med0, "ratio_sliding": t_ivp / med1,
            "n_cycles": len(pred.limit_cycles), "cycles": _cycle_summary(pred),
            "interleaved": {"blocks": blocks, "per_block": per_block}}


def run(quick=False) -> dict:
    """Run the benchmark.  ``quick``: fewer repeats (the solve_ivp run is always 5 s)."""
    from castor_tsypkin.analysis.prediction import predict
    from castor_tsypkin.castor import paper_case

    # relay.filippov forwards simulate (it moved to relay.simulation): this import also
    # works in the older trees that run.py --against times with this script
    from castor_tsypkin.relay.simulation import simulate

    load_before = os.getloadavg()
    repeats = 6 if quick else 30
    # case 5, the headline: predicts and the baseline of the targets interleaved
    head = bench_interleaved(5, per_block=10)
    cases = {5: head}
    cases.update(bench_predict_cases(cases=(1, 13), repeats=repeats))
    sysm = paper_case(5).relay_system()
    x0 = np.array([1e-5, 0.0, 1e-5, 0.0])
    baselines = {PRIMARY: {"seconds": head["solve_ivp_s"], "runs_s": head["solve_ivp_runs_s"],
                           "events": head["solve_ivp_events"],
                           "x_end": head["solve_ivp_x_end"]}}
    for name, kw in BASELINES.items():
        if name == PRIMARY:
            continue
        t0 = time.perf_counter()
        x_end, ev, _ = solve_ivp_filippov(sysm, x0, SIM_DURATION_S, **kw)
        baselines[name] = {"seconds": time.perf_counter() - t0, "events": len(ev),
                           "x_end": x_end.tolist()}
    t_ivp = baselines[PRIMARY]["seconds"]
    ev = [None] * baselines[PRIMARY]["events"]
    p5 = paper_case(5)
    c5 = cases[5]
    t_sim, t_sim_min = timeit(lambda: simulate(p5, initial="small",
                                                duration=STEADY_DURATION_S), 1 if quick else 3)
    sim = simulate(p5, initial="small", duration=STEADY_DURATION_S)
    import inspect

    census_s = None
    if "census" in inspect.signature(predict).parameters:
        census_s, _ = timeit(lambda: full_predict(p5, census=True), 3 if quick else 10)
    pred = predict(p5)
    st = sim.steady
    agreement = None
    sliding = [lc.sliding_orbit for lc in pred.limit_cycles if lc.sliding_orbit is not None]
    if st is not None and sliding:
        # the sliding orbit nearest in frequency to where the simulation settled
        so = min(sliding, key=lambda o: abs(o.frequency_hz - st.frequency_hz))
        agreement = {
            "sim_frequency_hz": st.frequency_hz, "orbit_frequency_hz": so.frequency_hz,
            "sim_amplitude_deg": st.amplitude_deg,
            "orbit_amplitude_deg": float(np.degrees(so.amplitude("theta"))),
            "sim_sliding_percent": st.sliding_percent,
            "orbit_sliding_percent": so.sliding_percent, "sim_periodic": st.periodic,
            "rel_frequency_diff": abs(so.frequency_hz / st.frequency_hz - 1)}
    res = {
        "case": 5, "band_hz": [1.0, 40.0], "cases": cases,
        "solve_ivp_s": t_ivp, "solve_ivp_events": len(ev),
        "solve_ivp_setup": f"{PRIMARY} (solve_ivp's default method) rtol 1e-10 atol 1e-12, "
                           f"terminal events, restarted at each event, {SIM_DURATION_S:g} s "
                           "from 1e-5",
        "baselines": baselines,
        "ratios_by_baseline": {
            name: {"no_sliding": b["seconds"] / c5["no_sliding_median_s"],
                   "sliding": b["seconds"] / c5["sliding_median_s"]}
            for name, b in baselines.items()},
        "simulate_steady_s": t_sim, "simulate_steady_min_s": t_sim_min,
        "simulate_steady_duration_s": STEADY_DURATION_S,
        "steady_vs_sliding_orbit": agreement,
        "ratio_no_sliding_vs_solve_ivp": t_ivp / c5["no_sliding_median_s"],
        "ratio_sliding_vs_solve_ivp": t_ivp / c5["sliding_median_s"],
        "ratio_sliding_vs_simulate_steady": t_sim / c5["sliding_median_s"],
        "ratio_no_sliding_vs_solve_ivp_min": t_ivp / c5["no_sliding_min_s"],
        "ratio_sliding_vs_solve_ivp_min": t_ivp / c5["sliding_min_s"],
        "targets": TARGETS,
        "census_median_s": census_s,
        "loadavg_before": load_before, "loadavg_after": os.getloadavg(),
    }
    ms0, ms1 = 1e3 * c5["no_sliding_median_s"], 1e3 * c5["sliding_median_s"]
    res["meets_no_sliding"] = bool(ms0 <= TARGETS["no_sliding_orbits"][0]
                                   and res["ratio_no_sliding_vs_solve_ivp"]
                                   >= TARGETS["no_sliding_orbits"][1])
    res["meets_sliding"] = bool(ms1 <= TARGETS["with_sliding_orbits"][0]
                                and res["ratio_sliding_vs_solve_ivp"]
                                >= TARGETS["with_sliding_orbits"][1])
    res["profiles"] = {}
    if not res["meets_no_sliding"]:
        res["profiles"]["no_sliding"] = _profile(lambda: full_predict(p5, sliding_orbits=False))
    if not res["meets_sliding"]:
        res["profiles"]["sliding"] = _profile(lambda: full_predict(p5), runs=5)
    return res


def bench_all_cases(repeats=5):
    """Every paper case: the full predict with sliding orbits (median of ``repeats``)
    against that case's own solve_ivp run (the PRIMARY method, 5 s from the small start,
    timed once).  For information: how many cases meet the targets, not only case 5."""
    from castor_tsypkin.castor import paper_case
    from castor_tsypkin.castor.cases import case_numbers

    rows = []
    for case in case_numbers():
        p = paper_case(case)
        med0, _ = timeit(lambda: full_predict(p, sliding_orbits=False), repeats)
        med1, _ = timeit(lambda: full_predict(p), repeats)
        t0 = time.perf_counter()
        solve_ivp_filippov(p.relay_system(), np.array([1e-5, 0.0, 1e-5, 0.0]),
                           SIM_DURATION_S, **BASELINES[PRIMARY])
        t_ivp = time.perf_counter() - t0
        rows.append({"case": case, "no_sliding_median_s": med0, "sliding_median_s": med1,
                     "solve_ivp_s": t_ivp, "ratio_no_sliding": t_ivp / med0,
                     "ratio_sliding": t_ivp / med1})
    return rows


def report_all_cases(rows):
    (ms0, q0), (ms1, q1) = TARGETS["no_sliding_orbits"], TARGETS["with_sliding_orbits"]
    print(f"predict of every paper case against its own solve_ivp {PRIMARY} 5 s run")
    print(" case | without orbits ms | ratio | with orbits ms | ratio | solve_ivp s")
    for r in rows:
        print(f"  {r['case']:3d} | {1e3 * r['no_sliding_median_s']:8.2f} | "
              f"{r['ratio_no_sliding']:6.0f}x | {1e3 * r['sliding_median_s']:8.2f} | "
              f"{r['ratio_sliding']:6.1f}x | {r['solve_ivp_s']:.3f}")
    met0 = sum(1 for r in rows if 1e3 * r["no_sliding_median_s"] <= ms0
               and r["ratio_no_sliding"] >= q0)
    met1 = sum(1 for r in rows if 1e3 * r["sliding_median_s"] <= ms1
               and r["ratio_sliding"] >= q1)
    print(f"  targets met: without orbits (<= {ms0:g} ms, >= {q0:g}x) in {met0} of "
          f"{len(rows)} cases; with orbits (<= {ms1:g} ms, >= {q1:g}x) in {met1} of "
          f"{len(rows)}")


def report(r, profiles=True):
    print(f"predict, paper case {r['case']}, exact locus, {r['band_hz'][0]:g}-"
          f"{r['band_hz'][1]:g} Hz (median / min of repeats)")
    for case, c in r["cases"].items():
        tag = "" if case == r["case"] else "  (for information)"
        print(f"  case {case:2d}: {c['n_cycles']} cycle(s); without sliding orbits "
              f"{1e3 * c['no_sliding_median_s']:7.2f} / {1e3 * c['no_sliding_min_s']:.2f} ms, "
              f"with {1e3 * c['sliding_median_s']:7.2f} / {1e3 * c['sliding_min_s']:.2f} ms{tag}")
        print(f"           its own solve_ivp {PRIMARY} 5 s: {c['solve_ivp_s']:.3f} s "
              f"({c['solve_ivp_events']} events): {c['ratio_no_sliding']:.0f}x without, "
              f"{c['ratio_sliding']:.1f}x with sliding orbits")
    print(f"  solve_ivp ({r['solve_ivp_setup']}): {r['solve_ivp_s']:.3f} s, "
          f"{r['solve_ivp_events']} events")
    for name, b in r["baselines"].items():
        q = r["ratios_by_baseline"][name]
        runs = b.get("runs_s", [b["seconds"]])
        each = (" (median of " + ", ".join(f"{t:.3f}" for t in runs) + " s)"
                if len(runs) > 1 else "")
        print(f"    solve_ivp {name}: {b['seconds']:.3f} s{each}, {b['events']} events; "
              f"predict {q['no_sliding']:.0f}x faster without sliding orbits, "
              f"{q['sliding']:.1f}x with")
    t0, t1 = r["targets"]["no_sliding_orbits"], r["targets"]["with_sliding_orbits"]
    print(f"  ratio predict (no sliding orbits) vs solve_ivp: "
          f"{r['ratio_no_sliding_vs_solve_ivp']:.0f}x (of minima "
          f"{r['ratio_no_sliding_vs_solve_ivp_min']:.0f}x); target <= {t0[0]:g} ms and "
          f">= {t0[1]:g}x: {'met' if r['meets_no_sliding'] else 'MISSED'}")
    print(f"  ratio predict (with sliding orbits) vs solve_ivp: "
          f"{r['ratio_sliding_vs_solve_ivp']:.0f}x (of minima "
          f"{r['ratio_sliding_vs_solve_ivp_min']:.0f}x); target <= {t1[0]:g} ms and "
          f">= {t1[1]:g}x: {'met' if r['meets_sliding'] else 'MISSED'}")
    print(f"  ratio predict (with sliding orbits) vs simulate() {r['simulate_steady_duration_s']:g} s "
          f"to steady state ({r['simulate_steady_s']:.3f} s): "
          f"{r['ratio_sliding_vs_simulate_steady']:.1f}x")
    if r.get("census_median_s"):
        print(f"  predict with sliding orbits and the attractor census (for information): "
              f"{1e3 * r['census_median_s']:.2f} ms, {r['solve_ivp_s'] / r['census_median_s']:.1f}x "
              f"faster than solve_ivp, {r['simulate_steady_s'] / r['census_median_s']:.1f}x "
              f"faster than simulate() {r['simulate_steady_duration_s']:g} s")
    a = r["steady_vs_sliding_orbit"]
    if a:
        print(f"  agreement: simulated {a['sim_frequency_hz']:.6f} Hz, {a['sim_amplitude_deg']:.4f} deg, "
              f"{a['sim_sliding_percent']:.2f} % sliding (periodic {a['sim_periodic']}); "
              f"sliding orbit {a['orbit_frequency_hz']:.6f} Hz, {a['orbit_amplitude_deg']:.4f} deg, "
              f"{a['orbit_sliding_percent']:.2f} %")
    nk = r.get("numpy_kernels")
    if nk:
        print(f"  with the numpy reference kernels: {1e3 * nk['no_sliding_median_s']:.2f} / "
              f"{1e3 * nk['sliding_median_s']:.2f} ms without / with orbits; the compiled "
              f"kernels are {nk['speedup_no_sliding']:.1f}x / {nk['speedup_sliding']:.1f}x "
              "faster")
    la, lb = r["loadavg_before"], r["loadavg_after"]
    print(f"  load average before {la[0]:.2f} {la[1]:.2f} {la[2]:.2f}, after "
          f"{lb[0]:.2f} {lb[1]:.2f} {lb[2]:.2f}")
    if profiles:
        for name, text in r["profiles"].items():
            print(f"--- cProfile of predict ({name}), top cumulative ---")
            print(text)


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--profile", action="store_true", help="always print the profiles")
    ap.add_argument("--all-cases", action="store_true",
                    help="only time every paper case against its own solve_ivp run")
    a = ap.parse_args()
    if a.all_cases:
        report_all_cases(bench_all_cases())
        raise SystemExit(0)
    result = run(quick=a.quick)
    if a.profile:
        from castor_tsypkin.castor import paper_case

        # profile the same call that is timed
        p5 = paper_case(5)
        result["profiles"].setdefault(
            "no_sliding", _profile(lambda: full_predict(p5, sliding_orbits=False)))
        result["profiles"].setdefault("sliding", _profile(lambda: full_predict(p5), 5))
    report(result)
