"""Dispatch of the averages and distances on the kind of set."""

import numpy as np
import pytest

from reconstruct import IntervalSet, directed_hausdorff, hausdorff, metric_average, minkowski_average


def test_numbers_and_points_average_linearly():
    assert metric_average(2.0, 6.0, 0.25) == pytest.approx(5.0)
    assert minkowski_average(2.0, 6.0, 0.25) == pytest.approx(5.0)
    p = metric_average(np.array([0.0, 4.0]), np.array([4.0, 0.0]), 0.5)
    np.testing.assert_allclose(p, [2.0, 2.0])
    assert hausdorff(np.array([0.0, 0.0]), np.array([3.0, 4.0])) == pytest.approx(5.0)
    assert hausdorff(1.0, 3.5) == pytest.approx(2.5)


def test_directed_distances_of_interval_sets():
    A = IntervalSet([(0, 1)])
    B = IntervalSet([(0, 3)])
    assert directed_hausdorff(A, B) == 0.0
    assert directed_hausdorff(B, A) == 2.0
    assert hausdorff(A, B) == 2.0


def test_mixed_kinds_are_refused():
    with pytest.raises(ValueError, match="same kind, got IntervalSet and number"):
        metric_average(IntervalSet([(0, 1)]), 1.0, 0.5)
    with pytest.raises(ValueError, match="same kind, got number and point"):
        hausdorff(1.0, np.zeros(2))


def test_weight_must_be_a_number():
    with pytest.raises(ValueError, match="weight t must be a number"):
        metric_average(1.0, 2.0, "half")


def test_unknown_set_type():
    with pytest.raises(TypeError, match="unsupported set type str"):
        metric_average("a", "b", 0.5)
