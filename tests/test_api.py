"""The public API: one list of its names, annotations and numpydoc on all of it, and how it is shipped.

The names of ``reconstruct.__all__`` are the supported API; they are listed
once, in ``reconstruct/__init__.pyi``, which type checkers read and from
which ``__init__.py`` makes its lazy table and ``__all__``. A module's own
``__all__`` is its interface inside the package (docs/architecture.md).
Every function of the API, and every public method and property of its
classes, is annotated, and documented with a numpydoc Parameters section
naming every argument and a Returns section when it returns something; so
is every function in a module's ``__all__``.
"""

import ast
import dataclasses
import importlib
import inspect
import pkgutil
import re
import subprocess
import sys
import tomllib

import pytest
from conftest import ROOT

import reconstruct

STUB = ROOT / "reconstruct" / "__init__.pyi"


def stub_names():
    """``{name: module}`` of the stub's imports, read independently of ``__init__.py``."""
    tree = ast.parse(STUB.read_text(encoding="utf-8"))
    return {a.asname: node.module for node in tree.body if isinstance(node, ast.ImportFrom) for a in node.names}


def test_all_is_the_stub_and_every_name_lives_where_it_says():
    names = stub_names()
    assert reconstruct.__all__ == list(names)
    aliases = [(a.name, a.asname) for node in ast.parse(STUB.read_text(encoding="utf-8")).body
               if isinstance(node, ast.ImportFrom) for a in node.names]
    assert all(name == alias for name, alias in aliases)  # ``from .m import name as name``: re-exported as itself
    for name, module in names.items():
        value = getattr(reconstruct, name)
        assert value is getattr(importlib.import_module(f"reconstruct.{module}"), name)
        assert value.__module__ == f"reconstruct.{module}", f"{name} is defined in {value.__module__}"
        assert not name.startswith("_")
    assert set(names) <= set(dir(reconstruct))
    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        reconstruct.nothing  # noqa: B018


def test_the_stub_imports_as_written():
    """The stub is valid Python whose imports give the same objects."""
    namespace = {}
    exec(compile(STUB.read_text(encoding="utf-8").replace("from .", "from reconstruct."), str(STUB), "exec"),
         namespace)
    assert all(namespace[n] is getattr(reconstruct, n) for n in reconstruct.__all__)


def test_import_loads_no_numerical_library():
    done = subprocess.run([sys.executable, "-c", "import sys, reconstruct; reconstruct.__all__; "
                           "print(sorted(m for m in ('numpy', 'scipy', 'shapely') if m in sys.modules))"],
                          capture_output=True, text=True, check=True, cwd=ROOT)
    assert done.stdout.strip() == "[]"


def test_one_version_and_an_spdx_licence():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    meta, setuptools = project["project"], project["tool"]["setuptools"]
    assert "version" not in meta and "version" in meta["dynamic"]
    assert setuptools["dynamic"]["version"] == {"attr": "reconstruct.__version__"}
    assert meta["license"] == "BSD-3-Clause"  # an SPDX expression, not a table
    assert any(re.fullmatch(r"setuptools>=(\d+)", r) and int(r.split(">=")[1]) >= 77
               for r in project["build-system"]["requires"])
    assert re.fullmatch(r"\d+\.\d+\.\d+", reconstruct.__version__)


def test_the_annotations_ship():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    assert set(project["tool"]["setuptools"]["package-data"]["reconstruct"]) == {"py.typed", "__init__.pyi"}
    assert (ROOT / "reconstruct" / "py.typed").is_file() and STUB.is_file()


# --- annotations and numpydoc ---------------------------------------------------------


def _section(doc, title):
    """The body of a numpydoc section, or None."""
    match = re.search(rf"^{title}\n-{{{len(title)}}}\n(.*?)(?=^\S[^\n]*\n-{{3,}}\n|\Z)", doc, re.S | re.M)
    return None if match is None else match.group(1)


def problems(fn, doc=None, titles=("Parameters",)):
    """What ``fn`` lacks: annotations of its arguments and return, a
    Parameters section (or another of ``titles``) naming every argument (in
    ``doc``, by default its own docstring), a Returns section if it returns
    something."""
    sig = inspect.signature(fn)
    params = [p for name, p in sig.parameters.items() if name not in ("self", "cls")]
    found = [f"{p.name} is not annotated" for p in params if p.annotation is inspect.Parameter.empty]
    if sig.return_annotation is inspect.Signature.empty:
        found.append("no return annotation")
    if doc is None:
        doc = inspect.getdoc(fn) or ""
    if params:
        section = next((s for s in (_section(doc, t) for t in titles) if s is not None), None)
        if section is None:
            found.append("no Parameters section")
        else:
            named = {n.strip().lstrip("*") for line in section.splitlines() if line and not line[0].isspace()
                     for n in line.split(":")[0].split(",")}
            found += [f"{p.name} is not in the Parameters section" for p in params if p.name not in named]
    returns = sig.return_annotation not in (None, "None", inspect.Signature.empty)
    if returns and fn.__name__ != "__init__" and _section(doc, "Returns") is None and _section(doc, "Yields") is None:
        found.append("no Returns section")
    return found


def _members(cls):
    """The public methods and properties a class defines, and its constructor."""
    for name, value in vars(cls).items():
        if name.startswith("_") and name != "__init__":
            continue
        if isinstance(value, property):
            yield name, value.fget, True
        elif isinstance(value, (classmethod, staticmethod)):
            yield name, value.__func__, False
        elif inspect.isfunction(value):
            yield name, value, False


def api_problems(value):
    """Every problem of a function, or of a class's constructor and public members."""
    if not inspect.isclass(value):
        return problems(value)
    found = []
    for name, fn, is_property in _members(value):
        if is_property:  # a property's docstring is one line, its type first
            if inspect.signature(fn).return_annotation is inspect.Signature.empty:
                found.append(f"{name}: no return annotation")
        elif name == "__init__":  # numpydoc: the constructor's parameters are in the class docstring
            titles = ("Parameters", "Attributes") if dataclasses.is_dataclass(value) else ("Parameters",)
            found += [f"__init__: {p}" for p in problems(fn, inspect.getdoc(value) or "", titles)]
        else:
            found += [f"{name}: {p}" for p in problems(fn)]
    return found


@pytest.mark.parametrize("module, name", [(f"reconstruct.{m}", n) for n, m in stub_names().items()])
def test_every_public_name_is_annotated_and_documented(module, name):
    assert api_problems(getattr(reconstruct, name)) == []


def module_functions():
    """Every function in a module's ``__all__`` that the module defines."""
    found = []
    for info in pkgutil.walk_packages(reconstruct.__path__, "reconstruct."):
        if info.name.endswith("__main__"):
            continue
        module = importlib.import_module(info.name)
        for name in getattr(module, "__all__", ()):
            value = getattr(module, name)
            if inspect.isfunction(value) and value.__module__ == info.name:
                found.append((info.name, name))
    return found


@pytest.mark.parametrize("module, name", module_functions())
def test_every_function_in_a_modules_all_is_annotated_and_documented(module, name):
    assert problems(getattr(importlib.import_module(module), name)) == []


def test_the_checks_see_what_is_missing():
    def bare(stack, levels=2):
        """One line."""

    def half(stack: int, *, levels: int = 2) -> int:
        """Some.

        Parameters
        ----------
        stack : int
        """

    assert problems(bare) == ["stack is not annotated", "levels is not annotated", "no return annotation",
                              "no Parameters section"]
    assert problems(half) == ["levels is not in the Parameters section", "no Returns section"]
