"""Kernels of the 2D averages and distances of pixel sets on one grid.

The metric average is computed by pulling, never by pushing pixels, so the
result has no gaps by construction. A point c lies in the part
{t a + (1-t) Π_B(a) : a ∈ A} exactly when, for f the point of B nearest to
c, the point a = f + (c - f)/t lies in A and f is also nearest to a: then
the ball about c through f lies inside the ball about a through f, so f is
c's unique nearest point. The part from B is the same with 1 - t. One
Euclidean feature transform per operand gives the nearest pixel of every
pixel at once; what a pixel set does not say directly, the continuous
boundary, comes from smoothing:

* **Boundary model.** Each set's indicator is smoothed by a Gaussian of
  ``PULL_SMOOTHING`` pixels. Across a straight edge the smoothed value at a
  boundary pixel centre is Φ(depth / σ), so depth = σ Φ⁻¹(u): how far the
  centre lies inside the true edge (between 0 and one grid step). Normals
  and curvature come from a wider Gaussian (``PULL_NORMAL_SMOOTHING``): a
  digitised smooth edge is a staircase whose runs grow like the square
  root of the radius, and a narrow Gaussian sees every run end as a kink.
* **Distance and foot.** For a point p, its nearest boundary centre b (the
  feature transform) and the boundary point f = b + depth n in front of b:
  along smooth edges the distance is measured along the normal at b
  (b may sit beside the true foot, never far off the tangent line); at a
  corner (high curvature) every point of a cone shares b, and the
  Euclidean distance to f and the direction from f are right instead.
  Pulling from the pixel centres themselves would shrink each average by
  (1-t) times the depth, and repeated averages would compound it.
* **Membership** of the pulled point a is level 1/2 of the indicator
  smoothed by a narrower Gaussian (``PULL_MEMBER_SMOOTHING``; bilinear):
  subdivision averages its own output, and a wider one would round every
  corner off a little more at every level. Where the
  two parts meet (the seam), a sits on the side of A that faces B and both
  tests sit on a boundary; looking ``PULL_SEAM / t`` pixels further from B
  (where A continues) closes the seam, and on the far side of A the same
  look leaves A and changes nothing.
* **Nearest point** test: ``|a - f'| >= |a - f| - slack`` with f' the foot
  of a itself, Euclidean distances to boundary points, so that a normal off
  by a few degrees cannot decide it.
* **Second look.** A pixel that fails but has ``PULL_ENCLOSED`` of its 8
  neighbours in the average is tested again with every tolerance times
  ``PULL_RELAX``: at a seam or a corner, rounding can fail both tests by a
  fraction of a pixel, while a genuine hole fails them by much more. Then
  it is pulled from its neighbours' feet: where the nearest point jumps
  within a pixel, the feature transform gives the pixel one side only.

* **Sub-pixel depths.** The smoothed depth is up to half a pixel off where
  the boundary runs with the grid, and the result's pixels lose the rest:
  chained averages would drift by a pixel in seven. So a set may carry an
  :class:`Edge`, the known depths of its boundary centres (exact from
  polygons; for an average, found by bisection along the normals with the
  same pull). With it, feet use the known depth and membership is the side
  of the tangent line in front of the nearest boundary centre.

Limits: features thinner than about 2 sigma (3 pixels) are smoothed away
by the boundary model, so holes or slivers of a pixel or two are not
averaged faithfully; thin wedges of the Voronoi regions at sharp concave
corners can still be lost or widened by a pixel or two (a stray pinhole in
about one average in 150 of sharp random stars).
"""

import functools
from typing import NamedTuple

import numpy as np
from scipy import ndimage as ndi
from scipy import special
from scipy.spatial import cKDTree

from . import _tolerances as tol
from ._distance import compiled, distances, feature_transform, from_squared, squared_distances_near
from ._label import label
from .errors import EmptySetError


def _bbox(mask):
    """(row0, row1, col0, col1) of the true pixels (ends exclusive), or None."""
    rows = np.flatnonzero(mask.any(axis=1))
    if rows.size == 0:
        return None
    cols = np.flatnonzero(mask.any(axis=0))
    return rows[0], rows[-1] + 1, cols[0], cols[-1] + 1


def _box(shape, *bboxes):
    """The smallest box (plus a pixel) holding the given bounding boxes: the
    metric average lies in co(A ∪ B), and a feature transform on a box that
    holds every feature pixel is exact inside the box. None if all are."""
    bboxes = [b for b in bboxes if b is not None]
    if not bboxes:
        return None
    r0, r1, c0, c1 = (min(b[0] for b in bboxes), max(b[1] for b in bboxes),
                      min(b[2] for b in bboxes), max(b[3] for b in bboxes))
    ny, nx = shape
    return slice(max(r0 - 1, 0), min(r1 + 1, ny)), slice(max(c0 - 1, 0), min(c1 + 1, nx))


def _crop(*masks):
    return _box(masks[0].shape, *(_bbox(m) for m in masks))


def _gaussian_weights(pixels, spacing):
    """Per axis, the 1D weights of scipy's ``gaussian_filter(truncate=3)``
    for a Gaussian of ``pixels`` (in units of the larger spacing)."""
    out = []
    for s in spacing:
        sigma = pixels * max(spacing) / s
        radius = int(3.0 * sigma + 0.5)
        w = np.exp(-0.5 * (np.arange(-radius, radius + 1) / sigma) ** 2)
        out.append(w / w.sum())
    return out


def _gaussian(field, pixels, spacing):
    """Gaussian of ``pixels`` (in units of the larger spacing), zero outside."""
    sigma = [pixels * max(spacing) / s for s in spacing]
    return ndi.gaussian_filter(field, sigma, mode="constant", truncate=3.0)


def _boundary_kernels(spacing):
    """Linear functionals of a window about a boundary pixel: the indicator
    smoothed at PULL_SMOOTHING at the pixel, and the central differences
    (first and second) of the one smoothed at PULL_NORMAL_SMOOTHING.

    The same numbers as filtering the whole box and differencing, but read
    at the boundary pixels only (a few thousand instead of a million).
    Returns ``(kernels (6, wy, wx), (ry, rx))``, the window half-sizes.
    """
    wide_y, wide_x = _gaussian_weights(tol.PULL_NORMAL_SMOOTHING, spacing)
    fine_y, fine_x = _gaussian_weights(tol.PULL_SMOOTHING, spacing)
    ry = max(wide_y.size // 2 + 1, fine_y.size // 2)
    rx = max(wide_x.size // 2 + 1, fine_x.size // 2)

    def placed(wy, wx, di=0, dj=0):
        k = np.zeros((2 * ry + 1, 2 * rx + 1))
        hy, hx = wy.size // 2, wx.size // 2
        k[ry + di - hy:ry + di + hy + 1, rx + dj - hx:rx + dj + hx + 1] = np.outer(wy, wx)
        return k

    wide = {(di, dj): placed(wide_y, wide_x, di, dj) for di in (-1, 0, 1) for dj in (-1, 0, 1)}
    dy, dx = spacing
    kernels = np.stack([
        placed(fine_y, fine_x),
        (wide[1, 0] - wide[-1, 0]) / (2 * dy),
        (wide[0, 1] - wide[0, -1]) / (2 * dx),
        (wide[1, 0] - 2 * wide[0, 0] + wide[-1, 0]) / dy**2,
        (wide[0, 1] - 2 * wide[0, 0] + wide[0, -1]) / dx**2,
        (wide[1, 1] - wide[1, -1] - wide[-1, 1] + wide[-1, -1]) / (4 * dy * dx),
    ])
    return kernels, (ry, rx)


def _distance_normals(flat, shape, depth, ny, nx, spacing):
    """The outward normals of boundary pixels whose depths are known
    distances to the boundary: the negated gradient of the distance, fitted
    to the depths of the neighbouring boundary pixels on the same side
    (normals that agree). The boundary model's normals, from the smoothed
    pixels, tilt by up to several degrees, and a point moved by its depth
    along a tilted normal falls short of the boundary; the distance's
    gradient is exact along a straight boundary. Where no neighbour is on
    the same side, or the fit strays from the model's normal or from unit
    length, that normal stays."""
    width = shape[1]
    rows, cols = np.divmod(flat, width)
    dy, dx = spacing
    a = np.zeros((flat.size, 2, 2))
    b = np.zeros((flat.size, 2))
    for di, dj in _NEIGHBOURS:
        r, c = rows + di, cols + dj
        inside = (r >= 0) & (r < shape[0]) & (c >= 0) & (c < width)
        target = r * width + c
        at = np.minimum(np.searchsorted(flat, target), flat.size - 1)
        use = inside & (flat[at] == target) & (ny * ny[at] + nx * nx[at] > tol.PULL_SAME_SIDE)
        step = np.array([di * dy, dj * dx])
        change = np.where(use, depth[at] - depth, 0.0)
        a += np.where(use, 1.0, 0.0)[:, None, None] * np.outer(step, step)
        b -= change[:, None] * step
    det = a[:, 0, 0] * a[:, 1, 1] - a[:, 0, 1] * a[:, 1, 0]
    posed = det > 0.5 * (dy * dx) ** 2
    safe = np.where(posed, det, 1.0)
    gy = (a[:, 1, 1] * b[:, 0] - a[:, 0, 1] * b[:, 1]) / safe
    gx = (a[:, 0, 0] * b[:, 1] - a[:, 1, 0] * b[:, 0]) / safe
    # Neighbours on one line (a run along an axis or a diagonal) give the
    # gradient along that line; its unit length gives the rest, on the
    # side of the model's normal.
    trace = a[:, 0, 0] + a[:, 1, 1]
    line = ~posed & (trace > 0)
    first = a[:, 0, 0] >= a[:, 1, 1]
    uy = np.where(first, a[:, 0, 0], a[:, 1, 0])
    ux = np.where(first, a[:, 0, 1], a[:, 1, 1])
    norm = np.maximum(np.hypot(uy, ux), tol.LENGTH_FLOOR)
    uy, ux = uy / norm, ux / norm
    along = (b[:, 0] * uy + b[:, 1] * ux) / np.where(line, trace, 1.0)
    line &= np.abs(along) < 1.0
    across = np.sqrt(np.maximum(1.0 - along * along, 0.0)) * np.where(-ux * ny + uy * nx >= 0, 1.0, -1.0)
    gy = np.where(line, along * uy - across * ux, gy)
    gx = np.where(line, along * ux + across * uy, gx)
    size = np.hypot(gy, gx)
    keep = (posed | line) & (np.abs(size - 1.0) < tol.PULL_GRADIENT_SLACK)
    size = np.where(keep, size, 1.0)
    gy, gx = gy / size, gx / size
    keep &= gy * ny + gx * nx > tol.PULL_SAME_SIDE_FIT
    return np.where(keep, gy, ny), np.where(keep, gx, nx)




def boundary_pixels(mask):
    """Rows and columns of the pixels of ``mask`` with a 4-neighbour outside:
    only they can be nearest to a point outside the set."""
    p = np.pad(mask, 1)
    # The erosion by the cross, from shifted views: several times faster
    # than a general binary erosion.
    return np.nonzero(mask & ~(p[:-2, 1:-1] & p[2:, 1:-1] & p[1:-1, :-2] & p[1:-1, 2:]))


def _boundary_normals(mask, ei, ej, spacing):
    """At the boundary pixels ``(ei, ej)``: the indicator smoothed at
    PULL_SMOOTHING, the outward unit normal ``(ny, nx)`` and the curvature
    (positive where the set is convex) of the one smoothed at
    PULL_NORMAL_SMOOTHING. Returns ``(smooth, ny, nx, curvature)``."""
    if ei.size == 0:
        return (np.zeros(0),) * 4
    kernels, (ry, rx) = _boundary_kernels(spacing)
    padded = np.pad(mask.astype(np.float32), ((ry, ry), (rx, rx)))
    windows = np.lib.stride_tricks.sliding_window_view(padded, kernels.shape[1:])[ei, ej]
    # einsum, not a BLAS product: BLAS threads would spin against the
    # worker processes that run averages side by side.
    smooth, gy, gx, gyy, gxx, gxy = np.einsum("kj,ij->ki", kernels.reshape(len(kernels), -1).astype(np.float32),
                                              windows.reshape(len(ei), -1)).astype(np.float64)
    slope = np.maximum(np.hypot(gy, gx), tol.SLOPE_FLOOR)
    curvature = -(gxx * gy**2 - 2 * gx * gy * gxy + gyy * gx**2) / slope**3
    return smooth, -gy / slope, -gx / slope, curvature


def _normal_step(ny, nx, spacing):
    """The grid step along each normal: a boundary centre lies at most this
    far inside the boundary."""
    return np.maximum(np.abs(ny) * spacing[0], np.abs(nx) * spacing[1])


class Edge(NamedTuple):
    """The boundary pixels of a set as it carries them from one average to
    the next: flat indices into the grid (increasing), how far each centre
    lies inside the true boundary (physical units), and the outward normal
    and curvature that the boundary model computes from the pixels (kept,
    so that it is computed once per set)."""

    flat: np.ndarray
    depth: np.ndarray
    normal_y: np.ndarray
    normal_x: np.ndarray
    curvature: np.ndarray

    @classmethod
    def of(cls, mask, depth_of, spacing, offset=(0, 0), shape=None):
        """The edge of ``mask``: ``depth_of(ei, ej, ny, nx)`` gives the depths
        of its boundary pixels; ``offset`` and ``shape`` place a box's
        mask in the grid."""
        ei, ej = boundary_pixels(mask)
        _, ny, nx, curvature = _boundary_normals(mask, ei, ej, spacing)
        depth = depth_of(ei, ej, ny, nx)
        flat = np.ravel_multi_index((ei + offset[0], ej + offset[1]), shape or mask.shape)
        return cls(flat, np.asarray(depth, np.float32), ny.astype(np.float32), nx.astype(np.float32),
                   curvature.astype(np.float32))

    def in_box(self, shape, box):
        """``(ei, ej, depth, ny, nx, curvature)`` of the pixels in ``box``, in its frame."""
        rows, cols = np.unravel_index(self.flat, shape)
        keep = (rows >= box[0].start) & (rows < box[0].stop) & (cols >= box[1].start) & (cols < box[1].stop)
        return (rows[keep] - box[0].start, cols[keep] - box[1].start, self.depth[keep],
                self.normal_y[keep], self.normal_x[keep], self.curvature[keep])


def boundary_points(mask, edge, spacing):
    """The boundary of a pixel set to sub-pixel accuracy: every boundary
    centre moved out along its normal by its depth (the known ones of an
    :class:`Edge`, else the boundary model's estimate).

    Returns ``(ei, ej, i, j, ny, nx)``: the boundary pixels, the fractional
    pixel indices of their points and the outward unit normals.
    """
    if edge is not None:
        ei, ej = np.unravel_index(edge.flat, mask.shape)
        depth, ny, nx = edge.depth.astype(np.float64), edge.normal_y.astype(np.float64), edge.normal_x.astype(
            np.float64)
        ny, nx = _distance_normals(edge.flat, mask.shape, depth, ny, nx, spacing)
        # A known depth is the distance to the boundary, which a boundary
        # centre's outside neighbour bounds; the grid step along the normal,
        # which bounds an estimate, is up to a tenth of a pixel short of it
        # where the normal tilts from the axes.
        reach = np.hypot(*spacing)
    else:
        ei, ej = boundary_pixels(mask)
        smooth, ny, nx, _ = _boundary_normals(mask, ei, ej, spacing)
        u = np.clip(smooth, tol.INDICATOR_CLIP, 1 - tol.INDICATOR_CLIP)
        depth = tol.PULL_SMOOTHING * max(spacing) * special.ndtri(u)
        reach = _normal_step(ny, nx, spacing)
    depth = np.clip(depth, 0.0, reach)
    return ei, ej, ei + depth * ny / spacing[0], ej + depth * nx / spacing[1], ny, nx


class _Boundary:
    """The boundary model of one set (see the module notes), on a box.

    ``edge`` (from :meth:`Edge.in_box`, or None) is what the set knows of
    its boundary pixels: with it, feet and membership use the known depths
    instead of the estimate from smoothing (sections from polygons, and
    averages of such sections).

    Every pixel names its nearest boundary pixel by its place in the list
    of boundary pixels (the pixels inside the set name the extra last
    place, whose normal is zero): what a lookup then reads about the
    boundary comes from short arrays instead of whole-box ones.

    ``view(box)`` restricts it to a sub-box that still holds the set, so one
    model serves both averages a set takes part in during subdivision.
    """

    def __init__(self, mask, spacing, edge=None):
        self.spacing = spacing
        self.shape = mask.shape
        index, self.distance = feature_transform(mask, spacing)
        self._mask = mask
        self._member = None
        self._parent = None

        self.exact = edge is not None
        if self.exact:
            ei, ej, depth, ny, nx, curvature = edge
            depth = np.clip(depth, 0.0, _normal_step(ny, nx, spacing))
        else:
            ei, ej = boundary_pixels(mask)
            smooth, ny, nx, curvature = _boundary_normals(mask, ei, ej, spacing)
            u = np.clip(smooth, tol.INDICATOR_CLIP, 1 - tol.INDICATOR_CLIP)
            depth = np.clip(tol.PULL_SMOOTHING * max(spacing) * special.ndtri(u), 0.0,
                            _normal_step(ny, nx, spacing))

        count = ei.size
        places = np.full(mask.size, count, np.int32)
        places[np.ravel_multi_index((ei, ej), mask.shape)] = np.arange(count, dtype=np.int32)
        self.nearest = places[index]  # (ny, nx) int32
        self.origin = (0, 0)
        self.row = np.append(ei, 0).astype(np.intp)
        self.col = np.append(ej, 0).astype(np.intp)
        self.normal_y = np.append(ny, 0).astype(np.float32)
        self.normal_x = np.append(nx, 0).astype(np.float32)
        self.depth = np.append(depth, 0).astype(np.float32)
        self._points = None
        corner = curvature * max(spacing) >= tol.PULL_CORNER_CURVATURE
        # Where the boundary bends either way, no tangent line describes it.
        self.bend = np.append(np.abs(curvature) * max(spacing) >= tol.PULL_CORNER_CURVATURE, False)
        # The wide Gaussian tilts the normals of the edges next to a corner
        # towards the corner's other edge, and a pull along a tilted normal
        # goes astray by its length times the tilt: a crack along the edge.
        # Next to a corner the direction from the foot is right instead.
        if corner.any():
            points = np.column_stack([ei * spacing[0], ej * spacing[1]])
            near, _ = cKDTree(points[corner]).query(points, distance_upper_bound=tol.PULL_CORNER_REACH * max(spacing))
            corner = np.isfinite(near)
        self.corner = np.append(corner, False)
        self.tangent_fails = self.corner | self.bend

    def view(self, box):
        """The model restricted to ``box`` (slices in this model's frame),
        which must hold the set; exact there, as the transforms are."""
        out = object.__new__(_Boundary)
        out.__dict__.update(self.__dict__)
        oy, ox = box[0].start, box[1].start
        out.shape = (box[0].stop - oy, box[1].stop - ox)
        # Lookups shift into this model's frame (see _kernel_args).
        out.origin = (self.origin[0] + oy, self.origin[1] + ox)
        out.row = self.row - oy
        out.col = self.col - ox
        out.distance = self.distance[box]
        out._mask = self._mask[box]
        out._member = None
        out._parent = (self, box)
        return out

    @property
    def member(self):
        """The indicator smoothed at PULL_MEMBER_SMOOTHING, with a zero border
        of one pixel (lookups outside the box read empty space); made when
        first read: with known depths only corners read it."""
        if self._member is None:
            if self._parent is None:
                # A finer scale than the boundary model's keeps corners (a
                # repeated average would round them off at its scale).
                self._member = np.pad(_gaussian(self._mask.astype(np.float32), tol.PULL_MEMBER_SMOOTHING,
                                                self.spacing), 1)
            else:
                # With the zero border of a model made on the box itself, so
                # that a result does not depend on which neighbour shared it.
                parent, box = self._parent
                self._member = np.pad(parent.member[box[0].start + 1:box[0].stop + 1,
                                                    box[1].start + 1:box[1].stop + 1], 1)
        return self._member

    def _nearest_place(self, pi, pj):
        """For points (fractional indices): the place of the boundary pixel
        whose true boundary point (its centre moved out by its depth along
        its normal) is nearest, among those away from corners and bends,
        where the normal says little."""
        if self._points is None:
            # Built once per set, in the frame of the model the views share.
            dy, dx = self.spacing
            keep = np.flatnonzero(~self.tangent_fails[:-1])
            i = self.row[keep] + self.depth[keep] * self.normal_y[keep] / dy
            j = self.col[keep] + self.depth[keep] * self.normal_x[keep] / dx
            # Sliding-midpoint cells and larger leaves: these queries come from
            # points PULL_FOCAL pixels or more from the boundary, where many
            # leaves are nearly as near as the nearest point, and such a tree
            # looks into fewer of them.
            self._points = (cKDTree(np.column_stack([i * dy, j * dx]), leafsize=32, balanced_tree=False,
                                    compact_nodes=False), keep, self.origin)
        tree, keep, origin = self._points
        dy, dx = self.spacing
        si, sj = self.origin[0] - origin[0], self.origin[1] - origin[1]
        _, k = tree.query(np.column_stack([(pi + si) * dy, (pj + sj) * dx]))
        return keep[k]

    def _kernel_args(self, pi, pj):
        """What the compiled lookups read of points (fractional indices,
        clipped to the box, or pixels): the points as float64, whether they
        are pixels already, and the model's nearest places (the model's own,
        shared by its views: its width and the view's origin in it) and its
        boundary pixels in the view's frame."""
        pixels = pi.dtype.kind in "iu"
        return (np.ascontiguousarray(pi, np.float64), np.ascontiguousarray(pj, np.float64), pixels, self.nearest,
                self.origin[0], self.origin[1], self.shape[0], self.shape[1], self.row, self.col)

    def _arrays(self):
        """What :func:`_pull_kernel` reads of the model (see _MODEL)."""
        return (self.nearest, self.origin[0], self.origin[1], self.shape[0], self.shape[1], self.row, self.col,
                self.normal_y, self.normal_x, self.depth, self.corner, self.tangent_fails, self.distance, self.exact)

    def inside(self, pi, pj, relax=1.0):
        """Whether points (fractional indices) are inside the set; ``relax``
        above 1 lets in points up to a little outside."""
        if not self.exact:
            return self._smoothed_inside(pi, pj, relax)
        # With known depths: the side of the tangent line in front of the
        # nearest boundary centre (the pixel itself, if it is one), which
        # keeps the sub-pixel position that the pixels alone have lost.
        # Inside the set the normal is zero, and the test passes.
        dy, dx = self.spacing
        slack = tol.PULL_MEMBERSHIP_DEPTH * (relax - 1.0) * max(dy, dx)
        # The tangent line stands for the boundary near its centre only: the
        # boundary lies within a grid step of its centres, so a point whose
        # pixel is two pixels from the set is outside (a speck's tangent
        # line would take in a half-plane).
        out, fails = _tangent_side(*self._kernel_args(pi, pj), self.normal_y, self.normal_x, self.depth,
                                   self.tangent_fails, self.distance, dy, dx, slack, 2.0 * max(dy, dx) + slack)
        # At corners the tangent line cuts a convex corner off, and cuts
        # into the set beside a concave one.
        at = np.flatnonzero(fails)
        if at.size:
            out[at] = self._smoothed_inside(pi[at], pj[at], relax)
        return out

    def _smoothed_inside(self, pi, pj, relax):
        ny, nx = self.shape
        i0 = np.clip(np.floor(pi).astype(np.intp) + 1, 0, ny)
        j0 = np.clip(np.floor(pj).astype(np.intp) + 1, 0, nx)
        fi = np.clip(pi + 1 - i0, 0, 1).astype(np.float32)
        fj = np.clip(pj + 1 - j0, 0, 1).astype(np.float32)
        s = self.member
        top = s[i0, j0] * (1 - fj) + s[i0, j0 + 1] * fj
        bottom = s[i0 + 1, j0] * (1 - fj) + s[i0 + 1, j0 + 1] * fj
        return top * (1 - fi) + bottom * fi >= 0.5 - tol.PULL_MEMBERSHIP * (relax - 1.0)

    def foot(self, pi, pj, refine=False):
        """For points (fractional indices): the distance to the boundary, the
        unit direction from the boundary to them, and the boundary point in
        front of their nearest boundary centre: ``(gap, (ny, nx), (fi, fj))``.
        With ``refine``, points PULL_FOCAL pixels out or more take the
        nearest true boundary point instead, where it is nearer.

        Points whose pixel is inside the set get a gap of at most zero.
        """
        dy, dx = self.spacing
        k, fi, fj, gap, ny, nx, length = _foot_base(*self._kernel_args(pi, pj), self.normal_y, self.normal_x,
                                                    self.depth, self.corner, self.exact, dy, dx,
                                                    tol.PULL_CORNER_MIN_DISTANCE * max(dy, dx))
        if not refine:
            return gap, (ny, nx), (fi, fj)
        # Towards a centre of curvature the nearest centre is a poor guess
        # of the foot (see PULL_FOCAL): the nearest true boundary point, and
        # the direction from it, where it is nearer.
        interior = k == len(self.row) - 1
        focal = np.flatnonzero(~interior & ~self.tangent_fails[k] & (gap >= tol.PULL_FOCAL * max(dy, dx)))
        if focal.size:
            q = self._nearest_place(pi[focal], pj[focal])
            gi = self.row[q] + self.depth[q] * self.normal_y[q] / dy
            gj = self.col[q] + self.depth[q] * self.normal_x[q] / dx
            vy, vx = (pi[focal] - gi) * dy, (pj[focal] - gj) * dx
            near = np.hypot(vy, vx)
            nearer = near < length[focal]
            focal, gi, gj, vy, vx, near = (v[nearer] for v in (focal, gi, gj, vy, vx, near))
            fi[focal], fj[focal], gap[focal] = gi, gj, near
            ny[focal], nx[focal] = vy / near, vx / near
        return gap, (ny, nx), (fi, fj)

    def distance_to(self, pi, pj, fi, fj):
        """Physical distance between points given in fractional indices."""
        dy, dx = self.spacing
        return np.hypot((pi - fi) * dy, (pj - fj) * dx)


# The lookups of _Boundary compiled (numba), each one loop over the points
# instead of a dozen array passes. They repeat the numpy expressions they
# stand for in the same precision, float32 where numpy keeps float32 (an
# array of float32 times a Python float stays float32, and a comparison of
# float32 with a Python float is made in float32), so the decisions are
# the same bit for bit; tests/test_average2d.py keeps the numpy
# expressions as the reference.
_LOOKUP = "f8[::1], f8[::1], b1, i4[:, ::1], i8, i8, i8, i8, i8[::1], i8[::1], f4[::1], f4[::1], f4[::1]"


@compiled(inline="always")
def _place(i, j, pixels, flat, width, oy, ox, h, w):
    """A point's pixel (rounded half to even and clipped to the box, unless
    it is a pixel already) and the place of its nearest boundary pixel."""
    if pixels:
        ri, rj = np.int64(i), np.int64(j)
    else:
        ri = min(max(np.int64(np.rint(i)), 0), h - 1)
        rj = min(max(np.int64(np.rint(j)), 0), w - 1)
    return ri, rj, flat[(ri + oy) * width + rj + ox]


@compiled(inline="always")
def _foot_one(pi, pj, pixels, flat, width, oy, ox, h, w, row, col, normal_y, normal_x, depth, corner, exact, dy, dx,
              corner_min):
    """One point of :func:`_foot_base`: ``(place, fi, fj, gap, ny, nx, length)``."""
    ri, rj, k = _place(pi, pj, pixels, flat, width, oy, ox, h, w)
    interior = k == row.size - 1
    bi = ri if interior else row[k]
    bj = rj if interior else col[k]
    ny32, nx32, d32 = normal_y[k], normal_x[k], depth[k]
    f_i = np.float64(bi) + np.float64((d32 * ny32) / np.float32(dy))
    f_j = np.float64(bj) + np.float64((d32 * nx32) / np.float32(dx))
    uy = (pi - f_i) * dy
    ux = (pj - f_j) * dx
    along = uy * np.float64(ny32) + ux * np.float64(nx32)
    size = np.hypot(uy, ux)
    if corner[k] and size >= corner_min:
        g, ny, nx = size, uy / size, ux / size
    else:
        g, ny, nx = along, np.float64(ny32), np.float64(nx32)
    # A point may lie outside the true boundary in front of its own
    # (boundary) pixel: with known depths its gap is the signed one.
    if interior or (not exact and bi == ri and bj == rj):
        g = min(g, 0.0)
    return k, f_i, f_j, g, ny, nx, size


@compiled("Tuple((i4[::1], f8[::1], f8[::1], f8[::1], f8[::1], f8[::1], f8[::1]))(" + _LOOKUP
          + ", b1[::1], b1, f8, f8, f8)")
def _foot_base(pi, pj, pixels, nearest, oy, ox, h, w, row, col, normal_y, normal_x, depth, corner, exact, dy, dx,
               corner_min):
    """The base of :meth:`_Boundary.foot`: the places, the feet in front of
    the nearest centres, the gaps (signed, at most zero inside) and the
    directions, and the distances to those feet."""
    n = pi.size
    places = np.empty(n, np.int32)
    fi, fj = np.empty(n), np.empty(n)
    gap, uny, unx, length = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    width, flat = nearest.shape[1], nearest.ravel()
    for p in range(n):
        places[p], fi[p], fj[p], gap[p], uny[p], unx[p], length[p] = _foot_one(
            pi[p], pj[p], pixels, flat, width, oy, ox, h, w, row, col, normal_y, normal_x, depth, corner, exact, dy, dx,
            corner_min)
    return places, fi, fj, gap, uny, unx, length


@compiled(inline="always")
def _side_one(pi, pj, pixels, flat, width, oy, ox, h, w, row, col, normal_y, normal_x, depth, tangent_fails, distance,
              dy, dx, slack32, reach32):
    """One point of :func:`_tangent_side`: ``(inside, fails)``."""
    ri, rj, k = _place(pi, pj, pixels, flat, width, oy, ox, h, w)
    beyond = (pi - row[k]) * dy * np.float64(normal_y[k]) + (pj - col[k]) * dx * np.float64(normal_x[k])
    return beyond <= np.float64(depth[k] + slack32) and distance[ri, rj] <= reach32, tangent_fails[k]


@compiled("Tuple((b1[::1], b1[::1]))(" + _LOOKUP + ", b1[::1], f4[:, :], f8, f8, f8, f8)")
def _tangent_side(pi, pj, pixels, nearest, oy, ox, h, w, row, col, normal_y, normal_x, depth, tangent_fails,
                  distance, dy, dx, slack, reach):
    """The tangent-line test of :meth:`_Boundary.inside` with known depths,
    and where the tangent line fails (a corner or a bend)."""
    n = pi.size
    out = np.empty(n, np.bool_)
    fails = np.empty(n, np.bool_)
    slack32, reach32 = np.float32(slack), np.float32(reach)
    width, flat = nearest.shape[1], nearest.ravel()
    for p in range(n):
        out[p], fails[p] = _side_one(pi[p], pj[p], pixels, flat, width, oy, ox, h, w, row, col, normal_y, normal_x,
                                     depth, tangent_fails, distance, dy, dx, slack32, reach32)
    return out, fails


#: What :func:`_pull_kernel` reads of one model (:meth:`_Boundary._arrays`).
_MODEL = "i4[:, ::1], i8, i8, i8, i8, i8[::1], i8[::1], f4[::1], f4[::1], f4[::1], b1[::1], b1[::1], f4[:, :], b1"


@compiled(inline="always")
def _smoothed_one(pi, pj, member, h, w, level32):
    """One point of :meth:`_Boundary._smoothed_inside` (``member`` padded)."""
    i0 = min(max(np.int64(np.floor(pi)) + 1, 0), h)
    j0 = min(max(np.int64(np.floor(pj)) + 1, 0), w)
    fi = np.float32(min(max(pi + 1 - i0, 0.0), 1.0))
    fj = np.float32(min(max(pj + 1 - j0, 0.0), 1.0))
    one = np.float32(1.0)
    top = member[i0, j0] * (one - fj) + member[i0, j0 + 1] * fj
    bottom = member[i0 + 1, j0] * (one - fj) + member[i0 + 1, j0 + 1] * fj
    return top * (one - fi) + bottom * fi >= level32


@compiled(inline="always")
def _inside_one(pi, pj, flat, width, oy, ox, h, w, row, col, normal_y, normal_x, depth, tangent_fails, distance, exact,
                member, has_member, dy, dx, slack32, reach32, level32):
    """One point of :meth:`_Boundary.inside`: ``(inside, known)``, not
    known where the smoothed indicator decides and ``member`` is not given."""
    if exact:
        ok, fails = _side_one(pi, pj, False, flat, width, oy, ox, h, w, row, col, normal_y, normal_x, depth,
                              tangent_fails, distance, dy, dx, slack32, reach32)
        if not fails:
            return ok, True
    if not has_member:
        return False, False
    return _smoothed_one(pi, pj, member, h, w, level32), True


@compiled("Tuple((b1[::1], f8[::1], b1[::1]))(f8[::1], f8[::1], b1, " + _MODEL + ", " + _MODEL
          + ", f4[:, ::1], b1, f8, f8, f8, f8, f8, f8, f8, f8, f8, f8, f8)")
def _pull_kernel(ci, cj, pixels, t_nearest, t_oy, t_ox, t_h, t_w, t_row, t_col, t_ny, t_nx, t_depth, t_corner, t_fails,
                 t_distance, t_exact, s_nearest, s_oy, s_ox, s_h, s_w, s_row, s_col, s_ny, s_nx, s_depth, s_corner,
                 s_fails, s_distance, s_exact, s_member, has_member, dy, dx, corner_min, beyond_t, seam, relative,
                 near_slack, relax, side_slack, side_reach, level):
    """:func:`_pull` without feet from the true boundary points, in one
    loop: ``(inside, gap, deferred)``. A candidate whose membership test
    needs the source's smoothed indicator (``s_member``, padded, if
    ``has_member``) when it is not given is ``deferred``. The expressions
    are :func:`_pull_arrays`', in its order."""
    n = ci.size
    inside = np.zeros(n, np.bool_)
    gaps = np.empty(n)
    deferred = np.zeros(n, np.bool_)
    t_width, t_flat = t_nearest.shape[1], t_nearest.ravel()
    s_width, s_flat = s_nearest.shape[1], s_nearest.ravel()
    slack32, reach32, level32 = np.float32(side_slack), np.float32(side_reach), np.float32(level)
    for p in range(n):
        _, fi, fj, gap, ny, nx, _ = _foot_one(ci[p], cj[p], pixels, t_flat, t_width, t_oy, t_ox, t_h, t_w, t_row,
                                              t_col, t_ny, t_nx, t_depth, t_corner, t_exact, dy, dx, corner_min)
        gap = max(gap, 0.0)
        gaps[p] = gap
        step = gap * beyond_t
        ai = ci[p] + step * ny / dy
        aj = cj[p] + step * nx / dx
        ok, known = _inside_one(ai, aj, s_flat, s_width, s_oy, s_ox, s_h, s_w, s_row, s_col, s_ny, s_nx, s_depth,
                                s_fails, s_distance, s_exact, s_member, has_member, dy, dx, slack32, reach32, level32)
        if not known:
            deferred[p] = True
            continue
        if not ok:
            look = relax * (seam + relative * step / max(dy, dx))
            ok, known = _inside_one(ai + look * ny, aj + look * nx, s_flat, s_width, s_oy, s_ox, s_h, s_w, s_row, s_col,
                                    s_ny, s_nx, s_depth, s_fails, s_distance, s_exact, s_member, has_member, dy, dx,
                                    slack32, reach32, level32)
            if not known:
                deferred[p] = True
                continue
            if not ok:
                continue
        via_f = np.hypot((ai - fi) * dy, (aj - fj) * dx)
        slack = relax * (near_slack + relative * step)
        if not via_f > slack:
            inside[p] = True
            continue
        _, gi, gj, _, _, _, _ = _foot_one(ai, aj, False, t_flat, t_width, t_oy, t_ox, t_h, t_w, t_row, t_col, t_ny,
                                          t_nx, t_depth, t_corner, t_exact, dy, dx, corner_min)
        inside[p] = np.hypot((ai - gi) * dy, (aj - gj) * dx) >= via_f - slack
    return inside, gaps, deferred


def _pulled_part(source, target, t, candidates, *, relax=1.0, feet_of=None):
    """Which candidate pixels c lie in {t a + (1-t) Π_target(a) : a ∈ source}.

    ``source`` and ``target`` are :class:`_Boundary` models; ``relax``
    multiplies every tolerance. ``feet_of``: pixels (outside the target),
    one per candidate, whose foot is taken as the candidate's. Returns a
    bool array over the candidates.

    A candidate PULL_FOCAL pixels or more from the target that fails is
    tried again with feet from the true boundary points (see
    :meth:`_Boundary.foot`): they cost a search, and only towards a centre
    of curvature do they decide differently.
    """
    ci, cj = candidates
    if ci.size == 0:
        return np.zeros(0, bool)
    inside, gap = _pull(source, target, t, ci, cj, relax, feet_of, refine=False)
    if feet_of is None:
        k = np.flatnonzero(~inside & (gap >= tol.PULL_FOCAL * max(target.spacing)))
        if k.size:
            inside[k], _ = _pull(source, target, t, ci[k], cj[k], relax, None, refine=True)
    return inside


def _pull(source, target, t, ci, cj, relax, feet_of, refine):
    """The test of :func:`_pulled_part`: ``(inside, gap)`` over the candidates."""
    if feet_of is not None or refine:
        return _pull_arrays(source, target, t, ci, cj, relax, feet_of, refine)
    dy, dx = target.spacing
    pixel = max(dy, dx)
    slack = tol.PULL_MEMBERSHIP_DEPTH * (relax - 1.0) * pixel  # as source.inside has them

    def run(ci, cj, member):
        pi, pj, pixels = target._kernel_args(ci, cj)[:3]
        return _pull_kernel(pi, pj, pixels, *target._arrays(), *source._arrays(),
                            _NO_MEMBER if member is None else member, member is not None, dy, dx,
                            tol.PULL_CORNER_MIN_DISTANCE * pixel, 1.0 / t - 1.0, tol.PULL_SEAM / t,
                            tol.PULL_NEAREST_RELATIVE, tol.PULL_NEAREST * pixel, relax, slack, 2.0 * pixel + slack,
                            0.5 - tol.PULL_MEMBERSHIP * (relax - 1.0))

    # With known depths the smoothed indicator decides at corners only:
    # it is made when a candidate first needs it.
    inside, gap, deferred = run(ci, cj, source._member if source.exact else source.member)
    k = np.flatnonzero(deferred)
    if k.size:
        inside[k], gap[k], _ = run(ci[k], cj[k], source.member)
    return inside, gap


_NO_MEMBER = np.zeros((1, 1), np.float32)


def _pull_arrays(source, target, t, ci, cj, relax, feet_of, refine):
    """:func:`_pull` in array passes: the reference of its kernel, and the
    cases the kernel leaves to it."""
    dy, dx = target.spacing
    if feet_of is None:
        gap, (ny, nx), (fi, fj) = target.foot(ci, cj, refine)
        gap = np.maximum(gap, 0.0)
    else:
        _, _, (fi, fj) = target.foot(*feet_of)
        uy, ux = (ci - fi) * dy, (cj - fj) * dx
        gap = np.hypot(uy, ux)
        safe = np.maximum(gap, tol.GAP_FLOOR * max(dy, dx))
        ny, nx = uy / safe, ux / safe
    step = gap * (1.0 / t - 1.0)  # a = f + (c - f) / t: a is step beyond c
    ai = ci + step * ny / dy
    aj = cj + step * nx / dx
    inside = source.inside(ai, aj, relax)
    k = np.flatnonzero(~inside)
    look = relax * (tol.PULL_SEAM / t + tol.PULL_NEAREST_RELATIVE * step[k] / max(dy, dx))
    inside[k] = source.inside(ai[k] + look * ny[k], aj[k] + look * nx[k], relax)
    k = np.flatnonzero(inside)
    via_f = target.distance_to(ai[k], aj[k], fi[k], fj[k])
    # Feet from the true boundary points need no slack for the centres'
    # offsets from it.
    nearest = tol.PULL_NEAREST * (tol.PULL_FOCAL_NEAREST if refine else 1.0)
    slack = relax * (nearest * max(dy, dx) + tol.PULL_NEAREST_RELATIVE * step[k])
    # A distance is never negative: a point within the slack of f passes.
    far = via_f > slack
    k, via_f, slack = k[far], via_f[far], slack[far]
    ai, aj = ai[k], aj[k]
    _, _, (gi, gj) = target.foot(ai, aj, refine)
    own = target.distance_to(ai, aj, gi, gj)
    inside[k] = own >= via_f - slack
    return inside, gap


def metric_average(a, b, t, spacing):
    """The metric average of two non-empty pixel sets.

    ``a`` and ``b`` are ``(mask, edge)``: a bool mask and its :class:`Edge`
    or None. Returns the same pair for the result; it has an edge when both
    operands have one.
    """
    return metric_average_pairs([a, b], t, spacing)[0]


def metric_average_pairs(sets, t, spacing, *, before=None, after=None):
    """The metric averages ``sets[i] ⊕_t sets[i + 1]`` of consecutive
    pixel sets, as subdivision forms them: every set takes part in two
    averages, and its boundary model (on the box that holds it and its
    neighbours) is built once. ``sets`` holds ``(mask, edge)`` pairs as
    for :func:`metric_average`; returns a list of ``len(sets) - 1`` of
    them. ``before`` and ``after``: the masks of the sets beside the first
    and the last in the sequence they come from (None: none), so that
    their models have the boxes they would have in a call on the whole
    sequence.
    """
    masks = [m for m, _ in sets]
    _check_nonempty(*masks)
    shape = masks[0].shape
    boxes = [_bbox(m) for m in masks]
    # around[j + 1] is the box of set j; the ends are the neighbours beyond.
    around = [None if before is None else _bbox(before)] + boxes + [None if after is None else _bbox(after)]

    def model(j):
        mask, edge = sets[j]
        box = _box(shape, *around[j:j + 3])
        return box, _Boundary(mask[box], spacing, None if edge is None else edge.in_box(shape, box))

    out, cached = [], None
    for i in range(len(sets) - 1):
        (a, edge_a), (b, _) = sets[i], sets[i + 1]
        if a is b or np.array_equal(a, b):
            out.append((a.copy(), edge_a))
            continue
        box_a, model_a = cached[1] if cached is not None and cached[0] == i else model(i)
        box_b, model_b = model(i + 1)
        cached = (i + 1, (box_b, model_b))
        box = _box(shape, boxes[i], boxes[i + 1])
        result = np.zeros_like(a)
        result[box], edge = _average(a[box], b[box], model_a.view(_within(box, box_a)),
                                     model_b.view(_within(box, box_b)), t, spacing, (box[0].start, box[1].start),
                                     shape)
        out.append((result, edge))
    return out


def _within(box, outer):
    """``box`` in the frame of the box ``outer`` that holds it."""
    return tuple(slice(b.start - o.start, b.stop - o.start) for b, o in zip(box, outer))


def _check_nonempty(*masks):
    if not all(m.any() for m in masks):
        raise EmptySetError("metric_average: a metric average with an empty section is not defined")


def _average(a, b, model_a, model_b, t, spacing, offset, shape):
    """The kernel on one box: masks and models of both sets there.

    Returns the mask and, when both models know their depths, the result's
    :class:`Edge` (else None); ``offset`` and ``shape`` place the box in
    the grid.
    """

    def pulled(cand, in_a, in_b, relax=1.0):
        hit = in_a & in_b
        k = np.flatnonzero(~in_b)
        hit[k] = _pulled_part(model_a, model_b, t, (cand[0][k], cand[1][k]), relax=relax)
        k = np.flatnonzero(~in_a & ~hit)
        hit[k] = _pulled_part(model_b, model_a, 1.0 - t, (cand[0][k], cand[1][k]), relax=relax)
        return hit

    def pulled_pixels(cand, relax=1.0):
        return pulled(cand, a[cand], b[cand], relax)

    def pulled_via_neighbours(cand, relax):
        # Near a corner or a medial axis of the other set, the nearest point
        # jumps within a pixel, and the feature transform picks one side for
        # a whole pixel: the pull from a neighbour's foot is as good a guess
        # (one side of a thin wedge of Voronoi regions that the pixels
        # cannot resolve).
        hit = np.zeros(cand[0].size, bool)
        ny, nx = a.shape
        parts = [(model_a, model_b, b, t, ~b[cand]), (model_b, model_a, a, 1.0 - t, ~a[cand])]
        for di, dj in _NEIGHBOURS:
            ni, nj = cand[0] + di, cand[1] + dj
            inside_box = (ni >= 0) & (ni < ny) & (nj >= 0) & (nj < nx)
            ni, nj = np.clip(ni, 0, ny - 1), np.clip(nj, 0, nx - 1)
            for source, target, target_mask, weight, outside_target in parts:
                k = np.flatnonzero(~hit & inside_box & outside_target & ~target_mask[ni, nj])
                hit[k] = _pulled_part(source, target, weight, (cand[0][k], cand[1][k]), relax=relax,
                                      feet_of=(ni[k], nj[k]))
        return hit

    # c = t a + (1-t) b lies within t |a - b| of B and (1-t) |a - b| of A,
    # and |a - b| is at most the directed Hausdorff distance: pixels beyond
    # cannot be in the average (two pixels of margin for the tolerances).
    margin = 2.0 * max(spacing)
    reach_ab = model_b.distance[a].max()
    reach_ba = model_a.distance[b].max()
    near = (((model_b.distance <= t * reach_ab + margin) & (model_a.distance <= (1 - t) * reach_ab + margin))
            | ((model_a.distance <= (1 - t) * reach_ba + margin) & (model_b.distance <= t * reach_ba + margin)))
    out = a & b
    cand = np.nonzero(near & ~out)
    out[cand] = pulled_pixels(cand)

    tried = np.zeros_like(out)
    cand = np.nonzero(~out & (_neighbour_count(out) >= tol.PULL_ENCLOSED))
    for _ in range(tol.PULL_RETRIES):
        if cand[0].size == 0:
            break
        tried[cand] = True
        hit = pulled_pixels(cand, relax=tol.PULL_RELAX)
        k = np.flatnonzero(~hit)
        hit[k] = pulled_via_neighbours((cand[0][k], cand[1][k]), tol.PULL_RELAX)
        out[cand] = hit
        # Only the neighbours of pixels just let in have more neighbours in
        # the average than before; every other pixel was decided already.
        cand = _newly_enclosed(out, tried, cand[0][hit], cand[1][hit])
    _tidy(out, a, b)
    if not (model_a.exact and model_b.exact):
        return out, None

    def member(pi, pj):
        return pulled((pi, pj), model_a.inside(pi, pj), model_b.inside(pi, pj))

    return out, Edge.of(out, functools.partial(_depths, member=member, spacing=spacing, relaxed=tried & out),
                        spacing, offset, shape)


def _tidy(out, a, b):
    """Fill, in place, the holes that seams leave in an average ``out`` of
    ``a`` and ``b`` below the boundary model's resolution, which would be
    cavities in 3D: its holes of at most PULL_SPECK pixels, and those of
    at most PULL_PINHOLE pixels or at most two pixels wide that meet no
    hole of ``a`` or ``b``. Holes are 8-connected, as
    :func:`reconstruct.section.topology` counts them. (Specks of parts are
    left to :func:`reconstruct.ends.drop_specks`, which sees them in 3D: a
    small part of one section may be a bridge between bodies.)
    """
    labels, n = label(~out, diagonal=True)
    if n > 1:
        sizes = np.bincount(labels.ravel())
        # A crack: none of its pixels more than a pixel from the set.
        deep = np.bincount(labels[~out & (_neighbour_count(out) == 0)], minlength=n + 1)
        fill = (sizes <= tol.PULL_PINHOLE) | (deep == 0)
        if fill[1:].any():
            fill[labels[_holes(a) | _holes(b)]] = False
            fill |= sizes <= tol.PULL_SPECK
            fill[_outside(labels, n)] = False
            out |= fill[labels]


def _holes(mask):
    """The pixels of a mask's holes (8-connected, not meeting the border)."""
    labels, n = label(~mask, diagonal=True)
    return ~_outside(labels, n)[labels]


def _outside(labels, n):
    """Per label of a set's complement (0: the set), whether it is not a
    hole: the set itself, or a region that meets the box's border."""
    outside = np.zeros(n + 1, bool)
    outside[np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]])] = True
    outside[0] = True
    return outside


def _depths(ei, ej, ny, nx, *, member, spacing, relaxed):
    """How far each boundary pixel ``(ei, ej)`` lies inside the boundary of
    the set that ``member`` (a test of fractional points) describes: by
    bisection along its normal ``(ny, nx)``, the one the next average's model
    will use. Pixels in ``relaxed`` (let in by the second look) are taken
    as on the boundary."""
    step = _normal_step(ny, nx, spacing)
    uy, ux = ny / spacing[0], nx / spacing[1]
    n = ei.size
    lo, width = np.zeros_like(step), step.copy()
    done = 0
    while done < tol.DEPTH_BISECTIONS:
        # Every point that the next rounds of bisection could test, in one
        # call: a call on a few thousand points costs mostly its overhead.
        rounds = min(_BISECTIONS_PER_CALL, tol.DEPTH_BISECTIONS - done)
        parts = 1 << rounds
        offsets = lo + width * (np.arange(1, parts)[:, None] / parts)
        tested = member((ei + offsets * uy).ravel(), (ej + offsets * ux).ravel()).reshape(parts - 1, n)
        at = np.zeros(n, np.intp)  # where lo is now, in 1/parts of width
        for r in range(rounds):
            mid = at + (parts >> (r + 1))
            at = np.where(tested[mid - 1, np.arange(n)], mid, at)
        lo = lo + width * (at / parts)
        width = width / parts
        done += rounds
    return np.where(relaxed[ei, ej], 0.0, lo + 0.5 * width)


#: Rounds of bisection per membership call in _depths (2**this - 1 points
#: per boundary pixel in one call).
_BISECTIONS_PER_CALL = 2


def _neighbour_count(mask):
    """How many of its 8 neighbours each pixel has in ``mask`` (uint8)."""
    p = np.pad(mask.view(np.uint8), 1)
    count = p[:-2, :-2] + p[:-2, 1:-1]
    for shifted in (p[:-2, 2:], p[1:-1, :-2], p[1:-1, 2:], p[2:, :-2], p[2:, 1:-1], p[2:, 2:]):
        count += shifted
    return count


_NEIGHBOURS = np.array([(di, dj) for di in (-1, 0, 1) for dj in (-1, 0, 1) if di or dj])


def _newly_enclosed(out, tried, rows, cols):
    """The untried pixels outside ``out``, next to the given ones, with at
    least PULL_ENCLOSED of their 8 neighbours in ``out``."""
    ny, nx = out.shape
    i = (rows[:, None] + _NEIGHBOURS[:, 0]).ravel()
    j = (cols[:, None] + _NEIGHBOURS[:, 1]).ravel()
    ok = (i >= 0) & (i < ny) & (j >= 0) & (j < nx)
    flat = np.unique(i[ok] * nx + j[ok])
    i, j = flat // nx, flat % nx
    keep = ~out[i, j] & ~tried[i, j]
    i, j = i[keep], j[keep]
    padded = np.pad(out, 1)
    count = sum(padded[i + 1 + di, j + 1 + dj].astype(np.uint8) for di, dj in _NEIGHBOURS)
    enclosed = count >= tol.PULL_ENCLOSED
    return i[enclosed], j[enclosed]


def minkowski_average(mask_a, mask_b, t):
    """t A + (1-t) B of two pixel sets on one grid; returns a bool mask.

    The sums ``t a + (1-t) b`` of pixel centres are formed exactly, on the
    lattice of 1/q pixel where t = k/q, by one FFT convolution, and every
    pixel that a sum rounds to is in. The weight is
    taken to the nearest multiple of 1/8 (subdivision weights are dyadic and
    exact); the cost grows with q squared.
    """
    if not mask_a.any() or not mask_b.any():
        return np.zeros_like(mask_a)
    q = tol.MINKOWSKI_DENOMINATOR
    k = int(round(t * q))
    g = np.gcd(k, q)
    k, q = k // g, q // g
    if k == q:
        return mask_a.copy()
    if k == 0:
        return mask_b.copy()
    box_a, box_b = _crop(mask_a), _crop(mask_b)
    # In index space the grid origin cancels: t a + (1-t) b has index
    # t i + (1-t) j, fine index k i + (q-k) j.
    fine_a = _spread(mask_a[box_a], k)
    fine_b = _spread(mask_b[box_b], q - k)
    from scipy.signal import fftconvolve  # on first use: scipy.signal takes longer to import than all else here

    sums = fftconvolve(fine_a, fine_b) > 0.5
    first = np.array([k * box_a[0].start + (q - k) * box_b[0].start,
                      k * box_a[1].start + (q - k) * box_b[1].start])
    # Pixel c holds the sums that round to it (fine indices within q/2 of
    # q c), ties half to even: a tie always rounded the same way would shift
    # repeated averages by half a pixel each time. (q is a power of two.)
    half = q // 2
    ny, nx = mask_a.shape
    pad = half + 1
    sums = np.pad(sums, pad)
    first = first - pad
    rows = _round_to_pixels(sums, q, first[0], ny, axis=0)
    return _round_to_pixels(rows, q, first[1], nx, axis=1)


def _round_to_pixels(fine, q, first, n, axis):
    """Along ``axis``: pixel c is set if a fine sample rounds to it, ties to even c."""
    closed = ndi.maximum_filter1d(fine, q + 1, axis=axis, mode="constant")
    open_ = ndi.maximum_filter1d(fine, q - 1, axis=axis, mode="constant") if q > 2 else fine
    c = np.arange(n)
    f = q * c - first
    ok = (f >= 0) & (f < fine.shape[axis])
    shape = list(fine.shape)
    shape[axis] = n
    out = np.zeros(shape, bool)
    take = lambda a, idx: np.take(a, idx, axis=axis)  # noqa: E731
    even, odd = ok & (c % 2 == 0), ok & (c % 2 == 1)
    index = [slice(None)] * 2
    index[axis] = even
    out[tuple(index)] = take(closed, f[even])
    index[axis] = odd
    out[tuple(index)] = take(open_, f[odd])
    return out


def _spread(mask, factor):
    """The pixels of ``mask`` placed every ``factor`` fine pixels (float32)."""
    fine = np.zeros(((mask.shape[0] - 1) * factor + 1, (mask.shape[1] - 1) * factor + 1), np.float32)
    fine[::factor, ::factor] = mask
    return fine


def directed_hausdorff(mask_a, mask_b, spacing):
    """sup over the pixel centres of A of the distance to B's pixel centres.

    0 when A is empty, infinity when only B is.
    """
    if not mask_a.any():
        return 0.0
    if not mask_b.any():
        return float("inf")
    box = _crop(mask_a, mask_b)
    a, b = mask_a[box], mask_b[box]
    # Only the pixels of A outside B are farther than 0. On a square grid,
    # where they are few and near B (two sections of one object), a search
    # around each finds the largest squared distance; else the transform.
    only = a & ~b
    count = int(np.count_nonzero(only))
    if count == 0:
        return 0.0
    if spacing[0] == spacing[1] and count <= only.size // tol.HAUSDORFF_SEARCH_SHARE:
        near = squared_distances_near(b, only, tol.HAUSDORFF_SEARCH_REACH)
        if near is not None:
            return float(from_squared(near.max(), spacing[0]))
    return float(distances(~b, spacing)[only].max())




def hausdorff(mask_a, mask_b, spacing):
    """Hausdorff distance between the pixel-centre sets (0 if both are empty)."""
    return max(directed_hausdorff(mask_a, mask_b, spacing), directed_hausdorff(mask_b, mask_a, spacing))
