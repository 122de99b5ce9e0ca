"""Branch switching at a period doubling: the orbit of twice the period.

At a period doubling of a periodic orbit (a multiplier of its full-period return map
``P`` through -1) an orbit of twice the period is born: a fixed point of ``P o P`` that
is not a fixed point of ``P``.  :class:`DoubledSolver` is the solver of
:mod:`~castor_tsypkin.relay.continuation` for such an orbit: the return map of ``loops`` passes of the
full-period map (two for the orbit born at a period doubling of a one-loop orbit, four
at the next doubling), its Jacobian the product of the exact Jacobians (saltation
matrices included) of the passes, Newton at fixed parameter in Python on it.

:func:`switch_period_doubling` starts the new branch at a located period doubling: from
the orbit there, displaced along the critical eigenvector (the one of -1) and corrected
on the hyperplane orthogonal to it, as the asymmetric pair is started at a pitchfork.
The point found is kept only if it is a genuine orbit of twice the period: its state
after one pass differs from its start (the test value ``"gap"``).

A Neimark-Sacker point is located and reported but no branch starts there: the object
born is an invariant torus (quasi-periodic motion), which is not a periodic orbit and
cannot be followed by this continuation (:func:`torus_note`).
"""
from __future__ import annotations

import numpy as np

from .continuation import ContinuationFailure, OrbitSolver, critical_direction, leave_along
from .returnmap import NEWTON_RTOL, ReturnMap

__all__ = ["DoubledSolver", "switch_period_doubling", "torus_note", "MAX_LOOPS"]

#: the doubled orbits followed: up to four passes of the one-loop map (the first two
#: doublings of a cascade); beyond, the period doubling is reported with a note
MAX_LOOPS = 4

#: a one-pass gap at most this (relative) is the orbit it doubles, run twice: far above
#: the 1e-12 the Newton solves to, far below the gap of a doubled orbit a step away from
#: its period doubling (the gap grows as the square root of the distance)
_COLLAPSED_GAP = 1e-6


class DoubledSolver(OrbitSolver):
    """An orbit of ``loops`` passes of the full-period return map of the section
    ``C x = level`` (an asymmetric solver of :mod:`~castor_tsypkin.relay.continuation` on ``P^loops``).

    Parameters
    ----------
    fam : continuation._Family
    level, mode : float, int
        Section level and the relay mode there (those of the orbit it doubles).
    period : float
        Period of the new orbit [s] (``loops`` times the one-pass period).
    loops : int
        Passes of the one-loop map per period.
    """

    kind = "doubled_orbit"

    def __init__(self, fam, level, mode, period, loops=2):
        super().__init__(fam, False, level, mode, period)
        self.kind = "doubled_orbit"
        self.loops = int(loops)

    def _passes(self, flow, rs, x):
        """The states after each pass and ``(J, segments)`` of the composed map."""
        J = np.eye(rs.n_states)
        segs, xs = [], [np.asarray(x, float)]
        t_pass = 4.0 * self.period / self.loops
        for _ in range(self.loops):
            Px, Jk, sk = ReturnMap(flow, self.level, t_pass).jacobian(xs[-1], self.mode)
            J = Jk @ J
            segs.extend(sk)
            xs.append(Px)
        return xs, J, segs

    def return_map(self, flow, rs, x):
        xs, J, segs = self._passes(flow, rs, x)
        return xs[-1], J, segs

    def solve(self, flow, rs, u):
        """Newton at fixed ``p`` on ``P^loops(x) = x``, ``C x = level``, to the relative
        tolerance of the compiled one-loop Newton (:data:`.returnmap.NEWTON_RTOL`)."""
        C = rs.C
        cc = float(C @ C)
        n = rs.n_states
        Pi = np.eye(n) - np.outer(C, C) / cc
        x = np.asarray(u, float)
        x = x + C * ((self.level - float(C @ x)) / cc)
        for it in range(1, 31):
            Px, J, segs = self.return_map(flow, rs, x)
            r = Px - x
            res = float(np.abs(r).max()) / max(float(np.abs(x).max()), 1e-300)
            if res <= NEWTON_RTOL:
                return x, J, segs, it, res
            G = np.concatenate([r, [float(C @ x) - self.level]])
            Gu = np.vstack([(J - np.eye(n)) @ Pi, C[None, :]])
            dx, *_ = np.linalg.lstsq(Gu, -G, rcond=None)
            if not np.all(np.isfinite(dx)):
                break
            x = x + dx
            x = x + C * ((self.level - float(C @ x)) / cc)
        raise ContinuationFailure(f"Newton on the orbit of {self.loops} passes did not converge")

    def more_tests(self, flow, rs, x):
        """``"gap"``: how far the state after one pass is from the start, relative to
        the orbit's size (zero on the orbit it doubles)."""
        xs, _, _ = self._passes(flow, rs, x)
        return {"gap": float(np.abs(xs[1] - xs[0]).max())
                / max(float(np.abs(xs[0]).max()), 1e-300)}

    def collapsed(self, point):
        """A point whose one-pass gap is at the Newton tolerance is the orbit it doubles,
        run twice, not an orbit of twice the period: the branch ends before it."""
        if point.tests.get("gap", 1.0) <= _COLLAPSED_GAP:
            return "reached the orbit it doubles (period doubling)"
        return ""

    def merged(self, point, last):
        """Never: the branch ends where a step collapses onto the orbit it doubles
        (:meth:`collapsed`, after the step has been halved down to the tracer's
        smallest), i.e. at its period doubling."""
        return ""


def _full_map_jacobian(solver, flow, rs, x):
    """Jacobian of the full-period map of ``solver``'s orbit at ``x`` (the half-period
    map with the symmetry applied twice for a symmetric orbit)."""
    _, J, _ = solver.return_map(flow, rs, x)
    return J @ J if solver.symmetric else J


def switch_period_doubling(at, solver, fam, add_branch, on_branch, notes, i):
    """Start and trace the orbit of twice the period born at the period doubling ``at``
    on branch ``i`` (traced with ``solver``); a note where it cannot be started.

    The new branch leaves ``at`` along the critical eigenvector of the full-period map
    (:func:`~castor_tsypkin.relay.continuation.critical_direction`), at 0.3 % then 3 %
    of the orbit size, both ways, and is accepted when one pass does not close it.

    Parameters
    ----------
    at : BranchPoint
        The period-doubling point.
    solver : OrbitSolver
        The solver of its branch (a Tsypkin cycle's solver starts nothing).
    fam : _Family
        The parameter family.
    add_branch : callable
        ``add_branch(solver, seed, origin)`` traces a new branch and returns its index.
    on_branch : callable
        ``on_branch(kind, point)``: whether the point lies on a branch already traced.
    notes : list of str
        The continuation's notes; appended to.
    i : int
        Index of the branch of ``at``.

    Returns
    -------
    int or None
        Index of the new branch (``None`` if none was started).
    """
    if not isinstance(solver, OrbitSolver):
        notes.append(f"period doubling on branch [{i}] at {at.value:.8g}: the doubled "
                     "orbit of a Tsypkin cycle is not started (no return-map solver)")
        return None
    loops = 2 * (solver.loops if isinstance(solver, DoubledSolver) else 1)
    if loops > MAX_LOOPS:
        notes.append(f"period doubling on branch [{i}] at {at.value:.8g}: an orbit of "
                     f"{loops} passes is not followed (at most {MAX_LOOPS})")
        return None
    rs, flow = fam.system(at.value), fam.flow(at.value)
    x = np.asarray(at.u, float)
    try:
        J = _full_map_jacobian(solver, flow, rs, x)
    except (ContinuationFailure, RuntimeError, ValueError, np.linalg.LinAlgError) as exc:
        notes.append(f"period doubling on branch [{i}] at {at.value:.8g}: {exc}")
        return None
    v = critical_direction(J, rs.C)
    # a doubled symmetric orbit is followed on the full-period map, whose passes are
    # the symmetric orbit's periods
    new = DoubledSolver(fam, at.level, at.mode, 2.0 * at.period_s,
                        loops=loops if not solver.symmetric else 2)
    scale = max(float(np.abs(x).max()), 1e-300)
    for amp in (3e-3, 3e-2):
        for sgn in (1.0, -1.0):
            pt = leave_along(new, fam.span, x, at.value, sgn * v, amp, scale)
            if pt is None:
                continue
            # a genuine orbit of twice the period: one pass does not close it
            if pt.tests["gap"] > _COLLAPSED_GAP:
                if on_branch(new.kind, pt):
                    return None
                return add_branch(new, pt, f"period doubling of branch [{i}]")
    notes.append(f"period doubling on branch [{i}] at {at.value:.8g}: no orbit of twice "
                 "the period found along the critical eigenvector")
    return None


def torus_note(at, i):
    """The note for a Neimark-Sacker point ``at`` on branch ``i``.

    Parameters
    ----------
    at : BranchPoint
        The point (its ``value``).
    i : int
        Index of its branch.

    Returns
    -------
    str
    """
    return (f"Neimark-Sacker point on branch [{i}] at {at.value:.8g}: the object "
            "born there is an invariant torus (quasi-periodic motion), not a periodic "
            "orbit, so no branch is continued from it")
