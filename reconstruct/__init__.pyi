"""The supported API: every name here, by the module that defines it.

This is the one list of the package root's names: type checkers read it,
and ``__init__.py`` reads the same lines as its lazy table and its
``__all__``, in this order.
"""

from .average import directed_hausdorff as directed_hausdorff
from .average import hausdorff as hausdorff
from .average import linked_average as linked_average
from .average import metric_average as metric_average
from .average import minkowski_average as minkowski_average
from .errors import EmptySetError as EmptySetError
from .errors import InputError as InputError
from .errors import MeshError as MeshError
from .errors import ReconstructError as ReconstructError
from .grid import Grid as Grid
from .interpolation import interpolate_sections as interpolate_sections
from .intervals import IntervalSet as IntervalSet
from .intervals import cancel as cancel
from .pipeline import Reconstruction as Reconstruction
from .pipeline import reconstruct as reconstruct
from .section import Section as Section
from .stack import SliceStack as SliceStack

__version__: str
__all__: list[str]
