"""Grids: construction, covering bounds, index <-> physical coordinates."""

import numpy as np
import pytest

from reconstruct import Grid


def test_covering_snaps_to_the_pixel_lattice_with_a_margin():
    g = Grid.covering((0.03, -0.21, 0.97, 0.44), 0.1)
    assert g.spacing == (0.1, 0.1)
    xmin, ymin, xmax, ymax = g.bounds
    # two pixels of margin by default, centres on multiples of the pixel size
    assert xmin <= 0.03 - 0.2 + 0.05 + 1e-12 and xmax >= 0.97 + 0.2 - 0.05 - 1e-12
    assert ymin <= -0.21 - 0.2 + 0.05 + 1e-12 and ymax >= 0.44 + 0.2 - 0.05 - 1e-12
    np.testing.assert_allclose(g.x / 0.1, np.rint(g.x / 0.1), atol=1e-9)
    np.testing.assert_allclose(g.y / 0.1, np.rint(g.y / 0.1), atol=1e-9)


def test_covering_without_margin_and_anisotropic():
    g = Grid.covering((0, 0, 1, 2), (0.25, 0.5), margin=0)
    assert g.shape == (9, 3)
    assert g.spacing == (0.25, 0.5)
    assert g.x[0] == 0 and g.x[-1] == 1 and g.y[-1] == 2


def test_index_and_physical_coordinates_round_trip():
    g = Grid((40, 30), (0.2, 0.1), (-1.0, 3.0))
    x, y = g.to_xy([0, 39, 12.5], [0, 29, 7.25])
    np.testing.assert_allclose(x, [3.0, 5.9, 3.725])
    np.testing.assert_allclose(y, [-1.0, 6.8, 1.5])
    i, j = g.to_index(x, y)
    np.testing.assert_allclose(i, [0, 39, 12.5])
    np.testing.assert_allclose(j, [0, 29, 7.25])
    assert g.pixel_area == pytest.approx(0.02)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(shape=(0, 3), spacing=(1, 1)), "shape must be two positive integers"),
        (dict(shape=(3,), spacing=(1, 1)), "shape must be two positive integers"),
        (dict(shape=(3, 3), spacing=(1, -1)), "spacing must be positive"),
        (dict(shape=(3, 3), spacing=(1, float("nan"))), "spacing must be finite"),
        (dict(shape=(3, 3), spacing=(1, 1), origin=(0, float("inf"))), "origin must be finite"),
        (dict(shape=(3, 3), spacing="ab"), "spacing must be a pair of numbers"),
    ],
)
def test_bad_grids(kwargs, message):
    with pytest.raises(ValueError, match=message):
        Grid(**kwargs)


def test_bad_covering():
    with pytest.raises(ValueError, match="bounds must be finite with min <= max"):
        Grid.covering((1, 0, 0, 1), 0.1)
    with pytest.raises(ValueError, match="pixel_size must be positive"):
        Grid.covering((0, 0, 1, 1), 0)
    with pytest.raises(ValueError, match="margin must be finite and >= 0"):
        Grid.covering((0, 0, 1, 1), 0.1, margin=-1)
    with pytest.raises(ValueError, match="too far out for pixels of 0.25"):
        Grid.covering((0, 0, 4.49423283715579e+307, 1), 0.25)
    with pytest.raises(ValueError, match="too far out"):
        Grid.covering((-1e308, 0, 1, 1), 1e-10)
