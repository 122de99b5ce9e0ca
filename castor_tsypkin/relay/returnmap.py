r"""The exact Poincaré return map of a relay loop: the interface of the orbit searches.

A :class:`ReturnMap` is the map of a section ``n . x = level`` (``n = C`` by default,
so ``y = level``) crossed upwards, on the event-exact flow of
:class:`~castor_tsypkin.relay.filippov.FilippovFlow`:

* ``P(x, mode)`` (:meth:`ReturnMap.__call__`): where the motion from ``x`` in relay
  ``mode`` next crosses the section, in which mode, after how long;
* :meth:`ReturnMap.jacobian`: ``P`` with its exact Jacobian, the product of the mode
  exponentials, saltation matrices and the section projection along the segments
  (:meth:`~castor_tsypkin.relay.filippov.FilippovFlow.segment_jacobian`);
* :meth:`ReturnMap.newton`: Newton on ``P(x) = x`` on the section (compiled: the whole
  iteration is one kernel call);
* :meth:`ReturnMap.iterate`: the periods of a follow loop that need no decision, in one
  compiled call;
* :meth:`ReturnMap.statistics`: period, sliding share, exact extremes and means of an
  orbit's segments.

With ``half=True`` it is the half-period map of a loop with the mirror symmetry
``x -> -x`` (symmetric relay levels, no constant input): ``x -> -phi(x)``, ``phi`` the
flow to the mirror section ``n . x = -level`` crossed downwards, the relay mode mapped
by :meth:`~castor_tsypkin.relay.filippov.FilippovFlow.mirror`.  Its fixed points are the
symmetric orbits, and its Jacobian squared is the full-period one.

The orbit search (:mod:`.orbits`), the census, the continuation and the doubling reach
the flow through this object and the flow's public methods only.
"""
from __future__ import annotations

from collections import namedtuple

import numpy as np

from ._numba import driver as _driver
from ._numba import maps as _maps
from .filippov import END_KINDS, FilippovFlow, Section

__all__ = ["ReturnMap", "Return", "FixedPoint", "OrbitFailure", "NEWTON_RTOL",
           "FOLLOW_DECIDE", "FOLLOW_FAIL", "FOLLOW_INCONSISTENT", "FOLLOW_CAP"]

#: Newton stops when the fixed-point residual is below this times the orbit's size
NEWTON_RTOL = 1e-12

#: why :meth:`ReturnMap.iterate` returned: a period needs a decision; the motion did not
#: return to the section; the start mode is inconsistent with the state; the time
#: budget is spent
FOLLOW_DECIDE, FOLLOW_FAIL, FOLLOW_INCONSISTENT, FOLLOW_CAP = (
    _maps.FOLLOW_DECIDE, _maps.FOLLOW_FAIL, _maps.FOLLOW_INCONSISTENT, _maps.FOLLOW_CAP)

#: One return: the image state ``x``, its relay ``mode`` and the time ``t`` [s] it took
Return = namedtuple("Return", "x mode t")
#: A fixed point of the map: the state ``x``, the map's Jacobian there, the segments of
#: one pass, the Newton ``iterations`` and the final relative ``residual``
FixedPoint = namedtuple("FixedPoint", "x jacobian segments iterations residual")


class OrbitFailure(RuntimeError):
    """The motion does not return to the section, the map changes the relay mode, or
    Newton on the map fails.

    Parameters
    ----------
    *args
        The message, as for any exception.
    """


class ReturnMap:
    """The exact return map of the section ``normal @ x = level`` crossed upwards.

    Parameters
    ----------
    flow : FilippovFlow
        The loop's event-exact flow.
    level : float
        The section level [units of ``normal . x``; of ``y`` for the default normal].
    t_max : float
        The longest time one return may take [s] (a motion that has not come back by
        then is :class:`OrbitFailure`).
    half : bool, default False
        The half-period map with the mirror symmetry (module docstring); needs
        ``flow.symmetric``.
    normal : (n,) array_like, optional
        The section normal; default the loop's ``C``.

    Raises
    ------
    ValueError
        ``half`` for a loop without the mirror symmetry.
    """

    def __init__(self, flow: FilippovFlow, level, t_max, *, half=False, normal=None):
        if half and not flow.symmetric:
            raise ValueError("the half-period map needs the mirror symmetry x -> -x "
                             "(symmetric relay levels, no constant input)")
        self.flow = flow
        self.level = float(level)
        self.t_max = float(t_max)
        self.half = bool(half)
        nrm = flow.system.C if normal is None else normal
        #: the section the map starts from and, as a full map, returns to
        self.section = Section.of(nrm, self.level, +1)
        #: the section the flow stops at (the mirror one for the half-period map)
        self.target = Section.of(nrm, -self.level, -1) if self.half else self.section

    # ------------------------------------------------------------------ one return
    def __call__(self, x, mode, t_max=None) -> Return:
        """The image of ``x`` (relay ``mode``): :class:`Return` ``(x, mode, t)``.

        Raises
        ------
        OrbitFailure
            The motion does not reach the section within ``t_max`` (default the map's).
        ValueError
            ``mode`` is inconsistent with ``x``.
        """
        end = self.flow.end_state(x, int(mode), self.t_max if t_max is None else float(t_max),
                                  self.target)
        if end.end != "section":
            raise OrbitFailure(f"the trajectory did not return to the section (ended: "
                               f"{end.end})")
        if self.half:
            return Return(-end.x, self.flow.mirror(end.mode), end.t)
        return Return(end.x, end.mode, end.t)

    def segments(self, x, mode=None, t_max=None):
        """The segments of one pass from ``x`` (relay ``mode``, default
        :meth:`~castor_tsypkin.relay.filippov.FilippovFlow.initial_mode`) to the section
        the flow stops at (before the mirror image of the half-period map).

        With hysteresis the mode is a memory (inside the band either level is possible),
        so a motion continued from a section point must pass the mode it had there.
        """
        flow = self.flow
        if mode is None:
            mode = flow.initial_mode(x)
        segs = flow.advance(x, mode, self.t_max if t_max is None else t_max,
                            section=self.target)
        if not segs or segs[-1].end != "section":
            end = segs[-1].end if segs else "none"
            raise OrbitFailure(f"the trajectory did not return to the section (ended: {end})")
        return segs

    def jacobian(self, x, mode=None, t_max=None):
        """``(P(x), J, segments)``: the image, the exact Jacobian of the map and the
        segments of the pass.  The relay mode is part of the state: the map must end in
        ``mode`` (mirrored for the half-period map; it always does without hysteresis,
        where the mode at the section is fixed by the side), else :class:`OrbitFailure`."""
        flow = self.flow
        if mode is None:
            mode = flow.initial_mode(x)
        segs = self.segments(x, mode, t_max)
        if self.half:
            if flow.mirror(segs[-1].mode) != mode:
                raise OrbitFailure("the half-period map does not reverse the relay (no "
                                   "symmetric orbit through this section)")
            return -segs[-1].x1, -flow.segment_jacobian(segs), segs
        if segs[-1].mode != mode:
            raise OrbitFailure("the return map changes the relay mode (no periodic orbit "
                               "through this section)")
        return segs[-1].x1, flow.segment_jacobian(segs), segs

    # ------------------------------------------------------------------ fixed points
    def newton(self, x, mode=None, max_iter=30, rtol=NEWTON_RTOL) -> FixedPoint:
        """Newton on ``P(x) = x`` from ``x`` on the section (relay ``mode``).

        Each step solves the bordered system ``[[J - I, n], [n^T, 0]] [dx; lam] =
        [-r; 0]``, damps ``dx`` to 0.3 of the orbit size and projects the iterate back
        onto the section; the whole iteration runs in the compiled
        :func:`castor_tsypkin.relay._numba.driver.newton_orbit_compiled` (tested against
        the numpy oracle ``tests/oracles/numpy_flow.newton_numpy``).

        Returns
        -------
        FixedPoint

        Raises
        ------
        OrbitFailure
            No return, a change of the relay mode, or no convergence.
        ValueError
            A non-finite start, a mode inconsistent with it, or a motion tangent to an
            event surface.
        """
        flow = self.flow
        x = np.array(x, dtype=float).reshape(-1)
        if np.count_nonzero(np.isfinite(x)) != x.size:
            raise ValueError(f"x0 must be finite, got {x.tolist()}")
        if mode is None:
            mode = flow.initial_mode(x)
        mode = int(mode)
        want = flow.mirror(mode) if self.half else mode
        limit = flow.divergence_bound(x)
        out = _driver.newton_orbit_compiled(
            x, mode, want, self.level, self.half, self.t_max, int(max_iter), float(rtol),
            self.section.normal, flow.kernel_packs(self.target, limit),
            flow.P if flow.P is not None else np.eye(flow.n))
        status, xn, J, it, res, last_end, bad_i, bad_v, arrays = out
        if status == _maps.NEWTON_OK:
            segs = flow.segments_from(arrays, self.target)
            return FixedPoint(xn, J, segs, int(it), float(res))
        if status == _maps.NEWTON_INCONSISTENT:
            raise flow.inconsistent_mode(int(arrays[1][-1]), self.target, limit, bad_i, bad_v)
        if status == _maps.NEWTON_TANGENT:
            raise ValueError("segment_jacobian: the motion is tangent to an event surface")
        if status == _maps.NEWTON_NO_RETURN:
            raise OrbitFailure(f"the trajectory did not return to the section (ended: "
                               f"{END_KINDS[int(last_end)]})")
        if status == _maps.NEWTON_MODE:
            if self.half:
                raise OrbitFailure("the half-period map does not reverse the relay (no "
                                   "symmetric orbit through this section)")
            raise OrbitFailure("the return map changes the relay mode (no periodic orbit "
                               "through this section)")
        raise OrbitFailure(f"Newton did not converge (residual {res:.2e} after {it} steps)")

    # ------------------------------------------------------------------ many returns
    def iterate(self, x, mode, *, scale, newton_below, need_marks, marks, prev, ratios,
                last_try, t_done, t_cap):
        """The returns of a follow loop that need no decision, in one compiled call
        (:func:`castor_tsypkin.relay._numba.driver.follow_steps`; full maps only).

        The loop (:func:`castor_tsypkin.relay.orbits.follow_motion`) measures each
        period's move against ``scale``, asks for a Newton try once the move is below
        ``newton_below`` and contracting, looks for the known orbits ``marks`` (a list
        of ``(state, mode, ...)`` on this section; ``need_marks``: they are not placed
        yet) and jumps along a steady escape.  ``prev``, ``ratios``, ``last_try``,
        ``t_done``: its state (the last move, the last move ratios, the move at the last
        Newton try, the time done [s]); ``t_cap``: its budget [s].

        Returns
        -------
        tuple
            ``(status, x, mode, (prev, ratios, last_try, t_done, Px, mode_P, t_run))``:
            a ``FOLLOW_*`` status, the loop state after those periods and, with
            :data:`FOLLOW_DECIDE`, the next period's return ``(Px, mode_P, t_run)`` for
            the loop body to decide on.
        """
        if self.half:
            raise ValueError("iterate runs the full return map (half=False)")
        flow = self.flow
        x = np.asarray(x, dtype=float)
        n = x.size
        limit_from_x = flow.divergence_limit is None and flow.system.divergence_limit is None
        packs = flow.kernel_packs(self.section, flow.divergence_bound(x))
        if marks:
            marks_x = np.array([xk for xk, _, _ in marks], dtype=float).reshape(-1, n)
            marks_mode = np.array([mk for _, mk, _ in marks], dtype=np.int64)
        else:
            marks_x = np.zeros((0, n))
            marks_mode = np.zeros(0, dtype=np.int64)
        n_r = min(len(ratios), 2)
        state = np.array([prev, ratios[-2] if n_r == 2 else 0.0, ratios[-1] if n_r else 0.0,
                          n_r, last_try, t_done, t_cap], dtype=float)
        status, x, Px, mode, mode_p, t_run = _driver.follow_steps(
            x, int(mode), self.t_max, packs, limit_from_x, scale, newton_below, need_marks,
            marks_x, marks_mode, state)
        n_r = int(state[3])
        ratios = [float(state[1]), float(state[2])][2 - n_r:]
        return status, x, int(mode), (float(state[0]), ratios, float(state[4]),
                                      float(state[5]), Px, int(mode_p), float(t_run))

    def statistics(self, segments) -> dict:
        """:meth:`~castor_tsypkin.relay.filippov.FilippovFlow.orbit_statistics` of the
        ``segments`` of an orbit of this map."""
        return self.flow.orbit_statistics(segments)
