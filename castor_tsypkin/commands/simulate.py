"""``castor-tsypkin simulate``: exact Filippov simulation with steady-state analysis."""
from __future__ import annotations

__all__ = ["register", "run", "duration_for_cost"]

from .common import (
    add_force_argument,
    add_system_arguments,
    check_cost,
    check_output,
    print_json,
    relay_overrides,
    resolve_system,
)


def register(subparsers):
    """Add the ``simulate`` sub-command.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The sub-command parsers of :func:`castor_tsypkin.cli.build_parser`; the
        ``simulate`` parser is added to them.
    """
    p = subparsers.add_parser(
        "simulate", help="exact Filippov simulation (bang-bang + sliding) and steady state",
        description="Simulate the relay loop exactly (matrix exponentials inside each mode, "
                    "switching times by root-finding, sliding with the equivalent control) "
                    "and analyse the steady oscillation at the end of the run.")
    add_system_arguments(p)
    p.add_argument("--initial", default=None, metavar="paper|small|X0",
                   help="'paper' (Fig. 7 start of the case), 'small' (1e-5 in theta and "
                        "delta; 1e-5 in the first state of a --tf loop) or the states "
                        "separated by commas, e.g. \"0.1,0,0.01,0\" (default: paper for "
                        "a castor, small for a --tf loop)")
    p.add_argument("--duration", type=str, default=None, metavar="S|steady",
                   help="simulated time in seconds (default 20: long enough for the paper "
                        "cases to settle; see the simulate() docstring), or 'steady': run "
                        "until the periodicity test passes (20 s, doubling up to 320 s; "
                        "the output says which happened)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument("--plot", metavar="FILE",
                   help="save a plot of the run to FILE (png, svg or pdf)")
    add_force_argument(p)
    p.set_defaults(func=run)


def duration_for_cost(text, delayed):
    """Simulated seconds to estimate the cost of ``--duration text`` with: 20 by default,
    the 320 s cap for 'steady' (twice that for a delayed loop, whose steady runs restart
    from the beginning), the number itself, or ``None`` when it is not one (the
    simulation's own check then gives the error).

    Parameters
    ----------
    text : str or None
        The value of ``--duration``.
    delayed : bool
        The loop has a dead time.

    Returns
    -------
    float or None

    Examples
    --------
    >>> duration_for_cost("steady", delayed=True)
    640.0
    """
    from ..relay.settle import STEADY_CAP_S
    from ..relay.simulation import DEFAULT_DURATION_S

    if text is None:
        return DEFAULT_DURATION_S
    if text.strip().lower() == "steady":
        return STEADY_CAP_S * (2 if delayed else 1)
    try:
        value = float(text)
    except ValueError:
        return None
    return value if value > 0 and value == value else None


def run(args):
    """Run the command; returns the exit status.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line of ``castor-tsypkin simulate``.

    Returns
    -------
    int
        The exit status: 0 on success.

    Raises
    ------
    ValueError
        For bad input, which the CLI prints as one line with exit status 2.
    """
    from ..relay.domains import check_simulation_domain, simulation_cost
    from ..relay.simulation import simulate

    check_output(args.plot, "--plot")
    choice = resolve_system(args)
    initial = args.initial
    if initial is None:
        initial = "paper" if choice.params is not None else "small"
    overridden = bool(relay_overrides(args))
    # resolve_system already applied the relay options to choice.system
    target = choice.params if (choice.params is not None and not overridden) else choice.system
    seconds = duration_for_cost(args.duration, choice.system.delay > 0)
    if seconds is not None and seconds != float("inf"):
        check_simulation_domain(choice.system, seconds)
        check_cost("simulate", simulation_cost(choice.system, seconds), args)
    res = simulate(target, initial=initial, duration=args.duration)
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        from .common import write_figure

        out = res.plot()
        try:
            write_figure(out.figure, args.plot, dpi=120)
        finally:
            plt.close(out.figure)
    if args.json:
        d = res.to_dict()
        d["case"] = choice.case
        st = d["steady"]
        if st is not None:
            for key in ("amplitude_deg", "peak_deg", "mean_deg", "delta_amplitude_m"):
                st.setdefault(key, None)
        print_json(d)
    else:
        print(res)
        if args.plot:
            print(f"plot written to {args.plot}")
    return 0
