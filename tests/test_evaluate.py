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


@pytest.mark.parametrize("scheme", ["cubic", "chaikin"])
def test_leave_one_out_on_workers_is_the_serial_one(scheme):
    # The dropped sections' reconstructions as tasks of two workers, one
    # each, against all of them in this process.
    from reconstruct._workers import Workers

    stack = linear_family(6)
    serial = leave_one_out(stack, scheme=scheme, levels=2, jobs=1)
    with Workers(2, local_work=0) as workers:
        parallel = leave_one_out(stack, scheme=scheme, levels=2, jobs=workers)
    assert len(serial.per_section) == 4 and parallel.per_section == serial.per_section


def test_many_sections_are_sampled_and_it_says_so():
    loo = leave_one_out(linear_family(14), scheme="linear", levels=1, max_sections=4)
    assert loo.sampled and len(loo.per_section) == 4 and loo.interior == 12


@pytest.mark.parametrize("scheme", ["cubic", "linear"])
def test_leave_one_out_closes_what_ends_as_the_mesh_does(scheme):
    """A cavity that closes between two sections (its areas fall towards a
    tip before the next one): dropping the section after it, the metric
    average would leave half the hole there; the ends stage closes it, as
    in the mesh, and leave-one-out measures that."""
    grid = Grid.covering((-1, -1, 1, 1), 0.02)
    holes = [0.5, 0.45, 0.3, 0.0, 0.0, 0.0]  # the cavity's tip lies before z = 3
    stack = SliceStack(np.arange(6.0), [Section.from_geometry(annulus(r, 0.9) if r else annulus(0, 0.9), grid)
                                       for r in holes])
    rows = {e: {r.index: r.hausdorff for r in leave_one_out(stack, scheme=scheme, levels=2, ends=e).per_section}
            for e in ("close", "flat")}
    assert rows["flat"][3] >= 5 * 0.02  # the average's half hole
    assert rows["close"][3] <= 0.02 + 1e-9


def test_leave_one_out_drops_specks_as_the_mesh_does():
    """A grain of a few pixels in one section, that nothing continues: the
    average's remnant of it at the dropped z is a speck, not meshed."""
    from shapely.geometry import Point

    grid = Grid.covering((-1, -1, 1, 1), 0.02)
    disc = Point(0, 0).buffer(0.6)
    grain = disc.union(Point(0.85, 0.0).buffer(0.05))
    stack = SliceStack(np.arange(5.0), [Section.from_geometry(g, grid) for g in (disc, grain, disc, disc, disc)])
    row = {r.index: r.hausdorff for r in leave_one_out(stack, scheme="linear", levels=2).per_section}
    assert row[2] <= 0.02 * 2 ** 0.5 + 1e-9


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
