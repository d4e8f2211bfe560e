"""Export by suffix, atomic writes, round trips."""

import warnings

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from reconstruct.errors import InputError
from reconstruct.export import _join_positions, check_stored_mesh, mesh_bytes, read_mesh, write_bytes, write_mesh


@pytest.fixture(scope="module")
def mesh():
    return trimesh.creation.icosphere(subdivisions=3)


@pytest.mark.parametrize("suffix", [".stl", ".glb", ".ply", ".obj"])
def test_round_trip(mesh, tmp_path, suffix):
    path = write_mesh(mesh, tmp_path / f"m{suffix}")
    back = read_mesh(path)  # STL stores bare triangles: vertices come back merged
    assert len(back.vertices) == len(mesh.vertices)
    assert back.volume == pytest.approx(mesh.volume, rel=1e-6)
    if suffix == ".stl":
        assert path.read_bytes()[:5] != b"solid"  # binary


@pytest.mark.parametrize("threads", [1, 3])
@pytest.mark.parametrize("faces", [0, 1, 99, 100, 1280])
def test_stl_written_in_chunks_is_trimesh_s_stl(mesh, tmp_path, faces, threads):
    part = trimesh.Trimesh(vertices=mesh.vertices, faces=mesh.faces[:faces], process=False)
    chunks = list(mesh_bytes(part, ".stl", chunk_faces=100, threads=threads))
    assert len(chunks) == 1 + -(-faces // 100)
    assert b"".join(chunks) == part.export(file_type="stl")
    assert write_bytes(tmp_path / "m.stl", chunks).read_bytes() == part.export(file_type="stl")
    if faces < len(mesh.faces):  # a part of a closed mesh is open, and is not written
        with pytest.raises(InputError, match="reads back (open|empty)"):
            write_mesh(part, tmp_path / "open.stl")
        assert [p.name for p in tmp_path.iterdir()] == ["m.stl"]


def test_stl_of_degenerate_faces_has_trimesh_s_zero_normals(mesh):
    faces = mesh.faces[:20].copy()
    faces[[3, 11, 12], 2] = faces[[3, 11, 12], 0]  # zero area
    part = trimesh.Trimesh(vertices=mesh.vertices, faces=faces, process=False)
    assert not part.face_normals[[3, 11, 12]].any()
    assert b"".join(mesh_bytes(part, ".stl", chunk_faces=7)) == part.export(file_type="stl")


def test_writes_are_atomic_and_do_not_overwrite(mesh, tmp_path):
    path = tmp_path / "m.stl"
    path.write_bytes(b"keep me")
    with pytest.raises(ValueError, match="the file exists"):
        write_mesh(mesh, path)
    assert path.read_bytes() == b"keep me"

    target = tmp_path / "x.bin"
    with pytest.raises(TypeError):
        write_bytes(target, object())  # a failure while writing
    assert not target.exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".x.bin")]
    write_mesh(mesh, path, overwrite=True)
    assert len(read_mesh(path).faces) == len(mesh.faces)


def test_unknown_format(mesh, tmp_path):
    with pytest.raises(ValueError, match="unknown mesh format '.xyz'"):
        write_mesh(mesh, tmp_path / "m.xyz")


@pytest.mark.parametrize("suffix", [".stl", ".glb", ".ply", ".obj"])
def test_a_mesh_that_float32_would_close_up_is_refused(mesh, tmp_path, suffix):
    """Every format keeps 32-bit floats; readers join equal vertices, so the file would not be closed."""
    far = mesh.copy()
    far.vertices[:, 2] += 3.5e11
    path = tmp_path / f"far{suffix}"
    with pytest.raises(ValueError, match=f"far\\{suffix}: the mesh as written in 32-bit floats reads back"):
        write_mesh(far, path)
    assert not path.exists()


@settings(max_examples=200, deadline=None)
@given(arrays(np.float32, st.tuples(st.integers(1, 60), st.just(3)),
              elements=st.sampled_from([np.float32(x) for x in (0.0, 1.0, -1.0, 0.5, 1e-30, 3.0e38, -0.0)])))
def test_joined_positions_match_the_brute_force_join(v):
    # Few distinct values: many rows share x and y, some share all three (and 0.0 is not -0.0, bit for bit).
    first = {}
    brute = [first.setdefault(row.tobytes(), len(first)) for row in v]
    v = np.ascontiguousarray(v)
    v.flags.writeable = False  # as read from a file by some readers
    joined, first = _join_positions(v)
    assert np.array_equal(joined[first], np.arange(len(first)))
    assert len(set(joined.tolist())) == len(first)
    assert all((joined[a] == joined[b]) == (brute[a] == brute[b]) for a in range(len(v)) for b in range(len(v)))


# --- the file read back as stored ---------------------------------------------------


def _closed_by_brute_force(faces):
    """Every directed edge once, and its reverse once: a plain dict count."""
    count = {}
    for a, b, c in faces:
        for e in ((a, b), (b, c), (c, a)):
            count[e] = count.get(e, 0) + 1
    return all(n == 1 and count.get((e[1], e[0])) == 1 for e, n in count.items()) and all(
        len({a, b, c}) == 3 for a, b, c in faces)


@pytest.mark.parametrize("suffix", [".stl", ".glb", ".ply", ".obj"])
@pytest.mark.parametrize("damage", ["none", "drop", "flip", "far"])
def test_stored_mesh_is_checked_as_read_back(mesh, tmp_path, suffix, damage):
    faces, vertices = mesh.faces.copy(), mesh.vertices.copy()
    if damage == "drop":
        faces = faces[1:]
    elif damage == "flip":
        faces[0] = faces[0][::-1]
    elif damage == "far":  # float32 joins neighbouring vertices out here
        vertices = vertices + [0.0, 0.0, 3.5e13]
    m = trimesh.Trimesh(vertices=vertices, faces=faces, process=False)
    path = tmp_path / f"m{suffix}"
    expect_closed = damage == "none"
    assert _closed_by_brute_force(faces.tolist()) == (damage in ("none", "far"))
    if expect_closed:
        assert write_mesh(m, path) == path
        check_stored_mesh(path, suffix)
    else:
        with pytest.raises(InputError, match=f"{path}: .*reads back|32-bit floats") as err:
            write_mesh(m, path)
        assert "\n" not in str(err.value)
        assert not path.exists() and not list(tmp_path.iterdir())


@pytest.mark.parametrize("suffix", [".stl", ".ply"])
def test_a_mesh_turned_inside_out_is_refused(mesh, tmp_path, suffix):
    """Every face flipped: closed and consistent, but of negative volume."""
    inverted = trimesh.Trimesh(vertices=mesh.vertices, faces=mesh.faces[:, ::-1], process=False)
    path = tmp_path / f"m{suffix}"
    with pytest.raises(InputError, match="reads back inside out"):
        write_mesh(inverted, path)
    assert not list(tmp_path.iterdir())


def test_stored_check_follows_the_brute_force_reference(mesh, tmp_path):
    rng = np.random.default_rng(5)
    for k in range(20):
        faces = mesh.faces.copy()
        hit = rng.integers(len(faces), size=rng.integers(0, 3))
        faces[hit] = faces[hit][:, ::-1]
        part = trimesh.Trimesh(vertices=mesh.vertices, faces=faces, process=False)
        path = write_bytes(tmp_path / f"m{k}.stl", mesh_bytes(part, ".stl"))
        closed = _closed_by_brute_force(faces.tolist())
        try:
            check_stored_mesh(path, ".stl")
            ok = True
        except InputError:
            ok = False
        assert ok == closed


# --- all or nothing, and no name taken twice ---------------------------------------------


def _leftovers(folder):
    return sorted(p.name for p in folder.iterdir() if p.name.startswith(".reconstruct-"))


def test_a_name_taken_while_writing_is_refused_not_clobbered(tmp_path):
    """Without overwrite the name is taken by a hard link: a file another
    process creates there during the write stays as it is."""
    from reconstruct.export import write_files

    out = tmp_path / "m.json"

    def meanwhile(tmp):
        out.write_bytes(b"someone else's")

    with pytest.raises(InputError, match="appeared while this run was writing"):
        write_files([(out, b"ours", meanwhile)])
    assert out.read_bytes() == b"someone else's" and _leftovers(tmp_path) == []


def test_outputs_are_written_all_or_none(tmp_path):
    from reconstruct.export import write_files

    old = tmp_path / "b.json"
    old.write_bytes(b"old")
    files = [(tmp_path / "a.json", b"a", None), (old, b"new", None), (tmp_path / "c.json", b"c", None)]

    def refuse(tmp):
        raise InputError("refused")

    with pytest.raises(InputError, match="refused"):  # the last file fails its check
        write_files(files[:2] + [(tmp_path / "c.json", b"c", refuse)], overwrite=True)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b.json"] and old.read_bytes() == b"old"
    (tmp_path / "c.json").mkdir()  # the last name cannot be taken: the first two are undone
    with pytest.raises(OSError):
        write_files(files, overwrite=True)
    assert not (tmp_path / "a.json").exists() and old.read_bytes() == b"old" and _leftovers(tmp_path) == []
    (tmp_path / "c.json").rmdir()
    assert write_files(files, overwrite=True) and old.read_bytes() == b"new" and _leftovers(tmp_path) == []


def test_a_full_disk_names_the_file(tmp_path):
    import errno

    def chunks():
        yield b"x" * 10
        raise OSError(errno.ENOSPC, "No space left on device")

    out = tmp_path / "big.stl"
    with pytest.raises(OSError) as exc:
        write_bytes(out, chunks())
    assert exc.value.filename == str(out) and exc.value.errno == errno.ENOSPC
    assert list(tmp_path.iterdir()) == []


def test_the_longest_legal_name_is_written(tmp_path):
    out = tmp_path / ("n" * 250 + ".stl")  # the temporary file's name is short whatever this one's length
    assert write_bytes(out, b"data").read_bytes() == b"data" and _leftovers(tmp_path) == []


@pytest.mark.parametrize("scale, refused", [(1.0, False), (1e-8, True)])
def test_an_stl_that_trimesh_would_join_up_is_refused(tmp_path, scale, refused):
    """Distinct 32-bit corners closer than trimesh's merge tolerance: the exact check passes, trimesh reads it
    open; the read-back asks trimesh whenever its rounding would join more than the exact join."""
    tiny = trimesh.creation.icosphere(subdivisions=3)
    tiny.apply_scale(scale)
    path = tmp_path / "tiny.stl"
    if refused:
        with pytest.raises(InputError, match="open to trimesh"):
            write_mesh(tiny, path)
        assert not path.exists()
    else:
        write_mesh(tiny, path)
        assert read_mesh(path).is_watertight


@pytest.mark.parametrize("scale", [1e-9, 3e-8, 1e-7, 0.1, 1.0, 1e3, 1e6, 1e9, 1e11])
@pytest.mark.parametrize("shift", [0.0, 0.2, 0.49])
def test_trimesh_is_skipped_only_where_it_joins_as_the_exact_join(tmp_path, scale, shift):
    """The shortcut's claim against trimesh itself (the reference): where it says trimesh joins the corners
    exactly as the bitwise join does, trimesh's vertices are those."""
    from reconstruct.export import _joins_as_trimesh

    m = trimesh.creation.icosphere(subdivisions=2)
    m.apply_scale(scale)
    m.apply_translation([shift, -shift, 0.0])
    path = tmp_path / "m.stl"
    m.export(path)
    corners = np.ascontiguousarray(trimesh.load(path, process=False).triangles.reshape(-1, 3), dtype=np.float32)
    joined, first = _join_positions(corners)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        loaded = trimesh.load(path)
    if _joins_as_trimesh(corners[first]):
        assert len(loaded.vertices) == int(joined.max()) + 1
