"""Meshes: watertight on every kind of stack, accurate on the shell."""

import numpy as np
import pytest
import trimesh
from _shapes import random_blob_with_holes
from hypothesis import given, settings
from hypothesis import strategies as st

from reconstruct import Grid, Section, SliceStack, _manifold, hausdorff, reconstruct
from reconstruct.analytic import Ball, FlatTorus, Shell
from reconstruct.errors import MeshError
from reconstruct.mesh import decimate_mesh, mesh_section, mesh_stack, smooth_mesh
from reconstruct.surface import surface_distance


def assert_closed(mesh):
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.is_volume
    assert mesh.volume > 0
    _manifold.to_manifold(mesh.vertices, mesh.faces)  # manifold3d's own check
    assert mesh.nondegenerate_faces().all() and mesh.unique_faces().all()


SPHERE_Z = np.linspace(-0.95, 0.95, 21)  # z = -0.95, -0.855, ..., 0.95


@pytest.fixture(scope="module")
def sphere():
    return reconstruct(Ball().stack_at(SPHERE_Z, 0.02), ends="flat")


def test_sphere_is_closed_genus_0_with_caps_at_the_ends(sphere):
    mesh = sphere.mesh
    assert_closed(mesh)
    assert [c.genus for c in sphere.report.mesh.per_component] == [0]
    assert mesh.bounds[0, 2] == -0.95 and mesh.bounds[1, 2] == 0.95
    # the caps are flat: every vertex at the extreme heights lies in the cap plane
    top = mesh.vertices[np.isclose(mesh.vertices[:, 2], 0.95, atol=1e-12)]
    assert len(top) > 50


def test_sphere_volume_with_chaikin(sphere):
    exact = Ball.volume_between(-0.95, 0.95)
    assert abs(sphere.mesh.volume / exact - 1) <= 0.02


def test_flat_torus_is_genus_1():
    z = np.linspace(-0.24, 0.24, 13)
    r = reconstruct(FlatTorus().stack_at(z, 0.02))
    assert_closed(r.mesh)
    assert [c.genus for c in r.report.mesh.per_component] == [1]


def test_objects_separated_along_z_are_separate_components():
    grid = Grid.covering((-1, -1, 1, 1), 0.02)
    ball = Ball()
    sections = [Section.from_geometry(ball.section(v), grid) for v in (-0.6, -0.3, 0.0)]
    empty = Section(np.zeros(grid.shape, bool), grid)
    stack = SliceStack([0, 1, 2, 3, 4, 5, 6], sections + [empty] + sections)
    r = reconstruct(stack, levels=2, ends="flat")
    assert_closed(r.mesh)
    assert r.report.mesh.components == 2
    bounds = sorted(tuple(np.round(p.bounds[:, 2], 9)) for p in r.mesh.split())
    assert bounds == [(0.0, 2.0), (4.0, 6.0)]
    # closed ends: each ball's lower cap reaches towards its pole, and stops before the empty section at z = 3
    closed = reconstruct(stack, levels=2)
    assert_closed(closed.mesh)
    (lo0, hi0), (lo1, hi1) = sorted(tuple(p.bounds[:, 2]) for p in closed.mesh.split())
    assert -1.0 < lo0 < -0.9 and hi0 == pytest.approx(2.0) and 3.0 < lo1 < 3.1 and hi1 == pytest.approx(6.0)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_random_polygon_stacks_are_closed(seed):
    grid = Grid.covering((-1, -1, 1, 1), 0.02)
    rng = np.random.default_rng(seed)
    z = np.cumsum(rng.uniform(0.05, 0.2, 5))
    stack = SliceStack(z, [Section.from_geometry(random_blob_with_holes(rng, feature=0.04), grid) for _ in z])
    for scheme in ("linear", "chaikin"):
        assert_closed(reconstruct(stack, scheme=scheme, levels=2).mesh)


def test_uneven_z_is_meshed_at_the_true_heights():
    grid = Grid.covering((-1, -1, 1, 1), 0.02)
    z = np.array([0.0, 0.05, 0.4, 0.45, 1.3])
    stack = Ball().stack_at(z - 0.65, grid=grid)
    mesh = mesh_stack(stack)
    for zq in stack.z:
        assert hausdorff(Section.from_geometry(mesh_section(mesh, zq), grid),
                         stack.sections[list(stack.z).index(zq)]) <= 1.5 * 0.02


def test_cross_sections_at_the_input_z():
    grid = Grid.covering((-1, -1, 1, 1), 0.01)
    stack = Ball().stack_at(SPHERE_Z[::2], grid=grid)
    linear = reconstruct(stack, scheme="linear")
    for zq, S in stack:
        # linear interpolates: every input section is on the mesh
        assert hausdorff(Section.from_geometry(mesh_section(linear.mesh, zq), grid), S) <= 1.5 * 0.01
    chaikin = reconstruct(stack, scheme="chaikin")
    for k in (0, -1):  # Chaikin approximates, but the ends are kept
        zq, S = stack.z[k], stack.sections[k]
        assert hausdorff(Section.from_geometry(mesh_section(chaikin.mesh, zq), grid), S) <= 1.5 * 0.01


def test_smoothing_and_decimation_keep_the_mesh_closed(sphere):
    for method in ("taubin", "sinc"):
        smoothed = smooth_mesh(sphere.mesh, method=method)
        assert_closed(smoothed)
        assert abs(smoothed.volume / sphere.mesh.volume - 1) < 0.01
    small = decimate_mesh(sphere.mesh, 5000)
    assert_closed(small)
    assert len(small.faces) <= 5000
    assert abs(small.volume / sphere.mesh.volume - 1) < 0.01
    with pytest.raises(ValueError, match="unknown method 'blur'"):
        smooth_mesh(sphere.mesh, method="blur")


def test_manifold_status_becomes_a_named_error():
    # two triangles sharing an edge: an open sheet, which manifold3d refuses
    with pytest.raises(MeshError, match="manifold3d rejected the mesh: NotManifold") as err:
        _manifold.to_manifold(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0.0]]),
                              np.array([[0, 1, 2], [1, 3, 2]]))
    assert err.value.status == "NotManifold"


def _tube(lo=0.0, hi=1.0):
    """The side faces of a square tube (outer side 2, hole side 1) from z = lo
    to hi, wound outward and open at both ends: vertices, faces, and the
    indices of the vertices at each end."""
    outer = np.array([[0, 0], [2, 0], [2, 2], [0, 2]], float)
    hole = np.array([[0.5, 0.5], [0.5, 1.5], [1.5, 1.5], [1.5, 0.5]])  # clockwise: outward is into the hole
    vertices, faces = [], []
    for loop in (outer, hole):
        n, base = len(loop), len(vertices)
        vertices += [(x, y, lo) for x, y in loop] + [(x, y, hi) for x, y in loop]
        for i in range(n):
            j = (i + 1) % n
            faces += [(base + i, base + j, base + n + j), (base + i, base + n + j, base + n + i)]
    vertices, faces = np.array(vertices), np.array(faces)
    return vertices, faces, np.flatnonzero(vertices[:, 2] == lo), np.flatnonzero(vertices[:, 2] == hi)


def test_cones_close_a_slab():
    from reconstruct._slabs import _closes, _open_edges

    vertices, faces, bottom, top = _tube(0.25, 1.25)
    edges = _open_edges(faces, len(vertices))
    assert len(edges) == 16 and len(_open_edges(faces, len(vertices), among=bottom)) == 8
    assert _closes(vertices, faces, edges, 0.1)
    assert _closes(vertices, faces[:, ::-1], _open_edges(faces[:, ::-1], len(vertices)), 0.1)
    # Edges that are not simple loops get no cones, and no certificate.
    forked = np.array([[0, 1], [1, 2], [2, 0], [0, 3], [3, 0]])
    assert not _closes(vertices, faces, forked, 0.1)


def test_pieces_glued_along_matching_edges_are_certified():
    from reconstruct._slabs import _certified

    sphere = trimesh.creation.icosphere(3)
    v, f = sphere.vertices, sphere.faces
    pieces = np.digitize(v[f].mean(axis=1)[:, 2], [-0.3, 0.4])  # three bands: two glue loops
    none = np.empty((0, 2), np.int64)
    assert _certified(v, f, pieces, none, 0.05)
    flipped = f.copy()
    flipped[7] = flipped[7, ::-1]
    assert not _certified(v, flipped, pieces, none, 0.05)
    # a face missing: its edges are open in their pieces and match nothing
    assert not _certified(v, f[1:], pieces[1:], none, 0.05)


def test_cuts_keep_pieces_under_the_budget():
    from reconstruct._slabs import _cuts

    assert _cuts(np.array([3, 3, 3, 3]), 6) == [0, 2, 4]
    assert _cuts(np.array([3, 9, 0, 2]), 6) == [0, 1, 3, 4]  # a layer over the budget is a piece alone
    assert _cuts(np.array([0, 0]), 6) == [0, 2]
    assert _cuts(np.array([5, 0, 0]), 4) == [0, 3]  # no empty piece


@pytest.mark.parametrize("faces_at_once", [1 << 18, 1000])  # whole slabs; slabs certified in pieces
def test_slabs_certified_where_they_are_meshed_give_the_whole_certified_mesh(faces_at_once):
    from reconstruct import _slabs

    stack = FlatTorus().stack_at(np.linspace(-0.24, 0.24, 9), 0.02).refine("chaikin", 1)  # caps with holes
    one = mesh_stack(stack, jobs=1)  # one slab: the marching-cubes soup itself, certified
    whole = _slabs.certified_whole(one.vertices, one.faces, merge=False)
    layer = (stack.grid.shape[0] + 2) * (stack.grid.shape[1] + 2)
    slabs = mesh_stack(stack, jobs=1, slab_voxels=2 * layer, piece_faces=faces_at_once)
    assert len(_slabs._slabs(len(stack) + 2, 2)) > 5
    assert one.metadata["certificate"] == slabs.metadata["certificate"] == "slabs"  # manifold3d not needed
    assert_closed(slabs)
    assert len(slabs.faces) == len(whole.faces) and len(slabs.vertices) == len(whole.vertices)
    # manifold3d swaps the diagonals of some near-degenerate pairs: a volume change of 1e-11
    assert slabs.volume == pytest.approx(whole.volume, rel=1e-9)
    # marching cubes' float32 layer coordinates round differently in a slab
    assert np.allclose(np.sort(slabs.vertices, axis=0), np.sort(whole.vertices, axis=0), atol=1e-6 * 0.02)
    assert slabs.euler_number == whole.euler_number == 0  # genus 1


def test_a_weld_that_does_not_match_is_certified_whole():
    from reconstruct import _slabs

    stack = Ball().stack_at(SPHERE_Z[::4], 0.05)
    good = mesh_stack(stack, jobs=1)
    pieces = _slabs.slab_meshes(stack, jobs=1, slab_voxels=2 * (stack.grid.shape[0] + 2) * (stack.grid.shape[1] + 2),
                                piece_faces=1 << 18)
    k = next(k for k, p in enumerate(pieces) if k and p is not None and pieces[k - 1] is not None)
    pieces[k] = pieces[k]._replace(bottom=pieces[k].bottom[:, ::-1])  # its open edges no longer run opposite
    vertices, faces, welded = _slabs._weld(pieces)
    assert not welded
    merged = _slabs.certified_whole(vertices, faces, merge=True)
    assert_closed(merged)
    assert len(merged.faces) == len(good.faces) and merged.volume == pytest.approx(good.volume, rel=1e-9)


@pytest.mark.slow
def test_shell_mesh_accuracy():
    shell, h = Shell(), 0.125
    stack = shell.stack(h, 0.005)
    r = reconstruct(stack, scheme="chaikin", levels=3)
    assert_closed(r.mesh)
    lo, hi = h, 1 - 1.5 * h
    inside = lambda p: (p[:, 2] >= lo) & (p[:, 2] <= hi)  # noqa: E731
    d = surface_distance(r.mesh, shell.sdf, shell.box3d(), samples=60_000, keep=inside)
    assert d.hausdorff <= 0.015
    errors = [hausdorff(Section.from_geometry(mesh_section(r.mesh, zq), stack.grid),
                        Section.from_geometry(shell.section(zq), stack.grid)) for zq in np.linspace(lo, hi, 25)]
    assert max(errors) <= 0.015
    import trimesh

    part = trimesh.intersections.slice_mesh_plane(r.mesh, [0, 0, 1], [0, 0, lo], cap=True)
    part = trimesh.intersections.slice_mesh_plane(part, [0, 0, -1], [0, 0, hi], cap=True)
    assert abs(part.volume / Shell.volume_between(lo, hi) - 1) <= 0.02


def _full_mesh_section(mesh, z):
    """The brute-force reference of mesh_sections: trimesh cuts every face."""
    import shapely

    from reconstruct._tolerances import CAP_NUDGE
    from reconstruct.section import nest_rings

    lo, hi = mesh.bounds[:, 2]
    nudge = CAP_NUDGE * max(hi - lo, 1.0)
    z = lo + nudge if abs(z - lo) <= nudge else hi - nudge if abs(z - hi) <= nudge else z
    path = mesh.section(plane_origin=[0.0, 0.0, z], plane_normal=[0.0, 0.0, 1.0])
    if path is None:
        return shapely.Polygon()
    to_plane = np.eye(4)
    to_plane[2, 3] = -z
    rings = [shapely.linearrings(c) for c in path.to_2D(to_2D=to_plane)[0].discrete if len(c) >= 4]
    if not rings:
        return shapely.Polygon()
    parts = [g for g in shapely.get_parts(shapely.make_valid(nest_rings(rings, tolerance=0.0)))
             if g.geom_type in ("Polygon", "MultiPolygon")]
    return shapely.union_all(parts) if parts else shapely.Polygon()


@pytest.mark.parametrize("name, h, pixel", [("shell", 0.125, 0.01), ("twoballs", 0.1, 0.02), ("beside", 0.125, 0.01)])
def test_mesh_sections_cut_like_the_whole_mesh(name, h, pixel):
    """Cutting only the faces that reach a plane gives the sections of cutting
    them all: at the input z (layer planes, caps), between, and at random z."""
    from reconstruct import Section, reconstruct
    from reconstruct.analytic import shape
    from reconstruct.mesh import mesh_sections

    stack = shape(name).stack(h, pixel)
    mesh = reconstruct(stack, levels=2, jobs=1).mesh
    zs = list(stack.z) + list(np.linspace(stack.z[0], stack.z[-1], 33)) + \
        list(np.random.default_rng(1).uniform(stack.z[0], stack.z[-1], 10))
    for z, cut in zip(zs, mesh_sections(mesh, zs)):
        reference = _full_mesh_section(mesh, float(z))
        assert np.array_equal(Section.from_geometry(cut, stack.grid).mask,
                              Section.from_geometry(reference, stack.grid).mask), z


def test_curves_that_touch_cut_into_the_sets_they_bound():
    """Two unit boxes that share an edge, cut at z = 0.1: the squares touch
    at a corner, where four segments meet (trimesh's path graph leaves one
    curve open there and joins the rest into a figure of eight); apart,
    two squares."""
    import shapely
    import trimesh

    from reconstruct.mesh import _closed_curves, mesh_sections

    for offset in ([1, 1, 0], [2, 0, 0]):
        boxes = trimesh.util.concatenate([trimesh.creation.box(), trimesh.creation.box().apply_translation(offset)])
        lines = trimesh.intersections.mesh_plane(boxes, [0.0, 0.0, 1.0], [0.0, 0.0, 0.1])
        assert _closed_curves(lines[:, :, :2]) is not None
        (cut,) = mesh_sections(boxes, [0.1])
        assert cut.is_valid and cut.area == pytest.approx(2.0) and len(shapely.get_parts(cut)) == 2


def test_a_hole_that_touches_its_outline_stays_a_hole():
    """A square's outline and a diamond hole touching it at (1, 0), as cut
    segments in any order: a square with a hole."""
    import shapely

    from reconstruct.mesh import _closed_curves, _polygons_of

    outline = [(0, 0), (1, 0), (2, 0), (2, 2), (0, 2), (0, 0)]
    hole = [(1, 0), (1.5, 0.5), (1, 1), (0.5, 0.5), (1, 0)]
    segments = np.array([[a, b] for ring in (outline, hole) for a, b in zip(ring, ring[1:])], float)
    for seed in range(4):
        order = np.random.default_rng(seed).permutation(len(segments))
        cut = _polygons_of(_closed_curves(segments[order]))
        assert cut.is_valid and cut.area == pytest.approx(4 - 0.5)
        assert shapely.equals(cut, shapely.Polygon(outline).difference(shapely.Polygon(hole)))


def test_open_curves_are_left_to_trimesh():
    import trimesh

    from reconstruct.mesh import _closed_curves, mesh_sections

    box = trimesh.creation.box()
    opened = trimesh.Trimesh(box.vertices, box.faces[2:], process=False)
    lines = trimesh.intersections.mesh_plane(opened, [0.0, 0.0, 1.0], [0.0, 0.0, 0.1])
    assert _closed_curves(lines[:, :, :2]) is None
    mesh_sections(opened, [0.1])  # trimesh's path graph takes it


def test_sphere_volume_with_closed_ends():
    """The default end model closes the ball beyond its sections at ±0.95:
    the whole ball's volume, caps included, within 2 % (flat: the volume
    between the end sections, above)."""
    r = reconstruct(Ball().stack_at(SPHERE_Z, 0.02))
    assert_closed(r.mesh)
    assert abs(r.mesh.volume / (4 / 3 * np.pi) - 1) <= 0.02
    assert r.mesh.bounds[0, 2] == pytest.approx(-1.0, abs=0.01) and r.mesh.bounds[1, 2] == pytest.approx(1.0, abs=0.01)


def _figure_cases():
    import trimesh

    sphere = trimesh.creation.icosphere(subdivisions=2)
    opened = trimesh.Trimesh(sphere.vertices, sphere.faces[1:], process=False)
    flipped = sphere.faces.copy()
    flipped[0] = flipped[0, ::-1]
    torus = trimesh.creation.torus(1.0, 0.3)
    pair = trimesh.util.concatenate([sphere, trimesh.creation.box().apply_translation([3, 0, 0])])
    return {"sphere": sphere, "open": opened, "flipped": trimesh.Trimesh(sphere.vertices, flipped, process=False),
            "torus": torus, "two bodies": pair}


@pytest.mark.parametrize("name", sorted(_figure_cases()))
def test_mesh_figures_agree_with_trimesh(name):
    """The one-sort figures against trimesh's own checks and counts (the reference)."""
    from reconstruct.mesh import mesh_figures

    m = _figure_cases()[name]
    fig = mesh_figures(m)
    assert (fig.watertight, fig.winding_consistent) == (m.is_watertight, m.is_winding_consistent)
    assert fig.faces == len(m.faces) and fig.vertices == len(m.vertices)
    assert sum(c.faces for c in fig.per_component) == len(m.faces)
    assert fig.area == pytest.approx(m.area, rel=1e-12) and fig.bounds == m.bounds.tolist()
    euler = sum(c.euler for c in fig.per_component)
    assert euler == len(m.vertices) - len(m.edges_unique) + len(m.faces)
    if m.is_watertight and m.is_winding_consistent:
        assert fig.volume == pytest.approx(m.volume, rel=1e-9)
        assert fig.components == len(m.split(only_watertight=False))


def signed_volumes(vertices, faces):
    """The reference: each face's tetrahedron from the origin, in numpy."""
    (x0, y0, z0), (x1, y1, z1), (x2, y2, z2) = (vertices[faces[:, k]].T for k in range(3))
    return (x0 * (y1 * z2 - z1 * y2) - y0 * (x1 * z2 - z1 * x2) + z0 * (x1 * y2 - y1 * x2)) / 6.0


def test_the_compiled_volumes_are_the_numpy_ones_bit_for_bit():
    from reconstruct._slabs import volumes_and_area

    rng = np.random.default_rng(3)
    vertices = rng.normal(size=(500, 3)) * 40 + 1000
    faces = rng.integers(0, 500, size=(2000, 3))
    volumes, area = volumes_and_area(vertices, faces)
    assert np.array_equal(volumes, signed_volumes(vertices, faces))
    vertices.flags.writeable = faces.flags.writeable = False  # as a certified mesh's arrays are
    assert np.array_equal(volumes_and_area(vertices, faces)[0], volumes)
    triangles = vertices[faces]
    cross = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
    assert area == pytest.approx(0.5 * np.linalg.norm(cross, axis=1).sum(), rel=1e-12)


def edge_uses_by_sorting(faces, n_vertices):
    """The reference: the undirected edges by np.unique, the directed ones
    twice by a sort."""
    heads, tails = faces.reshape(-1), faces[:, [1, 2, 0]].reshape(-1)
    keys, uses = np.unique(np.minimum(heads, tails) * n_vertices + np.maximum(heads, tails), return_counts=True)
    directed = np.sort(heads * n_vertices + tails)
    return keys, uses, bool((directed[1:] == directed[:-1]).any())


@settings(max_examples=200, deadline=None)
@given(st.integers(1, 40), st.integers(0, 60), st.integers(0, 2**32 - 1), st.booleans())
def test_the_compiled_edge_uses_are_the_sorts(n, count, seed, closed):
    """Over random triangles (repeated, reversed and degenerate ones among
    them) and closed meshes, read-only too: the same keys, in the same
    order, the same uses and the same verdict on directed edges."""
    from reconstruct._slabs import edge_uses

    rng = np.random.default_rng(seed)
    if closed:
        mesh = trimesh.creation.icosphere(subdivisions=rng.integers(0, 3))
        faces, n = np.asarray(mesh.faces, np.int64), len(mesh.vertices)
        faces = faces[rng.permutation(len(faces))]
    else:
        faces = rng.integers(0, n, size=(count, 3))
        if count and rng.random() < 0.5:
            faces = np.concatenate([faces, faces[: count // 2, ::-1], faces[: count // 3]])
    expected = edge_uses_by_sorting(faces, n)
    faces.flags.writeable = False
    keys, uses, twice = edge_uses(faces, n)
    assert np.array_equal(keys, expected[0]) and np.array_equal(uses, expected[1]) and twice == expected[2]


def open_edges_by_sorting(faces, n, among=None):
    """The reference: the directed edges whose reverse is not among them, by np.isin."""
    edges = faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2).astype(np.int64)
    if among is not None:
        on = np.zeros(n, bool)
        on[among] = True
        edges = edges[on[edges[:, 0]] & on[edges[:, 1]]]
    return edges[~np.isin(edges[:, 1] * n + edges[:, 0], edges[:, 0] * n + edges[:, 1])]


@settings(max_examples=200, deadline=None)
@given(st.integers(1, 40), st.integers(0, 60), st.integers(0, 2**32 - 1), st.booleans(), st.booleans())
def test_the_compiled_open_edges_are_the_sorted_ones(n, count, seed, closed, some):
    """Over random triangles (repeated, reversed and degenerate ones among
    them) and closed meshes with faces taken away, all vertices or some:
    the same edges in the same order."""
    from reconstruct._slabs import _open_edges

    rng = np.random.default_rng(seed)
    if closed:
        mesh = trimesh.creation.icosphere(subdivisions=rng.integers(0, 3))
        faces, n = np.asarray(mesh.faces, np.int64), len(mesh.vertices)
        faces = faces[rng.permutation(len(faces))[: max(1, len(faces) - count)]]
    else:
        faces = rng.integers(0, n, size=(count, 3))
        if count and rng.random() < 0.5:
            faces = np.concatenate([faces, faces[: count // 2, ::-1], faces[: count // 3]])
    among = rng.choice(n, size=rng.integers(0, n + 1), replace=False) if some else None
    expected = open_edges_by_sorting(faces, n, among)
    faces.flags.writeable = False
    got = _open_edges(faces, n, among=among)
    assert got.dtype == np.int64 and np.array_equal(got.reshape(-1, 2), expected.reshape(-1, 2))
