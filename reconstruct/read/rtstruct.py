"""DICOM RTSTRUCT (``.dcm``): the ROIs' closed planar contours grouped by
z, nested contours combined by the even-odd rule, in patient millimetres."""

import numpy as np
import shapely

from .._tolerances import CONTOUR_PLANARITY
from ..errors import InputError, one_line
from ..records import RoiInfo
from ..slicejson import polygon_geometry

__all__ = ["rtstruct_structures"]


def rtstruct_structures(p, source, roi):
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


