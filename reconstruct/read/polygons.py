"""Polygon inputs rasterised: each structure on a grid of its own, at the
pixel size given, the file's, or the data's (:func:`default_pixel_size`)
coarsened until its job fits."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
import shapely

from .._tolerances import PIXEL_STEP_RTOL, RESOLVED_PART_PIXELS
from ..errors import InputError
from ..grid import Grid, storage_problem
from ..section import Section
from ..stack import SliceStack
from .base import Input, Outline, check_sections

if TYPE_CHECKING:
    from collections.abc import Callable, Sequence

    from ..records import RoiInfo

__all__ = ["polygons_input", "default_pixel_size", "point_spacing"]


def default_pixel_size(bounds: Sequence[float], point_spacing: float | None = None, *, finest: float = 400,
                       coarsest: float = 100) -> float:
    """The data's pixel size: half the contours' point spacing, at least
    1/``finest`` of the larger extent, rounded to the nearest 1, 2 or 5 x
    10^k, and at most 1/``coarsest`` of the extent rounded down to such a
    step.

    Contours drawn on an image have about one vertex per pixel or two, so
    detail finer than half their spacing is not in the data; a structure
    small against that spacing still gets ``coarsest`` pixels across, and
    densely sampled polygons (analytic shapes) get ``finest``.

    Parameters
    ----------
    bounds : (4,) float
        ``xmin, ymin, xmax, ymax`` of the sections.
    point_spacing : float, optional
        The typical distance between consecutive contour points (see
        :func:`point_spacing`); without it, 1/``finest`` of the extent.
    finest, coarsest : float, optional
        The pixel size is at least 1/``finest`` and at most 1/``coarsest``
        of the extent.

    Returns
    -------
    float

    Examples
    --------
    >>> default_pixel_size((0, 0, 100, 30))
    0.2
    >>> default_pixel_size((0, 0, 100, 30), point_spacing=2.1)
    1.0
    >>> default_pixel_size((0, 0, 10, 8), point_spacing=2.1)
    0.1
    """
    xmin, ymin, xmax, ymax = bounds
    extent = max(xmax - xmin, ymax - ymin)
    if not extent > 0:
        return 1.0
    if point_spacing is None or not point_spacing > 0:
        return _step_below(extent / finest)
    return min(_step_nearest(max(extent / finest, 0.5 * point_spacing)), _step_below(extent / coarsest))


def _step_below(size):
    """The largest of 1, 2, 5 x 10^k not above ``size``."""
    power = 10.0 ** math.floor(math.log10(size) + PIXEL_STEP_RTOL)
    for step in (5, 2, 1):
        if step * power <= size * (1 + PIXEL_STEP_RTOL):
            return step * power
    return power


def _step_nearest(size):
    """The 1, 2, 5 x 10^k nearest to ``size`` by ratio."""
    below = _step_below(size)
    above = _coarser(below)
    return above if above / size < size / below else below


def point_spacing(geoms: Sequence[shapely.Geometry]) -> float | None:
    """The median distance between consecutive vertices of the rings of
    ``geoms`` (Polygons or MultiPolygons), or None without a segment.

    Parameters
    ----------
    geoms : sequence of shapely Polygon or MultiPolygon

    Returns
    -------
    float or None

    Examples
    --------
    >>> import shapely
    >>> point_spacing([shapely.box(0, 0, 2, 1)])
    1.5
    """
    rings = shapely.get_rings(shapely.get_parts(np.asarray(geoms, dtype=object)))
    coords, index = shapely.get_coordinates(rings, return_index=True)
    same = index[1:] == index[:-1]
    if not same.any():
        return None
    lengths = np.hypot(*np.diff(coords, axis=0)[same].T)
    return float(np.median(lengths))


def _coarser(pixel_size):
    """The next of 1, 2, 5 x 10^k above ``pixel_size``."""
    power = 10.0 ** math.floor(math.log10(pixel_size) + PIXEL_STEP_RTOL)
    for step in (2, 5, 10):
        if step * power > pixel_size * (1 + PIXEL_STEP_RTOL):
            return step * power
    return 10 * power


def polygons_input(source: str, kind: str, structures: dict[str, list[tuple[float, shapely.Geometry]]], units: str,
                   metadata: dict, notes: list[str], names: list[str], catalogue: list[RoiInfo] | None = None, *,
                   pixel_size: float | None, grid: Grid | None, check_grid: Callable | None,
                   fits: Callable | None) -> Input:
    """Rasterise each structure's ``[(z, geometry), ...]`` on a grid of its own.

    Parameters
    ----------
    source : str
        The input as the user named it; every error starts with it.
    kind : str
        The reader's name, for the Input.
    structures : dict of str -> list of (float, shapely geometry)
        What a polygon reader found, by structure.
    units, metadata, notes, names, catalogue
        As the reader gives them (``notes`` is appended to).
    pixel_size : float or None
        The pixel size; None: the metadata's, else the data's
        (:func:`default_pixel_size`), coarsened until ``fits`` says yes.
    grid : Grid or None
        Rasterise on exactly this grid instead.
    check_grid, fits : callable or None
        As for :func:`reconstruct.read.read_input`.

    Returns
    -------
    Input
    """
    named = len(structures) > 1 or bool(catalogue)  # memory checks name the structure
    meant = metadata.get("pixel_size") if isinstance(metadata, dict) and grid is None and pixel_size is None else None
    if meant is not None:  # the pixel the file's polygons are meant for: as if it were given
        if isinstance(meant, bool) or not isinstance(meant, (int, float)) or not (math.isfinite(meant) and meant > 0):
            raise InputError(f"{source}: metadata.pixel_size must be a positive number, got {meant!r}")
        pixel_size = float(meant)
        notes.append(f"pixel size {pixel_size:g}, as the file's metadata.pixel_size says (set another with "
                     "--pixel-size)")
    default = grid is None and pixel_size is None
    if default:
        check_grid = None  # a default grid is coarsened until it fits instead
    outlines = {}
    stacks = {name: _rasterised(source, name, items, many=len(structures) > 1, named=named, pixel_size=pixel_size,
                                grid=grid, check_grid=check_grid, fits=fits, units=units, notes=notes,
                                outlines=outlines)
              for name, items in structures.items()}
    sizes = {name: float(max(st.grid.spacing)) for name, st in stacks.items()}
    return Input(stacks, units, str(source), kind, metadata, min(sizes.values(), default=None), default, notes, names,
                 sizes, catalogue or [], outlines)


def _rasterised(source, name, items, *, many, named, pixel_size, grid, check_grid, fits, units, notes, outlines):
    """One structure's stack, on ``grid`` or a grid of its own; its
    :class:`Outline` goes into ``outlines``."""
    where = f"{source}: {name}: " if many else f"{source}: "
    geoms = [g for _, g in items if not g.is_empty]
    if not geoms:
        raise InputError(f"{where}every section is empty; there is nothing to reconstruct")
    z = [zi for zi, _ in items]
    check_sections(where, z)
    outline = outlines[name] = Outline.of_geometries([geom for _, geom in items])
    g = grid if grid is not None else _own_grid(where, source, name, geoms, z, pixel_size, fits, units,
                                                notes, outline)
    _check_resolved(where, geoms, g, units, default=grid is None and pixel_size is None)
    problem = storage_problem(g, z)
    if problem:
        raise InputError(f"{where}{problem}")
    if check_grid is not None:
        check_grid(g, z, name if named else None, outline=outline)
    return SliceStack(z, [Section.from_geometry(geom, g) for _, geom in items])


def _check_resolved(where, geoms, grid, units, *, default):
    """Refuse a grid on which every part of the structure is under
    ``RESOLVED_PART_PIXELS`` pixels."""
    parts = shapely.get_parts(np.asarray(geoms, dtype=object))
    areas = shapely.area(parts)
    dy, dx = grid.spacing
    if areas.size and areas.max() >= RESOLVED_PART_PIXELS * dy * dx:
        return
    xmin, ymin, xmax, ymax = shapely.bounds(parts[int(np.argmax(areas))]) if areas.size else (0.0,) * 4
    largest = max(xmax - xmin, ymax - ymin)
    why = (" (the default, between 1/400 and 1/100 of the sections' extent and within the memory limit: their parts "
           "lie far apart for their size)" if default else "")
    raise InputError(f"{where}every part of its sections is under a pixel at pixel size {max(dy, dx):g}{why}; the "
                     f"largest is about {largest:.3g}{' ' + units if units else ''} across: give a finer --pixel-size")


def _own_grid(where, source, name, geoms, z, pixel_size, fits, units, notes, outline):
    """The grid of one structure, from its sections' bounds (not their
    union, which costs far more); errors start with ``where``. By default
    its pixel is the data's (:func:`default_pixel_size`)."""
    bounds = tuple(float(v) for v in shapely.total_bounds(geoms))
    default = default_pixel_size(bounds, point_spacing(geoms)) if pixel_size is None else None
    try:
        return _polygon_grid(source, name, bounds, default, z, pixel_size, fits, units, notes, outline)
    except InputError as exc:
        raise InputError(f"{where}{exc}", hint=exc.hint) from None


def _polygon_grid(source, name, bounds, default, z, pixel_size, fits, units, notes, outline):
    """The grid at ``pixel_size``, or at ``default`` coarsened until
    ``fits`` says yes (the coarsening is noted)."""
    if pixel_size is not None:
        size = float(pixel_size)
        if not (math.isfinite(size) and size > 0):
            raise InputError(f"{source}: pixel size must be a positive number, got {pixel_size!r}")
        return Grid.covering(bounds, size)
    size = first = default
    g = Grid.covering(bounds, size)
    problem = storage_problem(g, z)
    if problem:  # before the memory model, whose levels overflow on such grids
        raise InputError(problem)
    # Beyond twice the extent the grid is its margin only: what does not fit
    # then never will, and the caller's check says so.
    last = 2.0 * max(bounds[2] - bounds[0], bounds[3] - bounds[1], size)
    while fits is not None and not fits(g, z, outline) and size <= last:
        size = _coarser(size)
        g = Grid.covering(bounds, size)
    if size != first:
        notes.append(f"{name}: pixel size {size:g} {units}".rstrip() + f", the finest that fits the memory limit "
                     f"(the data's default {first:g} would not)")
    return g


