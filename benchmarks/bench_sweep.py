"""Sweep throughput: exact locus, 1-40 Hz, every crossing with its checks.

``python benchmarks/bench_sweep.py [--quick]`` sweeps case 5 over a (k, alpha) grid --
1e4 points (100 x 100; 1e3 with ``--quick``) -- with the default 2-worker process pool,
and prints points/s.  ``run(quick=False) -> dict`` is the importable form.
"""
from __future__ import annotations

import os
import sys
import time

import numpy as np

__all__ = ["run"]


def run(quick=False, workers=2):
    """Time one sweep; returns ``{"points", "seconds", "points_per_s", "crossings", ...}``."""
    from castor_tsypkin.castor import paper_case
    from castor_tsypkin.studies import sweep

    n = 32 if quick else 100
    axes = {"k": np.geomspace(1e4, 1e6, n), "alpha_deg": np.linspace(5.0, 30.0, n)}
    t0 = time.perf_counter()
    res = sweep(paper_case(5), axes, what="predict", workers=workers)
    dt = time.perf_counter() - t0
    ncross = int(res.n_crossings.sum())
    return {"points": res.size, "seconds": dt, "points_per_s": res.size / dt,
            "crossings": ncross, "crossings_per_s": ncross / dt, "workers": workers,
            "cpus": os.cpu_count(), "oscillating_points": int(res.has_oscillation.sum()),
            "target_s_for_1e4": 30.0, "projected_s_for_1e4": 1e4 / (res.size / dt)}


if __name__ == "__main__":
    r = run(quick="--quick" in sys.argv)
    print(f"sweep: {r['points']} points ({r['crossings']} crossings, all checked) in "
          f"{r['seconds']:.2f} s on {r['workers']} workers: {r['points_per_s']:.0f} points/s, "
          f"{r['crossings_per_s']:.0f} crossings/s; 1e4 points -> {r['projected_s_for_1e4']:.1f} s "
          f"(target <= 30 s)")
