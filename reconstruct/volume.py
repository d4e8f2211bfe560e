"""From a stack of sections to a signed-distance volume with the true z.

Each section becomes its signed distance in physical units (negative
inside), from two Euclidean distance transforms: marching cubes then puts
vertices between pixel centres, where the boundary is, instead of on a
staircase. Every run of non-empty sections is closed by an outside layer
placed at the same z as its first and last section, so the surface closes
with flat caps exactly there.
"""

import numpy as np
from scipy import ndimage as ndi

from .errors import EmptySetError, InputError
from .section import Section

__all__ = ["signed_distance", "stack_volume"]


def signed_distance(section):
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
    mask = section.mask
    spacing = section.grid.spacing
    if not mask.any():
        return np.full(mask.shape, _far(section.grid), np.float32)
    outside = ndi.distance_transform_edt(~mask, sampling=spacing)
    inside = ndi.distance_transform_edt(mask, sampling=spacing)
    return (outside - inside).astype(np.float32)


def _far(grid):
    (dy, dx), (ny, nx) = grid.spacing, grid.shape
    return float(np.hypot(dy * ny, dx * nx))


def stack_volume(stack):
    """The ``(Z, Y, X)`` signed-distance volume of a stack of Sections.

    Parameters
    ----------
    stack : SliceStack
        Of Sections.

    Returns
    -------
    volume : (Z, ny + 2, nx + 2) float32
        The sections' signed distances, padded by one outside pixel on every
        side (so every surface closes even where a section touches the grid
        border) and with an outside layer before and after every run.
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
    grid = stack.grid
    if grid is None:
        raise InputError("stack_volume: the stack holds no Sections")
    runs = stack.runs()
    if not runs:
        raise EmptySetError("stack_volume: every section is empty; there is nothing to mesh")
    far = _far(grid)
    pad_layer = np.full((grid.shape[0] + 2, grid.shape[1] + 2), far, np.float32)
    n_layers = sum(stop - start + 2 for start, stop in runs)
    volume = np.empty((n_layers,) + pad_layer.shape, np.float32)
    z = np.empty(n_layers)
    k = 0
    for start, stop in runs:
        volume[k] = pad_layer
        z[k] = stack.z[start]
        k += 1
        for i in range(start, stop):
            volume[k] = pad_layer
            volume[k, 1:-1, 1:-1] = signed_distance(_as_section(stack.sections[i], i))
            z[k] = stack.z[i]
            k += 1
        volume[k] = pad_layer
        z[k] = stack.z[stop - 1]
        k += 1
    (dy, dx), (y0, x0) = grid.spacing, grid.origin
    return volume, z, (y0 - dy, x0 - dx)


def _as_section(s, i):
    if not isinstance(s, Section):
        raise InputError(f"stack_volume: sections[{i}] is a {type(s).__name__}, not a Section")
    return s
