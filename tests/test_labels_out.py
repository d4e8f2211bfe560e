"""Label volumes out: NIfTI images that the imaging tools read with the
right spacing, origin and orientation, and the mesh's volume."""

import gzip

import numpy as np
import pytest
from conftest import ROOT
from shapely.geometry import Point

from reconstruct import Grid, Section, SliceStack
from reconstruct.labels_out import label_volume, nifti_bytes

nibabel = pytest.importorskip("nibabel")


def _load(data):
    return nibabel.Nifti1Image.from_bytes(gzip.decompress(data))


def test_the_affine_maps_voxels_to_ras_millimetres():
    """Patient LPS (an RTSTRUCT's) into NIfTI's RAS: x and y change sign;
    voxel (i, j, k) is (x, y, z)."""
    grid = Grid((4, 6), (0.5, 0.25), origin=(10.0, -20.0))
    volume = np.zeros((3, 4, 6), bool)
    volume[2, 1, 5] = True
    image = _load(nifti_bytes(volume, grid, z0=7.0, z_step=2.0))
    data = np.asarray(image.dataobj)
    assert data.shape == (6, 4, 3) and data[5, 1, 2] == 1 and data.sum() == 1
    x, y, z, _ = image.affine @ [5, 1, 2, 1]
    assert (x, y, z) == pytest.approx((-(-20.0 + 5 * 0.25), -(10.0 + 1 * 0.5), 7.0 + 2 * 2.0))
    assert image.header.get_xyzt_units()[0] == "mm" and image.header["qform_code"] == 1


def test_a_label_volume_holds_the_stack_on_a_regular_lattice():
    grid = Grid.covering((-1, -1, 1, 1), 0.05)
    stack = SliceStack([0.0, 0.5, 1.0], [Section.from_geometry(Point(0, 0).buffer(r), grid) for r in (0.5, 0.8, 0.5)])
    volume, z0 = label_volume(stack, 0.25)
    assert z0 == 0.0 and volume.shape == (5, *grid.shape)
    assert np.array_equal(volume[0], stack.sections[0].mask) and np.array_equal(volume[2], stack.sections[1].mask)


@pytest.mark.slow
def test_the_plans_heart_as_a_nifti_has_the_meshs_volume(tmp_path):
    """The issue's check: the label volume's voxels hold the mesh's volume
    within 1 %."""
    from reconstruct.cli import main

    out = tmp_path / "heart.stl"
    code = main(["mesh", str(ROOT / "tests" / "data" / "rtss-anonymised-plan.dcm"), "--roi", "Heart", "-o", str(out),
                 "--labels-out", str(tmp_path / "heart.nii.gz"), "--quiet"])
    assert code == 0
    import trimesh

    mesh = trimesh.load(out)
    image = nibabel.load(tmp_path / "heart.nii.gz")
    voxel = abs(np.linalg.det(image.affine[:3, :3]))
    assert np.asarray(image.dataobj).sum() * voxel == pytest.approx(mesh.volume, rel=0.01)
    # the volume lies where the mesh does (RAS: x and y of patient LPS negated)
    ijk = np.argwhere(np.asarray(image.dataobj) > 0)
    ras = nibabel.affines.apply_affine(image.affine, ijk)
    lps = ras * [-1, -1, 1]
    lo, hi = mesh.bounds
    assert np.all(lps >= lo - 1.0) and np.all(lps <= hi + 1.0)
