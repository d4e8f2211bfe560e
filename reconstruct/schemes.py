"""The refinement schemes by name: what each one is, how it refines a
stack, and how far along z its refined sections reach.

Every scheme is one entry of ``SCHEMES`` (the spline degrees are one
family, ``bspline<m>``). :func:`reconstruct.pipeline.refine`,
leave-one-out (:mod:`reconstruct.evaluate`) and the command line's help
read it, so a new scheme is a new entry here. This module loads no
numerical library; each scheme's code is imported when it refines.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from .errors import InputError

__all__ = ["Scheme", "SCHEMES", "scheme_of", "schemes_help"]


@dataclass(frozen=True)
class Scheme:
    """One refinement scheme.

    Attributes
    ----------
    name : str
        As it is asked for (a family: its pattern, such as ``bspline<m>``).
    help : str
        What it is, in a phrase.
    refine : callable
        ``refine(stack, levels, *, name, average, jobs)``: the refined
        stack (``name`` the scheme as asked, for a family's member).
    support : callable
        ``support(name)``: how many input sections on each side of a gap
        its refined sections there depend on (leave-one-out drops only
        sections within it).
    """

    name: str
    help: str
    refine: object
    support: object


def _spline(stack, levels, *, name, average, jobs):
    return stack.refine(name, levels, average=average, jobs=jobs)


def _spline_support(name):
    from .subdivision import scheme_degree

    return scheme_degree(name) + 1


def _cubic(stack, levels, *, name, average, jobs):
    from .cubic import refine_cubic

    return refine_cubic(stack, levels, average=average, jobs=jobs)


def _sdf(stack, levels, *, name, average, jobs):
    from .shape_based import refine_sdf

    return refine_sdf(stack, levels)


def _rows(stack, levels, *, name, average, jobs):
    from .rows import refine_rows

    return refine_rows(stack, levels, scheme=name)


SCHEMES = {s.name: s for s in (
    Scheme("cubic", "the default, smooth and interpolating, cubic curves along metric chains", _cubic,
           lambda name: 2),  # a gap's tangents reach a section beyond it
    Scheme("linear", "metric-average subdivision of degree 1, piecewise linear and interpolating", _spline,
           _spline_support),
    Scheme("chaikin", "metric-average subdivision of degree 2, Chaikin's, smooth and approximating", _spline,
           _spline_support),
    Scheme("bspline<m>", "metric-average subdivision of degree m from 1 to 9, e.g. bspline3, approximating",
           _spline, _spline_support),
    Scheme("sdf", "signed-distance blend, the usual baseline", _sdf, lambda name: 1),
    Scheme("spline-rows", "every grid row interpolated along z as a 2D shape from its 1D sections, by splines", _rows,
           lambda name: 3),  # the cubics that locate a PCT need four sections
    Scheme("holder-rows", "as spline-rows, with Hoelder holes", _rows, lambda name: 3),
)}


def scheme_of(name: str) -> Scheme:
    """The :class:`Scheme` a name asks for, or an InputError listing them.

    Parameters
    ----------
    name : str
        A scheme's name, or a member of a family (``bspline3``).

    Returns
    -------
    Scheme
        For a family's member, the family's entry.

    Examples
    --------
    >>> scheme_of("bspline3").name
    'bspline<m>'
    >>> scheme_of("bspline99")
    Traceback (most recent call last):
    ...
    reconstruct.errors.InputError: unknown scheme 'bspline99': bspline<m> takes a degree m from 1 to 9
    """
    if isinstance(name, str) and name in SCHEMES and "<" not in name:
        return SCHEMES[name]
    match = re.fullmatch(r"bspline([0-9]+)", str(name))
    if match:
        from .subdivision import MAX_DEGREE

        if not 1 <= int(match.group(1)) <= MAX_DEGREE:
            raise InputError(f"unknown scheme {name!r}: bspline<m> takes a degree m from 1 to {MAX_DEGREE}")
        return SCHEMES["bspline<m>"]
    raise InputError(f"unknown scheme {name!r}: use one of {', '.join(SCHEMES)}")


def schemes_help() -> str:
    """Every scheme with its phrase, for the command line's help.

    Returns
    -------
    help : str
        ``"name: phrase; ..."``, in the order of :data:`SCHEMES`.
    """
    return "; ".join(f"{s.name}: {s.help}" for s in SCHEMES.values())
