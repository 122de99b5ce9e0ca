"""Command-line interface: ``castor-tsypkin <command> ...``.

Each sub-command lives in its own module under :mod:`castor_tsypkin.commands` and
exposes ``register(subparsers)``.  Usage errors and bad input print one line on
stderr and exit with status 2, without a traceback.
"""
from __future__ import annotations

import argparse
import importlib
import os
import sys

__all__ = ["main", "build_parser", "UsageError", "COMMANDS"]

#: sub-command modules, in the order ``--help`` lists them
COMMANDS = ("cases", "derive", "locus", "predict", "simulate", "sweep", "continue", "autotune",
            "paper")

#: command -> module under castor_tsypkin.commands, where the name is a Python keyword
_MODULES = {"continue": "continue_"}

PROG = "castor-tsypkin"


class UsageError(Exception):
    """Raised for bad command-line input; printed as one line, exit status 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, no usage dump
        raise UsageError(message)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog=PROG,
        description="Limit cycles of relay loops and castor wobble: Tsypkin locus, exact "
                    "periodic orbits and Filippov simulation.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for name in COMMANDS:
        modname = _MODULES.get(name, name)
        try:
            mod = importlib.import_module(f"castor_tsypkin.commands.{modname}")
        except ModuleNotFoundError as exc:
            if exc.name == f"castor_tsypkin.commands.{modname}":
                continue  # command not built yet
            raise
        mod.register(sub)
    return parser


def _one_line(exc) -> str:
    text = str(exc).strip() or type(exc).__name__
    return " ".join(text.split())


#: commands that run the Filippov kernel (orbit search or simulation)
_KERNEL_COMMANDS = ("locus", "predict", "simulate", "paper", "sweep", "continue")


def _compile_notice(args):
    """Before the one-time compilation of the numerical kernels (the first run after
    installing: about 80 s without output otherwise), say so on stderr when it is a
    terminal; scripts reading stderr get only the command's own output.  ``paper`` and
    ``sweep`` compile here, before their worker processes are forked, so that the
    workers do not each compile again."""
    if getattr(args, "command", None) not in _KERNEL_COMMANDS:
        return
    from .relay import _kernel

    if _kernel.is_compiled():
        return
    if sys.stderr.isatty():
        print(f"{PROG}: compiling the numerical kernels (first run after installing, about "
              "80 s; cached afterwards)", file=sys.stderr, flush=True)
    if args.command in ("paper", "sweep"):
        # every kernel: a prediction with sliding orbits, a waveform, a short simulation
        from .analysis import predict
        from .castor import paper_case
        from .relay.filippov import simulate

        pred = predict(paper_case(5))
        pred.limit_cycles[0].waveforms(16)
        simulate(paper_case(5), "small", 0.05)


def main(argv=None) -> int:
    """Run the CLI; returns the exit status (also used by the console script)."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        _compile_notice(args)
        status = args.func(args)
    except BrokenPipeError:  # e.g. `castor-tsypkin cases --json | head`: not an error
        try:
            sys.stdout = open(os.devnull, "w")
        except OSError:  # pragma: no cover
            pass
        return 0
    except UsageError as exc:
        print(f"{PROG}: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except (ValueError, TypeError, OSError, KeyError) as exc:
        if isinstance(exc, FileNotFoundError) and exc.filename:
            msg = f"no such file: {exc.filename}"
        elif isinstance(exc, KeyError):
            msg = str(exc.args[0]) if exc.args else "unknown key"
        else:
            msg = _one_line(exc)
        print(f"{PROG}: error: {msg}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # pragma: no cover
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130
    return int(status or 0)


def _exit(status):
    """Leave the process with ``status``.  The objects left (numba's loaded kernels, the
    typing registries, every module) are moved to the permanent GC generation first, so
    that the collections at interpreter shutdown do not traverse them: about 0.2 s of
    CPU of a warm ``predict --case 5 --json`` (measured: 1.39 -> 1.17 s median of 7).
    Buffers are flushed and exit handlers run as usual."""
    import gc

    gc.freeze()
    sys.exit(status)


def console_main():  # pragma: no cover - thin wrapper for the entry point
    _exit(main())
