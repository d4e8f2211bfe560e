"""The compiled feature transform against scipy's, which stays the reference."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import ndimage as ndi

from reconstruct._distance import feature_transform


def _reference(mask, spacing):
    """scipy's nearest pixels, and their distances rounded as the kernel's are."""
    rows, cols = ndi.distance_transform_edt(~mask, sampling=spacing, return_distances=False, return_indices=True)
    di = (rows - np.arange(mask.shape[0])[:, None]).astype(np.float32) ** 2
    dj = (cols - np.arange(mask.shape[1])[None, :]).astype(np.float32) ** 2
    return rows, cols, np.sqrt(di * np.float32(spacing[0] ** 2) + dj * np.float32(spacing[1] ** 2))


def _exact(rows, cols, spacing):
    """Float64 distances to the named pixels."""
    ny, nx = rows.shape
    return np.hypot((rows - np.arange(ny)[:, None]) * spacing[0], (cols - np.arange(nx)[None, :]) * spacing[1])


@st.composite
def masks(draw):
    ny, nx = draw(st.integers(1, 40)), draw(st.integers(1, 40))
    density = draw(st.sampled_from([0.002, 0.02, 0.3, 0.95]))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    mask = rng.random((ny, nx)) < density
    mask[draw(st.integers(0, ny - 1)), draw(st.integers(0, nx - 1))] = True
    return mask


@settings(max_examples=300, deadline=None)
@given(masks(), st.sampled_from([(1.0, 1.0), (0.5, 0.5), (1.0, 0.3), (0.7, 2.5), (0.1, 0.1)]))
def test_nearest_pixels_are_as_near_as_scipys(mask, spacing):
    nearest, distance = feature_transform(mask, spacing)
    rows, cols = np.divmod(nearest, mask.shape[1])
    ref_rows, ref_cols, ref_distance = _reference(mask, spacing)
    assert mask[rows, cols].all()
    # Ties may name another pixel at the same distance.
    np.testing.assert_allclose(_exact(rows, cols, spacing), _exact(ref_rows, ref_cols, spacing), rtol=1e-12,
                               atol=1e-12)
    same = (rows == ref_rows) & (cols == ref_cols)
    assert np.array_equal(distance[same], ref_distance[same])
    np.testing.assert_allclose(distance, ref_distance, rtol=1e-6)


@settings(max_examples=100, deadline=None)
@given(masks(), st.integers(0, 9), st.integers(0, 9), st.integers(0, 9), st.integers(0, 9))
def test_a_box_gives_the_same_pixels_wherever_it_lies(mask, top, left, bottom, right):
    # The averages build a set's model on a box holding its neighbours and
    # read it through smaller views: ties must be broken alike.
    spacing = (0.7, 1.3)
    big = np.pad(mask, ((top, bottom), (left, right)))
    nearest, _ = feature_transform(mask, spacing)
    padded, _ = feature_transform(big, spacing)
    rows, cols = np.divmod(padded[top:top + mask.shape[0], left:left + mask.shape[1]], big.shape[1])
    assert np.array_equal(rows - top, nearest // mask.shape[1])
    assert np.array_equal(cols - left, nearest % mask.shape[1])


def test_a_large_grid_matches_scipy():
    n = 700
    y, x = np.mgrid[:n, :n] / n - 0.5
    r = np.hypot(x, y)
    mask = ((r > 0.1) & (r < 0.3)) | (np.abs(x - 0.4) < 0.01)
    nearest, distance = feature_transform(mask, (0.01, 0.01))
    ref_rows, ref_cols, ref_distance = _reference(mask, (0.01, 0.01))
    np.testing.assert_allclose(distance, ref_distance, rtol=1e-6)


def test_a_read_only_mask_whole_or_in_part_is_taken():
    mask = np.zeros((6, 5), bool)
    mask[2, 3] = True
    mask.flags.writeable = False
    for view in (mask, mask[1:, :], mask[:, 1:]):
        nearest, distance = feature_transform(view, (1.0, 1.0))
        rows, cols = np.divmod(nearest, view.shape[1])
        assert view[rows, cols].all() and distance.min() == 0.0


@pytest.mark.parametrize("mask", [np.zeros((3, 3), bool), np.ones(4, bool)])
def test_an_empty_or_flat_mask_is_refused(mask):
    with pytest.raises(ValueError, match="2D mask with at least one pixel"):
        feature_transform(mask, (1.0, 1.0))


def test_kernels_compile_in_memory_where_no_cache_can_be_written(monkeypatch):
    import numba

    from reconstruct._distance import compiled

    real = numba.njit

    def no_cache(*args, cache=False, **options):
        if cache:  # what numba says for a read-only install without a home
            raise RuntimeError("cannot cache function 'f': no locator available for file 'x.py'")
        return real(*args, **options)

    def broken(*args, **options):
        raise RuntimeError("something else")

    monkeypatch.setattr(numba, "njit", no_cache)
    twice = compiled("i8(i8)")(lambda n: 2 * n)
    assert twice(21) == 42
    monkeypatch.setattr(numba, "njit", broken)
    with pytest.raises(RuntimeError, match="something else"):  # any other failure is not hidden
        compiled("i8(i8)")(lambda n: n)
