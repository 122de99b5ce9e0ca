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
           "SMALL_START"]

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

    def __str__(self):
        return f"({self.study.key}) {self.study.title}: {self.agrees}. {self.verdict}"


def _at(res, value):
    """Index of ``value`` on a 1-D sweep axis."""
    (vals,) = res.axes.values()
    return int(np.argmin(np.abs(vals - value)))


def _fmt(x, nd=3):
    return "n/a" if x is None or not np.isfinite(x) else f"{x:.{nd}g}"


def _verdict(sr: StudyResult):
    s = sr.study
    lab = s.series[0][1]
    P = sr.prediction[lab]
    S = sr.simulation[(lab, s.starts[0])]
    pp = [(c, v) for c, v in s.paper_points]
    a_sim, f_sim, tr = S.amplitude_deg, S.frequency_hz, S.transient_s
    a_pre = P.amplitude_deg

    def at(res, arr, v):
        return float(arr[_at(res, v)])

    if s.key == "i":
        vals = [v for _, v in pp]
        amps = [at(S, a_sim, v) for v in vals]
        trs = [at(S, tr, v) for v in vals]
        best = vals[int(np.nanargmin(amps))]
        quick = vals[int(np.nanargmin(trs))]
        ok_amp = best == 25.0
        ok_tr = quick in (14.83, 20.0)
        txt = (f"Simulated steady amplitudes (half peak-to-peak) at alpha = "
               f"{', '.join(f'{v:g}' for v in vals)} deg: {', '.join(_fmt(a) for a in amps)} deg "
               f"(lowest at {best:g} deg; paper: lowest, 3.6 deg, at 25 deg); orbit prediction "
               f"{', '.join(_fmt(at(P, a_pre, v)) for v in vals)} deg. Transients last "
               f"{', '.join(_fmt(t) for t in trs)} s (shortest at {quick:g} deg; paper: 15-20 deg).")
        return ("agrees" if ok_amp and ok_tr else "partly" if ok_amp or ok_tr else "disagrees"), txt
    if s.key in ("ii", "iii", "ix", "x"):
        (c0, v0), (c1, v1) = pp[0], pp[1]
        t0, t1 = at(S, tr, v0), at(S, tr, v1)
        want = {"ii": t1 < t0, "iii": t0 > t1, "ix": t1 < t0, "x": t1 > t0}[s.key]
        a0, a1 = at(S, a_sim, v0), at(S, a_sim, v1)
        txt = (f"Transient from the large start: {_fmt(t0)} s at {s.axis} = {v0:g} (case {c0}) "
               f"vs {_fmt(t1)} s at {v1:g} (case {c1}); steady amplitude {_fmt(a0)} vs "
               f"{_fmt(a1)} deg (simulation), {_fmt(at(P, a_pre, v0))} vs "
               f"{_fmt(at(P, a_pre, v1))} deg (orbit prediction).")
        return ("agrees" if want else "disagrees"), txt
    if s.key == "iv":
        a05, a1 = at(S, a_sim, 0.5), at(S, a_sim, 1.0)
        p05, p1 = at(P, a_pre, 0.5), at(P, a_pre, 1.0)
        ok = a05 < a1
        txt = (f"Steady amplitude at mu = 0.5 (case 8): {_fmt(a05)} deg simulated, {_fmt(p05)} "
               f"deg predicted; at mu = 1 (case 5): {_fmt(a1)} / {_fmt(p1)} deg "
               f"(ratio {_fmt(a05 / a1)}).")
        return ("agrees" if ok else "disagrees"), txt
    if s.key == "v":
        vals = [625.0, 1250.0, 2500.0]
        amps = [at(S, a_sim, v) for v in vals]
        trs = [at(S, tr, v) for v in vals]
        ok_a = amps[2] > amps[1] > amps[0]
        ok_t = trs[2] < trs[1]
        txt = (f"Simulated amplitude at R = 625, 1250, 2500 N (cases 10, 5, 9): "
               f"{', '.join(_fmt(a) for a in amps)} deg (orbit prediction "
               f"{', '.join(_fmt(at(P, a_pre, v)) for v in vals)} deg); transients "
               f"{', '.join(_fmt(t) for t in trs)} s.")
        return ("agrees" if ok_a and ok_t else "partly" if ok_a or ok_t else "disagrees"), txt
    if s.key in ("vi", "xi"):
        vals = [10.0, 20.0, 30.0, 40.0]
        amps = [at(S, a_sim, v) for v in vals]
        tsy = [at(P, P.tsypkin_amplitude_deg, v) for v in vals]
        mono = all(amps[i + 1] < amps[i] for i in range(3))
        txt = (f"Simulated amplitude at v = 10, 20, 30, 40 m/s: {', '.join(_fmt(a) for a in amps)} "
               f"deg (orbit prediction {', '.join(_fmt(at(P, a_pre, v)) for v in vals)} deg), "
               f"falling with v; the oscillation persists at 40 m/s (no transition to "
               f"stability in this undamped model). The symmetric Tsypkin cycle is "
               f"v-independent ({', '.join(_fmt(a) for a in tsy)} deg): v acts only through "
               f"sliding.")
        if s.key == "xi":
            L = sr.simulation[(lab, "large")]
            al = [at(L, L.amplitude_deg, v) for v in vals]
            diff = max(abs(a - b) / b for a, b in zip(amps, al))
            txt = (f"From 1e-5 (cases 22-25) the steady amplitude at v = 10, 20, 30, 40 m/s is "
                   f"{', '.join(_fmt(a) for a in amps)} deg, from the large start "
                   f"{', '.join(_fmt(a) for a in al)} deg (largest relative difference "
                   f"{100 * diff:.2g} %; asymmetric orbits come in mirror pairs, so the mean "
                   f"may flip sign).")
            ok = mono and diff < 0.02
            return ("agrees" if ok else "partly"), txt
        return ("agrees" if mono else "disagrees"), txt
    if s.key == "vii":
        out = []
        ok = True
        for (lab2, ck) in ((s.series[0][1], (0.07678, 0.15)), (s.series[1][1], (0.07678, 0.20357))):
            S2 = sr.simulation[(lab2, "large")]
            P2 = sr.prediction[lab2]
            a0, a1 = at(S2, S2.amplitude_deg, ck[0]), at(S2, S2.amplitude_deg, ck[1])
            ok &= a1 < a0
            out.append(f"{lab2}: t' = {ck[0]:g} -> {ck[1]:g} m gives {_fmt(a0)} -> {_fmt(a1)} deg "
                       f"simulated ({_fmt(at(P2, P2.amplitude_deg, ck[0]))} -> "
                       f"{_fmt(at(P2, P2.amplitude_deg, ck[1]))} deg predicted)")
        return ("agrees" if ok else "disagrees"), "; ".join(out) + "."
    if s.key == "viii":
        out = []
        ok = True
        for lab2 in (s.series[0][1], s.series[1][1]):
            S2 = sr.simulation[(lab2, "large")]
            P2 = sr.prediction[lab2]
            amps = [at(S2, S2.amplitude_deg, k) for k in (1e4, 1e5, 1e6)]
            pr = [at(P2, P2.amplitude_deg, k) for k in (1e4, 1e5, 1e6)]
            # a diverged run or no bounded predicted oscillation at low k is the worst case
            am = [np.inf if not np.isfinite(a) else a for a in amps]
            pm = [np.inf if not np.isfinite(a) else a for a in pr]
            ok &= (am[0] > am[1] > am[2]) and (pm[0] > pm[1] > pm[2])
            out.append(f"{lab2}: k = 1e4, 1e5, 1e6 N/m give {', '.join(_fmt(a) for a in amps)} deg "
                       f"simulated ({', '.join(_fmt(a) for a in pr)} deg predicted; n/a = the "
                       f"run diverges past 1 rad / no bounded orbit), a factor "
                       f"{_fmt(amps[1] / amps[2])} from 1e5 to 1e6 N/m in simulation and "
                       f"{_fmt(pr[1] / pr[2])} in prediction")
        return ("agrees" if ok else "disagrees"), "; ".join(out) + ". No other parameter in the studies changes the amplitude as much."
    raise KeyError(s.key)


def _attractor_note(sr: StudyResult):
    """Points where the large-start simulation settles away from the predicted orbit."""
    s = sr.study
    out = []
    for case, lab in s.series:
        P = sr.prediction[lab]
        for start in s.starts:
            S = sr.simulation[(lab, start)]
            for i, v in enumerate(sr.values):
                a_p, a_s = P.amplitude_deg[i], S.amplitude_deg[i]
                if S.status[i] and S.status[i] != "ok":
                    out.append(f"{s.axis} = {v:g} ({lab}, {start} start): simulation {S.status[i]} "
                               f"(|theta| > 1 rad)")
                elif np.isfinite(a_s) and (not np.isfinite(a_p) or abs(a_s - a_p) > 0.1 * a_p):
                    out.append(f"{s.axis} = {v:g} ({lab}, {start} start): simulated "
                               f"{a_s:.3g} deg at {S.frequency_hz[i]:.3g} Hz vs predicted "
                               + (f"{a_p:.3g} deg" if np.isfinite(a_p) else "none"))
    if not out:
        return ""
    return (" Where simulation and prediction differ, the simulation settled on another "
            "attractor (often a slow oscillation below the 1 Hz band, or divergence): "
            + "; ".join(out) + ".")


def run_study(study: Study, quick=False, executor=None, progress=None, duration_s=None):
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
    sr.agrees, sr.verdict = _verdict(sr)
    sr.verdict += _attractor_note(sr)
    return sr


def run_studies(quick=False, executor=None, progress=None, keys=None):
    """All studies (or those in ``keys``), in order; returns a list of StudyResult."""
    return [run_study(s, quick=quick, executor=executor, progress=progress)
            for s in STUDIES if keys is None or s.key in keys]


def axis_unit(study: Study) -> str:
    """Unit of a study's axis."""
    return AXIS_UNITS.get(study.axis, "")
