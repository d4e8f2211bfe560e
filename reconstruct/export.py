"""Writing meshes and files: by suffix, atomically."""

from __future__ import annotations

import collections
import concurrent.futures
import errno
import os
import pathlib
import secrets
import warnings
from typing import TYPE_CHECKING

import numpy as np
import trimesh

from ._distance import compiled
from ._slabs import edge_uses, signed_volume
from .errors import InputError

if TYPE_CHECKING:
    from collections.abc import Callable, Iterable, Sequence

    #: What a file's bytes may be given as: bytes, or an iterable of bytes written in turn.
    Data = bytes | Iterable[bytes]

__all__ = ["MESH_FORMATS", "Staging", "write_mesh", "write_mesh_bytes", "write_bytes", "write_files", "mesh_check",
           "check_stored_mesh"]

#: File suffix -> trimesh export type. STL is binary.
MESH_FORMATS = {".stl": "stl", ".glb": "glb", ".ply": "ply", ".obj": "obj"}


def write_bytes(path: str | os.PathLike, data: Data, *, overwrite: bool = False,
                check: Callable | None = None) -> pathlib.Path:
    """Write ``data`` to ``path`` atomically: :func:`write_files` with one file.

    Parameters
    ----------
    path : str or path-like
    data : bytes or iterable of bytes
        Written in turn.
    overwrite : bool
        Replace an existing file.
    check : callable, optional
        Called with the temporary file's path once it is complete; an
        exception from it refuses the write.

    Returns
    -------
    pathlib.Path
    """
    return write_files([(path, data, check)], overwrite=overwrite)[0]


def write_files(files: Sequence[tuple[str | os.PathLike, Data, Callable | None]], *, overwrite: bool = False
                ) -> list[pathlib.Path]:
    """Write several files all or nothing (:class:`Staging`).

    Parameters
    ----------
    files : sequence of (path, data, check)
        ``data`` is bytes or an iterable of bytes; ``check`` (or None) is
        called with the temporary file's path once it is complete, and an
        exception from it refuses the whole write.
    overwrite : bool
        Replace existing files.

    Returns
    -------
    list of pathlib.Path

    Raises
    ------
    InputError
        For a name that is taken (without ``overwrite``), with
        ``hint="overwrite"``.
    OSError
        For a failed write, naming the file (for example a full disk).
    """
    files = [(pathlib.Path(path), data, check) for path, data, check in files]
    for path, _, _ in files:
        if _taken(path) and not overwrite:
            raise InputError(f"{path}: the file exists", hint="overwrite")
    with Staging(overwrite=overwrite) as staging:
        for path, data, check in files:
            staging.add(path, data, check)
        return staging.publish()


class Staging:
    """Files written one at a time, as a job makes them, that take their
    names together at the end: all or nothing.

    :meth:`add` writes a file in full to a temporary file in its folder and
    checks it; :meth:`publish` then gives every file its name, one after
    another. A failure at any point, or leaving the ``with`` block without
    publishing, removes every temporary file and undoes the names already
    taken (a file that was replaced gets its old content back), so a run
    leaves all its outputs or none, and holds one file at a time.

    Without ``overwrite`` a name is taken without replacing: by a hard link
    of the temporary file (or, where the file system has none, by creating
    the name exclusively first), so a file that another process created
    there in the meantime is refused, never clobbered.

    Examples
    --------
    >>> import tempfile
    >>> folder = pathlib.Path(tempfile.mkdtemp())
    >>> with Staging() as staging:
    ...     staging.add(folder / "a.txt", b"a")
    ...     staging.add(folder / "b.txt", [b"b", b"c"])
    ...     (folder / "a.txt").exists()  # written, not named yet
    ...     names = staging.publish()
    False
    >>> (folder / "b.txt").read_bytes()
    b'bc'
    """

    def __init__(self, *, overwrite=False):
        self.overwrite = overwrite
        self.paths = []
        # A temporary file's name is on this list before the file exists,
        # so that a signal at any moment leaves nothing behind.
        self.staged = []

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        for tmp in self.staged:
            if os.path.lexists(tmp):
                os.unlink(tmp)
        self.staged = []
        return False

    def add(self, path, data, check=None):
        """Write ``data`` (bytes or an iterable of bytes) for ``path`` and
        check it (``check(temporary path)``, whose exception refuses it)."""
        path = pathlib.Path(path)
        if _taken(path) and not self.overwrite:
            raise InputError(f"{path}: the file exists", hint="overwrite")
        tmp = _written(path, data, self.staged)
        del data  # written: not held while the file is checked
        _checked(tmp, check)
        self.paths.append(path)

    def publish(self):
        """Give every file added its name (or, on any failure, none); returns the paths."""
        _publish_all(self.paths, self.staged, self.overwrite)
        return list(self.paths)


def _publish_all(paths, staged, overwrite):
    """Every staged file under its name, or (on any failure) none."""
    published = []
    try:
        for path, tmp in zip(paths, staged):
            published.append((path, _publish(tmp, path, overwrite)))
    except BaseException:
        for path, backup in reversed(published):
            _unpublish(path, backup)
        raise
    for _, backup in published:
        if backup is not None:
            os.unlink(backup)


def _taken(path):
    return path.exists() or path.is_symlink()  # a dangling link is a name taken too


def _written(path, data, staged):
    """``data`` written to a new temporary file beside ``path`` (a short
    name, whatever the length of ``path``'s), whose name is appended to
    ``staged`` before the file is made; the caller removes it."""
    try:
        tmp, fd = _claim(path, ".part", lambda name: os.open(name, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600),
                         staged, what="a temporary file")
    except FileNotFoundError:
        raise OSError(errno.ENOENT, f"the folder {path.parent} does not exist", str(path)) from None
    except OSError as exc:  # the folder: name the file the user asked for, not the temporary one
        raise OSError(exc.errno, f"cannot write in {path.parent} ({exc.strerror})", str(path)) from None
    try:
        with os.fdopen(fd, "wb") as f:
            for chunk in [data] if isinstance(data, (bytes, bytearray, memoryview)) else data:
                f.write(chunk)
    except OSError as exc:  # a full disk: say which file
        raise OSError(exc.errno, exc.strerror, str(path)) from None
    return tmp


def _checked(tmp, check):
    """A written temporary file checked (``check(tmp)``) and given the
    permissions of a written file (it was made private)."""
    if check is not None:
        check(tmp)
    os.chmod(tmp, 0o666 & ~_umask())


def _publish(tmp, path, overwrite):
    """Give ``tmp`` the name ``path``; returns the backup of the file it
    replaced (a hard link to it), or None."""
    if not overwrite:
        try:
            os.link(tmp, path)
        except FileExistsError:
            raise InputError(f"{path}: the file exists (it appeared while this run was writing)",
                             hint="overwrite") from None
        except OSError:  # no hard links here: take the name exclusively, then move onto it
            try:
                os.close(os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600))
            except FileExistsError:
                raise InputError(f"{path}: the file exists (it appeared while this run was writing)",
                                 hint="overwrite") from None
            os.replace(tmp, path)
        return None
    backup = _backup(path) if _taken(path) and not path.is_dir() else None
    try:
        os.replace(tmp, path)
    except BaseException:
        if backup is not None:
            os.unlink(backup)
        raise
    return backup


def _backup(path):
    """A second name for the file at ``path`` (a hard link), to put it back."""
    return _claim(path, ".old", lambda name: os.link(path, name, follow_symlinks=False), what="a backup")[0]


def _claim(path, suffix, make, names=None, *, what):
    """A new random name ``.reconstruct-*<suffix>`` beside ``path``, taken by
    ``make(name)`` (which raises FileExistsError where the name is taken):
    ``(name, what make returned)``. The name is appended to ``names`` before
    it is taken, and removed from it again if another's file has it."""
    for _ in range(100):
        name = str(path.parent / f".reconstruct-{secrets.token_hex(6)}{suffix}")
        if names is not None:
            names.append(name)
        try:
            return name, make(name)
        except FileExistsError:  # another's file: not ours to remove
            if names is not None:
                names.pop()
    raise OSError(errno.EEXIST, f"no free name for {what}", str(path))


def _unpublish(path, backup):
    """Undo :func:`_publish`: the old file back, or the name removed."""
    if backup is not None:
        os.replace(backup, path)
    elif os.path.lexists(path):
        os.unlink(path)


def _umask():
    mask = os.umask(0)
    os.umask(mask)
    return mask


def mesh_bytes(mesh, suffix, *, name=None, chunk_faces=None, threads=None, units=None):
    """A mesh encoded for a file suffix (``.stl``, ``.glb``, ``.ply``, ``.obj``).

    Parameters
    ----------
    mesh : trimesh.Trimesh or trimesh.Scene
    suffix : str
    name : str, optional
        The file, to start messages.
    units : str, optional
        The coordinates' units, written where the format has a place for
        them: a GLB scene's ``extras`` (``{"units": "µm"}``), and a binary
        STL's 80-byte header (``units: um``, ASCII); PLY and OBJ files do
        not carry them.
    chunk_faces : int, optional
        Faces per encoded chunk of a binary STL file (default 2**18).
    threads : int, optional
        Threads that encode STL chunks (default: the CPUs, at most 4).

    Returns
    -------
    iterable of bytes
        To be written in turn (:func:`write_bytes` takes it). Binary STL is
        encoded as it is written, a quarter of a million faces at a time:
        trimesh's encoder needs about 150 bytes per face at once, more than
        the rest of a large job. Whether the file reads back closed is
        :func:`check_stored_mesh`'s to say, on the written file.

    Raises
    ------
    InputError
        For an unknown suffix; ``name`` (the file) starts the message.
    """
    kind = MESH_FORMATS.get(suffix.lower())
    where = f"{name}: " if name else ""
    if kind is None:
        raise InputError(f"{where}unknown mesh format {suffix!r}: use one of {', '.join(MESH_FORMATS)}")
    if kind == "stl" and isinstance(mesh, trimesh.Trimesh):
        return _stl_chunks(mesh, chunk_faces or _STL_FACES_PER_CHUNK, threads or _STL_THREADS, units)
    if units and kind == "glb":
        if isinstance(mesh, trimesh.Trimesh):
            scene = trimesh.Scene()
            scene.add_geometry(mesh, node_name="mesh", geom_name="mesh")
            mesh = scene
        mesh.metadata["units"] = units
    data = mesh.export(file_type=kind)
    return [data.encode() if isinstance(data, str) else data]


#: One face of a binary STL file: its normal, its three corners and the
#: attribute byte count, little-endian (50 bytes).
_STL_RECORD = np.dtype([("normals", "<f4", (3,)), ("vertices", "<f4", (3, 3)), ("attributes", "<u2")])

#: Faces per chunk of a streamed STL file (about 13 MB encoded, 50 MB
#: while it is encoded).
_STL_FACES_PER_CHUNK = 1 << 18

#: Threads that encode STL chunks: numpy lets go of the GIL in most of the
#: encoding's array steps.
_STL_THREADS = min(4, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1)


def _stl_chunks(mesh, chunk_faces, threads, units=None):
    """Binary STL in chunks of faces: the header (whose face count is the
    whole mesh's) and then the faces' records, encoded by a few threads
    while earlier chunks are written, at most one chunk ahead per thread."""
    vertices, faces = np.asarray(mesh.vertices, dtype=np.float64), mesh.faces
    header = trimesh.exchange.stl.export_stl(trimesh.Trimesh())[:80]
    if units:  # ASCII, and never "solid" first, which readers take for a text STL
        header = f"units: {units.replace('µ', 'u')}".encode("ascii", "replace")[:80].ljust(80, b"\0")
    yield header + np.array(len(faces), "<u4").tobytes()
    with concurrent.futures.ThreadPoolExecutor(threads) as pool:
        pending = collections.deque()
        for start in range(0, len(faces), chunk_faces):
            pending.append(pool.submit(_stl_records, vertices, faces[start:start + chunk_faces]))
            if len(pending) > threads:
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
    records = np.zeros(len(faces), dtype=_STL_RECORD)
    if valid.all():
        records["normals"] = crosses * (norms ** -1)[:, None]
    else:
        records["normals"][valid] = crosses[valid] * (norms[valid] ** -1)[:, None]
    records["vertices"] = triangles
    return records.tobytes()


def write_mesh(mesh: trimesh.Trimesh | trimesh.Scene, path: str | os.PathLike, *, overwrite: bool = False
               ) -> pathlib.Path:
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

    Raises
    ------
    InputError
        If the file would not read back closed (:func:`check_stored_mesh`);
        nothing is written then.
    """
    path = pathlib.Path(path)
    return write_mesh_bytes(path, mesh_bytes(mesh, path.suffix, name=path), overwrite=overwrite)


def write_mesh_bytes(path: str | os.PathLike, data: Data, *, overwrite: bool = False) -> pathlib.Path:
    """:func:`write_bytes` for an encoded mesh (:func:`mesh_bytes`): the
    file is read back as stored (:func:`check_stored_mesh`) before it takes
    its name, and refused unless it is closed.

    Parameters
    ----------
    path : str or path-like
        Its suffix names the format.
    data : bytes or iterable of bytes
        The encoded mesh.
    overwrite : bool
        Replace an existing file.

    Returns
    -------
    pathlib.Path
    """
    return write_bytes(path, data, overwrite=overwrite, check=mesh_check(path))


def mesh_check(path: str | os.PathLike) -> Callable[[str | os.PathLike], None]:
    """The ``check`` of :func:`write_files` for a mesh file to be called
    ``path``: :func:`check_stored_mesh` on the written temporary file.

    Parameters
    ----------
    path : str or path-like
        The file's name; its suffix names the format.

    Returns
    -------
    callable
        ``check(temporary_path)``, raising InputError for a mesh that is not closed.
    """
    path = pathlib.Path(path)
    return lambda tmp: check_stored_mesh(tmp, path.suffix, name=path)


def check_stored_mesh(path: str | os.PathLike, suffix: str, *, name: str | os.PathLike | None = None) -> None:
    """Read a written mesh file back as its format stores it and refuse it
    unless every body is closed and consistently oriented outwards.

    Parameters
    ----------
    path : str or path-like
        The file to read (for example the temporary file that
        :func:`write_bytes` hands to its ``check``).
    suffix : str
        Its format, as a file suffix.
    name : str, optional
        The file as the user knows it, to start the message.

    Raises
    ------
    InputError
        If a body has an edge without exactly one opposite twin, a face
        whose corners coincide, or a volume that is not positive. STL
        stores bare float32 triangles, which readers join by position, so
        its corners are joined bit for bit first; the indexed formats are
        checked as indexed.

    Notes
    -----
    This check is made on the file, not on the mesh in memory: the mesh
    was certified by manifold3d before, and this makes sure that what a
    reader gets is still closed, whatever happened in between (rounding
    to 32-bit floats, an encoder, a library's version).
    """
    kind = MESH_FORMATS.get(suffix.lower())
    where = f"{name or path}: "
    trimesh_joins_the_same = False
    if kind == "stl":
        records = np.fromfile(path, dtype=_STL_RECORD, offset=84)
        corners = np.ascontiguousarray(records["vertices"].reshape(-1, 3))
        del records
        joined, first = _join_positions(corners)
        faces = joined.reshape(-1, 3)
        # The joined vertices are corners bit for bit: the same triangles.
        vertices = corners[first]
        del corners
        trimesh_joins_the_same = _joins_as_trimesh(vertices)
        problem = _open_or_inverted(vertices, faces, faces)
        del vertices, faces, joined, first
        bodies = None  # trimesh reads the file itself, joining corners as it does
    else:
        bodies = _indexed_bodies(path, kind)
        problem = next((p for p in (_open_or_inverted(v, f, f) for v, f in bodies) if p), "")
    if not (problem or trimesh_joins_the_same):
        problem = _trimesh_reads_open(path, kind, bodies)
    if problem:
        raise InputError(
            f"{where}the mesh as written in 32-bit floats reads back {problem}; nothing was written (32-bit floats "
            "far from the origin, and readers that join corners closer than 1e-8, lose the mesh's detail: shift or "
            "rescale the input's coordinates)")


def _indexed_bodies(path, kind):
    """``[(vertices, faces)]`` of an indexed mesh file as trimesh reads it
    (a GLB's meshes as its loader decodes their accessors, before any
    Trimesh is made of them), the vertices in 32-bit floats."""
    if kind == "glb":
        with open(path, "rb") as f:
            decoded = trimesh.exchange.gltf.load_glb(f)
        return [(np.asarray(g["vertices"], np.float32), np.asarray(g["faces"]))
                for g in decoded["geometry"].values()]
    loaded = trimesh.load(str(path), file_type=kind, process=False)
    meshes = loaded.geometry.values() if isinstance(loaded, trimesh.Scene) else [loaded]
    return [(np.asarray(m.vertices, dtype=np.float32), np.asarray(m.faces)) for m in meshes]


def _trimesh_reads_open(path, kind, bodies):
    """What trimesh, the reader most Python users load a mesh with, finds
    wrong with the file, or "". It joins STL corners by position to a
    fixed tolerance, which fails where that tolerance is below the
    spacing of 32-bit floats; the exact check above does not see that. An
    indexed file's ``bodies`` (as read) are processed as its loader
    processes them, one at a time."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # its rounding overflows there, which is what this finds
        if kind == "stl":
            loaded = trimesh.load(str(path), file_type=kind)
            meshes = loaded.geometry.values() if isinstance(loaded, trimesh.Scene) else [loaded]
        else:
            meshes = (trimesh.Trimesh(v, f) for v, f in bodies)
        for m in meshes:
            if not m.is_watertight:
                return "open to trimesh (its corners do not join up)"
            if not m.is_winding_consistent:
                return "with inconsistent winding to trimesh"
    return ""


def _joins_as_trimesh(vertices):
    """Whether trimesh, loading an STL file whose distinct corners (bit for
    bit) are ``vertices``, joins its corners into exactly these vertices,
    so that the exact check above is what it would find. Its rounding to
    ``tol.merge`` joins every pair that is equal bit for bit and may join
    more: distinct corners closer than the tolerance, 0.0 and -0.0, or any
    whose rounding overflows. Corners equal bit for bit round alike, so it
    joins no more exactly when the distinct ones round apart.

    Only coordinates below 1/2 in size can be closer than the tolerance
    and differ (32-bit floats from 1/8 up are at least 1.49e-8 apart, above
    the 1e-8 of ``tol.merge``), so trimesh's rounding is asked only of the
    vertices that have one; the others join as they are.
    """
    digits = trimesh.util.decimal_to_digits(trimesh.tol.merge)
    size = np.abs(vertices)
    if not len(vertices) or not size.max() * 10.0 ** digits < 2.0**62:
        return False
    if size.min() >= 0.5:  # one pass, where the test per vertex takes several
        return True
    small = (size < 0.5).any(axis=1)
    unique, _ = trimesh.grouping.unique_rows(vertices[small].astype(np.float64), digits=digits)
    return len(unique) == np.count_nonzero(small)


def _join_positions(v):
    """Index of each row of ``v`` (N, 3) float32 among its distinct rows,
    bit for bit (as STL readers join corners), numbered in order of first
    appearance, and the first row of each: ``(index (N,), first (D,))``."""
    bits = np.array(v, dtype=np.float32, order="C", copy=not v.flags.writeable).view(np.uint32)
    return _join_kernel(bits, 1 << max(int(2 * len(bits)).bit_length(), 4))


@compiled("Tuple((i8[::1], i8[::1]))(u4[:, ::1], i8)")
def _join_kernel(bits, size):
    # An open-addressing hash table of the distinct rows (size a power of
    # two, at least twice their number): one pass in order, no sort.
    table = np.full(size, -1, np.int64)
    first = np.empty(bits.shape[0], np.int64)
    out = np.empty(bits.shape[0], np.int64)
    mask = np.uint64(size - 1)
    count = 0
    for i in range(bits.shape[0]):
        x, y, z = np.uint64(bits[i, 0]), np.uint64(bits[i, 1]), np.uint64(bits[i, 2])
        h = ((x * np.uint64(0x9E3779B97F4A7C15)) ^ (y * np.uint64(0xC2B2AE3D27D4EB4F))
             ^ (z * np.uint64(0x165667B19E3779F9)))
        slot = (h ^ (h >> np.uint64(29))) & mask
        while True:
            r = table[slot]
            if r < 0:
                table[slot] = count
                first[count] = i
                out[i] = count
                count += 1
                break
            f = first[r]
            if bits[f, 0] == bits[i, 0] and bits[f, 1] == bits[i, 1] and bits[f, 2] == bits[i, 2]:
                out[i] = r
                break
            slot = (slot + np.uint64(1)) & mask
    return out, first[:count].copy()


def _open_or_inverted(vertices, corner_faces, faces):
    """What is wrong with a body, in words, or "" if it is closed, each edge
    paired with one opposite twin, and of positive volume. ``faces`` index
    the joined vertices, ``corner_faces`` the positions in ``vertices``."""
    if len(faces) == 0:
        return "empty"
    f = faces.astype(np.int64)
    collapsed = int(((f[:, 0] == f[:, 1]) | (f[:, 1] == f[:, 2]) | (f[:, 2] == f[:, 0])).sum())
    if collapsed:
        return f"with {collapsed} faces collapsed to a line or a point"
    _, uses, twice_one_way = edge_uses(f, int(f.max()) + 1)
    if twice_one_way:
        return "with edges used twice in one direction (not oriented or not manifold)"
    # With no directed edge twice, an edge is paired with one opposite twin
    # exactly when it is used twice undirected.
    unpaired = int((uses == 1).sum())
    if unpaired:
        return f"open ({unpaired} edges without an opposite twin)"
    v = np.asarray(vertices, dtype=np.float64)
    volume = signed_volume(v - v[0], corner_faces)  # about a vertex of the body: far out, products cancel
    if not volume > 0:
        return f"inside out (volume {volume:.3g})"
    return ""


def read_mesh(path):
    """Read a mesh file back as one trimesh.Trimesh (scenes are concatenated;
    vertices equal in position are merged, as STL stores bare triangles)."""
    return trimesh.load(path, force="mesh")
