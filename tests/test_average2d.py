"""The 2D metric average of Sections, against analytic shapes and properties.

Tolerances are stated in pixels h of the grid. The continuous answers:
the metric average of two concentric annuli (radii r1 < R1, r2 < R2) is
the annulus with radii (t r1 + (1-t) r2, t R1 + (1-t) R2), and the same
holds for the survey shell's half-annuli.
"""

import itertools

import numpy as np
import pytest
from _shapes import annulus, annulus_perimeter, disk, half_annulus, random_blob_with_holes, random_star
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import ndimage as ndi
from scipy.spatial.distance import directed_hausdorff as brute_directed
from shapely.geometry import MultiPolygon, Point, box

from reconstruct import Grid, Section, _average2d, directed_hausdorff, hausdorff, metric_average, minkowski_average

H = 0.01
GRID = Grid.covering((-1.0, -1.0, 1.0, 1.0), H)
WEIGHTS = (0.25, 0.5, 0.75)

# (r1, R1, r2, R2): overlapping, nested, disks, B inside A's hole (the
# average then has a hole neither operand has there), A inside B's hole,
# a thin difference of radii, a hole against a disk.
ANNULI = [
    (0.3, 0.8, 0.5, 0.9),
    (0.2, 0.5, 0.4, 0.95),
    (0.0, 0.5, 0.0, 0.9),
    (0.6, 0.7, 0.1, 0.3),
    (0.1, 0.35, 0.45, 0.9),
    (0.15, 0.6, 0.35, 0.7),
    (0.0, 0.334, 0.0, 0.321),
    (0.3, 0.685, 0.0, 0.081),
    (0.05, 0.46, 0.2, 0.41),
]


def sec(geom, grid=GRID):
    return Section.from_geometry(geom, grid)


@pytest.mark.parametrize("radii", ANNULI)
@pytest.mark.parametrize("t", WEIGHTS)
def test_average_of_concentric_annuli(radii, t):
    r1, R1, r2, R2 = radii
    C = metric_average(sec(annulus(r1, R1)), sec(annulus(r2, R2)), t)
    r, R = t * r1 + (1 - t) * r2, t * R1 + (1 - t) * R2
    assert hausdorff(C, sec(annulus(r, R))) <= 1.5 * H
    # no drift: neither eroded nor dilated, to a quarter pixel on average
    assert abs(C.area() - np.pi * (R * R - r * r)) <= 0.25 * H * annulus_perimeter(r, R)
    # gap-free: exactly the one hole of the annulus, no pinholes
    assert len(C.holes()) == (1 if r > 0 else 0)


@pytest.mark.parametrize("radii", ANNULI[:4])
def test_annuli_on_an_anisotropic_grid(radii):
    grid = Grid.covering((-1.0, -1.0, 1.0, 1.0), (0.008, 0.012))
    r1, R1, r2, R2 = radii
    for t in WEIGHTS:
        C = metric_average(sec(annulus(r1, R1), grid), sec(annulus(r2, R2), grid), t)
        r, R = t * r1 + (1 - t) * r2, t * R1 + (1 - t) * R2
        assert hausdorff(C, sec(annulus(r, R), grid)) <= 1.5 * 0.012


@pytest.mark.parametrize("x1, x2", [(0.0, 0.125), (0.125, 0.25), (0.5, 0.625), (0.0, 0.5), (0.75, 0.875)])
def test_average_of_shell_half_annuli(x1, x2):
    # F(x) = {(y, z): z <= 0, 1 - x^2 <= y^2 + z^2 <= 1.2 - x^2}
    grid = Grid.covering((-1.15, -1.15, 1.15, 0.05), H)
    radii = lambda x: (np.sqrt(1 - x * x), np.sqrt(1.2 - x * x))  # noqa: E731
    (ra, Ra), (rb, Rb) = radii(x1), radii(x2)
    A, B = sec(half_annulus(ra, Ra), grid), sec(half_annulus(rb, Rb), grid)
    for t in WEIGHTS:
        expected = sec(half_annulus(t * ra + (1 - t) * rb, t * Ra + (1 - t) * Rb), grid)
        assert hausdorff(metric_average(A, B, t), expected) <= 1.5 * H


@pytest.mark.parametrize("known_depths", [True, False])
def test_no_drift_along_a_chain_of_averages(known_depths):
    # C_{k+1} = C_k (+)_1/2 R_{k+1}, as subdivision averages its own output.
    # Sections from polygons carry what their pixels lose (how far each
    # boundary centre lies inside the true boundary) from average to
    # average; sections from bare masks cannot.
    def ring(r, R):
        S = sec(annulus(r, R))
        return S if known_depths else Section(S.mask, GRID)

    radii = [(0.2 + 0.02 * k, 0.6 + 0.015 * k) for k in range(11)]
    C = ring(*radii[0])
    r, R = radii[0]
    for rk, Rk in radii[1:]:
        C = metric_average(C, ring(rk, Rk), 0.5)
        r, R = 0.5 * r + 0.5 * rk, 0.5 * R + 0.5 * Rk
        assert abs(C.area() - np.pi * (R * R - r * r)) <= 0.25 * H * annulus_perimeter(r, R)
    assert hausdorff(C, sec(annulus(r, R))) <= 1.5 * H
    # Pixel-exact with depths: every pixel decided as the exact annulus
    # decides it but for centres within a twentieth of a pixel of its
    # boundary (measured 0.011 px; 0.18 px from bare masks).
    x, y = np.meshgrid(GRID.x, GRID.y)
    rho = np.hypot(x, y)
    wrong = C.mask != ((rho >= r) & (rho <= R))
    off = np.minimum(abs(rho - r), abs(rho - R))[wrong]
    assert off.max() <= (0.05 if known_depths else 0.25) * H


def test_sections_from_polygons_know_how_deep_their_boundary_pixels_lie():
    edge = sec(disk(0.4567))._known_edge()
    rows, cols = np.unravel_index(edge.flat, GRID.shape)
    x, y = GRID.to_xy(rows, cols)
    # disk() has 256 segments per quarter circle: within 2e-5 of the circle
    np.testing.assert_allclose(edge.depth, 0.4567 - np.hypot(x, y), atol=2e-5)
    # sections made from bare masks do not, and still average (both ways)
    bare = Section(sec(disk(0.3)).mask, GRID)
    assert bare._known_edge() is None
    C = metric_average(bare, sec(disk(0.5)), 0.5)
    assert hausdorff(C, sec(disk(0.4))) <= 1.5 * H


def random_pair(seed, shape=random_blob_with_holes):
    rng = np.random.default_rng(seed)
    return sec(shape(rng)), sec(shape(rng))


def fine_grid(grid, k=4):
    """The grid with k x k sub-pixels in every pixel of ``grid``."""
    (dy, dx), (y0, x0) = grid.spacing, grid.origin
    return Grid((grid.shape[0] * k, grid.shape[1] * k), (dy / k, dx / k),
                (y0 - dy * (k - 1) / (2 * k), x0 - dx * (k - 1) / (2 * k)))


def pinholes(C, geom_a, geom_b, t, k=4):
    """Holes of C under 4 pixels that are not in the metric average at all.

    The metric average has genuine thin holes and cracks (a hole or a bay
    of A covered by B has a child scaled by t about its medial axis, which
    tapers below a pixel somewhere). A small hole is a gap of the
    discretisation when the same average computed on a k times finer grid
    covers every one of its sub-pixels.
    """
    labels, n = ndi.label(~C.mask, structure=np.ones((3, 3)))
    sizes = np.bincount(labels.ravel(), minlength=n + 1)
    small = [q for q in range(1, n + 1) if sizes[q] < 4]
    if not small:
        return []
    fine = fine_grid(C.grid, k)
    F = metric_average(Section.from_geometry(geom_a, fine), Section.from_geometry(geom_b, fine), t).mask
    covered = F.reshape(C.grid.shape[0], k, C.grid.shape[1], k).all(axis=(1, 3))
    return [q for q in small if covered[labels == q].all()]


# Derandomised so that CI sees the same cases every run; the rate over many
# more cases is measured by benchmarks/bench_sections.py --properties.
@pytest.mark.slow
@settings(max_examples=100, deadline=None, derandomize=True)
@given(st.integers(0, 2**32 - 1))
def test_metric_property_and_no_pinholes_on_random_polygons(seed):
    rng = np.random.default_rng(seed)
    geom_a, geom_b = random_blob_with_holes(rng), random_blob_with_holes(rng)
    A, B = sec(geom_a), sec(geom_b)
    d = hausdorff(A, B)
    C = {t: metric_average(A, B, t) for t in WEIGHTS}
    for t, s in ((0.25, 0.5), (0.25, 0.75), (0.5, 0.75)):
        assert abs(hausdorff(C[t], C[s]) - abs(t - s) * d) <= 2 * H
    for t in WEIGHTS:
        assert pinholes(C[t], geom_a, geom_b, t) == []


# Pairs (numpy seed, weight) where a pixel of a thin wedge of B's
# nearest-point regions was decided on the wrong side: a pinhole until the
# second look also pulled from the neighbours' feet (found by
# benchmarks/bench_sections.py --properties 1000).
@pytest.mark.parametrize("seed, t", [(45, 0.5), (162, 0.25), (375, 0.25), (455, 0.25), (541, 0.25), (717, 0.25)])
def test_no_pinholes_where_the_nearest_point_jumps_within_a_pixel(seed, t):
    rng = np.random.default_rng(seed)
    geom_a, geom_b = random_blob_with_holes(rng), random_blob_with_holes(rng)
    assert pinholes(metric_average(sec(geom_a), sec(geom_b), t), geom_a, geom_b, t) == []


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**32 - 1), st.booleans())
def test_intersection_is_kept_exactly(seed, sharp):
    A, B = random_pair(seed, random_star if sharp else random_blob_with_holes)
    for t in WEIGHTS:
        C = metric_average(A, B, t)
        assert not np.any(A.mask & B.mask & ~C.mask)


def test_ends_and_identity():
    A, B = sec(annulus(0.2, 0.6)), sec(disk(0.4, (0.1, 0.0)))
    assert metric_average(A, B, 0.0) is B
    assert metric_average(A, B, 1.0) is A
    same = Section(A.mask, GRID)
    assert metric_average(A, same, 0.3) == A


def test_empty_and_mismatched_sections_are_refused():
    A = sec(disk(0.3))
    empty = sec(Point(5, 5).buffer(0.1))
    assert empty.is_empty
    with pytest.raises(ValueError, match="metric average with an empty section is not defined"):
        metric_average(A, empty, 0.5)
    other = Section.from_geometry(disk(0.3), Grid.covering((-1, -1, 1, 1), 0.02))
    with pytest.raises(ValueError, match="sections are on different grids"):
        metric_average(A, other, 0.5)


def test_hausdorff_against_brute_force():
    A, B = random_pair(7, random_star)
    pa = np.column_stack(GRID.to_xy(*np.nonzero(A.mask)))
    pb = np.column_stack(GRID.to_xy(*np.nonzero(B.mask)))
    assert directed_hausdorff(A, B) == pytest.approx(brute_directed(pa, pb)[0])
    assert directed_hausdorff(B, A) == pytest.approx(brute_directed(pb, pa)[0])
    assert hausdorff(A, B) == pytest.approx(max(brute_directed(pa, pb)[0], brute_directed(pb, pa)[0]))
    empty = Section(np.zeros(GRID.shape, bool), GRID)
    assert hausdorff(empty, empty) == 0.0 and hausdorff(A, empty) == float("inf")


def test_minkowski_average_of_convex_sections():
    A = sec(box(-0.6, -0.2, 0.2, 0.4))
    B = sec(disk(0.3, (0.2, -0.1)))
    for t in WEIGHTS:
        # t A + (1-t) B: the box scaled by t, rounded by the disk scaled by 1-t
        s = 1 - t
        expected = box(-0.6 * t + 0.2 * s, -0.2 * t - 0.1 * s, 0.2 * t + 0.2 * s, 0.4 * t - 0.1 * s)
        expected = sec(expected.buffer(0.3 * s, quad_segs=64))
        assert hausdorff(minkowski_average(A, B, t), expected) <= 1.5 * H
        # the metric average is a subset (here a proper one: in 2D it is not
        # the Minkowski average even for convex sets)
        C = metric_average(A, B, t)
        assert directed_hausdorff(C, expected) <= 1.5 * H
        assert C.area() < expected.area()


def test_minkowski_averaging_convexifies_and_metric_averaging_does_not():
    # Two disks side by side: repeated Minkowski averaging of F with itself
    # fills in the notch between them (tends to co F); the metric average
    # of F with itself is F.
    F = sec(MultiPolygon([disk(0.3, (-0.45, 0.0)), disk(0.3, (0.45, 0.0))]))
    hull = Section.from_geometry(F.to_geometry().convex_hull, GRID)
    def uncovered(S):  # area of co(F) \ S
        return np.count_nonzero(hull.mask & ~S.mask) * GRID.pixel_area

    gaps = [uncovered(F)]
    M = F
    for _ in range(3):
        M = minkowski_average(M, M, 0.5)
        gaps.append(uncovered(M))
    assert all(b < a for a, b in zip(gaps, gaps[1:]))
    assert gaps[-1] < 0.05 * gaps[0]
    assert metric_average(F, Section(F.mask, GRID), 0.5) == F


def test_a_pull_towards_a_centre_of_curvature_keeps_the_right_side():
    # A half-disc inside a half-annulus: B's points near the centre all
    # pull towards A's inner arc, half a radius away, where the distance to
    # the arc hardly changes along it. The average is the half-annulus
    # of radii (t 0.48, t 0.6 + (1-t) 0.38); a foot taken from the nearest
    # pixel centre lands far along the arc and leaves slits 3-5 px deep.
    h = 0.0025
    grid = Grid.covering((-0.7, -0.7, 0.7, 0.05), h)
    lower = box(-1, -1, 1, 0)

    def half(r_in, r_out):
        return Section.from_geometry(Point(0, 0).buffer(r_out, 256).difference(Point(0, 0).buffer(r_in, 256))
                                     .intersection(lower), grid)

    A = half(0.48, 0.6)
    B = Section.from_geometry(Point(0, 0).buffer(0.38, 256).intersection(lower), grid)
    for t in WEIGHTS:
        C = metric_average(A, B, t)
        assert hausdorff(C, half(0.48 * t, 0.6 * t + 0.38 * (1 - t))) <= 1.5 * h
        assert (C.n_components(), C.holes().size) == (1, 0)


def test_tidy_fills_the_pinholes_and_cracks_that_nothing_explains():
    from reconstruct._average2d import _tidy

    a = np.zeros((40, 40), bool)
    a[5:35, 5:35] = True
    b = a.copy()
    b[18:22, 18:22] = False  # a hole of b: 16 pixels
    out = a.copy()
    out[10, 10] = False  # a pinhole nothing explains
    out[12:14, 20:30] = False  # a crack two pixels wide, 20 pixels
    out[19:21, 19:21] = False  # a 4-pixel hole inside b's: a speck of a hole, filled all the same
    out[25:29, 25:29] = False  # a 16-pixel hole that b's explains
    b[25:29, 25:29] = False
    out[36, 36] = True  # a speck of a part: left to drop_specks, which sees it in 3D
    _tidy(out, a, b)
    assert out[10, 10] and out[12:14, 20:30].all() and out[19:21, 19:21].all()
    assert not out[25:29, 25:29].any()
    assert out[36, 36] and out[a & b].all()


def test_a_speck_averages_near_itself():
    # A one-pixel part has a boundary pixel whose tangent line, taken for
    # its boundary, would let in a half-plane: on a real mesh's sections the
    # averages of specks beside a body grew half-discs many pixels across.
    # Every point of an average lies on a segment from A to B: here, away
    # from the disc, on the one between the specks.
    from shapely.geometry import LineString

    h = 0.05
    grid = Grid.covering((-2, -2, 2, 2), h)
    disc = Point(-1, 0).buffer(0.5)
    A = Section.from_geometry(disc.union(box(0.99, 0.99, 1.01, 1.01)), grid)
    B = Section.from_geometry(disc.union(box(0.99, 1.49, 1.01, 1.51)), grid)
    corridor = Section.from_geometry(LineString([(1, 1), (1, 1.5)]).buffer(2 * h).union(disc.buffer(2 * h)), grid)
    for t in WEIGHTS:
        C = metric_average(A, B, t)
        assert not (C.mask & ~corridor.mask).any()


def test_a_set_that_fills_its_grid_is_averaged():
    # The box of the models is then the whole grid, and the mask itself
    # (read-only, as every Section's) goes to the feature transform.
    grid = Grid.covering((-1.0, -1.0, 1.0, 1.0), 0.05)
    full = Section(np.ones(grid.shape, bool), grid)
    disc = sec(Point(0, 0).buffer(0.5), grid)
    half = metric_average(full, disc, 0.5)
    assert half.mask[disc.mask].all() and not half.mask.all() and half.mask.sum() > disc.mask.sum()


# --- the compiled lookups against the numpy expressions they stand for ---------------------


def _place_reference(model, pi, pj):
    """Points' pixels (clipped to the box, unless pixels already) and the places of their nearest boundary pixels."""
    if pi.dtype.kind in "iu":
        ri, rj = pi, pj
    else:
        ri = np.clip(np.rint(pi).astype(np.intp), 0, model.shape[0] - 1)
        rj = np.clip(np.rint(pj).astype(np.intp), 0, model.shape[1] - 1)
    return ri, rj, model.nearest.take((ri + model.origin[0]) * model.nearest.shape[1] + (rj + model.origin[1]))


def _foot_reference(model, pi, pj):
    """The base of _Boundary.foot in numpy: ``(places, fi, fj, gap, ny, nx, length)``."""
    from reconstruct import _tolerances as tol

    dy, dx = model.spacing
    ri, rj, k = _place_reference(model, pi, pj)
    interior = k == len(model.row) - 1
    bi = np.where(interior, ri, model.row[k])
    bj = np.where(interior, rj, model.col[k])
    ny, nx, depth = model.normal_y[k], model.normal_x[k], model.depth[k]
    fi = bi + depth * ny / dy
    fj = bj + depth * nx / dx
    uy, ux = (pi - fi) * dy, (pj - fj) * dx
    along = uy * ny + ux * nx
    length = np.hypot(uy, ux)
    corner = model.corner[k] & (length >= tol.PULL_CORNER_MIN_DISTANCE * max(dy, dx))
    safe = np.where(corner, length, 1.0)
    gap = np.where(corner, length, along)
    ny, nx = np.where(corner, uy / safe, ny), np.where(corner, ux / safe, nx)
    inside = interior if model.exact else interior | ((bi == ri) & (bj == rj))
    return k, fi, fj, np.where(inside, np.minimum(gap, 0.0), gap), ny, nx, length


def _tangent_reference(model, pi, pj, relax):
    """The tangent-line test of _Boundary.inside in numpy: ``(out, fails)``."""
    from reconstruct import _tolerances as tol

    dy, dx = model.spacing
    ri, rj, k = _place_reference(model, pi, pj)
    beyond = (pi - model.row[k]) * dy * model.normal_y[k] + (pj - model.col[k]) * dx * model.normal_x[k]
    slack = tol.PULL_MEMBERSHIP_DEPTH * (relax - 1.0) * max(dy, dx)
    out = (beyond <= model.depth[k] + slack) & (model.distance[ri, rj] <= 2.0 * max(dy, dx) + slack)
    return out, model.tangent_fails[k]


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("known", [True, False], ids=["depths", "pixels"])
def test_the_compiled_lookups_are_the_numpy_ones_bit_for_bit(seed, known):
    from reconstruct import _tolerances as tol
    from reconstruct._average2d import _Boundary, _foot_base, _tangent_side

    rng = np.random.default_rng(seed)
    A = sec(random_blob_with_holes(rng) if seed % 2 else random_star(rng))
    box = (slice(20, 190), slice(10, 200))
    edge = A._known_edge() if known else None
    model = _Boundary(A.mask[box], GRID.spacing, None if edge is None else edge.in_box(GRID.shape, box))
    for m in (model, model.view((slice(7, 150), slice(3, 181)))):
        dy, dx = m.spacing
        pixels = (rng.integers(0, m.shape[0], 3000), rng.integers(0, m.shape[1], 3000))
        points = (rng.uniform(-3, m.shape[0] + 3, 3000), rng.uniform(-3, m.shape[1] + 3, 3000))
        for pi, pj in (pixels, points):
            got = _foot_base(*m._kernel_args(pi, pj), m.normal_y, m.normal_x, m.depth, m.corner, m.exact, dy, dx,
                             tol.PULL_CORNER_MIN_DISTANCE * max(dy, dx))
            for a, b in zip(got, _foot_reference(m, pi, pj)):
                assert a.dtype == b.dtype and np.array_equal(a, b)
            for relax in (1.0, tol.PULL_RELAX):
                slack = tol.PULL_MEMBERSHIP_DEPTH * (relax - 1.0) * max(dy, dx)
                got = _tangent_side(*m._kernel_args(pi, pj), m.normal_y, m.normal_x, m.depth, m.tangent_fails,
                                    m.distance, dy, dx, slack, 2.0 * max(dy, dx) + slack)
                for a, b in zip(got, _tangent_reference(m, pi, pj, relax)):
                    assert np.array_equal(a, b)


@pytest.mark.parametrize("seed", range(6))
def test_the_compiled_pull_is_the_array_passes_bit_for_bit(seed):
    # Sources and targets with and without known depths; candidates as
    # pixels (the first round) and as points (the bisection of depths), in
    # both frames of a shared model.
    from reconstruct import _tolerances as tol
    from reconstruct._average2d import _Boundary, _pull, _pull_arrays

    rng = np.random.default_rng(seed)
    A, B = (sec(random_blob_with_holes(rng) if seed % 2 else random_star(rng)) for _ in range(2))
    box = (slice(20, 190), slice(10, 200))

    def models(S):
        return [_Boundary(S.mask[box], GRID.spacing, S._known_edge().in_box(GRID.shape, box)),
                _Boundary(S.mask[box], GRID.spacing)]

    view = (slice(7, 150), slice(3, 181))
    for source, target in itertools.product(models(A), models(B)):
        for s, g in ((source, target), (source.view(view), target.view(view))):
            pixels = (rng.integers(0, s.shape[0], 4000), rng.integers(0, s.shape[1], 4000))
            points = (rng.uniform(-3, s.shape[0] + 3, 4000), rng.uniform(-3, s.shape[1] + 3, 4000))
            for ci, cj in (pixels, points):
                for t in (0.25, 0.5, 0.8):
                    for relax in (1.0, tol.PULL_RELAX):
                        got = _pull(s, g, t, ci, cj, relax, None, False)
                        want = _pull_arrays(s, g, t, ci, cj, relax, None, False)
                        assert got[0].any() and not got[0].all()
                        for a, b in zip(got, want):
                            assert a.dtype == b.dtype and np.array_equal(a, b)


@settings(max_examples=150, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from([1.0, 0.005, 0.3]), st.sampled_from(["near", "far", "random"]))
def test_directed_hausdorff_by_search_is_the_transforms(seed, step, kind):
    # Two masks that differ by a pixel or two (the search), far apart or
    # unrelated (the transform): the same number bit for bit either way,
    # and the brute force's to float32 rounding.
    rng = np.random.default_rng(seed)
    ny, nx = rng.integers(4, 40, 2)
    a = ndi.binary_opening(rng.random((ny, nx)) < 0.6)
    if kind == "near":
        b = ndi.binary_dilation(a) if rng.random() < 0.5 else ndi.binary_erosion(a)
        b ^= rng.random((ny, nx)) < 0.02
    elif kind == "far":
        b = np.zeros_like(a)
        b[rng.integers(0, ny), rng.integers(0, nx)] = True
    else:
        b = rng.random((ny, nx)) < 0.5
    if not (a.any() and b.any()):
        return
    spacing = (step, step)
    found = _average2d.directed_hausdorff(a, b, spacing)
    from reconstruct import _tolerances as tol

    share = tol.HAUSDORFF_SEARCH_SHARE
    try:
        tol.HAUSDORFF_SEARCH_SHARE = a.size + 1  # never search
        transformed = _average2d.directed_hausdorff(a, b, spacing)
    finally:
        tol.HAUSDORFF_SEARCH_SHARE = share
    assert found == transformed
    a.flags.writeable = b.flags.writeable = False  # as Sections' masks are
    assert _average2d.directed_hausdorff(a, b, spacing) == found
    pa, pb = np.argwhere(a) * step, np.argwhere(b) * step
    assert found == pytest.approx(brute_directed(pa, pb)[0], rel=1e-6)
