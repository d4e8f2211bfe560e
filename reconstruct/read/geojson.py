"""GeoJSON (``.geojson``) and slice JSON (``.json``) files: the
structures' sections as ``[(z, geometry), ...]``."""

from __future__ import annotations

import json
import pathlib

import shapely

from ..errors import InputError
from ..slicejson import finite_number, load_json, parse_slice_json, polygon_geometry
from .base import read_text

__all__ = ["slice_json_structures", "geojson_structures"]


def slice_json_structures(p: pathlib.Path, source: str, repair: bool) -> tuple:
    """The one structure of a slice JSON file (:mod:`reconstruct.slicejson`).

    Parameters
    ----------
    p : pathlib.Path
        The file.
    source : str
        The input as the user named it; every error starts with it.
    repair : bool
        Repair invalid polygons instead of refusing them.

    Returns
    -------
    structures : dict of str -> list of (float, shapely geometry)
        Each structure's sections ``(z, geometry)``, z increasing.
    units : str
    metadata : dict
    notes : list of str
        What the reader did that the user should know.
    names : list of str
        Every structure in the file, read or not.
    catalogue : list
        Empty.
    """
    notes = []
    units, metadata, items = parse_slice_json(read_text(p, source), source, repair=repair, notes=notes)
    return {pathlib.Path(source).stem: items}, units, metadata, notes, []


def geojson_structures(p: pathlib.Path, source: str, repair: bool) -> tuple:
    """The one structure of a GeoJSON FeatureCollection: its features by
    their ``z`` property (those of one z are one section, their union).

    Parameters
    ----------
    p : pathlib.Path
        The file.
    source : str
        The input as the user named it; every error starts with it.
    repair : bool
        Repair invalid polygons instead of refusing them.

    Returns
    -------
    structures : dict of str -> list of (float, shapely geometry)
        Each structure's sections ``(z, geometry)``, z increasing.
    units : str
    metadata : dict
    notes : list of str
        What the reader did that the user should know.
    names : list of str
        Every structure in the file, read or not.
    catalogue : list
        Empty.
    """
    notes = []
    text = read_text(p, source)
    doc = load_json(text, source)
    if not isinstance(doc, dict) or doc.get("type") != "FeatureCollection" or not isinstance(doc.get("features"), list):
        raise InputError(f"{source}: expected a GeoJSON FeatureCollection")
    units = doc.get("units", "")
    if not isinstance(units, str):
        raise InputError(f"{source}: 'units' must be a string, got {json.dumps(units)[:40]}")
    booleans = "true" in text or "false" in text
    by_z = {}
    for i, feat in enumerate(doc["features"]):
        z, geoms = _feature(feat, f"{source}: feature {i}", repair, notes, booleans)
        by_z.setdefault(z, []).extend(geoms)
    if not by_z:
        raise InputError(f"{source}: no features")
    items = [(z, shapely.union_all(by_z[z])) for z in sorted(by_z)]
    return {pathlib.Path(source).stem: items}, units, {}, notes, []


def _feature(feat, where, repair, notes, booleans):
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
    return float(z), _polygons_of([coords] if kind == "Polygon" else coords, where, repair, notes, float(z), booleans)


def _polygons_of(polys, where, repair, notes, z, booleans):
    """Polygons from GeoJSON coordinates (a list of ring lists)."""
    if not isinstance(polys, list):
        raise InputError(f"{where}: malformed coordinates")
    geoms = []
    for k, rings in enumerate(polys):
        if not isinstance(rings, list) or not rings:
            raise InputError(f"{where}, polygon {k}: malformed coordinates")
        geoms.append(polygon_geometry(rings[0], rings[1:], f"{where}, polygon {k}", repair=repair, notes=notes, z=z,
                                      booleans=booleans))
    return geoms

