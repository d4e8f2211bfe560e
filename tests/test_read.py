"""Readers: every format gives the same stack as the equivalent slice JSON."""

import json

import numpy as np
import pytest
from _shapes import annulus, disk
from conftest import SAMPLES, make_rtstruct
from shapely.geometry import box

from reconstruct.read import default_pixel_size, read_input
from reconstruct.slicejson import geometries_to_slice_json, stack_to_slice_json

DATA = __import__('pathlib').Path(__file__).parent / 'data'


def only(inp):
    (stack,) = inp.stacks.values()
    return stack


def assert_same(a, b):
    np.testing.assert_array_equal(a.z, b.z)
    assert a.grid == b.grid
    for sa, sb in zip(a.sections, b.sections):
        np.testing.assert_array_equal(sa.mask, sb.mask)


def test_mask_folder_equals_its_slice_json(tmp_path):
    masks = only(read_input(SAMPLES / "masks"))
    path = tmp_path / "masks.json"
    path.write_text(json.dumps(stack_to_slice_json(masks)))
    assert_same(masks, only(read_input(path, grid=masks.grid)))
    assert len(masks) == 13 and masks.grid.spacing == (0.02, 0.02)


def test_geojson_equals_its_slice_json(tmp_path):
    feats = json.loads((SAMPLES / "ball.geojson").read_text())["features"]
    by_z = {}
    for f in feats:
        by_z.setdefault(f["properties"]["z"], []).append(
            {"exterior": f["geometry"]["coordinates"][0], "holes": f["geometry"]["coordinates"][1:]})
    doc = {"units": "cm", "slices": [{"z": z, "polygons": by_z[z]} for z in sorted(by_z)]}
    path = tmp_path / "ball.json"
    path.write_text(json.dumps(doc))
    geo, js = read_input(SAMPLES / "ball.geojson", pixel_size=0.02), read_input(path, pixel_size=0.02)
    assert_same(only(geo), only(js))
    assert geo.units == js.units == "cm"


def test_shell_sample_keeps_its_truth():
    inp = read_input(SAMPLES / "shell.json", pixel_size=0.02)
    assert inp.metadata["truth"]["shape"] == "shell"
    assert len(only(inp)) == 9


def test_default_pixel_size_is_a_round_fraction_of_the_extent():
    assert default_pixel_size((0, 0, 2.2, 1.1)) == 0.005
    assert default_pixel_size((0, 0, 100, 30)) == 0.2


def test_multipage_tiff_and_arrays_equal_the_folder(tmp_path):
    import tifffile

    folder = only(read_input(SAMPLES / "masks"))
    vol = np.stack([s.mask for s in folder.sections]).astype(np.uint8) * 255
    tifffile.imwrite(tmp_path / "m.tif", vol)
    tif = only(read_input(tmp_path / "m.tif", z_spacing=0.04, pixel_spacing=0.02))
    np.testing.assert_allclose(tif.z, np.arange(13) * 0.04)
    for a, b in zip(tif.sections, folder.sections):
        np.testing.assert_array_equal(a.mask, b.mask)
    np.savez(tmp_path / "m.npz", mask=vol > 0, z=folder.z, spacing=np.array(folder.grid.spacing),
             origin=np.array(folder.grid.origin))
    assert_same(only(read_input(tmp_path / "m.npz")), folder)
    np.save(tmp_path / "m.npy", vol > 0)
    assert len(only(read_input(tmp_path / "m.npy", z_spacing=1, pixel_spacing=1))) == 13


def test_label_images_give_one_stack_per_label(tmp_path):
    vol = np.zeros((4, 30, 30), np.uint8)
    vol[:, 5:12, 5:12] = 3
    vol[1:, 15:25, 15:25] = 7
    np.save(tmp_path / "labels.npy", vol)
    inp = read_input(tmp_path / "labels.npy", z_spacing=1, pixel_spacing=1)
    assert sorted(inp.stacks) == ["label-3", "label-7"] and inp.names == ["label-3", "label-7"]
    assert inp.stacks["label-7"].runs() == [(1, 4)]
    one = read_input(tmp_path / "labels.npy", z_spacing=1, pixel_spacing=1, label=7)
    assert list(one.stacks) == ["label-7"]
    with pytest.raises(ValueError, match="no label 5 \\(labels: 3, 7\\)"):
        read_input(tmp_path / "labels.npy", z_spacing=1, pixel_spacing=1, label=5)


def test_rtstruct_by_roi_with_even_odd_nesting(tmp_path):
    ring = annulus(20, 40)
    path = make_rtstruct(tmp_path / "rs.dcm", {
        "PTV": [(z, [disk(40).exterior, disk(20).exterior]) for z in (0.0, 2.5, 5.0)],
        "Cord": [(z, [box(-5, -5, 5, 5).exterior]) for z in (0.0, 2.5)],
    })
    inp = read_input(path, roi="PTV", pixel_size=1.0)
    stack = only(inp)
    assert inp.names == ["PTV", "Cord"] and inp.units == "mm"  # the file's order
    np.testing.assert_allclose(stack.z, [0.0, 2.5, 5.0])
    ref = only(read_input(_as_slice_json(tmp_path, [(z, ring) for z in (0.0, 2.5, 5.0)]), grid=stack.grid))
    assert_same(stack, ref)
    assert all(len(s.holes()) == 1 for s in stack.sections)  # the inner contour is a hole
    with pytest.raises(ValueError, match=r"no ROI named 'Lung' \(ROIs: PTV, Cord\)"):
        read_input(path, roi="Lung")
    both = read_input(path, pixel_size=1.0)  # every meshable ROI, each on a grid of its own
    assert list(both.stacks) == ["PTV", "Cord"] and [r.meshable for r in both.rois] == [True, True]
    assert_same(both.stacks["PTV"], stack)
    assert list(read_input(path, roi=["Cord", "PTV"], pixel_size=1.0).stacks) == ["Cord", "PTV"]


def test_rtstruct_as_users_have_them(tmp_path):
    """Bare data sets (no file meta), POINT contours and empty ROIs are read, skipped and listed."""
    rois = {"PTV": [(z, [disk(40).exterior]) for z in (0.0, 2.5, 5.0)], "Flat": [(1.0, [disk(5).exterior])]}
    path = make_rtstruct(tmp_path / "old.dcm", rois, points=["Iso"], bare=True)
    assert path.read_bytes()[128:132] != b"DICM"
    inp = read_input(path, pixel_size=1.0)
    assert list(inp.stacks) == ["PTV"]
    table = {r.name: r for r in inp.rois}
    assert table["Iso"].meshable is False and "POINT" in table["Iso"].reason
    assert table["Flat"].meshable is False and "one plane" in table["Flat"].reason
    assert table["PTV"].sections == 3 and table["PTV"].z_range == [0.0, 5.0]
    assert any("file meta" in n for n in inp.notes) and any("'Iso'" in n for n in inp.notes)
    with pytest.raises(ValueError, match=r"old.dcm: ROI 'Iso' cannot be meshed: no closed planar contours"):
        read_input(path, roi="Iso")


@pytest.mark.parametrize("name", ["pydicom", "plan"])
def test_real_rtstructs_list_every_roi(name):
    from pydicom.data import get_testdata_file

    path = get_testdata_file("rtstruct.dcm") if name == "pydicom" else DATA / "rtss-anonymised-plan.dcm"
    inp = read_input(path, pixel_size=4.0)
    names = [r.name for r in inp.rois]
    if name == "pydicom":
        assert names == ["patient", "Isocenter 1", "Isocenter 2"] and list(inp.stacks) == ["patient"]
    else:
        assert len(names) == 10 and "Areola" not in inp.stacks and len(inp.stacks) == 9
    assert all(r.meshable == (r.name in inp.stacks) for r in inp.rois)


def test_default_pixel_size_is_coarsened_to_fit(tmp_path):
    path = make_rtstruct(tmp_path / "rs.dcm", {"PTV": [(z, [disk(40).exterior]) for z in (0.0, 2.5, 5.0)]})
    fine = read_input(path)
    assert fine.pixel_sizes == {"PTV": 0.2} and fine.pixel_size_default
    coarse = read_input(path, fits=lambda grid, n: grid.shape[0] * grid.shape[1] <= 100 * 100)
    assert coarse.pixel_sizes == {"PTV": 1.0} and any("finest that fits" in n for n in coarse.notes)


def _as_slice_json(tmp_path, items):
    path = tmp_path / "ref.json"
    path.write_text(json.dumps(geometries_to_slice_json(items)))
    return path
