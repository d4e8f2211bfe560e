"""PyReconstruct series (``.jser``): one JSON file of every section and the
series; every traced object is one structure, as in a Reconstruct series
(:mod:`reconstruct.read.series`).

The format is read as PyReconstruct writes and reads it (its
``Series.openJser``, ``Section.getDict``, ``Trace.getList``,
``Transform.map`` and ``SeriesData``):

* ``{"sections": [section or null, ...], "series": {...}}``, the list
  indexed by section number (older files key each section by ``NAME.N``
  or ``N``, and the series by ``NAME.ser``).
* A section has a ``thickness`` (µm), ``tforms`` (a six-number transform
  ``[a, b, c, d, e, f]`` per alignment) and ``contours``: each object's
  traces, each ``[xs, ys, color, closed, negative, hidden, mode, tags]``.
* A trace's points are in the section's own coordinates; the transform of
  the object's alignment (its ``obj_attrs`` entry, else the series'
  ``alignment``) maps them into the aligned series: ``(a x + b y + c,
  d x + e y + f)``.
* Section ``k`` lies at the sum of the thicknesses of the sections ``0..k``
  present. A ``negative`` trace is a hole.
"""

from __future__ import annotations

import json
import math
from typing import TYPE_CHECKING

import numpy as np

from ..errors import InputError
from .base import read_text
from .series import Trace, TracedSection, traced_objects

if TYPE_CHECKING:
    import pathlib

__all__ = ["jser_structures"]


def jser_structures(p: pathlib.Path, source: str, roi: str | list[str] | None) -> tuple:
    """The objects of a PyReconstruct ``.jser`` file.

    Parameters
    ----------
    p : pathlib.Path
        The file.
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
    notes = []
    try:
        doc = json.loads(read_text(p, source))
    except json.JSONDecodeError as exc:
        raise InputError(f"{source}: not valid JSON (line {exc.lineno}, column {exc.colno}: {exc.msg})") from None
    sections_of, series = _layout(doc, source)
    alignment = series.get("alignment", "default")
    attrs = series.get("obj_attrs") or {}
    if not isinstance(attrs, dict):
        raise InputError(f"{source}: series obj_attrs must be an object")
    sections, z = [], 0.0
    for number, data in sections_of:
        where = f"{source}: section {number}"
        if not isinstance(data, dict):
            raise InputError(f"{where}: must be an object")
        thickness = data.get("thickness", 0.05)
        if isinstance(thickness, bool) or not isinstance(thickness, (int, float)) or not (
                math.isfinite(thickness) and thickness > 0):
            raise InputError(f"{where}: thickness must be a positive number, got {json.dumps(thickness)[:40]}")
        z += thickness
        sections.append(TracedSection(number, z, float(thickness), f"section {number}",
                                      list(_traces(data, where, alignment, attrs))))
    structures, names, catalogue, volumes, metadata = traced_objects(source, sections, roi, notes)
    return structures, "µm", metadata, notes, names, catalogue, volumes


def _layout(doc, source):
    """``([(number, section)], series)`` of either layout of a ``.jser``."""
    if not isinstance(doc, dict):
        raise InputError(f"{source}: not a PyReconstruct series (expected a JSON object)")
    if "sections" in doc or "series" in doc:
        listed = doc.get("sections")
        if not isinstance(listed, list):
            raise InputError(f"{source}: 'sections' must be a list")
        numbered = [(k, s) for k, s in enumerate(listed) if s is not None]
        series = doc.get("series", {})
    else:
        numbered, series = [], {}
        for key, value in doc.items():
            ext = key.rsplit(".", 1)[-1]
            if ext.isdigit():
                numbered.append((int(ext), value))
            else:
                series = value
        numbered.sort(key=lambda t: t[0])
    if not isinstance(series, dict):
        raise InputError(f"{source}: 'series' must be an object")
    if not numbered:
        raise InputError(f"{source}: the series has no sections")
    return numbered, series


def _traces(data, where, alignment, attrs):
    """A section's traces in aligned coordinates."""
    tforms, contours = data.get("tforms", {}), data.get("contours", {})
    if not isinstance(tforms, dict) or not isinstance(contours, dict):
        raise InputError(f"{where}: 'tforms' and 'contours' must be objects")
    for name, traces in contours.items():
        if not isinstance(traces, list):
            raise InputError(f"{where}: contour {name!r} must be a list of traces")
        own = attrs.get(name, {}).get("alignment") if isinstance(attrs.get(name), dict) else None
        picked = own if own is not None and (own in tforms or own == "no-alignment") else alignment
        tform = _tform(tforms, picked, f"{where}: contour {name!r}")
        for k, trace in enumerate(traces):
            here = f"{where}: contour {name!r}, trace {k}"
            xs, ys, closed, negative = _trace_fields(trace, here)
            pts = _coordinates(xs, ys, here)
            a, b, c, d, e, f = tform
            mapped = np.column_stack([a * pts[:, 0] + b * pts[:, 1] + c, d * pts[:, 0] + e * pts[:, 1] + f])
            yield Trace(name.strip(), mapped, bool(closed), bool(negative), here)


def _tform(tforms, alignment, where):
    if alignment == "no-alignment":
        return (1.0, 0.0, 0.0, 0.0, 1.0, 0.0)
    if alignment not in tforms:
        raise InputError(f"{where}: the section has no transform for alignment {alignment!r}")
    t = tforms[alignment]
    if not isinstance(t, list) or len(t) != 6 or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in t):
        raise InputError(f"{where}: transform {alignment!r} must be six finite numbers")
    if t[0] * t[4] - t[1] * t[3] == 0:
        raise InputError(f"{where}: transform {alignment!r} is singular")
    return tuple(float(v) for v in t)


def _trace_fields(trace, where):
    """``(xs, ys, closed, negative)`` of a trace in its list or dict form."""
    if isinstance(trace, dict):
        try:
            return trace["x"], trace["y"], trace.get("closed", True), trace.get("negative", False)
        except KeyError as exc:
            raise InputError(f"{where}: missing {exc.args[0]!r}") from None
    if isinstance(trace, list) and len(trace) in (8, 9):
        fields = trace[1:] if len(trace) == 9 and isinstance(trace[0], str) else trace
        return fields[0], fields[1], fields[3], fields[4]
    raise InputError(f"{where}: a trace is [xs, ys, color, closed, negative, hidden, mode, tags]")


def _coordinates(xs, ys, where):
    if not isinstance(xs, list) or not isinstance(ys, list) or len(xs) != len(ys):
        raise InputError(f"{where}: x and y must be lists of one length")
    for k, v in enumerate(xs + ys):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise InputError(f"{where}, point {k % max(len(xs), 1)}: {json.dumps(v)[:40]} is not a finite number")
    return np.column_stack([np.asarray(xs, float), np.asarray(ys, float)]) if xs else np.zeros((0, 2))
