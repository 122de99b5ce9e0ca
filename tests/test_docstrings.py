"""numpydoc coverage of the public callables (tools/docstring_coverage.py).

Over the callables in the ``__all__`` of the modules below, at least 95 % have a
``Parameters`` section where they take parameters and a ``Returns`` section where they
return a value.  ``castor_tsypkin.relay`` is being reworked; its share is measured and
printed by the tool, and joins this list when its docstrings are done.
"""
from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))
import docstring_coverage as dc  # noqa: E402

COVERED = ("castor_tsypkin", "castor_tsypkin.castor", "castor_tsypkin.analysis",
           "castor_tsypkin.studies", "castor_tsypkin.plotting", "castor_tsypkin.commands",
           "castor_tsypkin.cli", "castor_tsypkin._protocol")


def _covered_modules():
    mods = set()
    for pkg in COVERED:
        if pkg == "castor_tsypkin":
            mods.add(pkg)
            continue
        mods.update(dc.modules(pkg))
    return sorted(mods)


def test_numpydoc_coverage_at_least_95_percent():
    cov = dc.coverage(_covered_modules())
    covered, counted = dc.total(cov)
    missing = [f"{m}.{line}" for m, (_, _, miss) in cov.items() for line in miss]
    assert counted > 50  # the modules have public callables to count
    assert covered / counted >= 0.95, missing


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
