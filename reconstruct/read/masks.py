"""Mask images: a folder of PNG or TIFF files (natural sort order, with a
``slices.json`` manifest or spacing options), a multi-page TIFF, and
``.npy`` / ``.npz`` ``(Z, Y, X)`` arrays; integer images with more than one
nonzero value are label images, a stack per label."""

from __future__ import annotations

import json
import logging
import math
import re
from typing import TYPE_CHECKING

import numpy as np

from .._tolerances import ANTIALIAS_BAND, SPACING_AGREE_RTOL
from ..errors import InputError
from ..grid import Grid, storage_problem
from ..section import Section
from ..slicejson import check_z, finite_number, load_json
from ..stack import SliceStack
from .base import Input, check_sections, reason

if TYPE_CHECKING:
    import pathlib
    from collections.abc import Callable

__all__ = ["IMAGE_SUFFIXES", "MAX_LABELS", "read_mask_folder", "read_multipage_tiff", "read_array"]

IMAGE_SUFFIXES = (".png", ".tif", ".tiff")
#: Labels of a label image read at once, each a mask volume of the image's
#: size (``--label`` picks one of more).
MAX_LABELS = 1000


def _natural_key(name):
    return [int(t) if t.isdigit() else t.lower() for t in re.split(r"(\d+)", name)]


def _image(path, source):
    """A mask image's levels, read as it is meant (see :func:`_levels`):
    a palette image by its indices, an image with alpha by its alpha
    where that is the mask, a grey image by its grey."""
    import imageio.v3 as iio

    try:
        palette = _is_palette(path)
        img = np.asarray(iio.imread(path, mode="P") if palette else iio.imread(path))
    except Exception as exc:
        raise InputError(f"{source}: cannot read the image ({exc})") from None
    if img.ndim == 3 and img.shape[-1] in (2, 4):
        img = _alpha_levels(img, source)
    elif img.ndim == 3 and img.shape[-1] == 3:
        img = _grey(img, source)
    if img.ndim != 2:
        raise InputError(f"{source}: expected a 2D image, got shape {img.shape}")
    return img


def _is_palette(path):
    """Whether an image stores palette indices (which are its labels; the
    palette's colours are only how it is shown)."""
    import imageio.v3 as iio

    if path.suffix.lower() != ".png":
        return False  # tifffile reads a palette TIFF's indices as they are
    return iio.immeta(path, plugin="pillow").get("mode") in ("P", "PA")


def _grey(colour, source):
    """The one channel of an image whose channels are equal."""
    if not all(np.array_equal(colour[..., 0], colour[..., k]) for k in range(1, colour.shape[-1])):
        raise InputError(f"{source}: a colour image is not a mask (the channels differ)")
    return colour[..., 0]


def _alpha_levels(img, source):
    """The levels of an image with an alpha channel: its grey where the
    alpha is the same everywhere; its alpha where only the alpha draws the
    shape (one colour wherever it is not transparent); its grey where grey
    and alpha show the same shape; else refused."""
    colour, alpha = img[..., :-1], img[..., -1]
    if alpha.min() == alpha.max():
        return _grey(colour, source)
    shown = alpha > 0
    drawn = colour[shown]
    if (drawn == drawn[0]).all():
        return alpha
    grey = _grey(colour, source)
    if np.array_equal(grey > 0, shown):
        return grey
    raise InputError(f"{source}: the image's grey and its alpha channel show different shapes; "
                     "give the mask as one of them")


def _masks_from_array(volume, source, label, notes):
    """(Z, Y, X) array -> {name: bool volume}, the labels found.

    A mask is what is not zero. An integer image with more than one nonzero
    value is a label image, unless it is an anti-aliased mask
    (:func:`_antialiased`), which is inside where it is at least half its
    top level; a floating-point image is a mask of one level or an
    anti-aliased one."""
    vol = np.asarray(volume)
    if vol.dtype == bool:
        if label not in (None, 1):
            raise InputError(f"{source}: no label {label} (a binary mask: its one label is 1)")
        return {"mask": vol}, []
    if vol.dtype.kind not in "iuf":
        raise InputError(f"{source}: image values of type {vol.dtype} are not a mask")
    if vol.dtype.kind == "f" and not np.isfinite(vol).all():
        raise InputError(f"{source}: a floating-point image with values that are not finite is not a mask")
    values = np.unique(vol)
    if label is None and values.size > 3 and _antialiased(vol, values):
        top = values[-1]
        notes.append(f"read as an anti-aliased mask ({values.size - 2} grey levels between 0 and {top:g}, at its "
                     f"edges only): inside where at least half of {top:g}")
        return {"mask": vol >= top / 2}, []
    if vol.dtype.kind == "f":
        if not (values.size <= 2 and np.all(np.isin(values, [0.0, values.max()]))):
            raise InputError(f"{source}: a floating-point image with values other than 0 and one level is not a "
                             "mask, nor an anti-aliased one")
        if label not in (None, 1):
            raise InputError(f"{source}: no label {label} (a mask of one level: its one label is 1)")
        return {"mask": vol != 0}, []
    return _label_masks(vol, source, label, values)


def _antialiased(vol, values):
    """Whether an image is an anti-aliased mask: its lowest value 0, and
    every pixel between 0 and its top level within ``ANTIALIAS_BAND``
    pixels (in its section) of a 0 pixel and of a top-level pixel, as
    where a renderer blends a shape's edge. A label image's labels are
    regions of their own, most of whose pixels are far from one of the
    two."""
    from scipy import ndimage

    if values[0] != 0:
        return False
    outside, inside = vol == 0, vol == values[-1]
    between = ~(outside | inside)
    near = np.ones((1, 3, 3), bool)
    return bool(np.all(~between | (ndimage.binary_dilation(outside, near, ANTIALIAS_BAND)
                                   & ndimage.binary_dilation(inside, near, ANTIALIAS_BAND))))


def _label_masks(vol, source, label, values):
    labels = [int(v) for v in values if v != 0]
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
    check_sections(f"{source}: ", z)
    masks, labels = _masks_from_array(volume, source, label, notes)
    grid = Grid(volume.shape[1:], spacing, origin)
    stacks = {}
    for name, vol in masks.items():
        stack = SliceStack(z, [Section(vol[i], grid) for i in range(vol.shape[0])])
        if not stack.runs():
            raise InputError(f"{source}: every section is empty; there is nothing to reconstruct")
        stacks[name] = stack
    names = [f"label-{v}" for v in labels] if len(labels) > 1 else []
    return Input(stacks, units, str(source), kind, {}, None, False, notes, names)


def _placement(source, count, z_spacing, pixel_spacing, *, z=None, dz=None, spacing=None, origin=None, by=None,
               lacking):
    """``(z, (dy, dx), (y0, x0))`` of a mask stack of ``count`` sections:
    what its file gives (``z``, or ``dz`` from a z origin ``origin[0]``
    when ``origin`` has 3 numbers; ``spacing``; ``origin``), and what the
    options give for the rest. An option that the file (``by``) answers
    too must agree with it, else it is refused; what neither gives is
    asked for, ``lacking`` saying why the file does not."""
    z0 = 0.0
    if origin is not None and len(origin) == 3:
        z0, origin = origin[0], origin[1:]
    if pixel_spacing is not None:
        _positive(source, pixel_spacing, "--pixel-spacing")
        if spacing is not None and not np.allclose(spacing, pixel_spacing, rtol=SPACING_AGREE_RTOL, atol=0):
            raise InputError(f"{source}: --pixel-spacing {pixel_spacing:g} contradicts the pixel spacing "
                             f"{' x '.join(f'{v:g}' for v in spacing)} that {by} gives; leave the option out")
        spacing = spacing or (float(pixel_spacing),) * 2
    if z_spacing is not None:
        _positive(source, z_spacing, "--z-spacing")
        steps = np.diff(z) if z is not None else [dz] if dz is not None else []
        if len(steps) and not np.allclose(steps, z_spacing, rtol=SPACING_AGREE_RTOL, atol=0):
            raise InputError(f"{source}: --z-spacing {z_spacing:g} contradicts the section positions that {by} "
                             "gives; leave the option out")
        dz = float(z_spacing) if dz is None else dz
    if z is not None and dz is not None and not np.allclose(np.diff(z), dz, rtol=SPACING_AGREE_RTOL, atol=0):
        raise InputError(f"{source}: its z and its z spacing {dz:g} disagree")
    if z is not None and z0 and not np.isclose(z[0], z0, rtol=SPACING_AGREE_RTOL, atol=0):
        raise InputError(f"{source}: its z start at {z[0]:g}, its z origin is {z0:g}")
    missing = [what for what, absent in (("section spacing", z is None and dz is None),
                                         ("pixel size", spacing is None)) if absent]
    if missing:
        hint = "spacing" if len(missing) == 2 else "z_spacing" if z is None and dz is None else "pixel_spacing"
        raise InputError(f"{source}: the {' and the '.join(missing)} {'are' if len(missing) == 2 else 'is'} needed "
                         f"({lacking})", hint=hint)
    if z is None:
        z = z0 + np.arange(count) * dz
        check_z(z.tolist(), source)
    return np.asarray(z, float), tuple(float(v) for v in spacing), tuple(float(v) for v in (origin or (0.0, 0.0)))


def _positive(source, value, option):
    if not (math.isfinite(value) and value > 0):
        raise InputError(f"{source}: {option} must be a positive number, got {value!r}", hint="spacing")


def _manifest(folder, source, files, z_spacing, pixel_spacing):
    """The images in the manifest's order, their z, pixel spacing and
    origin, and the units."""
    path = folder / "slices.json"
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: cannot read the manifest ({reason(exc)})") from None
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
    units = doc.get("units", "")
    if not isinstance(units, str):
        raise InputError(f"{path}: 'units' must be a string, got {json.dumps(units)[:40]}")
    order, zs, notes = _manifest_entries(doc, files, path)
    check_z(zs, str(path))
    z, spacing, origin = _placement(path, len(zs), z_spacing, pixel_spacing, z=np.array(zs, float), spacing=spacing,
                                    origin=origin, by="the manifest", lacking="")
    return order, z, spacing, origin, units, notes


def _pair(value):
    """Two finite numbers of a JSON list, as floats, or None."""
    if not isinstance(value, (list, tuple)) or len(value) != 2 or not all(finite_number(v) for v in value):
        return None
    return tuple(float(v) for v in value)


def _z_entries(z, files, path):
    """Manifest entries for a bare list of z, one per image in name order."""
    if not isinstance(z, list) or len(z) != len(files):
        raise InputError(f"{path}: 'z' has {len(z) if isinstance(z, list) else 'no list of'} values for "
                         f"{len(files)} images")
    return [{"file": f.name, "z": v} for f, v in zip(files, z)]


def _manifest_entries(doc, files, path):
    """The images in the manifest's order, their z, and a note naming the
    images of the folder that it leaves out."""
    entries = doc.get("files")
    if entries is None and "z" in doc:
        entries = _z_entries(doc["z"], files, path)
    if not isinstance(entries, list):
        raise InputError(f"{path}: needs 'files' ([{{'file': name, 'z': z}}, ...]) or 'z'")
    if not entries:
        raise InputError(f"{path}: the manifest lists no images")
    by_name = {f.name: f for f in files}
    pairs, seen = [], {}
    for i, e in enumerate(entries):
        f, z = _entry(i, e, by_name, path)
        if f.name in seen:
            raise InputError(f"{path}: entry {i} lists {f.name} again (entry {seen[f.name]}); an image is one "
                             "section")
        seen[f.name] = i
        pairs.append((f, z))
    left = [f.name for f in files if f.name not in seen]
    notes = [f"{path}: {len(left)} image(s) of the folder not in the manifest, not read: "
             + ", ".join(left[:5]) + (", ..." if len(left) > 5 else "")] if left else []
    return [f for f, _ in pairs], [z for _, z in pairs], notes


def _entry(i, e, by_name, path):
    """The image and z of manifest entry ``i``."""
    if not isinstance(e, dict) or not isinstance(e.get("file"), str) or e["file"] not in by_name:
        raise InputError(f"{path}: entry {i} names no image of the folder")
    if not finite_number(e.get("z")):
        raise InputError(f"{path}: entry {i} ({e.get('file')}): z must be a finite number")
    return by_name[e["file"]], float(e["z"])


def read_mask_folder(folder: pathlib.Path, source: str, z_spacing: float | None, pixel_spacing: float | None,
                     label: int | None, check_grid: Callable | None) -> Input:
    """A folder of PNG or TIFF masks, in natural sort order, placed by its
    ``slices.json`` manifest or by the spacing options.

    Parameters
    ----------
    folder : pathlib.Path
    source : str
        The input as the user named it; every error starts with it.
    z_spacing, pixel_spacing : float or None
        Section spacing and pixel size where the file does not give them
        (and, where it does, checked against it).
    label : int or None
        Pick one label of a label image.
    check_grid : callable or None
        ``check_grid(grid, z, name, given=True)``, called before the images
        are decoded, to refuse a grid too large for memory by raising.

    Returns
    -------
    Input
        One stack per label (one for a mask).
    """
    files = sorted((f for f in folder.iterdir() if f.suffix.lower() in IMAGE_SUFFIXES),
                   key=lambda f: _natural_key(f.name))
    if not files:
        raise InputError(f"{source}: the folder holds no PNG or TIFF images")
    notes = []
    if (folder / "slices.json").exists():
        files, z, spacing, origin, units, notes = _manifest(folder, source, files, z_spacing, pixel_spacing)
    else:
        (z, spacing, origin), units = _placement(source, len(files), z_spacing, pixel_spacing,
                                                 lacking="the folder has no slices.json manifest"), ""
    _check_before_decoding(source, _image_shape(files[0], str(files[0])), z, spacing, origin, check_grid)
    images = []
    for f in files:
        img = _image(f, str(f))
        if images and img.shape != images[0].shape:
            raise InputError(f"{f}: image shape {img.shape} differs from {files[0].name}'s {images[0].shape}")
        images.append(img)
    return _mask_input(np.stack(images), source, "mask folder", z, spacing, origin, units, label, notes)


def read_multipage_tiff(p: pathlib.Path, source: str, z_spacing: float | None, pixel_spacing: float | None,
                        label: int | None, check_grid: Callable | None) -> Input:
    """A multi-page TIFF of masks, one page per section, placed by the
    spacing options (its tags are not read).

    Parameters
    ----------
    p : pathlib.Path
    source : str
        The input as the user named it; every error starts with it.
    z_spacing, pixel_spacing : float or None
        Section spacing and pixel size where the file does not give them
        (and, where it does, checked against it).
    label : int or None
        Pick one label of a label image.
    check_grid : callable or None
        ``check_grid(grid, z, name, given=True)``, called before the images
        are decoded, to refuse a grid too large for memory by raising.

    Returns
    -------
    Input
        One stack per label (one for a mask).
    """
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
            (z, spacing, origin), units = _placement(source, shape[0], z_spacing, pixel_spacing,
                                                     lacking="a multi-page TIFF is read without its tags"), ""
            _check_before_decoding(source, shape[1:], z, spacing, origin, check_grid)
            vol = tif.series[0].asarray()
    except InputError:
        raise
    except Exception as exc:
        raise InputError(f"{source}: cannot read the TIFF ({exc})") from None
    finally:
        log.setLevel(level)
    return _mask_input(vol.reshape(shape), source, "multi-page TIFF", z, spacing, origin, units, label, [])


def read_array(p: pathlib.Path, source: str, z_spacing: float | None, pixel_spacing: float | None,
               label: int | None, check_grid: Callable | None) -> Input:
    """A ``(Z, Y, X)`` array in an ``.npy`` file, or in an ``.npz`` archive
    with its placement beside it (:data:`ARCHIVE_FIELDS`).

    Parameters
    ----------
    p : pathlib.Path
    source : str
        The input as the user named it; every error starts with it.
    z_spacing, pixel_spacing : float or None
        Section spacing and pixel size where the file does not give them
        (and, where it does, checked against it).
    label : int or None
        Pick one label of a label image.
    check_grid : callable or None
        ``check_grid(grid, z, name, given=True)``, called before the images
        are decoded, to refuse a grid too large for memory by raising.

    Returns
    -------
    Input
        One stack per label (one for a mask).
    """
    try:
        loaded = np.load(str(p), mmap_mode="r", allow_pickle=False)  # an .npy is mapped, not read, until checked
    except Exception as exc:
        raise InputError(f"{source}: cannot read the array ({exc})") from None
    archive = isinstance(loaded, np.lib.npyio.NpzFile)
    data_key, shape, meta = _archive(loaded, source) if archive else (None, loaded.shape, {})
    if len(shape) != 3:
        raise InputError(f"{source}: expected a (Z, Y, X) array, got shape {shape}")
    z, spacing, origin, units, notes = _archive_placement(source, shape[0], meta, z_spacing, pixel_spacing)
    _check_before_decoding(source, shape[1:], z, spacing, origin, check_grid)
    try:
        vol = np.array(loaded[data_key] if archive else loaded)
    except Exception as exc:
        raise InputError(f"{source}: cannot read the array ({exc})") from None
    return _mask_input(vol, source, "array", z, spacing, origin, units, label, notes)


#: What an ``.npz`` archive's arrays beside the volume mean.
ARCHIVE_FIELDS = {"z": "(Z,) section positions", "spacing": "(dy, dx) or (dz, dy, dx), or one number for dy and dx",
                  "origin": "(y0, x0) or (z0, y0, x0)", "units": "a string"}


def _archive_placement(source, count, meta, z_spacing, pixel_spacing):
    """``(z, (dy, dx), (y0, x0), units, notes)`` of an archive's volume from
    its other arrays (``ARCHIVE_FIELDS``) and the options."""
    z = dz = spacing = origin = None
    if "z" in meta:
        try:
            z = _real(meta["z"])
        except (TypeError, ValueError):
            raise InputError(f"{source}: 'z' must hold numbers, got {meta['z'].dtype}") from None
        if z.shape != (count,):
            raise InputError(f"{source}: 'z' has {z.size} values for {count} sections")
        if not np.isfinite(z).all():
            raise InputError(f"{source}: 'z' must be finite")
        check_z(z.tolist(), source)
    if "spacing" in meta:
        values = _array_numbers(meta["spacing"], (1, 2, 3), "spacing", source)
        if not all(v > 0 for v in values):
            raise InputError(f"{source}: 'spacing' must be positive, got {list(values)}")
        dz, spacing = (values[0], values[1:]) if len(values) == 3 else (None, values * (3 - len(values)))
    if "origin" in meta:
        origin = _array_numbers(meta["origin"], (2, 3), "origin", source)
    units = ""
    if "units" in meta:
        value = np.asarray(meta["units"])
        if value.ndim != 0 or value.dtype.kind not in "US":
            raise InputError(f"{source}: 'units' must be a string, got an array of {value.dtype} of shape "
                             f"{value.shape}")
        units = value.item().decode("utf-8", "replace") if value.dtype.kind == "S" else str(value.item())
    z, spacing, origin = _placement(source, count, z_spacing, pixel_spacing, z=z, dz=dz, spacing=spacing,
                                    origin=origin, by="the archive",
                                    lacking="the archive has no 'z' or 'spacing' array" if not meta else
                                    "the archive gives it in neither 'z' nor 'spacing'")
    other = sorted(set(meta) - set(ARCHIVE_FIELDS))
    notes = [f"{source}: array(s) {', '.join(other)} not read (an archive's volume is read with "
             f"{', '.join(ARCHIVE_FIELDS)})"] if other else []
    return z, spacing, origin, units, notes


def _check_before_decoding(source, shape, z, spacing, origin, check_grid):
    """A mask image's grid, from its header's ``(Y, X)``: not empty, and
    within ``check_grid``."""
    if not len(z) or 0 in shape:
        raise InputError(f"{source}: the image is empty ({len(z)} sections of {' x '.join(map(str, shape))} pixels)")
    grid = Grid(tuple(int(n) for n in shape), spacing, origin)
    problem = storage_problem(grid, z)
    if problem:
        raise InputError(f"{source}: {problem}")
    if check_grid is not None:
        check_grid(grid, list(z), None, given=True)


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


def _array_numbers(value, counts, key, source):
    """Finite floats from an archive's array ``key``, as many as one of ``counts``."""
    try:
        values = _real(value).reshape(-1)
    except (TypeError, ValueError):
        values = None
    if values is None or values.size not in counts:
        counted = ", ".join(map(str, counts[:-1])) + f" or {counts[-1]}" if len(counts) > 1 else str(counts[0])
        raise InputError(f"{source}: '{key}' must be {counted} real numbers") from None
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


