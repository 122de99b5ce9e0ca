"""The compiled kernels of the relay layer (numba), one module per concern.

* :mod:`.packs`: the typed packs (``ModePack``, ``GuardPack``, ``LoopPack``), the end
  codes shared with :mod:`..filippov`, the scratch layout of one segment;
* :mod:`.linalg`: small products, the Padé exponential, step maps, Taylor terms, Horner;
* :mod:`.events`: one segment (guards, roots, mode change) and the ``advance`` loop;
* :mod:`.maps`: the return map, the segment Jacobians, Newton on the map, the follow,
  settle and approach loops;
* :mod:`.driver`: the one compiled entry point of all of these, a job flag selecting
  which (so that the segment code is compiled once), and their Python entry points;
* :mod:`.modal`: the modal locus sums and crossings, the limit-cycle build and waveforms.

This is the package's only implementation of each; independent numpy versions live with
the tests as oracles (``tests/oracles``), and with ``NUMBA_DISABLE_JIT=1`` the same
functions run as plain Python.  numba's on-disk cache of every function here is keyed on
all of this package's files (:mod:`.jit`).
"""
from __future__ import annotations

from . import driver, events, linalg, maps, modal, packs
from .jit import HAVE_NUMBA

__all__ = ["HAVE_NUMBA", "driver", "events", "linalg", "maps", "modal", "packs",
           "is_compiled", "entry_kernels", "report_compiles"]


def entry_kernels() -> dict:
    """The compiled functions that Python calls, each with what it does in a few words
    (the CLI's compile progress; :func:`is_compiled`).  Everything else compiles as part
    of one of them."""
    return {driver._flow_job: "the flow (event loop, return map, orbit statistics)",
            linalg._taylor_terms: "the Taylor steps", linalg._phi: "the step exponentials",
            linalg._krylov: "the Taylor terms of a step",
            events.newton_step: "the bracketed Newton steps",
            modal._build_core: "the exact cycle build",
            modal._locus_sums: "the exact locus sums",
            modal._refine_crossings: "the locus crossings",
            modal._assemble_grid: "the frequency grid", modal._sign_brackets: "the sign changes",
            modal._symmetric_waveform: "the symmetric waveforms"}


def report_compiles(say):
    """A context manager: inside it, ``say(text)`` is called as each kernel of
    :func:`entry_kernels` starts compiling (numba's event API; not for one compiled
    inside another); the first run after installing otherwise sits silent for half a
    minute."""
    import contextlib

    if not HAVE_NUMBA:                  # pragma: no cover
        return contextlib.nullcontext()
    from numba.core import event

    names = {d.py_func: what for d, what in entry_kernels().items()}

    class _Listener(event.Listener):
        def __init__(self):
            self.depth = 0

        def on_start(self, ev):
            what = names.get(getattr(ev.data.get("dispatcher"), "py_func", None))
            if what is not None:
                if self.depth == 0:
                    say(f"compiling {what} ...")
                self.depth += 1

        def on_end(self, ev):
            if names.get(getattr(ev.data.get("dispatcher"), "py_func", None)) is not None:
                self.depth -= 1

    return event.install_listener("numba:compile", _Listener())


def is_compiled() -> bool:
    """Whether numba's on-disk cache holds fresh machine code for every compiled kernel.

    The first run after installing (or after editing a kernel module) compiles them;
    later runs load them (~0.3 s).  Used by the CLI to say so before a long silent
    pause.  A cache index written for other sources (stale, see
    :func:`.jit._install_cache_key`) counts as missing, as numba ignores it.
    """
    if not HAVE_NUMBA:
        return True
    import numba

    if numba.config.DISABLE_JIT:        # NUMBA_DISABLE_JIT=1: plain Python, nothing to compile
        return True
    for disp in entry_kernels():
        if disp.signatures:
            continue
        try:
            if not disp._cache._cache_file._load_index():
                return False
        except AttributeError:          # pragma: no cover - numba internals changed
            return True
    return True
