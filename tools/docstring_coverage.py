"""Measure the numpydoc coverage of the public callables of castor_tsypkin.

A callable counts when a module lists it in its ``__all__`` and defines it (re-exports
are counted once, where they are defined).  It is *covered* when its docstring has

* a ``Parameters`` section if it takes parameters (``self`` and ``cls`` aside; for a
  class, the parameters of its constructor, or its fields for a dataclass, for which an
  ``Attributes`` section counts as well: a result object documents its fields there);
* a ``Returns`` (or ``Yields``) section if it returns a value: a function whose body
  has a ``return`` with a value other than ``None``, or a ``yield`` (read from its
  source with :mod:`ast`); a class needs none.

Usage: ``python tools/docstring_coverage.py [--missing] [--min PERCENT] [PACKAGE ...]``
prints the share per module and in total (default: every module of ``castor_tsypkin``);
``--missing`` lists what is missing, ``--min`` exits 1 below the given total.
"""
from __future__ import annotations

import argparse
import ast
import dataclasses
import importlib
import inspect
import pkgutil
import re
import sys
import textwrap

_SECTION = re.compile(r"^\s*(Parameters|Returns|Yields|Attributes|Other Parameters)\s*\n\s*-{3,}\s*$",
                      re.M)


def sections(doc):
    """The numpydoc section titles present in ``doc``."""
    return set(_SECTION.findall(doc or ""))


def _takes_parameters(obj):
    target = obj
    if inspect.isclass(obj):
        if dataclasses.is_dataclass(obj):
            return any(f.init for f in dataclasses.fields(obj))
        target = obj.__init__
        if target is object.__init__:
            return False
    try:
        sig = inspect.signature(target)
    except (TypeError, ValueError):
        return False
    return any(p.name not in ("self", "cls") for p in sig.parameters.values())


class _ReturnFinder(ast.NodeVisitor):
    def __init__(self):
        self.value = False

    def visit_FunctionDef(self, node):  # nested functions do not count
        if not getattr(self, "_top", False):
            self._top = True
            self.generic_visit(node)

    visit_AsyncFunctionDef = visit_FunctionDef

    def visit_Lambda(self, node):
        pass

    def visit_Return(self, node):
        if node.value is not None and not (isinstance(node.value, ast.Constant)
                                           and node.value.value is None):
            self.value = True

    def visit_Yield(self, node):
        self.value = True

    visit_YieldFrom = visit_Yield


def _returns_value(obj):
    if inspect.isclass(obj):
        return False
    try:
        src = textwrap.dedent(inspect.getsource(inspect.unwrap(obj)))
    except (OSError, TypeError):
        return False
    finder = _ReturnFinder()
    finder.visit(ast.parse(src))
    return finder.value


def check(obj):
    """``(needs, has)``: the sections ``obj`` needs and those of them it has."""
    doc = inspect.getdoc(obj) or ""
    got = sections(doc)
    needs, has = [], []
    if _takes_parameters(obj):
        needs.append("Parameters")
        ok = "Parameters" in got or (inspect.isclass(obj) and "Attributes" in got)
        if ok:
            has.append("Parameters")
    if _returns_value(obj):
        needs.append("Returns")
        if got & {"Returns", "Yields"}:
            has.append("Returns")
    return needs, has


def public_callables(modname):
    """``[(name, obj)]`` of the callables ``modname`` lists in ``__all__`` and defines."""
    mod = importlib.import_module(modname)
    out = []
    for name in getattr(mod, "__all__", []):
        try:
            obj = getattr(mod, name)
        except AttributeError:
            continue
        if not callable(obj) or getattr(obj, "__module__", None) != modname:
            continue
        out.append((name, obj))
    return out


def modules(package="castor_tsypkin"):
    """The package and every module below it, private ones (``_x``) included when they
    have an ``__all__`` (the kernels of ``relay._numba`` are not public API: skipped)."""
    pkg = importlib.import_module(package)
    names = [package]
    if hasattr(pkg, "__path__"):
        for info in pkgutil.walk_packages(pkg.__path__, package + "."):
            if "._numba" in info.name:
                continue
            names.append(info.name)
    return sorted(names)


def coverage(modnames):
    """``{module: (covered, counted, [missing text])}`` for ``modnames``."""
    out = {}
    for m in modnames:
        cov, tot, miss = 0, 0, []
        for name, obj in public_callables(m):
            needs, has = check(obj)
            if not needs:
                continue
            tot += 1
            if len(has) == len(needs):
                cov += 1
            else:
                miss.append(f"{name}: no {', '.join(s for s in needs if s not in has)}")
        if tot:
            out[m] = (cov, tot, miss)
    return out


def total(cov):
    c = sum(v[0] for v in cov.values())
    t = sum(v[1] for v in cov.values())
    return c, t


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("packages", nargs="*", default=["castor_tsypkin"])
    ap.add_argument("--missing", action="store_true", help="list what is missing")
    ap.add_argument("--min", type=float, default=None, metavar="PERCENT",
                    help="exit 1 if the total share is below PERCENT")
    a = ap.parse_args(argv)
    mods = sorted({m for p in a.packages for m in modules(p)})
    cov = coverage(mods)
    for m, (c, t, miss) in cov.items():
        print(f"{100 * c / t:6.1f} %  {c:3d}/{t:<3d} {m}")
        if a.missing:
            for line in miss:
                print(f"            {line}")
    c, t = total(cov)
    share = 100 * c / t if t else 100.0
    print(f"{share:6.1f} %  {c:3d}/{t:<3d} total")
    if a.min is not None and share < a.min:
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
