"""The explorer's parameter fields as data: one :class:`Parameter` per editable number.

:func:`parameter_table` reads the fields off a loaded :class:`Loop` (the castor's Fig. 7
quantities, the relay, the dead time, the band), and :func:`build_loop` makes the loop
that a set of values describes.  A new parameter is a row here (its group says which
builder applies it), not code in the page.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

__all__ = ["Parameter", "Loop", "as_loop", "parameter_table", "parse_value", "build_loop",
           "GROUPS"]

#: the groups in the order the page shows them and :func:`build_loop` applies them
GROUPS = ("castor", "relay", "delay", "band")


@dataclass(frozen=True)
class Parameter:
    """One editable number of the explorer.

    Attributes
    ----------
    name : str
        Field name, as the API spells it (``k``, ``relay_high``, ``delay``, ``fmin``);
        the page's ``<input>`` has ``data-testid="param-<name>"``.
    value : float
        Value of the loaded loop.
    unit : str
        Unit, as in the API's error messages.
    group : str
        One of :data:`GROUPS`: which part of the loop the value builds.
    slider : str
        ``"log"`` or ``"linear"`` for a slider between ``low`` and ``high``, ``""`` for
        a number field alone (no natural range, e.g. a zero hysteresis).
    low, high : float or None
        Slider range (``None`` without a slider); a typed value outside it widens it.
    doc : str
        One line on what the value is.
    """

    name: str
    value: float
    unit: str
    group: str
    slider: str = ""
    low: float | None = None
    high: float | None = None
    doc: str = ""


@dataclass(frozen=True)
class Loop:
    """What the explorer analyses.

    Attributes
    ----------
    params : CastorParameters or None
        The castor, or ``None`` for a generic loop.
    system : RelaySystem
        The relay loop (for a castor: the one its parameters make, with the relay of
        the page).
    band_hz : (float, float)
        The band searched [Hz].
    """

    params: object | None
    system: object
    band_hz: tuple


def _default_band(params, rs):
    if params is not None:
        return (1.0, 40.0)          # the castor's band, as predict's default
    if rs.delay > 0:
        from ..relay.delay import delayed_default_band

        return tuple(delayed_default_band(rs))
    from ..relay.crossings import default_band_hz

    return tuple(default_band_hz(rs))


def as_loop(source, band_hz=None) -> Loop:
    """The :class:`Loop` of ``source``.

    Parameters
    ----------
    source : Loop, CastorParameters, RelaySystem or strictly proper SISO python-control LTI
        As :func:`~castor_tsypkin.analysis.prediction.predict` takes them (a ``Loop`` is
        returned as it is).
    band_hz : (float, float), optional
        Band [Hz]; default 1-40 Hz for a castor, else the loop's default band
        (:func:`~castor_tsypkin.relay.crossings.default_band_hz`, raised for a dead
        time by :func:`~castor_tsypkin.relay.delay.delayed_default_band`).

    Returns
    -------
    Loop

    Raises
    ------
    ValueError
        For a bad band or a discrete-time system.
    """
    from ..analysis.prediction import resolve_params_or_sys
    from ..relay.crossings import check_band

    if isinstance(source, Loop):
        return source
    params, rs = resolve_params_or_sys(source)
    band = _default_band(params, rs) if band_hz is None else band_hz
    return Loop(params, rs, check_band(band))


# ------------------------------------------------------------------ the rows
#: slider of each castor field: ``("log", factor)`` spans value/factor .. value*factor on
#: a log scale (a positive quantity of no fixed scale), ``("linear", low, high)`` a fixed
#: physical range (angles, offsets, the friction coefficient)
_CASTOR_SLIDERS = {
    "I_s": ("log", 10.0), "I_wo": ("log", 10.0), "M_s": ("linear", 0.0, 50.0),
    "M_w": ("log", 10.0), "k": ("log", 10.0), "alpha_deg": ("linear", 0.0, 89.0),
    "s": ("linear", -0.3, 0.3), "v": ("linear", 1.0, 60.0), "mu": ("linear", 0.05, 2.0),
    "R": ("log", 10.0), "g": ("linear", 0.0, 20.0), "h": ("linear", -0.3, 0.3),
    "rw_plus_rt": ("linear", 0.05, 1.0),
}


def _slider(value, spec):
    """``(slider, low, high)`` for ``value`` and a ``_CASTOR_SLIDERS``-like spec; a
    ``log`` range spans ``value/factor .. value*factor`` (for a negative value too, on
    the same side of zero); a ``linear`` range is widened to hold the value."""
    if spec is None:
        return "", None, None
    if spec[0] == "log":
        if value == 0:
            return "", None, None
        a, b = value / spec[1], value * spec[1]
        return "log", min(a, b), max(a, b)
    lo, hi = spec[1], spec[2]
    return "linear", min(lo, value), max(hi, value)


def _castor_rows(loop):
    from ..castor.parameters import PARAMETER_DOCS, PARAMETER_UNITS

    p = loop.params
    rows = []
    for f in fields(p):
        if f.name not in _CASTOR_SLIDERS:     # name, the optional explicit trail
            continue
        value = float(getattr(p, f.name))
        kind, lo, hi = _slider(value, _CASTOR_SLIDERS[f.name])
        rows.append(Parameter(f.name, value, PARAMETER_UNITS[f.name], "castor", kind, lo, hi,
                              PARAMETER_DOCS[f.name]))
    return rows


def _relay_rows(loop):
    rs = loop.system
    r = rs.relay
    hi, lo, dz, eps, R = (float(v) for v in (r.high, r.low, r.dead_zone, r.hysteresis,
                                              rs.input))
    around = lambda v: ("linear", 0.0, 10.0 * v) if v > 0 else None  # noqa: E731
    return [
        Parameter("relay_high", hi, "units of w", "relay", *_slider(hi, ("log", 10.0)),
                  doc="relay output level high > 0 (the classical relay: +d)"),
        Parameter("relay_low", lo, "units of w", "relay", *_slider(lo, ("log", 10.0)),
                  doc="relay output level low < 0 (the classical relay: -d)"),
        Parameter("hysteresis", eps, "units of y", "relay", *_slider(eps, around(eps)),
                  doc="hysteresis half-width eps >= 0 of the relay"),
        Parameter("dead_zone", dz, "units of y", "relay", *_slider(dz, around(dz)),
                  doc="dead zone Delta >= 0: a three-position relay (on at Delta + eps, "
                      "off at Delta - eps)"),
        Parameter("input", R, "units of y", "relay",
                  *_slider(R, ("linear", -10 * abs(R), 10 * abs(R)) if R else None),
                  doc="constant input R at the relay, which sees e = R - y"),
    ]


def _delay_rows(loop):
    if loop.params is not None:     # the castor model has no dead time (as the CLI says)
        return []
    tau = float(loop.system.delay)
    return [Parameter("delay", tau, "s", "delay",
                      *_slider(tau, ("linear", 0.0, 10.0 * tau) if tau > 0 else None),
                      doc="dead time tau >= 0 in the loop, y = G(p) e^{-p tau} w")]


def _band_rows(loop):
    lo, hi = loop.band_hz
    return [Parameter("fmin", float(lo), "Hz", "band", doc="lower end of the band searched"),
            Parameter("fmax", float(hi), "Hz", "band", doc="upper end of the band searched")]


def _apply_castor(loop, values):
    if loop.params is None:
        return loop
    params = loop.params.replace(**values)    # the relay group sets the relay after this
    return Loop(params, params.relay_system(), loop.band_hz)


def _apply_relay(loop, values):
    from ..relay.shapes import Relay

    r = loop.system.relay
    relay = Relay(high=values.get("relay_high", r.high), low=values.get("relay_low", r.low),
                  dead_zone=values.get("dead_zone", r.dead_zone),
                  hysteresis=values.get("hysteresis", r.hysteresis))
    rs = loop.system.with_relay(relay=relay)
    return replace(loop, system=rs.with_input(values.get("input", rs.input)))


def _apply_delay(loop, values):
    if "delay" not in values:
        return loop
    return replace(loop, system=loop.system.with_delay(values["delay"]))


def _apply_band(loop, values):
    from ..relay.crossings import check_band

    lo, hi = loop.band_hz
    return replace(loop, band_hz=check_band((values.get("fmin", lo), values.get("fmax", hi))))


#: group -> (its rows for a loop, the loop built with the values of its rows)
_GROUP_RULES = {
    "castor": (lambda loop: _castor_rows(loop) if loop.params is not None else [], _apply_castor),
    "relay": (_relay_rows, _apply_relay),
    "delay": (_delay_rows, _apply_delay),
    "band": (_band_rows, _apply_band),
}


def parameter_table(loop) -> tuple:
    """The editable numbers of a loop, group by group in the order of :data:`GROUPS`.

    Parameters
    ----------
    loop : Loop or anything :func:`as_loop` takes

    Returns
    -------
    tuple of Parameter

    Examples
    --------
    >>> from castor_tsypkin import paper_case
    >>> [p.name for p in parameter_table(paper_case(5))][:5]
    ['I_s', 'I_wo', 'M_s', 'M_w', 'k']
    """
    loop = as_loop(loop)
    return tuple(row for g in GROUPS for row in _GROUP_RULES[g][0](loop))


def parse_value(parameter: Parameter, text) -> float:
    """The number typed into ``parameter``'s field.

    Parameters
    ----------
    parameter : Parameter
    text : str or float

    Returns
    -------
    float

    Raises
    ------
    ValueError
        For text that is not a finite number; the message names the parameter, the
        text and the unit, e.g. ``k must be a number, got 'abc' [N/m]``.
    """
    raw = text.strip() if isinstance(text, str) else text
    try:
        value = float(raw)
    except (TypeError, ValueError):
        raise ValueError(f"{parameter.name} must be a number, got {text!r} "
                         f"[{parameter.unit}]") from None
    if not math.isfinite(value):
        raise ValueError(f"{parameter.name} must be finite, got {text!r} [{parameter.unit}]")
    return value


def build_loop(base, table, values) -> Loop:
    """The loop that a set of values describes.

    Parameters
    ----------
    base : Loop or anything :func:`as_loop` takes
        The loaded loop.
    table : tuple of Parameter
        Its :func:`parameter_table`.
    values : dict
        name -> float for every row of ``table``.

    Returns
    -------
    Loop
        ``base`` with each group's values applied, in the order of :data:`GROUPS`.

    Raises
    ------
    ValueError
        From the constructors (``CastorParameters``, ``RelaySystem``, the band check):
        it names the parameter, the value and the unit.
    """
    loop = as_loop(base)
    for g in GROUPS:
        mine = {p.name: values[p.name] for p in table if p.group == g}
        loop = _GROUP_RULES[g][1](loop, mine)
    return loop
