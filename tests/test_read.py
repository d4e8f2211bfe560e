"""Readers: every format gives the same stack as the equivalent slice JSON."""

import copy
import json
import pathlib
import tempfile

import numpy as np
import pytest
from _mutate import apply_edits, tree_paths
from _shapes import annulus, disk
from conftest import ROOT, SAMPLES, make_rtstruct
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from shapely.geometry import box

from reconstruct.errors import InputError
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


def _ring(radius, spacing):
    """A circle with a vertex every ``spacing`` (a contour as planning systems draw it)."""
    from shapely.geometry import Polygon

    n = max(8, round(2 * np.pi * radius / spacing))
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return Polygon(np.c_[radius * np.cos(t), radius * np.sin(t)]).exterior


@pytest.mark.parametrize("radius, spacing, pixel", [
    (60.0, 2.1, 1.0),    # half the point spacing, rounded to the nearest 1-2-5 step
    (40.0, 0.5, 0.2),    # denser points, finer pixels
    (5.5, 2.1, 0.1),     # a small structure still gets 100 pixels across
    (40.0, 0.25, 0.2),   # dense polygons get 1/400 of the extent
])
def test_the_default_pixel_follows_the_contours_point_spacing(tmp_path, radius, spacing, pixel):
    path = make_rtstruct(tmp_path / "rs.dcm", {"PTV": [(z, [_ring(radius, spacing)]) for z in (0.0, 3.0, 6.0)]})
    inp = read_input(path)
    assert inp.pixel_sizes == {"PTV": pixel} and inp.pixel_size_default


def test_a_slice_json_names_the_pixel_its_polygons_are_meant_for(tmp_path):
    doc = json.loads((SAMPLES / "shell.json").read_text())
    assert read_input(SAMPLES / "shell.json").pixel_sizes == {"shell": 0.005}
    del doc["metadata"]["pixel_size"]
    (tmp_path / "shell.json").write_text(json.dumps(doc))
    assert read_input(tmp_path / "shell.json").pixel_sizes == {"shell": 0.02}  # 100 pixels across
    for bad in ("fine", -1, 0, True):
        doc["metadata"]["pixel_size"] = bad
        (tmp_path / "shell.json").write_text(json.dumps(doc))
        for pixel in (None, 0.05):  # refused where it is read, whether or not another pixel is given
            with pytest.raises(InputError, match=r"shell.json: metadata.pixel_size must be a positive number"):
                read_input(tmp_path / "shell.json", pixel_size=pixel)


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
    coarse = read_input(path, fits=lambda grid, z, outline: grid.shape[0] * grid.shape[1] <= 100 * 100)
    assert coarse.pixel_sizes == {"PTV": 1.0} and any("finest that fits" in n for n in coarse.notes)


def test_an_outline_measures_the_sections_boundaries_and_changes(tmp_path):
    """From the polygons exactly; from the pixels within a tenth."""
    from reconstruct.read import Outline

    radii = (40.0, 30.0, 20.0)
    path = make_rtstruct(tmp_path / "rs.dcm", {"PTV": [(z, [disk(r).exterior]) for z, r in zip((0.0, 2.5, 5.0),
                                                                                            radii)]})
    inp = read_input(path, pixel_size=0.5)
    exact = read_input(path).outlines["PTV"]
    lengths, areas = [disk(r).length for r in radii], [disk(r).area for r in radii]
    # DICOM writes coordinates as decimal strings of 16 characters at most.
    assert exact.boundary == pytest.approx(lengths[0] + lengths[1] + lengths[0] + lengths[2], rel=1e-6)
    assert exact.change == pytest.approx(areas[0] - areas[1] + areas[1] - areas[2] + areas[0] + areas[2], rel=1e-6)
    pixels = Outline.of_stack(inp.stacks["PTV"])
    assert pixels.boundary == pytest.approx(exact.boundary, rel=0.1)
    assert pixels.change == pytest.approx(exact.change, rel=0.1)


def test_an_outline_bounds_a_change_that_geos_cannot_overlay(monkeypatch):
    import shapely.errors

    from reconstruct.read import Outline

    def fails(a, b):
        raise shapely.errors.GEOSException("TopologyException: side location conflict")

    monkeypatch.setattr(shapely, "symmetric_difference", fails)
    got = Outline.of_geometries([box(0, 0, 2, 2), box(0, 0, 2, 1)])
    assert got.change == (4 + 2) + 4 + 2 and got.boundary == 22.0


def _as_slice_json(tmp_path, items):
    path = tmp_path / "ref.json"
    path.write_text(json.dumps(geometries_to_slice_json(items)))
    return path


# --- hostile input: a named error, never anything else ------------------------------------

_JUNK = st.one_of(st.none(), st.booleans(), st.integers(-10, 10), st.integers(10**300, 10**301),
                  st.floats(allow_nan=True, allow_infinity=True), st.sampled_from([1e300, -1e300, 1e-300]),
                  st.text(max_size=4), st.lists(st.integers(0, 3), max_size=3), st.just({}), st.just([]),
                  st.just([[0, 0]]), st.just({"a": [1]}), st.just([[["x"]]]))


_SQUARE = [[0, 0], [1, 0], [1, 1], [0, 1]]
_DOCS = {
    "slices.json": {"units": "mm", "slices": [{"z": 0.0, "polygons": [{"exterior": _SQUARE, "holes": []}]},
                                              {"z": 1.0, "polygons": [{"exterior": _SQUARE}]}],
                    "metadata": {"truth": {"shape": "ball"}}},
    "cut.geojson": {"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {"z": z},
         "geometry": {"type": "Polygon", "coordinates": [_SQUARE + [[0, 0]]]}} for z in (0.0, 1.0)]},
    "manifest": {"pixel_spacing": [0.5, 0.5], "origin": [0, 0], "units": "mm",
                 "files": [{"file": "0.png", "z": 0.0}, {"file": "1.png", "z": 1.0}]},
}


def _read_cleanly(path, **options):
    try:
        read_input(path, pixel_size=0.25, **options)
    except InputError as exc:
        assert str(path) in str(exc) and "\n" not in str(exc).strip(), exc


@settings(max_examples=200, deadline=None)
@given(st.sampled_from(sorted(_DOCS)), st.data())
def test_every_json_reader_gives_a_named_error_or_an_input(kind, data):
    """Structural mutations (wrong types, nesting, huge and tiny numbers,
    missing keys) of slice JSON, GeoJSON and a mask folder's manifest."""
    doc = copy.deepcopy(_DOCS[kind])
    edits = data.draw(st.lists(st.tuples(st.sampled_from(list(tree_paths(doc))), st.booleans(), _JUNK),
                               min_size=1, max_size=3))
    doc = apply_edits(doc, edits)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        if kind == "manifest":
            import imageio.v3 as iio

            for k in range(2):
                iio.imwrite(tmp / f"{k}.png", np.full((4, 4), 255, np.uint8))
            (tmp / "slices.json").write_text(json.dumps(doc))
            _read_cleanly(tmp)
        else:
            path = tmp / kind
            path.write_text(json.dumps(doc))
            _read_cleanly(path)


_NPZ_VALUE = st.one_of(
    st.none(),  # the key is left out
    hnp.arrays(st.sampled_from([np.float64, np.float32, np.int64, np.uint16, np.bool_, np.complex128, "U3", "S2"]),
               hnp.array_shapes(min_dims=0, max_dims=4, min_side=0, max_side=4)),
    st.sampled_from([np.array([{}, 1], dtype=object), np.array([np.nan, 1.0]), np.array([1e300, -1e300]),
                     np.array([5e-324, 1e-300]), np.zeros(0), np.ones((2, 4, 4), bool), np.array("mm")]))


@settings(max_examples=200, deadline=None)
@given(st.dictionaries(st.sampled_from(["mask", "labels", "volume", "z", "spacing", "origin", "units", "other"]),
                       _NPZ_VALUE, max_size=4))
def test_npz_mutations_give_a_named_error_or_an_input(edits):
    """Arrays of every type and shape (objects, strings, complex, empty,
    huge and tiny numbers) under every key an archive is read by, or left
    out."""
    arrays = {"mask": np.ones((2, 4, 4), bool), "z": np.array([0.0, 1.0]), "spacing": np.array([0.5, 0.5]),
              "origin": np.array([0.0, 0.0]), "units": np.array("mm")}
    for key, value in edits.items():
        if value is None:
            arrays.pop(key, None)
        else:
            arrays[key] = value
    with tempfile.TemporaryDirectory() as tmp:
        path = pathlib.Path(tmp) / "v.npz"
        np.savez(path, **arrays)
        _read_cleanly(path, z_spacing=1.0, pixel_spacing=0.5)


@pytest.mark.parametrize("key, message", [("z", "'z' must hold numbers, got complex128"),
                                          ("spacing", "'spacing' must be 1, 2 or 3 real numbers"),
                                          ("origin", "'origin' must be 2 or 3 real numbers")])
def test_complex_numbers_in_an_archive_are_refused(tmp_path, key, message):
    """A cast to float would keep the real part and drop the rest, silently."""
    arrays = {"mask": np.ones((2, 4, 4), bool), "z": np.array([0.0, 1.0]), "spacing": np.array([0.5, 0.5]),
              "origin": np.array([0.0, 0.0])}
    arrays[key] = arrays[key] + 1j
    np.savez(tmp_path / "v.npz", **arrays)
    with pytest.raises(InputError, match=message):
        read_input(tmp_path / "v.npz")


_DICOM_ATTRIBUTES = ["ContourData", "ReferencedROINumber", "ROIName", "ROINumber", "ContourGeometricType",
                     "RTROIInterpretedType", "ContourSequence", "Modality"]
#: Values as stored: bytes bypass pydicom's checks of the value's type, as a
#: file written by another program may.
_DICOM_VALUE = st.one_of(
    st.just(None),  # deleted
    st.sampled_from([b"1\\2\\3\\4\\5\\6\\7", b"", b"x\\y\\z", b"1e999\\0\\0", b"-0\\nan\\1", b"7",
                     b"-3", b"99999999999999999999", "\u00e9".encode("latin-1"), b"1.5"]),
    st.lists(st.floats(allow_nan=True, allow_infinity=True, width=32), max_size=9).map(
        lambda v: "\\".join(f"{x:.6g}" for x in v).encode()))


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.sampled_from(_DICOM_ATTRIBUTES), st.integers(0, 2), _DICOM_VALUE), min_size=1,
                max_size=3))
def test_rtstruct_mutations_give_a_named_error_or_an_input(edits):
    """Attributes of the structure set, its ROIs and its contours deleted or
    given raw values of the wrong kind (text, too few or too many numbers,
    huge, NaN), in any of three ROIs or contours."""
    import pydicom
    from pydicom.datadict import tag_for_keyword
    from shapely.geometry import Point as _Point

    with tempfile.TemporaryDirectory() as tmp:
        path = make_rtstruct(pathlib.Path(tmp) / "s.dcm", {
            name: [(z, [_Point(0, 0).buffer(3 + k).exterior]) for z in (0.0, 2.5)]
            for k, name in enumerate(("PTV", "Cord", "Lung"))})
        ds = pydicom.dcmread(path)
        for attribute, which, value in edits:
            contour = ds.ROIContourSequence[which]
            items = [ds, ds.StructureSetROISequence[which], contour, *getattr(contour, "ContourSequence", [])[:1],
                     *getattr(ds, "RTROIObservationsSequence", [])]
            owner = next((i for i in items if attribute in i), None)
            if owner is None:
                continue
            if value is None:
                delattr(owner, attribute)
            elif owner[tag_for_keyword(attribute)].VR != "SQ":
                owner[tag_for_keyword(attribute)]._value = value
        try:
            ds.save_as(path)
        except Exception:  # pydicom cannot write it: not a file a user can have
            return
        _read_cleanly(path)


def test_a_truncated_dicom_file_is_a_named_error(tmp_path):
    plan = (ROOT / "tests" / "data" / "rtss-anonymised-plan.dcm").read_bytes()
    path = tmp_path / "cut.dcm"
    path.write_bytes(plan[: len(plan) // 3])
    with pytest.raises(InputError, match=str(path)):
        read_input(path, pixel_size=4)


def test_contour_points_parsed_as_stored_equal_pydicoms_values():
    """The stored decimal strings, parsed in one pass, against pydicom's value of each (the reference)."""
    import pydicom

    from reconstruct.read.rtstruct import _contour_points

    path = DATA / "rtss-anonymised-plan.dcm"
    raw, parsed = pydicom.dcmread(path), pydicom.dcmread(path)
    pairs = [(c, d) for rc, rd in zip(raw.ROIContourSequence, parsed.ROIContourSequence)
             for c, d in zip(getattr(rc, "ContourSequence", None) or [], getattr(rd, "ContourSequence", None) or [])]
    assert len(pairs) > 400
    for c, d in pairs:
        expected = np.asarray(d.ContourData, dtype=np.float64).reshape(-1, 3)
        assert np.array_equal(_contour_points(c, "here").view(np.uint64), expected.view(np.uint64))
