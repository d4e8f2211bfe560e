"""The one adapter to manifold3d: status values in, project exceptions out."""

import manifold3d
import numpy as np
import trimesh

from .errors import MeshError


def to_manifold(vertices, faces, *, merge=False):
    """A manifold3d Manifold of a triangle mesh, or MeshError naming the status.

    Parameters
    ----------
    vertices : (V, 3) float
    faces : (F, 3) int
    merge : bool
        First merge coincident vertices along open edges (``Mesh64.merge``).
    """
    # Double precision, so that caps stay exactly at the z they were given.
    # No copies of large meshes where the arrays already fit: manifold3d
    # takes writable, C-ordered arrays, and indices are non-negative, so
    # int64 and uint64 share their bits.
    faces = np.require(faces, requirements="CW")
    mesh = manifold3d.Mesh64(
        vert_properties=np.require(vertices, dtype=np.float64, requirements="CW"),
        tri_verts=faces.view(np.uint64) if faces.dtype == np.int64 else faces.astype(np.uint64),
    )
    if merge:
        mesh.merge()
    manifold = manifold3d.Manifold(mesh)
    status = manifold.status()
    if status != manifold3d.Error.NoError:
        raise MeshError(f"manifold3d rejected the mesh: {status.name}", status=status.name)
    if manifold.is_empty():
        raise MeshError("manifold3d rejected the mesh: it is empty", status="Empty")
    return manifold


def to_trimesh(manifold):
    """The Manifold back as a trimesh.Trimesh, as manifold3d indexed it.

    No merging by position: manifold3d's vertices are already shared, and
    two distinct vertices at one position (a pinch it resolved) must stay
    two.
    """
    mesh = manifold.to_mesh64()
    vertices = np.asarray(mesh.vert_properties, dtype=np.float64)[:, :3]
    faces = np.asarray(mesh.tri_verts, dtype=np.int64)
    return trimesh.Trimesh(vertices=vertices, faces=faces, process=False)


def volume(manifold):
    """Signed volume of a Manifold: negative when it is inside out."""
    return float(manifold.volume())
