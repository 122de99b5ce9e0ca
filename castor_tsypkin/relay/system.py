"""Generic relay feedback loop ``y = G(p) e^{-p tau} w``, ``w = relay(R - y)``.

The castor physics (``castor_tsypkin.castor``) produces one of these; everything in
:mod:`castor_tsypkin.relay` works on a :class:`RelaySystem` and knows nothing about castors.

State-space form::

    x' = A x + B w(t - tau),    y = C x,    e = R - y,    w = relay(e)

where ``relay`` is a :class:`~castor_tsypkin.relay.shapes.Relay`: two levels
``high > 0 > low`` (or three, with a dead zone), with hysteresis.  The classical loop
``w = -d sgn(y)`` is ``high = -low = d``, no dead zone and ``R = 0``: its relay switches
to ``+d`` when ``e = -y`` rises through ``+eps`` and to ``-d`` when it falls through
``-eps``.
For the castor, ``A`` is eq. (30) (misprint fixed), ``B = u`` of (29), ``C = q^T`` of (28),
``d = 1`` and ``eps = 0``, so that ``x' = A x - u sgn(q^T x)`` is eq. (31).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from .domains import check_order, check_rates, check_relay_rates, frequency_scales
from .shapes import Relay

__all__ = ["RelaySystem", "Relay", "as_relay_system", "parse_coefficients", "tf_relay_system",
           "display_measures", "MeasuresAsAttributes", "check_continuous_time",
           "discrete_time_message", "make_relay", "finite_positive"]


def finite_positive(name, value, unit, allow_zero=False):
    """``float(value)``, or a ``ValueError`` naming ``name``, the value and ``unit`` when it
    is not a finite number ``> 0`` (``>= 0`` with ``allow_zero``).

    Parameters
    ----------
    name : str
    value : object
    unit : str
    allow_zero : bool

    Returns
    -------
    float
    """
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r} [{unit}]") from None
    if not np.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value} [{unit}]")
    if allow_zero and value < 0:
        raise ValueError(f"{name} must be >= 0, got {value} [{unit}]")
    if not allow_zero and value <= 0:
        raise ValueError(f"{name} must be > 0, got {value} [{unit}]")
    return value


_finite_positive = finite_positive

#: largest output scale ``d |B| |C|`` (and hysteresis) accepted: the exponentials of the
#: augmented matrix ``[[A, d B], [0, 0]]`` mix the scales of ``A`` and ``d B`` and lose
#: precision as ``d`` grows (measured on 1/(p+1)^3, cycle amplitude / d against d = 1:
#: 1e-12 relative at 1e15, 3e-10 at 1e20, 1.5e-5 at 1e30, wrong at 1e50, overflow at 1e60;
#: relay_height = 1e308 gave ``nan`` in the tables)
MAX_LOOP_SCALE = 1e15


def _check_scale(d, eps, B, C):
    """ValueError for a relay level / hysteresis / loop gain beyond :data:`MAX_LOOP_SCALE`
    (``d``: the largest level magnitude; ``eps``: the largest threshold or input)."""
    gain = float(np.max(np.abs(B)) * np.max(np.abs(C)))
    if not d * max(gain, 1e-300) <= MAX_LOOP_SCALE or not gain <= MAX_LOOP_SCALE:
        what = (f"relay_height must be <= {MAX_LOOP_SCALE / max(gain, 1e-300):.3g} for this "
                f"loop (|B| |C| = {gain:.3g}), got {d:g} [units of w]" if gain <= MAX_LOOP_SCALE
                else f"the loop gain |B| |C| = {gain:.3g} is too large")
        raise ValueError(f"{what}: outputs of order d |B| |C| above {MAX_LOOP_SCALE:g} lose "
                         "the precision of the computation in double precision; rescale the "
                         "units")
    if not eps <= MAX_LOOP_SCALE:
        raise ValueError(f"hysteresis must be <= {MAX_LOOP_SCALE:g}, got {eps:g} [units of y]: "
                         "beyond it the computation loses its precision in double precision; "
                         "rescale the units")


@dataclass(frozen=True, eq=False)
class RelaySystem:
    """A linear plant closed by a relay: ``x' = A x + B w(t - tau)``, ``y = C x``,
    ``w = relay(R - y)``.

    Parameters
    ----------
    A : (n, n) array_like
        State matrix.
    B : (n,) array_like
        Input vector (the relay output ``w`` enters through it).
    C : (n,) array_like
        Output row; ``y = C x`` is the relay input.
    relay_height : float, optional
        ``d > 0``: the levels ``+d`` and ``-d`` (units of ``w``; default 1).  After
        construction it is ``relay.height``, the half swing ``(high - low)/2``.
    hysteresis : float, optional
        Half-width ``eps >= 0`` of the hysteresis band, in units of ``y`` (default 0).
        After construction it is ``relay.hysteresis``.
    name : str
        Label used in reports and plots.
    state_names : tuple of str
        Names of the states, for reports and waveforms.
    output_name : str
        Name of ``y``.
    divergence_limit : float or None
        Bound on ``|x[divergence_state]|`` beyond which a simulation reports
        ``"diverged"`` (for the castor: ``|theta| > 1 rad``, where the small-angle
        model stops holding).  ``None`` lets the simulator choose a bound.
    divergence_state : int or None
        Index of the state the bound applies to; ``None`` means the output ``y``.
    divergence_note : str
        Unit and reason appended to the divergence limit in reports (castor:
        ``"rad (small-angle model no longer valid)"``).
    label : str
        Short label of the loop (castor paper case: ``"case 5"``); default ``name``.
    display : mapping of str to (str, float)
        States reported in display units: ``{state_name: (unit, factor)}``, ``factor``
        converting the state's own unit to ``unit`` (castor: ``{"theta": ("deg",
        180/pi), "delta": ("m", 1.0)}``).  The results report, for the first entry,
        ``amplitude_<unit>``, ``peak_<unit>`` and ``mean_<unit>``, and for the others
        ``<name>_amplitude_<unit>``, ``<name>_peak_<unit>`` and ``<name>_mean_<unit>``
        (see :func:`display_measures`).
    initial_states : mapping of str to tuple of float
        Named initial states for :func:`~castor_tsypkin.relay.simulation.simulate`
        (castor: ``"paper"`` and ``"small"``).  Without ``"small"``, ``"small"`` is 1e-5
        in the first state; without ``"paper"``, ``"paper"`` is an error.
    initial_notes : mapping of str to str
        A note the simulation records when it starts from that named state.
    state_description : str
        The states with their units, for error messages (default ``"n states of the
        loop"``).
    meta : dict
        Anything else the producer wants to keep (castor: ``params``, ``case``).
    delay : float, default 0
        Dead time ``tau >= 0`` [s] between the relay and the plant: the loop is
        ``y = G(p) e^{-p tau} w``.  ``0`` is the delay-free loop.
    relay : Relay, optional
        The relay characteristic: levels, dead zone, hysteresis
        (:class:`~castor_tsypkin.relay.shapes.Relay`).  Default
        ``Relay.symmetric(relay_height, hysteresis)``; ``relay_height`` and
        ``hysteresis`` given beside it must agree with it.
    input : float, default 0
        Constant input ``R`` at the relay [units of y]: the relay sees ``e = R - y``.

    Examples
    --------
    >>> import numpy as np
    >>> rs = RelaySystem(np.array([[-1.0]]), [1.0], [1.0], relay=Relay(2.0, -1.0),
    ...                  input=0.5)
    >>> rs.relay.levels, rs.relay_height, rs.input, rs.is_classic
    ((2.0, -1.0), 1.5, 0.5, False)
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    relay_height: float | None = None
    hysteresis: float | None = None
    name: str = ""
    state_names: tuple = ()
    output_name: str = "y"
    divergence_limit: float | None = None
    divergence_state: int | None = None
    meta: dict = field(default_factory=dict)
    divergence_note: str = ""
    label: str = ""
    display: dict = field(default_factory=dict)
    initial_states: dict = field(default_factory=dict)
    initial_notes: dict = field(default_factory=dict)
    state_description: str = ""
    delay: float = 0.0
    relay: Relay | None = None
    input: float = 0.0

    def __post_init__(self):
        try:
            A = np.array(self.A, dtype=float)
            B = np.array(self.B, dtype=float).reshape(-1)
            C = np.array(self.C, dtype=float).reshape(-1)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"RelaySystem matrices must be numeric: {exc}") from None
        n = A.shape[0] if A.ndim == 2 else -1
        if A.ndim != 2 or A.shape != (n, n) or n < 1:
            raise ValueError(f"A must be a square matrix, got shape {A.shape}")
        if B.shape != (n,) or C.shape != (n,):
            raise ValueError(f"B and C must have length {n}, got {B.shape} and {C.shape}")
        for nm, M in (("A", A), ("B", B), ("C", C)):
            if np.count_nonzero(np.isfinite(M)) != M.size:
                raise ValueError(f"{nm} has non-finite entries")
        check_order(n)
        check_rates(A)
        for M in (A, B, C):
            M.setflags(write=False)
        object.__setattr__(self, "A", A)
        object.__setattr__(self, "B", B)
        object.__setattr__(self, "C", C)
        relay = _resolve_relay(self.relay, self.relay_height, self.hysteresis)
        object.__setattr__(self, "relay", relay)
        object.__setattr__(self, "relay_height", relay.height)
        object.__setattr__(self, "hysteresis", relay.hysteresis)
        object.__setattr__(self, "input", _finite("input", self.input, "units of y"))
        object.__setattr__(self, "delay", _finite_positive("delay", self.delay, "s",
                                                           allow_zero=True))
        _check_scale(max(relay.high, -relay.low), max(relay.thresholds[0], abs(self.input)),
                     B, C)
        check_relay_rates(self)
        if not self.state_names:
            object.__setattr__(self, "state_names", tuple(f"x{i}" for i in range(n)))
        if len(self.state_names) != n:
            raise ValueError(f"state_names must have {n} entries, got {len(self.state_names)}")
        object.__setattr__(self, "state_names", tuple(self.state_names))
        if not self.label:
            object.__setattr__(self, "label", self.name)
        if not self.state_description:
            object.__setattr__(self, "state_description", f"{n} states of the loop")
        for nm, spec in self.display.items():
            if nm not in self.state_names:
                raise ValueError(f"display names the state {nm!r}, which is not one of "
                                 f"{', '.join(self.state_names)}")
            if len(spec) != 2 or not isinstance(spec[0], str):
                raise ValueError(f"display[{nm!r}] must be (unit, factor), got {spec!r}")
            _finite_positive(f"display[{nm!r}] factor", spec[1], "-")
        for nm, x0 in self.initial_states.items():
            if np.shape(x0) != (n,) or not np.all(np.isfinite(np.asarray(x0, float))):
                raise ValueError(f"initial_states[{nm!r}] must be {n} finite numbers, "
                                 f"got {x0!r}")

    # ------------------------------------------------------------------ basic facts
    @property
    def n_states(self) -> int:
        """Number of states ``n``."""
        return self.A.shape[0]

    @cached_property
    def CB(self) -> float:
        """``C B = lim_{p->inf} p G(p)``: the jump rate of ``y'`` at a switch (``q^T u`` for the castor)."""
        return float(self.C @ self.B)

    @cached_property
    def CA(self) -> np.ndarray:
        """Row ``C A`` (``y' = C A x + C B w``)."""
        r = self.C @ self.A
        r.setflags(write=False)
        return r

    @cached_property
    def eigendecomposition(self):
        """``(lambda, V, cond)``: eigenvalues, eigenvectors and ``cond(V)`` of ``A``.

        Computed once per system and shared by the locus, the limit cycles and the
        kernels, which use the modal form when ``cond`` is small.
        """
        lam, V = np.linalg.eig(self.A)
        cond = float(np.linalg.cond(V))
        for M in (lam, V):
            M.setflags(write=False)
        return lam, V, cond

    @cached_property
    def eigenvalues(self) -> np.ndarray:
        """Eigenvalues of ``A``."""
        return self.eigendecomposition[0]

    @cached_property
    def frequency_scales(self) -> tuple:
        """``(w_slow, w_fast, growth)``: the loop's slowest and fastest frequency scales
        [rad/s] and the largest growth rate of its modes [1/s]
        (:func:`~castor_tsypkin.relay.domains.frequency_scales`), computed once per
        system: the band check of every crossing search reads them."""
        return frequency_scales(self)

    @cached_property
    def lti(self):
        """The linear part as a ``control.StateSpace`` (input ``w``, output ``y``)."""
        import control

        return control.ss(self.A, self.B.reshape(-1, 1), self.C.reshape(1, -1), 0)

    @cached_property
    def tf(self):
        """The linear part as a ``control.TransferFunction``."""
        import control

        return control.ss2tf(self.lti)

    @property
    def is_classic(self) -> bool:
        """The classical loop ``w = -d sgn(y)`` (with hysteresis): symmetric levels, no
        dead zone, no input."""
        return self.relay.is_classic and self.input == 0.0

    def with_relay(self, relay_height=None, hysteresis=None, *, levels=None, dead_zone=None,
                   relay=None) -> "RelaySystem":
        """Copy with another relay.

        Parameters
        ----------
        relay_height : float, optional
            ``d > 0``: the levels ``+d``, ``-d`` [units of w].
        hysteresis : float, optional
            ``eps >= 0`` [units of y].
        levels : (float, float), optional
            ``(high, low)`` with ``high > 0 > low`` [units of w]; not with ``relay_height``.
        dead_zone : float, optional
            ``Delta >= 0`` [units of y].
        relay : Relay, optional
            The whole characteristic (not with the others).

        Returns
        -------
        RelaySystem
            The same loop with the other relay; what is not given is kept.
        """
        from dataclasses import replace

        new = make_relay(self.relay, relay_height=relay_height, hysteresis=hysteresis,
                         levels=levels, dead_zone=dead_zone, relay=relay)
        return replace(self, relay=new, relay_height=None, hysteresis=None)

    def with_input(self, value) -> "RelaySystem":
        """Copy with another constant input ``R`` [units of y] at the relay."""
        from dataclasses import replace

        return replace(self, input=value)

    def scaled_time(self, factor: float) -> "RelaySystem":
        """The loop with time compressed by ``factor``: ``G(p) -> G(p/factor)``.

        Every frequency of the result is ``factor`` times that of ``self``.
        """
        from dataclasses import replace

        factor = _finite_positive("factor", factor, "-")
        return replace(self, A=self.A * factor, B=self.B * factor, delay=self.delay / factor)

    def with_delay(self, delay) -> "RelaySystem":
        """Copy with another dead time ``delay`` [s] (``>= 0``)."""
        from dataclasses import replace

        return replace(self, delay=delay)

    def __repr__(self):
        extra = f", delay={self.delay}" if self.delay > 0 else ""
        if self.input != 0.0:
            extra += f", input={self.input}"
        if self.relay.is_classic:
            rel = f"relay_height={self.relay_height}, hysteresis={self.hysteresis}"
        else:
            rel = f"relay={self.relay!r}"
        return (f"RelaySystem(name={self.name!r}, n_states={self.n_states}, "
                f"{rel}{extra})")


def _finite(name, value, unit):
    if isinstance(value, bool):
        raise ValueError(f"{name} must be a number, got {value!r} [{unit}]")
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r} [{unit}]") from None
    if not np.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value} [{unit}]")
    return value


def _resolve_relay(relay, relay_height, hysteresis) -> Relay:
    """The :class:`Relay` of a :class:`RelaySystem` from its three fields."""
    if relay is None:
        d = 1.0 if relay_height is None else _finite_positive("relay_height", relay_height,
                                                             "units of w")
        eps = 0.0 if hysteresis is None else _finite_positive("hysteresis", hysteresis,
                                                             "units of y", allow_zero=True)
        return Relay.symmetric(d, hysteresis=eps)
    if not isinstance(relay, Relay):
        raise TypeError(f"relay must be a Relay, got {type(relay).__name__}")
    if relay_height is not None and float(relay_height) != relay.height:
        raise ValueError(f"relay_height={relay_height!r} disagrees with relay={relay!r} "
                         f"(its half swing is {relay.height:g} [units of w]); give one")
    if hysteresis is not None and float(hysteresis) != relay.hysteresis:
        raise ValueError(f"hysteresis={hysteresis!r} disagrees with relay={relay!r} "
                         f"[units of y]; give one")
    return relay


def make_relay(base=None, *, relay_height=None, hysteresis=None, levels=None, dead_zone=None,
               relay=None) -> Relay:
    """A :class:`Relay` from the ways the API and the CLI name its parts.

    Parameters
    ----------
    base : Relay, optional
        What is not given is taken from it (default ``Relay()``: levels +-1).
    relay_height : float, optional
        ``d > 0``: levels ``+d`` and ``-d`` [units of w].
    hysteresis : float, optional
        ``eps >= 0`` [units of y].
    levels : (float, float), optional
        ``(high, low)``, ``high > 0 > low`` [units of w].
    dead_zone : float, optional
        ``Delta >= 0`` [units of y].
    relay : Relay, optional
        The whole characteristic; nothing else may be given with it.

    Returns
    -------
    Relay

    Raises
    ------
    ValueError
        For ``relay_height`` together with ``levels``, ``relay`` with any other part, or a
        bad value (named with its unit).
    """
    if relay is not None:
        if any(v is not None for v in (relay_height, hysteresis, levels, dead_zone)):
            raise ValueError("give the relay either as relay= or by its parts "
                             "(relay_height/levels, hysteresis, dead_zone), not both")
        if not isinstance(relay, Relay):
            raise TypeError(f"relay must be a Relay, got {type(relay).__name__}")
        return relay
    base = Relay() if base is None else base
    if relay_height is not None and levels is not None:
        raise ValueError("give relay_height (levels +-d) or levels (high, low), not both")
    high, low = base.high, base.low
    if relay_height is not None:
        d = _finite_positive("relay_height", relay_height, "units of w")
        high, low = d, -d
    if levels is not None:
        try:
            high, low = levels
        except (TypeError, ValueError):
            raise ValueError(f"levels must be a pair (high, low) [units of w], got "
                             f"{levels!r}") from None
    return Relay(high=high, low=low,
                 dead_zone=base.dead_zone if dead_zone is None else dead_zone,
                 hysteresis=base.hysteresis if hysteresis is None else hysteresis)


def display_measures(system, state_max, state_min, state_mean) -> dict:
    """The display measures of ``system.display`` from per-state extremes and means.

    For the first display entry ``(name, (unit, factor))`` the keys are
    ``amplitude_<unit>`` (half peak-to-peak), ``peak_<unit>`` (max ``|x|``) and
    ``mean_<unit>``; the other entries get the prefix ``<name>_``.  For the castor:
    ``amplitude_deg``, ``peak_deg``, ``mean_deg``, ``delta_amplitude_m``,
    ``delta_peak_m``, ``delta_mean_m``.

    Parameters
    ----------
    system : RelaySystem
        The loop (its ``display``: state name -> ``(unit, factor)``).
    state_max, state_min, state_mean : mapping
        State name -> its maximum, minimum and time average (in the state's own unit).

    Returns
    -------
    dict
        Measure name -> value in the display unit (the state's unit times ``factor``).
    """
    out = {}
    for i, (nm, (unit, factor)) in enumerate(system.display.items()):
        pre = "" if i == 0 else f"{nm}_"
        hi, lo = float(state_max[nm]), float(state_min[nm])
        # factor * (...) as np.degrees rounds it: the castor numbers stay bit-identical
        out[f"{pre}amplitude_{unit}"] = float(factor * (0.5 * (hi - lo)))
        out[f"{pre}peak_{unit}"] = float(factor * max(abs(hi), abs(lo)))
        out[f"{pre}mean_{unit}"] = float(factor * float(state_mean[nm]))
    return out


class MeasuresAsAttributes:
    """Mixin: a result's display measures (its ``measures`` dict, see
    :func:`display_measures`) read as attributes, e.g. ``attractor.amplitude_deg``.

    ``__getattr__`` is only called for missing attributes, so the fields win; a name that
    is neither a field nor a measure raises ``AttributeError`` listing the measures.
    """

    __slots__ = ()

    def __getattr__(self, name):
        measures = self.__dict__.get("measures", {})
        if name in measures:
            return measures[name]
        raise AttributeError(f"{type(self).__name__!r} has no attribute {name!r} (display "
                             f"measures: {', '.join(measures) or 'none'})")


def parse_coefficients(text, name="coefficients"):
    """Parse polynomial coefficients given as a string ("1 2 3", "1,2,3"), a sequence
    (whose items may be such strings) or a single number (a constant polynomial).

    Parameters
    ----------
    text : str, float or sequence
        The coefficients, highest power first.
    name : str, optional
        The parameter's name, for the messages.

    Returns
    -------
    ndarray of float

    Raises
    ------
    ValueError
        If there is no coefficient, or a coefficient is not a finite number.

    Examples
    --------
    >>> parse_coefficients("1, 2 3")
    array([1., 2., 3.])
    >>> parse_coefficients(5)
    array([5.])
    """
    if isinstance(text, str):
        parts = [p for p in text.replace(",", " ").split() if p]
    elif np.ndim(text) == 0:
        parts = [text]                 # a constant, e.g. a gain as the numerator
    else:
        parts = []
        for item in text:
            if isinstance(item, str):
                parts.extend(p for p in item.replace(",", " ").split() if p)
            else:
                parts.append(item)
    if not parts:
        raise ValueError(f"{name} is empty")
    out = []
    for p in parts:
        try:
            v = float(p)
        except (TypeError, ValueError):
            raise ValueError(f"{name}: {p!r} is not a number") from None
        if not np.isfinite(v):
            raise ValueError(f"{name}: {p!r} is not finite")
        out.append(v)
    return np.array(out)


def tf_relay_system(num, den, relay_height=None, hysteresis=None, name=None,
                    delay=0.0, *, levels=None, dead_zone=None, input=0.0,
                    relay=None) -> RelaySystem:
    """Relay loop around ``G(p) = num(p)/den(p)`` (coefficients highest power first),
    optionally with a dead time ``delay`` [s]: ``y = G(p) e^{-p delay} w``.

    ``G`` must be strictly proper (deg num < deg den), which is what a relay loop with a
    well-defined switching needs.  A realisation in controllable canonical form is used,
    balanced (:func:`~castor_tsypkin.relay.conditioning.balanced`: an exact power-of-two
    state scaling) from order :data:`~castor_tsypkin.relay.conditioning.BALANCE_ORDER`
    on, so the states of a high-order loop are scaled copies of the canonical ones.

    Parameters
    ----------
    num, den : str, float or sequence
        Numerator and denominator coefficients (:func:`parse_coefficients`); leading
        zeros are dropped and both are divided by the leading denominator coefficient.
    relay_height : float, optional
        Relay height ``d`` [units of w]: levels ``+-d`` (default 1).
    hysteresis : float, optional
        Hysteresis half-width ``eps`` [units of y] (default 0).
    name : str, optional
        Label of the loop; default the transfer function written out.
    delay : float, optional
        Dead time [s].
    levels : (float, float), optional
        ``(high, low)`` relay levels [units of w] instead of ``relay_height``.
    dead_zone : float, optional
        Dead zone of a three-position relay [units of y].
    input : float, optional
        Constant input ``R`` at the relay, ``e = R - y`` [units of y].
    relay : Relay, optional
        The whole relay (see :func:`make_relay`).

    Returns
    -------
    RelaySystem
        With ``meta["num"]`` and ``meta["den"]`` the normalised coefficients.

    Raises
    ------
    ValueError
        For coefficients that are not finite numbers, an all-zero numerator or
        denominator, a constant denominator, a ``G`` that is not strictly proper, an
        order beyond :data:`~castor_tsypkin.relay.domains.MAX_STATES`, a negative delay
        or a bad relay.

    Examples
    --------
    >>> rs = tf_relay_system([1], [1, 2, 1], relay_height=0.5)
    >>> rs.n_states, rs.relay_height, rs.name
    (2, 0.5, 'G(p) = [1] / [1 2 1]')
    """
    num = parse_coefficients(num, "numerator")
    den = parse_coefficients(den, "denominator")
    if not np.any(den != 0):
        raise ValueError("denominator is all zero: G(p) is undefined")
    den = np.trim_zeros(den, "f")
    if not np.any(num != 0):
        raise ValueError("numerator is all zero: G(p) = 0 cannot oscillate")
    num = np.trim_zeros(num, "f")
    if len(den) < 2:
        raise ValueError("denominator is a constant: G(p) must have at least one pole")
    if len(num) >= len(den):
        kind = "improper" if len(num) > len(den) else "not strictly proper"
        raise ValueError(
            f"transfer function is {kind} (numerator degree {len(num) - 1}, denominator "
            f"degree {len(den) - 1}); a relay loop needs deg num < deg den")
    check_order(len(den) - 1, "the transfer function")
    lead = den[0]
    den = den / lead
    num = num / lead
    if not (np.all(np.isfinite(den)) and np.all(np.isfinite(num))):
        raise ValueError(f"denominator: dividing the coefficients by the leading one, "
                         f"{lead:g}, overflows double precision; rescale them")
    n = len(den) - 1
    A = np.zeros((n, n))
    if n > 1:
        A[:-1, 1:] = np.eye(n - 1)
    A[-1, :] = -den[1:][::-1]
    B = np.zeros(n)
    B[-1] = 1.0
    C = np.zeros(n)
    C[: len(num)] = num[::-1]
    delay = _finite_positive("delay", delay, "s", allow_zero=True)
    from .conditioning import BALANCE_ORDER, balanced

    if n >= BALANCE_ORDER:  # exact power-of-two scaling: the same G, better conditioned
        A, B, C = balanced(A, B, C)
    label = name or f"G(p) = [{' '.join(f'{c:g}' for c in num)}] / [{' '.join(f'{c:g}' for c in den)}]"
    if delay > 0 and not name:
        label += f" e^(-{delay:g} p)"
    rel = make_relay(relay_height=relay_height, hysteresis=hysteresis, levels=levels,
                     dead_zone=dead_zone, relay=relay)
    return RelaySystem(A, B, C, relay=rel, name=label, input=input,
                       meta={"num": num.tolist(), "den": den.tolist()}, delay=delay)


def discrete_time_message(dt) -> str:
    """The one message for a discrete-time input (sampling time ``dt``).

    Parameters
    ----------
    dt : float or True
        The sampling time [s] (``True``: unspecified).

    Returns
    -------
    str

    Examples
    --------
    >>> print(discrete_time_message(0.1))  # doctest: +NORMALIZE_WHITESPACE
    sys is a discrete-time system (sampling time dt = 0.1 s); the relay loop needs a
    continuous-time linear part (dt = 0 or None)
    """
    what = "unspecified" if dt is True else f"{dt!r} s"
    return (f"sys is a discrete-time system (sampling time dt = {what}); the relay loop "
            "needs a continuous-time linear part (dt = 0 or None)")


def check_continuous_time(sys):
    """Reject ``sys`` if it is discrete-time: any ``dt`` attribute other than ``0``,
    ``None`` or ``False`` (python-control's ``True`` means discrete with an unspecified
    sampling time).

    Parameters
    ----------
    sys : object
        Anything; an object without ``dt`` (or whose ``dt`` fails) passes.

    Raises
    ------
    ValueError
        With :func:`discrete_time_message`.
    """
    try:
        dt = getattr(sys, "dt", None)
    except Exception:  # noqa: BLE001 - a property that fails is no sampling time
        return
    if dt is None or dt is False:
        return
    if dt is True:
        raise ValueError(discrete_time_message(dt))
    try:
        zero = bool(dt == 0)
    except (TypeError, ValueError):
        zero = False
    if not zero:
        raise ValueError(discrete_time_message(dt))


def as_relay_system(sys, relay_height=None, hysteresis=None, delay=None, *, levels=None,
                    dead_zone=None, input=None, relay=None) -> RelaySystem:
    """Coerce ``sys`` to a :class:`RelaySystem`.

    Accepts a :class:`RelaySystem`, a SISO python-control ``StateSpace`` (with ``D = 0``)
    or ``TransferFunction`` (strictly proper), or any object with a ``relay_system()``
    method (for example ``CastorParameters``).

    Parameters
    ----------
    sys : RelaySystem, python-control LTI or object with ``relay_system()``
        The loop or its linear part.
    relay_height : float, optional
        Relay height ``d`` [units of w] (symmetric levels ``+-d``).
    hysteresis : float, optional
        Hysteresis half-width ``eps`` [units of y].
    delay : float, optional
        Dead time [s] (python-control has no delay type, so a dead time in front of an
        LTI is passed here).
    levels : (float, float), optional
        ``(high, low)`` relay levels [units of w] instead of ``relay_height``.
    dead_zone : float, optional
        Dead zone of a three-position relay [units of y].
    input : float, optional
        Constant input ``R`` at the relay, ``e = R - y`` [units of y].
    relay : Relay, optional
        The whole relay (see :func:`make_relay`).

    Each given value overrides the system's own.

    Returns
    -------
    RelaySystem
        ``sys`` itself when it is one and nothing is overridden.

    Raises
    ------
    ValueError
        For a discrete-time input: any object whose ``dt`` is not ``0``/``None``
        (python-control ``TransferFunction`` or ``StateSpace``, scipy ``dlti``, ...),
        with one message, :func:`discrete_time_message`; for a MIMO or non-strictly
        proper LTI, a bad relay or a bad delay.
    TypeError
        For any other kind of ``sys``.
    """
    check_continuous_time(sys)
    if isinstance(sys, RelaySystem):
        rs = sys
    elif hasattr(sys, "relay_system") and callable(sys.relay_system):
        rs = sys.relay_system()
    else:
        try:
            import control
        except ImportError:  # pragma: no cover
            control = None
        if control is not None and isinstance(sys, control.TransferFunction):
            if sys.ninputs != 1 or sys.noutputs != 1:
                raise ValueError("sys must be SISO")
            num = np.atleast_1d(np.squeeze(sys.num[0][0]))
            den = np.atleast_1d(np.squeeze(sys.den[0][0]))
            rs = tf_relay_system(num, den)
        elif control is not None and isinstance(sys, control.StateSpace):
            if sys.ninputs != 1 or sys.noutputs != 1:
                raise ValueError("sys must be SISO")
            D = np.asarray(sys.D, float)
            if np.any(D != 0):
                raise ValueError("sys has a direct feed-through D != 0; a relay loop needs a "
                                 "strictly proper linear part")
            rs = RelaySystem(np.asarray(sys.A), np.asarray(sys.B).ravel(),
                             np.asarray(sys.C).ravel(), name="state-space system")
        else:
            raise TypeError(
                f"sys must be a RelaySystem, CastorParameters or a python-control "
                f"TransferFunction/StateSpace, got {type(sys).__name__}")
    if any(v is not None for v in (relay_height, hysteresis, levels, dead_zone, relay)):
        rs = rs.with_relay(relay_height, hysteresis, levels=levels, dead_zone=dead_zone,
                           relay=relay)
    if input is not None:
        rs = rs.with_input(input)
    if delay is not None:
        delay = _finite_positive("delay", delay, "s", allow_zero=True)
        if delay != rs.delay:
            rs = rs.with_delay(delay)
    return rs
