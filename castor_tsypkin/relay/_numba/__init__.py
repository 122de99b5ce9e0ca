"""The compiled kernels of the relay layer (numba), one module per concern.

* :mod:`.packs`: the typed packs (``ModePack``, ``GuardPack``, ``LoopPack``), the end
  codes shared with :mod:`..filippov`, the scratch layout of one segment;
* :mod:`.linalg`: small products, the Padé exponential, step maps, Taylor terms, Horner;
* :mod:`.events`: one segment (guards, roots, mode change) and the ``advance`` loop;
* :mod:`.maps`: the return map, the segment Jacobians, Newton on the map, the follow,
  settle and approach loops;
* :mod:`.modal`: the modal locus sums and crossings, the limit-cycle build and waveforms.

This is the package's only implementation of each; independent numpy versions live with
the tests as oracles (``tests/oracles``), and with ``NUMBA_DISABLE_JIT=1`` the same
functions run as plain Python.  numba's on-disk cache of every function here is keyed on
all of this package's files (:mod:`.jit`).
"""
from __future__ import annotations

from . import events, linalg, maps, modal, packs
from .jit import HAVE_NUMBA

__all__ = ["HAVE_NUMBA", "events", "linalg", "maps", "modal", "packs", "is_compiled"]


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
    for disp in (events._advance, maps._stats, maps._seg_jacobian,
                 maps._peak_y, linalg._taylor_terms, maps._newton_orbit, maps._follow_steps,
                 modal.build_core,
                 modal.modal_waveform, modal.locus_sums, modal.refine_crossings):
        if disp.signatures:
            continue
        try:
            if not disp._cache._cache_file._load_index():
                return False
        except AttributeError:          # pragma: no cover - numba internals changed
            return True
    return True
