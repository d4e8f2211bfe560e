"""Signed-distance volumes of stacks: values, padding, true z."""

import numpy as np
import pytest
from _shapes import disk

from reconstruct import Grid, Section, SliceStack
from reconstruct.volume import signed_distance, stack_volume

GRID = Grid.covering((-1, -1, 1, 1), 0.05)


def test_signed_distance_is_negative_inside_and_crosses_halfway():
    S = Section.from_geometry(disk(0.5), GRID)
    d = signed_distance(S)
    assert d.dtype == np.float32
    assert np.all(d[S.mask] < 0) and np.all(d[~S.mask] > 0)
    # across a straight run of the boundary the step is one pixel each side
    i = GRID.shape[0] // 2
    row = d[i]
    j = np.flatnonzero(S.mask[i])[-1]
    assert row[j] == pytest.approx(-0.05) and row[j + 1] == pytest.approx(0.05)


def test_runs_are_padded_at_the_same_z():
    s = [Section(np.zeros(GRID.shape, bool), GRID), Section.from_geometry(disk(0.3), GRID),
         Section.from_geometry(disk(0.4), GRID), Section(np.zeros(GRID.shape, bool), GRID),
         Section.from_geometry(disk(0.2), GRID)]
    stack = SliceStack([0.0, 0.1, 0.35, 0.5, 0.9], s)
    volume, z, origin = stack_volume(stack)
    # the single section at z = 0.9 has no thickness and gets no layers
    np.testing.assert_allclose(z, [0.1, 0.1, 0.35, 0.35])
    assert volume.shape == (4, GRID.shape[0] + 2, GRID.shape[1] + 2)
    assert np.all(volume[[0, 3]] > 0)  # padding layers are outside everywhere
    assert np.all(volume[:, 0] > 0) and np.all(volume[:, :, -1] > 0)  # and so is the border
    assert origin == pytest.approx((GRID.origin[0] - 0.05, GRID.origin[1] - 0.05))


def test_single_sections_have_no_volume():
    from reconstruct.errors import MeshError

    empty = Section(np.zeros(GRID.shape, bool), GRID)
    disk_ = Section.from_geometry(disk(0.3), GRID)
    with pytest.raises(MeshError, match="every run of sections is a single section"):
        stack_volume(SliceStack([0.0, 1.0, 2.0], [disk_, empty, disk_]))


def test_nothing_to_mesh():
    stack = SliceStack([0.0, 1.0], [Section(np.zeros(GRID.shape, bool), GRID)] * 2)
    with pytest.raises(ValueError, match="every section is empty; there is nothing to mesh"):
        stack_volume(stack)
    with pytest.raises(ValueError, match="the stack holds no Sections"):
        stack_volume(SliceStack([0.0, 1.0], [1.0, 2.0]))
