"""Pixel-scale debris of the refined sections: filled or dropped where no
input section implies it, kept where one does."""

import pathlib

import numpy as np
import pytest
import shapely
from scipy import ndimage
from shapely.geometry import Point

from reconstruct import Grid, Section, SliceStack, reconstruct
from reconstruct.debris import clear_debris

GRID = Grid.covering((-1, -1, 1, 1), 0.02)


def sec(geom):
    return Section.from_geometry(geom, GRID)


def debris_of(refined, stack, small=16):
    """The reference: every pixel-scale hole or part (under ``small``
    pixels, or gone after one erosion by the cross) of a refined section
    strictly between two input sections that no hole or part of either
    input section continues in (overlapping it most or, overlapping none,
    lying nearest to it within a gap's length), by scipy's labels."""
    cross = ndimage.generate_binary_structure(2, 1)
    found = 0
    z = np.asarray(stack.z)
    for zk, F in refined:
        if not z[0] < zk < z[-1] or np.isclose(zk, z).any():
            continue
        i = int(np.searchsorted(z, zk)) - 1
        reach = (z[i + 1] - z[i]) / max(stack.grid.spacing)
        for kind in ("holes", "parts"):
            labels, count = _components(F.mask, kind, cross)
            small_ones = [c for c in range(1, count + 1) if (labels == c).sum() < small
                          or not ndimage.binary_erosion(labels == c, cross).any()]
            if not small_ones:
                continue
            distance, (iy, ix) = ndimage.distance_transform_edt(labels == 0, return_indices=True)
            claimed = set()
            for k in (i, i + 1):
                inputs, n = _components(stack.sections[k].mask, kind, cross)
                for q in range(1, n + 1):
                    mine = inputs == q
                    overlap = np.bincount(labels[mine], minlength=count + 1)[1:]
                    if overlap.any():
                        claimed.add(int(np.argmax(overlap)) + 1)
                        continue
                    spot = np.unravel_index(np.argmin(np.where(mine, distance, np.inf)), mine.shape)
                    if distance[spot] <= reach:
                        claimed.add(int(labels[iy[spot], ix[spot]]))
            found += sum(c not in claimed for c in small_ones)
    return found


def _components(mask, kind, cross):
    if kind == "parts":
        return ndimage.label(mask, cross)
    labels, n = ndimage.label(~mask, np.ones((3, 3)))
    border = set(np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]]).tolist())
    inner = [k for k in range(1, n + 1) if k not in border]
    lookup = np.zeros(n + 1, labels.dtype)
    lookup[inner] = np.arange(1, len(inner) + 1)
    return lookup[labels], len(inner)


def test_a_pinhole_and_a_fragment_no_input_shows_are_cleared():
    disc = sec(Point(0, 0).buffer(0.6))
    mask = disc.mask.copy()
    mask[50, 50] = False  # a pinhole
    mask[10:12, 90:92] = True  # a fragment beside the disc
    refined = SliceStack([0.0, 0.5, 1.0], [disc, Section(mask, GRID), disc])
    stack = SliceStack([0.0, 1.0], [disc, disc])
    assert debris_of(refined, stack) == 2
    cleaned, holes, parts, volume = clear_debris(refined, stack)
    assert (holes, parts) == (1, 1) and debris_of(cleaned, stack) == 0
    assert np.array_equal(cleaned.sections[1].mask, disc.mask)
    assert volume == pytest.approx((1 - 4) * 0.02 ** 2 * 0.5)


def test_what_an_input_section_shows_stays():
    """A small part that ends in the gap, and a small hole that an input
    section has, are the inputs' own."""
    big = Point(0, 0).buffer(0.5)
    with_part = shapely.union_all([big, Point(0.8, 0).buffer(0.05)])
    with_hole = big.difference(Point(0, 0).buffer(0.04))
    for a, b in ((with_part, big), (with_hole, with_hole)):
        A, B = sec(a), sec(b)
        shrunk = A.mask.copy()
        if a is with_part:  # the part at the middle section: two pixels left of it
            shrunk[:, 85:] = False
            shrunk[50, 90:92] = True
        refined = SliceStack([0.0, 0.5, 1.0], [A, Section(shrunk, GRID), B])
        cleaned, holes, parts, _ = clear_debris(refined, SliceStack([0.0, 1.0], [A, B]))
        assert (holes, parts) == (0, 0) and cleaned.sections[1] is refined.sections[1]


@pytest.mark.slow
def test_a_real_mesh_cut_by_planes_leaves_no_debris(monkeypatch):
    """pyvista's ant cut by 24 planes across its legs: the refined sections
    hold no pixel-scale hole or part that no input section has (the
    averages leave dozens where legs meet the body)."""
    pyvista = pytest.importorskip("pyvista")
    import trimesh

    from reconstruct import pipeline
    from reconstruct.mesh import mesh_sections

    mesh = trimesh.load(pathlib.Path(pyvista.__file__).parent / "examples" / "ant.ply", process=True)
    mesh = trimesh.Trimesh(np.asarray(mesh.vertices)[:, [2, 0, 1]], mesh.faces)
    lo, hi = mesh.bounds[:, 2]
    h = (hi - lo) / 24
    z = lo + (0.5 + np.arange(24)) * h
    geoms = mesh_sections(mesh, z)
    grid = Grid.covering(shapely.total_bounds(np.asarray([g for g in geoms if not g.is_empty], dtype=object)), 0.1)
    stack = SliceStack(z, [Section.from_geometry(g, grid) for g in geoms])
    assert debris_of(reconstruct(stack, levels=2).stack, stack) == 0
    monkeypatch.setattr(pipeline, "clear_debris", lambda refined, stack: (refined, 0, 0, 0.0))
    assert debris_of(reconstruct(stack, levels=2).stack, stack) > 0  # what the test finds without the clearing
