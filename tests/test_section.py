"""Sections: rasterising polygons, polygonising masks, and their round trip."""

import numpy as np
import pytest
import shapely
from _shapes import annulus, disk, random_blob_with_holes, random_star
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from shapely.geometry import MultiPolygon, Polygon, box

from reconstruct import Grid, Section

H = 0.01
GRID = Grid.covering((-1.2, -1.2, 1.2, 1.2), H)


def target_with_island():
    """A disk with a hole, and an island inside the hole (a MultiPolygon)."""
    return MultiPolygon([annulus(0.5, 0.9), disk(0.25)])


def test_pixel_centre_inclusion_matches_shapely():
    geom = target_with_island()
    S = Section.from_geometry(geom, GRID)
    x, y = np.meshgrid(GRID.x, GRID.y)
    np.testing.assert_array_equal(S.mask, shapely.intersects_xy(geom, x, y))
    assert S.mask.dtype == bool and not S.mask.flags.writeable


def test_winding_does_not_matter():
    geom = annulus(0.3, 0.8)
    reversed_ = Polygon(geom.exterior.coords[::-1], [r.coords[::-1] for r in geom.interiors])
    assert Section.from_geometry(geom, GRID) == Section.from_geometry(reversed_, GRID)


@pytest.mark.parametrize("name", ["disk", "annulus", "ellipse"])
def test_boundary_points_of_a_polygon_section_lie_on_the_polygon(name):
    """A section made from polygons knows its boundary centres' distances;
    moved by them along the distance's gradient, they land on the
    polygon (measured 1e-4 pixel; along the smoothed pixels' normals, which
    tilt by up to 6 degrees, 0.006 to 0.01)."""
    from shapely import affinity
    from shapely.geometry import Point

    from reconstruct.section import boundary_points

    geom = {"disk": Point(0.1, 0.05).buffer(0.8, quad_segs=256),
            "annulus": Point(0, 0).buffer(0.9, quad_segs=256).difference(Point(0.1, 0).buffer(0.4, quad_segs=256)),
            "ellipse": affinity.rotate(affinity.scale(Point(0, 0).buffer(0.5, quad_segs=256), 1.6, 0.7), 30)}[name]
    points, normals, _ = boundary_points(Section.from_geometry(geom, GRID))
    assert shapely.distance(shapely.points(points), geom.boundary).max() <= 0.001 * H
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0)


def test_boundary_points_are_inside():
    g = Grid((5, 5), (1.0, 1.0), (0.0, 0.0))
    S = Section.from_geometry(box(1, 1, 3, 3), g)
    assert S.mask.sum() == 9  # the closed square holds its boundary centres


def test_to_geometry_keeps_holes_and_islands():
    S = Section.from_geometry(target_with_island(), GRID)
    geom = S.to_geometry()
    assert geom.is_valid
    assert geom.geom_type == "MultiPolygon" and len(geom.geoms) == 2
    assert sorted(len(p.interiors) for p in geom.geoms) == [0, 1]
    assert S.n_components() == 2
    assert len(S.holes()) == 1


def test_area_bounds_and_empty():
    S = Section.from_geometry(box(-0.5, -0.25, 0.5, 0.25), GRID)
    assert S.area() == pytest.approx(101 * 51 * H * H)
    np.testing.assert_allclose(S.bounds, (-0.505, -0.255, 0.505, 0.255))
    E = Section.from_geometry(Polygon(), GRID)
    assert E.is_empty and E.area() == 0.0
    assert all(np.isnan(E.bounds))
    assert E.to_geometry().is_empty


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**32 - 1), st.booleans())
def test_round_trips(seed, sharp):
    rng = np.random.default_rng(seed)
    geom = random_star(rng) if sharp else random_blob_with_holes(rng)
    S = Section.from_geometry(geom, GRID)
    back = S.to_geometry()
    assert back.is_valid
    # section -> polygon -> section is exact
    assert Section.from_geometry(back, GRID) == S
    # polygon -> section -> polygon: under a pixel of area per unit of perimeter
    assert geom.symmetric_difference(back).area / geom.length < H
    # holes and islands survive: same number of rings of each kind
    def rings(g):
        parts = getattr(g, "geoms", [g])
        return len(parts), sum(len(p.interiors) for p in parts)
    # (the sharp stars taper to points, and a tip narrower than a pixel
    # rasterises to loose pixels: their count is not the polygon's)
    if not sharp:
        assert rings(back) == rings(geom)


@pytest.mark.parametrize(
    "mask, message",
    [
        (np.zeros((3, 3), bool), "does not match the grid shape"),
        (np.full(GRID.shape, 0.5), "mask must be boolean"),
        (np.full(GRID.shape, 2), "mask must be boolean"),
    ],
)
def test_bad_masks(mask, message):
    with pytest.raises(ValueError, match=message):
        Section(mask, GRID)


def test_bad_geometries():
    bowtie = Polygon([(0, 0), (1, 1), (1, 0), (0, 1)])
    with pytest.raises(ValueError, match="invalid polygon: Self-intersection"):
        Section.from_geometry(bowtie, GRID)
    with pytest.raises(ValueError, match="expected polygons, got a LineString"):
        Section.from_geometry(shapely.LineString([(0, 0), (1, 1)]), GRID)
    with pytest.raises(ValueError, match="expected a shapely geometry"):
        Section.from_geometry([(0, 0), (1, 0), (0, 1)], GRID)
    with pytest.raises(ValueError, match="grid must be a Grid"):
        Section(np.zeros((2, 2), bool), (2, 2))


def _lattice_polygons():
    from shapely.geometry import Point

    return [box(0, 0, 4, 3), box(0, 0, 4, 3).difference(box(1, 1, 2, 2)), Point(0, 0).buffer(5, 64),
            Polygon([(0, 0), (4, 0), (4, 4), (2, 2), (0, 4)]), MultiPolygon([box(0, 0, 1, 1), box(2, 2, 3, 3)]),
            box(0.5, 0.5, 3.5, 2.5), Polygon([(0, 0), (3, 1), (0, 2)])]


@pytest.mark.parametrize("k", range(7))
@pytest.mark.parametrize("dx", [1.0, 0.5, 0.3, 0.25, 0.1])
def test_scanlines_cover_what_shapely_covers_on_the_lattice(k, dx):
    """Vertices and edges on pixel centres: the cases the scanlines leave to shapely."""
    from reconstruct.section import _covered

    geom = _lattice_polygons()[k]
    xc = yc = np.arange(-2, 7, dx)
    assert np.array_equal(_covered(geom, xc, yc), shapely.intersects_xy(geom, *np.meshgrid(xc, yc)))


@given(st.integers(3, 40), st.integers(0, 2**32 - 1), st.booleans(), st.booleans(),
       st.sampled_from([0.25, 0.1, 0.137]), st.sampled_from([0.0, 0.05]))
@settings(max_examples=200, deadline=None)
def test_scanlines_cover_what_shapely_covers(n, seed, hole, snapped, dx, shift):
    """The scanline rasteriser against shapely's point-in-polygon (the reference), pixel for pixel."""
    from shapely.geometry import Point

    from reconstruct.section import _covered

    rng = np.random.default_rng(seed)
    angle, radius = np.sort(rng.uniform(0, 2 * np.pi, n)), rng.uniform(0.5, 3, n)
    geom = shapely.make_valid(Polygon(np.c_[radius * np.cos(angle), radius * np.sin(angle)]))
    if hole:
        geom = geom.difference(Point(rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3)).buffer(0.3, 3))
    if snapped:
        geom = shapely.set_precision(geom, 0.25)  # vertices on a lattice, many of them on centres
    parts = [p for p in shapely.get_parts(shapely.make_valid(geom)) if p.geom_type == "Polygon"]
    assume(parts)
    geom = MultiPolygon(parts) if len(parts) > 1 else parts[0]
    assume(geom.is_valid)
    xc, yc = np.arange(-3.5, 3.5, dx) + shift, np.arange(-3.5, 3.5, dx)
    assert np.array_equal(_covered(geom, xc, yc), shapely.intersects_xy(geom, *np.meshgrid(xc, yc)))


@given(st.integers(0, 2**32 - 1), st.floats(0.3, 0.7))
@settings(max_examples=40, deadline=None)
def test_topology_counts_as_the_section_does(seed, density):
    """Parts and holes on the bounding box against Section's counts on the whole grid (the reference)."""
    from reconstruct.section import topology

    rng = np.random.default_rng(seed)
    mask = rng.random((30, 40)) < density
    mask[rng.integers(0, 30), :] = rng.random() < 0.5  # rows and columns that reach the border
    mask[:, rng.integers(0, 40)] = rng.random() < 0.5
    s = Section(mask, Grid((30, 40), (0.1, 0.1)))
    assert topology(mask) == ((s.n_components(), len(s.holes())) if mask.any() else (0, 0))


@given(st.integers(0, 2**32 - 1), st.floats(0.4, 0.7))
@settings(max_examples=50, deadline=None)
def test_scanlines_cover_what_shapely_covers_on_a_sections_own_contour(seed, density):
    """Marching-squares contours put their vertices on the rows and columns of centres."""
    from scipy import ndimage as ndi

    from reconstruct.section import _covered

    rng = np.random.default_rng(seed)
    grid = Grid((40, 50), (0.1, 0.1))
    geom = Section(ndi.binary_opening(rng.random(grid.shape) < density), grid).to_geometry()
    assume(not geom.is_empty)
    x, y = grid.to_xy(np.arange(40)[:, None], np.arange(50)[None, :])
    assert np.array_equal(_covered(geom, x[0], y[:, 0]), shapely.intersects_xy(geom, x, y))


@given(st.integers(0, 2**32 - 1), st.floats(0.0, 0.6))
@settings(max_examples=40, deadline=None)
def test_a_band_rasterised_near_a_mask_is_the_polygons_own(seed, shift):
    """Within the band, from_geometry_near takes the centres in the
    polygons (shapely's point-in-polygon, the reference); outside it, the
    mask's."""
    from reconstruct.section import from_geometry_near

    rng = np.random.default_rng(seed)
    geom = shapely.affinity.translate(random_blob_with_holes(rng), shift * H, -shift * H)
    mask = rng.random(GRID.shape) < 0.5
    band = np.zeros(GRID.shape, bool)
    r0, c0 = rng.integers(0, GRID.shape[0] - 60, size=2)
    band[r0:r0 + rng.integers(1, 60), c0:c0 + rng.integers(1, 60)] = True
    band[rng.integers(0, GRID.shape[0], 40), rng.integers(0, GRID.shape[1], 40)] = True
    out = from_geometry_near(geom, GRID, mask, band)
    x, y = GRID.to_xy(*np.indices(GRID.shape))
    assert np.array_equal(out.mask, np.where(band, shapely.intersects_xy(geom, x, y), mask))


@given(st.integers(0, 2**32 - 1), st.sampled_from([(0.01, 0.01), (0.0137, 0.0137), (0.01, 0.023)]),
       st.sampled_from([1.0, 1.6]))
@settings(max_examples=40, deadline=None)
def test_the_depths_of_a_polygon_section_are_shapelys_distances_bit_for_bit(seed, spacing, scale):
    """The compiled search of the nearest edges against shapely's distance
    to the whole boundary (the reference), at every boundary centre: also
    on anisotropic pixels, and (``scale``) where the polygon runs past the
    grid, so that centres on the grid's border are far from its boundary."""
    from reconstruct._average2d import boundary_pixels
    from reconstruct.section import _edge_distances, _polygon_edge

    rng = np.random.default_rng(seed)
    geom = shapely.affinity.scale(random_blob_with_holes(rng), scale, scale, origin=(0, 0))
    geom = shapely.union(geom, box(-0.2, 0.5, 0.9, 0.52))  # long edges
    grid = Grid.covering((-1.2, -1.2, 1.2, 1.2), spacing[0])
    grid = Grid(grid.shape, spacing, grid.origin)
    mask = Section.from_geometry(geom, grid).mask
    edge = _polygon_edge(mask, geom, grid)
    ei, ej = boundary_pixels(mask)
    x, y = grid.to_xy(ei, ej)
    want = shapely.distance(shapely.points(x, y), geom.boundary)
    assert np.array_equal(edge.flat, np.ravel_multi_index((ei, ej), mask.shape))
    assert np.array_equal(edge.depth, want.astype(np.float32))
    coords, ring = shapely.get_coordinates(shapely.get_parts(geom.boundary), return_index=True)
    same = ring[1:] == ring[:-1]
    reach = max(spacing)
    near = _edge_distances(x, y, coords[:-1][same].copy(), coords[1:][same].copy(), reach)
    found = ~np.isnan(near)
    assert np.array_equal(near[found], want[found]) and (want[~found] > reach).all()


def test_the_depths_of_parts_far_apart_are_shapelys():
    """Two small discs at opposite corners of a large grid: the boundary
    centres are few for their box, and the cells of the edges' search grow
    to keep their number to the points'."""
    from reconstruct._average2d import boundary_pixels
    from reconstruct.section import _polygon_edge

    grid = Grid.covering((0, 0, 100, 100), 0.01)
    geom = shapely.union(shapely.Point(0.5, 0.5).buffer(0.3), shapely.Point(99.3, 99.4).buffer(0.25))
    mask = Section.from_geometry(geom, grid).mask
    edge = _polygon_edge(mask, geom, grid)
    x, y = grid.to_xy(*boundary_pixels(mask))
    assert np.array_equal(edge.depth, shapely.distance(shapely.points(x, y), geom.boundary).astype(np.float32))


@pytest.mark.parametrize("tiny", [1e-160, 1.3e-204, 5e-324])
def test_an_edge_too_short_to_square_measures_as_shapely_does(tiny):
    """An edge whose squared length underflows to zero divides by zero in
    GEOS's arithmetic (an infinite ratio, not an error): the depths stay
    shapely's."""
    from reconstruct._average2d import boundary_pixels
    from reconstruct.section import _edge_distances

    geom = shapely.Polygon([(0, 0), (2, 0), (tiny, 2), (0, 2)])
    grid = Grid.covering(geom.bounds, 0.1)
    section = Section.from_geometry(geom, grid)
    x, y = grid.to_xy(*boundary_pixels(section.mask))
    want = shapely.distance(shapely.points(x, y), geom.boundary)
    coords = shapely.get_coordinates(geom.exterior)
    near = _edge_distances(x, y, coords[:-1].copy(), coords[1:].copy(), 1.0)
    found = ~np.isnan(near)
    assert found.all() and np.array_equal(near, want)
