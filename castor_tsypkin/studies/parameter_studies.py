r"""The paper's parameter studies, one per conclusion (i)-(xi) of section 10.

Each :class:`Study` varies one quantity around a paper case and computes, at every
value,

* the **prediction**: :func:`~castor_tsypkin.studies.sweep.sweep` with
  ``what="orbits"`` -- the exact Tsypkin crossing and, where the symmetric cycle slides
  (every wobble cycle of the paper's cases does), the Filippov periodic orbit the motion
  settles on (frequency, half peak-to-peak theta, mean, % sliding); the plain symmetric
  Tsypkin cycle is kept as well (``tsypkin_*``);
* the **simulation**: ``what="simulate"`` -- an exact Filippov run from the paper's start
  (cases 1-21: theta = 0.2 rad, delta = 0.01 m; (xi): 1e-5) and its steady state, plus
  the transient length (:func:`~castor_tsypkin.studies.sweep.transient_time`), because
  several conclusions are about the decay of transients.

A verdict function then states whether our numbers agree with the paper's conclusion,
quoting them.  In this undamped model the Tsypkin crossing frequencies and cycle
amplitudes do not depend on v (time reversal: theta(0) = delta(0) = 0 at the switch),
only the sliding test (32) and the Filippov orbits do; the v studies (vi) and (xi)
therefore rest on the orbits and the simulations.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .sweep import AXIS_UNITS, sweep

__all__ = ["Study", "StudyResult", "STUDIES", "run_study", "run_studies", "LARGE_START",
           "SMALL_START", "DIAGRAM_STUDIES", "study_diagram", "bifurcation_sentence"]

#: cases 1-21 start (theta [rad], theta' [rad/s], delta [m], delta' [m/s])
LARGE_START = (0.2, 0.0, 0.01, 0.0)
#: cases 22-25 start
SMALL_START = (1e-5, 0.0, 1e-5, 0.0)


@dataclass(frozen=True)
class Study:
    """One parameter study.

    Attributes
    ----------
    key : str
        ``"i"`` .. ``"xi"``.
    title : str
        What is varied.
    claim : str
        The paper's conclusion, quoted.
    axis : str
        Sweep name (a CastorParameters field or a sweep alias).
    label : str
        Axis label with unit.
    series : tuple of (int, str)
        ``(base case, label)`` of each series.
    values : tuple of float
        Full grid.
    quick_values : tuple of float
        Reduced grid for ``--quick``.
    paper_points : tuple of (int, float)
        ``(case, axis value)`` of the paper's cases on this axis.
    starts : tuple of str
        Simulation starts: ``"large"`` and/or ``"small"``.
    log : bool
        Logarithmic axis.
    """

    key: str
    title: str
    claim: str
    axis: str
    label: str
    series: tuple
    values: tuple
    quick_values: tuple
    paper_points: tuple
    starts: tuple = ("large",)
    log: bool = False


def _u(*a):
    return tuple(sorted(set(float(x) for x in np.concatenate([np.atleast_1d(v) for v in a]))))


STUDIES = (
    Study("i", "rake angle alpha at constant t'",
          "The quickest transient decay is for alpha = 15 or 20 deg, but the lowest steady "
          "state amplitude (+-3.6 deg) is at alpha = 25 deg.",
          "alpha_const_trail", "rake angle alpha [deg] (t' = 0.0768 m)", ((5, "case 5 family"),),
          _u(np.linspace(0, 30, 13), [14.83]), (0.0, 10.0, 14.83, 20.0, 25.0),
          ((1, 0.0), (2, 10.0), (3, 14.83), (4, 20.0), (5, 25.0))),
    Study("ii", "fork centre of gravity h",
          "Increasing h (fork centre of gravity ahead of the steering axis) causes transients "
          "to decay more quickly.",
          "h", "h [m]", ((5, "case 5"),), tuple(np.linspace(0.0, 0.1, 9)), (0.0, 0.05, 0.1),
          ((5, 0.0), (6, 0.05))),
    Study("iii", "gravity g (pendulum effect)",
          "Removal of the 'pendulum effect' (g = 0) delays transient decay.",
          "g", "g [m/s²]", ((5, "case 5"),), tuple(np.linspace(0.0, 15.0, 7)) + (9.8,),
          (0.0, 4.9, 9.8), ((7, 0.0), (5, 9.8))),
    Study("iv", "friction coefficient mu",
          "Reducing mu (slippery surface) reduces amplitudes via lower driving force.",
          "mu", "friction coefficient mu [-]", ((5, "case 5"),), tuple(np.linspace(0.3, 1.2, 10)),
          (0.3, 0.5, 0.75, 1.0), ((8, 0.5), (5, 1.0))),
    Study("v", "wheel load R",
          "Very large oscillation amplitude when the wheel load R is increased, but the "
          "steady state is established more quickly.",
          "R", "wheel load R [N]", ((5, "case 5"),), tuple(np.linspace(400.0, 3000.0, 11)) + (625.0, 1250.0, 2500.0),
          (625.0, 1250.0, 2500.0), ((10, 625.0), (5, 1250.0), (9, 2500.0))),
    Study("vi", "forward speed v",
          "Progressive slight stabilisation with increasing road speed; a distinct drift to "
          "stability between v = 20 and 30 m/s.",
          "v", "forward speed v [m/s]", ((5, "case 5"),), tuple(np.linspace(5.0, 45.0, 9)) + (10.0, 20.0, 30.0, 40.0),
          (10.0, 20.0, 30.0, 40.0), ((11, 10.0), (5, 20.0), (12, 30.0), (13, 40.0))),
    Study("vii", "trail t'",
          "Increase of trail reduces the amplitude of oscillation, for alpha = 15 or 25 deg.",
          "t_prime_via_s", "perpendicular trail t' [m] (set through the offset s)",
          ((1, "alpha = 0 (case 1)"), (5, "alpha = 25 deg (case 5)")),
          _u(np.linspace(0.04, 0.24, 9), [0.07678, 0.15, 0.20357]), (0.05, 0.07678, 0.15, 0.20357),
          ((1, 0.07678), (14, 0.15), (5, 0.07678), (15, 0.20357))),
    Study("viii", "lateral stiffness k",
          "Lateral stiffness has the most dramatic influence on stability. A high k is most "
          "important.",
          "k", "lateral stiffness k [N/m]", ((1, "alpha = 0 (case 1)"), (5, "alpha = 25 deg (case 5)")),
          tuple(np.geomspace(5e3, 2e6, 10)) + (1e4, 1e5, 1e6), (1e4, 1e5, 1e6),
          ((16, 1e4), (1, 1e5), (17, 1e6), (18, 1e4), (5, 1e5), (19, 1e6)), log=True),
    Study("ix", "wheel mass M (with its inertia)",
          "Increase of wheel mass improves the decay of transients.",
          "M_w_with_I_wo", "wheel mass M_w [kg] (I_wo in proportion)", ((5, "case 5"),),
          tuple(np.linspace(5.0, 25.0, 9)), (5.0, 10.0, 20.0), ((5, 10.0), (20, 20.0))),
    Study("x", "fork inertia I_s",
          "Increase of fork inertia delays the decay of transients, i.e. decreases stability.",
          "I_s", "fork inertia I_s [kg m²]", ((5, "case 5"),), tuple(np.linspace(0.05, 0.4, 8)) + (0.125, 0.25),
          (0.125, 0.25, 0.4), ((5, 0.125), (21, 0.25))),
    Study("xi", "small perturbation (v scan from 1e-5)",
          "Apart from the loss of transients, the same behaviour with forward velocity v as "
          "for a large initial perturbation.",
          "v", "forward speed v [m/s]", ((5, "case 5"),), tuple(np.linspace(5.0, 45.0, 9)) + (10.0, 20.0, 30.0, 40.0),
          (10.0, 20.0, 30.0, 40.0), ((22, 10.0), (23, 20.0), (24, 30.0), (25, 40.0)),
          starts=("small", "large")),
)


@dataclass(eq=False)
class StudyResult:
    """A computed study.

    Attributes
    ----------
    study : Study
    values : ndarray
        Axis values used [unit of the axis].
    prediction : dict of str -> SweepResult
        Per series label, the ``what="orbits"`` sweep.
    simulation : dict of (str, str) -> SweepResult
        Per ``(series label, start)``, the ``what="simulate"`` sweep.
    agrees : str
        ``"agrees"``, ``"partly"`` or ``"disagrees"``.
    verdict : str
        One paragraph with the numbers.
    """

    study: Study
    values: np.ndarray
    prediction: dict
    simulation: dict
    agrees: str = ""
    verdict: str = ""
    notes: list = field(default_factory=list)
    #: per series label, the bifurcation diagram over the study's range (studies (vi),
    #: (vii) and (viii); :func:`castor_tsypkin.studies.continuation.continuation`)
    diagrams: dict = field(default_factory=dict)

    def __str__(self):
        return f"({self.study.key}) {self.study.title}: {self.agrees}. {self.verdict}"


def _at(res, value):
    """Index of ``value`` on a 1-D sweep axis."""
    (vals,) = res.axes.values()
    return int(np.argmin(np.abs(vals - value)))


def _fmt(x, nd=3):
    return "n/a" if x is None or not np.isfinite(x) else f"{x:.{nd}g}"


def _verdict(sr: StudyResult):
    """Verdict on one conclusion, with the numbers.

    Steady-state claims rest on the sliding-aware prediction (the Filippov orbit the
    motion settles on).  A simulated amplitude is quoted next to it only where the
    run has become periodic; an unsettled run is marked "(transient)".  Claims about
    the decay of transients rest on the large-start simulations.
    """
    s = sr.study
    lab = s.series[0][1]
    P = sr.prediction[lab]
    S = sr.simulation[(lab, s.starts[0])]
    pp = [(c, v) for c, v in s.paper_points]
    tr = S.transient_s
    a_pre = P.amplitude_deg

    def at(res, arr, v):
        return float(arr[_at(res, v)])

    def sim_txt(res, v):
        i = _at(res, v)
        if res.status[i] and res.status[i] != "ok":
            return res.status[i]
        a = float(res.amplitude_deg[i])
        return _fmt(a) + ("" if res.periodic[i] else " (transient)")

    def sims(res, vals):
        return ", ".join(sim_txt(res, v) for v in vals)

    def preds(res, vals):
        return ", ".join(_fmt(at(res, res.amplitude_deg, v)) for v in vals)

    if s.key == "i":
        vals = [v for _, v in pp]
        amps = [at(P, a_pre, v) for v in vals]
        trs = [at(S, tr, v) for v in vals]
        best = vals[int(np.nanargmin(amps))]
        quick = vals[int(np.nanargmin(trs))]
        ok_amp = best == 25.0
        ok_tr = quick in (14.83, 20.0)
        txt = (f"Steady amplitude (half peak-to-peak, sliding-aware orbit) at alpha = "
               f"{', '.join(f'{v:g}' for v in vals)} deg: {', '.join(_fmt(a) for a in amps)} deg "
               f"(lowest at {best:g} deg; paper: lowest, 3.6 deg, at 25 deg); simulated from the "
               f"large start {sims(S, vals)} deg. Transients last "
               f"{', '.join(_fmt(t) for t in trs)} s (shortest at {quick:g} deg; paper: 15-20 deg).")
        return ("agrees" if ok_amp and ok_tr else "partly" if ok_amp or ok_tr else "disagrees"), txt
    if s.key in ("ii", "iii", "ix", "x"):
        (c0, v0), (c1, v1) = pp[0], pp[1]
        t0, t1 = at(S, tr, v0), at(S, tr, v1)
        want = {"ii": t1 < t0, "iii": t0 > t1, "ix": t1 < t0, "x": t1 > t0}[s.key]
        txt = (f"Transient from the large start: {_fmt(t0)} s at {s.axis} = {v0:g} (case {c0}) "
               f"vs {_fmt(t1)} s at {v1:g} (case {c1}); steady amplitude "
               f"{_fmt(at(P, a_pre, v0))} vs {_fmt(at(P, a_pre, v1))} deg (orbit prediction), "
               f"{sim_txt(S, v0)} vs {sim_txt(S, v1)} deg simulated.")
        return ("agrees" if want else "disagrees"), txt
    if s.key == "iv":
        p05, p1 = at(P, a_pre, 0.5), at(P, a_pre, 1.0)
        ok = p05 < p1
        txt = (f"Steady amplitude at mu = 0.5 (case 8): {_fmt(p05)} deg predicted, "
               f"{sim_txt(S, 0.5)} deg simulated; at mu = 1 (case 5): {_fmt(p1)} / "
               f"{sim_txt(S, 1.0)} deg (ratio {_fmt(p05 / p1)}: the amplitude scales with the "
               f"friction force mu R).")
        return ("agrees" if ok else "disagrees"), txt
    if s.key == "v":
        vals = [625.0, 1250.0, 2500.0]
        amps = [at(P, a_pre, v) for v in vals]
        trs = [at(S, tr, v) for v in vals]
        ok_a = amps[2] > amps[1] > amps[0]
        ok_t = trs[2] < trs[1]
        txt = (f"Steady amplitude at R = 625, 1250, 2500 N (cases 10, 5, 9): "
               f"{', '.join(_fmt(a) for a in amps)} deg predicted ({sims(S, vals)} deg "
               f"simulated from the large start); transients {', '.join(_fmt(t) for t in trs)} s.")
        return ("agrees" if ok_a and ok_t else "partly" if ok_a or ok_t else "disagrees"), txt
    if s.key in ("vi", "xi"):
        vals = [10.0, 20.0, 30.0, 40.0]
        amps = [at(P, a_pre, v) for v in vals]
        tsy = [at(P, P.tsypkin_amplitude_deg, v) for v in vals]
        mono = all(amps[i + 1] < amps[i] for i in range(3))
        txt = (f"Steady amplitude (sliding-aware orbit) at v = 10, 20, 30, 40 m/s: "
               f"{', '.join(_fmt(a) for a in amps)} deg, simulated {sims(S, vals)} deg; "
               f"{'falling' if mono else 'not monotone'} with v, and the oscillation persists "
               f"at 40 m/s (no transition to stability in this undamped model). The symmetric "
               f"Tsypkin cycle is v-independent ({', '.join(_fmt(a) for a in tsy)} deg): v acts "
               f"only through sliding.")
        if s.key == "xi":
            L = sr.simulation[(lab, "large")]
            both = [(at(S, S.amplitude_deg, v), at(L, L.amplitude_deg, v)) for v in vals
                    if S.periodic[_at(S, v)] and L.periodic[_at(L, v)]]
            diff = max((abs(a - b) / b for a, b in both), default=np.nan)
            txt += (f" From 1e-5 (cases 22-25) the simulated steady amplitudes are "
                    f"{sims(S, vals)} deg, from the large start {sims(L, vals)} deg; where both "
                    f"runs settled ({len(both)} of 4 speeds) they differ by at most "
                    f"{_fmt(100 * diff, 2)} % (asymmetric orbits come in mirror pairs, so the "
                    f"mean may flip sign).")
            ok = mono and len(both) > 0 and diff < 0.02
            return ("agrees" if ok else "partly"), txt
        # the paper sees a drift *to stability* between 20 and 30 m/s; a falling amplitude
        # with the oscillation still there at 30 and 40 m/s only half-confirms it
        gone = not np.isfinite(amps[2]) and not np.isfinite(amps[3])
        return ("agrees" if mono and gone else "partly" if mono else "disagrees"), txt
    if s.key == "vii":
        out = []
        ok = True
        for (lab2, ck) in ((s.series[0][1], (0.07678, 0.15)), (s.series[1][1], (0.07678, 0.20357))):
            S2 = sr.simulation[(lab2, "large")]
            P2 = sr.prediction[lab2]
            p0, p1 = at(P2, P2.amplitude_deg, ck[0]), at(P2, P2.amplitude_deg, ck[1])
            # no stable sliding orbit at the larger trail counts as "smaller" only if the
            # simulation settles lower; otherwise the claim is not shown
            if np.isfinite(p0) and np.isfinite(p1):
                ok &= p1 < p0
            else:
                i1 = _at(S2, ck[1])
                a1 = float(S2.amplitude_deg[i1])
                ok &= bool(S2.periodic[i1]) and np.isfinite(a1) and np.isfinite(p0) and a1 < p0
            out.append(f"{lab2}: t' = {ck[0]:g} -> {ck[1]:g} m gives {_fmt(p0)} -> {_fmt(p1)} deg "
                       f"predicted ({sim_txt(S2, ck[0])} -> {sim_txt(S2, ck[1])} deg simulated)")
        return ("agrees" if ok else "disagrees"), "; ".join(out) + "."
    if s.key == "viii":
        out = []
        ok = True
        for lab2 in (s.series[0][1], s.series[1][1]):
            S2 = sr.simulation[(lab2, "large")]
            P2 = sr.prediction[lab2]
            ks = (1e4, 1e5, 1e6)
            pr = [at(P2, P2.amplitude_deg, k) for k in ks]
            # no bounded orbit at low k (the run diverges) is the worst case
            pm = [np.inf if not np.isfinite(a) else a for a in pr]
            ok &= pm[0] > pm[1] > pm[2]
            out.append(f"{lab2}: k = 1e4, 1e5, 1e6 N/m give {', '.join(_fmt(a) for a in pr)} deg "
                       f"predicted ({sims(S2, ks)} deg simulated; n/a = no bounded orbit), "
                       f"a factor {_fmt(pr[1] / pr[2])} from 1e5 to 1e6 N/m")
        return (("agrees" if ok else "disagrees"),
                "; ".join(out) + ". No other parameter in the studies changes the amplitude as much.")
    raise KeyError(s.key)


def _attractor_notes(sr: StudyResult):
    """The points of :func:`_attractor_note`, one ``(where, simulation, explanation)``
    row each, for a table below the verdict."""
    rows = []
    for where, kind, S, i, a_p, a_s in _off_prediction(sr):
        if kind == "diverged":
            rows.append((where, S.status[i], "left the small-angle range "
                         "(|theta| > 1 rad)"))
        else:
            sim = f"{a_s:.3g} deg at {S.frequency_hz[i]:.3g} Hz"
            pred = f"{a_p:.3g} deg" if np.isfinite(a_p) else "none"
            why = ("still in its transient (not periodic to 1e-6)" if kind == "unsettled"
                   else "settled on another attractor")
            rows.append((where, sim, f"predicted {pred}; {why}"))
    return rows


def _off_prediction(sr: StudyResult):
    """The simulated points that do not end on the predicted orbit, in study order:
    ``(where, kind, S, i, a_p, a_s)`` with ``kind`` ``"diverged"`` (status not ok),
    ``"unsettled"`` (not periodic at the end) or ``"other"`` (periodic, another
    attractor); ``S`` the simulation series, ``i`` the point, ``a_p``/``a_s`` the predicted
    and simulated amplitudes [deg].  "Off" is an amplitude more than 10 % from the
    prediction, or a simulated amplitude where none is predicted."""
    s = sr.study
    for _case, lab in s.series:
        P = sr.prediction[lab]
        for start in s.starts:
            S = sr.simulation[(lab, start)]
            for i, v in enumerate(sr.values):
                a_p, a_s = P.amplitude_deg[i], S.amplitude_deg[i]
                where = f"{s.axis} = {v:g} ({lab}, {start} start)"
                if S.status[i] and S.status[i] != "ok":
                    yield where, "diverged", S, i, a_p, a_s
                elif np.isfinite(a_s) and (not np.isfinite(a_p) or abs(a_s - a_p) > 0.1 * a_p):
                    yield where, ("other" if S.periodic[i] else "unsettled"), S, i, a_p, a_s


def _attractor_note(sr: StudyResult):
    """Points where the simulation does not end on the predicted orbit, and why.

    A run that has not become periodic (to ``periodic_rtol``) by its end is still in
    its transient: the large start of several cases wanders irregularly for tens of
    seconds before it locks on to the sliding orbit (case 1 does so after about 100 s).
    A run that is periodic but differs from the prediction has settled on another
    attractor.  The two are reported separately.
    """
    found = {"unsettled": [], "other": [], "diverged": []}
    for where, kind, S, i, a_p, a_s in _off_prediction(sr):
        if kind == "diverged":
            found[kind].append(f"{where}: {S.status[i]}")
        else:
            found[kind].append(f"{where}: {a_s:.3g} deg at {S.frequency_hz[i]:.3g} Hz vs "
                               "predicted " + (f"{a_p:.3g} deg" if np.isfinite(a_p) else "none"))
    unsettled, other, diverged = found["unsettled"], found["other"], found["diverged"]
    parts = []
    if unsettled:
        parts.append("Simulations still in their transient at the end of the run (not periodic "
                     "to 1e-6; the large start can wander irregularly for tens of seconds "
                     "before it settles): " + "; ".join(unsettled) + ".")
    if other:
        parts.append("Simulations that settled on another attractor than the predicted "
                     "orbit: " + "; ".join(other) + ".")
    if diverged:
        parts.append("Runs that left the small-angle range (|theta| > 1 rad): "
                     + "; ".join(diverged) + ".")
    return (" " + " ".join(parts)) if parts else ""


def _diagram_jobs(study, quick, executor):
    """``{label: job}`` of the bifurcation diagrams of ``study`` (none unless it is one of
    :data:`DIAGRAM_STUDIES`).  On an executor each diagram is submitted at once and its
    job is the future, so the continuations run on the workers beside (and before) the
    sweeps instead of one after the other in the calling process afterwards; without
    one the job is the arguments, computed when it is collected.  The diagram is the same
    either way (the continuation is deterministic; tested)."""
    if study.key not in DIAGRAM_STUDIES:
        return {}
    vals = np.array(study.quick_values if quick else study.values, float)
    jobs = {}
    for case, label in study.series:
        args = (study, case, vals, quick)
        jobs[label] = (executor.submit(study_diagram, *args)
                       if executor is not None and executor != "serial" else args)
    return jobs


def _collect_diagram(job):
    return job.result() if hasattr(job, "result") else study_diagram(*job)


def run_study(study: Study, quick=False, executor=None, progress=None, duration_s=None,
              _diagrams=None):
    """Compute one study (prediction and simulation over its grid) and its verdict.

    Parameters
    ----------
    study : Study
    quick : bool
        Use ``study.quick_values`` and shorter simulations (10 s instead of 20 s).
    executor : concurrent.futures.Executor, optional
        Passed to :func:`sweep` (one point per chunk).
    progress : callable(str), optional
        Called with a line of text after each sweep.
    duration_s : float, optional
        Simulated time [s].

    Returns
    -------
    StudyResult
    """
    from ..castor import paper_case

    vals = np.array(study.quick_values if quick else study.values, float)
    if duration_s is None:
        duration_s = 6.0 if quick else 20.0
    ex = "serial" if executor is None else executor
    jobs = _diagram_jobs(study, quick, ex) if _diagrams is None else _diagrams
    pred, sim = {}, {}
    for case, label in study.series:
        base = paper_case(case)
        pred[label] = sweep(base, {study.axis: vals}, what="orbits", executor=ex, chunk_size=1)
        for start in study.starts:
            ic = list(LARGE_START if start == "large" else SMALL_START)
            sim[(label, start)] = sweep(base, {study.axis: vals}, what="simulate", executor=ex,
                                        chunk_size=1,
                                        simulate_kwargs={"initial": ic, "duration": duration_s})
        if progress:
            progress(f"study ({study.key}) {label}: {vals.size} points")
    sr = StudyResult(study=study, values=vals, prediction=pred, simulation=sim)
    if study.key in DIAGRAM_STUDIES:
        for _case, label in study.series:
            try:
                sr.diagrams[label] = _collect_diagram(jobs[label])
            except (RuntimeError, ValueError) as exc:
                sr.notes.append(f"{label}: no bifurcation diagram ({exc})")
        if progress:
            progress(f"study ({study.key}): bifurcation diagrams")
    sr.agrees, sr.verdict = _verdict(sr)
    lead = bifurcation_sentence(sr)
    if lead:
        sr.verdict = lead + " " + sr.verdict
    # the per-point explanations go below the verdict, not into it
    sr.notes.extend(_attractor_notes(sr))
    return sr


#: studies whose report shows bifurcation diagrams instead of joined points
DIAGRAM_STUDIES = ("vi", "vii", "viii")


def study_diagram(study: Study, case, vals, quick=False):
    """The bifurcation diagram of one series of a study, over the study's range.

    A logarithmic axis (the stiffness k) is continued in ``log10`` of the value and the
    values are converted back, so that the steps are even on the plotted axis.

    Parameters
    ----------
    study : Study
    case : int
        The paper case of the series.
    vals : ndarray
        The study's values (their range is continued).
    quick : bool
        Fewer continuation steps.

    Returns
    -------
    BifurcationDiagram
    """
    from ..castor import paper_case
    from ..relay.continuation import continue_family
    from .continuation import family_of

    base = paper_case(case)
    lo, hi = float(np.min(vals)), float(np.max(vals))
    steps = 30 if quick else 60
    if not study.log:
        from .continuation import continuation

        return continuation(base, study.axis, (lo, hi), steps=steps, census=2,
                            values=tuple(float(v) for v in vals))
    fam, unit, label = family_of(base, study.axis)
    d = continue_family(lambda u: fam(10.0 ** u), (np.log10(lo), np.log10(hi)),
                        band_hz=(1.0, 40.0), steps=steps, census=2, name=study.axis,
                        unit=unit, label=label, values=tuple(np.log10(vals)))
    for br in d.branches:
        for pt in br.points:
            pt.value = float(10.0 ** pt.value)
    for b in d.bifurcations:
        b.value = float(10.0 ** b.value)
    d.span = (lo, hi)
    return d


def bifurcation_sentence(sr: StudyResult) -> str:
    """One sentence with the bifurcation values of the studied oscillation: where a
    branch that carries a stable oscillation loses or regains stability (pitchfork,
    fold, period doubling, Neimark-Sacker) or starts or stops sliding.

    Parameters
    ----------
    sr : StudyResult
        A study with bifurcation diagrams.

    Returns
    -------
    str
        Empty if the study has no diagrams.
    """
    s = sr.study
    unit = AXIS_UNITS.get(s.axis, "")
    parts = []
    for _case, label in s.series:
        d = sr.diagrams.get(label)
        if d is None:
            continue
        keep = []
        for b in d.bifurcations:
            if b.branch < 0:
                continue
            br = d.branches[b.branch]
            if not any(p.stable for p in br.points):
                continue
            if b.type not in ("pitchfork", "fold", "period_doubling", "neimark_sacker",
                              "grazing_sliding"):
                continue
            before = [p for p in br.points if p.value < b.value]
            after = [p for p in br.points if p.value > b.value]
            sb = before[-1].stable if before else None
            sa = after[0].stable if after else None
            what = {"pitchfork": "pitchfork", "fold": "fold",
                    "period_doubling": "period doubling",
                    "neimark_sacker": "Neimark-Sacker",
                    "grazing_sliding": "sliding starts at the switch"}[b.type]
            name = br.kind.replace("_", " ")
            if sb is True and sa is False:
                act = f"the {name} loses stability"
            elif sb is False and sa is True:
                act = f"the {name} becomes stable"
            else:
                act = f"the {name} has a {what}"
                what = ""
            rank = (0 if what else 1, 0 if "symmetric" == br.kind.split("_")[0] else 1,
                    b.value)
            keep.append((rank, f"{act} at {s.axis} = {b.value:.6g} {unit}"
                         + (f" ({what})" if what else "")))
        if keep:
            # the verdict stays readable: the two changes of stability that matter most
            # (symmetric branches first); the full list is the table below the figure
            keep.sort()
            txt = "; ".join(t for _, t in keep[:2])
            more = len(keep) - 2
            parts.append(f"{label}: {txt}" + (f" (+{more} more in the table)" if more > 0 else ""))
        else:
            parts.append(f"{label}: no bifurcation of a stable oscillation in "
                         f"{d.span[0]:g}-{d.span[1]:g} {unit}")
    return ("Bifurcations: " + ". ".join(parts) + ".") if parts else ""


def run_studies(quick=False, executor=None, progress=None, keys=None):
    """All studies (or those in ``keys``), in order; returns a list of StudyResult.

    Parameters
    ----------
    quick : bool
        Reduced grids and short simulations.
    executor : concurrent.futures.Executor, optional
        Runs the sweeps' chunks (default: serial).
    progress : callable, optional
        Called with one line of text per study and series.
    keys : iterable of str, optional
        The studies to run, by key (``"i"`` ... ``"xi"``); default all.

    Returns
    -------
    list of StudyResult
    """
    chosen = [s for s in STUDIES if keys is None or s.key in keys]
    # the bifurcation diagrams (the costliest part) are submitted first, so that the
    # workers compute them while the sweeps of the studies before them queue behind
    ex = "serial" if executor is None else executor
    jobs = {s.key: _diagram_jobs(s, quick, ex) for s in chosen}
    return [run_study(s, quick=quick, executor=executor, progress=progress, _diagrams=jobs[s.key])
            for s in chosen]


def axis_unit(study: Study) -> str:
    """Unit of a study's axis."""
    return AXIS_UNITS.get(study.axis, "")
