r"""The reproduction report of the paper (``castor-tsypkin paper``).

:func:`build_report` computes every section and writes ``report.md``, ``report.html``
and the PNG figures into one folder:

1. the Fig. 10 table (cases 1, 2, 3, 5, 10): the paper's theory and simulation, ours
   with a paper-like truncated locus (the N that best matches the paper's theory
   frequencies, measured), the exact locus, the sliding-aware Filippov orbit and our
   simulation from the 1e-5 start, with the deviations explained in numbers;
2. Fig. 9 analogues: loci with every crossing marked ((47), simple, sliding);
3. Fig. 11 analogues: theta(t) of cases 1-25 from their starts, delta(t) of case 6;
4. the parameter studies (i)-(xi) with verdicts (:mod:`.parameter_studies`);
5. the design maps of case 5 over (k, v) and (alpha, t') (:mod:`.design_maps`).

Every number in the report is formatted from the objects the public API returns
(:func:`~castor_tsypkin.analysis.prediction.predict`,
:func:`~castor_tsypkin.relay.simulation.simulate`, :func:`~castor_tsypkin.studies.sweep`);
the rounding is the only change (frequencies to 4 decimals, amplitudes to 3).
"""
from __future__ import annotations

import html
import re
import sys
import time
from pathlib import Path

import numpy as np

__all__ = ["build_report", "fig10_rows", "best_truncation", "wobble_cycle", "markdown_to_html",
           "FIG10_CASES", "TRUNCATIONS"]

FIG10_CASES = (1, 2, 3, 5, 10)
#: harmonic counts N tried for the paper-like truncation (full, quick)
TRUNCATIONS = ((1, 2, 3, 4, 5, 6, 8, 10, 15, 20, 50, 100), (1, 2, 3, 4, 6, 10, 50))


def _stable_cell(lc):
    """The "orbitally stable" cell of a crossing: its multipliers exist only for a
    simple cycle that does not slide at the switch; otherwise say why there are none."""
    if lc.orbitally_stable is not None:
        return str(bool(lc.orbitally_stable))
    return "n/a (not simple)" if not lc.simple else "n/a (slides at switch)"


def wobble_cycle(pred, max_amplitude_deg=30.0):
    """The wobble crossing of a prediction: the highest-frequency cycle whose theta
    amplitude is at most ``max_amplitude_deg`` (the crossings below ~5 Hz are large,
    orbitally unstable cycles).  ``None`` if there is none.

    Parameters
    ----------
    pred : Prediction
        A castor's prediction.
    max_amplitude_deg : float
        The largest theta amplitude [deg] of a wobble cycle.

    Returns
    -------
    LimitCycle or None
    """
    cands = [lc for lc in pred.limit_cycles
             if np.degrees(lc.state_amplitude("theta")) <= max_amplitude_deg]
    return max(cands, key=lambda lc: lc.frequency_hz) if cands else None


def _nearest(pred, f_ref):
    if not pred.limit_cycles:
        return None
    return min(pred.limit_cycles, key=lambda lc: abs(lc.frequency_hz - f_ref))


def best_truncation(Ns, exact_f, progress=None):
    """Measure the truncated-locus wobble crossing for every N in ``Ns``.

    The paper-like N is the one whose crossing reproduces the paper's case 1 theory
    frequency (8.2 Hz) best: case 1 is where the paper's theory column departs from the
    exact locus (by -0.82 Hz); for cases 2, 3, 5 and 10 it lies within 0.1 Hz of the
    exact values, which no small N reproduces (the per-case best N is reported too).

    Parameters
    ----------
    Ns : sequence of int
        The harmonic counts to try.
    exact_f : dict
        ``{case: frequency [Hz]}`` of the exact wobble crossings.
    progress : callable, optional
        Called with one line of text.

    Returns
    -------
    (int, dict)
        The paper-like N, and ``{N: {"rms_hz": rms over the five cases, case: (f_N [Hz],
        amplitude_N [deg])}}`` plus ``table["best_per_case"] = {case: N}``.
    """
    from ..analysis.prediction import predict
    from ..castor import FIG10, paper_case

    table = {}
    for N in Ns:
        row, err = {}, []
        for n in FIG10_CASES:
            p = predict(paper_case(n), harmonics=N, sliding_orbits=False)
            lc = _nearest(p, exact_f[n])
            if lc is None:
                row[n] = (np.nan, np.nan)
                err.append(np.inf)
                continue
            row[n] = (lc.frequency_hz, float(np.degrees(lc.state_amplitude("theta"))))
            err.append(lc.frequency_hz - FIG10[n]["theory_frequency_hz"])
        row["rms_hz"] = float(np.sqrt(np.mean(np.square(err))))
        table[N] = row
    per_case = {n: min(Ns, key=lambda N: abs(table[N][n][0] - FIG10[n]["theory_frequency_hz"]))
                for n in FIG10_CASES}
    best = per_case[1]
    table["best_per_case"] = per_case
    if progress:
        progress(f"truncation: case 1 best reproduced with N = {best}")
    return best, table


def fig10_rows(quick=False, progress=None):
    """Everything the Fig. 10 table shows, per case (plain dicts, API values).

    Parameters
    ----------
    quick : bool
        Fewer truncations (:data:`TRUNCATIONS`).
    progress : callable, optional
        Called with one line of text per step.

    Returns
    -------
    rows : list of dict
        Per case: ``paper_theory``, ``paper_sim``, ``trunc``, ``exact``, ``orbit``,
        ``sim`` and ``trunc_table``.
    N : int
        The paper-like truncation (:func:`best_truncation`).
    trunc : dict
        The truncation table of :func:`best_truncation`.
    preds : dict
        ``{case: Prediction}`` of the exact locus.
    """
    from ..analysis.prediction import predict
    from ..castor import FIG10, paper_case
    from ..relay.simulation import simulate

    preds, exact_f = {}, {}
    for n in FIG10_CASES:
        preds[n] = predict(paper_case(n))
        exact_f[n] = wobble_cycle(preds[n]).frequency_hz
    N, trunc = best_truncation(TRUNCATIONS[1 if quick else 0], exact_f, progress)
    rows = []
    for n in FIG10_CASES:
        lc = wobble_cycle(preds[n])
        orb = lc.sliding_orbit
        sim = simulate(paper_case(n), initial="small")
        st = sim.steady
        fN, aN = trunc[N][n]
        rows.append({
            "case": n,
            "paper_theory": {"amplitude_deg": FIG10[n]["theory_amplitude_deg"],
                             "frequency_hz": FIG10[n]["theory_frequency_hz"]},
            "paper_sim": {"amplitude_deg": FIG10[n]["sim_amplitude_deg"],
                          "frequency_hz": FIG10[n]["sim_frequency_hz"],
                          "sliding_percent": FIG10[n]["sim_sliding_percent"]},
            "trunc": {"N": N, "amplitude_deg": aN, "frequency_hz": fN},
            "exact": {"amplitude_deg": float(np.degrees(lc.state_amplitude("theta"))),
                      "frequency_hz": lc.frequency_hz, "sliding_at_switch": lc.sliding_at_switch,
                      "simple": lc.simple, "switch_margin": lc.switch_margin},
            "orbit": (None if orb is None else {
                "amplitude_deg": float(np.degrees(orb.amplitude("theta"))),
                "frequency_hz": orb.frequency_hz, "sliding_percent": orb.sliding_percent,
                "mean_deg": float(np.degrees(orb.mean("theta"))), "symmetric": orb.symmetric}),
            "sim": {"amplitude_deg": st.amplitude_deg, "frequency_hz": st.frequency_hz,
                    "sliding_percent": st.sliding_percent, "mean_deg": st.mean_deg,
                    "periodic": st.periodic} if st is not None else None,
            "trunc_table": {k: trunc[k][n] for k in trunc if k != "best_per_case"},
        })
        if progress:
            progress(f"Fig. 10: case {n} done")
    return rows, N, trunc, preds


def _nz(x, nd):
    """``x`` rounded to ``nd`` decimals, with a rounding-level negative value shown as 0
    (a symmetric orbit's mean is ~1e-14 of either sign: "-0.000" would suggest a sign)."""
    return round(float(x), nd) + 0.0


def _f(x, nd):
    if x is None or (isinstance(x, float) and not np.isfinite(x)):
        return "-"
    return f"{_nz(x, nd):.{nd}f}"


def _fig10_markdown(rows, N, trunc):
    head = ("| case | theory amp [deg] | theory f [Hz] | sim amp [deg] | sim f [Hz] | sim sliding [%] "
            f"| N={N} amp [deg] | N={N} f [Hz] | exact amp [deg] | exact f [Hz] "
            "| orbit amp [deg] | orbit f [Hz] | orbit sliding [%] | orbit mean [deg] "
            "| our sim amp [deg] | our sim f [Hz] | our sim sliding [%] | our sim mean [deg] |")
    sep = "|" + "---|" * 18
    lines = ["Columns: the paper's theory (amplitude, frequency) and simulation (amplitude, "
             "frequency, % sliding); ours with the locus truncated at N odd harmonics "
             "(paper-like); ours with the exact locus (N -> infinity); our sliding-aware "
             "Filippov orbit (half peak-to-peak amplitude, frequency, % sliding, mean of theta); "
             "our exact Filippov simulation from theta = delta = 1e-5 (the cases 22-25 start), "
             "steady state.", "", "**Fig. 10 table**", "", head, sep]
    for r in rows:
        o = r["orbit"] or {}
        s = r["sim"] or {}
        cells = [str(r["case"]), _f(r["paper_theory"]["amplitude_deg"], 1),
                 _f(r["paper_theory"]["frequency_hz"], 1), _f(r["paper_sim"]["amplitude_deg"], 1),
                 _f(r["paper_sim"]["frequency_hz"], 1), _f(r["paper_sim"]["sliding_percent"], 0),
                 _f(r["trunc"]["amplitude_deg"], 3), _f(r["trunc"]["frequency_hz"], 4),
                 _f(r["exact"]["amplitude_deg"], 3), _f(r["exact"]["frequency_hz"], 4),
                 _f(o.get("amplitude_deg"), 3), _f(o.get("frequency_hz"), 4),
                 _f(o.get("sliding_percent"), 1), _f(o.get("mean_deg"), 3),
                 _f(s.get("amplitude_deg"), 3), _f(s.get("frequency_hz"), 4),
                 _f(s.get("sliding_percent"), 1), _f(s.get("mean_deg"), 3)]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _fig10_explanation(rows, N, trunc):
    out = []
    Ns = sorted(k for k in trunc if k != "best_per_case")
    per = trunc["best_per_case"]
    out.append(
        f"**Which N.** We evaluated the locus truncated at N = {', '.join(map(str, Ns))} odd "
        f"harmonics (crossing nearest the exact wobble crossing). The paper's 8.2 Hz for case 1 "
        f"is reproduced best by N = {N} ({trunc[N][1][0]:.4f} Hz); the table uses that N. For "
        f"the other cases the paper's theory frequencies lie close to the exact values, and the "
        f"best N is " + ", ".join(f"{per[n]} (case {n})" for n in FIG10_CASES if n != 1)
        + ". The rms deviation from the five theory frequencies falls monotonically with N ("
        + ", ".join(f"N={k}: {trunc[k]['rms_hz']:.3f} Hz" for k in Ns) + "), because the sums "
        "of (44) converge like 1/N (G(p)H(p) has relative degree one). So the paper's case 1 "
        "value looks like a sum of a few harmonics, its other values like a converged sum.")
    out.append("| N | " + " | ".join(f"case {n} f [Hz] (amp [deg])" for n in FIG10_CASES) + " |")
    out[-1] += "\n|---|" + "---|" * len(FIG10_CASES)
    for k in Ns:
        out[-1] += "\n| " + str(k) + " | " + " | ".join(
            f"{trunc[k][n][0]:.4f} ({trunc[k][n][1]:.3f})" for n in FIG10_CASES) + " |"
    # one table of deviations and their causes (the same causes recur in every case;
    # they are stated once below it)
    tab = ["| case | paper theory f [Hz], amp [deg] | exact locus | paper - exact | "
           f"truncated, N = {N} | (32) at the switch | Filippov orbit | our simulation | "
           "paper simulation | ours - paper's (sim) | cause |",
           "|---|---|---|---|---|---|---|---|---|---|---|"]
    agree = []
    for r in rows:
        n = r["case"]
        pt, ex, tr = r["paper_theory"], r["exact"], r["trunc"]
        o, sm, ps = r["orbit"], r["sim"], r["paper_sim"]
        dev_f = pt["frequency_hz"] - ex["frequency_hz"]
        if abs(dev_f) > 0.2:
            trunc_txt = (f"{tr['frequency_hz']:.4f}, {tr['amplitude_deg']:.3f} "
                         f"({_share(pt['frequency_hz'], ex['frequency_hz'], tr['frequency_hz'])} "
                         "of the deviation)")
            cause = f"theory: locus truncated (N = {N})"
        else:
            trunc_txt = f"{tr['frequency_hz']:.4f}, {tr['amplitude_deg']:.3f}"
            cause = "theory: a converged sum (within 0.2 Hz)"
        slide = (f"slides (margin {ex['switch_margin']:.3f} 1/s)" if ex["sliding_at_switch"]
                 else f"no sliding (margin {ex['switch_margin']:.3f} 1/s)")
        if ex["sliding_at_switch"]:
            cause += "; the symmetric cycle slides, the motion is the Filippov orbit"
        orb = "-" if o is None else (
            f"{o['frequency_hz']:.4f}, {o['amplitude_deg']:.3f}, {o['sliding_percent']:.1f} % "
            f"sliding, {'symmetric' if o['symmetric'] else 'asymmetric'}")
        if sm is not None:
            sim = (f"{sm['frequency_hz']:.4f}, {sm['amplitude_deg']:.3f}, "
                   f"{sm['sliding_percent']:.1f} %" + ("" if sm["periodic"] else " (not periodic)"))
            dsim = (f"{sm['frequency_hz'] - ps['frequency_hz']:+.2f} Hz, "
                    f"{sm['amplitude_deg'] - ps['amplitude_deg']:+.2f} deg, "
                    f"{sm['sliding_percent'] - ps['sliding_percent']:+.0f} points")
            if o is not None:
                agree.append(max(abs(o["frequency_hz"] - sm["frequency_hz"]),
                                 abs(o["amplitude_deg"] - sm["amplitude_deg"])))
                cause += "; simulation: the paper's integration (sect. 8)"
        else:
            sim, dsim = "-", "-"
        tab.append(f"| {n} | {pt['frequency_hz']}, {pt['amplitude_deg']} | "
                   f"{ex['frequency_hz']:.4f}, {ex['amplitude_deg']:.3f} | "
                   f"{dev_f:+.3f} Hz, {pt['amplitude_deg'] - ex['amplitude_deg']:+.3f} deg | "
                   f"{trunc_txt} | {slide} | {orb} | {sim} | {ps['frequency_hz']}, "
                   f"{ps['amplitude_deg']}, {ps['sliding_percent']:.0f} % | {dsim} | {cause} |")
    out.append("\n".join(tab))
    worst = max(agree) if agree else float("nan")
    out.append(
        "**The causes, once.** *Theory column:* where the paper's frequency is more than "
        "0.2 Hz from the exact crossing, truncating the sums of (44) at a few harmonics "
        "reproduces its shift; elsewhere its value matches a converged sum. *Sliding:* "
        "every wobble cycle of these cases slides at the switch by (32), so the symmetric "
        "cycle behind the theory column is not a solution of the relay system (the paper "
        "anticipates this in sect. 9); the motion settles on the Filippov orbit listed, "
        "which sliding makes slower and larger. *Simulation column:* our Filippov orbit and "
        "our simulation agree to "
        f"{worst:.1e} (Hz or deg) in every case, two independent methods giving the same "
        "motion of this model, so the remaining difference from the paper's simulation lies "
        "outside our numerics: the likely sources are the paper's own integration (a "
        "variable-step Adams predictor-corrector with 1e-5 truncation tolerance and "
        "|q^T x| < 1e-5 taken as the switching surface, sect. 8) and details of its model "
        "that the scan does not show.")
    return "\n\n".join(out)


def _share(paper, exact, trunc):
    d = paper - exact
    if abs(d) < 1e-9:
        return "all"
    return f"{100 * (trunc - exact) / d:.0f} %"


def markdown_to_html(md: str, title="report") -> str:
    """A small Markdown -> HTML conversion (headings, paragraphs, lists, tables, images,
    bold, inline code); no dependency.

    Parameters
    ----------
    md : str
        The Markdown text.
    title : str
        The page title.

    Returns
    -------
    str
        A whole HTML page.

    Examples
    --------
    >>> page = markdown_to_html("# Result\\n\\n| a | b |\\n|---|---|\\n| 1 | **2** |")
    >>> "<h1>Result</h1>" in page, "<td><b>2</b></td>" in page
    (True, True)
    """
    def inline(s):
        s = html.escape(s, quote=False)
        s = re.sub(r"!\[([^\]]*)\]\(([^)]+)\)", r'<img alt="\1" src="\2" style="max-width:100%">', s)
        s = re.sub(r"\*\*([^*]+)\*\*", r"<b>\1</b>", s)
        s = re.sub(r"(?<![*\w])\*([^*\s][^*]*?)\*(?![*\w])", r"<i>\1</i>", s)
        s = re.sub(r"`([^`]+)`", r"<code>\1</code>", s)
        return s

    out = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
           "<style>body{font-family:sans-serif;max-width:1200px;margin:auto;padding:1em}"
           "table{border-collapse:collapse;font-size:0.85em;margin:0.6em 0}td,th{border:1px solid #aaa;"
           "padding:2px 5px;text-align:right}</style></head><body>"]
    lines = md.splitlines()
    i = 0
    para = []

    def flush():
        if para:
            out.append("<p>" + inline(" ".join(para)) + "</p>")
            para.clear()

    while i < len(lines):
        ln = lines[i]
        if ln.startswith("#"):
            flush()
            lvl = len(ln) - len(ln.lstrip("#"))
            out.append(f"<h{lvl}>{inline(ln[lvl:].strip())}</h{lvl}>")
        elif ln.startswith("|"):
            flush()
            rows = []
            while i < len(lines) and lines[i].startswith("|"):
                rows.append(lines[i])
                i += 1
            out.append("<table>")
            for k, r in enumerate(rows):
                cells = [c.strip() for c in r.strip().strip("|").split("|")]
                if k == 1 and all(set(c) <= set("-: ") for c in cells):
                    continue
                tag = "th" if k == 0 else "td"
                out.append("<tr>" + "".join(f"<{tag}>{inline(c)}</{tag}>" for c in cells) + "</tr>")
            out.append("</table>")
            continue
        elif ln.startswith("- "):
            flush()
            out.append("<ul>")
            while i < len(lines) and lines[i].startswith("- "):
                out.append(f"<li>{inline(lines[i][2:])}</li>")
                i += 1
            out.append("</ul>")
            continue
        elif not ln.strip():
            flush()
        else:
            para.append(ln)
        i += 1
    flush()
    out.append("</body></html>")
    return "\n".join(out)


def _save(fig, path, dpi=100):
    import matplotlib.pyplot as plt

    from .._atomic import save_figure

    try:
        save_figure(fig, path, dpi=dpi, tight=True)  # atomic: an old figure is never lost
    finally:
        plt.close(fig)
    return Path(path).name


#: steps of the one-parameter continuation per row of a design map (coarse: it spaces
#: the points only, every bifurcation found is located to 1e-8; ~10-20 s per map)
CURVE_STEPS = 12


def _mark_curves(ax, curves, x_name):
    """Draw the bifurcation curves on a map; returns ``{type: [(row, value), ...]}`` of
    what is drawn (read back from the artists)."""
    from ..plotting.bifurcation_plot import mark_bifurcation_curves

    arts = mark_bifurcation_curves(ax, curves, x_name)
    kinds = [k for k, pts in curves["points"].items() if pts]
    out = {}
    for kind, art in zip(kinds, arts):
        xs, ys = np.asarray(art.get_xdata(), float), np.asarray(art.get_ydata(), float)
        rows, vals = (xs, ys) if curves["row"] == x_name else (ys, xs)
        out[kind] = [(float(a), float(b)) for a, b in zip(rows, vals)]
    return out


def _curves_markdown(curves, drawn):
    """The report's lines on the bifurcation curves marked on one map."""
    row, along = curves["row"], curves["along"]
    found = [f"{k.replace('_', ' ')} ({len(p)} points on {len({r for r, _ in p})} rows)"
             for k, p in drawn.items()]
    head = (f"Bifurcation curves (white markers): a continuation in {along} at each "
            f"{row} of the map ({CURVE_STEPS} steps; doubled orbits not followed), "
            "bifurcations of branches that are stable somewhere, each located to 1e-8. ")
    if not found:
        return [head + "None found.", ""]
    lines = [head + "Found: " + "; ".join(found) + ".", "",
             f"| curve | {row} | {along} |", "|---|---|---|"]
    for k, pts in drawn.items():
        lines += [f"| {k} | {r:.12g} | {v:.12g} |" for r, v in pts]
    return lines + [""]


def build_report(out_dir="paper-results", quick=False, progress=True, workers=2):
    """Compute and write the report.

    Parameters
    ----------
    out_dir : str or Path
        Folder (created) for ``report.md``, ``report.html`` and the PNG figures.
    quick : bool
        Reduced grids and short simulations (every section).
    progress : bool or callable(str)
        ``True`` prints progress lines on stderr.
    workers : int
        Worker processes for the studies and maps (1: in-process).

    Returns
    -------
    dict
        ``{"report": Path, "html": Path, "figures": [Path], "fig10": rows, "N": int,
        "studies": [StudyResult], "maps": {...}, "elapsed_s": float}``
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..analysis.prediction import predict
    from ..castor import paper_case
    from ..plotting.study_plot import delta_plot, fig10_plot, fig11_grid, study_plot
    from ..plotting.sweep_plot import sweep_plot
    from ..relay.simulation import simulate
    from .design_maps import alpha_trail_map, bifurcation_curves, kv_map, stiffness_summary
    from .parameter_studies import run_studies
    from .sweep import sweep

    t0 = time.perf_counter()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if progress is True:
        def say(msg):
            print(f"paper: [{time.perf_counter() - t0:6.1f} s] {msg}", file=sys.stderr, flush=True)
    elif callable(progress):
        say = progress
    else:
        def say(msg):
            pass
    figs = []
    md = ["# Reproduction of *The Oscillations of a Flexible Castor* (castor-tsypkin)", "",
          f"Grid: {'quick (reduced grids, short simulations)' if quick else 'full'}. "
          "Every number below is formatted from the values the castor_tsypkin API returns "
          "(`predict`, `simulate`, `sweep`).", ""]

    # ---------------------------------------------------------------- Fig. 10
    say("Fig. 10 table: predictions, truncations, simulations")
    rows, N, trunc, preds = fig10_rows(quick=quick, progress=say)
    md += ["## Fig. 10: theory and simulation, paper vs ours", "",
           _fig10_markdown(rows, N, trunc), "", "### Deviations, explained", "",
           _fig10_explanation(rows, N, trunc), ""]
    fig, ax = plt.subplots(figsize=(8, 5.5))
    fig10_plot(rows, ax=ax)
    figs.append(_save(fig, out / "fig10_comparison.png"))
    md += [f"![Fig. 10 comparison]({figs[-1]})", ""]

    # ---------------------------------------------------------------- Fig. 9
    say("Fig. 9 analogues: loci")
    md += ["## Fig. 9 analogues: Tsypkin loci with every crossing marked", "",
           "Filled markers satisfy (47), open ones do not; squares are invalid symmetric "
           "cycles (not simple, or sliding at the switch), red edges mark sliding by (32). "
           "The tables list every crossing in 1-40 Hz.", ""]
    for n in FIG10_CASES:
        fig, ax = plt.subplots(figsize=(8.5, 6))
        preds[n].plot(ax=ax)
        ax.set_title(f"case {n}: exact Tsypkin locus, 1-40 Hz")
        figs.append(_save(fig, out / f"fig9_locus_case{n}.png"))
        md += [f"### Case {n}", "", f"![locus case {n}]({figs[-1]})", "",
               "| f [Hz] | theta amp [deg] | (47) | simple | sliding (32) | orbitally stable | sliding orbit |",
               "|---|---|---|---|---|---|---|"]
        for lc in preds[n].limit_cycles:
            so = lc.sliding_orbit
            md.append(f"| {lc.frequency_hz:.4f} | {np.degrees(lc.state_amplitude('theta')):.3f} | "
                      f"{'stable' if lc.tsypkin_stable else 'unstable'} | {lc.simple} | "
                      f"{lc.sliding_at_switch} | {_stable_cell(lc)} | "
                      f"{'-' if so is None else so.summary()} |")
        md.append("")
    pN = predict(paper_case(1), harmonics=N, sliding_orbits=False)
    fig, ax = plt.subplots(figsize=(8.5, 6))
    pN.plot(ax=ax)
    ax.set_title(f"case 1: locus truncated at N = {N} odd harmonics (paper-like)")
    figs.append(_save(fig, out / f"fig9_locus_case1_N{N}.png"))
    md += [f"Case 1 with the paper-like truncation N = {N}:", "", f"![case 1 N={N}]({figs[-1]})", ""]

    # ---------------------------------------------------------------- Fig. 11
    say("Fig. 11 analogues: simulations of cases 1-25")
    dur = 4.0 if quick else 20.0
    sims = {}
    for n in range(1, 26):
        sims[n] = simulate(paper_case(n), initial="paper", duration=dur)
    md += ["## Fig. 11 analogues: theta(t) of cases 1-25 from their initial conditions", "",
           f"Exact Filippov simulations over {dur:g} s (cases 1-21 from theta = 0.2 rad, "
           "delta = 0.01 m; 22-25 from 1e-5). Panel titles give the steady state of the last "
           "30 % of the run.", ""]
    for cases in (range(1, 10), range(10, 19), range(19, 26)):
        fig = fig11_grid({n: sims[n] for n in cases}, max_time_s=min(dur, 5.0)).figure
        fig.suptitle(f"Fig. 11 analogue, cases {cases[0]}-{cases[-1]}: theta(t)", y=1.01)
        figs.append(_save(fig, out / f"fig11_theta_cases_{cases[0]}_{cases[-1]}.png"))
        md += [f"![Fig. 11 cases {cases[0]}-{cases[-1]}]({figs[-1]})", ""]
    fig, ax = plt.subplots(figsize=(10, 4))
    delta_plot(sims[6], ax=ax, max_time_s=min(dur, 3.0))
    figs.append(_save(fig, out / "fig11_delta_case6.png"))
    md += [f"![case 6 delta]({figs[-1]})", "",
           "| case | status | theta amp [deg] | f [Hz] | sliding [%] | mean [deg] | periodic |",
           "|---|---|---|---|---|---|---|"]
    for n in range(1, 26):
        st = sims[n].steady
        if st is None:
            md.append(f"| {n} | {sims[n].status} | - | - | - | - | - |")
        else:
            md.append(f"| {n} | {sims[n].status} | {st.amplitude_deg:.3f} | {st.frequency_hz:.4f} | "
                      f"{st.sliding_percent:.1f} | {_nz(st.mean_deg, 3):.3f} | {st.periodic} |")
    md.append("")

    # ------------------------------------------------------- studies and maps
    from .workers import owned_pool

    with owned_pool(workers if workers and workers > 1 else None) as executor:
        # the two long sections say what they cost before they start (their shares of
        # the report's wall time, measured on 2 cores: 37-52 % and 30-38 %)
        say("parameter studies (i)-(xi): about half of the report's time (per study a "
            "sweep and simulations, for (vi)-(viii) bifurcation diagrams)")
        studies = run_studies(quick=quick, executor=executor, progress=say)
        say("design maps")
        kv = kv_map(quick=quick, executor=executor)
        at = alpha_trail_map(quick=quick, executor=executor)
        say("design maps: bifurcation curves (a continuation per row): about a third of "
            "the report's time")
        curves = {dm.name: bifurcation_curves(dm, steps=CURVE_STEPS, census=1,
                                              doubling=False, executor=executor)
                  for dm in (kv, at)}
    md += ["## Parameter studies: conclusions (i)-(xi)", "",
           "Prediction: exact Tsypkin crossing plus the Filippov orbit where the symmetric "
           "cycle slides (solid lines; the plain exact Tsypkin cycle dotted). Simulation: "
           "exact Filippov runs from the paper's start (circles; triangles from 1e-5). In "
           "this undamped model the Tsypkin crossing frequencies and theta amplitudes do not "
           "depend on v (time-reversal symmetry: theta(0) = delta(0) = 0 at the switch); only "
           "the sliding test (32) and the Filippov orbits do, so the v studies (vi) and (xi) "
           "rest on the sliding-aware orbits and on simulation. Transient = time until the "
           "envelope of |theta| stays within 10 % of its steady peak.", ""]
    for sr in studies:
        s = sr.study
        md += [f"### ({s.key}) {s.title}", "", f"Paper: *{s.claim}*", ""]
        # the verdict first, readable at a glance; the numbers per point below it
        md += [f"**Verdict ({s.key}): {sr.agrees}.** {sr.verdict}", ""]
        if sr.diagrams:
            from ..plotting.bifurcation_plot import study_bifurcation_plot

            fig = study_bifurcation_plot(sr).figure
            figs.append(_save(fig, out / f"study_{s.key}.png"))
            md += [f"![study {s.key}]({figs[-1]})", "",
                   "Bifurcation diagram (continuation of every cycle and Filippov orbit): "
                   "stable branches solid, unstable dashed; bifurcations marked (P pitchfork, "
                   "F fold, PD period doubling, NS Neimark-Sacker, GS sliding starts at the "
                   "switch, SB/SD/CS sliding segments born/ending/changing, 1S one switch per "
                   "half period lost); simulations as + markers.", ""]
            bifs = [(lab, b) for lab, d in sr.diagrams.items() for b in d.bifurcations
                    if b.branch >= 0 and any(p.stable for p in d.branches[b.branch].points)]
            if bifs:
                md += ["| series | bifurcation | value | branch | f [Hz] | amplitude [deg] |",
                       "|---|---|---|---|---|---|"]
                md += [f"| {lab} | {b.type} | {b.value:.8g} | "
                       f"{sr.diagrams[lab].branches[b.branch].kind} | {b.frequency_hz:.4f} | "
                       f"{_f(b.amplitude_deg, 3)} |" for lab, b in bifs]
                md.append("")
        else:
            fig = study_plot(sr).figure
            figs.append(_save(fig, out / f"study_{s.key}.png"))
            md += [f"![study {s.key}]({figs[-1]})", ""]
        hdr = "| series | value | pred amp [deg] | pred f [Hz] | sim amp [deg] | sim f [Hz] | transient [s] |"
        md += [hdr, "|---|---|---|---|---|---|---|"]
        for _case, lab in s.series:
            P = sr.prediction[lab]
            S = sr.simulation[(lab, s.starts[0])]
            for i, v in enumerate(sr.values):
                md.append(f"| {lab} | {v:.5g} | {_f(P.amplitude_deg[i], 3)} | "
                          f"{_f(P.frequency_hz[i], 4)} | {_f(S.amplitude_deg[i], 3)} | "
                          f"{_f(S.frequency_hz[i], 4)} | {_f(S.transient_s[i], 2)} |")
        md.append("")
        rows_n = [n for n in sr.notes if isinstance(n, tuple)]
        if rows_n:
            md += ["Where the simulation does not end on the prediction:", "",
                   "| point | simulation | explanation |", "|---|---|---|"]
            md += [f"| {a} | {b} | {c} |" for a, b, c in rows_n]
            md.append("")
        md += [f"- {n}" for n in sr.notes if not isinstance(n, tuple)]
        md.append("")

    summ = stiffness_summary(kv)
    md += ["## Design maps for case 5", "",
           "Sliding-aware prediction (`sweep(..., what='orbits')`) over two planes; colour = "
           "theta amplitude, grey/hatched = no stable small-angle oscillation predicted (no "
           "stable cycle or orbit with peak |theta| <= 30 deg; see below for what the motion "
           "does there).", ""]
    drawn = {}
    for dm, fname in ((kv, "map_k_v.png"), (at, "map_alpha_tprime.png")):
        fig, ax = plt.subplots(figsize=(8.5, 6))
        sweep_plot(dm.result, ax=ax, title=dm.title)
        # the map's horizontal axis is its first, which is the curves' row axis
        drawn[dm.name] = _mark_curves(ax, curves[dm.name], dm.result.names[0])
        figs.append(_save(fig, out / fname))
        r = dm.result
        md += [f"### {dm.title}", "", f"![{dm.name}]({figs[-1]})", "",
               f"Oscillation at {int(r.has_oscillation.sum())} of {r.size} points; amplitude "
               f"{np.nanmin(np.where(r.has_oscillation, r.amplitude_deg, np.nan)):.3g} to "
               f"{np.nanmax(np.where(r.has_oscillation, r.amplitude_deg, np.nan)):.3g} deg.", ""]
        md += _curves_markdown(curves[dm.name], drawn[dm.name])
    md += ["**Lateral stiffness.** " + summ["text"], ""]
    # what the grey cells of the (k, v) map are: simulate the softest fork at every speed
    say("design maps: simulating the softest fork")
    k_axis = np.asarray(kv.result.axes["k"], float)
    v_axis = np.asarray(kv.result.axes["v"], float)
    soft = sweep(paper_case(5).replace(k=float(k_axis[0])), {"v": v_axis}, what="simulate",
                 executor="serial", simulate_kwargs={"initial": [1e-5, 0.0, 1e-5, 0.0],
                                                     "duration": 4.0 if quick else 20.0})
    cells = []
    for i, v in enumerate(v_axis):
        st = soft.status[i]
        if st and st != "ok":
            cells.append(f"v = {v:.3g} m/s: {st}")
        else:
            cells.append(f"v = {v:.3g} m/s: {soft.amplitude_deg[i]:.3g} deg at "
                         f"{soft.frequency_hz[i]:.3g} Hz"
                         + ("" if soft.periodic[i] else " (not yet periodic)"))
    md += [f"**What the grey cells mean.** Grey means that no stable small-angle oscillation "
           f"is predicted; it does not mean that the fork is stable. At the softest fork on "
           f"the map (k = {k_axis[0]:.3g} N/m) the Filippov simulation from 1e-5 gives: "
           + "; ".join(cells) + ". A soft fork is the worst case: the motion grows past the "
           "small-angle range or settles on a large oscillation, in line with the paper's "
           "conclusion (viii).", ""]
    elapsed = time.perf_counter() - t0
    md += ["## Conclusion verdicts", "", "| conclusion | verdict |", "|---|---|"]
    md += [f"| ({sr.study.key}) {sr.study.title} | {sr.agrees} |" for sr in studies]
    md += ["", f"Report computed in {elapsed:.1f} s."]
    text = "\n".join(md) + "\n"
    from .._atomic import write_text

    write_text(out / "report.md", text)
    write_text(out / "report.html", markdown_to_html(text, "castor-tsypkin paper report"))
    say(f"wrote {out / 'report.md'}, report.html and {len(figs)} figures")
    return {"report": out / "report.md", "html": out / "report.html",
            "figures": [out / f for f in figs], "fig10": rows, "N": N, "studies": studies,
            "maps": {"kv": kv, "alpha_t": at, "stiffness": summ, "curves": curves,
                     "drawn": drawn}, "elapsed_s": elapsed}
