"""High-order refinement of a stack, row by row, by interpolation of 1D sections.

Fix one row of the section grid. Along z its pixels trace a 2D shape in the
(z, x) plane, and each section's row is a 1D section of that shape: a
finite union of intervals. The shape is interpolated along z with the
Dyn–Levin–Muzaffar methods (:mod:`reconstruct.interpolation`), which follow
the boundaries and the points where holes open and close instead of
averaging sets, and the refined rows are stacked again. Each row is on its
own: the method is high order along z and knows nothing across rows.

A row's pixel run ``[i0, i1]`` is the interval of its pixel cells,
``[x(i0) - dx/2, x(i1) + dx/2]``; refined intervals are rasterised by
pixel-centre inclusion, so the input sections come back exactly. Where a
row is empty in some section, the row's runs of non-empty sections are
interpolated apart, and each ends between its last section and the empty
one where its lower and upper boundaries meet, located like a PCT: the
rim of a round object closes as the paper's holes do.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from . import _tolerances as tol
from .intervals import IntervalSet
from .section import Section

if TYPE_CHECKING:
    from .stack import SliceStack

__all__ = ["ROW_SCHEMES", "refine_rows"]

#: scheme name: interpolation method
ROW_SCHEMES = {"spline-rows": "spline", "holder-rows": "holder"}


def refine_rows(stack: SliceStack, levels: int, *, scheme: str = "spline-rows") -> SliceStack:
    """The stack at the linear scheme's refined z, every grid row interpolated along z.

    Parameters
    ----------
    stack : SliceStack
        Of Sections.
    levels : int
        ``2**levels`` sections per input interval, as the linear scheme.
    scheme : {"spline-rows", "holder-rows"}
        Not-a-knot splines with PCTs where cubics meet (§4 of the paper), or
        the Hölder-hole method (§5) for holes that open like a square root.

    Returns
    -------
    SliceStack
        Every run of non-empty sections refined on its own; empty sections
        kept.
    """
    method = ROW_SCHEMES[scheme]
    steps = 2 ** int(levels)
    grid = stack.grid

    def run(z, sections):
        fine = _refined_z(z, steps)
        masks = np.stack([s.mask for s in sections])
        out = np.zeros((len(fine),) + grid.shape, dtype=bool)
        at_input = np.arange(len(z)) * steps
        for row in range(grid.shape[0]):
            _refine_row(masks[:, row, :], z, fine, at_input, out[:, row, :], grid, method)
        return fine.tolist(), [Section(m, grid) for m in out]

    return stack.map_runs(run)


def _refined_z(z, steps):
    if len(z) == 1:
        return np.asarray(z, dtype=np.float64)
    lam = np.arange(steps) / steps
    inner = (z[:-1, None] * (1 - lam) + z[1:, None] * lam).ravel()
    return np.concatenate([inner, z[-1:]])


def _refine_row(rows, z, fine, at_input, out, grid, method):
    """One grid row: ``rows`` (n, nx) bool along z, written into ``out`` (len(fine), nx)."""
    from .interpolation import interpolate_sections  # scipy.interpolate, which only these schemes need

    filled = rows.any(axis=1)
    if not filled.any():
        return
    dx, x0 = grid.spacing[1], grid.origin[1]
    for a, b in zip(*_runs(filled)):  # runs of sections where the row is not empty
        samples = [_row_intervals(rows[i], x0, dx) for i in range(a, b)]
        # where the row is empty in the next section, it ends in between
        empty_at = (z[a - 1] if a > 0 else None, z[b] if b < len(z) else None)
        F = interpolate_sections(z[a:b], samples, method, empty_at=empty_at)
        lo, hi = F.domain
        k = np.flatnonzero((fine >= lo) & (fine <= hi))
        for i, s in zip(k, F(fine[k])):
            out[i] = _rasterised(s, x0, dx, out.shape[1])
    # exactly the input, not its rounding (and nothing where the row is empty)
    out[at_input] = rows


def _runs(flags):
    """Starts and stops of the runs of True in a 1D bool array."""
    change = np.flatnonzero(np.diff(np.concatenate([[0], flags.astype(np.int8), [0]])))
    return change[0::2], change[1::2]


def _row_intervals(row, x0, dx):
    first, stop = _runs(row)
    last = stop - 1
    return IntervalSet(np.column_stack([x0 + (first - 0.5) * dx, x0 + (last + 0.5) * dx]))


def _rasterised(s, x0, dx, n):
    """Pixel-centre inclusion of an IntervalSet in a row of n pixels."""
    iv = (s.intervals - x0) / dx
    first = np.clip(np.ceil(iv[:, 0] - tol.ROW_PIXEL_TOL).astype(np.int64), 0, n)
    last = np.clip(np.floor(iv[:, 1] + tol.ROW_PIXEL_TOL).astype(np.int64) + 1, 0, n)
    marks = np.zeros(n + 1, dtype=np.int64)
    np.add.at(marks, first, 1)
    np.add.at(marks, last, -1)
    return np.cumsum(marks[:-1]) > 0
