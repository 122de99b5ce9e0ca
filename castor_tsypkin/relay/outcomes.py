"""Where the motion of a relay loop goes, per kind of loop (the ``attractors`` and the
``notes`` of a prediction; :mod:`castor_tsypkin.relay.kinds` picks which).

* The classical loop (two symmetric levels, no delay): the Filippov periodic orbits where
  sliding makes a cycle invalid (:func:`~castor_tsypkin.relay.orbits.attach_sliding_orbits`)
  and the census of where the motion from every crossing settles
  (:func:`~castor_tsypkin.relay.census.attractor_census`): :func:`classic_attractors`.
* Every other loop: its stable valid cycles, and the equilibria a relay level can hold
  (:func:`equilibria`; for a dead zone, the rest in the dead band): :func:`cycle_attractors`;
  with a delay also where the motion from the other cycles goes: :func:`delayed_attractors`.
"""
from __future__ import annotations

import numpy as np

from .system import RelaySystem

__all__ = ["classic_attractors", "cycle_attractors", "delayed_attractors", "classic_notes", "delayed_notes",
           "pulse_notes", "Equilibrium", "equilibria"]


def classic_attractors(rs: RelaySystem, cycles, sliding_orbits=True, census=True):
    """Orbits and census of the classical delay-free loop (what ``predict`` did for it).

    Parameters
    ----------
    rs : RelaySystem
    cycles : list of LimitCycle
        The real (not spurious) cycles; their ``sliding_orbit`` and
        ``unstable_sliding_orbit`` are filled in where they are searched.
    sliding_orbits : bool
        Search the Filippov orbit where a cycle is invalid or slides.
    census : bool
        Follow the motion from the unstable cycles and orbits.

    Returns
    -------
    list of Attractor
    """
    from .census import attractor_census

    flow = None
    if sliding_orbits and any(not lc.valid for lc in cycles):
        from .filippov import FilippovFlow
        from .orbits import attach_sliding_orbits

        flow = FilippovFlow(rs)  # one kernel for every orbit of this loop
        known = []               # orbits found so far, shared between the crossings
        for lc in sorted(cycles, key=lambda c: -c.frequency_hz):
            attach_sliding_orbits(lc, flow=flow, known=known)
    if sliding_orbits and flow is None and any(lc.orbitally_stable is False
                                               for lc in cycles):
        from .filippov import FilippovFlow

        flow = FilippovFlow(rs)
    return attractor_census(rs, cycles, flow=flow, follow=sliding_orbits and census)


def _cycle_attractor(lc):
    """The attractor record of a stable valid cycle of any shape."""
    from .census import Attractor
    from .system import display_measures

    rs = lc.system
    names = list(rs.state_names)
    shown = list(rs.display)
    if shown:
        # the display states' extremes and means over one period of the exact waveform
        wf = lc.waveforms(2001)
        idx = [names.index(nm) for nm in shown]
        hi = dict(zip(shown, np.max(wf.x[:, idx], axis=0).tolist()))
        lo = dict(zip(shown, np.min(wf.x[:, idx], axis=0).tolist()))
        mean = dict(zip(shown, np.mean(wf.x[:-1, idx], axis=0).tolist()))
    else:
        hi = lo = mean = {}
    symmetric = rs.relay.is_symmetric and rs.input == 0.0
    a = Attractor(kind="symmetric" if symmetric else "asymmetric",
                  frequency_hz=lc.frequency_hz, period_s=lc.period_s,
                  amplitude_output=float(lc.amplitude_output),
                  mean_output=float(lc.mean_output), sliding_percent=0.0,
                  switches_per_period=float(getattr(lc, "switches_per_period", 2)),
                  multipliers=[float(m) for m in lc.multipliers], loops=1)
    a.measures = display_measures(rs, hi, lo, mean)
    return a


def cycle_attractors(rs: RelaySystem, cycles, sliding_orbits=True, census=True):
    """The stable valid cycles of the loop, and the stable equilibria (``rest``, the
    relay holding one level: :func:`equilibria`), as attractor records.

    Parameters
    ----------
    rs : RelaySystem
    cycles : list of RelayCycle
    sliding_orbits, census : bool
        Accepted for the interface of :func:`classic_attractors` (no Filippov orbit
        search here).

    Returns
    -------
    list of Attractor
        Each stable cycle with ``reached_from`` its own frequency; the ``rest`` record
        (one for every stable equilibrium set) with an empty ``reached_from``.
    """
    from .census import Attractor

    out = []
    for lc in cycles:
        if lc.valid and lc.orbitally_stable:
            a = _cycle_attractor(lc)
            a.reached_from = [float(lc.frequency_hz)]
            a.reached_fraction = [1.0]
            out.append(a)
    if not rs.is_classic:
        eq = [e for e in equilibria(rs) if e.stable]
        if eq:
            a = Attractor(kind="rest")
            a.notes = [e.describe() for e in eq]
            out.append(a)
    return out


def delayed_attractors(rs: RelaySystem, cycles, sliding_orbits=True, census=True):
    """The attractors of a delayed loop: :func:`cycle_attractors`, and with ``census``
    where the motion from every other cycle goes, followed by the event-exact delayed
    simulator (:func:`~castor_tsypkin.relay.delayed_census.follow_cycles`).

    Parameters
    ----------
    rs : RelaySystem
        A loop with a dead time.
    cycles : list of RelayCycle
    sliding_orbits : bool
        Accepted for the interface of :func:`classic_attractors` (a delayed loop does
        not slide).
    census : bool
        Follow the motion from the unstable and invalid cycles.

    Returns
    -------
    list of Attractor
    """
    out = cycle_attractors(rs, cycles)
    if census:
        from .delayed_census import follow_cycles

        follow_cycles(rs, cycles, out)
    return out


def classic_notes(rs: RelaySystem, band_hz, cycles=()):
    """The note of a high-order classical loop: where the locus is below rounding
    (:func:`~castor_tsypkin.relay.conditioning.unresolved_from_hz`).

    Parameters
    ----------
    rs : RelaySystem
    band_hz : (float, float)
        The band searched [Hz].
    cycles : sequence of RelayCycle

    Returns
    -------
    list of str
    """
    from .conditioning import CHECK_ORDER, unresolved_from_hz

    f_lo = unresolved_from_hz(rs, band_hz) if rs.n_states >= CHECK_ORDER else None
    if f_lo is None:
        return []
    return [f"above {f_lo:.4g} Hz the locus is below 1e-12 of its largest value in "
            f"the band: crossings there are not resolved in double precision and "
            f"are not reported"]


def delayed_notes(rs: RelaySystem, band_hz, cycles=()):
    """The note of every delayed prediction: no sliding for ``tau > 0``.

    Parameters
    ----------
    rs : RelaySystem
    band_hz : (float, float)
        The band searched [Hz].
    cycles : sequence of RelayCycle

    Returns
    -------
    list of str
    """
    from .delay import NOTE_NO_SLIDING

    return [NOTE_NO_SLIDING]


def pulse_notes(rs: RelaySystem, band_hz, cycles=()):
    """The notes of a prediction of a three-position or asymmetric relay: the delay
    note, why there is no describing-function baseline, and, with a delay, why an
    invalid cycle has no Filippov orbit.

    Parameters
    ----------
    rs : RelaySystem
    band_hz : (float, float)
        The band searched [Hz].
    cycles : sequence of RelayCycle

    Returns
    -------
    list of str
    """
    from .describing import describing_function_note

    notes = [] if rs.delay == 0 else delayed_notes(rs, band_hz)
    df = describing_function_note(rs)
    if df is not None:
        notes.append(df)
    if rs.delay > 0 and any(not lc.valid for lc in cycles):
        notes.append("a cycle that switches more often than its pattern has no Filippov "
                     "orbit here: the orbit search and the census do not take a delay; "
                     "simulate() follows the motion")
    return notes


# ------------------------------------------------------------------ equilibria
class Equilibrium:
    """A set of equilibria of the loop with the relay holding one level.

    Attributes
    ----------
    level : float
        The relay output held [units of w].
    x : ndarray
        One equilibrium state (``A x + B level = 0``).
    error : float
        The relay input ``e = R - C x`` there [units of y].
    dimension : int
        Dimension of the set of equilibria (0: a point; ``k`` for ``k`` integrators,
        whose output is then a range of values).
    holds : bool
        The relay keeps the level at ``x`` (``e`` strictly inside the level's band).
    stable : bool
        ``holds`` and every other mode decays (eigenvalues of ``A`` in the open left
        half plane, apart from the semisimple zeros that span the set): the set attracts
        the motion that starts near it.
    """

    def __init__(self, level, x, error, dimension, holds, stable, band):
        self.level, self.x, self.error = float(level), x, float(error)
        self.dimension, self.holds, self.stable = int(dimension), bool(holds), bool(stable)
        self.band = band

    def describe(self) -> str:
        """One line: the level, where the relay input sits, and its band."""
        lo, hi = self.band
        where = "a set of equilibria" if self.dimension else "the equilibrium"
        return (f"rest: {where} with the relay output at {self.level:g} holds "
                f"e = R - y = {self.error:.6g} inside ({lo:g}, {hi:g}) and attracts the "
                "motion near it")

    def __repr__(self):
        return (f"Equilibrium(level={self.level:g}, error={self.error:.6g}, "
                f"dimension={self.dimension}, stable={self.stable})")


def equilibria(rs: RelaySystem) -> list:
    """The equilibria of the loop, one record per relay level that has one.

    With the relay output held at ``v``, ``A x + B v = 0``.  For ``v != 0`` this needs
    ``B v`` in the range of ``A``; for a nonsingular ``A`` the point
    ``x = -A^{-1} B v``, with ``e = R - G(0) v``.  For ``v = 0`` (the middle level of a
    three-position relay) every ``x`` in the kernel of ``A`` is one; with ``C`` vanishing
    on the kernel ``e = R``, else a range of ``e``, of which the sub-band
    ``(-on, on)`` is held.  The relay holds ``high`` while ``e > off`` (two-position:
    ``> -eps``), ``low`` while ``e < -off`` (``< +eps``) and 0 while ``-on < e < on``.

    Parameters
    ----------
    rs : RelaySystem

    Returns
    -------
    list of Equilibrium
    """
    relay = rs.relay
    on, off = relay.thresholds
    if relay.three_position:
        bands = {relay.high: (off, np.inf), 0.0: (-on, on), relay.low: (-np.inf, -off)}
    else:
        eps = relay.hysteresis
        bands = {relay.high: (-eps, np.inf), relay.low: (-np.inf, eps)}
    A, B, C = rs.A, np.asarray(rs.B, float), np.asarray(rs.C, float)
    U, sv, Vt = np.linalg.svd(A)
    tol = 1e-12 * max(float(sv[0]) if sv.size else 0.0, 1e-300)
    rank = int(np.count_nonzero(sv > tol))
    kernel = Vt[rank:].T                       # right kernel of A
    lam = rs.eigenvalues
    scale = max(float(np.max(np.abs(lam))), 1e-300)
    zero = np.abs(lam) <= 1e-9 * scale
    decays = bool(np.all(lam.real[~zero] < 0))
    semisimple = int(np.count_nonzero(zero)) == kernel.shape[1]
    out = []
    for v, (lo, hi) in bands.items():
        rhs = -B * v
        x, *_ = np.linalg.lstsq(A, rhs, rcond=None)
        if v != 0 and np.linalg.norm(A @ x - rhs) > 1e-9 * max(np.linalg.norm(rhs), 1e-300):
            continue                          # B v not in the range of A: no equilibrium
        e = rs.input - float(C @ x)
        dim = kernel.shape[1]
        if dim and np.linalg.norm(C @ kernel) > 1e-12 * max(np.linalg.norm(C), 1e-300):
            # the output moves along the set (an integrator): every e is reached, and
            # the relay holds the level on the part of the set inside its band; the
            # representative is put mid-band (or one unit inside a half-infinite band)
            target = (0.5 * (lo + hi) if np.isfinite(lo) and np.isfinite(hi)
                      else (lo + 1.0 if np.isfinite(lo) else hi - 1.0))
            k = kernel @ np.linalg.lstsq((C @ kernel)[None, :], [e - target], rcond=None)[0]
            x = x + k
            e = rs.input - float(C @ x)
            holds = True
        else:
            dim = 0 if not dim else dim
            holds = lo < e < hi
        stable = holds and decays and semisimple
        out.append(Equilibrium(v, x, e, dim, holds, stable, (lo, hi)))
    return out
