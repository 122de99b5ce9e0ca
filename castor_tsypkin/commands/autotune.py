"""``castor-tsypkin autotune``: the relay autotuning experiment predicted exactly.

::

    castor-tsypkin autotune --tf NUM DEN --delay TAU [--relay-height D] [--hysteresis EPS]
                            [--fmin HZ --fmax HZ] [--json] [--plot FILE]
    castor-tsypkin autotune --measured-period P --measured-amplitude A --static-gain K
                            [--relay-height D] [--hysteresis EPS] [--json]
    castor-tsypkin autotune --log FILE.csv [--columns T Y U] [--hysteresis EPS]
                            [--model {fopdt,sopdt,ifopdt,auto}] [--json] [--plot FILE.png]

The first form predicts the relay experiment of ``G(p) e^{-p tau}``: its exact
oscillation, the describing-function (DF) estimates of the ultimate gain and period,
the true ultimate point and PID settings from both; then it identifies ``--model``
from the predicted experiment and tunes the rules on it, with their robustness on the
identified model and on the true loop.  The second identifies a
first-order-plus-dead-time model from a measured period and amplitude by the exact
cycle conditions (not the DF) and then predicts its experiment the same way.  The
third reads a measured relay experiment (CSV of time, output and relay output,
deviation variables, the relay acting on e = -y), takes the relay's levels from it,
identifies the model by the exact cycle conditions and gives the tuning rules with
their robustness and exact closed-loop responses, and the diagnostics of the run.
"""
from __future__ import annotations

from .common import (
    _number,
    add_band_arguments,
    add_force_argument,
    add_relay_arguments,
    apply_relay_overrides,
    check_cost,
    check_output,
    print_json,
    relay_overrides,
    resolve_band,
)

__all__ = ["register", "run"]


def register(subparsers):
    """Add the ``autotune`` sub-command.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The sub-command parsers of :func:`castor_tsypkin.cli.build_parser`; the
        ``autotune`` parser is added to them.

    Returns
    -------
    argparse.ArgumentParser
        The parser of ``castor-tsypkin autotune``.
    """
    p = subparsers.add_parser(
        "autotune", help="relay autotuning: exact oscillation, DF vs true ultimate point, PID",
        description="Predict the Astrom-Hagglund relay experiment of G(p) e^{-p tau} exactly "
                    "(period_s, amplitude_output), the describing-function estimates of the "
                    "ultimate gain and period, the true ultimate point (phase -180 deg), their "
                    "errors and Ziegler-Nichols / Tyreus-Luyben PID settings; or identify a "
                    "FOPDT model from a measured experiment.")
    p.add_argument("--tf", nargs=2, metavar=("NUM", "DEN"),
                   help="process G(p)=NUM/DEN, coefficients highest power first (quote them)")
    p.add_argument("--delay", type=_number("delay", "s"), default=None, metavar="TAU",
                   help="dead time tau >= 0 [s] (default 0)")
    add_relay_arguments(p)
    p.add_argument("--measured-period", type=_number("measured_period", "s"), default=None,
                   metavar="P", help="measured period of the relay oscillation [s]")
    p.add_argument("--measured-amplitude", type=_number("measured_amplitude", "units of y"),
                   default=None, metavar="A", help="measured amplitude (max |y|)")
    p.add_argument("--static-gain", type=_number("static_gain", "units of y per unit of w"),
                   default=None, metavar="K", help="static gain K of the process")
    p.add_argument("--log", metavar="FILE",
                   help="a measured relay experiment: CSV with a header row and the "
                        "columns t [s], y, u (deviation variables, relay on e = -y)")
    p.add_argument("--columns", nargs=3, metavar=("T", "Y", "U"), default=None,
                   help="names of the time, output and relay-output columns of --log")
    p.add_argument("--model", choices=("fopdt", "sopdt", "ifopdt", "auto"), default="auto",
                   help="process model identified by the exact cycle conditions "
                        "(default auto: the simplest that fits)")
    add_band_arguments(p)
    p.add_argument("--json", action="store_true", help="print JSON")
    p.add_argument("--plot", metavar="FILE",
                   help="write the oscillation and Nyquist plot (png, svg or pdf)")
    add_force_argument(p)
    p.set_defaults(func=run)
    return p


def _check_cost(rs, band, args):
    """The cost of the experiment's prediction before the work: the crossing search and
    the cycles of the band (the delayed ones, up to the first stable one, for a
    delay)."""
    from ..relay.domains import order_cost
    from ..relay.kinds import analysis_for

    check_cost("autotune", order_cost(rs.n_states), args)   # before the eigenvalues
    an = analysis_for(rs)
    band = an.default_band(rs) if band is None else band
    check_cost("autotune", an.cost(rs, band, "exact"), args)


def run(args):
    """Run the command; returns the exit status.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line of ``castor-tsypkin autotune``.

    Returns
    -------
    int
        The exit status: 0 on success.

    Raises
    ------
    ValueError
        For bad input, which the CLI prints as one line with exit status 2.
    """
    from ..relay.autotune import identify_fopdt, relay_autotune
    from ..relay.system import tf_relay_system
    from .common import SystemChoice

    check_output(args.plot, "--plot")
    overrides = relay_overrides(args)
    if args.log is not None:
        return _run_log(args, overrides)
    if args.columns is not None:
        raise ValueError("--columns names the columns of a --log file")
    d = 1.0 if args.relay_height is None else args.relay_height
    eps = 0.0 if args.hysteresis is None else args.hysteresis
    measured = (args.measured_period, args.measured_amplitude, args.static_gain)
    identified = None
    if any(v is not None for v in measured):
        if any(v is None for v in measured):
            raise ValueError("the inverse problem needs --measured-period, "
                             "--measured-amplitude and --static-gain together")
        if args.tf is not None:
            raise ValueError("give either --tf or the measured experiment, not both")
        if args.delay is not None:
            raise ValueError("--delay is not taken with the measured experiment: the "
                             "inversion identifies the dead time L itself from the period "
                             "and the amplitude (give --tf NUM DEN --delay TAU to predict a "
                             "known process)")
        extra = sorted(set(overrides) - {"relay_height", "hysteresis"})
        if extra:
            raise ValueError("the measured-experiment inversion takes a symmetric relay "
                             "(--relay-height, --hysteresis), got "
                             + ", ".join("--" + k.replace("_", "-") for k in extra))
        identified = identify_fopdt(*measured, relay_height=d, hysteresis=eps)
        rs = identified.relay_system(relay_height=d, hysteresis=eps)
    elif args.tf is None:
        raise ValueError("give --tf NUM DEN (with --delay TAU) or a measured experiment "
                         "(--measured-period, --measured-amplitude, --static-gain)")
    else:
        num, den = args.tf
        rs = apply_relay_overrides(
            tf_relay_system(num, den, delay=0.0 if args.delay is None else args.delay),
            overrides)
    band = None
    if args.fmin is not None or args.fmax is not None:
        from ..relay.domains import order_cost

        check_cost("autotune", order_cost(rs.n_states), args)
        band = resolve_band(args, SystemChoice(None, None, rs))
    _check_cost(rs, band, args)
    if identified is None:
        res = relay_autotune(rs, band_hz=band, model=args.model)
    else:
        from ..relay.tuning import rule_table

        res = relay_autotune(rs, band_hz=band)
        res.identified = identified
        res.rules, res.rule_responses, notes = rule_table(identified)
        res.notes.extend(notes)
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        from .common import write_figure

        art = res.plot()
        try:
            write_figure(art.figure, args.plot, dpi=120)
        finally:
            plt.close(art.figure)
    if args.json:
        print_json(res.to_dict())
    else:
        print(res)
    return 0


def _run_log(args, overrides):
    """``autotune --log FILE``: everything is computed before anything is written."""
    from ..relay.autotune import relay_autotune_log

    extra = sorted(set(overrides) - {"hysteresis"})
    if extra:
        raise ValueError("the relay of --log comes from the log (its levels and dead zone); "
                         "give only --hysteresis, not "
                         + ", ".join("--" + k.replace("_", "-") for k in extra))
    if args.tf is not None or any(v is not None for v in (
            args.measured_period, args.measured_amplitude, args.static_gain)):
        raise ValueError("give --log alone, not with --tf or the measured experiment")
    if args.delay is not None:
        raise ValueError("--delay does not apply to --log (the dead time is identified)")
    eps = 0.0 if args.hysteresis is None else args.hysteresis
    res = relay_autotune_log(args.log, hysteresis=eps, model=args.model,
                             columns=tuple(args.columns) if args.columns else ("t", "y", "u"))
    payload = res.to_dict() if args.json else None
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        from .common import write_figure

        art = res.plot()
        try:
            write_figure(art.figure, args.plot)
        finally:
            plt.close(art.figure)
    if args.json:
        print_json(payload)
    else:
        print(res)
    return 0
