"""Interpolated contours back into the plan: an RTSTRUCT that holds, for
each ROI, its own contours as they were and the refined sections as
closed planar contours on every slice between its first and last contour
where it has none.

The slices are those of the CT series when its folder is given (each new
contour then references its image), else the plan's own: the contours'
z and their common spacing. The file is a new instance of the structure
set (new SOP Instance and Series UIDs, the same study, frame of reference
and referenced series, ROI names, numbers, colours and observations), in
patient millimetres. A part is one contour, each of its holes another
inside it: the even-odd rule reads them back as they were.
"""

from __future__ import annotations

import datetime
import io
import math
import pathlib
from typing import TYPE_CHECKING

import numpy as np

from ._tolerances import CT_AXIAL_ATOL, CT_POSITION_TOLERANCE
from .errors import InputError, one_line

if TYPE_CHECKING:
    import os
    from collections.abc import Iterable, Sequence

__all__ = ["image_slices", "plan_slices", "slices_between", "interpolated_rtstruct"]

#: (3006,0050) Contour Data, read as stored.
_CONTOUR_DATA = 0x30060050


def image_slices(folder: str | os.PathLike) -> tuple[dict[float, tuple[str, str]], str, str]:
    """The slices of an image series in ``folder`` (CT, or any DICOM image
    with a position): ``{z: (SOP Class UID, SOP Instance UID)}``, its
    frame of reference and its series UID. Refused in one line where the
    folder holds no such images, several series or frames, or images
    that are not axial.

    Parameters
    ----------
    folder : path-like
        The folder of the series' files (others in it are passed over).

    Returns
    -------
    slices : dict of float -> (str, str)
    frame : str
    series : str
    """
    import pydicom

    folder = pathlib.Path(folder)
    if not folder.is_dir():
        raise InputError(f"{folder}: not a folder of images")
    slices, frames, series = {}, set(), set()
    for path in sorted(p for p in folder.iterdir() if p.is_file()):
        try:
            ds = pydicom.dcmread(path, stop_before_pixels=True)
        except Exception:  # noqa: BLE001 - not a DICOM file: not one of the images
            continue
        position = getattr(ds, "ImagePositionPatient", None)
        if position is None or not hasattr(ds, "SOPInstanceUID"):
            continue
        try:
            orientation = [float(v) for v in getattr(ds, "ImageOrientationPatient", [1, 0, 0, 0, 1, 0])]
            z = round(float(position[2]), 6)
        except (TypeError, ValueError, IndexError):
            raise InputError(f"{path}: ImagePositionPatient and ImageOrientationPatient must be numbers") from None
        if not np.allclose(orientation, [1, 0, 0, 0, 1, 0], atol=CT_AXIAL_ATOL):
            raise InputError(f"{path}: the image is not axial (ImageOrientationPatient {orientation}); contours lie "
                             "in axial planes")
        if z in slices:
            raise InputError(f"{path}: a second image at z = {z:g}")
        slices[z] = (str(ds.SOPClassUID), str(ds.SOPInstanceUID))
        frames.add(str(getattr(ds, "FrameOfReferenceUID", "")))
        series.add(str(getattr(ds, "SeriesInstanceUID", "")))
    if not slices:
        raise InputError(f"{folder}: no DICOM images with a position")
    if len(frames) > 1 or len(series) > 1:
        raise InputError(f"{folder}: images of {len(series)} series and {len(frames)} frames of reference; give "
                         "the folder of one series")
    return dict(sorted(slices.items())), frames.pop(), series.pop()


def plan_slices(z: Iterable[float], spacing: float | None = None) -> list[float]:
    """The plan's slice positions from its contours' ``z``: every multiple
    of the common ``spacing`` (by default the largest that every gap
    between the z is a whole number of, to 0.01 mm) from the first z to
    the last.

    Parameters
    ----------
    z : iterable of float
        The z of the plan's contours, in millimetres, in any order.
    spacing : float, optional
        The slices' spacing.

    Returns
    -------
    list of float
        Increasing, rounded to a micrometre.

    Examples
    --------
    >>> plan_slices([0.0, 6.0, 9.0, 15.0])
    [0.0, 3.0, 6.0, 9.0, 12.0, 15.0]
    >>> plan_slices([-1.5, 4.5], spacing=2.0)
    [-1.5, 0.5, 2.5, 4.5]
    """
    z = np.unique(np.round(np.asarray(z, dtype=np.float64), 6))
    if z.size < 2:
        return z.tolist()
    if spacing is None:
        spacing = _common_step(np.diff(z))
    if not (math.isfinite(spacing) and spacing > 0):
        raise InputError(f"the slice spacing must be a positive number, got {spacing!r}")
    count = int(round((z[-1] - z[0]) / spacing))
    if count > 100_000:
        raise InputError(f"a slice spacing of {spacing:g} makes {count} slices between {z[0]:g} and {z[-1]:g}")
    return [float(round(z[0] + k * spacing, 6)) for k in range(count + 1)]


def _common_step(gaps):
    """The largest step every gap is a whole number of, to
    ``CT_POSITION_TOLERANCE`` (the smallest gap, halved while one is not)."""
    step = float(gaps.min())
    while step > CT_POSITION_TOLERANCE:
        ratios = gaps / step
        if np.all(np.abs(ratios - np.round(ratios)) * step <= CT_POSITION_TOLERANCE):
            return step
        step /= 2
    return float(gaps.min())


def slices_between(slices: Iterable[float], z: Sequence[float]) -> list[float]:
    """The slices of ``slices`` strictly between the first and the last of
    the contour planes ``z`` that are none of them (to
    ``CT_POSITION_TOLERANCE``).

    Parameters
    ----------
    slices : iterable of float
        Slice positions (:func:`plan_slices`, or the images' z).
    z : sequence of float
        The z of one ROI's contours.

    Returns
    -------
    list of float
        In the order of ``slices``.

    Examples
    --------
    >>> slices_between([0.0, 3.0, 6.0, 9.0, 12.0], [3.0, 9.0])
    [6.0]
    """
    z = np.sort(np.asarray(z, dtype=np.float64))
    if z.size < 2:
        return []
    return [s for s in slices if z[0] < s < z[-1] and np.abs(z - s).min() > CT_POSITION_TOLERANCE]


def interpolated_rtstruct(path: str | os.PathLike, contours: dict, *, images: dict | None = None,
                          description: str = "contours interpolated by reconstruct") -> bytes:
    """The RTSTRUCT of the file at ``path`` with more contours, as bytes.

    Parameters
    ----------
    path : path-like
        The structure set to add to (read again here, as stored).
    contours : dict of int -> list of (float, list of (N, 2) float)
        By ROI number: the rings to add on each slice (z), each a closed
        contour (its first point not repeated).
    images : dict of float -> (str, str), optional
        The image of every slice (:func:`image_slices`): each new contour
        references the image of its z, and the referenced series lists
        them all.
    description : str
        The new structure set's description.

    Returns
    -------
    bytes
        A DICOM file (preamble and file meta header), read back by pydicom
        and by :func:`reconstruct.read.read_input` as the same ROIs.
    """
    import pydicom
    from pydicom.sequence import Sequence
    from pydicom.uid import generate_uid

    try:
        ds = pydicom.dcmread(str(path))
    except Exception as exc:  # noqa: BLE001 - read as the reader read it; a bare data set is forced
        try:
            ds = pydicom.dcmread(str(path), force=True)
        except Exception:  # noqa: BLE001
            raise InputError(f"{path}: not a readable DICOM file ({one_line(exc)})") from None
    now = datetime.datetime.now()
    ds.SOPInstanceUID = generate_uid()
    ds.SeriesInstanceUID = generate_uid()
    ds.InstanceCreationDate, ds.InstanceCreationTime = now.strftime("%Y%m%d"), now.strftime("%H%M%S")
    ds.StructureSetDate, ds.StructureSetTime = ds.InstanceCreationDate, ds.InstanceCreationTime
    ds.StructureSetDescription = description
    ds.SeriesDescription = (str(getattr(ds, "SeriesDescription", "") or "RT Structure Set") + ", interpolated")[:64]
    if "ApprovalStatus" in ds:
        ds.ApprovalStatus = "UNAPPROVED"  # a new structure set: not what was reviewed
        for keyword in ("ReviewDate", "ReviewTime", "ReviewerName"):
            if keyword in ds:
                delattr(ds, keyword)
    meta = getattr(ds, "file_meta", None) or pydicom.dataset.FileMetaDataset()
    meta.MediaStorageSOPClassUID = ds.SOPClassUID
    meta.MediaStorageSOPInstanceUID = ds.SOPInstanceUID
    meta.TransferSyntaxUID = pydicom.uid.ExplicitVRLittleEndian
    ds.file_meta = meta
    known = images if images is not None else _images_of_contours(ds)
    by_number = {}
    for rc in getattr(ds, "ROIContourSequence", []):
        by_number.setdefault(int(rc.ReferencedROINumber), rc)
    for number, items in contours.items():
        rc = by_number[number]
        kept = list(getattr(rc, "ContourSequence", None) or [])
        numbered = [int(c.ContourNumber) for c in kept if "ContourNumber" in c]
        entries = [(_plane(c), c) for c in kept]
        for z, rings in items:
            for ring in rings:
                c = _contour(ring, z, known)
                if numbered:  # the file numbers its contours: so are the new ones, after its own
                    c.ContourNumber = max(numbered) + 1
                    numbered.append(c.ContourNumber)
                entries.append((z, c))
        entries.sort(key=lambda e: e[0])  # stable: a slice's contours keep their order
        rc.ContourSequence = Sequence([c for _, c in entries])
    if images is not None:
        _reference_images(ds, images)
    out = io.BytesIO()
    ds.save_as(out, enforce_file_format=True)
    return out.getvalue()


def _contour(ring, z, images):
    """A closed planar contour item of ``ring`` at ``z``, referencing the
    image of its slice where ``images`` knows it."""
    from pydicom.dataset import Dataset
    from pydicom.sequence import Sequence

    c = Dataset()
    image = _image_at(images, z)
    if image is not None:
        ref = Dataset()
        ref.ReferencedSOPClassUID, ref.ReferencedSOPInstanceUID = image
        c.ContourImageSequence = Sequence([ref])
    c.ContourGeometricType = "CLOSED_PLANAR"
    c.NumberOfContourPoints = len(ring)
    c.ContourData = [_ds(v) for p in ring for v in (p[0], p[1], z)]
    return c


def _images_of_contours(ds):
    """``{z: (SOP Class UID, SOP Instance UID)}`` of the images the file's
    own contours reference, by their planes."""
    found = {}
    for rc in getattr(ds, "ROIContourSequence", []):
        for c in getattr(rc, "ContourSequence", None) or []:
            refs = getattr(c, "ContourImageSequence", None) or []
            if len(refs) == 1 and "ReferencedSOPInstanceUID" in refs[0]:
                z = _plane(c)
                if math.isfinite(z):
                    found.setdefault(round(z, 6), (str(getattr(refs[0], "ReferencedSOPClassUID", "")),
                                                   str(refs[0].ReferencedSOPInstanceUID)))
    return found


def _plane(c):
    """A kept contour's z, as stored (its first point's)."""
    raw = c.get_item(_CONTOUR_DATA)
    value = getattr(raw, "value", None)
    if isinstance(value, (bytes, bytearray)):
        parts = bytes(value).split(b"\\")
        return float(parts[2]) if len(parts) >= 3 else math.inf
    data = list(c.ContourData or [])
    return float(data[2]) if len(data) >= 3 else math.inf


def _ds(value):
    """A coordinate as a DICOM decimal string (at most 16 characters)."""
    from pydicom.valuerep import format_number_as_ds

    return format_number_as_ds(float(value))


def _image_at(images, z):
    """The (SOP Class UID, SOP Instance UID) of the image at ``z``, or None."""
    if not images:
        return None
    keys = np.fromiter(images, dtype=np.float64)
    k = int(np.abs(keys - z).argmin())
    return images[float(keys[k])] if abs(keys[k] - z) <= CT_POSITION_TOLERANCE else None


def _reference_images(ds, images):
    """The referenced series lists every image of the series."""
    from pydicom.dataset import Dataset
    from pydicom.sequence import Sequence

    for frame in getattr(ds, "ReferencedFrameOfReferenceSequence", []):
        for study in getattr(frame, "RTReferencedStudySequence", []):
            for series in getattr(study, "RTReferencedSeriesSequence", []):
                listed = {str(i.ReferencedSOPInstanceUID) for i in getattr(series, "ContourImageSequence", [])}
                items = list(getattr(series, "ContourImageSequence", []))
                for sop_class, sop_instance in images.values():
                    if sop_instance not in listed:
                        ref = Dataset()
                        ref.ReferencedSOPClassUID, ref.ReferencedSOPInstanceUID = sop_class, sop_instance
                        items.append(ref)
                series.ContourImageSequence = Sequence(items)
