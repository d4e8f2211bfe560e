"""Interpolated contours back into an RTSTRUCT: kept contours as stored, new ones
on the plan's (or the CT's) slices, valid DICOM that reads back as written."""

import numpy as np
import pydicom
import pytest
from conftest import ROOT, make_rtstruct
from shapely.geometry import Point

from reconstruct import Section
from reconstruct.average import hausdorff
from reconstruct.errors import InputError
from reconstruct.jobs import interpolate_job, read_within
from reconstruct.read import read_input
from reconstruct.records import JobSettings
from reconstruct.rtstruct_out import image_slices, plan_slices, slices_between

PLAN = ROOT / "tests" / "data" / "rtss-anonymised-plan.dcm"


def _plan(path):
    """Two ROIs: discs every 6 mm (0 to 12), and annuli at 3 and 9: the plan's slices are every 3 mm."""
    discs = [(z, [Point(0, 0).buffer(10 - abs(z - 6) / 2, 32).exterior]) for z in (0.0, 6.0, 12.0)]
    rings = [(z, [Point(30, 0).buffer(8, 32).exterior, Point(30, 0).buffer(3, 32).exterior]) for z in (3.0, 9.0)]
    return make_rtstruct(path, {"Disc": discs, "Ring": rings})


def _interpolate(src, out, **options):
    inp = read_within(src, max_memory=4 * 2**30, pixel_size=0.5)
    return inp, interpolate_job(inp, out, settings=JobSettings("cubic", None), jobs=1, max_memory=4 * 2**30,
                                inputs=[src], **options)


def test_plan_slices_are_the_contours_common_spacing():
    assert plan_slices([0.0, 6.0, 12.0, 3.0]) == [0.0, 3.0, 6.0, 9.0, 12.0]
    assert plan_slices([-122.44, -116.44, -113.44]) == [-122.44, -119.44, -116.44, -113.44]
    assert slices_between([0.0, 3.0, 6.0, 9.0, 12.0], [3.0, 9.0]) == [6.0]


def test_the_interpolated_plan_keeps_every_contour_and_adds_the_missing_slices(tmp_path):
    src = _plan(tmp_path / "plan.dcm")
    out = tmp_path / "interpolated.dcm"
    inp, done = _interpolate(src, out)
    assert done.slices == {"Disc": [3.0, 9.0], "Ring": [6.0]}
    assert done.contours == {"Disc": 2, "Ring": 2}  # the ring's hole is a contour of its own
    before, after = pydicom.dcmread(src), pydicom.dcmread(out)
    assert after.SOPInstanceUID != before.SOPInstanceUID and after.file_meta.MediaStorageSOPInstanceUID == \
        after.SOPInstanceUID
    assert [(r.ROINumber, r.ROIName) for r in after.StructureSetROISequence] == \
        [(r.ROINumber, r.ROIName) for r in before.StructureSetROISequence]
    for rc_before, rc_after in zip(before.ROIContourSequence, after.ROIContourSequence):
        kept = [c for c in rc_after.ContourSequence if float(c.ContourData[2]) in
                {float(b.ContourData[2]) for b in rc_before.ContourSequence}]
        assert [c.ContourData for c in kept] == [c.ContourData for c in rc_before.ContourSequence]  # to the float
        zs = [float(c.ContourData[2]) for c in rc_after.ContourSequence]
        assert zs == sorted(zs)


def test_the_written_contours_read_back_as_the_refined_sections(tmp_path):
    """Each interpolated contour, read back by this program's reader, within
    a pixel of the refined section it encodes."""
    from reconstruct import reconstruct

    src = _plan(tmp_path / "plan.dcm")
    out = tmp_path / "interpolated.dcm"
    inp, done = _interpolate(src, out)
    back = read_input(out, pixel_size=0.5)
    for name, slices in done.slices.items():
        refined = reconstruct(inp.stacks[name], jobs=1).stack
        read = back.stacks[name]
        for z in slices:
            written = read.sections[list(read.z).index(z)]
            expected = refined.at(z)
            on_grid = Section.from_geometry(expected.to_geometry(), read.grid)
            assert hausdorff(written, on_grid) <= 0.5 + 1e-9, (name, z)
    ring = back.stacks["Ring"].sections[list(back.stacks["Ring"].z).index(6.0)]
    from reconstruct.section import topology

    assert topology(ring.mask) == (1, 1)  # the hole came back as a hole


def test_a_ct_folder_gives_the_slices_and_each_contour_its_image(tmp_path):
    from pydicom.dataset import Dataset, FileMetaDataset
    from pydicom.uid import ExplicitVRLittleEndian, generate_uid

    src = _plan(tmp_path / "plan.dcm")
    plan = pydicom.dcmread(src)
    frame = generate_uid()
    item = Dataset()
    item.FrameOfReferenceUID = frame
    plan.ReferencedFrameOfReferenceSequence = pydicom.sequence.Sequence([item])
    plan.save_as(src)
    ct = tmp_path / "ct"
    ct.mkdir()
    series = generate_uid()
    uids = {}
    for k, z in enumerate(np.arange(-1.5, 13.0, 1.5)):
        meta = FileMetaDataset()
        meta.MediaStorageSOPClassUID = "1.2.840.10008.5.1.4.1.1.2"
        meta.MediaStorageSOPInstanceUID = generate_uid()
        meta.TransferSyntaxUID = ExplicitVRLittleEndian
        ds = Dataset()
        ds.file_meta = meta
        ds.SOPClassUID, ds.SOPInstanceUID = meta.MediaStorageSOPClassUID, meta.MediaStorageSOPInstanceUID
        ds.Modality, ds.FrameOfReferenceUID, ds.SeriesInstanceUID = "CT", frame, series
        ds.ImagePositionPatient, ds.ImageOrientationPatient = [-50.0, -50.0, float(z)], [1, 0, 0, 0, 1, 0]
        ds.save_as(ct / f"ct{k}.dcm", enforce_file_format=True)
        uids[round(float(z), 6)] = ds.SOPInstanceUID
    slices, found_frame, found_series = image_slices(ct)
    assert list(slices) == sorted(uids) and found_frame == frame and found_series == series
    out = tmp_path / "interpolated.dcm"
    _, done = _interpolate(src, out, ct=ct)
    assert done.slices["Disc"] == [1.5, 3.0, 4.5, 7.5, 9.0, 10.5]
    after = pydicom.dcmread(out)
    for rc in after.ROIContourSequence:
        for c in rc.ContourSequence:
            z = round(float(c.ContourData[2]), 6)
            if z not in (0.0, 6.0, 12.0, 3.0, 9.0) or "ContourImageSequence" in c:
                assert c.ContourImageSequence[0].ReferencedSOPInstanceUID == uids[z]
    other = tmp_path / "other-ct"
    other.mkdir()
    ds = pydicom.dcmread(ct / "ct0.dcm")
    ds.FrameOfReferenceUID = generate_uid()
    ds.save_as(other / "ct0.dcm", enforce_file_format=True)
    with pytest.raises(InputError, match="frame of reference"):
        _interpolate(src, tmp_path / "x.dcm", ct=other)
    assert not (tmp_path / "x.dcm").exists()


def test_only_an_rtstruct_takes_contours_back(tmp_path):
    from conftest import SAMPLES

    inp = read_within(SAMPLES / "shell.json", max_memory=4 * 2**30)
    with pytest.raises(InputError, match="contours go back into an RTSTRUCT"):
        interpolate_job(inp, tmp_path / "x.dcm", settings=JobSettings("cubic", None), jobs=1)
