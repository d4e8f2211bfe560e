"""From a stack of sections to a signed-distance volume with the true z.

Each section becomes its signed distance in physical units (negative
inside), from two Euclidean distance transforms: marching cubes then puts
vertices between pixel centres, where the boundary is, instead of on a
staircase. Every run of non-empty sections is closed by an outside layer
placed at the same z as its first and last section, so the surface closes
with flat caps exactly there.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ._distance import compiled, distances, from_squared, squared_distances_near
from ._tolerances import VOLUME_BAND_REACH, VOLUME_BAND_SHARE
from .errors import EmptySetError, InputError, MeshError
from .section import Section

if TYPE_CHECKING:
    from numpy.typing import NDArray

    from .grid import Grid
    from .stack import SliceStack

__all__ = ["signed_distance", "stack_volume", "layer_plan", "far_distance"]


def signed_distance(section: Section) -> NDArray[np.float32]:
    """The signed distance of a Section, in physical units.

    Parameters
    ----------
    section : Section

    Returns
    -------
    (ny, nx) float32
        Negative at pixel centres inside (minus the distance to the nearest
        centre outside), positive outside (the distance to the nearest
        centre inside); the zero level lies halfway between inside and
        outside centres. An empty section is the largest distance the grid
        can hold everywhere.
    """
    return _signed_distance(section.mask, section.grid.spacing, far_distance(section.grid))


def _signed_distance(mask, spacing, far, box=None):
    """Signed distance of a mask; exact inside ``box`` (which must hold the
    set and, where the grid allows, a ring outside it) and ``far`` beyond."""
    out = np.full(mask.shape, far, np.float32)
    if box is None:
        box = (slice(None), slice(None))
    m = mask[box]
    if m.any():
        # Inside the box, the nearest centre outside is never beyond it: the
        # ring is outside and at least as close.
        # No centre outside in the box (the set fills the grid there): the
        # padding ring outside the grid closes the surface instead.
        out[box] = distances(~m, spacing) - np.minimum(distances(m, spacing), far)
    return out


def far_distance(grid: Grid) -> float:
    """A distance beyond any on ``grid`` (its diagonal): the value of the
    signed distance outside where no section is.

    Parameters
    ----------
    grid : Grid

    Returns
    -------
    float
        In the grid's physical units.
    """
    (dy, dx), (ny, nx) = grid.spacing, grid.shape
    return float(np.hypot(dy * ny, dx * nx))


def layer_plan(stack: SliceStack) -> list[tuple[int | None, float]]:
    """The layers of the stack's volume, in order.

    Every run of non-empty sections gets an outside layer before and after
    it, at the z of its first and last section, so the surface closes with
    flat caps exactly there. A run of one section has no thickness and no
    volume: it has no layers.

    Parameters
    ----------
    stack : SliceStack
        Of Sections.

    Returns
    -------
    list of (int or None, float)
        ``(section index, z)``; None for an outside (padding) layer.

    Raises
    ------
    ValueError
        If the stack holds no Sections, or every section is empty.
    MeshError
        If every run is a single section.
    """
    if stack.grid is None:
        raise InputError("stack_volume: the stack holds no Sections")
    runs = stack.runs()
    if not runs:
        raise EmptySetError("stack_volume: every section is empty; there is nothing to mesh")
    plan = []
    for start, stop in runs:
        if stop - start < 2:
            continue
        for i in range(start, stop):
            _as_section(stack.sections[i], i)
        plan.append((None, float(stack.z[start])))
        plan += [(i, float(stack.z[i])) for i in range(start, stop)]
        plan.append((None, float(stack.z[stop - 1])))
    if not plan:
        lone = ", ".join(f"section {a} (z = {float(stack.z[a]):g})" for a, _ in runs[:5]) + (
            f" and {len(runs) - 5} more" if len(runs) > 5 else "")
        raise MeshError(f"every run of sections is a single section, which has no thickness ({lone}); there is "
                        "nothing to mesh", status="Empty")
    return plan


def slab_volume(masks, spacing, far):
    """The padded signed-distance layers of a list of masks (None: outside).

    Returns
    -------
    (K, ny + 2, nx + 2) float32
        With one outside pixel on every side, so every surface closes even
        where a section touches the grid border.
    """
    present = [m for m in masks if m is not None]
    if not present:
        raise EmptySetError("slab_volume: no sections")
    shape = present[0].shape
    # One box for the slab: the union of its sets plus a ring. Outside it
    # every layer is outside, so no surface passes there, and inside it the
    # distances are exact: a slab meshes exactly as the whole volume would.
    box = _box(np.logical_or.reduce(present) if len(present) > 1 else present[0])
    volume = np.full((len(masks), shape[0] + 2, shape[1] + 2), far, np.float32)
    if box is None:
        return volume
    for k, m in enumerate(masks):
        if m is not None:
            volume[k, 1:-1, 1:-1] = _signed_distance(m, spacing, far, box)
    return volume


def mesh_volume(masks, spacing, far):
    """:func:`slab_volume` where marching cubes reads it.

    Returns
    -------
    volume : (K, ny + 2, nx + 2) float32
        :func:`slab_volume`'s value at every voxel that ``read`` holds, and
        one of its sign (``±far``) elsewhere.
    read : (K, ny + 2, nx + 2) bool
        The corners of the cubes the surface crosses (whose corners are not
        all on one side): marching cubes with ``mask=read`` makes the same
        mesh from this volume as from :func:`slab_volume`'s.

    Notes
    -----
    Between two close sections the surface crosses a thin shell of cubes,
    and the voxels there lie within a few pixels of the other side: a
    search of the pixels around them costs less than the two distance
    transforms of the layer. A layer where they do not (the caps, a part
    that ends) takes the transforms. On a grid whose steps differ, every
    layer does.
    """
    present = [m for m in masks if m is not None]
    if not present:
        raise EmptySetError("mesh_volume: no sections")
    shape = present[0].shape
    inside = np.zeros((len(masks), shape[0] + 2, shape[1] + 2), bool)
    for k, m in enumerate(masks):
        if m is not None:
            inside[k, 1:-1, 1:-1] = m
    read = _crossed_corners(inside)
    box = _box(np.logical_or.reduce(present) if len(present) > 1 else present[0])
    if spacing[0] != spacing[1] or box is None:
        return slab_volume(masks, spacing, far), read
    volume = np.where(inside, np.float32(-far), np.float32(far))
    inner = (slice(box[0].start + 1, box[0].stop + 1), slice(box[1].start + 1, box[1].stop + 1))
    step, cap = np.float32(spacing[0]), np.float32(far)
    for k, m in enumerate(masks):
        if m is None:
            continue
        need = read[k][inner]
        count = int(np.count_nonzero(need))
        if count == 0:
            continue
        if count <= need.size // VOLUME_BAND_SHARE:
            band = _band_distances(np.ascontiguousarray(m[box]), np.ascontiguousarray(need), step, cap,
                                   VOLUME_BAND_REACH)
            if band is not None:
                volume[k][inner][need] = band[need]
                continue
        volume[k, 1:-1, 1:-1] = _signed_distance(m, spacing, far, box)
    return volume, read


def _band_distances(mask, need, step, far, reach):
    """The signed distances of :func:`_signed_distance` at the pixels
    ``need`` of a box, bit for bit, or None if one of them has no pixel of
    the other side within ``reach`` pixels."""
    n = squared_distances_near(mask, need, reach)
    if n is None:
        return None
    d = from_squared(n, step)
    return np.where(mask, -np.minimum(d, far), d)


@compiled("b1[:, :, ::1](b1[:, :, ::1])")
def _crossed_corners(inside):
    nz, ny, nx = inside.shape
    out = np.zeros((nz, ny, nx), np.bool_)
    count = np.empty(nx, np.int8)
    for z in range(nz - 1):
        for y in range(ny - 1):
            # The corners inside of each column of cubes' faces, then the
            # cubes as pairs of neighbouring columns.
            for x in range(nx):
                count[x] = inside[z, y, x] + inside[z, y + 1, x] + inside[z + 1, y, x] + inside[z + 1, y + 1, x]
            for x in range(nx - 1):
                c = count[x] + count[x + 1]
                if c != 0 and c != 8:
                    for dz in range(2):
                        for dy in range(2):
                            out[z + dz, y + dy, x] = True
                            out[z + dz, y + dy, x + 1] = True
    return out


def _box(mask):
    rows = np.flatnonzero(mask.any(axis=1))
    if rows.size == 0:
        return None
    cols = np.flatnonzero(mask.any(axis=0))
    ny, nx = mask.shape
    return (slice(max(rows[0] - 1, 0), min(rows[-1] + 2, ny)),
            slice(max(cols[0] - 1, 0), min(cols[-1] + 2, nx)))


def stack_volume(stack: SliceStack) -> tuple[NDArray[np.float32], NDArray[np.float64], tuple[float, float]]:
    """The ``(Z, Y, X)`` signed-distance volume of a stack of Sections.

    Parameters
    ----------
    stack : SliceStack
        Of Sections.

    Returns
    -------
    volume : (Z, ny + 2, nx + 2) float32
        The sections' signed distances, padded by one outside pixel on every
        side and with an outside layer before and after every run (see
        :func:`layer_plan`).
    z : (Z,) float64
        The z of every layer: the padding layers repeat the z of the run's
        end sections, so the caps are flat and exactly there.
    origin : (2,) tuple of float
        ``(y, x)`` of pixel [0, 0] of the padded layers.

    Raises
    ------
    ValueError
        If the stack holds no Sections, or every section is empty.
    """
    plan = layer_plan(stack)
    masks = [None if i is None else stack.sections[i].mask for i, _ in plan]
    volume = slab_volume(masks, stack.grid.spacing, far_distance(stack.grid))
    return volume, np.array([z for _, z in plan]), padded_origin(stack.grid)


def padded_origin(grid):
    """``(y, x)`` of pixel [0, 0] of the padded layers."""
    (dy, dx), (y0, x0) = grid.spacing, grid.origin
    return (y0 - dy, x0 - dx)


def _as_section(s, i):
    if not isinstance(s, Section):
        raise InputError(f"stack_volume: sections[{i}] is a {type(s).__name__}, not a Section")
    return s
