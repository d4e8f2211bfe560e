"""Where an object ends: what lies beyond the first and last section of a run.

A run of sections shows an object from its first to its last section, and
the object ends somewhere beyond each of them, before the next section
(which is empty, or missing at the end of the stack). Three end models
(``docs/ends.md`` states every assumption, with pictures):

* ``"flat"``: the object ends at the section itself, with a flat cap.
* ``"half"``: the end section goes on for half the distance to the next
  section (half the stack's spacing where there is none): the convention
  of radiotherapy planning systems.
* ``"close"`` (default): every part of the end section closes at its own
  estimated tip. Near a smooth end a section's area falls like the
  distance to the tip (its size like the square root), so the tip is the
  zero of the part's area law: the parabola through the areas of the part
  in its last three sections. With two sections only, it is the parabola
  through both whose two tips lie one gap apart in all, the mean of a
  random offset; with one, a lens as high as the part is wide, at most half
  the spacing to either side. A part whose sections do not shrink towards
  the end, or whose law puts the tip well beyond the next section, ends
  flat; a tip beyond the next section is brought back before it. Between
  the section and the tip, the sections are the section shrunk towards its
  core, with the weight w = sqrt(area law), so that near the tip they
  follow the square-root profile: towards a point (a homothety) when the
  part is star-shaped about its centre, towards its skeleton otherwise,
  so a non-convex part thins inside its own footprint. (A skeleton core's
  area scales with w, a point's with w², so the law is fitted to the
  areas squared for a skeleton core.) Under ``"close"`` a hole that ends
  between two sections of a run, and a part that the links continue in
  nothing, close the same way between them (:func:`close_between`), and
  every merge and split is recorded with its saddle, the z where the
  refined sections part (the links' bodies put it there).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from scipy import ndimage as ndi

from ._label import label
from ._links import LINK_DISTANCE, branches, groups, parts_of
from ._tolerances import (
    AREA_RATIO_RTOL,
    CAP_LAYER_RTOL,
    END_FOOTPRINT_MARGIN,
    END_STAR_LEAK,
    LENGTH_FLOOR,
    SPECK_PIXELS,
    TIP_DEPTH_RTOL,
    TIP_MARGIN,
    TIP_MIN,
    TIP_SLACK,
)
from ._workers import Workers
from .errors import InputError
from .records import EndCap, Ends
from .section import Section, hole_labels
from .stack import SliceStack, is_absent

if TYPE_CHECKING:
    from concurrent.futures import Executor

__all__ = ["ENDS", "check_ends", "cap_ends", "close_between"]

#: The end models, the default first.
ENDS = ("close", "half", "flat")


def check_ends(ends: str) -> str:
    """Refuse an unknown end model.

    Parameters
    ----------
    ends : str
        One of :data:`ENDS`.

    Returns
    -------
    str
        ``ends`` itself.

    Raises
    ------
    InputError
        If it is not one of them.

    Examples
    --------
    >>> check_ends("half")
    'half'
    """
    if ends not in ENDS:
        raise InputError(f"ends must be one of {', '.join(repr(e) for e in ENDS)}; got {ends!r}")
    return ends


class _Law(NamedTuple):
    """The area of a part beyond its end section, relative to the section's:
    q(d) = 1 + c1 d + c2 d² for d (the distance out from the section) in
    [0, depth], q(depth) = 0; depth 0 is a flat end."""

    depth: float
    c1: float
    c2: float
    rule: str

    def weights(self, d):
        """w(d) = sqrt(q(d)) in [0, 1], non-increasing in d."""
        d = np.asarray(d, dtype=np.float64)
        q = np.clip(1.0 + self.c1 * d + self.c2 * d * d, 0.0, 1.0)
        return np.where(d >= self.depth, 0.0, np.sqrt(q))


_FLAT = _Law(0.0, 0.0, 0.0, "flat: the sections do not shrink towards the end")


def _smallest_root(c1, c2):
    """The smallest positive d with 1 + c1 d + c2 d² = 0 (None if none)."""
    if abs(c2) < LENGTH_FLOOR:
        return -1.0 / c1 if c1 < 0 else None
    disc = c1 * c1 - 4.0 * c2
    if disc < 0:
        return None
    roots = [r for r in ((-c1 - s * np.sqrt(disc)) / (2.0 * c2) for s in (1.0, -1.0)) if r > 0]
    return min(roots) if roots else None


def _squeezed(c1, c2, root, bound, rule):
    """The law with its tip at ``root``, brought back before ``bound`` when
    it lies beyond (the next section is empty there)."""
    depth = min(root, (1.0 - TIP_MARGIN) * bound)
    k = root / depth
    if root > bound:
        rule += ", brought back before the next section"
    return _Law(float(depth), c1 * k, c2 * k * k, rule)


def _trend_law(chain, bound):
    """The law of a part from its relative areas ``chain``: ``[(d, q)]``
    with d <= 0 the signed distances of the part's sections from its end
    section (d = 0, q = 1 first), nearest first."""
    if len(chain) >= 3:
        (d1, q1), (d2, q2) = chain[1], chain[2]
        if q1 <= 1.0:
            return _FLAT
        # q = 1 + c1 d + c2 d² through (d1, q1), (d2, q2)
        c2 = ((q2 - 1.0) / d2 - (q1 - 1.0) / d1) / (d2 - d1)
        c1 = (q1 - 1.0) / d1 - c2 * d1
        root = _smallest_root(c1, c2)
        if root is not None and root <= TIP_SLACK * bound:
            return _squeezed(c1, c2, root, bound, "trend of the last three sections")
    if len(chain) >= 2:
        d1, q1 = chain[1]
        if q1 <= 1.0:
            return _FLAT
        c1 = (q1 - 1.0) / d1
        root = -1.0 / c1
        if root <= TIP_SLACK * bound:
            return _squeezed(c1, 0.0, root, bound, "trend of the last two sections")
    return _Law(0.0, 0.0, 0.0, "flat: the trend puts no tip before the next section")


def _pair_law(q_other, gap, bound):
    """The law of a part shown by two sections only, ``gap`` apart, the
    other's area ``q_other`` times this one's: the parabola through both
    whose tips lie one gap apart in all (the mean, over random offsets, of
    how far an object goes on beyond its sections)."""
    rho = 1.0 / q_other  # this end's area over the other's
    if abs(1.0 - rho) < AREA_RATIO_RTOL:
        d0 = 0.5 * gap
    else:
        d0 = gap * (1.0 - np.sqrt(1.0 - rho * (1.0 - rho))) / (1.0 - rho)
    far = 2.0 * gap - d0  # the other root, behind: the gap and the other end's tip
    c1, c2 = 1.0 / far - 1.0 / d0, -1.0 / (d0 * far)
    return _squeezed(c1, c2, float(d0), bound, "two sections: tips one gap apart in all")


def _lens_law(radius, bound):
    """The law of a part shown by one section: half a lens as high as the
    part's equivalent radius, at most half the bound."""
    height = min(radius, 0.5 * bound)
    return _Law(float(height), 0.0, -1.0 / height ** 2, "one section: a lens as high as the part is wide")


def _chain(stack, order, mask, follow, share_of=None):
    """``[(d, q)]`` of a part or hole (``mask``, of the section
    ``order[0]``) and of what ``follow(i, current)`` finds it continues in
    (a mask, or None where it stops) in the sections ``order[1:]``, as far
    as it goes. ``share_of(piece)`` is the fraction of the first piece's
    area that is the part's own (a piece that continues other parts of the
    section too is split between them)."""
    z0, a0 = stack.z[order[0]], np.count_nonzero(mask)
    out, current, share = [(0.0, 1.0)], mask, 1.0
    for k, i in enumerate(order[1:]):
        following = follow(i, current)
        if following is None:
            break
        current = following
        if k == 0 and share_of is not None:
            share = share_of(current)
        out.append((-abs(float(stack.z[i] - z0)), share * np.count_nonzero(current) / a0))
    return out


def _part_follower(stack):
    """``follow`` for :func:`_chain` of a part: the parts its links continue it in."""
    return lambda i, current: _linked(parts_of(current), parts_of(stack.sections[i].mask), stack.grid.spacing)


def _hole_follower(holes_of):
    """``follow`` for :func:`_chain` of a hole: the holes that overlap it."""
    def follow(i, current):
        touching = [h for h in holes_of(i) if (h & current).any()]
        return np.logical_or.reduce(touching) if touching else None
    return follow


def _linked(pa, pb, spacing):
    """The mask of the parts of ``pb`` in a group with a part of ``pa``
    (None if there are none)."""
    found = [gb for ga, gb in groups(pa, pb, spacing, LINK_DISTANCE) if ga and gb]
    if not found:
        return None
    return pb.mask(sorted({j for gb in found for j in gb}))


class _Core(NamedTuple):
    """What a part closes towards: a point, or its skeleton."""

    point: tuple  #: (row, col) of the centre, or None for a skeleton core
    skeleton: np.ndarray = None  #: bool mask, 4-connected
    reach: np.ndarray = None  #: every pixel's distance to its nearest skeleton pixel
    medial: np.ndarray = None  #: the part's half width at that skeleton pixel

    @property
    def power(self):
        """How the area scales with the weight w: w² towards a point, w
        towards a skeleton (the widths shrink, the length stays)."""
        return 2 if self.point is not None else 1


def _core(part, spacing):
    """Its centre when the part is star-shaped about it (the homothety
    towards it stays inside), else its skeleton."""
    from skimage.morphology import skeletonize

    rows, cols = np.nonzero(part)
    centre = (int(round(rows.mean())), int(round(cols.mean())))
    if not part[centre]:
        inside = ndi.distance_transform_edt(part)
        centre = np.unravel_index(int(np.argmax(inside)), part.shape)
    centre = (int(centre[0]), int(centre[1]))
    leak = max(np.count_nonzero(_homothety(part, centre, w) & ~part) for w in (0.25, 0.5, 0.75))
    if leak <= END_STAR_LEAK * rows.size:
        return _Core(centre)
    skeleton = _four_connected(skeletonize(part), part)
    reach, (ri, rj) = ndi.distance_transform_edt(~skeleton, sampling=spacing, return_indices=True)
    half_width = ndi.distance_transform_edt(part, sampling=spacing)
    return _Core(None, skeleton, reach, half_width[ri, rj])


def _four_connected(skeleton, part):
    """The skeleton with a pixel added at every step it takes only
    diagonally (inside the part where one of the two fits): a line of
    pixels that touch at corners only is ambiguous to marching cubes."""
    out = skeleton.copy()
    for a, b, c, d in (((slice(None, -1), slice(None, -1)), (slice(1, None), slice(1, None)),
                        (slice(1, None), slice(None, -1)), (slice(None, -1), slice(1, None))),
                       ((slice(None, -1), slice(1, None)), (slice(1, None), slice(None, -1)),
                        (slice(None, -1), slice(None, -1)), (slice(1, None), slice(1, None)))):
        corner = skeleton[a] & skeleton[b] & ~skeleton[c] & ~skeleton[d]
        first = corner & part[c]
        out[c] |= first
        out[d] |= corner & ~first
    return out


def _homothety(part, centre, w):
    """The pixels whose centres are w·a + (1 - w)·centre for some a in the part."""
    out = np.zeros_like(part)
    rows, cols = np.nonzero(part)
    lo = np.floor(np.array(centre) + w * (np.array([rows.min(), cols.min()]) - centre)).astype(int)
    hi = np.ceil(np.array(centre) + w * (np.array([rows.max(), cols.max()]) - centre)).astype(int) + 1
    lo, hi = np.maximum(lo, 0), np.minimum(hi, part.shape)
    if w > 0:
        ii, jj = np.mgrid[lo[0]:hi[0], lo[1]:hi[1]]
        si = np.rint(centre[0] + (ii - centre[0]) / w).astype(int)
        sj = np.rint(centre[1] + (jj - centre[1]) / w).astype(int)
        ok = (si >= 0) & (si < part.shape[0]) & (sj >= 0) & (sj < part.shape[1])
        hit = np.zeros(ii.shape, bool)
        hit[ok] = part[si[ok], sj[ok]]
        out[lo[0]:hi[0], lo[1]:hi[1]] = hit
    out[centre] = True
    return out


def _shrunk(part, core, w):
    """The part averaged with its core at weight w (1: the part, 0: the
    core). Towards a skeleton, every pixel is pulled towards its nearest
    skeleton pixel: it stays while its distance there is at most w times
    the part's half width there."""
    if w >= 1.0:
        return part
    if core.point is not None:
        return _homothety(part, core.point, w)
    return core.skeleton | (part & (core.reach <= w * core.medial))


def _depths(law, samples):
    """Distances from the section of the cap's sections, ``samples`` steps
    of w and ``samples`` steps of d merged: even steps of w are dense near
    the tip, where the square-root profile is steep, and even steps of d
    where it is flat (a lens near its middle)."""
    d = np.linspace(0.0, law.depth, 2049)
    w = np.minimum.accumulate(law.weights(d))
    w[-1] = 0.0
    by_weight = np.interp(1.0 - np.arange(1, samples + 1) / samples, w[::-1], d[::-1])
    by_depth = law.depth * np.arange(1, samples + 1) / samples
    out = np.unique(np.concatenate([by_weight, by_depth]))
    keep = np.concatenate([np.diff(out) > 1e-3 * law.depth, [True]])  # the tip stays
    return out[keep]


class _End(NamedTuple):
    """One end of one run of the stack: its section and where it may reach."""

    run: int
    side: str  #: "first" or "last"
    index: int  #: of the end section in the input stack
    order: list  #: input section indices from the end inwards, within the run
    bound: float  #: distance to the next section beyond (or the spacing; inf for a lone section)
    length: int  #: sections in the run


def _ends_of(stack):
    """Every end of every run of the input stack."""
    z = stack.z
    gaps = np.diff(z)
    spacing = float(np.median(gaps)) if gaps.size else np.inf
    out = []
    for r, (start, stop) in enumerate(stack.runs()):
        below = float(z[start] - z[start - 1]) if start > 0 else spacing
        above = float(z[stop] - z[stop - 1]) if stop < len(z) else spacing
        inward = list(range(start, stop))
        out.append(_End(r, "first", start, inward[:3], below, stop - start))
        out.append(_End(r, "last", stop - 1, inward[::-1][:3], above, stop - start))
    return out


def _law(stack, core, chain, mask, bound, *, pair=False):
    """The close model's law of a part or hole from its ``chain``, in
    w² = (the weight towards its core)²: its areas, squared for a skeleton
    core. ``pair``: the run has two sections only."""
    chain = [(d, q ** (2 / core.power)) for d, q in chain]
    if len(chain) == 1:
        law = _lens_law(float(np.sqrt(np.count_nonzero(mask) * float(np.prod(stack.grid.spacing)) / np.pi)), bound)
    elif pair:
        law = _pair_law(chain[1][1], -chain[1][0], bound)
    else:
        law = _trend_law(chain, bound)
    if 0.0 < law.depth < TIP_MIN * min(stack.grid.spacing):
        # A cap far thinner than a pixel holds nothing the mesh can show,
        # and its layers would be slivers that 32-bit floats collapse.
        return _Law(0.0, 0.0, 0.0, f"flat: the tip lies under {TIP_MIN:g} of a pixel out")
    return law


def cap_ends(refined: SliceStack, stack: SliceStack, *, ends: str = "close", link_distance: float | None = None,
             samples: int = 8, jobs: int | Executor | None = None) -> tuple[SliceStack, Ends]:
    """The refined stack with every run's ends modelled (see the module notes).

    Parameters
    ----------
    refined : SliceStack
        Of Sections: the stack to be meshed, whose every run starts and ends
        at the z of a run of ``stack`` (as every scheme here keeps them).
    stack : SliceStack
        The input sections, whose areas give each end's law.
    ends : {"close", "half", "flat"}, optional
        The end model (default ``"close"``: each part closes at its tip by
        its area law).
    link_distance : float, optional
        The links of the average the stack was refined with
        (:func:`reconstruct.average.link_distance_of`): under ``"close"``,
        a part that they continue in nothing closes between two sections
        by its own law too (:func:`close_between`); None: only holes do.
    samples : int, optional
        Sections of each closing cap, from the end section (excluded) to the
        tip (included).
    jobs : int or concurrent.futures.Executor, optional
        Where the interpolants that the ends inside a run are modelled on
        are formed (see :meth:`SliceStack.refine`). The result does not
        depend on it.

    Returns
    -------
    capped : SliceStack
        ``refined`` with the caps before and after every run; runs are kept
        apart by an empty section.
    report : Ends
        Every part's estimated tip and the volume each model adds.

    Examples
    --------
    >>> from shapely.geometry import Point
    >>> from reconstruct import Grid, Section, SliceStack
    >>> grid = Grid.covering((-1, -1, 1, 1), 0.02)
    >>> z = [-0.75, -0.25, 0.25, 0.75]
    >>> balls = SliceStack(z, [Section.from_geometry(Point(0, 0).buffer((1 - v * v) ** 0.5), grid) for v in z])
    >>> capped, report = cap_ends(balls, balls)
    >>> [round(c.tip, 2) for c in report.caps]  # the unit ball's poles
    [-1.0, 1.0]
    """
    check_ends(ends)
    if refined.grid is None or stack.grid is None:
        raise InputError("cap_ends: the stacks hold no Sections")
    if refined.grid != stack.grid:
        raise InputError("cap_ends: the refined stack and the input are on different grids")
    inner = []
    if ends == "close":  # first: what ends inside a run can part a run, and the caps go on the runs that are left
        refined, inner = close_between(refined, stack, link_distance=link_distance, jobs=jobs)
    input_ends = {(float(stack.z[end.index]), end.side): end for end in _ends_of(stack)}
    caps, pieces = [], []
    for a, b in refined.runs():
        for i, side in ((a, "first"), (b - 1, "last")):
            end = input_ends.get((float(refined.z[i]), side))
            if end is None:  # the scheme parted the run here: no section of the input ends here
                pieces.append([])
                continue
            made, found = _cap(stack, end, refined.sections[i], ends, samples)
            caps += found
            pieces.append(made)
    return _assemble(refined, pieces), Ends.of(ends, caps, inner)


def _cap(stack, end, section, ends, samples):
    """The sections beyond one end ``[(d, mask)]`` and its EndCap records."""
    grid = section.grid
    pixel = float(np.prod(grid.spacing))
    parts = parts_of(section.mask)
    masks = [parts.mask([k]) for k in range(parts.count)]
    sign = -1.0 if end.side == "first" else 1.0
    z0 = float(stack.z[end.index])

    def share_of(mask, own):
        others = sum(np.count_nonzero(m) for m in masks if m is not own and (m & mask).any())
        return np.count_nonzero(own) / (np.count_nonzero(own) + others)

    records, closing = [], []
    for k, part in enumerate(masks):
        core = _core(part, grid.spacing)
        chain = _chain(stack, end.order, part, _part_follower(stack), lambda m, own=part: share_of(m, own))
        law = _law(stack, core, chain, part, end.bound, pair=end.length == 2)
        area = np.count_nonzero(part) * pixel
        layers = _part_cap(part, core, law, samples)
        records.append(EndCap(end.run, end.side, k, z0, float(area), z0 + sign * law.depth, law.rule,
                              _volume(area, layers, pixel),
                              float(area * 0.5 * end.bound) if np.isfinite(end.bound) else None))
        closing.append((part, core, law, layers))
    if ends == "flat" or not masks:
        return [], records
    if ends == "half":
        if not np.isfinite(end.bound):
            raise InputError("ends 'half' needs the spacing of the sections, and the stack has one section; "
                             "use ends 'close' (a lens) or give more sections")
        return [(0.5 * end.bound, section.mask.copy())], records
    return _merged(closing, grid), records


def _part_cap(part, core, law, samples):
    """The sections of one part's cap, ``[(d, mask)]`` (none for a flat end)."""
    if law.depth <= 0:
        return []
    depths = _depths(law, samples)
    return _distinct(_nested([(float(d), _shrunk(part, core, float(w))) for d, w in zip(depths, law.weights(depths))],
                             part))


def _nested(layers, part):
    """Each cap section within the one before (the first within the part):
    pixel rounding can put a pixel of a thinner section outside a wider
    one, and a section with a gap between two without it would be a
    tunnel through the cap."""
    out, previous = [], part
    for d, mask in layers:
        previous = mask & previous
        out.append((d, previous))
    return out


def _distinct(layers):
    """The cap's sections without repeats: of a run of equal sections only
    the last stays (a part of a few pixels is the same at several weights),
    and the tip always."""
    out = []
    for k, (d, mask) in enumerate(layers):
        following = layers[k + 1][1] if k + 1 < len(layers) else None
        if following is None or not np.array_equal(mask, following):
            out.append((d, mask))
    return out


def _volume(area, layers, pixel):
    """The volume of a cap by the trapezoid rule over its sections."""
    d = np.array([0.0] + [d for d, _ in layers])
    a = np.array([area] + [np.count_nonzero(m) * pixel for _, m in layers])
    return float(np.sum(0.5 * (a[1:] + a[:-1]) * np.diff(d))) if layers else 0.0


def _merged(closing, grid):
    """One list of ``(d, mask)`` for the parts of one end: at every part's
    sample distance, the union of every part's cap there. A part that ends
    flat beside parts that close is gone one pixel's height out."""
    depths = sorted({d for *_, layers in closing for d, _ in layers})
    if not depths:
        return []
    if any(not layers for *_, layers in closing):
        depths = sorted(set(depths) | {min(min(grid.spacing), 0.5 * depths[0])})
    apart = CAP_LAYER_RTOL * depths[-1]
    depths = [d for k, d in enumerate(depths) if k + 1 == len(depths) or depths[k + 1] - d > apart]
    return [(d, _union_at(closing, d, apart, grid)) for d in depths]


def _union_at(closing, d, apart, grid):
    """Every closing part's cap at distance d, as one mask."""
    mask = np.zeros(grid.shape, bool)
    for part, core, law, layers in closing:
        if layers and d <= law.depth + apart:
            own = dict(layers)
            mask |= own[d] if d in own else _shrunk(part, core, float(law.weights(d)))
    return mask


def _assemble(refined, pieces):
    """The refined runs with their caps (``pieces``: first and last of
    every run in order), an empty section between runs."""
    grid = refined.grid
    empty = Section(np.zeros(grid.shape, bool), grid)
    z_out, s_out = [], []
    for r, (a, b) in enumerate(refined.runs()):
        before, after = pieces[2 * r], pieces[2 * r + 1]
        z_first, z_last = float(refined.z[a]), float(refined.z[b - 1])
        run_z = [z_first - d for d, _ in reversed(before)] + refined.z[a:b].tolist() + [z_last + d for d, _ in after]
        run_s = ([Section(m, grid) for _, m in reversed(before)] + list(refined.sections[a:b])
                 + [Section(m, grid) for _, m in after])
        if z_out:
            z_out.append(0.5 * (z_out[-1] + run_z[0]))
            s_out.append(empty)
        z_out += run_z
        s_out += run_s
    return SliceStack(z_out, s_out)


# --- holes and parts that end between two sections of a run --------------------------------

def _holes(mask):
    """The holes of a mask (:func:`reconstruct.section.hole_labels`) of
    ``SPECK_PIXELS`` or more, as masks."""
    labels, inner, sizes = hole_labels(mask)
    return [labels == k for k in inner if sizes[k] >= SPECK_PIXELS]


class _Between(NamedTuple):
    """A hole or a part of section ``index`` that has no counterpart in the
    next section towards ``other``: it ends between them."""

    run: int
    index: int
    other: int
    mask: np.ndarray
    core: _Core
    law: _Law
    kind: str  #: "hole" or "part"


def _pairs(stack):
    """``(run, here, there, inward)`` for both directions of every pair of
    consecutive sections in a run; ``inward``: from ``here`` away from
    ``there``, three sections at most."""
    for r, (start, stop) in enumerate(stack.runs()):
        for i in range(start, stop - 1):
            yield r, i, i + 1, list(range(i, max(start, i - 2) - 1, -1))
            yield r, i + 1, i, list(range(i + 1, min(stop, i + 4)))


def _parts_of_sections(stack):
    """``parts_at(i)``: the :class:`~reconstruct._links.Parts` of input
    section i, each found once."""
    parts = {}

    def parts_at(i):
        if i not in parts:
            parts[i] = parts_of(stack.sections[i].mask)
        return parts[i]
    return parts_at


def _groups_of_sections(stack, link_distance, parts_at):
    """``groups_at(i, j)``: :func:`~reconstruct._links.groups` of input
    sections i and j, in that order, each found once."""
    found = {}

    def groups_at(i, j):
        if (i, j) not in found:
            found[i, j] = groups(parts_at(i), parts_at(j), stack.grid.spacing, link_distance)
        return found[i, j]
    return groups_at


def _ending(stack, link_distance, parts_at, groups_at):
    """Every hole, and with links every part, that ends between two
    consecutive sections of a run."""
    holes = {}

    def holes_of(i):
        if i not in holes:
            holes[i] = _holes(stack.sections[i].mask)
        return holes[i]

    spacing = stack.grid.spacing
    out = []
    for r, here, there, inward in _pairs(stack):
        gap = abs(float(stack.z[there] - stack.z[here]))
        for hole in holes_of(here):
            if not any((hole & h).any() for h in holes_of(there)):
                core = _core(hole, spacing)
                law = _law(stack, core, _chain(stack, inward, hole, _hole_follower(holes_of)), hole, gap)
                out.append(_Between(r, here, there, hole, core, law, "hole"))
        if link_distance is None:
            continue
        pa = parts_at(here)
        for ga, gb in groups_at(here, there):
            if gb or not ga or pa.area[ga].max() < SPECK_PIXELS:
                continue
            part = pa.mask(ga)
            core = _core(part, spacing)
            law = _law(stack, core, _chain(stack, inward, part, _part_follower(stack)), part, gap)
            out.append(_Between(r, here, there, part, core, law, "part"))
    return out


def close_between(refined: SliceStack, stack: SliceStack, *, link_distance: float | None = None,
                  jobs: int | Executor | None = None) -> tuple[SliceStack, list[EndCap]]:
    """The refined sections between two input sections where a hole, or a
    part, ends, with it closing by its own law (see :func:`cap_ends`).

    For a hole, whatever hole the scheme left inside its footprint is
    filled and the hole shrunk towards its core carved out; for a part
    (one that no link continues, ``link_distance`` as the average's; None:
    parts are left as they are), whatever the scheme left of it (the pieces
    of the section inside its footprint) is taken out and the part shrunk
    towards its core put in. This runs from the section that shows it up
    to the one that does not, and on to the next when that one shows
    nothing there either (an approximating scheme's remnant can linger).

    Parameters
    ----------
    refined : SliceStack
        Of Sections, refined from ``stack``.
    stack : SliceStack
        The input sections.
    link_distance : float, optional
        The links of the average the stack was refined with; None: only
        holes close between sections.
    jobs : int or concurrent.futures.Executor, optional
        As for :func:`cap_ends`.

    Returns
    -------
    refined : SliceStack
    records : list of EndCap
        One per hole or part that ends; ``side`` says which and whether it
        closes (towards larger z) or opens. Then, with links, one per
        merge or split (``"parts merge"``, ``"part splits"`` towards larger
        z): ``tip`` is where the refined sections part, ``volume`` None.
    """
    parts_at = _parts_of_sections(stack)
    groups_at = _groups_of_sections(stack, link_distance, parts_at)
    saddles = [] if link_distance is None else _saddles(refined, stack, parts_at, groups_at)
    found = _ending(stack, link_distance, parts_at, groups_at)
    if not found:
        return refined, saddles
    refined = _with_samples(refined, stack, found, jobs)
    sections = list(refined.sections)
    pixel = float(np.prod(stack.grid.spacing))
    records = []
    for end in found:
        z0, z1 = float(stack.z[end.index]), float(stack.z[end.other])
        samples = _correct(sections, refined.z, stack, end)
        area = float(np.count_nonzero(end.mask) * pixel)
        side = f"{end.kind} {'closes' if z1 > z0 else 'opens'}"
        records.append(EndCap(end.run, side, len(records), z0, area, z0 + np.sign(z1 - z0) * end.law.depth,
                              end.law.rule, _volume(area, samples, pixel), None))
    return SliceStack(refined.z, sections), records + saddles


def _saddles(refined, stack, parts_at, groups_at):
    """A record of every merge and split between two sections of a run
    (:func:`reconstruct._links.branches`), with its saddle: the middle of
    the last refined section between them where the part is still one and
    the first where it is in pieces, from the joined side."""
    pixel = float(np.prod(stack.grid.spacing))
    out = []
    for r, (start, stop) in enumerate(stack.runs()):
        for i in range(start, stop - 1):
            pa, pb = parts_at(i), parts_at(i + 1)
            for ga, gb in groups_at(i, i + 1):
                branch = branches(pa, pb, ga, gb)
                if branch is None:
                    continue
                whole, parts, _ = branch.masks(pa, pb)
                in_a = branch.in_a
                here, there = (i, i + 1) if in_a else (i + 1, i)
                zs = _between(refined.z, float(stack.z[here]), float(stack.z[there]))
                footprint = ndi.binary_dilation(whole | np.logical_or.reduce(parts), iterations=END_FOOTPRINT_MARGIN)
                parted = next((k for k in range(1, len(zs) - 1) if _pieces(refined.at(zs[k]).mask & footprint) > 1),
                              len(zs) - 1)
                side = "part splits" if stack.z[there] > stack.z[here] else "parts merge"
                out.append(EndCap(r, side, branch.whole, float(stack.z[here]),
                                  float(np.count_nonzero(whole) * pixel), 0.5 * (zs[parted - 1] + zs[parted]),
                                  "where the refined sections part", None, None))
    return out


def _between(z, z0, z1):
    """The refined z from z0 to z1 (both included, in that order)."""
    lo, hi = min(z0, z1), max(z0, z1)
    inside = [float(v) for v in z if lo < v < hi]
    return [z0] + (inside if z1 > z0 else inside[::-1]) + [z1]


def _pieces(mask):
    """Parts of a mask of ``SPECK_PIXELS`` or more."""
    labels, n = label(mask, diagonal=False)
    return int(np.count_nonzero(np.bincount(labels.ravel(), minlength=n + 1)[1:] >= SPECK_PIXELS))


def _correct(sections, zs, stack, end):
    """Correct ``sections`` (at ``zs``) in place for one hole or part that
    ends; returns its modelled sections ``[(d, mask)]`` beyond its own."""
    z0 = float(stack.z[end.index])
    last = float(stack.z[_reach(stack, end)])
    lo, hi = min(z0, last), max(z0, last)
    samples = []
    for j, z in enumerate(zs):
        if not (lo <= z <= hi) or z == last or is_absent(sections[j]):
            continue
        d = abs(float(z) - z0)
        if d == 0:  # the section itself: the hole or part as drawn
            modelled = end.mask
        else:
            reached = d <= end.law.depth * (1 + TIP_DEPTH_RTOL)
            modelled = _shrunk(end.mask, end.core, float(end.law.weights(min(d, end.law.depth)))) if reached else None
            samples.append((d, np.zeros_like(end.mask) if modelled is None else modelled))
        sections[j] = (_refilled if end.kind == "hole" else _replaced)(sections[j], end.mask, modelled)
    return sorted(samples, key=lambda x: x[0])


def _reach(stack, end):
    """The input section up to which the refined sections are corrected:
    the one without the hole or part, or the next beyond it when that one
    shows nothing there either (an approximating scheme's remnant can
    linger)."""
    start, stop = stack.runs()[end.run]
    beyond = end.other + (end.other - end.index)
    if start <= beyond < stop and not _shows(stack.sections[beyond].mask, end):
        return beyond
    return end.other


def _with_samples(refined, stack, found, jobs):
    """The refined stack with a section at the input z of every hole or
    part that ends, and at its cap's samples where fewer than four refined
    sections lie between the section and the tip, where it has none: the
    refined stack's interpolant there, to be corrected. An approximating
    scheme has no section at an input z, and a tip can lie closer to it
    than the refined spacing."""
    z = refined.z
    gaps = np.diff(z)
    apart = 0.01 * float(np.min(gaps)) if gaps.size else 0.0
    wanted = set().union(*(_wanted(stack, end, z) for end in found))
    # Apart from the refined sections and from each other: two parts' tips
    # can fall within a float32 step, and sections that close would be
    # slivers the stored mesh collapses.
    # Input z first: an end's own section is matched by its z.
    inputs = {float(v) for v in stack.z}
    extra = []
    for v in sorted(wanted, key=lambda v: (v not in inputs, v)):
        if np.min(np.abs(z - v)) > apart and all(abs(v - w) > apart for w in extra):
            extra.append(v)
    extra.sort()
    if not extra:
        return refined
    z_out = z.tolist() + extra
    s_out = list(refined.sections) + _interpolants(refined, extra, jobs)
    order = np.argsort(z_out, kind="stable")
    return SliceStack([z_out[k] for k in order], [s_out[k] for k in order])


def _interpolants(refined, zs, jobs):
    """``[refined.at(z) for z in zs]``, as tasks on ``jobs``, each on the
    two refined sections about its z: in this process they would be
    serial."""
    items = []
    for z in zs:
        i = min(int(np.searchsorted(refined.z, z, side="right")) - 1, len(refined) - 2)
        items.append((SliceStack(refined.z[i:i + 2], refined.sections[i:i + 2]), z))
    with Workers.of(jobs) as workers:
        return workers.map_batches(_interpolated, items, len(items) * refined.grid.shape[0] * refined.grid.shape[1])


def _interpolated(items):
    """``stack.at(z)`` of every ``(stack, z)``."""
    return [stack.at(z) for stack, z in items]


def _wanted(stack, end, z):
    """The z where the correction of ``end`` wants a section."""
    z0, sign = float(stack.z[end.index]), np.sign(float(stack.z[end.other] - stack.z[end.index]))
    tip = z0 + sign * end.law.depth
    out = {z0}
    if end.law.depth > 0 and np.count_nonzero((z - min(z0, tip)) * (z - max(z0, tip)) < 0) < 4:
        out |= {z0 + sign * float(d) for d in _depths(end.law, 4)}
    return out


def _shows(mask, end):
    """Whether a section shows the hole or part of ``end`` again."""
    if end.kind == "hole":
        return any((end.mask & h).any() for h in _holes(mask))
    return bool((end.mask & mask).any())




def _refilled(section, hole, carved):
    """``section`` with its holes inside ``hole``'s footprint filled and
    ``carved`` cut out (a hole that reaches beyond it is another's)."""
    footprint = ndi.binary_dilation(hole, iterations=END_FOOTPRINT_MARGIN)
    mask = section.mask.copy()
    for h in _holes(mask):
        if (h & hole).any() and not (h & ~footprint).any():
            mask |= h
    if carved is not None:
        mask &= ~carved
    return Section(mask, section.grid)


def _replaced(section, part, shrunk):
    """``section`` without its pieces that lie inside ``part``'s footprint,
    with ``shrunk`` put in."""
    footprint = ndi.binary_dilation(part, iterations=END_FOOTPRINT_MARGIN)
    labels, n = label(section.mask, diagonal=False)
    mask = section.mask.copy()
    if n:
        outside = np.unique(labels[~footprint])
        inside = np.setdiff1d(np.arange(1, n + 1), outside)
        mask &= ~np.isin(labels, inside)
    if shrunk is not None:
        mask |= shrunk
    return Section(mask, section.grid)
