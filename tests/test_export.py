"""Export by suffix, atomic writes, round trips."""

import pytest
import trimesh

from reconstruct.export import read_mesh, write_bytes, write_mesh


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
    """Every format keeps 32-bit floats; readers merge equal vertices, so the file would not be closed."""
    far = mesh.copy()
    far.vertices[:, 2] += 3.5e11
    path = tmp_path / f"far{suffix}"
    with pytest.raises(ValueError, match=f"far\\{suffix}: .* vertices of the mesh become one in 32-bit floats"):
        write_mesh(far, path)
    assert not path.exists()
