"""Spline subdivision schemes written as repeated binary averages.

Dyn and Farkhi's survey (§6, eqs. 14–18): one step of the degree-m spline
scheme is one linear refinement

    F_{2i} = F_i,   F_{2i+1} = F_i ⊕_{1/2} F_{i+1}                  (17)

followed by m − 1 rounds of averaging consecutive pairs

    F_{i+1/2} = F_i ⊕_{1/2} F_{i+1}.                                (18)

With numbers this is the classic scheme (m = 1 linear, m = 2 Chaikin, and
so on, converging to the uniform B-spline of degree m); with the metric
average it refines sets without convexifying them. The position of every
set (its z) is carried through the same averages, so uneven spacing is
followed exactly.

Ends. The plain scheme loses m − 1 sets at each end per step (its range
shrinks toward the interior). The default, endpoint-interpolating variant
pads the first and last set with m − 1 copies once: copies average to
themselves, so they reproduce at every level, and the degree-m B-spline
with an m-fold end control point passes through it. The result spans
exactly [z_first, z_last] and keeps the end sets.

Every level is computed from the previous one only; within a level, each
averaging round replaces the previous round. The sets of one step come
from :func:`reconstruct.average.spline_step`, which lets a kind of set run
the step as one batch (Sections: tasks of every round of a span).
"""

from __future__ import annotations

import re
from typing import TYPE_CHECKING, Any

from .average import linked_average, spline_step

if TYPE_CHECKING:
    from collections.abc import Callable, Sequence

    from ._workers import Workers
from .errors import InputError

__all__ = ["scheme_degree", "refine_run"]

_NAMES = {"linear": 1, "chaikin": 2}

#: The highest spline degree: each level costs m - 1 rounds of averages
#: over every section, and its sets smooth less with every degree above a few.
MAX_DEGREE = 9


def scheme_degree(scheme: str = "chaikin", degree: int | None = None) -> int:
    """The spline degree m of a scheme name (or of an explicit degree).

    Parameters
    ----------
    scheme : str
        ``"linear"`` (m = 1), ``"chaikin"`` (m = 2) or ``"bspline<m>"``.
    degree : int, optional
        An explicit degree, which must agree with ``scheme`` if both are
        given by the caller.

    Returns
    -------
    int
    """
    if degree is not None:
        if isinstance(degree, bool) or not isinstance(degree, int) or not 1 <= degree <= MAX_DEGREE:
            raise InputError(f"degree must be an integer from 1 to {MAX_DEGREE}, got {degree!r}")
        return degree
    if scheme in _NAMES:
        return _NAMES[scheme]
    match = re.fullmatch(r"bspline([1-9][0-9]*)", str(scheme))
    if match:
        return scheme_degree(degree=int(match.group(1)))
    raise InputError(
        f"unknown scheme {scheme!r}: use 'linear', 'chaikin', 'bspline<m>' (e.g. 'bspline3') or degree=m"
    )


def _step(items, m, average, workers):
    """One refinement step on a list of (z, set)."""
    z = [zf[0] for zf in items]
    sets = [zf[1] for zf in items]
    z = [v for pair in zip(z, _midpoints(z)) for v in pair] + [z[-1]]
    for _ in range(m - 1):
        z = _midpoints(z)
    return list(zip(z, spline_step(sets, m, average, workers)))


def _midpoints(z):
    return [0.5 * (za + zb) for za, zb in zip(z, z[1:])]


def refine_run(z: Sequence[float], sets: Sequence[Any], m: int, levels: int, *, average: Callable = linked_average,
               shrink: bool = False, workers: Workers | None = None) -> tuple[list[float], list]:
    """Refine one run of non-empty sets.

    Parameters
    ----------
    z : sequence of float
        Strictly increasing positions.
    sets : sequence
        One set per z (numbers, points, IntervalSets or Sections).
    m : int
        Spline degree.
    levels : int
        Number of refinement steps.
    average : callable, optional
        ``average(A, B, t)``; the linked metric average by default
        (:func:`~reconstruct.linked_average`).
    shrink : bool, optional
        Run the paper's plain scheme, whose range shrinks, instead of
        keeping the end sets (default).
    workers : Workers, optional
        Where the averages of a round run (they are independent).

    Returns
    -------
    z : list of float
    sets : list
    """
    items = list(zip((float(v) for v in z), sets))
    if not shrink:
        items = [items[0]] * (m - 1) + items + [items[-1]] * (m - 1)
    for _ in range(levels):
        if len(items) < 2:
            break
        items = _step(items, m, average, workers)
    out = _unpadded(items)
    return [zf[0] for zf in out], [zf[1] for zf in out]


def _unpadded(items):
    """The items with the padded copies of the end sets made one set each."""
    out = [items[0]] if items else []
    for zf in items[1:]:
        if not (zf[1] is out[-1][1] and zf[0] == out[-1][0]):
            out.append(zf)
    return out
