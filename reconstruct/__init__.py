"""reconstruct: watertight 3D meshes from stacks of parallel cross-sections.

The object is a set-valued function of z. Its sections are averaged with
the metric average (Artstein; Dyn and Farkhi), spline subdivision refines
the stack along z, and the refined stack is meshed.

The names of ``reconstruct.__all__`` are the supported API, listed once,
by their modules, in ``__init__.pyi``.
"""

import ast
import importlib
import os

__version__ = "0.1.0"


def _public_names():
    """``{name: module}`` of ``__init__.pyi``'s imports, in its order."""
    with open(os.path.join(os.path.dirname(__file__), "__init__.pyi"), encoding="utf-8") as stub:
        tree = ast.parse(stub.read())
    return {alias.asname or alias.name: node.module for node in tree.body
            if isinstance(node, ast.ImportFrom) and node.level == 1 for alias in node.names}


# Names are imported on first use, so that ``import reconstruct.cli`` (and
# ``reconstruct --help``) does not load numpy, scipy and manifold3d first.
_HOME = _public_names()

__all__ = list(_HOME)


def __getattr__(name):
    if name in _HOME:
        value = getattr(importlib.import_module(f".{_HOME[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_HOME))
