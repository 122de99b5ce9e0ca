r"""The relay autotuning experiment (Åström–Hägglund), predicted exactly.

A process ``G(p) e^{-p tau}`` is put under relay feedback (height ``d``, hysteresis
``eps``).  The experiment's oscillation (period ``P``, amplitude ``a``) is read as the
ultimate point through the describing function (DF):

* ``Ku_DF = 4 d / (pi a)`` and ``Tu_DF = P``.

:func:`relay_autotune` computes the oscillation exactly (the exact delayed cycle of
:mod:`castor_tsypkin.relay.delay`, which the event-exact simulator confirms), the true
ultimate point (lowest frequency where ``G(i w) e^{-i w tau}`` crosses the negative real
axis, i.e. its phase is -180 deg: ``Ku = 1/|G(i wu)|``, ``Tu = 2 pi/wu``), the errors of
the DF estimates, and PID settings by Ziegler–Nichols and Tyreus–Luyben from both.

:func:`identify_fopdt` solves the inverse problem for a first-order process with dead
time ``K e^{-Ls}/(Ts + 1)``: from a measured period ``P``, amplitude ``a`` and the static
gain ``K`` it inverts the exact cycle conditions (see
:func:`~castor_tsypkin.relay.delay.fopdt_relay_cycle` for their derivation):

.. math::

    \frac{L}{T} = \ln\frac{K d - \varepsilon}{K d - a},\qquad
    T = \frac{P/2}{L/T + \ln\frac{K d + a}{K d - \varepsilon}},

which for ``eps = 0`` is ``P = 2 T ln(2 e^{L/T} - 1)`` and ``a = K d (1 - e^{-L/T})``.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq

from .delay import build_delayed_cycle, delayed_default_band, iter_delayed_crossings
from .kinds import check_supported
from .system import RelaySystem, _finite_positive, as_relay_system, tf_relay_system

__all__ = ["relay_autotune", "AutotuneResult", "ultimate_point", "pid_rules",
           "identify_fopdt", "FOPDTModel"]

#: PID rules from the ultimate point: name -> (Kp/Ku, Ti/Tu, Td/Tu)
PID_RULES = {
    "ziegler_nichols": (0.6, 0.5, 0.125),
    "tyreus_luyben": (1.0 / 2.2, 2.2, 1.0 / 6.3),
}
#: PI rules from the ultimate point: name -> (Kp/Ku, Ti/Tu)
PI_RULES = {
    "ziegler_nichols": (0.45, 1.0 / 1.2),
    "tyreus_luyben": (1.0 / 3.2, 2.2),
}


def pid_rules(Ku, Tu) -> dict:
    """PID and PI settings from an ultimate gain ``Ku`` and period ``Tu`` [s].

    Ziegler–Nichols: PID ``Kp = 0.6 Ku, Ti = Tu/2, Td = Tu/8``; PI ``0.45 Ku, Tu/1.2``.
    Tyreus–Luyben: PID ``Kp = Ku/2.2, Ti = 2.2 Tu, Td = Tu/6.3``; PI ``Ku/3.2, 2.2 Tu``.
    Each entry has ``kp``, ``ti_s``, ``td_s`` and the parallel gains ``ki = kp/ti``
    [1/s] and ``kd = kp td`` [s].
    """
    out = {}
    for name, (a, b, c) in PID_RULES.items():
        kp, ti, td = a * Ku, b * Tu, c * Tu
        out[name] = {"pid": {"kp": kp, "ti_s": ti, "td_s": td, "ki": kp / ti, "kd": kp * td}}
        a2, b2 = PI_RULES[name]
        kp2, ti2 = a2 * Ku, b2 * Tu
        out[name]["pi"] = {"kp": kp2, "ti_s": ti2, "td_s": 0.0, "ki": kp2 / ti2, "kd": 0.0}
    return out


def _G(rs: RelaySystem, w):
    """``G(i w) e^{-i w tau}`` from the state-space form (exact linear algebra)."""
    w = np.atleast_1d(np.asarray(w, float))
    n = rs.n_states
    M = 1j * w[:, None, None] * np.eye(n)[None] - rs.A[None]
    rhs = np.broadcast_to(rs.B.astype(complex)[:, None], (w.size, n, 1))
    out = np.linalg.solve(M, rhs)[..., 0] @ rs.C
    return out * np.exp(-1j * w * rs.delay)


def ultimate_point(sys, delay=None, band_hz=None):
    """The lowest frequency where ``G(i w) e^{-i w tau}`` crosses the negative real axis.

    Returns
    -------
    omega_u [rad/s], Ku, Tu [s] : float
        ``nan`` when there is no such crossing in the band.
    """
    rs = as_relay_system(sys, delay=delay)
    lo_hz, hi_hz = delayed_default_band(rs) if band_hz is None else band_hz
    lo, hi = 2 * np.pi * lo_hz, 2 * np.pi * hi_hz
    grid = np.geomspace(lo, hi, 4000)
    if rs.delay > 0:
        grid = np.union1d(grid, np.linspace(lo, hi, int(min(2e5, (hi - lo) * rs.delay * 8))))
    Gw = _G(rs, grid)
    im, re = Gw.imag, Gw.real
    k = np.flatnonzero((np.sign(im[:-1]) * np.sign(im[1:]) < 0) & (re[:-1] + re[1:] < 0))
    for i in k:
        wu = brentq(lambda w: float(_G(rs, w)[0].imag), grid[i], grid[i + 1], xtol=1e-300,
                    rtol=4 * np.finfo(float).eps, maxiter=200)
        g = _G(rs, wu)[0]
        if g.real < 0:
            return float(wu), float(1.0 / abs(g)), float(2 * np.pi / wu)
    return float("nan"), float("nan"), float("nan")


@dataclass(eq=False)
class AutotuneResult:
    """The relay autotuning experiment of a loop with dead time, predicted exactly.

    Attributes
    ----------
    system : RelaySystem
    cycle : DelayedLimitCycle
        The relay oscillation (the stable cycle of lowest frequency).
    period_s, amplitude_output : float
        Its period [s] and amplitude (max ``|y|``).
    df_ultimate_gain, df_ultimate_period_s : float
        DF estimates ``4 d / (pi a)`` and ``P``.
    ultimate_gain, ultimate_period_s, ultimate_omega : float
        The true ultimate point (phase of ``G(i w) e^{-i w tau}`` = -180 deg).
    df_gain_error_percent, df_period_error_percent : float
        ``100 (DF / true - 1)``.
    pid_from_df, pid_from_true : dict
        :func:`pid_rules` of both.
    notes : list of str
    """

    system: RelaySystem
    cycle: object
    period_s: float
    amplitude_output: float
    df_ultimate_gain: float
    df_ultimate_period_s: float
    ultimate_gain: float
    ultimate_period_s: float
    ultimate_omega: float
    pid_from_df: dict
    pid_from_true: dict
    identified: object = None
    notes: list = field(default_factory=list)

    @property
    def df_gain_error_percent(self):
        return 100.0 * (self.df_ultimate_gain / self.ultimate_gain - 1.0)

    @property
    def df_period_error_percent(self):
        return 100.0 * (self.df_ultimate_period_s / self.ultimate_period_s - 1.0)

    def to_dict(self) -> dict:
        """JSON-ready summary (the keys of ``castor-tsypkin autotune --json``)."""
        c = self.cycle
        return {
            "system": self.system.name, "delay_s": self.system.delay,
            "relay_height": self.system.relay_height, "hysteresis": self.system.hysteresis,
            "period_s": self.period_s, "frequency_hz": 1.0 / self.period_s,
            "amplitude_output": self.amplitude_output,
            "cycle_multipliers": None if c.multipliers is None else
            [float(v) for v in c.multipliers],
            "cycle_orbitally_stable": c.orbitally_stable,
            "pending_switches": getattr(c, "pending_switches", 1),
            "df_ultimate_gain": self.df_ultimate_gain,
            "df_ultimate_period_s": self.df_ultimate_period_s,
            "ultimate_gain": self.ultimate_gain, "ultimate_period_s": self.ultimate_period_s,
            "ultimate_omega_rad_s": self.ultimate_omega,
            "df_gain_error_percent": self.df_gain_error_percent,
            "df_period_error_percent": self.df_period_error_percent,
            "pid": {"from_df": self.pid_from_df, "from_true": self.pid_from_true},
            "identified": None if self.identified is None else self.identified.to_dict(),
            "notes": list(self.notes),
        }

    def __str__(self):
        lines = [
            f"relay autotuning of {self.system.name or 'relay loop'} (delay "
            f"{self.system.delay:g} s, relay +-{self.system.relay_height:g}, hysteresis "
            f"{self.system.hysteresis:g})",
            f"  relay oscillation (exact): period {self.period_s:.8g} s, amplitude "
            f"{self.amplitude_output:.8g}",
            f"  ultimate gain   DF {self.df_ultimate_gain:.6g}   true "
            f"{self.ultimate_gain:.6g}   DF error {self.df_gain_error_percent:+.3f} %",
            f"  ultimate period DF {self.df_ultimate_period_s:.6g} s true "
            f"{self.ultimate_period_s:.6g} s DF error {self.df_period_error_percent:+.3f} %",
            "  PID settings (kp, ti [s], td [s]):"]
        for rule in PID_RULES:
            for src, tab in (("DF", self.pid_from_df), ("true", self.pid_from_true)):
                p = tab[rule]["pid"]
                lines.append(f"    {rule:16s} from {src:4s}: kp={p['kp']:.5g} "
                             f"ti={p['ti_s']:.5g} td={p['td_s']:.5g}")
        if self.identified is not None:
            lines.append(f"  identified: {self.identified}")
        lines.extend(f"  note: {n}" for n in self.notes)
        return "\n".join(lines)

    def _repr_html_(self):
        d = self.to_dict()
        rows = "".join(f"<tr><td>{k}</td><td>{d[k]:.6g}</td></tr>" for k in (
            "period_s", "amplitude_output", "df_ultimate_gain", "ultimate_gain",
            "df_ultimate_period_s", "ultimate_period_s", "df_gain_error_percent",
            "df_period_error_percent"))
        return f"<table><caption>relay autotuning (exact)</caption>{rows}</table>"

    def plot(self, ax=None, **kwargs):
        """See :func:`castor_tsypkin.plotting.autotune_plot.autotune_plot`."""
        from ..plotting.autotune_plot import autotune_plot

        return autotune_plot(self, ax=ax, **kwargs)


def relay_autotune(sys, delay=None, relay_height=None, hysteresis=None, band_hz=None):
    """Predict the relay autotuning experiment of ``G(p) e^{-p delay}`` exactly.

    Parameters
    ----------
    sys : RelaySystem or python-control LTI (strictly proper)
    delay : float, optional
        Dead time [s] (default the system's own).
    relay_height, hysteresis : float, optional
        Relay ``d`` and ``eps`` (default the system's).
    band_hz : (float, float), optional
        Band searched for the oscillation and the ultimate point.

    Returns
    -------
    AutotuneResult

    Raises
    ------
    ValueError
        If the loop has no stable relay oscillation in the band.
    """
    rs = as_relay_system(sys, relay_height, hysteresis, delay=delay)
    check_supported(rs, "the relay autotuning experiment")
    band = delayed_default_band(rs) if band_hz is None else band_hz
    cyc = None
    if rs.delay > 0:
        cands = (build_delayed_cycle(rs, cr) for cr in iter_delayed_crossings(rs, band))
    else:   # delay-free: the delay-free cycles, with their sliding check (32)
        from .crossings import locus_crossings
        from .cycles import build_limit_cycles

        cands = iter(build_limit_cycles(rs, locus_crossings(rs, band)))
    for c in cands:      # ascending frequency
        if c.valid and c.orbitally_stable:
            cyc = c
            break
    if cyc is None:
        raise ValueError(f"no stable relay oscillation of {rs.name or 'the loop'} in "
                         f"{band[0]:g}-{band[1]:g} Hz")
    notes = []
    if rs.delay == 0:
        notes.append("delay = 0: the relay oscillation is the delay-free exact cycle")
    a, P = cyc.amplitude_output, cyc.period_s
    d = rs.relay_height
    ku_df = 4.0 * d / (np.pi * a)
    wu, ku, tu = ultimate_point(rs, band_hz=band)
    if not np.isfinite(wu):
        notes.append("no phase crossover (-180 deg) in the band: no true ultimate point")
    return AutotuneResult(
        system=rs, cycle=cyc, period_s=float(P), amplitude_output=float(a),
        df_ultimate_gain=float(ku_df), df_ultimate_period_s=float(P), ultimate_gain=ku,
        ultimate_period_s=tu, ultimate_omega=wu, pid_from_df=pid_rules(ku_df, P),
        pid_from_true=pid_rules(ku, tu), notes=notes)


@dataclass(frozen=True)
class FOPDTModel:
    """First-order process with dead time ``K e^{-L s}/(T s + 1)``.

    Attributes
    ----------
    K : float
        Static gain (units of y per unit of w).
    T : float
        Time constant [s].
    L : float
        Dead time [s].
    """

    K: float
    T: float
    L: float

    def relay_system(self, relay_height=1.0, hysteresis=0.0) -> RelaySystem:
        """The relay loop around this process."""
        return tf_relay_system([self.K], [self.T, 1.0], relay_height=relay_height,
                               hysteresis=hysteresis, delay=self.L)

    def to_dict(self) -> dict:
        return {"K": self.K, "T_s": self.T, "L_s": self.L}

    def __str__(self):
        return f"FOPDT K={self.K:.8g}, T={self.T:.8g} s, L={self.L:.8g} s"


def identify_fopdt(period, amplitude, static_gain, relay_height=1.0, hysteresis=0.0):
    """FOPDT ``(K, T, L)`` from a relay experiment, inverting the exact cycle conditions.

    Parameters
    ----------
    period : float
        Measured period ``P`` [s].
    amplitude : float
        Measured amplitude ``a`` (max ``|y|``, units of y).
    static_gain : float
        ``K > 0``.
    relay_height, hysteresis : float
        ``d > 0`` and ``eps >= 0`` of the experiment.

    Returns
    -------
    FOPDTModel

    Raises
    ------
    ValueError
        When no FOPDT process gives this experiment: it needs ``eps < a < K d``.
    """
    P = _finite_positive("measured_period", period, "s")
    a = _finite_positive("measured_amplitude", amplitude, "units of y")
    K = _finite_positive("static_gain", static_gain, "units of y per unit of w")
    d = _finite_positive("relay_height", relay_height, "units of w")
    eps = _finite_positive("hysteresis", hysteresis, "units of y", allow_zero=True)
    Kd = K * d
    if not eps < a < Kd:
        raise ValueError(f"measured_amplitude must lie between the hysteresis {eps:g} and "
                         f"K d = {Kd:g} for a first-order process with dead time, got {a:g} "
                         f"[units of y]")
    from .domains import check_time

    check_time("measured_period", P)
    # rho = L/T = ln((Kd - eps)/(Kd - a)), ln((Kd + a)/(Kd - eps)): as log1p, exact to
    # rounding however close a is to eps or to K d
    rho = float(np.log1p((a - eps) / (Kd - a)))
    tail = float(np.log1p((a + eps) / (Kd - eps)))
    if not (rho > 0 and np.isfinite(rho)):
        raise ValueError(f"measured_amplitude = {a:g} is too close to the hysteresis {eps:g} "
                         f"against K d = {Kd:g} [units of y]: the dead time L/T = "
                         f"ln((K d - eps)/(K d - a)) rounds to 0 in double precision")
    T = 0.5 * P / (rho + tail)
    try:
        check_time("the identified time constant T", T)
        check_time("the identified dead time L", rho * T)
    except ValueError as exc:
        raise ValueError(f"the measured experiment (P = {P:g} s, a = {a:g}, K d = {Kd:g}) "
                         f"gives no FOPDT model in double precision's range: {exc}") from None
    if not T > 0:
        raise ValueError(f"the measured experiment (P = {P:g} s, a = {a:g}, K d = {Kd:g}) "
                         f"gives a time constant T = {T:g} s that underflows double precision")
    return FOPDTModel(float(K), float(T), float(rho * T))
