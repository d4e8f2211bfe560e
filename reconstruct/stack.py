"""Stacks of parallel sections: a set-valued function of z."""

from __future__ import annotations

import math
import numbers
from typing import TYPE_CHECKING, Any

import numpy as np

from ._kernels import kind_of as _kind
from ._tolerances import LEVELS_SLACK
from ._workers import Workers
from .average import hausdorff, linked_average
from .errors import InputError
from .section import Section
from .subdivision import refine_run, scheme_degree

if TYPE_CHECKING:
    from collections.abc import Callable, Iterator, Sequence
    from concurrent.futures import Executor

    from numpy.typing import ArrayLike

    from .grid import Grid

__all__ = ["SliceStack", "default_levels", "is_absent"]

#: The most refinement levels chosen by default: 8 sections per gap.
MOST_LEVELS = 3
#: The default levels' rule in words, as the command's note and the report give it.
DEFAULT_LEVELS_RULE = f"refined sections one to two pixels apart, at most {MOST_LEVELS} levels"


def default_levels(z: ArrayLike, pixel_size: float, *, most: int = MOST_LEVELS) -> int:
    """The refinement levels that bring the spacing of ``z`` down to the
    pixel size and no finer: ``floor(log2(spacing / pixel_size))``, from 0
    to ``most``, so that the refined spacing is from one to two pixels.

    Finer sections than pixels add cost and no accuracy: on the analytic
    shapes, one level more than this lowers the mesh's largest error
    against the truth by at most 0.06 pixel and its mean by at most 0.03,
    and raises them about as often (docs/meshing.md). The spacing is the
    median gap between consecutive sections.

    Parameters
    ----------
    z : (n,) array_like of float
        Section positions, increasing.
    pixel_size : float
        The pixel's side, in the units of z.
    most : int, optional
        The most levels to give (default :data:`MOST_LEVELS`).

    Returns
    -------
    int

    Examples
    --------
    >>> default_levels([0.0, 3.0, 6.0], 1.0)
    1
    >>> default_levels([0.0, 3.0, 6.0], 0.75)
    2
    >>> default_levels([0.0, 0.25, 0.5], 0.005)
    3
    """
    gaps = np.diff(np.asarray(z, dtype=float))
    if gaps.size == 0 or not pixel_size > 0:
        return most
    ratio = float(np.median(gaps)) / pixel_size
    if not ratio > 1:
        return 0
    if not math.isfinite(ratio):
        return most
    return int(min(most, math.floor(math.log2(ratio) + LEVELS_SLACK)))


def is_absent(s: Any) -> bool:
    """Whether a stack's section marks where the object is absent.

    Parameters
    ----------
    s : set or None
        A section of a :class:`SliceStack`.

    Returns
    -------
    bool
        True for None and for an empty set (an empty Section).

    Examples
    --------
    >>> from reconstruct import IntervalSet
    >>> is_absent(None), is_absent(IntervalSet([(0, 1)]))
    (True, False)
    """
    return s is None or bool(getattr(s, "is_empty", False))


class SliceStack:
    """Sections at increasing z: the samples F(z_i) of a set-valued function.

    Parameters
    ----------
    z : (n,) array_like of float
        Strictly increasing positions in physical units; the spacing may be
        uneven.
    sections : sequence of length n
        One set per z, all of one kind: :class:`~reconstruct.Section` (all on
        one grid), :class:`~reconstruct.IntervalSet`, numbers or points.
        Empty sections (an empty Section, or None) mark where the object is
        absent: they split the stack into runs.

    Raises
    ------
    ValueError
        On NaN, infinite, unsorted or repeated z, a length mismatch, mixed
        kinds or mixed grids; the message gives the offending index.

    Examples
    --------
    >>> from reconstruct import IntervalSet
    >>> stack = SliceStack([0.0, 1.0], [IntervalSet([(0, 1)]), IntervalSet([(0, 3)])])
    >>> stack.refine("linear", levels=1).sections[1]
    IntervalSet([[0.0, 2.0]])
    >>> stack.at(0.25)
    IntervalSet([[0.0, 1.5]])
    """

    __slots__ = ("_z", "_sections", "_grid")

    def __init__(self, z: ArrayLike, sections: Sequence[Any]) -> None:
        z = _checked_z(z)
        sections = list(sections)
        if len(sections) != z.size:
            raise InputError(f"SliceStack: {z.size} z values but {len(sections)} sections")
        if z.size == 0:
            raise InputError("SliceStack: no sections")
        _check_order(z)
        _check_kinds(sections)
        z.flags.writeable = False
        self._z = z
        self._sections = tuple(sections)
        self._grid = _common_grid(z, sections)

    @property
    def z(self) -> np.ndarray:
        """z : (n,) float64, the positions (read-only)."""
        return self._z

    @property
    def sections(self) -> tuple:
        """tuple of length n, the sets (None or empty Sections where absent)."""
        return self._sections

    @property
    def grid(self) -> Grid | None:
        """Grid or None, the grid of the Sections."""
        return self._grid

    def __len__(self) -> int:
        return len(self._sections)

    def __iter__(self) -> Iterator[tuple[float, Any]]:
        return zip(self._z.tolist(), self._sections)

    def __repr__(self) -> str:
        return (f"SliceStack({len(self)} sections, z in [{self._z[0]:.6g}, {self._z[-1]:.6g}], "
                f"{len(self.runs())} run(s))")

    def runs(self) -> list[tuple[int, int]]:
        """Index ranges of the runs of consecutive non-empty sections.

        Returns
        -------
        list of (start, stop) tuples
            ``sections[start:stop]`` are non-empty.
        """
        out, start = [], None
        for i, s in enumerate(self._sections):
            if is_absent(s):
                if start is not None:
                    out.append((start, i))
                start = None
            elif start is None:
                start = i
        if start is not None:
            out.append((start, len(self._sections)))
        return out

    def default_levels(self) -> int:
        """The data's refinement levels.

        Returns
        -------
        int
            :func:`default_levels` of the z and the grid's pixel size
            (:data:`MOST_LEVELS` without a grid).
        """
        if self._grid is None:
            return MOST_LEVELS
        return default_levels(self._z, max(self._grid.spacing))

    def refine(self, scheme: str = "chaikin", levels: int = 3, *, degree: int | None = None,
               average: Callable = linked_average, shrink: bool = False,
               jobs: int | Executor | None = None) -> SliceStack:
        """Refine the stack by a spline subdivision scheme of metric averages.

        Parameters
        ----------
        scheme : str, optional
            ``"linear"``, ``"chaikin"`` (default) or ``"bspline<m>"``.
        levels : int, optional
            Number of refinement steps (default 3).
        degree : int, optional
            The spline degree m instead of a scheme name.
        average : callable, optional
            ``average(A, B, t)``: :func:`~reconstruct.linked_average`
            (default: the metric average part by part, with the parts of
            consecutive sections linked), :func:`~reconstruct.metric_average`
            (the plain metric average of whole sections) or e.g.
            :func:`~reconstruct.minkowski_average`.
        shrink : bool, optional
            Run the paper's plain scheme, whose range shrinks at each level.
            By default the first and last section of every run are kept,
            and the run spans exactly their z (what lies beyond them is
            :mod:`reconstruct.ends`' concern).
        jobs : int or concurrent.futures.Executor, optional
            Where the independent averages of each round run: this many
            local processes (default: one per core; small stacks stay in
            this process), or an executor such as a Dask cluster's
            ``Client.get_executor()``. The result does not depend on it.

        Returns
        -------
        SliceStack
            Every refined set with the z carried through the same averages;
            the empty input sections are kept, between the refined runs.

        Notes
        -----
        A metric average with an empty set is not defined, so every run of
        non-empty sections is refined on its own (see :meth:`runs`).
        """
        m = scheme_degree(scheme, degree)
        if isinstance(levels, bool) or not isinstance(levels, numbers.Integral) or levels < 0:
            raise InputError(f"levels must be a non-negative integer, got {levels!r}")
        with Workers.of(jobs) as workers:
            return self._refine(m, int(levels), average, bool(shrink), workers)

    def _refine(self, m, levels, average, shrink, workers):
        return self.map_runs(lambda z, sets: refine_run(z, sets, m, levels, average=average, shrink=shrink,
                                                         workers=workers))

    def map_runs(self, refine: Callable) -> SliceStack:
        """The stack with every run of non-empty sections replaced.

        Parameters
        ----------
        refine : callable
            ``refine(z, sections) -> (z list, sections list)`` for one run.

        Returns
        -------
        SliceStack
            Empty sections kept where they were.
        """
        z_out, s_out = [], []
        previous = 0
        for start, stop in self.runs():
            z_out += self._z[previous:start].tolist()
            s_out += list(self._sections[previous:start])
            zr, sr = refine(self._z[start:stop], list(self._sections[start:stop]))
            z_out += list(zr)
            s_out += list(sr)
            previous = stop
        z_out += self._z[previous:].tolist()
        s_out += list(self._sections[previous:])
        return SliceStack(z_out, s_out)

    def at(self, z: float, *, average: Callable = linked_average) -> Any:
        """The section at any z in range, by the metric piecewise-linear
        interpolant between the two neighbouring sets (``average`` as for
        :meth:`refine`).

        ``F(z) = F_i ⊕_λ F_{i+1}`` with ``λ = (z_{i+1} - z) / (z_{i+1} - z_i)``
        (the survey's F^k(t), §6). Between a set and an empty section the
        object is absent: the result is empty (None, or an empty Section).

        Parameters
        ----------
        z : float
            In the stack's range.
        average : callable, optional
            ``average(A, B, t)``, as for :meth:`refine`.

        Returns
        -------
        set
            Of the stack's kind.

        Raises
        ------
        ValueError
            If z is outside [z_first, z_last] or not a number.
        """
        try:
            z = float(z)
        except (TypeError, ValueError):
            raise InputError(f"SliceStack.at: z must be a number, got {z!r}") from None
        lo, hi = self._z[0], self._z[-1]
        if not (lo <= z <= hi) or math.isnan(z):
            raise InputError(f"SliceStack.at: z = {z!r} is outside the stack's range [{float(lo)!r}, {float(hi)!r}]")
        i = int(np.searchsorted(self._z, z, side="right")) - 1
        if self._z[i] == z:
            return self._sections[i]
        a, b = self._sections[i], self._sections[i + 1]
        if is_absent(a) or is_absent(b):
            return self.empty_section()
        lam = (self._z[i + 1] - z) / (self._z[i + 1] - self._z[i])
        return average(a, b, lam)

    def empty_section(self) -> Section | None:
        """An empty set of the stack's kind.

        Returns
        -------
        Section or None
            An empty Section on the stack's grid, or None for other kinds.
        """
        if self._grid is not None:
            return Section(np.zeros(self._grid.shape, bool), self._grid)
        return None

    def distances(self) -> np.ndarray:
        """Hausdorff distance between every pair of consecutive sets in a run.

        Returns
        -------
        (n - 1,) float64
            NaN where one of the two is empty.
        """
        out = np.full(max(len(self) - 1, 0), np.nan)
        for i, (a, b) in enumerate(zip(self._sections, self._sections[1:])):
            if not (is_absent(a) or is_absent(b)):
                out[i] = hausdorff(a, b)
        return out


def _checked_z(z):
    try:
        z = np.array(z, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise InputError("SliceStack: z must be a sequence of numbers") from None
    bad = np.flatnonzero(~np.isfinite(z))
    if bad.size:
        i = int(bad[0])
        raise InputError(f"SliceStack: z[{i}] is {float(z[i])!r}; z must be finite")
    return z


def _check_order(z):
    steps = np.flatnonzero(np.diff(z) <= 0)
    if steps.size:
        i = int(steps[0]) + 1
        word = "repeats" if z[i] == z[i - 1] else "is below"
        raise InputError(f"SliceStack: z[{i}] = {float(z[i])!r} {word} z[{i - 1}] = {float(z[i - 1])!r}; "
                         "z must be strictly increasing")


def _check_kinds(sections):
    present = [(i, _kind(s)) for i, s in enumerate(sections) if s is not None]
    for i, kind in present:
        if kind != present[0][1]:
            raise InputError(f"SliceStack: sections[{i}] is a {kind}, sections[0] a {present[0][1]}")


def _common_grid(z, sections):
    """The grid every Section of a stack shares (None for other kinds)."""
    grid = None
    for i, s in enumerate(sections):
        if isinstance(s, Section):
            if grid is None:
                grid = s.grid
            elif s.grid != grid:
                raise InputError(f"SliceStack: sections[{i}] (z = {float(z[i])!r}) is on a different grid")
    return grid
