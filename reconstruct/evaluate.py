"""How good is a reconstruction: leave-one-out, the truth, convergence."""

from __future__ import annotations

import math
import time
from typing import TYPE_CHECKING

import numpy as np

from ._tolerances import Z_MATCH
from ._workers import Workers
from .average import hausdorff, link_distance_of
from .ends import check_ends, close_between
from .errors import InputError
from .pipeline import refine, scheme_average
from .records import Convergence, ConvergenceRow, DroppedSection, LeaveOneOut, MeshToTruth, SectionError, TruthSections
from .schemes import scheme_of
from .section import Section
from .specks import drop_specks
from .stack import SliceStack

if TYPE_CHECKING:
    from collections.abc import Callable, Sequence
    from concurrent.futures import Executor

    import trimesh

    from .analytic import Shape

__all__ = ["leave_one_out", "truth_sections", "mesh_to_truth", "convergence", "dice"]


def dice(a: Section, b: Section) -> float:
    """Dice coefficient 2|A ∩ B| / (|A| + |B|) of two Sections (1 when both are empty).

    Parameters
    ----------
    a, b : Section
        On one grid.

    Returns
    -------
    float
        In [0, 1].
    """
    na, nb = np.count_nonzero(a.mask), np.count_nonzero(b.mask)
    if na + nb == 0:
        return 1.0
    return 2.0 * np.count_nonzero(a.mask & b.mask) / (na + nb)


def _support(scheme):
    return scheme_of(scheme).support(scheme)


def leave_one_out(stack: SliceStack, *, scheme: str = "cubic", levels: int = 3, max_sections: int = 8,
                  average: Callable | None = None, ends: str = "close", jobs: int | Executor | None = None
                  ) -> LeaveOneOut:
    """Drop each interior section, reconstruct from the others, compare at its z.

    Only the sections within the scheme's support (m + 1 on each side of
    the dropped one) are refined: farther ones do not reach its z. The
    refined sections then go through the stages the mesh's do: under
    ``ends="close"`` the holes and parts that end between two sections
    close by their own law (:func:`reconstruct.ends.close_between`), and
    the specks and detached bodies are dropped
    (:func:`reconstruct.specks.drop_specks`), both on the sections kept. When
    a stack has more interior sections than ``max_sections``, an evenly
    spaced sample of them is dropped, and the result says so. ``average``
    and ``ends`` are the reconstruction's, as for
    :func:`reconstruct.reconstruct`; ``jobs`` says where the dropped
    sections' reconstructions run, one task each (see
    :func:`reconstruct.reconstruct`).

    Parameters
    ----------
    stack : SliceStack
        The input sections.
    scheme : str, optional
        The scheme (:data:`reconstruct.schemes.SCHEMES`).
    levels : int, optional
        Refinement levels.
    max_sections : int, optional
        Interior sections dropped at most.
    average : callable, optional
        The scheme's average (default: :func:`~reconstruct.linked_average`).
    ends : {"close", "half", "flat"}, optional
        The end model.
    jobs : int or concurrent.futures.Executor, optional
        Where the dropped sections' reconstructions run.

    Returns
    -------
    LeaveOneOut
        One :class:`~reconstruct.records.DroppedSection` per dropped
        section (an empty reconstruction is infinitely far: null in JSON),
        ``max``, ``mean``, ``mean_dice``, ``sampled``, ``interior`` (how
        many could be dropped) and ``seconds``.
    """
    started = time.perf_counter()
    runs = stack.runs()
    candidates = [i for a, b in runs for i in range(a + 1, b - 1)]
    chosen = candidates
    if len(candidates) > max_sections:
        chosen = sorted({candidates[int(round(k))] for k in np.linspace(0, len(candidates) - 1, max_sections)})
    check_ends(ends)
    average = scheme_average(average)
    w = _support(scheme)
    tasks = []
    for i in chosen:
        a, b = next((a, b) for a, b in runs if a <= i < b)
        keep = [k for k in range(max(a, i - w), min(b, i + w + 1)) if k != i]
        tasks.append((i, float(stack.z[i]), stack.sections[i],
                      SliceStack(stack.z[keep], [stack.sections[k] for k in keep])))
    # A dropped section's reconstruction is a few sections' work: the
    # workers take one each (all stay here when they are small).
    work = sum(len(sub) * sub.grid.shape[0] * sub.grid.shape[1] << levels for *_, sub in tasks)
    with Workers.of(jobs) as workers:
        spans = workers.split(len(tasks), work, most=1)
        rows = [r for done in workers.map(_dropped, [tasks[a:b] for a, b in spans], scheme, levels, average, ends)
                for r in done]
    return LeaveOneOut.of(rows, sampled=len(chosen) < len(candidates), interior=len(candidates),
                          seconds=time.perf_counter() - started)


def _dropped(tasks, scheme, levels, average, ends):
    """Each section ``i`` at ``z`` against the reconstruction from ``sub``,
    its neighbours on each side within its run (farther ones do not reach
    its z): ``tasks`` holds ``(i, z, section, sub)``. Returns a
    :class:`~reconstruct.records.DroppedSection` for each."""
    out = []
    for i, z, S, sub in tasks:
        refined = refine(sub, scheme, levels, average=average, jobs=1)
        if ends == "close":
            refined, _ = close_between(refined, sub, link_distance=link_distance_of(average), jobs=1)
        F = drop_specks(refined, sub, jobs=1)[0].at(z, average=average)
        if F is None or F.is_empty:  # e.g. signed distances of sections that do not overlap
            out.append(DroppedSection(i, z, math.inf, 0.0, True))
        else:
            out.append(DroppedSection(i, z, float(hausdorff(F, S)), float(dice(F, S)), False))
    return out


def truth_sections(refined: SliceStack, shape: Shape, spacing: float) -> TruthSections:
    """Hausdorff distance between the true and the reconstructed section at
    every refined z, and at the shape's reference heights (e.g. the survey's
    four sections, by the metric interpolant).

    Parameters
    ----------
    refined : SliceStack
        The refined sections.
    shape : analytic shape
        The truth (:func:`reconstruct.analytic.shape`).
    spacing : float
        The input's spacing, which sets the shape's interior.

    Returns
    -------
    TruthSections
        ``per_z`` and ``reference`` are lists of
        :class:`~reconstruct.records.SectionError`; ``max_interior`` is the
        max over ``shape.interior(spacing)``.
    """
    grid = refined.grid
    lo, hi = shape.interior(spacing)
    rows = [r for r in (_against_truth(z, F, shape, grid) for z, F in refined
                        if shape.z_range[0] <= z <= shape.z_range[1]) if r is not None]
    ref = _reference_errors(refined, shape, spacing)
    inner = [r.hausdorff for r in rows if lo - Z_MATCH <= r.z <= hi + Z_MATCH]
    return TruthSections(rows, max(r.hausdorff for r in rows), max(inner) if inner else None, [lo, hi], ref,
                         max((r.hausdorff for r in ref), default=None))


def _reference_errors(refined, shape, spacing):
    """The errors at the shape's reference heights within the stack, by the stack's interpolant."""
    zs = [z for z in shape.reference_z(spacing) if refined.z[0] <= z <= refined.z[-1]]
    return [SectionError(float(z), float(hausdorff(refined.at(z), Section.from_geometry(shape.section(z),
                                                                                         refined.grid))))
            for z in zs]


def _against_truth(z, F, shape, grid):
    """The error of section ``F`` at ``z`` (inf if only one side is empty; None if both are)."""
    T = Section.from_geometry(shape.section(z), grid)
    if F is None or F.is_empty:
        return None if T.is_empty else SectionError(float(z), math.inf)
    return SectionError(float(z), float(hausdorff(F, T)))


def mesh_to_truth(mesh: trimesh.Trimesh, shape: Shape, spacing: float, *, samples: int = 60_000) -> MeshToTruth:
    """Two-sided mesh-to-surface distances, over the whole object and its
    interior (on the same sample points).

    Parameters
    ----------
    mesh : trimesh.Trimesh
    shape : analytic shape
        The truth, whose ``sdf`` gives its exact surface.
    spacing : float
        The input's spacing, which sets the shape's interior.
    samples : int, optional
        Points per side (:func:`reconstruct.surface.surface_distance`).

    Returns
    -------
    MeshToTruth
        ``whole``, ``interior`` (each a
        :class:`~reconstruct.records.SurfaceDistance`) and the interior's z
        range.
    """
    from .surface import sampled_distances

    lo, hi = shape.interior(spacing)
    measured = sampled_distances(mesh, shape.sdf, shape.box3d(), samples=samples)
    return MeshToTruth(measured.within(), measured.within(lambda p: (p[:, 2] >= lo) & (p[:, 2] <= hi)), [lo, hi])


def convergence(shape: Shape, spacings: Sequence[float], *, scheme: str = "cubic", levels: int = 3,
                pixel_size: float = 0.005) -> Convergence:
    """Errors of the reconstruction as the slice spacing shrinks.

    For every spacing the shape is sampled, refined and compared with the
    truth at every refined z in the shape's interior; the observed order
    between consecutive spacings is log(e1 / e2) / log(h1 / h2).

    Parameters
    ----------
    shape : analytic shape
        The truth, sampled at every spacing.
    spacings : sequence of float
        The slice spacings, coarse to fine.
    scheme : str, optional
    levels : int, optional
        Refinement levels.
    pixel_size : float, optional
        Of the grid the shape is sampled on.

    Returns
    -------
    Convergence
        One :class:`~reconstruct.records.ConvergenceRow` per spacing, and
        ``fit_order`` (least squares slope of log max error against log
        spacing).
    """
    grid = shape.grid(pixel_size)
    rows = []
    for h in spacings:
        errs = _interior_errors(shape, h, grid, scheme, levels)
        rows.append(ConvergenceRow(float(h), max(errs), float(np.mean(errs)), _order(rows[-1] if rows else None,
                                                                                    max(errs), h)))
    usable = [r for r in rows if r.max > 0]
    fit = None
    if len(usable) > 1:
        fit = float(np.polyfit(np.log([r.spacing for r in usable]), np.log([r.max for r in usable]), 1)[0])
    return Convergence(shape.name, scheme, levels, pixel_size, rows, fit)


def _order(previous, error, h):
    """The observed order from the previous row to error ``error`` at spacing ``h`` (None if undefined)."""
    if previous is None or not (previous.max > 0 and error > 0 and previous.spacing != h):
        return None
    return math.log(previous.max / error) / math.log(previous.spacing / h)


def _interior_errors(shape, h, grid, scheme, levels):
    """Every refined section's distance to the truth over the shape's interior, at spacing ``h``."""
    refined = refine(shape.stack(h, grid=grid), scheme, levels)
    lo, hi = shape.interior(h)
    errs = [float(hausdorff(F, Section.from_geometry(shape.section(z), grid)))
            for z, F in refined if lo <= z <= hi and not (F is None or F.is_empty)]
    if not errs:
        raise InputError(f"convergence: at spacing {h:g} no reconstructed section lies in the interior "
                         f"[{lo:g}, {hi:g}] of {shape.name}; use smaller spacings")
    return errs
