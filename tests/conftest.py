import os
import pathlib

import numpy as np
from hypothesis import settings

# `HYPOTHESIS_PROFILE=thorough pytest` runs every property on many more cases.
settings.register_profile("thorough", max_examples=3000, deadline=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))

ROOT = pathlib.Path(__file__).resolve().parents[1]
SAMPLES = ROOT / "sample_data"


def make_rtstruct(path, rois, *, points=(), bare=False):
    """Write a minimal DICOM RTSTRUCT: ``rois`` maps a name to [(z, [rings])];
    ``points`` names ROIs of one POINT contour each (isocentres); ``bare``
    writes the data set alone (no preamble, no file meta)."""
    from pydicom.dataset import Dataset, FileMetaDataset
    from pydicom.sequence import Sequence
    from pydicom.uid import ExplicitVRLittleEndian, generate_uid

    meta = FileMetaDataset()
    meta.MediaStorageSOPClassUID = "1.2.840.10008.5.1.4.1.1.481.3"
    meta.MediaStorageSOPInstanceUID = generate_uid()
    meta.TransferSyntaxUID = ExplicitVRLittleEndian
    ds = Dataset()
    ds.file_meta = meta
    ds.SOPClassUID = meta.MediaStorageSOPClassUID
    ds.SOPInstanceUID = meta.MediaStorageSOPInstanceUID
    ds.Modality = "RTSTRUCT"
    ds.PatientName = "Test^Phantom"
    structures, contours = [], []
    for number, (name, slices) in enumerate(rois.items(), start=1):
        roi = Dataset()
        roi.ROINumber = number
        roi.ROIName = name
        structures.append(roi)
        rc = Dataset()
        rc.ReferencedROINumber = number
        items = []
        for z, rings in slices:
            for ring in rings:
                xy = np.asarray(ring.coords)[:-1]
                c = Dataset()
                c.ContourGeometricType = "CLOSED_PLANAR"
                c.NumberOfContourPoints = len(xy)
                c.ContourData = [float(v) for p in xy for v in (p[0], p[1], z)]
                items.append(c)
        rc.ContourSequence = Sequence(items)
        contours.append(rc)
    for number, name in enumerate(points, start=len(rois) + 1):
        roi = Dataset()
        roi.ROINumber = number
        roi.ROIName = name
        structures.append(roi)
        c = Dataset()
        c.ContourGeometricType = "POINT"
        c.NumberOfContourPoints = 1
        c.ContourData = [1.0, 2.0, 3.0]
        rc = Dataset()
        rc.ReferencedROINumber = number
        rc.ContourSequence = Sequence([c])
        contours.append(rc)
    ds.StructureSetROISequence = Sequence(structures)
    ds.ROIContourSequence = Sequence(contours)
    if not bare:
        ds.save_as(str(path), enforce_file_format=True)
    else:
        from pydicom.filebase import DicomFileLike
        from pydicom.filewriter import write_dataset

        del ds.file_meta
        with open(path, "wb") as raw:  # what older systems write: the bare data set
            f = DicomFileLike(raw)
            f.is_little_endian, f.is_implicit_VR = True, True
            write_dataset(f, ds)
    return path
