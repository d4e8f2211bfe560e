"""Compact subsets of the real line: finite unions of closed intervals.

This is the exact 1D core. The metric average and its cancellation follow
Baier, Dyn and Farkhi, *The metric average of 1D compact sets* (§4 and §5):
every hole of ``A ⊕_t B`` is the child of one hole of ``A`` or of ``B`` (or
of a paired couple), so the result is computed hole by hole from a
classification of the holes, in time linear in the number of intervals.
Each step below is a vectorised pass over sorted arrays.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from . import _kernels
from ._tolerances import INTERVAL_RTOL, ROUNDING_RTOL
from .errors import InputError

if TYPE_CHECKING:
    from numpy.typing import ArrayLike, NDArray

__all__ = ["IntervalSet", "cancel"]


class IntervalSet:
    """A non-empty compact subset of the real line, a finite union of intervals.

    Parameters
    ----------
    intervals : sequence of (left, right) pairs, or (n, 2) array_like
        Closed intervals ``[left, right]`` in any order; ``left == right``
        is a point interval. Overlapping and touching intervals are merged.

    Raises
    ------
    ValueError
        If there is no interval, if an endpoint is NaN or infinite, or if
        ``left > right`` for some pair. The message names the bad pair.

    Notes
    -----
    The canonical form is sorted and merged: ``intervals[i, 1] <
    intervals[i + 1, 0]`` for every ``i``. The set is immutable.

    Examples
    --------
    >>> A = IntervalSet([(5, 6), (0, 1), (1, 2)])
    >>> A.intervals
    array([[0., 2.],
           [5., 6.]])
    >>> A.measure()
    3.0
    """

    __slots__ = ("_iv",)

    def __init__(self, intervals: ArrayLike | IntervalSet) -> None:
        if isinstance(intervals, IntervalSet):
            self._iv = intervals._iv
            return
        try:
            arr = np.array(intervals, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise InputError(f"IntervalSet: cannot read the intervals as numbers: {exc}") from None
        if arr.size == 0:
            raise InputError(
                "IntervalSet: no interval given; an IntervalSet is a non-empty compact set"
            )
        if arr.ndim != 2 or arr.shape[1] != 2:
            raise InputError(
                f"IntervalSet: expected a sequence of (left, right) pairs, got an array of shape {arr.shape}"
            )
        bad = ~np.isfinite(arr).all(axis=1)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise InputError(
                f"IntervalSet: interval {i} is ({float(arr[i, 0])!r}, {float(arr[i, 1])!r}): endpoints must be finite"
            )
        reversed_ = arr[:, 0] > arr[:, 1]
        if reversed_.any():
            i = int(np.flatnonzero(reversed_)[0])
            raise InputError(
                f"IntervalSet: interval {i} is ({float(arr[i, 0])!r}, {float(arr[i, 1])!r}): left > right"
            )
        order = np.argsort(arr[:, 0], kind="stable")
        self._iv = _merge_sorted(arr[order, 0], arr[order, 1])

    @classmethod
    def _from_sorted(cls, left, right):
        """Build from intervals already sorted by left end; merge, no checks."""
        obj = cls.__new__(cls)
        obj._iv = _merge_sorted(left, right)
        return obj

    @classmethod
    def _from_canonical(cls, iv):
        """Wrap an (n, 2) array that is already sorted and merged."""
        obj = cls.__new__(cls)
        obj._iv = iv
        return obj

    @property
    def intervals(self) -> NDArray[np.float64]:
        """intervals : (n, 2) float64, the sorted, merged intervals (read-only)."""
        return self._iv

    @property
    def left(self) -> NDArray[np.float64]:
        """left : (n,) float64, left endpoints of the intervals."""
        return self._iv[:, 0]

    @property
    def right(self) -> NDArray[np.float64]:
        """right : (n,) float64, right endpoints of the intervals."""
        return self._iv[:, 1]

    @property
    def bounds(self) -> tuple[float, float]:
        """bounds : (2,) tuple of float, ``(min, max)`` of the set."""
        return float(self._iv[0, 0]), float(self._iv[-1, 1])

    def __len__(self):
        return self._iv.shape[0]

    def __iter__(self):
        return (tuple(map(float, row)) for row in self._iv)

    def __repr__(self):
        # Shortest round-trip reprs: a repr that hides a near-tie is useless.
        body = ", ".join(f"[{float(a)!r}, {float(b)!r}]" for a, b in self._iv[:8])
        if len(self) > 8:
            body += f", ... ({len(self)} intervals)"
        return f"IntervalSet([{body}])"

    def __eq__(self, other):
        if not isinstance(other, IntervalSet):
            return NotImplemented
        return np.array_equal(self._iv, other._iv)

    def __hash__(self):
        return hash(self._iv.tobytes())

    def measure(self) -> float:
        """Lebesgue measure (total length).

        Returns
        -------
        float
        """
        return float(np.sum(self._iv[:, 1] - self._iv[:, 0]))

    def holes(self) -> NDArray[np.float64]:
        """The bounded holes: maximal open intervals between the intervals.

        Returns
        -------
        holes : (n - 1, 2) float64
            ``holes[k] = (right[k], left[k + 1])``, open intervals.
        """
        return np.column_stack([self._iv[:-1, 1], self._iv[1:, 0]])

    def convex_hull(self) -> IntervalSet:
        """The smallest interval containing the set.

        Returns
        -------
        IntervalSet
            One interval ``[min, max]``.
        """
        return IntervalSet._from_sorted(self._iv[:1, 0], self._iv[-1:, 1])

    def contains(self, x: ArrayLike) -> bool | NDArray[np.bool_]:
        """Whether points lie in the set (closed intervals: ends included).

        Parameters
        ----------
        x : float or array_like of float

        Returns
        -------
        bool or ndarray of bool, the shape of ``x``
        """
        x = np.asarray(x, dtype=np.float64)
        idx = np.searchsorted(self._iv[:, 0], x, side="right") - 1
        safe = np.clip(idx, 0, None)
        inside = (idx >= 0) & (x <= self._iv[safe, 1])
        return bool(inside) if inside.ndim == 0 else inside

    def distance(self, x: ArrayLike) -> float | NDArray[np.float64]:
        """Euclidean distance from points to the set.

        Parameters
        ----------
        x : float or array_like of float

        Returns
        -------
        float or ndarray of float64, the shape of ``x``
        """
        x = np.asarray(x, dtype=np.float64)
        d = _distance(self._iv, x)
        return float(d) if d.ndim == 0 else d

    def equals(self, other: IntervalSet, *, tol: float = 0.0) -> bool:
        """Equality up to an absolute tolerance.

        Two sets are equal within ``tol`` when, after closing the gaps not
        wider than ``tol`` in each, they have the same number of intervals
        and every endpoint differs by at most ``tol``. Hausdorff closeness
        alone would miss small holes; this comparison sees them.

        Parameters
        ----------
        other : IntervalSet
        tol : float, optional
            Absolute tolerance, ``>= 0``. ``tol=0`` is exact equality.

        Returns
        -------
        bool
        """
        if tol < 0 or not np.isfinite(tol):
            raise InputError(f"IntervalSet.equals: tol must be finite and >= 0, got {tol!r}")
        a = _close_gaps(self._iv, tol)
        b = _close_gaps(other._iv, tol)
        return a.shape == b.shape and bool(np.all(np.abs(a - b) <= tol))


def _merge_sorted(left, right):
    """Merge intervals sorted by left end into canonical (n, 2) form."""
    reach = np.maximum.accumulate(right)
    # A new interval starts where its left end is beyond everything so far;
    # touching intervals (left == reach) merge, as closed intervals must.
    starts = np.empty(left.shape[0], dtype=bool)
    starts[0] = True
    np.greater(left[1:], reach[:-1], out=starts[1:])
    first = np.flatnonzero(starts)
    last = np.append(first[1:] - 1, left.shape[0] - 1)
    iv = np.column_stack([left[first], reach[last]])
    iv.flags.writeable = False
    return iv


def _close_gaps(iv, tol):
    gaps = iv[1:, 0] - iv[:-1, 1]
    keep = np.concatenate([[True], gaps > tol])
    first = np.flatnonzero(keep)
    last = np.append(first[1:] - 1, iv.shape[0] - 1)
    return np.column_stack([iv[first, 0], iv[last, 1]])


def _locate(edges, queries, block=1 << 14):
    """``np.searchsorted(edges, queries, side="right")`` for sorted queries.

    A stable sort of two sorted runs is a single linear merge (timsort),
    where searchsorted pays a binary search, and cache misses, per query.
    Long inputs are merged block by block, each block of queries with the
    window of edges it falls in, so that the arrays stay in the cache.
    """
    n = queries.shape[0]
    if n <= block:
        merged = np.concatenate([edges, queries])
        order = np.argsort(merged, kind="stable")
        slots = np.flatnonzero(order >= edges.shape[0])
        return slots - np.arange(n)
    out = np.empty(n, dtype=np.intp)
    starts = np.arange(0, n, block)
    ends = np.minimum(starts + block, n)
    w0 = np.searchsorted(edges, queries[starts], side="left")
    w1 = np.searchsorted(edges, queries[ends - 1], side="right")
    for a, b, lo, hi in zip(starts, ends, w0, w1):
        out[a:b] = lo + _locate(edges[lo:hi], queries[a:b])
    return out


def _distance(iv, x, *, sorted_x=False):
    """Distance from points ``x`` to the union of intervals ``iv``."""
    if sorted_x:
        idx = _locate(iv[:, 0], x) - 1
    else:
        idx = np.searchsorted(iv[:, 0], x, side="right") - 1
    n = iv.shape[0]
    below = np.clip(idx, 0, n - 1)
    above = np.clip(idx + 1, 0, n - 1)
    d_right_of = np.where(idx >= 0, x - iv[below, 1], np.inf)
    d_left_of = np.where(idx + 1 < n, iv[above, 0] - x, np.inf)
    return np.maximum(np.minimum(d_right_of, d_left_of), 0.0)


def _directed_hausdorff(a, b):
    """sup over x in A of dist(x, B), for canonical interval arrays.

    dist(., B) is piecewise linear on A, so its maximum on an interval of A
    is at an end of that interval or at the centre of a hole of B inside it.
    """
    centres = 0.5 * (b[:-1, 1] + b[1:, 0])
    idx = _locate(a[:, 0], centres) - 1
    inside = (idx >= 0) & (centres <= a[np.clip(idx, 0, None), 1])
    worst = _distance(b, a.ravel(), sorted_x=True).max()
    if inside.any():
        worst = max(worst, _distance(b, centres[inside], sorted_x=True).max())
    return float(worst)


def _hausdorff(a, b):
    return max(_directed_hausdorff(a, b), _directed_hausdorff(b, a))


def _extended_holes(iv, x_min, x_max):
    """Holes of the set extended by the points x_min and x_max (paper eq. 3)."""
    lo = np.concatenate([[x_min], iv[:, 1]])
    hi = np.concatenate([iv[:, 0], [x_max]])
    return lo, hi


def _two_sum(a, b):
    """``a + b = s + e`` exactly (Knuth's TwoSum)."""
    s = a + b
    v = s - a
    return s, (a - (s - v)) + (b - v)


def _centre_minus(total, x):
    """``2 * (centre - x)`` to rounding, with its sign exact.

    ``total = (s, e)`` is the TwoSum of a hole's ends. Ties between a hole's
    centre and a point decide the type of a hole, so they must be decided
    exactly: where ``s`` is close to ``2x`` the difference ``s - 2x`` is exact
    (Sterbenz), so adding ``e`` cannot flip the sign.
    """
    s, e = total
    return (s - 2.0 * x) + e


def _classify(lo, hi, other, noise=0.0):
    """Classify holes (lo, hi) of one set against the other set's intervals.

    Implements Definition 5 of the paper, for all holes at once. ``other``
    is the extended (n + 2, 2) interval array of the other set. A centre
    within ``noise`` of the other set counts as in it.

    Returns
    -------
    kind : (h,) int8
        0 paired with a hole, 1 paired with a point, 2 left shadow,
        3 right shadow.
    j : (h,) intp
        Index of the hole of the other set that contains the centre
        (between extended intervals j and j + 1); unused for kind 1.
    """
    last = other.shape[0] - 1
    total = _two_sum(lo, hi)
    j = _locate(other[:, 0], 0.5 * total[0]) - 1
    # _locate saw rounded centres: step j until
    # other[j, 0] <= centre < other[j + 1, 0] holds exactly.
    while True:
        down = _centre_minus(total, other[j, 0]) < 0
        up = (j < last) & (_centre_minus(total, other[np.minimum(j + 1, last), 0]) >= 0)
        if not (down.any() or up.any()):
            break
        j = j - down + up
    in_other = _centre_minus(total, other[j, 1]) <= 2.0 * noise
    j = np.minimum(j, last - 1)
    if noise:
        in_other |= _centre_minus(total, other[j + 1, 0]) >= -2.0 * noise
    other_total = _two_sum(other[j, 1], other[j + 1, 0])
    kind = np.zeros(lo.shape, dtype=np.int8)
    kind[_centre_minus(other_total, hi) >= 0] = 2
    kind[_centre_minus(other_total, lo) <= 0] = 3
    kind[in_other] = 1
    return kind, j


def _classify_blocks(lo, hi, other, noise=0.0, block=1 << 14):
    """:func:`_classify` block by block, each against the window of the
    other set its centres fall in: the same linear work, but every pass
    runs over arrays that stay in the cache."""
    n = lo.shape[0]
    if n <= block:
        return _classify(lo, hi, other, noise)
    kind = np.empty(n, dtype=np.int8)
    j = np.empty(n, dtype=np.intp)
    edges = other[:, 0]
    starts = np.arange(0, n, block)
    ends = np.minimum(starts + block, n)
    first = np.searchsorted(edges, 0.5 * (lo[starts] + hi[starts]), side="right") - 3
    last = np.searchsorted(edges, 0.5 * (lo[ends - 1] + hi[ends - 1]), side="right") + 3
    for a, b, w0, w1 in zip(starts, ends, np.maximum(first, 0), np.minimum(last, other.shape[0])):
        k, jj = _classify(lo[a:b], hi[a:b], other[w0:w1], noise)
        kind[a:b] = k
        j[a:b] = jj + w0
    return kind, j


def _hole_anchor(kind, j, lo, hi, other):
    """The point of the other set a non-paired hole is pulled to (Prop. 6)."""
    centre = 0.5 * (lo + hi)
    anchor = np.where(kind == 2, other[j, 1], other[j + 1, 0])
    return np.where(kind == 1, centre, anchor)


def _extension(points):
    """x_min, x_max far enough out for the extension of the paper's eqs. (4)-(5)."""
    lo = float(np.min(points))
    hi = float(np.max(points))
    span = hi - lo
    return lo - 2.0 * span - 1.0 - abs(lo), hi + 2.0 * span + 1.0 + abs(hi)


def _metric_average(a, b, t):
    """A ⊕_t B for canonical interval arrays a, b and 0 < t < 1.

    The hole-classification algorithm of §4: each hole of A is paired with
    a hole of B, paired with a point of B, or a left/right shadow of a hole
    of B, and gives the child hole ``t*H_A + (1-t)*H_B`` or
    ``t*H_A + (1-t)*{p}``; symmetrically for B. C is the complement of the
    children. The children of A (and of B) are ordered like their parents,
    so the two lists are merged (a linear stable sort of two sorted runs).
    """
    s = 1.0 - t
    x_min, x_max = _extension(np.concatenate([a[[0, -1]].ravel(), b[[0, -1]].ravel()]))
    a_ext = np.concatenate([[[x_min, x_min]], a, [[x_max, x_max]]])
    b_ext = np.concatenate([[[x_min, x_min]], b, [[x_max, x_max]]])
    a_lo, a_hi = _extended_holes(a, x_min, x_max)
    b_lo, b_hi = _extended_holes(b, x_min, x_max)

    kind_a, j_a = _classify_blocks(a_lo, a_hi, b_ext)
    kind_b, j_b = _classify_blocks(b_lo, b_hi, a_ext)

    paired = kind_a == 0
    p_a = _hole_anchor(kind_a, j_a, a_lo, a_hi, b_ext)
    lo_a = np.where(paired, t * a_lo + s * b_ext[j_a, 1], t * a_lo + s * p_a)
    hi_a = np.where(paired, t * a_hi + s * b_ext[j_a + 1, 0], t * a_hi + s * p_a)

    single_b = kind_b != 0
    p_b = _hole_anchor(kind_b[single_b], j_b[single_b], b_lo[single_b], b_hi[single_b], a_ext)
    lo_b = s * b_lo[single_b] + t * p_b
    hi_b = s * b_hi[single_b] + t * p_b

    # Merge the two ordered child lists. The key is the centre, not the
    # left end: a narrow child may round to zero width and share its left
    # end with its neighbour, but disjoint holes keep their centres in order.
    lo_c = np.concatenate([lo_a, lo_b])
    hi_c = np.concatenate([hi_a, hi_b])
    order = np.argsort(lo_c + hi_c, kind="stable")
    return _complement_of_holes(lo_c[order], hi_c[order])


def _complement_of_holes(lo, hi):
    """The intervals between consecutive disjoint open holes (sorted by lo)."""
    left = hi[:-1]
    right = lo[1:]
    # Children are disjoint in exact arithmetic; a negative gap is rounding
    # and stands for a point of the set.
    crossed = left > right
    if crossed.any():
        mid = 0.5 * (left + right)
        left = np.where(crossed, mid, left)
        right = np.where(crossed, mid, right)
    return _merge_sorted(left, right)


def _cancel(c, b, t):
    """Recover A from C = A ⊕_t B, B and 0 < t < 1 (Theorem 11 of the paper)."""
    s = 1.0 - t
    # A's extreme points follow from C's and B's (the outer holes are paired).
    a_first = (c[0, 0] - s * b[0, 0]) / t
    a_last = (c[-1, 1] - s * b[-1, 1]) / t
    x_min, x_max = _extension(np.array([c[0, 0], c[-1, 1], b[0, 0], b[-1, 1], a_first, a_last]))
    b_ext = np.concatenate([[[x_min, x_min]], b, [[x_max, x_max]]])
    c_lo, c_hi = _extended_holes(c, x_min, x_max)
    # Division by t magnifies rounding; below this width, holes and overlaps
    # of holes are rounding, not structure.
    noise = ROUNDING_RTOL * (abs(x_min) + abs(x_max)) / t
    # A hole of A paired with a point p of B has a child centred exactly on
    # p, often an end of B's intervals: rounding must not move it off.
    kind, j = _classify_blocks(c_lo, c_hi, b_ext, noise * t)
    p = _hole_anchor(kind, j, c_lo, c_hi, b_ext)
    paired = kind == 0
    p_lo = np.where(paired, b_ext[j, 1], p)
    p_hi = np.where(paired, b_ext[j + 1, 0], p)
    a_lo = (c_lo - s * p_lo) / t
    a_hi = (c_hi - s * p_hi) / t
    if kind[0] != 0 or kind[-1] != 0:
        return None
    # The outer holes reach the extension points exactly, whatever rounding says.
    a_lo[0], a_hi[-1] = x_min, x_max
    # Hypothetic holes are subsets of A's holes; the complement of their
    # union is A. Open intervals that only touch leave their common point.
    keep = a_hi - a_lo > noise
    a_lo, a_hi = a_lo[keep], a_hi[keep]
    order = np.argsort(a_lo, kind="stable")
    a_lo, a_hi = a_lo[order], a_hi[order]
    reach = np.maximum.accumulate(a_hi)
    starts = np.concatenate([[True], a_lo[1:] >= reach[:-1] - noise])
    first = np.flatnonzero(starts)
    last = np.append(first[1:] - 1, a_lo.shape[0] - 1)
    hole_lo, hole_hi = a_lo[first], reach[last]
    if hole_lo.shape[0] < 2 or hole_lo[0] != x_min or hole_hi[-1] != x_max:
        return None
    return _complement_of_holes(hole_lo, hole_hi)


def _minkowski_average(a, b, t, *, chunk=1 << 20):
    """t*A + (1-t)*B: the union of all pairwise interval combinations."""
    s = 1.0 - t
    pieces = []
    rows = max(1, chunk // max(1, b.shape[0]))
    for start in range(0, a.shape[0], rows):
        block = a[start:start + rows]
        lo = (t * block[:, :1] + s * b[None, :, 0]).ravel()
        hi = (t * block[:, 1:] + s * b[None, :, 1]).ravel()
        pieces.append(np.column_stack([lo, hi]))
        if len(pieces) > 1:
            merged = np.concatenate(pieces)
            order = np.argsort(merged[:, 0], kind="stable")
            pieces = [_merge_sorted(merged[order, 0], merged[order, 1]).copy()]
    merged = np.concatenate(pieces)
    order = np.argsort(merged[:, 0], kind="stable")
    return _merge_sorted(merged[order, 0], merged[order, 1])


def cancel(C: IntervalSet, B: IntervalSet, t: float) -> IntervalSet:
    """Recover A from ``C = A ⊕_t B``, B and the weight t (the cancellation law).

    Implements the cancellation algorithm of Baier, Dyn and Farkhi (§5,
    Theorem 11): every hole of C is classified against B, pulled back to a
    hypothetic hole of A, and A is the complement of the hypothetic holes.
    Linear in the number of intervals.

    Parameters
    ----------
    C : IntervalSet
        The metric average.
    B : IntervalSet
        The known operand.
    t : float
        The weight of the unknown operand, ``0 < t < 1``.

    Returns
    -------
    A : IntervalSet
        The unique set with ``metric_average(A, B, t) == C``.

    Raises
    ------
    ValueError
        If ``t`` is not in the open interval (0, 1), or if C cannot be the
        metric average of B with any set at weight t.

    Notes
    -----
    The answer is checked against two identities every metric average
    satisfies: ``min C = t min A + (1-t) min B`` (likewise for max) and
    ``μ(C) = t μ(A) + (1-t) μ(B)``. A full recomputation of ``A ⊕_t B``
    would be no stricter test: where a hole centre of A ties with a point
    of B, rounding decides whether C has one isolated point more or less,
    and both answers are right to rounding.

    Examples
    --------
    >>> from reconstruct import metric_average
    >>> A, B = IntervalSet([(0, 1), (5, 6)]), IntervalSet([(1, 4)])
    >>> cancel(metric_average(A, B, 0.5), B, 0.5)
    IntervalSet([[0.0, 1.0], [5.0, 6.0]])
    """
    if not isinstance(C, IntervalSet) or not isinstance(B, IntervalSet):
        raise TypeError(
            f"cancel: C and B must be IntervalSets, got {type(C).__name__} and {type(B).__name__}"
        )
    t = _check_open_weight(t)
    iv = _cancel(C._iv, B._iv, t)
    if iv is not None:
        c, b = C._iv, B._iv
        scale = max(np.abs(c).max(), np.abs(b).max(), np.abs(iv).max(), 1.0)
        tol = INTERVAL_RTOL * scale * (c.shape[0] + b.shape[0] + iv.shape[0])
        s = 1.0 - t
        ends = np.array([c[0, 0], c[-1, 1]]) - (t * iv[[0, -1], [0, 1]] + s * b[[0, -1], [0, 1]])
        A = IntervalSet._from_canonical(iv)
        measure = C.measure() - (t * A.measure() + s * B.measure())
        if np.all(np.abs(ends) <= tol) and abs(measure) <= tol:
            return A
    raise InputError(f"cancel: C is not the metric average of B with any set at weight t={t!r}")


def _check_open_weight(t):
    try:
        t = float(t)
    except (TypeError, ValueError):
        raise InputError(f"weight t must be a number, got {t!r}") from None
    if not 0.0 < t < 1.0:
        raise InputError(f"weight t must lie in the open interval (0, 1), got {t!r}")
    return t


# --- kernels: what reconstruct.average dispatches to for IntervalSets ------------


def _on_intervals(kernel):
    def run(A, B, *args):
        return IntervalSet._from_canonical(kernel(A._iv, B._iv, *args))
    return run


_kernels.metric.register(IntervalSet, _on_intervals(_metric_average))
_kernels.minkowski.register(IntervalSet, _on_intervals(_minkowski_average))
_kernels.hausdorff.register(IntervalSet, lambda A, B: _hausdorff(A._iv, B._iv))
_kernels.directed.register(IntervalSet, lambda A, B: _directed_hausdorff(A._iv, B._iv))
