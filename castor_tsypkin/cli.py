"""Command-line interface: ``castor-tsypkin <command> ...``.

Each sub-command lives in its own module under :mod:`castor_tsypkin.commands` and
exposes ``register(subparsers)``.  Usage errors and bad input print one line on
stderr and exit with status 2, without a traceback.
"""
from __future__ import annotations

import argparse
import contextlib
import errno
import importlib
import os
import re
import signal
import sys
import threading
import time
import warnings

#: when the CLI module was imported (the start of a ``castor-tsypkin`` process, to the
#: tenth of a second): ``paper`` times its progress lines from here, compile included
STARTED = time.perf_counter()

__all__ = ["main", "build_parser", "UsageError", "StdoutError", "COMMANDS", "NEGATIVE_NUMBER"]

#: sub-command modules, in the order ``--help`` lists them
COMMANDS = ("cases", "derive", "locus", "predict", "simulate", "sweep", "continue", "autotune",
            "paper", "explore")

#: command -> module under castor_tsypkin.commands, where the name is a Python keyword
_MODULES = {"continue": "continue_"}

PROG = "castor-tsypkin"


class UsageError(Exception):
    """Raised for bad command-line input; printed as one line, exit status 2.

    Parameters
    ----------
    message : str
        What is wrong, in one line.
    """


#: what argparse takes for a negative number (a value, never an option): its own
#: ``-1`` and ``-.5`` plus exponent notation, ``-inf`` and ``-nan`` (``--tf "-1e-3" "1 1"``,
#: ``--initial -1e1``, ``--fmin -inf``); argparse's default matcher knows only the first two
NEGATIVE_NUMBER = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^-(inf|infinity|nan)$",
                             re.IGNORECASE)


class _Parser(argparse.ArgumentParser):
    """``ArgumentParser`` whose errors are one line (exit 2, no usage dump) and which
    takes every negative number (:data:`NEGATIVE_NUMBER`) as a value, in every
    sub-command (the sub-parsers are of this class too)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = NEGATIVE_NUMBER

    def error(self, message):  # one line, exit 2, no usage dump
        raise UsageError(message)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``castor-tsypkin`` and all its sub-commands.

    Returns
    -------
    argparse.ArgumentParser
        The ``castor-tsypkin`` parser with one sub-parser per command of
        :data:`COMMANDS`; its ``error`` raises :class:`UsageError` instead of exiting.
    """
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
_KERNEL_COMMANDS = ("locus", "predict", "simulate", "paper", "sweep", "continue", "explore")


def _compile_notice(args):
    """Before the one-time compilation of the numerical kernels (the first run after
    installing: about 20 s on two cores, :func:`castor_tsypkin.relay._numba.warmup.warm_up`),
    say so on stderr when it is a terminal, and name each kernel as it compiles; scripts
    reading stderr get only the command's own output.  Returns the context the command
    runs in (it reports the compiles).
    ``paper`` and ``sweep`` compile here, before their worker processes are forked, so
    that the workers do not each compile again; ``explore`` before it serves, so that no
    page waits for a compile; ``paper`` always says so on stderr."""
    if getattr(args, "command", None) not in _KERNEL_COMMANDS:
        return contextlib.nullcontext()
    from .relay import _numba

    if _numba.is_compiled():
        return contextlib.nullcontext()
    # paper reports its progress on stderr anyway: it says what the compile costs even
    # when stderr is not a terminal, so that the time before its first line is accounted
    tty = sys.stderr.isatty() or args.command == "paper"
    if tty:
        print(f"{PROG}: compiling the numerical kernels (first run after installing, about "
              "20 s on 2 cores; cached afterwards)", file=sys.stderr, flush=True)

    def notice():
        if not tty:
            return contextlib.nullcontext()
        return _numba.report_compiles(lambda text: print(f"{PROG}:   {text}",
                                                         file=sys.stderr, flush=True))

    if args.command != "locus":
        # before the first kernel runs: the flow driver here and the other kernels in a
        # helper process, on two cores
        from .relay._numba.warmup import warm_up_at_first_use

        warm_up_at_first_use()
    if args.command not in ("paper", "sweep", "explore"):
        return notice()
    # every kernel: a prediction with sliding orbits, a waveform, a short simulation
    from .analysis import predict
    from .castor import paper_case
    from .relay.simulation import simulate

    with notice():
        pred = predict(paper_case(5))
        pred.limit_cycles[0].waveforms(16)
        simulate(paper_case(5), "small", 0.05)
    return contextlib.nullcontext()


def _interrupted(exc) -> bool:
    """Whether ``exc`` is a Ctrl-C: a ``KeyboardInterrupt``, or the ``SystemError`` a
    compiled (numba) kernel raises when SIGINT's ``KeyboardInterrupt`` was set while it
    ran ("returned a result with an exception set"), with the interrupt as context."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return True
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return False


#: seconds the interrupted command gets to unwind before it is ended from a watchdog
#: thread (a compiled kernel or the one-time compilation may not return at once)
INTERRUPT_GRACE_S = 1.2

_interrupt_lock = threading.Lock()
_interrupt_said = []
_timers = []


def _say_interrupted():
    """Print ``castor-tsypkin: interrupted`` once per process."""
    with _interrupt_lock:
        if _interrupt_said:
            return
        _interrupt_said.append(True)
        try:
            print(f"{PROG}: interrupted", file=sys.stderr, flush=True)
        except (OSError, ValueError):  # pragma: no cover - stderr gone
            pass


def _kill_workers():
    mod = sys.modules.get("castor_tsypkin.studies.workers")
    if mod is not None:
        mod.kill_all()


def _watchdog():
    """End the process if it has not unwound ``INTERRUPT_GRACE_S`` after Ctrl-C."""
    _kill_workers()
    _say_interrupted()
    os._exit(130)


def _on_sigint(signum, frame):
    """SIGINT handler of the CLI: raise ``KeyboardInterrupt`` as Python does, and arm a
    watchdog that ends the process with status 130 if the interrupt is not through in
    ``INTERRUPT_GRACE_S`` (e.g. swallowed inside numba's compiler, or a long C call).
    Further Ctrl-C are ignored: the first one is being handled."""
    try:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    except (ValueError, OSError):  # pragma: no cover - not the main thread
        pass
    swallowed = _in_compiler(frame) or _in_fork_callback(frame)
    timer = threading.Timer(0.05 if swallowed else INTERRUPT_GRACE_S, _watchdog)
    timer.daemon = True
    _timers.append(timer)
    timer.start()
    if swallowed:
        # inside numba's compiler (often in a ctypes callback of LLVM) or in a callback
        # that os.fork runs (logging's lock release as a worker starts): an exception
        # raised there is swallowed or printed as "Exception ignored ..."; the watchdog
        # ends the process at once instead (numba writes its cache files atomically)
        return
    raise KeyboardInterrupt


def _in_compiler(frame):
    """Whether the interrupted Python frame (or one of its callers) is numba's or
    llvmlite's compiler."""
    depth = 0
    while frame is not None and depth < 200:
        name = frame.f_code.co_filename.replace("\\", "/")
        if "/llvmlite/" in name or "/numba/core/" in name:
            return True
        frame = frame.f_back
        depth += 1
    return False


def _in_fork_callback(frame):
    """Whether the interrupted Python frame is a callback that ``os.fork`` runs
    (``os.register_at_fork``: logging and threading release their locks there as a
    worker process starts), called from multiprocessing's fork."""
    caller = frame.f_back if frame is not None else None
    if caller is None:
        return False
    return caller.f_code.co_filename.replace("\\", "/").endswith("multiprocessing/popen_fork.py")


def _interrupt_exit():
    """The end of an interrupted command: workers killed, one line on stderr, status
    130.  A second Ctrl-C while Python unwinds is ignored."""
    try:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    except (ValueError, OSError):  # pragma: no cover - not the main thread
        pass
    _kill_workers()
    _say_interrupted()
    while _timers:  # unwound in time: the watchdog is not needed
        _timers.pop().cancel()
    return 130


def main(argv=None, *, _watchdog_armed=False) -> int:
    """Run the CLI; returns the exit status (also used by the console script).

    Ctrl-C (SIGINT) at any point ends the command with one line
    ``castor-tsypkin: interrupted`` on stderr and status 130, without a traceback; the
    worker processes of ``sweep`` and ``paper`` are killed with it.

    Parameters
    ----------
    argv : list of str, optional
        The arguments after the program name; ``None`` reads :data:`sys.argv`.
    _watchdog_armed : bool
        Internal: set by the console script only, which arms the Ctrl-C watchdog.

    Returns
    -------
    int
        The exit status: 0 on success, 2 for bad input, 130 after Ctrl-C.
    """
    previous = None
    # the watchdog (os._exit after INTERRUPT_GRACE_S) only in the command-line process
    # itself (console_main), never in a notebook or a test calling main()
    if _watchdog_armed and threading.current_thread() is threading.main_thread() and \
            signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        previous = signal.signal(signal.SIGINT, _on_sigint)
    try:
        return _main(argv)
    except KeyboardInterrupt:
        return _interrupt_exit()
    except SystemError as exc:
        if _interrupted(exc):
            return _interrupt_exit()
        raise
    finally:
        if previous is not None and not _interrupt_said:
            signal.signal(signal.SIGINT, previous)


#: a value that starts with a negative number and goes on with ':' or ',' (a range such
#: as ``-0.05:0.05:3``, a state list such as ``--initial -1e-5,0,0``): never an option,
#: although it starts with '-'
_NEGATIVE_RANGE = re.compile(r"^-(\d|\.\d|inf|nan)[^=]*[:,]")


def _protect_negative_ranges(argv):
    """``argv`` with a leading space before every negative range start or state list, so
    that argparse does not take ``--param s -0.05:0.05:3`` for an unknown option
    ``-0.05:0.05:3`` (the space is stripped when the value is parsed)."""
    return [" " + a if isinstance(a, str) and _NEGATIVE_RANGE.match(a) else a for a in argv]


class StdoutError(OSError):
    """Standard output is closed or a write to it failed: one line, status 2.

    Parameters
    ----------
    errno : int
        The error number.
    strerror : str
        What happened (``"it is closed"``, ``"No space left on device"``).
    """


def _check_stdout():
    """``OSError`` when standard output is closed (``castor-tsypkin predict >&-``): Python
    then has no ``sys.stdout`` and ``print`` writes nothing, silently; the command is
    refused before it starts instead."""
    out = sys.stdout
    if out is None:
        raise StdoutError(errno.EBADF, "it is closed")
    try:
        fd = out.fileno()
    except (OSError, ValueError, AttributeError):
        return  # not a real file (a test's capture, a notebook): it takes the text
    try:
        os.fstat(fd)
    except OSError as exc:
        raise StdoutError(exc.errno, "it is closed") from None


def _flush_stdout():
    """Flush standard output inside the command, so that a failed write (a full disk,
    ``> /dev/full``) is an error of the command (status 2), not lost at exit."""
    if sys.stdout is not None:
        try:
            sys.stdout.flush()
        except BrokenPipeError:
            raise
        except OSError as exc:
            raise StdoutError(exc.errno, exc.strerror or str(exc)) from None


def _main(argv=None) -> int:
    parser = build_parser()
    args = None
    try:
        argv = _protect_negative_ranges(sys.argv[1:] if argv is None else list(argv))
        args = parser.parse_args(argv)
        _check_stdout()
        # numerical warnings (overflow in exp, ...) are not messages for the user: a
        # result that suffers from them reports a status or a null with its reason
        with warnings.catch_warnings(), _compile_notice(args):
            warnings.simplefilter("ignore", RuntimeWarning)
            status = args.func(args)
            _flush_stdout()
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
        if isinstance(exc, StdoutError):
            msg = f"writing standard output: {_reason(exc)}"
        elif isinstance(exc, FileNotFoundError) and exc.filename:
            msg = f"no such file: {exc.filename}"
        elif isinstance(exc, OSError):
            msg = _os_error_message(exc, args)
        elif isinstance(exc, KeyError):
            msg = str(exc.args[0]) if exc.args else "unknown key"
        else:
            msg = _one_line(exc)
        print(f"{PROG}: error: {msg}", file=sys.stderr)
        return 2
    return int(status or 0)


#: options that name a file or directory: (attribute, flag, what is needed)
_PATH_OPTIONS = (("params", "--params", "a file"), ("out", "--out", "a directory"),
                 ("output", "-o/--output", "a file"), ("plot", "--plot", "a file"))


def _under(path, root):
    try:
        a, b = os.path.abspath(os.fspath(path)), os.path.abspath(os.fspath(root))
    except TypeError:
        return False
    return a == b or a.startswith(b.rstrip(os.sep) + os.sep)


def _reason(exc):
    """The ``strerror`` of an ``OSError`` as a lower-case phrase."""
    reason = (exc.strerror or _one_line(exc)).strip().rstrip(".")
    return reason[:1].lower() + reason[1:] if reason else "input/output error"


def _os_error_message(exc, args):
    """One line for an ``OSError``, naming the option and the path instead of raw errno
    text: ``--params DIR: is a directory (a file is needed)``, ``--plot /dev/full: no
    space left on device``; a write error with no file name is blamed on the single
    output option given, else on standard output."""
    reason = _reason(exc)
    given = [(flag, need, getattr(args, dest, None)) for dest, flag, need in _PATH_OPTIONS
             if args is not None and isinstance(getattr(args, dest, None), (str, os.PathLike))]
    fn = exc.filename
    if fn is not None:
        for flag, need, val in given:
            if _under(fn, val):
                where = f"{flag} {val}" + ("" if _under(val, fn) else f" ({fn})")
                extra = ""
                if isinstance(exc, (IsADirectoryError, NotADirectoryError, FileExistsError)):
                    extra = f" ({need} is needed)"
                return f"{where}: {reason}{extra}"
        return f"{fn}: {reason}"
    outs = [(flag, val) for flag, need, val in given if flag != "--params"]
    if len(outs) == 1:
        return f"{outs[0][0]} {outs[0][1]}: {reason}"
    if not outs:
        return f"writing standard output: {reason}"
    return f"writing {' or '.join(f'{f} {v}' for f, v in outs)} or standard output: {reason}"


#: the thread-count variables of the BLAS libraries numpy and scipy may load
BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def single_threaded_blas(environ=None) -> list:
    """Ask the BLAS library for one thread per process, unless the user chose a number.

    The loops' matrices are tiny (4x4 for a castor), and a threaded BLAS only adds
    contention on them: with OpenBLAS's two threads on a busy 2-core machine, scipy's
    ``expm`` of a 5x5 took 10 ms against 8 us with one thread, which made the paper
    report's census of non-periodic motion (tens of thousands of such exponentials)
    several times slower.  It must run before numpy is imported; the CLI's worker
    processes inherit it.

    Parameters
    ----------
    environ : mapping, optional
        The environment to change (default :data:`os.environ`).

    Returns
    -------
    list of str
        The variables that were set (those the user had set are left alone).
    """
    environ = os.environ if environ is None else environ
    set_now = []
    for name in BLAS_THREAD_VARIABLES:
        if name not in environ:
            environ[name] = "1"
            set_now.append(name)
    return set_now


def console_main():  # pragma: no cover - thin wrapper for the entry point
    if "numpy" not in sys.modules:
        single_threaded_blas()
    status = main(_watchdog_armed=True)
    if status == 130:
        os._exit(_flushed(130))  # no interpreter teardown that a late Ctrl-C could break
    _exit(status)


def _exit(status):
    """Leave the process with ``status``.  The objects left (numba's loaded kernels, the
    typing registries, every module) are moved to the permanent GC generation first, so
    that the collections at interpreter shutdown do not traverse them: about 0.2 s of
    CPU of a warm ``predict --case 5 --json`` (measured: 1.39 -> 1.17 s median of 7).
    Buffers are flushed and exit handlers run as usual."""
    import gc

    gc.freeze()
    sys.exit(status)


def _flushed(status):
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # pragma: no cover
            pass
    return status
