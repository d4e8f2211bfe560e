"""Writing meshes and files: by suffix, atomically."""

import os
import pathlib
import tempfile

import trimesh

from .errors import InputError

__all__ = ["MESH_FORMATS", "write_mesh", "write_bytes"]

#: File suffix -> trimesh export type. STL is binary.
MESH_FORMATS = {".stl": "stl", ".glb": "glb", ".ply": "ply", ".obj": "obj"}


def write_bytes(path, data, *, overwrite=False):
    """Write ``data`` to ``path`` atomically: a temporary file, then a rename.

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
            f.write(data)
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


def mesh_bytes(mesh, suffix):
    """A mesh encoded for a file suffix (``.stl``, ``.glb``, ``.ply``, ``.obj``)."""
    kind = MESH_FORMATS.get(suffix.lower())
    if kind is None:
        raise InputError(f"unknown mesh format {suffix!r}: use one of {', '.join(MESH_FORMATS)}")
    data = mesh.export(file_type=kind)
    return data.encode() if isinstance(data, str) else data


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
    return write_bytes(path, mesh_bytes(mesh, path.suffix), overwrite=overwrite)


def read_mesh(path):
    """Read a mesh file back as one trimesh.Trimesh (scenes are concatenated;
    vertices equal in position are merged, as STL stores bare triangles)."""
    return trimesh.load(path, force="mesh")
