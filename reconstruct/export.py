"""Writing meshes and files: by suffix, atomically."""

import collections
import concurrent.futures
import os
import pathlib
import tempfile

import numpy as np
import trimesh

from .errors import InputError

__all__ = ["MESH_FORMATS", "write_mesh", "write_bytes"]

#: File suffix -> trimesh export type. STL is binary.
MESH_FORMATS = {".stl": "stl", ".glb": "glb", ".ply": "ply", ".obj": "obj"}


def write_bytes(path, data, *, overwrite=False):
    """Write ``data`` (bytes, or an iterable of bytes written in turn) to
    ``path`` atomically: a temporary file, then a rename.

    A failure part-way never leaves a half-written file, and an existing
    file is only replaced when ``overwrite`` is true.
    """
    path = pathlib.Path(path)
    if path.exists() and not overwrite:
        raise InputError(f"{path}: the file exists (use --force to overwrite it)")
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".part")
    try:
        with os.fdopen(fd, "wb") as f:
            for chunk in [data] if isinstance(data, (bytes, bytearray, memoryview)) else data:
                f.write(chunk)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes it private; a written file is not
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def _umask():
    mask = os.umask(0)
    os.umask(mask)
    return mask


def mesh_bytes(mesh, suffix, *, name=None):
    """A mesh encoded for a file suffix (``.stl``, ``.glb``, ``.ply``, ``.obj``).

    Returns
    -------
    iterable of bytes
        To be written in turn (:func:`write_bytes` takes it). Binary STL is
        encoded as it is written, a quarter of a million faces at a time:
        trimesh's encoder needs about 150 bytes per face at once, more than
        the rest of a large job. Every check is made here, before anything
        is written.

    Raises
    ------
    InputError
        For an unknown suffix, or if two vertices of the mesh would become
        one in 32-bit floats (the precision of these formats): the file
        would read back as a mesh that is no longer closed. ``name`` (the
        file) starts the message.
    """
    kind = MESH_FORMATS.get(suffix.lower())
    where = f"{name}: " if name else ""
    if kind is None:
        raise InputError(f"{where}unknown mesh format {suffix!r}: use one of {', '.join(MESH_FORMATS)}")
    _check_float32(mesh, where)
    if kind == "stl" and isinstance(mesh, trimesh.Trimesh):
        return _stl_chunks(mesh)
    data = mesh.export(file_type=kind)
    return [data.encode() if isinstance(data, str) else data]


#: Faces per chunk of a streamed STL file (about 13 MB encoded, 50 MB
#: while it is encoded).
_STL_FACES_PER_CHUNK = 1 << 18

#: Threads that encode STL chunks: numpy lets go of the GIL in most of the
#: encoding's array steps (5 M faces: 1.9-2.0 s on one thread, 1.6-1.7 s
#: on two).
_STL_THREADS = min(4, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1)


def _stl_chunks(mesh):
    """Binary STL in chunks of faces: the header (whose face count is the
    whole mesh's) and then the faces' records, encoded by a few threads
    while earlier chunks are written, at most one chunk ahead per thread."""
    vertices, faces = np.asarray(mesh.vertices, dtype=np.float64), mesh.faces
    yield trimesh.exchange.stl.export_stl(trimesh.Trimesh())[:80] + np.array(len(faces), "<u4").tobytes()
    with concurrent.futures.ThreadPoolExecutor(_STL_THREADS) as pool:
        pending = collections.deque()
        for start in range(0, len(faces), _STL_FACES_PER_CHUNK):
            pending.append(pool.submit(_stl_records, vertices, faces[start:start + _STL_FACES_PER_CHUNK]))
            if len(pending) > _STL_THREADS:
                yield pending.popleft().result()
        while pending:
            yield pending.popleft().result()


def _stl_records(vertices, faces):
    """The binary STL records of faces: what trimesh's ``export_stl`` writes
    for them (its dtype, its edge cross products, its unit normals with
    zeros for degenerate faces), without a Trimesh, whose cache hashes the
    vertices at every chunk, and without the BLAS product in trimesh's
    normalisation (its threads would spin against the encoding threads):
    the squared lengths are summed in the same order."""
    triangles = vertices[faces]
    crosses = trimesh.triangles.cross(triangles)
    squares = crosses * crosses
    norms = np.sqrt(squares[:, 0] + squares[:, 1] + squares[:, 2])
    valid = norms > trimesh.util.TOL_ZERO
    records = np.zeros(len(faces), dtype=trimesh.exchange.stl._stl_dtype)
    if valid.all():
        records["normals"] = crosses * (norms ** -1)[:, None]
    else:
        records["normals"][valid] = crosses[valid] * (norms[valid] ** -1)[:, None]
    records["vertices"] = triangles
    return records.tobytes()


def _check_float32(mesh, where):
    """Every format here stores vertices as 32-bit floats (OBJ as about as
    many digits), and readers merge vertices at one position: vertices
    that round to one point would close up the mesh wrongly."""
    meshes = mesh.geometry.values() if isinstance(mesh, trimesh.Scene) else [mesh]
    for m in meshes:
        v = np.ascontiguousarray(np.asarray(m.vertices, dtype=np.float32))
        merged = _coinciding(v)
        if merged:
            raise InputError(
                f"{where}{merged} vertices of the mesh become one in 32-bit floats (coordinates up to "
                f"{float(np.abs(m.vertices).max()):.3g}, too far from the origin for the mesh's detail); "
                "shift or rescale the input's coordinates")


def _coinciding(v):
    """How many rows of ``v`` (V, 3) float32 repeat an earlier one, bit for
    bit. Rows are sorted by a 64-bit hash of their bits, and only the few
    that share a hash are compared whole: a unique of the 12-byte rows took
    1.0 s for the 2.5 M vertices of a 5 M-face mesh. (A key of x and y
    alone does not do: meshes of stacks repeat them from layer to layer.)"""
    bits = v.view(np.uint32).astype(np.uint64)
    mixed = (bits[:, 0] * np.uint64(0x9E3779B97F4A7C15)) ^ (bits[:, 1] * np.uint64(0xC2B2AE3D27D4EB4F)) \
        ^ (bits[:, 2] * np.uint64(0x165667B19E3779F9))
    order = np.argsort(mixed)
    ties = np.flatnonzero(mixed[order[1:]] == mixed[order[:-1]])
    if ties.size == 0:
        return 0
    rows = np.unique(np.concatenate([order[ties], order[ties + 1]]))
    shared = np.ascontiguousarray(v[rows])
    return len(rows) - len(np.unique(shared.view(np.dtype((np.void, 12))).ravel()))


def write_mesh(mesh, path, *, overwrite=False):
    """Write a mesh, the format chosen by the file suffix.

    Parameters
    ----------
    mesh : trimesh.Trimesh or trimesh.Scene
    path : str or path-like
        ``.stl`` (binary), ``.glb``, ``.ply`` or ``.obj``.
    overwrite : bool
        Replace an existing file.

    Returns
    -------
    pathlib.Path
    """
    path = pathlib.Path(path)
    return write_bytes(path, mesh_bytes(mesh, path.suffix, name=path), overwrite=overwrite)


def read_mesh(path):
    """Read a mesh file back as one trimesh.Trimesh (scenes are concatenated;
    vertices equal in position are merged, as STL stores bare triangles)."""
    return trimesh.load(path, force="mesh")
