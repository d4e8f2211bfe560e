"""Leave-one-out, truth comparisons and convergence."""

import math

import numpy as np
import pytest
from _shapes import annulus

from reconstruct import Grid, Section, SliceStack
from reconstruct.analytic import Ball, Shell
from reconstruct.evaluate import convergence, dice, leave_one_out, truth_sections

GRID = Grid.covering((-1, -1, 1, 1), 0.01)


def linear_family(n):
    z = np.linspace(0, 1, n)
    return SliceStack(z, [Section.from_geometry(annulus(0.2 + 0.3 * v, 0.5 + 0.4 * v), GRID) for v in z])


def test_leave_one_out_of_a_linear_family_is_pixel_accurate():
    loo = leave_one_out(linear_family(5), scheme="linear", levels=2)
    assert [r.index for r in loo.per_section] == [1, 2, 3]
    assert loo.max <= 2 * 0.01 and loo.mean_dice > 0.97 and not loo.sampled


def test_many_sections_are_sampled_and_it_says_so():
    loo = leave_one_out(linear_family(14), scheme="linear", levels=1, max_sections=4)
    assert loo.sampled and len(loo.per_section) == 4 and loo.interior == 12


def test_dice():
    a = Section.from_geometry(annulus(0, 0.5), GRID)
    assert dice(a, a) == 1.0
    assert dice(a, Section(np.zeros(GRID.shape, bool), GRID)) == 0.0


def test_truth_sections_of_the_shell_at_coarse_pixels():
    shell = Shell()
    stack = shell.stack(0.25, 0.02)
    refined = stack.refine("chaikin", 2)
    t = truth_sections(refined, shell, 0.25)
    assert t.interior == [0.125, 0.8125] and len(t.reference) == 4
    assert t.max > t.max_interior > 0 and math.isfinite(t.reference_max)


@pytest.mark.slow
def test_convergence_of_chaikin_on_the_ball():
    # |z| <= 0.8. Measured 0.0177, 0.0106, 0.0035 (orders 0.74, 1.58; fit
    # 1.16). Pixel 0.0025: at 0.005 the finest error of (0.5, 0.25, 0.125),
    # 0.0112, is the lattice's sqrt(5) pixels around Chaikin's own 0.0092,
    # and the pixels set the order (0.84).
    study = convergence(Ball(), [0.25, 0.125, 0.0625], scheme="chaikin", levels=3, pixel_size=0.0025)
    errors = [r.max for r in study.rows]
    assert errors[0] > errors[1] > errors[2]
    assert study.fit_order >= 0.9
