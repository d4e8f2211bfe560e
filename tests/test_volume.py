"""Signed-distance volumes of stacks: values, padding, true z."""

import numpy as np
import pytest
from _shapes import disk
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import ndimage as ndi
from skimage import measure

from reconstruct import Grid, Section, SliceStack
from reconstruct import volume as volume_module
from reconstruct.volume import far_distance, mesh_volume, signed_distance, slab_volume, stack_volume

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


@st.composite
def slabs(draw):
    """Layers of a slab as meshing gets them: masks that drift (close
    sections), jump (a part that ends) or are None (outside), on a grid
    whose steps may differ, some touching the grid's border."""
    ny, nx = draw(st.integers(3, 30)), draw(st.integers(3, 30))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    base = ndi.binary_opening(rng.random((ny, nx)) < draw(st.floats(0.3, 0.9)))
    masks = []
    for _ in range(draw(st.integers(2, 6))):
        kind = draw(st.sampled_from(["drift", "drift", "new", "none", "empty"]))
        if kind == "drift":
            flip = rng.random((ny, nx)) < 0.05
            base = ndi.binary_dilation(base) & ~flip if rng.random() < 0.5 else ndi.binary_erosion(base) | flip
            masks.append(base.copy())
        elif kind == "new":
            base = rng.random((ny, nx)) < 0.5
            masks.append(base.copy())
        else:
            masks.append(None if kind == "none" else np.zeros((ny, nx), bool))
    if all(m is None for m in masks):
        masks[0] = base.copy()
    spacing = draw(st.sampled_from([(1.0, 1.0), (0.005, 0.005), (0.3, 0.3), (0.2, 0.5)]))
    return masks, spacing


@settings(max_examples=200, deadline=None)
@given(slabs())
def test_the_meshing_volume_is_the_volume_where_marching_cubes_reads_it(slab):
    masks, spacing = slab
    far = 1e3
    full = slab_volume(masks, spacing, far)
    volume, read = mesh_volume(masks, spacing, far)
    np.testing.assert_array_equal(volume[read], full[read])  # bit for bit
    np.testing.assert_array_equal(volume < 0, full < 0)
    if not read.any():
        return
    expected = measure.marching_cubes(full, 0.0, gradient_direction="ascent", allow_degenerate=False)
    found = measure.marching_cubes(volume, 0.0, gradient_direction="ascent", allow_degenerate=False, mask=read)
    np.testing.assert_array_equal(found[0], expected[0])
    np.testing.assert_array_equal(found[1], expected[1])


def test_the_meshing_volume_searches_thin_shells_and_transforms_caps(monkeypatch):
    # Close sections of a disc: the layers between are searched, and the
    # caps (the layers beside the outside ones), read whole, are transformed.
    grid = Grid.covering((-1, -1, 1, 1), 0.02)
    masks = [None] + [Section.from_geometry(disk(r), grid).mask for r in (0.50, 0.51, 0.52, 0.53)] + [None]
    full = slab_volume(masks, grid.spacing, far_distance(grid))
    transformed = []
    signed = volume_module._signed_distance
    monkeypatch.setattr(volume_module, "_signed_distance",
                        lambda m, *args: transformed.append(int(m.sum())) or signed(m, *args))
    volume, read = mesh_volume(masks, grid.spacing, far_distance(grid))
    np.testing.assert_array_equal(volume[read], full[read])
    assert read[1][1:-1, 1:-1][masks[1]].all() and read[4][1:-1, 1:-1][masks[4]].all()
    assert transformed == [int(masks[1].sum()), int(masks[4].sum())]
