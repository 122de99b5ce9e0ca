"""Arguments shared by the analysis commands, and how they turn into a system.

Every analysis command accepts one of ``--case N``, ``--params FILE`` or
``--tf NUM DEN`` (coefficients highest power first, separated by spaces or commas),
plus the relay options (``--relay-height`` or ``--relay-levels``, ``--hysteresis``,
``--dead-zone``, ``--input``) and, for ``--tf`` loops, ``--delay``.
"""
from __future__ import annotations

import json
from dataclasses import dataclass

from .._protocol import json_ready

__all__ = [
    "add_system_arguments", "add_band_arguments", "add_harmonics_argument",
    "resolve_system", "resolve_band", "parse_harmonics", "SystemChoice", "print_json",
    "save_plot", "check_harmonics_exact", "write_figure", "add_relay_arguments",
    "relay_overrides", "check_output", "check_cost", "add_force_argument", "COST_LIMIT_S",
]


@dataclass(frozen=True)
class SystemChoice:
    """What the user selected on the command line.

    Attributes
    ----------
    case : int or None
        Paper case number, when ``--case`` was given.
    params : CastorParameters or None
        Castor parameters (``--case`` or ``--params``); ``None`` for ``--tf``.
    system : RelaySystem
        The relay loop to analyse.
    """

    case: int | None
    params: object | None
    system: object


def _number(name, unit):
    """argparse ``type`` for a float option: a non-number is reported with its name and
    unit, e.g. ``fmin must be a number, got 'abc' [Hz]`` (same text as the API)."""
    import argparse

    def parse(text):
        try:
            return float(text)
        except (TypeError, ValueError):
            raise argparse.ArgumentTypeError(
                f"{name} must be a number, got {text!r} [{unit}]") from None

    parse.__name__ = name
    return parse


def add_system_arguments(parser, tf=True, required=True):
    """Add ``--case | --params | --tf`` (+ relay options) to ``parser``.

    Parameters
    ----------
    parser : argparse.ArgumentParser
    tf : bool
        Offer ``--tf NUM DEN`` (a generic loop) besides the castor choices.
    required : bool
        Whether one of the choices must be given.
    """
    g = parser.add_mutually_exclusive_group(required=required)
    g.add_argument("--case", type=int, metavar="N", help="paper case number, 1-25 (Fig. 7)")
    g.add_argument("--params", metavar="FILE", help="castor parameters in a TOML file")
    if tf:
        g.add_argument("--tf", nargs=2, metavar=("NUM", "DEN"),
                       help="generic loop G(p)=NUM/DEN, coefficients highest power first, "
                            "separated by spaces or commas (quote them)")
        add_relay_arguments(parser)
        parser.add_argument("--delay", type=_number("delay", "s"), default=None, metavar="TAU",
                            help="dead time tau >= 0 [s] in the loop, y = G(p) e^{-p tau} w "
                                 "(with --tf; default 0)")


def add_relay_arguments(parser):
    """Add the relay options: ``--relay-height D`` (levels ``+-D``) or
    ``--relay-levels HIGH LOW``, ``--hysteresis EPS``, ``--dead-zone DELTA`` and
    ``--input R``.

    Parameters
    ----------
    parser : argparse.ArgumentParser
    """
    lv = parser.add_mutually_exclusive_group()
    lv.add_argument("--relay-height", type=_number("relay_height", "units of w"), default=None,
                    metavar="D", help="relay height d > 0: levels +d and -d (default 1)")
    lv.add_argument("--relay-levels", nargs=2, type=_number("relay level", "units of w"),
                    default=None, metavar=("HIGH", "LOW"),
                    help="asymmetric relay levels HIGH > 0 > LOW, units of w "
                         "(--relay-height D is --relay-levels D -D)")
    parser.add_argument("--hysteresis", type=_number("hysteresis", "units of y"), default=None,
                        metavar="EPS",
                        help="relay hysteresis half-width eps >= 0, units of y (default 0)")
    parser.add_argument("--dead-zone", type=_number("dead_zone", "units of y"), default=None,
                        metavar="DELTA",
                        help="dead zone Delta >= 0 of a three-position relay, units of y: it "
                             "switches on at Delta + eps and off at Delta - eps (default 0)")
    parser.add_argument("--input", type=_number("input", "units of y"), default=None,
                        metavar="R", help="constant input R at the relay, which sees "
                                          "e = R - y, units of y (default 0)")


def relay_overrides(args) -> dict:
    """The relay options given on the command line, as keyword arguments of
    :meth:`~castor_tsypkin.relay.system.RelaySystem.with_relay` (``levels``, ...) plus
    ``input``; empty when none was given.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed relay options of :func:`add_relay_arguments`.

    Returns
    -------
    dict
    """
    out = {}
    for key, attr in (("relay_height", "relay_height"), ("levels", "relay_levels"),
                      ("hysteresis", "hysteresis"), ("dead_zone", "dead_zone"),
                      ("input", "input")):
        v = getattr(args, attr, None)
        if v is not None:
            out[key] = tuple(v) if key == "levels" else v
    return out


def apply_relay_overrides(rs, overrides):
    """``rs`` with the options of :func:`relay_overrides` applied."""
    kw = dict(overrides)
    value = kw.pop("input", None)
    if kw:
        rs = rs.with_relay(kw.get("relay_height"), kw.get("hysteresis"),
                           levels=kw.get("levels"), dead_zone=kw.get("dead_zone"))
    if value is not None:
        rs = rs.with_input(value)
    return rs


#: default band of the castor, Hz
CASTOR_BAND_HZ = (1.0, 40.0)


def add_band_arguments(parser):
    """Add ``--fmin/--fmax`` in Hz (defaults: 1-40 Hz for a castor; for ``--tf`` a band
    bracketing the plant's poles, see :func:`castor_tsypkin.relay.crossings.default_band_hz`).

    Parameters
    ----------
    parser : argparse.ArgumentParser
    """
    parser.add_argument("--fmin", type=_number("fmin", "Hz"), default=None, metavar="HZ",
                        help="lower end of the frequency band in Hz (default 1 for a castor)")
    parser.add_argument("--fmax", type=_number("fmax", "Hz"), default=None, metavar="HZ",
                        help="upper end of the frequency band in Hz (default 40 for a castor)")


def parse_harmonics(text):
    """``"exact"`` or a positive integer number of odd harmonics (the API's own check,
    :func:`castor_tsypkin.relay.locus.parse_harmonics`, so both give the same message).

    Parameters
    ----------
    text : str

    Returns
    -------
    str or int

    Raises
    ------
    ValueError
        For anything else.

    Examples
    --------
    >>> parse_harmonics("exact"), parse_harmonics("3")
    ('exact', 3)
    """
    from ..relay.locus import parse_harmonics as _parse

    return _parse(text)


def check_harmonics_exact(text):
    """``predict``/``simulate`` with a delay use the exact locus only.

    Parameters
    ----------
    text : str or int
        The ``--harmonics`` value.

    Raises
    ------
    ValueError
        For anything but ``"exact"``.
    """
    if parse_harmonics(text) != "exact":
        raise ValueError(f"--harmonics must be 'exact' with --delay (the delayed cycles are "
                         f"built exactly), got {text!r}")


def add_harmonics_argument(parser, default="exact"):
    """Add ``--harmonics N|exact`` to ``parser``.

    Parameters
    ----------
    parser : argparse.ArgumentParser
    default : str or int
        The default of ``--harmonics``: ``"exact"`` or a number of odd harmonics.
    """
    parser.add_argument("--harmonics", default=default, metavar="N|exact",
                        help="number of odd harmonics in the Tsypkin sums, or 'exact' for "
                             f"the N->infinity locus (default {default})")


def resolve_band(args, choice=None):
    """Validated ``(fmin, fmax)`` in Hz from ``args``.

    Missing ends default to 1-40 Hz for a castor and to
    :func:`~castor_tsypkin.relay.crossings.default_band_hz` for a ``--tf`` loop.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed ``--fmin``/``--fmax``.
    choice : SystemChoice, optional
        The selected system (a castor or a ``--tf`` loop), for the defaults.

    Returns
    -------
    (float, float)

    Raises
    ------
    ValueError
        For a band that is empty, negative or not finite.
    """
    from ..relay.crossings import check_band, default_band_hz
    from ..relay.domains import check_band_for

    lo, hi = getattr(args, "fmin", None), getattr(args, "fmax", None)
    if lo is None or hi is None:
        if choice is not None and choice.params is None:
            dlo, dhi = default_band_hz(choice.system)
        else:
            dlo, dhi = CASTOR_BAND_HZ
        lo = dlo if lo is None else lo
        hi = dhi if hi is None else hi
    if choice is None:
        return check_band((lo, hi))
    # the band double precision resolves for this loop (one line with the reason)
    return check_band_for(choice.system, (lo, hi))


def resolve_system(args) -> SystemChoice:
    """Build the :class:`SystemChoice` described by ``--case/--params/--tf``.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line (of a parser set up by :func:`add_system_arguments`).

    Returns
    -------
    SystemChoice

    Raises
    ------
    ValueError
        For a bad parameter file, case number or transfer function (one line).
    """
    from ..relay.system import tf_relay_system

    overrides = relay_overrides(args)
    tau = getattr(args, "delay", None)
    if getattr(args, "tf", None):
        from ..relay.domains import order_cost

        num, den = args.tf
        rs = tf_relay_system(num, den, delay=0.0 if tau is None else tau)
        # a high order costs its eigendecomposition before anything else
        check_cost(getattr(args, "command", None) or "the command", order_cost(rs.n_states),
                   args)
        return SystemChoice(None, None, apply_relay_overrides(rs, overrides))
    if tau is not None:
        raise ValueError("--delay needs a --tf loop (the castor model has no dead time)")
    from ..castor import CastorParameters, paper_case

    if getattr(args, "case", None) is not None:
        params = paper_case(args.case)
        case = int(args.case)
    else:
        params = CastorParameters.from_toml(args.params)
        case = None
    rs = apply_relay_overrides(params.relay_system(), overrides)
    return SystemChoice(case, params, rs)


def print_json(obj):
    """Print ``obj`` as strict JSON (no NaN/Infinity) on stdout, made JSON-ready by
    :func:`castor_tsypkin._protocol.json_ready` (non-finite floats become ``null``).

    Parameters
    ----------
    obj : object
        Anything :func:`~castor_tsypkin._protocol.json_ready` accepts.
    """
    print(json.dumps(json_ready(obj), indent=2, allow_nan=False))


def save_plot(result, path, figsize=(9, 6), dpi=120):
    """Draw ``result.plot(ax=...)`` on a new figure (Agg backend), save it to ``path``
    and close it.

    Parameters
    ----------
    result : object
        A result with ``.plot(ax=...)``.
    path : str or path-like
        The file to write (format from the extension).
    figsize : (float, float)
        Figure size in inches.
    dpi : int
        Resolution of a raster format.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=figsize)
    try:
        result.plot(ax=ax)
        write_figure(fig, path, dpi=dpi)
    finally:
        plt.close(fig)


def write_figure(fig, path, dpi=120, tight=True):
    """Save ``fig`` to ``path`` (format from the extension: png, svg or pdf; PNG without
    one), atomically (:func:`castor_tsypkin._atomic.save_figure`: rendered in memory,
    written to a temporary file in the same folder and renamed over ``path``), so that a
    write error (a full disk) is an ``OSError`` naming ``path`` and leaves an existing
    file as it was.  ``tight`` crops the figure to its artists (``bbox_inches="tight"``).

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    path : str or path-like
    dpi : int
        Resolution of a raster format.
    tight : bool
        Crop to the artists.

    Raises
    ------
    OSError
        When the file cannot be written (the old file, if any, is left as it was).
    """
    from .._atomic import save_figure

    save_figure(fig, path, dpi=dpi, tight=tight)


def check_output(path, flag):
    """Before any work: ``ValueError`` unless ``path`` (an option's value, ``None`` when
    the option was not given) names a figure file that can be written (not empty; png,
    svg or pdf; an existing folder).

    Parameters
    ----------
    path : str or None
        The option's value.
    flag : str
        The option, for the message (``"--plot"``, ``"-o"``).

    Returns
    -------
    str or None
        The format (``"png"``, ``"svg"``, ``"pdf"``), or ``None`` without a path.

    Raises
    ------
    ValueError
        For an empty name, an unknown format or a missing folder.
    """
    if path is None:
        return None
    from .._atomic import check_figure_path

    return check_figure_path(path, flag)


#: estimated seconds above which a command is refused unless --force is given
COST_LIMIT_S = 60.0


def add_force_argument(parser):
    """Add ``--force``: run even when the estimated cost exceeds :data:`COST_LIMIT_S`.

    Parameters
    ----------
    parser : argparse.ArgumentParser
    """
    parser.add_argument("--force", action="store_true",
                        help=f"run even when the estimated cost is above "
                             f"{COST_LIMIT_S:.0f} s (the estimate is printed on stderr)")


def check_cost(command, cost, args):
    """Refuse (``ValueError``: one line, status 2) a command whose estimated ``cost``
    (:class:`~castor_tsypkin.relay.domains.Cost`) exceeds :data:`COST_LIMIT_S`, naming
    ``--force``; with ``--force`` print the estimate on stderr and go on.

    Parameters
    ----------
    command : str
        The command's name, for the line.
    cost : Cost or None
        The estimate (``None``: nothing to check).
    args : argparse.Namespace
        The parsed command line (its ``force``, where the command has one).

    Raises
    ------
    ValueError
        Above the limit without ``--force`` (the line names the estimate and the flag).
    """
    import sys

    if cost is None or cost.seconds <= COST_LIMIT_S:
        return
    line = f"{command} would take {cost}"
    if not hasattr(args, "force"):     # a command without --force (explore)
        raise ValueError(f"{line}, more than the {COST_LIMIT_S:.0f} s limit")
    if not args.force:
        raise ValueError(f"{line}, more than the {COST_LIMIT_S:.0f} s limit; give --force "
                         f"to run it anyway")
    print(f"castor-tsypkin: {line}; running it (--force; Ctrl-C stops it)", file=sys.stderr,
          flush=True)
