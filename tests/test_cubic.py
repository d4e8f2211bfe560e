"""The cubic scheme: interpolation, accuracy against the linear scheme on
smooth families, and the correspondence and ends it shares with the others."""

import math

import numpy as np
import pytest
import shapely
from _shapes import random_blob_with_holes
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import ndimage as ndi
from scipy.spatial import cKDTree
from shapely.geometry import Point
from skimage import measure

from reconstruct import Grid, IntervalSet, Section, SliceStack, analytic, reconstruct
from reconstruct.cubic import _band, _contour_rings, _derivative_weights, _hermite, refine_cubic
from reconstruct.errors import InputError
from reconstruct.pipeline import refine
from reconstruct.section import boundary_points


def _subpixel_error(section, truth):
    """Largest distance from the section's sub-pixel boundary points to the
    true boundary, in physical units (the points of a section made from
    polygons lie on them to rounding)."""
    points, _, _ = boundary_points(section)
    return float(shapely.distance(shapely.points(points), truth.boundary).max())


def _interior_error(shape, refined, lo, hi):
    return max(_subpixel_error(F, shape.section(z)) for z, F in refined if lo <= z <= hi and not F.is_empty)


@pytest.fixture(scope="module")
def ball_runs():
    """The unit ball every 0.2 at pixel 0.004, refined by both schemes."""
    shape = analytic.shape("ball")
    stack = shape.stack(0.2, grid=shape.grid(0.004))
    return shape, stack, {s: refine(stack, s, 2) for s in ("linear", "cubic")}


def test_input_sections_are_kept(ball_runs):
    _, stack, runs = ball_runs
    refined = runs["cubic"]
    assert np.allclose(refined.z, runs["linear"].z)
    for z, S in stack:
        k = int(np.flatnonzero(np.isclose(refined.z, z))[0])
        assert refined.sections[k] is S


def test_ball_interior_far_below_linear(ball_runs):
    shape, _, runs = ball_runs
    pixel = 0.004
    # |z| <= 0.5: the chains' stencils stay clear of the poles, where the
    # radius has infinite slope.
    cubic = _interior_error(shape, runs["cubic"], -0.5, 0.5)
    linear = _interior_error(shape, runs["linear"], -0.5, 0.5)
    assert linear > 1.5 * pixel  # the frustums' sag: h^2 / 8 times the curvature
    assert cubic < 0.25 * pixel
    assert cubic < linear / 6


def test_ball_interior_error_falls_at_third_order():
    """The ball over |z| <= 0.4, cut every 0.2 and every 0.1 (pixel 0.004,
    levels 2): the tangents come from chains through interior sections
    only, and the error falls by 2^3 or more when the spacing halves
    (measured 0.085 and 0.0091 pixel, 9.3 times)."""
    shape = analytic.shape("ball")
    grid = shape.grid(0.004)
    coarse, fine = (_interior_error(shape, refine(shape.stack(h, grid=grid), "cubic", 2), -0.4, 0.4)
                    for h in (0.2, 0.1))
    assert fine * 8 <= coarse


def test_ball_volume_between_sections(ball_runs):
    """Between the sections the linear scheme loses the sag under the
    sphere; the cubic one keeps a quarter of it or less."""
    shape, stack, runs = ball_runs
    lo, hi = -0.8, 0.8
    exact = shape.volume_between(lo, hi)

    def volume(refined):
        z = np.asarray(refined.z)
        keep = (z >= lo - 1e-9) & (z <= hi + 1e-9)
        areas = np.array([S.area() for S in np.asarray(refined.sections, dtype=object)[keep]])
        return float(np.trapezoid(areas, z[keep]))

    linear, cubic = abs(volume(runs["linear"]) / exact - 1), abs(volume(runs["cubic"]) / exact - 1)
    assert linear > 0.005
    assert cubic < 0.25 * linear


def test_a_part_that_ends_is_not_moved():
    """A ball beside a larger one ends between two sections: its chains
    have no partner, and it closes as the linear scheme closes it (towards
    its skeleton, inside its footprint); the large one is refined."""
    grid = Grid.covering((-2.0, -1.0, 2.0, 1.0), 0.02)
    big = Point(-0.9, 0.0).buffer(0.8)
    small = Point(1.0, 0.0).buffer(0.3)
    stack = SliceStack([0.0, 1.0], [Section.from_geometry(big.union(small), grid),
                                    Section.from_geometry(big.buffer(-0.1), grid)])
    cubic, linear = refine_cubic(stack, 2), refine(stack, "linear", 2)
    for C, L in zip(cubic.sections, linear.sections):
        right = grid.x > 0.1
        assert np.array_equal(C.mask[:, right], L.mask[:, right])


def test_c1_across_a_section():
    """The radius of a ball's sections as a function of z has no crease at
    an input section: the one-sided slopes there agree, where the linear
    scheme's differ by the jump of its chords' slopes."""
    shape = analytic.shape("ball")
    grid = shape.grid(0.002)
    stack = shape.stack_at([-0.6, -0.3, 0.0, 0.3, 0.6], grid=grid)
    z0, step = 0.3, 0.3 / 8

    def slopes(scheme):
        refined = refine(stack, scheme, 3)
        z = np.asarray(refined.z)
        radius = {round(float(v), 6): math.sqrt(S.area() / math.pi) for v, S in zip(z, refined.sections)}
        at = lambda v: radius[round(v, 6)]  # noqa: E731
        return (at(z0) - at(z0 - step)) / step, (at(z0 + step) - at(z0)) / step

    (left_l, right_l), (left_c, right_c) = slopes("linear"), slopes("cubic")
    assert abs(left_l - right_l) > 0.15
    assert abs(left_c - right_c) < 0.25 * abs(left_l - right_l)


def test_refuses_other_kinds():
    stack = SliceStack([0.0, 1.0], [IntervalSet([(0, 1)]), IntervalSet([(0, 2)])])
    with pytest.raises(InputError, match="Sections"):
        refine_cubic(stack)


def test_pipeline_mesh_is_watertight_and_keeps_ends():
    shape = analytic.shape("ball")
    stack = shape.stack_at([-0.7, -0.35, 0.0, 0.35, 0.7], 0.02)
    result = reconstruct(stack, scheme="cubic", levels=2)
    assert result.report.mesh.watertight
    assert result.report.settings.scheme == "cubic"
    assert result.report.input_fidelity.max <= 2 * 0.02  # interpolating: about a pixel at the input z
    assert abs(result.mesh.volume / (4 / 3 * math.pi) - 1) < 0.03


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(-3, 3), min_size=2, max_size=5, unique=True).filter(
    lambda v: min(np.diff(sorted(v))) > 0.05), st.data())
def test_derivative_weights_exact_for_polynomials(nodes, data):
    nodes = np.array(sorted(nodes))
    k = data.draw(st.integers(0, len(nodes) - 1))
    coefficients = data.draw(st.lists(st.floats(-2, 2), min_size=len(nodes), max_size=len(nodes)))
    p = np.polynomial.Polynomial(coefficients)
    slope = p.deriv()(nodes[k])
    assert np.isclose(_derivative_weights(nodes, k) @ p(nodes), slope, atol=1e-6 * (1 + abs(slope)))


def test_hermite_basis():
    for tau in (0.0, 0.25, 0.5, 1.0):
        h00, h10, h01, h11 = _hermite(tau)
        assert math.isclose(h00 + h01, 1.0)
    assert _hermite(0.0) == (1.0, 0.0, 0.0, 0.0)
    assert _hermite(1.0) == (0.0, 0.0, 1.0, 0.0)


def test_drawn_contours_keep_the_linear_topology():
    """On a real structure (the plan's Tumor Bed, drawn contours) every
    refined section has the linear scheme's parts and holes, and most of
    them are moved onto the curves: all but those of the gaps where the
    structure moves, which keep their moving frame's sections."""
    from conftest import ROOT

    from reconstruct.read import read_input

    stack = read_input(ROOT / "tests" / "data" / "rtss-anonymised-plan.dcm", roi=["Tumor Bed"],
                       pixel_size=0.1).stacks["Tumor Bed"]
    from reconstruct import _links

    linear, cubic = refine(stack, "linear", 2), refine(stack, "cubic", 2)
    moving = {k for k, (a, b) in enumerate(zip(stack.sections, stack.sections[1:]))
              if _links.motion_of(a.mask, b.mask, stack.grid.spacing) is not None}
    moved, curved = 0, 0
    for z, L, C in zip(linear.z, linear.sections, cubic.sections):
        assert (C.n_components(), len(C.holes())) == (L.n_components(), len(L.holes()))
        gap = int(np.searchsorted(stack.z, z, side="right")) - 1
        if z in stack.z or gap in moving:
            continue
        curved += 1
        moved += not np.array_equal(L.mask, C.mask)
    assert curved and moved >= 0.8 * curved


@pytest.mark.parametrize("axes, offset", [((1.0, 1.0, 1.0), 0.5), ((1.0, 1.0, 1.0), 0.2), ((0.7, 0.7, 1.4), 0.6),
                                          ((1.0, 1.0, 0.5), 0.35), ((1.0, 0.6, 0.8), 0.997)])
def test_three_sections_of_an_ellipsoid_give_its_volume(axes, offset):
    """Three sections at an offset (the last, at 0.997, lies 0.002 from the
    pole): the end gaps follow the area law in the squared radius, exact for
    ellipsoids, so they neither sag nor bulge. With the chord at the end
    sections the ball lost 5 %; with a cubic in the radius the last case
    lost 10.6 %. Within 1 % of the volume."""
    shape = analytic.Ellipsoid(axes)
    c = axes[2]
    h = 2.0 * c / 3
    z = -c + (offset + np.arange(3)) * h
    stack = shape.stack_at(z, 0.005 * max(axes))
    volume = reconstruct(stack).mesh.volume
    assert volume == pytest.approx(shape.volume_between(-c, c), rel=0.01)


@pytest.mark.parametrize("sections", [3, 4, 6])
def test_an_end_gap_next_to_a_pole_follows_the_square_root(sections):
    """The ball cut 0.001 from its pole, where the radius falls like a
    square root: the end gap's squared radius is a parabola, which its
    curve reproduces (a cubic in the radius with the area law's slope came
    out 28 % over), and the volume is within 1 %. With three sections the
    whole run follows the area law, and every refined section of the end
    gap has the true radius to a pixel and a half (its area's equivalent
    radius); with more, the section next to the end keeps its chains'
    tangent (docs/cubic.md, Limits)."""
    shape = analytic.Ellipsoid((1.0, 1.0, 1.0))
    h = 2.0 / sections
    z = 0.999 - h * np.arange(sections)[::-1]
    stack = shape.stack_at(z, 0.005)
    if sections == 3:
        for zk, F in refine(stack, "cubic", 3):
            if z[-2] < zk < z[-1]:
                assert abs(math.sqrt(F.area() / math.pi) - math.sqrt(1.0 - zk * zk)) <= 1.5 * 0.005, zk
    assert reconstruct(stack).mesh.volume == pytest.approx(4.0 * math.pi / 3.0, rel=0.01)


def test_a_split_keeps_the_linear_sections_and_makes_no_handle():
    """Two balls from their joined section at z = 0.3 to their two discs at
    0.4 (pixel 0.01): the chains stop at a split, so its sections are the
    linear scheme's, and the mesh is one body of genus 0. Moved along the
    chains, the sections kept their parts and holes one by one but joined
    across the saddle into 4 handles."""
    stack = analytic.shape("twoballs").stack(0.1, 0.01)
    pair = SliceStack(stack.z[9:11], stack.sections[9:11])
    linear, cubic = refine(pair, "linear", 3), refine(pair, "cubic", 3)
    assert all(np.array_equal(L.mask, C.mask) for L, C in zip(linear.sections, cubic.sections))
    assert [c.genus for c in reconstruct(pair, ends="flat").report.mesh.per_component] == [0]


@settings(max_examples=200, deadline=None)
@given(st.integers(3, 40), st.integers(3, 40), st.floats(0.2, 0.8), st.booleans(), st.integers(0, 2**32 - 1))
def test_contour_rings_are_skimages(ny, nx, density, opened, seed):
    # Saddles included: random masks have many.
    mask = np.random.default_rng(seed).random((ny, nx)) < density
    if opened:
        mask = ndi.binary_opening(mask)
    image = np.pad(mask, 1).astype(np.float32)

    def rotated(ring):  # from its least vertex: the rings may start anywhere
        return np.roll(ring, -int(np.lexsort((ring[:, 1], ring[:, 0]))[0]), 0)

    expected = [rotated(c[:-1]) for c in measure.find_contours(image, 0.5, fully_connected="low")]
    found = [rotated(c) for c in _contour_rings(image)]
    assert len(found) == len(expected)
    for f, e in zip(found, expected):
        np.testing.assert_array_equal(f, e)


@settings(max_examples=100, deadline=None)
@given(st.integers(0, 2**32 - 1), st.floats(0.0, 4.0))
def test_the_band_is_the_dilation_of_the_moved_vertices(seed, most):
    # The reference: a maximum filter of the seeds' pixels on their box.
    rng = np.random.default_rng(seed)
    grid = Grid((30, 40), (0.1, 0.1), (0.0, 0.0))
    before = [rng.uniform([-0.2, -0.2], [4.1, 3.1], (rng.integers(1, 30), 2))]
    moved = [before[0] + rng.uniform(-1, 1, before[0].shape) * most * 0.1 * (rng.random((len(before[0]), 1)) < 0.7)]
    band = _band(grid, before, moved)
    shift = np.linalg.norm(moved[0] - before[0], axis=1)
    expected = np.zeros(grid.shape, bool)
    if (shift > 0).any():
        r = int(np.ceil(shift.max() / 0.1)) + 2
        i, j = grid.to_index(*np.concatenate([before[0][shift > 0], moved[0][shift > 0]]).T)
        i = np.clip(np.rint(i).astype(int), 0, grid.shape[0] - 1)
        j = np.clip(np.rint(j).astype(int), 0, grid.shape[1] - 1)
        seeds = np.zeros(grid.shape, bool)
        seeds[i, j] = True
        expected = ndi.maximum_filter(seeds, size=2 * r + 1, mode="constant")
    np.testing.assert_array_equal(band, expected)


def _smoothed_reference(values):
    """The ring smoothing in numpy: two binomial passes (1-4-6-4-1) by rolls."""
    for _ in range(2):
        values = (np.roll(values, 2, 0) + 4 * np.roll(values, 1, 0) + 6 * values + 4 * np.roll(values, -1, 0)
                  + np.roll(values, -2, 0)) / 16
    return values


def _crossing_reference(ring, normal, chord, ok, along, reach=3):
    """The crossings of _crossing in numpy, by rolls of the chord points."""
    best = along.copy()
    gap = np.full(len(ring), np.inf)
    shifted = {j: (np.roll(chord, -j, 0), np.roll(ok, -j)) for j in range(-reach, reach + 1)}
    for j in range(-reach, reach):
        (p, p_ok), (q, q_ok) = shifted[j], shifted[j + 1]
        d = q - p
        rel = p - ring
        det = normal[:, 0] * d[:, 1] - normal[:, 1] * d[:, 0]
        good = ok & p_ok & q_ok & (np.abs(det) > 1e-3 * np.linalg.norm(d, axis=1))
        safe = np.where(good, det, 1.0)
        s = (rel[:, 0] * d[:, 1] - rel[:, 1] * d[:, 0]) / safe
        u = (rel[:, 0] * normal[:, 1] - rel[:, 1] * normal[:, 0]) / safe
        good &= (u >= 0.0) & (u <= 1.0)
        nearer = good & (np.abs(s - along) < gap)
        best[nearer], gap[nearer] = s[nearer], np.abs(s - along)[nearer]
    return best


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 40), st.integers(0, 2**32 - 1))
def test_the_compiled_ring_kernels_are_the_numpy_ones_bit_for_bit(n, seed):
    # Rings down to one vertex (the rolls wrap around more than once), a
    # noisy circle's chord points beside it, and some segments along the
    # normal or of no length.
    from reconstruct.cubic import _crossing, _smoothed

    rng = np.random.default_rng(seed)
    angle = np.sort(rng.uniform(0, 2 * np.pi, n))
    ring = np.column_stack([np.cos(angle), np.sin(angle)]) * 10
    normal = ring / 10 + rng.normal(0, 0.05, (n, 2))
    normal /= np.linalg.norm(normal, axis=1)[:, None]
    chord = ring + normal * rng.normal(0, 0.5, (n, 1)) + rng.normal(0, 0.2, (n, 2))
    chord[rng.random(n) < 0.1] = chord[0]
    ok = rng.random(n) < 0.8
    along = np.einsum("ij,ij->i", chord - ring, normal)
    for values in (ring, along):
        assert np.array_equal(_smoothed(values), _smoothed_reference(values))
    got = _crossing(ring, normal, chord, ok, along)
    assert np.array_equal(got, _crossing_reference(ring, normal, chord, ok, along))


@pytest.mark.parametrize("seed", range(5))
def test_the_compiled_side_test_is_the_numpy_one(seed):
    """_Boundary.inside against its numpy reference: the pixel a point falls
    in, or within reach of the nearest boundary point the side of its
    tangent line."""
    from reconstruct._tolerances import CUBIC_TANGENT_REACH
    from reconstruct.cubic import _Boundary

    rng = np.random.default_rng(seed)
    grid = Grid.covering((-1.2, -1.2, 1.2, 1.2), 0.02)
    b = _Boundary(Section.from_geometry(random_blob_with_holes(rng), grid))
    x = rng.uniform(-1.3, 1.3, (4000, 2))
    d, near = b.tree.query(x)
    i, j = grid.to_index(x[:, 0], x[:, 1])
    i = np.clip(np.rint(i).astype(int), 0, grid.shape[0] - 1)
    j = np.clip(np.rint(j).astype(int), 0, grid.shape[1] - 1)
    want = b.section.mask[i, j]
    close = d < CUBIC_TANGENT_REACH * max(grid.spacing)
    want[close] = np.einsum("ij,ij->i", x[close] - b.points[near[close]], b.normals[near[close]]) < 0.0
    assert np.array_equal(b.inside(x), want) and np.array_equal(b.inside(x, (d, near)), want)


@pytest.mark.parametrize("seed", range(5))
def test_the_facing_search_is_the_brute_force_one(seed):
    """_Boundary.facing against a search of every boundary point: the
    nearest whose normal agrees (ties aside, the same distance), -1 where
    none does; with normals that disagree with most of the boundary, so
    that the search past the nearest candidates runs, and among a subset
    of the points."""
    from reconstruct.cubic import _CANDIDATES, _Boundary

    rng = np.random.default_rng(seed)
    grid = Grid.covering((-1.2, -1.2, 1.2, 1.2), 0.02)
    b = _Boundary(Section.from_geometry(random_blob_with_holes(rng), grid))
    x = rng.uniform(-1.3, 1.3, (3000, 2))
    angle = rng.uniform(0, 2 * np.pi, len(x))
    normal = np.column_stack([np.cos(angle), np.sin(angle)])
    normal[:1000] = -b.normals[b.tree.query(x[:1000])[1]]  # their nearest boundary faces the other way
    # Some points' nearest candidates all face the other way: the search
    # past them runs.
    past = b.tree.query(x[:1000], k=_CANDIDATES)[1]
    assert (np.einsum("pck,pk->pc", b.normals[past], normal[:1000]) <= 0).all(axis=1).any()
    subset = np.flatnonzero(rng.random(len(b.points)) < 0.3)
    for keep in (None, subset):
        among = np.arange(len(b.points)) if keep is None else keep
        got = b.facing(x, normal) if keep is None else b.facing(x, normal, keep, cKDTree(b.points[keep]))
        d2 = ((x[:, None, :] - b.points[among][None]) ** 2).sum(axis=2)
        d2[np.einsum("qk,pk->pq", b.normals[among], normal) <= 0.0] = np.inf
        best = d2.min(axis=1)
        found = np.isfinite(best)
        assert np.array_equal(got >= 0, found)
        assert np.isin(got[found], among).all()
        at = np.searchsorted(among, got[found])
        assert np.array_equal(d2[np.flatnonzero(found), at], best[found])
