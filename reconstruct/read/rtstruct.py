"""DICOM RTSTRUCT (``.dcm``): the ROIs' closed planar contours grouped by
z, in patient millimetres.

Contours are read as planning systems write them:

* a contour that touches itself (the keyhole technique, a zero-width cut
  to a hole, or a ring pinched at a vertex) is the area it encloses by the
  even-odd rule, with a note that counts them; a contour that truly
  crosses itself is refused, or repaired the same way with ``repair``;
* the contours of one plane combine by the even-odd rule, whatever their
  orientation: a contour inside another is a hole, separate ones are
  separate parts; a contour listed twice on a plane counts once (noted).

ROIs are named by ``ROIName``; where ROIs share a name, each is named
``"NAME #NUMBER"``. ROIs that share an ``ROINumber`` cannot be told apart
in the contour sequence, so they are listed and not meshed. One bad ROI
never stops the others: its reason is in the ROI table.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import shapely

from .._tolerances import CONTOUR_PLANARITY, CONTOUR_TOUCH_RTOL, COORDINATE_LIMIT
from ..errors import InputError, one_line
from ..records import RoiInfo
from ..section import valid_polygons

if TYPE_CHECKING:
    import pathlib

__all__ = ["rtstruct_structures"]


def rtstruct_structures(p: pathlib.Path, source: str, roi: str | list[str] | None, repair: bool = False) -> tuple:
    """The ROIs of an RTSTRUCT, for :func:`reconstruct.read.polygons.polygons_input`.

    Parameters
    ----------
    p : pathlib.Path
        The file.
    source : str
        The input as the user named it; every error starts with it.
    roi : str or list of str or None
        The ROIs to read; by default every meshable one.
    repair : bool
        Repair contours that cross themselves instead of refusing them.

    Returns
    -------
    structures : dict of str -> list of (float, shapely geometry)
        Each picked ROI's planes ``(z, geometry)``, z increasing.
    units : str
        ``"mm"``.
    metadata : dict
    notes : list of str
    names : list of str
        Every ROI, by name.
    catalogue : list of RoiInfo
        Every ROI, meshable or not, and why.
    """
    notes = []
    ds = _dicom_dataset(p, source, notes)
    try:
        catalogue, sections = _rtstruct_catalogue(ds, source, repair, notes)
    except InputError:
        raise
    except (AttributeError, TypeError, ValueError, KeyError) as exc:
        raise InputError(f"{source}: malformed RTSTRUCT ({one_line(exc)})") from None
    if not catalogue:
        raise InputError(f"{source}: the RTSTRUCT has no structures")
    picked = _picked_rois(source, catalogue, roi)
    notes.extend(_roi_notes(catalogue, listed=roi is None))
    structures = {key: sections[key] for key in picked}
    metadata = {"roi": picked[0]} if len(picked) == 1 else {}
    return structures, "mm", metadata, notes, [r.structure for r in catalogue], catalogue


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
            yield f"ROI {r.structure!r}: skipped {kinds} (only CLOSED_PLANAR contours are areas)"
        if listed and not r.meshable:
            yield f"ROI {r.structure!r} is not meshed: {r.reason}"


def _picked_rois(source, catalogue, roi):
    """The structure names to read: ``roi`` (checked), or every meshable one (maybe none)."""
    if roi is None:
        return [r.structure for r in catalogue if r.meshable]
    by_key = {r.structure: r for r in catalogue}
    picked = [roi] if isinstance(roi, str) else list(dict.fromkeys(roi))
    for name in picked:
        if name not in by_key:
            shared = [r.structure for r in catalogue if r.name == name]
            if shared:
                raise InputError(f"{source}: ROIs {', '.join(map(repr, shared))} share the name {name!r}; "
                                 "name one of them")
            raise InputError(f"{source}: no ROI named {name!r} (ROIs: {', '.join(by_key)})")
        if not by_key[name].meshable:
            raise InputError(f"{source}: ROI {name!r} cannot be meshed: {by_key[name].reason}")
    return picked


def _plane_areas(source, name, contours, repair, counts):
    """``[(z, geometry)]`` of one ROI's contours grouped by z, each plane's
    contours combined by the even-odd rule (see the module's doc);
    ``counts`` gathers the contours read as touching themselves, repaired
    and listed twice."""
    by_z = {}
    for k, z, data in contours:
        where = f"{source}: ROI {name!r}, contour {k} (z = {z!r})"
        if np.ptp(data[:, 2]) > CONTOUR_PLANARITY:
            raise InputError(f"{where}: the contour is not planar in z")
        area = _contour_area(data[:, :2], where, repair, counts)
        if area is None:
            counts["degenerate"] += 1
            continue
        by_z.setdefault(z, []).append(area)
    items = []
    for z in sorted(by_z):
        kept = []
        for area in by_z[z]:
            if any(area.equals(other) for other in kept):
                counts["twice"] += 1
                continue
            kept.append(area)
        geom = shapely.Polygon()
        for area in kept:
            geom = geom.symmetric_difference(area)
        items.append((z, geom))
    return items


def _contour_area(xy, where, repair, counts):
    """The area one closed contour encloses (see the module's doc), or
    None for a contour of fewer than 3 distinct points or no area."""
    points = _ring_points(xy)
    if len(np.unique(points, axis=0)) < 3:
        return None
    ring = shapely.Polygon(points)
    poly = valid_polygons(ring)
    if poly.is_empty or not poly.area > 0:
        return None
    if ring.is_valid:
        return poly
    if _crosses_itself(xy):
        if not repair:
            raise InputError(f"{where}: the contour crosses itself ({shapely.is_valid_reason(ring)}); fix it or "
                             "repair it", hint="repair")
        counts["repaired"] += 1
    else:
        counts["touching"] += 1
    return poly


def _ring_points(xy):
    """A ring's points without repeats of the point before (a repeated
    point is no edge), the first point included."""
    keep = np.any(xy != np.roll(xy, 1, axis=0), axis=1)
    keep[0] = True
    return xy[keep]


def _crosses_itself(xy):
    """Whether a ring's edges cross at a point that is no vertex of the
    ring: where it only touches itself at vertices, or runs back along
    itself (a keyhole's cut), every node of its noded linework is a
    vertex."""
    from scipy.spatial import cKDTree

    points = _ring_points(xy)
    line = shapely.LineString(np.vstack([points, points[:1]]))
    nodes = shapely.get_coordinates(shapely.node(line))
    extent = float(np.ptp(points, axis=0).max())
    distance, _ = cKDTree(points).query(nodes)
    return bool(np.any(distance > CONTOUR_TOUCH_RTOL * max(extent, np.finfo(float).tiny)))


#: (3006,0050) Contour Data.
_CONTOUR_DATA = 0x30060050


def _contour_points(c, where):
    try:
        raw = c.get_item(_CONTOUR_DATA)
        value = getattr(raw, "value", None)
        if value is None or (isinstance(value, (bytes, bytearray, str, list)) and not len(value)):
            return np.zeros((0, 3))  # a contour of no points: nothing to read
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
    if data.size and np.abs(data).max() > COORDINATE_LIMIT:
        raise InputError(f"{where}: coordinates beyond {COORDINATE_LIMIT:.3g} are more than the 32-bit floats of "
                         "every mesh format hold")
    return data


def _rtstruct_catalogue(ds, source, repair, notes):
    """Every ROI of the structure set, meshable or not (a list of
    RoiInfo), and the sections (``[(z, geometry)]``) of every meshable one
    by structure name."""
    kinds = {_integer(o, "ReferencedROINumber", f"{source}: RTROIObservationsSequence item {k}"):
             str(getattr(o, "RTROIInterpretedType", "") or "")
             for k, o in enumerate(getattr(ds, "RTROIObservationsSequence", []))}
    rois = []
    for k, r in enumerate(getattr(ds, "StructureSetROISequence", [])):
        where = f"{source}: StructureSetROISequence item {k}"
        number = _integer(r, "ROINumber", where)
        if not str(getattr(r, "ROIName", "") or "").strip():
            raise InputError(f"{where} (ROI number {number}): ROIName is missing")
        rois.append((number, str(r.ROIName)))
    numbers = [n for n, _ in rois]
    names = [name for _, name in rois]
    contours, skipped, counts, bad = _scan_contours(ds, set(numbers), source, notes)
    catalogue, sections = [], {}
    tally = {"touching": 0, "repaired": 0, "twice": 0, "degenerate": bad.pop("empty", 0)}
    for number, name in rois:
        key = name if names.count(name) == 1 else f"{name} #{number}"
        found = contours.get(number, [])
        z = sorted({zk for _, zk, _ in found})
        reason = bad.get(number) or _unmeshable(counts.get(number, 0), z, skipped.get(number, {}))
        if numbers.count(number) > 1:
            others = ", ".join(repr(n) for m, n in rois if m == number and n != name) or repr(name)
            reason = (f"its ROI number {number} is also that of ROI {others}: the contours of the two cannot "
                      "be told apart")
        if not reason:
            try:
                sections[key] = _plane_areas(source, key, found, repair, tally)
            except InputError as exc:
                reason = str(exc).removeprefix(f"{source}: ROI {key!r}, ")
        catalogue.append(RoiInfo(name, number, kinds.get(number, ""), counts.get(number, 0), skipped.get(number, {}),
                                 len(z), [z[0], z[-1]] if z else None, not reason, reason, key))
    if len(set(names)) < len(names):
        notes.append("ROIs that share a name are named 'NAME #NUMBER': " + ", ".join(
            repr(r.structure) for r in catalogue if r.structure != r.name))
    if tally["touching"]:
        notes.append(f"{tally['touching']} contour(s) touch themselves (keyholes or pinched rings): read as the "
                     "area they enclose, by the even-odd rule")
    if tally["repaired"]:
        notes.append(f"{tally['repaired']} contour(s) that cross themselves repaired by the even-odd rule "
                     "(shapely.make_valid)")
    if tally["degenerate"]:
        notes.append(f"{tally['degenerate']} contour(s) of fewer than 3 distinct points or of no area: skipped")
    if tally["twice"]:
        notes.append(f"{tally['twice']} contour(s) listed twice on their plane: each read once")
    return catalogue, sections


def _scan_contours(ds, numbers, source, notes):
    """Each ROI number's non-empty closed planar contours as (index in its
    sequence, z, (n, 3) points), the other contours it has counted by
    type, its count of contours of any type, and why the points of one
    of its contours cannot be read (``"empty"``: how many contours have
    no points at all)."""
    contours, skipped, counts, bad = {}, {}, {}, {}
    for i, rc in enumerate(getattr(ds, "ROIContourSequence", [])):
        number = _integer(rc, "ReferencedROINumber", f"{source}: ROIContourSequence item {i}")
        if number not in numbers:
            notes.append(f"ROIContourSequence item {i} refers to ROI number {number}, which the structure set "
                         "does not list: its contours are not read")
            continue
        for k, c in enumerate(getattr(rc, "ContourSequence", None) or []):
            counts[number] = counts.get(number, 0) + 1
            kind = str(getattr(c, "ContourGeometricType", "CLOSED_PLANAR") or "CLOSED_PLANAR").upper()
            if kind != "CLOSED_PLANAR":
                skipped.setdefault(number, {}).setdefault(kind, 0)
                skipped[number][kind] += 1
                continue
            try:
                data = _contour_points(c, f"contour {k}")
            except InputError as exc:
                bad.setdefault(number, str(exc))
                continue
            if len(data):
                contours.setdefault(number, []).append((k, round(float(data[0, 2]), 4), data))
            else:
                bad.setdefault("empty", 0)
                bad["empty"] += 1
    return contours, skipped, counts, bad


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


