"""Exact Filippov simulation of a relay loop: level modes and sliding, from a table.

The loop is ``x' = A x + B w``, ``y = C x``, the relay output ``w`` a function of the
relay input ``e = R - y`` with memory (see
:class:`~castor_tsypkin.relay.system.RelaySystem` and
:class:`~castor_tsypkin.relay.shapes.Relay`; for the castor it is eq. (31),
``x' = A x - u sgn(q^T x)``, the classical ``w = -d sgn(y)``).  Between two events the
loop is in one *mode*, a *linear* (affine) ODE, and which mode follows which on which
threshold is data, the loop's :class:`~castor_tsypkin.relay.switching.SwitchingTable`:

``+1`` / ``-1``
    the low / high output level, ``x' = A x + B w`` (for the classical loop ``+1`` is the
    ``y > 0`` side, ``w = -d``, and ``-1`` the ``y < 0`` side, ``w = +d``);
``2``
    the dead band of a three-position relay, ``w = 0``;
``0``, ``+3``, ``-3``
    sliding on a threshold surface ``y = c`` (``0``: the two-position surface ``e = 0``;
    ``+-3``: ``e = -+Delta`` of a three-position relay) with the equivalent control
    ``w_eq = -C A x / (C B)`` (Filippov's convex combination, which is eq. (33) of the
    paper), so that ``x' = (I - B C / (C B)) A x``.  Sliding needs ``C B > 0`` and a
    threshold shared by both directions (no hysteresis).

Transitions (events)
--------------------
* A level mode leaves through the guard of each of its thresholds, ``s C x + k >= 0``
  inside the mode.  When it reaches 0 the motion enters the threshold's sliding mode
  where the fields of the two adjacent levels point against each other
  (``-C B w_b < C A x < -C B w_a``, eq. (32) in generic form: ``"enter_sliding"``);
  otherwise the relay switches to the level that follows (``"switch"``).  For the
  classical loop the guard of mode ``r = +-1`` is ``r y + eps`` (``eps`` the hysteresis
  half-width).
* In sliding the guards are ``-C A x - C B w_a`` and ``C A x + C B w_b`` (``w_a < w_b``
  the levels above and below the surface; classical: ``d C B -+ C A x``).  Sliding ends
  when ``w_eq`` reaches one of the levels (eq. (37)), leaving into that level's mode
  (``"exit_sliding"``): at ``w_eq -> w_a`` the field of the level above points into
  ``y > c``.  At an exit ``y' = 0`` and ``y''`` has the sign of the side chosen, so the
  motion leaves the surface (no chattering: the kernel never steps across the surface,
  it changes mode at the crossing).

Exactness
---------
Inside a mode the flow is computed exactly from the matrix exponential of the augmented
matrix ``[[A_m, b_m], [0, 0]]`` (this handles singular and defective ``A``: the sliding
matrix is always singular, paper case 1 has a Jordan block at 0).  Each mode has a fixed
grid step ``dt`` with the exact one-step maps ``Phi(j dt)``, ``j = 1..K`` precomputed (in
extended precision, rounded once: they are reused at every step, so their rounding
would otherwise accumulate like a frequency error), so
the states at the ``K`` grid points of a block are one batched matrix product.  Every
guard is an affine function of the state, ``g = c x + k`` with derivative
``g' = c (A_m x + b_m)``; both are evaluated at the grid points.

*Bracketing.*  A guard event is taken in the first step where ``g`` goes from ``>= 0``
to ``< 0``; a step where ``g > 0`` at both ends but ``g'`` goes from negative to positive
holds a minimum (unless both samples stand higher than ``h max|g'|`` plus 1e-3 of the
guard's scale, which such a minimum cannot undercut), which is located by safeguarded Newton on ``g'`` (exact flow) and
tested: this catches a double crossing inside one step.  The event time is then refined
by safeguarded Newton (step below ``1e-16 dt`` plus 4 ulp) on the exact flow from the
last grid point, written as its Taylor polynomial over the step.

*Why no crossing is missed.*  ``dt = 0.2 / rho`` where ``rho`` is the largest eigenvalue
modulus of the mode matrices, so within one step every modal component
``t^j exp(lambda t)`` of a guard turns by at most 0.2 rad.  A crossing pair escapes
both tests only if ``g'`` changes sign twice in one step while ``g`` and ``g'`` have the
same signs at both ends, i.e. if ``g''`` changes sign inside the step as well: the guard
would need three turning points within 0.2 rad of its fastest phase.  Expanding ``g``
in Taylor series about the step start, the part beyond the quadratic (which the minimum
test handles exactly) is at most ``(rho dt)^3 / 3! = 1.3e-3`` times the modal amplitude,
so any such pair penetrates the surface by less than about 1e-3 of the guard's
oscillation amplitude and lasts less than one step.  Faster relay oscillations
(hysteresis) are not a problem: the grid restarts at every event.

Starting on a surface
---------------------
When a segment starts on a guard's surface (after an event, or when the user starts on
``y = 0``), the guard is tested first at ``tau0 = 1e-6 dt`` (then ``1e-4 dt``,
``1e-2 dt`` if that value is still at round-off level), so the event that just happened
is not found again.  A section hit at ``t = 0`` exactly is ignored the same way (a
return map starts *on* its section).

Implementation
--------------
:meth:`FilippovFlow.advance` runs the numba-compiled event kernel
(:mod:`castor_tsypkin.relay._numba.events`, ~6 us per segment).  Its independent numpy
reference lives with the tests (``tests/oracles/numpy_flow.py``): ``tests/test_kernel.py``
runs both on the same motions and compares every event.

Guards
------
* divergence: ``|x[divergence_state]|`` (or ``|y|``) beyond the divergence limit, or a
  non-finite value, ends the run with ``"diverged"`` (the crossing time of the bound is
  located).  The limit is the system's ``divergence_limit`` (castor: 1 rad on theta) or,
  for a generic loop without one, ten times the bound ``d ||g||_1 + sup||C e^{At}|| |x0|``
  (``d`` the largest ``|w|``) that every motion of a loop with a Hurwitz ``A`` obeys
  (:mod:`.bounds`: it scales with the gain and ``d`` and never fires on a bounded
  motion), else ``1e6 max(1, |x0|_inf, d max|G(j omega)|)``.
* Zeno: more than ``max_switches`` mode changes inside a window of ``zeno_window_s``
  seconds (default ``dt``, i.e. ``0.2/rho``) ends the run with ``"zeno"``.
"""
from __future__ import annotations

import math
from collections import namedtuple
from dataclasses import dataclass, field

import numpy as np

from ._numba import driver as _driver
from ._numba import packs as _packs
from .linear import LinearMode, eigenvalues
from .switching import switching_table
from .system import as_relay_system

__all__ = ["FilippovFlow", "Segment", "Section", "Run", "RunEnd", "MODES", "END_KINDS",
           "EVENT_KINDS"]

#: the three modes of the classical loop: +1 (w = -d), -1 (w = +d), 0 (sliding); a
#: loop's own are :attr:`FilippovFlow.modes`
MODES = (1, -1, 0)
#: the ways a segment can end
END_KINDS = ("switch", "enter_sliding", "exit_sliding", "section", "end", "diverged", "zeno")
#: ends that change the mode
EVENT_KINDS = ("switch", "enter_sliding", "exit_sliding")

#: sections made by :meth:`Section.of`, by content
_SECTIONS: dict = {}


@dataclass(frozen=True, eq=False)
class Section:
    """A Poincaré section ``dot(normal, x) - offset = 0``.

    Parameters
    ----------
    normal : (n,) array_like
        Normal vector of the hyperplane (units: 1 / units of x).
    offset : float, default 0
        Offset of the hyperplane.
    direction : int, default 0
        ``+1``: only crossings where ``normal . x - offset`` increases count; ``-1``:
        only decreasing ones; ``0``: both.  A hit at ``t = 0`` is ignored.
    """

    normal: np.ndarray
    offset: float = 0.0
    direction: int = 0

    def __post_init__(self):
        nrm = np.array(self.normal, dtype=float).reshape(-1)
        if np.count_nonzero(np.isfinite(nrm)) != nrm.size or not np.count_nonzero(nrm):
            raise ValueError(f"section normal must be finite and non-zero, got {self.normal!r}")
        nrm.setflags(write=False)
        object.__setattr__(self, "normal", nrm)
        off = float(self.offset)
        if not np.isfinite(off):
            raise ValueError(f"section offset must be finite, got {self.offset!r}")
        object.__setattr__(self, "offset", off)
        if self.direction not in (-1, 0, 1):
            raise ValueError(f"section direction must be -1, 0 or +1, got {self.direction!r}")
        object.__setattr__(self, "direction", int(self.direction))

    @classmethod
    def of(cls, normal, offset, direction):
        """The section of this content, made once (building one validates and copies
        the normal, ~7 us; an orbit search asks for the same few sections many times)."""
        normal = np.asarray(normal, float)
        key = (normal.tobytes(), float(offset), int(direction))
        sec = _SECTIONS.get(key)
        if sec is None:
            sec = cls(normal, float(offset), int(direction))
            if len(_SECTIONS) > 256:
                _SECTIONS.clear()
            _SECTIONS[key] = sec
        return sec

    def value(self, x):
        """``normal . x - offset`` (x may be ``(n,)`` or ``(k, n)``)."""
        return np.asarray(x) @ self.normal - self.offset


_END_CODES = {kind: i for i, kind in enumerate(END_KINDS)}

#: ``(switching table structure, section rows) -> (I4, B2, ngs)`` of the packed guards
#: (:meth:`FilippovFlow._guard_meta`)
_GUARD_META = {}

#: the guard data of the compiled jobs that run no flow (statistics, Jacobians, peaks
#: read only the mode and loop data): empty arrays of the guard pack's types (writable,
#: as numba compiles another specialisation for read-only arrays)
_NO_GUARDS = (np.zeros((0, 2, 6, 0)), np.zeros((0, 3, 6)), np.zeros((0, 4, 6), dtype=np.int64),
              np.zeros((0, 2, 6), dtype=np.bool_), np.zeros(0, dtype=np.int64))
#: guard kind code (in the packed guards) -> name
_GUARD_KINDS = ("section", "diverged", "relay", "exit_up", "exit_dn")


def _section_key(section, limit):
    """Content key of the guards of ``(section, limit)`` (a return map makes a new
    :class:`Section` for every call, with the same content)."""
    if section is None:
        return (None, limit)
    return (section.normal.tobytes(), section.offset, section.direction, limit)


@dataclass(eq=False)
class Segment:
    """One stretch of motion in a single mode.

    Attributes
    ----------
    mode : int
        The mode code (:mod:`.switching`: ``+1`` low, ``-1`` high, ``2`` dead band,
        ``0`` / ``+-3`` sliding).
    t0, t1 : float
        Start and end times [s] (times of the system, from the start of ``advance``).
    x0, x1 : ndarray, shape (n,)
        States at ``t0`` and ``t1`` (``x1`` is exact: the flow of this mode from ``x0``).
    end : str
        Why the segment ended: ``"switch"``, ``"enter_sliding"``, ``"exit_sliding"``,
        ``"section"``, ``"end"`` (``t_end`` reached), ``"diverged"`` or ``"zeno"``.
    next_mode : int or None
        Mode after the event (``None`` when the run stops).
    section : Section or None
        The section that was hit, for ``end == "section"``.
    """

    mode: int
    t0: float
    t1: float
    x0: np.ndarray
    x1: np.ndarray
    end: str
    next_mode: int | None = None
    section: Section | None = field(default=None, repr=False)

    @property
    def duration_s(self) -> float:
        """``t1 - t0`` [s]."""
        return self.t1 - self.t0


class Run(namedtuple("Run", "modes t0s t1s X0 x_end end mode_after")):
    """A run of :meth:`FilippovFlow.run` as arrays: ``modes`` (int64 mode codes), start
    and end times ``t0s``, ``t1s`` [s] and start states ``X0`` (m, n) of its segments;
    the final state ``x_end``; ``end``, why it stopped (one of :data:`END_KINDS`); and
    ``mode_after``, the relay mode the motion goes on in (``None`` after "diverged" or
    "zeno")."""

    __slots__ = ()

    @classmethod
    def of_segments(cls, segs):
        """The :class:`Run` of a list of :class:`Segment` (the same numbers)."""
        last = segs[-1]
        after = last.mode if last.end in ("end", "section") else last.next_mode
        return cls(np.array([s.mode for s in segs], dtype=np.int64),
                   np.array([s.t0 for s in segs], dtype=float),
                   np.array([s.t1 for s in segs], dtype=float),
                   np.array([s.x0 for s in segs], dtype=float).reshape(len(segs), -1),
                   last.x1, last.end, after)


#: The end of a run (:meth:`FilippovFlow.end_state`): the state ``x``, the last
#: segment's ``mode``, the time ``t`` [s] and why it ended (one of :data:`END_KINDS`)
RunEnd = namedtuple("RunEnd", "x mode t end")


class FilippovFlow:
    """Exact Filippov flow of a relay loop (level modes + sliding), event by event.

    Parameters
    ----------
    system : RelaySystem or object accepted by :func:`as_relay_system`
        The loop ``x' = A x + B w``, ``y = C x``, ``w`` the relay output of ``e = R - y``.
    dt : float, optional
        Grid step [s] used to bracket events.  Default ``0.2 / rho``, ``rho`` the largest
        eigenvalue modulus of the mode matrices (see the module docstring for why no
        crossing is missed); for a nilpotent ``A`` the Frobenius norm replaces ``rho``.
    block_steps : int, default 32
        Grid steps evaluated per batched product.
    divergence_limit : float, optional
        Bound on ``|x[divergence_state]|`` (or ``|y|``); default the system's own
        ``divergence_limit``, else the loop's bound (module docstring) per ``advance``
        call.
    max_switches : int, default 200
        Zeno guard: more than this many mode changes within ``zeno_window_s`` -> ``"zeno"``.
    zeno_window_s : float, optional
        Window of the Zeno guard [s]; default ``dt``.

    Attributes
    ----------
    system : RelaySystem
    table : SwitchingTable
        The loop's modes and transitions (:mod:`.switching`).
    dt : float
        Grid step [s].
    can_slide : bool
        The loop has a sliding mode (``C B > 0`` and a threshold without hysteresis).
    sliding_matrix : ndarray
        ``(I - B C / (C B)) A`` (only meaningful when ``can_slide``).
    """

    def __init__(self, system, *, dt=None, block_steps=32, divergence_limit=None,
                 max_switches=200, zeno_window_s=None):
        sysm = as_relay_system(system)
        self.system = sysm
        A, B, C = sysm.A, sysm.B, sysm.C
        n = sysm.n_states
        self.n = n
        self.d = sysm.relay_height
        self.eps = sysm.hysteresis
        self.CB = float(C @ B)
        self.CA = np.asarray(C @ A)
        self.table = table = switching_table(sysm.relay, sysm.input, self.CB)
        self.can_slide = table.can_slide
        if self.can_slide:
            self.P = np.eye(n) - B[:, None] * C[None, :] / self.CB
            self.sliding_matrix = self.P @ A
        else:
            self.P = None
            self.sliding_matrix = np.full((n, n), np.nan)
        # the spectral radius of A (the level modes' matrix) sets the grid step and the
        # sampling of the orbit statistics: eigenvalues without eigenvectors (LAPACK
        # dgeev, ~5 us), not the system's eigendecomposition with its condition number
        # (~20 us), which a continuation's flows, one per parameter value, mostly never
        # use otherwise
        self._rho_A = float(np.abs(eigenvalues(A)).max())
        if dt is None:
            rho = self._rho_A
            if self.can_slide:
                rho = max(rho, float(np.abs(eigenvalues(self.sliding_matrix)).max()))
            if rho <= 1e-12 * max(1.0, float(np.linalg.norm(A))):
                rho = float(np.linalg.norm(A))     # nilpotent: guards are polynomials
            dt = 0.2 / rho if rho > 0 else 1.0
        dt = float(dt)
        if not (np.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be a positive number of seconds, got {dt!r} [s]")
        self.dt = dt
        self.K = int(block_steps)
        if self.K < 1:
            raise ValueError(f"block_steps must be >= 1, got {block_steps!r}")
        self._modes = self._build_modes(A, B, dt)
        self._codes = table.codes
        self._index = {c: i for i, c in enumerate(self._codes)}
        self._sliding_codes = frozenset(m.code for m in table.modes if m.sliding)
        self._wmax = max(abs(sysm.relay.high), abs(sysm.relay.low))
        self.divergence_limit = divergence_limit
        self.max_switches = int(max_switches)
        if self.max_switches < 1:
            raise ValueError(f"max_switches must be >= 1, got {max_switches!r}")
        self.zeno_window_s = float(zeno_window_s) if zeno_window_s is not None else dt
        if not (self.zeno_window_s > 0):
            raise ValueError(f"zeno_window_s must be > 0, got {zeno_window_s!r} [s]")
        self._pack = self._pack_modes()
        self._mode_data, _, self._loop_data = _packs.kernel_packs(
            self._pack, (), self._pack_loop())
        self._pack_cache = {}
        self._pack_bases = {}
        self._bound_consts = None
        self._peak_gain = None
        self._stat_rows = None

    def _build_modes(self, A, B, dt):
        """The :class:`~castor_tsypkin.relay.linear.LinearMode` of every mode code.

        A level ``-w`` of a level ``w`` already built is that mode mirrored (exact: the
        same maps up to sign, :meth:`LinearMode.mirrored`), which halves the set-up of a
        symmetric relay (the extended-precision step maps are its slowest part); the
        sliding modes share one (the same field on every surface)."""
        out = {}
        by_level = {}
        sliding = None
        for m in self.table.modes:
            if m.sliding:
                if sliding is None:
                    sliding = LinearMode(self.sliding_matrix, np.zeros(self.n), dt, self.K)
                out[m.code] = sliding
                continue
            w = m.level
            if w != 0 and -w in by_level:
                md = by_level[-w].mirrored()
            elif w == 0:
                md = LinearMode(A, np.zeros(self.n), dt, self.K)
            else:
                md = LinearMode(A, w * B, dt, self.K)
            by_level[w] = md
            out[m.code] = md
        return out

    def _pack_modes(self):
        """The mode data as stacked arrays for the compiled kernel, by mode index."""
        n1 = self.n + 1
        K = self.K
        mds = [self._modes[c] for c in self.table.codes]
        nm = len(mds)
        tays = [md.taylor for md in mds]
        tmax = max([t.shape[0] for t in tays if t is not None] + [1])
        stacks = np.zeros((nm, K + 1, n1, n1))
        taylors = np.zeros((nm, tmax, n1, n1))
        ntay = np.zeros(nm, dtype=np.int64)
        augs = np.zeros((nm, n1, n1))
        Ms = np.zeros((nm, self.n, self.n))
        bs = np.zeros((nm, self.n))
        for i, md in enumerate(mds):
            stacks[i] = md.stack
            augs[i] = md.aug
            Ms[i] = md.M
            bs[i] = md.b
            if tays[i] is not None:
                taylors[i, :tays[i].shape[0]] = tays[i]
                ntay[i] = tays[i].shape[0]
        # writable contiguous copies (numba compiles a separate version for read-only
        # arrays, and the system's arrays are frozen)
        self._CA_w = np.array(self.CA, dtype=float).reshape(-1)
        self._C_w = np.array(self.system.C, dtype=float).reshape(-1)
        self._B_w = np.array(self.system.B, dtype=float).reshape(-1)
        return _packs.ModePack(stacks, taylors, ntay, augs, Ms, bs, float(self.dt), int(K))

    def _pack_loop(self):
        """The loop constants and the switching table's per-mode data for the kernels."""
        tab = self.table
        nm = len(tab.modes)
        codes = np.array(tab.codes, dtype=np.int64)
        index_of = np.zeros(2 * _packs.CODE_OFFSET + 1, dtype=np.int64)
        for i, c in enumerate(tab.codes):
            index_of[c + _packs.CODE_OFFSET] = i
        lo = np.zeros(nm)
        hi = np.zeros(nm)
        sc = np.zeros(nm)
        isl = np.zeros(nm, dtype=np.bool_)
        for i, m in enumerate(tab.modes):
            if m.sliding:
                lo[i], hi[i] = tab.slide_interval(m)
                sc[i] = m.surface
                isl[i] = True
        return _packs.LoopPack(np.array([self._CA_w, self._C_w, self._B_w]),
                               self.CB if self.CB != 0 else 1.0, self.max_switches,
                               self.zeno_window_s, codes, index_of, np.array([lo, hi, sc]),
                               isl)

    def _guard_meta(self, n_sec):
        """``(I4, B2, ngs)`` of the packed guards with ``n_sec`` section rows (see
        :meth:`_pack_guards_build`, which copies them): the kinds, priorities, mode
        after each row and sliding mode entered (``I4``), the must-stay-positive and
        section flags (``B2``) and the rows per mode (``ngs``).  They depend only on the
        switching table's
        :attr:`~castor_tsypkin.relay.switching.SwitchingTable.structure`, so they are
        built once per process for each ``(structure, n_sec)``: a continuation builds a
        flow at every step."""
        key = (self.table.structure, n_sec)
        meta = _GUARD_META.get(key)
        if meta is not None:
            return meta
        tab = self.table
        nm = len(tab.modes)
        I4 = np.zeros((nm, 4, 6), dtype=np.int64)
        kinds, prios, targets, slides = I4[:, 0], I4[:, 1], I4[:, 2], I4[:, 3]   # views
        slides[:] = -1
        B2 = np.zeros((nm, 2, 6), dtype=np.bool_)
        poss, secs = B2[:, 0], B2[:, 1]
        ngs = np.zeros(nm, dtype=np.int64)
        nh = n_sec + 2
        idx = self._index
        for i, m in enumerate(tab.modes):
            if m.sliding:
                tail = (3, 4)
                tg = (idx[m.above], idx[m.below])
                sl = (-1, -1)
            else:
                gs = tab.guards[m.code]
                tail = (2,) * len(gs)
                tg = tuple(idx[g.target] for g in gs)
                sl = tuple(-1 if g.slide is None else idx[g.slide] for g in gs)
            g = nh + len(tail)
            ngs[i] = g
            kinds[i, :g] = [0] * n_sec + [1, 1] + list(tail)
            prios[i, :g] = [0] * n_sec + [1, 1] + [2] * len(tail)
            poss[i, :g] = [False] * n_sec + [True] * (2 + len(tail))
            targets[i, :n_sec] = i
            targets[i, nh:g] = tg
            slides[i, nh:g] = sl
        secs[:, :n_sec] = True
        meta = (I4, B2, ngs)
        for a in meta:
            a.setflags(write=False)
        _GUARD_META[key] = meta
        return meta

    def _pack_guards(self, section, limit):
        """The guards of every mode for ``(section, limit)`` as stacked arrays (cached).

        A section's offset enters only the constants ``k`` of its own rows
        (``k = -sgn offset`` for the row ``sgn normal``), so the arrays are built once per
        (normal, direction, limit) and the offset is patched in: a return-map search
        makes a new section level for nearly every call.
        """
        key = _section_key(section, limit)
        cache = self._pack_cache
        hit = cache.get(key)
        if hit is not None:
            return hit
        out, sec_sign = self._pack_guards_base(section, limit)
        offset = 0.0 if section is None else section.offset
        if offset != 0.0:
            F3 = out[1].copy()
            F3[:, 0] = out[1][:, 0] - sec_sign * offset
            out = (out[0], F3) + out[2:]
        if len(cache) > 64:
            cache.clear()
        cache[key] = out
        return out

    def _pack_guards_base(self, section, limit):
        """``(guards, sec_sign)``: the packed guards of ``section`` moved to offset 0 (its
        normal and direction) and the sign of each section row, with which
        :meth:`_pack_guards` patches an offset in (``k - sec_sign offset``); cached."""
        key = _section_key(section, limit)
        base_key = key if section is None else (key[0], key[2], key[3])
        bases = self._pack_bases
        base = bases.get(base_key)
        other = (bases.get((key[0], -key[2], key[3]))
                 if section is not None and section.direction != 0 else None)
        if base is None and other is not None:
            # the same section crossed the other way: its one section row negated, which
            # is exact (so are its products with M and b, whose zeros stay +0 as BLAS
            # makes them), the other rows the same
            (G2, F3, *rest), sec_sign = other
            secs = rest[1][:, 1]
            G2, F3, sec_sign = G2.copy(), F3.copy(), sec_sign.copy()
            Gs, Gds, ks, kds = G2[:, 0], G2[:, 1], F3[:, 0], F3[:, 1]   # views
            for arr in (Gs, ks, sec_sign):
                arr[secs] = -arr[secs]
            for arr in (Gds, kds):
                arr[secs] = 0.0 - arr[secs]
            base = ((G2, F3, *rest), sec_sign)
            bases[base_key] = base
        if base is None:
            zero = None if section is None else Section(section.normal, 0.0, section.direction)
            base = self._pack_guards_build(zero, limit)
            if len(bases) > 64:
                bases.clear()
            bases[base_key] = base
        return base

    def _pack_guards_build(self, section, limit):
        """The stacked guard arrays of every mode, and the sign of each section row.

        The rows before a mode's own (the section's, one per direction crossed, then the
        divergence pair) are the same for every mode and written once; the kinds,
        priorities, flags and transitions depend only on the number of section rows and
        on the switching table (:meth:`_guard_meta`).  A level mode's own rows are its
        thresholds ``s C x + k`` (:class:`~castor_tsypkin.relay.switching.Guard`); a
        sliding mode's are its exits ``-C A x - C B w_a`` and ``C A x + C B w_b``.  The
        numpy oracle (``NumpyFlow._build_guards`` in ``tests/oracles/numpy_flow.py``)
        builds the same rows from the relay's rules: equal bit for bit (tested)."""
        n = self.n
        ngmax = 6
        tab = self.table
        nm = len(tab.modes)
        C = np.asarray(self.system.C, dtype=float)
        ds = self.system.divergence_state
        if ds is None:
            e = np.array(C, dtype=float)
        else:
            e = np.zeros(n)
            e[int(ds)] = 1.0
        sec_rows, sec_k, sec_s = [], [], []
        if section is not None:
            nrm = section.normal
            if nrm.shape != (n,):
                raise ValueError(f"section normal must have length {n}, got {nrm.shape[0]}")
            for sgn in ((-1, 1) if section.direction == 0 else (-section.direction,)):
                # guard sgn*(s) ... crossing from > 0 to < 0; direction +1 -> guard = -s
                row = sgn * nrm
                sec_rows.append(row)
                sec_k.append(-sgn * section.offset)
                sec_s.append(1.0 if np.dot(row, nrm) > 0 else -1.0)
        ns = len(sec_rows)
        nh = ns + 2
        I4, B2, ngs = (a.copy() for a in self._guard_meta(ns))
        # the five arrays of the kernels (.packs.GuardPack), filled through views: every
        # array a kernel takes costs a reference-count pair per call
        G2 = np.zeros((nm, 2, ngmax, n))
        F3 = np.zeros((nm, 3, ngmax))
        Gs, Gds = G2[:, 0], G2[:, 1]
        ks, kds, absGs = F3[:, 0], F3[:, 1], F3[:, 2]
        sec_sign = np.zeros((nm, ngmax))
        head = Gs[0, :nh]
        if ns:
            head[:ns] = sec_rows
            ks[0, :ns] = sec_k
            sec_sign[:, :ns] = sec_s
        head[ns] = -1.0 * e
        head[ns + 1] = 1.0 * e
        ks[0, ns:nh] = limit
        for i, m in enumerate(tab.modes):
            md = self._modes[m.code]
            if i:
                Gs[i, :nh] = head
                ks[i, :nh] = ks[0, :nh]
            if m.sliding:
                # w_eq -> w_a: leave into the level above (exit_up); -> w_b: below
                wa = tab.mode(m.above).level
                wb = tab.mode(m.below).level
                Gs[i, nh] = -self.CA
                ks[i, nh] = 0.0 - self.CB * wa
                Gs[i, nh + 1] = self.CA
                ks[i, nh + 1] = self.CB * wb
            else:
                for j, gd in enumerate(tab.guards[m.code]):
                    Gs[i, nh + j] = gd.sign * C
                    ks[i, nh + j] = gd.const
            g = int(ngs[i])
            G = Gs[i, :g]
            Gds[i, :g] = G @ md.M
            kds[i, :g] = G @ md.b
            absGs[i, :g] = np.abs(G).sum(axis=1)
        return (G2, F3, I4, B2, ngs), sec_sign

    def kernel_packs(self, section, limit):
        """The mode, guard and loop data of the compiled kernels for runs that stop at
        ``section`` (``None``: none) with the divergence limit ``limit``: the plain
        tuples of :func:`castor_tsypkin.relay._numba.packs.kernel_packs` (for the return
        map, :mod:`.returnmap`)."""
        return self._mode_data, self._pack_guards(section, limit), self._loop_data

    def _no_section_packs(self):
        """The kernel packs for the jobs that run no flow (statistics, Jacobians, peaks:
        only the mode and loop data count)."""
        return self._mode_data, _NO_GUARDS, self._loop_data

    def _run_compiled(self, x, mode, t_end, section, limit, max_events):
        """The arrays of one compiled ``advance`` loop; a mode inconsistent with ``x``
        raises the numpy kernel's ``ValueError``."""
        out = _driver.advance_compiled(x, mode, t_end, self.kernel_packs(section, limit),
                                       max_events)
        if out[6][-1] == _packs.END_INCONSISTENT:
            raise self.inconsistent_mode(int(out[1][-1]), section, limit, out[8], out[9])
        return out

    def inconsistent_mode(self, mode, section, limit, bad_i, bad_v):
        """The ``ValueError`` for a start in ``mode`` whose guard ``bad_i`` (for
        ``(section, limit)``) is ``bad_v < 0``: the mode cannot hold at that state."""
        kinds = self._pack_guards(section, limit)[2][self._index[mode], 0]
        kinds = [_GUARD_KINDS[int(k)] for k in kinds]
        return ValueError(f"mode {mode:+d} is inconsistent with the state: guard "
                          f"{kinds[bad_i]} = {bad_v:.3g} < 0 (use initial_mode(x))")

    def run(self, x0, mode, t_end, max_events=None) -> Run:
        """:meth:`advance` without a section, as a :class:`Run` of arrays (the
        :class:`Segment` objects are never built: a settling run is read only for its
        end and the peak of ``y``).  Same checks and errors."""
        x, mode, t_end, limit = self._start(x0, mode, t_end, None)
        _, modes, t0s, t1s, X0, X1, ends, nexts, _, _ = self._run_compiled(
            x, mode, t_end, None, limit, max_events)
        end = END_KINDS[int(ends[-1])]
        if end in ("end", "section"):
            after = int(modes[-1])
        elif end in EVENT_KINDS:
            after = int(nexts[-1])
        else:
            after = None
        return Run(modes, t0s, t1s, X0, X1[-1], end, after)

    def end_state(self, x, mode, t_end, section=None) -> RunEnd:
        """The end of :meth:`advance` without building the segments (for return-map
        iterations): :class:`RunEnd` ``(x, mode, t, end)``.  ``x`` must be a finite
        state of length ``n`` (not checked: this is the inner loop of the orbit
        searches); ``end`` is one of :data:`END_KINDS`, ``mode`` the last segment's."""
        x = np.asarray(x, dtype=float)
        limit = self._limit(x)
        x1, m1, t1, end, bad_i, bad_v = _driver.end_of_run_compiled(
            x, mode, t_end, self.kernel_packs(section, limit))
        if end == _packs.END_INCONSISTENT:
            raise self.inconsistent_mode(int(m1), section, limit, bad_i, bad_v)
        return RunEnd(x1, int(m1), float(t1), END_KINDS[int(end)])

    @staticmethod
    def segments_from(arrays, section):
        """:class:`Segment` objects from the arrays ``(n, modes, t0s, t1s, X0, X1, ends,
        nexts, ...)`` of the compiled ``advance`` loop, ``section`` the one it stopped
        at."""
        _, modes, t0s, t1s, X0, X1, ends, nexts = arrays[:8]
        segments = []
        sec_kinds = EVENT_KINDS + ("section",)
        for i, (m, t0, t1, e, nx) in enumerate(zip(modes.tolist(), t0s.tolist(), t1s.tolist(),
                                                   ends.tolist(), nexts.tolist())):
            end = END_KINDS[e]
            segments.append(Segment(m, t0, t1, X0[i], X1[i], end,
                                    nx if end in sec_kinds else None,
                                    section if end == "section" else None))
        return segments

    # ------------------------------------------------------------------ the modes
    @property
    def modes(self) -> tuple:
        """The mode codes of this loop (:mod:`.switching`)."""
        return self._codes

    def is_sliding(self, mode) -> bool:
        """Whether ``mode`` is a sliding mode."""
        return mode in self._sliding_codes

    @property
    def symmetric(self) -> bool:
        """The loop is symmetric under ``x -> -x`` (symmetric relay levels, no input):
        the mirror image of a motion is a motion (:meth:`mirror`)."""
        return self.table.mirror is not None

    def mirror(self, mode) -> int:
        """The mode of the mirror image ``x -> -x`` of a motion in ``mode`` (low and high
        swap; ``ValueError`` for a loop that is not symmetric)."""
        if self.table.mirror is None:
            raise ValueError("the loop has no mirror symmetry x -> -x (asymmetric relay "
                             "levels or a constant input)")
        return self.table.mirror[mode]

    def _mode(self, mode) -> LinearMode:
        try:
            return self._modes[int(mode)]
        except (KeyError, TypeError, ValueError):
            if mode == 0:
                raise ValueError("sliding mode 0 is impossible for this loop (needs C B > 0 "
                                 "and no hysteresis)") from None
            raise ValueError(f"mode must be one of {', '.join(f'{c:+d}' for c in self._codes)} "
                             f"for this loop, got {mode!r}") from None

    def linear_mode(self, mode) -> LinearMode:
        """The exact flow of ``mode``: its
        :class:`~castor_tsypkin.relay.linear.LinearMode` (field ``x' = M x + b``,
        augmented matrix, step maps)."""
        return self._mode(mode)

    def vector_field(self, mode, x):
        """State velocity ``x'`` in ``mode`` (``x`` of shape ``(n,)`` or ``(k, n)``)."""
        return self._mode(mode).field(x)

    def flow(self, mode, x0, t):
        """Exact state ``x(t)`` of ``mode`` started at ``x0`` (``t`` scalar or 1-D array, s).

        Returns shape ``(n,)`` for scalar ``t``, ``(len(t), n)`` for an array.  Uniformly
        spaced arrays use powers of one exponential (error growth ~ count * eps).
        """
        return self._mode(mode).flow(x0, t)

    def initial_mode(self, x) -> int:
        """Mode a motion starting at ``x`` is in
        (:meth:`~castor_tsypkin.relay.switching.SwitchingTable.initial_mode`).

        Classical loop: ``sign(y)`` off the surface.  On ``y = 0``: with hysteresis
        ``+1``; otherwise sliding (0) if (32) holds, ``|C A x| < d C B``, else the side
        both fields point to (``C A x >= d C B`` -> ``+1``).  When ``C B <= 0`` the side
        of ``sign(C A x)`` (``+1`` if zero).
        """
        x = np.asarray(x, dtype=float)
        y = float(self.system.C @ x)
        return self.table.initial_mode(y, float(self.CA @ x))

    # ------------------------------------------------------------------ guards
    def divergence_bound(self, x0) -> float:
        """The divergence limit of a run from ``x0``: the flow's ``divergence_limit``,
        else the system's, else the loop's own bound (module docstring)."""
        return self._limit(x0)

    def _limit(self, x0):
        lim = self.divergence_limit
        if lim is None:
            lim = self.system.divergence_limit
        if lim is None:
            lim = self._default_limit(x0)
        return float(lim)

    def _default_limit(self, x0):
        """The generic divergence limit (no limit of the system's own): on ``y``,
        :data:`~castor_tsypkin.relay.bounds.BOUND_MARGIN` times the bound
        ``d ||g||_1 + sup_t ||C e^{At}|| ||x0||`` of every motion when ``A`` is Hurwitz
        (:func:`~castor_tsypkin.relay.bounds.output_bound`; ``d`` the largest ``|w|``);
        otherwise ``1e6 max(1, |x0|_inf, d max|G(j omega)|)``."""
        x0 = np.asarray(x0, dtype=float)
        consts = self._bound_consts
        if consts is None:
            from .bounds import output_bound

            sysm = self.system
            if sysm.divergence_state is None:
                consts = output_bound(sysm.A, sysm.B, sysm.C)
            else:
                consts = (math.inf, math.inf)
            self._bound_consts = consts
        l1, kap = consts
        if math.isfinite(l1) and math.isfinite(kap):
            from .bounds import BOUND_MARGIN

            lim = BOUND_MARGIN * (self._wmax * l1 + kap * float(np.linalg.norm(x0)))
            if math.isfinite(lim) and lim > 0:
                return lim
        peak = self._peak_gain
        if peak is None:
            from .bounds import frequency_peak

            sysm = self.system
            peak = self._peak_gain = (frequency_peak(sysm.A, sysm.B, sysm.C)
                                      if sysm.divergence_state is None else 0.0)
        return 1e6 * max(1.0, float(np.abs(x0).max()), self._wmax * peak)

    # ------------------------------------------------------------------ advance
    def advance(self, x0, mode, t_end, section=None, max_events=None):
        """Integrate from ``t = 0`` to ``t_end`` (or the first section hit).

        Parameters
        ----------
        x0 : (n,) array_like
            Initial state.
        mode : int
            Initial mode (a code of :attr:`modes`); use :meth:`initial_mode` when unsure.
        t_end : float
            Final time [s], ``>= 0``.
        section : Section, optional
            Stop at the first crossing of this section after ``t = 0``.
        max_events : int, optional
            Stop after this many mode changes.

        Returns
        -------
        list of Segment
            Consecutive segments; the last one's ``end`` says why the run stopped.

        Raises
        ------
        ValueError
            For a bad state, time or a mode inconsistent with ``x0`` (for example mode
            ``+1`` with ``y`` clearly below ``-eps``).
        """
        x, mode, t_end, limit = self._start(x0, mode, t_end, section)
        _, modes, t0s, t1s, X0, X1, ends, nexts, _, _ = self._run_compiled(
            x, mode, t_end, section, limit, max_events)
        return self.segments_from((None, modes, t0s, t1s, X0, X1, ends, nexts), section)

    def _start(self, x0, mode, t_end, section):
        """The checked start of :meth:`advance`: ``(x, mode, t_end, limit)``."""
        x = np.array(x0, dtype=float).reshape(-1)
        if x.shape != (self.n,):
            raise ValueError(f"x0 must have {self.n} entries, got {x.size}")
        if not np.isfinite(x).all():
            raise ValueError(f"x0 must be finite, got {x.tolist()}")
        t_end = float(t_end)
        if not (t_end >= 0 and np.isfinite(t_end)):
            raise ValueError(f"t_end must be a finite time >= 0, got {t_end!r} [s]")
        if section is not None and not isinstance(section, Section):
            raise TypeError(f"section must be a Section, got {type(section).__name__}")
        mode = int(mode)
        self._mode(mode)
        return x, mode, t_end, self._limit(x)

    def _local_state(self, md, xa, s):
        """Augmented state at local time ``s`` (:meth:`.linear.LinearMode.local_state`)."""
        return md.local_state(xa, s)

    # ------------------------------------------------------------------ along a run
    def peak_output(self, run, t_from, sign=1.0):
        """The largest ``sign * y`` at three interior points (a quarter, half and three
        quarters) of every segment of ``run`` (a :class:`Run` or a list of segments)
        ending after ``t_from`` [s]; ``-inf`` if none (``sign = -1``: minus the
        smallest ``y``)."""
        run = Run.of_segments(run) if isinstance(run, list) else run
        late = run.t1s > t_from
        if not late.any():
            return -np.inf
        idx = np.array([self._index[m] for m in run.modes[late].tolist()], dtype=np.int64)
        row = self._C_w if sign == 1.0 else float(sign) * self._C_w
        return _driver.peak_y_compiled(idx, (run.t1s - run.t0s)[late], run.X0[late],
                                       self._no_section_packs(), row)

    def sliding_time(self, segments) -> float:
        """The time [s] the ``segments`` spend sliding."""
        return sum(s.t1 - s.t0 for s in segments if s.mode in self._sliding_codes)

    def orbit_statistics(self, segments) -> dict:
        """Period, sliding share, exact extremes and exact time averages over
        ``segments``.

        Extremes: every state and ``y`` is sampled on a grid of 0.1 rad of the fastest
        mode per step; every step where its derivative changes sign holds a stationary
        point, which is refined by Newton on the exact flow; the extremes are the
        largest and smallest of the samples and the refined values.  Time averages are
        exact: over each sample step, ``int_0^h x dt`` follows from the mode's Taylor
        terms; where a mode has none (a large balanced norm), it is read off one
        exponential of the doubly augmented matrix ``[[M_aug, I], [0, 0]] tau``.  All of
        it runs in the compiled :func:`castor_tsypkin.relay._numba.driver.stats_compiled`.

        Returns
        -------
        dict
            ``period_s``, ``sliding_percent``, ``state_max``, ``state_min``,
            ``state_mean``, ``output_max``, ``output_min``, ``output_mean``.
        """
        rs = self.system
        n = self.n
        if self._stat_rows is None:
            # the fastest mode's rate and the rows sampled (states, then y)
            self._stat_rows = (self._rho_A,
                               np.vstack([np.eye(n), rs.C[None, :]]))
        rho, rows = self._stat_rows
        T = sum(s.t1 - s.t0 for s in segments)
        slide = self.sliding_time(segments)
        idx = np.array([self._index[s.mode] for s in segments], dtype=np.int64)
        taus = np.array([s.t1 - s.t0 for s in segments])
        x0s = np.array([s.x0 for s in segments], dtype=float).reshape(len(segments), n)
        best_max, best_min, integral = _driver.stats_compiled(
            idx, taus, x0s, self._no_section_packs(), rows, rho)
        mean = integral / T
        return dict(period_s=T, sliding_percent=100.0 * slide / T, state_max=best_max[:n],
                    state_min=best_min[:n], state_mean=mean,
                    output_max=float(best_max[n]), output_min=float(best_min[n]),
                    output_mean=float(rs.C @ mean))

    # ------------------------------------------------------------------ Jacobians
    def saltation(self, mode_before, mode_after, x, event):
        """Saltation matrix ``S = I + (f_after - f_before) grad_g^T / (grad_g^T f_before)``.

        Parameters
        ----------
        mode_before, mode_after : int
            Modes on either side of the event.
        x : (n,) array_like
            State at the event.
        event : str or Section
            ``"switch"`` / ``"enter_sliding"`` (a relay threshold, ``grad g = C^T``),
            ``"exit_sliding"`` (``grad g = (C A)^T``) or a :class:`Section` (``grad g``
            = its normal; the mode does not change, so ``S = I``; the Poincaré
            projection is :meth:`section_projection`).

        Notes
        -----
        Entering sliding gives ``S = I - B C/(C B)`` (the projection onto the surface
        along ``B``); leaving it gives ``S = I`` because the fields agree at the exit.
        """
        x = np.asarray(x, dtype=float)
        fb = self.vector_field(mode_before, x)
        fa = self.vector_field(mode_after, x)
        if isinstance(event, Section):
            grad = event.normal
        elif event in ("switch", "enter_sliding"):
            grad = np.asarray(self.system.C, dtype=float)
        elif event == "exit_sliding":
            grad = self.CA
        else:
            raise ValueError(f"saltation: unknown event {event!r}")
        den = float(grad @ fb)
        if den == 0:
            raise ValueError("saltation: the motion is tangent to the event surface")
        return np.eye(self.n) + np.outer(fa - fb, grad) / den

    def section_projection(self, mode, x, section):
        """``I - f n^T / (n^T f)``: derivative of the state at the section hit."""
        f = self.vector_field(mode, x)
        nrm = section.normal
        den = float(nrm @ f)
        if den == 0:
            raise ValueError("section_projection: the motion is tangent to the section")
        return np.eye(self.n) - np.outer(f, nrm) / den

    def _segment_jacobian_compiled(self, segments):
        idx = self._index
        codes = _END_CODES
        last = segments[-1]
        sec = last.section if last.end == "section" else None
        normal = sec.normal if sec is not None else np.zeros(self.n)
        mis = np.array([idx[s.mode] for s in segments], dtype=np.int64)
        nmis = np.array([idx[s.next_mode] if s.next_mode is not None else 0
                         for s in segments], dtype=np.int64)
        ends = np.array([codes[s.end] if (s.end != "section" or s.section is not None)
                         else _packs.END_END for s in segments], dtype=np.int64)
        taus = np.array([s.t1 - s.t0 for s in segments])
        x1s = np.array([s.x1 for s in segments], dtype=float)
        J, status = _driver.seg_jacobian_compiled(
            mis, taus, x1s, ends, nmis, normal, self.is_sliding(segments[0].mode),
            self.P if self.P is not None else np.eye(self.n), self._no_section_packs())
        if status:
            raise ValueError("segment_jacobian: the motion is tangent to an event surface")
        return J

    def transition_matrix(self, mode, t):
        """``e^{A_m t}`` of ``mode`` (the state part of the augmented exponential)."""
        return self._mode(mode).phi(float(t))[: self.n, : self.n]

    def segment_jacobian(self, segments):
        """Jacobian ``d x_end / d x0`` of one :meth:`advance` call.

        ``J = Pi_end . S_k e^{A_k tau_k} ... S_1 e^{A_1 tau_1} [P]`` where ``S_i`` are the
        saltation matrices of the events between segments and ``Pi_end`` the section
        projection when the run ends on a section.  When the run *starts* in sliding the
        projection ``P = I - B C/(C B)`` comes first: a perturbation off the surface reaches
        it at once (to first order) and slides on.  At a start exactly on the switching
        surface in a level mode the result is the derivative for perturbations that
        keep that mode (exact for perturbations within the surface).
        """
        if not segments:
            return np.eye(self.n)
        return self._segment_jacobian_compiled(segments)

