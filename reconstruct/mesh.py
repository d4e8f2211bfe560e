"""From a signed-distance volume to a watertight, outward-oriented mesh.

Marching cubes (scikit-image, Lewiner) runs in index space; vertices are
then mapped to physical (x, y, z), the z through the true z of every layer,
so uneven spacing comes out at the right heights. The result goes through
manifold3d, which either certifies a closed 2-manifold or names what is
wrong, and comes back as a trimesh.
"""

import numpy as np
import pyvista as pv
import trimesh
from skimage import measure

from . import _manifold
from .errors import InputError, MeshError
from .volume import stack_volume

__all__ = ["mesh_stack", "mesh_figures", "mesh_section", "smooth_mesh", "decimate_mesh"]


def mesh_stack(stack):
    """The watertight mesh of a stack of Sections.

    Parameters
    ----------
    stack : SliceStack
        Of Sections, at any (uneven) z.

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
    """
    volume, z, origin = stack_volume(stack)
    return _mesh_volume(volume, z, origin, stack.grid.spacing)


def _mesh_volume(volume, z, origin, spacing):
    verts, faces, _, _ = measure.marching_cubes(
        volume, level=0.0, spacing=(1.0, spacing[0], spacing[1]),
        gradient_direction="ascent", allow_degenerate=False)
    layer = verts[:, 0]
    k = np.clip(np.floor(layer).astype(np.intp), 0, len(z) - 2)
    frac = layer - k
    zs = z[k] + frac * (z[k + 1] - z[k])
    xyz = np.column_stack([origin[1] + verts[:, 2], origin[0] + verts[:, 1], zs])
    return _certified(xyz, faces)


def _certified(vertices, faces):
    """Pass a triangle soup through manifold3d; no degenerate or duplicate
    faces come out, and the result is closed and outward-oriented.

    manifold3d goes first: a pair of coincident, opposite triangles (which
    decimation can leave) is a fin it resolves, while deleting one of the
    pair beforehand would open the surface.
    """
    mesh = trimesh.Trimesh(vertices=vertices, faces=faces, process=True)
    if len(mesh.faces) == 0:
        raise MeshError("the surface has no faces", status="Empty")
    out = _manifold.to_trimesh(_manifold.to_manifold(mesh.vertices, mesh.faces))
    keep = out.nondegenerate_faces() & out.unique_faces()
    if not keep.all():
        out.update_faces(keep)
        out.remove_unreferenced_vertices()
        out = _manifold.to_trimesh(_manifold.to_manifold(out.vertices, out.faces))
    return _closed(out)


def _closed(mesh):
    """Orient outward and check what manifold3d certified."""
    if mesh.volume < 0:
        mesh.invert()
    if not (mesh.is_watertight and mesh.is_winding_consistent and mesh.is_volume):
        raise MeshError("the mesh is not a closed, consistently wound volume after manifold3d", status="NotManifold")
    return mesh


def mesh_figures(mesh):
    """The figures a report gives about a mesh.

    Returns
    -------
    dict
        ``vertices``, ``faces``, ``watertight``, ``winding_consistent``,
        ``volume``, ``area``, ``bounds`` ((2, 3) list), ``components`` and
        ``per_component``: for each, ``faces``, ``volume``, ``euler`` and
        ``genus`` (for a closed orientable surface, genus = (2 - χ) / 2).
    """
    parts = mesh.split(only_watertight=False)
    per = []
    for p in sorted(parts, key=lambda p: -abs(p.volume)):
        euler = int(p.euler_number)
        per.append({"faces": int(len(p.faces)), "volume": float(p.volume), "euler": euler,
                    "genus": (2 - euler) // 2})
    return {
        "vertices": int(len(mesh.vertices)),
        "faces": int(len(mesh.faces)),
        "watertight": bool(mesh.is_watertight),
        "winding_consistent": bool(mesh.is_winding_consistent),
        "volume": float(mesh.volume),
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
