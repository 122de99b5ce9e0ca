"""Parameters of one flexible castor (Fig. 7 of the paper) and the linear part they define.

The twelve Fig. 7 quantities are held in SI units, with the rake angle in degrees as
the paper prints it (hence ``alpha_deg``).  The perpendicular trail ``t'`` is not in
the table: by eq. (6) it is ``t' = (r_w + r_t) sin(alpha) - s``, and with the default
``r_w + r_t = 0.3 m`` this gives ``t' = 0.07678 m`` for every one of cases 1-5 (the
"constant trail" of section 6).  An explicit ``t_prime_m`` overrides eq. (6).

Conventions (the theory page of the documentation gives the reasons):

* state ``x = (theta, theta_dot, delta, delta_dot)`` (eq. 27), theta in rad, delta in m;
* ``theta'' = a delta + b theta + c eps'`` and ``delta'' = l delta + m theta + n eps'``
  (the labels of (21)/(22) are swapped in the paper with respect to (23));
* ``A`` of (30) with the misprinted ``c`` in row 2, column 2 replaced by 0;
* ``u = -(0, c, 0, n)`` (29), ``q = (1, d, 0, -e)`` (28), ``x' = A x - u sgn(q^T x)`` (31);
* ``GH(p) = q^T (pI - A)^-1 u`` and ``G(p) = e1^T (pI - A)^-1 u``.
"""
from __future__ import annotations

import json
import math
import numbers
from dataclasses import dataclass, field, fields

import numpy as np

from .._protocol import html_table, json_ready

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib

__all__ = ["CastorParameters", "PARAMETER_UNITS", "PARAMETER_DOCS"]

#: unit of every field, as used in error messages and TOML comments
PARAMETER_UNITS = {
    "I_s": "kg m^2",
    "I_wo": "kg m^2",
    "M_s": "kg",
    "M_w": "kg",
    "k": "N/m",
    "alpha_deg": "deg",
    "s": "m",
    "v": "m/s",
    "mu": "-",
    "R": "N",
    "g": "m/s^2",
    "h": "m",
    "rw_plus_rt": "m",
    "t_prime_m": "m",
}

#: one-line description of every field (TOML comments, ``cases`` output)
PARAMETER_DOCS = {
    "I_s": "moment of inertia of the fork about the steering axis",
    "I_wo": "moment of inertia of the wheel about the steering axis",
    "M_s": "mass of the fork (steering assembly)",
    "M_w": "mass of the wheel",
    "k": "lateral stiffness of the wheel mounting (axle springs)",
    "alpha_deg": "rake angle of the steering axis from the vertical, 0 <= alpha < 90",
    "s": "fork offset (negative: axle behind the steering axis)",
    "v": "forward speed",
    "mu": "dynamic coefficient of friction at the contact patch",
    "R": "normal load at the contact patch",
    "g": "gravitational acceleration (0 switches the pendulum effect off)",
    "h": "distance of the fork centre of gravity ahead of the steering axis",
    "rw_plus_rt": "wheel radius plus tyre-profile radius r_w + r_t, for t' by eq. (6)",
    "t_prime_m": "explicit perpendicular trail t'; overrides eq. (6) when given",
}

_TABLE_FIELDS = ("I_s", "I_wo", "M_s", "M_w", "k", "alpha_deg", "s", "v", "mu", "R", "g", "h")
_POSITIVE = ("I_s", "I_wo", "M_w", "k", "v", "mu", "R", "rw_plus_rt")
_NONNEGATIVE = ("M_s", "g")


def _number(name, value):
    """``value`` as a finite float, or a ValueError naming ``name``, value and unit."""
    unit = PARAMETER_UNITS[name]
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name} must be a number, got {value!r} [{unit}]")
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value} [{unit}]")
    return value


def _readonly(array):
    array = np.array(array, dtype=float)
    array.setflags(write=False)
    return array


@dataclass(frozen=True)
class CastorParameters:
    """One flexible castor: the Fig. 7 quantities in SI units.

    Parameters
    ----------
    I_s : float
        Moment of inertia of the fork about the steering axis [kg m^2], > 0.
    I_wo : float
        Moment of inertia of the wheel about the steering axis [kg m^2], > 0.
    M_s : float
        Fork mass [kg], >= 0.
    M_w : float
        Wheel mass [kg], > 0.
    k : float
        Lateral stiffness of the wheel mounting [N/m], > 0.
    alpha_deg : float
        Rake angle [deg], 0 <= alpha_deg < 90.
    s : float
        Fork offset [m] (any finite value; negative puts the axle behind the axis).
    v : float
        Forward speed [m/s], > 0.
    mu : float
        Dynamic friction coefficient [-], > 0.
    R : float
        Normal wheel load [N], > 0.
    g : float
        Gravitational acceleration [m/s^2], >= 0.
    h : float
        Fork centre of gravity ahead of the steering axis [m] (any finite value).
    rw_plus_rt : float, default 0.3
        ``r_w + r_t`` [m], > 0, giving ``t' = (r_w + r_t) sin(alpha) - s`` (eq. 6).
    t_prime_m : float or None, default None
        Explicit perpendicular trail ``t'`` [m]; overrides eq. (6) when given.
    name : str
        Label (not compared).

    Raises
    ------
    ValueError
        If a value is not a finite number or breaks its range; the message names the
        parameter, the value and the unit, e.g. ``"v must be > 0, got 0.0 [m/s]"``.
    """

    I_s: float
    I_wo: float
    M_s: float
    M_w: float
    k: float
    alpha_deg: float
    s: float
    v: float
    mu: float
    R: float
    g: float
    h: float
    rw_plus_rt: float = 0.3
    t_prime_m: float | None = None
    name: str = field(default="", compare=False)

    def __post_init__(self):
        for f in fields(self):
            if f.name == "name":
                continue
            value = getattr(self, f.name)
            if f.name == "t_prime_m" and value is None:
                continue
            object.__setattr__(self, f.name, _number(f.name, value))
        for nm in _POSITIVE:
            value = getattr(self, nm)
            if not value > 0:
                raise ValueError(f"{nm} must be > 0, got {value} [{PARAMETER_UNITS[nm]}]")
        for nm in _NONNEGATIVE:
            value = getattr(self, nm)
            if not value >= 0:
                raise ValueError(f"{nm} must be >= 0, got {value} [{PARAMETER_UNITS[nm]}]")
        if not 0 <= self.alpha_deg < 90:
            raise ValueError(f"alpha_deg must satisfy 0 <= alpha_deg < 90, got "
                             f"{self.alpha_deg} [deg]")
        if not isinstance(self.name, str):
            raise TypeError(f"name must be a string, got {self.name!r}")

    # ------------------------------------------------------------- derived scalars
    @property
    def alpha(self) -> float:
        """Rake angle in radians."""
        return math.radians(self.alpha_deg)

    @property
    def t_prime(self) -> float:
        """Perpendicular trail ``t'`` [m]: ``t_prime_m`` if given, else eq. (6)."""
        if self.t_prime_m is not None:
            return self.t_prime_m
        return self.rw_plus_rt * math.sin(self.alpha) - self.s

    @property
    def inertia(self) -> float:
        """``I_s + I_wo`` [kg m^2], the steering inertia appearing in (20) and (23)."""
        return self.I_s + self.I_wo

    @property
    def d(self) -> float:
        """``d = t'/v`` [s] (eq. 25)."""
        return self.t_prime / self.v

    @property
    def e(self) -> float:
        """``e = 1/v`` [s/m] (eq. 25)."""
        return 1.0 / self.v

    # eq. (23), with theta'' = a delta + b theta + c eps' and delta'' = l delta + m theta + n eps'
    @property
    def a(self) -> float:
        """``a = (s k - R sin alpha)/(I_s + I_wo)`` [rad/(m s^2)] (23)."""
        return (self.s * self.k - self.R * math.sin(self.alpha)) / self.inertia

    @property
    def b(self) -> float:
        """``b = [(t' + s) R + M_s g h] sin alpha/(I_s + I_wo)`` [1/s^2] (23)."""
        return (((self.t_prime + self.s) * self.R + self.M_s * self.g * self.h)
                * math.sin(self.alpha) / self.inertia)

    @property
    def c(self) -> float:
        """``c = -(t' + s) mu R/(I_s + I_wo)`` [rad/s^2] (23)."""
        return -(self.t_prime + self.s) * self.mu * self.R / self.inertia

    @property
    def l(self) -> float:  # noqa: E743 - the paper's name
        """``l = -s a - k/M_w`` [1/s^2] (23)."""
        return -self.s * self.a - self.k / self.M_w

    @property
    def m(self) -> float:
        """``m = (g - R/M_w) sin alpha - s b`` [m/s^2 per rad] (23)."""
        return (self.g - self.R / self.M_w) * math.sin(self.alpha) - self.s * self.b

    @property
    def n(self) -> float:
        """``n = mu R/M_w - s c`` [m/s^2] (23)."""
        return self.mu * self.R / self.M_w - self.s * self.c

    # ------------------------------------------------------------- state space
    @property
    def A(self) -> np.ndarray:
        """State matrix of (30), misprint fixed (row 2, column 2 is 0); read-only."""
        return _readonly([[0.0, 1.0, 0.0, 0.0],
                          [self.b, 0.0, self.a, 0.0],
                          [0.0, 0.0, 0.0, 1.0],
                          [self.m, 0.0, self.l, 0.0]])

    @property
    def u(self) -> np.ndarray:
        """``u = -(0, c, 0, n)`` (29); read-only."""
        return _readonly([0.0, -self.c, 0.0, -self.n])

    @property
    def q(self) -> np.ndarray:
        """``q = (1, d, 0, -e)`` (28): ``sigma = q^T x`` is the relay input; read-only."""
        return _readonly([1.0, self.d, 0.0, -self.e])

    @property
    def qTu(self) -> float:
        """``q^T u`` [1/s] (eq. 35): jump of ``sigma'`` per unit relay output; > 0."""
        return float(self.q @ self.u)

    @property
    def case_number(self) -> int | None:
        """The paper case this castor is named after (``name == "case N"``), else ``None``."""
        from .cases import PAPER_CASES

        name = self.name or ""
        if name.startswith("case "):
            try:
                n = int(name.split()[1])
            except (IndexError, ValueError):
                return None
            return n if n in PAPER_CASES else None
        return None

    def relay_system(self):
        """The loop ``x' = A x - u sgn(q^T x)`` as a :class:`castor_tsypkin.relay.RelaySystem`.

        Relay height 1, no hysteresis; a simulation is called diverged when
        ``|theta| > 1 rad``, where the small-angle model stops holding.  What the relay
        layer reports for a castor travels as data on the system: theta in degrees and
        delta in metres (``display``), the named starts ``"paper"`` (the case's Fig. 7
        start; for a castor that is not a paper case the cases 1-21 start, with a note)
        and ``"small"`` (1e-5 in theta and delta), and the case number (``meta``).
        """
        from ..relay import RelaySystem
        from .cases import _LARGE_IC, _SMALL_IC, initial_condition

        case = self.case_number
        notes = {}
        if case is not None:
            paper = tuple(float(x) for x in initial_condition(case))
        else:
            paper = _LARGE_IC
            notes["paper"] = ("not a paper case: 'paper' uses the Fig. 7 start of cases 1-21, "
                              "theta = 0.2 rad, delta = 0.01 m, rates 0")
        return RelaySystem(self.A, self.u, self.q, relay_height=1.0, hysteresis=0.0,
                           name=self.name or "castor",
                           state_names=("theta", "theta_dot", "delta", "delta_dot"),
                           output_name="sigma", divergence_limit=1.0, divergence_state=0,
                           divergence_note="rad (small-angle model no longer valid)",
                           label=self.name or "castor",
                           display={"theta": ("deg", 180.0 / math.pi), "delta": ("m", 1.0)},
                           initial_states={"paper": paper, "small": _SMALL_IC},
                           initial_notes=notes,
                           state_description="theta [rad], theta' [rad/s], delta [m], "
                                             "delta' [m/s]",
                           meta={"params": self, "case": case})

    def state_space(self):
        """``control.StateSpace`` of GH: input ``w`` (= -eps'), output ``sigma = q^T x``."""
        import control

        return control.ss(self.A, self.u.reshape(-1, 1), self.q.reshape(1, -1), 0,
                          inputs="w", outputs="sigma",
                          states=["theta", "theta_dot", "delta", "delta_dot"])

    def G_tf(self):
        """``G(p) = e1^T (pI - A)^-1 u`` (theta channel) as a ``control.TransferFunction``.

        Coefficients come from the symbolic derivation, through the module generated
        from it (:mod:`castor_tsypkin.castor._numeric`, no sympy at run time).
        """
        import control

        num = self._numeric()
        return control.tf(num["G"]["num"], num["G"]["den"])

    def GH_tf(self):
        """``G(p)H(p) = q^T (pI - A)^-1 u`` as a ``control.TransferFunction`` (from sympy)."""
        import control

        num = self._numeric()
        return control.tf(num["GH"]["num"], num["GH"]["den"])

    def H_tf(self):
        """``H(p) = GH(p)/G(p)`` (the feedback block of Fig. 8) as a
        ``control.TransferFunction``: GH's numerator over G's, monic denominator.

        Raises
        ------
        ValueError
            If G's numerator is identically zero (then H is undefined).
        """
        import control

        H = self._numeric()["H"]
        if H is None:
            raise ValueError(f"H(p) = GH(p)/G(p) is undefined for {self.name or 'this castor'}: "
                             "G(p) = 0 (c = 0 and a n = 0)")
        return control.tf(H["num"], H["den"])

    def _numeric(self):
        from .model_numbers import numeric

        return numeric(self)

    # ------------------------------------------------------------- variations and I/O
    @classmethod
    def field_names(cls) -> tuple:
        """Names accepted by the constructor, :meth:`replace` and TOML files."""
        return tuple(f.name for f in fields(cls))

    def replace(self, **changes) -> "CastorParameters":
        """Validated copy with some fields changed.

        Raises
        ------
        ValueError
            For an unknown field name (the message lists the known ones) or a bad value.
        """
        _check_keys(changes, "replace()")
        kw = {f.name: getattr(self, f.name) for f in fields(self)}
        kw.update(changes)
        return type(self)(**kw)

    def to_dict(self) -> dict:
        """Plain dict of the fields (``t_prime_m`` left out when it is ``None``), JSON-ready;
        :meth:`from_dict` reads it back to an equal object."""
        out = {}
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "t_prime_m" and value is None:
                continue
            out[f.name] = value
        return json_ready(out)

    @classmethod
    def from_dict(cls, data, source="parameters") -> "CastorParameters":
        """Build from a mapping with the field names as keys.

        The twelve Fig. 7 keys are required; ``rw_plus_rt``, ``t_prime_m`` and ``name``
        are optional.  Unknown keys are rejected and the message lists the known ones.
        """
        if not isinstance(data, dict):
            raise ValueError(f"{source}: expected a table of parameters, got "
                             f"{type(data).__name__}")
        _check_keys(data, source)
        missing = [k for k in _TABLE_FIELDS if k not in data]
        if missing:
            raise ValueError(f"{source}: missing parameter(s) {', '.join(missing)}")
        return cls(**data)

    @classmethod
    def from_toml(cls, path) -> "CastorParameters":
        """Load from a TOML file whose keys are the field names (see :meth:`to_toml`).

        Raises
        ------
        OSError
            If the file cannot be read (FileNotFoundError for a missing file).
        ValueError
            For malformed TOML, an unknown or missing key, or a bad value.
        """
        with open(path, "rb") as fh:
            raw = fh.read()
        try:
            data = tomllib.loads(raw.decode("utf-8"))
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
            raise ValueError(f"{path}: malformed TOML: {exc}") from None
        return cls.from_dict(data, source=str(path))

    def to_toml(self) -> str:
        """TOML text that :meth:`from_toml` reads back to an equal object.

        Floats are written with ``repr`` so that the round trip is exact.
        """
        lines = ["# Flexible castor parameters (castor-tsypkin), SI units, alpha in degrees"]
        if self.name:
            lines.append(f"name = {_toml_string(self.name)}")
        for nm, value in self.to_dict().items():
            if nm == "name":
                continue
            lines.append(f"{nm} = {float(value)!r}  # [{PARAMETER_UNITS[nm]}] "
                         f"{PARAMETER_DOCS[nm]}")
        return "\n".join(lines) + "\n"

    def summary(self) -> str:
        """Multi-line human-readable listing with units and the derived ``t'``."""
        rows = [f"{self.name or 'castor'}:"]
        for nm, value in self.to_dict().items():
            if nm == "name":
                continue
            rows.append(f"  {nm:<11s}= {value:<12g} [{PARAMETER_UNITS[nm]}]")
        rows.append(f"  t'         = {self.t_prime:<12.6g} [m]")
        return "\n".join(rows)

    def __str__(self):
        return self.summary()

    def _repr_html_(self):
        rows = [(f"{nm} [{PARAMETER_UNITS[nm]}]", value)
                for nm, value in self.to_dict().items() if nm != "name"]
        rows.append(("t' [m]", self.t_prime))
        return html_table(self.name or "castor", rows)


def _check_keys(mapping, source):
    known = CastorParameters.field_names()
    unknown = [k for k in mapping if k not in known]
    if unknown:
        raise ValueError(f"{source}: unknown parameter(s) {', '.join(map(str, unknown))}; "
                         f"known parameters are {', '.join(known)}")


def _toml_string(text):
    # a JSON string literal is a valid TOML basic string (same escapes, incl. \uXXXX)
    return json.dumps(text)
