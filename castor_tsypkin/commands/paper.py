"""``castor-tsypkin paper``: reproduce the paper's Figs 9-11, conclusions (i)-(xi) and
design maps in a Markdown/HTML report with PNG figures."""
from __future__ import annotations

import os
import sys

__all__ = ["register", "run", "useful_workers"]


def register(sub):
    """Add the ``paper`` sub-command to ``sub``.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The sub-command parsers of :func:`castor_tsypkin.cli.build_parser`; the
        ``paper`` parser is added to them.

    Returns
    -------
    argparse.ArgumentParser
        The parser of ``castor-tsypkin paper``.
    """
    p = sub.add_parser(
        "paper", help="reproduce the paper: Fig. 10 table, Figs 9 and 11, studies (i)-(xi), maps",
        description="Compute the reproduction report (report.md, report.html and PNG figures) "
                    "of the paper's Figs 9, 10 and 11, its conclusions (i)-(xi) and design "
                    "maps for case 5. Progress is reported on stderr.")
    p.add_argument("--out", default="paper-results", metavar="DIR",
                   help="output folder (default ./paper-results)")
    p.add_argument("--quick", action="store_true",
                   help="reduced grids and short simulations (every section, in a fraction of "
                        "the full report's time)")
    p.add_argument("--workers", type=int, default=2, metavar="N",
                   help="worker processes for the studies and maps (default 2, at most the "
                        "CPU count; 1 = in-process)")
    p.set_defaults(func=run)
    return p


def useful_workers(workers, cpus=None):
    """``(workers, notice)``: ``workers`` capped at the CPU count, and the one line that
    says so (``None`` when nothing was capped).  More processes than CPUs run no faster,
    and each costs a process start and its memory.

    Parameters
    ----------
    workers : int
        Worker processes asked for (``--workers``).
    cpus : int, optional
        CPUs of the machine (default :func:`os.cpu_count`).

    Returns
    -------
    (int, str or None)

    Examples
    --------
    >>> useful_workers(64, cpus=2)[0]
    2
    """
    cpus = cpus or os.cpu_count() or 1
    if workers <= cpus:
        return workers, None
    return cpus, (f"paper: --workers {workers} is more than the {cpus} CPU(s) of this "
                  f"machine: using {cpus} (more would run no faster, and each costs a "
                  f"process start and its memory)")


def run(args):
    """Run ``castor-tsypkin paper``.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line of ``castor-tsypkin paper``.

    Returns
    -------
    int
        The exit status: 0 on success.

    Raises
    ------
    ValueError
        For bad input, which the CLI prints as one line with exit status 2.
    """
    import time

    from ..cli import STARTED
    from ..studies.paper import build_report

    if args.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {args.workers}")
    if not str(args.out).strip():
        raise ValueError("--out: the folder name is empty (give a folder for the report, "
                         "e.g. --out paper-results)")
    if os.path.exists(args.out) and not os.path.isdir(args.out):
        raise ValueError(f"--out {args.out}: is a file (a directory is needed)")
    workers, notice = useful_workers(args.workers)
    if notice:
        print(notice, file=sys.stderr, flush=True)

    def say(msg):
        # seconds since the process started, so the one-time compile and the imports
        # before the report's first section are on the same clock as the sections
        print(f"paper: [{time.perf_counter() - STARTED:6.1f} s] {msg}", file=sys.stderr,
              flush=True)

    res = build_report(args.out, quick=args.quick, progress=say, workers=workers)
    print(f"{res['report']}")
    return 0
