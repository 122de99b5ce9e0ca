"""Run the exact flow until the motion settles: ``simulate(duration="steady")``.

:func:`run_until_steady` runs the event-exact Filippov flow for
:data:`STEADY_START_S` (20 s, the default duration of :func:`~.simulation.simulate`),
then extends the same run to 40, 80, 160 and at most :data:`STEADY_CAP_S` (320 s) of
simulated time, doubling each time, until the steady-state analysis of the run
(:func:`~.steady.analyse_steady`, its periodicity test at ``periodic_rtol``) passes.
It stops early when the run diverges or chatters (Zeno).  The caller is told which
of these happened (``stopped_by``): ``"periodic"``, ``"cap"``, ``"diverged"`` or
``"zeno"``.  Each extension continues from the end of the run, so the run is one
exact trajectory.
"""
from __future__ import annotations

import numpy as np

from .filippov import Segment

__all__ = ["run_until_steady", "STEADY_START_S", "STEADY_CAP_S"]

#: first run length [s] of ``duration="steady"``
STEADY_START_S = 20.0
#: longest run [s] of ``duration="steady"``: the motion is then reported unsettled
STEADY_CAP_S = 320.0


def run_until_steady(flow, x0, steady_fraction=0.3, periodic_rtol=1e-6,
                     start_s=STEADY_START_S, cap_s=STEADY_CAP_S):
    """Segments of the exact flow from ``x0`` until the periodicity test passes.

    The flow runs to ``start_s``, then doubles its end time up to ``cap_s``; after each
    run the steady state of the whole run is analysed (:func:`~.steady.analyse_steady`).

    Parameters
    ----------
    flow : FilippovFlow
        The exact flow of the loop.
    x0 : array_like, shape (n,)
        Start state.
    steady_fraction : float, optional
        Fraction of the run, at the end, used for the steady-state analysis.
    periodic_rtol : float, optional
        Tolerance of the periodicity test.
    start_s : float, optional
        First run time [s].
    cap_s : float, optional
        Longest run time [s].

    Returns
    -------
    segments : list of Segment
        The whole run.
    duration_s : float
        Its length [s].
    steady : SteadyState or None
        The :class:`~.steady.SteadyState` of the whole run (``None`` if not analysable
        or the run stopped).
    stopped_by : str
        ``"periodic"``, ``"rest"`` (no switch in the last ``steady_fraction`` of the
        run, and the state no larger at its end), ``"cap"``, ``"diverged"`` or
        ``"zeno"``.
    """
    from .steady import analyse_steady

    segs = []
    t = 0.0
    x, mode = x0, flow.initial_mode(x0)
    target = float(start_s)
    while True:
        new = flow.advance(x, mode, target - t)
        segs += [Segment(s.mode, s.t0 + t, s.t1 + t, s.x0, s.x1, s.end, s.next_mode,
                         s.section) for s in new]
        last = segs[-1]
        t = float(last.t1)
        if last.end in ("diverged", "zeno"):
            return segs, t, None, last.end
        st = analyse_steady(flow, segs, steady_fraction=steady_fraction,
                            periodic_rtol=periodic_rtol)
        if st is not None and st.periodic:
            return segs, t, st, "periodic"
        if st is None and last.t0 <= (1.0 - steady_fraction) * t \
                and float(np.max(np.abs(last.x1))) <= float(np.max(np.abs(last.x0))):
            # no switch in the steady part and the state no larger at its end: the relay
            # holds one output (a dead band's rest) and the motion settles there
            return segs, t, None, "rest"
        if target >= cap_s:
            return segs, t, st, "cap"
        x, mode = last.x1, last.mode
        target = min(2 * target, float(cap_s))
