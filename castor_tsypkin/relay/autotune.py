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

import html
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq

from .._protocol import json_ready
from .crossings import check_band
from .delay import delayed_default_band
from .identify import FOPDTModel
from .kinds import analysis_for, loop_kind
from .system import RelaySystem, as_relay_system, finite_positive

__all__ = ["relay_autotune", "AutotuneResult", "ultimate_point", "pid_rules",
           "identify_fopdt", "FOPDTModel", "relay_autotune_log", "LogAutotuneResult",
           "cycle_log", "frequency_response"]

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

    Parameters
    ----------
    Ku : float
        Ultimate gain [units of u per unit of y].
    Tu : float
        Ultimate period [s].

    Returns
    -------
    dict
        ``{rule: {"pid": settings, "pi": settings}}`` for ``"ziegler_nichols"`` and
        ``"tyreus_luyben"``; each settings dict has ``kp``, ``ti_s``, ``td_s`` and the
        parallel gains ``ki = kp/ti`` [1/s] and ``kd = kp td`` [s].

    Examples
    --------
    >>> pid_rules(Ku=2.0, Tu=4.0)["ziegler_nichols"]["pid"]
    {'kp': 1.2, 'ti_s': 2.0, 'td_s': 0.5, 'ki': 0.6, 'kd': 0.6}
    """
    out = {}
    for name, (a, b, c) in PID_RULES.items():
        kp, ti, td = a * Ku, b * Tu, c * Tu
        out[name] = {"pid": {"kp": kp, "ti_s": ti, "td_s": td, "ki": kp / ti, "kd": kp * td}}
        a2, b2 = PI_RULES[name]
        kp2, ti2 = a2 * Ku, b2 * Tu
        out[name]["pi"] = {"kp": kp2, "ti_s": ti2, "td_s": 0.0, "ki": kp2 / ti2, "kd": 0.0}
    return out


def frequency_response(rs: RelaySystem, w):
    """``G(i w) e^{-i w tau}`` of the loop's plant from its state-space form (exact
    linear algebra: ``C (i w I - A)^-1 B``).

    Parameters
    ----------
    rs : RelaySystem
        The loop.
    w : array_like
        Frequencies [rad/s].

    Returns
    -------
    ndarray of complex
        One value per frequency (1-D).

    Examples
    --------
    >>> from castor_tsypkin.relay.system import tf_relay_system
    >>> frequency_response(tf_relay_system([1], [1, 1]), [1.0])     # 1/(i + 1)
    array([0.5-0.5j])
    """
    w = np.atleast_1d(np.asarray(w, float))
    n = rs.n_states
    M = 1j * w[:, None, None] * np.eye(n)[None] - rs.A[None]
    rhs = np.broadcast_to(rs.B.astype(complex)[:, None], (w.size, n, 1))
    out = np.linalg.solve(M, rhs)[..., 0] @ rs.C
    return out * np.exp(-1j * w * rs.delay)


_G = frequency_response


def ultimate_point(sys, delay=None, band_hz=None):
    """The lowest frequency where ``G(i w) e^{-i w tau}`` crosses the negative real axis.

    A grid of the band (geometric, and for a delay also linear in ``tau w``) brackets the
    sign changes of ``Im G``; the first with ``Re G < 0`` is refined by Brent's method.

    Parameters
    ----------
    sys : RelaySystem or python-control LTI
        The loop, or its plant.
    delay : float, optional
        Dead time [s]; default the system's own.
    band_hz : (float, float), optional
        ``(fmin, fmax)`` [Hz]; default :func:`~castor_tsypkin.relay.delay.delayed_default_band`.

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
    identification: object = None
    rules: list = field(default_factory=list)
    rule_responses: dict = field(default_factory=dict)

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
            "identification": None if self.identification is None else
            {k: v for k, v in self.identification.to_dict().items() if k != "identified"},
            "rules": list(self.rules),
            "controller": _controller_note() if self.rules else None,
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
        lines.extend(_rules_text(self.rules))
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


def relay_autotune(sys, delay=None, relay_height=None, hysteresis=None, band_hz=None,
                   model=None):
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
    model : {"auto", "fopdt", "sopdt", "ifopdt"}, optional
        Identify this model from the predicted experiment (its exact cycle, sampled as
        a log: :func:`cycle_log`) and tune the rules on it, with their robustness and
        responses on the identified model and on the true loop (``rules``).  Default
        none.

    Returns
    -------
    AutotuneResult

    Raises
    ------
    ValueError
        If the loop has no stable relay oscillation in the band.
    """
    rs = as_relay_system(sys, relay_height, hysteresis, delay=delay)
    if rs.input != 0.0:
        raise ValueError(f"input must be 0 for the predicted experiment, got {rs.input:g} "
                         "[units of y]: the experiment's log is in deviation variables "
                         "around the operating point, the relay acting on e = -y (a biased "
                         "experiment is --relay-levels HIGH LOW)")
    an = analysis_for(rs)   # the cycles of the loop's kind (relay shape, delay)
    band = an.default_band(rs) if band_hz is None else band_hz
    cyc = None
    if an.crossings is not None:
        # the classical relay, with or without delay: the cycles in ascending frequency,
        # built one by one up to the first stable one
        cands = (an.cycles(rs, [cr])[0] for cr in an.crossings(rs, check_band(band), "exact"))
    else:
        cands = iter(sorted(an.cycles(rs, an.candidates(rs, check_band(band), "exact")),
                            key=lambda c: c.frequency_hz))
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
    relay = rs.relay
    # the DF reading of the ultimate gain, |N(a)|: 4d/(pi a) for two positions (with or
    # without hysteresis), times sqrt(1 - (dead zone/a)^2) for three; a biased relay's
    # half swing d in 4d/(pi a), as the biased experiment is read
    ku_df = (abs(relay.describing_function(a)) if relay.is_symmetric
             else 4.0 * relay.height / (np.pi * a))
    wu, ku, tu = ultimate_point(rs, band_hz=band)
    if not np.isfinite(wu):
        notes.append("no phase crossover (-180 deg) in the band: no true ultimate point")
    res = AutotuneResult(
        system=rs, cycle=cyc, period_s=float(P), amplitude_output=float(a),
        df_ultimate_gain=float(ku_df), df_ultimate_period_s=float(P), ultimate_gain=ku,
        ultimate_period_s=tu, ultimate_omega=wu, pid_from_df=pid_rules(ku_df, P),
        pid_from_true=pid_rules(ku, tu), notes=notes)
    if model is not None:
        from .experiment import analyse_relay_log
        from .identify import identify_relay_log
        from .tuning import rule_table

        log = cycle_log(cyc)
        analysis = analyse_relay_log(log, hysteresis=rs.hysteresis)
        ident = identify_relay_log(analysis, model)
        res.identification = ident
        res.identified = ident.model
        res.rules, res.rule_responses, rnotes = rule_table(ident.model, true_plant=rs)
        res.notes.extend(rnotes)
    return res


def cycle_log(cycle, periods=6, samples_per_period=2000):
    """A :class:`~castor_tsypkin.relay.experiment.RelayLog` of an exact relay cycle of
    any relay shape: ``periods`` periods of ``y`` and of the relay output ``u`` (the
    cycle's ``waveforms().w``: for the symmetric relay ``-d`` from the switch at
    ``y = +eps`` rising for half a period, then ``+d``), sampled
    ``samples_per_period`` times a period, starting a tenth of a period before a
    switch (a log begins and ends between switches).

    Parameters
    ----------
    cycle : RelayCycle
        The cycle (its ``period_s`` and ``waveforms()``).
    periods : int, optional
        Number of periods logged.
    samples_per_period : int, optional
        Samples per period.

    Returns
    -------
    RelayLog
    """
    from .experiment import relay_log_from_arrays

    P = cycle.period_s
    n = int(samples_per_period)
    wf = cycle.waveforms(n + 1)
    t = (np.arange(periods * n) / n) * P - 0.1 * P
    k = np.mod(np.arange(periods * n) - int(round(0.1 * n)), n)
    y = wf.y[:-1][k]
    if loop_kind(cycle.system).shape == "two_position":
        # the symmetric relay: -d from the switch for half a period, then +d (a
        # DelayedLimitCycle's waveforms give the plant input as w, not the relay output)
        d = cycle.system.relay_height
        u = np.where(np.mod(t, P) < 0.5 * P, -d, d)
    else:
        u = wf.w[:-1][k]      # a pulse train's relay output, a level in every piece
    return relay_log_from_arrays(t, y, u, source="the predicted experiment (exact cycle)")


def _controller_note():
    from .tuning import CONTROLLER_NOTE

    return dict(CONTROLLER_NOTE)


def _rules_text(rules):
    if not rules:
        return []
    out = ["  tuning rules on the identified model (kp, ti [s], td [s]; Ms, GM, PM [deg]; "
           "IAE set-point, load; overshoot):"]
    for e in rules:
        def f(v, fmt=".4g"):
            return "-" if v is None else format(v, fmt)
        line = (f"    {e['rule']:16s} {e['type']:3s} kp={f(e['kp'])} ti={f(e['ti_s'])} "
                f"td={f(e['td_s'])}  Ms={f(e['Ms'])} GM={f(e['gain_margin'])} "
                f"PM={f(e['phase_margin_deg'])}  IAE {f(e['iae_setpoint'])}, "
                f"{f(e['iae_load'])}  overshoot {f(e['overshoot'])}")
        out.append(line)
        if "true_plant" in e:
            tp = e["true_plant"]
            out.append(f"    {'':16s}     on the true loop: Ms={f(tp['Ms'])} "
                       f"GM={f(tp['gain_margin'])} PM={f(tp['phase_margin_deg'])}  IAE "
                       f"{f(tp['iae_setpoint'])}, {f(tp['iae_load'])}  overshoot "
                       f"{f(tp['overshoot'])}")
    return out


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
    P = finite_positive("measured_period", period, "s")
    a = finite_positive("measured_amplitude", amplitude, "units of y")
    K = finite_positive("static_gain", static_gain, "units of y per unit of w")
    d = finite_positive("relay_height", relay_height, "units of w")
    eps = finite_positive("hysteresis", hysteresis, "units of y", allow_zero=True)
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


@dataclass(eq=False)
class LogAutotuneResult:
    """Relay autotuning from a measured log: the model, the rules, the diagnostics.

    Attributes
    ----------
    analysis : LogAnalysis
        The log's relay, switches, whole periods and diagnostics.
    identification : Identification
        The identified model, its fit and why it was chosen.
    df_ultimate_gain, df_ultimate_period_s : float
        The describing-function reading of the experiment: ``4 d/(pi a)`` (``d`` the
        relay's half swing, ``a`` the half peak-to-peak of ``y``) and the period.
    ultimate_gain, ultimate_period_s, ultimate_omega : float
        The identified model's exact ultimate point.
    rules : list of dict
        :func:`~castor_tsypkin.relay.tuning.rule_table` entries.
    rule_responses : dict
        ``(rule, type) -> (ClosedLoopResponse, None)``.
    notes : list of str
    """

    analysis: object
    identification: object
    df_ultimate_gain: float
    df_ultimate_period_s: float
    ultimate_gain: float
    ultimate_period_s: float
    ultimate_omega: float
    rules: list
    rule_responses: dict
    notes: list = field(default_factory=list)

    @property
    def identified(self):
        return self.identification.model

    @property
    def df_gain_error_percent(self):
        return 100.0 * (self.df_ultimate_gain / self.ultimate_gain - 1.0)

    @property
    def df_period_error_percent(self):
        return 100.0 * (self.df_ultimate_period_s / self.ultimate_period_s - 1.0)

    def diagnostics(self) -> dict:
        d = self.analysis.to_dict()
        idn = self.identification
        d["fit_residual"] = idn.fit_residual
        d["fit_residual_relative"] = idn.fit_residual_relative
        warnings = list(d.pop("warnings"))
        noise = self.analysis.noise_sigma
        if idn.fit_residual > 3.0 * noise + 1e-3 * self.analysis.amplitude:
            warnings.append(f"the {idn.model.kind.upper()} model fits the log to "
                            f"{100 * idn.fit_residual_relative:.3g} % of the amplitude RMS, "
                            f"more than 3 noise sigma ({3 * noise:.3g}): the process is not "
                            "of this form")
        d["warnings"] = warnings
        return d

    def to_dict(self) -> dict:
        """JSON-ready summary (the keys of ``castor-tsypkin autotune --log --json``)."""
        an = self.analysis
        idn = self.identification.to_dict()
        return json_ready({
            "source": an.log.source,
            "relay": {"high": an.relay.high, "low": an.relay.low,
                      "dead_zone": an.relay.dead_zone, "hysteresis": an.relay.hysteresis},
            "period_s": an.period_s, "amplitude_output": an.amplitude,
            "identified": idn.pop("identified"),
            "identification": idn,
            "diagnostics": self.diagnostics(),
            "df_ultimate_gain": self.df_ultimate_gain,
            "df_ultimate_period_s": self.df_ultimate_period_s,
            "ultimate_gain": self.ultimate_gain, "ultimate_period_s": self.ultimate_period_s,
            "ultimate_omega_rad_s": self.ultimate_omega,
            "df_gain_error_percent": self.df_gain_error_percent,
            "df_period_error_percent": self.df_period_error_percent,
            "rules": list(self.rules),
            "controller": _controller_note(),
            "notes": list(self.notes),
        })

    def __str__(self):
        an, idn = self.analysis, self.identification
        r = an.relay
        lines = [
            f"relay autotuning from the log {an.log.source}",
            f"  relay: high {r.high:g}, low {r.low:g}, hysteresis {r.hysteresis:g}"
            + (f", dead zone {r.dead_zone:.4g}" if r.dead_zone else ""),
            f"  {an.n_periods} whole periods after {an.transient_periods} of transient: "
            f"period {an.period_s:.6g} s (spread {an.period_spread_percent:.3g} %), "
            f"amplitude {an.amplitude:.6g} (spread {an.amplitude_spread_percent:.3g} %), "
            f"noise sigma {an.noise_sigma:.3g}",
            f"  identified: {idn.model}  (fit residual {100 * idn.fit_residual_relative:.3g} "
            f"% of the amplitude; {idn.reason})",
            f"  ultimate gain   DF {self.df_ultimate_gain:.6g}   model {self.ultimate_gain:.6g}"
            f"   DF error {self.df_gain_error_percent:+.3f} %",
            f"  ultimate period DF {self.df_ultimate_period_s:.6g} s model "
            f"{self.ultimate_period_s:.6g} s DF error {self.df_period_error_percent:+.3f} %"]
        lines.extend(_rules_text(self.rules))
        lines.extend(f"  warning: {w}" for w in self.diagnostics()["warnings"])
        lines.extend(f"  note: {n}" for n in self.notes)
        return "\n".join(lines)

    def _repr_html_(self):
        return "<pre>" + html.escape(str(self)) + "</pre>"

    def plot(self, ax=None, **kwargs):
        """See :func:`castor_tsypkin.plotting.autotune_plot.autotune_log_plot`."""
        from ..plotting.autotune_plot import autotune_log_plot

        return autotune_log_plot(self, ax=ax, **kwargs)


def relay_autotune_log(log, hysteresis=0.0, model="auto", columns=("t", "y", "u"),
                       rules=None, true_system=None) -> LogAutotuneResult:
    """Relay autotuning from a measured log (CSV of ``t``, ``y``, ``u``).

    Parameters
    ----------
    log : str, path-like or RelayLog
        The CSV file (see :func:`~castor_tsypkin.relay.experiment.read_relay_log`) or a
        log already read.
    hysteresis : float
        The relay's band ``eps >= 0`` [units of y].
    model : {"auto", "fopdt", "sopdt", "ifopdt"}
        The model identified by the exact cycle conditions
        (:func:`~castor_tsypkin.relay.identify.identify_relay_log`).
    columns : (str, str, str)
        Column names of time, output and relay output.
    rules : sequence of str, optional
        Default all of :data:`~castor_tsypkin.relay.tuning.RULES`.
    true_system : RelaySystem, optional
        The true process, when known: the rules' robustness on it too.

    Returns
    -------
    LogAutotuneResult

    Raises
    ------
    ValueError
        A log that cannot be used (one message that says why), or a model that does not
        apply.
    """
    from .experiment import RelayLog, analyse_relay_log, read_relay_log
    from .identify import identify_relay_log
    from .tuning import RULES, rule_table, ultimate_point_model

    if not isinstance(log, RelayLog):
        log = read_relay_log(log, columns)
    analysis = analyse_relay_log(log, hysteresis=hysteresis)
    ident = identify_relay_log(analysis, model)
    wu, ku, tu = ultimate_point_model(ident.model)
    relay = analysis.relay
    a = analysis.amplitude
    # the DF reading of the ultimate gain, |N(a)|: 4d/(pi a) for two positions (with or
    # without hysteresis), times sqrt(1 - (dead zone/a)^2) for three; a biased relay's
    # half swing d in 4d/(pi a), as the biased experiment is read
    ku_df = (abs(relay.describing_function(a)) if relay.is_symmetric
             else 4.0 * relay.height / (np.pi * a))
    entries, responses, notes = rule_table(ident.model, true_plant=true_system,
                                           rules=RULES if rules is None else tuple(rules))
    return LogAutotuneResult(
        analysis=analysis, identification=ident, df_ultimate_gain=float(ku_df),
        df_ultimate_period_s=analysis.period_s, ultimate_gain=ku, ultimate_period_s=tu,
        ultimate_omega=wu, rules=entries, rule_responses=responses, notes=notes)
