r"""Which relay mode follows which, on which threshold: the switching table of a loop.

The relay of a :class:`~castor_tsypkin.relay.system.RelaySystem` sees ``e = R - y``,
``y = C x`` (``R`` the constant input) and drives ``x' = A x + B w``.  Between two
switches the loop is in one *mode*, an affine ODE: a relay output level (``w`` = high,
low or, with a dead zone, 0) or Filippov sliding on a threshold surface.  This module
turns a :class:`~castor_tsypkin.relay.shapes.Relay` into data: the modes, the guard of
every threshold a mode can leave through, and the mode that follows.  The event-exact
flow (:mod:`.filippov` and its kernels) reads only this table; a new relay shape is a
new table, not a new branch.

Mode codes
----------
* ``+1``: the low level (``w = low``; for the classical loop ``w = -d sgn y`` the
  ``y > 0`` side, hence the code);
* ``-1``: the high level;
* ``0``: sliding on the two-position surface ``e = 0`` between low and high;
* ``2``: the dead band (``w = 0``, three-position relays);
* ``+3``: sliding on the lower threshold ``e = -Delta`` between low and the dead band;
* ``-3``: sliding on the upper threshold ``e = +Delta`` between high and the dead band.

Switching rules (thresholds ``on = Delta + eps``, ``off = Delta - eps``)
------------------------------------------------------------------------
* low leaves when ``e`` rises through ``-off`` (to the dead band; two-position: to high);
* high leaves when ``e`` falls through ``+off`` (to the dead band; two-position: to low);
* the dead band leaves for high when ``e`` rises through ``+on``, for low when it falls
  through ``-on``.

Each guard is ``g = s C x + k >= 0`` inside its mode (``s = +-1``), zero on its threshold.

Filippov sliding
----------------
On a threshold surface ``y = c`` shared by both directions (``on == off``: no
hysteresis), with the level ``w_a`` on the ``y > c`` side and ``w_b > w_a`` on the
``y < c`` side, the fields point against each other where ``y'`` is negative above and
positive below: ``-C B w_b < C A x < -C B w_a``, i.e. ``C B > 0`` and the equivalent
control ``w_eq = -C A x / (C B)`` strictly between the two levels.  The motion then
slides with ``x' = (I - B C/(C B)) A x`` (the same field on every surface
``y = const``), and leaves when ``w_eq`` reaches one of the levels, into that level's
mode (the exit guards ``-C A x - C B w_a >= 0`` and ``C A x + C B w_b >= 0``).
"""
from __future__ import annotations

from dataclasses import dataclass

__all__ = ["LOW", "HIGH", "SLIDE", "DEAD_BAND", "SLIDE_LOWER", "SLIDE_UPPER",
           "SLIDING_CODES", "Mode", "Guard", "SwitchingTable", "switching_table"]

LOW, HIGH, SLIDE, DEAD_BAND, SLIDE_LOWER, SLIDE_UPPER = 1, -1, 0, 2, 3, -3
#: the codes of the sliding modes
SLIDING_CODES = frozenset((SLIDE, SLIDE_LOWER, SLIDE_UPPER))

_NAMES = {LOW: "low", HIGH: "high", SLIDE: "sliding", DEAD_BAND: "dead band",
          SLIDE_LOWER: "sliding on the lower threshold",
          SLIDE_UPPER: "sliding on the upper threshold"}


@dataclass(frozen=True)
class Mode:
    """One mode of the relay loop.

    Attributes
    ----------
    code : int
        The mode code (module docstring).
    level : float or None
        The relay output ``w`` of a level mode [units of w]; ``None`` for sliding.
    surface : float or None
        Sliding only: the surface ``y = surface`` [units of y].
    above, below : int or None
        Sliding only: the codes of the level modes on the ``y > surface`` and
        ``y < surface`` sides (``w_a < w_b``), the modes the motion leaves into.
    """

    code: int
    level: float | None = None
    surface: float | None = None
    above: int | None = None
    below: int | None = None

    @property
    def sliding(self) -> bool:
        """A sliding mode."""
        return self.level is None

    @property
    def name(self) -> str:
        return _NAMES[self.code]


@dataclass(frozen=True)
class Guard:
    """A threshold a level mode leaves through: ``g = sign C x + const >= 0`` inside the
    mode.

    Attributes
    ----------
    sign : float
        ``+1`` (the mode lives above the threshold in ``y``) or ``-1``.
    const : float
        The constant of ``g`` [units of y].
    target : int
        The code of the level mode that follows the switch.
    slide : int or None
        The code of the sliding mode entered instead where the fields point against each
        other on the threshold (``None`` where the threshold admits no sliding).
    threshold : str
        The threshold, for messages (``"e = +on"``, ...).
    """

    sign: float
    const: float
    target: int
    slide: int | None
    threshold: str


@dataclass(frozen=True)
class SwitchingTable:
    """The modes, guards and mirror symmetry of one relay loop (:func:`switching_table`).

    Attributes
    ----------
    modes : tuple of Mode
        In the order of the kernel's mode index (low, high first).
    guards : dict
        Code of a level mode -> its tuple of :class:`Guard`.
    mirror : dict or None
        Code -> code of the mirror image ``x -> -x`` (a symmetric relay, ``R = 0``);
        ``None`` when the loop has no such symmetry.
    surfaces : tuple
        The thresholds shared by both directions (no hysteresis), as ``(c, above,
        below, slide)``: the surface ``y = c``, the codes of the levels above and below
        it and of the sliding mode on it (``None`` where ``C B <= 0``).
    CB : float
        ``C B`` (sliding needs ``C B > 0``).
    input : float
        ``R`` [units of y].
    on, off, hysteresis : float
        The relay's thresholds and hysteresis [units of y].
    """

    modes: tuple
    guards: dict
    mirror: dict | None
    surfaces: tuple
    CB: float
    input: float
    on: float
    off: float
    hysteresis: float

    @property
    def codes(self) -> tuple:
        """The mode codes, in the kernel's index order."""
        return tuple(m.code for m in self.modes)

    @property
    def structure(self) -> tuple:
        """What the layout of the compiled guards depends on, and nothing else: per mode
        its code, whether it slides, the levels it leaves into, and the target and
        sliding mode of each of its guards (not the thresholds, the levels or ``C B``)."""
        return tuple((m.code, m.sliding, m.above, m.below,
                      tuple((g.target, g.slide) for g in self.guards.get(m.code, ())))
                     for m in self.modes)

    def mode(self, code) -> Mode:
        """The :class:`Mode` of ``code`` (``ValueError`` if the loop has none)."""
        for m in self.modes:
            if m.code == code:
                return m
        raise ValueError(f"mode must be one of {self.codes} for this loop, got {code!r}")

    def index(self, code) -> int:
        """The kernel's index of the mode ``code``."""
        return self.codes.index(code)

    @property
    def can_slide(self) -> bool:
        """The loop has a sliding mode."""
        return any(m.sliding for m in self.modes)

    def slides_at(self, code, cax) -> bool:
        """On the surface of the sliding mode ``code``, with ``C A x = cax``: do the
        fields point against each other (``-C B w_b < cax < -C B w_a``)?"""
        m = self.mode(code)
        lo, hi = self.slide_interval(m)
        return lo < cax < hi

    def slide_interval(self, m: Mode):
        """``(-C B w_b, -C B w_a)``: the values of ``C A x`` for which the motion slides
        on the surface of the sliding mode ``m``."""
        wa = self.mode(m.above).level
        wb = self.mode(m.below).level
        return 0.0 - self.CB * wb, 0.0 - self.CB * wa

    def initial_mode(self, y, cax) -> int:
        """The mode a motion starting at ``y = C x`` (with ``C A x = cax``) is in.

        Off the thresholds, the level the relay has there (inside a hysteresis band,
        where either is possible, the dead band or, for a two-position relay, the level
        of the side of ``e = 0``).  On a threshold without hysteresis: sliding where the
        fields point against each other, else the side they both point to, read off the
        field of the mean of the two levels (for ``C B <= 0`` the sign of ``C A x``)."""
        for c, above, below, sl in self.surfaces:
            if y == c:
                if sl is not None and self.slides_at(sl, cax):
                    return sl
                mid = 0.5 * (self.mode(above).level + self.mode(below).level)
                return above if cax + self.CB * mid >= 0 else below
        e = self.input - y
        if not any(m.code == DEAD_BAND for m in self.modes):
            if self.hysteresis > 0:
                return LOW if e <= 0 else HIGH
            return LOW if e < 0 else HIGH
        if e >= self.on:
            return HIGH
        if e <= -self.on:
            return LOW
        return DEAD_BAND


def switching_table(relay, input=0.0, CB=0.0) -> SwitchingTable:
    """The :class:`SwitchingTable` of ``relay`` with the constant input ``R = input``
    and ``C B = CB``.

    Parameters
    ----------
    relay : Relay
    input : float
        ``R`` [units of y].
    CB : float
        ``C B`` of the loop.

    Returns
    -------
    SwitchingTable
    """
    R = float(input)
    CB = float(CB)
    on, off = relay.thresholds
    eps = relay.hysteresis
    slide = eps == 0.0 and CB > 0.0
    if not relay.three_position:
        modes = [Mode(LOW, level=relay.low), Mode(HIGH, level=relay.high)]
        guards = {
            LOW: (Guard(1.0, 0.0 - (R + off), HIGH, SLIDE if slide else None, "e = -off"),),
            HIGH: (Guard(-1.0, R - off, LOW, SLIDE if slide else None, "e = +off"),),
        }
        if slide:
            modes.append(Mode(SLIDE, surface=R, above=LOW, below=HIGH))
        surfaces = ((R, LOW, HIGH, SLIDE if slide else None),) if eps == 0.0 else ()
        mirror = {LOW: HIGH, HIGH: LOW, SLIDE: SLIDE}
    else:
        dz = relay.dead_zone
        modes = [Mode(LOW, level=relay.low), Mode(HIGH, level=relay.high),
                 Mode(DEAD_BAND, level=0.0)]
        guards = {
            LOW: (Guard(1.0, 0.0 - (R + off), DEAD_BAND, SLIDE_LOWER if slide else None,
                        "e = -off"),),
            HIGH: (Guard(-1.0, R - off, DEAD_BAND, SLIDE_UPPER if slide else None,
                         "e = +off"),),
            # the dead band: e < on (row +C) and e > -on (row -C)
            DEAD_BAND: (Guard(1.0, on - R, HIGH, SLIDE_UPPER if slide else None, "e = +on"),
                        Guard(-1.0, R + on, LOW, SLIDE_LOWER if slide else None, "e = -on")),
        }
        if slide:
            modes.append(Mode(SLIDE_LOWER, surface=R + dz, above=LOW, below=DEAD_BAND))
            modes.append(Mode(SLIDE_UPPER, surface=R - dz, above=DEAD_BAND, below=HIGH))
        surfaces = (((R + dz, LOW, DEAD_BAND, SLIDE_LOWER if slide else None),
                     (R - dz, DEAD_BAND, HIGH, SLIDE_UPPER if slide else None))
                    if eps == 0.0 else ())
        mirror = {LOW: HIGH, HIGH: LOW, DEAD_BAND: DEAD_BAND, SLIDE_LOWER: SLIDE_UPPER,
                  SLIDE_UPPER: SLIDE_LOWER}
    symmetric = relay.is_symmetric and R == 0.0
    return SwitchingTable(tuple(modes), guards, mirror if symmetric else None, surfaces, CB,
                          R, on, off, eps)
