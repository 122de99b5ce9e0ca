"""``castor-tsypkin locus``: plot the Tsypkin locus and list its limit-cycle crossings.

::

    castor-tsypkin locus (--case N | --params FILE | --tf NUM DEN [--relay-height D]
                          [--hysteresis EPS]) [--harmonics N|exact] [--fmin HZ --fmax HZ]
                          [--points N] [--view symlog|linear] [-o FILE] [--json]

``-o`` writes (png, svg or pdf, from the extension) the Fig. 9 analogue
(:func:`castor_tsypkin.plotting.locus_plot.locus_plot`); ``--json`` prints the crossings
of (45) in the band.  At least one of them is needed.

When :func:`castor_tsypkin.analysis.predict` is available, the markers also show whether
each crossing is a valid simple cycle (one switch per half period, no sliding at the
switch, eq. 32), and the JSON records carry ``simple`` and ``sliding_at_switch``.
"""
from __future__ import annotations

import importlib
import inspect
from dataclasses import dataclass

import numpy as np

from .common import (
    add_band_arguments,
    add_force_argument,
    add_harmonics_argument,
    add_system_arguments,
    check_cost,
    check_output,
    parse_harmonics,
    print_json,
    resolve_band,
    resolve_system,
)

__all__ = ["register", "run", "locus_grid", "crossing_records", "predicted_markers"]

#: default number of log-spaced plot frequencies
DEFAULT_POINTS = 4000
MIN_POINTS, MAX_POINTS = 16, 2_000_000


def register(subparsers):
    """Add the ``locus`` parser to ``subparsers``.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The sub-command parsers of :func:`castor_tsypkin.cli.build_parser`; the
        ``locus`` parser is added to them.

    Returns
    -------
    argparse.ArgumentParser
        The parser of ``castor-tsypkin locus``.
    """
    p = subparsers.add_parser(
        "locus", help="Tsypkin locus plot (Fig. 9) and its limit-cycle crossings",
        description="Evaluate the Tsypkin locus (eq. 44; exact N->infinity or N odd "
                    "harmonics), find its crossings of Im F = -pi eps/(4d) with "
                    "Re F < pi C B/(4 omega) (45)-(46), judge them by (47), and plot it.")
    add_system_arguments(p)
    add_harmonics_argument(p)
    add_band_arguments(p)
    p.add_argument("--points", type=str, default=str(DEFAULT_POINTS), metavar="N",
                   help=f"number of log-spaced frequencies of the plotted locus, besides the "
                        f"points that resolve the locus poles (default {DEFAULT_POINTS})")
    p.add_argument("--view", choices=("symlog", "linear"), default="symlog",
                   help="axis scaling of the plot (default symlog)")
    p.add_argument("-o", "--output", metavar="FILE",
                   help="write the plot to FILE (png, svg or pdf, from the extension)")
    p.add_argument("--json", action="store_true", help="print the crossings as JSON")
    add_force_argument(p)
    p.set_defaults(func=run)
    return p


def _parse_points(text) -> int:
    try:
        value = float(text)
    except (TypeError, ValueError):
        raise ValueError(f"--points must be an integer, got {text!r}") from None
    if not np.isfinite(value) or value != int(value):
        raise ValueError(f"--points must be an integer, got {text!r}")
    value = int(value)
    if not MIN_POINTS <= value <= MAX_POINTS:
        raise ValueError(f"--points must be between {MIN_POINTS} and {MAX_POINTS}, got {value}")
    return value


def locus_grid(system, band_hz, harmonics, points=DEFAULT_POINTS):
    """Plot frequencies in rad/s: ``points`` log-spaced ones plus the crossing-search grid.

    The crossing-search grid (:func:`castor_tsypkin.relay.crossings.crossing_grid`) is
    dense next to every locus pole, so the plotted branches run out towards infinity
    instead of stopping short.

    Parameters
    ----------
    system : RelaySystem
    band_hz : (float, float)
    harmonics : "exact" or int
    points : int

    Returns
    -------
    ndarray
        Sorted frequencies [rad/s].
    """
    from ..relay.crossings import crossing_grid

    lo, hi = 2 * np.pi * band_hz[0], 2 * np.pi * band_hz[1]
    extra, _ = crossing_grid(system, lo, hi, harmonics)
    return np.union1d(np.geomspace(lo, hi, points), extra)


@dataclass(frozen=True)
class _Marker:
    """What :func:`locus_plot` needs to draw one crossing with its validity."""

    omega: float
    frequency_hz: float
    re_F: float
    tsypkin_stable: bool
    valid: bool | None = None
    sliding_at_switch: bool | None = None
    simple: bool | None = None


def predicted_markers(system, band_hz, harmonics):
    """Limit cycles from :func:`castor_tsypkin.analysis.predict`, or None if unavailable.

    Returns a list of objects with ``omega``, ``frequency_hz``, ``re_F``,
    ``tsypkin_stable``, ``simple``, ``sliding_at_switch`` and ``valid`` (simple and not
    sliding at the switch).

    Parameters
    ----------
    system : RelaySystem
    band_hz : (float, float)
    harmonics : "exact" or int

    Returns
    -------
    list of LimitCycle or None
    """
    try:
        analysis = importlib.import_module("castor_tsypkin.analysis")
    except ImportError:
        return None
    predict = getattr(analysis, "predict", None)
    if predict is None:
        return None
    kwargs = dict(harmonics=harmonics, band_hz=band_hz)
    try:
        if "sliding_orbits" in inspect.signature(predict).parameters:
            kwargs["sliding_orbits"] = False  # validity only; no orbit computation
    except (TypeError, ValueError):  # pragma: no cover - signature not introspectable
        pass
    out = []
    for lc in predict(system, **kwargs).limit_cycles:
        simple = getattr(lc, "simple", None)
        sliding = getattr(lc, "sliding_at_switch", None)
        valid = None if simple is None else bool(getattr(lc, "valid", simple and not sliding))
        out.append(_Marker(float(lc.omega), float(lc.frequency_hz), float(lc.re_F),
                           bool(lc.tsypkin_stable), valid,
                           None if sliding is None else bool(sliding),
                           None if simple is None else bool(simple)))
    return out


def crossing_records(crossings, markers=None):
    """JSON records of the crossings (plus ``simple``/``sliding_at_switch`` if known).

    Parameters
    ----------
    crossings : list of LocusCrossing
    markers : list, optional
        The checked cycles of :func:`predicted_markers`, matched by frequency.

    Returns
    -------
    list of dict
    """
    recs = []
    for c in crossings:
        rec = c.to_dict()
        if markers:
            m = min(markers, key=lambda m: abs(m.omega - c.omega))
            if abs(m.omega - c.omega) <= 1e-9 * c.omega:
                rec["simple"] = m.simple
                rec["sliding_at_switch"] = m.sliding_at_switch
        recs.append(rec)
    return recs


def _check_cost(rs, band, harmonics, points, args, found=False):
    """The cost of the crossing search and of ``points`` plotted frequencies, before the
    work; with ``found`` (after the search), the cost of the markers (the prediction's
    cycles of the loop's kind) and the points."""
    from ..relay.domains import SECONDS, Cost, crossing_search_cost
    from ..relay.kinds import analysis_for

    cost = crossing_search_cost(rs, band, harmonics)
    if found:
        cost = analysis_for(rs).cost(rs, band, harmonics)
    if points:
        n = rs.n_states
        per = (n * SECONDS["grid"] if harmonics == "exact"
               else harmonics * max(1.0, n / 4) * SECONDS["harmonic"])
        # and about 2 us a point to draw it
        cost = cost + Cost(points * (per + 2e-6), f"{points} plotted frequencies")
    check_cost("locus", cost, args)


def run(args):
    """Run ``castor-tsypkin locus``.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line of ``castor-tsypkin locus``.

    Returns
    -------
    int
        The exit status: 0 on success.

    Raises
    ------
    ValueError
        For bad input, which the CLI prints as one line with exit status 2.
    """
    from ..relay.crossings import locus_crossings
    from ..relay.kinds import analysis_for
    from ..relay.locus import tsypkin_locus

    harmonics = parse_harmonics(args.harmonics)
    points = _parse_points(args.points)
    if args.output is None and not args.json:
        raise ValueError("nothing to do: give -o FILE (png, svg or pdf) and/or --json")
    check_output(args.output, "-o")
    choice = resolve_system(args)
    band = resolve_band(args, choice)
    rs = choice.system
    _check_cost(rs, band, harmonics, points if args.output else 0, args)
    crossings = locus_crossings(rs, band, harmonics=harmonics)
    _check_cost(rs, band, harmonics, points if args.output else 0, args, found=True)
    # the cycles at the crossings mark validity; a kind built exactly only (a delayed
    # loop) has none on a truncated locus
    markers = (None if analysis_for(rs).exact_only and harmonics != "exact"
               else predicted_markers(rs, band, harmonics))

    if args.output:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        from ..plotting.locus_plot import locus_plot

        response = tsypkin_locus(rs, locus_grid(rs, band, harmonics, points), harmonics)
        art = locus_plot(response, markers if markers is not None else crossings,
                         view=args.view)
        try:
            from .common import write_figure

            write_figure(art.figure, args.output, dpi=120, tight=False)
        finally:
            plt.close(art.figure)

    if args.json:
        print_json({"case": choice.case, "harmonics": harmonics, "band_hz": list(band),
                    "crossings": crossing_records(crossings, markers)})
    elif args.output:
        print(f"wrote {args.output}: {len(crossings)} crossing(s) in "
              f"{band[0]:g}-{band[1]:g} Hz")
    return 0
