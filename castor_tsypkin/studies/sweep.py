r"""Parameter sweeps of the castor: batched exact Tsypkin analysis, parallel chunks.

:func:`sweep` evaluates a castor over a grid of parameter values (the outer product of
the axes) and returns a :class:`SweepResult` whose arrays have the grid's shape.

What is computed (``what=``)
----------------------------
``"predict"`` (default, fast)
    Every crossing of the exact (N -> infinity) Tsypkin locus in the band that satisfies
    (45), each with the checks of :func:`castor_tsypkin.relay.cycles.build_limit_cycle`:
    amplitude of the exact symmetric cycle, one switch per half period (``simple``),
    switch direction, sliding at the switch (32) and the exact Floquet multipliers.
    These are the same numbers ``predict(..., sliding_orbits=False)`` returns, point by
    point (tested to 1e-10 relative in frequency).
``"orbits"``
    As ``"predict"``, plus the Filippov periodic orbit (bang-bang + sliding,
    :func:`castor_tsypkin.relay.orbits.attach_sliding_orbits`) of the crossings whose
    symmetric cycle is invalid, as ``predict()`` computes it.  Slower (~0.2 s per point).
``"simulate"``
    A Filippov simulation per point (:func:`castor_tsypkin.relay.simulation.simulate`,
    keyword arguments from ``simulate_kwargs``; default start ``"small"``, i.e.
    theta = delta = 1e-5 as in cases 22-25) and its steady state.

The oscillation reported per point (``has_oscillation``)
--------------------------------------------------------
For ``"predict"``/``"orbits"`` the crossings are examined from the highest frequency
down; the first *plausible steady oscillation* is reported:

* ``kind = 1`` -- the symmetric cycle is valid (simple, correct switch direction, no
  sliding at the switch), orbitally stable (every Floquet multiplier < 1) and its
  peak ``|theta|`` is at most ``max_amplitude_deg`` (30 deg: beyond that the
  small-angle model of the paper does not hold);
* ``kind = 3`` (``"orbits"`` only) -- the symmetric cycle is invalid, its cycle
  amplitude is at most ``max_amplitude_deg``, and the Filippov orbit the motion
  settles on near it (``sliding_orbit``) exists, is orbitally stable and has peak
  ``|theta| <= max_amplitude_deg``; the frequency, amplitude, mean and sliding share
  reported are the orbit's;
* ``kind = 2`` (``"predict"`` only, the orbit is not computed) -- the cycle slides at
  the switch by (32), satisfies (47) and has amplitude ``<= max_amplitude_deg``: a
  sliding orbit is *expected* there (true for every Fig. 10 case), but not verified;
  frequency and amplitude are the Tsypkin cycle's;
* ``kind = 5`` (``"orbits"`` only) -- none of the above at any crossing: the bounded
  attractor (a multi-loop orbit, quasi-periodic or chaotic motion, ...) that the
  attractor census reaches from the highest-frequency crossing of amplitude ``<=
  max_amplitude_deg``, as ``predict()``'s ``attractors`` (the dominant frequency and
  the envelope for non-periodic motion).

``has_oscillation = kind > 0``.  The highest-frequency rule picks the wobble mode: in
the castor the crossings below ~5 Hz are simple but orbitally unstable cycles of large
amplitude.  For ``"simulate"``: ``has_oscillation`` means the run ended normally with
a steady state whose half peak-to-peak ``theta`` is above ``sim_threshold_deg``
(0.01 deg; runs that decay to rest or diverge have none).

Axis names
----------
Any :class:`~castor_tsypkin.castor.CastorParameters` field (``I_s, I_wo, M_s, M_w, k,
alpha_deg, s, v, mu, R, g, h, rw_plus_rt, t_prime_m``), plus (:data:`SWEEP_ALIASES`):

``t_prime``
    explicit perpendicular trail t' [m] (the field ``t_prime_m``; ``s`` unchanged).
``t_prime_via_s``
    t' [m] set through the offset, ``s = (r_w + r_t) sin(alpha) - t'`` (eq. 6), as the
    paper's cases 14 and 15 change the trail.
``alpha_const_trail``
    rake angle [deg] with ``s = (r_w + r_t) sin(alpha) - t'_base`` so that t' stays at
    the base value: the paper's "alpha at constant t'" (cases 1-5).  (The other reading,
    an explicit t' with ``s`` unchanged, is ``{"alpha_deg": ..., "t_prime": [t']}``.)
``M_w_with_I_wo``
    wheel mass [kg] with ``I_wo`` scaled in proportion (case 20 doubles both).

Speed
-----
The exact locus of a whole chunk of parameter points is evaluated at once: the state
matrices are stacked into a ``(K, 4, 4)`` array, eigen-decomposed with one batched
``np.linalg.eig`` and the modal (tanh) formula of :mod:`castor_tsypkin.relay.locus` is
evaluated on every point's crossing grid (the same grid ``locus_crossings`` uses, so the
same brackets are found); the crossings are refined together by a vectorised
Chandrupatla (inverse-quadratic / bisection) iteration to 1e-13 relative, and the cycle
checks (waveform samples, dips, extremes refined to the exact stationary point,
half-period Jacobian eigenvalues) are batched over all crossings of the chunk.  Points
whose eigenvector matrix is ill-conditioned (defective ``A``, e.g. ``alpha = 0``), a
truncated locus (``harmonics = N``) and the rare crossing whose waveform has a
near-tangent dip between samples fall back to the serial code of ``predict`` itself,
so nothing is approximated.  Chunks run through any :class:`concurrent.futures.Executor`
(default: a 2-worker ``ProcessPoolExecutor`` from :func:`.workers.worker_pool`,
whose workers ignore Ctrl-C and die with the parent; ``dask.distributed``'s
``Client.get_executor()`` works unchanged); results do not depend on the executor.
"""
from __future__ import annotations

import itertools
import math
import sys
import time
from dataclasses import dataclass, field

import numpy as np

from .._protocol import html_table, json_ready

__all__ = ["sweep", "SweepResult", "sweep_axis", "SWEEP_ALIASES", "KNOWN_AXES",
           "parse_axis_spec", "point_changes", "KIND_NAMES", "AXIS_UNITS", "transient_time"]

#: derived axis names and what they mean (see the module docstring)
SWEEP_ALIASES = {
    "t_prime": "explicit perpendicular trail t' [m] (field t_prime_m; s unchanged)",
    "t_prime_via_s": "t' [m] through the offset s = (r_w + r_t) sin(alpha) - t' (eq. 6)",
    "alpha_const_trail": "rake angle [deg] with s adjusted so t' stays at the base value",
    "M_w_with_I_wo": "wheel mass [kg] with I_wo scaled in proportion (case 20)",
}

#: unit of every axis, for labels
AXIS_UNITS = {
    "I_s": "kg m²", "I_wo": "kg m²", "M_s": "kg", "M_w": "kg", "k": "N/m",
    "alpha_deg": "deg", "s": "m", "v": "m/s", "mu": "-", "R": "N", "g": "m/s²", "h": "m",
    "rw_plus_rt": "m", "t_prime_m": "m", "t_prime": "m", "t_prime_via_s": "m",
    "alpha_const_trail": "deg", "M_w_with_I_wo": "kg",
}

#: ``kind`` codes of the reported oscillation
KIND_NAMES = {0: "none", 1: "valid stable symmetric cycle", 2: "sliding at switch (orbit not computed)",
              3: "stable Filippov sliding orbit", 5: "attractor census (multi-loop or non-periodic)"}

_FIELDS = ("I_s", "I_wo", "M_s", "M_w", "k", "alpha_deg", "s", "v", "mu", "R", "g", "h",
           "rw_plus_rt", "t_prime_m")
KNOWN_AXES = _FIELDS + tuple(SWEEP_ALIASES)

_WHAT = ("predict", "orbits", "simulate")
#: default number of parameter points per chunk
DEFAULT_CHUNK = 200


# =========================================================================== axes
def _canonical(name):
    if name not in KNOWN_AXES:
        raise ValueError(f"unknown sweep parameter {name!r}; known parameters are "
                         f"{', '.join(KNOWN_AXES)}")
    return name


def sweep_axis(lo, hi, count, log=False):
    """Values of one axis: ``count`` points from ``lo`` to ``hi`` (geometric if ``log``).

    Raises
    ------
    ValueError
        For ``count < 1``, non-finite ends, or ``log`` with ``lo <= 0`` or ``hi <= 0``.

    Parameters
    ----------
    lo, hi : float
        The ends of the axis.
    count : int
        The number of points.
    log : bool
        Geometric spacing.

    Returns
    -------
    ndarray

    Examples
    --------
    >>> sweep_axis(1e4, 1e6, 3, log=True).tolist()
    [10000.0, 100000.0, 1000000.0]
    """
    try:
        lo, hi = float(lo), float(hi)
    except (TypeError, ValueError):
        raise ValueError(f"axis ends must be numbers, got {lo!r}:{hi!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise ValueError(f"axis ends must be finite, got {lo!r}:{hi!r}")
    if isinstance(count, float) and count != int(count):
        raise ValueError(f"COUNT must be an integer >= 1, got {count!r}")
    count = int(count)
    if count < 1:
        raise ValueError(f"COUNT must be an integer >= 1, got {count}")
    from ..relay.domains import check_sweep_size

    check_sweep_size([count], "the axis")      # before the values are allocated
    if log:
        if lo <= 0 or hi <= 0:
            raise ValueError(f"a log axis needs LO > 0 and HI > 0, got {lo:g}:{hi:g}")
        return np.geomspace(lo, hi, count) if count > 1 else np.array([lo])
    return np.linspace(lo, hi, count) if count > 1 else np.array([lo])


def parse_axis_spec(name, spec):
    """Parse ``NAME`` and ``LO:HI:COUNT[:log]`` (the CLI's ``--param``) into values.

    Parameters
    ----------
    name : str
        The axis name (``NAME=LO:HI:COUNT`` is accepted as well, with ``spec``
        ``None``).
    spec : str
        ``LO:HI:COUNT`` or ``LO:HI:COUNT:log``.

    Returns
    -------
    (str, ndarray)
        The name and the values (:func:`sweep_axis`).
    """
    name = _canonical(name)
    parts = str(spec).split(":")
    if len(parts) not in (3, 4) or (len(parts) == 4 and parts[3].strip().lower() != "log"):
        raise ValueError(f"--param {name}: expected LO:HI:COUNT or LO:HI:COUNT:log, got {spec!r}")
    try:
        lo, hi = float(parts[0]), float(parts[1])
    except ValueError:
        raise ValueError(f"--param {name}: LO and HI must be numbers, got {spec!r}") from None
    try:
        count_f = float(parts[2])
    except ValueError:
        raise ValueError(f"--param {name}: COUNT must be an integer >= 1, got {parts[2]!r}") \
            from None
    if not math.isfinite(count_f) or count_f != int(count_f):
        raise ValueError(f"--param {name}: COUNT must be an integer >= 1, got {parts[2]!r}")
    try:
        values = sweep_axis(lo, hi, int(count_f), log=len(parts) == 4)
    except ValueError as exc:
        raise ValueError(f"--param {name}: {exc}") from None
    return name, values


def point_changes(base, assignment):
    """Field changes of one grid point: ``{axis name: value}`` -> ``replace()`` kwargs.

    Plain fields are applied first, then the derived axes of :data:`SWEEP_ALIASES`
    (which use the already-changed ``alpha``/``rw_plus_rt``).

    Parameters
    ----------
    base : CastorParameters
        The sweep's base.
    assignment : dict
        ``{axis name: value}`` of the point.

    Returns
    -------
    dict
        Keyword arguments of ``CastorParameters.replace``.
    """
    ch = {}
    for name, value in assignment.items():
        value = float(value)
        if name in _FIELDS:
            ch[name] = value
        elif name == "t_prime":
            ch["t_prime_m"] = value
    rw = ch.get("rw_plus_rt", base.rw_plus_rt)
    for name, value in assignment.items():
        value = float(value)
        if name == "alpha_const_trail":
            ch["alpha_deg"] = value
            ch["s"] = rw * math.sin(math.radians(value)) - base.t_prime
        elif name == "M_w_with_I_wo":
            ch["M_w"] = value
            ch["I_wo"] = base.I_wo * value / base.M_w
    alpha = ch.get("alpha_deg", base.alpha_deg)
    for name, value in assignment.items():
        if name == "t_prime_via_s":
            ch["s"] = rw * math.sin(math.radians(alpha)) - float(value)
    return ch


def _record_from_cycle(lc):
    """The per-crossing record (a plain dict) of a :class:`LimitCycle`."""
    mult = lc.multipliers
    return {
        "frequency_hz": float(lc.frequency_hz),
        "omega_rad_s": float(lc.omega),
        "re_F": float(lc.re_F),
        "tsypkin_stable": bool(lc.tsypkin_stable),
        "amplitude_deg": float(np.degrees(lc.state_amplitude("theta"))),
        "delta_amplitude_m": float(lc.state_amplitude("delta")),
        "amplitude_output": float(lc.amplitude_output),
        "simple": bool(lc.simple),
        "switch_direction_ok": bool(lc.switch_direction_ok),
        "sliding_at_switch": bool(lc.sliding_at_switch),
        "switch_margin": float(lc.switch_margin),
        "max_multiplier": None if mult is None else float(np.max(mult)),
        "orbitally_stable": lc.orbitally_stable,
        "valid": bool(lc.valid),
    }


def _serial_point(rs, band, harmonics):
    """The code path of ``predict(..., sliding_orbits=False)`` for one point."""
    from ..relay.crossings import locus_crossings
    from ..relay.cycles import build_limit_cycle

    return [_record_from_cycle(build_limit_cycle(rs, c))
            for c in locus_crossings(rs, band, harmonics=harmonics)]


def _predict_chunk(systems, band, harmonics):
    """Per point, the list of crossing records (sorted by frequency)."""
    # here, not at module level: the CLI imports this module for the help text of
    # ``sweep``, and the relay engine (numba) is not needed for that
    from ..relay.batch import ModalBatch, batch_checks, batch_crossings
    from ..relay.crossings import LocusCrossing
    from ..relay.cycles import build_limit_cycle

    K = len(systems)
    if harmonics != "exact":
        return [_serial_point(rs, band, harmonics) for rs in systems]
    batch = ModalBatch(systems)
    out = [None] * K
    bad = np.flatnonzero(~batch.ok)
    for p in bad:
        out[p] = _serial_point(systems[p], band, "exact")
    pts = np.flatnonzero(batch.ok)
    for p in pts:
        out[p] = []
    if pts.size == 0:
        return out
    cp, cw, re, bound, slope = batch_crossings(batch, pts, band)
    # the castor's display states theta and delta (amplitude_deg, delta_amplitude_m)
    names = systems[0].state_names
    chk = batch_checks(batch, cp, cw, states=(names.index("theta"), names.index("delta")))
    for i in range(cp.size):
        p = int(cp[i])
        w = float(cw[i])
        if chk["fallback"][i]:
            cr = LocusCrossing(omega=w, frequency_hz=w / (2 * np.pi), period_s=2 * np.pi / w,
                               re_F=float(re[i]), bound=float(bound[i]),
                               on_negative_real_axis=bool(re[i] < 0), slope=float(slope[i]),
                               tsypkin_stable=bool(slope[i] > 0), harmonics="exact")
            out[p].append(_record_from_cycle(build_limit_cycle(systems[p], cr)))
            continue
        valid = bool(chk["simple"][i] and chk["direction"][i] and not chk["sliding"][i])
        out[p].append({
            "frequency_hz": w / (2 * np.pi),
            "omega_rad_s": w,
            "re_F": float(re[i]),
            "tsypkin_stable": bool(slope[i] > 0),
            "amplitude_deg": float(np.degrees(chk["amp_states"][i, 0])),
            "delta_amplitude_m": float(chk["amp_states"][i, 1]),
            "amplitude_output": float(chk["amp_out"][i]),
            "simple": bool(chk["simple"][i]),
            "switch_direction_ok": bool(chk["direction"][i]),
            "sliding_at_switch": bool(chk["sliding"][i]),
            "switch_margin": float(chk["margin"][i]),
            "max_multiplier": float(chk["max_mult"][i]) if chk["has_mult"][i] else None,
            "orbitally_stable": bool(chk["stable"][i]) if chk["has_mult"][i] else None,
            "valid": valid,
        })
    return out


_NAN = float("nan")


def _empty_point():
    return {"has_oscillation": False, "kind": 0, "frequency_hz": _NAN, "amplitude_deg": _NAN,
            "mean_deg": _NAN, "sliding_percent": _NAN, "tsypkin_frequency_hz": _NAN,
            "tsypkin_amplitude_deg": _NAN, "n_crossings": 0, "n_stable_cycles": 0,
            "simple": False, "sliding_at_switch": False, "max_multiplier": _NAN,
            "orbit_symmetric": False, "periodic": False, "status": "", "transient_s": _NAN,
            "attractor_kind": "", "crossings": []}


def _select(rs, recs, what, max_amp):
    """The reported oscillation of one point (see the module docstring)."""
    pt = _empty_point()
    pt["crossings"] = recs
    pt["n_crossings"] = len(recs)
    pt["n_stable_cycles"] = sum(1 for r in recs if r["valid"] and r["orbitally_stable"])
    for rec in sorted(recs, key=lambda r: -r["frequency_hz"]):
        if rec["amplitude_deg"] > max_amp:
            continue
        chosen = None
        if rec["valid"] and rec["orbitally_stable"]:
            chosen = (1, rec["frequency_hz"], rec["amplitude_deg"], 0.0, 0.0, True)
        elif not rec["valid"] and what == "predict":
            if rec["sliding_at_switch"] and rec["tsypkin_stable"]:
                chosen = (2, rec["frequency_hz"], rec["amplitude_deg"], 0.0, _NAN, True)
        elif not rec["valid"] and what == "orbits":
            orb = _orbit_for(rs, rec)
            rec["sliding_orbit"] = None if orb is None else orb.to_dict()
            if orb is not None and orb.orbitally_stable:
                od = rec["sliding_orbit"]
                if od["peak_deg"] <= max_amp:
                    chosen = (3, od["frequency_hz"], od["amplitude_deg"], od["mean_deg"],
                              od["sliding_percent"], bool(od["symmetric"]))
        if chosen is None:
            continue
        kind, f, a, mean, sl, sym = chosen
        pt.update(has_oscillation=True, kind=kind, frequency_hz=f, amplitude_deg=a,
                  mean_deg=mean, sliding_percent=sl,
                  tsypkin_frequency_hz=rec["frequency_hz"],
                  tsypkin_amplitude_deg=rec["amplitude_deg"], simple=rec["simple"],
                  sliding_at_switch=rec["sliding_at_switch"],
                  max_multiplier=_NAN if rec["max_multiplier"] is None else rec["max_multiplier"],
                  orbit_symmetric=sym)
        break
    if what == "orbits" and not pt["has_oscillation"]:
        _census_point(rs, recs, max_amp, pt)
    return pt


def _census_point(rs, recs, max_amp, pt):
    """``kind = 5``: no stable cycle or orbit; the bounded attractor the census
    (:func:`castor_tsypkin.relay.census.attractor_census`) reaches from the
    highest-frequency crossing of amplitude ``<= max_amp`` (the one most of its followed
    directions reach)."""
    from ..relay.census import attractor_census
    from ..relay.filippov import FilippovFlow

    cands = [r for r in recs if r["amplitude_deg"] <= max_amp]
    if not cands:
        return
    rec = max(cands, key=lambda r: r["frequency_hz"])
    lc = _cycle_for(rs, rec)
    flow = FilippovFlow(rs)
    if not lc.valid:
        from ..relay.orbits import attach_sliding_orbits

        attach_sliding_orbits(lc, flow=flow)
    best = None
    for a in attractor_census(rs, [lc], flow=flow):
        if a.kind in ("rest", "divergence", "neutral_family") or a.amplitude_deg is None:
            continue
        if a.amplitude_deg > max_amp:
            continue
        if best is None or a.reached_fraction[0] > best.reached_fraction[0]:
            best = a
    if best is None:
        return
    pt.update(has_oscillation=True, kind=5, frequency_hz=best.frequency_hz,
              amplitude_deg=best.amplitude_deg, mean_deg=best.mean_deg,
              sliding_percent=best.sliding_percent,
              tsypkin_frequency_hz=rec["frequency_hz"],
              tsypkin_amplitude_deg=rec["amplitude_deg"], simple=rec["simple"],
              sliding_at_switch=rec["sliding_at_switch"],
              max_multiplier=_NAN if rec["max_multiplier"] is None else rec["max_multiplier"],
              orbit_symmetric=best.kind == "symmetric", attractor_kind=best.kind)


def _cycle_for(rs, rec):
    """The :class:`~castor_tsypkin.relay.cycles.LimitCycle` of the crossing ``rec``."""
    from ..relay.crossings import LocusCrossing
    from ..relay.cycles import build_limit_cycle

    w = rec["omega_rad_s"]
    cr = LocusCrossing(omega=w, frequency_hz=w / (2 * np.pi), period_s=2 * np.pi / w,
                       re_F=rec["re_F"], bound=_NAN, on_negative_real_axis=rec["re_F"] < 0,
                       slope=_NAN, tsypkin_stable=rec["tsypkin_stable"], harmonics="exact")
    return build_limit_cycle(rs, cr)


def _orbit_for(rs, rec):
    """``sliding_orbit`` of the crossing ``rec``, exactly as ``predict()`` computes it."""
    from ..relay.crossings import LocusCrossing
    from ..relay.cycles import build_limit_cycle
    from ..relay.orbits import attach_sliding_orbits

    w = rec["omega_rad_s"]
    cr = LocusCrossing(omega=w, frequency_hz=w / (2 * np.pi), period_s=2 * np.pi / w,
                       re_F=rec["re_F"], bound=_NAN, on_negative_real_axis=rec["re_F"] < 0,
                       slope=_NAN, tsypkin_stable=rec["tsypkin_stable"], harmonics="exact")
    lc = build_limit_cycle(rs, cr)
    attach_sliding_orbits(lc)
    return lc.sliding_orbit


def _simulate_point(params, kwargs, threshold_deg):
    from ..relay.simulation import simulate

    pt = _empty_point()
    kw = {"initial": "small"}
    kw.update(kwargs or {})
    res = simulate(params, **kw)
    pt["status"] = res.status
    st = res.steady
    if res.status == "ok" and st is not None:
        pt.update(frequency_hz=st.frequency_hz, amplitude_deg=st.amplitude_deg,
                  mean_deg=st.mean_deg, sliding_percent=st.sliding_percent,
                  periodic=bool(st.periodic))
        pt["has_oscillation"] = bool(st.amplitude_deg > threshold_deg)
        pt["kind"] = 4 if pt["has_oscillation"] else 0
        pt["transient_s"] = transient_time(res)
    return pt


def transient_time(res, band=0.1):
    """Length of the transient of a castor simulation [s].

    The envelope of ``|theta|`` (its maximum over a sliding window of one steady period)
    is compared with the steady peak; the transient ends at the last time the two differ
    by more than ``band`` (10 %) of the peak.  This measures both the decay of a large
    start (cases 1-21) and the build-up from an infinitesimal one (cases 22-25).
    NaN when there is no steady state.

    Parameters
    ----------
    res : SimulationResult
        A castor simulation with a steady state.
    band : float
        The relative band around the steady peak.

    Returns
    -------
    float
        The transient [s], or NaN.
    """
    from scipy.ndimage import maximum_filter1d

    st = res.steady
    if st is None or st.peak_deg is None or not st.peak_deg > 0:
        return _NAN
    t = res.t
    th = np.abs(np.degrees(res.x[:, 0]))
    dt = np.median(np.diff(t))
    win = max(3, int(np.ceil(st.period_s / dt)))
    env = maximum_filter1d(th, size=win, origin=-(win // 2))   # max over [t, t + T)
    ok = t <= t[-1] - st.period_s
    off = ok & (np.abs(env - st.peak_deg) > band * st.peak_deg)
    idx = np.flatnonzero(off)
    return float(t[idx[-1]]) if idx.size else 0.0


def _chunk_worker(task):
    """Evaluate one chunk (top-level so that process pools can pickle it)."""
    params_list, cfg = task
    what = cfg["what"]
    if what == "simulate":
        return [_simulate_point(p, cfg["simulate_kwargs"], cfg["sim_threshold_deg"])
                for p in params_list]
    systems = [p.relay_system() for p in params_list]
    recs = _predict_chunk(systems, cfg["band_hz"], cfg["harmonics"])
    return [_select(rs, r, what, cfg["max_amplitude_deg"]) for rs, r in zip(systems, recs)]


# =========================================================================== result
_ARRAY_KEYS = ("has_oscillation", "kind", "frequency_hz", "amplitude_deg", "mean_deg",
               "sliding_percent", "tsypkin_frequency_hz", "tsypkin_amplitude_deg",
               "n_crossings", "n_stable_cycles", "simple", "sliding_at_switch",
               "max_multiplier", "orbit_symmetric", "periodic", "status", "transient_s")
_DTYPES = {"has_oscillation": bool, "kind": int, "n_crossings": int, "n_stable_cycles": int,
           "simple": bool, "sliding_at_switch": bool, "orbit_symmetric": bool, "periodic": bool,
           "status": object}


@dataclass(eq=False)
class SweepResult:
    """Results of :func:`sweep` on a parameter grid.

    Every array attribute has the grid's shape ``tuple(len(v) for v in axes.values())``
    (axis ``i`` of the arrays is the ``i``-th swept name).

    Attributes
    ----------
    base : CastorParameters
        The castor the sweep starts from.
    axes : dict of str -> ndarray
        Swept names (CastorParameters fields or :data:`SWEEP_ALIASES`) and their values,
        in grid order; units in :data:`AXIS_UNITS`.
    what : str
        ``"predict"``, ``"orbits"`` or ``"simulate"``.
    band_hz : tuple of float
        Frequency band searched [Hz] (prediction).
    harmonics : "exact" or int
        Locus used.
    max_amplitude_deg : float
        Peak ``|theta|`` [deg] above which a cycle is not counted (small-angle limit).
    has_oscillation : ndarray of bool
        A plausible steady oscillation exists (definition in the module docstring).
    kind : ndarray of int
        How it was established: 0 none, 1 valid orbitally stable symmetric cycle,
        2 sliding at the switch (orbit not computed), 3 stable Filippov orbit,
        4 simulated steady oscillation (see :data:`KIND_NAMES`).
    frequency_hz : ndarray of float
        Frequency of the reported oscillation [Hz] (NaN where none).
    amplitude_deg : ndarray of float
        Its theta amplitude [deg]: peak ``|theta|`` of a symmetric cycle, half
        peak-to-peak of an orbit or a simulated steady state.
    mean_deg : ndarray of float
        Time average of theta [deg] (0 for symmetric cycles; NaN for kind 2).
    sliding_percent : ndarray of float
        Share of the period spent sliding [%] (orbits and simulations; 0 for kind 1).
    tsypkin_frequency_hz, tsypkin_amplitude_deg : ndarray of float
        The symmetric Tsypkin cycle of the selected crossing [Hz, deg].
    n_crossings : ndarray of int
        Number of crossings (45) of the locus in the band.
    n_stable_cycles : ndarray of int
        Crossings whose symmetric cycle is valid and orbitally stable.
    simple, sliding_at_switch : ndarray of bool
        Checks of the selected crossing (one switch per half period; sliding by (32)).
    max_multiplier : ndarray of float
        Largest Floquet multiplier of the selected valid cycle (NaN otherwise).
    orbit_symmetric : ndarray of bool
        The reported orbit is symmetric (``x(t + T/2) = -x(t)``).
    periodic : ndarray of bool
        Simulation only: the steady state repeated to ``periodic_rtol``.
    status : ndarray of str
        Simulation only: ``"ok"``, ``"diverged"`` or ``"zeno"``.
    transient_s : ndarray of float
        Simulation only: duration of the transient [s] (:func:`transient_time`).
    crossings : ndarray of object
        Per point, the list of crossing records (dicts: frequency_hz, amplitude_deg,
        tsypkin_stable, simple, sliding_at_switch, switch_margin, max_multiplier,
        orbitally_stable, valid, ... and ``sliding_orbit`` where computed).
    elapsed_s : float
        Wall-clock time of the sweep [s].
    """

    base: object
    axes: dict
    what: str
    band_hz: tuple
    harmonics: object
    max_amplitude_deg: float
    has_oscillation: np.ndarray
    kind: np.ndarray
    frequency_hz: np.ndarray
    amplitude_deg: np.ndarray
    mean_deg: np.ndarray
    sliding_percent: np.ndarray
    tsypkin_frequency_hz: np.ndarray
    tsypkin_amplitude_deg: np.ndarray
    n_crossings: np.ndarray
    n_stable_cycles: np.ndarray
    simple: np.ndarray
    sliding_at_switch: np.ndarray
    max_multiplier: np.ndarray
    orbit_symmetric: np.ndarray
    periodic: np.ndarray
    status: np.ndarray
    transient_s: np.ndarray
    crossings: np.ndarray
    elapsed_s: float = 0.0
    notes: list = field(default_factory=list)

    @property
    def names(self) -> tuple:
        """Swept names, in grid order."""
        return tuple(self.axes)

    @property
    def shape(self) -> tuple:
        """Grid shape."""
        return tuple(len(v) for v in self.axes.values())

    @property
    def size(self) -> int:
        """Number of grid points."""
        return int(np.prod(self.shape))

    def assignment(self, index) -> dict:
        """``{name: value}`` of the grid point at ``index`` (a tuple, or flat int)."""
        if np.ndim(index) == 0:
            index = np.unravel_index(int(index), self.shape)
        return {n: float(v[i]) for (n, v), i in zip(self.axes.items(), index)}

    def params(self, index):
        """The :class:`CastorParameters` of the grid point at ``index``."""
        return self.base.replace(**point_changes(self.base, self.assignment(index)))

    def plot(self, ax=None, **kwargs):
        """Plot the sweep; see :func:`castor_tsypkin.plotting.sweep_plot.sweep_plot`.

        Returns
        -------
        PlotResult
        """
        from ..plotting.sweep_plot import sweep_plot

        return sweep_plot(self, ax=ax, **kwargs)

    def to_dict(self, crossings=False) -> dict:
        """JSON-ready dict: axes, settings and every array as nested lists.

        ``crossings=True`` adds the per-point crossing records.  The arrays are
        ``None`` (JSON null) where a point has no value, as ``has_oscillation`` and
        ``kind`` say (NaN in the arrays).
        """
        d = {
            "base": self.base.to_dict(),
            "axes": {n: v.tolist() for n, v in self.axes.items()},
            "units": {n: AXIS_UNITS.get(n, "") for n in self.axes},
            "what": self.what,
            "band_hz": list(self.band_hz),
            "harmonics": self.harmonics,
            "max_amplitude_deg": self.max_amplitude_deg,
            "shape": list(self.shape),
            "elapsed_s": self.elapsed_s,
        }
        for k in _ARRAY_KEYS:
            d[k] = getattr(self, k).tolist()
        if crossings:
            d["crossings"] = self.crossings.tolist()
        return json_ready(d)

    def _repr_html_(self):
        osc = self.has_oscillation
        rows = [("base", self.base.name or "castor"), ("what", self.what),
                ("points", self.size), ("with oscillation", int(osc.sum())),
                ("elapsed [s]", self.elapsed_s)]
        rows += [(f"{n} [{AXIS_UNITS.get(n, '')}]", [float(v.min()), float(v.max()), v.size])
                 for n, v in self.axes.items()]
        if osc.any():
            rows += [("amplitude [deg]", [float(np.nanmin(self.amplitude_deg[osc])),
                                          float(np.nanmax(self.amplitude_deg[osc]))]),
                     ("frequency [Hz]", [float(np.nanmin(self.frequency_hz[osc])),
                                         float(np.nanmax(self.frequency_hz[osc]))])]
        header = body = None
        if len(self.axes) == 1 and self.size <= 60:
            (name, vals), = self.axes.items()
            header = [name, "oscillation", "kind", "f [Hz]", "amplitude [deg]", "sliding %"]
            body = [[float(v), bool(osc[i]), int(self.kind[i]),
                     json_ready(self.frequency_hz[i]), json_ready(self.amplitude_deg[i]),
                     json_ready(self.sliding_percent[i])] for i, v in enumerate(vals)]
        return html_table("SweepResult", rows, header=header, body=body or (),
                          notes=self.notes)

    def __str__(self):
        ax = ", ".join(f"{n} [{AXIS_UNITS.get(n, '')}] {v.min():g}..{v.max():g} ({v.size})"
                       for n, v in self.axes.items())
        osc = int(self.has_oscillation.sum())
        lines = [f"Sweep of {self.base.name or 'castor'} ({self.what}) over {ax}: "
                 f"{self.size} point(s) in {self.elapsed_s:.2f} s",
                 f"  oscillation at {osc}/{self.size} points"]
        if osc:
            a = self.amplitude_deg[self.has_oscillation]
            f = self.frequency_hz[self.has_oscillation]
            lines.append(f"  amplitude {np.nanmin(a):.4g}..{np.nanmax(a):.4g} deg, "
                         f"frequency {np.nanmin(f):.4g}..{np.nanmax(f):.4g} Hz")
        if len(self.axes) == 1 and self.size <= 60:
            (name, vals), = self.axes.items()
            lines.append(f"  {name:>14} {'osc':>4} {'kind':>4} {'f [Hz]':>9} {'amp [deg]':>10} "
                         f"{'mean':>8} {'slide %':>8} {'#cross':>6}")
            for i, v in enumerate(vals):
                lines.append(
                    f"  {v:14.6g} {('yes' if self.has_oscillation[i] else 'no'):>4} "
                    f"{self.kind[i]:4d} {_cell(self.frequency_hz[i], '9.4f')} "
                    f"{_cell(self.amplitude_deg[i], '10.4g')} "
                    f"{_cell(self.mean_deg[i], '8.3g')} {_cell(self.sliding_percent[i], '8.3g')} "
                    f"{self.n_crossings[i]:6d}")
            if not np.all(np.isfinite(np.r_[self.frequency_hz, self.amplitude_deg, self.mean_deg,
                                            self.sliding_percent])):
                lines.append("  (—: no oscillation at that point, or a quantity not computed "
                             "for its kind)")
        return "\n".join(lines)


def _cell(value, fmt):
    """A table cell: the number, or a right-aligned ``—`` where there is none (NaN)."""
    width = int(fmt.split(".")[0])
    return f"{value:{fmt}}" if np.isfinite(value) else f"{'—':>{width}}"


# ============================================================================ sweep
def _progress_fn(progress):
    if progress is None or progress is False:
        return None
    if progress is True:
        t0 = time.perf_counter()

        def report(done, total):
            print(f"sweep: {done}/{total} points ({100.0 * done / total:.0f}%), "
                  f"{time.perf_counter() - t0:.1f} s", file=sys.stderr, flush=True)
        return report
    if callable(progress):
        return progress
    raise TypeError("progress must be None, True or a callable(done, total)")



def _run_chunks(tasks, executor, report, total):
    """The results of :func:`_chunk_worker` for every task, in order: serially
    (``executor`` None or ``"serial"``) or on ``executor``, reporting the points done.
    On Ctrl-C (or any error) the queued chunks are dropped."""
    results = [None] * len(tasks)
    done = 0
    if executor is None or executor == "serial":
        for i, t in enumerate(tasks):
            results[i] = _chunk_worker(t)
            done += len(t[0])
            if report:
                report(done, total)
        return results
    from concurrent.futures import as_completed

    futs = {executor.submit(_chunk_worker, t): i for i, t in enumerate(tasks)}
    try:
        for fut in as_completed(futs):
            i = futs[fut]
            results[i] = fut.result()
            done += len(tasks[i][0])
            if report:
                report(done, total)
    except BaseException:
        for f in futs:
            f.cancel()
        raise
    return results

def sweep(base_params, axes, *, what="predict", executor=None, chunk_size=DEFAULT_CHUNK,
          progress=None, band_hz=(1.0, 40.0), harmonics="exact", simulate_kwargs=None,
          max_amplitude_deg=30.0, sim_threshold_deg=0.01, workers=2) -> SweepResult:
    """Evaluate a castor over the outer product of parameter axes.

    Parameters
    ----------
    base_params : CastorParameters
        Starting castor (e.g. ``paper_case(5)``).
    axes : dict of str -> array_like
        ``{name: values}``; names are CastorParameters fields or :data:`SWEEP_ALIASES`
        (``"t_prime"`` is an explicit t' [m]).  Several names form a full grid, in order.
    what : {"predict", "orbits", "simulate"}
        What to compute at every point (module docstring).
    executor : concurrent.futures.Executor, "serial" or None
        Runs the chunks (``submit`` is all that is used, so a dask
        ``Client.get_executor()`` works).  ``None``: a 2-worker ``ProcessPoolExecutor``
        when there is more than one chunk, else in-process; ``"serial"``: in-process.
    chunk_size : int
        Parameter points per chunk (the batching unit).
    progress : None, True or callable(done, total)
        ``True`` prints progress lines on stderr.
    band_hz : (float, float)
        Band searched for crossings [Hz].
    harmonics : "exact" or int
        Locus; a truncated locus uses the serial path per point.
    simulate_kwargs : dict, optional
        Keyword arguments of :func:`~castor_tsypkin.relay.simulation.simulate` for
        ``what="simulate"`` (default ``initial="small"``).
    max_amplitude_deg : float
        Cycles with larger peak ``|theta|`` [deg] are not counted.
    sim_threshold_deg : float
        Simulated steady amplitude [deg] above which a point oscillates.
    workers : int
        Workers of the default process pool.

    Returns
    -------
    SweepResult

    Raises
    ------
    ValueError
        Unknown name (the message lists the known ones), empty or non-numeric values,
        a value the castor rejects, or a bad ``what``/band/harmonics.
    """
    from ..relay.crossings import check_band
    from ..relay.locus import parse_harmonics

    t0 = time.perf_counter()
    if what not in _WHAT:
        raise ValueError(f"what must be one of {', '.join(_WHAT)}, got {what!r}")
    if not isinstance(axes, dict) or not axes:
        raise ValueError("axes must be a non-empty dict {name: values}")
    band = check_band(band_hz)
    N = parse_harmonics(harmonics)
    if what == "orbits" and N != "exact":
        raise ValueError("what='orbits' needs the exact locus")
    ax = {}
    for name, values in axes.items():
        _canonical(name)
        try:
            arr = np.atleast_1d(np.asarray(values, dtype=float)).ravel()
        except (TypeError, ValueError):
            raise ValueError(f"sweep values of {name} must be numbers, got {values!r}") from None
        if arr.size == 0:
            raise ValueError(f"sweep values of {name} are empty")
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"sweep values of {name} must be finite, got {arr.tolist()}")
        ax[name] = arr
    from ..relay.domains import check_sweep_size

    check_sweep_size([a.size for a in ax.values()])   # before the grid is built
    chunk_size = int(chunk_size)
    if chunk_size < 1:
        raise ValueError(f"chunk_size must be >= 1, got {chunk_size}")
    names = list(ax)
    params_list = []
    for combo in itertools.product(*ax.values()):
        params_list.append(base_params.replace(**point_changes(base_params,
                                                                dict(zip(names, combo)))))
    total = len(params_list)
    cfg = {"what": what, "band_hz": band, "harmonics": N, "simulate_kwargs": simulate_kwargs,
           "max_amplitude_deg": float(max_amplitude_deg),
           "sim_threshold_deg": float(sim_threshold_deg)}
    chunks = [params_list[i:i + chunk_size] for i in range(0, total, chunk_size)]
    tasks = [(c, cfg) for c in chunks]
    report = _progress_fn(progress)
    from .workers import owned_pool

    # our own pool unless one is given (Ctrl-C kills its workers: workers.owned_pool)
    own = max(1, min(int(workers), len(tasks))) if executor is None and len(tasks) > 1 else None
    with owned_pool(own) as pool:
        results = _run_chunks(tasks, pool or executor, report, total)
    points = [pt for r in results for pt in r]
    shape = tuple(v.size for v in ax.values())
    arrays = {}
    for k in _ARRAY_KEYS:
        arrays[k] = np.array([pt[k] for pt in points], dtype=_DTYPES.get(k, float)).reshape(shape)
    cr = np.empty(total, dtype=object)
    for i, pt in enumerate(points):
        cr[i] = pt["crossings"]
    return SweepResult(base=base_params, axes=ax, what=what, band_hz=band, harmonics=N,
                       max_amplitude_deg=float(max_amplitude_deg), crossings=cr.reshape(shape),
                       elapsed_s=time.perf_counter() - t0, **arrays)
