"""Generic relay feedback loop ``y = G(p) w``, ``w = -d sgn(y)``.

The castor physics (``castor_tsypkin.castor``) produces one of these; everything in
:mod:`castor_tsypkin.relay` works on a :class:`RelaySystem` and knows nothing about castors.

State-space form::

    x' = A x + B w,    y = C x,    w = -d * relay(y)

where ``relay`` is the ideal sign (``hysteresis = 0``) or a relay with hysteresis that
switches to +1 when ``y`` rises through ``+eps`` and to -1 when it falls through ``-eps``.
For the castor, ``A`` is eq. (30) (misprint fixed), ``B = u`` of (29), ``C = q^T`` of (28),
``d = 1`` and ``eps = 0``, so that ``x' = A x - u sgn(q^T x)`` is eq. (31).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

__all__ = ["RelaySystem", "as_relay_system", "parse_coefficients", "tf_relay_system",
           "check_continuous_time", "discrete_time_message"]


def _finite_positive(name, value, unit, allow_zero=False):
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


#: largest output scale ``d |B| |C|`` (and hysteresis) accepted: the exponentials of the
#: augmented matrix ``[[A, d B], [0, 0]]`` mix the scales of ``A`` and ``d B`` and lose
#: precision as ``d`` grows (measured on 1/(p+1)^3, cycle amplitude / d against d = 1:
#: 1e-12 relative at 1e15, 3e-10 at 1e20, 1.5e-5 at 1e30, wrong at 1e50, overflow at 1e60;
#: relay_height = 1e308 gave ``nan`` in the tables)
MAX_LOOP_SCALE = 1e15


def _check_scale(d, eps, B, C):
    """ValueError for a relay height / hysteresis / loop gain beyond :data:`MAX_LOOP_SCALE`."""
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
    """A linear plant closed by a (possibly hysteretic) relay.

    Parameters
    ----------
    A : (n, n) array_like
        State matrix.
    B : (n,) array_like
        Input vector (the relay output ``w`` enters through it).
    C : (n,) array_like
        Output row; ``y = C x`` is the relay input.
    relay_height : float, default 1
        ``d > 0``; the relay output is ``w = -d sgn(y)`` (units of ``w``).
    hysteresis : float, default 0
        Half-width ``eps >= 0`` of the hysteresis band, in units of ``y``.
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
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    relay_height: float = 1.0
    hysteresis: float = 0.0
    name: str = ""
    state_names: tuple = ()
    output_name: str = "y"
    divergence_limit: float | None = None
    divergence_state: int | None = None
    meta: dict = field(default_factory=dict)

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
        for M in (A, B, C):
            M.setflags(write=False)
        object.__setattr__(self, "A", A)
        object.__setattr__(self, "B", B)
        object.__setattr__(self, "C", C)
        object.__setattr__(self, "relay_height",
                           _finite_positive("relay_height", self.relay_height, "units of w"))
        object.__setattr__(self, "hysteresis",
                           _finite_positive("hysteresis", self.hysteresis, "units of y",
                                            allow_zero=True))
        _check_scale(self.relay_height, self.hysteresis, B, C)
        if not self.state_names:
            object.__setattr__(self, "state_names", tuple(f"x{i}" for i in range(n)))
        if len(self.state_names) != n:
            raise ValueError(f"state_names must have {n} entries, got {len(self.state_names)}")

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
    def lti(self):
        """The linear part as a ``control.StateSpace`` (input ``w``, output ``y``)."""
        import control

        return control.ss(self.A, self.B.reshape(-1, 1), self.C.reshape(1, -1), 0)

    @cached_property
    def tf(self):
        """The linear part as a ``control.TransferFunction``."""
        import control

        return control.ss2tf(self.lti)

    def with_relay(self, relay_height=None, hysteresis=None) -> "RelaySystem":
        """Copy with another relay height and/or hysteresis."""
        from dataclasses import replace

        kw = {}
        if relay_height is not None:
            kw["relay_height"] = relay_height
        if hysteresis is not None:
            kw["hysteresis"] = hysteresis
        return replace(self, **kw)

    def scaled_time(self, factor: float) -> "RelaySystem":
        """The loop with time compressed by ``factor``: ``G(p) -> G(p/factor)``.

        Every frequency of the result is ``factor`` times that of ``self``.
        """
        from dataclasses import replace

        factor = _finite_positive("factor", factor, "-")
        return replace(self, A=self.A * factor, B=self.B * factor)

    def __repr__(self):
        return (f"RelaySystem(name={self.name!r}, n_states={self.n_states}, "
                f"relay_height={self.relay_height}, hysteresis={self.hysteresis})")


def parse_coefficients(text, name="coefficients"):
    """Parse polynomial coefficients given as a string ("1 2 3", "1,2,3"), a sequence or
    a single number (a constant polynomial).

    Raises
    ------
    ValueError
        If a coefficient is not a finite number.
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


def tf_relay_system(num, den, relay_height=1.0, hysteresis=0.0, name=None) -> RelaySystem:
    """Relay loop around ``G(p) = num(p)/den(p)`` (coefficients highest power first).

    ``G`` must be strictly proper (deg num < deg den), which is what a relay loop with a
    well-defined switching needs.  A realisation in controllable canonical form is used,
    balanced (:func:`~castor_tsypkin.relay.conditioning.balanced`: an exact power-of-two
    state scaling) from order :data:`~castor_tsypkin.relay.conditioning.BALANCE_ORDER`
    on, so the states of a high-order loop are scaled copies of the canonical ones.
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
    lead = den[0]
    den = den / lead
    num = num / lead
    n = len(den) - 1
    A = np.zeros((n, n))
    if n > 1:
        A[:-1, 1:] = np.eye(n - 1)
    A[-1, :] = -den[1:][::-1]
    B = np.zeros(n)
    B[-1] = 1.0
    C = np.zeros(n)
    C[: len(num)] = num[::-1]
    from .conditioning import BALANCE_ORDER, balanced

    if n >= BALANCE_ORDER:  # exact power-of-two scaling: the same G, better conditioned
        A, B, C = balanced(A, B, C)
    label = name or f"G(p) = [{' '.join(f'{c:g}' for c in num)}] / [{' '.join(f'{c:g}' for c in den)}]"
    return RelaySystem(A, B, C, relay_height=relay_height, hysteresis=hysteresis, name=label,
                       meta={"num": num.tolist(), "den": den.tolist()})


def discrete_time_message(dt) -> str:
    """The one message for a discrete-time input (sampling time ``dt``)."""
    what = "unspecified" if dt is True else f"{dt!r} s"
    return (f"sys is a discrete-time system (sampling time dt = {what}); the relay loop "
            "needs a continuous-time linear part (dt = 0 or None)")


def check_continuous_time(sys):
    """Reject ``sys`` if it is discrete-time: any ``dt`` attribute other than ``0``,
    ``None`` or ``False`` (python-control's ``True`` means discrete with an unspecified
    sampling time)."""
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


def as_relay_system(sys, relay_height=None, hysteresis=None) -> RelaySystem:
    """Coerce ``sys`` to a :class:`RelaySystem`.

    Accepts a :class:`RelaySystem`, a SISO python-control ``StateSpace`` or
    ``TransferFunction`` (strictly proper), or any object with a ``relay_system()``
    method (for example ``CastorParameters``).  ``relay_height`` / ``hysteresis``
    override the system's own values when given.

    Raises
    ------
    ValueError
        For a discrete-time input: any object whose ``dt`` is not ``0``/``None``
        (python-control ``TransferFunction`` or ``StateSpace``, scipy ``dlti``, ...),
        with one message, :func:`discrete_time_message`.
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
    if relay_height is not None or hysteresis is not None:
        rs = rs.with_relay(relay_height, hysteresis)
    return rs
