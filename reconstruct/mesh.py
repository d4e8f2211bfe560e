"""From a signed-distance volume to a watertight, outward-oriented mesh.

Marching cubes (scikit-image, Lewiner) runs in index space; vertices are
then mapped to physical (x, y, z), the z through the true z of every layer,
so uneven spacing comes out at the right heights. manifold3d certifies
every slab's mesh where it was meshed (closed off by cones over its cut
loops) and the weld checks the cuts, so the whole mesh is never held in
manifold3d; if any of it fails, the welded mesh goes through manifold3d
whole, which repairs what it can or names what is wrong. The slab
machinery is in ``_slabs``; this module holds what callers use.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import trimesh
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from . import _slabs
from ._tolerances import CAP_NUDGE
from ._workers import Workers
from .errors import InputError, MeshError
from .records import Component, MeshFigures

if TYPE_CHECKING:
    from concurrent.futures import Executor

    import shapely
    from numpy.typing import ArrayLike

    from .stack import SliceStack

__all__ = ["mesh_stack", "mesh_figures", "mesh_section", "mesh_sections", "smooth_mesh", "decimate_mesh"]


def mesh_stack(stack: SliceStack, *, jobs: int | Executor | None = None, slab_voxels: int = 1 << 23,
               piece_faces: int = 1 << 18) -> trimesh.Trimesh:
    """The watertight mesh of a stack of Sections.

    Parameters
    ----------
    stack : SliceStack
        Of Sections, at any (uneven) z.
    jobs : int or concurrent.futures.Executor, optional
        Where the slabs are meshed (see :meth:`SliceStack.refine`).
    slab_voxels : int, optional
        Voxels per meshed slab (the default, 32 MB of float32 distances, is
        small enough to share out among workers and large enough that the
        layer two slabs share, computed by both, is a small part of each).
    piece_faces : int, optional
        The most faces manifold3d certifies at once (it needs 300-370
        bytes per face): the flat caps at a run's ends make the end slabs'
        meshes several times the others', and a worker should not hold a
        whole one in manifold3d; larger slab meshes are certified in pieces.

    Returns
    -------
    trimesh.Trimesh
        Watertight, manifold, consistently wound with outward normals,
        positive volume, in physical (x, y, z); one component per connected
        piece (separate runs along z are separate components).

    Raises
    ------
    ValueError
        If every section is empty.
    MeshError
        If manifold3d rejects the surface (the status is in the message).

    Notes
    -----
    The volume is never held whole: it is meshed in slabs of layers that
    share their boundary layer, and the slab meshes are welded there. A
    vertex on a shared layer comes from the same two values in both slabs,
    so it is the same point, and every cube belongs to one slab: the weld
    is exactly the mesh of the whole volume.

    Nor is the whole mesh certified at once (manifold3d needs about 300
    bytes per face): every slab is certified where it was meshed, in
    pieces closed by cones over their open loops (:func:`_certified`), and
    the weld checks that the cut edges of neighbouring slabs are the same
    edges, run in opposite directions. Closed, oriented pieces glued along
    matching edges make a closed, oriented surface. The orientation comes
    from the signed volumes under the slabs' faces, which add up to the
    mesh's. Should a piece need manifold3d's repairs, or a weld not match,
    the welded mesh is certified whole instead.
    """
    return _slabs.mesh_slabs(stack, jobs=jobs, slab_voxels=slab_voxels, piece_faces=piece_faces)


def mesh_figures(mesh: trimesh.Trimesh) -> MeshFigures:
    """The figures a report gives about a mesh.

    Parameters
    ----------
    mesh : trimesh.Trimesh

    Returns
    -------
    MeshFigures
        ``bounds`` is a (2, 3) list; ``per_component`` lists the
        :class:`~reconstruct.records.Component` records, largest volume
        first (for a closed orientable surface, genus = (2 - χ) / 2).
    """
    faces = np.asarray(mesh.faces, dtype=np.int64)
    vertices = np.asarray(mesh.vertices)
    n_vertices = len(vertices)
    # One sort of the undirected edges gives the unique edges (for the Euler
    # characteristic), whether each is shared by exactly two faces
    # (watertight) and, with the directed edges distinct, whether every
    # shared edge is run both ways (winding consistent), as trimesh's
    # is_watertight, is_winding_consistent and edges_unique define them.
    keys, counts, twice_one_way = _slabs.edge_uses(faces, n_vertices)
    watertight = bool(len(faces)) and bool((counts == 2).all())
    consistent = bool(len(faces)) and not twice_one_way
    lo, hi = keys // n_vertices, keys % n_vertices
    # Components joined through vertices; manifold3d keeps the two sides of
    # a pinch as distinct vertices, so these are the surface's components.
    graph = coo_matrix((np.ones(len(keys)), (lo, hi)), shape=(n_vertices, n_vertices))
    count, label = connected_components(graph, directed=False)
    used = np.zeros(n_vertices, bool)
    used[faces.reshape(-1)] = True
    face_label = label[faces[:, 0]]
    volumes, area = _slabs.volumes_and_area(vertices, faces)
    volume = np.bincount(face_label, volumes, count)
    n_faces = np.bincount(face_label, minlength=count)
    n_edges = np.bincount(label[lo], minlength=count)
    n_verts = np.bincount(label[used], minlength=count)
    per = []
    for k in np.argsort(-np.abs(volume), kind="stable"):
        if n_faces[k] == 0:
            continue  # an unreferenced vertex
        euler = int(n_verts[k] - n_edges[k] + n_faces[k])
        per.append(Component(faces=int(n_faces[k]), volume=float(volume[k]), euler=euler, genus=(2 - euler) // 2))
    return MeshFigures(vertices=int(n_vertices), faces=int(len(faces)), watertight=watertight,
                       winding_consistent=consistent, volume=float(volume.sum()),
                       area=float(area), bounds=_bounds(vertices if used.all() else vertices[used]),
                       components=len(per), per_component=per)


def _bounds(vertices):
    """The (2, 3) list of the lowest and highest coordinates (None for no vertices)."""
    return [vertices.min(axis=0).tolist(), vertices.max(axis=0).tolist()] if len(vertices) else None


def smooth_mesh(mesh: trimesh.Trimesh, *, method: str = "taubin", iterations: int = 10) -> trimesh.Trimesh:
    """Smooth a mesh without opening it, keeping its volume.

    Parameters
    ----------
    mesh : trimesh.Trimesh
    method : {"taubin", "sinc"}
        Taubin's λ|μ filter (trimesh) or the windowed-sinc filter (VTK,
        through pyvista); both shrink far less than Laplacian smoothing.
    iterations : int
        Passes of the filter.

    Returns
    -------
    trimesh.Trimesh
        Certified again by manifold3d.
    """
    if method == "taubin":
        out = mesh.copy()
        trimesh.smoothing.filter_taubin(out, lamb=0.5, nu=0.52, iterations=iterations)
        vertices, faces = out.vertices, out.faces
    elif method == "sinc":
        import pyvista as pv  # on first use: smoothing by VTK is the only use

        poly = pv.wrap(mesh).smooth_taubin(n_iter=iterations, pass_band=0.1, normalize_coordinates=True)
        vertices, faces = poly.points, poly.faces.reshape(-1, 4)[:, 1:]
    else:
        raise InputError(f"smooth: unknown method {method!r}; use 'taubin' or 'sinc'")
    return _slabs.certified_whole(vertices, faces)


def decimate_mesh(mesh: trimesh.Trimesh, target_faces: int) -> trimesh.Trimesh:
    """Reduce a mesh to about ``target_faces`` faces, keeping it closed.

    Quadric error decimation (fast-simplification), then certified again by
    manifold3d (which merges what the collapses left coincident).

    Parameters
    ----------
    mesh : trimesh.Trimesh
        Closed.
    target_faces : int
        At least 4.

    Returns
    -------
    trimesh.Trimesh
        Watertight, about ``target_faces`` faces.
    """
    import fast_simplification

    if isinstance(target_faces, bool) or int(target_faces) < 4:
        raise InputError(f"decimate: target face count must be at least 4, got {target_faces!r}")
    if target_faces >= len(mesh.faces):
        return mesh
    vertices, faces = fast_simplification.simplify(
        np.array(mesh.vertices, dtype=np.float64, order="C"), np.array(mesh.faces, dtype=np.int64, order="C"),
        target_count=int(target_faces))
    vertices, faces = _joined_as_stored(vertices, faces)
    try:
        return _slabs.certified_whole(vertices, faces)
    except MeshError:
        return mesh  # certified already; a reduction that does not certify is not worth an error


def _joined_as_stored(vertices, faces):
    """Vertices rounded to float32 and joined where a mesh file's readers
    join them (trimesh: to ``tol.merge``), the faces this collapses dropped:
    a decimation's collapses leave edges of length zero or next to it, which
    manifold3d keeps and a reader would join, opening the surface."""
    v32 = np.ascontiguousarray(vertices, dtype=np.float32)
    unique, index = trimesh.grouping.unique_rows(v32.astype(np.float64),
                                                 digits=trimesh.util.decimal_to_digits(trimesh.tol.merge))
    f = index.reshape(-1)[faces]
    kept = (f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 2] != f[:, 0])
    return v32[unique].astype(np.float64), np.ascontiguousarray(f[kept], dtype=np.int64)


def mesh_section(mesh: trimesh.Trimesh, z: float) -> shapely.Geometry:
    """The cross-section of a mesh by the plane at height z, as polygons.

    Parameters
    ----------
    mesh : trimesh.Trimesh
    z : float

    Returns
    -------
    shapely Polygon or MultiPolygon
        In the section plane's (x, y); empty where the plane misses the mesh.
        At the height of a flat cap at the mesh's top or bottom, the cap.
    """
    return mesh_sections(mesh, [z])[0]


def mesh_sections(mesh: trimesh.Trimesh, zs: ArrayLike, *, jobs: int | Executor | None = None
                  ) -> list[shapely.Geometry]:
    """:func:`mesh_section` at every z of ``zs``, each plane cutting only the
    faces that reach its height (found by bisection in the faces sorted by
    their lowest corner), so the cost grows with the faces cut, not with
    the whole mesh per plane.

    Parameters
    ----------
    mesh : trimesh.Trimesh
    zs : (n,) array_like of float
    jobs : int or concurrent.futures.Executor, optional
        Where the planes are cut (see :meth:`SliceStack.refine`); few faces
        to cut stay in this process. The result does not depend on it.

    Returns
    -------
    list of shapely Polygon or MultiPolygon
    """
    planes = plane_pieces(mesh, zs)
    with Workers.of(jobs) as workers:
        return workers.map_batches(_sections_of, planes, cut_work(planes))


def plane_pieces(mesh, zs):
    """The pieces of ``mesh`` that the planes at ``zs`` cut, one per plane,
    as ``(z, vertices, faces)`` for :func:`piece_section`: the faces that
    reach the plane's height (found by bisection in the faces sorted by
    their lowest corner) and their vertices. A plane on a flat cap at the
    top or bottom moves just inside it."""
    vertices, all_faces = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    corners = vertices[:, 2][all_faces]
    low, high = corners.min(axis=1), corners.max(axis=1)
    order = np.argsort(low, kind="stable")
    low_sorted = low[order]
    reach = float((high - low).max()) if len(low) else 0.0
    lo, hi = (float(low.min()), float(high.max())) if len(low) else (0.0, 0.0)  # of the vertices faces use
    # A plane on a flat cap cuts nothing cleanly: take the cap's outline
    # from just inside.
    nudge = CAP_NUDGE * max(hi - lo, 1.0)
    planes = []
    for z in zs:
        z = float(z)
        if abs(z - lo) <= nudge:
            z = lo + nudge
        elif abs(z - hi) <= nudge:
            z = hi - nudge
        # Faces within the nudge of the plane too: trimesh counts a corner that
        # close as on the plane, and their edges there close the curves.
        a = np.searchsorted(low_sorted, z - reach - nudge, side="left")
        b = np.searchsorted(low_sorted, z + nudge, side="right")
        faces = order[a:b]
        # in the mesh's own order: where the plane holds faces, the curves
        # trimesh joins depend on the order of the cut edges
        faces = all_faces[np.sort(faces[high[faces] >= z - nudge])]
        # The faces on their own: trimesh would measure every vertex of the mesh against the plane.
        used, inverse = np.unique(faces, return_inverse=True)
        planes.append((z, vertices[used], inverse.reshape(-1, 3)))
    return planes


def cut_work(planes):
    """The work of cutting ``planes`` (of :func:`plane_pieces`), in the
    units :class:`~reconstruct._workers.Workers` weighs."""
    return _WORK_PER_FACE * sum(len(f) for _, _, f in planes)


#: The work of cutting one face, in the units :class:`Workers` weighs
#: (pixels times sets of an average): a face cut costs some microseconds
#: in trimesh, a pixel of an average a fraction of one.
_WORK_PER_FACE = 32


def _sections_of(planes):
    """:func:`piece_section` of every ``(z, vertices, faces)``."""
    return [piece_section(*plane) for plane in planes]


def piece_section(z, vertices, faces):
    """The polygons where the plane at ``z`` cuts a piece of a mesh (its
    faces and vertices, from :func:`plane_pieces`)."""
    import shapely

    if len(faces) == 0:
        return shapely.Polygon()
    part = trimesh.Trimesh(vertices=vertices, faces=faces, process=False)
    lines = trimesh.intersections.mesh_plane(part, plane_normal=[0.0, 0.0, 1.0], plane_origin=[0.0, 0.0, z])
    if len(lines) == 0:
        return shapely.Polygon()
    curves = _closed_curves(lines[:, :, :2])
    return _polygons_of(_path_curves(lines, z) if curves is None else curves)


def _polygons_of(curves):
    """The set that closed curves (coordinate arrays) bound: nested by
    depth (even: outline, odd: hole), as Sections polygonise (trimesh's
    own nesting would need rtree), and made valid."""
    import shapely

    from .section import nest_rings, valid_polygons

    rings = [shapely.linearrings(c) for c in curves if len(c) >= 4]
    if not rings:
        return shapely.Polygon()
    return valid_polygons(nest_rings(rings, tolerance=0.0))


def _closed_curves(segments):
    """The closed curves that plane-cut ``segments`` (S, 2, 2) join into,
    as coordinate arrays, or None where a curve stays open (a mesh that is
    not closed): :func:`_path_curves` finds the curves there.

    Ends are joined as trimesh's paths join them (rounded to
    ``tol_path.merge_digits``, each taking the first of its group's
    coordinates) and chained by shapely's line merge, which costs a
    fraction of trimesh's path graph. Where curves touch at a point (four
    segments meet) the merge may run through it into one curve that
    touches itself, which the even-odd nesting and ``make_valid`` of
    :func:`_polygons_of` part again; trimesh's graph leaves a curve open
    there.
    """
    import shapely

    points = segments.reshape(-1, 2)
    first, group = trimesh.grouping.unique_rows(points, digits=trimesh.constants.tol_path.merge_digits)
    joined = points[first][group].reshape(-1, 2, 2)
    merged = shapely.get_parts(shapely.line_merge(shapely.multilinestrings(shapely.linestrings(joined))))
    if not shapely.is_closed(merged).all():
        return None
    return [shapely.get_coordinates(curve) for curve in merged]


def _path_curves(lines, z):
    """The closed curves of plane-cut ``lines`` (S, 2, 3) at ``z``, as
    trimesh's path finds them (the cycles of the graph of their ends)."""
    path = trimesh.load_path(lines)
    to_plane = np.eye(4)
    to_plane[2, 3] = -z
    planar, _ = path.to_2D(to_2D=to_plane)
    return planar.discrete
