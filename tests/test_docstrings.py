"""numpydoc coverage of the public callables (tools/docstring_coverage.py).

Over the callables in the ``__all__`` of every module of ``castor_tsypkin`` (the relay
engine and the explorer included; the compiled kernels of ``relay._numba`` are not
public API and the tool skips them), at least 95 % have a ``Parameters`` section where
they take parameters and a ``Returns`` section where they return a value, in the whole
package and in each of its sub-packages, so that one well-documented package cannot
hide a gap in another.
"""
from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))
import docstring_coverage as dc  # noqa: E402

#: the package's sub-packages and top-level modules with public callables; every one is
#: held to the threshold on its own
PACKAGES = ("castor_tsypkin.castor", "castor_tsypkin.relay", "castor_tsypkin.analysis",
            "castor_tsypkin.studies", "castor_tsypkin.plotting", "castor_tsypkin.commands",
            "castor_tsypkin.explorer", "castor_tsypkin.cli", "castor_tsypkin._protocol",
            "castor_tsypkin._atomic")

#: the share the coverage must reach (it is 100 % now: the margin is for a new callable
#: whose docstring is still being written, not for a module left undocumented)
THRESHOLD = 0.95


def _share(modnames):
    cov = dc.coverage(modnames)
    covered, counted = dc.total(cov)
    missing = [f"{m}.{line}" for m, (_, _, miss) in cov.items() for line in miss]
    return covered, counted, missing


def test_numpydoc_coverage_of_the_whole_package():
    mods = dc.modules("castor_tsypkin")
    # every sub-package is walked (relay and explorer included), the kernels are not
    assert {"castor_tsypkin.relay.cycles", "castor_tsypkin.relay.linear",
            "castor_tsypkin.explorer.model"} <= set(mods)
    assert not any("._numba" in m for m in mods)
    covered, counted, missing = _share(mods)
    assert counted > 350  # 402 public callables when relay joined the list
    assert covered / counted >= THRESHOLD, missing


def test_every_package_is_walked():
    # a new sub-package must be added to PACKAGES so that it is held to the threshold
    # on its own
    import pkgutil

    import castor_tsypkin

    subs = {f"castor_tsypkin.{info.name}" for info in pkgutil.iter_modules(castor_tsypkin.__path__)
            if dc.coverage(dc.modules(f"castor_tsypkin.{info.name}"))}
    assert subs <= set(PACKAGES), sorted(subs - set(PACKAGES))


@pytest.mark.parametrize("package", PACKAGES)
def test_numpydoc_coverage_per_package(package):
    covered, counted, missing = _share(dc.modules(package))
    assert counted > 0
    assert covered / counted >= THRESHOLD, missing


@pytest.mark.parametrize("source, needs", [
    ('def f(x):\n    """Doc.\n\n    Parameters\n    ----------\n    x : int\n    """\n    return x\n',
     (["Parameters", "Returns"], ["Parameters"])),
    ('def f():\n    """Doc.\n\n    Returns\n    -------\n    int\n    """\n    return 1\n',
     (["Returns"], ["Returns"])),
    ('def f(x):\n    """Doc."""\n    x.append(1)\n', (["Parameters"], [])),
    ('def f():\n    """Doc."""\n    def g():\n        return 1\n    return None\n', ([], [])),
])
def test_the_checker_reads_sections_and_returns(source, needs):
    ns = {}
    exec(compile(source, "<test>", "exec"), ns)
    import inspect

    f = ns["f"]
    # inspect.getsource needs a file; check the pieces the checker combines instead
    got = dc.sections(inspect.getdoc(f))
    takes = dc._takes_parameters(f)
    import ast

    finder = dc._ReturnFinder()
    finder.visit(ast.parse(source))
    want_needs, want_has = needs
    computed = (["Parameters"] if takes else []) + (["Returns"] if finder.value else [])
    assert computed == want_needs
    assert [s for s in computed if s in got] == want_has
