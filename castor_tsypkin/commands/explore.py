"""``castor-tsypkin explore``: the interactive locus explorer in the browser."""
from __future__ import annotations

from .common import add_band_arguments, add_system_arguments, resolve_band, resolve_system

__all__ = ["register", "run"]


def _port(text):
    import argparse

    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"port must be an integer 0-65535, got {text!r}") \
            from None
    if not 0 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"port must be an integer 0-65535 (0: a free one), "
                                         f"got {text!r}")
    return value


def register(sub):
    """Add the ``explore`` sub-command to ``sub``.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The sub-command parsers of :func:`castor_tsypkin.cli.build_parser`.

    Returns
    -------
    argparse.ArgumentParser
        The parser of ``castor-tsypkin explore``.
    """
    from ..explorer.server import DEFAULT_PORT

    p = sub.add_parser(
        "explore", help="interactive locus explorer in the browser (needs the 'explore' extra)",
        description="Serve a page on 127.0.0.1 where every parameter is a field (and a "
                    "slider): the exact Tsypkin locus with its crossings classified, the "
                    "checked cycles and sliding orbits, the attractors, the waveform of a "
                    "cycle and the event-exact simulation follow each change.  Prints the "
                    "URL on its first line; Ctrl-C stops it.  Needs Panel: "
                    "pip install \"castor_tsypkin[explore]\".")
    add_system_arguments(p)
    add_band_arguments(p)
    p.add_argument("--port", type=_port, default=DEFAULT_PORT, metavar="P",
                   help=f"port on 127.0.0.1 (default {DEFAULT_PORT}; 0 picks a free one)")
    p.add_argument("--no-browser", action="store_true",
                   help="do not open a browser on the page")
    p.set_defaults(func=run)
    return p


def run(args):
    """Run ``castor-tsypkin explore``: serve the page until Ctrl-C.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line of ``castor-tsypkin explore``.

    Returns
    -------
    int
        0 (Ctrl-C ends the command through the CLI's interrupt handling: status 130).

    Raises
    ------
    UsageError
        Without Panel (the line says how to install it).
    ValueError
        For a loop the analysis refuses, a bad band or a port in use.
    """
    from ..cli import UsageError
    from ..explorer import require_panel

    try:
        require_panel()
    except ImportError as exc:
        raise UsageError(str(exc)) from None
    from ..explorer.model import Session
    from ..explorer.parameters import Loop

    choice = resolve_system(args)
    loop = Loop(choice.params, choice.system, resolve_band(args, choice))
    Session(loop)         # a loop the analysis refuses is reported before serving
    from ..explorer.app import ExplorerApp
    from ..explorer.server import serve

    serve(lambda: ExplorerApp(loop), port=args.port, open_browser=not args.no_browser)
    return 0
