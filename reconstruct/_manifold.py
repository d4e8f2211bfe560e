"""The one adapter to manifold3d: status values in, project exceptions out."""

import os

import manifold3d
import numpy as np
import trimesh

from .errors import MeshError

#: What manifold3d raises for a mesh it rejects (4.x); 3.x raises nothing.
_MANIFOLD_ERRORS = tuple(
    e for e in (getattr(manifold3d, "ManifoldError", None),) if isinstance(e, type)
)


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
    # manifold3d 3.x reports a rejected mesh in ``status()``; 4.x raises
    # ``ManifoldError`` carrying the same enum in ``code``. Both end here.
    try:
        manifold = manifold3d.Manifold(mesh)
        status = manifold.status()
    except _MANIFOLD_ERRORS as exc:
        status = getattr(exc, "code", None)
        name = getattr(status, "name", None) or str(exc) or type(exc).__name__
        raise MeshError(f"manifold3d rejected the mesh: {name}", status=name) from None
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
    # Copies: a view would keep manifold3d's mesh alive for as long as the
    # Trimesh, which nanobind reports as a leak where that is to the end.
    vertices = np.array(mesh.vert_properties[:, :3], dtype=np.float64)
    faces = np.array(mesh.tri_verts, dtype=np.int64)
    return trimesh.Trimesh(vertices=vertices, faces=faces, process=False)


def volume(manifold):
    """Signed volume of a Manifold: negative when it is inside out."""
    return float(manifold.volume())


def use_one_thread():
    """Let manifold3d run on this process's thread alone.

    manifold3d runs its larger steps on a thread pool (TBB's) sized, once,
    by the CPUs the process may use when it first runs one. Local worker
    processes, one per core, call this first: with a pool each, the
    workers would run more threads than there are cores and wait for
    them. So the pool is started while the process may use one CPU, and
    then the process gets all of them back. Where the pool already runs,
    this changes nothing.
    """
    if not hasattr(os, "sched_setaffinity"):
        return
    cpus = os.sched_getaffinity(0)
    os.sched_setaffinity(0, {min(cpus)})
    try:
        manifold3d.Manifold.cube().num_vert()
    finally:
        os.sched_setaffinity(0, cpus)
