"""The Examples of every docstring in the package run as doctests, so they stay true.

Every module of ``castor_tsypkin`` is imported and :mod:`doctest` runs the examples of
its docstrings (the compiled kernels of ``relay._numba`` have none).  A module without
examples contributes no test; the test of the whole list checks that there are some.
"""
from __future__ import annotations

import doctest
import importlib
import pkgutil

import pytest

import castor_tsypkin


def _modules():
    names = ["castor_tsypkin"]
    for info in pkgutil.walk_packages(castor_tsypkin.__path__, "castor_tsypkin."):
        if "._numba" in info.name or info.name.endswith("__main__"):
            continue
        names.append(info.name)
    return sorted(names)


def _with_examples():
    finder = doctest.DocTestFinder(exclude_empty=True)
    out = []
    for name in _modules():
        mod = importlib.import_module(name)
        if any(t.examples for t in finder.find(mod, name)):
            out.append(name)
    return out


MODULES = _with_examples()


def test_there_are_examples():
    # the README and these docs promise examples in the public docstrings
    assert len(MODULES) >= 9


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    import matplotlib

    matplotlib.use("Agg")
    mod = importlib.import_module(name)
    res = doctest.testmod(mod, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE,
                          verbose=False, report=False)
    assert res.attempted > 0
    assert res.failed == 0, f"{res.failed} of {res.attempted} examples of {name} failed (run " \
                            f"python -m doctest -v on it for the details)"
