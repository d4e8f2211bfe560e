"""Specks and detached bodies: what is not meshed, and why."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import Point

from reconstruct import Grid, Section, SliceStack, reconstruct
from reconstruct.errors import InputError
from reconstruct.specks import drop_specks


def test_specks_that_the_grid_does_not_resolve_are_not_meshed():
    from shapely.geometry import box

    grid = Grid.covering((-1, -1, 1, 1), 0.05)
    body = Point(0, 0).buffer(0.5)

    def grain(x):  # one pixel
        return box(x - 0.01, x - 0.01, x + 0.01, x + 0.01)

    def stack_of(*geoms):
        return SliceStack(np.arange(len(geoms)) * 0.5, [Section.from_geometry(g, grid) for g in geoms])

    # Grains on two sections that touch only at a corner: two specks.
    grains = stack_of(body.union(grain(0.8)), body.union(grain(0.85)), body)
    cleaned, specks, _ = drop_specks(grains, grains)
    assert specks == 2 and [s.n_components() for s in cleaned.sections] == [1, 1, 1]
    # A strand a pixel thin through 20 sections holds more than a speck's
    # volume: a body, kept; through 3 it does not.
    strand = stack_of(*[body.union(grain(0.8))] * 20)
    assert drop_specks(strand, strand)[1] == 0
    short = stack_of(*[body.union(grain(0.8))] * 3)
    assert drop_specks(short, short)[1] == 1
    # When every body is one, none is dropped.
    alone = stack_of(grain(0.8), grain(0.85))
    assert drop_specks(alone, alone)[1] == 0
    result = reconstruct(grains, scheme="linear", levels=1, jobs=1)
    assert result.report.mesh.components == 1 and result.report.ends.specks >= 2


def test_a_body_that_meets_no_input_section_is_not_meshed():
    grid = Grid.covering((-1, -1, 1, 1), 0.05)
    body, beside = Point(-0.4, 0).buffer(0.3), Point(0.5, 0).buffer(0.2)
    stack = SliceStack([0.0, 1.0], [Section.from_geometry(body, grid)] * 2)

    def refined(*middle):
        return SliceStack([0.0, 0.25, 0.5, 0.75, 1.0], [Section.from_geometry(g, grid) for g in (body, *middle, body)])

    # A body in the three middle sections only, beside the input's: dropped.
    ghost = refined(*[body.union(beside)] * 3)
    cleaned, specks, detached = drop_specks(ghost, stack)
    assert (specks, detached) == (0, 1)
    assert [s.n_components() for s in cleaned.sections] == [1] * 5
    assert np.array_equal(cleaned.sections[2].mask, stack.sections[0].mask)
    # Reaching the last input section, where that section shows it: kept.
    both = Section.from_geometry(body.union(beside), grid)
    reaching = SliceStack(ghost.z, [*ghost.sections[:4], both])
    shown = SliceStack([0.0, 1.0], [stack.sections[0], both])
    assert drop_specks(reaching, shown)[1:] == (0, 0)
    # At an input z, it meets the input only where it overlaps it.
    elsewhere = Section.from_geometry(body.union(Point(0.5, 0.6).buffer(0.1)), grid)
    moved = SliceStack([0.0, 1.0], [stack.sections[0], elsewhere])
    assert drop_specks(reaching, moved)[1:] == (0, 1)
    # When every body meets no input, none is dropped.
    alone = SliceStack([0.0, 1.0], [Section.from_geometry(beside, grid)] * 2)
    assert drop_specks(ghost, alone)[1:] == (0, 0)
    other = Grid.covering((-1, -1, 1, 1), 0.04)
    with pytest.raises(InputError, match="different grids"):
        drop_specks(ghost, SliceStack([0.0, 1.0], [Section.from_geometry(body, other)] * 2))


def test_a_cavity_below_the_grid_is_filled_and_a_real_one_kept():
    from shapely.geometry import Point

    grid = Grid.covering((-1, -1, 1, 1), 0.05)
    disc = Point(0, 0).buffer(0.8)

    def stack_of(holes):
        return SliceStack(np.arange(len(holes)) * 0.1, [
            Section.from_geometry(disc.difference(Point(0, 0).buffer(r)) if r else disc, grid) for r in holes])

    bubble = stack_of([0, 0, 0.03, 0, 0])  # one pixel in one section: a speck
    cleaned, specks, _ = drop_specks(bubble, bubble)
    assert specks == 1 and all(len(s.holes()) == 0 for s in cleaned.sections)
    cavity = stack_of([0, 0.3, 0.4, 0.3, 0])  # enclosed, but far above the grid's resolution
    assert drop_specks(cavity, cavity) == (cavity, 0, 0)
    dent = stack_of([0, 0, 0, 0, 0.03])  # open to the outside beyond the last section: not a cavity
    assert drop_specks(dent, dent) == (dent, 0, 0)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_the_complement_links_are_numpys(seed):
    """The compiled pairs of hole numbers against the numpy reference."""
    from reconstruct.specks import _complement_links

    rng = np.random.default_rng(seed)
    la, lb = (rng.integers(0, 6, size=(30, 40)).astype(np.int32) for _ in range(2))
    ia, ib = (np.concatenate([[0], rng.integers(0, 3, size=5)]).astype(np.int64) for _ in range(2))
    na, nb = ia[la], ib[lb]
    both = (la > 0) & (lb > 0) & ((na > 0) | (nb > 0))
    expected = [(int(a), int(b)) for a, b in np.unique(np.stack([na[both], nb[both]], axis=1), axis=0)]
    assert _complement_links((la, ia), (lb, ib)) == expected
