"""Averages and distances of sets, one name for every kind of set.

``metric_average``, ``minkowski_average``, ``hausdorff`` and
``directed_hausdorff`` accept plain numbers, points (numpy arrays), 1D
:class:`~reconstruct.IntervalSet` and 2D :class:`~reconstruct.Section`.
They validate once here and dispatch on the type of the first operand to a
private kernel, so subdivision code can be written once for all of them.
"""

import functools
import numbers

import numpy as np

from . import _average2d
from .errors import InputError
from .intervals import (
    IntervalSet,
    _directed_hausdorff,
    _hausdorff,
    _metric_average,
    _minkowski_average,
)
from .section import Section

__all__ = ["metric_average", "minkowski_average", "hausdorff", "directed_hausdorff"]


def metric_average(A, B, t):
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
    >>> A = IntervalSet([(0, 1), (5, 6)])
    >>> B = IntervalSet([(1, 4)])
    >>> metric_average(A, B, 0.5).intervals
    array([[0.5, 2. ],
           [4. , 5. ]])
    """
    t = _check_weight(t)
    _check_same_kind(A, B, "metric_average")
    if t == 1.0:
        return A
    if t == 0.0:
        return B
    if A is B:
        return A
    return _metric_kernel(A, B, t)


def minkowski_average(A, B, t):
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
    return _minkowski_kernel(A, B, t)


def hausdorff(A, B):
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
    return _hausdorff_kernel(A, B)


def directed_hausdorff(A, B):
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
    return _directed_kernel(A, B)


def _average_pairs(sets, t, average=metric_average):
    """``[average(sets[i], sets[i + 1], t)]`` for every consecutive pair.

    A pair of one set with itself (the padded ends of subdivision) gives
    that set back.
    """
    out = list(sets[:-1])  # a set paired with itself is its own average
    for i in range(len(sets) - 1):
        if sets[i] is not sets[i + 1]:
            out[i] = average(sets[i], sets[i + 1], t)
    return out


#: Output sets per task of a spline step (even, so that spans start at an
#: input set): a set at a cut has its boundary model built in both tasks,
#: about 2 more model builds per 25 for Chaikin (refine of 51 sections of
#: 1021² at one job: 23.1-25.4 s against 21.6-24.0 s as one span, within
#: this machine's noise), and tasks enough for workers to share.
_SPAN = 16


def _metric_spline_step(sets, m, workers=None):
    """One step of the degree-m spline scheme on Sections by metric
    averages: the linear refinement ``F_0, F_0 ⊕ F_1, F_1, ...`` and then
    m − 1 rounds of averaging consecutive pairs, all with weight 1/2
    (:mod:`reconstruct.subdivision`); the 2n − m sets that come out.

    The step runs as tasks on ``workers`` (a
    :class:`~reconstruct._workers.Workers`), each task every round for one
    span of ``_SPAN`` output sets, from the input sets that span needs: the
    sets between the rounds stay in the task, neither sent back nor waited
    for. The spans are the same however many workers there are, so the
    result is too. Spans start at an input set, so for Chaikin no average
    is computed in two tasks. A set paired with itself is its own average,
    and an input set that comes out is the same object.
    """
    first = sets[0]
    for s in sets[1:]:
        _check_same_kind(first, s, "metric_average")
    n = len(sets)
    count = 2 * n - m
    if count <= 0:
        return []
    # Identity classes: one number for one set object repeated.
    ids = []
    for i, s in enumerate(sets):
        ids.append(ids[-1] if i and s is sets[i - 1] else i)
    # Spans of a fixed length, wherever and on however many workers they
    # run: a set's boundary model is built on the box of its neighbours in
    # the span, and ties between equidistant nearest points can fall the
    # other way on another box, so cuts that moved with the number of
    # workers moved pixels too (1-2 pixels in up to 7 of 48 layers).
    cuts = list(range(0, count, _SPAN)) + [count]
    if workers is not None:
        Section._measure_edges(sets, workers)
    tasks = []
    for p, q in zip(cuts, cuts[1:]):
        lo, hi = p // 2, (q + m - 1) // 2 + 1  # the input sets of output positions [p, q)
        tasks.append(([(s.mask, s._known_edge()) for s in sets[lo:hi]], p - 2 * lo, q - p, ids[lo:hi]))
    work = n * first.grid.shape[0] * first.grid.shape[1]
    parallel = workers is not None and len(workers.split(len(tasks), work)) > 1
    run = workers.map if parallel else lambda fn, ts, *a: [fn(x, *a) for x in ts]
    results = run(_metric_spline_span, tasks, m, first.grid.spacing)
    out = []
    for outputs in results:
        made = {}
        for key, value in outputs:
            if key[0] == "in":
                out.append(sets[key[1]])
            else:
                if key not in made:
                    made[key] = Section._wrap(value[0], first.grid, value[1])
                out.append(made[key])
    return out


def _metric_spline_span(task, m, spacing):
    """Every round of one spline step for output positions ``[start,
    start + length)`` of the task's input sets (see
    :func:`_metric_spline_step`), as ``(key, (mask, edge) or None)``."""
    items, start, length, ids = task
    values = {("in", i): item for i, item in zip(ids, items)}
    keys = [("in", i) for i in ids]
    halves = _metric_round(values, keys, ("h",), spacing)
    keys = [k for pair in zip(keys, halves) for k in pair] + keys[-1:]
    keys = keys[start:start + length + m - 1]
    for r in range(1, m):
        keys = _metric_round(values, keys, ("r", r), spacing)
        values = {k: values[k] for k in set(keys)}  # the sets of earlier rounds go
    return [(k, None if k[0] == "in" else values[k]) for k in keys]


def _metric_round(values, keys, tag, spacing):
    """Averages of consecutive sets named by ``keys`` (a name repeated is
    one set, its own average), added to ``values``; their names. Runs of
    consecutive pairs go to the kernel together, which builds every set's
    boundary model once for both of its pairs."""
    out = [k if k == keys[j + 1] else tag + (keys[j], keys[j + 1]) for j, k in enumerate(keys[:-1])]
    todo = [j for j, k in enumerate(out) if k not in values]
    runs = []
    for j in todo:
        if runs and runs[-1][-1] == j - 1:
            runs[-1].append(j)
        else:
            runs.append([j])
    for run in runs:
        averages = _average2d.metric_average_pairs([values[keys[j]] for j in run + [run[-1] + 1]], 0.5, spacing)
        for j, value in zip(run, averages):
            values[out[j]] = value
    return out


def _check_weight(t):
    try:
        t = float(t)
    except (TypeError, ValueError):
        raise InputError(f"weight t must be a number, got {t!r}") from None
    if not 0.0 <= t <= 1.0:
        raise InputError(f"weight t must lie in [0, 1], got {t!r}")
    return t


def _kind(x):
    if isinstance(x, numbers.Real):
        return "number"
    if isinstance(x, np.ndarray):
        return "point"
    return type(x).__name__


def _check_same_kind(A, B, name):
    ka, kb = _kind(A), _kind(B)
    if ka != kb:
        raise InputError(f"{name}: operands must be of the same kind, got {ka} and {kb}")
    check = getattr(A, "_check_compatible", None)
    if check is not None:
        check(B, name)


@functools.singledispatch
def _metric_kernel(A, B, t):
    raise TypeError(f"metric_average: unsupported set type {type(A).__name__}")


@functools.singledispatch
def _minkowski_kernel(A, B, t):
    raise TypeError(f"minkowski_average: unsupported set type {type(A).__name__}")


@functools.singledispatch
def _hausdorff_kernel(A, B):
    raise TypeError(f"hausdorff: unsupported set type {type(A).__name__}")


@functools.singledispatch
def _directed_kernel(A, B):
    raise TypeError(f"directed_hausdorff: unsupported set type {type(A).__name__}")


# Numbers and points: every average is the linear one.
def _linear(A, B, t):
    return t * A + (1.0 - t) * B


def _point_distance(A, B):
    return float(np.linalg.norm(np.asarray(A, dtype=np.float64) - B))


for _type in (numbers.Real, np.ndarray):
    _metric_kernel.register(_type, _linear)
    _minkowski_kernel.register(_type, _linear)
    _hausdorff_kernel.register(_type, _point_distance)
    _directed_kernel.register(_type, _point_distance)


def _wrap(kernel):
    def run(A, B, *args):
        return IntervalSet._from_canonical(kernel(A._iv, B._iv, *args))

    return run


_metric_kernel.register(IntervalSet, _wrap(_metric_average))
_minkowski_kernel.register(IntervalSet, _wrap(_minkowski_average))
_hausdorff_kernel.register(IntervalSet, lambda A, B: _hausdorff(A._iv, B._iv))
_directed_kernel.register(IntervalSet, lambda A, B: _directed_hausdorff(A._iv, B._iv))


def _section_kernel(kernel):
    def run(A, B, *args):
        return Section._wrap(kernel(A.mask, B.mask, *args), A.grid)

    return run


@_metric_kernel.register(Section)
def _section_metric_average(A, B, t):
    mask, edge = _average2d.metric_average((A.mask, A._known_edge()), (B.mask, B._known_edge()), t,
                                            A.grid.spacing)
    return Section._wrap(mask, A.grid, edge)


_minkowski_kernel.register(Section, _section_kernel(_average2d.minkowski_average))
_hausdorff_kernel.register(Section, lambda A, B: _average2d.hausdorff(A.mask, B.mask, A.grid.spacing))
_directed_kernel.register(Section, lambda A, B: _average2d.directed_hausdorff(A.mask, B.mask, A.grid.spacing))
