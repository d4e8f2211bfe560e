"""SliceStack: validation, runs and gaps, and the metric interpolant ``at``."""

import numpy as np
import pytest
from _shapes import annulus, disk

from reconstruct import Grid, IntervalSet, Section, SliceStack, hausdorff, metric_average

GRID = Grid.covering((-1, -1, 1, 1), 0.02)


def sec(geom, grid=GRID):
    return Section.from_geometry(geom, grid)


EMPTY = Section(np.zeros(GRID.shape, bool), GRID)


@pytest.mark.parametrize(
    "z, message",
    [
        ([0.0, 1.0, 1.0], r"z\[2\] = 1.0 repeats z\[1\] = 1.0"),
        ([0.0, 2.0, 1.0], r"z\[2\] = 1.0 is below z\[1\] = 2.0"),
        ([0.0, float("nan"), 1.0], r"z\[1\] is nan"),
        ([0.0, float("inf"), 1.0], r"z\[1\] is inf"),
    ],
)
def test_bad_z_names_the_index(z, message):
    with pytest.raises(ValueError, match=message):
        SliceStack(z, [sec(disk(0.3))] * 3)


def test_bad_stacks():
    with pytest.raises(ValueError, match="3 z values but 2 sections"):
        SliceStack([0, 1, 2], [sec(disk(0.3))] * 2)
    other = Section.from_geometry(disk(0.3), Grid.covering((-1, -1, 1, 1), 0.05))
    with pytest.raises(ValueError, match=r"sections\[1\] \(z = 1.0\) is on a different grid"):
        SliceStack([0, 1], [sec(disk(0.3)), other])
    with pytest.raises(ValueError, match=r"sections\[1\] is a IntervalSet, sections\[0\] a Section"):
        SliceStack([0, 1], [sec(disk(0.3)), IntervalSet([(0, 1)])])
    with pytest.raises(ValueError, match="no sections"):
        SliceStack([], [])


def test_runs_split_at_empty_sections():
    s = [EMPTY, sec(disk(0.3)), sec(disk(0.4)), EMPTY, sec(disk(0.2)), None]
    stack = SliceStack(np.arange(6.0), s)
    assert stack.runs() == [(1, 3), (4, 5)]
    refined = stack.refine("chaikin", 2)
    # the empty sections stay, the runs are refined on their own and keep their ends
    assert refined.z[0] == 0.0 and refined.sections[0] is EMPTY
    assert refined.runs()[0][0] == 1 and refined.z[1] == 1.0
    first, second = refined.runs()
    assert refined.z[first[1] - 1] == 2.0
    assert second[1] - second[0] == 1 and refined.z[second[0]] == 4.0  # a lone section stays as it is
    assert refined.sections[-1] is None


def test_at_is_the_metric_interpolant():
    A, B = sec(annulus(0.2, 0.6)), sec(annulus(0.4, 0.9))
    stack = SliceStack([1.0, 3.0], [A, B])
    assert stack.at(1.0) is A and stack.at(3.0) is B
    # z = 1.5 lies a quarter of the way: A weighs 3/4
    assert stack.at(1.5) == metric_average(A, B, 0.75)
    assert hausdorff(stack.at(2.0), sec(annulus(0.3, 0.75))) <= 1.5 * 0.02
    with pytest.raises(ValueError, match=r"z = 3.5 is outside the stack's range \[1.0, 3.0\]"):
        stack.at(3.5)


def test_at_next_to_an_empty_section_is_empty():
    stack = SliceStack([0.0, 1.0, 2.0], [sec(disk(0.3)), sec(disk(0.4)), EMPTY])
    assert stack.at(1.5).is_empty
    assert stack.at(1.0) == sec(disk(0.4))


def test_interval_sets_stack_and_refine():
    stack = SliceStack([0.0, 1.0, 2.0], [IntervalSet([(0, 1), (2, 3)]), IntervalSet([(0, 3)]), IntervalSet([(1, 2)])])
    refined = stack.refine("chaikin", 3)
    assert len(refined) > len(stack)
    assert refined.sections[0] == stack.sections[0] and refined.sections[-1] == stack.sections[-1]
    # the measure is linear along every average, so it follows the scalar scheme
    measures = SliceStack(stack.z, [s.measure() for s in stack.sections]).refine("chaikin", 3)
    np.testing.assert_allclose([s.measure() for s in refined.sections], measures.sections, atol=1e-12)


@pytest.mark.parametrize("spacing, pixel, levels", [(3.0, 1.0, 1), (3.0, 2.0, 0), (3.0, 0.2, 3), (1.0, 1.0, 0),
                                                    (0.5, 1.0, 0), (3.0, 0.7, 2), (3.0, 0.3, 3), (3.0, 0.75, 2),
                                                    (3.0, 1.5, 1), (2.6, 0.65, 2)])
def test_default_levels_bring_the_refined_spacing_to_the_pixel_and_no_finer(spacing, pixel, levels):
    from reconstruct.stack import default_levels

    z = 0.1 + spacing * np.arange(3)  # decimal z, whose gaps round in floats
    assert default_levels(z, pixel) == levels
    refined = spacing / 2 ** levels
    assert levels == 3 or 1 <= refined / pixel < 2 or (levels == 0 and spacing < 2 * pixel)


def test_the_pipeline_records_levels_chosen_from_the_data():
    from reconstruct import reconstruct

    grid = Grid.covering((-1.2, -1.2, 1.2, 1.2), 0.1)
    stack = SliceStack([0.0, 0.4, 0.8], [Section.from_geometry(disk(r), grid) for r in (1.0, 0.9, 0.8)])
    chosen = reconstruct(stack, scheme="linear").report.settings
    assert (chosen.levels, chosen.levels_from_data) == (2, True)
    given = reconstruct(stack, scheme="linear", levels=1).report.settings
    assert (given.levels, given.levels_from_data) == (1, False)
