"""``castor-tsypkin sweep``: a castor over a grid of parameter values (batched, parallel)."""
from __future__ import annotations

import os
import sys

__all__ = ["register", "run", "cost_notice", "PER_POINT_S", "LARGE_SWEEP_POINTS"]


def register(sub):
    """Add the ``sweep`` sub-command to ``sub``.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The sub-command parsers of :func:`castor_tsypkin.cli.build_parser`; the
        ``sweep`` parser is added to them.

    Returns
    -------
    argparse.ArgumentParser
        The parser of ``castor-tsypkin sweep``.
    """
    from ..studies.sweep import KNOWN_AXES

    p = sub.add_parser(
        "sweep", help="sweep castor parameters (exact Tsypkin prediction, orbits or simulation)",
        description="Evaluate a castor over the outer product of parameter axes. NAME is a "
                    f"parameter ({', '.join(KNOWN_AXES)}); LO:HI:COUNT gives COUNT values from "
                    "LO to HI, ':log' makes them geometric. Progress goes to stderr.")
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--case", type=int, metavar="N", help="paper case number, 1-25 (Fig. 7)")
    g.add_argument("--params", metavar="FILE", help="castor parameters in a TOML file")
    p.add_argument("--param", nargs="+", action="append", required=True,
                   metavar="NAME LO:HI:COUNT[:log]",
                   help="a swept parameter (repeatable): NAME LO:HI:COUNT[:log] or "
                        "NAME=LO:HI:COUNT[:log]; LO may be negative (-0.05:0.05:3)")
    p.add_argument("--what", choices=("predict", "orbits", "simulate"), default="predict",
                   help="exact prediction (default), prediction with Filippov orbits, or simulation")
    from .common import add_band_arguments

    add_band_arguments(p)
    p.add_argument("--workers", type=int, default=2, metavar="N",
                   help="worker processes (default 2; 1 = in-process)")
    p.add_argument("--json", action="store_true",
                   help="print the result as JSON (no timings: two runs give the same text)")
    p.add_argument("-o", "--output", metavar="FILE",
                   help="write the sweep plot (png, svg or pdf)")
    p.add_argument("--timing", action="store_true",
                   help="print the wall-clock time of the sweep on stderr")
    p.set_defaults(func=run)
    return p


#: serial cost of one point [s] by ``--what``, measured on case 5 grids (k, v) on the
#: 2-core CI machine (predict: 1e6 points took 26 min on 2 workers, ~3 ms a point and
#: worker; orbits ~0.05 s; simulate: a 20 s run ~2 s); used for the notice of
#: :func:`cost_notice`
PER_POINT_S = {"predict": 0.003, "orbits": 0.05, "simulate": 2.0}
#: sweeps with more points than this print their expected cost before they start
LARGE_SWEEP_POINTS = 100_000


def _duration(seconds):
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


def cost_notice(points, what, workers, cpus=None):
    """The lines printed on stderr before a costly sweep starts (empty if it is not):
    more than :data:`LARGE_SWEEP_POINTS` points or an estimate above the commands' cost
    limit (:data:`~castor_tsypkin.commands.common.COST_LIMIT_S`; the sweep then runs with
    its progress lines), or ``workers`` above the CPU count.

    Parameters
    ----------
    points : int
        Grid points of the sweep.
    what : str
        ``"predict"``, ``"orbits"`` or ``"simulate"`` (sets the cost per point).
    workers : int
        Worker processes asked for.
    cpus : int, optional
        CPUs of the machine (default :func:`os.cpu_count`).

    Returns
    -------
    list of str
    """
    from .common import COST_LIMIT_S

    cpus = cpus or os.cpu_count() or 1
    lines = []
    useful = max(1, min(workers, cpus))
    est = points * PER_POINT_S[what] / useful
    if points > LARGE_SWEEP_POINTS or est > COST_LIMIT_S:
        lines.append(f"sweep: {points} points (--what {what}) will take about {_duration(est)} "
                     f"on {useful} worker(s) (~{PER_POINT_S[what] * 1e3:.3g} ms a point; "
                     "Ctrl-C stops it)")
    if workers > cpus:
        lines.append(f"sweep: --workers {workers} is more than the {cpus} CPU(s) of this machine: "
                     f"the sweep runs no faster than with {cpus}, and each extra worker costs a "
                     "process start and its memory")
    return lines


def _param_tokens(tokens):
    """``(NAME, SPEC)`` from the tokens of one ``--param``: ``NAME SPEC`` or
    ``NAME=SPEC`` (also ``--param=NAME=SPEC``)."""
    tokens = [t.strip() for t in tokens]
    if len(tokens) == 1 and "=" in tokens[0]:
        name, spec = tokens[0].split("=", 1)
        return name.strip(), spec.strip()
    if len(tokens) == 2 and "=" not in tokens[0]:
        return tokens[0], tokens[1].lstrip("=").strip()
    raise ValueError(f"--param expects NAME LO:HI:COUNT[:log] or NAME=LO:HI:COUNT[:log], "
                     f"got {' '.join(tokens)!r}")


def run(args):
    """Run ``castor-tsypkin sweep``.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line of ``castor-tsypkin sweep``.

    Returns
    -------
    int
        The exit status: 0 on success.

    Raises
    ------
    ValueError
        For bad input, which the CLI prints as one line with exit status 2.
    """
    from ..castor import CastorParameters, paper_case
    from ..studies.sweep import parse_axis_spec, sweep
    from .common import check_output, print_json, resolve_band, save_plot

    check_output(args.output, "-o")
    axes = {}
    for tokens in args.param:
        name, spec = _param_tokens(tokens)
        nm, vals = parse_axis_spec(name, spec)
        if nm in axes:
            raise ValueError(f"--param {nm} given twice")
        axes[nm] = vals
    if len(axes) > 2 and args.output:
        raise ValueError("-o plots 1-D and 2-D sweeps only")
    if args.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {args.workers}")
    base = paper_case(args.case) if args.case is not None else CastorParameters.from_toml(args.params)
    from ..relay.domains import check_sweep_size

    points = check_sweep_size([len(v) for v in axes.values()])  # before the notice
    for line in cost_notice(points, args.what, args.workers):
        print(line, file=sys.stderr, flush=True)
    # sweep() makes its own pool of workers (workers.worker_pool: Ctrl-C-safe), with no
    # more processes than chunks
    executor = "serial" if args.workers == 1 else None
    from .common import SystemChoice

    band = resolve_band(args, SystemChoice(args.case, base, base.relay_system()))
    res = sweep(base, axes, what=args.what, executor=executor, progress=True,
                band_hz=band, workers=args.workers)
    if args.output:
        save_plot(res, args.output)
    if args.timing:
        print(f"castor-tsypkin: sweep took {res.elapsed_s:.2f} s", file=sys.stderr, flush=True)
    if args.json:
        d = res.to_dict()
        d.pop("elapsed_s", None)      # results that can be diffed: --timing has it
        print_json(d)
    else:
        print(res)
    return 0
