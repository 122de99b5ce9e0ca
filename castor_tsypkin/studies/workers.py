"""Worker processes that stop with their parent: Ctrl-C and a killed parent leave none.

:func:`worker_pool` is a :class:`concurrent.futures.ProcessPoolExecutor` whose workers

* ignore SIGINT (a Ctrl-C at the terminal reaches the whole process group: only the
  parent handles it, and it stops the workers itself), and
* on Linux ask the kernel for SIGKILL when their parent dies (``prctl(PR_SET_PDEATHSIG)``
  through :mod:`ctypes`), and elsewhere poll :func:`os.getppid` from a daemon thread, so
  that no worker survives a parent that was killed (``kill -9``) mid-sweep.

:func:`stop_pool` cancels the queued chunks and kills the running workers at once,
instead of :meth:`~concurrent.futures.Executor.shutdown`'s wait for every queued chunk.
"""
from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
import weakref
from concurrent.futures import ProcessPoolExecutor

__all__ = ["worker_pool", "owned_pool", "stop_pool", "worker_init", "kill_all"]

#: ``PR_SET_PDEATHSIG`` of ``<linux/prctl.h>``
_PR_SET_PDEATHSIG = 1
#: seconds between two parent checks where prctl is not available
_PARENT_POLL_S = 0.5


def _watch_parent(parent):
    import time

    while True:
        time.sleep(_PARENT_POLL_S)
        if os.getppid() != parent:
            os._exit(1)


def worker_init(parent=None):
    """Initializer of a worker process: ignore SIGINT, die with the parent ``parent``.

    Parameters
    ----------
    parent : int, optional
        The parent's process id (default: the current parent).
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    parent = os.getppid() if parent is None else parent
    armed = False
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            armed = libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0) == 0
        except (OSError, AttributeError):  # pragma: no cover - no libc prctl
            armed = False
    if os.getppid() != parent:  # the parent died before the signal was armed
        os._exit(1)
    if not armed:  # pragma: no cover - non-Linux
        threading.Thread(target=_watch_parent, args=(parent,), daemon=True).start()


def worker_pool(workers) -> ProcessPoolExecutor:
    """A process pool of ``workers`` workers set up by :func:`worker_init`.

    Parameters
    ----------
    workers : int
        The number of worker processes.

    Returns
    -------
    concurrent.futures.ProcessPoolExecutor
    """
    pool = ProcessPoolExecutor(max_workers=int(workers), initializer=worker_init,
                               initargs=(os.getpid(),))
    _LIVE.add(pool)
    return pool


@contextlib.contextmanager
def owned_pool(workers):
    """A :func:`worker_pool` of ``workers`` processes for a ``with`` block (``None`` for
    ``workers=None``: no pool).  A normal end shuts it down; an exception or Ctrl-C
    kills its workers at once (:func:`stop_pool` with ``wait=False``) instead of waiting
    for their running chunks.

    Parameters
    ----------
    workers : int or None
        The number of worker processes, or ``None`` for no pool.

    Yields
    ------
    concurrent.futures.ProcessPoolExecutor or None
    """
    pool = worker_pool(workers) if workers is not None else None
    try:
        yield pool
    except BaseException:
        stop_pool(pool, wait=False)
        raise
    stop_pool(pool)


#: the pools :func:`worker_pool` made that are still referenced
_LIVE = weakref.WeakSet()


def kill_all():
    """Kill the worker processes of every live :func:`worker_pool` (no waiting)."""
    for pool in list(_LIVE):
        for p in list((getattr(pool, "_processes", None) or {}).values()):
            try:
                p.kill()
            except (OSError, ValueError, AttributeError):  # already gone
                pass


def stop_pool(pool, wait=True):
    """Shut ``pool`` down now: cancel queued work and kill the worker processes.

    ``wait=True`` (a normal end) waits for the pool's threads after the queue is empty;
    after an interrupt pass ``wait=False`` so that nothing blocks on a running chunk.

    Parameters
    ----------
    pool : concurrent.futures.Executor or None
        The pool (``None`` or an executor without ``shutdown``: nothing to do).
    wait : bool
        Wait for the pool's threads (a normal end), or not (after an interrupt).
    """
    if pool is None or not hasattr(pool, "shutdown"):
        return
    if wait:
        pool.shutdown(wait=True)
        return
    procs = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        try:
            p.kill()
        except (OSError, ValueError, AttributeError):  # already gone
            pass
    for p in procs:
        try:
            p.join(timeout=1.0)
        except (OSError, ValueError, AttributeError, AssertionError):
            pass
