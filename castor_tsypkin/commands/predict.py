"""``castor-tsypkin predict``: every limit cycle in a band, with checks and stability."""
from __future__ import annotations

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
    save_plot,
)

__all__ = ["register", "run"]


def register(sub):
    """Add the ``predict`` sub-command to ``sub``.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The sub-command parsers of :func:`castor_tsypkin.cli.build_parser`; the
        ``predict`` parser is added to them.

    Returns
    -------
    argparse.ArgumentParser
        The parser of ``castor-tsypkin predict``.
    """
    p = sub.add_parser(
        "predict", help="predict limit cycles (Tsypkin locus + exact checks + sliding orbits)",
        description="Find every crossing of the Tsypkin locus in a band and report, for each, "
                    "the waveform amplitude, the one-switch and sliding (32) checks, the (47) "
                    "flag, the exact Floquet multipliers and, where sliding makes the simple "
                    "cycle invalid, the Filippov periodic orbit the motion settles on.")
    add_system_arguments(p)
    add_harmonics_argument(p)
    add_band_arguments(p)
    p.add_argument("--no-sliding-orbits", action="store_true",
                   help="skip the Filippov periodic-orbit solve")
    p.add_argument("--no-census", action="store_true",
                   help="do not follow the motion from unstable cycles and orbits: "
                        "'attractors' lists only the stable ones found")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.add_argument("--plot", metavar="FILE",
                   help="write the locus with the cycles marked (png, svg or pdf)")
    add_force_argument(p)
    p.set_defaults(func=run)
    return p


def run(args):
    """Run ``castor-tsypkin predict``.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line of ``castor-tsypkin predict``.

    Returns
    -------
    int
        The exit status: 0 on success.

    Raises
    ------
    ValueError
        For bad input, which the CLI prints as one line with exit status 2.
    """
    from ..analysis.prediction import predict
    from ..relay.domains import crossing_search_cost
    from ..relay.kinds import analysis_for

    harmonics = parse_harmonics(args.harmonics)
    check_output(args.plot, "--plot")
    choice = resolve_system(args)
    band = resolve_band(args, choice)
    rs = choice.system
    # the cost before the work: the crossing search from the inputs, then the cycles,
    # orbits and census (from the crossings the search finds, for the classical loop)
    check_cost("predict", crossing_search_cost(rs, band, harmonics), args)
    check_cost("predict", analysis_for(rs).cost(rs, band, harmonics), args)
    src = choice.params if choice.params is not None else choice.system
    pred = predict(src, harmonics=harmonics, band_hz=band,
                   relay=choice.system.relay, input=choice.system.input,
                   sliding_orbits=not args.no_sliding_orbits, census=not args.no_census)
    if args.plot:
        save_plot(pred, args.plot, figsize=(9, 6.5), dpi=130)
    if args.json:
        d = pred.to_dict()
        d["case"] = choice.case
        print_json(d)
    else:
        print(pred)
    return 0
