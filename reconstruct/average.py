"""Averages and distances of sets, one name for every kind of set.

``metric_average``, ``minkowski_average``, ``hausdorff`` and
``directed_hausdorff`` accept plain numbers, points (numpy arrays), 1D
:class:`~reconstruct.IntervalSet` and 2D :class:`~reconstruct.Section`.
They validate once here and dispatch on the type of the first operand to
the kernel that type registered (``_kernels``), so subdivision code can be
written once for all of them; :func:`spline_step` runs one step of a
spline scheme, as one batch for the kinds that register one.
"""

from __future__ import annotations

import numbers
from typing import TYPE_CHECKING, TypeVar

import numpy as np

from . import _kernels, _links, intervals, section  # noqa: F401  (they register their kernels)
from ._kernels import check_same_kind as _check_same_kind
from .errors import InputError

if TYPE_CHECKING:
    from collections.abc import Callable

    from .intervals import IntervalSet
    from .section import Section

    #: A set of any kind the averages take (the two operands are of one kind).
    AnySet = TypeVar("AnySet", float, np.ndarray, IntervalSet, Section)

__all__ = ["metric_average", "linked_average", "minkowski_average", "hausdorff", "directed_hausdorff",
           "LINK_DISTANCE", "check_link_distance", "link_distance_of"]

#: The default ``link_distance`` of :func:`linked_average`.
LINK_DISTANCE = _links.LINK_DISTANCE


def metric_average(A: AnySet, B: AnySet, t: float) -> AnySet:
    """The t-weighted metric average ``A ⊕_t B``.

    ``A ⊕_t B = {t a + (1-t) Π_B(a) : a ∈ A} ∪ {t Π_A(b) + (1-t) b : b ∈ B}``,
    where ``Π_B(a)`` are the points of B nearest to a (Artstein; Dyn and
    Farkhi). For numbers and points it is ``t A + (1-t) B``.

    Parameters
    ----------
    A, B : float, ndarray, IntervalSet or Section
        Two sets of the same kind (Sections on the same grid).
    t : float
        Weight of A, ``0 <= t <= 1``.

    Returns
    -------
    C : same kind as A
        ``t = 1`` returns A and ``t = 0`` returns B themselves.

    Raises
    ------
    ValueError
        If t is outside [0, 1], the operands are of different kinds, or an
        operand is an empty Section.

    Notes
    -----
    For IntervalSets the result is exact and takes time linear in the
    number of intervals (Baier, Dyn and Farkhi, §4). For Sections it is
    computed on the grid without gaps, by pulling every pixel back to its
    preimage; see ``docs/metric-average-2d.md`` for the discretisation and
    its limits.

    Examples
    --------
    >>> from reconstruct import IntervalSet
    >>> A = IntervalSet([(0, 1), (5, 6)])
    >>> B = IntervalSet([(1, 4)])
    >>> metric_average(A, B, 0.5).intervals
    array([[0.5, 2. ],
           [4. , 5. ]])
    """
    t = _check_weight(t)
    _check_same_kind(A, B, "metric_average")
    trivial = _trivial(A, B, t)
    return _kernels.metric(A, B, t) if trivial is None else trivial


def linked_average(A: AnySet, B: AnySet, t: float, *, link_distance: float = LINK_DISTANCE) -> AnySet:
    """The metric average part by part: which part of A continues in which
    part of B is decided first, and each group of linked parts is averaged
    on its own, so that no part is dragged towards another body.

    Parts that overlap are linked; a part that overlaps nothing on the
    other side is linked to the nearest part there when the gap is at most
    ``link_distance`` times its equivalent radius sqrt(area / pi), and
    otherwise closes inside its own footprint (towards its skeleton, which
    it reaches at weight 1/2). A one-to-one pair of near translates that
    barely overlap is averaged after moving both onto their weighted
    centroid. Where the two sets are one group that needs none of this,
    the result is :func:`metric_average`'s. ``docs/correspondence.md``
    gives the rule with pictures.

    Parameters
    ----------
    A, B : Section (other kinds: the metric average)
    t : float
        Weight of A, ``0 <= t <= 1``.
    link_distance : float, optional
        See above (default :data:`LINK_DISTANCE`); 0 links overlapping
        parts only.

    Returns
    -------
    C : Section

    Examples
    --------
    >>> from shapely.geometry import Point
    >>> from reconstruct import Grid, Section
    >>> grid = Grid.covering((-2, -1, 2, 1), 0.05)
    >>> A = Section.from_geometry(Point(-1, 0).buffer(0.5).union(Point(1, 0).buffer(0.2)), grid)
    >>> B = Section.from_geometry(Point(-1, 0).buffer(0.5), grid)
    >>> # the small disc (x from 0.8 to 1.2) has no counterpart in B: the
    >>> # metric average drags it towards the large one, the linked average
    >>> # shrinks it where it is
    >>> [round(float(f(A, B, 0.75).bounds[2]), 1) for f in (metric_average, linked_average)]
    [0.8, 1.2]
    """
    t = _check_weight(t)
    _check_same_kind(A, B, "linked_average")
    link_distance = check_link_distance(link_distance)
    trivial = _trivial(A, B, t)
    return _kernels.linked(A, B, t, link_distance) if trivial is None else trivial


def _trivial(A, B, t):
    """The average where no kernel is needed (a weight of 1 or 0, or one
    set with itself), else None."""
    if t == 1.0 or A is B:
        return A
    if t == 0.0:
        return B
    return None


def check_link_distance(value: object) -> float:
    """``value`` as a non-negative float, or an InputError saying why not.

    Parameters
    ----------
    value : object
        A link distance as given (a number, or a string of one).

    Returns
    -------
    float

    Raises
    ------
    InputError
        If it is not a number at least 0.

    Examples
    --------
    >>> check_link_distance("1.5")
    1.5
    """
    try:
        value = float(value)
    except (TypeError, ValueError):
        value = float("nan")
    if not value >= 0:
        raise InputError(f"link_distance must be a non-negative number, got {value!r}")
    return value


def link_distance_of(average: Callable) -> float | None:
    """The link distance ``average`` uses.

    Parameters
    ----------
    average : callable
        An average of two sets, such as :func:`linked_average` or a
        ``functools.partial`` of it.

    Returns
    -------
    float or None
        The link distance for :func:`linked_average` (or a partial of it),
        None for any other average.

    Examples
    --------
    >>> import functools
    >>> link_distance_of(functools.partial(linked_average, link_distance=0.5))
    0.5
    >>> link_distance_of(metric_average) is None
    True
    """
    if getattr(average, "func", average) is not linked_average:
        return None
    return getattr(average, "keywords", {}).get("link_distance", LINK_DISTANCE)


def minkowski_average(A: AnySet, B: AnySet, t: float) -> AnySet:
    """The Minkowski average ``t A + (1-t) B = {t a + (1-t) b : a ∈ A, b ∈ B}``.

    It convexifies: repeated Minkowski averaging of non-convex sets tends to
    the convex hulls. Kept for comparison with :func:`metric_average`.

    Parameters
    ----------
    A, B : float, ndarray, IntervalSet or Section
        Two sets of the same kind.
    t : float
        Weight of A, ``0 <= t <= 1``.

    Returns
    -------
    C : same kind as A

    Notes
    -----
    For IntervalSets the cost is proportional to ``len(A) * len(B)``. For
    Sections every sum of two pixel centres is formed exactly (an FFT
    convolution on a lattice of 1/8 pixel; t is taken to the nearest
    multiple of 1/8) and the pixels that receive one are in; with an empty
    operand the result is empty.

    Examples
    --------
    >>> from reconstruct import IntervalSet
    >>> minkowski_average(IntervalSet([(0, 1), (5, 6)]), IntervalSet([(1, 4)]), 0.5).intervals
    array([[0.5, 2.5],
           [3. , 5. ]])
    """
    t = _check_weight(t)
    _check_same_kind(A, B, "minkowski_average")
    if t == 1.0:
        return A
    if t == 0.0:
        return B
    return _kernels.minkowski(A, B, t)


def hausdorff(A: AnySet, B: AnySet) -> float:
    """The Hausdorff distance ``max(sup_a dist(a, B), sup_b dist(b, A))``.

    Parameters
    ----------
    A, B : float, ndarray, IntervalSet or Section
        Two sets of the same kind.

    Returns
    -------
    float
        Exact for IntervalSets (linear time). For Sections, in physical
        units between the pixel-centre sets, by Euclidean distance
        transforms; 0 for two empty sections and infinity for one.

    Examples
    --------
    >>> from reconstruct import IntervalSet
    >>> hausdorff(IntervalSet([(0, 1)]), IntervalSet([(0, 3)]))
    2.0
    """
    _check_same_kind(A, B, "hausdorff")
    return _kernels.hausdorff(A, B)


def directed_hausdorff(A: AnySet, B: AnySet) -> float:
    """The directed Hausdorff distance ``sup_{a ∈ A} dist(a, B)``.

    Parameters
    ----------
    A, B : float, ndarray, IntervalSet or Section
        Two sets of the same kind.

    Returns
    -------
    float
        How far A reaches out of B; zero when A ⊆ B.

    Examples
    --------
    >>> from reconstruct import IntervalSet
    >>> A, B = IntervalSet([(0, 1)]), IntervalSet([(0, 3)])
    >>> directed_hausdorff(A, B), directed_hausdorff(B, A)
    (0.0, 2.0)
    """
    _check_same_kind(A, B, "directed_hausdorff")
    return _kernels.directed(A, B)


def spline_step(sets, m, average=metric_average, workers=None):
    """One step of the degree-m spline scheme on a list of sets: the
    linear refinement ``F_0, F_0 ⊕ F_1, F_1, ...`` and then m − 1 rounds of
    averaging consecutive pairs, all with weight 1/2; the 2n − m sets that
    come out (:mod:`reconstruct.subdivision`).

    A set paired with itself is its own average (the padded ends), and an
    input set that comes out is the same object. With the metric average,
    a kind that registered a batch step (Sections: every round of a span
    in one task on ``workers``) runs it; otherwise the rounds run pair by
    pair here.
    """
    links = link_distance_of(average)
    batch = _kernels.metric_spline_steps.get(type(sets[0])) if average is metric_average or links is not None \
        else None
    if batch is not None:
        return batch(sets, m, workers, links)
    halves = average_pairs(sets, 0.5, average)
    sets = [f for pair in zip(sets, halves) for f in pair] + [sets[-1]]
    for _ in range(m - 1):
        sets = average_pairs(sets, 0.5, average)
    return sets


def average_pairs(sets, t, average=metric_average):
    """``[average(sets[i], sets[i + 1], t)]`` for every consecutive pair.

    A pair of one set with itself (the padded ends of subdivision) gives
    that set back.
    """
    out = list(sets[:-1])  # a set paired with itself is its own average
    for i in range(len(sets) - 1):
        if sets[i] is not sets[i + 1]:
            out[i] = average(sets[i], sets[i + 1], t)
    return out


def _check_weight(t):
    try:
        t = float(t)
    except (TypeError, ValueError):
        raise InputError(f"weight t must be a number, got {t!r}") from None
    if not 0.0 <= t <= 1.0:
        raise InputError(f"weight t must lie in [0, 1], got {t!r}")
    return t


# Numbers and points: every average is the linear one.
def _linear(A, B, t):
    return t * A + (1.0 - t) * B


def _point_distance(A, B):
    return float(np.linalg.norm(np.asarray(A, dtype=np.float64) - B))


for _type in (numbers.Real, np.ndarray):
    _kernels.metric.register(_type, _linear)
    _kernels.minkowski.register(_type, _linear)
    _kernels.hausdorff.register(_type, _point_distance)
    _kernels.directed.register(_type, _point_distance)
