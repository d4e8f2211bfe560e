"""The bodies not meshed: specks below the grid's resolution and detached
bodies that no input section shows.

The parts of a refined stack are joined across consecutive sections where
they overlap, as the mesh joins them, and so are its holes; a body (or an
enclosed cavity) of less volume than ``SPECK_PIXELS`` pixels over the
input's spacing is a speck, and a body that meets no input section is
detached (:func:`drop_specks` says which are dropped).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from ._links import UnionFind, label_pairs, overlap_links, parts_of
from ._tolerances import SPECK_PIXELS
from ._workers import Workers
from .errors import InputError
from .section import Section, hole_labels
from .stack import SliceStack

if TYPE_CHECKING:
    from concurrent.futures import Executor

__all__ = ["drop_specks"]


def drop_specks(refined: SliceStack, stack: SliceStack, *, jobs: int | Executor | None = None
                ) -> tuple[SliceStack, int, int]:
    """The refined stack without its specks and detached bodies, and how
    many there were.

    A speck is a body of the stack (its parts joined across consecutive
    sections where they overlap, as the mesh joins them) of less volume
    than ``SPECK_PIXELS`` pixels over the input's smallest spacing: a part
    of a section or two about a pixel wide, such as the tip of a leg that a
    section grazes, and what the averages and caps make of it. The grid
    does not resolve it as a body, and meshed it is debris. A cavity of the
    same size (holes joined across sections, enclosed by the object) is a
    speck too, and is filled.

    A detached body meets no part of an input section: none of its parts
    in the refined sections at or either side of an input section's z
    overlaps that section. No input shows it; it is what an approximating
    scheme makes of a part that ends, dragged towards another body and
    apart from the part's own closing. Detached bodies are dropped while a
    body that meets an input is left, and specks while a body that is
    neither is left: an input drawn in specks keeps them, without the
    bodies that no input shows.

    Parameters
    ----------
    refined : SliceStack
        Of Sections: the stack to be meshed.
    stack : SliceStack
        The input sections, whose spacing sets a speck's volume.
    jobs : int or concurrent.futures.Executor, optional
        Where the sections' parts and holes are found (see
        :meth:`SliceStack.refine`). The result does not depend on it.

    Returns
    -------
    cleaned : SliceStack
    specks : int
        The speck bodies dropped and the cavities filled.
    detached : int
        The detached bodies dropped (specks not counted).

    Examples
    --------
    >>> from shapely.geometry import Point
    >>> from reconstruct import Grid, Section, SliceStack
    >>> grid = Grid.covering((-1, -1, 1, 1), 0.05)
    >>> body = Point(0, 0).buffer(0.5)
    >>> grain = body.union(Point(0.8, 0.8).buffer(0.03))  # one pixel
    >>> stack = SliceStack([0.0, 1.0], [Section.from_geometry(g, grid) for g in (grain, body)])
    >>> cleaned, specks, detached = drop_specks(stack, stack)
    >>> specks, detached, [s.n_components() for s in cleaned.sections]
    (1, 0, [1, 1])
    >>> bubble = body.difference(Point(0, 0).buffer(0.03))  # a pixel's cavity inside
    >>> stack = SliceStack([0.0, 0.5, 1.0], [Section.from_geometry(g, grid) for g in (body, bubble, body)])
    >>> cleaned, specks, _ = drop_specks(stack, stack)
    >>> specks, [len(s.holes()) for s in cleaned.sections]
    (1, [0, 0, 0])
    >>> ghost = body.union(Point(0.65, 0.65).buffer(0.25))  # between the sections only
    >>> stack = SliceStack([0.0, 1.0], [Section.from_geometry(body, grid)] * 2)
    >>> refined = SliceStack([0.0, 0.5, 1.0], [Section.from_geometry(g, grid) for g in (body, ghost, body)])
    >>> drop_specks(refined, stack)[2]
    1
    """
    if len(stack) < 2 or not len(refined):
        return refined, 0, 0
    if refined.grid != stack.grid:
        raise InputError("drop_specks: the refined stack and the input are on different grids")
    least = SPECK_PIXELS * float(np.diff(stack.z).min())
    z = np.asarray(refined.z, float)
    slab = np.diff(np.concatenate([z[:1], (z[1:] + z[:-1]) / 2, z[-1:]]))  # each section stands for its slab
    sections = list(refined.sections)
    shown = [None] * len(sections)  # for each refined section: the input it is compared with, if any
    for zi, section in zip(stack.z, stack.sections):
        for k in {int(np.searchsorted(z, zi, "right")) - 1, int(np.searchsorted(z, zi, "left"))}:
            if 0 <= k < len(z) and section is not None:
                shown[k] = section.mask if shown[k] is None else shown[k] | section.mask
    with Workers.of(jobs) as workers:
        graph = _speck_graphs(sections, shown, workers)
    bodies = _speck_bodies(graph, slab, least)
    cavities = _speck_cavities(graph, slab, least)
    for k, (gone, filled) in enumerate(zip(bodies.per_section, cavities.per_section)):
        if gone or filled:
            mask = sections[k].mask
            if gone:
                mask = mask & ~parts_of(mask).mask(gone)
            if filled:
                labels = hole_labels(sections[k].mask)[0]
                mask = mask | np.isin(labels, filled)
            sections[k] = Section(mask, sections[k].grid)
    specks = bodies.count + cavities.count
    if not specks and not bodies.detached:
        return refined, 0, 0
    return SliceStack(refined.z, sections), specks, bodies.detached


class _Specks(NamedTuple):
    count: int
    per_section: list  #: for each section, the parts (0-based) or hole labels that are dropped or filled
    detached: int = 0  #: of the bodies dropped, those that are detached and not specks


def _speck_graphs(sections, shown, workers):
    """The graphs of :func:`_speck_bodies` and :func:`_speck_cavities`, one
    range of consecutive sections per task (each also reads the section
    before its range, for the links to it)."""
    masks = [s.mask for s in sections]
    ranges = workers.split(len(masks), len(masks) * masks[0].size)
    tasks = [(masks[max(a - 1, 0):b], shown[max(a - 1, 0):b], a > 0) for a, b in ranges]
    if len(tasks) > 1:
        return [g for chunk in workers.map(_speck_graph, tasks) for g in chunk]
    return _speck_graph(tasks[0])


def _speck_graph(task):
    """For each mask of a range (after the one before it, if given): the
    areas of its parts and the links ``(part here, part before)`` of those
    that overlap; the sizes of its holes and the links of the complements
    that overlap, holes numbered from 1 and the outside 0; the parts that
    overlap its input mask (None: it has none)."""
    masks, shown, after_one = task
    out, previous = [], None
    for k, (mask, inp) in enumerate(zip(masks, shown)):
        parts = parts_of(mask)
        labels, inner, sizes = hole_labels(mask)
        index = np.zeros(int(labels.max()) + 1, np.int64)  # label -> hole number (0: outside or the set)
        index[inner] = np.arange(1, inner.size + 1)
        if previous is not None:
            links = sorted((j, i) for i, j in overlap_links(previous[0], parts))
            cavity_links = _complement_links(previous[1], (labels, index))
        else:
            links = cavity_links = []
        if k > 0 or not after_one:
            out.append((parts.area.tolist(), links, inner, sizes[inner].astype(float).tolist(), cavity_links,
                        None if inp is None else _parts_meeting(parts, inp)))
        previous = parts, (labels, index)
    return out


def _speck_bodies(graph, slab, least):
    """The bodies of less volume than ``least``, and the detached ones
    (see :func:`drop_specks` for what is left when every body is one or
    the other)."""
    # Nodes: the parts of every section, numbered section by section.
    first, area, section_of, links, met = [0], [], [], [], []
    for k, (areas, part_links, *_, meeting) in enumerate(graph):
        area += areas
        section_of += [k] * len(areas)
        links += [(first[-1] + i, first[-2] + j) for i, j in part_links]
        met += [first[-1] + i for i in meeting or ()]
        first.append(first[-1] + len(areas))
    none = _Specks(0, [[] for _ in graph])
    if first[-1] == 0:
        return none
    roots = _roots(first[-1], links)
    volume = np.zeros(roots.size)
    np.add.at(volume, roots, np.asarray(area) * slab[section_of])
    bodies = np.unique(roots)
    speck = volume[bodies] < least
    detached = ~np.isin(bodies, roots[met]) & ~speck
    if (speck | detached).all():
        # Only specks are left to mesh: keep those that an input shows.
        speck[:] = False
        detached = ~np.isin(bodies, roots[met])
    gone = speck | detached
    if not gone.any() or gone.all():
        return none
    dropped = np.isin(roots, bodies[gone])
    return _Specks(int(speck.sum()), [np.flatnonzero(dropped[first[k]:first[k + 1]]).tolist()
                                      for k in range(len(graph))], int(detached.sum()))


def _parts_meeting(parts, mask):
    """The parts (0-based) that overlap a bool mask on the grid."""
    (r0, c0), (h, w) = parts.box, parts.label.shape
    labels = parts.label[mask[r0:r0 + h, c0:c0 + w]]
    return (np.unique(labels[labels > 0]) - 1).tolist()


def _speck_cavities(graph, slab, least):
    """The cavities of less volume than ``least``: holes of the sections
    joined across consecutive sections where they overlap, that never
    overlap the outside of a neighbouring section (beyond the first and
    the last section is outside)."""
    # Node 0 is the outside; the holes of every section follow, numbered
    # section by section.
    ids, area, section_of, links, base = [], [0.0], [-1], [], []
    for k, (_, _, inner, sizes, cavity_links, _) in enumerate(graph):
        base.append(len(area) - 1)  # hole number h of section k is node base[k] + h
        area += sizes
        section_of += [k] * inner.size
        ids.append(inner)
        if k in (0, len(graph) - 1):
            links += [(0, base[k] + h) for h in range(1, inner.size + 1)]
        links += [(base[k - 1] + a if a else 0, base[k] + b if b else 0) for a, b in cavity_links]
    if len(area) == 1:
        return _Specks(0, [[] for _ in graph])
    roots = _roots(len(area), links)
    volume = np.zeros(roots.size)
    np.add.at(volume, roots[1:], np.asarray(area[1:]) * slab[section_of[1:]])
    closed = (roots != roots[0]) & (volume[roots] < least)
    closed[0] = False
    cavities = np.unique(roots[closed])
    node = 1
    per_section = []
    for inner in ids:
        per_section.append(inner[closed[node:node + inner.size]].tolist())
        node += inner.size
    return _Specks(int(cavities.size), per_section)


def _complement_links(previous, current):
    """Pairs of hole numbers (0: the outside) of two consecutive sections'
    complements that overlap, where one of them is a hole."""
    (la, ia), (lb, ib) = previous, current
    return label_pairs(la, lb, ia, ib)


def _roots(count, links):
    graph = UnionFind(count)
    for i, j in links:
        graph.join(i, j)
    return np.array([graph.root(k) for k in range(count)], np.int64)
