"""Which part of one section continues in the next, and the averages that
follow it.

The metric average pairs every point of A with its nearest point of B, so
a part of A with no counterpart in B is dragged towards whatever lies
nearest. Here the connected parts of the two pixel sets are linked first
(``docs/correspondence.md`` gives the rule with pictures):

* parts that overlap are linked;
* a part that overlaps nothing on the other side is linked to the nearest
  part there that overlaps nothing either (the sections of a thin tilted
  tube), when the gap between them is at most ``link_distance`` times its
  own equivalent radius (sqrt(area / pi)); otherwise it ends (or starts)
  between the two sections;
* specks, parts below what the grid resolves as a body (``SPECK_PIXELS``),
  join the group of the nearest part that is not one, so they go where
  the plain metric average takes them.

The linked parts form groups (the connected components of the links), so
one to one, merges and splits are all groups. Each group is averaged on its
own by the metric average, so a part never moves towards another group. A
part that the links continue in several parts of the other section (a
merge, or a split) is the union of overlapping bodies, one for each of
those parts: body j holds the pixels of the part within e_j of part j,
where e_j is the farthest that a pixel of the part's share of part j (the
pixels nearer to it than to the others) lies from it. Each body is averaged
with its own part and the results are joined, so the bodies meet until
they have shrunk apart: the saddle lies between the sections, where the
bodies' averages part, and not next to the joined section, where the
plain average of the whole group cracks the part along its shares. A
one-to-one group whose parts overlap little is averaged after translating
both onto their weighted position (their centroids'), so that a pure
translation is reproduced and a thin tilted tube stays round. A part with
no counterpart closes inside its own footprint: towards its skeleton, which
it reaches at weight 1/2 (a point for a disc, a line for an elongated
part), after which it is gone; a part that is its own skeleton is gone at
weight 1/2.

When the two sets form one group that needs no alignment (the common case:
one body that continues), the plain metric average of the whole sets runs,
exactly as without links.
"""

from typing import NamedTuple

import numpy as np
from scipy import ndimage as ndi

from . import _average2d
from ._distance import compiled, distances
from ._label import label as components
from ._tolerances import (
    MOTION_ELONGATION,
    MOTION_GAIN,
    MOTION_PIXELS,
    SPECK_PIXELS,
)

#: The default of every ``link_distance`` option: a part that overlaps
#: nothing in the next section continues in the nearest part there when
#: the gap is at most this many times its equivalent radius.
LINK_DISTANCE = 1.5


class Parts(NamedTuple):
    """The connected parts of a pixel set, labelled on its bounding box."""

    label: np.ndarray  #: (h, w) int32 on the box, 0 outside, k for part k (1-based)
    box: tuple  #: (row, col) of the box's first pixel in the grid
    shape: tuple  #: the grid's shape
    count: int
    area: np.ndarray  #: (count,) pixels of each part
    centroid: np.ndarray  #: (count, 2) float, row and column of each part's centroid in the grid
    extent: np.ndarray  #: (count, 4) int, each part's first and last row and column in the grid

    def mask(self, parts):
        """The bool mask (on the grid) of the parts numbered ``parts`` (0-based)."""
        out = np.zeros(self.shape, bool)
        h, w = self.label.shape
        parts = np.asarray(parts) + 1
        # One part, as most callers ask: a comparison, where isin would first look up every label.
        inside = self.label == parts[0] if parts.size == 1 else np.isin(self.label, parts)
        out[self.box[0]:self.box[0] + h, self.box[1]:self.box[1] + w] = inside
        return out


def parts_of(mask):
    """The :class:`Parts` of a bool mask."""
    rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    if rows.size == 0:
        return Parts(np.zeros((0, 0), np.int32), (0, 0), mask.shape, 0, np.zeros(0, np.int64), np.zeros((0, 2)),
                     np.zeros((0, 4), np.int64))
    r0, c0 = int(rows[0]), int(cols[0])
    label, count = components(mask[r0:rows[-1] + 1, c0:cols[-1] + 1], diagonal=False)
    area, sums, extent = _part_sums(label, count)
    return Parts(label, (r0, c0), mask.shape, int(count), area, sums / area[:, None] + [r0, c0],
                 extent + [r0, r0, c0, c0])


@compiled("Tuple((int64[::1], float64[:, ::1], int64[:, ::1]))(int32[:, ::1], int64)")
def _part_sums(label, count):
    # The pixels, the sums of their row and column, and their first and
    # last row and column per part, in one pass; the sums are of integers,
    # exact in float64, so in any order they are the ones numpy's bincount
    # gives.
    area = np.zeros(count, np.int64)
    sums = np.zeros((count, 2))
    extent = np.empty((count, 4), np.int64)
    extent[:, 0] = extent[:, 2] = label.shape[0] + label.shape[1]
    extent[:, 1] = extent[:, 3] = -1
    for i in range(label.shape[0]):
        for j in range(label.shape[1]):
            k = label[i, j] - 1
            if k >= 0:
                area[k] += 1
                sums[k, 0] += i
                sums[k, 1] += j
                extent[k, 0] = min(extent[k, 0], i)
                extent[k, 1] = max(extent[k, 1], i)
                extent[k, 2] = min(extent[k, 2], j)
                extent[k, 3] = max(extent[k, 3], j)
    return area, sums, extent


def _common(pa, pb):
    """The labels of both sets on the intersection of their boxes (None if it is empty)."""
    (ra, ca), (rb, cb) = pa.box, pb.box
    r0, c0 = max(ra, rb), max(ca, cb)
    r1 = min(ra + pa.label.shape[0], rb + pb.label.shape[0])
    c1 = min(ca + pa.label.shape[1], cb + pb.label.shape[1])
    if r1 <= r0 or c1 <= c0:
        return None
    return pa.label[r0 - ra:r1 - ra, c0 - ca:c1 - ca], pb.label[r0 - rb:r1 - rb, c0 - cb:c1 - cb]


def groups(pa, pb, spacing, link_distance):
    """The groups of linked parts of two sets: a list of ``(parts of A,
    parts of B)`` (0-based part numbers; one side may be empty)."""
    links = _all_links(pa, pb, spacing, link_distance)
    if pa.count == pb.count == 1 and links:
        return [([0], [0])]
    # The link graph's nodes: A's parts 0..na-1, then B's na..na+nb-1.
    na, nb = pa.count, pb.count
    graph = UnionFind(na + nb)
    for i, j in sorted(links):
        graph.join(i, na + j)
    for k, other in _speck_groups(pa, pb, [graph.root(k) for k in range(na + nb)]):
        graph.join(k, other)
    out = {}
    for k in range(na + nb):
        side = out.setdefault(graph.root(k), ([], []))
        (side[0] if k < na else side[1]).append(k if k < na else k - na)
    return sorted(out.values(), key=lambda g: (min(g[0], default=na), min(g[1], default=nb)))


def _all_links(pa, pb, spacing, link_distance):
    """Every link ``(part of A, part of B)``: overlaps, then near parts."""
    links = overlap_links(pa, pb)
    linked_a = {i for i, _ in links}
    linked_b = {j for _, j in links}
    if len(linked_a) < pa.count:
        links |= _near_links(pa, pb, linked_a, linked_b, spacing, link_distance)
    if len(linked_b) < pb.count:
        links |= {(i, j) for j, i in _near_links(pb, pa, linked_b, linked_a, spacing, link_distance)}
    return links


class UnionFind:
    """Connected components of a graph on nodes 0..n-1, edge by edge."""

    def __init__(self, n):
        self.parent = list(range(n))

    def root(self, k):
        parent = self.parent
        while parent[k] != k:
            parent[k] = parent[parent[k]]
            k = parent[k]
        return k

    def join(self, a, b):
        self.parent[self.root(a)] = self.root(b)


def _speck_groups(pa, pb, roots):
    """Groups of specks only (every part under ``SPECK_PIXELS``), each with
    the part (of either set, not a speck) whose bounding box is nearest to
    it: specks are below what the grid resolves as a body, and go where
    the plain metric average takes them. Pairs ``(part, part to join)`` in
    the numbering of the link graph (A's parts, then B's)."""
    area = np.concatenate([pa.area, pb.area])
    big = np.flatnonzero(area >= SPECK_PIXELS)
    if len(big) in (0, len(area)):
        return []
    roots = np.asarray(roots)
    specks_only = [r for r in np.unique(roots) if not np.any(area[roots == r] >= SPECK_PIXELS)]
    centre = np.concatenate([pa.centroid, pb.centroid])
    boxes = [_part_box(pa, k) if k < pa.count else _part_box(pb, k - pa.count) for k in big] if specks_only else []
    out = []
    for r in specks_only:
        k = int(np.flatnonzero(roots == r)[0])
        gaps = [np.hypot(*np.maximum(0.0, np.maximum(low - centre[k], centre[k] - high))) for low, high in boxes]
        out.append((k, int(big[int(np.argmin(gaps))])))
    return out


def _part_box(parts, i):
    """``(low, high)`` corners (row, column) of part ``i``'s pixels in the grid."""
    first_row, last_row, first_col, last_col = parts.extent[i]
    return np.array([first_row, first_col]), np.array([last_row, last_col])


def overlap_links(pa, pb):
    """The links ``(part of A, part of B)`` of the parts that overlap."""
    common = _common(pa, pb)
    if common is None:
        return set()
    la, lb = common
    return {(a - 1, b - 1) for a, b in label_pairs(la, lb, np.arange(pa.count + 1), np.arange(pb.count + 1))}


def label_pairs(la, lb, ia, ib):
    """The distinct pairs ``(ia[a], ib[b])``, sorted, of the pixels where
    both labels, ``a`` of ``la`` and ``b`` of ``lb`` (int arrays of one
    shape), are positive, and one of the two numbers is: ``ia`` and ``ib``
    are int arrays indexed by label (``np.arange``: the labels themselves)."""
    base = int(ib.max(initial=0)) + 1
    codes = _pair_codes(np.require(la, np.int32), np.require(lb, np.int32), np.require(ia, np.int64, "C"),
                        np.require(ib, np.int64, "C"), base)
    return [(int(c // base), int(c % base)) for c in codes]


@compiled("int64[::1](int32[:, :], int32[:, :], int64[::1], int64[::1], int64)")
def _pair_codes(la, lb, ia, ib, base):
    # One pass and a set: no mask, gather or sort of the pixels. Along a
    # row the same pair repeats, so only a change of pair meets the set.
    seen = set()
    last = -1
    for i in range(la.shape[0]):
        for j in range(la.shape[1]):
            if la[i, j] > 0 and lb[i, j] > 0:
                a, b = ia[la[i, j]], ib[lb[i, j]]
                if (a > 0 or b > 0) and a * base + b != last:
                    last = a * base + b
                    seen.add(last)
    out = np.empty(len(seen), np.int64)
    for k, code in enumerate(seen):
        out[k] = code
    out.sort()
    return out


def _near_links(pa, pb, linked_a, linked_b, spacing, link_distance):
    """Links of the parts of A that overlap nothing in B to the nearest
    part of B that overlaps nothing in A either, where the gap is at most
    ``link_distance`` times the part's equivalent radius."""
    free = [i for i in range(pa.count) if i not in linked_a and pa.area[i] >= SPECK_PIXELS]
    lonely = [j + 1 for j in range(pb.count) if j not in linked_b]
    if not free or not lonely:
        return set()
    label_b = np.zeros(pb.shape, np.int32)
    h, w = pb.label.shape
    label_b[pb.box[0]:pb.box[0] + h, pb.box[1]:pb.box[1] + w] = pb.label
    distance, (ri, rj) = ndi.distance_transform_edt(~np.isin(label_b, lonely), sampling=spacing, return_indices=True)
    out = set()
    for i in free:
        k = np.argmin(np.where(pa.mask([i]), distance, np.inf))
        gap = float(distance.flat[k]) - max(spacing)  # between pixel edges, not centres
        radius = float(np.sqrt(pa.area[i] * spacing[0] * spacing[1] / np.pi))
        if gap <= link_distance * radius:
            out.add((i, int(label_b[ri.flat[k], rj.flat[k]]) - 1))
    return out


def needs_links(pa, pb, found, spacing):
    """Whether the groups ``found`` differ from one group of the whole
    sets that the plain metric average handles as it is."""
    if len(found) != 1:
        return True
    ga, gb = found[0]
    if not is_one_to_one(pa, pb, ga, gb):
        return True
    if len(ga) == 1 and len(gb) == 1 and is_aligned(pa, pb, ga[0], gb[0], spacing):
        return True
    return holes_branch(*_on_one_box(pa, pb))


def _on_one_box(pa, pb):
    """Both sets' masks on the box that holds them both."""
    (ra, ca), (rb, cb) = pa.box, pb.box
    r0, c0 = min(ra, rb), min(ca, cb)
    r1 = max(ra + pa.label.shape[0], rb + pb.label.shape[0])
    c1 = max(ca + pa.label.shape[1], cb + pb.label.shape[1])
    out = []
    for p, (r, c) in ((pa, pa.box), (pb, pb.box)):
        m = np.zeros((r1 - r0, c1 - c0), bool)
        m[r - r0:r - r0 + p.label.shape[0], c - c0:c - c0 + p.label.shape[1]] = p.label > 0
        out.append(m)
    return out


def is_one_to_one(pa, pb, ga, gb):
    """Whether a group is one part to one part, specks aside (anything else
    with parts on both sides is a split, a merge or both)."""
    return (sum(pa.area[i] >= SPECK_PIXELS for i in ga) <= 1 and sum(pb.area[j] >= SPECK_PIXELS for j in gb) <= 1
            and bool(ga) and bool(gb))


def blended(a, b, t, spacing):
    """The signed-distance blend of two masks at weight ``t`` (``a``'s):
    the pixels where ``t d_a + (1 - t) d_b <= 0``, ``d`` the signed distance
    of a mask (negative inside), as the baseline of
    :mod:`reconstruct.shape_based` has it. Within ``a | b``, whatever the
    weight, so the blend is worked out on their box with a margin."""
    both = a | b
    rows, cols = np.flatnonzero(both.any(axis=1)), np.flatnonzero(both.any(axis=0))
    out = np.zeros_like(a)
    if not rows.size:
        return out
    box = (slice(max(rows[0] - 1, 0), rows[-1] + 2), slice(max(cols[0] - 1, 0), cols[-1] + 2))
    da, db = _signed(a[box], spacing), _signed(b[box], spacing)
    out[box] = t * da + (1.0 - t) * db <= 0
    return out


def _signed(mask, spacing):
    """A mask's signed distance on its box (negative inside: minus the
    distance to the nearest centre outside; positive outside: the distance
    to the nearest centre inside)."""
    if not mask.any():
        return np.full(mask.shape, np.inf)
    if mask.all():
        return np.full(mask.shape, -np.inf)
    # As the signed-distance scheme computes it (reconstruct.volume), so a
    # group cut to the blend is that scheme's blend.
    return distances(~mask, spacing) - distances(mask, spacing)


class Branch(NamedTuple):
    """A merge or a split: part ``whole`` of one set continues in parts
    ``parts`` of the other (0-based part numbers); ``specks`` are that
    side's specks, which take no body."""

    whole: int
    parts: list
    specks: list
    in_a: bool  #: whether ``whole`` is a part of A

    def masks(self, pa, pb):
        """``(whole, [part masks], specks mask or None)``."""
        p_one, p_many = (pa, pb) if self.in_a else (pb, pa)
        return (p_one.mask([self.whole]), [p_many.mask([j]) for j in self.parts],
                p_many.mask(self.specks) if self.specks else None)


def branches(pa, pb, ga, gb):
    """The :class:`Branch` of a group that is a merge or a split (one part,
    not a speck, on one side; two or more that are not specks on the
    other); None for any other group."""
    for one, many, p_one, p_many, in_a in ((ga, gb, pa, pb, True), (gb, ga, pb, pa, False)):
        big = [j for j in many if p_many.area[j] >= SPECK_PIXELS]
        if len(one) == 1 and len(big) >= 2 and p_one.area[one[0]] >= SPECK_PIXELS:
            return Branch(one[0], big, [j for j in many if p_many.area[j] < SPECK_PIXELS], in_a)
    return None


def _owners(parts, shape, spacing):
    """The (1-based) number of the part nearest to every pixel."""
    label = np.zeros(shape, np.int32)
    for n, part in enumerate(parts):
        label[part] = n + 1
    _, (ri, rj) = ndi.distance_transform_edt(label == 0, sampling=spacing, return_indices=True)
    return label[ri, rj]


def bodies(whole, parts, spacing):
    """The overlapping bodies of a part ``whole`` that continues in several
    ``parts`` of the other section (see the module notes): one bool mask
    per part, each inside ``whole``, together covering it."""
    owner = _owners(parts, whole.shape, spacing)
    out = []
    for n, part in enumerate(parts):
        distance = ndi.distance_transform_edt(~part, sampling=spacing)
        share = whole & (owner == n + 1)
        out.append(whole & (distance <= distance[share].max()) if share.any() else share)
    return out


class Motion(NamedTuple):
    """The rigid motion that takes a part of A onto its part of B: about
    ``centre`` (A's centroid, physical (y, x)), a turn by ``angle``
    (radians) and then a shift by ``shift`` (physical (dy, dx))."""

    centre: np.ndarray
    angle: float
    shift: np.ndarray

    def at(self, u, points):
        """``points`` (n, 2) moved by the fraction ``u`` of the motion."""
        c, s = np.cos(u * self.angle), np.sin(u * self.angle)
        rel = points - self.centre
        return np.column_stack([c * rel[:, 0] + s * rel[:, 1], -s * rel[:, 0] + c * rel[:, 1]]) + self.centre \
            + u * self.shift

    def back(self, u, points):
        """The inverse of :meth:`at`."""
        c, s = np.cos(u * self.angle), np.sin(u * self.angle)
        rel = points - self.centre - u * self.shift
        return np.column_stack([c * rel[:, 0] - s * rel[:, 1], s * rel[:, 0] + c * rel[:, 1]]) + self.centre


def is_aligned(pa, pb, i, j, spacing):
    """Whether a one-to-one pair is averaged in its moving frame
    (:func:`motion_of` finds the motion)."""
    return motion_of(pa.mask([i]), pb.mask([j]), spacing) is not None


def motion_of(a, b, spacing):
    """The rigid motion of part ``a`` onto part ``b`` when it explains their
    difference: the shift of their centroids and, for a part elongated
    enough for its axis to be defined (``MOTION_ELONGATION``), the turn of
    its principal axis; the motion must move a point of the part by
    ``MOTION_PIXELS`` or more, and ``b`` moved back onto ``a`` by it must
    differ from ``a`` by at most ``MOTION_GAIN`` of what ``b`` differs in
    place. None where growth explains the change (the motion is small, or
    moving does not bring the two together)."""
    dy, dx = spacing
    ya, xa, cov_a = _moments(a, spacing)
    yb, xb, cov_b = _moments(b, spacing)
    shift = np.array([yb - ya, xb - xa])
    angle = 0.0
    wa, va = np.linalg.eigh(cov_a)
    wb, vb = np.linalg.eigh(cov_b)
    if wa[0] > 0 and wb[0] > 0 and min(wa[1] / wa[0], wb[1] / wb[0]) >= MOTION_ELONGATION:
        axis_a, axis_b = np.arctan2(va[0, 1], va[1, 1]), np.arctan2(vb[0, 1], vb[1, 1])
        angle = float((axis_b - axis_a + np.pi / 2) % np.pi - np.pi / 2)
    reach = np.sqrt(wa[1]) * 2.0  # about the part's half length
    pixel = min(dy, dx)
    if np.hypot(*shift) < MOTION_PIXELS * pixel and abs(angle) * reach < MOTION_PIXELS * pixel:
        return None
    motion = Motion(np.array([ya, xa]), angle, shift)
    back = _moved(b, spacing, lambda p: motion.at(1.0, p))  # b at a's pose: sampled where a's points go
    in_place = np.count_nonzero(a ^ b)
    if np.count_nonzero(a ^ back) > MOTION_GAIN * in_place:
        return None
    return motion


def _moments(mask, spacing):
    """Centroid (y, x) and covariance (2, 2) of a mask's pixels, physical."""
    rows, cols = np.nonzero(mask)
    y, x = rows * spacing[0], cols * spacing[1]
    cy, cx = y.mean(), x.mean()
    cov = np.cov(np.stack([y - cy, x - cx])) if rows.size > 1 else np.zeros((2, 2))
    return cy, cx, np.atleast_2d(cov)


def _moved(mask, spacing, source):
    """A mask sampled through a map of points: out(p) = mask's signed
    distance at ``source(p)`` (physical (y, x) points) is at most 0,
    interpolated bilinearly, on the whole grid's pixels near the mask's
    image."""
    rows, cols = np.nonzero(mask)
    out = np.zeros_like(mask)
    if not rows.size:
        return out
    dy, dx = spacing
    margin = 2
    r0, r1 = max(rows.min() - margin, 0), min(rows.max() + margin + 1, mask.shape[0])
    c0, c1 = max(cols.min() - margin, 0), min(cols.max() + margin + 1, mask.shape[1])
    sdf = _signed(mask[r0:r1, c0:c1], spacing)
    # the target pixels: where the mask's box goes, and a margin
    box = np.array([[r0, c0], [r0, c1], [r1, c0], [r1, c1]], float) * [dy, dx]
    inverse = _inverse_box(source, box, spacing, mask.shape, margin)
    if inverse is None:
        return out
    (t0, t1), (u0, u1) = inverse
    ty, tx = np.mgrid[t0:t1, u0:u1]
    points = np.column_stack([ty.ravel() * dy, tx.ravel() * dx])
    src = source(points)
    coords = np.stack([src[:, 0] / dy - r0, src[:, 1] / dx - c0])
    values = ndi.map_coordinates(sdf, coords, order=1, mode="constant", cval=np.inf)
    out[t0:t1, u0:u1] = (values <= 0).reshape(ty.shape)
    return out


def _inverse_box(source, box, spacing, shape, margin):
    """The grid rows and columns whose points ``source`` sends into the
    physical ``box`` corners' hull (found by sending the corners back
    through the map's inverse, estimated from the images of a few points),
    or None off the grid."""
    dy, dx = spacing
    # source is rigid: its inverse sends the box's corners where the moved mask lies
    probe = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    image = source(probe)
    jac = np.column_stack([image[1] - image[0], image[2] - image[0]])
    corners = (np.linalg.solve(jac, (box - image[0]).T)).T
    r0 = int(np.floor(corners[:, 0].min() / dy)) - margin
    r1 = int(np.ceil(corners[:, 0].max() / dy)) + margin + 1
    c0 = int(np.floor(corners[:, 1].min() / dx)) - margin
    c1 = int(np.ceil(corners[:, 1].max() / dx)) + margin + 1
    r0, c0, r1, c1 = max(r0, 0), max(c0, 0), min(r1, shape[0]), min(c1, shape[1])
    return None if r0 >= r1 or c0 >= c1 else ((r0, r1), (c0, c1))


def linked_average(a, b, pa, pb, found, t, spacing):
    """The average of two masks group by group (see the module notes).

    Returns a bool mask; weight ``t`` is A's.
    """
    out = np.zeros_like(a)
    for ga, gb in found:
        out |= _group_average(pa, pb, ga, gb, t, spacing)
    if not out.any():  # only thin parts, each closing: keep them at the midpoint, not a hole in the run
        out = a if t >= 0.5 else b
    return out.copy() if out is a or out is b else out


def _group_average(pa, pb, ga, gb, t, spacing):
    """The average of one group: a closing where one side is empty, the
    metric average of one part to one part, and the signed-distance blend
    of a split or a merge."""
    if not gb:
        return closing(pa.mask(ga), t, spacing)
    if not ga:
        return closing(pb.mask(gb), 1.0 - t, spacing)
    part_a, part_b = pa.mask(ga), pb.mask(gb)
    if not is_one_to_one(pa, pb, ga, gb):
        # A split or a merge. Where its parts grow apart (two balls, a head
        # into ears) the bodies' averages hold their bridge too long and
        # the signed-distance blend its neck: it parts where the first of
        # the two parts. Where its branches move apart, the bodies move.
        branch = branches(pa, pb, ga, gb)
        if branch is None:
            return blended(part_a, part_b, t, spacing)
        out, moved = _branched_average(*branch.masks(pa, pb), branch.in_a, t, spacing)
        return out if moved else out & blended(part_a, part_b, t, spacing)
    motion = motion_of(part_a, part_b, spacing) if len(ga) == 1 and len(gb) == 1 else None
    if motion is not None:
        out = _moving_average(part_a, part_b, motion, t, spacing)
    else:
        out = _average2d.metric_average((part_a, None), (part_b, None), t, spacing)[0]
    if holes_branch(part_a, part_b):
        # Its holes split or merge: they are the blend's, inside the average's outline.
        blend = blended(part_a, part_b, t, spacing)
        out = _filled(out) & ~(_filled(blend) & ~blend)
    return out


def holes_branch(a, b):
    """Whether the holes of two masks split or merge: linked by overlap,
    some hole of one (not a speck) meets two or more of the other."""
    box = _box_of(a | b)
    if box is None:
        return False
    ha, na = _holes(a[box])
    hb, nb = _holes(b[box])
    if not (na and nb) or na + nb < 3:
        return False
    big_a = np.bincount(ha.ravel(), minlength=na + 1) >= SPECK_PIXELS
    big_b = np.bincount(hb.ravel(), minlength=nb + 1) >= SPECK_PIXELS
    both = (ha > 0) & (hb > 0) & big_a[ha] & big_b[hb]
    pairs = np.unique(np.stack([ha[both], hb[both]]), axis=1)
    if not pairs.size:
        return False
    return bool(np.unique(pairs[0]).size < pairs.shape[1] or np.unique(pairs[1]).size < pairs.shape[1])


def _box_of(mask, margin=1):
    """The slices of a mask's bounding box with a margin (None if it is empty)."""
    rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    if not rows.size:
        return None
    return (slice(max(rows[0] - margin, 0), rows[-1] + margin + 1),
            slice(max(cols[0] - margin, 0), cols[-1] + margin + 1))


def _holes(mask):
    """A mask's holes (its 8-connected background that does not reach the
    box's border), labelled from 1: ``(labels, count)``."""
    labels, n = components(np.pad(~mask, 1, constant_values=True), diagonal=True)
    labels = labels[1:-1, 1:-1]
    outside = labels[0, 0] if n else 0  # the padding joins every stretch of background that reaches the border
    lookup = np.arange(n + 1, dtype=np.int32)
    lookup[outside] = 0
    lookup[lookup > outside] -= 1
    return lookup[labels], max(n - 1, 0)


def _filled(mask):
    """A mask with its holes filled."""
    return mask | (_holes(mask)[0] > 0)


def _branched_average(whole, parts, specks, in_a, t, spacing):
    """A merge or a split: each body of ``whole`` averaged with its part,
    in its moving frame where its motion explains the change
    (:func:`motion_of`); the specks' pixels inside ``whole`` stay (what
    both sections hold). Returns the average and whether a body moved."""
    out = np.zeros_like(whole) if specks is None else whole & specks
    moved = False
    for body, part in zip(bodies(whole, parts, spacing), parts):
        if not body.any():  # a part that no pixel of whole is nearest to: it ends
            out |= closing(part, 1.0 - t if in_a else t, spacing)
            continue
        a, b = (body, part) if in_a else (part, body)
        motion = motion_of(a, b, spacing)
        moved |= motion is not None
        out |= (_moving_average(a, b, motion, t, spacing) if motion is not None
                else _average2d.metric_average((a, None), (b, None), t, spacing)[0])
    return out, moved


def _moving_average(a, b, motion, t, spacing):
    """``a`` and ``b`` moved onto the pose a fraction ``1 - t`` of the way
    along ``motion`` (``a`` by that fraction, ``b`` back by the rest), and
    averaged there: a part that only moves is moved, exactly, to a
    fraction of a pixel."""
    s = 1.0 - t
    moved_a = _moved(a, spacing, lambda p: motion.back(s, p))
    moved_b = _moved(b, spacing, lambda p: motion.at(1.0, motion.back(s, p)))
    if not (moved_a.any() and moved_b.any()):  # moved off the grid: average in place
        return _average2d.metric_average((a, None), (b, None), t, spacing)[0]
    # What both parts hold stays, as in every metric average (A ∩ B ⊆ C).
    return _average2d.metric_average((moved_a, None), (moved_b, None), t, spacing)[0] | (a & b)


def shifted(mask, di, dj):
    """``mask`` moved by whole pixels (what leaves the grid is lost)."""
    out = np.zeros_like(mask)
    ny, nx = mask.shape
    src = mask[max(-di, 0):ny - max(di, 0), max(-dj, 0):nx - max(dj, 0)]
    out[max(di, 0):max(di, 0) + src.shape[0], max(dj, 0):max(dj, 0) + src.shape[1]] = src
    return out


def closing(part, s, spacing):
    """A part with no counterpart at weight ``s`` (1: the part itself):
    averaged with its skeleton, which it reaches at s = 1/2, and gone
    below; a part that is its own skeleton is gone at s = 1/2."""
    from skimage.morphology import skeletonize

    if s >= 1.0:
        return part
    skeleton = skeletonize(part)
    thin = np.array_equal(skeleton, part)
    if s < 0.5 or (thin and s <= 0.5):
        return np.zeros_like(part)
    if thin:
        return part
    if s == 0.5:
        return skeleton
    shrunk = _average2d.metric_average((part, None), (skeleton, None), 2.0 * s - 1.0, spacing)[0]
    return shrunk & part  # inside its own footprint
