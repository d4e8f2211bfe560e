"""Readers: every format gives the same stack as the equivalent slice JSON."""

import copy
import json
import pathlib
import tempfile

import numpy as np
import pytest
import shapely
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

_EXTREME = [1e300, -1e300, 1e-300, 1e308, -1e308, 5e-324, -5e-324, 2.2e-308, -0.0, 3.5e38, -3.5e38]
_JUNK = st.one_of(st.none(), st.booleans(), st.integers(-10, 10), st.integers(10**300, 10**301),
                  st.floats(allow_nan=True, allow_infinity=True), st.sampled_from(_EXTREME),
                  st.text(max_size=4), st.sampled_from(["mm\n", "\x1b[31m", "µm", ""]),
                  st.lists(st.integers(0, 3), max_size=3), st.just({}), st.just([]), st.just(["mm"]),
                  st.just([[0, 0]]), st.just([[0, 0, 0.5]]), st.just([[True, False]]), st.just({"a": [1]}),
                  st.just([[["x"]]]), st.lists(st.sampled_from(_EXTREME), min_size=2, max_size=2))


_SQUARE = [[0, 0], [1, 0], [1, 1], [0, 1]]
_DOCS = {
    "slices.json": {"units": "mm", "slices": [{"z": 0.0, "polygons": [{"exterior": _SQUARE, "holes": []}]},
                                              {"z": 1.0, "polygons": [{"exterior": _SQUARE}]}],
                    "metadata": {"truth": {"shape": "ball", "spacing": 0.5}, "pixel_size": 0.25}},
    "cut.geojson": {"type": "FeatureCollection", "units": "mm", "features": [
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
                     np.array([5e-324, 1e-300]), np.zeros(0), np.ones((2, 4, 4), bool), np.array("mm"),
                     np.array([1e308, -1e308]), np.array([-0.0, 5e-324]), np.array(3.5e38), np.array(["mm"]),
                     np.array([0.5, 0.5, 0.5]), np.array([1.0, 2.0, 3.0]), np.array("mm\n"),
                     np.array([[0.5, 0.5], [0.5, 0.5]])]))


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


_MODES = ["L", "LA", "RGB", "RGBA", "P", "PA", "I;16", "1", "F", "I"]
_CONTENT = ["disc", "anti-aliased", "labels", "noise", "constant", "zero", "colour"]


@settings(max_examples=200, deadline=None)
@given(st.sampled_from(_MODES), st.sampled_from(_CONTENT), st.sampled_from([".png", ".tif"]), st.booleans())
def test_every_image_mode_gives_a_named_error_or_an_input(mode, content, suffix, alpha_varies):
    """Mask images in every mode a program writes (grey, grey and alpha,
    colour with or without alpha, palette, 16-bit, 1-bit, float, 32-bit
    integer), of every content (a disc, its anti-aliased edge, labels,
    noise, one level, nothing, colour), as PNG or TIFF."""
    from PIL import Image

    rng = np.random.default_rng(0)
    levels = {"disc": (_disc() > 0.5) * 255.0, "anti-aliased": _disc(supersample=4) * 255.0,
              "labels": np.floor(np.linspace(0, 4, 32))[None, :].repeat(32, 0) * 60.0,
              "noise": rng.integers(0, 256, (32, 32)).astype(float), "constant": np.full((32, 32), 128.0),
              "zero": np.zeros((32, 32)), "colour": rng.integers(0, 256, (32, 32)).astype(float)}[content]
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        for k in range(2):
            grey = levels.astype(np.uint8)
            if mode in ("L", "P", "1"):
                image = Image.fromarray(grey, "L").convert(mode)
            elif mode in ("LA", "RGBA", "PA"):
                channels = 2 if mode == "LA" else 4
                data = np.repeat(grey[..., None], channels, axis=2)
                if content == "colour":
                    data[..., 0] = 255 - grey
                data[..., -1] = grey if alpha_varies else 255
                image = Image.fromarray(data, "LA" if mode == "LA" else "RGBA")
                if mode == "PA":
                    image = image.convert("PA")
            elif mode == "RGB":
                data = np.repeat(grey[..., None], 3, axis=2)
                if content == "colour":
                    data[..., 2] = 255 - grey
                image = Image.fromarray(data, "RGB")
            elif mode == "I;16":
                image = Image.fromarray((levels * 257).astype(np.uint16))
            elif mode == "I":
                image = Image.fromarray((levels * 65537).astype(np.int32), "I")
            else:
                image = Image.fromarray((levels / 255).astype(np.float32), "F")
            try:
                image.save(tmp / f"{k}{suffix}")
            except (OSError, ValueError, KeyError):  # a mode this format cannot store
                return
        (tmp / "slices.json").write_text(json.dumps({"pixel_spacing": 0.5, "z": [0, 1]}))
        try:
            read_input(tmp)
        except InputError as exc:
            assert str(tmp) in str(exc) and "\n" not in str(exc).strip(), exc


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
                     b"-3", b"99999999999999999999", "\u00e9".encode("latin-1"), b"1.5",
                     b"1e308\\0\\0\\-1e308\\0\\0\\0\\1e308\\0", b"5e-324\\0\\0\\0\\5e-324\\0\\5e-324\\5e-324\\0",
                     b"-0\\-0\\-0\\1\\-0\\-0\\1\\1\\-0", b"A\nB", b"1e38\\0\\0\\0\\1e38\\0\\1e38\\1e38\\0"]),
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


# --- nothing lost or misread silently -------------------------------------------------------


def _cubes(path, names, *, numbers=None, x=20):
    """An RTSTRUCT of one cube per name (names may repeat; ``numbers`` the ROI numbers)."""
    import pydicom

    rois = {f"roi{k}": [(z, [box(k * x, 0, k * x + 10, 10).exterior]) for z in (0.0, 2.5, 5.0)]
            for k in range(len(names))}
    make_rtstruct(path, rois)
    ds = pydicom.dcmread(path)
    for k, name in enumerate(names):
        ds.StructureSetROISequence[k].ROIName = name
        if numbers is not None:
            ds.StructureSetROISequence[k].ROINumber = numbers[k]
            ds.ROIContourSequence[k].ReferencedROINumber = numbers[k]
    ds.save_as(path)
    return path


def test_rois_that_share_a_name_are_told_apart(tmp_path):
    inp = read_input(_cubes(tmp_path / "s.dcm", ["Lung", "Lung", "Heart"]), pixel_size=0.5)
    assert list(inp.stacks) == ["Lung #1", "Lung #2", "Heart"]
    assert [r.structure for r in inp.rois] == ["Lung #1", "Lung #2", "Heart"]
    assert [r.name for r in inp.rois] == ["Lung", "Lung", "Heart"]
    lungs = [inp.stacks[k].sections[0].bounds for k in ("Lung #1", "Lung #2")]
    assert lungs[0] != lungs[1]  # each its own contours
    assert any("share a name" in n for n in inp.notes)
    with pytest.raises(InputError, match="ROIs 'Lung #1', 'Lung #2' share the name 'Lung'"):
        read_input(tmp_path / "s.dcm", roi="Lung", pixel_size=0.5)
    assert list(read_input(tmp_path / "s.dcm", roi="Lung #2", pixel_size=0.5).stacks) == ["Lung #2"]


def test_rois_that_share_a_number_are_listed_and_not_meshed(tmp_path):
    inp = read_input(_cubes(tmp_path / "s.dcm", ["Left", "Right", "Cord"], numbers=[1, 1, 3]), pixel_size=0.5)
    assert [(r.name, r.meshable) for r in inp.rois] == [("Left", False), ("Right", False), ("Cord", True)]
    assert "cannot be told apart" in inp.rois[0].reason and list(inp.stacks) == ["Cord"]
    with pytest.raises(InputError, match="ROI 'Left' cannot be meshed: .*told apart"):
        read_input(tmp_path / "s.dcm", roi="Left", pixel_size=0.5)


def test_a_contour_listed_twice_counts_once(tmp_path):
    ring = box(0, 0, 10, 10).exterior
    path = make_rtstruct(tmp_path / "s.dcm", {"P": [(0.0, [ring]), (2.5, [ring, ring]), (5.0, [ring])]})
    inp = read_input(path, pixel_size=0.5)
    once = read_input(make_rtstruct(tmp_path / "once.dcm", {"P": [(z, [ring]) for z in (0.0, 2.5, 5.0)]}),
                      pixel_size=0.5)
    assert all(np.array_equal(a.mask, b.mask) for a, b in zip(inp.stacks["P"].sections, once.stacks["P"].sections))
    assert "1 contour(s) listed twice on their plane: each read once" in inp.notes


@pytest.mark.parametrize("kind", ["keyhole", "pinched"])
def test_contours_that_touch_themselves_enclose_their_area(tmp_path, kind):
    """A keyhole (a cut of no width to a hole) and a ring pinched at a
    vertex, as planning systems write them: the even-odd area, noted."""
    from shapely.geometry import LinearRing

    rings = {"keyhole": [(0, 0), (10, 0), (10, 10), (5, 10), (5, 7), (7, 7), (7, 3), (3, 3), (3, 7), (5, 7), (5, 10),
                         (0, 10)],
             "pinched": [(0, 0), (4, 0), (2, 2), (4, 4), (0, 4), (2, 2)]}
    from reconstruct import Section
    from reconstruct.section import valid_polygons

    ring = LinearRing(rings[kind])
    path = make_rtstruct(tmp_path / "s.dcm", {"P": [(z, [ring]) for z in (0.0, 2.5)]})
    inp = read_input(path, pixel_size=0.1)
    expected = {"keyhole": box(0, 0, 10, 10).difference(box(3, 3, 7, 7)),
                "pinched": valid_polygons(shapely.Polygon(rings["pinched"]))}[kind]
    assert expected.area == {"keyhole": 84.0, "pinched": 8.0}[kind]
    (section, *_), grid = inp.stacks["P"].sections, inp.stacks["P"].grid
    assert np.array_equal(section.mask, Section.from_geometry(expected, grid).mask)
    assert any("touch themselves" in n for n in inp.notes)


def test_a_contour_that_crosses_itself_needs_repair_and_stops_its_roi_alone(tmp_path):
    from shapely.geometry import LinearRing

    from reconstruct import Section

    bowtie = LinearRing([(0, 0), (4, 4), (4, 0), (0, 4)])
    path = make_rtstruct(tmp_path / "s.dcm", {"Bow": [(z, [bowtie]) for z in (0.0, 2.5)],
                                              "Box": [(z, [box(10, 0, 14, 4).exterior]) for z in (0.0, 2.5)]})
    inp = read_input(path, pixel_size=0.1)
    assert list(inp.stacks) == ["Box"] and "crosses itself" in inp.rois[0].reason
    repaired = read_input(path, pixel_size=0.1, repair=True)
    assert list(repaired.stacks) == ["Bow", "Box"]
    bow = repaired.stacks["Bow"]
    two = shapely.Polygon([(0, 0), (2, 2), (0, 4)]).union(shapely.Polygon([(4, 0), (2, 2), (4, 4)]))
    assert np.array_equal(bow.sections[0].mask, Section.from_geometry(two, bow.grid).mask)


def _png(path, array, mode=None, palette=None):
    from PIL import Image

    image = Image.fromarray(array, mode=mode) if mode else Image.fromarray(array)
    if palette is not None:
        image.putpalette(palette)
    image.save(path)


def _disc(n=32, r=10.0, supersample=1):
    y, x = (np.mgrid[:n * supersample, :n * supersample] + 0.5) / supersample - 0.5
    inside = (y - n / 2) ** 2 + (x - n / 2) ** 2 < r * r
    return inside.reshape(n, supersample, n, supersample).mean(axis=(1, 3))


@pytest.mark.parametrize("mode", ["alpha over white", "palette, index 0 white", "anti-aliased", "grey and alpha"])
def test_a_mask_image_is_read_as_it_is_meant(tmp_path, mode):
    """What a mask is: what is not zero in its grey, its palette indices,
    or its alpha where only the alpha draws; an anti-aliased edge is cut
    at half its level. The disc is read as a disc, whatever the mode."""
    disc = _disc() > 0.5
    for k in range(2):
        path = tmp_path / f"{k}.png"
        if mode == "alpha over white":
            rgba = np.full((32, 32, 4), 255, np.uint8)
            rgba[..., 3] = disc * 255
            _png(path, rgba)
        elif mode == "palette, index 0 white":
            _png(path, disc.astype(np.uint8), "P", [255, 255, 255, 0, 0, 0] + [0] * 762)
        elif mode == "anti-aliased":
            _png(path, np.round(_disc(supersample=8) * 255).astype(np.uint8))
        else:
            la = np.zeros((32, 32, 2), np.uint8)
            la[..., 0] = la[..., 1] = disc * 255
            _png(path, la, "LA")
    (tmp_path / "slices.json").write_text(json.dumps({"pixel_spacing": 1.0, "z": [0, 1]}))
    inp = read_input(tmp_path)
    assert list(inp.stacks) == ["mask"]
    mask = inp.stacks["mask"].sections[0].mask
    assert np.count_nonzero(mask ^ disc) <= 4, np.count_nonzero(mask ^ disc)
    assert ("anti-aliased" in " ".join(inp.notes)) == (mode == "anti-aliased")


def test_a_label_image_with_thin_labels_is_no_anti_aliased_mask(tmp_path):
    labels = np.zeros((2, 40, 40), np.uint8)
    for k, v in enumerate((1, 2, 3, 4)):
        labels[:, 4 + 9 * k:12 + 9 * k, 4:36] = v * 60
    np.save(tmp_path / "l.npy", labels)
    inp = read_input(tmp_path / "l.npy", z_spacing=1, pixel_spacing=1)
    assert len(inp.stacks) == 4 and not inp.notes


def test_an_archive_is_placed_by_every_field_it_gives(tmp_path):
    mask = np.zeros((3, 8, 8), bool)
    mask[:, 2:6, 2:6] = True
    np.savez(tmp_path / "a.npz", mask=mask, spacing=np.array([2.0, 0.5, 0.25]), origin=np.array([200.0, 10.0, 20.0]))
    stack = only(read_input(tmp_path / "a.npz"))
    assert list(stack.z) == [200.0, 202.0, 204.0]
    assert stack.grid.spacing == (0.5, 0.25) and stack.grid.origin == (10.0, 20.0)
    np.savez(tmp_path / "b.npz", mask=mask, spacing=np.array([0.5, 0.25]))
    stack = only(read_input(tmp_path / "b.npz", z_spacing=3.0))
    assert stack.grid.spacing == (0.5, 0.25) and list(stack.z) == [0.0, 3.0, 6.0]
    with pytest.raises(InputError, match="--pixel-spacing 0.3 contradicts the pixel spacing 0.5 x 0.25"):
        read_input(tmp_path / "b.npz", z_spacing=3.0, pixel_spacing=0.3)
    with pytest.raises(InputError, match="the section spacing is needed"):
        read_input(tmp_path / "b.npz")


def _one_section(tmp_path, kind):
    square = [[0, 0], [4, 0], [4, 4], [0, 4]]
    if kind == "slice JSON":
        path = tmp_path / "one.json"
        path.write_text(json.dumps({"slices": [{"z": 0, "polygons": [{"exterior": square}]}]}))
        return path, {}
    if kind == "GeoJSON":
        path = tmp_path / "one.geojson"
        path.write_text(json.dumps({"type": "FeatureCollection", "features": [
            {"type": "Feature", "properties": {"z": 0}, "geometry": {"type": "Polygon",
                                                                    "coordinates": [square + [[0, 0]]]}}]}))
        return path, {}
    mask = np.zeros((1, 8, 8), bool)
    mask[0, 2:6, 2:6] = True
    if kind == "array":
        np.save(tmp_path / "one.npy", mask)
        return tmp_path / "one.npy", {"z_spacing": 1, "pixel_spacing": 1}
    folder = tmp_path / "masks"
    folder.mkdir()
    _png(folder / "0.png", mask[0].astype(np.uint8) * 255)
    return folder, {"z_spacing": 1, "pixel_spacing": 1}


@pytest.mark.parametrize("kind", ["slice JSON", "GeoJSON", "array", "mask folder"])
def test_one_section_is_refused_in_every_format(tmp_path, kind):
    path, options = _one_section(tmp_path, kind)
    with pytest.raises(InputError, match=r"one section only \(z = 0\): a single section has no thickness"):
        read_input(path, pixel_size=0.5 if not options else None, **options)


def test_a_structure_under_a_pixel_is_refused(tmp_path):
    tiny = [[0, 0], [0.001, 0], [0.001, 0.001], [0, 0.001]]
    path = tmp_path / "tiny.json"
    path.write_text(json.dumps({"slices": [{"z": z, "polygons": [{"exterior": tiny}]} for z in (0, 1)]}))
    with pytest.raises(InputError, match="every part of its sections is under a pixel at pixel size 0.1; the largest "
                                         "is about 0.001 across"):
        read_input(path, pixel_size=0.1)
    assert only(read_input(path, pixel_size=0.0001)).sections[0].area() > 0


def test_a_repaired_hole_outside_its_exterior_removes_nothing(tmp_path):
    doc = {"slices": [{"z": z, "polygons": [{"exterior": [[0, 0], [1, 0], [1, 1], [0, 1]],
                                             "holes": [[[2, 2], [3, 2], [3, 3], [2, 3]]]}]} for z in (0, 1)]}
    (tmp_path / "h.json").write_text(json.dumps(doc))
    with pytest.raises(InputError, match="Hole lies outside shell"):
        read_input(tmp_path / "h.json", pixel_size=0.05)
    inp = read_input(tmp_path / "h.json", pixel_size=0.05, repair=True)
    section = only(inp).sections[0]
    assert section.bounds[2] < 1.1 and section.bounds[3] < 1.1  # no island at (2, 2)


@pytest.mark.parametrize("point, message", [([1, 0, 0.5], "point 1 has z = 0.5, off its section's z = 0.0"),
                                            ([True, 0, 0], "coordinates must be numbers, not true or false"),
                                            ([1e308, 0, 0], "coordinates beyond 3.4e\\+38")])
@pytest.mark.parametrize("kind", ["json", "geojson"])
def test_ring_coordinates_are_checked(tmp_path, kind, point, message):
    ring = [[0, 0, 0], point, [1, 1, 0], [0, 1, 0]]
    if kind == "json":
        doc = {"slices": [{"z": 0, "polygons": [{"exterior": ring}]}, {"z": 1, "polygons": [{"exterior": _SQUARE}]}]}
    else:
        doc = {"type": "FeatureCollection", "features": [
            {"type": "Feature", "properties": {"z": z}, "geometry": {"type": "Polygon", "coordinates": [r]}}
            for z, r in ((0, ring), (1, _SQUARE))]}
    (tmp_path / f"r.{kind}").write_text(json.dumps(doc))
    with pytest.raises(InputError, match=message):
        read_input(tmp_path / f"r.{kind}", pixel_size=0.05)


@pytest.mark.parametrize("change, message", [
    ({"files": [{"file": "0.png", "z": 0}, {"file": "0.png", "z": 1}]}, "entry 1 lists 0.png again"),
    ({"origin": "00"}, "'origin' must be \\[y0, x0\\]"),
    ({"units": ["mm"]}, "'units' must be a string"),
])
def test_a_manifest_is_checked_where_it_is_read(tmp_path, change, message):
    for k in range(2):
        _png(tmp_path / f"{k}.png", (_disc() > 0.5).astype(np.uint8) * 255)
    (tmp_path / "slices.json").write_text(json.dumps({"pixel_spacing": 1.0, "z": [0, 1], **change}))
    with pytest.raises(InputError, match=message):
        read_input(tmp_path)


def test_images_a_manifest_leaves_out_are_noted(tmp_path):
    for k in range(3):
        _png(tmp_path / f"{k}.png", (_disc() > 0.5).astype(np.uint8) * 255)
    (tmp_path / "slices.json").write_text(json.dumps({"pixel_spacing": 1.0, "files": [
        {"file": "0.png", "z": 0}, {"file": "1.png", "z": 1}]}))
    inp = read_input(tmp_path)
    assert len(only(inp)) == 2 and any("1 image(s) of the folder not in the manifest, not read: 2.png" in n
                                       for n in inp.notes)


@pytest.mark.parametrize("options, message", [
    ({"pixel_spacing": 0.3}, "--pixel-spacing 0.3 contradicts the pixel spacing 0.02 x 0.02 that the manifest gives"),
    ({"z_spacing": 0.5}, "--z-spacing 0.5 contradicts the section positions that the manifest gives"),
    ({"pixel_size": 0.5}, "--pixel-size does not apply to a mask folder"),
    ({"roi": "PTV"}, "--roi does not apply to a mask folder"),
])
def test_options_that_contradict_a_mask_folder_are_refused(options, message):
    with pytest.raises(InputError, match=message):
        read_input(SAMPLES / "masks", **options)
    assert read_input(SAMPLES / "masks", pixel_spacing=0.02).stacks  # the manifest's own value agrees


@pytest.mark.parametrize("options, message", [({"roi": "PTV"}, "--roi does not apply to slice JSON"),
                                              ({"label": 2}, "--label does not apply to slice JSON"),
                                              ({"z_spacing": 1.0}, "--z-spacing does not apply to slice JSON")])
def test_options_that_slice_json_does_not_take_are_refused(options, message):
    with pytest.raises(InputError, match=message):
        read_input(SAMPLES / "shell.json", **options)


@pytest.mark.parametrize("doc, message", [
    ({"type": "FeatureCollection", "units": ["mm"], "features": []}, "'units' must be a string, got \\[\"mm\"\\]"),
    ({"type": "FeatureCollection", "units": 25, "features": []}, "'units' must be a string, got 25"),
])
def test_geojson_units_are_a_string(tmp_path, doc, message):
    (tmp_path / "u.geojson").write_text(json.dumps(doc))
    with pytest.raises(InputError, match=message):
        read_input(tmp_path / "u.geojson")


@pytest.mark.parametrize("truth, message", [({"shape": ["ball"]}, "metadata.truth.shape must be a shape's name"),
                                            ({"shape": "ball", "spacing": "x"}, "truth.spacing must be a positive"),
                                            ("ball", "metadata.truth must be an object")])
def test_slice_json_metadata_is_checked_where_it_is_read(tmp_path, truth, message):
    doc = json.loads((SAMPLES / "shell.json").read_text())
    doc["metadata"]["truth"] = truth
    (tmp_path / "s.json").write_text(json.dumps(doc))
    with pytest.raises(InputError, match=message):
        read_input(tmp_path / "s.json")


@pytest.mark.parametrize("scale, message", [(1e-9, "too fine for mesh readers"),
                                            (1e-310, "too fine for mesh readers")])
def test_extreme_scales_are_refused_with_their_cause(tmp_path, scale, message):
    square = [[0, 0], [scale, 0], [scale, scale], [0, scale]]
    (tmp_path / "s.json").write_text(json.dumps({"slices": [{"z": z, "polygons": [{"exterior": square}]}
                                                           for z in (0, 1)]}))
    with pytest.raises(InputError, match=message):
        read_input(tmp_path / "s.json")
