"""Pixel-scale debris of the refined sections: holes and parts that the
averages leave between two input sections where neither shows one.

Where parts split, merge or change shape, an average can leave pinholes of
a few pixels and fragments beside a part; meshed, they become handles and
spikes that no input section implies. A hole or part of a refined section
is at pixel scale when it has fewer than ``DEBRIS_PIXELS`` pixels, or one
erosion by the 4-neighbour cross removes it (it is thinner than 2
pixels). It is debris unless a hole (a part) of the input section below or
above continues in it: each component of an input section continues in the
refined section's component of its kind that it overlaps most or,
overlapping none, in the nearest one within the gap's length. A part that
ends or splits off within the gap, and a hole that closes there, are the
input's own and stay. Debris holes are filled and debris parts dropped;
:func:`find_debris` finds them, and :func:`clear_debris` mends them and
counts them and the area they changed.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from scipy import ndimage

from ._label import label
from ._tolerances import DEBRIS_PIXELS, DEBRIS_Z_MATCH
from .section import Section
from .stack import SliceStack, is_absent

if TYPE_CHECKING:
    from collections.abc import Iterator

__all__ = ["clear_debris", "find_debris"]

_CROSS = ndimage.generate_binary_structure(2, 1)


def clear_debris(refined: SliceStack, stack: SliceStack) -> tuple[SliceStack, int, int, float]:
    """The refined stack without its pixel-scale debris (see the module's
    notes), only in the sections strictly between two input sections of a
    run.

    Parameters
    ----------
    refined : SliceStack
        Of Sections, holding the input's z among its own.
    stack : SliceStack
        The input sections.

    Returns
    -------
    cleaned : SliceStack
    holes : int
        Debris holes filled.
    parts : int
        Debris parts dropped.
    volume : float
        The volume this changes (filled less dropped), each section's
        changed area times its share of the refined spacing.

    Examples
    --------
    >>> from shapely.geometry import Point
    >>> from reconstruct import Grid, Section, SliceStack
    >>> grid = Grid.covering((-1, -1, 1, 1), 0.05)
    >>> disc = Section.from_geometry(Point(0, 0).buffer(0.8), grid)
    >>> pinhole = disc.mask.copy(); pinhole[20, 20] = False
    >>> refined = SliceStack([0.0, 0.5, 1.0], [disc, Section(pinhole, grid), disc])
    >>> cleaned, holes, parts, volume = clear_debris(refined, SliceStack([0.0, 1.0], [disc, disc]))
    >>> holes, parts, bool(cleaned.sections[1].mask[20, 20])
    (1, 0, True)
    """
    if refined.grid is None or len(stack.z) < 2:
        return refined, 0, 0, 0.0
    sections, holes, parts, changed = list(refined.sections), 0, 0, 0
    for n, found in find_debris(refined, stack):
        out = None
        for kind, (labels, debris) in found.items():
            if not debris.size:
                continue
            out = sections[n].mask.copy() if out is None else out
            spots = np.isin(labels, debris)
            out[spots] = kind == "holes"
            changed += int(np.count_nonzero(spots)) * (1 if kind == "holes" else -1) * _share(refined.z, n)
            holes += debris.size if kind == "holes" else 0
            parts += debris.size if kind == "parts" else 0
        if out is not None:
            sections[n] = Section(out, sections[n].grid)
    cell = float(np.prod(stack.grid.spacing))
    return SliceStack(refined.z, sections), holes, parts, changed * cell


def find_debris(refined: SliceStack,
                stack: SliceStack) -> Iterator[tuple[int, dict[str, tuple[np.ndarray, np.ndarray]]]]:
    """The pixel-scale debris of every refined section strictly between
    two input sections of a run (see the module's notes).

    Parameters
    ----------
    refined : SliceStack
        Of Sections, holding the input's z among its own.
    stack : SliceStack
        The input sections.

    Yields
    ------
    n : int
        The refined section's index.
    found : dict
        For ``"holes"`` and ``"parts"``: the section's components of that
        kind as ``(labels, debris)``, ``debris`` the labels (from 1) of the
        components at pixel scale that neither input section continues in.

    Examples
    --------
    >>> from shapely.geometry import Point
    >>> from reconstruct import Grid, Section, SliceStack
    >>> grid = Grid.covering((-1, -1, 1, 1), 0.05)
    >>> disc = Section.from_geometry(Point(0, 0).buffer(0.8), grid)
    >>> pinhole = disc.mask.copy(); pinhole[20, 20] = False
    >>> refined = SliceStack([0.0, 0.5, 1.0], [disc, Section(pinhole, grid), disc])
    >>> found = find_debris(refined, SliceStack([0.0, 1.0], [disc, disc]))
    >>> [(n, len(f["holes"][1]), len(f["parts"][1])) for n, f in found]
    [(1, 1, 0)]
    """
    z_in = np.asarray(stack.z, dtype=np.float64)
    if refined.grid is None or len(z_in) < 2:
        return
    pixel = max(stack.grid.spacing)
    inputs = {}

    def of_input(i, kind):
        if (i, kind) not in inputs:
            s = stack.sections[i]
            mask = np.zeros(stack.grid.shape, bool) if is_absent(s) else s.mask
            inputs[i, kind] = _components(mask, kind)
        return inputs[i, kind]

    for n, (z, section) in enumerate(refined):
        if is_absent(section) or not z_in[0] < z < z_in[-1]:
            continue
        i = int(np.searchsorted(z_in, z, side="right")) - 1
        if np.isclose(z, z_in[i], rtol=0, atol=DEBRIS_Z_MATCH * pixel) or is_absent(stack.sections[i]) \
                or is_absent(stack.sections[i + 1]):
            continue  # an input section, or a gap where the run ends
        reach = (z_in[i + 1] - z_in[i]) / pixel
        found = {}
        for kind in ("holes", "parts"):
            labels, count = _components(section.mask, kind)
            debris = _small(labels, count)
            if debris.size:
                claimed = _claimed(labels, *of_input(i, kind), reach) | _claimed(labels, *of_input(i + 1, kind), reach)
                debris = np.setdiff1d(debris, list(claimed))
            found[kind] = (labels, debris)
        yield n, found


def _share(z, n):
    """Section n's share of the stack's length: half the gaps on either side."""
    lo, hi = z[max(n - 1, 0)], z[min(n + 1, len(z) - 1)]
    return 0.5 * float(hi - lo)


def _components(mask, kind):
    """The parts (4-connected) or holes (8-connected background that does
    not reach the border) of a mask: ``(labels, count)``, holes numbered
    from 1."""
    if kind == "parts":
        return label(mask, diagonal=False)
    labels, n = label(~mask, diagonal=True)
    border = np.unique(np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]]))
    keep = np.zeros(n + 1, np.int32)
    inner = np.setdiff1d(np.arange(1, n + 1), border)
    keep[inner] = np.arange(1, len(inner) + 1)
    return keep[labels], len(inner)


def _small(labels, count):
    """The labels of components at pixel scale (see the module's notes)."""
    if count == 0:
        return np.zeros(0, np.int64)
    sizes = np.bincount(labels.ravel(), minlength=count + 1)
    survives = np.zeros(count + 1, bool)
    survives[np.unique(labels[ndimage.binary_erosion(labels > 0, _CROSS)])] = True
    ids = np.arange(1, count + 1)
    return ids[(sizes[1:] < DEBRIS_PIXELS) | ~survives[1:]]


def _claimed(refined_labels, input_labels, input_count, near):
    """The components of a refined section that some component of an
    input section continues in: each claims the refined one it overlaps
    most, or, overlapping none, the nearest within ``near`` pixels."""
    claimed = set()
    if input_count == 0 or not (refined_labels > 0).any():
        return claimed
    both = (input_labels > 0) & (refined_labels > 0)
    pairs, counts = np.unique(np.stack([input_labels[both], refined_labels[both]]), axis=1, return_counts=True)
    best = {}
    for (q, f), c in zip(pairs.T.tolist(), counts.tolist()):
        if c > best.get(q, (0, 0))[0]:
            best[q] = (c, f)
    claimed.update(f for _, f in best.values())
    lonely = np.setdiff1d(np.arange(1, input_count + 1), list(best))
    if lonely.size:
        dist, (iy, ix) = ndimage.distance_transform_edt(refined_labels == 0, return_indices=True)
        nearest = refined_labels[iy, ix]
        for spot in ndimage.minimum_position(dist, input_labels, lonely):
            if dist[spot] <= near:
                claimed.add(int(nearest[spot]))
    return claimed
