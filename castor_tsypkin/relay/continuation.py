r"""One-parameter continuation of relay cycles and Filippov orbits, and their bifurcations.

A *family* of relay loops is a callable ``value -> RelaySystem``.  :func:`continue_family`
finds every oscillation of the family at the start value (the crossings of the exact
Tsypkin locus and the Filippov orbits :func:`.orbits.attach_sliding_orbits` finds), and
at a few census values inside the range, and follows each one as a *branch* over the
range by pseudo-arclength continuation:

* **symmetric cycles** solve the exact Tsypkin condition ``Im F(omega; p) = -pi eps /
  (4 d)`` (eq. 45) in the unknowns ``(omega, p)``; ``d Im F / d omega`` is analytic
  (:meth:`.locus._Modal.sums`).  Every point is then built exactly
  (:func:`.cycles.build_limit_cycle`): amplitude, the one-switch and sliding checks and
  the Floquet multipliers.  Only the points where the cycle is valid (simple, right
  switch direction, no sliding by (32)) are reported; the candidate is followed through
  the invalid stretches, because that is where it becomes valid again.
* **Filippov orbits** (symmetric, asymmetric, multi-loop, with or without sliding)
  solve ``P(x; p) = x`` with ``C x = c`` for the exact return map ``P`` of
  :mod:`.orbits` (the half-period map with the symmetry ``x -> -x`` for a symmetric
  orbit, the full-period map otherwise).  Its Jacobian in ``x`` is exact (saltation
  matrices); the derivative in ``p`` is a forward difference, taken once per corrector
  solve (it only sets the speed of convergence, not the solution).

Pseudo-arclength: the unknowns ``z = (u, p)`` are scaled (``p`` by the range, ``u`` by
five times its size at the seed, so that a branch advances mostly in ``p``); from the
last point the predictor steps along the secant (the null vector of ``[G_u G_p]`` at the
first point).  Where the branch is far from a fold (the secant's ``p`` component above
0.3 for cycles, 0.1 for orbits) the corrector is Newton at the predicted ``p`` from the
predicted state (the compiled return-map Newton of :mod:`.orbits` for orbits): a sweep
with the previous point as the seed.  Near a fold it is Newton on the bordered system,
on the hyperplane orthogonal to the secant, so that the fold is passed.  Every new
parameter value of an orbit costs a :class:`.filippov.FilippovFlow`, so for orbits the
bordered corrector keeps ``p`` after its first step and finishes with Newton at that
fixed ``p`` (going on with bordered steps only if that fails), reuses ``d G / d p``
within two steps, and solves a converged point at the ``p`` of its last iterate.  The
step grows by 1.3 after an easy correction and halves after a failed one, or after one
that lands more than half a step from the prediction or moves the frequency or
amplitude by more than 15 %.
Requested values (``values=``) and the ends of the range are landed on exactly.  A
branch stops at the end of the range, when an asymmetric orbit reaches the symmetric
orbit it branches from, when a symmetric orbit stops sliding (it is then the symmetric
cycle, traced on its own), or when it runs onto a branch already traced.  Every
accepted point solves its equations to ``1e-12`` relative, so it is the pointwise
solution at its parameter value.

Bifurcations are detected by sign changes of test functions between consecutive points
and located on the branch (Brent's method on the chord parameter ``sigma`` between the
two points, each ``sigma`` a corrected point) to ``1e-12`` of the step, i.e. far below
``1e-8`` in the parameter:

``fold``
    cycles: ``d Im F / d omega = 0``; orbits: ``det(J - I) = 0`` (a multiplier of the
    return map through +1).
``pitchfork``
    symmetric branches: ``det(J_half + I) = 0``, a multiplier of the half-period map
    with the symmetry through -1 (a full-period multiplier through +1 while the orbit
    stays symmetric): the symmetry-breaking birth of a mirror pair of asymmetric orbits.
``period_doubling``
    asymmetric orbits: ``det(J + I) = 0``.
``neimark_sacker``
    ``det(J (.) J - I) = 0`` (bialternate product: two multipliers with product 1),
    kept where they are a complex pair on the unit circle.
``grazing_sliding``
    the switch margin of (32) of a symmetric cycle passes through zero: sliding starts
    at the switch (the cycle stops being valid and the symmetric sliding orbit is
    born).
``one_switch_loss``
    the smallest interior dip of ``y + eps`` over the half period of a symmetric cycle
    passes through zero: the relay input touches the threshold inside the half period.
``sliding_segment_birth``, ``sliding_segment_death``, ``crossing_sliding``
    the sequence of bang-bang and sliding segments of an orbit changes (a sliding
    segment appears, disappears, or the switching pattern changes otherwise); located
    by bisection of "same sequence as the first point".

Branch switching: at a pitchfork the asymmetric pair is traced from the symmetric
orbit along the critical eigenvector (one member; the other is its mirror image); at
``grazing_sliding`` and ``one_switch_loss`` the symmetric Filippov orbit on the invalid
side is traced; at a period doubling of an orbit the orbit of twice the period is
started along the eigenvector of -1 and traced (:mod:`.doubling`, up to four passes of
the one-loop map).  At a Neimark-Sacker point an invariant torus is born, which is not a
periodic orbit: the point is reported with a note, and no branch starts there.
"""
from __future__ import annotations

import math
import time
from collections import OrderedDict
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq

from . import orbits as _orb
from .crossings import LocusCrossing, check_band, default_band_hz, locus_crossings
from .cycles import build_limit_cycle, build_limit_cycles
from .filippov import FilippovFlow
from .kinds import analysis_for
from .linear import eigenvalues, refine_stationary
from .locus import _modal_for, _singular_mask
from .returnmap import ReturnMap
from .switching import SLIDING_CODES
from .system import RelaySystem

__all__ = ["check_span", "continue_family", "BifurcationDiagram", "Branch", "BranchPoint",
           "Bifurcation",
           "BIFURCATION_TYPES", "BRANCH_KINDS", "OrbitSolver", "ContinuationFailure",
           "critical_direction", "leave_along"]

#: the ``type`` of a located bifurcation, and what it means
BIFURCATION_TYPES = {
    "fold": "fold (saddle-node): the branch turns back",
    "pitchfork": "symmetry-breaking pitchfork: a mirror pair of asymmetric orbits is born",
    "period_doubling": "period doubling: a full-period multiplier through -1",
    "neimark_sacker": "Neimark-Sacker: a complex pair of multipliers through the unit circle",
    "grazing_sliding": "switch margin of (32) through zero: sliding starts at the switch",
    "one_switch_loss": "the relay input touches the threshold inside a half period",
    "sliding_segment_birth": "a new sliding segment appears in the orbit",
    "sliding_segment_death": "a sliding segment of the orbit disappears",
    "crossing_sliding": "the switching/sliding pattern of the orbit changes",
}

#: ``kind`` of a branch
BRANCH_KINDS = {
    "symmetric_cycle": "symmetric simple cycle (exact Tsypkin conditions)",
    "symmetric_orbit": "symmetric Filippov orbit (half-period map with x -> -x)",
    "asymmetric_orbit": "asymmetric Filippov orbit (full-period map; its mirror image is one too)",
    "doubled_orbit": "orbit of twice the period born at a period doubling (passes of the "
                     "full-period map)",
}

#: the unknowns u enter the arclength divided by this times their size at the seed (the
#: parameter by its range): a branch whose state changes by a few times its size over
#: the range then still advances mostly in the parameter, as a sweep would
_U_WEIGHT = 5.0


# ============================================================================ results
@dataclass(eq=False)
class BranchPoint:
    """One point of a branch: a periodic solution at one parameter value.

    Attributes
    ----------
    value : float
        Parameter value.
    frequency_hz : float
    amplitude_output : float
        Amplitude of ``y`` (``max |y|`` for a symmetric cycle, half peak-to-peak for an
        orbit; the same number for a symmetric one).
    amplitude_deg, mean_deg : float or None
        Half peak-to-peak and mean of the first ``display`` state shown in degrees
        (castor: theta); ``None`` for a loop without one.
    sliding_percent : float
        Share of the period spent sliding.
    multipliers : ndarray
        Nontrivial Floquet multipliers of the full period (absolute values, ascending).
    stable : bool
        Every multiplier inside the unit circle.
    valid : bool
        For a symmetric cycle, the checks of (32) and one switch per half period hold;
        always True for an orbit.
    """

    value: float
    frequency_hz: float
    amplitude_output: float
    amplitude_deg: float | None
    mean_deg: float | None
    sliding_percent: float
    multipliers: np.ndarray
    stable: bool
    valid: bool = True
    # solver data: the unknowns u (omega for a cycle, the section point for an orbit)
    u: np.ndarray = field(default=None, repr=False)
    level: float = 0.0
    mode: int = 1
    period_s: float = float("nan")
    eigenvalues: np.ndarray = field(default=None, repr=False)
    tests: dict = field(default_factory=dict, repr=False)
    signature: tuple = ()
    system: RelaySystem | None = field(default=None, repr=False)
    orbit: object | None = field(default=None, repr=False)
    cycle: object | None = field(default=None, repr=False)

    def to_dict(self) -> dict:
        """JSON record (the contract keys)."""
        return {
            "value": float(self.value), "frequency_hz": float(self.frequency_hz),
            "amplitude_output": float(self.amplitude_output),
            "amplitude_deg": None if self.amplitude_deg is None else float(self.amplitude_deg),
            "mean_deg": None if self.mean_deg is None else float(self.mean_deg),
            "sliding_percent": float(self.sliding_percent),
            "multipliers": [float(m) for m in self.multipliers],
            "stable": bool(self.stable),
        }


@dataclass(eq=False)
class Branch:
    """A traced branch.

    Attributes
    ----------
    kind : str
        Its kind, a key of :data:`BRANCH_KINDS`.
    points : list of BranchPoint
        Its points in order along the branch (from the end traced backwards).
    status : list of str
        Why each end stopped: ``[start end, far end]`` (``"seed"`` for an end that was
        not traced).
    origin : str
        Where the branch was started from (``"census"``: a solution of the census at a
        census value; else, e.g., the bifurcation it leaves).
    """

    kind: str
    points: list
    status: list = field(default_factory=list)
    origin: str = "census"

    def to_dict(self) -> dict:
        return {"kind": self.kind, "points": [p.to_dict() for p in self.points],
                "status": list(self.status), "origin": self.origin}

    @property
    def values(self) -> np.ndarray:
        return np.array([p.value for p in self.points])


@dataclass(eq=False)
class Bifurcation:
    """A located bifurcation and the solution there.

    Attributes
    ----------
    type : str
        A key of :data:`BIFURCATION_TYPES`.
    value : float
        Parameter value [unit of the parameter].
    branch : int
        Index of the branch it lies on.
    frequency_hz : float
        Frequency of the solution there [Hz].
    amplitude_deg : float or None
        Its amplitude [deg] for the castor (``None`` for a loop without a display angle).
    amplitude_output : float
        Its amplitude of ``y`` [units of y].
    detail : str
        What was seen, or ``""``: the angle of the multipliers of a Neimark-Sacker
    point, the change of segment sequence of a sliding bifurcation.
    """

    type: str
    value: float
    branch: int
    frequency_hz: float
    amplitude_deg: float | None
    amplitude_output: float = float("nan")
    detail: str = ""

    def to_dict(self) -> dict:
        return {"type": self.type, "value": float(self.value), "branch": int(self.branch),
                "frequency_hz": float(self.frequency_hz),
                "amplitude_deg": None if self.amplitude_deg is None else float(self.amplitude_deg),
                "amplitude_output": float(self.amplitude_output), "detail": self.detail}


@dataclass(eq=False)
class BifurcationDiagram:
    """Branches and bifurcations of a one-parameter family of relay loops.

    Attributes
    ----------
    name : str
        Parameter name; ``unit`` its unit (for labels).
    span : (float, float)
        Start and stop values.
    branches : list of Branch
    bifurcations : list of Bifurcation
    castor : bool
        The loops display a state in degrees (castor: theta; ``amplitude_deg`` is
        defined).
    elapsed_s : float
        Wall time of the continuation.
    notes : list of str
    """

    name: str
    span: tuple
    branches: list
    bifurcations: list
    castor: bool = False
    unit: str = ""
    label: str = ""
    elapsed_s: float = float("nan")
    notes: list = field(default_factory=list)

    def to_dict(self) -> dict:
        """JSON-ready: ``branches: [{kind, points: [...]}]``, ``bifurcations: [...]``."""
        return {"parameter": self.name, "unit": self.unit, "span": [float(v) for v in self.span],
                "system": self.label,
                "branches": [b.to_dict() for b in self.branches],
                "bifurcations": [b.to_dict() for b in self.bifurcations],
                "elapsed_s": float(self.elapsed_s), "notes": list(self.notes)}

    def of_type(self, kind) -> list:
        """The bifurcations of one ``type``."""
        return [b for b in self.bifurcations if b.type == kind]

    def _amp_text(self, amp_deg, amp_out):
        return f"{amp_deg:.4g} deg" if amp_deg is not None else f"|y| {amp_out:.4g}"

    def __str__(self):
        u = f" {self.unit}" if self.unit else ""
        lines = [f"Bifurcation diagram in {self.name} from {self.span[0]:g} to "
                 f"{self.span[1]:g}{u}" + (f" ({self.label})" if self.label else "")
                 + f": {len(self.branches)} branches, {len(self.bifurcations)} bifurcations, "
                 f"{self.elapsed_s:.2f} s"]
        for i, b in enumerate(self.branches):
            p0, p1 = b.points[0], b.points[-1]
            n_st = sum(p.stable for p in b.points)
            lines.append(
                f"  [{i}] {b.kind:17s} {len(b.points):4d} points, {self.name} {p0.value:.6g} -> "
                f"{p1.value:.6g}{u}, {p0.frequency_hz:.4f} -> {p1.frequency_hz:.4f} Hz, "
                f"{self._amp_text(p0.amplitude_deg, p0.amplitude_output)} -> "
                f"{self._amp_text(p1.amplitude_deg, p1.amplitude_output)}, "
                f"stable at {n_st}/{len(b.points)}")
        for b in self.bifurcations:
            lines.append(f"  {b.type:22s} at {self.name} = {b.value:.10g}{u} on branch "
                         f"[{b.branch}]: {b.frequency_hz:.4f} Hz, "
                         f"{self._amp_text(b.amplitude_deg, b.amplitude_output)}"
                         + (f" ({b.detail})" if b.detail else ""))
        lines.extend(f"  note: {n}" for n in self.notes)
        return "\n".join(lines)

    def _repr_html_(self):
        import html

        u = html.escape(self.unit)
        rows = "".join(
            f"<tr><td>[{i}]</td><td>{b.kind}</td><td>{len(b.points)}</td>"
            f"<td>{b.points[0].value:.6g} &ndash; {b.points[-1].value:.6g}</td>"
            f"<td>{b.points[0].frequency_hz:.4f} &ndash; {b.points[-1].frequency_hz:.4f}</td>"
            f"<td>{sum(p.stable for p in b.points)}/{len(b.points)}</td></tr>"
            for i, b in enumerate(self.branches))
        bif = "".join(
            f"<tr><td>{b.type}</td><td>{b.value:.10g} {u}</td><td>[{b.branch}]</td>"
            f"<td>{b.frequency_hz:.4f}</td>"
            f"<td>{html.escape(self._amp_text(b.amplitude_deg, b.amplitude_output))}</td></tr>"
            for b in self.bifurcations)
        return (f"<p><b>Bifurcation diagram</b> in {html.escape(self.name)} from "
                f"{self.span[0]:g} to {self.span[1]:g} {u}</p>"
                "<table><tr><th></th><th>kind</th><th>points</th><th>range</th>"
                f"<th>Hz</th><th>stable</th></tr>{rows}</table>"
                "<table><tr><th>bifurcation</th><th>value</th><th>branch</th><th>Hz</th>"
                f"<th>amplitude</th></tr>{bif}</table>")

    def plot(self, ax=None, y="amplitude_deg", **kwargs):
        """Draw the diagram; see
        :func:`castor_tsypkin.plotting.bifurcation_plot.bifurcation_plot`."""
        from ..plotting.bifurcation_plot import bifurcation_plot

        return bifurcation_plot(self, ax=ax, y=y, **kwargs)


# ====================================================================== the solvers
class ContinuationFailure(RuntimeError):
    """A point of a branch cannot be solved (the corrector, Newton or the return map
    failed there).

    Parameters
    ----------
    *args
        The message, as for any exception.
    """


def _bialternate_det(J):
    """``det(J (.) J - I)``: zero where two eigenvalues of ``J`` have product 1."""
    n = J.shape[0]
    P, Q = _pairs(n)
    # B[a, b] = J[p_a, p_b] J[q_a, q_b] - J[p_a, q_b] J[q_a, p_b], all entries at once
    B = J[P[:, None], P[None, :]] * J[Q[:, None], Q[None, :]] \
        - J[P[:, None], Q[None, :]] * J[Q[:, None], P[None, :]]
    return float(np.linalg.det(B - np.eye(P.size)))


_PAIRS = {}


def _pairs(n):
    """Index arrays ``(p, q)`` of the pairs ``p > q`` of ``range(n)``, in the order of the
    bialternate product's rows (cached per ``n``)."""
    got = _PAIRS.get(n)
    if got is None:
        idx = [(p, q) for p in range(1, n) for q in range(p)]
        got = _PAIRS[n] = (np.array([p for p, _ in idx], dtype=np.intp),
                           np.array([q for _, q in idx], dtype=np.intp))
    return got


class _Family:
    """The family with a cache of systems, flows and modal data per parameter value.

    Keyed by the float value, least recently used first out: the branches of one
    family are traced over the same range, so a value met again (a cycle branch, an
    orbit branch, a located bifurcation and the branch switched to there) reuses the
    system, its :class:`FilippovFlow` and its modal data instead of rebuilding them.
    """

    #: values kept (a system with its flow is a few kB)
    size = 4096

    def __init__(self, family, span):
        self.family = family
        self.span = span
        self._sys = OrderedDict()
        self._flows = OrderedDict()
        self._modal = OrderedDict()

    def _get(self, cache, p, make):
        got = cache.get(p)
        if got is None:
            got = make()
            cache[p] = got
            if len(cache) > self.size:
                cache.popitem(last=False)
        else:
            cache.move_to_end(p)
        return got

    def system(self, p) -> RelaySystem:
        p = float(p)
        return self._get(self._sys, p, lambda: self._make(p))

    def _make(self, p):
        try:
            rs = self.family(p)
        except ValueError as exc:
            # a value outside the family's domain (a speed below zero, ...): the
            # branch cannot go there
            raise ContinuationFailure(str(exc)) from None
        if not isinstance(rs, RelaySystem):
            raise TypeError(f"the family must return a RelaySystem, got {type(rs).__name__}")
        return rs

    def flow(self, p) -> FilippovFlow:
        p = float(p)
        return self._get(self._flows, p, lambda: FilippovFlow(self.system(p)))

    def modal(self, p):
        """The modal locus data (:func:`.locus._modal_for`) of the system at ``p``."""
        p = float(p)
        return self._get(self._modal, p, lambda: _modal_for(self.system(p)))


class _CycleSolver:
    """Symmetric cycle: ``g(omega, p) = Im F(omega; p) + pi eps / (4 d) = 0``."""

    kind = "symmetric_cycle"
    symmetric = True
    #: the tracer corrects at the predicted p where the tangent's p share is above this
    #: (a point costs no flow: the bordered corrector is as cheap)
    fixed_p_above = 0.3
    #: the bordered corrector goes on to convergence (see _Tracer.correct)
    freeze = False

    def __init__(self, fam: _Family, band):
        self.fam = fam
        self.band = band

    def residual(self, u, p):
        rs = self.fam.system(p)
        w = float(u[0])
        lo, hi = self.band
        if not (lo <= w <= hi) or _singular_mask(rs, np.array([w]))[0]:
            raise ContinuationFailure("the crossing left the band or reached a locus pole")
        md = self.fam.modal(p)
        level = -np.pi * rs.hysteresis / (4.0 * rs.relay_height)
        if md.ok:
            re, im, d_im = md.sums(np.array([w]), derivative=True)
            g, dg = float(im[0]) - level, float(d_im[0])
        else:
            from .locus import exact_evaluator

            ev = exact_evaluator(rs)
            dw = 1e-6 * w
            F = ev(np.array([w, w - dw, w + dw]))
            g, dg = float(F[0].imag) - level, float((F[2].imag - F[1].imag) / (2 * dw))
        if not (math.isfinite(g) and math.isfinite(dg)):
            raise ContinuationFailure("the locus is not finite there")
        return np.array([g]), np.array([[dg]])

    def scale(self, point):
        return np.array([abs(point.u[0])]) * _U_WEIGHT

    def merged(self, point, last):
        return ""

    def collapsed(self, point):
        return ""

    def solve_at(self, u, p):
        """Newton on ``omega`` at fixed ``p``."""
        w = float(u[0])
        for _ in range(30):
            g, dg = self.residual(np.array([w]), p)
            step = float(g[0] / dg[0, 0]) if dg[0, 0] != 0 else float("inf")
            if not math.isfinite(step) or abs(step) > 0.2 * w:
                raise ContinuationFailure("Newton on the crossing failed")
            w -= step
            if abs(step) <= 1e-14 * w:
                break
        else:
            raise ContinuationFailure("Newton on the crossing did not converge")
        return self.point(np.array([w]), p)

    def point(self, u, p):
        rs = self.fam.system(p)
        w = float(u[0])
        md = self.fam.modal(p)
        if md.ok:
            re, im, d_im = md.sums(np.array([w]), derivative=True)
            re, slope = float(re[0]), float(d_im[0])
        else:
            from .locus import exact_evaluator

            dw = 1e-6 * w
            F = exact_evaluator(rs)(np.array([w, w - dw, w + dw]))
            re, slope = float(F[0].real), float((F[2].imag - F[1].imag) / (2 * dw))
        bound = float(np.pi * rs.CB / (4.0 * w))
        cr = LocusCrossing(omega=w, frequency_hz=w / (2 * np.pi), period_s=2 * np.pi / w,
                           re_F=re, bound=bound, on_negative_real_axis=bool(re < 0),
                           slope=slope, tsypkin_stable=bool(slope > 0), harmonics="exact")
        lc = build_limit_cycle(rs, cr)
        return _cycle_point(rs, lc, p, re < bound)


def _interior_dip(rs, lc):
    """Smallest interior local minimum of ``y + eps`` over the half period (``+inf`` if
    ``y`` has none): the one-switch property fails where it is negative."""
    src = lc._amplitude_source
    if isinstance(src, np.ndarray):
        return float("inf")
    ts, X, w = src
    b = w * rs.B
    yd = X @ rs.CA + w * rs.CB                      # y' at the samples
    best = float("inf")
    dt = float(ts[1] - ts[0])
    for k in np.flatnonzero((yd[:-1] < 0) & (yd[1:] >= 0)).tolist():
        s, x = refine_stationary(rs.A, b, X[k], dt, rs.CA, w * rs.CB, x_hi=X[k + 1])
        best = min(best, float(rs.C @ x) + rs.hysteresis)
    return best


def _deg_state(rs):
    """``(name, factor)`` of the first of the system's ``display`` states shown in degrees
    (castor: theta), else ``None``: the state that ``amplitude_deg`` and ``mean_deg``
    report (the relay layer reads only the display data, never a castor type)."""
    for nm, (unit, factor) in rs.display.items():
        if unit == "deg":
            return nm, factor
    return None


def _castor(rs):
    return _deg_state(rs) is not None


def _cycle_point(rs, lc, p, bound_ok=True):
    deg = _deg_state(rs)
    castor = deg is not None
    valid = bool(lc.valid and bound_ok)
    amp_deg = float(deg[1] * lc.state_amplitude(deg[0])) if castor else None
    W_ev = None
    # the switch margin decides sliding (32) only without hysteresis
    tests = {"slope": float(lc.crossing.slope),
             "margin": float(lc.switch_margin) if rs.hysteresis == 0 else None}
    # "dip" (the interior dip of y + eps) is evaluated on demand by _test_value: it is
    # only compared where the cycle's validity changes between two points
    if lc.multipliers is not None:
        from .cycles import half_period_jacobian

        # the half-period map with the symmetry is x -> -phi(x): its Jacobian is -W
        W = -half_period_jacobian(rs, lc.omega, lc.x0)
        W_ev = eigenvalues(W)
        tests.update(_map_tests(W, True))
    mult = lc.multipliers if lc.multipliers is not None else np.array([])
    return BranchPoint(
        value=float(p), frequency_hz=lc.frequency_hz, amplitude_output=lc.amplitude_output,
        amplitude_deg=amp_deg, mean_deg=0.0 if castor else None, sliding_percent=0.0,
        multipliers=np.asarray(mult, float), stable=bool(valid and lc.orbitally_stable),
        valid=valid, u=np.array([lc.omega]), period_s=lc.period_s, eigenvalues=W_ev,
        tests=tests, signature=("cycle",), system=rs, cycle=lc)


def _map_tests(J, symmetric):
    """Test functions of a return-map Jacobian (see the module docstring)."""
    n = J.shape[0]
    I = np.eye(n)
    t = {"fold": float(np.linalg.det(J - I)), "ns": _bialternate_det(J)}
    if symmetric:
        t["pitchfork"] = float(np.linalg.det(J + I))
    else:
        t["pd"] = float(np.linalg.det(J + I))
    return t


def _signature(segs):
    """The mode sequence of the segments (with consecutive repeats merged)."""
    out = []
    for s in segs:
        if not out or out[-1] != s.mode:
            out.append(int(s.mode))
    return tuple(out)


@dataclass(frozen=True)
class _Sequence:
    """The parameter value and segment sequence of an orbit (no other data)."""

    value: float
    signature: tuple


class OrbitSolver:
    """Filippov orbit: ``P(x; p) - x = 0`` on the section ``C x = level``.

    The solver of the continuation for a symmetric orbit (the half-period map with
    ``x -> -x``) or an asymmetric one (the full-period map).

    Parameters
    ----------
    fam : _Family
        The parameter family (systems and flows per parameter value, cached).
    symmetric : bool
        A symmetric orbit (kind ``symmetric_orbit``) or not (``asymmetric_orbit``).
    level : float
        Section level of ``y = C x`` [units of y].
    mode : int
        Relay mode at the section point.
    period : float
        Period of the orbit at the start [s] (the return map looks ``4 period`` ahead).
    """

    #: every new p costs a FilippovFlow, so the tracer corrects at fixed p (compiled
    #: Newton, one flow) wherever the tangent's p share is above this, and the bordered
    #: corrector keeps p after its first step (see _Tracer.correct)
    fixed_p_above = 0.1
    freeze = True

    def __init__(self, fam: _Family, symmetric, level, mode, period):
        self.fam = fam
        self.symmetric = bool(symmetric)
        self.kind = "symmetric_orbit" if symmetric else "asymmetric_orbit"
        self.level = float(level)
        self.mode = int(mode)
        self.period = float(period)

    def return_map(self, flow, rs, x):
        """``(P(x), J, segments)`` of the return map this orbit is a fixed point of."""
        return ReturnMap(flow, self.level, 4.0 * self.period,
                         half=self.symmetric).jacobian(x, self.mode)

    def solve(self, flow, rs, u):
        """Newton at fixed ``p`` from ``u`` on the section: ``(x, J, segments,
        iterations, residual)`` (the compiled Newton of :mod:`.orbits`)."""
        return tuple(ReturnMap(flow, self.level, 4.0 * self.period,
                               half=self.symmetric).newton(u, self.mode, 30))

    def residual(self, u, p):
        rs = self.fam.system(p)
        flow = self.fam.flow(p)
        C = rs.C
        cc = float(C @ C)
        # the map runs from the projection of u on the section of this p: C may depend
        # on p (the castor's q depends on v), and from a point off the section the
        # "next crossing" is meaningless
        u = np.asarray(u, float)
        xp = u + C * ((self.level - float(C @ u)) / cc)
        try:
            Px, J, segs = self.return_map(flow, rs, xp)
        except (RuntimeError, ValueError, np.linalg.LinAlgError) as exc:
            raise ContinuationFailure(str(exc)) from None
        n = rs.n_states
        Pi = np.eye(n) - np.outer(C, C) / cc
        G = np.concatenate([Px - xp, [float(C @ u) - self.level]])
        Gu = np.vstack([(J - np.eye(n)) @ Pi, C[None, :]])
        return G, Gu

    def more_tests(self, flow, rs, x):
        """Further test values of a point (none here; see :mod:`.doubling`)."""
        return {}

    def collapsed(self, point):
        """Why ``point`` is not an orbit of this solver's kind (``""``: it is)."""
        return ""

    def scale(self, point):
        return np.full(point.u.size, max(float(np.abs(point.u).max()), 1e-300)) * _U_WEIGHT

    def merged(self, point, last):
        """An asymmetric orbit whose mean is almost gone, and shrinking, has reached the
        symmetric orbit it branches from (a pitchfork): the branch stops there."""
        ratio = abs(point.orbit.output_mean) / point.amplitude_output
        if (not self.symmetric and ratio < 0.02 and last.orbit is not None
                and ratio < abs(last.orbit.output_mean) / last.amplitude_output):
            return "reached a symmetric orbit (pitchfork)"
        if point.sliding_percent == 0.0 and self.symmetric and len(point.signature) == 2:
            return "the orbit no longer slides: it is the symmetric cycle"
        return ""

    def solve_at(self, u, p):
        """Newton at fixed ``p`` on the map of the section of ``p``."""
        rs = self.fam.system(p)
        C = rs.C
        u = np.asarray(u, float)
        return self.point(u + C * ((self.level - float(C @ u)) / float(C @ C)), p)

    def signature_at(self, u, p):
        """Newton at fixed ``p`` as :meth:`solve_at`, returning only ``(value,
        signature)`` (as a :class:`_Sequence`): the bisection of a segment change needs no
        more, and skips the orbit's statistics and multipliers."""
        rs = self.fam.system(p)
        C = rs.C
        u = np.asarray(u, float)
        u = u + C * ((self.level - float(C @ u)) / float(C @ C))
        try:
            _, _, segs, _, _ = self.solve(self.fam.flow(p), rs, u)
        except (RuntimeError, ValueError, np.linalg.LinAlgError) as exc:
            raise ContinuationFailure(str(exc)) from None
        return _Sequence(float(p), _signature(segs))

    def point(self, u, p):
        rs = self.fam.system(p)
        flow = self.fam.flow(p)
        try:
            x, J, segs, it, res = self.solve(flow, rs, u)
            orb = _orb.build_orbit(flow, self.level, self.symmetric, (x, J, segs, it, res))
            tests = _map_tests(J, self.symmetric)
            tests.update(self.more_tests(flow, rs, x))
        except (RuntimeError, ValueError, np.linalg.LinAlgError) as exc:
            raise ContinuationFailure(str(exc)) from None
        if not self.symmetric:
            _orb.label_symmetry(orb)
        deg = _deg_state(rs)
        castor = deg is not None
        return BranchPoint(
            value=float(p), frequency_hz=orb.frequency_hz,
            amplitude_output=orb.amplitude_output,
            amplitude_deg=float(deg[1] * orb.amplitude(deg[0])) if castor else None,
            mean_deg=float(deg[1] * orb.mean(deg[0])) if castor else None,
            sliding_percent=float(orb.sliding_percent), multipliers=np.asarray(orb.multipliers),
            stable=bool(orb.orbitally_stable), valid=True, u=np.array(x), level=self.level,
            mode=self.mode, period_s=orb.period_s, eigenvalues=orb.return_eigenvalues,
            tests=tests, signature=_signature(segs), system=rs,
            orbit=orb)


# ==================================================================== the corrector
class _Tracer:
    """Pseudo-arclength continuation of one solver over the range."""

    def __init__(self, solver, span, steps, max_points, marks=()):
        self.s = solver
        self.marks = tuple(float(q) for q in marks)
        self.p0, self.p1 = float(span[0]), float(span[1])
        self.pr = self.p1 - self.p0
        self.h_max = 1.0 / steps
        self.max_points = max_points
        # (z, d G / d p) of the last forward difference of a frozen corrector
        self._gp = None

    # scaled coordinates z = (u / us, (p - p0) / pr)
    def z(self, pt, us):
        return np.concatenate([pt.u / us, [(pt.value - self.p0) / self.pr]])

    def correct(self, z0, normal, us, max_iter=10, freeze=False):
        """Newton on ``G(u, p) = 0`` and ``normal . (z - z0) = 0`` from ``z0``; returns
        ``(point, iterations)`` (the point's full evaluation) or raises
        :class:`ContinuationFailure`.

        ``d G / d p`` is a forward difference taken once per solve (with ``freeze``, the
        one of the previous solve of this tracer if it was taken within two largest
        steps).  With ``freeze`` the parameter is kept after the first bordered step and
        Newton at that fixed ``p`` finishes (the compiled one for orbits, on the flow of
        that ``p``); only if it fails do the bordered iterations go on.  Either way the
        point solves ``G = 0`` at its own ``p`` to the solver's tolerance: the hyperplane
        only chooses which ``p``, and ``d G / d p`` only how fast it is found.
        """
        z = np.array(z0, float)
        m = us.size
        Gp = None
        if freeze and self._gp is not None and \
                float(np.linalg.norm(self._gp[0] - z)) <= 2.0 * self.h_max:
            Gp = self._gp[1]
        for used in range(1, max_iter + 1):
            u = z[:m] * us
            p = self.p0 + z[m] * self.pr
            if not (min(self.p0, self.p1) - 0.25 * abs(self.pr) <= p
                    <= max(self.p0, self.p1) + 0.25 * abs(self.pr)):
                raise ContinuationFailure("the corrector left the range")
            G, Gu = self.s.residual(u, p)
            if Gp is None:
                # d G / d p by a forward difference, once per solve: it sets the rate of
                # convergence only (the solution solves G = 0 with the exact G)
                dp = 1e-7 * abs(self.pr)
                G2, _ = self.s.residual(u, p + dp)
                Gp = (G2 - G) / dp * self.pr
                if freeze:
                    self._gp = (z.copy(), Gp)
            M = np.vstack([np.hstack([Gu * us[None, :], Gp[:, None]]), normal[None, :]])
            rhs = -np.concatenate([G, [float(normal @ (z - z0))]])
            dz, *_ = np.linalg.lstsq(M, rhs, rcond=None)
            if not np.all(np.isfinite(dz)):
                raise ContinuationFailure("the corrector diverged")
            z = z + dz
            if float(np.abs(dz).max()) < 1e-10:
                if self.s.freeze:
                    # an orbit: the last step moves p by < 1e-10 of the range, so the
                    # point is solved at the p of this iterate (Newton at fixed p on its
                    # cached flow), not at a new p that would need a flow of its own
                    return self.s.solve_at(z[:m] * us, p), used
                return self.s.point(z[:m] * us, self.p0 + z[m] * self.pr), used
            if freeze and used == 1:
                try:
                    return self.s.solve_at(z[:m] * us, self.p0 + z[m] * self.pr), used + 1
                except ContinuationFailure:
                    pass
        raise ContinuationFailure("the corrector did not converge")

    def trace(self, seed, direction, joined=None):
        """Points from ``seed`` (excluded) in ``direction`` (+1 towards stop, -1 towards
        start) until the range ends or the branch fails; returns (points, status)."""
        us = self.s.scale(seed)
        m = us.size
        pts = [seed]
        # first tangent: the null vector of [G_u G_p], oriented with direction
        try:
            G, Gu = self.s.residual(seed.u, seed.value)
            dp = 1e-7 * abs(self.pr) * direction
            G2, _ = self.s.residual(seed.u, seed.value + dp)
        except ContinuationFailure as exc:
            return [], f"stopped at the seed: {exc}"
        Gp = (G2 - G) / dp * self.pr
        M = np.hstack([Gu * us[None, :], Gp[:, None]])
        _, _, Vt = np.linalg.svd(M)
        t = Vt[-1]
        if t[m] * direction < 0 or (t[m] == 0 and direction < 0):
            t = -t
        h = self.h_max
        status = "max points"
        while len(pts) < self.max_points:
            last = pts[-1]
            zl = self.z(last, us)
            zp = zl + h * t
            ended = False
            p_pred = self.p0 + zp[m] * self.pr
            out = (p_pred - self.p1) * np.sign(self.pr) > 0 or (p_pred - self.p0) * np.sign(self.pr) < 0
            # a requested value inside the step: land on it exactly (and go on)
            mark = None
            for q in self.marks:
                qs = (q - self.p0) / self.pr
                if min(zl[m], zp[m]) < qs < max(zl[m], zp[m]) and abs(qs - zl[m]) > 1e-12:
                    mark = qs
                    break
            try:
                if mark is not None and not out:
                    frac = (mark - zl[m]) / (zp[m] - zl[m])
                    zp = zl + frac * (zp - zl)
                    zp[m] = mark
                    new = self.s.solve_at(zp[:m] * us, self.p0 + zp[m] * self.pr)
                    it = 2
                elif out:
                    # land on the end of the range exactly
                    target = 1.0 if (p_pred - self.p1) * np.sign(self.pr) > 0 else 0.0
                    if abs(zl[m] - target) < 1e-14:
                        status = "range end"
                        break
                    frac = (target - zl[m]) / (zp[m] - zl[m])
                    zp = zl + frac * (zp - zl)
                    zp[m] = target
                    ended = True
                    new = None
                else:
                    new = None
                if new is None and abs(t[m]) > self.s.fixed_p_above:
                    # the branch is far from a fold: the step in p is the natural one,
                    # and Newton at fixed p (compiled for orbits) is the corrector
                    try:
                        new = self.s.solve_at(zp[:m] * us, self.p0 + zp[m] * self.pr)
                        it = 2
                    except ContinuationFailure:
                        new = None
                if new is None:
                    if ended:
                        e = np.zeros(m + 1)
                        e[m] = 1.0
                        new, it = self.correct(zp, e, us)
                    else:
                        new, it = self.correct(zp, t, us, freeze=self.s.freeze)
                zn = self.z(new, us)
                # the correction of a secant predictor is O(h^2): a large one is a jump
                # to another branch
                far = float(np.abs(zn - zp).max()) > max(0.5 * h, 1e-9)
                jump = (abs(new.frequency_hz / last.frequency_hz - 1) > 0.15
                        or abs(new.amplitude_output / max(last.amplitude_output, 1e-300) - 1) > 0.15)
                if (jump or far) and h > 1e-6:
                    raise ContinuationFailure("step too large")
                why = self.s.collapsed(new)
                if why:
                    # no longer an orbit of this kind (a doubled orbit closed onto the
                    # one it doubles: the step passed the period doubling)
                    raise ContinuationFailure(why)
            except ContinuationFailure as exc:
                h *= 0.5
                if h < 1e-7:
                    status = f"stopped: {exc}"
                    break
                continue
            pts.append(new)
            if ended:
                status = "range end"
                break
            zn = self.z(new, us)
            sec = zn - zl
            nrm = float(np.linalg.norm(sec))
            if nrm > 0:
                t = sec / nrm
            h = min(self.h_max, h * (1.3 if it <= 3 else 1.0))
            why = self.s.merged(new, last) or (joined(new) if joined is not None else "")
            if why:
                status = why
                break
        return pts[1:], status

    def on_chord(self, a, b, sigma, sequence_only=False):
        """The corrected point ``sigma`` of the way from ``a`` to ``b`` (on the
        hyperplane orthogonal to the chord).  With ``sequence_only`` an orbit solved at
        fixed ``p`` is returned as its :class:`_Sequence` only (the same Newton solve)."""
        us = self.s.scale(a)
        za, zb = self.z(a, us), self.z(b, us)
        c = zb - za
        nrm = float(np.linalg.norm(c))
        if nrm == 0:
            return a
        m = us.size
        z0 = za + sigma * c
        if abs(c[m]) > 0.3 * nrm:
            # away from a fold the chord's parameter value fixes the point: Newton at
            # fixed p (compiled for orbits) instead of the bordered corrector
            try:
                if sequence_only and hasattr(self.s, "signature_at"):
                    return self.s.signature_at(z0[:m] * us, self.p0 + z0[m] * self.pr)
                return self.s.solve_at(z0[:m] * us, self.p0 + z0[m] * self.pr)
            except ContinuationFailure:
                pass
        return self.correct(z0, c / nrm, us)[0]


# ======================================================================= bifurcations
def _test_value(pt, key):
    """The test function ``key`` at ``pt`` (``None`` where it is undefined); a cycle's
    ``"dip"`` is computed the first time it is asked for."""
    if key == "dip" and "dip" not in pt.tests and pt.cycle is not None:
        pt.tests["dip"] = _interior_dip(pt.system, pt.cycle)
    return pt.tests.get(key)


def _chord_test(sig, tracer, a, b, key, fa, fb, cache):
    """The test function ``key`` at ``sigma = sig`` of the chord from ``a`` to ``b``
    (the function :func:`_locate_root` hands to Brent); the points go into ``cache``."""
    if sig == 0.0:
        return fa
    if sig == 1.0:
        return fb
    pt = tracer.on_chord(a, b, sig)
    v = _test_value(pt, key)
    if v is None:
        raise ContinuationFailure("test function undefined inside the step")
    cache[sig] = pt
    return v


def _locate_root(tracer, a, b, key, fa, fb):
    """Brent on sigma of the test function ``key`` between ``a`` and ``b``.

    The tracer goes to Brent as an argument, not in a closure: scipy's ``brentq`` wraps
    the function in a closure that refers to itself, a reference cycle, which kept a
    closure's tracer (every system and flow of the continuation, some 50 000 objects for
    case 5) alive until the cyclic garbage collector ran; its one pass over them was
    about a tenth of the case-5 diagram."""
    cache = {}
    sig = brentq(_chord_test, 0.0, 1.0, args=(tracer, a, b, key, fa, fb, cache), xtol=1e-13,
                 rtol=4 * np.finfo(float).eps, maxiter=100)
    pt = cache.get(sig)
    if pt is None:
        pt = tracer.on_chord(a, b, sig)
    return pt


def _locate_change(tracer, a, b, same, iters=45):
    """Bisection on sigma of the predicate ``same(point)`` (True at ``a``, False at
    ``b``); a failed corrector counts as False.  Returns the last point with True (a full
    point) and the first with False (a full point or a :class:`_Sequence`).

    ``same`` looks only at ``value`` and ``signature``: the evaluations are the orbits'
    Newton solves without their statistics (``sequence_only``), and the last True one is
    evaluated in full at the end (the same solve, on the same cached flow)."""
    lo, hi = 0.0, 1.0
    p_lo, p_hi = a, b
    for _ in range(iters):
        mid = 0.5 * (lo + hi)
        try:
            pt = tracer.on_chord(a, b, mid, sequence_only=True)
            ok = same(pt)
        except (ContinuationFailure, RuntimeError, ValueError, np.linalg.LinAlgError):
            pt, ok = None, False
        if ok:
            lo, p_lo = mid, pt
        else:
            hi = mid
            if pt is not None:
                p_hi = pt
        # 1e-10 of the range: far below the 1e-8 the location promises
        if abs(p_hi.value - p_lo.value) < 1e-10 * abs(tracer.pr):
            break
    if isinstance(p_lo, _Sequence):
        p_lo = tracer.on_chord(a, b, lo)
    return p_lo, p_hi


def _n_sliding(sig):
    return sum(1 for m in sig if m in SLIDING_CODES)


# ========================================================================= the driver
def check_span(span, steps, name="p", unit=""):
    """The checked range and step count of a continuation.

    Parameters
    ----------
    span : (float, float)
        Start and stop values of the parameter ``name``.
    steps : int
        Number of steps, at least 2.
    name, unit : str
        The parameter and its unit (for the messages).

    Returns
    -------
    p0, p1 : float
    steps : int

    Raises
    ------
    ValueError
        For a span that is not two different finite numbers, or ``steps < 2``.
    """
    try:
        p0, p1 = (float(v) for v in span)
    except (TypeError, ValueError):
        raise ValueError(f"span must be (start, stop), got {span!r}") from None
    if not (math.isfinite(p0) and math.isfinite(p1)) or p0 == p1:
        raise ValueError(f"{name}: start and stop must be different finite numbers, got "
                         f"{p0!r}:{p1!r} [{unit or '-'}]")
    if int(steps) != steps or steps < 2:
        raise ValueError(f"steps must be an integer >= 2, got {steps!r}")
    return p0, p1, int(steps)


def continue_family(family, span, *, band_hz=None, steps=100, census=4, max_points=None,
                    name="p", unit="", label="", settle_periods=2, values=(), kinds=None,
                    detect=True, doubling=True, segments=True):
    """Trace every branch of periodic solutions of a family of relay loops.

    Parameters
    ----------
    family : callable
        ``value -> RelaySystem``; called with floats in and around the range.
    span : (float, float)
        Start and stop values of the parameter (``start > stop`` traces downwards).
    band_hz : (float, float), optional
        Band of the Tsypkin crossings searched at the census values; default
        :func:`~castor_tsypkin.relay.crossings.default_band_hz` of the start system.
    steps : int, default 100
        The largest step is ``1/steps`` of the range (in the scaled arclength), so a
        branch over the whole range has at least ``steps`` points.
    census : int, default 4
        Interior values (evenly spaced) where the oscillations are searched again, so
        that branches born inside the range are found (the start and stop values are
        always searched).
    max_points : int, optional
        Largest number of points per branch direction (default ``20 * steps``).
    name, unit, label : str
        Parameter name and unit, and a label of the family, for reports.
    settle_periods : int
        Passed to the orbit search at the census values.
    values : sequence of float
        Parameter values every branch that passes them has a point at, exactly (the
        step is shortened to land on them).
    kinds : sequence of str, optional
        Trace only branches of these kinds (:data:`BRANCH_KINDS`); default all.
    detect : bool, default True
        Detect, locate and switch at bifurcations; ``False`` only traces the branches.
    doubling : bool, default True
        Start and trace the orbit of twice the period at each period doubling
        (:mod:`.doubling`); ``False`` locates and reports period doublings with a note
        but follows no doubled orbit (a cascade of them is the dearest part of a
        diagram).
    segments : bool, default True
        Locate the changes of an orbit's segment sequence (``sliding_segment_birth``,
        ``sliding_segment_death``, ``crossing_sliding``); ``False`` skips them (they
        start no branch, so nothing else changes).

    Returns
    -------
    BifurcationDiagram

    Raises
    ------
    ValueError
        For a span that is not two different finite numbers, or ``steps < 2``.
    """
    p0, p1, steps = check_span(span, steps, name, unit)
    t_start = time.perf_counter()
    fam = _Family(family, (p0, p1))
    rs0 = family(p0)
    if not isinstance(rs0, RelaySystem):
        raise TypeError(f"the family must return a RelaySystem, got {type(rs0).__name__}")
    from .domains import check_continuation_steps

    check_continuation_steps(steps)
    trace = analysis_for(rs0).continuation
    if trace is not continue_family:   # another kind of loop (a delay, a relay shape)
        return trace(family, (p0, p1), band_hz=band_hz, steps=steps, census=census,
                     name=name, unit=unit, label=label)
    fam._sys[p0] = rs0
    band = check_band(band_hz if band_hz is not None else default_band_hz(rs0))
    wband = (2 * np.pi * band[0], 2 * np.pi * band[1])
    max_points = max_points or 20 * steps
    marks = tuple(float(v) for v in values)
    if kinds is not None:
        bad = [k for k in kinds if k not in BRANCH_KINDS]
        if bad:
            raise ValueError(f"kinds: unknown branch kind {bad[0]!r}; known kinds are "
                             f"{', '.join(BRANCH_KINDS)}")
        kinds = set(kinds)
    branches: list[Branch] = []
    tracers: list = []
    bifs: list[Bifurcation] = []
    notes: list[str] = []
    # per branch (by identity): its points' values, frequencies, amplitudes and means as
    # arrays, and the span of its values, rebuilt when the branch has grown
    branch_arrays: dict = {}

    def on_branch(solver_kind, pt):
        """Is ``pt`` on a traced branch of the same kind (interpolated between points)?"""
        for br in branches:
            if br.kind != solver_kind or len(br.points) < 1:
                continue
            arr, span = branch_arrays.get(id(br), (None, None))
            if arr is None or arr[0] != len(br.points):
                pts = br.points
                arr = (len(pts), np.array([q.value for q in pts]),
                       np.array([q.frequency_hz for q in pts]),
                       np.array([q.amplitude_output for q in pts]),
                       np.array([q.orbit.output_mean if q.orbit is not None else 0.0
                                 for q in pts]))
                span = (float(arr[1].min()), float(arr[1].max()))
                branch_arrays[id(br)] = (arr, span)
            _, v, f, a, mu = arr
            tol = 1e-12 * max(1.0, abs(pt.value))
            vmin, vmax = span
            if not (vmin - tol <= pt.value <= vmax + tol):
                continue                  # outside the branch's values: no segment holds it
            if v.size == 1:
                hit = np.abs(v - pt.value) <= tol
                wts = np.zeros(1)
                idx = np.flatnonzero(hit)
                fi, ai, mi = f[idx], a[idx], mu[idx]
            else:
                lo = np.minimum(v[:-1], v[1:]) - tol
                hi = np.maximum(v[:-1], v[1:]) + tol
                idx = np.flatnonzero((lo <= pt.value) & (pt.value <= hi))
                if idx.size == 0:
                    continue
                dv = v[idx + 1] - v[idx]
                with np.errstate(all="ignore"):
                    wts = np.where(dv != 0, (pt.value - v[idx]) / dv, 0.0)
                fi = f[idx] + wts * (f[idx + 1] - f[idx])
                ai = a[idx] + wts * (a[idx + 1] - a[idx])
                mi = mu[idx] + wts * (mu[idx + 1] - mu[idx])
            pm = pt.orbit.output_mean if pt.orbit is not None else 0.0
            ok = ((np.abs(fi / pt.frequency_hz - 1) < 2e-3)
                  & (np.abs(ai / pt.amplitude_output - 1) < 2e-2)
                  & (np.abs(mi - pm) <= 0.05 * pt.amplitude_output))
            if ok.any():
                return True
        return False

    def add_branch(solver, seed, origin, both=True):
        tr = _Tracer(solver, (p0, p1), steps, max_points, marks)
        kind = "symmetric_cycle_candidate" if solver.kind == "symmetric_cycle" else solver.kind

        def joined(pt):
            return "joined an earlier branch" if on_branch(kind, pt) else ""

        fwd, st_f = tr.trace(seed, +1, joined)
        if both:
            bwd, st_b = tr.trace(seed, -1, joined)
        else:
            bwd, st_b = [], "seed"
        pts = bwd[::-1] + [seed] + fwd
        br = Branch(kind=solver.kind, points=pts, status=[st_b, st_f], origin=origin)
        branches.append(br)
        tracers.append(tr)
        return len(branches) - 1

    def seeds_at(p):
        """(solver, point) pairs of every oscillation found at ``p``."""
        rs = fam.system(p)
        try:
            crossings = locus_crossings(rs, band)
            cycles = build_limit_cycles(rs, crossings)
        except (RuntimeError, ValueError, np.linalg.LinAlgError) as exc:
            notes.append(f"census at {name} = {p:g}: {exc}")
            return []
        out = []
        flow = fam.flow(p)
        known: list = []
        for lc in sorted(cycles, key=lambda c: -c.frequency_hz):
            cs = _CycleSolver(fam, wband)
            out.append((cs, _cycle_point(rs, lc, p, lc.crossing.re_F < lc.crossing.bound)))
            if not lc.valid:
                try:
                    _orb.attach_sliding_orbits(lc, settle_periods=settle_periods, flow=flow,
                                               known=known)
                except (RuntimeError, ValueError, np.linalg.LinAlgError):
                    continue
                for orb in (lc.unstable_sliding_orbit, lc.sliding_orbit):
                    if orb is None or (orb.symmetric and orb.sliding_percent == 0.0
                                       and len(_signature(orb.segments)) <= 3):
                        # none, or a symmetric orbit without sliding and one switch per
                        # half period: the symmetric cycle itself
                        continue
                    got = _orbit_seed(fam, orb, p)
                    if got is not None:
                        out.append(got)
        return out

    def census_at(p, origin):
        for solver, pt in seeds_at(p):
            if kinds is not None and solver.kind not in kinds:
                continue
            if solver.kind == "symmetric_cycle":
                # the candidate is traced whether or not it is valid at p: it becomes
                # valid elsewhere
                if on_branch("symmetric_cycle_candidate", pt):
                    continue
            elif on_branch(solver.kind, pt):
                continue
            idx = add_branch(solver, pt, origin, both=p != p0)
            if solver.kind == "symmetric_cycle":
                branches[idx].kind = "symmetric_cycle_candidate"

    census_at(p0, "census at start")
    for p in np.linspace(p0, p1, census + 2)[1:]:
        census_at(float(p), f"census at {name} = {p:.6g}")

    # bifurcations on every branch (the list grows with branch switching)
    i = 0
    while detect and i < len(branches):
        _scan_branch(i, branches, tracers, bifs, fam, wband, steps, max_points, (p0, p1),
                     add_branch, on_branch, notes, doubling, segments)
        i += 1

    # the reported branches: orbits as traced, cycles only where valid (split there)
    out_br, index = [], {}
    for i, br in enumerate(branches):
        if br.kind == "symmetric_cycle_candidate":
            runs, cur = [], []
            for pt in br.points:
                if pt.valid:
                    cur.append(pt)
                elif cur:
                    runs.append(cur)
                    cur = []
            if cur:
                runs.append(cur)
            for r in runs:
                index.setdefault(i, []).append(len(out_br))
                out_br.append(Branch("symmetric_cycle", r, list(br.status), br.origin))
        else:
            index[i] = [len(out_br)]
            out_br.append(br)
    for b in bifs:
        cand = index.get(b.branch, [])
        best = None
        for j in cand:
            vals = out_br[j].values
            d = float(np.min(np.abs(vals - b.value)))
            if best is None or d < best[0]:
                best = (d, j)
        b.branch = best[1] if best is not None else -1
    bifs.sort(key=lambda b: (b.branch, b.value))
    return BifurcationDiagram(name=name, span=(p0, p1), branches=out_br, bifurcations=bifs,
                              castor=_castor(rs0), unit=unit, label=label or rs0.name,
                              elapsed_s=time.perf_counter() - t_start, notes=notes)


def _orbit_seed(fam, orb, p):
    """(solver, point) for a Filippov orbit found at ``p``, on its own section."""
    mode = int(orb.segments[0].mode) if orb.segments else 1
    if mode in SLIDING_CODES:
        return None
    solver = OrbitSolver(fam, orb.symmetric, orb.section_level, mode, orb.period_s)
    try:
        pt = solver.point(orb.x_section, p)
    except ContinuationFailure:
        return None
    return solver, pt


def _bif(kind, pt, branch, detail=""):
    return Bifurcation(type=kind, value=pt.value, branch=branch, frequency_hz=pt.frequency_hz,
                       amplitude_deg=pt.amplitude_deg, amplitude_output=pt.amplitude_output,
                       detail=detail)


def _duplicate(bifs, kind, value, span):
    tol = 1e-6 * abs(span[1] - span[0])
    return any(b.type == kind and abs(b.value - value) <= tol for b in bifs)


def _scan_branch(i, branches, tracers, bifs, fam, wband, steps, max_points, span, add_branch,
                 on_branch, notes, doubling=True, segments=True):
    br, tr = branches[i], tracers[i]
    pts = br.points
    cycle = br.kind == "symmetric_cycle_candidate"
    symmetric = cycle or br.kind == "symmetric_orbit"
    keys = (["slope", "margin", "dip", "pitchfork", "ns"] if cycle
            else ["fold", "ns"] + (["pitchfork"] if symmetric else ["pd"]))
    for a, b in zip(pts[:-1], pts[1:]):
        for key in keys:
            # on a Tsypkin candidate only what happens to a real cycle counts: its
            # multipliers and folds where it is valid, and where it stops being valid
            # (decided before the test functions are evaluated)
            if cycle and key in ("pitchfork", "ns", "slope") and not (a.valid and b.valid):
                continue
            if cycle and key in ("margin", "dip") and a.valid == b.valid:
                continue
            fa, fb = _test_value(a, key), _test_value(b, key)
            if fa is None or fb is None or not (math.isfinite(fa) and math.isfinite(fb)):
                continue
            if not (fa * fb < 0):
                continue
            if key == "dip" and not ((a.tests["margin"] or 1.0) > 0
                                     and (b.tests["margin"] or 1.0) > 0):
                # a dip change where the switch margin is not positive at both ends is
                # not reported (the margin's change is): decided before locating it
                continue
            try:
                at = _locate_root(tr, a, b, key, fa, fb)
            except (ContinuationFailure, ValueError, RuntimeError) as exc:
                notes.append(f"branch [{i}]: a {key} change between {a.value:.6g} and "
                             f"{b.value:.6g} was not located: {exc}")
                continue
            kind = {"slope": "fold", "fold": "fold", "margin": "grazing_sliding",
                    "dip": "one_switch_loss", "pitchfork": "pitchfork",
                    "pd": "period_doubling", "ns": "neimark_sacker"}[key]
            detail = ""
            if key == "ns":
                ev = at.eigenvalues
                if ev is None:
                    continue
                cplx = ev[np.abs(ev.imag) > 1e-9 * np.abs(ev)]
                if cplx.size == 0 or np.min(np.abs(np.abs(cplx) - 1.0)) > 1e-6:
                    continue           # a neutral saddle (real pair with product 1)
                k = int(np.argmin(np.abs(np.abs(cplx) - 1.0)))
                ang = abs(float(np.angle(cplx[k])))
                detail = f"angle {np.degrees(ang):.4g} deg"
                if symmetric and abs(ang - np.pi / 2) < 1e-3:
                    kind = "period_doubling"
            if _duplicate(bifs, kind, at.value, span):
                continue
            bifs.append(_bif(kind, at, i, detail))
            # branch switching
            if kind == "pitchfork":
                _switch_pitchfork(at, fam, symmetric, cycle, branches, add_branch, on_branch,
                                  notes, i)
            elif kind in ("grazing_sliding", "one_switch_loss"):
                side = b if not b.valid else a
                _switch_to_orbit(side, fam, branches, add_branch, on_branch, notes, i)
            elif kind == "period_doubling" and not doubling:
                notes.append(f"period doubling on branch [{i}] at {at.value:.8g}: the "
                             "doubled orbit is not followed (doubling=False)")
            elif kind == "period_doubling":
                from .doubling import switch_period_doubling

                switch_period_doubling(at, None if cycle else tr.s, fam, add_branch,
                                       on_branch, notes, i)
            elif kind == "neimark_sacker":
                from .doubling import torus_note

                notes.append(torus_note(at, i))
        if segments and not cycle and a.signature != b.signature:
            sig_a = a.signature
            try:
                lo, hi = _locate_change(tr, a, b, lambda pt, s=sig_a: pt.signature == s)
            except (ContinuationFailure, ValueError, RuntimeError) as exc:
                notes.append(f"branch [{i}]: a change of the segment sequence between "
                             f"{a.value:.6g} and {b.value:.6g} was not located: {exc}")
                continue
            na, nb = _n_sliding(sig_a), _n_sliding(b.signature)
            kind = ("sliding_segment_birth" if nb > na else "sliding_segment_death"
                    if nb < na else "crossing_sliding")
            if not _duplicate(bifs, kind, lo.value, span):
                bifs.append(_bif(kind, lo, i, f"{'/'.join(map(str, sig_a))} -> "
                                 f"{'/'.join(map(str, b.signature))}"))


def critical_direction(J, C):
    """The real eigenvector of the return-map Jacobian ``J`` whose eigenvalue is nearest
    -1, projected onto the section ``C x = const`` and scaled to a max-norm of 1: where
    a new branch leaves a pitchfork or a period doubling.

    Parameters
    ----------
    J : array_like, shape (n, n)
        Jacobian of the return map at the bifurcation.
    C : ndarray, shape (n,)
        Output row (the section's normal).

    Returns
    -------
    ndarray, shape (n,)
    """
    ev, V = np.linalg.eig(J)
    k = int(np.argmin(np.abs(ev + 1.0)))
    v = np.real(V[:, k])
    v = v - C * (C @ v) / (C @ C)                 # stay on the section
    return v / max(float(np.abs(v).max()), 1e-300)


def leave_along(solver, span, x, value, v, amp, scale):
    """The first point of a new branch leaving the point ``(x, value)`` along ``v``: the
    corrector on the hyperplane orthogonal to ``v`` at the (scaled) distance ``amp``,
    with ``p`` free.

    Parameters
    ----------
    solver : OrbitSolver
        The solver of the new branch.
    span : (float, float)
        Parameter range of the continuation.
    x : ndarray, shape (n,)
        State of the bifurcation point.
    value : float
        Its parameter value.
    v : ndarray, shape (n,)
        Direction to leave along (:func:`critical_direction`).
    amp : float
        Distance along ``v``, in the scaled coordinates (states over ``scale``).
    scale : float
        Scale of the states.

    Returns
    -------
    BranchPoint or None
        The point, ``None`` if the corrector does not converge.
    """
    tr = _Tracer(solver, span, 100, 10)
    us = np.full(x.size, scale)
    z_at = np.concatenate([x / us, [(value - tr.p0) / tr.pr]])
    tvec = np.concatenate([v, [0.0]])
    tvec /= np.linalg.norm(tvec)
    try:
        pt, _ = tr.correct(z_at + amp * tvec, tvec, us)
    except ContinuationFailure:
        return None
    return pt


def _switch_pitchfork(at, fam, symmetric, cycle, branches, add_branch, on_branch, notes, i):
    """Trace the asymmetric orbit born at a symmetry-breaking pitchfork."""
    rs = fam.system(at.value)
    flow = fam.flow(at.value)
    if cycle:
        try:
            orb = _orb.find_periodic_orbit(rs, at.cycle.x0, at.period_s, settle_periods=1,
                                           flow=flow)
        except (RuntimeError, ValueError, np.linalg.LinAlgError) as exc:
            notes.append(f"pitchfork on branch [{i}]: no symmetric orbit for switching: {exc}")
            return
        x, level, mode, J = orb.x_section, orb.section_level, orb.segments[0].mode, \
            orb.return_jacobian
    else:
        x, level, mode = at.u, at.level, at.mode
        try:
            _, J, _ = ReturnMap(flow, level, 4 * at.period_s, half=True).jacobian(x, mode)
        except (RuntimeError, ValueError) as exc:
            notes.append(f"pitchfork on branch [{i}]: {exc}")
            return
    v = critical_direction(J, rs.C)
    solver = OrbitSolver(fam, False, level, mode, at.period_s)
    scale = max(float(np.abs(x).max()), 1e-300)
    for amp in (3e-3, 3e-2):
        found = None
        for sgn in (1.0, -1.0):
            # the new branch leaves the symmetric one along v at (almost) fixed p: the
            # corrector on the hyperplane orthogonal to v at distance amp
            pt = leave_along(solver, fam.span, x, at.value, sgn * v, amp, scale)
            if pt is None:
                continue
            if abs(pt.mean_deg if pt.mean_deg is not None else pt.orbit.output_mean) > 1e-6 * \
                    max(pt.amplitude_output, 1e-300) and not pt.orbit.symmetric:
                found = pt
                break
        if found is not None:
            if found.orbit.output_mean < 0:
                # the member with mean output >= 0: the mirror image, on the mirror section
                try:
                    got = _orbit_seed(fam, _orb.canonical_orbit(flow, found.orbit), found.value)
                except (RuntimeError, ValueError):
                    got = None
                if got is not None:
                    solver, found = got
            if not on_branch("asymmetric_orbit", found):
                add_branch(solver, found, f"pitchfork of branch [{i}]")
            return
    notes.append(f"pitchfork on branch [{i}] at {at.value:.8g}: no asymmetric orbit found "
                 "along the critical eigenvector")


def _switch_to_orbit(side, fam, branches, add_branch, on_branch, notes, i):
    """Trace the symmetric Filippov orbit where a symmetric cycle stops being valid."""
    rs = fam.system(side.value)
    try:
        orb = _orb.find_periodic_orbit(rs, side.cycle.x0, side.period_s, settle_periods=1,
                                       flow=fam.flow(side.value))
    except (RuntimeError, ValueError, np.linalg.LinAlgError) as exc:
        notes.append(f"branch [{i}] at {side.value:.8g}: no symmetric orbit where the cycle "
                     f"stops being valid: {exc}")
        return
    got = _orbit_seed(fam, orb, side.value)
    if got is None:
        return
    solver, pt = got
    if not on_branch(solver.kind, pt):
        add_branch(solver, pt, f"switched from branch [{i}]")
