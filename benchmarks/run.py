"""Run every benchmark in one go and print every ratio measured in this run.

``python benchmarks/run.py [--quick] [--markdown FILE] [--only NAME ...] [--against REF]``

Imports each ``benchmarks/bench_*.py`` that exists, calls its ``run(quick)`` and prints:

* the exact locus against truncated sums (``bench_locus``);
* predict against simulate-to-steady-state and against ``solve_ivp`` (``bench_predict``);
* simulate against ``solve_ivp`` with events (``bench_simulate``);
* sweep throughput (``bench_sweep``, when it exists);

then a Markdown table with the machine (CPU model from /proc/cpuinfo, cores, Python,
numpy, scipy and python-control versions) and the load average before and after each
benchmark (the machine is shared, so load inflates timings; each benchmark reports the
median and the minimum of repeated runs).  ``--markdown FILE`` also writes the table.

Each benchmark runs in a fresh Python process, as a user's script would call the
toolkit: run in one process after the locus benchmark (whose 10000-frequency, N = 1000
sums fill ~160 MB and the caches), ``predict`` was measured 7 % slower, for as long as
the process lived.

``--against REF`` (a git ref, e.g. ``c65463f``) times the code of ``REF`` beside the
working tree in the same run: ``REF`` is checked out with ``git worktree add`` into a
temporary directory, every benchmark (this tree's script, the same measurement for both)
runs in a fresh process once per tree and round, the two trees interleaved (``--rounds``
rounds, default 3, or 1 with ``--quick``), with ``PYTHONPATH`` set to the tree whose code
is timed.  It prints the headline figures of both columns (the median over the rounds)
and their ratio, and removes the temporary worktree afterwards.  The first round of a
fresh ``REF`` checkout also compiles its numba kernels (outside the timed calls).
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
import importlib.util
import pathlib
import platform
import sys
import time
import traceback

HERE = pathlib.Path(__file__).resolve().parent
ORDER = ("bench_locus", "bench_predict", "bench_simulate", "bench_sweep")


def machine() -> dict:
    """CPU model, core count and library versions."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in pathlib.Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import numpy
    import scipy

    try:
        import control

        ctl = control.__version__
    except ImportError:  # pragma: no cover
        ctl = "-"
    try:
        import numba

        nb = numba.__version__
    except ImportError:  # pragma: no cover
        nb = "- (numpy kernels)"
    return {"cpu": cpu, "cores": os.cpu_count(), "python": platform.python_version(),
            "numpy": numpy.__version__, "scipy": scipy.__version__, "control": ctl,
            "numba": nb, "kernel": "compiled",
            "platform": platform.platform(),
            "blas_threads": os.environ.get("OPENBLAS_NUM_THREADS", "default")}


def discover(only=None):
    names = sorted(p.stem for p in HERE.glob("bench_*.py"))
    names = [n for n in ORDER if n in names] + [n for n in names if n not in ORDER]
    if only:
        names = [n for n in names if n in only or n.removeprefix("bench_") in only]
    return names


def run_isolated(name, quick, tree=None, quiet=False):
    """``load(name).run(quick)`` in a fresh Python process (its report goes to this
    process's stdout, or nowhere with ``quiet``); the result comes back pickled.
    ``tree``: the source tree whose ``castor_tsypkin`` is imported (first on
    ``PYTHONPATH``); default the environment as it is."""
    import pickle
    import subprocess
    import tempfile

    env = cwd = None
    if tree is not None:
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join(
            [str(tree)] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
        cwd = str(tree)             # "python -c" puts the current directory first
    with tempfile.TemporaryDirectory() as tmp:
        out = pathlib.Path(tmp) / "result.pickle"
        code = ("import pickle, sys; sys.path.insert(0, sys.argv[1]); from run import load; "
                "r = load(sys.argv[2]).run(quick=sys.argv[3] == '1'); "
                "import castor_tsypkin; "
                "pickle.dump((castor_tsypkin.__file__, r), open(sys.argv[4], 'wb'))")
        proc = subprocess.run([sys.executable, "-c", code, str(HERE), name,
                               "1" if quick else "0", str(out)], check=False, env=env,
                              cwd=cwd, stdout=subprocess.DEVNULL if quiet else None,
                              stderr=subprocess.PIPE if quiet else None, text=True)
        if proc.returncode != 0:
            # quiet (the --against rounds): the error's last line, not its traceback (a
            # benchmark newer than the reference tree fails to import there)
            last = (proc.stderr or "").strip().splitlines()[-1:] or [""]
            raise RuntimeError(f"{name} exited with status {proc.returncode}"
                               + (f": {last[0]}" if last[0] else ""))
        with open(out, "rb") as fh:
            path, result = pickle.load(fh)
        if tree is not None and not pathlib.Path(path).resolve().is_relative_to(
                pathlib.Path(tree).resolve()):
            raise RuntimeError(f"{name} imported castor_tsypkin from {path}, not from {tree}")
        return result


def load(name):
    spec = importlib.util.spec_from_file_location(name, HERE / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


# --------------------------------------------------------------- ratio extraction
def _x(v):
    return f"{v:.1f}x" if v < 100 else f"{v:.0f}x"


def rows_locus(r):
    v = r["locus_values"]
    rows = [("exact locus vs truncated sums",
             f"exact locus, {v['n_frequencies']} freqs vs python-control N={v['harmonics']} "
             f"(case {v['case']})",
             f"{1e3 * v['t_exact_s']:.2f} ms vs {1e3 * v['t_truncated_s']:.1f} ms",
             _x(v["speedup_vs_truncated"]), f">= {v['target_speedup']:g}x",
             v["meets_target"]),
            ("exact locus vs truncated sums",
             "exact locus vs plain python-control loop over k",
             f"{1e3 * v['t_exact_s']:.2f} ms vs {1e3 * v['t_baseline_loop_s']:.1f} ms",
             _x(v["speedup_vs_baseline"]), "", None),
            ("exact locus accuracy",
             "max rel. error vs expm reference, >=1e-3 from poles: exact / N=1000",
             f"{v['exact_error_away_from_poles']['max_rel_error']:.1e} / "
             f"{v['truncated_error_away_from_poles']['max_rel_error']:.1e}", "", "", None)]
    for name, c in r["crossings"].items():
        rows.append(("crossing search", f"all crossings 1-40 Hz, {name}",
                     f"{c['median_ms']:.2f} ms (min {c['min_ms']:.2f})", "",
                     f"<= {c['target_ms']:g} ms", c["meets_target"] if name == "case5" else None))
    return rows


def rows_predict(r):
    c5 = r["cases"][5] if 5 in r["cases"] else r["cases"]["5"]
    rows = [("predict vs solve_ivp",
             "full predict case 5 without sliding orbits vs solve_ivp RK45 5 s",
             f"{1e3 * c5['no_sliding_median_s']:.2f} ms vs {r['solve_ivp_s']:.3f} s",
             _x(r["ratio_no_sliding_vs_solve_ivp"]), "<= 5 ms, >= 500x", r["meets_no_sliding"]),
            ("predict vs solve_ivp",
             "full predict case 5 with sliding orbits vs solve_ivp RK45 5 s",
             f"{1e3 * c5['sliding_median_s']:.2f} ms vs {r['solve_ivp_s']:.3f} s",
             _x(r["ratio_sliding_vs_solve_ivp"]), "<= 20 ms, >= 150x", r["meets_sliding"]),
            ("predict vs simulate-to-steady-state",
             f"predict case 5 with sliding orbits vs simulate() "
             f"{r['simulate_steady_duration_s']:g} s",
             f"{1e3 * c5['sliding_median_s']:.2f} ms vs {r['simulate_steady_s']:.3f} s",
             _x(r["ratio_sliding_vs_simulate_steady"]), "", None)]
    if r.get("census_median_s"):
        rows.append(("predict with the attractor census (information)",
                     "predict case 5 with sliding orbits and the census vs "
                     "solve_ivp RK45 5 s",
                     f"{1e3 * r['census_median_s']:.2f} ms vs {r['solve_ivp_s']:.3f} s",
                     _x(r["solve_ivp_s"] / r["census_median_s"]), "", None))
    for name, b in r.get("baselines", {}).items():
        if name == "RK45":
            continue
        q = r["ratios_by_baseline"][name]
        rows.append(("predict vs solve_ivp (information)",
                     f"full predict case 5 vs solve_ivp {name} 5 s ({b['seconds']:.3f} s)",
                     f"{1e3 * c5['no_sliding_median_s']:.2f} / "
                     f"{1e3 * c5['sliding_median_s']:.2f} ms without / with orbits",
                     f"{_x(q['no_sliding'])} / {_x(q['sliding'])}", "", None))
    a = r.get("steady_vs_sliding_orbit")
    if a:
        rows.append(("predict vs simulate-to-steady-state", "sliding orbit vs simulated steady "
                     "state: frequency", f"{a['orbit_frequency_hz']:.6f} vs "
                     f"{a['sim_frequency_hz']:.6f} Hz", f"rel diff {a['rel_frequency_diff']:.1e}",
                     "", None))
    for case, c in r["cases"].items():
        if int(case) == 5:
            continue
        rows.append(("predict (information)",
                     f"predict case {case}: {c['n_cycles']} cycles, vs its own solve_ivp "
                     f"RK45 5 s ({c['solve_ivp_s']:.3f} s)",
                     f"{1e3 * c['no_sliding_median_s']:.2f} ms / "
                     f"{1e3 * c['sliding_median_s']:.2f} ms with orbits",
                     f"{c['ratio_no_sliding']:.0f}x / {c['ratio_sliding']:.1f}x", "", None))
    return rows


def rows_simulate(r):
    return [("simulate vs solve_ivp",
             f"simulate case {r['case']} {r['duration_s']:g} s vs solve_ivp DOP853 rtol 1e-10",
             f"{1e3 * r['wall_ours_s']:.1f} ms vs {1e3 * r['wall_scipy_s']:.0f} ms",
             _x(r["speedup"]), f">= {r['target_speedup']:g}x", r["meets_target"]),
            ("simulate accuracy", "max state error vs mpmath 32 digits: ours / solve_ivp",
             f"{r['state_err_ours_vs_mp']:.1e} / {r['state_err_scipy_vs_mp']:.1e}", "", "", None)]


def rows_sweep(r):
    return [("sweep throughput",
             f"{r['points']} points on {r['workers']} workers ({r['crossings']} crossings)",
             f"{r['seconds']:.2f} s, {r['points_per_s']:.0f} points/s",
             f"1e4 points -> {r['projected_s_for_1e4']:.1f} s", "1e4 points <= 30 s",
             r["projected_s_for_1e4"] <= r.get("target_s_for_1e4", 30.0))]


def rows_continuation(r):
    return [("continuation vs sweep", "case 5, v = 5-45 m/s, 100 steps: full diagram "
             f"({r['full_branches']} branches, {r['full_bifurcations']} bifurcations) vs "
             "sweep what='orbits' of the same 100 values",
             f"{r['full_s']:.2f} s vs {r['sweep_orbits_s']:.2f} s",
             f"{r['full_s'] / r['sweep_orbits_s']:.2f}x the sweep", "< 2 s",
             r["full_s"] < 2.0)]


def rows_generic(name, r, prefix=""):
    """Any other benchmark: every numeric entry whose key says ratio/speedup/per_s."""
    rows = []
    for k, v in (r or {}).items():
        if isinstance(v, dict):
            rows += rows_generic(name, v, prefix=f"{prefix}{k}.")
        elif isinstance(v, (int, float)) and any(s in k for s in ("ratio", "speedup", "per_s")):
            rows.append((name, f"{prefix}{k}", f"{v:.4g}", "", "", None))
    return rows


EXTRACT = {"bench_locus": rows_locus, "bench_predict": rows_predict,
           "bench_simulate": rows_simulate, "bench_sweep": rows_sweep,
           "bench_continuation": rows_continuation}


# --------------------------------------------------------------- --against REF
def headlines(name, r):
    """``{figure: value}``: the headline figures of one benchmark result, the ones
    ``--against`` compares: times (smaller is better) and, marked ``[x]``, the
    benchmark's own speed-up ratios (larger is better)."""
    if r is None:
        return {}
    out = {}
    if name == "bench_predict":
        for case, c in r["cases"].items():
            out[f"predict case {case} without sliding orbits [ms]"] = 1e3 * c["no_sliding_median_s"]
            out[f"predict case {case} with sliding orbits [ms]"] = 1e3 * c["sliding_median_s"]
        out["simulate case 5 to steady state [ms]"] = 1e3 * r["simulate_steady_s"]
        if r.get("census_median_s"):
            out["predict case 5 with orbits and the census [ms]"] = 1e3 * r["census_median_s"]
        # the headline ratios against solve_ivp (larger is better)
        out["ratio vs solve_ivp RK45, case 5 without orbits [x]"] = \
            r["ratio_no_sliding_vs_solve_ivp"]
        out["ratio vs solve_ivp RK45, case 5 with orbits [x]"] = r["ratio_sliding_vs_solve_ivp"]
    elif name == "bench_locus":
        v = r["locus_values"]
        out[f"exact locus, {v['n_frequencies']} freqs [ms]"] = 1e3 * v["t_exact_s"]
        for cname, c in r["crossings"].items():
            out[f"crossing search 1-40 Hz, {cname} [ms]"] = c["median_ms"]
    elif name == "bench_simulate":
        out[f"simulate case {r['case']} {r['duration_s']:g} s [ms]"] = 1e3 * r["wall_ours_s"]
    elif name == "bench_sweep":
        out[f"sweep of {r['points']} points [s]"] = r["seconds"]
    elif name == "bench_continuation":
        out["continuation case 5, full diagram, 100 steps [s]"] = r["full_s"]
        out["continuation case 5, orbit branches only [s]"] = r["orbits_s"]
        out["continuation case 5, plain trace [s]"] = r["trace_s"]
        out["sweep what='orbits', same 100 values [s]"] = r["sweep_orbits_s"]
        out["full diagram / sweep what='orbits' (same run)"] = r["full_s"] / r["sweep_orbits_s"]
    return out


def _git(*args, cwd=HERE):
    import subprocess

    return subprocess.run(["git", *args], cwd=cwd, check=True, capture_output=True,
                          text=True).stdout.strip()


def against(ref, names, quick, rounds):
    """Time ``names`` in this tree and in a temporary worktree of ``ref``, interleaved;
    returns ``(label, rows)`` with rows ``(benchmark, figure, ours, theirs)``."""
    import shutil
    import signal
    import statistics
    import tempfile

    # a terminated run still removes its temporary worktree (the finally below)
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    top = pathlib.Path(_git("rev-parse", "--show-toplevel"))
    label = _git("rev-parse", "--short", ref)
    tmp = pathlib.Path(tempfile.mkdtemp(prefix="castor_against_"))
    wt = tmp / label
    _git("worktree", "add", "--detach", str(wt), label, cwd=top)
    try:
        got = {name: {"ours": [], "theirs": []} for name in names}
        for k in range(rounds):
            for name in names:
                # interleaved: a slow phase of the shared machine hits both columns
                for side, tree in (("ours", top), ("theirs", wt)):
                    t0 = time.perf_counter()
                    try:
                        r = run_isolated(name, quick, tree=tree, quiet=True)
                    except RuntimeError as exc:
                        print(f"  {name} ({side}, round {k + 1}): {exc}")
                        continue
                    got[name][side].append(headlines(name, r))
                    print(f"  {name}: {'working tree' if side == 'ours' else label}, "
                          f"round {k + 1}/{rounds}, {time.perf_counter() - t0:.1f} s",
                          flush=True)
        rows = []
        for name in names:
            ours, theirs = got[name]["ours"], got[name]["theirs"]
            keys = [key for key in (ours[0] if ours else {}) if theirs and key in theirs[0]]
            for key in keys:
                a = statistics.median(h[key] for h in ours if key in h)
                b = statistics.median(h[key] for h in theirs if key in h)
                rows.append((name, key, a, b))
        return label, rows
    finally:
        try:
            _git("worktree", "remove", "--force", str(wt), cwd=top)
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
            _git("worktree", "prune", cwd=top)


def against_markdown(label, rows, rounds, quick):
    out = [f"### Working tree against {label}", "",
           f"`python benchmarks/run.py --against {label}{' --quick' if quick else ''}`: "
           f"median of {rounds} interleaved round(s) per tree; ratio = working tree / "
           f"{label} (for times, below 1 is faster; for the [x] speed-ups, above 1 is "
           f"better).", "",
           f"| benchmark | figure | working tree | {label} | ratio |", "|---|---|---|---|---|"]
    for name, key, a, b in rows:
        out.append(f"| {name} | {key} | {a:.3f} | {b:.3f} | {a / b:.2f} |")
    return "\n".join(out) + "\n"


def markdown(mach, results, quick):
    out = ["## Benchmarks", "",
           f"Measured with `python benchmarks/run.py{' --quick' if quick else ''}` on "
           f"{mach['cpu']}, {mach['cores']} cores; Python {mach['python']}, numpy "
           f"{mach['numpy']}, scipy {mach['scipy']}, python-control {mach['control']}, "
           f"numba {mach['numba']} ({mach['kernel']} kernels) "
           f"({mach['platform']}), OPENBLAS_NUM_THREADS={mach['blas_threads']}.  "
           f"The machine is shared: timings are medians of repeated "
           f"runs and the load average is listed per benchmark.", "",
           "| benchmark | what | times | ratio | target | met |",
           "|---|---|---|---|---|---|"]
    for name, res in results.items():
        for what, desc, times, ratio, target, met in res["rows"]:
            m = "" if met is None else ("yes" if met else "**no**")
            out.append(f"| {what} | {desc} | {times} | {ratio} | {target} | {m} |")
    out += ["", "| benchmark | wall time | load average before | after | status |",
            "|---|---|---|---|---|"]
    for name, res in results.items():
        lb, la = res["load_before"], res["load_after"]
        out.append(f"| {name} | {res['wall_s']:.1f} s | {lb[0]:.2f} {lb[1]:.2f} {lb[2]:.2f} | "
                   f"{la[0]:.2f} {la[1]:.2f} {la[2]:.2f} | {res['status']} |")
    return "\n".join(out) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats and smaller problems")
    ap.add_argument("--markdown", metavar="FILE", help="also write the Markdown table to FILE")
    ap.add_argument("--only", nargs="+", metavar="NAME", help="run only these benchmarks")
    ap.add_argument("--reports", action="store_true",
                    help="also print each benchmark's own detailed report")
    ap.add_argument("--against", metavar="REF",
                    help="also time the code of git ref REF beside this tree, interleaved")
    ap.add_argument("--rounds", type=int, default=None,
                    help="with --against: interleaved rounds per tree (default 3, --quick 1)")
    a = ap.parse_args(argv)
    sys.path.insert(0, str(HERE))
    if a.against:
        rounds = a.rounds or (1 if a.quick else 3)
        if rounds < 1:
            ap.error(f"--rounds must be >= 1, got {rounds}")
        label, rows = against(a.against, discover(a.only), a.quick, rounds)
        md = against_markdown(label, rows, rounds, a.quick)
        print()
        print(md)
        if a.markdown:
            pathlib.Path(a.markdown).write_text(md)
            print(f"wrote {a.markdown}")
        return 0 if rows else 1
    mach = machine()
    print(f"machine: {mach['cpu']}, {mach['cores']} cores, Python {mach['python']}, numpy "
          f"{mach['numpy']}, scipy {mach['scipy']}, python-control {mach['control']}, "
          f"numba {mach['numba']} ({mach['kernel']} kernels), "
          f"OPENBLAS_NUM_THREADS={mach['blas_threads']}")
    results = {}
    for name in discover(a.only):
        print(f"\n=== {name} ===", flush=True)
        lb = os.getloadavg()
        t0 = time.perf_counter()
        try:
            mod = load(name)
            r = run_isolated(name, a.quick)
            status = "ok"
        except Exception as exc:  # a broken benchmark must not hide the others
            traceback.print_exc()
            r, status = None, f"failed: {type(exc).__name__}: {exc}"
        wall = time.perf_counter() - t0
        la = os.getloadavg()
        rows = []
        if r is not None:
            try:
                rows = EXTRACT.get(name, lambda rr: rows_generic(name, rr))(r)
            except (KeyError, TypeError) as exc:   # result layout changed: fall back
                print(f"({name}: unexpected result layout, {exc!r}; generic extraction)")
                rows = rows_generic(name, r)
            if a.reports:
                rep = getattr(mod, "report", None) or getattr(mod, "_report", None)
                if rep is not None:
                    rep(r)
        for what, desc, times, ratio, target, met in rows:
            flag = "" if met is None else ("  [met]" if met else "  [MISSED]")
            print(f"  {desc}: {times}" + (f"  ratio {ratio}" if ratio else "")
                  + (f"  target {target}" if target else "") + flag)
        if name == "bench_predict" and r is not None:
            for pname, text in r.get("profiles", {}).items():
                print(f"  --- predict ({pname}) missed its target; cProfile, top cumulative:")
                body = [ln for ln in text.splitlines() if ln.strip()][3:16]
                print("\n".join("    " + ln for ln in body))
        print(f"  [{wall:.1f} s, load average {lb[0]:.2f} -> {la[0]:.2f}]")
        results[name] = {"rows": rows, "result": r, "status": status, "wall_s": wall,
                         "load_before": lb, "load_after": la}
    md = markdown(mach, results, a.quick)
    print()
    print(md)
    if a.markdown:
        pathlib.Path(a.markdown).write_text(md)
        print(f"wrote {a.markdown}")
    return 0 if all(r["status"] == "ok" for r in results.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
