"""Signed-distance interpolation, the usual method kept for comparison."""

import numpy as np
from _shapes import disk

from reconstruct import Grid, Section, SliceStack, hausdorff
from reconstruct.shape_based import refine_sdf

GRID = Grid.covering((-1, -1, 1, 1), 0.01)


def test_concentric_disks_interpolate():
    stack = SliceStack([0.0, 1.0], [Section.from_geometry(disk(0.3), GRID), Section.from_geometry(disk(0.7), GRID)])
    refined = refine_sdf(stack, 2)
    np.testing.assert_allclose(refined.z, [0, 0.25, 0.5, 0.75, 1.0])
    assert hausdorff(refined.sections[2], Section.from_geometry(disk(0.5), GRID)) <= 1.5 * 0.01


def test_sections_that_do_not_overlap_vanish_and_metric_ones_move():
    # A disk that moves sideways by more than its size: signed distances
    # blend to nothing halfway, the metric average moves the disk.
    a = Section.from_geometry(disk(0.15, (-0.5, 0.0)), GRID)
    b = Section.from_geometry(disk(0.15, (0.5, 0.0)), GRID)
    stack = SliceStack([0.0, 1.0], [a, b])
    assert refine_sdf(stack, 1).sections[1].is_empty
    moved = stack.refine("linear", 1).sections[1]
    assert moved.n_components() >= 1 and not moved.is_empty
