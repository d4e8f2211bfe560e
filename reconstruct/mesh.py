"""From a signed-distance volume to a watertight, outward-oriented mesh.

Marching cubes (scikit-image, Lewiner) runs in index space; vertices are
then mapped to physical (x, y, z), the z through the true z of every layer,
so uneven spacing comes out at the right heights. The result goes through
manifold3d, which either certifies a closed 2-manifold or names what is
wrong, and comes back as a trimesh.
"""

import contextlib

import numpy as np
import pyvista as pv
import trimesh
from skimage import measure

from . import _manifold
from .errors import InputError, MeshError
from .volume import _far, layer_plan, padded_origin, slab_volume

__all__ = ["mesh_stack", "mesh_figures", "mesh_section", "smooth_mesh", "decimate_mesh"]


def mesh_stack(stack, *, jobs=None):
    """The watertight mesh of a stack of Sections.

    Parameters
    ----------
    stack : SliceStack
        Of Sections, at any (uneven) z.
    jobs : int or concurrent.futures.Executor, optional
        Where the slabs are meshed (see :meth:`SliceStack.refine`).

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
    """
    plan = layer_plan(stack)
    grid = stack.grid
    layers = _SLAB_VOXELS // ((grid.shape[0] + 2) * (grid.shape[1] + 2))
    slabs = _slabs(len(plan), max(layers, 1))
    tasks = [([None if i is None else stack.sections[i].mask for i, _ in plan[a:b]], [z for _, z in plan[a:b]])
             for a, b in slabs]
    with _workers_of(jobs) as workers:
        work = len(plan) * grid.shape[0] * grid.shape[1]
        # One task per group of slabs, so that few masks cross to workers.
        groups = workers.split(len(tasks), work)
        parts = workers.map(_mesh_slabs, [tasks[a:b] for a, b in groups], grid.spacing, padded_origin(grid),
                            _far(grid))
        # Meshing is the last step that needs worker processes: let their
        # memory go before the largest step that follows.
        workers.release_processes()
    del tasks
    return _certified(*_weld([p for group in parts for p in group], parts))


#: Voxels per meshed slab (32 MB of float32 distances): small enough to
#: share out among workers, large enough that the layer two slabs share
#: (computed by both) is a small part of each.
_SLAB_VOXELS = 1 << 23


def _slabs(n, layers):
    """Ranges of layers ``[a, b)``, consecutive ones sharing one layer."""
    if n <= layers + 1:
        return [(0, n)]
    starts = list(range(0, n - 1, layers))
    return [(a, min(a + layers + 1, n)) for a in starts]


def _workers_of(jobs):
    from ._workers import Workers

    if isinstance(jobs, Workers):
        return contextlib.nullcontext(jobs)
    return Workers(jobs)


def _weld(pieces, owner):
    """One triangle soup from the slab meshes, each vertex of a shared
    layer taken once. Returns ``(vertices, faces, merge)``; ``merge`` is
    True if the two sides of a shared layer did not match exactly (then
    manifold3d merges by position instead). ``owner``, the list that holds
    the pieces, is emptied as they are used, so that they are freed."""
    if not any(p is not None for p in pieces):
        raise MeshError("the surface has no faces", status="Empty")
    remap, offset, welded = [], 0, True
    for k, piece in enumerate(pieces):
        if piece is None:
            continue
        xyz, _, first, _ = piece
        index = np.arange(offset, offset + len(xyz))
        before = pieces[k - 1] if k else None
        if before is not None and len(first):
            last = before[3]
            a = np.lexsort(before[0][last, :2].T)
            b = np.lexsort(xyz[first, :2].T)
            if len(a) == len(b) and np.array_equal(before[0][last[a], :2], xyz[first[b], :2]):
                index[first[b]] = remap[-1][last[a]]
            else:
                welded = False
        remap.append(index)
        offset += len(xyz)
    live = [p for p in pieces if p is not None]
    owner.clear()
    pieces.clear()
    vertices = np.concatenate([p[0] for p in live])
    faces = np.concatenate([index[p[1]] for p, index in zip(live, remap)])
    return vertices, faces, not welded


def _mesh_slabs(tasks, spacing, origin, far):
    return [_mesh_slab(masks, z, spacing, origin, far) for masks, z in tasks]


def _mesh_slab(masks, z, spacing, origin, far):
    """``(vertices, faces, first, last)`` of one slab, with the indices of
    the vertices on its first and last layer, or None if no surface passes
    it."""
    if all(m is None for m in masks):
        return None
    volume = slab_volume(masks, spacing, far)
    if not (volume.min() < 0.0 < volume.max()):
        return None
    verts, faces, _, _ = measure.marching_cubes(
        volume, level=0.0, spacing=(1.0, spacing[0], spacing[1]),
        gradient_direction="ascent", allow_degenerate=False)
    z = np.asarray(z, dtype=np.float64)
    layer = verts[:, 0]
    k = np.clip(np.floor(layer).astype(np.intp), 0, len(z) - 1)
    frac = layer - k
    # frac == 0 gives z[k] itself: a vertex on a shared layer lands on the
    # same point from both of its slabs.
    zs = z[k] + frac * (z[np.minimum(k + 1, len(z) - 1)] - z[k])
    xyz = np.column_stack([origin[1] + verts[:, 2], origin[0] + verts[:, 1], zs])
    return xyz, faces, np.flatnonzero(layer == 0), np.flatnonzero(layer == len(z) - 1)


def _certified(vertices, faces, merge=True):
    """Pass a triangle soup through manifold3d, which certifies a closed,
    oriented 2-manifold (or names what is wrong) and collapses degenerate
    triangles; the result is turned outward.

    ``merge``: let manifold3d first merge coincident vertices along open
    edges (smoothing, decimation; a slab weld that did not match). manifold3d
    goes first: a pair of coincident, opposite triangles (which decimation
    can leave) is a fin it resolves, while deleting one of the pair
    beforehand would open the surface.
    """
    if len(faces) == 0:
        raise MeshError("the surface has no faces", status="Empty")
    manifold = _manifold.to_manifold(vertices, faces, merge=merge)
    del vertices, faces  # the largest step follows; the caller holds no copy
    out = _manifold.to_trimesh(manifold)
    if _manifold.volume(manifold) < 0:
        out.invert()
    return out


def _signed_volumes(mesh):
    """The signed volume of the tetrahedron from the origin to every face
    (their sum is the enclosed volume of a closed mesh)."""
    v = mesh.vertices
    f = mesh.faces
    (x0, y0, z0), (x1, y1, z1), (x2, y2, z2) = (v[f[:, k]].T for k in range(3))
    return (x0 * (y1 * z2 - z1 * y2) - y0 * (x1 * z2 - z1 * x2) + z0 * (x1 * y2 - y1 * x2)) / 6.0


def mesh_figures(mesh):
    """The figures a report gives about a mesh.

    Returns
    -------
    dict
        ``vertices``, ``faces``, ``watertight``, ``winding_consistent``,
        ``volume``, ``area``, ``bounds`` ((2, 3) list), ``components`` and
        ``per_component`` (largest first): for each, ``faces``, ``volume``,
        ``euler`` and ``genus`` (for a closed orientable surface,
        genus = (2 - χ) / 2).
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    faces = mesh.faces
    n_vertices = len(mesh.vertices)
    # Components joined through vertices; manifold3d keeps the two sides of
    # a pinch as distinct vertices, so these are the surface's components.
    edges = mesh.edges_unique
    graph = coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n_vertices, n_vertices))
    count, label = connected_components(graph, directed=False)
    used = np.zeros(n_vertices, bool)
    used[faces.reshape(-1)] = True
    face_label = label[faces[:, 0]]
    volume = np.bincount(face_label, _signed_volumes(mesh), count)
    n_faces = np.bincount(face_label, minlength=count)
    n_edges = np.bincount(label[edges[:, 0]], minlength=count)
    n_verts = np.bincount(label[used], minlength=count)
    per = []
    for k in np.argsort(-np.abs(volume), kind="stable"):
        if n_faces[k] == 0:
            continue  # an unreferenced vertex
        euler = int(n_verts[k] - n_edges[k] + n_faces[k])
        per.append({"faces": int(n_faces[k]), "volume": float(volume[k]), "euler": euler,
                    "genus": (2 - euler) // 2})
    return {
        "vertices": int(n_vertices),
        "faces": int(len(faces)),
        "watertight": bool(mesh.is_watertight),
        "winding_consistent": bool(mesh.is_winding_consistent),
        "volume": float(volume.sum()),
        "area": float(mesh.area),
        "bounds": mesh.bounds.tolist(),
        "components": len(per),
        "per_component": per,
    }


def smooth_mesh(mesh, *, method="taubin", iterations=10):
    """Smooth a mesh without opening it, keeping its volume.

    Parameters
    ----------
    mesh : trimesh.Trimesh
    method : {"taubin", "sinc"}
        Taubin's λ|μ filter (trimesh) or the windowed-sinc filter (VTK,
        through pyvista); both shrink far less than Laplacian smoothing.
    iterations : int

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
        poly = pv.wrap(mesh).smooth_taubin(n_iter=iterations, pass_band=0.1, normalize_coordinates=True)
        vertices, faces = poly.points, poly.faces.reshape(-1, 4)[:, 1:]
    else:
        raise InputError(f"smooth: unknown method {method!r}; use 'taubin' or 'sinc'")
    return _certified(vertices, faces)


def decimate_mesh(mesh, target_faces):
    """Reduce a mesh to about ``target_faces`` faces, keeping it closed.

    Quadric error decimation (fast-simplification), then certified again by
    manifold3d (which merges what the collapses left coincident).
    """
    import fast_simplification

    if isinstance(target_faces, bool) or int(target_faces) < 4:
        raise InputError(f"decimate: target face count must be at least 4, got {target_faces!r}")
    if target_faces >= len(mesh.faces):
        return mesh
    vertices, faces = fast_simplification.simplify(
        np.array(mesh.vertices, dtype=np.float64, order="C"), np.array(mesh.faces, dtype=np.int64, order="C"),
        target_count=int(target_faces))
    return _certified(vertices, faces)


def mesh_section(mesh, z):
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
    import shapely

    z = float(z)
    lo, hi = mesh.bounds[:, 2]
    # A plane on a flat cap cuts nothing cleanly: take the cap's outline
    # from just inside.
    nudge = 1e-6 * max(hi - lo, 1.0)
    if abs(z - lo) <= nudge:
        z = lo + nudge
    elif abs(z - hi) <= nudge:
        z = hi - nudge
    path = mesh.section(plane_origin=[0.0, 0.0, z], plane_normal=[0.0, 0.0, 1.0])
    if path is None:
        return shapely.Polygon()
    to_plane = np.eye(4)
    to_plane[2, 3] = -z
    planar, _ = path.to_2D(to_2D=to_plane)
    # Closed curves nested by depth (even: outline, odd: hole), as Sections
    # polygonise; trimesh's own nesting would need rtree.
    rings = [shapely.linearrings(c) for c in planar.discrete if len(c) >= 4]
    if not rings:
        return shapely.Polygon()
    from .section import _nest_rings

    valid = shapely.make_valid(_nest_rings(rings, tolerance=0.0))
    parts = [g for g in shapely.get_parts(valid) if g.geom_type in ("Polygon", "MultiPolygon")]
    return shapely.union_all(parts) if parts else shapely.Polygon()
