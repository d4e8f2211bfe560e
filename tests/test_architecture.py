"""The layers of docs/architecture.md, checked against every import of the package.

The table "The modules, bottom up" in docs/architecture.md is the one
declaration of the layers, read here as it is written: a module may import
only the modules listed before it (rows top to bottom, the names of one row
left to right), and never a name that starts with ``_`` from another
module. The modules of a package listed as one name (``read``) are one
layer and import each other freely. Every module must be in the table,
and every name in the table must be a module, so a new module is placed
(and described) before it can pass.

Imports are read with :mod:`ast` from the source, wherever they are
written: ``from .x import y`` and ``from . import x``, ``import
reconstruct.x``, ``from reconstruct.x import y``, imports inside functions,
``__import__`` and ``importlib.import_module`` of a constant name, and
``x._y`` where ``x`` names a module of the package. Of the package root,
only ``__version__`` may be imported: every other name there is the lazy
table of the public API, which imports from the modules themselves.
"""

import ast
import functools
import re
from typing import NamedTuple

import pytest
from conftest import ROOT

PACKAGE = "reconstruct"
TABLE = ROOT / "docs" / "architecture.md"


class Import(NamedTuple):
    line: int
    module: str  #: the module imported, or the module a name is imported from
    name: str | None  #: the name imported from ``module`` (None: the module itself)


def declared_order(text):
    """The module names of the table "The modules, bottom up", in order."""
    section = re.search(r"^## The modules, bottom up\n(.*?)(?=^## )", text, re.S | re.M)
    assert section, "docs/architecture.md has no section 'The modules, bottom up'"
    order = []
    for line in section.group(1).splitlines():
        cells = line.split("|")
        if len(cells) > 2 and "`" in cells[1]:
            order += re.findall(r"`([\w.]+)`", cells[1])
    return order


def package_sources(root=ROOT / PACKAGE):
    """Every module of the package, by dotted name, with its source."""
    sources = {}
    for path in sorted(root.rglob("*.py")):
        parts = list(path.relative_to(root.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        sources[".".join(parts)] = path.read_text(encoding="utf-8")
    return sources


def _is_package(module, sources):
    return any(m.startswith(module + ".") for m in sources)


@functools.lru_cache(maxsize=None)
def _parsed(source):
    return list(ast.walk(ast.parse(source)))


def imports(module, source, sources):
    """Every import of a package module in ``source`` (the module ``module``)."""
    package = module if _is_package(module, sources) else module.rpartition(".")[0]
    found, aliases = [], {}

    def resolve(target, names, line):
        for name, bound in names:
            if f"{target}.{name}" in sources:
                found.append(Import(line, f"{target}.{name}", None))
                aliases[bound or name] = f"{target}.{name}"
            else:
                found.append(Import(line, target, name))

    for node in _parsed(source):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[:len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target == PACKAGE or target.startswith(PACKAGE + "."):
                resolve(target, [(a.name, a.asname) for a in node.names], node.lineno)
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name == PACKAGE or a.name.startswith(PACKAGE + "."):
                    found.append(Import(node.lineno, a.name, None))
                    if a.asname:
                        aliases[a.asname] = a.name
        elif isinstance(node, ast.Call):
            fn = node.func
            called = fn.id if isinstance(fn, ast.Name) else fn.attr if isinstance(fn, ast.Attribute) else None
            if called in ("__import__", "import_module") and node.args and isinstance(node.args[0], ast.Constant):
                target = node.args[0].value
                if isinstance(target, str) and target.startswith("."):
                    target = package + target if target != "." else package
                if isinstance(target, str) and (target == PACKAGE or target.startswith(PACKAGE + ".")):
                    found.append(Import(node.lineno, target, None))
    for node in _parsed(source):
        if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id in aliases
                and _private(node.attr)):
            found.append(Import(node.lineno, aliases[node.value.id], node.attr))
    return found


def _private(name):
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def layer_of(module):
    """The table's name for a module: its own, or its top package's below the root."""
    parts = module.split(".")
    return None if len(parts) == 1 else parts[1]


def violations(sources, order):
    """Every import of ``sources`` against the layers ``order``, and every
    module missing from it, as lines ``module:line: what``."""
    rank = {name: k for k, name in enumerate(order)}
    layers = {layer_of(m) for m in sources} - {None}
    found = [f"docs/architecture.md: `{name}` is listed twice" for name in sorted(set(order))
             if order.count(name) > 1]
    found += [f"docs/architecture.md: `{name}` is not a module of the package" for name in order
              if name not in layers]
    found += [f"{m}: not in the table of docs/architecture.md" for m in sorted(sources)
              if layer_of(m) is not None and layer_of(m) not in rank]
    for module, source in sorted(sources.items()):
        own = layer_of(module)
        for line, target, name in imports(module, source, sources):
            where, layer = f"{module}:{line}", layer_of(target)
            what = target if name is None else f"{target}.{name}"
            if layer is None:
                if name is not None and name != "__version__":
                    found.append(f"{where}: imports {what} from the package root, not from its own module")
                continue
            if name is not None and _private(name) and target != module:
                found.append(f"{where}: imports {what}, a private name of another module")
            if own is None or layer == own or own not in rank or layer not in rank:
                continue
            if rank[layer] > rank[own]:
                found.append(f"{where}: imports {what}, but `{layer}` is listed after `{own}`")
    return found


def test_every_import_keeps_to_the_layers_of_the_table():
    order = declared_order(TABLE.read_text(encoding="utf-8"))
    assert violations(package_sources(), order) == []


def test_the_table_lists_the_package_bottom_up():
    order = declared_order(TABLE.read_text(encoding="utf-8"))
    assert order[:3] == ["_tolerances", "errors", "records"] and order[-2:] == ["cli", "__main__"]
    assert {"read", "_tolerances", "jobs"} <= set(order)


@pytest.mark.parametrize("planted", [
    "from .jobs import read_within",
    "from . import jobs",
    "import reconstruct.jobs",
    "from reconstruct.jobs import read_within",
    "from reconstruct import jobs",
    "def later():\n    from .jobs import read_within\n    return read_within",
    "def later():\n    return __import__('reconstruct.jobs', fromlist=['x'])",
    "import importlib\nJOBS = importlib.import_module('reconstruct.jobs')",
])
def test_an_import_of_a_higher_layer_fails(planted):
    sources = package_sources()
    sources["reconstruct.grid"] += "\n\n" + planted + "\n"
    found = violations(sources, declared_order(TABLE.read_text(encoding="utf-8")))
    assert len(found) == 1 and found[0].startswith("reconstruct.grid:")
    assert "reconstruct.jobs" in found[0] and "but `jobs` is listed after `grid`" in found[0]


@pytest.mark.parametrize("module, planted", [
    ("reconstruct.mesh", "from .section import _SPAN"),
    ("reconstruct.mesh", "from reconstruct.section import _SPAN"),
    ("reconstruct.mesh", "from . import section\nSPAN = section._SPAN"),
    ("reconstruct.read.masks", "from .base import _private_helper"),  # inside one package too
])
def test_an_import_of_a_private_name_fails(module, planted):
    sources = package_sources()
    sources[module] += "\n\n" + planted + "\n"
    found = violations(sources, declared_order(TABLE.read_text(encoding="utf-8")))
    assert len(found) == 1 and found[0].startswith(f"{module}:") and "a private name of another module" in found[0]


def test_a_public_name_from_the_root_fails():
    sources = package_sources()
    sources["reconstruct.mesh"] += "\nfrom . import Grid\n"
    line = sources["reconstruct.mesh"].count("\n")
    found = violations(sources, declared_order(TABLE.read_text(encoding="utf-8")))
    assert found == [f"reconstruct.mesh:{line}: imports reconstruct.Grid from the package root, "
                     "not from its own module"]


def test_a_module_missing_from_the_table_fails():
    sources = package_sources()
    sources["reconstruct.helpers"] = "from .grid import Grid\n"
    order = declared_order(TABLE.read_text(encoding="utf-8"))
    assert violations(sources, order) == ["reconstruct.helpers: not in the table of docs/architecture.md"]
    assert violations(package_sources(), [*order, "helpers"]) == [
        "docs/architecture.md: `helpers` is not a module of the package"]


def test_the_order_of_the_table_is_what_is_checked():
    """Two rows swapped: ``section``, now listed before ``_links``, imports it."""
    text = TABLE.read_text(encoding="utf-8")
    lines = text.splitlines()
    links = next(line for line in lines if line.startswith("| `_links` |"))
    section = next(line for line in lines if line.startswith("| `section` |"))
    swapped = text.replace(links, "\0").replace(section, links).replace("\0", section)
    found = violations(package_sources(), declared_order(swapped))
    assert found and all(f.startswith("reconstruct.section:") and "but `_links` is listed after `section`" in f
                         for f in found)
