"""Row-by-row refinement by 1D-section interpolation (spline-rows, holder-rows)."""

import numpy as np
import pytest

from reconstruct import Grid, Section, SliceStack, analytic
from reconstruct.evaluate import truth_sections
from reconstruct.pipeline import reconstruct, refine
from reconstruct.rows import _rasterised, _row_intervals, refine_rows


def test_row_intervals_and_rasterising_are_inverse():
    rng = np.random.default_rng(1)
    for _ in range(50):
        row = rng.random(40) < 0.5
        if not row.any():
            continue
        s = _row_intervals(row, x0=-1.0, dx=0.05)
        np.testing.assert_array_equal(_rasterised(s, -1.0, 0.05, 40), row)


@pytest.mark.parametrize("scheme", ["spline-rows", "holder-rows"])
def test_input_sections_come_back_and_z_is_the_linear_schemes(scheme):
    shell = analytic.shape("shell")
    stack = shell.stack(0.125, 0.01)
    refined = refine_rows(stack, 2, scheme=scheme)
    np.testing.assert_allclose(refined.z, stack.refine("linear", 2).z)
    for i, z in enumerate(stack.z):
        j = int(np.flatnonzero(refined.z == z)[0])
        np.testing.assert_array_equal(refined.sections[j].mask, stack.sections[i].mask)


def test_empty_sections_split_the_stack_and_stay_empty():
    grid = Grid((20, 20), (0.1, 0.1), (0.0, 0.0))
    disk = np.zeros((20, 20), bool)
    disk[5:15, 5:15] = True
    empty = np.zeros((20, 20), bool)
    stack = SliceStack([0, 1, 2, 3, 4], [Section(m, grid) for m in (disk, disk, empty, disk, disk)])
    refined = refine_rows(stack, 2)
    assert [(float(z), s.is_empty) for z, s in refined if s.is_empty] == [(2.0, True)]
    # each run is refined on its own: nothing leaks towards the gap
    for _, s in refined:
        if not s.is_empty:
            np.testing.assert_array_equal(s.mask, disk)


def test_a_row_ends_where_its_boundaries_meet():
    """A shrinking disk: rows that vanish between sections end between them, not at either."""
    ball = analytic.shape("ball")
    stack = ball.stack(0.125, 0.01)
    refined = refine(stack, "spline-rows", 3)
    errors = truth_sections(refined, ball, 0.125)
    # measured 0.060 over the interior (pixel 0.01); the rows' ends are located like PCTs
    assert errors.max_interior < 0.08, errors.max_interior


def test_holder_rows_win_near_the_shells_singular_end():
    """Near x = 1, where the inner radius is sqrt(1 - x^2), the Hölder method is built for it.

    Fine sampling (h = 1/32, one level, pixel 0.005): measured max over the
    whole range 0.021 for holder-rows and 0.065 for Chaikin.
    """
    shell = analytic.shape("shell")
    stack = shell.stack(0.03125, 0.005)
    holder = truth_sections(refine(stack, "holder-rows", 1), shell, 0.03125)
    chaikin = truth_sections(refine(stack, "chaikin", 1), shell, 0.03125)
    assert holder.max < 0.5 * chaikin.max, (holder.max, chaikin.max)


def test_pipeline_meshes_a_row_scheme_watertight():
    stack = analytic.shape("torus").stack(0.1, 0.02)
    result = reconstruct(stack, scheme="spline-rows", levels=1)
    assert result.mesh.is_watertight
    assert result.report.settings.scheme == "spline-rows"
