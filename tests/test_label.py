"""The components of masks against scipy's labels, which stay the reference."""

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from scipy import ndimage as ndi

from reconstruct._label import label

_STRUCTURES = {False: ndi.generate_binary_structure(2, 1), True: ndi.generate_binary_structure(2, 2)}


@st.composite
def masks(draw):
    ny, nx = draw(st.integers(1, 50)), draw(st.integers(1, 50))
    density = draw(st.sampled_from([0.0, 0.01, 0.3, 0.5, 0.7, 0.99, 1.0]))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    mask = rng.random((ny, nx)) < density
    if draw(st.booleans()):
        mask = ndi.binary_opening(mask)
    return mask


@settings(max_examples=400, deadline=None)
@given(masks(), st.booleans(), st.booleans())
# A lone pixel, and the pattern whose background cc3d's path for bool
# input mislabelled.
@example(np.pad(np.ones((1, 1), bool), 1), False, False)
@example(np.eye(6, dtype=bool) | np.eye(6, k=2, dtype=bool), True, True)
def test_labels_are_scipys(mask, diagonal, read_only):
    expected, count = ndi.label(mask, structure=_STRUCTURES[diagonal])
    before = mask.copy()
    mask.flags.writeable = not read_only
    labels, n = label(mask, diagonal=diagonal)
    assert n == count
    assert labels.dtype == np.int32
    np.testing.assert_array_equal(labels, expected)
    np.testing.assert_array_equal(mask, before)


@pytest.mark.parametrize("shape", [(0, 0), (0, 4), (3, 0)])
def test_an_empty_grid_has_no_components(shape):
    labels, n = label(np.zeros(shape, bool), diagonal=True)
    assert n == 0 and labels.shape == shape and labels.dtype == np.int32


def test_a_mask_must_be_2d():
    with pytest.raises(ValueError, match="2D"):
        label(np.zeros((2, 2, 2), bool), diagonal=False)
