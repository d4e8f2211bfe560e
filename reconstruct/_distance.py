"""The Euclidean feature transform of a pixel set, compiled.

For every pixel of a 2D grid, the nearest pixel of a set and the distance
to it, exact (Felzenszwalb and Huttenlocher's lower envelope of parabolas,
one pass down the columns and one along the rows), on a grid of any
spacing. It answers what ``scipy.ndimage.distance_transform_edt(~mask,
sampling=spacing, return_indices=True)`` does, in one compiled pass that
writes the flat index and a float32 distance, the only forms the averages
read, so no int64 index planes are made and converted.

Where two pixels of the set are equally near, either may be named (scipy
may name the other one); the distance is the same.
"""

import edt
import numba
import numpy as np


def compiled(signature=None, **options):
    """``numba.njit(signature, cache=True, nogil=True, **options)``: with a
    signature it compiles when the module is imported (a signal that
    arrives while numba compiles is lost, so no command compiles). The
    machine code is cached on disk where numba can write (beside the
    module, else in the user's cache); where it can write nowhere (a
    read-only install and no home), it is compiled in memory instead."""
    def wrap(fn):
        try:
            return numba.njit(signature, cache=True, nogil=True, **options)(fn)
        except RuntimeError as exc:
            if "cannot cache" not in str(exc):
                raise
            return numba.njit(signature, nogil=True, **options)(fn)
    return wrap


def feature_transform(mask, spacing):
    """The nearest pixel of ``mask`` to every pixel, and the distance to it.

    Parameters
    ----------
    mask : (ny, nx) bool
        The set; it must have a pixel.
    spacing : (2,) float
        The grid's spacing along rows and columns.

    Returns
    -------
    nearest : (ny, nx) int32
        The flat index (``row * nx + column``) of the nearest pixel of the set.
    distance : (ny, nx) float32
        The distance to it, in the spacing's units (0 on the set), rounded
        as ``sqrt(float32(di**2) * dy**2 + float32(dj**2) * dx**2)`` in float32.

    Examples
    --------
    >>> import numpy as np
    >>> mask = np.zeros((3, 4), bool); mask[1, 0] = True
    >>> nearest, distance = feature_transform(mask, (1.0, 2.0))
    >>> nearest.tolist()
    [[4, 4, 4, 4], [4, 4, 4, 4], [4, 4, 4, 4]]
    >>> distance[0].tolist()
    [1.0, 2.2360680103302, 4.123105525970459, 6.082762718200684]
    """
    mask = np.ascontiguousarray(mask, dtype=bool)
    if not mask.flags.writeable:  # the kernel is compiled for writeable arrays only (Sections' masks are not)
        mask = mask.copy()
    if mask.ndim != 2 or not mask.any():
        raise ValueError("feature_transform: a 2D mask with at least one pixel is needed")
    if mask.size >= 2**31:
        raise ValueError("feature_transform: the grid has too many pixels for int32 indices")
    nearest = np.empty(mask.shape, np.int32)
    distance = np.empty(mask.shape, np.float32)
    _feature_kernel(mask, float(spacing[0]) ** 2, float(spacing[1]) ** 2, nearest, distance)
    return nearest, distance


@compiled("void(b1[:, ::1], f8, f8, i4[:, ::1], f4[:, ::1])")
def _feature_kernel(mask, dy2, dx2, nearest, distance):
    ny, nx = mask.shape
    # Down the columns: the nearest row of the set in each pixel's column
    # (-1: the column has none), row by row so that memory is read in order.
    row_of = np.full((ny, nx), -1, np.int32)
    last = np.full(nx, -1, np.int32)
    for i in range(ny):
        for j in range(nx):
            if mask[i, j]:
                last[j] = i
            row_of[i, j] = last[j]
    last[:] = -1
    for i in range(ny - 1, -1, -1):
        for j in range(nx):
            if mask[i, j]:
                last[j] = i
            below = last[j]
            if below >= 0:
                above = row_of[i, j]
                if above < 0 or below - i < i - above:
                    row_of[i, j] = below
    # Along the rows: the lower envelope of the parabolas
    # dx2 (j - q)^2 + dy2 m_q over the columns q, m_q = (i - row_of[i, q])^2.
    # Two of them, p < q, meet at 2 s = (p + q) + ratio (m_q - m_p) / (q - p),
    # kept as that integer and that term: every comparison then depends on
    # differences of columns only, so a box's result does not depend on
    # where the box lies (ties are broken alike in any box).
    ratio = dy2 / dx2
    f32_dy2 = np.float32(dy2)
    f32_dx2 = np.float32(dx2)
    rise = np.empty(nx, np.int64)
    vertex = np.empty(nx, np.int64)
    start_sum = np.empty(nx + 1, np.int64)
    start_term = np.empty(nx + 1, np.float64)
    for i in range(ny):
        count = 0
        for q in range(nx):
            r = row_of[i, q]
            if r < 0:
                continue
            m = (i - r) * (i - r)
            rise[q] = m
            total, term = 0, 0.0
            while count > 0:
                p = vertex[count - 1]
                total = p + q
                term = ratio * (m - rise[p]) / (q - p)
                # The new meeting point lies beyond the last one's start:
                # the last parabola keeps a stretch of the envelope.
                if count == 1 or (total - start_sum[count - 1]) > start_term[count - 1] - term:
                    break
                count -= 1
            start_sum[count] = total
            start_term[count] = term
            vertex[count] = q
            count += 1
        k = 0
        for j in range(nx):
            # Move on while the next stretch starts before j: 2 s < 2 j.
            while k + 1 < count and (start_sum[k + 1] - 2 * j) < -start_term[k + 1]:
                k += 1
            q = vertex[k]
            r = row_of[i, q]
            nearest[i, j] = r * nx + q
            di = np.float32((i - r) * (i - r))
            dj = np.float32((j - q) * (j - q))
            distance[i, j] = np.sqrt(di * f32_dy2 + dj * f32_dx2)


def squared_distances_near(mask, need, reach):
    """For the pixels ``need`` of a box, the squared distance in pixels to
    the nearest pixel of the box on the other side of ``mask``, found by a
    search of the pixels around each; None if one of them has none within
    ``reach`` pixels along a row or a column.

    Parameters
    ----------
    mask, need : (ny, nx) bool
    reach : int

    Returns
    -------
    (ny, nx) int64 or None
        Exact squared distances at ``need`` (0 elsewhere): the same n as
        the distance transforms' ``sqrt(n)``, where few pixels are asked
        for and all lie near the other side.

    Examples
    --------
    >>> import numpy as np
    >>> mask = np.zeros((3, 5), bool); mask[:, 3:] = True
    >>> squared_distances_near(mask, ~mask, 4)[1].tolist()
    [9, 4, 1, 0, 0]
    >>> squared_distances_near(mask, ~mask, 2) is None
    True
    """
    out = np.zeros(mask.shape, np.int64)
    # The kernel is compiled for writeable arrays only (Sections' masks are not).
    mask, need = (np.require(m, bool, ["C", "W"]) for m in (mask, need))
    found = _near_kernel(mask, need, int(reach), out)
    return out if found else None


@compiled("b1(b1[:, ::1], b1[:, ::1], i8, i8[:, ::1])")
def _near_kernel(mask, need, reach, out):
    ny, nx = mask.shape
    for i in range(ny):
        for j in range(nx):
            if not need[i, j]:
                continue
            side = mask[i, j]
            best = -1
            r = 1
            # Every pixel not yet looked at is more than r - 1 pixels away
            # along a row or a column, so its squared distance is at least
            # r * r: the nearest one found is final once within it.
            while r <= reach and (best < 0 or best > r * r):
                for ii in range(max(i - r, 0), min(i + r, ny - 1) + 1):
                    di = ii - i
                    ring = abs(di) == r
                    jj = max(j - r, 0)
                    while jj <= min(j + r, nx - 1):
                        if mask[ii, jj] != side:
                            n = di * di + (jj - j) * (jj - j)
                            if best < 0 or n < best:
                                best = n
                        # Off the ring's top and bottom rows, only its two ends.
                        if ring or jj == j + r:
                            jj += 1
                        else:
                            jj = j + r
                r += 1
            if best < 0 or best > r * r:
                return False
            out[i, j] = best
    return True


def distances(mask, spacing):
    """float32 distance from every pixel to the nearest false one (inf if
    there is none), by the ``edt`` package: the same numbers as scipy's
    ``distance_transform_edt`` to float32 rounding, several times faster.
    On a square grid, :func:`from_squared` of the squared distance in
    pixels, which :func:`squared_distances_near` gives too."""
    mask = np.require(mask, requirements="CW")  # it takes no read-only buffer
    if spacing[0] == spacing[1]:
        # edt in pixels is float32(sqrt(n)), exactly.
        return edt.edt(mask, black_border=False, parallel=1) * np.float32(spacing[0])
    return edt.edt(mask, anisotropy=tuple(float(s) for s in spacing), black_border=False, parallel=1)


def from_squared(n, step):
    """The distance ``float32(sqrt(n)) * float32(step)`` of squared
    distances ``n`` in pixels on a square grid of that step."""
    return np.sqrt(np.asarray(n, np.float64)).astype(np.float32) * np.float32(step)
