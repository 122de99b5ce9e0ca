"""Sphinx configuration of the castor_tsypkin documentation.

Build: ``python -m sphinx -W --keep-going -b html docs docs/_build/html`` after
``pip install '.[docs]'``.  Generated at build time (never committed):

* ``docs/api/*.rst``: one page per public package, listing every name of its
  ``__all__`` in an autosummary table (the stub pages go to ``docs/api/generated``);
* ``docs/tutorials/*.ipynb``: copies of ``notebooks/``, executed by myst-nb (cached in
  ``docs/_build/.jupyter_cache``);
* the CLI reference, from the argparse parser (``docs/_ext/cli_reference.py``).
"""
from __future__ import annotations

import importlib
import os
import shutil
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE / "_ext"))
os.environ.setdefault("MPLBACKEND", "Agg")

import castor_tsypkin  # noqa: E402

project = "castor_tsypkin"
author = "the castor_tsypkin developers"
copyright = "the castor_tsypkin developers"
release = version = castor_tsypkin.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "numpydoc",
    "myst_nb",
    "cli_reference",
]

html_theme = "furo"
html_title = f"castor_tsypkin {release}"
html_static_path = ["_static"]
templates_path = ["_templates"]
exclude_patterns = ["_build", "scripts", "api/_template.rst", "**.ipynb_checkpoints"]
source_suffix = {".rst": "restructuredtext", ".md": "myst-nb", ".ipynb": "myst-nb"}

# --- API reference
autosummary_generate = True
autosummary_imported_members = True
autodoc_default_options = {"members": True, "inherited-members": False, "show-inheritance": False}
autodoc_typehints = "none"
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False
add_module_names = False

# --- notebooks: executed at build, cached between builds
nb_execution_mode = "cache"
nb_execution_cache_path = str(HERE / "_build" / ".jupyter_cache")
# a cell may pay numba's one-time compile of the kernels it uses (about a minute on 2
# cores); this is a guard against a hang, not a speed target
nb_execution_timeout = 900
nb_execution_raise_on_error = True
nb_execution_show_tb = True
# Panel's outputs (the explorer notebook) include display data that holds only the
# JavaScript bootstrap of a live Bokeh server (application/vnd.holoviews_load/exec),
# which a static page cannot run: myst-nb skips them, which is right, and its warning
# that it does so is silenced (the page's HTML and text outputs stay)
suppress_warnings = ["mystnb.unknown_mime_type"]
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence"]
myst_heading_anchors = 3


#: the packages with an API page, and what the page says about them
API_PACKAGES = {
    "castor_tsypkin": "The names most work starts from, importable from the package itself.",
    "castor_tsypkin.castor": "The castor physics: parameters, the paper's cases, the sympy model.",
    "castor_tsypkin.relay": "Any relay loop: the relay as data (levels, dead zone, "
                            "hysteresis, input), locus, crossings, exact cycles of every "
                            "shape, the LPRS, Filippov orbits and simulation, dead time, "
                            "continuation, autotuning from a model or a measured log.",
    "castor_tsypkin.analysis": "Prediction: every crossing in a band, checked.",
    "castor_tsypkin.studies": "Sweeps, continuation, the paper's studies and its report.",
    "castor_tsypkin.plotting": "Figures: every plot function returns a PlotResult.",
}
#: modules whose ``__all__`` is listed on their package's page too (the public functions
#: that are not re-exported by the package itself): every public module of the package
#: that declares ``__all__``, found at build time so that a new module cannot be missed
def _public_modules(pkg):
    import pkgutil

    mod = importlib.import_module(pkg)
    out = []
    for info in pkgutil.iter_modules(mod.__path__):
        if info.name.startswith("_") or info.ispkg:
            continue
        name = f"{pkg}.{info.name}"
        if hasattr(importlib.import_module(name), "__all__"):
            out.append(name)
    return out


API_MODULES = {pkg: _public_modules(pkg) for pkg in API_PACKAGES if pkg != "castor_tsypkin"}


def _public(modname):
    mod = importlib.import_module(modname)
    return [n for n in getattr(mod, "__all__", []) if not n.startswith("__")]


def _api_page(pkg, blurb):
    title = f"``{pkg}``"
    lines = [title, "=" * len(title), "", blurb, "", f".. automodule:: {pkg}",
             "   :no-members:", "", ".. currentmodule:: " + pkg, "",
             ".. autosummary::", "   :toctree: generated", ""]
    lines += [f"   {name}" for name in _public(pkg)]
    lines.append("")
    package = importlib.import_module(pkg)
    for mod in API_MODULES.get(pkg, []):
        names = [n for n in _public(mod) if n not in _public(pkg)]
        head = f"``{mod}``"
        lines += [head, "-" * len(head), "", f".. automodule:: {mod}", "   :no-members:"]
        if mod.rsplit(".", 1)[1] in _public(pkg) and getattr(package, mod.rsplit(".", 1)[1]) \
                is not importlib.import_module(mod):
            # the package's name of the same spelling is a function (studies.sweep): its
            # page owns the name, the module's section is not a second target for it
            lines.append("   :no-index:")
        lines.append("")
        if not names:
            lines += ["Its public names are those of the package, listed at the top of "
                      "this page.", ""]
            continue
        lines += [f".. currentmodule:: {mod}", "", ".. autosummary::",
                  "   :toctree: generated", ""]
        lines += [f"   {name}" for name in names] + [""]
    return "\n".join(lines)


def _noindex():
    """The sub-package names of the classes that ``castor_tsypkin`` re-exports: their
    stub pages refer to the top-level page instead of describing the class twice."""
    top = importlib.import_module("castor_tsypkin")
    out = []
    for pkg in API_PACKAGES:
        if pkg == "castor_tsypkin":
            continue
        mod = importlib.import_module(pkg)
        for name in _public(pkg):
            obj = getattr(mod, name)
            if isinstance(obj, type) and getattr(top, name, None) is obj \
                    and name in _public("castor_tsypkin"):
                out.append(f"{pkg}.{name}")
    return out


autosummary_context = {"noindex": _noindex()}


def _write_if_changed(path, text):
    path.parent.mkdir(parents=True, exist_ok=True)
    if not path.exists() or path.read_text(encoding="utf-8") != text:
        path.write_text(text, encoding="utf-8")


def _generate_api():
    for pkg, blurb in API_PACKAGES.items():
        _write_if_changed(HERE / "api" / f"{pkg}.rst", _api_page(pkg, blurb))


def _copy_notebooks():
    dest = HERE / "tutorials"
    dest.mkdir(exist_ok=True)
    for nb in sorted((ROOT / "notebooks").glob("*.ipynb")):
        target = dest / nb.name
        if not target.exists() or target.read_bytes() != nb.read_bytes():
            shutil.copyfile(nb, target)


_generate_api()
_copy_notebooks()
