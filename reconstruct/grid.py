"""Regular pixel grids in physical units."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ._tolerances import FLOAT32_STEPS, GRID_SNAP, READER_MERGE, READER_MERGE_STEPS
from .errors import InputError

if TYPE_CHECKING:
    from numpy.typing import ArrayLike, NDArray

__all__ = ["Grid", "storage_problem"]

#: The most pixels a grid may have (a terabyte of booleans): a grid past
#: this comes from a pixel size or coordinates far off, not from data.
MAX_PIXELS = 2**40


@dataclass(frozen=True)
class Grid:
    """A regular pixel grid in array order.

    Parameters
    ----------
    shape : (2,) tuple of int
        ``(ny, nx)``, rows then columns.
    spacing : (2,) tuple of float
        ``(dy, dx)``, the pixel size in physical units along y and x.
        Anisotropic spacing is allowed.
    origin : (2,) tuple of float
        ``(y0, x0)``, the physical position of the centre of pixel ``[0, 0]``.

    Notes
    -----
    Pixel ``[i, j]`` has its centre at ``x = x0 + j * dx``,
    ``y = y0 + i * dy``. Sets on a grid are sampled at pixel centres.

    Examples
    --------
    >>> g = Grid.covering((0, 0, 1, 2), 0.1, margin=0)
    >>> g.shape, g.spacing
    ((21, 11), (0.1, 0.1))
    """

    shape: tuple[int, int]
    spacing: tuple[float, float]
    origin: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self):
        shape = tuple(self.shape)
        if len(shape) != 2 or not all(isinstance(n, (int, np.integer)) and n >= 1 for n in shape):
            raise InputError(f"Grid: shape must be two positive integers (ny, nx), got {self.shape!r}")
        spacing = _pair(self.spacing, "spacing")
        origin = _pair(self.origin, "origin")
        if not all(s > 0 for s in spacing):
            raise InputError(f"Grid: spacing must be positive, got {self.spacing!r}")
        if shape[0] * shape[1] > MAX_PIXELS:
            raise InputError(f"Grid: {shape[0]:.3g} x {shape[1]:.3g} pixels are more than any memory holds "
                             f"({MAX_PIXELS:.3g} at most); use a coarser pixel size")
        object.__setattr__(self, "shape", (int(shape[0]), int(shape[1])))
        object.__setattr__(self, "spacing", spacing)
        object.__setattr__(self, "origin", origin)

    @classmethod
    def covering(cls, bounds: ArrayLike, pixel_size: float | tuple[float, float], *,
                 margin: float | None = None) -> Grid:
        """The grid that covers ``bounds`` at ``pixel_size``, with a margin.

        Parameters
        ----------
        bounds : (4,) tuple of float
            ``(xmin, ymin, xmax, ymax)``, as shapely's ``bounds``.
        pixel_size : float or (2,) tuple of float
            One size for both axes, or ``(dy, dx)``.
        margin : float, optional
            Physical margin added on every side; default two pixels, so that
            every set drawn inside ``bounds`` has an empty border (marching
            cubes needs it to close surfaces).

        Returns
        -------
        Grid
            Pixel centres lie on multiples of the pixel size, so grids built
            from different bounds at the same pixel size share their centres.
        """
        dy, dx = _pair(pixel_size if np.ndim(pixel_size) else (pixel_size, pixel_size), "pixel_size")
        if not (dy > 0 and dx > 0):
            raise InputError(f"Grid.covering: pixel_size must be positive, got {pixel_size!r}")
        xmin, ymin, xmax, ymax = _bounds(bounds)
        if margin is None:
            mx, my = 2 * dx, 2 * dy
        else:
            margin = float(margin)
            if not (math.isfinite(margin) and margin >= 0):
                raise InputError(f"Grid.covering: margin must be finite and >= 0, got {margin!r}")
            mx = my = margin
        # Snap to the lattice of pixel-size multiples; tiny slack keeps a
        # bound that is itself a multiple from rounding onto the next pixel.
        steps = ((xmin - mx) / dx, (xmax + mx) / dx, (ymin - my) / dy, (ymax + my) / dy)
        if not all(math.isfinite(v) for v in steps):
            raise InputError(f"the bounds {(xmin, ymin, xmax, ymax)!r} are too far out for pixels of "
                             f"{pixel_size!r} (more pixels than a float counts)")
        j0 = math.floor(steps[0] + GRID_SNAP)
        j1 = math.ceil(steps[1] - GRID_SNAP)
        i0 = math.floor(steps[2] + GRID_SNAP)
        i1 = math.ceil(steps[3] - GRID_SNAP)
        return cls((i1 - i0 + 1, j1 - j0 + 1), (dy, dx), (i0 * dy, j0 * dx))

    @property
    def x(self) -> NDArray[np.float64]:
        """x : (nx,) float64, the x of every pixel column centre."""
        return self.origin[1] + self.spacing[1] * np.arange(self.shape[1])

    @property
    def y(self) -> NDArray[np.float64]:
        """y : (ny,) float64, the y of every pixel row centre."""
        return self.origin[0] + self.spacing[0] * np.arange(self.shape[0])

    @property
    def pixel_area(self) -> float:
        """float, the area of one pixel."""
        return self.spacing[0] * self.spacing[1]

    @property
    def pixel_side(self) -> float:
        """float, the side of a square of one pixel's area (the geometric
        mean of the spacing, which does not underflow where the area does)."""
        return math.sqrt(self.spacing[0]) * math.sqrt(self.spacing[1])

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(4,) tuple of float, ``(xmin, ymin, xmax, ymax)`` of the pixel squares."""
        (dy, dx), (y0, x0), (ny, nx) = self.spacing, self.origin, self.shape
        return (x0 - dx / 2, y0 - dy / 2, x0 + (nx - 0.5) * dx, y0 + (ny - 0.5) * dy)

    def to_index(self, x: ArrayLike, y: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Fractional pixel indices ``(i, j)`` of physical points.

        Parameters
        ----------
        x, y : array_like of float

        Returns
        -------
        i, j : ndarray of float64
        """
        return ((np.asarray(y, dtype=np.float64) - self.origin[0]) / self.spacing[0],
                (np.asarray(x, dtype=np.float64) - self.origin[1]) / self.spacing[1])

    def to_xy(self, i: ArrayLike, j: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Physical ``(x, y)`` of (fractional) pixel indices.

        Parameters
        ----------
        i, j : array_like of float

        Returns
        -------
        x, y : ndarray of float64
        """
        return (self.origin[1] + np.asarray(j, dtype=np.float64) * self.spacing[1],
                self.origin[0] + np.asarray(i, dtype=np.float64) * self.spacing[0])


def _pair(value, name):
    try:
        a, b = (float(v) for v in value)
    except (TypeError, ValueError):
        raise InputError(f"Grid: {name} must be a pair of numbers, got {value!r}") from None
    if not (math.isfinite(a) and math.isfinite(b)):
        raise InputError(f"Grid: {name} must be finite, got {value!r}")
    return (a, b)


def _bounds(bounds):
    try:
        xmin, ymin, xmax, ymax = (float(v) for v in bounds)
    except (TypeError, ValueError):
        raise InputError(f"Grid.covering: bounds must be (xmin, ymin, xmax, ymax), got {bounds!r}") from None
    if not all(math.isfinite(v) for v in (xmin, ymin, xmax, ymax)) or xmin > xmax or ymin > ymax:
        raise InputError(f"Grid.covering: bounds must be finite with min <= max, got {bounds!r}")
    return xmin, ymin, xmax, ymax


def storage_problem(grid: Grid, z: ArrayLike, z_step: float | None = None) -> str:
    """Why a mesh of sections on ``grid`` at ``z`` cannot be stored and read
    back with its detail, or "".

    Every mesh format here stores 32-bit floats, whose spacing at a
    coordinate of magnitude M is M * 2**-23: along each axis, that spacing
    at the farthest coordinate must stay ``FLOAT32_STEPS`` times under the
    axis's step (the pixel in x and y, ``z_step`` in z, by default the
    finest gap between sections). And readers join corners closer than
    ``READER_MERGE``: every step must be ``READER_MERGE_STEPS`` times more
    (which keeps it far above the floats' smallest spacing too).

    Parameters
    ----------
    grid : Grid
        The sections' grid.
    z : (n,) array_like of float
        The z of the sections.
    z_step : float, optional
        The finest step of the mesh in z (default: the finest gap of ``z``).

    Returns
    -------
    problem : str
        One sentence saying what to change, or "" when the mesh stores well.

    Examples
    --------
    >>> storage_problem(Grid((10, 10), (0.1, 0.1)), [0.0, 1.0])
    ''
    >>> storage_problem(Grid((10, 10), (0.1, 0.1), (1e7, 0.0)), [0.0, 1.0])[:43]
    'coordinates up to 1e+07 in y are too far fr'
    """
    z = np.asarray(z, dtype=np.float64)
    gaps = np.diff(z)
    if z_step is None:
        z_step = float(gaps.min()) if gaps.size else math.inf
    xmin, ymin, xmax, ymax = grid.bounds
    axes = (("x", max(abs(xmin), abs(xmax)), grid.spacing[1]), ("y", max(abs(ymin), abs(ymax)), grid.spacing[0]),
            ("z", float(np.abs(z).max()) if z.size else 0.0, z_step))
    for axis, far, step in axes:
        if step < READER_MERGE * READER_MERGE_STEPS:
            return (f"a step of {step:.3g} in {axis} is too fine for mesh readers, which join corners closer than "
                    f"{READER_MERGE:g} (trimesh): rescale the input's coordinates to a smaller unit")
        if far * 2.0 ** -23 * FLOAT32_STEPS > step:
            return (f"coordinates up to {far:.3g} in {axis} are too far from the origin for a step of {step:.3g} "
                    "in 32-bit floats, which every mesh format here stores: shift or rescale the input's coordinates")
    return ""
