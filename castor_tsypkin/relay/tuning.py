r"""PI and PID tuning rules from an identified model, their robustness and the exact
closed-loop responses with the dead time.

Rules (``kp``, ``ti_s``, ``td_s`` of the ideal PID ``Kp (1 + 1/(Ti s) + Td s)``):

* ``ziegler_nichols`` and ``tyreus_luyben`` from the model's exact ultimate point (the
  lowest frequency where the phase of ``G(i w) e^{-i w L}`` is -180 deg): ZN PID
  ``0.6 Ku, Tu/2, Tu/8``, PI ``0.45 Ku, Tu/1.2``; TL PID ``Ku/2.2, 2.2 Tu, Tu/6.3``, PI
  ``Ku/3.2, 2.2 Tu``.
* ``amigo`` (Åström & Hägglund, "Revisiting the Ziegler–Nichols step response method
  for PID control", J. Process Control 14 (2004) 635–650, and "Advanced PID Control",
  ISA 2006, sec. 7.6), for ``K e^{-Ls}/(Ts + 1)``:
  PID ``K Kp = 0.2 + 0.45 T/L``, ``Ti = (0.4 L + 0.8 T)/(L + 0.1 T) L``,
  ``Td = 0.5 L T/(0.3 L + T)``; PI ``K Kp = 0.15 + (0.35 - L T/(L + T)^2) T/L``,
  ``Ti = 0.35 L + 13 L T^2/(T^2 + 12 L T + 7 L^2)``; for ``Kv e^{-Ls}/s``: PID
  ``Kp = 0.45/(Kv L)``, ``Ti = 8 L``, ``Td = 0.5 L``; PI ``0.35/(Kv L)``, ``13.4 L``.
  A SOPDT model is first reduced to FOPDT by Skogestad's half rule
  (``T = T1 + T2/2``, ``L + T2/2``).
* ``simc`` (Skogestad, "Simple analytic rules for model reduction and PID controller
  tuning", J. Process Control 13 (2003) 291–309), with ``tau_c = theta`` (the paper's
  "tight" choice): ``Kc = T1/(K (tau_c + L))``, ``tau_I = min(T1, 4 (tau_c + L))``,
  ``tau_D = T2`` (series form ``Kc (1 + 1/(tau_I s))(1 + tau_D s)``; the PID entry is
  its ideal form ``Kp = Kc (1 + tau_D/tau_I)``, ``Ti = tau_I + tau_D``,
  ``Td = tau_I tau_D/(tau_I + tau_D)``), the SOPDT model only (a FOPDT model gives
  ``tau_D = 0``, no PID); the PI from the FOPDT model (a SOPDT reduced by the half
  rule); integrating ``K e^{-Ls}/s``: ``Kc = 1/(K (tau_c + L))``, ``tau_I = 4 (tau_c +
  L)``.

Robustness (:func:`loop_robustness`): ``Ms = max |1/(1 + C G)|``, the gain margin and
the phase margin of the ideal PID on ``G(i w) e^{-i w L}`` with the exact delay (no
Padé): a dense logarithmic grid refined by Brent's method, and the high-frequency
limit of an ideal PID on a plant of relative degree one (``|C G| -> Kp Td |C B|``,
so ``Ms >= 1/(1 - Kp Td |C B|)``).

Responses (:func:`closed_loop_responses`): a unit set-point step and a unit load step
at the process input, for the PID with the derivative filter ``Td s/(1 + Td s/N)``,
``N = 10``, on ``e = r - y``.  The closed loop is ``z' = A0 z + b v(t - L)`` with the
plant input ``v`` a linear function of the state (plant, integral, filter and the
step).  It is integrated exactly (matrix exponentials) on a grid aligned with the
dead time (step ``h = L/M``), with the delayed input on each step the cubic Hermite
interpolant of its exact values and slopes at the ends, one dead time back: the only
error is that interpolation's, ``h^4 max|v''''|/384`` per unit of time (jumps of ``v``
or of its slope, at ``t = 0`` and its echoes ``k L``, fall on the grid).  ``h`` is the
smallest of ``L/16``, half the fastest time constant of the plant, ``Ti/20`` and a
sixteenth of the filter time ``Td/N``; halving it changes the IAE by less than 1e-8
(checked in the tests against an independent solution).  The IAE integrates the
Hermite interpolant of ``|e|`` on each step (16-point Gauss-Legendre, split at the
sign changes).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla
from scipy.optimize import brentq, minimize_scalar

from .._protocol import json_ready

__all__ = ["PIDSettings", "tuning_rules", "amigo", "simc", "ultimate_point_model",
           "loop_robustness", "closed_loop_responses", "ClosedLoopResponse", "RULES",
           "DERIVATIVE_FILTER_N", "rule_table", "CONTROLLER_NOTE"]

RULES = ("ziegler_nichols", "tyreus_luyben", "amigo", "simc")
#: derivative filter of the time responses: Td s / (1 + Td s / N)
DERIVATIVE_FILTER_N = 10.0
#: most steps of one closed-loop response run (the run doubles up to 8x its first
#: horizon until it settles; ~4e5 steps of an m-state exact step take ~1 s)
MAX_RESPONSE_STEPS = 2_000_000


@dataclass(frozen=True)
class PIDSettings:
    """One controller ``Kp (1 + 1/(Ti s) + Td s)`` (``td_s = 0``: a PI).

    Attributes
    ----------
    rule : str
        The tuning rule (a name of :data:`RULES`).
    type : str
        ``"PI"`` or ``"PID"``.
    kp : float
        Proportional gain [units of u per unit of y].
    ti_s : float
        Integral time ``Ti`` [s].
    td_s : float
        Derivative time ``Td`` [s].
    note : str
        How the setting was obtained, where it needs saying (``""`` otherwise).
    """

    rule: str
    type: str
    kp: float
    ti_s: float
    td_s: float
    note: str = ""

    def to_dict(self) -> dict:
        out = {"rule": self.rule, "type": self.type, "kp": self.kp, "ti_s": self.ti_s,
               "td_s": self.td_s, "ki": self.kp / self.ti_s, "kd": self.kp * self.td_s}
        if self.note:
            out["note"] = self.note
        return out

    def frequency_response(self, w):
        """The ideal controller ``Kp (1 + 1/(i w Ti) + i w Td)``."""
        s = 1j * np.asarray(w, float)
        return self.kp * (1.0 + 1.0 / (self.ti_s * s) + self.td_s * s)


# --------------------------------------------------------------------- the rules
def _fopdt_params(model):
    """``(K, T, L, integrating)`` of the model for the FOPDT rules (SOPDT: half rule)."""
    kind = model.kind
    if kind == "fopdt":
        return model.K, model.T, model.L, False
    if kind == "sopdt":
        return model.K, model.T1 + 0.5 * model.T2, model.L + 0.5 * model.T2, False
    return model.K, math.inf, model.L, True


def amigo(model, type="PID") -> PIDSettings:
    """AMIGO settings (Åström & Hägglund 2004/2006; module docstring).  A SOPDT model is
    first reduced to a FOPDT one by the half rule; an integrating model takes the
    integrating-process formulas.

    Parameters
    ----------
    model : FOPDTModel, SOPDTModel or IFOPDTModel
        The process.
    type : {"PID", "PI"}, optional
        The controller.

    Returns
    -------
    PIDSettings

    Examples
    --------
    >>> from castor_tsypkin.relay.identify import FOPDTModel
    >>> s = amigo(FOPDTModel(K=1.0, T=1.0, L=1.0))
    >>> round(s.kp, 6), round(s.ti_s, 6), round(s.td_s, 6)
    (0.65, 1.090909, 0.384615)
    """
    K, T, L, integ = _fopdt_params(model)
    note = "" if model.kind != "sopdt" else "SOPDT reduced by the half rule"
    if type == "PID":
        if integ:
            return PIDSettings("amigo", "PID", 0.45 / (K * L), 8.0 * L, 0.5 * L, note)
        kp = (0.2 + 0.45 * T / L) / K
        ti = (0.4 * L + 0.8 * T) / (L + 0.1 * T) * L
        td = 0.5 * L * T / (0.3 * L + T)
        return PIDSettings("amigo", "PID", kp, ti, td, note)
    if integ:
        return PIDSettings("amigo", "PI", 0.35 / (K * L), 13.4 * L, 0.0, note)
    kp = (0.15 + (0.35 - L * T / (L + T) ** 2) * T / L) / K
    ti = 0.35 * L + 13.0 * L * T * T / (T * T + 12.0 * L * T + 7.0 * L * L)
    return PIDSettings("amigo", "PI", kp, ti, 0.0, note)


def simc(model, type="PID", tau_c=None):
    """SIMC settings (Skogestad 2003; module docstring).  The PID is SIMC's series form
    ``Kc (1 + 1/(tau_I s))(1 + tau_D s)`` written as the ideal one (the note gives the
    series values); a PI from a SOPDT model uses the half rule.

    Parameters
    ----------
    model : FOPDTModel, SOPDTModel or IFOPDTModel
        The process.
    type : {"PID", "PI"}, optional
        The controller.
    tau_c : float, optional
        Closed-loop time constant [s]; default the model's dead time ``L``.

    Returns
    -------
    PIDSettings or None
        ``None`` for a PID from a model without a second lag (SIMC gives no derivative
        action there).

    Examples
    --------
    >>> from castor_tsypkin.relay.identify import FOPDTModel
    >>> m = FOPDTModel(K=1.0, T=1.0, L=1.0)
    >>> s = simc(m, "PI")
    >>> s.kp, s.ti_s, simc(m, "PID")
    (0.5, 1.0, None)
    """
    if type == "PID":
        if model.kind != "sopdt":
            return None
        K, T1, T2, L = model.K, model.T1, model.T2, model.L
        tc = L if tau_c is None else tau_c
        kc = T1 / (K * (tc + L))
        ti = min(T1, 4.0 * (tc + L))
        td = T2
        # series Kc (1 + 1/(ti s))(1 + td s) -> ideal
        return PIDSettings("simc", "PID", kc * (1.0 + td / ti), ti + td, ti * td / (ti + td),
                           f"series form Kc={kc:.6g}, tau_I={ti:.6g} s, tau_D={td:.6g} s")
    if model.kind == "ifopdt":
        tc = model.L if tau_c is None else tau_c
        return PIDSettings("simc", "PI", 1.0 / (model.K * (tc + model.L)),
                           4.0 * (tc + model.L), 0.0)
    K, T, L, _ = _fopdt_params(model)
    tc = L if tau_c is None else tau_c
    return PIDSettings("simc", "PI", T / (K * (tc + L)), min(T, 4.0 * (tc + L)), 0.0,
                       "" if model.kind != "sopdt" else "SOPDT reduced by the half rule")


def ultimate_point_model(model):
    """The ultimate point of the model: where the phase of ``G(i w) e^{-i w L}`` is
    -180 deg (closed-form phase, Brent's method; ``pi / (2 L)`` for an integrating model).

    Parameters
    ----------
    model : FOPDTModel, SOPDTModel or IFOPDTModel
        The process.

    Returns
    -------
    omega_u : float
        Ultimate frequency [rad/s].
    Ku : float
        Ultimate gain ``1 / |G(i omega_u)|``.
    Tu : float
        Ultimate period ``2 pi / omega_u`` [s].

    Examples
    --------
    >>> from castor_tsypkin.relay.identify import IFOPDTModel
    >>> ultimate_point_model(IFOPDTModel(K=1.0, L=0.5))     # (pi, pi, 2) in closed form
    (3.141592653589793, 3.141592653589793, 2.0)
    """
    if model.kind == "ifopdt":
        wu = math.pi / (2.0 * model.L)
    else:
        lags = (model.T,) if model.kind == "fopdt" else (model.T1, model.T2)

        def phase(w):
            return sum(math.atan(w * T) for T in lags) + w * model.L - math.pi

        hi = math.pi / model.L if model.L > 0 else 1e12
        wu = brentq(phase, 1e-12 * hi, hi, xtol=1e-300, rtol=4 * np.finfo(float).eps)
    ku = 1.0 / abs(complex(model.frequency_response(wu)))
    return float(wu), float(ku), float(2.0 * math.pi / wu)


_UP = {"ziegler_nichols": {"PID": (0.6, 0.5, 0.125), "PI": (0.45, 1.0 / 1.2, 0.0)},
       "tyreus_luyben": {"PID": (1.0 / 2.2, 2.2, 1.0 / 6.3), "PI": (1.0 / 3.2, 2.2, 0.0)}}


def tuning_rules(model, rules=RULES, types=("PI", "PID")):
    """The settings of every rule and type that applies to ``model``.

    The ultimate-point rules (Ziegler-Nichols, Tyreus-Luyben) use the model's own
    ultimate point (:func:`ultimate_point_model`); AMIGO and SIMC use the model
    (:func:`amigo`, :func:`simc`).

    Parameters
    ----------
    model : FOPDTModel, SOPDTModel or IFOPDTModel
        The identified process.
    rules : sequence of str, optional
        Names from :data:`RULES`.
    types : sequence of str, optional
        ``"PI"`` and/or ``"PID"``.

    Returns
    -------
    settings : list of PIDSettings
    notes : list of str
        Rules that give no setting for this model, and why.

    Raises
    ------
    ValueError
        For a rule not in :data:`RULES`.
    """
    out, notes = [], []
    wu, ku, tu = ultimate_point_model(model)
    for rule in rules:
        for typ in types:
            if rule in _UP:
                a, b, c = _UP[rule][typ]
                out.append(PIDSettings(rule, typ, a * ku, b * tu, c * tu,
                                       f"from the model's ultimate point Ku={ku:.6g}, "
                                       f"Tu={tu:.6g} s"))
            elif rule == "amigo":
                out.append(amigo(model, typ))
            elif rule == "simc":
                s = simc(model, typ)
                if s is None:
                    notes.append(f"simc gives no PID for a {model.kind.upper()} model "
                                 "(tau_D = T2, the second lag); its PI is given")
                else:
                    out.append(s)
            else:
                raise ValueError(f"rule must be one of {', '.join(RULES)}, got {rule!r}")
    return out, notes


# --------------------------------------------------------------------- robustness
def _plant_response(plant):
    """``w -> G(i w) e^{-i w L}`` and ``|C B|`` (the high-frequency gain of ``s G``)
    of a model or a RelaySystem."""
    if hasattr(plant, "frequency_response"):
        num, den = plant.num_den
        cb = num[0] / den[0] if len(den) - len(num) == 1 else 0.0
        return plant.frequency_response, abs(cb)
    from .autotune import frequency_response

    def G(w):
        out = frequency_response(plant, w)
        return out if np.ndim(w) else complex(out[0])

    return G, abs(float(plant.CB))


def loop_robustness(plant, settings: PIDSettings, omega_u=None) -> dict:
    """``Ms``, ``gain_margin``, ``phase_margin_deg`` of the ideal PID on the plant with
    its exact delay (module docstring).

    Parameters
    ----------
    plant : FOPDTModel, SOPDTModel, IFOPDTModel or RelaySystem (with ``delay``)
    settings : PIDSettings
    omega_u : float, optional
        A frequency scale for the grid [rad/s] (default: the gain crossover on a coarse
        grid of eight decades about ``1/Ti``).

    Returns
    -------
    dict
        ``Ms``, ``gain_margin`` (``inf`` without a phase crossover), ``phase_margin_deg``
        (``nan`` without a gain crossover), the crossover frequencies [rad/s] and
        ``ms_omega_rad_s`` (``inf`` when the high-frequency limit is the peak).
    """
    G, cb = _plant_response(plant)

    def Lf(w):
        return settings.frequency_response(w) * G(w)

    if omega_u is None:
        # the loop's crossovers lie within decades of 1/Ti (a rule's Ti is of the order
        # of the ultimate period): a grid in units of it serves every time scale
        ti = settings.ti_s if math.isfinite(settings.ti_s) and settings.ti_s > 0 else 1.0
        g = np.geomspace(1e-4, 1e4, 4001) / ti
        Lg = Lf(g)
        k = np.flatnonzero(np.abs(Lg) > 1e-300)
        omega_u = float(g[np.argmin(np.abs(np.abs(Lg[k]) - 1.0))]) if k.size else 1.0
    w = np.geomspace(omega_u * 1e-4, omega_u * 1e2, 40001)
    Lw = Lf(w)
    dist = np.abs(1.0 + Lw)
    i = int(np.argmin(dist))
    lo, hi = w[max(i - 1, 0)], w[min(i + 1, w.size - 1)]
    r = minimize_scalar(lambda x: abs(1.0 + complex(Lf(x))), bounds=(lo, hi),
                        method="bounded", options={"xatol": 1e-13 * hi})
    dmin, w_ms = min((float(r.fun), float(r.x)), (float(dist[i]), float(w[i])))
    # high-frequency limit of an ideal PID on a plant of relative degree one
    r_inf = settings.kp * settings.td_s * cb
    if r_inf > 0 and 1.0 - r_inf < dmin:
        dmin, w_ms = max(1.0 - r_inf, 0.0), math.inf
    Ms = math.inf if dmin <= 0 else 1.0 / dmin
    # phase crossovers (Im L = 0, Re L < 0) and gain crossovers (|L| = 1)
    gms, pms, w_pc, w_gc = [], [], [], []
    im = Lw.imag
    for j in np.flatnonzero(np.sign(im[:-1]) * np.sign(im[1:]) < 0):
        if Lw.real[j] + Lw.real[j + 1] >= 0:
            continue
        x = brentq(lambda v: float(Lf(v).imag), w[j], w[j + 1], xtol=1e-300,
                   rtol=4 * np.finfo(float).eps)
        gms.append(1.0 / abs(complex(Lf(x))))
        w_pc.append(x)
    mag = np.abs(Lw) - 1.0
    for j in np.flatnonzero(np.sign(mag[:-1]) * np.sign(mag[1:]) < 0):
        x = brentq(lambda v: abs(complex(Lf(v))) - 1.0, w[j], w[j + 1], xtol=1e-300,
                   rtol=4 * np.finfo(float).eps)
        ang = math.degrees(np.angle(complex(Lf(x))))
        pms.append((ang + 180.0 + 180.0) % 360.0 - 180.0)
        w_gc.append(x)
    gm = min(gms) if gms else math.inf
    pm = min(pms, key=abs) if pms else math.nan
    return {"Ms": Ms, "ms_omega_rad_s": w_ms, "gain_margin": gm,
            "phase_crossover_rad_s": w_pc[gms.index(gm)] if gms else None,
            "phase_margin_deg": pm,
            "gain_crossover_rad_s": w_gc[pms.index(pm)] if pms else None}


# --------------------------------------------------------------------- responses
@dataclass(eq=False)
class ClosedLoopResponse:
    """The exact closed-loop step responses of one controller on one plant.

    Attributes
    ----------
    t : ndarray
        Grid [s] (step ``h``, aligned with the dead time).
    y_setpoint, y_load : ndarray
        ``y`` after a unit set-point step and after a unit load step at the process
        input (both at ``t = 0``).
    iae_setpoint, iae_load : float
        ``int |r - y| dt`` of each [units of y s]; ``inf`` when unstable.
    overshoot : float
        ``max(y_setpoint) - 1`` (0 when it never exceeds 1) [-].
    status : str
        ``"settled"``, ``"not settled"`` (the horizon ended first), ``"unstable"``, or
        ``"unresolved"`` (a dead time too short against the horizon to step by: the
        numbers are NaN and ``notes`` says why).
    step_s : float
    """

    t: np.ndarray
    y_setpoint: np.ndarray
    y_load: np.ndarray
    iae_setpoint: float
    iae_load: float
    overshoot: float
    status: str
    step_s: float
    notes: list = field(default_factory=list)

    def to_dict(self) -> dict:
        """JSON-ready summary (the responses' numbers; ``null`` with its reason where
        they were not computed)."""
        return json_ready({"iae_setpoint": self.iae_setpoint, "iae_load": self.iae_load,
                           "overshoot": self.overshoot, "status": self.status,
                           "step_s": self.step_s, "horizon_s": float(self.t[-1]),
                           **self.null_reasons()})

    def null_reasons(self) -> dict:
        """``{"null_reasons": {...}}`` for responses that were not computed, else ``{}``."""
        if self.status != "unresolved":
            return {}
        return {"null_reasons": {k: self.notes[0]
                                 for k in ("iae_setpoint", "iae_load", "overshoot")}}


def _plant_ss(plant):
    """``(A, B, C, L)`` of a model or a RelaySystem."""
    if hasattr(plant, "num_den"):
        rs = plant.relay_system()
    else:
        rs = plant
    return (np.asarray(rs.A, float), np.asarray(rs.B, float), np.asarray(rs.C, float),
            float(rs.delay))


_GL_X, _GL_W = np.polynomial.legendre.leggauss(16)


def _iae(e0, e1, d0, d1, h):
    """``sum of int |p|`` over the steps, ``p`` the cubic Hermite of each step."""
    c0, c1 = e0, d0
    c2 = (3.0 * (e1 - e0) - h * (2.0 * d0 + d1)) / h ** 2
    c3 = (2.0 * (e0 - e1) + h * (d0 + d1)) / h ** 3

    def p(s):
        return c0[..., None] + s * (c1[..., None] + s * (c2[..., None] + s * c3[..., None]))

    x = 0.5 * h * (_GL_X + 1.0)
    plain = np.abs(p(x)) @ _GL_W * 0.5 * h
    # steps whose ends differ in sign: split at the root (Newton from the secant)
    idx = np.flatnonzero(np.sign(e0) * np.sign(e1) < 0)
    for k in idx:
        s = h * e0[k] / (e0[k] - e1[k])
        for _ in range(30):
            f = c0[k] + s * (c1[k] + s * (c2[k] + s * c3[k]))
            df = c1[k] + s * (2 * c2[k] + 3 * s * c3[k])
            if df == 0:
                break
            step = f / df
            s = min(max(s - step, 0.0), h)
            if abs(step) < 1e-15 * h:
                break
        tot = 0.0
        for a, b in ((0.0, s), (s, h)):
            xx = a + 0.5 * (b - a) * (_GL_X + 1.0)
            vals = c0[k] + xx * (c1[k] + xx * (c2[k] + xx * c3[k]))
            tot += float(np.abs(vals) @ _GL_W) * 0.5 * (b - a)
        plain[k] = tot
    return float(np.sum(plain))


def _simulate(A0, bv, Kv, z0, L, h, M, n_steps, out_row, out_r):
    """Exact flow with the delayed input ``v(t - L)`` Hermite-interpolated (module
    docstring); returns the nodes' ``e`` and ``e'`` (``e = out_r c - out_row z``)."""
    m = A0.shape[0]
    # step maps: z(h) = Phi z(0) + sum_k c_k g_k for the input bv s^k on [0, h]
    Phi = sla.expm(A0 * h)
    G = np.empty((m, 4))
    Jm = np.diag([1.0, 2.0, 3.0], -1)
    for k in range(4):
        Maug = np.zeros((m + 4, m + 4))
        Maug[:m, :m] = A0
        Maug[:m, m + k] = bv
        Maug[m:, m:] = Jm
        E = sla.expm(Maug * h)
        G[:, k] = E[:m, m]          # monomials start at m(0) = (1, 0, 0, 0)
    vL = np.zeros(n_steps + 1)
    vR = np.zeros(n_steps + 1)
    dL = np.zeros(n_steps + 1)
    dR = np.zeros(n_steps + 1)
    Z = np.empty((n_steps + 1, m))
    z = z0.copy()
    Z[0] = z
    vR[0] = Kv @ z
    dR[0] = Kv @ (A0 @ z)
    big = 1e8 * max(1.0, float(np.max(np.abs(z0))))
    status = "ok"
    last = n_steps
    for i in range(n_steps):
        j = i - M
        if j >= 0:
            p0, p1, q0, q1 = vR[j], vL[j + 1], dR[j], dL[j + 1]
            c = np.array([p0, q0, (3.0 * (p1 - p0) - h * (2.0 * q0 + q1)) / h ** 2,
                          (2.0 * (p0 - p1) + h * (q0 + q1)) / h ** 3])
            z = Phi @ z + G @ c
        else:
            z = Phi @ z
        Z[i + 1] = z
        v = float(Kv @ z)
        vL[i + 1] = vR[i + 1] = v
        k = i + 1 - M
        dl = vL[k] if k >= 0 else 0.0
        dr = vR[k] if k >= 0 else 0.0
        az = Kv @ (A0 @ z)
        kb = float(Kv @ bv)
        dL[i + 1] = az + kb * dl
        dR[i + 1] = az + kb * dr
        if not abs(v) < big:
            status, last = "unstable", i + 1
            break
    Z = Z[:last + 1]
    e = out_r * Z[:, -1] - Z @ out_row
    # e' = -C x' ; x' = A x + B v(t - L): the right-side slopes (left ones differ at the
    # jumps of v(t - L), which fall on nodes; the Hermite of step i uses the right
    # value at its start and the left one at its end)
    idx = np.arange(last + 1) - M
    vdelR = np.where(idx >= 0, vR[np.clip(idx, 0, None)], 0.0)
    vdelL = np.where(idx >= 0, vL[np.clip(idx, 0, None)], 0.0)
    zdR = Z @ A0.T + np.outer(vdelR, bv)
    zdL = Z @ A0.T + np.outer(vdelL, bv)
    deR = -(zdR @ out_row)
    deL = -(zdL @ out_row)
    return Z, e, deR, deL, status


def closed_loop_responses(plant, settings: PIDSettings, N=DERIVATIVE_FILTER_N,
                          horizon_s=None, step_s=None) -> ClosedLoopResponse:
    """Unit set-point and load steps of the PID (derivative filter ``Td s/(1 + Td s/N)``)
    on the plant with its exact dead time (module docstring).

    Parameters
    ----------
    plant : model or RelaySystem
        The process (a model of :mod:`.identify` or a loop's linear part and delay).
    settings : PIDSettings
        The controller.
    N : float
        Derivative filter.
    horizon_s : float, optional
        Simulated time [s]; default 40 (L + Ti + the slowest plant time constant), which
        the run then extends (up to 8x) until ``|e|`` has decayed below 1e-9 of its peak.
    step_s : float, optional
        Integration step [s] (rounded so that ``L`` is a whole number of steps).

    Returns
    -------
    ClosedLoopResponse
        The responses, their IAE and overshoot and a status (``"settled"``, ``"not
        settled"`` or ``"unstable"``), with a note for the last two.
    """
    A, B, C, L = _plant_ss(plant)
    n = A.shape[0]
    kp, ti, td = settings.kp, settings.ti_s, settings.td_s
    has_d = td > 0
    tf = td / N if has_d else 0.0
    # z = (x, xi, [xf], c); e = r c - C x; u = kp[(1 + N) e + xi/ti - N xf] (PID) or
    # kp[e + xi/ti] (PI); v = u + d c
    m = n + 1 + (1 if has_d else 0) + 1
    eig = np.abs(np.linalg.eigvals(A)) if n else np.zeros(0)
    scales = [s for s in (1.0 / eig[eig > 0]) if np.isfinite(s)] if eig.size else []
    slow = max(scales) if scales else ti
    fast = min(scales) if scales else ti
    if horizon_s is None:
        horizon_s = 40.0 * (L + ti + slow)
    h_target = min(x for x in (L / 16.0 if L > 0 else math.inf, fast / 2.0,
                               tf / 16.0 if has_d else math.inf, ti / 20.0,
                               horizon_s / 4000.0) if x > 0)
    if step_s is not None:
        h_target = step_s
    # cap the number of steps of one run at 4e5
    h_target = max(h_target, horizon_s / 4e5)
    M = int(math.ceil(L / h_target)) if L > 0 else 0
    h = L / M if M else h_target

    def run(r, d, steps):
        A0 = np.zeros((m, m))
        A0[:n, :n] = A
        A0[n, :n] = -C                  # xi' = r c - C x
        A0[n, m - 1] = r
        Kv = np.zeros(m)
        g_e = kp * ((1.0 + N) if has_d else 1.0)
        Kv[:n] = -g_e * C
        Kv[m - 1] = g_e * r + d
        Kv[n] = kp / ti
        if has_d:
            A0[n + 1, :n] = -C / tf     # xf' = (e - xf)/tf
            A0[n + 1, m - 1] = r / tf
            A0[n + 1, n + 1] = -1.0 / tf
            Kv[n + 1] = -kp * N
        bv = np.zeros(m)
        bv[:n] = B
        z0 = np.zeros(m)
        z0[m - 1] = 1.0
        out_row = np.zeros(m)
        out_row[:n] = C
        if M == 0:     # no delay: the input acts at once
            A0 = A0 + np.outer(bv, Kv)
            bv = np.zeros(m)
        return _simulate(A0, bv, Kv, z0, L, h, max(M, 1) if M else 10 ** 9, steps,
                         out_row, r)

    steps = int(math.ceil(horizon_s / h))
    notes = []
    if steps > MAX_RESPONSE_STEPS:
        # a dead time far below the step the horizon allows: the method steps by whole
        # fractions of L, so the run would take horizon/L steps (1e-12 s against 40 s:
        # 4e13); the responses are not computed, and say why
        why = (f"not computed: the dead time L = {L:.4g} s is below the step the "
               f"{horizon_s:.4g} s horizon allows ({h_target:.4g} s); the exact responses "
               f"step by fractions of L and would take {steps:.3g} steps")
        return ClosedLoopResponse(t=np.zeros(1), y_setpoint=np.zeros(1),
                                  y_load=np.zeros(1), iae_setpoint=math.nan,
                                  iae_load=math.nan, overshoot=math.nan,
                                  status="unresolved", step_s=h, notes=[why])
    for attempt in range(4):
        out = []
        status = "settled"
        for r, d in ((1.0, 0.0), (0.0, 1.0)):
            Z, e, deR, deL, st = run(r, d, steps)
            if st == "unstable":
                status = "unstable"
            elif status != "unstable":
                peak = float(np.max(np.abs(e)))
                tail = e[int(0.9 * e.size):]
                if float(np.max(np.abs(tail))) > 1e-9 * peak:
                    status = "not settled"
            out.append((Z, e, deR, deL))
        if status != "not settled" or attempt == 3:
            break
        steps *= 2
    t = np.arange(out[0][0].shape[0]) * h
    (Zs, es, dsR, dsL), (Zl, el, dlR, dlL) = out
    C_row = np.zeros(m)
    C_row[:n] = C
    y_sp = Zs @ C_row
    y_ld = Zl @ C_row
    if status == "unstable":
        notes.append("the closed loop is unstable: the response grows without bound")
        iae_s = iae_l = math.inf
    else:
        iae_s = _iae(es[:-1], es[1:], dsR[:-1], dsL[1:], h)
        iae_l = _iae(el[:-1], el[1:], dlR[:-1], dlL[1:], h)
        if status == "not settled":
            notes.append(f"|e| had not decayed below 1e-9 of its peak at {t[-1]:.4g} s")
    overshoot = max(0.0, float(np.max(y_sp)) - 1.0) if status != "unstable" else math.inf
    return ClosedLoopResponse(t=t[:y_sp.size], y_setpoint=y_sp, y_load=y_ld[:y_sp.size]
                              if y_ld.size >= y_sp.size else y_ld,
                              iae_setpoint=iae_s, iae_load=iae_l, overshoot=overshoot,
                              status=status, step_s=h, notes=notes)


def rule_table(model, true_plant=None, rules=RULES, types=("PI", "PID"),
               N=DERIVATIVE_FILTER_N):
    """Every rule's settings with their robustness and responses.

    Parameters
    ----------
    model : FOPDTModel, SOPDTModel or IFOPDTModel
        The identified model the rules use and the robustness is computed on.
    true_plant : RelaySystem, optional
        The true process (when known): its robustness and responses too, under
        ``true_plant``.

    Returns
    -------
    entries : list of dict
        ``rule, type, kp, ti_s, td_s, ki, kd, Ms, gain_margin, phase_margin_deg,
        iae_setpoint, iae_load, overshoot`` (+ ``response_status``, ``true_plant``).
    responses : dict
        ``(rule, type) -> (ClosedLoopResponse on the model, on the true plant or None)``.
    notes : list of str
    """
    settings, notes = tuning_rules(model, rules, types)
    entries, responses = [], {}
    for s in settings:
        e = s.to_dict()
        rb = loop_robustness(model, s)
        cl = closed_loop_responses(model, s, N=N)
        e.update({"Ms": rb["Ms"], "gain_margin": rb["gain_margin"],
                  "phase_margin_deg": rb["phase_margin_deg"],
                  "iae_setpoint": cl.iae_setpoint, "iae_load": cl.iae_load,
                  "overshoot": cl.overshoot, "response_status": cl.status,
                  **cl.null_reasons()})
        true_cl = None
        if true_plant is not None:
            rt = loop_robustness(true_plant, s)
            true_cl = closed_loop_responses(true_plant, s, N=N)
            e["true_plant"] = {"Ms": rt["Ms"], "gain_margin": rt["gain_margin"],
                               "phase_margin_deg": rt["phase_margin_deg"],
                               "iae_setpoint": true_cl.iae_setpoint,
                               "iae_load": true_cl.iae_load,
                               "overshoot": true_cl.overshoot,
                               "response_status": true_cl.status,
                               **true_cl.null_reasons()}
        entries.append(json_ready(e))
        responses[(s.rule, s.type)] = (cl, true_cl)
    return entries, responses, notes


#: how the rules' numbers are defined (the ``controller`` key of the JSON)
CONTROLLER_NOTE = {
    "form": "ideal PID Kp (1 + 1/(Ti s) + Td s); PI: Td = 0",
    "robustness": "Ms, gain_margin, phase_margin_deg of the ideal PID with the exact "
                  "dead time (no Pade)",
    "responses": "unit set-point step and unit load step at the process input, PID "
                 f"with the derivative filter Td s/(1 + Td s/N), N = "
                 f"{DERIVATIVE_FILTER_N:g}, on e = r - y; iae = int |r - y| dt; "
                 "overshoot = max(y) - 1 of the set-point step",
}
