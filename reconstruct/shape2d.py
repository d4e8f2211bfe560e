"""2D shapes from their 1D sections: reading, polygons and pictures.

The input is JSON: ``{"x": [x_0, ..., x_N], "sections": [[[a, b], ...], ...]}``
with one list of closed intervals per x, and optionally ``"method"``
(``"spline"``, ``"metric-polynomial"`` or ``"holder"``), ``"domain"``
(``[a, b]``, e.g. for Chebyshev points) and ``"truth"`` (the name of an
exact shape in :data:`reconstruct.analytic.SHAPES_2D`, drawn under the
interpolant). :func:`shape_json` writes such a file from an exact shape.
"""

from __future__ import annotations

import io
import json
from typing import TYPE_CHECKING

import numpy as np
import shapely
from shapely.geometry import Polygon

from .errors import InputError
from .interpolation import METHODS, interpolate_sections
from .intervals import IntervalSet
from .slicejson import load_json

if TYPE_CHECKING:
    import os
    from collections.abc import Sequence

    from numpy.typing import ArrayLike

    from .analytic import Shape2D
    from .interpolation import SetInterpolant

__all__ = ["read_sections_json", "shape_json", "shape_polygons", "shape_document", "draw_shape", "render_file"]


def read_sections_json(path: str | os.PathLike) -> dict:
    """Read 1D sections from JSON.

    Parameters
    ----------
    path : str or path-like

    Returns
    -------
    dict
        ``x`` : (N + 1,) float, ``samples`` : list of IntervalSet,
        ``method``, ``domain`` and ``truth`` (the exact Shape2D; None
        where absent).

    Raises
    ------
    InputError
        Naming the file and the problem.
    """
    try:
        with open(path, encoding="utf-8") as f:
            text = f.read()
    except UnicodeDecodeError as exc:
        raise InputError(f"{path}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    doc = load_json(text, path)
    if not isinstance(doc, dict) or "x" not in doc or "sections" not in doc:
        raise InputError(f"{path}: expected an object with \"x\" and \"sections\"")
    try:
        x = np.asarray(doc["x"], dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{path}: \"x\" must be a list of numbers") from None
    if x.ndim != 1:
        raise InputError(f"{path}: \"x\" must be a list of numbers")
    samples = _samples(doc["sections"], x, path)
    method = doc.get("method", "spline")
    if method not in METHODS:
        raise InputError(f"{path}: unknown method {method!r}; use one of {', '.join(METHODS)}")
    return {"x": x, "samples": samples, "method": method, "domain": doc.get("domain"),
            "truth": _truth(doc.get("truth"), path)}


def _samples(sections, x, path):
    if not isinstance(sections, list) or len(sections) != len(x):
        raise InputError(f"{path}: {len(x)} x values but \"sections\" is not a list of {len(x)} interval lists")
    samples = []
    for i, s in enumerate(sections):
        try:
            samples.append(IntervalSet(s))
        except InputError as exc:
            raise InputError(f"{path}: section {i} (x = {x[i]:g}): {exc}") from None
    return samples


def _truth(name, path):
    """The exact Shape2D a file names, or None."""
    if name is None:
        return None
    from .analytic import SHAPES_2D

    if name not in SHAPES_2D:
        raise InputError(f"{path}: unknown truth {name!r}; known: {', '.join(sorted(SHAPES_2D))}")
    return SHAPES_2D[name]()


def shape_json(shape: Shape2D, x: ArrayLike, *, method: str = "spline", domain: Sequence[float] | None = None
               ) -> dict:
    """The JSON document of an exact shape's sections at x (for ``shape2d``).

    Parameters
    ----------
    shape : Shape2D
        An exact shape (:func:`reconstruct.analytic.shape2d`).
    x : (N + 1,) array_like of float
        Where it is sampled.
    method : str, optional
        The interpolation method the document asks for.
    domain : (a, b), optional
        The interval of F the document gives.

    Returns
    -------
    dict
        The document, for ``json.dumps``.
    """
    return {"x": [float(v) for v in x], "sections": [shape.at(v).intervals.tolist() for v in x],
            "method": method, "domain": list(domain) if domain is not None else None, "truth": shape.name}


def shape_document(F: SetInterpolant) -> dict:
    """What ``shape2d -o shape.json`` writes: the located PCTs, the holes'
    intervals, the area and the shape as a GeoJSON (Multi)Polygon.

    Parameters
    ----------
    F : SetInterpolant

    Returns
    -------
    dict
        The document, for ``json.dumps``.
    """
    from shapely.geometry import mapping

    geometry = shape_polygons(F)
    return {"method": F.method, "domain": list(F.domain), "pcts": F.pcts.tolist(),
            "holes": [{"start": h.start, "stop": h.stop, "left_pct": h.left_pct, "right_pct": h.right_pct}
                      for h in F.holes],
            "area": geometry.area, "geometry": mapping(geometry)}


def _dense_x(F, count):
    lo, hi = F.domain
    extra = [p[0] for p in F.pcts] + [h.start for h in F.holes] + [h.stop for h in F.holes]
    return np.unique(np.concatenate([np.linspace(lo, hi, count), np.clip(extra, lo, hi), F.x]))


def shape_polygons(F: SetInterpolant, *, count: int = 2000) -> shapely.Geometry:
    """The interpolated shape as a valid shapely (Multi)Polygon in the (x, y) plane.

    The graph between ``l~`` and ``u~`` less every hole between ``g~`` and
    ``h~``, each boundary sampled at ``count`` points (and at the PCTs).

    Parameters
    ----------
    F : SetInterpolant
    count : int, optional
        Samples of each boundary over the domain.

    Returns
    -------
    shapely Polygon or MultiPolygon
        Valid.
    """
    xs = _dense_x(F, count)
    lower, upper, holes = F.boundary_values(xs)
    shape = shapely.make_valid(Polygon(np.concatenate([np.column_stack([xs, lower]),
                                                       np.column_stack([xs, upper])[::-1]])))
    cuts = []
    for inside, g, h in holes:
        if inside.sum() >= 2:
            xi = xs[inside]
            ring = np.concatenate([np.column_stack([xi, g[inside]]), np.column_stack([xi, h[inside]])[::-1]])
            cuts.append(shapely.make_valid(Polygon(ring)))
    if cuts:
        shape = shape.difference(shapely.union_all(cuts))
    return shapely.make_valid(shape)


def draw_shape(F: SetInterpolant, samples: Sequence[IntervalSet], *, truth: Shape2D | None = None, fmt: str = "png",
               lines: int = 120) -> bytes:
    """A picture as the paper draws one: F~ as vertical blue lines, on the true graph in yellow.

    The input sections are black, the located PCTs red.

    Parameters
    ----------
    F : SetInterpolant
    samples : sequence of IntervalSet
        The input sections, at ``F.x``.
    truth : Shape2D, optional
        The exact shape, drawn under the interpolant.
    fmt : {"png", "svg"}, optional
    lines : int, optional
        The vertical lines that draw F~.

    Returns
    -------
    bytes
        PNG or SVG.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection

    fig, ax = plt.subplots(figsize=(7, 4.2))
    lo, hi = F.domain
    if truth is not None:
        xs = np.linspace(*truth.domain, 800)
        for v, s in zip(xs, (truth.at(v) for v in xs)):
            ax.vlines(np.full(len(s.intervals), v), s.intervals[:, 0], s.intervals[:, 1], color="#f2d33c", lw=1.2)
    xs = np.linspace(lo, hi, lines)
    segments = [[(v, a), (v, b)] for v, s in zip(xs, F(xs)) for a, b in s.intervals]
    ax.add_collection(LineCollection(segments, colors="#1f5fbf", linewidths=0.8, label="interpolant"))
    segments = [[(v, a), (v, b)] for v, s in zip(F.x, samples) for a, b in s.intervals]
    ax.add_collection(LineCollection(segments, colors="black", linewidths=1.6, label="sections"))
    if len(F.pcts):
        ax.plot(F.pcts[:, 0], F.pcts[:, 1], "o", color="#d62728", ms=4, label="located PCTs")
    ax.autoscale()
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.set_title(f"{F.method}: {len(F.x)} sections, {len(F.holes)} holes")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=3, fontsize=8, frameon=False)
    buf = io.BytesIO()
    fig.savefig(buf, format=fmt, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return buf.getvalue()


def interpolate_file(doc):
    """The SetInterpolant of a document read by :func:`read_sections_json`."""
    return interpolate_sections(doc["x"], doc["samples"], doc["method"], domain=doc["domain"])


def render_file(path: str | os.PathLike, fmt: str, *, method: str | None = None) -> tuple[bytes, SetInterpolant]:
    """Interpolate the 1D sections of a file and render the shape.

    Parameters
    ----------
    path : str or path-like
    fmt : {"svg", "png", "json"}
        A picture, or the polygons (:func:`shape_document`) as JSON.
    method : str, optional
        Overrides the file's method.

    Returns
    -------
    payload : bytes
    interpolant : SetInterpolant
    """
    if fmt not in ("svg", "png", "json"):
        raise InputError(f"unknown output type {fmt!r}; use svg, png or json")
    doc = read_sections_json(path)
    if method:
        doc["method"] = method
    try:
        F = interpolate_file(doc)
    except InputError as exc:
        raise InputError(f"{path}: {exc}") from None
    if fmt == "json":
        return (json.dumps(shape_document(F)) + "\n").encode(), F
    return draw_shape(F, doc["samples"], truth=doc["truth"], fmt=fmt), F
