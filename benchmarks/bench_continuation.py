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

Measured (one run of both trees, the shared 2-core machine at load average ~2.4-3.0;
"before" is the continuation without the per-value LRU of systems, flows and modal data
and without the dip check before location)::

                                                   before   after
    full diagram, steps=100 (17 branches, 941 points,
      24 bifurcations located)                     3.07 s   2.49 s
    orbit branches only (7 branches, 321 points)   1.28 s   1.27 s
    symmetric orbit branches from v = 5, traced
      only (3 branches, 162 points)                0.18 s   0.18 s
    sweep what='orbits', same 100 values           1.75 s   1.84 s
    sweep what='predict' (no orbits, batched)      0.12 s   0.12 s
    full diagram / sweep what='orbits'             1.75     1.36

The times move with the machine's load by up to a factor of two (the full diagram took
2.3-3.7 s after, 3.0-4.8 s before, over the runs of 20 minutes); the ratio to the sweep of
the same run is the steadier figure.  The 2 s goal of issue #10 is met by the plain
trace and not by the full diagram, whose time goes into the ~1700 Filippov flows of the
bordered corrector's iterates, the bisection of segment changes and the Brent location,
each at a parameter value of its own.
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
