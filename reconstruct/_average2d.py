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
  fraction of a pixel, while a genuine hole fails them by much more.

Limits: features thinner than about 2 sigma (3 pixels) are smoothed away
by the boundary model, so holes or slivers of a pixel or two are not
averaged faithfully; thin wedges of the Voronoi regions at sharp concave
corners can be lost or widened by a few pixels.
"""

import numpy as np
from scipy import ndimage as ndi
from scipy import signal, special

from . import _tolerances as tol
from .errors import EmptySetError

_CROSS = ndi.generate_binary_structure(2, 1)
_RING = np.array([[1, 1, 1], [1, 0, 1], [1, 1, 1]], dtype=np.uint8)


def _crop(*masks):
    """The smallest box (plus a pixel) holding every set: the metric average
    lies in co(A ∪ B), and a feature transform on a box that holds every
    feature pixel is exact inside the box. None if all sets are empty."""
    both = np.logical_or.reduce(masks)
    rows = np.flatnonzero(both.any(axis=1))
    if rows.size == 0:
        return None
    cols = np.flatnonzero(both.any(axis=0))
    ny, nx = both.shape
    return (slice(max(rows[0] - 1, 0), min(rows[-1] + 2, ny)),
            slice(max(cols[0] - 1, 0), min(cols[-1] + 2, nx)))


def _gaussian(field, pixels, spacing):
    """Gaussian of ``pixels`` (in units of the larger spacing), zero outside."""
    sigma = [pixels * max(spacing) / s for s in spacing]
    return ndi.gaussian_filter(field, sigma, mode="constant", truncate=3.0)


class _Boundary:
    """The boundary model of one set (see the module notes)."""

    def __init__(self, mask, spacing):
        self.spacing = spacing
        self.shape = mask.shape
        self.distance, self.index = ndi.distance_transform_edt(~mask, sampling=spacing, return_indices=True)
        level = mask.astype(np.float32)
        smooth = _gaussian(level, tol.PULL_SMOOTHING, spacing)
        wide = _gaussian(level, tol.PULL_NORMAL_SMOOTHING, spacing)
        # Membership is read at a finer scale, which keeps corners (a
        # repeated average would round them off at the scale of its
        # smoothing). Zero border: lookups outside the box read empty space.
        self.member = np.pad(_gaussian(level, tol.PULL_MEMBER_SMOOTHING, spacing), 1)

        # Only centres with a 4-neighbour outside can be nearest to a point
        # outside the set.
        ei, ej = np.nonzero(mask & ~ndi.binary_erosion(mask, _CROSS, border_value=0))
        ny_, nx_ = mask.shape
        up, down = np.maximum(ei - 1, 0), np.minimum(ei + 1, ny_ - 1)
        left, right = np.maximum(ej - 1, 0), np.minimum(ej + 1, nx_ - 1)
        dy, dx = spacing
        gy = (wide[down, ej] - wide[up, ej]) / (2 * dy)
        gx = (wide[ei, right] - wide[ei, left]) / (2 * dx)
        gyy = (wide[down, ej] - 2 * wide[ei, ej] + wide[up, ej]) / dy**2
        gxx = (wide[ei, right] - 2 * wide[ei, ej] + wide[ei, left]) / dx**2
        gxy = (wide[down, right] - wide[down, left] - wide[up, right] + wide[up, left]) / (4 * dy * dx)
        slope = np.maximum(np.hypot(gy, gx), 1e-12)
        ny, nx = -gy / slope, -gx / slope
        # Curvature of the level line, positive where the set is convex.
        curvature = -(gxx * gy**2 - 2 * gx * gy * gxy + gyy * gx**2) / slope**3
        step = np.maximum(np.abs(ny) * dy, np.abs(nx) * dx)
        u = np.clip(smooth[ei, ej].astype(np.float64), 1e-6, 1 - 1e-6)
        sigma = tol.PULL_SMOOTHING * max(spacing)
        depth = np.clip(sigma * special.ndtri(u), 0.0, step)

        self.normal_y = np.zeros(mask.shape, np.float32)
        self.normal_x = np.zeros(mask.shape, np.float32)
        self.depth = np.zeros(mask.shape, np.float32)
        self.corner = np.zeros(mask.shape, bool)
        self.normal_y[ei, ej] = ny
        self.normal_x[ei, ej] = nx
        self.depth[ei, ej] = depth
        self.corner[ei, ej] = curvature * max(spacing) >= tol.PULL_CORNER_CURVATURE

    def inside(self, pi, pj, level=0.5):
        """Whether points (fractional indices) are inside the smoothed set."""
        ny, nx = self.shape
        i0 = np.clip(np.floor(pi).astype(np.intp) + 1, 0, ny)
        j0 = np.clip(np.floor(pj).astype(np.intp) + 1, 0, nx)
        fi = np.clip(pi + 1 - i0, 0, 1).astype(np.float32)
        fj = np.clip(pj + 1 - j0, 0, 1).astype(np.float32)
        s = self.member
        top = s[i0, j0] * (1 - fj) + s[i0, j0 + 1] * fj
        bottom = s[i0 + 1, j0] * (1 - fj) + s[i0 + 1, j0 + 1] * fj
        return top * (1 - fi) + bottom * fi >= level

    def foot(self, pi, pj):
        """For points (fractional indices): the distance to the boundary, the
        unit direction from the boundary to them, and the boundary point in
        front of their nearest boundary centre: ``(gap, (ny, nx), (fi, fj))``.

        Points whose pixel is inside the set get a gap of at most zero.
        """
        dy, dx = self.spacing
        ri = np.clip(np.rint(pi).astype(np.intp), 0, self.shape[0] - 1)
        rj = np.clip(np.rint(pj).astype(np.intp), 0, self.shape[1] - 1)
        bi = self.index[0][ri, rj]
        bj = self.index[1][ri, rj]
        ny = self.normal_y[bi, bj]
        nx = self.normal_x[bi, bj]
        depth = self.depth[bi, bj]
        fi = bi + depth * ny / dy
        fj = bj + depth * nx / dx
        uy = (pi - fi) * dy
        ux = (pj - fj) * dx
        along = uy * ny + ux * nx
        length = np.hypot(uy, ux)
        corner = self.corner[bi, bj] & (length >= tol.PULL_CORNER_MIN_DISTANCE * max(dy, dx))
        safe = np.where(corner, length, 1.0)
        gap = np.where(corner, length, along)
        ny = np.where(corner, uy / safe, ny)
        nx = np.where(corner, ux / safe, nx)
        inside = (bi == ri) & (bj == rj)
        return np.where(inside, np.minimum(gap, 0.0), gap), (ny, nx), (fi, fj)

    def distance_to(self, pi, pj, fi, fj):
        """Physical distance between points given in fractional indices."""
        dy, dx = self.spacing
        return np.hypot((pi - fi) * dy, (pj - fj) * dx)


def _pulled_part(source, target, t, candidates, *, relax=1.0):
    """Which candidate pixels c lie in {t a + (1-t) Π_target(a) : a ∈ source}.

    ``source`` and ``target`` are :class:`_Boundary` models; ``relax``
    multiplies every tolerance. Returns a bool array over the candidates.
    """
    dy, dx = target.spacing
    ci, cj = candidates
    gap, (ny, nx), (fi, fj) = target.foot(ci, cj)
    gap = np.maximum(gap, 0.0)
    step = gap * (1.0 / t - 1.0)  # a = f + (c - f) / t: a is step beyond c
    ai = ci + step * ny / dy
    aj = cj + step * nx / dx
    level = 0.5 - tol.PULL_MEMBERSHIP * (relax - 1.0)
    inside = source.inside(ai, aj, level)
    k = np.flatnonzero(~inside)
    look = relax * (tol.PULL_SEAM / t + tol.PULL_NEAREST_RELATIVE * step[k] / max(dy, dx))
    inside[k] = source.inside(ai[k] + look * ny[k], aj[k] + look * nx[k], level)
    k = np.flatnonzero(inside)
    ai, aj = ai[k], aj[k]
    _, _, (gi, gj) = target.foot(ai, aj)
    own = target.distance_to(ai, aj, gi, gj)
    via_f = target.distance_to(ai, aj, fi[k], fj[k])
    slack = relax * (tol.PULL_NEAREST * max(dy, dx) + tol.PULL_NEAREST_RELATIVE * step[k])
    inside[k] = own >= via_f - slack
    return inside


def metric_average(mask_a, mask_b, t, spacing):
    """The metric average of two non-empty pixel sets; returns a bool mask."""
    if not mask_a.any() or not mask_b.any():
        raise EmptySetError("metric_average: a metric average with an empty section is not defined")
    if np.array_equal(mask_a, mask_b):
        return mask_a.copy()
    box = _crop(mask_a, mask_b)
    a, b = mask_a[box], mask_b[box]
    model_a = _Boundary(a, spacing)
    model_b = _Boundary(b, spacing)

    def pulled(cand, relax=1.0):
        in_a, in_b = a[cand], b[cand]
        hit = in_a & in_b
        k = np.flatnonzero(~in_b)
        hit[k] = _pulled_part(model_a, model_b, t, (cand[0][k], cand[1][k]), relax=relax)
        k = np.flatnonzero(~in_a & ~hit)
        hit[k] = _pulled_part(model_b, model_a, 1.0 - t, (cand[0][k], cand[1][k]), relax=relax)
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
    out[cand] = pulled(cand)

    tried = np.zeros_like(out)
    for _ in range(tol.PULL_RETRIES):
        enclosed = ~out & ~tried & (ndi.convolve(out.view(np.uint8), _RING, mode="constant") >= tol.PULL_ENCLOSED)
        if not enclosed.any():
            break
        cand = np.nonzero(enclosed)
        tried[cand] = True
        out[cand] = pulled(cand, relax=tol.PULL_RELAX)

    result = np.zeros_like(mask_a)
    result[box] = out
    return result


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
    sums = signal.fftconvolve(fine_a, fine_b) > 0.5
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
    dist = ndi.distance_transform_edt(~mask_b[box], sampling=spacing)
    return float(dist[mask_a[box]].max())


def hausdorff(mask_a, mask_b, spacing):
    """Hausdorff distance between the pixel-centre sets (0 if both are empty)."""
    return max(directed_hausdorff(mask_a, mask_b, spacing), directed_hausdorff(mask_b, mask_a, spacing))
