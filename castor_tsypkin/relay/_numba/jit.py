"""The numba decorator of every kernel of :mod:`castor_tsypkin.relay._numba`, and the one
on-disk cache key over all of the package's files.

Every compiled function is ``numba.njit(cache=True, nogil=True, error_model="numpy")``.
numba keys each module's cache on that module's own source only, so a kernel that calls
a function of another module of this package would keep its old machine code after that
other module was edited (and can crash): :func:`_install_cache_key` keys the cache of
every function of the package on a hash of *all* its ``.py`` files.
"""
from __future__ import annotations

import os

try:                                    # pragma: no cover - exercised by the import
    import numba
    HAVE_NUMBA = True
except ImportError:                     # pragma: no cover
    numba = None
    HAVE_NUMBA = False

__all__ = ["HAVE_NUMBA", "kernel_sources", "entry", "first_use", "FIRST_USE"]


def _njit(fn):
    if numba is None:                   # pragma: no cover
        return fn
    # error_model='numpy': a division by zero gives inf/nan as in numpy (no exception);
    # no C wrapper (numba's cfunc wrapper serves first-class function calls, which the
    # package does not make)
    return numba.njit(cache=True, nogil=True, error_model="numpy", no_cfunc_wrapper=True)(fn)


def _internal(fn):
    """A kernel that only other kernels call: compiled without the CPython and C
    wrappers numba makes for every function by default (the CPython wrapper of a
    function that takes the flow's packs unboxes some 30 arrays: thousands of lines of
    LLVM IR, optimised and emitted for nothing).  Such a function cannot be called from
    Python, except as plain Python under ``NUMBA_DISABLE_JIT=1``."""
    if numba is None:                   # pragma: no cover
        return fn
    return numba.njit(cache=True, nogil=True, error_model="numpy", no_cpython_wrapper=True,
                      no_cfunc_wrapper=True)(fn)


#: called once, before the first call of any kernel's Python entry point (see
#: :func:`entry`; :mod:`.warmup` sets it for the command line's first run)
FIRST_USE = [None]


def entry(kernel):
    """The Python entry point of the compiled ``kernel``: before the first call of any
    entry point the hook in :data:`FIRST_USE` runs once (the command line's parallel
    first-run compilation, :mod:`.warmup`).  ``.kernel`` is the dispatcher."""
    def call(*args):
        hook = FIRST_USE[0]
        if hook is not None:
            FIRST_USE[0] = None
            hook()
        return kernel(*args)

    call.kernel = kernel
    call.__name__ = getattr(kernel, "__name__", "kernel")
    call.__doc__ = getattr(kernel, "__doc__", None)
    return call


def first_use():
    """Run the first-use hook now if it is still pending (the Python wrappers of the
    kernels that are not :func:`entry` points call it)."""
    hook = FIRST_USE[0]
    if hook is not None:
        FIRST_USE[0] = None
        hook()


def _inline(fn):
    """A thin wrapper of a heavy kernel, inlined into each caller's numba IR before
    typing: without a library of its own, the heavy kernel's machine code is not
    optimised and emitted once more for it (each compiled function links the code of
    every function it calls).  Only for wrappers of a few lines: inlining a large
    function makes its callers' single LLVM function slower to optimise than the
    separate function was."""
    if numba is None:                   # pragma: no cover
        return fn
    return numba.njit(cache=True, nogil=True, error_model="numpy", inline="always")(fn)


# ---------------------------------------------------------------- one cache key
def kernel_sources():
    """Every ``.py`` file of this package, sorted: every compiled function's machine code
    depends on all of them (a kernel inlines the functions it calls from the other
    modules)."""
    here = os.path.dirname(os.path.abspath(__file__))
    return tuple(sorted(os.path.join(here, f) for f in os.listdir(here) if f.endswith(".py")))


def _install_cache_key():
    """Key numba's on-disk cache of every kernel module on the source of *all* of them.

    numba keys each module's cache on that module's own source only, so a kernel that
    calls a function of another kernel module keeps running its old machine code after
    that other module was edited (and can crash).  The locators below are numba's own
    (in-tree ``__pycache__``, then the user-wide cache directory) with the source stamp
    replaced by a hash of every module of this package: an edit of any of them invalidates every
    kernel's cache.  Functions of other files are left to numba's locators.
    """
    try:
        from numba.core import caching
    except ImportError:                 # pragma: no cover
        return
    base = getattr(caching, "CacheImpl", None) or getattr(caching, "_CacheImpl", None)
    # numba >= 0.61 names them without the leading underscore
    locs = [getattr(caching, name, None) or getattr(caching, "_" + name, None) for name in
            ("UserProvidedCacheLocator", "InTreeCacheLocator", "UserWideCacheLocator")]
    if base is None or None in locs:    # pragma: no cover - numba internals changed
        return
    sources = kernel_sources()

    class _KernelStamp:
        """Mixin: the source stamp of a kernel function is the hash of every kernel
        module (their files' content)."""

        @classmethod
        def from_function(cls, py_func, py_file):
            if os.path.abspath(py_file) not in sources:
                return None
            return super().from_function(py_func, py_file)

        def get_source_stamp(self):
            import hashlib

            h = hashlib.sha256()
            for path in sources:
                with open(path, "rb") as fh:
                    h.update(fh.read())
            return h.hexdigest()

    new = [type(f"Kernel{loc.__name__}", (_KernelStamp, loc), {}) for loc in locs]
    if not any(c.__name__.startswith("Kernel") for c in base._locator_classes):
        base._locator_classes = new + list(base._locator_classes)


_install_cache_key()
