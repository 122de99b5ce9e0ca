"""Continuation of case 5 over v = 5-45 m/s against a sweep of the same 100 values.

``python benchmarks/bench_continuation.py`` times, in one process:

* the full bifurcation diagram (every branch of the census, every bifurcation located
  and switched at), ``steps=100``;
* the orbit branches only (``kinds=("symmetric_orbit", "asymmetric_orbit")``, the
  wobble oscillation and its symmetry-breaking pair), ``steps=100``;
* the symmetric orbit branches found at v = 5 only, traced without census or
  bifurcation location (``census=0, detect=False``): the plain continuation;
* ``sweep(case 5, {"v": 100 values}, what="orbits")`` in-process (one worker), which
  computes the same orbits point by point from the Tsypkin candidates;
* ``sweep(..., what="predict")`` (no orbits, batched), for scale.

``run() -> dict`` is the importable form.  The last line prints the ratio of the full
diagram's time to the orbit sweep's, both measured in this run.

Measured with ``python benchmarks/run.py --only continuation --against 677f8a7 --rounds
3`` (median of 3 interleaved rounds per tree, shared 2-core machine at load average
~1.6-1.9; 677f8a7 is the tree before the corrector and location changes of issue #10)::

                                                   677f8a7  this tree
    full diagram, steps=100 (17 branches, 24
      bifurcations located)                        2.43 s   1.90 s
    orbit branches only                            1.34 s   1.00 s
    symmetric orbit branches from v = 5, traced
      only (3 branches, 162 points)                0.19 s   0.20 s
    sweep what='orbits', same 100 values           1.93 s   2.02 s
    full diagram / sweep what='orbits'             1.27     0.94

and alone on the quiet machine (load 0.7): full diagram 1.90 s (959 points), orbit
branches 1.07 s, plain trace 0.19 s, sweep what='orbits' 1.78 s (ratio 1.07).  The
Filippov flows built went from 1694 to 1207: the orbit corrector keeps ``p`` after its
first bordered step and finishes by Newton at that fixed ``p``, solves a converged point
at its last iterate's ``p``, corrects at fixed ``p`` wherever the tangent's ``p`` share is
above 0.1, and the segment-change bisection evaluates only the Newton solves.  The 2 s
goal of issue #10 is met; the 1.6 s aimed at is not: what is left is spread over the
~800 points of the eight Tsypkin cycle candidates (~0.7 s, the exact cycle build per
point), the bisections of segment changes (~0.3 s, 27 evaluations each), the asymmetric
branches and the pitchfork switching (~0.8 s).
"""
from __future__ import annotations

import sys
import time

import numpy as np

__all__ = ["run"]


def _best(fn, repeat):
    times = []
    out = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


def run(quick=False, repeat=None):
    """Time the case-5 continuation and the sweeps of the same 100 values (best of
    ``repeat``: 1 with ``quick``, else 2); ``run(quick)`` is what ``run.py`` calls."""
    repeat = (1 if quick else 2) if repeat is None else repeat
    from castor_tsypkin import paper_case, sweep
    from castor_tsypkin.studies.continuation import continuation

    p = paper_case(5)
    vs = np.linspace(5.0, 45.0, 100)
    continuation(p, "v", (5.0, 40.0), steps=10, census=0)       # warm caches
    t_full, full = _best(lambda: continuation(p, "v", (5.0, 45.0), steps=100), repeat)
    t_orb, orb = _best(lambda: continuation(p, "v", (5.0, 45.0), steps=100,
                                            kinds=("symmetric_orbit", "asymmetric_orbit")),
                       repeat)
    t_tr, tr = _best(lambda: continuation(p, "v", (5.0, 45.0), steps=100, census=0,
                                          kinds=("symmetric_orbit",), detect=False), repeat)
    t_sw, sw = _best(lambda: sweep(p, {"v": vs}, what="orbits", executor="serial"), repeat)
    t_swp, _ = _best(lambda: sweep(p, {"v": vs}, what="predict", executor="serial"), repeat)
    n_full = sum(len(b.points) for b in full.branches)
    n_orb = sum(len(b.points) for b in orb.branches)
    return {"full_s": t_full, "full_points": n_full, "full_branches": len(full.branches),
            "full_bifurcations": len(full.bifurcations),
            "orbits_s": t_orb, "orbit_points": n_orb, "orbit_branches": len(orb.branches),
            "orbit_bifurcations": len(orb.bifurcations),
            "trace_s": t_tr, "trace_points": sum(len(b.points) for b in tr.branches),
            "trace_branches": len(tr.branches),
            "sweep_orbits_s": t_sw, "sweep_predict_s": t_swp, "values": vs.size,
            "pitchforks": [b.value for b in full.of_type("pitchfork")]}


if __name__ == "__main__":
    r = run(quick="--quick" in sys.argv)
    print(f"full diagram, steps=100: {r['full_s']:.2f} s ({r['full_branches']} branches, "
          f"{r['full_points']} points, {r['full_bifurcations']} bifurcations located)")
    print(f"orbit branches only, steps=100: {r['orbits_s']:.2f} s ({r['orbit_branches']} "
          f"branches, {r['orbit_points']} points, {r['orbit_bifurcations']} bifurcations)")
    print(f"symmetric orbit branches from v = 5, traced only (no census, no location), "
          f"steps=100: {r['trace_s']:.2f} s ({r['trace_branches']} branches, "
          f"{r['trace_points']} points)")
    print(f"sweep what='orbits', same {r['values']} values, one process: {r['sweep_orbits_s']:.2f} s")
    print(f"sweep what='predict' (no orbits, batched): {r['sweep_predict_s']:.2f} s")
    print("pitchforks at v =", ", ".join(f"{v:.8f}" for v in r["pitchforks"]))
    print(f"full diagram / sweep what='orbits': {r['full_s'] / r['sweep_orbits_s']:.2f}")
