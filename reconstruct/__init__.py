"""reconstruct: watertight 3D meshes from stacks of parallel cross-sections.

The object is a set-valued function of z. Its sections are averaged with
the metric average (Artstein; Dyn and Farkhi), spline subdivision refines
the stack along z, and the refined stack is meshed.
"""

import importlib

# Names are imported on first use, so that ``import reconstruct.cli`` (and
# ``reconstruct --help``) does not load numpy, scipy and manifold3d first.
_HOME = {
    "directed_hausdorff": "average", "hausdorff": "average", "metric_average": "average", "linked_average": "average",
    "minkowski_average": "average", "EmptySetError": "errors", "InputError": "errors", "MeshError": "errors",
    "ReconstructError": "errors", "Grid": "grid", "IntervalSet": "intervals", "cancel": "intervals",
    "interpolate_sections": "interpolation", "Section": "section", "SliceStack": "stack",
    "Reconstruction": "pipeline", "reconstruct": "pipeline",
}


def __getattr__(name):
    if name in _HOME:
        value = getattr(importlib.import_module(f".{_HOME[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_HOME))


__version__ = "0.1.0"

__all__ = [
    "IntervalSet",
    "Grid",
    "Section",
    "SliceStack",
    "reconstruct",
    "Reconstruction",
    "cancel",
    "interpolate_sections",
    "metric_average",
    "linked_average",
    "minkowski_average",
    "hausdorff",
    "directed_hausdorff",
    "ReconstructError",
    "InputError",
    "EmptySetError",
    "MeshError",
]
