"""Benchmarks of the Tsypkin locus engine (issue 3).

(a) The exact (N -> infinity) locus of paper case 5 at 10^4 frequencies in 1-40 Hz
    against python-control sums truncated at N = 1000 odd harmonics at the same
    frequencies, both as :func:`truncated_locus` (vectorised over omega and k) and as a
    plain python-control baseline (``G(1j * k * w)`` called once per harmonic k).
    Reported: wall times, the time ratios, and the maximum error of each against a
    tight reference, the exact locus through the independent matrix-exponential path
    (``_exact_expm``; the default path for case 5 is the modal tanh formula).
    Target: exact >= 10x faster than N = 1000.
(b) All crossings of paper case 5 in 1-40 Hz (:func:`~castor_tsypkin.relay.crossings.locus_crossings`): median wall time
    over repeated runs.  Target: <= 5 ms.  Case 1 (Jordan block at 0, so the expm path)
    is timed too, for information.

Run ``python benchmarks/bench_locus.py [--quick] [--profile]``.
"""
from __future__ import annotations

import argparse
import cProfile
import io
import pstats

import numpy as np
from _common import timeit

__all__ = ["run", "bench_locus_values", "bench_crossings"]

TARGET_SPEEDUP = 10.0
TARGET_CROSSINGS_MS = 5.0


def _pole_distance(rs, w):
    """Relative distance of each omega [rad/s] to the nearest locus pole omega_n/k."""
    lam = np.linalg.eigvals(rs.A)
    wn = lam.imag[(lam.imag > 0) & (np.abs(lam.real) <= 1e-9 * np.abs(lam))]
    if wn.size == 0:
        return np.full(w.shape, np.inf)
    out = np.full(w.shape, np.inf)
    for x in wn:
        r = x / w
        k = 2 * np.floor(r / 2) + 1
        d = np.minimum(np.abs(r / k - 1), np.abs(r / (k + 2) - 1))
        out = np.minimum(out, d)
    return out


def _errors(F, ref, mask):
    ok = mask & np.isfinite(F) & np.isfinite(ref)
    abs_err = np.abs(F[ok] - ref[ok])
    return {"max_abs_error": float(abs_err.max()),
            "max_rel_error": float((abs_err / np.abs(ref[ok])).max())}


def bench_locus_values(n_freq=10_000, harmonics=1000, repeats=5, case=5):
    """Benchmark (a): exact locus vs N-harmonic python-control sums at ``n_freq`` points."""
    import control  # noqa: F401  (import cost outside the timings)

    from castor_tsypkin.castor import paper_case
    from castor_tsypkin.relay.locus import _exact_expm, exact_locus, truncated_locus

    rs = paper_case(case).relay_system()
    w = 2 * np.pi * np.geomspace(1.0, 40.0, n_freq)
    G = rs.tf
    k = np.arange(1, 2 * harmonics, 2, dtype=float)

    def baseline():
        F = np.zeros(w.size, complex)
        for kk in k:
            g = G(1j * kk * w, warn_infinite=False)
            F += g.real + 1j * g.imag / kk
        return F

    t_exact, t_exact_min = timeit(lambda: exact_locus(rs, w), 4 * repeats)
    t_trunc, t_trunc_min = timeit(lambda: truncated_locus(rs, w, harmonics), repeats)
    t_base, _ = timeit(baseline, 1)

    F_ex, sing = exact_locus(rs, w)
    F_tr, _ = truncated_locus(rs, w, harmonics)
    F_base = baseline()
    ref = _exact_expm(rs, w)
    dist = _pole_distance(rs, w)
    everywhere = ~sing
    away = everywhere & (dist > 1e-3)
    return {
        "case": case, "n_frequencies": int(n_freq), "harmonics": int(harmonics),
        "n_singular": int(sing.sum()),
        "t_exact_s": t_exact, "t_exact_min_s": t_exact_min,
        "t_truncated_s": t_trunc, "t_baseline_loop_s": t_base,
        "t_truncated_min_s": t_trunc_min,
        "speedup_vs_truncated": t_trunc / t_exact,
        "speedup_vs_truncated_min": t_trunc_min / t_exact_min,
        "speedup_vs_baseline": t_base / t_exact,
        "reference": "exact locus via batched expm (_exact_expm)",
        "exact_error": _errors(F_ex, ref, everywhere),
        "exact_error_away_from_poles": _errors(F_ex, ref, away),
        "truncated_error": _errors(F_tr, ref, everywhere),
        "truncated_error_away_from_poles": _errors(F_tr, ref, away),
        "baseline_error": _errors(F_base, ref, everywhere),
        "target_speedup": TARGET_SPEEDUP,
        "meets_target": bool(t_trunc / t_exact >= TARGET_SPEEDUP),
    }


def bench_crossings(repeats=50, cases=(5, 1), band_hz=(1.0, 40.0)):
    """Benchmark (b): median time of
    :func:`~castor_tsypkin.relay.crossings.locus_crossings` on paper cases in
    ``band_hz``."""
    from castor_tsypkin.castor import paper_case
    from castor_tsypkin.relay.crossings import locus_crossings

    out = {}
    for case in cases:
        rs = paper_case(case).relay_system()
        med, mn = timeit(lambda: locus_crossings(rs, band_hz), repeats)
        cr = locus_crossings(rs, band_hz)
        out[f"case{case}"] = {
            "median_ms": 1e3 * med, "min_ms": 1e3 * mn, "n_crossings": len(cr),
            "frequencies_hz": [round(c.frequency_hz, 6) for c in cr],
            "target_ms": TARGET_CROSSINGS_MS, "meets_target": bool(1e3 * med <= TARGET_CROSSINGS_MS),
        }
    return out


def profile_crossings(case=5, runs=50, top=15) -> str:
    """cProfile of :func:`~castor_tsypkin.relay.crossings.locus_crossings` on one case;
    returns the report text."""
    from castor_tsypkin.castor import paper_case
    from castor_tsypkin.relay.crossings import locus_crossings

    rs = paper_case(case).relay_system()
    locus_crossings(rs, (1.0, 40.0))
    pr = cProfile.Profile()
    pr.enable()
    for _ in range(runs):
        locus_crossings(rs, (1.0, 40.0))
    pr.disable()
    s = io.StringIO()
    pstats.Stats(pr, stream=s).sort_stats("tottime").print_stats(top)
    return s.getvalue()


def run(quick=False) -> dict:
    """Run both benchmarks; ``quick`` uses 2000 frequencies and fewer repeats."""
    if quick:
        values = bench_locus_values(n_freq=2000, repeats=3)
        crossings = bench_crossings(repeats=15)
    else:
        values = bench_locus_values()
        crossings = bench_crossings()
    return {"locus_values": values, "crossings": crossings}


def _report(res):
    v = res["locus_values"]
    print(f"(a) case {v['case']}: {v['n_frequencies']} frequencies in 1-40 Hz, "
          f"{v['n_singular']} on locus poles")
    print(f"    exact locus            {1e3 * v['t_exact_s']:9.2f} ms   "
          f"(min {1e3 * v['t_exact_min_s']:.2f} ms)")
    print(f"    truncated N={v['harmonics']:<5d}     {1e3 * v['t_truncated_s']:9.2f} ms   "
          f"ratio {v['speedup_vs_truncated']:.1f}x of medians, "
          f"{v['speedup_vs_truncated_min']:.1f}x of minima  (target >= {v['target_speedup']:g}x: "
          f"{'met' if v['meets_target'] else 'MISSED'})")
    print(f"    python-control loop    {1e3 * v['t_baseline_loop_s']:9.2f} ms   "
          f"ratio {v['speedup_vs_baseline']:.1f}x")
    print(f"    max error vs {v['reference']}:")
    for key, lab in (("exact", "exact"), ("truncated", f"N={v['harmonics']}"),
                     ("baseline", "loop")):
        e = v[f"{key}_error"]
        line = f"      {lab:>7}: abs {e['max_abs_error']:.2e}  rel {e['max_rel_error']:.2e}"
        if f"{key}_error_away_from_poles" in v:
            a = v[f"{key}_error_away_from_poles"]
            line += f"   (>=1e-3 from poles: abs {a['max_abs_error']:.2e}, rel {a['max_rel_error']:.2e})"
        print(line)
    for name, c in res["crossings"].items():
        verdict = "met" if c["meets_target"] else "MISSED"
        if name != "case5":
            verdict += " (for information; the target is set for case 5)"
        print(f"(b) {name}: {c['n_crossings']} crossings in 1-40 Hz, median "
              f"{c['median_ms']:.2f} ms (min {c['min_ms']:.2f} ms), target <= "
              f"{c['target_ms']:g} ms: {verdict}")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--profile", action="store_true", help="cProfile locus_crossings on case 5")
    a = ap.parse_args()
    result = run(quick=a.quick)
    _report(result)
    if a.profile or not result["crossings"]["case5"]["meets_target"]:
        print(profile_crossings())
