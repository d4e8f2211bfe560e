"""The connected components of a 2D bool mask.

Every count of parts and holes goes through here: the topology checks,
the parts that the averages link, the holes they tidy and the specks the
ends drop. The labels are those of ``scipy.ndimage.label`` (components
numbered in raster order of their first pixel), computed by
connected-components-3d, which is several times faster on the masks of
a section; tests/test_label.py keeps scipy's as the reference.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import cc3d
import numpy as np

if TYPE_CHECKING:
    from numpy.typing import ArrayLike, NDArray

__all__ = ["label"]


def label(mask: ArrayLike, *, diagonal: bool) -> tuple[NDArray[np.int32], int]:
    """The components of ``mask``, numbered from 1 in raster order.

    Parameters
    ----------
    mask : (ny, nx) bool
    diagonal : bool
        Whether pixels that share only a corner are connected (8-connected)
        or not (4-connected).

    Returns
    -------
    labels : (ny, nx) int32
        0 off the mask.
    count : int
    """
    mask = np.asarray(mask, bool)
    if mask.ndim != 2:
        raise ValueError(f"label: a 2D mask is needed, got {mask.ndim} dimensions")
    if mask.size == 0:
        return np.zeros(mask.shape, np.int32), 0
    # As uint8: cc3d's path for bool input mislabels some background
    # pixels (4.1.1), and it takes no read-only buffer.
    labels, count = cc3d.connected_components(mask.astype(np.uint8), connectivity=8 if diagonal else 4,
                                              return_N=True, out_dtype=np.uint32)
    return labels.view(np.int32), int(count)
