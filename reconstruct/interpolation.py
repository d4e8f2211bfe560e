"""High-order interpolation of a set-valued function from its 1D sections.

Dyn, Levin and Muzaffar, *Interpolation of set-valued functions*. The
samples ``F(x_i)`` are IntervalSets, the parallel 1D sections of a 2D
shape. The shape's graph is described by its boundary functions (§2.1.1):
the lower and upper boundaries ``l`` and ``u`` of the whole graph and, for
every hole, its lower and upper boundaries ``g`` and ``h`` on the hole's
interval ``[c, d]``, whose ends are the points of change of topology (PCTs)
where the hole opens and closes. Every method interpolates those functions
and evaluates ``F~(x)`` from them; they differ in how:

``"metric-polynomial"`` (§3)
    The significant metric chains of the samples (discrete samples, the
    approximated PCTs halfway across a hole one sample before it opens, and
    their extensions while they stay inside the set), one polynomial per
    chain. At the roots of Chebyshev polynomials the error is
    ``O(log N / N)`` for Lipschitz boundaries.
``"spline"`` (§4)
    Each PCT where the cubic interpolants of ``g`` and ``h`` near the end of
    the hole meet, and not-a-knot cubic splines through the samples and the
    PCTs. ``O(Δ⁴)`` for C⁴ boundaries whose hole opens at a non-zero angle.
``"holder"`` (§5)
    For holes that open like ``sqrt(x - c)`` (a smooth closed curve with
    non-zero curvature at the PCT): the PCT as the extremum of a polynomial
    in ``y`` through the reflected samples, local expansions in powers of
    ``(x - c)**(1/2)`` at both PCTs, and a spline of what is left.

A hole present in the first or last sample has no PCT on that side; it runs
to the end of the range (the sections of a 3D stack's rows often start
inside a hole).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal

import numpy as np
from scipy.interpolate import BarycentricInterpolator, CubicSpline

from . import _tolerances as tol
from .errors import InputError
from .intervals import IntervalSet

if TYPE_CHECKING:
    from collections.abc import Callable, Sequence

    from numpy.typing import ArrayLike, NDArray

__all__ = ["interpolate_sections", "SetInterpolant", "Hole", "section_from_boundaries"]

METHODS = ("metric-polynomial", "spline", "holder")


@dataclass(frozen=True)
class Hole:
    """One hole of an interpolated shape: ``{(x, y) : lower(x) < y < upper(x)}``.

    Attributes
    ----------
    start, stop : float
        The interval ``[c~, d~]`` of x on which the hole is defined.
    lower, upper : callable
        ``g~`` and ``h~``, vectorised over x in ``[start, stop]``.
    left_pct, right_pct : (2,) float or None
        The located PCTs ``(x, y)`` where the hole opens and closes; None on a
        side where the hole reaches the end of the sampled range.
    samples : tuple of int
        The first and last sample index inside the hole.
    """

    start: float
    stop: float
    lower: Callable = field(repr=False)
    upper: Callable = field(repr=False)
    left_pct: tuple[float, float] | None
    right_pct: tuple[float, float] | None
    samples: tuple[int, int]


class SetInterpolant:
    """A set-valued function ``F~`` on ``[x_0, x_N]`` given by its boundary functions.

    Made by :func:`interpolate_sections`. Calling it evaluates ``F~(x)`` as
    an IntervalSet by the procedure of §2.1.1: the holes whose interval
    contains x, ordered by their lower boundary, cut ``[l~(x), u~(x)]``.

    Attributes
    ----------
    x : (N + 1,) float
        The sample positions.
    method : str
    lower, upper : callable
        ``l~`` and ``u~``, the boundaries of the whole graph.
    holes : list of Hole
    ends : (2,) of (x, y) or None
        Where the graph closes before the first and after the last sample,
        when ``empty_at`` was given.
    chains : dict of str to (N + 1,) float
        The significant metric chains interpolated, by boundary
        (``"lower"``, ``"upper"``, ``"hole 0 lower"``, ...); only for
        ``"metric-polynomial"``, empty otherwise.
    """

    def __init__(self, x, samples, method, lower, upper, holes, chains=None, domain=None, ends=(None, None)):
        self.x = x
        self._samples = samples
        self.ends = ends
        self._domain = (float(x[0]), float(x[-1])) if domain is None else domain
        self.method = method
        self.lower = lower
        self.upper = upper
        self.holes = holes
        self.chains = chains or {}

    @property
    def pcts(self) -> NDArray[np.float64]:
        """The located points of change of topology.

        Returns
        -------
        (P, 2) float
            ``(x, y)`` of every PCT, by hole, left before right.
        """
        points = [p for h in self.holes for p in (h.left_pct, h.right_pct) if p is not None]
        return np.array(points, dtype=np.float64).reshape(-1, 2)

    @property
    def domain(self) -> tuple[float, float]:
        """(a, b): where ``F~`` may be evaluated."""
        return self._domain

    def __repr__(self):
        return (f"SetInterpolant(method={self.method!r}, domain={self.domain}, "
                f"holes={len(self.holes)})")

    def __call__(self, x: ArrayLike) -> IntervalSet | list[IntervalSet]:
        """``F~(x)``.

        Parameters
        ----------
        x : float or (n,) float
            In the domain (by default the sampled range ``[x_0, x_N]``).

        Returns
        -------
        IntervalSet, or a list of them for an array

        Raises
        ------
        ValueError
            If some x is outside the domain or not finite.
        """
        xs = np.asanyarray(x, dtype=np.float64)
        flat = np.atleast_1d(xs)
        lo, hi = self.domain
        bad = ~(np.isfinite(flat) & (flat >= lo) & (flat <= hi))
        if bad.any():
            raise InputError(f"x = {float(flat[bad][0])!r} is outside the domain [{lo!r}, {hi!r}]")
        lower, upper, holes = self.boundary_values(flat)
        # At a sample, the sample itself: a spline at its last knot is only
        # right to rounding, which can swallow a component thinner than that.
        k = np.minimum(np.searchsorted(self.x, flat), len(self.x) - 1)
        sets = [self._samples[k[i]] if self.x[k[i]] == flat[i] else
                section_from_boundaries(lower[i], upper[i], [(g[i], h[i]) for inside, g, h in holes if inside[i]])
                for i in range(len(flat))]
        return sets[0] if xs.ndim == 0 else sets

    def boundary_values(self, x: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64], list]:
        """All boundary functions at x, for drawing and for export.

        Parameters
        ----------
        x : (n,) float

        Returns
        -------
        lower, upper : (n,) float
        holes : list of (inside, g, h)
            Per hole: (n,) bool where the hole is defined, and its lower and
            upper boundaries there (NaN elsewhere).
        """
        x = np.asarray(x, dtype=np.float64)
        holes = []
        for hole in self.holes:
            inside = (x >= hole.start) & (x <= hole.stop)
            g = np.full(x.shape, np.nan)
            h = np.full(x.shape, np.nan)
            g[inside] = hole.lower(x[inside])
            h[inside] = hole.upper(x[inside])
            holes.append((inside, g, h))
        return self.lower(x), self.upper(x), holes


def section_from_boundaries(lower: float, upper: float, cuts: Sequence[tuple[float, float]]) -> IntervalSet:
    """The section of a graph at one x by §2.1.1: ``[lower, upper]`` less the open holes.

    Parameters
    ----------
    lower, upper : float
        The graph's boundaries at x.
    cuts : sequence of (g, h)
        The lower and upper boundaries at x of the holes defined there.

    Returns
    -------
    IntervalSet
        (2.8) when the holes are apart and inside ``[lower, upper]``, and
        defined when interpolated holes run into each other or out of it;
        where the boundaries crossed, the point where they meet.
    """
    merged = []
    spans = ((min(max(g, lower), upper), min(max(h, lower), upper)) for g, h in cuts)
    for g, h in sorted((g, h) for g, h in spans if g < h):
        if merged and g < merged[-1][1]:
            merged[-1][1] = max(merged[-1][1], h)
        else:
            merged.append([g, h])
    lefts = [lower] + [h for _, h in merged]
    rights = [g for g, _ in merged] + [upper]
    pieces = [(a, b) for a, b in zip(lefts, rights) if a <= b]
    if not pieces:
        mid = 0.5 * (lower + upper)
        pieces = [(mid, mid)]
    return IntervalSet(pieces)


def interpolate_sections(x: ArrayLike, samples: Sequence[IntervalSet | ArrayLike],
                         method: Literal["spline", "metric-polynomial", "holder"] = "spline", *,
                         domain: tuple[float, float] | None = None,
                         empty_at: tuple[float | None, float | None] = (None, None), k: int = 4, r: int = 4,
                         chain_limit: int = 10_000) -> SetInterpolant:
    """Interpolate a set-valued function from its 1D sections.

    Parameters
    ----------
    x : (N + 1,) float
        Strictly increasing sample positions: the roots of a Chebyshev
        polynomial for ``"metric-polynomial"`` (any increasing positions
        work, with the usual Runge caveat), equally spaced for the other two
        (the paper's setting; uneven spacing is accepted).
    samples : sequence of IntervalSet (or of interval lists)
        ``F(x_i)``, each non-empty.
    method : {"spline", "metric-polynomial", "holder"}
        Splines through the boundary values with a PCT located from four
        samples (the default), the metric polynomial along significant
        chains, or Hölder holes (``docs/interpolation.md``).
    domain : (float, float), optional
        The interval ``[a, b]`` of F, containing every x (the roots of a
        Chebyshev polynomial do not reach its ends). Default: ``[x_0, x_N]``.
        Beyond the samples the interpolants extrapolate, and a hole present
        in the first or last sample reaches the end of the domain.
    empty_at : (float or None, float or None), optional
        Positions before the first and after the last sample where F is
        empty (the next sections of a stack that do not reach this row).
        The graph's lower and upper boundaries then meet between, at a
        point located like a PCT, and the domain ends there (``ends``).
        Spline and holder methods only.
    k : int, optional
        ``"holder"`` only: samples per side of the hole in the polynomial
        ``p_{2k-1}(y)`` that locates a PCT (error ``O(Δ^(k - 1/2))``).
    r : int, optional
        ``"holder"`` only: terms past the constant in the local expansions
        ``P`` and ``Q`` in powers of ``(x - c)**(1/2)``.
    chain_limit : int, optional
        ``"metric-polynomial"`` only: the most significant metric chains
        walked out of the tree; past it, a boundary without a chain is
        extended as in the proof of Theorem 3.3 (the same chains, found
        another way).

    Returns
    -------
    SetInterpolant
        ``F~``, with ``F~(x_i) == F(x_i)``.

    Raises
    ------
    ValueError
        If x is not strictly increasing and finite, if the counts differ,
        if there are fewer than two samples or a sample is not a set, or if
        the method or its parameters are unknown.

    Notes
    -----
    Holes are followed from sample to sample by their gaps: a gap continues
    a gap of the previous sample that it overlaps, when neither overlaps
    another. A hole of ``"spline"`` or ``"holder"`` with too few samples for
    its PCT estimate (4 for the cubic intersection) falls back to the §3
    estimate, halfway across the hole one sample outside it, and a hole
    with no more than ``max(k, r)`` samples falls back from ``"holder"`` to
    ``"spline"``.
    """
    x, samples = _checked(x, samples, method, k, r)
    if domain is None:
        domain = (float(x[0]), float(x[-1]))
    domain = tuple(float(v) for v in domain)
    if len(domain) != 2 or not domain[0] <= x[0] or not x[-1] <= domain[1]:
        raise InputError(f"domain {domain!r} must contain every x, [{x[0]!r}, {x[-1]!r}]")
    before, after = empty_at
    if before is not None and not before < x[0] or after is not None and not after > x[-1]:
        raise InputError(f"empty_at {empty_at!r} must lie outside the samples, [{x[0]!r}, {x[-1]!r}]")
    if (before, after) != (None, None) and method == "metric-polynomial":
        raise InputError("empty_at needs the spline or holder method")
    holes = _track_holes(samples)
    if method == "metric-polynomial":
        return _metric_polynomial(x, samples, holes, domain, chain_limit)

    def fit(x, hole):
        return _holder_hole(x, hole, k, r) if method == "holder" and hole.count > max(k, r) else _spline_hole(x, hole)

    # The graph itself is fitted as a hole between l and u, so that where F
    # vanishes just past the samples its end is located like a PCT.
    outer_x = np.concatenate([[before] if before is not None else [], x, [after] if after is not None else []])
    outer = fit(outer_x, _HoleSamples(int(before is not None), [s.intervals[0, 0] for s in samples],
                                      [s.intervals[-1, 1] for s in samples]))
    domain = (outer.start if before is not None else domain[0], outer.stop if after is not None else domain[1])
    fitted = [_to_domain(fit(x, hole), x, domain) for hole in holes]
    return SetInterpolant(x, samples, method, outer.lower, outer.upper, fitted, domain=domain,
                          ends=(outer.left_pct, outer.right_pct))


def _to_domain(hole, x, domain):
    """A hole open at an end of the samples reaches that end of the domain."""
    start = domain[0] if hole.left_pct is None else hole.start
    stop = domain[1] if hole.right_pct is None else hole.stop
    return Hole(start, stop, hole.lower, hole.upper, hole.left_pct, hole.right_pct, hole.samples)


def _checked(x, samples, method, k, r):
    if method not in METHODS:
        raise InputError(f"unknown method {method!r}: use one of {', '.join(METHODS)}")
    x = np.asanyarray(x, dtype=np.float64)
    if x.ndim != 1 or len(x) < 1:
        raise InputError(f"x must be a 1D array of positions, got shape {x.shape}")
    if not np.isfinite(x).all():
        raise InputError(f"x[{int(np.flatnonzero(~np.isfinite(x))[0])}] is not finite")
    steps = np.diff(x)
    if (steps <= 0).any():
        i = int(np.flatnonzero(steps <= 0)[0]) + 1
        raise InputError(f"x must be strictly increasing: x[{i}] = {x[i]!r} follows {x[i - 1]!r}")
    samples = list(samples)
    if len(samples) != len(x):
        raise InputError(f"{len(x)} positions but {len(samples)} samples")
    sets = []
    for i, s in enumerate(samples):
        try:
            sets.append(s if isinstance(s, IntervalSet) else IntervalSet(s))
        except InputError as exc:
            raise InputError(f"sample {i}: {exc}") from None
    if int(k) != k or k < 2:
        raise InputError(f"k must be an integer of at least 2, got {k!r}")
    if int(r) != r or r < 1:
        raise InputError(f"r must be a positive integer, got {r!r}")
    return x, sets


# -- following the holes ---------------------------------------------------


@dataclass
class _HoleSamples:
    first: int          # first sample inside the hole
    lower: list         # g(x_i), i = first, first + 1, ...
    upper: list         # h(x_i)

    @property
    def count(self):
        return len(self.lower)

    @property
    def last(self):
        return self.first + self.count - 1

    def end(self, side, count):
        """The ``count`` samples at one end: their indices and g and h there."""
        if side == "left":
            return np.arange(self.first, self.first + count), self.lower[:count], self.upper[:count]
        return np.arange(self.last - count + 1, self.last + 1), self.lower[-count:], self.upper[-count:]

    def outside(self, side):
        """The sample just outside the hole on one side, and its APCT value (§3): halfway across the hole."""
        k = 0 if side == "left" else -1
        return (self.first - 1 if side == "left" else self.last + 1), 0.5 * (self.lower[k] + self.upper[k])


def _track_holes(samples):
    """The holes of the graph, from the gaps of consecutive samples."""
    holes, open_ = [], {}  # open_: gap index in the previous sample -> hole
    previous = np.empty((0, 2))
    for i, s in enumerate(samples):
        gaps = s.holes()
        # a gap continues the previous one it overlaps, if that is one-to-one
        overlap = (previous[:, None, 0] < gaps[None, :, 1]) & (gaps[None, :, 0] < previous[:, None, 1])
        one_to_one = overlap & (overlap.sum(axis=0, keepdims=True) == 1) & (overlap.sum(axis=1, keepdims=True) == 1)
        now = {}
        for j, (g, h) in enumerate(gaps):
            before = np.flatnonzero(one_to_one[:, j])
            if before.size:
                hole = open_[int(before[0])]
            else:
                hole = _HoleSamples(i, [], [])
                holes.append(hole)
            hole.lower.append(float(g))
            hole.upper.append(float(h))
            now[j] = hole
        open_, previous = now, gaps
    return holes


# -- §3: significant metric chains and polynomials --------------------------


def _layers(samples):
    """T_i of (3.4): the discrete samples, the APCTs and the extended PCT points.

    Returns per sample the node values, sorted, and which of them are APCTs
    or their extensions (the others are ends of intervals).
    """
    n = len(samples)
    mids = [s.holes().mean(axis=1) for s in samples]
    pct = [set() for _ in range(n)]
    for i in range(n):
        for j in (i - 1, i + 1):
            if 0 <= j < n:
                inside = mids[j][samples[i].contains(mids[j])] if len(mids[j]) else []
                for p in inside:
                    # the APCT and its extension while it stays inside the set
                    step = i - j
                    m = i
                    while 0 <= m < n and samples[m].contains(p):
                        pct[m].add(float(p))
                        m += step
    layers = []
    for i, s in enumerate(samples):
        ends = s.intervals.ravel()
        extra = np.array(sorted(pct[i] - set(ends.tolist())))
        values = np.concatenate([ends, extra])
        is_pct = np.concatenate([np.zeros(len(ends), bool), np.ones(len(extra), bool)])
        order = np.argsort(values, kind="stable")
        layers.append((values[order], is_pct[order]))
    return layers


def _nearest(values, points, tol):
    """For each point, a mask over values of those nearest to it."""
    d = np.abs(points[:, None] - values[None, :])
    return d <= d.min(axis=1, keepdims=True) + tol


def _metric_pairs(t0, t1, f0, f1):
    """Edges (a, b) between layers: metric pairs of T_i, T_i+1 that are metric pairs of F_i, F_i+1."""
    scale = max(1.0, float(np.abs(t0).max()), float(np.abs(t1).max()))
    slack = tol.INTERP_RTOL * scale
    forward = _nearest(t1, t0, slack)            # b nearest in T1 to a
    backward = _nearest(t0, t1, slack).T         # a nearest in T0 to b
    gap = np.abs(t0[:, None] - t1[None, :])
    f_forward = gap <= f1.distance(t0)[:, None] + slack
    f_backward = gap <= f0.distance(t1)[None, :] + slack
    return (forward | backward) & (f_forward | f_backward)


def _graph(samples):
    """The layers T_i and the metric pairs between consecutive ones: the tree's nodes and edges."""
    layers = _layers(samples)
    edges = [_metric_pairs(layers[i][0], layers[i + 1][0], samples[i], samples[i + 1])
             for i in range(len(samples) - 1)]
    return layers, edges


def _significant_chains(samples, layers, edges, limit):
    """Every significant metric chain (3.4): the root-to-leaf paths of the tree (Algorithm 2).

    Returns a list of (N + 1,) arrays, at most ``limit`` of them: the tree
    can branch at every tie of nearest points, and the paper notes that more
    than one chain per boundary is non-generic.
    """
    chains = []
    last = len(layers) - 1
    # depth-first, one stack entry per partial path: (layer, node, path so far)
    todo = [(0, node, ()) for node in reversed(range(len(layers[0][0])))]
    while todo and len(chains) < limit:
        i, node, path = todo.pop()
        path = path + (layers[i][0][node],)
        if i == last:
            chains.append(np.array(path))
            continue
        todo.extend((i + 1, int(nxt), path) for nxt in reversed(np.flatnonzero(edges[i][node])))
    return chains


def _chain_through(tree, samples, hole, side):
    """A significant metric chain along one boundary of a hole (step 4), or None.

    It runs through the boundary's samples and, one sample outside the hole
    on each side, through the hole's APCT where there is one, so that the
    two boundaries close the hole there.
    """
    own = np.asarray(hole.lower if side == "lower" else hole.upper)
    ends = [hole.outside(side) for side in ("left", "right")]
    ends = [(i, p) for i, p in ends if 0 <= i < len(samples) and samples[i].contains(p)]
    for chain in tree:
        if np.array_equal(chain[hole.first:hole.last + 1], own) and all(chain[i] == p for i, p in ends):
            return chain
    return None


def _extended_chain(samples, layers, edges, hole, side):
    """The significant metric chain through one boundary of a hole (§3.3).

    Inside the hole it is the boundary's samples; one sample out it takes the
    hole's APCT (halfway across the hole), then the APCT's extensions while
    they stay inside the set, and where an extension leaves the set it
    follows the metric pair to the nearest boundary, then that boundary.
    """
    n = len(samples)
    values = np.full(n, np.nan)
    own = hole.lower if side == "lower" else hole.upper
    values[hole.first:hole.last + 1] = own
    for step, end in ((-1, "left"), (1, "right")):
        j, apct = hole.outside(end)
        if not 0 <= j < n:
            continue
        current = apct if samples[j].contains(apct) else _project(samples[j], apct)
        values[j] = current
        boundary = None
        while True:
            k = j + step
            if not 0 <= k < n:
                break
            vk, is_pct = layers[k]
            if boundary is None and np.any(is_pct & (vk == current)):
                nxt = current            # the extended PCT point
            elif boundary is not None:
                nxt = _follow(samples[k], boundary, current)
            else:
                # the extension left the set: the metric pair to the nearest boundary
                vj = layers[j][0]
                a = int(np.argmin(np.abs(vj - current)))
                pair = edges[j][a] if step > 0 else edges[k][:, a]
                candidates = vk[pair] if pair.any() else vk
                nxt = float(candidates[np.argmin(np.abs(candidates - current))])
                boundary = _end_kind(samples[k], nxt)
            values[k] = nxt
            current, j = nxt, k
    return values


def _project(s, y):
    """The point of the set nearest to y (the lower one on a tie)."""
    ends = s.intervals.ravel()
    if s.contains(y):
        return float(y)
    return float(ends[np.argmin(np.abs(ends - y))])


def _end_kind(s, y):
    """Whether y is a left (0) or a right (1) end of an interval of the set."""
    idx = np.argwhere(s.intervals == y)
    return int(idx[0][1]) if len(idx) else 0


def _follow(s, kind, y):
    """The end of the same kind (left or right) in s nearest to y: a boundary followed."""
    ends = s.intervals[:, kind]
    return float(ends[np.argmin(np.abs(ends - y))])


def _metric_polynomial(x, samples, holes, domain, chain_limit):
    layers, edges = _graph(samples)
    tree = _significant_chains(samples, layers, edges, chain_limit)
    chains = {"lower": np.array([s.intervals[0, 0] for s in samples]),
              "upper": np.array([s.intervals[-1, 1] for s in samples])}
    fitted = []
    for number, hole in enumerate(holes):
        g, h = (_chain_through(tree, samples, hole, side) for side in ("lower", "upper"))
        g = _extended_chain(samples, layers, edges, hole, "lower") if g is None else g
        h = _extended_chain(samples, layers, edges, hole, "upper") if h is None else h
        chains[f"hole {number} lower"], chains[f"hole {number} upper"] = g, h
        n, m = hole.first, hole.last
        # the hole closes at its APCTs, where both chains meet; where they do
        # not (a gap that opens from outside the set, beyond the paper's
        # class) it starts at its first sample, so that F~ still interpolates
        left = right = None
        start, stop = domain
        if n > 0:
            closes = g[n - 1] == h[n - 1]
            start = x[n - 1] if closes else x[n]
            left = (float(x[n - 1]), float(g[n - 1])) if closes else None
        if m + 1 < len(x):
            closes = g[m + 1] == h[m + 1]
            stop = x[m + 1] if closes else x[m]
            right = (float(x[m + 1]), float(g[m + 1])) if closes else None
        fitted.append(Hole(float(start), float(stop), BarycentricInterpolator(x, g), BarycentricInterpolator(x, h),
                           left, right, (n, m)))
    return SetInterpolant(x, samples, "metric-polynomial", BarycentricInterpolator(x, chains["lower"]),
                          BarycentricInterpolator(x, chains["upper"]), fitted, chains, domain)


# -- §4: PCTs where cubic interpolants meet, not-a-knot splines --------------


def _spline(x, y):
    return CubicSpline(np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64), bc_type="not-a-knot")


def _outside_estimate(x, hole, side):
    """The §3 PCT estimate: one sample outside the hole, halfway across it."""
    i, apct = hole.outside(side)
    return float(x[i]), apct


def _next_interval(x, hole, side):
    """The sample interval between the hole's end sample and the next one out: where the PCT is (Lemma 4.1)."""
    return (x[hole.first - 1], x[hole.first]) if side == "left" else (x[hole.last], x[hole.last + 1])


def _cubic_pct(x, hole, side):
    """Where the cubic interpolants of g and h at the hole's four end samples meet (§4.2, step 2).

    The root nearest the hole in the sample interval just outside it, or
    the §3 estimate when there is none there (Lemma 4.1: the PCT is in that
    interval) or there are fewer than four samples.
    """
    if hole.count < 4:
        return _outside_estimate(x, hole, side)
    idx, g, h = hole.end(side, 4)
    lo, hi = _next_interval(x, hole, side)
    # local coordinates keep the 4 x 4 Vandermonde systems well conditioned
    centre, scale = x[idx].mean(), hi - lo
    s = (x[idx] - centre) / scale
    pg = np.polynomial.Polynomial.fit(s, g, 3, domain=[-1, 1], window=[-1, 1])
    ph = np.polynomial.Polynomial.fit(s, h, 3, domain=[-1, 1], window=[-1, 1])
    roots = (ph - pg).roots()
    roots = roots[np.abs(roots.imag) <= tol.INTERP_RTOL * max(1.0, np.abs(roots).max())].real * scale + centre
    # The hole is open at its end sample, so the PCT is short of it (a root
    # there is a hole narrower than rounding, and a knot twice over).
    inside = (roots >= lo) & (roots < hi) if side == "left" else (roots > lo) & (roots <= hi)
    roots = roots[inside]
    if not len(roots):
        return _outside_estimate(x, hole, side)
    c = float(roots.max() if side == "left" else roots.min())
    return c, float(pg((c - centre) / scale))


def _hole_knots(x, hole, left, right):
    xs = list(x[hole.first:hole.last + 1])
    g, h = list(hole.lower), list(hole.upper)
    if left is not None:
        xs, g, h = [left[0]] + xs, [left[1]] + g, [left[1]] + h
    if right is not None:
        xs, g, h = xs + [right[0]], g + [right[1]], h + [right[1]]
    return np.array(xs), np.array(g), np.array(h)


def _spline_hole(x, hole):
    left = _cubic_pct(x, hole, "left") if hole.first > 0 else None
    right = _cubic_pct(x, hole, "right") if hole.last + 1 < len(x) else None
    xs, g, h = _hole_knots(x, hole, left, right)
    if len(xs) == 1:  # a hole seen in one sample at an end of the range
        return Hole(float(xs[0]), float(xs[0]), _constant(g[0]), _constant(h[0]), left, right,
                    (hole.first, hole.last))
    return Hole(float(xs[0]), float(xs[-1]), _spline(xs, g), _spline(xs, h), left, right, (hole.first, hole.last))


def _constant(value):
    return lambda x: np.full(np.shape(x), value, dtype=np.float64)


# -- §5: holes of Hölder type -------------------------------------------------


def _reflected_pct(x, hole, side, k):
    """The PCT as the extremum of p_{2k-1}(y) through the reflected samples (§5.2, step 3)."""
    idx, g, h = hole.end(side, k)
    xs = x[idx]
    ys = np.concatenate([g, h])
    if np.diff(np.sort(ys)).min() <= tol.INTERP_RTOL * max(1.0, np.abs(ys).max()):
        return _outside_estimate(x, hole, side)  # a hole too thin to be a curve through distinct y
    far = -1 if side == "left" else 0  # the sample farthest from the PCT
    span = sorted([g[far], h[far]])
    p = np.polynomial.Polynomial.fit(ys, np.concatenate([xs, xs]), 2 * k - 1)
    # Symmetric samples make the odd coefficients rounding noise: a leading
    # coefficient that small puts one root far out and leaves the other to
    # the eigenvalue solver's error at that scale (hundredths here).
    slope = p.deriv()
    candidates = slope.trim(tol.INTERP_ROOT_IMAG * np.abs(slope.coef).max()).roots()
    candidates = candidates[np.abs(candidates.imag) <= tol.INTERP_ROOT_IMAG].real
    candidates = np.concatenate([candidates[(candidates >= span[0]) & (candidates <= span[1])], span])
    values = p(candidates)
    best = int(np.argmin(values) if side == "left" else np.argmax(values))
    px, py = float(values[best]), float(candidates[best])
    # the PCT lies between the hole's end sample and the next (Lemma 4.1)
    lo, hi = _next_interval(x, hole, side)
    inside = (lo <= px < hi) if side == "left" else (lo < px <= hi)
    return (px, py) if inside else _outside_estimate(x, hole, side)


def _root_expansion(centre, xs, ys, sign):
    """``sum_j a_j |x - centre|^(j/2)`` through (centre, ys[0]) and (xs, ys[1:])."""
    s = np.sqrt(np.abs(np.concatenate([[centre], xs]) - centre))
    scale = s.max()
    coef = np.linalg.solve(np.vander(s / scale, len(s), increasing=True), ys)

    def expansion(x):
        t = np.sqrt(np.clip(sign * (np.asarray(x, dtype=np.float64) - centre), 0.0, None)) / scale
        return np.polynomial.polynomial.polyval(t, coef)

    return expansion


def _holder_hole(x, hole, k, r):
    left = _reflected_pct(x, hole, "left", k) if hole.first > 0 else None
    right = _reflected_pct(x, hole, "right", k) if hole.last + 1 < len(x) else None
    xs, g, h = _hole_knots(x, hole, left, right)
    inner = x[hole.first:hole.last + 1]
    boundaries = []
    for values, samples in ((g, hole.lower), (h, hole.upper)):
        parts = []
        if left is not None:
            parts.append(_root_expansion(left[0], inner[:r], np.concatenate([[left[1]], samples[:r]]), +1))
        if right is not None:
            parts.append(_root_expansion(right[0], inner[-r:][::-1],
                                         np.concatenate([[right[1]], samples[-r:][::-1]]), -1))

        def singular(t, parts=parts):
            return sum((p(t) for p in parts), np.zeros(np.shape(t)))

        smooth = _spline(xs, values - singular(xs))
        boundaries.append(lambda t, smooth=smooth, singular=singular: smooth(t) + singular(t))
    return Hole(float(xs[0]), float(xs[-1]), boundaries[0], boundaries[1], left, right, (hole.first, hole.last))
