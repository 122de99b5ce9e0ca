"""Import layering and module interfaces, read from the source with ``ast`` (no import
is executed).

* ``castor_tsypkin/relay/`` never imports ``castor``, ``analysis``, ``studies`` or
  ``commands`` (nor ``plotting`` or ``cli`` at module level; ``.plot`` methods import
  plotting lazily inside functions);
* ``castor_tsypkin/studies/`` imports no private (underscore) relay name or module;
* the relay modules talk through public names: none imports another relay module's
  underscore name, reads an underscore attribute of another module (``mod._x``) or of
  an object that the module does not define itself (``flow._pack``), touches another
  object's ``__dict__``, or calls a compiled kernel with more than
  :data:`MAX_KERNEL_ARGS` arguments.  The kernel package ``relay/_numba`` is reached
  through its modules' public entry points; inside it the kernels share private
  helpers freely.  :data:`PENDING` lists the crossings that remain in modules other
  than the flow engine's, each to be replaced by a public name by its owner; the list
  must shrink (an entry that no longer occurs fails too).
* ``castor_tsypkin/explorer/`` (the page on top of everything) likewise, and only the
  ``explore`` command imports it; Panel and Bokeh (the optional ``explore`` extra) are
  imported at module level by ``explorer/app.py`` alone.
"""
from __future__ import annotations

import ast
import pathlib

import pytest

PKG = pathlib.Path(__file__).resolve().parents[1] / "castor_tsypkin"
FORBIDDEN_FOR_RELAY = ("castor", "analysis", "studies", "commands", "cli")


def _imports(path, root=PKG):
    """``(module, names, lineno, at_module_level)`` of every import in ``path`` (a file
    of the package at ``root``), ``module`` absolute (``castor_tsypkin.x.y``)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    parts = list(path.relative_to(root.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    package = parts if path.name == "__init__.py" else parts[:-1]
    top = {id(n) for n in tree.body}
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield a.name, (), node.lineno, id(node) in top
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[:len(package) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            yield mod, tuple(a.name for a in node.names), node.lineno, id(node) in top


def _modules(sub):
    return sorted((PKG / sub).rglob("*.py"))


def test_the_parser_sees_relative_imports():
    """The check itself: known imports of relay/simulation.py (one relative to the
    package, one to its parent) are resolved to their absolute names."""
    found = {m for m, _, _, _ in _imports(PKG / "relay" / "simulation.py")}
    assert "castor_tsypkin.relay.system" in found and "castor_tsypkin._protocol" in found


@pytest.mark.parametrize("path", _modules("relay"), ids=lambda p: p.name)
def test_relay_imports_no_upper_layer(path):
    bad = []
    for mod, names, line, top in _imports(path):
        targets = [mod] + ([f"{mod}.{n}" for n in names] if mod == "castor_tsypkin" else [])
        for t in targets:
            for layer in FORBIDDEN_FOR_RELAY:
                if t == f"castor_tsypkin.{layer}" or t.startswith(f"castor_tsypkin.{layer}."):
                    bad.append(f"line {line}: {t}")
            if top and (t == "castor_tsypkin.plotting" or t.startswith("castor_tsypkin.plotting.")):
                bad.append(f"line {line}: {t} at module level")
    assert not bad, bad


@pytest.mark.parametrize("path", _modules("studies") + _modules("explorer"),
                         ids=lambda p: f"{p.parent.name}/{p.name}")
def test_studies_import_no_private_relay_name(path):
    bad = []
    for mod, names, line, _ in _imports(path):
        if not (mod == "castor_tsypkin.relay" or mod.startswith("castor_tsypkin.relay.")):
            continue
        if any(part.startswith("_") for part in mod.split(".")):
            bad.append(f"line {line}: module {mod}")
        bad += [f"line {line}: {mod}.{n}" for n in names if n.startswith("_")]
    # nor a private attribute of a relay module imported by name (``locus._tanhc``)
    relay_names = set()
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and "relay" in node.module.split("."):
            relay_names |= {a.asname or a.name for a in node.names}
        elif isinstance(node, ast.Import):
            relay_names |= {a.asname or a.name for a in node.names if "relay" in a.name}
    for node in ast.walk(tree):
        if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
                and node.value.id in relay_names and node.attr.startswith("_")
                and not node.attr.startswith("__")):
            bad.append(f"line {node.lineno}: {node.value.id}.{node.attr}")
    assert not bad, bad


@pytest.mark.parametrize("path", sorted(PKG.rglob("*.py")),
                         ids=lambda p: str(p.relative_to(PKG)))
def test_only_the_explore_command_imports_the_explorer_and_panel(path):
    """The explorer sits on top: nothing below it imports it (the package's lazy
    ``explore`` name is a string in ``_LAZY``, not an import), and no module but the
    page imports Panel or Bokeh at module level (the package works without them)."""
    rel = path.relative_to(PKG).as_posix()
    bad = []
    for mod, _, line, top in _imports(path):
        if (mod == "castor_tsypkin.explorer" or mod.startswith("castor_tsypkin.explorer.")) \
                and not (rel.startswith("explorer/") or rel == "commands/explore.py"):
            bad.append(f"line {line}: {mod}")
        if top and mod.split(".")[0] in ("panel", "bokeh", "param") \
                and rel != "explorer/app.py":
            bad.append(f"line {line}: {mod} at module level")
    assert not bad, bad


# ------------------------------------------------------------------ module interfaces
#: the compiled kernels take a few packs and scalars, not every array of the flow
MAX_KERNEL_ARGS = 12
#: the namedtuple API, whose names start with an underscore by design
_NAMEDTUPLE_API = {"_replace", "_asdict", "_fields", "_make", "_field_defaults"}
#: crossings of module interfaces still in the code, by module (no line numbers: an
#: edit elsewhere in the file does not change them); each one waits for a public name
#: in the module that owns the private one
PENDING = {
    "batch.py": {"imports castor_tsypkin.relay.locus._undamped_frequencies"},
    "continuation.py": {"imports castor_tsypkin.relay.locus._modal_for",
                        "imports castor_tsypkin.relay.locus._singular_mask",
                        "lc._amplitude_source"},
}


def _private(name):
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def _own_names(tree):
    """Every name a module binds itself: definitions, assignment targets (names and
    attributes), arguments; an underscore attribute among them is the module's own."""
    own = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            own.add(node.name)
        elif isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
            own.add(node.id)
        elif isinstance(node, ast.Attribute) and isinstance(node.ctx, (ast.Store, ast.Del)):
            own.add(node.attr)
        elif isinstance(node, ast.arg):
            own.add(node.arg)
    return own


def interface_crossings(path, root=PKG):
    """The crossings of module interfaces in the relay module ``path`` of the package at
    ``root`` (see the module docstring), as short descriptions."""
    tree = ast.parse(path.read_text(), filename=str(path))
    in_kernels = "_numba" in path.parts
    own = _own_names(tree)
    relay_names = set()          # names bound to relay modules or to their names
    kernel_names = set()         # names bound to the kernel modules
    out = []
    imports = list(_imports(path, root))
    for mod, names, _, _ in imports:
        if not mod.startswith("castor_tsypkin.relay"):
            continue
        inner = in_kernels and mod.startswith("castor_tsypkin.relay._numba")
        out += [f"imports {mod}.{n}" for n in names if _private(n) and not inner]
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            mod = next(m for m, _, line, _ in imports if line == node.lineno)
            if mod.startswith("castor_tsypkin.relay"):
                for a in node.names:
                    relay_names.add(a.asname or a.name)
                    if mod.startswith("castor_tsypkin.relay._numba"):
                        kernel_names.add(a.asname or a.name)
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.startswith("castor_tsypkin.relay"):
                    relay_names.add((a.asname or a.name).split(".")[0])
    if in_kernels:
        return out
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute):
            src = ast.unparse(node.value)
            if node.attr == "__dict__" and src != "self":
                out.append(f"{src}.__dict__")
            elif _private(node.attr) and node.attr not in _NAMEDTUPLE_API:
                if isinstance(node.value, ast.Name) and node.value.id in relay_names:
                    out.append(f"{src}.{node.attr}")
                elif node.attr not in own:
                    out.append(f"{src}.{node.attr}")
        elif isinstance(node, ast.Call):
            f = node.func
            if (isinstance(f, ast.Name) and f.id in ("getattr", "setattr", "hasattr", "delattr")
                    and len(node.args) >= 2 and isinstance(node.args[1], ast.Constant)
                    and isinstance(node.args[1].value, str) and _private(node.args[1].value)
                    and node.args[1].value not in own):
                out.append(f"{f.id}({ast.unparse(node.args[0])}, {node.args[1].value!r})")
            if (isinstance(f, ast.Attribute) and isinstance(f.value, ast.Name)
                    and f.value.id in kernel_names
                    and len(node.args) + len(node.keywords) > MAX_KERNEL_ARGS):
                out.append(f"{ast.unparse(f)} called with "
                           f"{len(node.args) + len(node.keywords)} arguments")
    return out


def test_the_interface_check_sees_each_kind_of_crossing(tmp_path):
    """The check itself, on a module written for it: each kind of crossing is found,
    and the module's own private names, ``self.__dict__`` and the namedtuple API are
    not."""
    rel = tmp_path / "castor_tsypkin" / "relay"
    rel.mkdir(parents=True)
    probe = rel / "probe.py"
    probe.write_text(
        "from .filippov import _Hidden, FilippovFlow\n"
        "from . import orbits as _orb\n"
        "from ._numba import maps as _maps\n"
        "class Mine:\n"
        "    def __init__(self):\n"
        "        self._own = 1\n"
        "        self.__dict__['x'] = 2\n"
        "def f(flow, run):\n"
        "    a = flow._pack\n"
        "    b = _orb._map\n"
        "    flow.__dict__['c'] = 1\n"
        "    d = getattr(flow, '_limit', None)\n"
        "    e = Mine()._own + run._replace(end='x').end\n"
        "    _maps.follow_steps(1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13)\n")
    found = interface_crossings(probe, root=tmp_path / "castor_tsypkin")
    assert sorted(found) == sorted([
        "imports castor_tsypkin.relay.filippov._Hidden", "flow._pack", "_orb._map",
        "flow.__dict__", "getattr(flow, '_limit')",
        "_maps.follow_steps called with 13 arguments"])


@pytest.mark.parametrize("path", _modules("relay"), ids=lambda p: str(p.relative_to(PKG)))
def test_relay_modules_talk_through_public_names(path):
    found = set(interface_crossings(path))
    pending = PENDING.get(path.name, set()) if "_numba" not in path.parts else set()
    assert found <= pending, sorted(found - pending)
    # the pending list must shrink: an entry fixed in the code goes from the list
    assert pending <= found, f"no longer in the code, remove from PENDING: {sorted(pending - found)}"
