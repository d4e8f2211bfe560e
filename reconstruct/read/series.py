"""Reconstruct series (SynapseWeb's Reconstruct, XML): a ``.ser`` file and
its numbered section files ``NAME.1``, ``NAME.2``, ... in one folder; every
traced object (the traces that share a name) is one structure.

The format is read as Reconstruct defines and reads it (its ``series.dtd``,
``section.dtd``, ``section.cpp``, ``nform.cpp`` and ``sectionsinfo.cpp``):

* A section file holds one ``<Section index thickness>`` of
  ``<Transform dim xcoef ycoef>`` elements. A transform that holds an
  ``<Image>`` holds the image's domain outline, not a trace; every other
  transform holds ``<Contour name closed points>`` traces.
* A transform maps section coordinates to transform coordinates: with
  ``a = xcoef`` and ``b = ycoef``, ``X = a0 + a1 x + a2 y + a3 x y + a4 x^2
  + a5 y^2`` and ``Y`` likewise with ``b``, of which ``dim`` 3 to 6 keep the
  first ``dim`` terms, 1 is the translation ``(x + a0, y + b0)`` and 0 the
  identity; a missing ``dim`` is 6. Trace points are stored in transform
  coordinates and mapped into the section by the inverse: in closed form
  for ``dim`` up to 3 (for 2 as for 3: Reconstruct's inverse reads the
  three affine terms, which its forward map of ``dim`` 2 does not), by
  Newton's method for 4 to 6.
* A section's number is its file's numeric suffix. Section ``k`` lies at
  the sum of the thicknesses of the sections ``1..k`` present (less half
  its own with the series' ``zMidSection``); section 0 belongs to no object.
* An object's traces on one section are its area there: the union of the
  counter-clockwise traces (positive area in Reconstruct's Green's-theorem
  sum) less the union of the clockwise ones (holes).

Reconstruct reports an object's volume as the sum of its closed traces'
signed areas times their sections' thicknesses (the Cavalieri estimate,
``threads.cpp``); :func:`traced_objects` gives it per object.
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
import shapely

from .._tolerances import SERIES_INVERSE_RTOL, SERIES_INVERSE_STEPS, SERIES_SINGULAR_RTOL
from ..errors import InputError, one_line
from ..records import RoiInfo

if TYPE_CHECKING:
    import pathlib
    from collections.abc import Sequence

__all__ = ["series_structures", "section_points", "traced_objects", "series_units", "Trace", "TracedSection",
           "series_file"]

#: The identity transform's coefficients, as Reconstruct's ``Nform::Clear``
#: sets them.
_IDENTITY_X = (0.0, 1.0, 0.0, 0.0, 0.0, 0.0)
_IDENTITY_Y = (0.0, 0.0, 1.0, 0.0, 0.0, 0.0)


class Trace(NamedTuple):
    """One trace, its points in section coordinates."""

    name: str
    points: np.ndarray  #: (n, 2) float
    closed: bool
    negative: bool  #: a hole; None: by its orientation (clockwise)
    where: str  #: how messages name it


class TracedSection(NamedTuple):
    """One section of a series."""

    number: int
    z: float
    thickness: float
    label: str  #: how messages name it (its file)
    traces: list


def series_file(p: pathlib.Path, source: str) -> pathlib.Path | None:
    """The ``.ser`` file of a series given as the file or its folder.

    Parameters
    ----------
    p : pathlib.Path
        The file.
    source : str
        The input as the user named it; every error starts with it.

    Returns
    -------
    pathlib.Path or None
        None for a folder without one (not a series).
    """
    if p.is_dir():
        found = sorted(f for f in p.iterdir() if f.suffix.lower() == ".ser" and f.is_file())
        if len(found) > 1:
            raise InputError(f"{source}: the folder holds several series ({', '.join(f.name for f in found)}); "
                             "give the .ser file of one")
        return found[0] if found else None
    return p


def series_structures(p: pathlib.Path, source: str, roi: str | list[str] | None) -> tuple:
    """The objects of a Reconstruct series.

    Parameters
    ----------
    p : pathlib.Path
        The ``.ser`` file or its folder.
    source : str
        The input as the user named it; every error starts with it.
    roi : str or list of str or None
        The objects to read; by default every meshable one.

    Returns
    -------
    structures : dict of str -> list of (float, shapely geometry)
        Each picked object's sections ``(z, geometry)``
        (:func:`reconstruct.read.series.traced_objects`).
    units : str
    metadata : dict
    notes : list of str
    names : list of str
        Every object, by name.
    catalogue : list of RoiInfo
        Every object, meshable or not, and why.
    volumes : dict of str -> float
        Each object's Cavalieri volume, as Reconstruct reports it.
    """
    ser = series_file(p, source)
    notes = []
    units, default_thickness, middle = _series_attributes(ser, source)
    numbered = _section_files(ser, source, notes)
    sections, domains, z = [], 0, 0.0
    for number, f in numbered:
        where = f"{source}: {f.name}"
        thickness, traces, outlines, index = _read_section(f, where, default_thickness)
        domains += outlines
        if index is not None and index != number:
            notes.append(f"{f.name}: its Section index is {index}; read as section {number}, its file's number, "
                         "as Reconstruct finds it")
        if number == 0:
            if traces:
                notes.append(f"{f.name}: section 0 is left out ({len(traces)} trace(s)), as Reconstruct leaves it "
                             "out of every object")
            continue
        z += thickness
        sections.append(TracedSection(number, z - thickness / 2 if middle else z, thickness, f.name, traces))
    if domains:
        notes.append(f"skipped {domains} image domain outline(s) (not traces)")
    structures, names, catalogue, volumes, metadata = traced_objects(source, sections, roi, notes)
    return structures, units, metadata, notes, names, catalogue, volumes


def series_units(text: str | None) -> str:
    """A series' units as the report writes them: ``microns`` is ``µm``.

    Parameters
    ----------
    text : str or None
        The series' ``units`` attribute.

    Returns
    -------
    str

    Examples
    --------
    >>> series_units("microns"), series_units(None)
    ('µm', '')
    """
    known = {"micron": "µm", "microns": "µm", "um": "µm", "µm": "µm", "nanometers": "nm", "nanometer": "nm",
             "nm": "nm", "millimeters": "mm", "millimeter": "mm", "mm": "mm"}
    text = (text or "").strip()
    return known.get(text.lower(), text)


def _parse(f, where, tag):
    """The root element of an XML file, which must be ``<tag>``."""
    try:
        data = f.read_bytes()
    except OSError as exc:
        raise InputError(f"{where}: cannot read the file ({getattr(exc, 'strerror', None) or exc})") from None
    try:
        root = ET.fromstring(data)
    except ET.ParseError as exc:
        line, column = getattr(exc, "position", (0, 0))
        text = re.sub(r":\s*line \d+, column \d+$", "", one_line(exc))
        raise InputError(f"{where}: not well-formed XML (line {line}, column {column + 1}: {text})") from None
    if root.tag != tag:
        raise InputError(f"{where}: no <{tag}> element (the document is a <{root.tag}>)")
    return root


def _series_attributes(ser, source):
    """The units, default thickness and ``zMidSection`` of a ``.ser`` file."""
    root = _parse(ser, f"{source}: {ser.name}" if str(source) != str(ser) else str(source), "Series")
    where = f"{source}: {ser.name}"
    thickness = _positive(root.get("defaultThickness", "0.05"), f"{where}: defaultThickness")
    return series_units(root.get("units", "microns")), thickness, _boolean(root.get("zMidSection", "false"))


def _section_files(ser, source, notes):
    """``[(number, path)]`` of a series' section files (``NAME.N``, ``N``
    digits), by number; a gap in the numbers is noted."""
    stem, found = ser.stem, []
    pattern = re.compile(re.escape(stem) + r"\.(\d+)")
    for f in ser.parent.iterdir():
        m = pattern.fullmatch(f.name)
        if m and f.is_file():
            found.append((int(m.group(1)), f))
    found.sort(key=lambda t: t[0])
    for (k, f), (m, g) in zip(found, found[1:]):
        if k == m:
            raise InputError(f"{source}: {f.name} and {g.name} are both section {k}")
    if not found:
        raise InputError(f"{source}: no section files ({stem}.1, {stem}.2, ...) beside {ser.name}")
    numbers = [k for k, _ in found if k > 0]
    missing = sorted(set(range(numbers[0], numbers[-1] + 1)) - set(numbers)) if numbers else []
    if missing:
        shown = ", ".join(map(str, missing[:10])) + (", ..." if len(missing) > 10 else "")
        notes.append(f"no section file for section(s) {shown}: z runs on over the sections present, as in "
                     "Reconstruct")
    return found


def _read_section(f, where, default_thickness):
    """A section file's thickness, its traces (in section coordinates), how
    many domain outlines it has and its ``index`` attribute (None if none)."""
    root = _parse(f, where, "Section")
    index = root.get("index")
    try:
        index = None if index is None else int(index.strip())
    except ValueError:
        raise InputError(f"{where}: Section index must be an integer, got {index[:40]!r}") from None
    thickness = default_thickness if root.get("thickness") is None else _positive(
        root.get("thickness"), f"{where}: Section thickness")
    traces, domains = [], 0
    for t, transform in enumerate(root.iter("Transform")):
        at = f"{where}: transform {t}"
        dim, xcoef, ycoef = _transform(transform, at)
        contours = transform.findall("Contour")
        if transform.find("Image") is not None:
            domains += len(contours)
            continue
        for k, contour in enumerate(contours):
            name = contour.get("name", "unknown")
            here = f"{at}, trace {k} ({name!r})"
            stored = _points(contour.get("points", ""), here)
            traces.append(Trace(name, section_points(dim, xcoef, ycoef, stored, here),
                                _boolean(contour.get("closed", "true")), None, here))
    return thickness, traces, domains, index


def _transform(element, where):
    """``(dim, xcoef, ycoef)`` of a ``<Transform>``, defaults as Reconstruct's."""
    text = element.get("dim")
    try:
        dim = 6 if text is None else int(text.strip())
    except ValueError:
        raise InputError(f"{where}: dim must be an integer from 0 to 6, got {text[:40]!r}") from None
    if not 0 <= dim <= 6:
        raise InputError(f"{where}: dim must be an integer from 0 to 6, got {dim}")
    coefs = []
    for key, default in (("xcoef", _IDENTITY_X), ("ycoef", _IDENTITY_Y)):
        values = list(default)
        given = _numbers(element.get(key, ""), f"{where}: {key}")
        if len(given) > 6:
            raise InputError(f"{where}: {key} has {len(given)} numbers; a transform has 6")
        values[:len(given)] = given
        coefs.append(np.array(values))
    return dim, coefs[0], coefs[1]


def _numbers(text, where):
    """The numbers of an attribute, separated by commas or white space."""
    tokens = [t for t in re.split(r"[\s,]+", text) if t]
    try:
        values = [float(t) for t in tokens]
    except ValueError:
        bad = next(t for t in tokens if not _is_number(t))
        raise InputError(f"{where}: {bad[:40]!r} is not a number") from None
    if not all(math.isfinite(v) for v in values):
        raise InputError(f"{where}: numbers must be finite")
    return values


def _is_number(token):
    try:
        float(token)
    except ValueError:
        return False
    return True


def _points(text, where):
    """A trace's ``points`` attribute: ``x y, x y, ...`` as an (n, 2) array."""
    tokens = [t for t in re.split(r"[\s,]+", text) if t]
    try:
        values = np.array(tokens, dtype=np.float64)
    except ValueError:
        k, bad = next((k, t) for k, t in enumerate(tokens) if not _is_number(t))
        raise InputError(f"{where}, point {k // 2}: {bad[:40]!r} is not a number") from None
    if values.size % 2:
        raise InputError(f"{where}: points hold {values.size} numbers, not x y pairs")
    if not np.isfinite(values).all():
        k = int(np.flatnonzero(~np.isfinite(values))[0])
        raise InputError(f"{where}, point {k // 2}: coordinates must be finite")
    return values.reshape(-1, 2)


def _positive(text, where):
    try:
        value = float(text)
    except (TypeError, ValueError):
        raise InputError(f"{where} must be a positive number, got {str(text)[:40]!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise InputError(f"{where} must be a positive number, got {text!r}")
    return value


def _boolean(text):
    """Reconstruct's reading of a boolean attribute: true if it has a t."""
    return "t" in str(text).lower()


def section_points(dim: int, xcoef: Sequence[float], ycoef: Sequence[float], points: np.ndarray,
                   where: str = "a trace") -> np.ndarray:
    """Points stored in a Reconstruct transform's coordinates, in section
    coordinates: the inverse of the transform.

    Parameters
    ----------
    dim : int
        0 to 6.
    xcoef, ycoef : (6,) float
    points : (n, 2) float
    where : str
        How errors name the trace.

    Returns
    -------
    (n, 2) float

    Raises
    ------
    InputError
        For a singular transform, or where Newton's method does not
        converge (or reaches a point beyond a fold of the map).

    Examples
    --------
    >>> import numpy as np
    >>> section_points(3, [1, 2, 0, 0, 0, 0], [-1, 0, 2, 0, 0, 0], np.array([[3.0, 5.0]]))
    array([[1., 3.]])
    >>> x = section_points(6, [0, 1, 0, 0.01, 0, 0], [0, 0, 1, 0, 0.02, 0], np.array([[1.0, 1.0]]))
    >>> bool(np.allclose([x[0, 0] + 0.01 * x[0, 0] * x[0, 1], x[0, 1] + 0.02 * x[0, 0] ** 2], 1.0))
    True
    """
    u = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    a, b = np.asarray(xcoef, dtype=np.float64), np.asarray(ycoef, dtype=np.float64)
    if dim == 0 or not len(u):
        return u.copy()
    if dim == 1:
        return u - [a[0], b[0]]
    start = _affine_inverse(a, b, u, where, refuse=dim <= 3)
    if dim <= 3:
        return start
    a, b = np.where(np.arange(6) < dim, a, 0.0), np.where(np.arange(6) < dim, b, 0.0)
    return _newton_inverse(a, b, u, start, where, dim)


def _affine_inverse(a, b, u, where, *, refuse):
    """The inverse of the transform's affine terms; without ``refuse``, a
    singular affine part gives the points themselves (Newton's start)."""
    det = a[1] * b[2] - a[2] * b[1]
    if not abs(det) > SERIES_SINGULAR_RTOL * (abs(a[1] * b[2]) + abs(a[2] * b[1])):
        if refuse:
            raise InputError(f"{where}: the section's transform is singular (its determinant is {det:g})")
        return u.copy()
    p, q = u[:, 0] - a[0], u[:, 1] - b[0]
    return np.column_stack([(b[2] * p - a[2] * q) / det, (a[1] * q - b[1] * p) / det])


def _forward(c, x, y):
    return c[0] + (c[1] + c[3] * y + c[4] * x) * x + (c[2] + c[5] * y) * y


def _newton_inverse(a, b, u, start, where, dim):
    """Newton's method for the polynomial transform ``(a, b)`` at ``u``,
    from ``start``; every point must converge to a point where the map
    keeps the orientation it has at ``start``."""
    x, y = start[:, 0].copy(), start[:, 1].copy()

    def jacobian(x, y):
        return (a[1] + a[3] * y + 2 * a[4] * x, a[2] + a[3] * x + 2 * a[5] * y,
                b[1] + b[3] * y + 2 * b[4] * x, b[2] + b[3] * x + 2 * b[5] * y)

    def size(c, x, y):  # the terms' magnitude, which bounds the rounding of the forward map
        return np.abs(c[0]) + np.abs(c[1] * x) + np.abs(c[2] * y) + np.abs(c[3] * x * y) + np.abs(c[4] * x * x) \
            + np.abs(c[5] * y * y)

    xx, xy, yx, yy = jacobian(x, y)
    orientation = np.sign(xx * yy - xy * yx)
    done = np.zeros(len(u), bool)
    for _ in range(SERIES_INVERSE_STEPS):
        ru, rv = _forward(a, x, y) - u[:, 0], _forward(b, x, y) - u[:, 1]
        tol = SERIES_INVERSE_RTOL * np.maximum(1.0, np.maximum(size(a, x, y), size(b, x, y)))
        done = (np.abs(ru) <= tol) & (np.abs(rv) <= tol)
        if done.all():
            break
        xx, xy, yx, yy = jacobian(x, y)
        det = xx * yy - xy * yx
        with np.errstate(divide="ignore", invalid="ignore"):
            x = np.where(done, x, x - (yy * ru - xy * rv) / det)
            y = np.where(done, y, y - (xx * rv - yx * ru) / det)
    xx, xy, yx, yy = jacobian(x, y)
    folded = np.sign(xx * yy - xy * yx) != orientation
    bad = ~done | ~np.isfinite(x) | ~np.isfinite(y) | folded
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        why = "lies beyond a fold of the map" if done[k] and folded[k] else "does not converge"
        raise InputError(f"{where}, point {k}: the inverse of the section's transform (dim {dim}) {why} at "
                         f"({u[k, 0]:g}, {u[k, 1]:g})")
    return np.column_stack([x, y])


def traced_objects(source: str, sections: list[TracedSection], roi: str | list[str] | None, notes: list[str], *,
                   word: str = "object") -> tuple:
    """The objects of a series' sections, as the polygon readers give
    their structures.

    Parameters
    ----------
    source : str
    sections : list of TracedSection
        In z order.
    roi : str or list of str or None
        The objects to read; by default every meshable one.
    notes : list of str
        Appended to: the traces skipped, and the objects not meshed.
    word : str
        What messages call an object.

    Returns
    -------
    structures : dict of str -> list of (z, geometry)
        Each picked object's sections, from its first to its last; a
        section between them that has traces of other objects only is
        empty for it, and a section without any trace is left out (nothing
        was traced there).
    names : list of str
        Every object, by name.
    catalogue : list of RoiInfo
        Every object: its traces (``contours``), those skipped by why
        (``skipped``), the sections it has an area on, their z range, and
        whether it is meshable (on two sections or more).
    volumes : dict of str -> float
        Each object's Cavalieri volume: its closed traces' areas (less its
        holes') times their sections' thicknesses.
    metadata : dict
    """
    objects = {}
    for s in sections:
        for tr in s.traces:
            objects.setdefault(tr.name, _Traced()).add(s, tr)
    if not objects:
        raise InputError(f"{source}: the series has no traces")
    names = sorted(objects)
    catalogue = []
    for number, name in enumerate(names, 1):
        o = objects[name]
        o.finish(name, notes)
        z = [s.z for s in sections if s.number in o.areas]
        reason = _unmeshable(o, z)
        catalogue.append(RoiInfo(name, number, "", o.count, dict(o.skipped), len(z), [z[0], z[-1]] if z else None,
                                 not reason, reason, name))
    picked = _picked(source, catalogue, roi, word)
    for r in catalogue:
        if r.skipped and r.meshable:
            kinds = ", ".join(f"{n} {why}" for why, n in r.skipped.items())
            notes.append(f"{word} {r.name!r}: skipped trace(s): {kinds}")
        if objects[r.name].repaired:
            notes.append(f"{word} {r.name!r}: {objects[r.name].repaired} trace(s) cross themselves; read as "
                         "shapely's make_valid mends them")
        if roi is None and not r.meshable:
            notes.append(f"{word} {r.name!r} is not meshed: {r.reason}")
    traced = [s for s in sections if s.traces]
    structures = {}
    for name in picked:
        o = objects[name]
        first, last = min(o.areas), max(o.areas)
        structures[name] = [(s.z, o.geometry(s.number)) for s in traced if first <= s.number <= last]
    volumes = {name: objects[name].volume for name in names}
    return structures, names, catalogue, volumes, ({word: picked[0]} if len(picked) == 1 else {})


class _Traced:
    """One object's traces, section by section."""

    def __init__(self):
        self.count, self.skipped, self.repaired = 0, {}, 0
        self.areas = {}  # section number -> ([positive polygons], [negative polygons])
        self.signed = []  # (signed area, thickness, negative flag given)

    def add(self, s, tr):
        self.count += 1
        if not tr.closed:
            self._skip("open")
            return
        pts = tr.points
        if len(pts) and np.array_equal(pts[0], pts[-1]):
            pts = pts[:-1]
        if len(pts) > 1:
            pts = pts[np.r_[True, np.any(pts[1:] != pts[:-1], axis=1)]]
        if len(pts) < 3:
            self._skip("with fewer than 3 points")
            return
        x, y = pts[:, 0] - pts[:, 0].mean(), pts[:, 1] - pts[:, 1].mean()
        area = 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))
        if area == 0:
            self._skip("without area")
            return
        poly = shapely.Polygon(pts)
        if not poly.is_valid:
            self.repaired += 1
            poly = shapely.union_all([g for g in shapely.get_parts(shapely.make_valid(poly))
                                      if g.geom_type in ("Polygon", "MultiPolygon")])
        negative = area < 0 if tr.negative is None else bool(tr.negative)
        self.areas.setdefault(s.number, ([], []))[negative].append(poly)
        self.signed.append((-abs(area) if negative else abs(area), s.thickness))

    def _skip(self, why):
        self.skipped[why] = self.skipped.get(why, 0) + 1

    def finish(self, name, notes):
        """Holes only, never an outline: the tracer went round the other
        way throughout, and the traces are the object's outlines."""
        if self.areas and not any(pos for pos, _ in self.areas.values()):
            notes.append(f"{name!r}: every trace is clockwise (a hole in Reconstruct's convention); read as the "
                         "object's outlines")
            self.areas = {k: (neg, pos) for k, (pos, neg) in self.areas.items()}
            self.signed = [(abs(a), t) for a, t in self.signed]
        self.volume = float(sum(a * t for a, t in self.signed))

    def geometry(self, number):
        if number not in self.areas:
            return shapely.Polygon()
        pos, neg = self.areas[number]
        geom = shapely.union_all(pos)
        return geom.difference(shapely.union_all(neg)) if neg else geom


def _unmeshable(o, z):
    if not o.count:
        return "no traces"
    if not z:
        return "no closed traces of 3 points or more (" + ", ".join(o.skipped) + " only)"
    if len(z) < 2:
        return f"traced on one section only (z = {z[0]:g}): a single section has no thickness"
    return ""


def _picked(source, catalogue, roi, word):
    """The object names to read: ``roi`` (checked), or every meshable one (maybe none)."""
    if roi is None:
        return [r.name for r in catalogue if r.meshable]
    by_name = {r.name: r for r in catalogue}
    picked = [roi] if isinstance(roi, str) else list(dict.fromkeys(roi))
    for name in picked:
        if name not in by_name:
            shown = ", ".join(list(by_name)[:20]) + (", ..." if len(by_name) > 20 else "")
            raise InputError(f"{source}: no {word} named {name!r} ({word}s: {shown})")
        if not by_name[name].meshable:
            raise InputError(f"{source}: {word} {name!r} cannot be meshed: {by_name[name].reason}")
    return picked
