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
* a Reconstruct series (a folder holding a ``.ser`` file and its numbered
  section files, or the ``.ser`` file) and a PyReconstruct series
  (``.jser``): every traced object is a structure (``roi=NAME`` picks
  some); traces mapped through their sections' transforms, z the running
  sum of the section thicknesses, in the series' units.

Every error names the file and the problem (and, for a section, its index
and z). Inputs are only read.
"""

from __future__ import annotations

import pathlib
from typing import TYPE_CHECKING

import numpy as np

from ..errors import InputError
from ..records import GridInfo, InputInfo, SectionInfo, Spacing, StructureInfo
from ..section import topology
from .base import Input, Outline
from .geojson import geojson_structures, slice_json_structures
from .masks import read_array, read_mask_folder, read_multipage_tiff
from .polygons import default_pixel_size, point_spacing, polygons_input
from .pyreconstruct import jser_structures
from .rtstruct import rtstruct_structures
from .series import series_file, series_structures

if TYPE_CHECKING:
    import os
    from collections.abc import Callable

    from ..grid import Grid
    from ..records import StructureInfo

__all__ = ["Input", "Outline", "read_input", "default_pixel_size", "point_spacing", "summary", "describe",
           "TRACED_KINDS"]

#: The kinds of input whose structures are traced objects of a series.
TRACED_KINDS = ("Reconstruct series", "PyReconstruct series")


def read_input(path: str | os.PathLike, *, pixel_size: float | None = None, grid: Grid | None = None,
               z_spacing: float | None = None, pixel_spacing: float | None = None, label: int | None = None,
               roi: str | list[str] | None = None, repair: bool = False, check_grid: Callable | None = None,
               fits: Callable | None = None) -> Input:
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
        The structures of an RTSTRUCT or a series to read; by default every
        ROI that has closed planar contours in two planes or more, and
        every traced object with closed traces on two sections or more (the
        others are listed in ``rois`` and ``notes``).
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
    suffix = "" if p.is_dir() else p.suffix.lower()
    series = (p.is_dir() and series_file(p, path) is not None) or suffix == ".ser"
    kind = TRACED_KINDS[0] if series else _KINDS.get(suffix)
    if kind is None:
        raise InputError(f"{path}: unknown input format {suffix!r} (expected .json, .geojson, a mask folder, "
                         ".tif, .npy, .npz, a DICOM RTSTRUCT .dcm, a Reconstruct series .ser or its folder, or a "
                         "PyReconstruct .jser)")
    _check_options(path, kind, pixel_size=pixel_size, grid=grid, z_spacing=z_spacing, pixel_spacing=pixel_spacing,
                   label=label, roi=roi)
    polygon_opts = dict(pixel_size=pixel_size, grid=grid, check_grid=check_grid, fits=fits)
    if series:
        return _traced(path, kind, series_structures(p, path, roi), polygon_opts)
    if suffix == ".jser":
        return _traced(path, kind, jser_structures(p, path, roi), polygon_opts)
    if p.is_dir():
        return read_mask_folder(p, path, z_spacing, pixel_spacing, label, check_grid)
    if suffix == ".json":
        return polygons_input(path, "slice JSON", *slice_json_structures(p, path, repair), **polygon_opts)
    if suffix == ".geojson":
        return polygons_input(path, "GeoJSON", *geojson_structures(p, path, repair), **polygon_opts)
    if suffix in (".tif", ".tiff"):
        return read_multipage_tiff(p, path, z_spacing, pixel_spacing, label, check_grid)
    if suffix in (".npy", ".npz"):
        return read_array(p, path, z_spacing, pixel_spacing, label, check_grid)
    return polygons_input(path, "RTSTRUCT", *rtstruct_structures(p, path, roi, repair), **polygon_opts)


def _traced(path, kind, read, polygon_opts):
    """The Input of a series' objects, with each one's Cavalieri volume."""
    structures, units, metadata, notes, names, catalogue, volumes = read
    inp = polygons_input(path, kind, structures, units, metadata, notes, names, catalogue, **polygon_opts)
    inp.cavalieri = {name: volumes[name] for name in inp.stacks}
    return inp


#: The kind of input of a suffix ("" for a folder), as :func:`_check_options` knows it.
_KINDS = {"": "a mask folder", ".tif": "a multi-page TIFF", ".tiff": "a multi-page TIFF", ".npy": "an array",
          ".npz": "an array", ".json": "slice JSON", ".geojson": "GeoJSON", ".dcm": "an RTSTRUCT",
          ".dicom": "an RTSTRUCT", ".jser": TRACED_KINDS[1]}
_MASKS = {"a mask folder", "a multi-page TIFF", "an array"}
_NAMED = {"an RTSTRUCT", *TRACED_KINDS}
#: An option, its command-line name, and what it is for.
_OPTIONS = {"pixel_size": ("--pixel-size", "rasterises polygon inputs; a mask's pixels are its own"),
            "grid": ("grid", "rasterises polygon inputs; a mask's pixels are its own"),
            "z_spacing": ("--z-spacing", "places mask images; polygon inputs give their z"),
            "pixel_spacing": ("--pixel-spacing", "sizes mask images; polygons are rasterised at --pixel-size"),
            "label": ("--label", "picks a label of a label image"),
            "roi": ("--roi", "picks ROIs of an RTSTRUCT or objects of a series")}


def _check_options(path, kind, **given):
    """Refuse an option that this kind of input does not take: it would be
    ignored, or contradict what the file says."""
    takes = ({"z_spacing", "pixel_spacing", "label"} if kind in _MASKS else
             {"pixel_size", "grid", "roi"} if kind in _NAMED else {"pixel_size", "grid"})
    for key, value in given.items():
        if value is not None and key not in takes:
            option, why = _OPTIONS[key]
            raise InputError(f"{path}: {option} does not apply to {kind} (it {why})")


def summary(inp: Input) -> list[StructureInfo]:
    """What was read, for ``reconstruct info``: a StructureInfo per structure.

    Parameters
    ----------
    inp : Input

    Returns
    -------
    list of StructureInfo
        In the order of ``inp.stacks``.
    """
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


def describe(inp: Input) -> InputInfo:
    """What ``reconstruct info`` says of an Input.

    Parameters
    ----------
    inp : Input

    Returns
    -------
    InputInfo
        Its kind, units, pixel sizes, structures, ROIs, notes and
        :func:`summary`.
    """
    return InputInfo(str(inp.source), inp.kind, inp.units, inp.pixel_size, inp.pixel_sizes, inp.names, inp.rois,
                     inp.notes, summary(inp))

