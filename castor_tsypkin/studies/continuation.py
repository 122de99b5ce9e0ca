"""``continuation``: bifurcation diagrams of a castor or a ``--tf`` loop in one parameter.

The generic engine is :func:`castor_tsypkin.relay.continuation.continue_family`, which
works on any callable ``value -> RelaySystem``.  This module turns the parameter names
users know into such a family:

* a castor (:class:`~castor_tsypkin.castor.CastorParameters`): every axis name
  :func:`~castor_tsypkin.studies.sweep.sweep` accepts (the fields and
  :data:`~castor_tsypkin.studies.sweep.SWEEP_ALIASES`), applied with the same
  :func:`~castor_tsypkin.studies.sweep.point_changes`;
* a transfer-function loop (a :class:`~castor_tsypkin.relay.system.RelaySystem` made by
  :func:`~castor_tsypkin.relay.system.tf_relay_system`): the relay parameters below and
  the coefficients ``num0, num1, ...`` and ``den0, den1, ...`` (highest power first, as
  ``--tf`` takes them; ``den0`` is the leading coefficient);
* any relay loop (and the castor): the relay parameters :data:`RELAY_NAMES`,
  ``relay_height``, ``hysteresis``, ``dead_zone``, ``input``, ``relay_high`` and
  ``relay_low``.

The classical loop is continued by
:func:`~castor_tsypkin.relay.continuation.continue_family`; a range where the loop has
another relay shape (a dead zone, asymmetric levels, an input) or a dead time by
:func:`~castor_tsypkin.relay.pulse_continuation.continue_pulse_family`, which traces the
exact pulse-train cycles and locates their folds.
"""
from __future__ import annotations

import re
from dataclasses import replace

from ..relay.continuation import BifurcationDiagram, continue_family
from ..relay.kinds import analysis_for, loop_kind
from ..relay.system import RelaySystem, tf_relay_system
from .sweep import AXIS_UNITS, KNOWN_AXES, point_changes

__all__ = ["continuation", "family_of", "RELAY_NAMES"]

#: parameters of any relay loop
RELAY_NAMES = ("relay_height", "hysteresis", "dead_zone", "input", "relay_high", "relay_low")


def _relay_family(rs, name):
    """``(family, unit, label)`` of a relay parameter of ``rs``, or ``None``."""
    rel = rs.relay
    if name == "relay_height":
        if rel.is_symmetric:
            return (lambda v: rs.with_relay(relay_height=v)), "units of w", rs.name
        high, low, h = rel.high, rel.low, rel.height

        def levels(v):
            # the half swing (high - low)/2 becomes v, the levels keep their ratio
            return rs.with_relay(levels=(high * v / h, low * v / h))

        return levels, "units of w", rs.name
    if name == "hysteresis":
        return (lambda v: rs.with_relay(hysteresis=v)), "units of y", rs.name
    if name == "dead_zone":
        return (lambda v: rs.with_relay(dead_zone=v)), "units of y", rs.name
    if name == "input":
        return (lambda v: rs.with_input(v)), "units of y", rs.name
    if name == "relay_high":
        return (lambda v: rs.with_relay(levels=(v, rel.low))), "units of w", rs.name
    if name == "relay_low":
        return (lambda v: rs.with_relay(levels=(rel.high, v))), "units of w", rs.name
    return None


_COEF = re.compile(r"^(num|den)\[?(\d+)\]?$")


def family_of(sys_or_params, name):
    """``(family, unit, label)``: the callable ``value -> RelaySystem`` that changes
    ``name`` of ``sys_or_params``, with the unit of ``name`` and a label.

    Raises
    ------
    ValueError
        For a name the system does not have (the message lists the known ones).

    Parameters
    ----------
    sys_or_params : CastorParameters or RelaySystem
    name : str
        A :func:`~castor_tsypkin.studies.sweep` axis name for a castor; ``relay_height``,
        ``hysteresis``, ``num0, num1, ...`` or ``den0, den1, ...`` for a generic loop.

    Returns
    -------
    family : callable
        ``value -> RelaySystem``.
    unit : str
    label : str
    """
    if hasattr(sys_or_params, "relay_system") and hasattr(sys_or_params, "t_prime"):
        base = sys_or_params
        if name in RELAY_NAMES[2:]:
            fam, unit, _ = _relay_family(base.relay_system(), name)
            return fam, unit, getattr(base, "name", "") or "castor"
        if name not in KNOWN_AXES:
            raise ValueError(f"unknown parameter {name!r}; known parameters are "
                             f"{', '.join(KNOWN_AXES)}")

        def castor(value):
            return replace(base, **point_changes(base, {name: value})).relay_system()

        return castor, AXIS_UNITS.get(name, "-"), getattr(base, "name", "") or "castor"
    if not isinstance(sys_or_params, RelaySystem):
        raise TypeError(f"continuation needs CastorParameters, a RelaySystem or a callable "
                        f"value -> RelaySystem, got {type(sys_or_params).__name__}")
    rs = sys_or_params
    num, den = rs.meta.get("num"), rs.meta.get("den")
    known = list(RELAY_NAMES)
    if num is not None and den is not None:
        known += [f"num{i}" for i in range(len(num))] + [f"den{i}" for i in range(len(den))]
    relay_family = _relay_family(rs, name)
    if relay_family is not None:
        return relay_family
    m = _COEF.match(str(name))
    if m and num is not None and den is not None:
        which, i = m.group(1), int(m.group(2))
        coeffs = num if which == "num" else den
        if i < len(coeffs):
            def tf(value):
                n, d = list(num), list(den)
                (n if which == "num" else d)[i] = float(value)
                # the whole loop but the coefficient: its relay, input and delay
                return tf_relay_system(n, d, relay=rs.relay, input=rs.input, delay=rs.delay)

            return tf, "-", rs.name
    raise ValueError(f"unknown parameter {name!r}; known parameters are {', '.join(known)}")


def _continuation_for(family, span):
    """The continuation of the family's kind (:func:`~castor_tsypkin.relay.kinds.analysis_for`):
    the classical one where every loop of the range is the delay-free symmetric
    two-position relay, else the one of the loop's kind (the delayed cycles' or the
    pulse trains'), which needs the same number of relay positions and the same
    delay-or-not over the whole range."""
    try:
        p0, p1 = (float(v) for v in span)
    except (TypeError, ValueError):
        raise ValueError(f"span must be (start, stop), got {span!r}") from None
    loops = [family(v) for v in (p0, 0.5 * (p0 + p1), p1)]
    if not all(isinstance(rs, RelaySystem) for rs in loops):
        return continue_family
    specs = [analysis_for(rs).continuation_spec for rs in loops]
    odd = next((rs for rs, sp in zip(loops, specs)
                if sp != "continuation:continue_family"), None)
    if odd is None:
        return continue_family
    forms = {(rs.relay.three_position, rs.delay > 0) for rs in loops}
    if len(forms) > 1:
        kinds = ", ".join(loop_kind(rs).name.replace("_", " ") for rs in loops)
        raise ValueError(f"the range changes the relay's number of positions or the delay "
                         f"({kinds} at its start, middle and end): continue from a value "
                         "where the shape is already the one of the whole range")
    return analysis_for(odd).continuation


def continuation(sys_or_params, name, span, *, band_hz=None, steps=100, census=4,
                 **kwargs) -> BifurcationDiagram:
    """Bifurcation diagram of a castor or relay loop over one parameter.

    Parameters
    ----------
    sys_or_params : CastorParameters, RelaySystem or callable
        The loop; a callable ``value -> RelaySystem`` is used as the family directly.
    name : str
        The parameter (see the module docstring).
    span : (float, float)
        Start and stop values.
    band_hz : (float, float), optional
        Band of the Tsypkin crossings; default 1-40 Hz for a castor and
        :func:`~castor_tsypkin.relay.crossings.default_band_hz` otherwise.
    steps, census, **kwargs
        See :func:`~castor_tsypkin.relay.continuation.continue_family`.

    Returns
    -------
    BifurcationDiagram

    Examples
    --------
    >>> from castor_tsypkin import continuation, paper_case
    >>> d = continuation(paper_case(5), "v", (5, 45), steps=40)
    >>> stable = [b for b in d.bifurcations if b.type == "pitchfork"
    ...           and any(p.stable for p in d.branches[b.branch].points)]
    >>> [(d.branches[b.branch].kind, round(b.value, 4)) for b in stable]
    [('symmetric_orbit', 17.0704), ('symmetric_orbit', 31.4639)]
    """
    if callable(sys_or_params) and not isinstance(sys_or_params, RelaySystem) \
            and not hasattr(sys_or_params, "relay_system"):
        family, unit, label = sys_or_params, kwargs.pop("unit", ""), kwargs.pop("label", "")
    else:
        family, unit, label = family_of(sys_or_params, name)
        if band_hz is None and hasattr(sys_or_params, "t_prime"):
            band_hz = (1.0, 40.0)
    trace = _continuation_for(family, span)
    if trace is not continue_family:
        return trace(family, span, band_hz=band_hz, steps=steps, census=census, name=name,
                     unit=unit, label=label)
    return continue_family(family, span, band_hz=band_hz, steps=steps, census=census,
                           name=name, unit=unit, label=label, **kwargs)
