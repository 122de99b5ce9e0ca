"""``castor-tsypkin continue``: branches and bifurcations of the oscillations in one
parameter (pseudo-arclength continuation of cycles and Filippov orbits)."""
from __future__ import annotations

import sys

from .common import (
    add_band_arguments,
    add_force_argument,
    add_system_arguments,
    apply_relay_overrides,
    check_cost,
    check_output,
    print_json,
    relay_overrides,
    resolve_band,
    resolve_system,
)

__all__ = ["register", "run", "parse_span"]


def register(sub):
    """Add the ``continue`` sub-command to ``sub``.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The sub-command parsers of :func:`castor_tsypkin.cli.build_parser`; the
        ``continue`` parser is added to them.

    Returns
    -------
    argparse.ArgumentParser
        The parser of ``castor-tsypkin continue``.
    """
    p = sub.add_parser(
        "continue", help="bifurcation diagram in one parameter (continuation of cycles and orbits)",
        description="Trace every symmetric cycle (exact Tsypkin conditions) and every Filippov "
                    "orbit (exact return map) found at the start value, and those born inside "
                    "the range, by pseudo-arclength continuation; locate folds, pitchforks, "
                    "period doublings, Neimark-Sacker and sliding bifurcations. NAME is any "
                    "parameter sweep accepts (castor), a relay parameter (relay_height, "
                    "hysteresis, dead_zone, input, relay_high, relay_low) or num<i>, den<i> "
                    "(--tf loop, coefficients indexed highest power first). A loop with a "
                    "dead zone, asymmetric levels, an input or a delay is continued along "
                    "its exact pulse-train cycles, with their folds.")
    add_system_arguments(p)
    add_band_arguments(p)
    p.add_argument("--param", nargs=2, required=True, metavar=("NAME", "START:STOP"),
                   help="the continued parameter and its range")
    p.add_argument("--steps", type=int, default=100, metavar="N",
                   help="largest step 1/N of the range (default 100)")
    p.add_argument("--json", action="store_true",
                   help="print the diagram as JSON (no timings: two runs give the same text)")
    p.add_argument("-o", "--output", metavar="FILE",
                   help="write the diagram (png, svg or pdf)")
    p.add_argument("--sliding", action="store_true", help="add a sliding-percentage panel to -o")
    p.add_argument("--timing", action="store_true",
                   help="print the wall-clock time of the continuation on stderr")
    add_force_argument(p)
    p.set_defaults(func=run)
    return p


def parse_span(name, spec):
    """``START:STOP`` -> ``(start, stop)`` floats (different, finite).

    Parameters
    ----------
    name : str
        The parameter's name (for the message).
    spec : str
        ``START:STOP``.

    Returns
    -------
    (float, float)

    Raises
    ------
    ValueError
        For a malformed, non-finite or empty span.

    Examples
    --------
    >>> parse_span("v", "5:45")
    (5.0, 45.0)
    """
    import math

    parts = str(spec).strip().split(":")
    if len(parts) != 2:
        raise ValueError(f"--param {name}: expected START:STOP, got {spec!r}")
    try:
        a, b = float(parts[0]), float(parts[1])
    except ValueError:
        raise ValueError(f"--param {name}: START and STOP must be numbers, got {spec!r}") from None
    if not (math.isfinite(a) and math.isfinite(b)) or a == b:
        raise ValueError(f"--param {name}: START and STOP must be different finite numbers, "
                         f"got {spec!r}")
    return a, b


def _check_ends(family, name, span):
    """Both ends of the range must give a loop in its domain (the domains are intervals,
    so then does every value between): one line naming the end, e.g. ``--param k =
    1e+308: the loop's rates reach ...`` or ``--param alpha_deg = 100: alpha_deg must be
    ... < 90``, before any work."""
    systems = []
    for value in span:
        try:
            systems.append(family(value))
        except ValueError as exc:
            raise ValueError(f"--param {name} = {value:g}: {exc}") from None
    return systems


def run(args):
    """Run ``castor-tsypkin continue``.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line of ``castor-tsypkin continue``.

    Returns
    -------
    int
        The exit status: 0 on success.

    Raises
    ------
    ValueError
        For bad input, which the CLI prints as one line with exit status 2.
    """
    from ..relay.crossings import check_band
    from ..relay.domains import check_continuation_steps, continuation_cost
    from ..relay.kinds import analysis_for
    from ..studies.continuation import continuation, family_of

    name, spec = args.param
    span = parse_span(name, spec)
    if args.steps < 2:
        raise ValueError(f"--steps must be an integer >= 2, got {args.steps}")
    check_continuation_steps(args.steps)
    check_output(args.output, "-o")
    choice = resolve_system(args)
    band = resolve_band(args, choice)
    if choice.params is not None:
        family, unit, label = family_of(choice.params, name)
        overrides = relay_overrides(args)
        if overrides:
            base = family

            def family(v):
                return apply_relay_overrides(base(v), overrides)
        start, _ = _check_ends(family, name, span)
        kwargs = dict(unit=unit, label=label)
        source = family
    else:
        fam, _, _ = family_of(choice.system, name)
        start, _ = _check_ends(fam, name, span)
        kwargs = {}
        source = choice.system
    # the branches start at the candidate cycles of the loop's kind (the locus crossings
    # of the classical relay, delayed or not; the pulse-train solutions of the others)
    an = analysis_for(start)
    start_band = check_band(an.default_band(start) if band is None else band)
    branches = len(an.candidates(start, start_band, "exact")) + 1
    check_cost("continue", continuation_cost(start, args.steps, branches), args)
    diagram = continuation(source, name, span, band_hz=band, steps=args.steps, **kwargs)
    if args.output:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        from .common import write_figure

        try:
            out = diagram.plot(sliding=args.sliding)
            write_figure(out.figure, args.output, dpi=120)
        finally:
            plt.close("all")
    if args.timing:
        print(f"castor-tsypkin: continuation took {diagram.elapsed_s:.2f} s",
              file=sys.stderr, flush=True)
    if args.json:
        d = diagram.to_dict()
        d.pop("elapsed_s", None)      # results that can be diffed: --timing has it
        d["case"] = choice.case
        print_json(d)
    else:
        print(diagram)
    return 0
