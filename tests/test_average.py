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


class _SerialWorkers:
    """Cuts work like ``count`` workers and runs the tasks here, through the
    same bits the local workers receive."""

    def __init__(self, count):
        from reconstruct._workers import Workers

        self._cut = Workers(count, local_work=0)
        self.count = count

    def split(self, n, work, **options):
        return self._cut.split(n, work, **options)

    def map(self, fn, tasks, *args):
        from reconstruct._workers import _from_bits, _OnBits, _to_bits

        return [_from_bits(_OnBits(fn)(_to_bits(t, {}), *_to_bits(args, {})), {}) for t in tasks]


@pytest.mark.parametrize("m", [1, 2, 3, 4])
@pytest.mark.parametrize("count", [1, 2, 3])
def test_spline_step_in_spans_is_the_step_round_by_round(m, count):
    """One step of the degree-m scheme on Sections, cut into spans that each
    run every round, is the step computed round by round with one metric
    average per pair, and a padded end set comes out as the same object."""
    from _shapes import annulus

    from reconstruct import Grid, Section
    from reconstruct.average import spline_step

    grid = Grid.covering((-1, -1, 1, 1), 0.04)
    shapes = [Section.from_geometry(annulus(0.1 + 0.06 * k, 0.5 + 0.1 * (k % 3)), grid) for k in range(5)]
    sets = [shapes[0]] * (m - 1) + shapes + [shapes[-1]] * (m - 1)
    # Any average but metric_average itself runs pair by pair.
    reference = spline_step(sets, m, lambda A, B, t: metric_average(A, B, t))
    spans = spline_step(sets, m, metric_average, _SerialWorkers(count))
    assert len(spans) == len(reference) == 2 * len(sets) - m
    assert all(np.array_equal(a.mask, b.mask) for a, b in zip(spans, reference))
    assert [a is b for a, b in zip(spans, spans[1:])] == [a is b for a, b in zip(reference, reference[1:])]
    assert spans[0] is shapes[0] and spans[-1] is shapes[-1]


def test_spline_steps_do_not_depend_on_the_number_of_workers():
    """The bundled shell without its section 5, where cuts that followed the
    number of workers moved 1-2 pixels in 6 of 48 layers (ties between
    equidistant nearest points on a different box)."""
    import pathlib

    from reconstruct.read import read_input
    from reconstruct.stack import SliceStack
    from reconstruct.subdivision import refine_run

    path = pathlib.Path(__file__).parent.parent / "sample_data" / "shell.json"
    stack = next(iter(read_input(path, pixel_size=0.005).stacks.values()))
    keep = [2, 3, 4, 6, 7, 8]
    sub = SliceStack(stack.z[keep], [stack.sections[k] for k in keep])
    results = [refine_run(sub.z, list(sub.sections), 2, 3, workers=w)[1]
               for w in (None, _SerialWorkers(2), _SerialWorkers(5))]
    assert len(results[0]) == 48
    for other in results[1:]:
        assert all(np.array_equal(a.mask, b.mask) for a, b in zip(results[0], other))
