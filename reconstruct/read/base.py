"""What every reader returns (:class:`Input`) and the outline of a
structure's sections that the memory model counts (:class:`Outline`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
import shapely

from .._average2d import boundary_pixels
from ..errors import InputError

if TYPE_CHECKING:
    import pathlib
    from collections.abc import Sequence

__all__ = ["Input", "Outline", "BOUNDARY_PIXELS_PER_LENGTH", "check_sections", "read_text", "reason"]


@dataclass
class Input:
    """What a reader found.

    Attributes
    ----------
    stacks : dict of str -> SliceStack
        One stack per structure (one, unless the input holds several labels
        or ROIs; none for an RTSTRUCT none of whose ROIs can be meshed).
    units : str
    source : str
        The path as given.
    kind : str
        The reader used.
    metadata : dict
        The file's metadata (slice JSON), e.g. the analytic truth.
    pixel_size : float or None
        The pixel size polygons were rasterised at (None for masks).
    pixel_size_default : bool
        Whether that pixel size was derived from the data.
    notes : list of str
        Things the reader did that the user should know (repairs, choices).
    names : list of str
        Every structure in the file (ROIs or labels), picked or not.
    pixel_sizes : dict of str -> float
        The pixel size of each structure's grid (polygon inputs).
    rois : list of RoiInfo
        For an RTSTRUCT, every ROI: ``name``, ``number``, ``type`` (its
        interpreted type), ``contours``, ``skipped`` (counts of contours
        that are not closed planar, by type), ``sections``, ``z_range``,
        ``meshable`` and, if not, the ``reason``. For a series, every
        traced object likewise (``contours``: its traces; ``skipped``:
        those that are open or have fewer than 3 points, by why).
    outlines : dict of str -> Outline
        How much surface each structure's sections make, for polygon
        inputs (measured on the polygons, before they are rasterised);
        :meth:`Outline.of_stack` measures a stack of masks.
    cavalieri : dict of str -> float
        For a series, each object's volume as Reconstruct reports it: its
        traces' areas (less its holes') times their sections' thicknesses.
    """

    stacks: dict
    units: str
    source: str
    kind: str
    metadata: dict = field(default_factory=dict)
    pixel_size: float = None
    pixel_size_default: bool = False
    notes: list = field(default_factory=list)
    names: list = field(default_factory=list)
    pixel_sizes: dict = field(default_factory=dict)
    rois: list = field(default_factory=list)
    outlines: dict = field(default_factory=dict)
    cavalieri: dict = field(default_factory=dict)


class Outline(NamedTuple):
    """How much surface a structure's sections make, whatever the pixel:
    what the memory model (:func:`reconstruct.jobs.memory_need`) counts
    the mesh's faces by.

    Attributes
    ----------
    boundary : float
        Over every gap between consecutive sections, the longer of their
        boundaries' lengths, and the first and the last section's, summed:
        every refined layer of a gap makes about this length's worth of
        faces per pixel (a part that ends within the gap closes there),
        and an end closes up to a gap beyond its section.
    change : float
        The areas by which consecutive sections differ, summed, and the
        first and the last section's areas (the caps).

    Examples
    --------
    >>> from shapely.geometry import box
    >>> Outline.of_geometries([box(0, 0, 2, 2), box(0, 0, 2, 1)])
    Outline(boundary=22.0, change=8.0)
    """

    boundary: float
    change: float

    @classmethod
    def of_geometries(cls, geometries):
        """Of sections given as shapely geometries (empty ones included),
        in z order."""
        g = np.asarray(geometries, dtype=object)
        lengths, areas = shapely.length(g), shapely.area(g)
        try:
            changed = shapely.area(shapely.symmetric_difference(g[:-1], g[1:]))
        except shapely.errors.GEOSException:  # an overlay GEOS cannot make: the most the change can be
            changed = areas[:-1] + areas[1:]
        return cls(_boundary(lengths), float(changed.sum() + areas[0] + areas[-1]))

    @classmethod
    def of_stack(cls, stack):
        """Of a SliceStack of Sections, from their pixels: a boundary pixel
        (one with a 4-neighbour outside) counts for
        ``1 / BOUNDARY_PIXELS_PER_LENGTH`` pixels of length."""
        pixel = stack.grid.pixel_side
        lengths, areas, changed, last = [], [], 0, None
        for s in stack.sections:
            m = s.mask
            lengths.append(boundary_pixels(m)[0].size)
            areas.append(np.count_nonzero(m))
            if last is not None:
                changed += np.count_nonzero(m != last)
            last = m
        lengths = np.asarray(lengths, float) * (pixel / BOUNDARY_PIXELS_PER_LENGTH)
        return cls(_boundary(lengths), float((changed + areas[0] + areas[-1]) * pixel * pixel))


def _boundary(lengths):
    """:attr:`Outline.boundary` of the sections' boundary lengths."""
    return float(np.maximum(lengths[:-1], lengths[1:]).sum() + lengths[0] + lengths[-1])


#: Boundary pixels (with a 4-neighbour outside) per pixel of a boundary's
#: length: 1 along the grid's axes, 1/sqrt(2) on its diagonals, and
#: somewhat under 0.9 on the shared plan's ROIs and the shell.
BOUNDARY_PIXELS_PER_LENGTH = 0.85


def read_text(p: pathlib.Path, source: str) -> str:
    """The text of a UTF-8 file; errors start with ``source``.

    Parameters
    ----------
    p : pathlib.Path
    source : str
        The file as the user named it.

    Returns
    -------
    str
    """
    try:
        return p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{source}: cannot read the file ({reason(exc)})") from None


def reason(exc: BaseException) -> str:
    """What an OSError (or any exception) says, without its errno and path.

    Parameters
    ----------
    exc : BaseException

    Returns
    -------
    str

    Examples
    --------
    >>> reason(FileNotFoundError(2, "No such file or directory", "plan.dcm"))
    'No such file or directory'
    """
    return getattr(exc, "strerror", None) or str(exc)


def check_sections(where: str, z: Sequence[float]) -> None:
    """Refuse a structure of one section: one plane has no thickness, in
    every format alike.

    Parameters
    ----------
    where : str
        The start of the message (the file and the structure, and ": ").
    z : sequence of float
        The structure's section positions, at least one.
    """
    if len(z) < 2:
        raise InputError(f"{where}one section only (z = {float(z[0]):g}): a single section has no thickness; a "
                         "solid needs two sections or more")
