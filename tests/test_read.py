"""Readers: every format gives the same stack as the equivalent slice JSON."""

import json

import numpy as np
import pytest
from shapely.geometry import box

from _shapes import annulus, disk
from reconstruct.read import default_pixel_size, read_input
from reconstruct.slicejson import geometries_to_slice_json, stack_to_slice_json

from conftest import SAMPLES, make_rtstruct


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
    assert inp.names == ["Cord", "PTV"] and inp.units == "mm"
    np.testing.assert_allclose(stack.z, [0.0, 2.5, 5.0])
    ref = only(read_input(_as_slice_json(tmp_path, [(z, ring) for z in (0.0, 2.5, 5.0)]), grid=stack.grid))
    assert_same(stack, ref)
    assert all(len(s.holes()) == 1 for s in stack.sections)  # the inner contour is a hole
    with pytest.raises(ValueError, match=r"no ROI named 'Lung' \(ROIs: Cord, PTV\)"):
        read_input(path, roi="Lung")
    with pytest.raises(ValueError, match=r"several structures; pick one with --roi \(ROIs: Cord, PTV\)"):
        read_input(path)


def _as_slice_json(tmp_path, items):
    path = tmp_path / "ref.json"
    path.write_text(json.dumps(geometries_to_slice_json(items)))
    return path
