"""``castor-tsypkin sweep``: a castor over a grid of parameter values (batched, parallel)."""
from __future__ import annotations

__all__ = ["register", "run"]


def register(sub):
    from ..studies.sweep import KNOWN_AXES

    p = sub.add_parser(
        "sweep", help="sweep castor parameters (exact Tsypkin prediction, orbits or simulation)",
        description="Evaluate a castor over the outer product of parameter axes. NAME is a "
                    f"parameter ({', '.join(KNOWN_AXES)}); LO:HI:COUNT gives COUNT values from "
                    "LO to HI, ':log' makes them geometric. Progress goes to stderr.")
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--case", type=int, metavar="N", help="paper case number, 1-25 (Fig. 7)")
    g.add_argument("--params", metavar="FILE", help="castor parameters in a TOML file")
    p.add_argument("--param", nargs=2, action="append", required=True,
                   metavar=("NAME", "LO:HI:COUNT[:log]"), help="a swept parameter (repeatable)")
    p.add_argument("--what", choices=("predict", "orbits", "simulate"), default="predict",
                   help="exact prediction (default), prediction with Filippov orbits, or simulation")
    from .common import add_band_arguments

    add_band_arguments(p)
    p.add_argument("--workers", type=int, default=2, metavar="N",
                   help="worker processes (default 2; 1 = in-process)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("-o", "--output", metavar="FILE.png", help="write the sweep plot (PNG)")
    p.set_defaults(func=run)
    return p


def run(args):
    from ..castor import CastorParameters, paper_case
    from ..studies.sweep import parse_axis_spec, sweep
    from .common import print_json, resolve_band, save_plot

    axes = {}
    for name, spec in args.param:
        nm, vals = parse_axis_spec(name, spec)
        if nm in axes:
            raise ValueError(f"--param {nm} given twice")
        axes[nm] = vals
    if len(axes) > 2 and args.output:
        raise ValueError("-o plots 1-D and 2-D sweeps only")
    if args.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {args.workers}")
    base = paper_case(args.case) if args.case is not None else CastorParameters.from_toml(args.params)
    executor = "serial" if args.workers == 1 else None
    if args.workers > 2:
        from ..studies.workers import worker_pool

        executor = worker_pool(args.workers)
    try:
        res = sweep(base, axes, what=args.what, executor=executor, progress=True,
                    band_hz=resolve_band(args), workers=args.workers)
    except BaseException:  # Ctrl-C: kill the workers now, do not wait for their chunks
        from ..studies.workers import stop_pool

        stop_pool(executor, wait=False)
        raise
    if hasattr(executor, "shutdown"):
        executor.shutdown()
    if args.output:
        save_plot(res, args.output)
    if args.json:
        print_json(res.to_dict())
    else:
        print(res)
    return 0
