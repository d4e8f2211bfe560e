"""reconstruct: watertight 3D meshes from stacks of parallel cross-sections.

The object is a set-valued function of z. Its sections are averaged with
the metric average (Artstein; Dyn and Farkhi), spline subdivision refines
the stack along z, and the refined stack is meshed.
"""

from .average import directed_hausdorff, hausdorff, metric_average, minkowski_average
from .errors import EmptySetError, InputError, MeshError, ReconstructError
from .grid import Grid
from .intervals import IntervalSet, cancel
from .interpolation import interpolate_sections
from .section import Section
from .stack import SliceStack
from .pipeline import Reconstruction, reconstruct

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
    "minkowski_average",
    "hausdorff",
    "directed_hausdorff",
    "ReconstructError",
    "InputError",
    "EmptySetError",
    "MeshError",
]
