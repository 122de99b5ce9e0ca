r"""Where the motion goes: the attractor census of a relay loop.

:func:`attractor_census` takes the limit cycles of a prediction (with the Filippov
orbits :func:`~castor_tsypkin.relay.orbits.attach_sliding_orbits` found) and answers,
for every crossing of the locus, where the motion from that candidate settles.  Every
distinct attractor reached is one :class:`Attractor`, with the crossings whose motion
goes there (``reached_from``) and the share of the followed directions that reach it
(``reached_fraction``).

How each crossing is followed
-----------------------------
* A simple cycle that is orbitally stable is its own attractor (``symmetric``).
* A stable Filippov orbit found from the candidate is the attractor (``symmetric`` or
  ``asymmetric``); so is the orbit reached along the single unstable direction of an
  unstable symmetric Filippov orbit.
* Where an orbit (a simple cycle or a symmetric Filippov orbit) has unstable
  multipliers and the outcome is not fixed by the symmetry, the motion is followed from
  a fixed, documented set of start points, :data:`KICK` (3 %) of the orbit size off the
  orbit's section point along each direction of :func:`unstable_directions`: both
  signs of each real unstable eigenvector of the half-period map, and four directions
  ``Re(v e^{i k pi/2})``, ``k = 0..3``, in the plane of each complex pair.  The
  eigenvectors are normalised deterministically (the largest component real and
  positive), so the directions, and the outcome, are the same on every CPU.  A single
  real unstable direction whose half-period eigenvalue is negative breaks the symmetry:
  its two branches are mirror images, and one is followed.
* Each start is first followed by the one-loop search of :mod:`.orbits`
  (:func:`~castor_tsypkin.relay.orbits._follow`: exact return map, Newton on the
  full-period map once the motion contracts).  If that finds no one-loop orbit, or
  Newton fails, the exact flow itself is followed (:func:`follow_flow`):

  - the motion is run in chunks; a run that leaves the divergence bound is
    ``divergence``;
  - a run that ends in a long sliding segment is ``rest`` only if the sliding dynamics
    are asymptotically stable (:func:`sliding_eigenvalues`: the eigenvalues of the
    sliding motion on ``y = 0`` are the zeros of the loop) and the state has shrunk by
    1e3 over the run; otherwise the run goes on;
  - returns to a section ``y = level`` (half the peak of ``y``) are collected; when the
    point after ``k`` returns (``k <= MAX_LOOPS = 64``) repeats the one ``k`` returns
    before to 1e-5 twice in a row, Newton on the exact ``k``-fold return map
    (:func:`newton_k_fold`, its Jacobian the product of the saltation-matrix Jacobians
    of the ``k`` returns) polishes the orbit: ``multi_loop`` for ``k > 1``;
  - a motion that neither closes nor diverges within :data:`MAX_RETURNS` returns is
    non-periodic.  Its largest Lyapunov exponent is the mean growth rate of a tangent
    vector under the exact return-map Jacobians over :data:`LYAPUNOV_RETURNS` further
    returns, with the standard error of ten block means as its confidence: ``chaotic``
    when the exponent exceeds three standard errors, ``quasi_periodic`` otherwise.  Its
    dominant frequency is the peak of the Hann-windowed spectrum of ``y`` over those
    returns (parabolic interpolation between bins), and its amplitudes are half the
    peak-to-peak over them (the envelope).

Rest in the dead band
---------------------
A three-position relay's dead band is the loop ``x' = A x``.  Where ``A`` is Hurwitz and
``|R| < on`` its equilibrium ``x = 0`` (relay input ``e = R``) is stable; where ``A``
has semisimple zero eigenvalues (integrators) and is otherwise stable, the points of its
kernel are (:func:`dead_band_rest`).  The census then reports ``rest`` beside whatever
cycles it finds, and a followed motion that stays in the band and converges to a point
strictly inside it (:func:`dead_band_limit`) is ``rest`` too.

Other relay shapes
------------------
A simple cycle of a loop other than the classical one (dead zone, asymmetric levels,
a constant input) is recorded from its exact Filippov orbit (Newton on the return map
from its switch state), and an unstable one is followed from its orbit's return map:
the full-period map where the loop has no mirror symmetry, so that no pair of mirror
branches is assumed.

Neutral families and spurious crossings
---------------------------------------
:func:`neutral_family` recognises an undamped second-order loop ``G = K / (p^2 +
w0^2)``, ``K d > 0`` (a conservative motion: ``y'' + w0^2 y = -K d sgn y`` has the energy
``y'^2/2 + w0^2 y^2/2 + K d |y|``).  Every level of that energy is a periodic orbit:
one half period is an arc of a circle about ``y = -K d/w0^2`` from ``y = 0`` to ``y = 0``,
of duration ``(2/w0) arccos(K d/(K d + w0^2 A))`` for the peak ``A``.  The period
``(4/w0) arccos(.)`` runs from 0 (``A -> 0``) to ``2 pi/w0`` (``A -> inf``), so every
frequency above ``w0/(2 pi)`` carries one neutral orbit, and none below.  On the locus
this shows as ``Im F = 0`` at every frequency, so no crossing is bracketed.

:func:`spurious_crossings` splits off crossings that are no limit cycles: those whose
switch is not transversal, the relay input's slope just before the switch being at
rounding level (below :data:`SPURIOUS_RTOL` of its scale; for ``C B = 0`` this is
``|Re F|`` below that share of ``pi/(4 d)`` times the cycle's output amplitude).  They come in dozens near locus poles
(1/((p+1)(p^2+1)): 39 crossings at ``|Re F| ~ 1e-12``).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .filippov import EVENT_KINDS, FilippovFlow, Section, Segment
from .linear import eigenvalues
from .orbits import (
    KickDiverged,
    OrbitFailure,
    PeriodicOrbit,
    build_orbit,
    canonical_orbit,
    follow_motion,
    known_on_section,
    label_symmetry,
    mirrored_orbit,
    same_orbit,
    section_level,
)
from .system import MeasuresAsAttributes, RelaySystem, display_measures

__all__ = ["Attractor", "attractor_census", "follow_flow", "newton_k_fold",
           "unstable_directions", "sliding_eigenvalues", "neutral_family",
           "dead_band_rest", "dead_band_limit",
           "spurious_crossings", "KINDS", "KICK", "MAX_LOOPS", "MAX_RETURNS",
           "LYAPUNOV_RETURNS", "SPURIOUS_RTOL", "KNOWN_RTOL", "STRUCTURAL_ZERO"]

#: the kinds of :class:`Attractor`
KINDS = ("symmetric", "asymmetric", "multi_loop", "quasi_periodic", "chaotic",
         "neutral_family", "rest", "divergence")
#: size of the kick off an unstable orbit, relative to the orbit size (max-norm of its
#: section point): large enough that rounding (1e-16) cannot choose the branch, small
#: enough to stay near the unstable manifold
KICK = 0.03
#: largest number of loops of a multi-loop orbit looked for
MAX_LOOPS = 64
#: periods of the one-loop search (:func:`~castor_tsypkin.relay.orbits._follow`) before
#: the flow itself is followed
FOLLOW_PERIODS = 60
#: returns to the section followed before a motion is called non-periodic
MAX_RETURNS = 1200
#: returns over which the Lyapunov exponent, spectrum and envelope are measured
LYAPUNOV_RETURNS = 500
#: a crossing with ``|Re F|`` below this times ``pi A / (4 d)`` is a rounding artefact
SPURIOUS_RTOL = 1e-9
#: mode changes after which one settling run of :func:`follow_flow` stops (a motion
#: much faster than the candidate's period scale)
MAX_EVENTS = 20000
#: a followed return this close (relative) to a known stable orbit is on that orbit
KNOWN_RTOL = 1e-4
#: a multiplier of a k-fold orbit at or below this is a structural zero
STRUCTURAL_ZERO = 1e-9
#: periodicity test of the followed returns (relative, max-norm, twice in a row)
REPEAT_RTOL = 1e-5


@dataclass(eq=False)
class Attractor(MeasuresAsAttributes):
    """One attractor of a relay loop, as the census found it.

    Attributes
    ----------
    kind : str
        One of :data:`KINDS`.
    frequency_hz, period_s : float or None
        Frequency [Hz] and period [s]; for non-periodic motion the dominant frequency
        and its inverse; ``None`` for rest and divergence.
    amplitude_output : float or None
        Half peak-to-peak of the relay input ``y`` (the envelope for non-periodic motion).
    measures : dict
        The display measures of the system's ``display`` states
        (:func:`~castor_tsypkin.relay.system.display_measures`; castor: ``amplitude_deg``,
        ``peak_deg``, ``mean_deg`` of theta, ``delta_amplitude_m``, ...); each also reads
        as an attribute (``a.amplitude_deg``).  Empty for rest and divergence.
    sliding_percent : float or None
        Share of the time spent sliding [%].
    switches_per_period : float or None
        Mode changes (switches, entries into and exits from sliding) per period.
    multipliers : list of float or None
        Nontrivial Floquet multipliers (periodic kinds; absolute values, ascending).
    lyapunov_exponent, lyapunov_confidence : float or None
        Non-periodic kinds: largest Lyapunov exponent [1/s] from the exact saltation
        Jacobians, and its standard error [1/s].
    reached_from : list of float
        Frequencies [Hz] of the crossings whose motion goes here.
    reached_fraction : list of float
        For each of ``reached_from``, the share of the followed directions that do.
    frequency_range_hz : list or None
        ``neutral_family`` only: ``[lowest, highest]`` frequency [Hz] carrying a neutral
        orbit (``None`` for no upper bound).
    notes : list of str
    orbit : PeriodicOrbit or None
        The orbit, for the Filippov kinds.
    """

    kind: str
    frequency_hz: float | None = None
    period_s: float | None = None
    amplitude_output: float | None = None
    mean_output: float | None = None
    sliding_percent: float | None = None
    switches_per_period: float | None = None
    multipliers: list | None = None
    lyapunov_exponent: float | None = None
    lyapunov_confidence: float | None = None
    reached_from: list = field(default_factory=list)
    reached_fraction: list = field(default_factory=list)
    frequency_range_hz: list | None = None
    loops: int | None = None
    notes: list = field(default_factory=list)
    orbit: PeriodicOrbit | None = field(default=None, repr=False)
    measures: dict = field(default_factory=dict)

    @property
    def periodic(self) -> bool:
        """A periodic kind (``symmetric``, ``asymmetric``, ``multi_loop``)."""
        return self.kind in ("symmetric", "asymmetric", "multi_loop")

    def to_dict(self) -> dict:
        """JSON record (the keys of ``predict --json``'s ``attractors``)."""
        return {
            "kind": self.kind,
            "frequency_hz": self.frequency_hz,
            "period_s": self.period_s,
            "amplitude_output": self.amplitude_output,
            "mean_output": self.mean_output,
            **self.measures,
            "sliding_percent": self.sliding_percent,
            "switches_per_period": self.switches_per_period,
            "multipliers": None if self.multipliers is None else [float(m) for m in
                                                                   self.multipliers],
            "lyapunov_exponent": self.lyapunov_exponent,
            "lyapunov_confidence": self.lyapunov_confidence,
            "loops": self.loops,
            "frequency_range_hz": self.frequency_range_hz,
            "reached_from": [float(f) for f in self.reached_from],
            "reached_fraction": [float(f) for f in self.reached_fraction],
            "notes": list(self.notes),
        }

    def summary(self) -> str:
        """One-line description."""
        if self.kind in ("rest", "divergence"):
            head = self.kind
        elif self.kind == "neutral_family":
            lo, hi = self.frequency_range_hz
            head = (f"neutral family: a neutral orbit at every frequency "
                    f"{lo:.6g}-{'inf' if hi is None else f'{hi:.6g}'} Hz")
        else:
            unit = next((k[len("amplitude_"):] for k in self.measures
                         if k.startswith("amplitude_")), None)
            a = (f"{self.measures['amplitude_' + unit]:.4g} {unit}, "
                 f"mean {self.measures['mean_' + unit]:+.3g} {unit}"
                 if unit is not None else
                 f"|y| {self.amplitude_output:.4g}, mean {self.mean_output:+.3g}")
            head = f"{self.kind} {self.frequency_hz:.6g} Hz, {a}"
            if self.sliding_percent is not None:
                head += f", {self.sliding_percent:.1f}% sliding"
            if self.periodic and self.multipliers:
                head += f", max mult {max(self.multipliers):.3g}"
            if self.lyapunov_exponent is not None:
                head += (f", Lyapunov {self.lyapunov_exponent:+.3g} "
                         f"+- {self.lyapunov_confidence:.2g} 1/s")
        if self.reached_from:
            head += " <- " + ", ".join(f"{f:.5g} Hz ({100 * q:.0f}%)" for f, q in
                                       zip(self.reached_from, self.reached_fraction))
        return head

    def __str__(self):
        return "Attractor: " + self.summary()

    def plot(self, ax=None, **kwargs):
        """Waveform over one period (periodic kinds), else the summary
        (:func:`castor_tsypkin.plotting.attractor_plot.attractor_plot`)."""
        from ..plotting.attractor_plot import attractor_plot

        return attractor_plot(self, ax=ax, **kwargs)

    def _repr_html_(self):
        import html

        return f"<p><b>Attractor</b>: {html.escape(self.summary())}</p>"


# ------------------------------------------------------------------ building blocks
def _from_orbit(orbit: PeriodicOrbit, rs, kind=None, loops=1) -> Attractor:
    """The attractor record of a periodic orbit."""
    switches = sum(1 for s in orbit.segments if s.end in EVENT_KINDS)
    if kind is None:
        kind = "symmetric" if orbit.symmetric else "asymmetric"
    a = Attractor(kind=kind, frequency_hz=orbit.frequency_hz, period_s=orbit.period_s,
                  amplitude_output=orbit.amplitude_output,
                  mean_output=float(orbit.output_mean),
                  sliding_percent=float(orbit.sliding_percent),
                  switches_per_period=float(switches),
                  multipliers=[float(m) for m in orbit.multipliers], loops=loops,
                  orbit=orbit, measures=orbit.display_measures())
    return a


def _from_simple(lc, flow=None) -> Attractor:
    """The attractor record of a stable simple cycle: for the classical loop from the
    cycle's own symmetric waveform; for another relay shape from its exact orbit on the
    flow (:func:`_cycle_orbit`), whose segments give the extremes, means and switches."""
    if not lc.system.is_classic:
        return _from_orbit(_cycle_orbit(flow, lc), lc.system)
    a = Attractor(kind="symmetric", frequency_hz=lc.frequency_hz, period_s=lc.period_s,
                  amplitude_output=float(lc.amplitude_output), mean_output=0.0,
                  sliding_percent=0.0, switches_per_period=2.0,
                  multipliers=[float(m) for m in lc.multipliers], loops=1)
    # a symmetric cycle: each state swings between -amplitude and +amplitude, mean 0
    amp = {nm: lc.state_amplitude(nm) for nm in lc.system.display}
    a.measures = display_measures(lc.system, amp, {nm: -v for nm, v in amp.items()},
                                  dict.fromkeys(amp, 0.0))
    return a


def _cycle_orbit(flow, lc):
    """The Filippov orbit of a simple cycle ``lc`` of any relay shape: Newton on the
    exact return map from the cycle's switch state after one period of settling
    (:func:`~castor_tsypkin.relay.orbits.find_periodic_orbit`; the full-period map where
    the loop has no mirror symmetry).  Kept with the cycle (``lc.sliding_orbit`` is for
    the orbits the motion settles on instead)."""
    from .orbits import find_periodic_orbit

    orb = getattr(lc, "exact_orbit", None)
    if orb is None:
        orb = find_periodic_orbit(lc.system, lc.x0, lc.period_s, settle_periods=1,
                                  symmetric=flow.symmetric, flow=flow)
        label_symmetry(orb)
    return orb


def _same(a: Attractor, b: Attractor) -> bool:
    """The same attractor (mirror images count as one)."""
    if a.kind in ("rest", "divergence", "neutral_family") or b.kind in (
            "rest", "divergence", "neutral_family"):
        return a.kind == b.kind
    if a.periodic != b.periodic:
        return False
    if a.orbit is not None and b.orbit is not None:
        return same_orbit(a.orbit, b.orbit, rtol=1e-6)
    if a.periodic:
        # a simple cycle against an orbit: period and output amplitude to 1e-6, and the
        # |mean| (mirror images)
        scale = max(a.amplitude_output, b.amplitude_output, 1e-300)
        return (abs(a.period_s - b.period_s) <= 1e-6 * b.period_s
                and abs(a.amplitude_output - b.amplitude_output) <= 1e-6 * scale
                and abs(abs(a.mean_output) - abs(b.mean_output)) <= 1e-6 * scale)
    # two non-periodic motions: the same dominant frequency (2 %) and envelope (5 %);
    # the two estimates come from finite runs of one motion
    return (abs(a.frequency_hz - b.frequency_hz) <= 0.02 * b.frequency_hz
            and abs(a.amplitude_output - b.amplitude_output) <= 0.05 * b.amplitude_output)


def sliding_eigenvalues(rs: RelaySystem) -> np.ndarray:
    """Eigenvalues of the sliding motion on ``y = 0`` (equivalent control).

    The sliding vector field is ``x' = (I - B C/(C B)) A x``; of its eigenvalues one
    is the structural zero (``y`` stays 0) and the other ``n - 1`` are the zeros of
    ``G(p) = C (pI - A)^-1 B`` (for ``C B != 0``).

    Parameters
    ----------
    rs : RelaySystem
        The loop.

    Returns
    -------
    ndarray
        Those ``n - 1`` eigenvalues [1/s], sorted by real part; empty where the loop
        cannot slide (``C B <= 0``).
    """
    CB = float(rs.C @ rs.B)
    if not CB > 0:
        return np.zeros(0, dtype=complex)
    n = rs.n_states
    P = np.eye(n) - np.outer(rs.B, rs.C) / CB
    ev = eigenvalues(P @ rs.A)
    ev = ev[np.argsort(np.abs(ev))][1:]      # drop the structural zero
    return ev[np.argsort(ev.real)]


def _sliding_stable(rs) -> bool:
    ev = sliding_eigenvalues(rs)
    return bool(ev.size == rs.n_states - 1 and np.all(ev.real < 0))


def dead_band_rest(rs: RelaySystem):
    """Whether the dead band of a three-position relay holds a stable set of equilibria,
    as a note.

    In the dead band the loop is ``x' = A x`` (``w = 0``).  For a Hurwitz ``A`` every
    motion that stays there converges to ``x = 0``, where the relay input is ``e = R``:
    a stable rest if ``|R| < on``.  For an ``A`` whose zero eigenvalues are semisimple
    and whose other eigenvalues lie in the open left half plane (integrators), the
    motion converges to a point of the kernel of ``A`` (:func:`dead_band_limit`), and
    those points are stable equilibria; they rest inside the band where ``|R - C x| <
    on``: some do if ``C`` does not vanish on the kernel, else all have ``e = R``.
    Unstable, oscillating (imaginary) or defective zero modes hold no stable rest.

    Parameters
    ----------
    rs : RelaySystem
        The loop.

    Returns
    -------
    str or None
        The note, ``None`` for a two-position relay or where the band holds no stable
        rest.
    """
    relay = rs.relay
    if not relay.three_position:
        return None
    on = relay.thresholds[0]
    R = rs.input
    basis = _kernel_basis(rs)
    if basis is None:
        return None
    if basis.shape[1] == 0:
        if abs(R) < on:
            return (f"the dead band holds the stable equilibrium x = 0 (A is Hurwitz): there "
                    f"the relay input is e = R = {R:.6g}, inside (-on, on) = (-{on:.6g}, "
                    f"{on:.6g}), so a motion that enters the band near it comes to rest")
        return None
    cv = rs.C @ basis
    if np.abs(cv).max() > 1e-12 * max(np.abs(rs.C).max(), 1e-300):
        return (f"the dead band holds a line of stable equilibria (the kernel of A, "
                f"{basis.shape[1]} integrator(s)): every relay input e in (-on, on) = "
                f"(-{on:.6g}, {on:.6g}) is a rest point")
    if abs(R) < on:
        return (f"the dead band holds stable equilibria (the kernel of A, where y = 0): e = "
                f"R = {R:.6g} inside (-on, on) = (-{on:.6g}, {on:.6g})")
    return None


def _kernel_basis(rs):
    """An orthonormal basis ``(n, k)`` of the kernel of ``A`` when every other
    eigenvalue has a negative real part and the zero ones are semisimple (the motion
    ``x' = A x`` converges); ``None`` otherwise."""
    lam = np.asarray(rs.eigenvalues)
    A = np.asarray(rs.A, float)
    scale = max(float(np.abs(lam).max()), float(np.abs(A).max()), 1e-300)
    zero = np.abs(lam) <= 1e-9 * scale
    if np.any(lam[~zero].real >= -1e-12 * scale):
        return None
    k = int(np.count_nonzero(zero))
    if k == 0:
        return np.zeros((rs.n_states, 0))
    u, sv, vt = np.linalg.svd(A)
    if np.count_nonzero(sv <= 1e-9 * scale) != k:
        return None                          # a Jordan block at 0: the motion drifts
    return vt[-k:].T


def dead_band_limit(rs: RelaySystem, x):
    """Where the motion ``x' = A x`` of the dead band from ``x`` converges.

    0 for a Hurwitz ``A``; for semisimple zero eigenvalues the spectral projection
    ``V0 (W0^T V0)^-1 W0^T x`` onto the kernel along the range of ``A`` (``V0``, ``W0``:
    the right and left kernels).

    Parameters
    ----------
    rs : RelaySystem
        The loop.
    x : array_like, shape (n,)
        State in the dead band.

    Returns
    -------
    ndarray or None
        The limit state, ``None`` if the motion does not converge (unstable, oscillating
        or defective zero modes).
    """
    basis = _kernel_basis(rs)
    if basis is None:
        return None
    x = np.asarray(x, float)
    if basis.shape[1] == 0:
        return np.zeros_like(x)
    k = basis.shape[1]
    _, _, vt = np.linalg.svd(np.asarray(rs.A, float).T)
    W0 = vt[-k:].T
    return basis @ np.linalg.solve(W0.T @ basis, W0.T @ x)


def _rests_in_dead_band(flow, rs, run):
    """The run ends in a long stretch of the dead band (at least half of it) whose limit
    point (:func:`dead_band_limit`) lies strictly inside the band, with the output
    already within half the margin of that limit: the motion comes to rest there."""
    from .switching import DEAD_BAND

    if int(run.modes[-1]) != DEAD_BAND or run.end != "end":
        return False
    if float(run.t1s[-1] - run.t0s[-1]) < 0.5 * float(run.t1s[-1]):
        return False
    lim = dead_band_limit(rs, run.x_end)
    if lim is None:
        return False
    on = rs.relay.thresholds[0]
    margin = on - abs(rs.input - float(rs.C @ lim))
    return bool(margin > 0 and abs(float(rs.C @ (run.x_end - lim))) < 0.5 * margin)


def unstable_directions(J):
    """The fixed set of directions followed off an unstable orbit.

    For each real eigenvalue outside the unit circle: its eigenvector ``v`` and ``-v``;
    for each complex pair: ``Re(v e^{i k pi / 2})``, ``k = 0..3``, four directions in the
    pair's plane (the real and imaginary parts of ``v``, both signs).  Each eigenvector
    is first scaled so that its largest component is real and positive (a deterministic
    choice of the arbitrary factor LAPACK leaves).  The eigenvalues are taken by
    decreasing modulus.

    Parameters
    ----------
    J : array_like, shape (n, n)
        The orbit's half-period map with the symmetry (or its full-period map).

    Returns
    -------
    directions : list of ndarray
        Real vectors of unit max-norm.
    eigenvalues : list of float or complex
        The unstable eigenvalues, one per real one and one per complex pair.

    Examples
    --------
    >>> dirs, lams = unstable_directions(np.diag([2.0, 0.5]))
    >>> [d.tolist() for d in dirs], lams
    ([[1.0, 0.0], [-1.0, -0.0]], [2.0])
    """
    ev, V = np.linalg.eig(np.asarray(J, float))
    dirs = []
    lams = []
    order = np.argsort(-np.abs(ev), kind="stable")
    for i in order:
        lam = ev[i]
        if not abs(lam) > 1.0:
            continue
        if lam.imag < -1e-12 * abs(lam):
            continue                             # the conjugate of a pair already taken
        v = V[:, i]
        j = int(np.argmax(np.abs(v)))
        v = v * (abs(v[j]) / v[j])
        if abs(lam.imag) <= 1e-12 * abs(lam):
            v = np.real(v)
            dirs += [v / np.abs(v).max(), -v / np.abs(v).max()]
            lams.append(float(lam.real))
        else:
            for k in range(4):
                d = np.real(v * np.exp(0.5j * k * np.pi))
                dirs.append(d / np.abs(d).max())
            lams.append(complex(lam))
    return dirs, lams


# ---------------------------------------------------------------- following the flow
def _ret(flow, x, sec, t_max, mode):
    """``(x, mode, t, end)`` of the next crossing of ``sec`` from ``x`` in ``mode``."""
    return flow.end_state(x, int(mode), float(t_max), sec)


def _shifted(segs, t0):
    return [Segment(s.mode, s.t0 + t0, s.t1 + t0, s.x0, s.x1, s.end, s.next_mode, s.section)
            for s in segs]


def newton_k_fold(flow, rs, x, level, k, mode, t_max, max_iter=30, rtol=1e-12):
    """Newton on the ``k``-fold exact return map of the section ``C x = level``
    (crossed upwards) from ``x`` in relay ``mode``.

    The Jacobian is the product of the ``k`` return-map Jacobians, each the exact
    product of mode exponentials and saltation matrices with the section projection
    (:meth:`~castor_tsypkin.relay.filippov.FilippovFlow.segment_jacobian`); the step
    solves ``[J - I; C] dx = [x - P^k(x); 0]`` in the least-squares sense (the section
    constraint) and is damped to 30 % of the orbit size.  For ``k > 1`` the multipliers
    at or below :data:`STRUCTURAL_ZERO` are dropped (each sliding episode can add a
    structural zero).

    Parameters
    ----------
    flow : FilippovFlow
        The exact flow of the loop.
    rs : RelaySystem
        The loop.
    x : array_like, shape (n,)
        Start state (on or near the section).
    level : float
        Section level of ``y = C x`` [units of y].
    k : int
        Number of returns in one period.
    mode : int
        Relay mode at ``x``.
    t_max : float
        Longest time [s] one return may take.
    max_iter : int, optional
        Newton iterations.
    rtol : float, optional
        Residual ``|P^k(x) - x|`` relative to the orbit size at which Newton stops.

    Returns
    -------
    PeriodicOrbit
        The orbit, its segments one full period of ``k`` loops.

    Raises
    ------
    RuntimeError
        (:class:`~castor_tsypkin.relay.returnmap.OrbitFailure`) if a return misses the
        section, the map changes the relay mode, or Newton does not converge.
    """
    n = rs.n_states
    sec = Section.of(rs.C, level, +1)
    normal = np.asarray(rs.C, float)
    x = np.asarray(x, float).copy()
    scale = max(float(np.abs(x).max()), 1e-300)
    res = np.inf
    for it in range(1, max_iter + 1):
        J = np.eye(n)
        xs, m, t = x, int(mode), 0.0
        full = []
        for _ in range(k):
            segs = flow.advance(xs, m, t_max, section=sec)
            if segs[-1].end != "section":
                raise OrbitFailure(f"the {k}-fold map did not return to the section "
                                   f"(ended: {segs[-1].end})")
            J = flow.segment_jacobian(segs) @ J
            full += _shifted(segs, t)
            t = full[-1].t1
            xs, m = segs[-1].x1, segs[-1].mode
        if m != mode:
            raise OrbitFailure(f"the {k}-fold return map changes the relay mode")
        r = xs - x
        res = float(np.abs(r).max()) / scale
        if res < rtol:
            orb = build_orbit(flow, level, False, (x, J, full, it, res))
            if k > 1:
                # each sliding episode can add a structural zero (the image of the map
                # loses a direction at each entry into sliding): case 14's 10-loop orbit
                # has three zeros, one at 5e-12 (rounding of the product); multipliers
                # at or below STRUCTURAL_ZERO are dropped as structural
                m = orb.multipliers
                orb.multipliers = m[m > STRUCTURAL_ZERO]
                orb.orbitally_stable = bool(np.all(orb.multipliers < 1.0))
            return orb
        M = np.vstack([J - np.eye(n), normal[None, :]])
        dx, *_ = np.linalg.lstsq(M, np.concatenate([-r, [0.0]]), rcond=None)
        step = float(np.abs(dx).max()) / scale
        if step > 0.3:
            dx *= 0.3 / step
        x = x + dx
        x = x + normal * (level - normal @ x) / (normal @ normal)
    raise OrbitFailure(f"Newton on the {k}-fold map did not converge (residual {res:.2e})")


def _repeat(P, j, scale, rtol):
    """Smallest ``k <= MAX_LOOPS`` with the points ``j`` and ``j - 1`` of ``P`` (an array of
    section points) each repeating the one ``k`` returns before to ``rtol`` (relative,
    max-norm); ``None`` if none."""
    kmax = min(MAX_LOOPS, j - 1)
    if kmax < 1:
        return None
    ks = np.arange(1, kmax + 1)
    d0 = np.abs(P[j - ks] - P[j]).max(axis=1)
    d1 = np.abs(P[j - 1 - ks] - P[j - 1]).max(axis=1)
    hit = np.flatnonzero((d0 <= rtol * scale) & (d1 <= rtol * scale))
    return int(ks[hit[0]]) if hit.size else None


@dataclass
class _Outcome:
    kind: str
    orbit: PeriodicOrbit | None = None
    attractor: Attractor | None = None
    note: str | None = None


def _dominant_frequency(flow, rs, segs, h):
    """Peak of the Hann-windowed periodogram of ``y`` over ``segs`` (one chain of
    segments), sampled exactly every ``h`` seconds, refined by a parabola through the
    log magnitudes of the peak bin and its neighbours.  Each segment's first sample is
    one exponential of the augmented mode matrix, the others one step each."""
    from scipy.linalg import expm

    aug, step = {}, {}
    for m in flow.modes:
        if any(s.mode == m for s in segs):
            a = flow.linear_mode(m).aug    # [[M, b], [0, 0]] of x' = M x + b
            aug[m], step[m] = a, expm(a * h)
    c = np.append(np.asarray(rs.C, float), 0.0)
    t0 = segs[0].t0
    ys = []
    k = 0                                   # next grid index
    for s in segs:
        t_k = t0 + k * h
        if t_k >= s.t1:
            continue
        xa = expm(aug[s.mode] * (t_k - s.t0)) @ np.append(s.x0, 1.0)
        E = step[s.mode]
        while t_k < s.t1:
            ys.append(float(c @ xa))
            xa = E @ xa
            k += 1
            t_k = t0 + k * h
    y = np.asarray(ys) - float(np.mean(ys))
    S = np.abs(np.fft.rfft(y * np.hanning(y.size)))
    f = np.fft.rfftfreq(y.size, h)
    i = int(np.argmax(S[1:]) + 1)
    if i < S.size - 1 and S[i - 1] > 0 and S[i + 1] > 0:
        la, lb, lc = np.log(S[i - 1]), np.log(S[i]), np.log(S[i + 1])
        den = la - 2 * lb + lc
        return float(f[i] + (0.5 * (la - lc) / den if den != 0 else 0.0) * (f[1] - f[0]))
    return float(f[i])


def _non_periodic(flow, rs, x, mode, sec, t_max, n_returns):
    """Lyapunov exponent, dominant frequency and envelope over ``n_returns`` returns of
    the motion from ``x`` to ``sec`` (see the module docstring)."""
    n = rs.n_states
    normal = np.asarray(rs.C, float)
    v = np.ones(n) - normal * (normal.sum() / (normal @ normal))
    if not np.abs(v).max() > 0:
        v = np.eye(n)[0] - normal * (normal[0] / (normal @ normal))
    v = v / np.linalg.norm(v)
    logs, times, segs_all = [], [], []
    t = 0.0
    for _ in range(n_returns):
        segs = flow.advance(x, mode, t_max, section=sec)
        if segs[-1].end != "section":
            return None, segs[-1].end
        J = flow.segment_jacobian(segs)
        w = J @ v
        g = float(np.linalg.norm(w))
        if not g > 0:
            # the tangent vector fell into the kernel (sliding): restart it
            w = J @ (np.eye(n)[int(np.argmax(np.abs(J).sum(axis=0)))])
            g = float(np.linalg.norm(w))
            if not g > 0:
                return None, "degenerate Jacobian"
            logs.append(np.nan)
        else:
            logs.append(np.log(g))
        v = w / g
        segs_all += _shifted(segs, t)
        t = segs_all[-1].t1
        times.append(segs[-1].t1)
        x, mode = segs[-1].x1, segs[-1].mode
    logs = np.array(logs)
    times = np.array(times)
    ok = np.isfinite(logs)
    lam = float(logs[ok].sum() / times[ok].sum())
    blocks = np.array_split(np.arange(logs.size), 10)
    est = [float(logs[b][ok[b]].sum() / times[b][ok[b]].sum()) for b in blocks if ok[b].any()]
    se = float(np.std(est, ddof=1) / np.sqrt(len(est)))
    # the dominant frequency: the spectral peak of y, sampled 32 times per mean loop
    # (entries into the mode +1); the envelope, the
    # means and the sliding share: exact, over the segments of the returns
    modes = np.array([s.mode for s in segs_all])
    f_rise = float(np.count_nonzero((modes[1:] == 1) & (modes[:-1] != 1))) / t
    f_dom = _dominant_frequency(flow, rs, segs_all, 1.0 / (32 * f_rise))
    st = flow.orbit_statistics(segs_all)
    n_events = sum(1 for s in segs_all if s.end in EVENT_KINDS)
    kind = "chaotic" if lam > 3 * se else "quasi_periodic"
    a = Attractor(kind=kind, frequency_hz=f_dom, period_s=1.0 / f_dom,
                  amplitude_output=0.5 * (st["output_max"] - st["output_min"]),
                  mean_output=float(st["output_mean"]),
                  sliding_percent=float(st["sliding_percent"]),
                  switches_per_period=n_events / (t * f_dom),
                  lyapunov_exponent=lam, lyapunov_confidence=se)
    names = list(rs.state_names)
    a.measures = display_measures(
        rs, *({nm: st[key][names.index(nm)] for nm in rs.display}
              for key in ("state_max", "state_min", "state_mean")))
    a.notes.append(f"measured over {n_returns} returns ({t:.4g} s) of the exact flow; "
                   f"largest Lyapunov exponent {lam:+.3g} 1/s, standard error {se:.2g} 1/s "
                   f"({'> 3' if kind == 'chaotic' else '<= 3'} standard errors above 0)")
    return a, None


def follow_flow(flow, rs, x, mode, T, t_cap=None, known_np=None, known=()):
    """Where the exact flow from ``x`` (relay ``mode``) goes.  See the module docstring.

    The flow is run in chunks of ``40 T`` until it oscillates about a section level,
    then return by return on that section: a return onto a known stable orbit, onto a
    known non-periodic attractor, or a repeat after ``k`` returns that Newton on the
    ``k``-fold map (:func:`newton_k_fold`) closes into a stable orbit ends the search;
    else the non-periodic motion is measured (its Lyapunov returns).

    Parameters
    ----------
    flow : FilippovFlow
        The exact flow of the loop.
    rs : RelaySystem
        The loop.
    x : array_like, shape (n,)
        Start state.
    mode : int
        Relay mode at the start.
    T : float
        A period scale [s] (the chunk of simulated time is ``40 T``).
    t_cap : float, optional
        Simulated time [s] after which the settling stops (default ``400 T``).
    known_np : list, optional
        ``(level, section points, Attractor)`` of the non-periodic attractors found so
        far; a motion that comes to lie on one of them (:func:`_on_cloud`) is that
        attractor, and a new one is appended to the list.
    known : sequence of PeriodicOrbit, optional
        Periodic orbits found so far; a return within :data:`KNOWN_RTOL` of where a
        stable one crosses the section is that orbit (a stable orbit attracts a
        neighbourhood, and at 1e-4 of its size the motion is well inside it; a rotating
        approach, multipliers 0.976 in case 19, is not monotone, so no "closer every
        return" test is made).

    Returns
    -------
    kind : str
        ``"divergence"``, ``"rest"``, ``"periodic"``, ``"nonperiodic"`` or ``"failed"``.
    result : None, tuple, Attractor or str
        ``None`` for a divergence or a rest; for ``"periodic"`` a pair
        ``(PeriodicOrbit, k)`` with ``k`` its loop count (``None`` when it is a known
        orbit, or its mirror image); the :class:`Attractor` for ``"nonperiodic"``; the
        reason for ``"failed"``.
    """
    t_cap = 400 * T if t_cap is None else t_cap
    t_done = 0.0
    chunk = 40 * T
    level = None
    while t_done < t_cap:
        x_start = np.array(x, float)
        run = flow.run(x, mode, chunk, max_events=MAX_EVENTS)
        t_done += float(run.t1s[-1])
        if run.end == "diverged":
            return "divergence", None
        if run.end == "zeno":
            return "failed", "the motion chatters (Zeno) and was not followed further"
        x, mode = run.x_end, run.mode_after
        if _rests_in_dead_band(flow, rs, run):
            return "rest", None
        tail = float(run.t1s[-1] - run.t0s[-1])
        if flow.is_sliding(int(run.modes[-1])) and tail >= 0.5 * float(run.t1s[-1]):
            # a long sliding segment: rest only where sliding is asymptotically stable
            # and the state has shrunk
            if _sliding_stable(rs) and (np.abs(x).max() <= 1e-3 * np.abs(x_start).max()):
                return "rest", None
            chunk = min(2 * chunk, t_cap)
            continue
        try:
            level = section_level(flow, run, 0.5 * float(run.t1s[-1]))
        except OrbitFailure:
            if _sliding_stable(rs) and (np.abs(x).max() <= 1e-3 * np.abs(x_start).max()):
                return "rest", None
            continue
        break
    else:
        return "failed", f"the motion was not seen to oscillate within {t_cap:.4g} s"
    t_ret = chunk
    for known_level, cloud, att in (known_np or ()):
        if _on_cloud(flow, rs, x, mode, known_level, cloud, t_ret):
            return "nonperiodic", att
    sec = Section.of(rs.C, level, +1)
    marks = known_on_section(flow, [k for k in known if k.orbitally_stable], sec)
    P = np.zeros((MAX_RETURNS, rs.n_states))
    last_try = np.inf
    for j in range(MAX_RETURNS):
        x1, m1, t1, end = _ret(flow, x, sec, t_ret, mode)
        if end == "diverged":
            return "divergence", None
        if end != "section":
            # it no longer reaches the level: follow it afresh
            return follow_flow(flow, rs, x1, m1, T, t_cap - t_done, known_np, known) \
                if t_cap - t_done > chunk \
                else ("failed", f"the motion stopped crossing its section (ended: {end})")
        t_done += t1
        x, mode = x1, m1
        P[j] = x
        scale = max(float(np.abs(x).max()), 1e-300)
        for xk, mk, (orb, flip) in marks:
            if mk == mode and float(np.abs(x - xk).max()) <= KNOWN_RTOL * scale:
                return "periodic", (mirrored_orbit(flow, orb) if flip else orb, None)
        if j < 2 or j % 4:
            continue                     # the repeat test every fourth return
        k = _repeat(P, j, scale, REPEAT_RTOL)
        if k is None:
            continue
        miss = float(np.abs(P[j] - P[j - k]).max()) / scale
        if not miss < 0.5 * last_try:
            continue
        last_try = miss
        try:
            orb = newton_k_fold(flow, rs, x, level, k, mode, t_ret)
        except (RuntimeError, ValueError, np.linalg.LinAlgError):
            continue
        if orb.orbitally_stable:
            k1 = _fewest_loops(orb, k)
            if k1 < k:
                # the orbit is a k1-loop one gone round k / k1 times (a slow, rotating
                # approach repeats better after k loops than after one)
                try:
                    orb = newton_k_fold(flow, rs, x, level, k1, mode, t_ret)
                except (RuntimeError, ValueError, np.linalg.LinAlgError):
                    continue
                k = k1
            return "periodic", (orb, k)
    a, why = _non_periodic(flow, rs, x, mode, sec, t_ret, LYAPUNOV_RETURNS)
    if a is None:
        return "failed", f"the non-periodic motion could not be measured ({why})"
    if known_np is not None:
        known_np.append((level, P[-LYAPUNOV_RETURNS:].copy(), a))
    return "nonperiodic", a


def _fewest_loops(orb, k):
    """The fewest loops ``d`` (a divisor of ``k``) after which the ``k``-loop orbit
    ``orb`` is back at its section point to 1e-8 of its size."""
    secs = [s for s in orb.segments if s.end == "section"]
    scale = max(float(np.abs(orb.x_section).max()), 1e-300)
    for d in range(1, k):
        if k % d == 0 and float(np.abs(secs[d - 1].x1 - orb.x_section).max()) <= 1e-8 * scale:
            return d
    return k


def _on_cloud(flow, rs, x, mode, level, cloud, t_ret, n=30):
    """True if at least 80 % of ``n`` returns of the motion from ``x`` to the section
    ``C x = level`` come within 5 % (of the cloud's size) of a point of ``cloud``, the
    section points of a known non-periodic attractor on that section: the motion is on
    that attractor."""
    sec = Section.of(rs.C, level, +1)
    scale = float(np.abs(cloud).max())
    near = 0
    for _ in range(n):
        x, mode, _, end = _ret(flow, x, sec, t_ret, mode)
        if end != "section":
            return False
        if float(np.abs(cloud - x).max(axis=1).min()) <= 0.05 * scale:
            near += 1
    return near >= 0.8 * n


def _follow_from(flow, rs, x, mode, T, scale, level, known, known_np=None):
    """One start: the one-loop search, then the flow itself.  Returns an _Outcome."""
    try:
        orb = follow_motion(flow, x, mode, T, scale, FOLLOW_PERIODS, 3e-2, known,
                            lambda c: False, "the motion", level=level)
    except KickDiverged:
        # the perturbed motion left the divergence bound
        return _Outcome("divergence", attractor=Attractor(kind="divergence"))
    except (RuntimeError, ValueError, np.linalg.LinAlgError):
        orb = None
    if orb is not None and orb.orbitally_stable:
        label_symmetry(orb)
        if not orb.symmetric:
            orb = canonical_orbit(flow, orb)
        return _Outcome("periodic", orbit=orb)
    try:
        kind, res = follow_flow(flow, rs, x, mode, T, known_np=known_np, known=known)
    except (ValueError, np.linalg.LinAlgError) as exc:
        return _Outcome("failed", note=str(exc))
    if kind == "periodic":
        orb, k = res
        if k is None:                            # a known orbit: its own record
            if not orb.symmetric:
                orb = canonical_orbit(flow, orb)
            return _Outcome("periodic", orbit=orb)
        label_symmetry(orb)
        if k == 1 and not orb.symmetric:
            orb = canonical_orbit(flow, orb)
        return _Outcome("periodic", orbit=orb, attractor=_from_orbit(
            orb, rs, kind="multi_loop" if k > 1 else None, loops=k))
    if kind == "nonperiodic":
        return _Outcome("nonperiodic", attractor=_copy_np(res))
    if kind in ("divergence", "rest"):
        return _Outcome(kind, attractor=Attractor(kind=kind))
    return _Outcome("failed", note=res)


def _copy_np(a):
    from dataclasses import replace

    return replace(a, reached_from=[], reached_fraction=[], notes=list(a.notes))


# ------------------------------------------------------------------ spurious, neutral
def spurious_crossings(cycles):
    """Split ``cycles`` into real and spurious ones (see the module docstring).

    A crossing is spurious when its switch is not transversal: the relay input's slope
    just before the switch, ``y'(0-) = C A x0 + w(0-) C B``
    (:attr:`~castor_tsypkin.relay.cycles.LimitCycle.switch_slope`), is at rounding level
    (:data:`SPURIOUS_RTOL`) against the sizes of its two terms, ``omega A`` and
    ``|w(0-) C B|``.  For a relative degree of two or more (``C B = 0``) this is ``|Re F|``
    at rounding level against ``pi A / (4 d)``.  ``Re F = 0`` alone is no reason: the
    integrator with hysteresis has ``Re F = 0`` exactly and a transversal switch
    (``y' = -K d``).

    Parameters
    ----------
    cycles : iterable of LimitCycle
        The cycles of the crossings.

    Returns
    -------
    real : list of LimitCycle
        The cycles with a transversal switch, in their order.
    spurious : list of (LimitCycle, str)
        The others, each with the reason.
    """
    real, spurious = [], []
    for lc in cycles:
        slope = lc.switch_slope
        jump = abs(lc.input_before_switch * lc.system.CB)
        scale = lc.omega * max(float(lc.amplitude_output), 1e-300) + jump
        if abs(slope) <= SPURIOUS_RTOL * scale:
            spurious.append((lc, f"the relay input's slope at the switch, {slope:.2g}, is "
                                 f"at rounding level (below {SPURIOUS_RTOL:g} of "
                                 f"omega A + |w C B| = {scale:.3g}; |Re F| = "
                                 f"{abs(lc.re_F):.2g}): it grazes its threshold, no "
                                 "transversal crossing (an artefact of rounding near "
                                 "a locus pole)"))
        else:
            real.append(lc)
    return real, spurious


def neutral_family(rs: RelaySystem):
    """The first neutral family of ``rs`` (:func:`.neutral.neutral_families`: any loop
    whose ``G`` is even in ``p``), or ``None``.

    For ``G = K / (p^2 + w0^2)`` with ``K d > 0`` and no hysteresis: every frequency above
    ``w0 / (2 pi)`` carries one neutral (multiplier 1) symmetric orbit, of peak
    ``A = (K d / w0^2) (1 / cos(pi f0 / f) - 1)`` at frequency ``f`` (from the half
    period ``(2/w0) arccos(K d / (K d + w0^2 A)) = 1 / (2 f)``).

    Parameters
    ----------
    rs : RelaySystem
        The loop.

    Returns
    -------
    Attractor or None
        An attractor of kind ``neutral_family``, ``None`` if the loop has none.
    """
    from .neutral import neutral_families

    fams = neutral_families(rs)
    return fams[0] if fams else None


def _undamped_pair_family(rs: RelaySystem):
    """The closed form of :func:`neutral_family` for ``K / (p^2 + w0^2)`` (kept as the
    second method the tests compare the general search with)."""
    if rs.n_states != 2 or rs.hysteresis != 0 or not rs.is_classic:
        return None
    A, B, C = np.asarray(rs.A, float), np.asarray(rs.B, float), np.asarray(rs.C, float)
    tr = float(np.trace(A))
    det = float(np.linalg.det(A))
    CB = float(C @ B)
    if not (abs(tr) <= 1e-12 * max(1.0, abs(det)) ** 0.5 and det > 0
            and abs(CB) <= 1e-12 * float(np.abs(C @ A @ B))):
        return None
    K = float(C @ A @ B)                 # G = (C A B) / (p^2 + w0^2) when C B = 0, tr A = 0
    if not K * rs.relay_height > 0:
        return None
    w0 = np.sqrt(det)
    f0 = w0 / (2 * np.pi)
    a = Attractor(kind="neutral_family", frequency_range_hz=[float(f0), None],
                  multipliers=[1.0], sliding_percent=0.0, switches_per_period=2.0)
    a.notes.append(
        f"undamped loop G = {K:.6g}/(p^2 + {det:.6g}): the motion conserves "
        f"y'^2/2 + w0^2 y^2/2 + K d |y|, so every frequency above w0/(2 pi) = {f0:.6g} Hz "
        f"carries one neutral orbit, of peak (K d/w0^2)(1/cos(pi f0/f) - 1); none is "
        f"isolated, so the locus has Im F = 0 everywhere and no crossing")
    return a


# ---------------------------------------------------------------------- the census
def _add(atts, a: Attractor, f_hz, share):
    for b in atts:
        if _same(a, b):
            if f_hz in b.reached_from:
                i = b.reached_from.index(f_hz)
                b.reached_fraction[i] += share
            else:
                b.reached_from.append(f_hz)
                b.reached_fraction.append(share)
            return b
    a.reached_from = [f_hz]
    a.reached_fraction = [share]
    atts.append(a)
    return a


def _orbit_attractor(rs, orb):
    return _from_orbit(orb, rs)


def attractor_census(rs: RelaySystem, cycles, flow=None, follow=True):
    """Every distinct attractor reached from the crossings ``cycles``.

    Parameters
    ----------
    rs : RelaySystem
    cycles : list of LimitCycle
        With their Filippov orbits attached (where they were searched).
    flow : FilippovFlow, optional
        The kernel the orbits were found with (its caches are reused).
    follow : bool, default True
        Follow the motion from unstable orbits (else only the stable cycles and orbits
        already found are listed).

    Returns
    -------
    list of Attractor
        Deduplicated, in order of discovery; each with ``reached_from`` and
        ``reached_fraction``.
    """
    from .neutral import neutral_families

    atts: list = list(neutral_families(rs))
    if flow is None and (not rs.is_classic or follow and any(
            not (lc.valid and lc.orbitally_stable) for lc in cycles)):
        flow = FilippovFlow(rs)         # only where a motion is to be followed
    known = [lc.sliding_orbit for lc in cycles if lc.sliding_orbit is not None]
    known_np = []            # non-periodic attractors found: (level, section points, att)
    # the stable cycles and orbits already found first (their records, and their kinds,
    # are the reference a followed motion is matched against), then the follows
    order = sorted(cycles, key=lambda c: (not (c.orbitally_stable or (
        c.sliding_orbit is not None and c.unstable_sliding_orbit is None)), -c.frequency_hz))
    for lc in order:
        try:
            _census_of_crossing(atts, flow, rs, lc, known, known_np, follow)
        except (RuntimeError, ValueError, np.linalg.LinAlgError) as exc:
            # the census of one crossing is abandoned, not the prediction
            lc.notes.append(f"census: the motion from this crossing could not be followed: "
                            f"{exc}")
    note = dead_band_rest(rs)
    if note is not None:
        rest = next((a for a in atts if a.kind == "rest"), None)
        if rest is None:
            rest = Attractor(kind="rest")
            atts.append(rest)
        rest.notes.append(note)
    return atts


def _census_of_crossing(atts, flow, rs, lc, known, known_np, follow):
    """Follow the motion from one crossing and add what it reaches to ``atts``."""
    f = float(lc.frequency_hz)
    if lc.valid:
        if lc.orbitally_stable:
            _add(atts, _from_simple(lc, flow), f, 1.0)
            return
        if lc.orbitally_stable is None or not follow:
            return
        if rs.is_classic:
            from .cycles import half_period_jacobian, symmetric_start

            x0, E = symmetric_start(rs, lc.omega)
            W = half_period_jacobian(rs, lc.omega, x0, E)
            _census_of_unstable(atts, flow, rs, f, W, lc.x0, flow.initial_mode(lc.x0),
                                lc.period_s, None, known, known_np, lc)
            return
        # another relay shape: the cycle's orbit on the flow gives its return map
        orb = _cycle_orbit(flow, lc)
        _census_of_unstable(atts, flow, rs, f, orb.return_jacobian, orb.x_section,
                            orb.segments[0].mode, orb.period_s, orb.section_level, known,
                            known_np, lc)
        return
    u = lc.unstable_sliding_orbit
    n_unst = 0 if u is None else int(np.count_nonzero(np.asarray(u.multipliers) > 1.0))
    if lc.sliding_orbit is not None and (u is None or n_unst < 2 or not follow):
        _add(atts, _orbit_attractor(rs, lc.sliding_orbit), f, 1.0)
        return
    if not follow:
        return
    if u is not None and u.return_jacobian is not None:
        _census_of_unstable(atts, flow, rs, f, u.return_jacobian, u.x_section,
                            u.segments[0].mode, u.period_s, u.section_level, known,
                            known_np, lc)
        return
    # no orbit from the candidate (Newton failed, or the motion was misread): the
    # flow from the candidate itself
    x = np.asarray(lc.x0, float)
    out = _follow_from(flow, rs, x, flow.initial_mode(x), lc.period_s,
                       max(float(np.abs(x).max()), 1e-300), None, known, known_np)
    _record(atts, rs, out, f, 1.0, known, lc)
    if (lc.sliding_orbit is None and out.orbit is not None
            and (out.attractor is None or out.attractor.kind != "multi_loop")):
        # the crossing's own motion settles on this one-loop orbit: that is the orbit the
        # crossing leads to, so it is its sliding orbit too (the orbit search from the
        # candidate gave up within its horizon; the census follows the motion longer)
        lc.sliding_orbit = out.orbit
        lc.notes.append(f"sliding orbit: the {out.orbit.frequency_hz:.6g} Hz orbit that "
                        f"the motion from the candidate settles on (found by the census)")


def _record(atts, rs, out, f, share, known, lc):
    """Add the outcome of one followed start; a failure becomes one note per crossing
    and reason (the share of that start goes to no attractor)."""
    if out.kind == "failed":
        note = f"census: {out.note}"
        if note not in lc.notes:
            lc.notes.append(note)
        return
    a = out.attractor if out.attractor is not None else _orbit_attractor(rs, out.orbit)
    if out.orbit is not None and not any(same_orbit(out.orbit, k, rtol=1e-9) for k in known):
        known.append(out.orbit)
    _add(atts, a, f, share)


def _census_of_unstable(atts, flow, rs, f, J, x_orbit, mode, T, level, known, known_np,
                        lc):
    """Follow the fixed direction set off an unstable orbit (section point ``x_orbit``,
    half-period map ``J`` with the symmetry); see :func:`unstable_directions`."""
    dirs, lams = unstable_directions(J)
    if not dirs:
        return
    if (flow.symmetric and len(lams) == 1 and isinstance(lams[0], float) and lams[0] < 0):
        dirs = dirs[:1]          # the two branches are mirror images
    normal = np.asarray(rs.C, float)
    scale = max(float(np.abs(x_orbit).max()), 1e-300)
    share = 1.0 / len(dirs)
    for v in dirs:
        v = v - normal * (normal @ v) / (normal @ normal)    # stay on the section
        vmax = float(np.abs(v).max())
        if not vmax > 0:
            continue
        x = np.asarray(x_orbit, float) + KICK * scale * v / vmax
        out = _follow_from(flow, rs, x, mode, T, scale, level, known, known_np)
        _record(atts, rs, out, f, share, known, lc)
