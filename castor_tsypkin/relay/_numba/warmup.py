"""The first run after installing: compile the kernels on two cores.

numba compiles one function at a time, in one thread, and the first prediction after
installing spends nearly all of its time there (:func:`..report_compiles` names the
kernels).  The kernels do not all depend on each other: the flow driver
(:func:`.driver._flow_job`, with the segment code under it) is most of the work, while
the modal kernels of the locus and the cycles, and the segment Jacobians, are separate
libraries.  :func:`warm_up` compiles the flow driver in this process and hands those
others to a helper process on the second core; each writes numba's on-disk cache, from
which the other process (and every later run) loads what it did not compile.  The
driver types its calls in source order and reaches the segment Jacobians after the
segment code, by when the helper has cached them.

The command line runs it before a command's first kernel
(:func:`warm_up_at_first_use`); as a library the kernels compile one by one on first
use, as numba does.

The helper is a plain ``python -c`` child with no input or output; it is waited for
before :func:`warm_up` returns and killed (and reaped) if this process is interrupted,
and it exits by itself if its parent disappears.  Where the helper cannot start, or
with one CPU, everything compiles here, as it would on first use.
"""
from __future__ import annotations

import os
import subprocess
import sys

__all__ = ["warm_up", "warm_up_at_first_use", "dummy_packs", "helper_signatures"]

_HELPER = ("import sys; from castor_tsypkin.relay._numba.warmup import _helper_main; "
           "_helper_main(int(sys.argv[1]))")


def dummy_packs(n=2, modes=3):
    """Kernel packs of the types of every flow's (:func:`.packs.kernel_packs`), filled
    with zeros and one grid step of 1 s: the driver compiles for them without the set-up
    of a real flow (whose Taylor terms are one more kernel to compile first)."""
    import numpy as np

    from . import packs

    n1 = n + 1
    f = np.zeros
    i64 = np.int64
    mode_pack = packs.ModePack(f((modes, 2, n1, n1)), f((modes, 1, n1, n1)),
                               f(modes, dtype=i64), f((modes, n1, n1)), f((modes, n, n)),
                               f((modes, n)), 1.0, 1)
    guard_pack = packs.GuardPack(f((modes, 2, 6, n)), f((modes, 3, 6)),
                                 f((modes, 4, 6), dtype=i64), f((modes, 2, 6), dtype=np.bool_),
                                 f(modes, dtype=i64))
    loop_pack = packs.LoopPack(f((3, n)), 1.0, 1, 1.0, f(modes, dtype=i64),
                               f(2 * packs.CODE_OFFSET + 1, dtype=i64), f((3, modes)),
                               f(modes, dtype=np.bool_))
    return packs.kernel_packs(mode_pack, guard_pack, loop_pack)


def _compile_flow():
    """The flow driver: one call compiles every job (one specialisation); a run of no
    time on :func:`dummy_packs`."""
    import numpy as np

    from . import driver

    driver.advance_compiled(np.zeros(2), 1, 0.0, dummy_packs(), None)


def helper_signatures():
    """``[(kernel, argument types)]`` of the kernels that only the driver calls and the
    helper compiles by signature, in the order the driver reaches them; the orbit
    statistics last, after the segment code (whose root finder they call) is in the
    cache.  The types are those of the arguments the driver passes (tested)."""
    import numba
    import numpy as np

    from . import maps, packs

    mode_data, _, loop_data = dummy_packs()
    mp = packs.ModePack(*mode_data)
    lp = packs.LoopPack(*loop_data)
    i1 = np.zeros(1, dtype=np.int64)
    f1 = np.zeros(1)
    f2 = np.zeros((1, 2))
    # the arrays of one run of the event loop (events._advance)
    seg = (1, i1, f1, f1, f2, f2, i1, i1, 1, 1.0)
    out = [(maps._seg_jacobian, (i1, f1, f2, i1, i1, f1, True, f2, mp, lp.V3[1], lp.V3[0])),
           (maps._newton_update, (seg, f1, f2, f2, f2, f1, f2, 1, 1, 1.0, 1.0, 1, 1.0, 1.0,
                                  1.0, 1.0, mp, lp)),
           (maps._follow_update, (seg, f1, f1, f1, f1, 1.0, 1.0, True, f2, i1)),
           (maps._peak_y, (i1, f1, f2, mp.stacks, mp.augs, 1.0, f1)),
           (maps._stats, (i1, f1, f2, mp, f2, 1.0))]
    return [(k, tuple(numba.typeof(a) for a in args)) for k, args in out]


def _compile_others():
    """The kernels a prediction needs besides the flow driver: those only the driver
    calls (:func:`helper_signatures`), the locus, crossings, cycle-build and waveform
    kernels (a prediction without orbits) and the Taylor terms of a flow's set-up, these
    before the orbit statistics."""
    import numpy as np

    from ..crossings import locus_crossings
    from ..cycles import build_limit_cycles
    from ..system import RelaySystem
    from . import linalg

    sigs = helper_signatures()
    for kernel, types in sigs[:-1]:
        kernel.compile(types)
    # 1/((s + 1)(s + 2)(s + 3)), diagonalisable (the modal kernels), a crossing at
    # sqrt(11) rad/s (a realisation written out: python-control stays unimported)
    rs = RelaySystem(np.array([[-6.0, -11.0, -6.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]),
                     np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0]))
    cycles = build_limit_cycles(rs, locus_crossings(rs, (0.05, 2.0)))
    cycles[0].waveforms(16)
    linalg.taylor_terms_compiled(np.zeros((2, 2)), 4)
    kernel, types = sigs[-1]
    kernel.compile(types)


def _helper_main(parent):
    """The helper process: compile :func:`_compile_others`, exit early if ``parent``
    goes away."""
    import threading
    import time

    def watch():
        while True:
            if os.getppid() != parent:
                os._exit(1)
            time.sleep(0.5)

    threading.Thread(target=watch, daemon=True).start()
    _compile_others()


def warm_up_at_first_use():
    """Run :func:`warm_up` just before the first kernel is called (:data:`.jit.FIRST_USE`):
    a command that stops at its argument checks compiles nothing."""
    from .jit import FIRST_USE

    FIRST_USE[0] = warm_up


def warm_up(parallel=True):
    """Compile the kernels a prediction runs into numba's on-disk cache, if they are not
    there yet: the flow driver here, the others (with ``parallel`` and at least two
    CPUs) in a helper process at the same time (module docstring).

    Parameters
    ----------
    parallel : bool, default True
        Use a helper process on a second CPU.

    Returns
    -------
    bool
        Whether anything was compiled.
    """
    from . import HAVE_NUMBA, is_compiled

    if not HAVE_NUMBA or is_compiled():
        return False
    helper = None
    if parallel and (os.cpu_count() or 1) >= 2:
        try:
            helper = subprocess.Popen([sys.executable, "-c", _HELPER, str(os.getpid())],
                                      stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                      stderr=subprocess.DEVNULL)
        except OSError:                 # pragma: no cover - no process could start
            helper = None
    try:
        _compile_flow()
        if helper is not None:
            helper.wait()
    except BaseException:
        if helper is not None and helper.poll() is None:
            helper.kill()
            helper.wait()
        raise
    return True
