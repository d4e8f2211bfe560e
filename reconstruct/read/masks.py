"""Mask images: a folder of PNG or TIFF files (natural sort order, with a
``slices.json`` manifest or spacing options), a multi-page TIFF, and
``.npy`` / ``.npz`` ``(Z, Y, X)`` arrays; integer images with more than one
nonzero value are label images, a stack per label."""

import logging
import math
import re

import numpy as np

from ..errors import InputError
from ..grid import Grid
from ..section import Section
from ..slicejson import check_z, finite_number, load_json
from ..stack import SliceStack
from .base import Input, reason

__all__ = ["IMAGE_SUFFIXES", "MAX_LABELS", "read_mask_folder", "read_multipage_tiff", "read_array"]

IMAGE_SUFFIXES = (".png", ".tif", ".tiff")
#: Labels of a label image read at once, each a mask volume of the image's
#: size (``--label`` picks one of more).
MAX_LABELS = 1000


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


def read_mask_folder(folder, source, z_spacing, pixel_spacing, label, check_grid):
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


def read_multipage_tiff(p, source, z_spacing, pixel_spacing, label, check_grid):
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


def read_array(p, source, z_spacing, pixel_spacing, label, check_grid):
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


