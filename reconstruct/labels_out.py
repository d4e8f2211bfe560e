"""Label volumes for the imaging tools (3D Slicer, ITK-SNAP, pyradiomics):
a structure's refined stack as a NIfTI image of 0 and 1, written with
nibabel, the library these tools' Python users read NIfTI with.

The volume samples the refined stack on a regular lattice in z (every
``z_step``, from below the lowest section to above the highest, each
plane by the stack's metric interpolant), on the structure's own pixel
grid. Its affine maps voxel ``(i, j, k)`` (x, y, z indices, as NIfTI
orders them) to NIfTI's RAS+ millimetres; the input's coordinates are
DICOM's patient LPS+ for an RTSTRUCT, so x and y change sign.
"""

from __future__ import annotations

import gzip
import math
from typing import TYPE_CHECKING

import numpy as np

from ._tolerances import Z_STEP_SLACK
from .errors import InputError

if TYPE_CHECKING:
    from numpy.typing import NDArray

    from .grid import Grid
    from .stack import SliceStack

__all__ = ["label_volume", "nifti_bytes"]


def label_volume(stack: SliceStack, z_step: float) -> tuple[NDArray[np.bool_], float]:
    """A refined stack sampled every ``z_step``, by its metric interpolant.

    Parameters
    ----------
    stack : SliceStack
        Of Sections, not all empty.
    z_step : float
        The planes' spacing, positive.

    Returns
    -------
    volume : (Z, Y, X) bool
        On the stack's grid, the planes covering every non-empty section.
    z0 : float
        The z of its first plane.
    """
    z = np.asarray(stack.z, dtype=np.float64)
    shown = [k for k, s in enumerate(stack.sections) if not (s is None or s.is_empty)]
    if not shown:
        raise InputError("the refined stack is empty: no label volume")
    if not (math.isfinite(z_step) and z_step > 0):
        raise InputError(f"the label volume's z step must be a positive number, got {z_step!r}")
    lo, hi = z[shown[0]], z[shown[-1]]
    first = math.floor((lo - z[0]) / z_step + Z_STEP_SLACK)
    count = math.ceil((hi - z[0]) / z_step - Z_STEP_SLACK) - first + 1
    planes = z[0] + (first + np.arange(count)) * z_step
    volume = np.zeros((count, *stack.grid.shape), dtype=bool)
    for k, zk in enumerate(planes):
        if z[0] <= zk <= z[-1]:
            section = stack.at(float(zk))
            if section is not None and not section.is_empty:
                volume[k] = section.mask
    return volume, float(planes[0])


def nifti_bytes(volume: NDArray[np.bool_], grid: Grid, z0: float, z_step: float, *, units: str = "mm",
                patient_lps: bool = True) -> bytes:
    """A label volume as a gzipped NIfTI-1 file's bytes.

    Parameters
    ----------
    volume : (Z, Y, X) bool
    grid : Grid
        Its pixels (rows along y, columns along x).
    z0, z_step : float
        The first plane's z and the planes' spacing.
    units : str
        The coordinates' units: ``"mm"`` or ``"um"``/``"µm"`` are written
        as NIfTI's; others leave them unknown.
    patient_lps : bool
        The coordinates are DICOM patient LPS+ (an RTSTRUCT's): x and y
        change sign into NIfTI's RAS+.

    Returns
    -------
    bytes
    """
    import nibabel

    (dy, dx), (y0, x0) = grid.spacing, grid.origin
    sign = -1.0 if patient_lps else 1.0
    affine = np.array([[sign * dx, 0, 0, sign * x0], [0, sign * dy, 0, sign * y0], [0, 0, z_step, z0],
                       [0, 0, 0, 1]], dtype=np.float64)
    data = np.ascontiguousarray(np.transpose(volume, (2, 1, 0)), dtype=np.uint8)  # (x, y, z) as NIfTI orders
    image = nibabel.Nifti1Image(data, affine)
    image.header.set_xyzt_units({"mm": "mm", "um": "micron", "µm": "micron"}.get(units, "unknown"))
    image.header["descrip"] = b"label volume of reconstruct's refined sections"
    image.set_qform(affine, code=1)
    image.set_sform(affine, code=1)
    return gzip.compress(image.to_bytes(), compresslevel=6, mtime=0)
