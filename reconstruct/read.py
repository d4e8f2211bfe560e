"""Readers: slice files in, SliceStacks out.

One reader per format, chosen by suffix (or, for folders, by content):

* slice JSON (``.json``), the project's own format (:mod:`reconstruct.slicejson`);
* GeoJSON (``.geojson``): Polygon/MultiPolygon features with a numeric ``z``
  property; features with the same z form one section;
* mask images: a folder of PNG or TIFF files (natural sort order, nonzero is
  inside) with a ``slices.json`` manifest beside them or spacing options; a
  multi-page TIFF; a ``.npy`` / ``.npz`` ``(Z, Y, X)`` array. Integer images
  with more than one nonzero value are label images: every label is a stack
  of its own (``label=N`` picks one);
* DICOM RTSTRUCT (``.dcm``): one structure (``roi=NAME``); contours grouped
  by z, nested contours combined by the even-odd rule; patient millimetres.

Every error names the file and the problem (and, for a section, its index
and z). Inputs are only read.
"""

import json
import logging
import math
import pathlib
import re
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
import shapely

from ._average2d import boundary_pixels
from ._tolerances import CONTOUR_PLANARITY, PIXEL_STEP_RTOL
from .errors import InputError, one_line
from .grid import Grid
from .records import GridInfo, InputInfo, RoiInfo, SectionInfo, Spacing, StructureInfo
from .section import Section, topology
from .slicejson import check_z, finite_number, load_json, parse_slice_json, polygon_geometry
from .stack import SliceStack

__all__ = ["Input", "Outline", "read_input", "default_pixel_size", "point_spacing", "summary", "describe"]

IMAGE_SUFFIXES = (".png", ".tif", ".tiff")
#: Labels of a label image read at once, each a mask volume of the image's
#: size (``--label`` picks one of more).
MAX_LABELS = 1000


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
        ``meshable`` and, if not, the ``reason``.
    outlines : dict of str -> Outline
        How much surface each structure's sections make, for polygon
        inputs (measured on the polygons, before they are rasterised);
        :meth:`Outline.of_stack` measures a stack of masks.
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


def read_input(path, *, pixel_size=None, grid=None, z_spacing=None, pixel_spacing=None, label=None, roi=None,
               repair=False, check_grid=None, fits=None):
    """Read slices from a file or folder.

    Parameters
    ----------
    path : str or path-like
    pixel_size : float, optional
        Pixel size for polygon inputs. By default each structure gets
        the one a slice JSON's ``metadata.pixel_size`` names, else its
        data's (:func:`default_pixel_size`: half its contours' point
        spacing, within 1/400 to 1/100 of its larger extent, rounded down
        to 1, 2 or 5 times a power of ten), and coarser such steps while
        ``fits`` says no (each choice is in ``notes``).
    grid : Grid, optional
        Rasterise polygon inputs on exactly this grid instead.
    z_spacing, pixel_spacing : float, optional
        Section spacing and pixel size for masks without a manifest.
    label : int, optional
        Pick one label of a label image.
    roi : str or list of str, optional
        The structures of an RTSTRUCT to read; by default every ROI that
        has closed planar contours in two planes or more (the others are
        listed in ``rois`` and ``notes``).
    repair : bool, optional
        Repair self-intersecting rings with shapely's ``make_valid`` (and
        say so in ``notes``) instead of refusing them.
    check_grid : callable, optional
        ``check_grid(grid, z, name, given=False, outline=None)`` (``z``: the
        structure's section positions; ``outline``: its :class:`Outline`),
        called before polygons are rasterised at a pixel size the caller
        set, and before mask images are decoded (with the size their
        headers give, and no outline), to refuse grids too large for memory
        by raising; ``name`` is the structure's where the input holds
        several or names them (an RTSTRUCT's ROI), else None; ``given`` is
        True for a mask image, whose pixels no option changes.
    fits : callable, optional
        ``fits(grid, z, outline) -> bool``: whether a default grid may be
        used; a coarser pixel is tried until it does.

    Returns
    -------
    Input
    """
    try:
        return _read_any(path, pixel_size, grid, z_spacing, pixel_spacing, label, roi, repair, check_grid, fits)
    except InputError as exc:
        if str(exc).startswith(str(path)):
            raise
        raise InputError(f"{path}: {exc}", hint=exc.hint) from None  # every message names the file


def _read_any(path, pixel_size, grid, z_spacing, pixel_spacing, label, roi, repair, check_grid, fits):
    p = pathlib.Path(path)
    if not p.exists():
        raise InputError(f"{path}: no such file or folder")
    if p.is_dir():
        return _read_mask_folder(p, path, z_spacing, pixel_spacing, label, check_grid)
    suffix = p.suffix.lower()
    polygon_opts = dict(pixel_size=pixel_size, grid=grid, check_grid=check_grid, fits=fits)
    if suffix == ".json":
        return _polygons_input(path, "slice JSON", *_slice_json(p, path, repair), **polygon_opts)
    if suffix == ".geojson":
        return _polygons_input(path, "GeoJSON", *_geojson(p, path, repair), **polygon_opts)
    if suffix in (".tif", ".tiff"):
        return _read_multipage_tiff(p, path, z_spacing, pixel_spacing, label, check_grid)
    if suffix in (".npy", ".npz"):
        return _read_array(p, path, z_spacing, pixel_spacing, label, check_grid)
    if suffix in (".dcm", ".dicom"):
        return _polygons_input(path, "RTSTRUCT", *_rtstruct(p, path, roi), **polygon_opts)
    raise InputError(f"{path}: unknown input format {suffix!r} (expected .json, .geojson, a mask folder, "
                     ".tif, .npy, .npz or a DICOM RTSTRUCT .dcm)")


def _read_text(p, source):
    try:
        return p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{source}: cannot read the file ({_reason(exc)})") from None


def _reason(exc):
    return getattr(exc, "strerror", None) or str(exc)


# --- polygon inputs --------------------------------------------------------------


def _slice_json(p, source, repair):
    notes = []
    units, metadata, items = parse_slice_json(_read_text(p, source), source, repair=repair, notes=notes)
    return {pathlib.Path(source).stem: items}, units, metadata, notes, []


def _geojson(p, source, repair):
    notes = []
    doc = load_json(_read_text(p, source), source)
    if not isinstance(doc, dict) or doc.get("type") != "FeatureCollection" or not isinstance(doc.get("features"), list):
        raise InputError(f"{source}: expected a GeoJSON FeatureCollection")
    by_z = {}
    for i, feat in enumerate(doc["features"]):
        z, geoms = _feature(feat, f"{source}: feature {i}", repair, notes)
        by_z.setdefault(z, []).extend(geoms)
    if not by_z:
        raise InputError(f"{source}: no features")
    items = [(z, shapely.union_all(by_z[z])) for z in sorted(by_z)]
    return {pathlib.Path(source).stem: items}, doc.get("units", ""), {}, notes, []


def _feature(feat, where, repair, notes):
    """``(z, [polygon, ...])`` of one GeoJSON feature."""
    if not isinstance(feat, dict):
        raise InputError(f"{where}: not a GeoJSON feature")
    properties = feat.get("properties") or {}
    if not isinstance(properties, dict):
        raise InputError(f"{where}: 'properties' must be an object")
    z = properties.get("z")
    if not finite_number(z):
        raise InputError(f"{where}: needs a numeric, finite 'z' property, got {json.dumps(z)}")
    where = f"{where} (z = {float(z)!r})"
    geom = feat.get("geometry") or {}
    if not isinstance(geom, dict):
        raise InputError(f"{where}: 'geometry' must be an object")
    kind, coords = geom.get("type"), geom.get("coordinates")
    if kind not in ("Polygon", "MultiPolygon"):
        raise InputError(f"{where}: geometry must be a Polygon or MultiPolygon, got {kind!r}")
    return float(z), _polygons_of([coords] if kind == "Polygon" else coords, where, repair, notes)


def _polygons_of(polys, where, repair, notes):
    """Polygons from GeoJSON coordinates (a list of ring lists)."""
    if not isinstance(polys, list):
        raise InputError(f"{where}: malformed coordinates")
    geoms = []
    for k, rings in enumerate(polys):
        if not isinstance(rings, list) or not rings:
            raise InputError(f"{where}, polygon {k}: malformed coordinates")
        geoms.append(polygon_geometry(rings[0], rings[1:], f"{where}, polygon {k}", repair=repair, notes=notes))
    return geoms


def _rtstruct(p, source, roi):
    notes = []
    ds = _dicom_dataset(p, source, notes)
    try:
        catalogue, contours = _rtstruct_catalogue(ds, source)
    except InputError:
        raise
    except (AttributeError, TypeError, ValueError, KeyError) as exc:
        raise InputError(f"{source}: malformed RTSTRUCT ({one_line(exc)})") from None
    if not catalogue:
        raise InputError(f"{source}: the RTSTRUCT has no structures")
    by_name = {r.name: r for r in catalogue}
    picked = _picked_rois(source, catalogue, by_name, roi)
    notes.extend(_roi_notes(catalogue, listed=roi is None))
    structures = {name: _roi_sections(source, name, contours[by_name[name].number]) for name in picked}
    metadata = {"roi": picked[0]} if len(picked) == 1 else {}
    return structures, "mm", metadata, notes, [r.name for r in catalogue], catalogue


def _dicom_dataset(p, source, notes):
    """The RTSTRUCT data set of a DICOM file."""
    import pydicom
    from pydicom.errors import InvalidDicomError

    try:
        try:
            ds = pydicom.dcmread(str(p))
        except InvalidDicomError:
            # Older systems write the data set without the preamble and file
            # meta header; pydicom reads those when forced.
            ds = pydicom.dcmread(str(p), force=True)
            notes.append("the file has no DICOM file meta header; read as a bare data set")
        modality = getattr(ds, "Modality", None)
    except Exception as exc:  # pydicom raises many kinds
        raise InputError(f"{source}: not a readable DICOM file ({one_line(exc)})") from None
    if modality != "RTSTRUCT":
        raise InputError(f"{source}: DICOM modality is {modality or 'missing'!r}, not RTSTRUCT")
    return ds


def _roi_notes(catalogue, *, listed):
    """What the reader skipped: contours that are not areas, and (for
    every ROI ``listed``) the ROIs that cannot be meshed."""
    for r in catalogue:
        if r.skipped and r.meshable:
            kinds = ", ".join(f"{n} {t} contour(s)" for t, n in r.skipped.items())
            yield f"ROI {r.name!r}: skipped {kinds} (only CLOSED_PLANAR contours are areas)"
        if listed and not r.meshable:
            yield f"ROI {r.name!r} is not meshed: {r.reason}"


def _picked_rois(source, catalogue, by_name, roi):
    """The ROI names to read: ``roi`` (checked), or every meshable one (maybe none)."""
    if roi is None:
        return [r.name for r in catalogue if r.meshable]
    picked = [roi] if isinstance(roi, str) else list(dict.fromkeys(roi))
    for name in picked:
        if name not in by_name:
            raise InputError(f"{source}: no ROI named {name!r} (ROIs: {', '.join(by_name)})")
        if not by_name[name].meshable:
            raise InputError(f"{source}: ROI {name!r} cannot be meshed: {by_name[name].reason}")
    return picked


def _roi_sections(source, name, contours):
    """``[(z, geometry)]`` of one ROI's contours, grouped by z."""
    by_z = {}
    for k, z, data in contours:
        where = f"{source}: ROI {name!r}, contour {k}"
        if np.ptp(data[:, 2]) > CONTOUR_PLANARITY:
            raise InputError(f"{where}: the contour is not planar in z")
        by_z.setdefault(z, []).append(polygon_geometry(data[:, :2], [], f"{where} (z = {z!r})"))
    items = []
    for z in sorted(by_z):
        geom = shapely.Polygon()
        for ring in by_z[z]:  # even-odd: a contour inside another is a hole
            geom = geom.symmetric_difference(ring)
        items.append((z, geom))
    return items


#: (3006,0050) Contour Data.
_CONTOUR_DATA = 0x30060050


def _contour_points(c, where):
    try:
        raw = c.get_item(_CONTOUR_DATA)
        value = getattr(raw, "value", None)
        if isinstance(value, (bytes, bytearray)):
            # The decimal strings as stored, parsed by numpy in one pass,
            # not converted one number at a time as pydicom's value is.
            data = np.array(bytes(value).replace(b"\\", b" ").split(), dtype=np.float64).reshape(-1, 3)
        else:
            data = np.asarray(c.ContourData, dtype=np.float64).reshape(-1, 3)
    except (AttributeError, TypeError, ValueError, KeyError):
        raise InputError(f"{where}: ContourData must be x, y, z triples") from None
    if not np.isfinite(data).all():
        raise InputError(f"{where}: coordinates must be finite")
    return data


def _rtstruct_catalogue(ds, source):
    """Every ROI of the structure set, meshable or not (a list of
    RoiInfo), and each ROI number's non-empty closed planar contours as
    (index in its sequence, z, (n, 3) points), each contour's points read
    once."""
    kinds = {_integer(o, "ReferencedROINumber", f"{source}: RTROIObservationsSequence item {k}"):
             str(getattr(o, "RTROIInterpretedType", "") or "")
             for k, o in enumerate(getattr(ds, "RTROIObservationsSequence", []))}
    names = {}
    for k, r in enumerate(getattr(ds, "StructureSetROISequence", [])):
        where = f"{source}: StructureSetROISequence item {k}"
        number = _integer(r, "ROINumber", where)
        if not str(getattr(r, "ROIName", "") or "").strip():
            raise InputError(f"{where} (ROI number {number}): ROIName is missing")
        names[number] = str(r.ROIName)
    contours, skipped, counts = _scan_contours(ds, names, source)
    catalogue = []
    for number, name in names.items():
        z = sorted({zk for _, zk, _ in contours[number]})
        reason = _unmeshable(counts.get(number, 0), z, skipped.get(number, {}))
        catalogue.append(RoiInfo(name, number, kinds.get(number, ""), counts.get(number, 0), skipped.get(number, {}),
                                 len(z), [z[0], z[-1]] if z else None, not reason, reason))
    return catalogue, contours


def _scan_contours(ds, names, source):
    """Each ROI number's closed planar contours, the other contours it
    has counted by type, and its count of contours of any type."""
    contours, skipped, counts = {n: [] for n in names}, {}, {}
    for i, rc in enumerate(getattr(ds, "ROIContourSequence", [])):
        number = _integer(rc, "ReferencedROINumber", f"{source}: ROIContourSequence item {i}")
        for k, c in enumerate(getattr(rc, "ContourSequence", None) or []):
            counts[number] = counts.get(number, 0) + 1
            kind = str(getattr(c, "ContourGeometricType", "CLOSED_PLANAR") or "CLOSED_PLANAR").upper()
            if kind != "CLOSED_PLANAR":
                skipped.setdefault(number, {}).setdefault(kind, 0)
                skipped[number][kind] += 1
                continue
            data = _contour_points(c, f"{source}: ROI {names.get(number, number)!r}, contour {k}")
            if len(data):
                contours.setdefault(number, []).append((k, round(float(data[0, 2]), 4), data))
    return contours, skipped, counts


def _integer(item, keyword, where):
    """The integer attribute ``keyword`` of a DICOM item; errors start with ``where``."""
    value = getattr(item, keyword, None)
    if value is None or str(value).strip() == "":
        raise InputError(f"{where}: {keyword} is missing")
    try:
        return int(value)
    except (TypeError, ValueError):
        raise InputError(f"{where}: {keyword} must be an integer, got {str(value)[:40]!r}") from None


def _unmeshable(count, z, skipped):
    """Why an ROI with ``count`` contours, closed planar ones at ``z``, cannot be meshed ("" if it can)."""
    if not count:
        return "no contours"
    if not z:
        return "no closed planar contours (" + ", ".join(skipped) + " only)"
    if len(z) < 2:
        return f"contours in one plane only (z = {z[0]:g}): a single section has no thickness"
    return ""


def default_pixel_size(bounds, point_spacing=None, *, finest=400, coarsest=100):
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


def point_spacing(geoms):
    """The median distance between consecutive vertices of the rings of
    ``geoms`` (Polygons or MultiPolygons), or None without a segment.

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


def _polygons_input(source, kind, structures, units, metadata, notes, names, catalogue=None, *, pixel_size, grid,
                    check_grid, fits):
    """Rasterise each structure's ``[(z, geometry), ...]`` on a grid of its own."""
    named = len(structures) > 1 or bool(catalogue)  # memory checks name the structure
    if grid is None and pixel_size is None:
        check_grid = None  # a default grid is coarsened until it fits instead
    meant = metadata.get("pixel_size") if isinstance(metadata, dict) and grid is None and pixel_size is None else None
    if meant is not None:
        if isinstance(meant, bool) or not isinstance(meant, (int, float)) or not (math.isfinite(meant) and meant > 0):
            raise InputError(f"{source}: metadata.pixel_size must be a positive number, got {meant!r}")
        meant = float(meant)
    outlines = {}
    stacks = {name: _rasterised(source, name, items, many=len(structures) > 1, named=named, pixel_size=pixel_size,
                                grid=grid, check_grid=check_grid, fits=fits, units=units, notes=notes, meant=meant,
                                outlines=outlines)
              for name, items in structures.items()}
    sizes = {name: float(max(st.grid.spacing)) for name, st in stacks.items()}
    return Input(stacks, units, str(source), kind, metadata, min(sizes.values(), default=None),
                 grid is None and pixel_size is None, notes, names, sizes, catalogue or [], outlines)


def _rasterised(source, name, items, *, many, named, pixel_size, grid, check_grid, fits, units, notes, meant,
                outlines):
    """One structure's stack, on ``grid`` or a grid of its own; its
    :class:`Outline` goes into ``outlines``."""
    where = f"{source}: {name}: " if many else f"{source}: "
    geoms = [g for _, g in items if not g.is_empty]
    if not geoms:
        raise InputError(f"{where}every section is empty; there is nothing to reconstruct")
    z = [zi for zi, _ in items]
    outline = outlines[name] = Outline.of_geometries([geom for _, geom in items])
    g = grid if grid is not None else _own_grid(where, source, name, geoms, z, pixel_size, fits, units,
                                                notes, meant, outline)
    if check_grid is not None:
        check_grid(g, z, name if named else None, outline=outline)
    return SliceStack(z, [Section.from_geometry(geom, g) for _, geom in items])


def _own_grid(where, source, name, geoms, z, pixel_size, fits, units, notes, meant, outline):
    """The grid of one structure, from its sections' bounds (not their
    union, which costs far more); errors start with ``where``. By
    default its pixel is the one the file says its polygons are meant for
    (``meant``), else the data's (:func:`default_pixel_size`)."""
    bounds = tuple(float(v) for v in shapely.total_bounds(geoms))
    if pixel_size is None and meant is None:
        meant = default_pixel_size(bounds, point_spacing(geoms))
    try:
        return _polygon_grid(source, name, bounds, meant, z, pixel_size, fits, units, notes, outline)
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


# --- masks ------------------------------------------------------------------------


def _natural_key(name):
    return [int(t) if t.isdigit() else t.lower() for t in re.split(r"(\d+)", name)]


def _image(path, source):
    import imageio.v3 as iio

    try:
        img = np.asarray(iio.imread(path))
    except Exception as exc:
        raise InputError(f"{source}: cannot read the image ({exc})") from None
    if img.ndim == 3 and img.shape[-1] in (3, 4):
        rgb = img[..., :3]
        if not (np.array_equal(rgb[..., 0], rgb[..., 1]) and np.array_equal(rgb[..., 1], rgb[..., 2])):
            raise InputError(f"{source}: a colour image is not a mask (the channels differ)")
        img = rgb[..., 0]
    if img.ndim != 2:
        raise InputError(f"{source}: expected a 2D image, got shape {img.shape}")
    return img


def _masks_from_array(volume, source, label):
    """(Z, Y, X) array -> {name: bool volume}, the labels found."""
    vol = np.asarray(volume)
    if vol.dtype == bool:
        return {"mask": vol}, []
    if vol.dtype.kind == "f":
        values = np.unique(vol)
        if not (values.size <= 2 and np.all(np.isin(values, [0.0, values.max()]))) or not np.isfinite(values).all():
            raise InputError(f"{source}: a floating-point image with values other than 0 and one level is not a mask")
        return {"mask": vol != 0}, []
    if vol.dtype.kind not in "iu":
        raise InputError(f"{source}: image values of type {vol.dtype} are not a mask")
    return _label_masks(vol, source, label)


def _label_masks(vol, source, label):
    labels = [int(v) for v in np.unique(vol) if v != 0]
    if label is not None:
        if label not in labels:
            shown = ", ".join(map(str, labels[:20])) + (f", ... ({len(labels)} in all)" if len(labels) > 20 else "")
            raise InputError(f"{source}: no label {label} (labels: {shown or 'none'})")
        return {f"label-{label}": vol == label}, labels
    if len(labels) > MAX_LABELS:
        raise InputError(f"{source}: {len(labels)} labels, more than the {MAX_LABELS} read at once (one mask "
                         f"volume each); pick one with --label (labels from {labels[0]} to {labels[-1]})")
    if len(labels) <= 1:
        return {"mask": vol != 0}, labels
    return {f"label-{v}": vol == v for v in labels}, labels


def _mask_input(volume, source, kind, z, spacing, origin, units, label, notes):
    masks, labels = _masks_from_array(volume, source, label)
    grid = Grid(volume.shape[1:], spacing, origin)
    stacks = {}
    for name, vol in masks.items():
        stack = SliceStack(z, [Section(vol[i], grid) for i in range(vol.shape[0])])
        if not stack.runs():
            raise InputError(f"{source}: every section is empty; there is nothing to reconstruct")
        stacks[name] = stack
    names = [f"label-{v}" for v in labels] if len(labels) > 1 else []
    return Input(stacks, units, str(source), kind, {}, None, False, notes, names)


def _spacing_options(source, z_spacing, pixel_spacing, count):
    if z_spacing is None or pixel_spacing is None:
        raise InputError(f"{source}: no slices.json manifest; the section spacing and pixel size are needed",
                         hint="spacing")
    if not (z_spacing > 0 and pixel_spacing > 0):
        raise InputError(f"{source}: the section spacing and pixel size must be positive", hint="spacing")
    return np.arange(count) * float(z_spacing), (float(pixel_spacing),) * 2, (0.0, 0.0), ""


def _manifest(folder, source, files):
    path = folder / "slices.json"
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: cannot read the manifest ({_reason(exc)})") from None
    doc = load_json(text, path)
    if not isinstance(doc, dict):
        raise InputError(f"{path}: expected an object")
    spacing = doc.get("pixel_spacing")
    if finite_number(spacing):
        spacing = (spacing, spacing)
    spacing = _pair(spacing)
    if spacing is None or not all(v > 0 for v in spacing):
        raise InputError(f"{path}: 'pixel_spacing' must be a positive number or [dy, dx]")
    origin = _pair(doc.get("origin", [0.0, 0.0]))
    if origin is None:
        raise InputError(f"{path}: 'origin' must be [y0, x0]")
    order, zs = _manifest_entries(doc, files, path)
    check_z(zs, str(path))
    return order, np.array(zs), spacing, origin, str(doc.get("units", ""))


def _pair(value):
    """Two finite floats, or None."""
    try:
        pair = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        return None
    return pair if len(pair) == 2 and all(math.isfinite(v) for v in pair) else None


def _z_entries(z, files, path):
    """Manifest entries for a bare list of z, one per image in name order."""
    if not isinstance(z, list) or len(z) != len(files):
        raise InputError(f"{path}: 'z' has {len(z) if isinstance(z, list) else 'no list of'} values for "
                         f"{len(files)} images")
    return [{"file": f.name, "z": v} for f, v in zip(files, z)]


def _manifest_entries(doc, files, path):
    """The images in the manifest's order, and their z."""
    entries = doc.get("files")
    if entries is None and "z" in doc:
        entries = _z_entries(doc["z"], files, path)
    if not isinstance(entries, list):
        raise InputError(f"{path}: needs 'files' ([{{'file': name, 'z': z}}, ...]) or 'z'")
    if not entries:
        raise InputError(f"{path}: the manifest lists no images")
    by_name = {f.name: f for f in files}
    pairs = [_entry(i, e, by_name, path) for i, e in enumerate(entries)]
    return [f for f, _ in pairs], [z for _, z in pairs]


def _entry(i, e, by_name, path):
    """The image and z of manifest entry ``i``."""
    if not isinstance(e, dict) or not isinstance(e.get("file"), str) or e["file"] not in by_name:
        raise InputError(f"{path}: entry {i} names no image of the folder")
    if not finite_number(e.get("z")):
        raise InputError(f"{path}: entry {i} ({e.get('file')}): z must be a finite number")
    return by_name[e["file"]], float(e["z"])


def _read_mask_folder(folder, source, z_spacing, pixel_spacing, label, check_grid):
    files = sorted((f for f in folder.iterdir() if f.suffix.lower() in IMAGE_SUFFIXES),
                   key=lambda f: _natural_key(f.name))
    if not files:
        raise InputError(f"{source}: the folder holds no PNG or TIFF images")
    if (folder / "slices.json").exists():
        files, z, spacing, origin, units = _manifest(folder, source, files)
    else:
        z, spacing, origin, units = _spacing_options(source, z_spacing, pixel_spacing, len(files))
    _check_before_decoding(source, _image_shape(files[0], str(files[0])), z, spacing, origin, check_grid)
    images = []
    for f in files:
        img = _image(f, str(f))
        if images and img.shape != images[0].shape:
            raise InputError(f"{f}: image shape {img.shape} differs from {files[0].name}'s {images[0].shape}")
        images.append(img)
    return _mask_input(np.stack(images), source, "mask folder", z, spacing, origin, units, label, [])


def _read_multipage_tiff(p, source, z_spacing, pixel_spacing, label, check_grid):
    import tifffile

    log = logging.getLogger("tifffile")  # it logs what the error below says again, on a line of its own
    level, log.level = log.level, logging.ERROR
    try:
        with tifffile.TiffFile(str(p)) as tif:
            shape = tuple(tif.series[0].shape) if tif.series else ()
            if len(shape) == 2:
                shape = (1, *shape)
            if len(shape) != 3:
                raise InputError(f"{source}: expected pages of 2D masks, got an array of shape {shape}")
            z, spacing, origin, units = _spacing_options(source, z_spacing, pixel_spacing, shape[0])
            _check_before_decoding(source, shape[1:], z, spacing, origin, check_grid)
            vol = tif.series[0].asarray()
    except InputError:
        raise
    except Exception as exc:
        raise InputError(f"{source}: cannot read the TIFF ({exc})") from None
    finally:
        log.setLevel(level)
    return _mask_input(vol.reshape(shape), source, "multi-page TIFF", z, spacing, origin, units, label, [])


def _read_array(p, source, z_spacing, pixel_spacing, label, check_grid):
    try:
        loaded = np.load(str(p), mmap_mode="r", allow_pickle=False)  # an .npy is mapped, not read, until checked
    except Exception as exc:
        raise InputError(f"{source}: cannot read the array ({exc})") from None
    archive = isinstance(loaded, np.lib.npyio.NpzFile)
    data_key, shape, meta = _archive(loaded, source) if archive else (None, loaded.shape, {})
    if len(shape) != 3:
        raise InputError(f"{source}: expected a (Z, Y, X) array, got shape {shape}")
    if "z" in meta:
        try:
            z = _real(meta["z"])
        except (TypeError, ValueError):
            raise InputError(f"{source}: 'z' must hold numbers, got {meta['z'].dtype}") from None
        if z.shape != (shape[0],):
            raise InputError(f"{source}: 'z' has {z.size} values for {shape[0]} sections")
        check_z(z.tolist(), source)
        spacing = _array_numbers(meta.get("spacing", pixel_spacing), 2, "spacing", source)
        origin = _array_numbers(meta.get("origin", (0.0, 0.0)), 2, "origin", source)
        units = str(meta.get("units", ""))
    elif "spacing" in meta and np.asarray(meta["spacing"]).size == 3:
        dz, dy, dx = _array_numbers(meta["spacing"], 3, "spacing", source)
        z, spacing, origin, units = np.arange(shape[0]) * dz, (dy, dx), (0.0, 0.0), ""
    else:
        z, spacing, origin, units = _spacing_options(source, z_spacing, pixel_spacing, shape[0])
    _check_before_decoding(source, shape[1:], z, spacing, origin, check_grid)
    try:
        vol = np.array(loaded[data_key] if archive else loaded)
    except Exception as exc:
        raise InputError(f"{source}: cannot read the array ({exc})") from None
    return _mask_input(vol, source, "array", z, spacing, origin, units, label, [])


def _check_before_decoding(source, shape, z, spacing, origin, check_grid):
    """A mask image's grid, from its header's ``(Y, X)``: not empty, and
    within ``check_grid``."""
    if not len(z) or 0 in shape:
        raise InputError(f"{source}: the image is empty ({len(z)} sections of {' x '.join(map(str, shape))} pixels)")
    if check_grid is not None:
        check_grid(Grid(tuple(int(n) for n in shape), spacing, origin), list(z), None, given=True)


def _image_shape(path, source):
    """An image's ``(Y, X)`` from its header, without decoding it."""
    import imageio.v3 as iio

    try:
        shape = tuple(iio.improps(path).shape)
    except Exception as exc:
        raise InputError(f"{source}: cannot read the image ({exc})") from None
    return shape[:2]


def _real(value):
    """``value`` as float64; TypeError for complex numbers, whose imaginary
    part the cast would drop."""
    if np.asarray(value).dtype.kind == "c":
        raise TypeError("complex numbers")
    return np.asarray(value, dtype=np.float64)


def _array_numbers(value, n, key, source):
    """``n`` finite floats from an archive's array ``key`` (one number is used for all)."""
    try:
        values = np.broadcast_to(_real(value).reshape(-1), (n,))
    except (TypeError, ValueError):
        raise InputError(f"{source}: '{key}' must be {n} numbers") from None
    if not np.isfinite(values).all():
        raise InputError(f"{source}: '{key}' must be finite")
    return tuple(float(v) for v in values)


def _archive(loaded, source):
    """The key and shape of an ``.npz``'s volume (``mask``, ``labels``,
    ``volume`` or the first 3D array), from its header, and its other
    arrays by name (read)."""
    keys = list(loaded.keys())
    shapes = {k: _member_shape(loaded, k, source) for k in keys}
    data_key = next((k for k in ("mask", "labels", "volume") if k in keys), None)
    if data_key is None:
        data_key = next((k for k in keys if len(shapes[k]) == 3), None)
    if data_key is None:
        raise InputError(f"{source}: no (Z, Y, X) array in the archive (keys: {', '.join(keys)})")
    arrays = {}
    for k in keys:
        if k == data_key:
            continue
        try:
            arrays[k] = loaded[k]
        except ValueError:  # an object array: it would need unpickling, which is never done
            raise InputError(f"{source}: '{k}' holds Python objects, not numbers "
                             "(only plain arrays are read)") from None
    return data_key, shapes[data_key], arrays


def _member_shape(loaded, key, source):
    """The shape of array ``key`` of an ``.npz``, from its header only."""
    fmt = np.lib.format
    try:
        with loaded.zip.open(key + ".npy") as f:
            version = fmt.read_magic(f)
            read = fmt.read_array_header_1_0 if version == (1, 0) else fmt.read_array_header_2_0
            shape, _, dtype = read(f)
    except Exception as exc:
        raise InputError(f"{source}: cannot read the array '{key}' ({exc})") from None
    if dtype.hasobject:
        raise InputError(f"{source}: '{key}' holds Python objects, not numbers (only plain arrays are read)")
    return tuple(shape)


def summary(inp):
    """What was read, for ``reconstruct info``: a StructureInfo per structure."""
    return [_structure_info(name, stack) for name, stack in inp.stacks.items()]


def _structure_info(name, stack):
    steps = np.diff(stack.z)
    sections = [_section_info(zk, s) for zk, s in stack]
    nonempty = [s for s in stack.sections if not (s is None or s.is_empty)]
    b = np.array([s.bounds for s in nonempty])
    return StructureInfo(
        name, len(stack), len(stack) - len(nonempty), len(stack.runs()), [float(stack.z[0]), float(stack.z[-1])],
        Spacing(float(steps.min()), float(steps.max())) if steps.size else None,
        [float(b[:, 0].min()), float(b[:, 1].min()), float(b[:, 2].max()), float(b[:, 3].max())],
        GridInfo(list(stack.grid.shape), list(stack.grid.spacing)), sections)


def _section_info(z, s):
    if s is None or s.is_empty:
        return SectionInfo(z, 0, 0, 0.0)
    parts, holes = topology(s.mask)
    return SectionInfo(z, parts, holes, s.area())


def describe(inp):
    """What ``reconstruct info`` says of an Input: an InputInfo."""
    return InputInfo(str(inp.source), inp.kind, inp.units, inp.pixel_size, inp.pixel_sizes, inp.names, inp.rois,
                     inp.notes, summary(inp))
