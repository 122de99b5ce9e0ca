"""The census of a delayed relay loop: where the motion from each cycle goes.

A delayed loop has no sliding, so its attractors are relay cycles (symmetric, or
asymmetric ones born from them), or the motion diverges.  :func:`delayed_census`

* lists every valid, orbitally stable delayed cycle as a ``symmetric`` attractor;
* follows the motion from every other cycle (unstable, or not simple) with the
  event-exact delayed simulator, started from the cycle's own state and past (its
  pending input switches, ``history=cycle``) with a kick of :data:`KICK` of its size in
  the state (the larger of the state's largest component and the cycle's amplitude),
  for :data:`FOLLOW_PERIODS` of its periods, then twice and four times as long while it
  has not settled (each run from the start, within the budget); a periodic steady state
  at the end is matched against the attractors found (frequency and amplitude to
  :data:`MATCH_RTOL`) or added (``symmetric`` when its mean is below :data:`MATCH_RTOL`
  of its amplitude, else ``asymmetric``); a diverged run adds ``divergence``; anything
  else is a note of the crossing.

The follows are at most :data:`MAX_FOLLOWS` (lowest frequency first), each within the
budget :data:`FOLLOW_BUDGET_S` of its estimated cost; the others get a note, so that the
census costs a bounded number of short simulations.
"""
from __future__ import annotations

import numpy as np

__all__ = ["delayed_census", "follow_cycles", "KICK", "FOLLOW_PERIODS", "MAX_FOLLOWS", "MATCH_RTOL"]

#: relative size of the kick off an unstable cycle (its state's largest component)
KICK = 1e-3
#: periods of the cycle a follow simulates
FOLLOW_PERIODS = 25
#: most cycles followed per prediction
MAX_FOLLOWS = 4
#: most estimated seconds (relay/domains.simulation_cost) of one follow: a longer one is
#: skipped with a note (a delay long against the plant needs a grid of 0.05/rho over
#: many long periods)
FOLLOW_BUDGET_S = 2.0
#: two steady oscillations are the same attractor within this relative difference of
#: frequency and amplitude (the steady analysis is periodic to 1e-6)
MATCH_RTOL = 1e-3


def _from_cycle(lc):
    from .census import Attractor

    return Attractor(kind="symmetric", frequency_hz=float(lc.frequency_hz),
                     period_s=float(lc.period_s), amplitude_output=float(lc.amplitude_output),
                     mean_output=0.0, sliding_percent=0.0, switches_per_period=2.0,
                     multipliers=None if lc.multipliers is None
                     else [float(m) for m in lc.multipliers])


def _from_steady(st):
    from .census import Attractor

    symmetric = abs(st.mean_output) <= MATCH_RTOL * max(st.amplitude_output, 1e-300)
    return Attractor(kind="symmetric" if symmetric else "asymmetric",
                     frequency_hz=float(st.frequency_hz), period_s=float(st.period_s),
                     amplitude_output=float(st.amplitude_output),
                     mean_output=float(st.mean_output), sliding_percent=0.0,
                     switches_per_period=float(st.switches_per_period))


def _same(a, b):
    if a.kind != b.kind:
        return False
    if a.kind == "divergence":
        return True
    return (abs(a.frequency_hz / b.frequency_hz - 1) <= MATCH_RTOL
            and abs(a.amplitude_output / b.amplitude_output - 1) <= MATCH_RTOL)


def _add(atts, a, f_hz):
    for b in atts:
        if _same(a, b):
            if f_hz not in b.reached_from:
                b.reached_from.append(f_hz)
                b.reached_fraction.append(1.0)
            return b
    a.reached_from = [f_hz]
    a.reached_fraction = [1.0]
    atts.append(a)
    return a


def delayed_census(rs, cycles) -> list:
    """Every distinct attractor reached from the delayed ``cycles`` (see the module
    docstring).

    Parameters
    ----------
    rs : RelaySystem
        The delayed loop.
    cycles : list of DelayedLimitCycle

    Returns
    -------
    list of Attractor
        In order of discovery, each with ``reached_from`` (the frequencies [Hz] of the
        cycles whose motion goes there).
    """
    atts: list = []
    for lc in cycles:
        if lc.valid and lc.orbitally_stable:
            _add(atts, _from_cycle(lc), float(lc.frequency_hz))
    return follow_cycles(rs, cycles, atts)


def follow_cycles(rs, cycles, atts) -> list:
    """Follow the motion from every cycle of ``cycles`` that is not valid and stable, and
    add where it goes to ``atts`` (see the module docstring).

    Parameters
    ----------
    rs : RelaySystem
        The delayed loop.
    cycles : list of DelayedLimitCycle or PulseCycle
        The cycles of the prediction; a cycle not followed gets a note.
    atts : list of Attractor
        The attractors known so far (the stable cycles); extended in place.

    Returns
    -------
    list of Attractor
        ``atts``, each with ``reached_from`` (the frequencies [Hz] of the cycles whose
        motion goes there).
    """
    from .census import Attractor
    from .delay import simulate_delayed
    from .domains import simulation_cost

    rest = [lc for lc in sorted(cycles, key=lambda c: c.frequency_hz)
            if not (lc.valid and lc.orbitally_stable)]
    for i, lc in enumerate(rest):
        f = float(lc.frequency_hz)
        if i >= MAX_FOLLOWS:
            lc.notes.append(f"census: not followed (the census follows the {MAX_FOLLOWS} "
                            f"unstable cycles of lowest frequency)")
            continue
        x0 = np.asarray(lc.x0, float)
        # the size of the cycle: its state at the switch, or its amplitude where that
        # state is zero (a first-order plant without hysteresis switches at y = 0)
        scale = max(float(np.max(np.abs(x0))), abs(float(lc.amplitude_output)), 1e-300)
        kick = np.zeros_like(x0)
        kick[int(np.argmax(np.abs(x0)))] = KICK * scale
        run, duration, why = None, None, None
        spent = 0.0
        for periods in (FOLLOW_PERIODS, 2 * FOLLOW_PERIODS, 4 * FOLLOW_PERIODS):
            length = periods * float(lc.period_s)
            cost = simulation_cost(rs, length)
            if spent + cost.seconds > FOLLOW_BUDGET_S:
                why = (f"{periods} of its periods would take {cost} to simulate, beyond the "
                       f"census budget of {FOLLOW_BUDGET_S:g} s a cycle")
                break
            spent += cost.seconds
            try:
                run = simulate_delayed(rs, x0 + kick, length, history=lc)
            except (ValueError, RuntimeError, np.linalg.LinAlgError) as exc:
                why = f"it could not be followed: {exc}"
                run = None
                break
            duration = length
            if run.status != "ok" or (run.steady is not None and run.steady.periodic):
                break
        if run is None:
            lc.notes.append(f"census: the motion from this cycle was not followed: {why}")
            continue
        if run.status == "diverged":
            _add(atts, Attractor(kind="divergence"), f)
        elif run.steady is not None and run.steady.periodic:
            a = _add(atts, _from_steady(run.steady), f)
            if _same(a, _from_cycle(lc)) and lc.multipliers is not None:
                note = (f"the motion from the {f:.6g} Hz cycle stays on it: it is not "
                        f"repelled (largest multiplier modulus "
                        f"{max(lc.multipliers, default=0.0):.6g})")
                if note not in a.notes:
                    a.notes.append(note)
        else:
            lc.notes.append(f"census: the motion from this cycle has not settled within "
                            f"{duration:.4g} s ({duration / lc.period_s:.0f} of its periods"
                            f"{'; ' + why if why else ''}; status {run.status})")
    return atts
