"""A smooth interpolating scheme: cubic Hermite curves along metric chains.

The metric average moves every boundary point of one section along a
straight segment to its partner in the next, so the linear scheme is a
union of polygonal chains in z: it passes through every section and bends
at each. Here the chains are curves (Dyn, Levin and Muzaffar's metric
chains, taken from 1D sections to 2D ones along the pairs of consecutive
sections rather than row by row). A boundary point x of section k pairs
with a point of each neighbouring section (:meth:`_Chains.partner`), and
its tangent T_k(x) is the derivative at z_k of the parabola through the
three (the chord's slope at a run's end section). One tangent per point,
used by both gaps that meet at its section, makes the surface C¹ there.

Between z_k and z_{k+1} (gap h, parameter τ), the section starts as the
linear scheme's, which decides the topology and which part continues
where (:mod:`reconstruct._links`). Each vertex c of its boundary is
explained by its partners a in section k and f in section k+1. Where the
pair is linked, joins the two points' own chains, and its chord passes
through c, c moves along the sections' normal to the cubic Hermite point

    H = h00(τ) a + h10(τ) h T_k(a) + h01(τ) f + h11(τ) h T_{k+1}(f);

elsewhere (a part that closes, a hole with no counterpart, the near
translates of a thin tube that the linked average moves) c stays where
the linear scheme has it. At τ = 0 and 1 the section is the input section
itself, so the scheme interpolates.

On smooth families the chains' points lie on the true surface and the
tangents are exact for quadratic chains, so the sections are of order
three in the interior, where the linear scheme's are of order two at best
(``docs/cubic.md`` has the measurements).
"""

from __future__ import annotations

import functools
from typing import TYPE_CHECKING

import contourpy
import numpy as np
import shapely
from scipy.spatial import cKDTree

from ._distance import compiled
from ._links import LINK_DISTANCE, groups, is_aligned, is_one_to_one, parts_of
from ._tolerances import (
    CUBIC_CHORD,
    CUBIC_CHORD_RELATIVE,
    CUBIC_END_BULGE,
    CUBIC_END_FIT,
    CUBIC_MUTUAL,
    CUBIC_SAME,
    CUBIC_TANGENT_REACH,
    LENGTH_FLOOR,
)
from ._workers import Workers
from .average import link_distance_of, linked_average
from .errors import InputError
from .section import Section, boundary_points, from_geometry_near, nest_rings, topology, valid_polygons
from .stack import SliceStack

if TYPE_CHECKING:
    from collections.abc import Callable
    from concurrent.futures import Executor

__all__ = ["refine_cubic"]

#: The binomial smoothing of marching-squares vertices along a ring (two
#: passes of 1-4-6-4-1): a staircase's steps average out, a curve of radius
#: R pixels moves inwards by about 1 / R of a vertex spacing squared.
_RING_PASSES = 2


#: Sections on each side of a section that its tangents use.
_REACH = 1

#: Gaps per task of the correction at most: sections differ in cost, and
#: workers that take many short tasks as they finish share them evenly; a
#: task builds the boundaries of _REACH sections beyond its gaps again.
_GAPS_PER_TASK = 8


#: Sections from a run's end that its area law is judged on: the
#: parabola through the areas of the first three must give the fourth's
#: within ``CUBIC_END_FIT`` for the law to be used.
_END_CHAIN = 4

#: How many nearest boundary points are looked at for one whose normal
#: agrees (see ``_Chains.partner``).
_CANDIDATES = 16


def refine_cubic(stack: SliceStack, levels: int = 3, *, average: Callable = linked_average,
                 jobs: int | Executor | None = None) -> SliceStack:
    """The stack refined by cubic curves along metric chains.

    Parameters
    ----------
    stack : SliceStack
        Of Sections.
    levels : int, optional
        ``2**levels`` sections per input interval, at the z of the linear
        scheme.
    average : callable, optional
        The average of the linear scheme whose sections are corrected
        (default :func:`~reconstruct.linked_average`); the chains link parts
        with its ``link_distance``.
    jobs : int or concurrent.futures.Executor, optional
        Where the linear scheme's averages run (see
        :meth:`~reconstruct.SliceStack.refine`).

    Returns
    -------
    SliceStack
        Every run refined on its own; the input sections are kept as they
        are, and empty sections stay where they were.

    Examples
    --------
    >>> from shapely.geometry import Point
    >>> from reconstruct import Grid, Section, SliceStack
    >>> grid = Grid.covering((-1.2, -1.2, 1.2, 1.2), 0.02)
    >>> z = [-0.6, -0.2, 0.2, 0.6]
    >>> stack = SliceStack(z, [Section.from_geometry(Point(0, 0).buffer((1 - v * v) ** 0.5), grid) for v in z])
    >>> mid = refine_cubic(stack, levels=1).sections[3]  # at z = 0
    >>> round(float(np.sqrt(mid.area() / np.pi)), 2)  # the unit ball's equator
    1.0
    """
    first = next((s for s in stack.sections if s is not None), None)
    if not isinstance(first, Section):
        raise InputError("the cubic scheme refines Sections only")
    link_distance = link_distance_of(average) or LINK_DISTANCE
    with Workers.of(jobs) as workers:
        base = stack.refine("linear", levels, average=average, jobs=workers)
        out = list(base.sections)
        tasks = []
        for (a, b), (p, q) in zip(stack.runs(), base.runs()):
            if b - a < 2:
                continue
            z = np.asarray(stack.z[a:b])
            gaps = [[] for _ in range(b - a - 1)]  # the linear scheme's sections inside each gap
            for i in range(p, q):
                k = min(int(np.searchsorted(z, base.z[i], side="right")) - 1, len(z) - 2)
                tau = float((base.z[i] - z[k]) / (z[k + 1] - z[k]))
                if 0.0 < tau < 1.0:
                    gaps[k].append((i, tau))
            work = (b - a) * first.mask.size
            for g0, g1 in workers.split(len(gaps), work, most=_GAPS_PER_TASK):
                # A gap's tangents use the sections up to _REACH beyond it,
                # and an end gap's area law the _END_CHAIN from the end.
                lo, hi = max(g0 - _REACH, 0), min(g1 + 1 + _REACH, b - a)
                if g0 == 0:
                    hi = max(hi, min(_END_CHAIN, b - a))
                if g1 == len(gaps):
                    lo = min(lo, max(b - a - _END_CHAIN, 0))
                tasks.append((z[lo:hi].tolist(), list(stack.sections[a + lo:a + hi]), (lo == 0, hi == b - a),
                              [(k - lo, tau, i, out[i]) for k in range(g0, g1) for i, tau in gaps[k]]))
        for done in workers.map(_corrected_span, tasks, link_distance):
            for i, section in done:
                out[i] = section
    return SliceStack(base.z, out)


def _corrected_span(task, link_distance):
    """The linear scheme's sections of a span of gaps moved onto the
    chains' curves: ``[(index, Section)]``."""
    z, sections, ends, items = task
    chains = _Chains(z, sections, link_distance, ends)
    return [(i, chains.corrected(base, k, tau)) for k, tau, i, base in items]


class _Boundary:
    """The boundary of one section to sub-pixel accuracy: points (x, y),
    outward normals, the part each lies on (1-based labels of
    :func:`~reconstruct._links.parts_of`), and trees for nearest points."""

    def __init__(self, section):
        self.section = section
        self.parts = parts_of(section.mask)
        self.points, self.normals, pixels = boundary_points(section)
        self.part = self.parts.label[pixels[:, 0] - self.parts.box[0], pixels[:, 1] - self.parts.box[1]]
        self.tree = cKDTree(self.points)
        self._outside = {}
        # A writeable copy for the compiled side test, which is compiled for
        # writeable arrays only (Sections' masks are not).
        self._mask = np.require(section.mask, bool, ["C", "W"])

    def inside(self, x, nearest=None):
        """Whether the points ``x`` (n, 2) lie in the section: near the
        boundary, on the inner side of the nearest boundary point's
        tangent (a pixel's centre can fall either side of a boundary that
        passes within the pixel); farther, on one of its pixels.
        ``nearest``: ``self.tree.query(x)`` if known."""
        grid = self.section.grid
        d, near = self.tree.query(x) if nearest is None else nearest
        return _inside_kernel(np.ascontiguousarray(x, np.float64), self._mask, float(grid.origin[0]),
                              float(grid.origin[1]), float(grid.spacing[0]), float(grid.spacing[1]),
                              np.ascontiguousarray(d, np.float64), np.ascontiguousarray(near, np.int64),
                              self.points, self.normals, CUBIC_TANGENT_REACH * max(grid.spacing))

    def outside(self, key, other):
        """The points not inside ``other`` (a :class:`_Boundary`), as
        ``(indices, tree)`` (tree None if there are none); cached by ``key``."""
        if key not in self._outside:
            keep = np.flatnonzero(~other.inside(self.points))
            self._outside[key] = (keep, cKDTree(self.points[keep]) if keep.size else None)
        return self._outside[key]

    def facing(self, x, normal, keep=None, tree=None):
        """For points ``x`` (n, 2) with outward normals ``normal``: the
        nearest of this boundary's points (or of those numbered ``keep``,
        in ``tree``) whose normal agrees with theirs, as indices into the
        points (-1 where none does)."""
        if tree is None:
            keep, tree = np.arange(len(self.points)), self.tree
        out = np.full(len(x), -1)
        todo = np.arange(len(x))
        # Most points' nearest agrees: one look, then _CANDIDATES for the
        # rest. The few left face a boundary whose nearest stretch faces
        # the other way (a thin wall's other side), where looks at ever
        # more neighbours would cost more than a pass over all the points.
        for count in (1, _CANDIDATES):
            if not todo.size:
                return out
            count = min(count, len(keep))
            near = keep[tree.query(x[todo], k=count)[1].reshape(len(todo), count)]
            agree = np.einsum("ijk,ik->ij", self.normals[near], normal[todo]) > 0.0
            hit = agree.any(axis=1)
            out[todo[hit]] = near[hit, np.argmax(agree[hit], axis=1)]
            if count == len(keep):
                return out
            todo = todo[~hit]
        if todo.size:
            found = _nearest_facing(np.ascontiguousarray(x[todo], np.float64),
                                    np.ascontiguousarray(normal[todo], np.float64),
                                    np.ascontiguousarray(self.points[keep], np.float64),
                                    np.ascontiguousarray(self.normals[keep], np.float64))
            out[todo] = np.where(found >= 0, keep[np.maximum(found, 0)], -1)
        return out


@compiled("i8[::1](f8[:, ::1], f8[:, ::1], f8[:, ::1], f8[:, ::1])")
def _nearest_facing(x, normal, points, normals):
    # For every point of x: the nearest of ``points`` whose normal agrees
    # with its own (as _facing has it), the first of equally near ones;
    # -1 where none agrees. Squared distances as the trees sum them.
    out = np.full(x.shape[0], -1, np.int64)
    for p in range(x.shape[0]):
        best = np.inf
        for q in range(points.shape[0]):
            if normals[q, 0] * normal[p, 0] + normals[q, 1] * normal[p, 1] > 0.0:
                dy = x[p, 0] - points[q, 0]
                dx = x[p, 1] - points[q, 1]
                d = dy * dy + dx * dx
                if d < best:
                    best = d
                    out[p] = q
    return out


@compiled("b1[::1](f8[:, ::1], b1[:, ::1], f8, f8, f8, f8, f8[::1], i8[::1], f8[:, ::1], f8[:, ::1], f8)")
def _inside_kernel(x, mask, origin_y, origin_x, dy, dx, d, near, points, normals, reach):
    # _Boundary.inside in one pass: within ``reach`` of the nearest
    # boundary point ``near`` (at ``d``), the side of its tangent; farther,
    # the pixel the point falls in (clipped to the grid).
    out = np.empty(x.shape[0], np.bool_)
    for p in range(x.shape[0]):
        if d[p] < reach:
            k = near[p]
            out[p] = (x[p, 0] - points[k, 0]) * normals[k, 0] + (x[p, 1] - points[k, 1]) * normals[k, 1] < 0.0
        else:
            i = min(max(int(np.rint((x[p, 1] - origin_y) / dy)), 0), mask.shape[0] - 1)
            j = min(max(int(np.rint((x[p, 0] - origin_x) / dx)), 0), mask.shape[1] - 1)
            out[p] = mask[i, j]
    return out


class _Chains:
    """Boundaries, links and tangents of one run of sections."""

    def __init__(self, z, sections, link_distance, ends=(True, True)):
        """``ends``: whether the first and the last section end the run
        (a span of a longer run has sections beyond)."""
        self.z = np.asarray(z)
        self.ends = [k for k, end in ((0, ends[0]), (len(sections) - 1, ends[1])) if end]
        self.grid = sections[0].grid
        self.pixel = max(self.grid.spacing)
        self.bounds = [_Boundary(s) for s in sections]
        spacing = self.grid.spacing
        self.links = [_group_ids(self.bounds[k].parts, self.bounds[k + 1].parts, spacing, link_distance)
                      for k in range(len(sections) - 1)]
        self._partners = {}  # (j, k): see _partners_of
        self.next = {}  # (k, j): the first chain step from section k to j = k ± 1
        self.radial = {}  # (k, label): (centre, A'/(2A)) of an end part that closes by its area law
        self._inner = {}  # (k, label): the same at the section next to it
        self._speed = {}  # (k, label): dr/dz by direction there, from the final tangents
        self.tangents = [self._tangents(k) for k in range(len(sections))]
        whole_run = len(self.ends) == 2 and len(sections) == 3
        for (j, label), (centre, scale, _) in self._inner.items():
            if whole_run:
                # A run of three sections: both its gaps end it, and the
                # area's parabola through the three is the run's whole law.
                # The middle section takes its radial slope (the chains'
                # parabola there misses a ball's pole by far), and keeps its
                # tangent otherwise.
                rows = np.flatnonzero(self.bounds[j].part == label)
                radial = self.bounds[j].points[rows] - centre
                unit = radial / np.maximum(np.linalg.norm(radial, axis=1), LENGTH_FLOOR)[:, None]
                tangent = self.tangents[j][rows]
                self.tangents[j][rows] = (tangent - unit * np.einsum("ij,ij->i", tangent, unit)[:, None]
                                          + radial * scale)
            self._speed[j, label] = self._radial_speed(j, label, centre, scale)

    def _linked(self, k, part_a, part_b):
        """Whether parts (labels) of sections k and k + 1 are in one group,
        and it is not one that the linked average translates."""
        ga, gb, aligned = self.links[k]
        g = ga[part_a]
        return (g >= 0) & (g == gb[part_b]) & ~aligned[np.maximum(g, 0)]

    def partner(self, j, other, x, normal):
        """The metric partners in section j of points ``x`` (n, 2), with
        outward normals ``normal``, that lie between section ``other`` and
        it. A point outside section j pairs with its nearest point there
        (the metric pair); one inside came from the part of j's boundary
        that lies outside ``other``, and pairs with its nearest point there.
        A point on j's boundary (one that both sections share) stays there.
        Only points whose normals agree pair: where the sections do not
        overlap, the nearest point may be on a boundary facing the other
        way, and where a hole has closed, the boundary that remains does.
        Returns indices into section j's points and whether each has a
        partner."""
        dst = self.bounds[j]
        d, out = dst.tree.query(x)
        inside = dst.inside(x, (d, out)) & (d > CUBIC_SAME * self.pixel)
        wrong = ~_facing(dst.normals[out], normal)
        redo = np.flatnonzero(~inside & wrong)
        if redo.size:
            out[redo] = dst.facing(x[redo], normal[redo])
        redo = np.flatnonzero(inside)
        if redo.size:
            keep, tree = dst.outside(other, self.bounds[other])
            out[redo] = -1 if tree is None else dst.facing(x[redo], normal[redo], keep, tree)
        return np.maximum(out, 0), out >= 0

    def _partners_of(self, j, k):
        """:meth:`partner` in section j of every boundary point of section
        k: each pair of sections is asked both ways, by the chain steps
        from either side and by their steps back."""
        if (j, k) not in self._partners:
            b = self.bounds[k]
            self._partners[j, k] = self.partner(j, k, b.points, b.normals)
        return self._partners[j, k]

    def _step(self, k, j, idx, ok):
        """Chain step from points ``idx`` of section k to section j = k ± 1:
        their partners there, and where the step holds (linked parts, and
        the partner's partner back lands where it started)."""
        src, dst = self.bounds[k], self.bounds[j]
        x = src.points[idx]
        nxt, found = (v[idx] for v in self._partners_of(j, k))
        back = self._partners_of(k, j)[0][nxt]
        step = np.linalg.norm(dst.points[nxt] - x, axis=1)
        mutual = np.linalg.norm(src.points[back] - x, axis=1) <= np.maximum(CUBIC_MUTUAL * self.pixel, 0.5 * step)
        lo = min(j, k)
        pa, pb = (dst.part[nxt], src.part[idx]) if j < k else (src.part[idx], dst.part[nxt])
        return nxt, ok & found & mutual & self._linked(lo, pa, pb)

    def _tangents(self, k):
        """dx/dz at every boundary point of section k: the derivative of the
        parabola through its chain's points in the sections on either side,
        or the chord's slope where the chain goes one way only (a run's end
        section; NaN where it goes nowhere). Farther points would make the
        tangents exact for higher degrees, and on drawn contours carry their
        noise into every curve; a one-sided parabola at an object's end,
        where its sections change fastest, overshoots."""
        b = self.bounds[k]
        n = len(b.points)
        nodes = [(k, np.arange(n), np.ones(n, bool))]
        for direction in (-1, 1):
            idx, ok = np.arange(n), np.ones(n, bool)
            for j in range(k + direction, k + (_REACH + 1) * direction, direction):
                if not 0 <= j < len(self.bounds) or not ok.any():
                    break
                idx, ok = self._step(j - direction, j, idx, ok)
                nodes.append((j, idx, ok))
                if j == k + direction:
                    self.next[k, j] = (idx, ok)
        out = np.full((n, 2), np.nan)
        present = np.stack([ok for _, _, ok in nodes], axis=1)
        for pattern in np.unique(present, axis=0):
            if pattern.sum() < 2:
                continue
            rows = np.flatnonzero((present == pattern).all(axis=1))
            used = [nodes[i] for i in np.flatnonzero(pattern)]
            w = _derivative_weights(self.z[[j for j, _, _ in used]], 0)
            out[rows] = sum(wi * self.bounds[j].points[idx[rows]] for wi, (j, idx, _) in zip(w, used))
        if k in self.ends:
            self._end_tangents(k, out)
        return out

    def _end_tangents(self, k, out):
        """At the chains' first or last section: for a part that continues
        one to one through the next two sections, shrinks towards this end
        and is star-shaped about its centroid, the tangent of the closing
        the ends stage gives it, instead of the chord's: scaled about the
        centroid as its area's parabola through the three sections says,
        dx/dz = (x - c) A'(z_k) / (2 A(z_k)), exact for balls and
        ellipsoids; the gap next to it follows the area law
        (:meth:`_radial`). A parabola that rises more than ``CUBIC_END_BULGE``
        above the gap's larger area keeps the chord (an organ's end, where
        contours change fastest, would overshoot)."""
        step = 1 if k == 0 else -1
        if not 0 <= k + 2 * step < len(self.bounds):
            return
        b = self.bounds[k]
        for label in range(1, b.parts.count + 1):
            chain = [label]
            for j in range(k, k + (_END_CHAIN - 1) * step, step):
                nxt = self._one_to_one(j, j + step, chain[-1]) if 0 <= j + step < len(self.bounds) else None
                if nxt is None:
                    break
                chain.append(nxt)
            if len(chain) < 3:
                continue
            area = np.array([self.bounds[k + i * step].parts.area[lab - 1] for i, lab in enumerate(chain)], float)
            z = self.z[[k + i * step for i in range(len(chain))]]
            if len(chain) > 3:  # the law must hold beyond the three it is drawn through
                predicted = np.polyval(np.polyfit(z[:3] - z[0], area[:3], 2), z[3] - z[0])
                if abs(predicted - area[3]) > CUBIC_END_FIT * area[3]:
                    continue
            area, z = area[:3], z[:3]
            chain = chain[:3]
            slope = float(_derivative_weights(z, 0) @ area)
            chord = (area[1] - area[0]) / (z[1] - z[0])
            if not (chord * step > 0 and slope / chord > 0.0) or _bulge(z, area) > CUBIC_END_BULGE:
                continue
            if not (self._star(k, label) and self._star(k + step, chain[1])):
                continue
            scale = slope / (2.0 * area[0])
            rows = np.flatnonzero(b.part == label)
            centre, centre_in = self._centre(k, label), self._centre(k + step, chain[1])
            out[rows] = (b.points[rows] - centre) * scale
            self.radial[k, label] = (centre, scale, chain[1], self._radius(k, label, centre))
            inner = float(_derivative_weights(z, 1) @ area) / (2.0 * area[1])
            self._inner[k + step, chain[1]] = (centre_in, inner, self._radius(k + step, chain[1], centre_in))

    def _star(self, k, label):
        """Whether part ``label`` of section k is star-shaped about its
        centroid: every boundary point's outward normal faces away from it."""
        b = self.bounds[k]
        rows = np.flatnonzero(b.part == label)
        return bool(np.all(np.einsum("ij,ij->i", b.points[rows] - self._centre(k, label), b.normals[rows]) > 0.0))

    def _centre(self, k, label):
        """The centroid (x, y) of part ``label`` of section k."""
        grid = self.grid
        row, col = self.bounds[k].parts.centroid[label - 1]
        return np.array([grid.origin[1] + col * grid.spacing[1], grid.origin[0] + row * grid.spacing[0]])

    def _radial(self, k, tau, ring, ia, ib):
        """Where the gap from section k to k + 1 ends a run at a part that
        closes by its area law (:meth:`_end_tangents`), the ring vertices
        whose partner at the end lies on it and the points they move to:
        about the centre c (moving straight between the parts' centroids),
        the squared radius q(θ) in the vertex's direction θ follows the
        cubic Hermite curve between the two sections, with the slopes of
        the area law at both, q' = q A'/A. Near a tip the radius falls like
        a square root, which no cubic follows, while q falls smoothly (for
        a ball or an ellipsoid, as a parabola, which the curve reproduces).
        Returns ``(rows, points)``."""
        rows, points = [], []
        ends = [(k, ia, k + 1)] if k in self.ends else []
        if k + 1 in self.ends:
            ends.append((k + 1, ib, k))
        h = self.z[k + 1] - self.z[k]
        h00, h10, h01, h11 = _hermite(tau)
        for e, idx, o in ends:
            labels = self.bounds[e].part[idx]
            for label in np.unique(labels):
                if (e, label) not in self.radial:
                    continue
                c_end, s_end, inner, radius_end = self.radial[e, label]
                c_in, _, radius_in = self._inner[o, inner]
                mine = np.flatnonzero(labels == label)
                (ca, cf) = (c_end, c_in) if e == k else (c_in, c_end)
                centre = (1.0 - tau) * ca + tau * cf
                offset = ring[mine] - centre
                theta = np.arctan2(offset[:, 1], offset[:, 0])
                # q' = 2 r r': the area law's at the end, the chains' radial
                # speed at the other section (the gap beyond shares it).
                r_end, r_in = radius_end(theta), radius_in(theta)
                q_end, dq_end = r_end ** 2, 2.0 * s_end * r_end ** 2
                q_in, dq_in = r_in ** 2, 2.0 * r_in * self._speed[o, inner](theta)
                (qa, dqa, qf, dqf) = (q_end, dq_end, q_in, dq_in) if e == k else (q_in, dq_in, q_end, dq_end)
                q = np.maximum(h00 * qa + h10 * h * dqa + h01 * qf + h11 * h * dqf, 0.0)
                rows.append(mine)
                points.append(centre + np.sqrt(q)[:, None] * np.column_stack([np.cos(theta), np.sin(theta)]))
        if not rows:
            return np.zeros(0, int), np.zeros((0, 2))
        return np.concatenate(rows), np.concatenate(points)

    def _radial_speed(self, k, label, centre, scale):
        """dr/dz of part ``label`` of section k about ``centre``, from its
        tangents, as a function of the direction θ (the area law's,
        ``scale`` r, where a point has no tangent)."""
        b = self.bounds[k]
        rows = np.flatnonzero(b.part == label)
        offset = b.points[rows] - centre
        radius = np.linalg.norm(offset, axis=1)
        speed = np.einsum("ij,ij->i", self.tangents[k][rows], offset) / np.maximum(radius, LENGTH_FLOOR)
        return _by_angle(offset, np.where(np.isnan(speed), scale * radius, speed))

    def _radius(self, k, label, centre):
        """The radius of star-shaped part ``label`` of section k about
        ``centre`` as a function of the direction θ."""
        b = self.bounds[k]
        offset = b.points[b.part == label] - centre
        return _by_angle(offset, np.linalg.norm(offset, axis=1))

    def _one_to_one(self, j, other, label):
        """The part of section ``other`` (= j +- 1) that part ``label`` of
        section j alone is linked with, alone (None if there is none, more,
        or the group is translated)."""
        lo = min(j, other)
        ga, gb, aligned = self.links[lo]
        mine, theirs = (ga, gb) if j == lo else (gb, ga)
        g = mine[label]
        if g < 0 or aligned[g] or np.count_nonzero(mine == g) != 1 or np.count_nonzero(theirs == g) != 1:
            return None
        return int(np.flatnonzero(theirs == g)[0])

    def corrected(self, base, k, tau):
        """The linear scheme's section ``base`` at ``z_k + tau (z_{k+1} -
        z_k)`` (``0 < tau < 1``) moved onto the chains' cubic curves."""
        t = 1.0 - tau  # the weight of section k
        if base.is_empty:
            return base
        ba, bb = self.bounds[k], self.bounds[k + 1]
        h = self.z[k + 1] - self.z[k]
        rings, moved, kept = [], [], []
        for ring, own in _rings(base.mask, self.grid):
            (ia, found_a), (ib, found_b) = self.partner(k, k + 1, ring, own), self.partner(k + 1, k, ring, own)
            a, f = ba.points[ia], bb.points[ib]
            chord = t * a + (1.0 - t) * f
            gap = np.linalg.norm(f - a, axis=1)
            fits = np.linalg.norm(chord - ring, axis=1) <= np.maximum(CUBIC_CHORD * self.pixel,
                                                                      CUBIC_CHORD_RELATIVE * gap)
            ok = fits & found_a & found_b & self._linked(k, ba.part[ia], bb.part[ib])
            # The curve joins the two points' own chains: f is where a's
            # chain goes, and a where f's comes from.
            reach = np.maximum(CUBIC_MUTUAL * self.pixel, 0.5 * gap)
            (fa, fa_ok), (ab, ab_ok) = self.next[k, k + 1], self.next[k + 1, k]
            ok &= fa_ok[ia] & (np.linalg.norm(bb.points[fa[ia]] - f, axis=1) <= reach)
            ok &= ab_ok[ib] & (np.linalg.norm(ba.points[ab[ib]] - a, axis=1) <= reach)
            chord_slope = (f - a) / h
            ta = np.where(np.isnan(self.tangents[k][ia]), chord_slope, self.tangents[k][ia])
            tb = np.where(np.isnan(self.tangents[k + 1][ib]), chord_slope, self.tangents[k + 1][ib])
            h00, h10, h01, h11 = _hermite(tau)
            cubic = h00 * a + h10 * h * ta + h01 * f + h11 * h * tb
            # Along the sections' normals at the pair: the ring's own, from a
            # staircase, tilt by degrees, and c lies up to a pixel from H.
            normal = t * ba.normals[ia] + (1.0 - t) * bb.normals[ib]
            normal /= np.maximum(np.linalg.norm(normal, axis=1), LENGTH_FLOOR)[:, None]
            # The curve's departure from the chord is smoothed along the
            # ring, as the ring itself is: each vertex's partners are found
            # on their own, and on drawn contours the departures of
            # neighbouring vertices scatter; where the curves stop, it
            # tapers off. The chord's own offset from c is not smoothed: it
            # is what places c, a staircase's vertex, on the boundary (where
            # the normal meets the chord points' polyline, see _crossing).
            place = _crossing(ring, normal, chord, ok, np.einsum("ij,ij->i", chord - ring, normal))
            bend = np.einsum("ij,ij->i", cubic - chord, normal)
            shift = np.where(ok, place, 0.0) + _smoothed(np.where(ok, bend, 0.0))
            rings.append(ring)
            moved.append(ring + shift[:, None] * normal)
            radial, target = self._radial(k, tau, ring, ia, ib)
            moved[-1][radial] = target
            kept.append(ok.any() or radial.size > 0)
        if not any(kept):
            return base
        # Smoothed rings have no straight runs to simplify.
        geom = valid_polygons(nest_rings([shapely.linearrings(r) for r in moved], tolerance=None))
        out = from_geometry_near(geom, self.grid, base.mask, _band(self.grid, rings, moved))
        # The curves move boundaries by fractions of a pixel to a few; the
        # topology is the linear scheme's (a part a pixel or two wide that
        # the smoothed contour cannot carry, or rings that moved across each
        # other, would change it): where it would change, the section stays
        # the linear scheme's.
        return out if topology(out.mask) == topology(base.mask) else base


def _band(grid, rings, moved):
    """The pixels near the ring vertices that moved, before and after: the
    only ones whose centres change sides (ring vertices lie within a pixel
    of each other and of the pixels' own contour). Elsewhere the linear
    scheme's pixels stay, not the smoothed contour's, which rounds corners."""
    before, after = np.concatenate(rings), np.concatenate(moved)
    shift = np.linalg.norm(after - before, axis=1)
    band = np.zeros(grid.shape, bool)
    if not (shift > 0).any():
        return band
    r = int(np.ceil(shift.max() / min(grid.spacing))) + 2
    i, j = grid.to_index(*np.concatenate([before[shift > 0], after[shift > 0]]).T)
    i = np.clip(np.rint(i).astype(int), 0, grid.shape[0] - 1)
    j = np.clip(np.rint(j).astype(int), 0, grid.shape[1] - 1)
    seeds = np.unique(i * grid.shape[1] + j)
    _mark_squares(band, seeds // grid.shape[1], seeds % grid.shape[1], r)
    return band


@compiled("void(b1[:, ::1], i8[::1], i8[::1], i8)")
def _mark_squares(band, rows, cols, r):
    # The squares of 2r + 1 pixels about the seeds, cut at the grid's edge.
    ny, nx = band.shape
    for k in range(rows.size):
        for a in range(max(rows[k] - r, 0), min(rows[k] + r + 1, ny)):
            for b in range(max(cols[k] - r, 0), min(cols[k] + r + 1, nx)):
                band[a, b] = True


def _facing(na, nb):
    """Whether two boundary points' outward normals agree: a boundary that
    continues keeps its side, while a pair from a hole's boundary to the
    outside of a section where the hole has closed (a change of topology)
    faces the other way."""
    return np.einsum("ij,ij->i", na, nb) > 0.0


def _crossing(ring, normal, chord, ok, along):
    """How far along its normal each ring vertex meets the polyline through
    the chord points of its neighbours (``ok`` ones, in ring order), the
    crossing nearest ``along`` (the chord point's own offset along the
    normal, kept where no segment nearby crosses). The chord points lie
    on the linear scheme's surface but up to a pixel aside from their
    vertex, and the normals tilt by degrees: the offset along the normal
    alone would carry the tilt times that pixel."""
    return _crossing_kernel(*(np.ascontiguousarray(v, np.float64) for v in (ring, normal, chord)),
                            np.ascontiguousarray(ok, np.bool_), np.ascontiguousarray(along, np.float64),
                            _CROSSING_REACH)


@compiled("f8[::1](f8[:, ::1], f8[:, ::1], f8[:, ::1], b1[::1], f8[::1], i8)")
def _crossing_kernel(ring, normal, chord, ok, along, reach):
    # The segments from the chord point j places along the ring to the
    # next, j from -reach to reach - 1, in that order: a later segment
    # replaces a crossing only if it is strictly nearer ``along``.
    n = ring.shape[0]
    best = along.copy()
    for i in range(n):
        gap = np.inf
        for j in range(-reach, reach):
            a, b = (i + j) % n, (i + j + 1) % n
            d0, d1 = chord[b, 0] - chord[a, 0], chord[b, 1] - chord[a, 1]
            r0, r1 = chord[a, 0] - ring[i, 0], chord[a, 1] - ring[i, 1]
            det = normal[i, 0] * d1 - normal[i, 1] * d0
            # A segment along the normal (within a milliradian), or of no
            # length, has no crossing that says where the surface is.
            if not (ok[i] and ok[a] and ok[b] and abs(det) > 1e-3 * np.sqrt(d0 * d0 + d1 * d1)):
                continue
            s = (r0 * d1 - r1 * d0) / det
            u = (r0 * normal[i, 1] - r1 * normal[i, 0]) / det
            if 0.0 <= u <= 1.0 and abs(s - along[i]) < gap:
                best[i], gap = s, abs(s - along[i])
    return best


#: Chord segments on each side of a ring vertex that _crossing looks at.
_CROSSING_REACH = 3


def _group_ids(pa, pb, spacing, link_distance):
    """For two sections' parts: the group of every part label of A and of
    B (-1 for none; index 0 is the background), and per group whether the
    chains stop there: the linked average translates it, or it is a merge
    or a split, which the linked average forms body by body and whose
    sections, moved along the chains, could join its bodies into handles
    across the saddle."""
    found = groups(pa, pb, spacing, link_distance)
    ga, gb = np.full(pa.count + 1, -1), np.full(pb.count + 1, -1)
    aligned = np.zeros(max(len(found), 1), bool)
    for g, (sa, sb) in enumerate(found):
        ga[np.asarray(sa, int) + 1] = g
        gb[np.asarray(sb, int) + 1] = g
        aligned[g] = ((len(sa) == len(sb) == 1 and is_aligned(pa, pb, sa[0], sb[0], spacing))
                      or (bool(sa) and bool(sb) and not is_one_to_one(pa, pb, sa, sb)))
    return ga, gb, aligned


def _rings(mask, grid):
    """The boundary rings of a mask as ``(points (n, 2) in (x, y), outward
    unit normals (n, 2))``: marching squares at level 1/2, smoothed along
    each ring."""
    rows = np.flatnonzero(mask.any(axis=1))
    if rows.size == 0:
        return []
    cols = np.flatnonzero(mask.any(axis=0))
    r0, c0 = rows[0] - 1, cols[0] - 1
    window = np.pad(mask, 1)[r0 + 1:rows[-1] + 3, c0 + 1:cols[-1] + 3]
    out = []
    for c in _contour_rings(window):
        if len(c) < 3:
            continue
        c = _smoothed(c)
        points = np.column_stack(grid.to_xy(c[:, 0] + r0, c[:, 1] + c0))
        tangent = np.roll(points, -1, 0) - np.roll(points, 1, 0)
        normal = np.column_stack([tangent[:, 1], -tangent[:, 0]])
        normal /= np.maximum(np.linalg.norm(normal, axis=1), LENGTH_FLOOR)[:, None]
        # Outward: the pixels half a pixel along the normals are mostly outside.
        i, j = grid.to_index(*(points + 0.5 * min(grid.spacing) * normal).T)
        i = np.clip(np.rint(i).astype(int), 0, mask.shape[0] - 1)
        j = np.clip(np.rint(j).astype(int), 0, mask.shape[1] - 1)
        if np.count_nonzero(mask[i, j]) * 2 > len(i):
            normal = -normal
        out.append((points, normal))
    return out


def _contour_rings(image):
    """The closed contours at level 1/2 of an image that is 0 on its
    border, as ``(n, 2)`` (row, column) arrays without the repeated first
    vertex: the rings of ``skimage.measure.find_contours(image, 0.5,
    fully_connected="low")``, in its order and orientation (each may start
    at another vertex), from contourpy's compiled marching squares."""
    # Zeros below and to the right add no contour and keep the order of
    # the others; on a few sizes, the pixels' coordinates are made once
    # (contourpy makes them at every call otherwise, most of its time).
    ny, nx = image.shape
    padded = np.zeros((-(-ny // _CONTOUR_BLOCK) * _CONTOUR_BLOCK, -(-nx // _CONTOUR_BLOCK) * _CONTOUR_BLOCK))
    padded[:ny, :nx] = image
    x, y = _pixel_coordinates(padded.shape)
    lines = contourpy.contour_generator(x, y, padded, name="serial", line_type="Separate").lines(0.5)
    return [line[:-1, ::-1] for line in lines]


#: The sizes of the images :func:`_contour_rings` contours: multiples of
#: this many pixels.
_CONTOUR_BLOCK = 32


@functools.lru_cache(maxsize=16)
def _pixel_coordinates(shape):
    """The column and row of every pixel of a grid of ``shape`` (float64,
    read-only, shared)."""
    x, y = np.meshgrid(np.arange(shape[1], dtype=np.float64), np.arange(shape[0], dtype=np.float64))
    x.flags.writeable = y.flags.writeable = False
    return x, y


def _smoothed(values):
    """Values along a closed ring, (n,) or (n, m), smoothed by
    ``_RING_PASSES`` binomial passes (1-4-6-4-1)."""
    values = np.asarray(values, np.float64)
    flat = np.ascontiguousarray(values.reshape(len(values), -1))
    for _ in range(_RING_PASSES):
        flat = _binomial_pass(flat)
    return flat.reshape(values.shape)


@compiled("f8[:, ::1](f8[:, ::1])")
def _binomial_pass(values):
    n, m = values.shape
    out = np.empty_like(values)
    for i in range(n):
        a, b, d, e = (i - 2) % n, (i - 1) % n, (i + 1) % n, (i + 2) % n
        for c in range(m):
            out[i, c] = (values[a, c] + 4.0 * values[b, c] + 6.0 * values[i, c] + 4.0 * values[d, c]
                         + values[e, c]) / 16.0
    return out


def _derivative_weights(nodes, k):
    """Weights w with sum w_i f(nodes_i) = p'(nodes_k), p the polynomial
    through the values at the nodes (distinct)."""
    nodes = np.asarray(nodes, float)
    scale = np.ptp(nodes)
    u = (nodes - nodes[k]) / scale
    powers = u[:, None] ** np.arange(len(nodes))[None, :]
    derivative = np.zeros(len(nodes))
    derivative[1] = 1.0
    return np.linalg.solve(powers.T, derivative) / scale


def _by_angle(offset, values):
    """``values`` at points ``offset`` (n, 2) from a centre, as a periodic
    function of the direction θ (linear between the points' directions)."""
    angle = np.arctan2(offset[:, 1], offset[:, 0])
    order = np.argsort(angle)
    return lambda theta: np.interp(theta, angle[order], values[order], period=2.0 * np.pi)


def _bulge(z, values):
    """How far (a fraction) the parabola through three values rises above
    the larger of the first two between their z."""
    c2, c1, _ = np.polyfit(z - z[0], values, 2)
    top = max(values[0], values[1])
    gap = z[1] - z[0]
    vertex = -c1 / (2.0 * c2) if c2 < 0 else None
    if vertex is not None and 0.0 < vertex / gap < 1.0:
        top = max(top, float(np.polyval([c2, c1, values[0]], vertex)))
    return top / max(values[0], values[1]) - 1.0


def _hermite(tau):
    """The cubic Hermite basis h00, h10, h01, h11 at ``tau`` in [0, 1]."""
    t2, t3 = tau * tau, tau * tau * tau
    return 2 * t3 - 3 * t2 + 1, t3 - 2 * t2 + tau, -2 * t3 + 3 * t2, t3 - t2
