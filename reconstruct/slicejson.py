"""The project's slice JSON format: sections as polygons at z.

::

    {"units": "mm",
     "slices": [{"z": 0.0,
                 "polygons": [{"exterior": [[x, y], ...],
                               "holes": [[[x, y], ...], ...]}, ...]},
                ...],
     "metadata": {...}}

An empty ``polygons`` list is an empty section. The JSON Schema is
``docs/slice-json.schema.json``.
"""

from __future__ import annotations

import json
import math
from typing import TYPE_CHECKING

import numpy as np
import shapely

from ._tolerances import COORDINATE_LIMIT, RING_PLANARITY_RTOL
from .errors import InputError
from .section import valid_polygons

if TYPE_CHECKING:
    from collections.abc import Iterable, Sequence

    from .stack import SliceStack

__all__ = ["parse_slice_json", "stack_to_slice_json", "geometries_to_slice_json", "polygon_geometry", "check_z",
           "load_json", "finite_number"]


def _ring(points, where, z=None, booleans=True):
    """A ring's (n, 2) points from JSON coordinates ``[x, y]`` (or
    ``[x, y, z]``, whose z must be the section's ``z``); ``booleans``
    False where the document holds no ``true`` or ``false`` at all, which
    spares the search for them."""
    if booleans and isinstance(points, list) and any(
            isinstance(v, bool) for p in points if isinstance(p, list) for v in p):
        raise InputError(f"{where}: coordinates must be numbers, not true or false")
    try:
        arr = np.array(points, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        raise InputError(f"{where}: coordinates must be [x, y] number pairs") from None
    if arr.ndim != 2 or not 2 <= arr.shape[1] <= 3 or arr.shape[0] == 0:
        raise InputError(f"{where}: coordinates must be a list of [x, y] pairs")
    if not np.isfinite(arr).all():
        k = int(np.flatnonzero(~np.isfinite(arr).all(axis=1))[0])
        raise InputError(f"{where}: point {k} is {arr[k].tolist()}; coordinates must be finite")
    if np.abs(arr).max() > COORDINATE_LIMIT:
        k = int(np.flatnonzero(np.abs(arr).max(axis=1) > COORDINATE_LIMIT)[0])
        raise InputError(f"{where}: point {k} is {arr[k].tolist()}; {_BEYOND}")
    if arr.shape[1] == 3 and z is not None:
        extent = max(abs(z), float(np.ptp(arr[:, :2], axis=0).max()))
        off = np.flatnonzero(np.abs(arr[:, 2] - z) > RING_PLANARITY_RTOL * extent)
        if off.size:
            raise InputError(f"{where}: point {int(off[0])} has z = {float(arr[off[0], 2])!r}, off its section's "
                             f"z = {z!r}: a ring lies in its section's plane")
    arr = arr[:, :2]
    distinct = len({tuple(p) for p in arr.tolist()})
    if distinct < 3:
        raise InputError(f"{where}: a ring needs at least 3 distinct points, got {distinct}")
    return arr


def polygon_geometry(exterior: list, holes: list, where: str, *, repair: bool = False, notes: list[str] | None = None,
                     z: float | None = None, booleans: bool = True) -> shapely.Geometry:
    """A valid shapely polygon from rings, or a clear error (or a repair:
    the area the exterior encloses by the even-odd rule, less the areas
    its holes enclose, so that a hole outside its exterior removes
    nothing).

    Parameters
    ----------
    exterior : list of [x, y] (or [x, y, z])
        The outer ring's points as JSON gives them.
    holes : list of such lists
        The holes' rings.
    where : str
        Where the polygon is, for the errors (file, slice, polygon).
    repair : bool
        Repair an invalid polygon instead of refusing it.
    notes : list of str, optional
        Where a repair is noted.
    z : float, optional
        The section's z: a point's third coordinate must lie in its plane.
    booleans : bool
        False where the document holds no ``true`` or ``false`` at all,
        which spares the search for them.

    Returns
    -------
    shapely Polygon or MultiPolygon
        Valid.

    Examples
    --------
    >>> polygon_geometry([[0, 0], [1, 0], [1, 1], [0, 1]], [], "here").area
    1.0
    """
    shell = _ring(exterior, f"{where}, exterior", z, booleans)
    inner = [_ring(h, f"{where}, hole {k}", z, booleans) for k, h in enumerate(holes)]
    poly = shapely.Polygon(shell, inner)
    if not poly.is_valid:
        reason = shapely.is_valid_reason(poly)
        if not repair:
            raise InputError(f"{where}: invalid polygon ({reason}); fix it or repair it", hint="repair")
        poly = valid_polygons(shapely.Polygon(shell)).difference(
            shapely.union_all([valid_polygons(shapely.Polygon(h)) for h in inner]))
        poly = valid_polygons(poly)
        if notes is not None:
            notes.append(f"{where}: repaired an invalid polygon ({reason}): the area its exterior encloses "
                         "(even-odd), less its holes'")
    return poly


def check_z(zs: Sequence[float], where: str) -> None:
    """Strictly increasing z, or an error naming the section.

    Parameters
    ----------
    zs : sequence of float
        The sections' z, in the file's order.
    where : str
        The file, for the error.
    """
    for i in range(1, len(zs)):
        if zs[i] == zs[i - 1]:
            raise InputError(f"{where}: slice {i} (z = {zs[i]!r}) repeats the z of slice {i - 1}")
        if zs[i] < zs[i - 1]:
            raise InputError(f"{where}: slice {i} (z = {zs[i]!r}) is below slice {i - 1} (z = {zs[i - 1]!r}); "
                             "slices must be sorted by z")


def _number(value, where):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"{where}: z must be a number, got {json.dumps(value)[:40]}")
    try:
        value = float(value)
    except OverflowError:
        value = math.inf
    if not math.isfinite(value):
        raise InputError(f"{where}: z must be finite, got {value!r}")
    if abs(value) > COORDINATE_LIMIT:
        raise InputError(f"{where}: z = {value!r}; {_BEYOND}")
    return value


#: Why a coordinate past ``COORDINATE_LIMIT`` is refused.
_BEYOND = f"coordinates beyond {COORDINATE_LIMIT:.3g} are more than the 32-bit floats of every mesh format hold"


def load_json(text: str | bytes, where: str) -> object:
    """A JSON document, or an error naming ``where`` and the line and column.

    Parameters
    ----------
    text : str or bytes
    where : str
        The file, for the error.

    Returns
    -------
    object
        What ``json.loads`` gives.
    """
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"{where}: malformed JSON: {exc.msg} at line {exc.lineno}, column {exc.colno}") from None
    except RecursionError:
        raise InputError(f"{where}: JSON nested too deeply to read") from None
    except ValueError as exc:  # e.g. an integer of thousands of digits
        raise InputError(f"{where}: malformed JSON: {exc}") from None


def finite_number(value: object) -> bool:
    """Whether a JSON value is a finite number (a bool is not) that a
    32-bit float can hold.

    Parameters
    ----------
    value : object
        A value of a JSON document.

    Returns
    -------
    bool

    Examples
    --------
    >>> finite_number(2.5), finite_number(True), finite_number(1e39)
    (True, False, False)
    """
    return (not isinstance(value, bool) and isinstance(value, (int, float)) and math.isfinite(value)
            and abs(value) <= COORDINATE_LIMIT)


def parse_slice_json(text: str, source: str, *, repair: bool = False, notes: list[str] | None = None
                     ) -> tuple[str, dict, list[tuple[float, shapely.Geometry]]]:
    """Parse slice JSON text.

    Parameters
    ----------
    text : str
        The document.
    source : str
        The file, for the errors.
    repair : bool
        Repair invalid polygons instead of refusing them.
    notes : list of str, optional
        Where the repairs are noted.

    Returns
    -------
    units : str
    metadata : dict
    slices : list of (float, shapely geometry)
        ``(z, geometry)`` of every slice, z increasing.
    """
    doc = load_json(text, source)
    if not isinstance(doc, dict) or not isinstance(doc.get("slices"), list):
        raise InputError(f"{source}: expected an object with a 'slices' list")
    units = doc.get("units", "")
    if not isinstance(units, str):
        raise InputError(f"{source}: 'units' must be a string")
    metadata = doc.get("metadata", {})
    if not isinstance(metadata, dict):
        raise InputError(f"{source}: 'metadata' must be an object")
    _check_metadata(metadata, source)
    booleans = "true" in text or "false" in text
    out = [_slice(sl, f"{source}: slice {i}", repair, notes, booleans) for i, sl in enumerate(doc["slices"])]
    if not out:
        raise InputError(f"{source}: no slices")
    check_z([z for z, _ in out], source)
    return units, metadata, out


def _check_metadata(metadata, source):
    """The metadata fields this program reads, checked where they are read:
    ``pixel_size`` a positive number, ``truth`` an object whose ``shape``
    is a name and whose ``spacing`` is a positive number."""
    pixel = metadata.get("pixel_size")
    if pixel is not None and not (finite_number(pixel) and pixel > 0):
        raise InputError(f"{source}: metadata.pixel_size must be a positive number, got {json.dumps(pixel)[:40]}")
    truth = metadata.get("truth")
    if truth is None:
        return
    if not isinstance(truth, dict):
        raise InputError(f"{source}: metadata.truth must be an object such as {{\"shape\": \"shell\"}}")
    if "shape" in truth and not isinstance(truth["shape"], str):
        raise InputError(f"{source}: metadata.truth.shape must be a shape's name, got "
                         f"{json.dumps(truth['shape'])[:40]}")
    spacing = truth.get("spacing")
    if spacing is not None and not (finite_number(spacing) and spacing > 0):
        raise InputError(f"{source}: metadata.truth.spacing must be a positive number, got "
                         f"{json.dumps(spacing)[:40]}")


def _slice(sl, where, repair, notes, booleans):
    """``(z, geometry)`` of one slice object."""
    if not isinstance(sl, dict):
        raise InputError(f"{where} must be an object with 'z' and 'polygons'")
    if "z" not in sl:
        raise InputError(f"{where} has no z")
    z = _number(sl["z"], where)
    polys = sl.get("polygons", [])
    if not isinstance(polys, list):
        raise InputError(f"{where} (z = {z!r}): 'polygons' must be a list")
    geoms = []
    for k, p in enumerate(polys):
        at = f"{where} (z = {z!r}), polygon {k}"
        if not isinstance(p, dict) or "exterior" not in p:
            raise InputError(f"{at}: expected an object with an 'exterior' ring")
        holes = p.get("holes", [])
        if not isinstance(holes, list):
            raise InputError(f"{at}: 'holes' must be a list of rings")
        geoms.append(polygon_geometry(p["exterior"], holes, at, repair=repair, notes=notes, z=z, booleans=booleans))
    return z, shapely.union_all(geoms) if geoms else shapely.Polygon()


def _rings_of(geom):
    polys = []
    for poly in getattr(geom, "geoms", [geom]):
        if poly.is_empty:
            continue
        polys.append({"exterior": np.round(np.asarray(poly.exterior.coords), 12).tolist(),
                      "holes": [np.round(np.asarray(r.coords), 12).tolist() for r in poly.interiors]})
    return polys


def stack_to_slice_json(stack: SliceStack, *, units: str = "", metadata: dict | None = None) -> dict:
    """A stack of Sections as a slice JSON document.

    Parameters
    ----------
    stack : SliceStack
        Of Sections (None for a missing section, written empty).
    units : str
    metadata : dict, optional

    Returns
    -------
    dict
        The document, for ``json.dumps``.
    """
    slices = []
    for z, s in stack:
        geom = s.to_geometry() if s is not None else shapely.Polygon()
        slices.append({"z": float(z), "polygons": _rings_of(geom)})
    return {"units": units, "slices": slices, "metadata": dict(metadata or {})}


def geometries_to_slice_json(items: Iterable[tuple[float, shapely.Geometry]], *, units: str = "",
                             metadata: dict | None = None) -> dict:
    """Polygons at z as a slice JSON document.

    Parameters
    ----------
    items : iterable of (float, shapely geometry)
        ``(z, geometry)`` of every slice, z increasing.
    units : str
    metadata : dict, optional

    Returns
    -------
    dict
        The document, for ``json.dumps``.
    """
    return {"units": units, "slices": [{"z": float(z), "polygons": _rings_of(g)} for z, g in items],
            "metadata": dict(metadata or {})}
