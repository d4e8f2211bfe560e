"""Links between sections: which part continues where, and the averages
that follow them. Tolerances are in pixels H of the grid."""

import numpy as np
import pytest
import shapely
from _shapes import random_blob_with_holes
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import ndimage as ndi
from shapely.geometry import Point

from reconstruct import Grid, Section, SliceStack, _links, hausdorff, linked_average, metric_average, reconstruct
from reconstruct.analytic import shape

H = 0.01
GRID = Grid.covering((-2.0, -1.0, 2.0, 1.0), H)


def sec(geom, grid=GRID):
    return Section.from_geometry(geom, grid)


def groups_of(A, B, link_distance=1.5):
    return _links.groups(_links.parts_of(A.mask), _links.parts_of(B.mask), A.grid.spacing, link_distance)


# --- the rule ------------------------------------------------------------------------


def test_overlap_links_and_a_part_without_counterpart_ends():
    big = Point(-1, 0).buffer(0.6)
    A = sec(big.union(Point(1.2, 0).buffer(0.2)))
    B = sec(big.buffer(-0.05))
    assert groups_of(A, B) == [([0], [0]), ([1], [])]  # the small disc ends


def test_a_near_part_continues_and_a_far_one_ends():
    A = sec(Point(0, 0).buffer(0.2))
    near, far = sec(Point(0.55, 0).buffer(0.2)), sec(Point(0.75, 0).buffer(0.2))  # gaps 0.15 and 0.35
    assert groups_of(A, near) == [([0], [0])]
    assert groups_of(A, far) == [([0], []), ([], [0])]
    assert groups_of(A, far, link_distance=2.5) == [([0], [0])]  # the one threshold
    assert groups_of(A, near, link_distance=0.0) == [([0], []), ([], [0])]


def test_merges_and_splits_are_one_group():
    A = sec(Point(-0.3, 0).buffer(0.25).union(Point(0.3, 0).buffer(0.25)))
    B = sec(Point(0, 0).buffer(0.5))
    assert groups_of(A, B) == [([0, 1], [0])]
    assert groups_of(B, A) == [([0], [0, 1])]


def test_specks_follow_their_nearest_part():
    speck = shapely.box(1.0, 0.5, 1.02, 0.52)  # 4 pixels, far from everything
    A = sec(Point(0, 0).buffer(0.4).union(speck))
    B = sec(Point(0, 0).buffer(0.35))
    assert groups_of(A, B) == [([0, 1], [0])]


# --- the averages ----------------------------------------------------------------------


def test_one_body_that_continues_is_the_plain_metric_average():
    A, B = sec(Point(0, 0).buffer(0.6)), sec(Point(0.1, 0).buffer(0.4))
    for t in (0.25, 0.5, 0.75):
        assert np.array_equal(linked_average(A, B, t).mask, metric_average(A, B, t).mask)


def test_a_merge_is_averaged_body_by_body():
    """Two discs that overlap in A and lie apart in B (radius 0.55 at
    x = ±0.45, radius 0.45 at ±0.5). A is the union of two overlapping
    bodies, each averaged with its own disc: the result is the union of the
    discs' averages (radius 0.45 + 0.1 t at ±(0.5 − 0.05 t)), joined while
    those overlap (t > 1/3). The plain metric average cracks A along the
    line between the discs' shares, (1 − t) 0.1 wide."""
    discs = [(Point(-0.45, 0).buffer(0.55), Point(-0.5, 0).buffer(0.45)),
             (Point(0.45, 0).buffer(0.55), Point(0.5, 0).buffer(0.45))]
    A = sec(shapely.union_all([a for a, _ in discs]))
    B = sec(shapely.union_all([b for _, b in discs]))
    pb = _links.parts_of(B.mask)
    bodies = _links.bodies(A.mask, [pb.mask([0]), pb.mask([1])], GRID.spacing)
    assert np.array_equal(bodies[0] | bodies[1], A.mask)
    assert all(np.count_nonzero(b & sec(a).mask) >= 0.99 * np.count_nonzero(sec(a).mask) for b, (a, _) in
               zip(bodies, discs))  # each holds its own disc
    for t in (0.9, 0.75, 0.5, 0.25):
        C = linked_average(A, B, t)
        truth = sec(shapely.union_all([Point(x * (0.5 - 0.05 * t), 0).buffer(0.45 + 0.1 * t) for x in (-1, 1)]))
        assert C.n_components() == truth.n_components() == (1 if t > 1 / 3 else 2)
        assert hausdorff(C, truth) <= 1.5 * H
        assert hausdorff(linked_average(B, A, 1 - t), C) == 0  # a split is the same average
    assert metric_average(A, B, 0.5).n_components() == 2  # cracked 5 pixels wide


def test_a_speck_of_a_split_stays_where_it_is():
    A = sec(Point(0, 0).buffer(0.6))
    speck = shapely.box(0.3, 0.3, 0.32, 0.32)
    B = sec(shapely.union_all([Point(-0.3, 0).buffer(0.25), Point(0.3, 0).buffer(0.25), speck]))
    C = linked_average(A, B, 0.5)
    assert C.n_components() == 1 and not np.any(sec(speck).mask & ~C.mask)  # it takes no body of its own


def test_a_part_without_counterpart_closes_in_its_footprint():
    small = Point(1.2, 0).buffer(0.2)
    A = sec(Point(-1, 0).buffer(0.6).union(small))
    B = sec(Point(-1, 0).buffer(0.6))
    footprint = sec(small).mask
    right = GRID.shape[1] // 2
    sizes = []
    for t in (1.0, 0.875, 0.75, 0.625, 0.5, 0.25):
        C = linked_average(A, B, t).mask
        part = C[:, right:]
        assert not np.any(part & ~footprint[:, right:])  # never moves towards the other body
        sizes.append(int(np.count_nonzero(part)))
    assert sizes == sorted(sizes, reverse=True) and sizes[-1] == 0 and 0 < sizes[-2] <= 2  # a seed at 1/2


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from([0.25, 0.5, 0.75]))
def test_what_both_hold_stays(seed, t):
    rng = np.random.default_rng(seed)
    A = sec(shapely.affinity.translate(random_blob_with_holes(rng), -0.6, 0))
    B = sec(shapely.affinity.translate(random_blob_with_holes(rng), rng.uniform(-0.2, 1.0), 0))
    C = linked_average(A, B, t)
    assert not np.any(A.mask & B.mask & ~C.mask)


@settings(max_examples=15, deadline=None)
@given(st.floats(0.05, 0.12), st.floats(2.1, 2.9), st.floats(0, 2 * np.pi))
def test_a_stack_of_translations_is_reproduced(r, apart, angle):
    """Discs of radius r, each the last moved by ``apart`` radii (they do
    not overlap; the gap is within the default link distance): every
    refined section is the moved disc, to a pixel or two."""
    grid = Grid.covering((-1.5, -1.2, 1.5, 1.2), H)
    step = apart * r * np.array([np.cos(angle), np.sin(angle)])
    z = np.arange(4) * 0.1
    stack = SliceStack(z, [sec(Point(*((k - 1.5) * step)).buffer(r), grid) for k in range(4)])
    for zk, F in stack.refine("linear", 2):
        truth = sec(Point(*((zk / 0.1 - 1.5) * step)).buffer(r), grid)
        assert hausdorff(F, truth) <= 2.3 * H


@settings(max_examples=10, deadline=None)
@given(st.lists(st.tuples(st.floats(-1.6, 1.6), st.floats(-0.7, 0.7), st.floats(0.08, 0.25)), min_size=1, max_size=4),
       st.lists(st.tuples(st.floats(-1.6, 1.6), st.floats(-0.7, 0.7), st.floats(0.08, 0.25)), min_size=1, max_size=4))
def test_no_ghost_leaves_its_group(discs_a, discs_b):
    """Every part of an average lies within the hulls of the groups of
    linked parts (or, closing, in its own footprint), and the result does
    not depend on the order of the parts. A part lies within one hull
    unless two hulls touch: the two groups' averages may then join."""
    geoms = [shapely.union_all([Point(x, y).buffer(r) for x, y, r in d]) for d in (discs_a, discs_b)]
    A, B = sec(geoms[0]), sec(geoms[1])
    pa, pb = _links.parts_of(A.mask), _links.parts_of(B.mask)
    hulls = []
    for ga, gb in _links.groups(pa, pb, GRID.spacing, 1.5):
        both = np.zeros(GRID.shape, bool)
        if ga:
            both |= pa.mask(ga)
        if gb:
            both |= pb.mask(gb)
        hull = sec(Section(both, GRID).to_geometry().convex_hull).mask
        hulls.append(ndi.binary_dilation(hull, iterations=2))
    within = np.logical_or.reduce(hulls)
    for t in (0.25, 0.5, 0.75):
        C = linked_average(A, B, t)
        assert not np.any(C.mask & ~within), f"a part at t = {t} leaves every group's hull"
        reordered = [shapely.union_all([Point(x, y).buffer(r) for x, y, r in reversed(d)]) for d in (discs_a, discs_b)]
        assert np.array_equal(linked_average(sec(reordered[0]), sec(reordered[1]), t).mask, C.mask)


# --- in the pipeline ---------------------------------------------------------------------


@pytest.mark.parametrize("name", ["beside", "tube", "branch"])
def test_new_shapes_are_meshed_as_their_bodies(name):
    sh = shape(name)
    stack = sh.stack(0.125, 0.02)
    bodies = {"beside": 2, "tube": 1, "branch": 1}[name]
    one = reconstruct(stack, levels=2, jobs=1)
    assert sum(c.volume > 0 for c in one.report.mesh.per_component) == bodies
    two = reconstruct(stack, levels=2, jobs=2)
    assert np.array_equal(one.mesh.faces, two.mesh.faces) and np.array_equal(one.mesh.vertices, two.mesh.vertices)


def test_two_balls_part_between_the_sections_where_they_do():
    """Two balls of radius 0.6 at x = ±0.5, cut at z = 0.3 (joined) and 0.4
    (apart), pixel 0.005: their sections part at z = sqrt(0.11) = 0.3317.
    The refined sections part within an eighth of the spacing of it, and
    each is the true section to a pixel and a half. The plain metric
    average parts them next to the joined section, 0.025 early, with
    3-pixel errors."""
    sh, pixel = shape("twoballs"), 0.005
    stack = sh.stack(0.1, pixel)
    saddle = np.sqrt(0.6**2 - 0.5**2)
    for average in (linked_average, metric_average):
        refined = stack.refine("linear", 3, average=average, jobs=1)
        zs = [z for z in refined.z if 0.3 - 1e-9 <= z <= 0.4 + 1e-9]
        counts = [refined.at(z).n_components() for z in zs]
        last_joined = max(k for k, n in enumerate(counts) if n == 1)
        assert set(counts[last_joined + 1:]) == {2}
        parted = 0.5 * (zs[last_joined] + zs[last_joined + 1])
        worst = max(hausdorff(refined.at(z), sec(sh.section(z), stack.grid)) for z in zs)
        good = (abs(parted - saddle) <= 0.1 / 8, worst <= 1.5 * pixel)
        assert good == ((True, True) if average is linked_average else (False, False))


def test_a_thin_tilted_tube_stays_round():
    """Its sections do not overlap: signed distances break it apart, and the
    metric average of whole sections pulls each towards the near side of the
    next (half the radius, 0.02, off); the linked average keeps every
    refined section the true ellipse to 2 pixels (pixel 0.005)."""
    sh, pixel = shape("tube"), 0.005
    stack = sh.stack(0.125, pixel)
    refined = stack.refine("chaikin", 2)
    worst = max(hausdorff(F, sec(sh.section(float(z)), stack.grid)) for z, F in refined)
    assert worst <= 2 * pixel
    plain = stack.refine("chaikin", 2, average=metric_average)
    assert max(hausdorff(F, sec(sh.section(float(z)), stack.grid)) for z, F in plain) >= 2 * worst


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**32 - 1), st.floats(0.2, 0.8))
def test_parts_areas_centroids_and_extents_are_numpys_bit_for_bit(seed, fill):
    """The compiled sums against the numpy reference: bincount over the
    labels with the pixels' rows and columns as weights, and scipy's
    ``find_objects`` for the parts' extents."""
    rng = np.random.default_rng(seed)
    mask = np.zeros((70, 70), bool)
    h, w = rng.integers(1, 60, size=2)
    r0, c0 = rng.integers(0, 10, size=2)
    mask[r0:r0 + h, c0:c0 + w] = rng.random((h, w)) < fill
    parts = _links.parts_of(mask)
    rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    if rows.size == 0:
        assert parts.count == 0
        return
    box = mask[rows[0]:rows[-1] + 1, cols[0]:cols[-1] + 1]
    label, count = ndi.label(box, structure=ndi.generate_binary_structure(2, 1))
    flat = label.ravel()
    area = np.bincount(flat, minlength=count + 1)[1:]
    ii, jj = np.indices(label.shape)
    centroid = np.stack([np.bincount(flat, ii.ravel(), count + 1)[1:], np.bincount(flat, jj.ravel(), count + 1)[1:]],
                        axis=1) / area[:, None] + [rows[0], cols[0]]
    assert parts.count == count and np.array_equal(parts.area, area)
    assert np.array_equal(parts.centroid, centroid)
    extent = [(r.start + rows[0], r.stop - 1 + rows[0], c.start + cols[0], c.stop - 1 + cols[0])
              for r, c in ndi.find_objects(label)]
    assert np.array_equal(parts.extent, np.array(extent, np.int64).reshape(-1, 4))
    assert np.array_equal(parts.label, label) and np.array_equal(parts.mask(list(range(count))), mask)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_the_overlap_pairs_are_numpys(seed):
    """The compiled pairs against the numpy reference: the unique codes of
    the pixels where both labels are set, on views as the boxes give them."""
    rng = np.random.default_rng(seed)
    la = rng.integers(0, rng.integers(1, 6), size=(40, 50)).astype(np.int32)
    lb = rng.integers(0, rng.integers(1, 6), size=(40, 50)).astype(np.int32)
    va, vb = la[3:, 5:-2], lb[:-3, 7:]
    both = (va > 0) & (vb > 0)
    expected = [(int(a), int(b)) for a, b in np.unique(np.stack([va[both], vb[both]], axis=1), axis=0)]
    assert _links.label_pairs(va, vb, np.arange(la.max() + 1), np.arange(lb.max() + 1)) == expected


def test_a_part_that_moves_is_moved_in_every_pair():
    """The motion test on every pair of the refinement: a tilted
    cylinder's sections, translates of each other, are averaged in their
    moving frame everywhere."""
    from reconstruct.analytic import TiltedTube

    class Cylinder(TiltedTube):  # radius 0.25, its axis moving 0.6 per unit z
        radius, slope, start = 0.25, 0.6, -0.3
        bounds = (-0.6, -0.25, 0.6, 0.25)

    found = []

    def motion_of(a, b, spacing, real=_links.motion_of):
        found.append(real(a, b, spacing))
        return found[-1]

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(_links, "motion_of", motion_of)
        Cylinder().stack_at(np.linspace(0.0, 1.0, 6), 0.005).refine("linear", 3, jobs=1)
    assert found and all(m is not None for m in found)
