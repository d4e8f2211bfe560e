"""The whole job: refine a stack, mesh it, and report on what came out."""

from __future__ import annotations

import dataclasses
import functools
import numbers
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np

from ._tolerances import Z_STEP_SLACK
from ._workers import Workers
from .average import LINK_DISTANCE, check_link_distance, link_distance_of, linked_average
from .debris import clear_debris
from .ends import cap_ends, check_ends
from .errors import InputError
from .grid import storage_problem
from .mesh import decimate_mesh, mesh_figures, mesh_stack, smooth_mesh
from .records import (
    Decimation,
    Fidelity,
    Postprocess,
    ReconstructionReport,
    RunSettings,
    SectionError,
    Smoothing,
    StackSummary,
)
from .schemes import scheme_of
from .specks import drop_specks
from .stack import SliceStack

if TYPE_CHECKING:
    from collections.abc import Callable
    from concurrent.futures import Executor

    import trimesh

__all__ = ["Reconstruction", "reconstruct"]


@dataclass
class Reconstruction:
    """The result of :func:`reconstruct`.

    Attributes
    ----------
    mesh : trimesh.Trimesh
        Watertight, manifold, outward-oriented, in physical units.
    stack : SliceStack
        The refined stack that was meshed.
    report : ReconstructionReport
        Settings, mesh figures, the fidelity at the input sections and the
        time of each stage (seconds).
    """

    mesh: trimesh.Trimesh
    stack: SliceStack
    report: ReconstructionReport


def reconstruct(stack: SliceStack, *, scheme: str = "cubic", levels: int | None = None, degree: int | None = None,
                z_step: float | None = None, average: Callable | None = None, link_distance: float | None = None,
                ends: Literal["close", "half", "flat"] = "close", smooth: Literal["taubin", "sinc"] | None = None,
                smooth_iterations: int = 10, decimate: float | int | None = None,
                jobs: int | Executor | None = None) -> Reconstruction:
    """Reconstruct a watertight mesh from a stack of sections.

    Parameters
    ----------
    stack : SliceStack
        Sections (Sections on one grid) at increasing z.
    scheme : str, optional
        ``"cubic"`` (default: smooth and interpolating, cubic curves along
        the metric pairs of consecutive sections, :mod:`reconstruct.cubic`;
        chosen by the measurements in docs/schemes.md), ``"linear"``,
        ``"chaikin"``, ``"bspline<m>"``, or ``"sdf"``: signed-distance
        interpolation, the usual method, for comparison
        (:mod:`reconstruct.shape_based`); ``"spline-rows"`` or
        ``"holder-rows"``: every grid row interpolated along z as a 2D
        shape from its 1D sections (:mod:`reconstruct.rows`).
    levels : int, optional
        Refinement levels. By default the data's
        (:meth:`~reconstruct.SliceStack.default_levels`): those that bring
        the sections' spacing down to one to two pixels, at most 3.
    degree : int, optional
        Spline degree instead of a scheme name.
    z_step : float, optional
        Mesh the refined object sampled every ``z_step`` (by the metric
        interpolant ``stack.at``) instead of the refined sets themselves.
    average : callable, optional
        The average used by the scheme: by default the metric average part
        by part (:func:`~reconstruct.linked_average`), or e.g.
        :func:`~reconstruct.metric_average` of whole sections.
    link_distance : float, optional
        Of the default average: how far, in equivalent radii, a part that
        overlaps nothing in the next section may be from a part there to
        continue in it (default :data:`~reconstruct.average.LINK_DISTANCE`;
        ``docs/correspondence.md``).
    ends : {"close", "half", "flat"}, optional
        Where each run of sections ends (:mod:`reconstruct.ends`): every
        part closes at a tip estimated from its sections' areas (default),
        the end sections go on for half the spacing, or they are flat caps.
    smooth : {None, "taubin", "sinc"}, optional
        Smooth the mesh (off by default); the volume change is reported.
    smooth_iterations : int, optional
        Iterations of the smoothing filter (default 10).
    decimate : float or int, optional
        Reduce the mesh by quadric decimation: a float in (0, 1] keeps
        that share of its faces (0.5: within 0.09 pixel of the full mesh
        on the plan's structures, ``docs/meshing.md``), an int is a face
        count. Off by default: it moves flat caps off their z and leaves
        thin triangles.
    jobs : int or concurrent.futures.Executor, optional
        Where the averages of each round and the slabs of the mesh run:
        this many local processes (default: one per core; small stacks
        stay in this process), or an executor such as a Dask cluster's
        ``Client.get_executor()``. The result does not depend on it.

    Returns
    -------
    Reconstruction

    Examples
    --------
    >>> from shapely.geometry import Point
    >>> from reconstruct import Grid, Section, SliceStack
    >>> grid = Grid.covering((-1, -1, 1, 1), 0.05)
    >>> disks = [Section.from_geometry(Point(0, 0).buffer(r), grid) for r in (1.0, 0.5)]
    >>> result = reconstruct(SliceStack([0.0, 1.0], disks), scheme="linear", levels=1)
    >>> result.report.mesh.watertight, result.report.mesh.components
    (True, 1)
    """
    if not isinstance(stack, SliceStack):
        raise InputError(f"reconstruct: expected a SliceStack, got {type(stack).__name__}")
    average = scheme_average(average, link_distance)
    check_ends(ends)
    levels_from_data = levels is None
    if levels_from_data:
        levels = stack.default_levels()
    _check_storage(stack, levels)
    timings = {}
    with Workers.of(jobs) as workers:
        t0 = time.perf_counter()
        refined = refine(stack, scheme, levels, degree=degree, average=average, jobs=workers)
        if z_step is not None:
            refined = resample(refined, z_step, average=average)
        timings["refine"] = time.perf_counter() - t0

        t0 = time.perf_counter()
        refined, end_report = cap_ends(refined, stack, ends=ends, link_distance=link_distance_of(average),
                                       jobs=workers)
        refined, holes, parts, changed = clear_debris(refined, stack)
        refined, specks, detached = drop_specks(refined, stack, jobs=workers)
        end_report = dataclasses.replace(end_report, specks=specks, detached=detached, debris_holes=holes,
                                         debris_parts=parts, debris_volume=changed)
        timings["ends"] = time.perf_counter() - t0

        t0 = time.perf_counter()
        mesh = mesh_stack(refined, jobs=workers)
        timings["mesh"] = time.perf_counter() - t0
        smoothing = decimation = None
        if smooth:
            t0 = time.perf_counter()
            before = mesh.volume
            mesh = smooth_mesh(mesh, method=smooth, iterations=smooth_iterations)
            timings["smooth"] = time.perf_counter() - t0
            smoothing = Smoothing(smooth, smooth_iterations, float(mesh.volume / before - 1.0))
        target = _target_faces(decimate, len(mesh.faces))
        if target is not None:
            t0 = time.perf_counter()
            faces_before, before = len(mesh.faces), mesh.volume
            mesh = decimate_mesh(mesh, target)
            timings["decimate"] = time.perf_counter() - t0
            decimation = Decimation(target, faces_before, int(len(mesh.faces)),
                                    float(mesh.volume / before - 1.0))
        t0 = time.perf_counter()
        pending = _start_fidelity(stack, mesh, workers)
        started = time.perf_counter()
        # In this process while the workers cut the planes.
        figures = mesh_figures(mesh)
        t1 = time.perf_counter()
        fidelity = pending()
        timings["fidelity"] = (started - t0) + (time.perf_counter() - t1)
    report = ReconstructionReport(
        settings=RunSettings(scheme if degree is None else f"degree {degree}", levels, z_step, ends,
                             _average_name(average), workers.count, link_distance_of(average), levels_from_data),
        input=StackSummary(len(stack), len(stack.runs()), [float(stack.z[0]), float(stack.z[-1])]),
        refined_sections=len(refined), mesh=figures, postprocess=Postprocess(smoothing, decimation),
        input_fidelity=fidelity, ends=end_report.with_volume(figures.volume), timings=timings)
    return Reconstruction(mesh=mesh, stack=refined, report=report)


def _target_faces(decimate, faces):
    """The face count ``decimate`` asks of a mesh of ``faces`` faces, or
    None to keep them all."""
    if decimate is None:
        return None
    if isinstance(decimate, bool) or not isinstance(decimate, numbers.Real):
        raise InputError(f"decimate: expected a share of the faces, a face count or None, got {decimate!r}")
    if isinstance(decimate, numbers.Integral):
        return int(decimate)
    if not 0 < decimate <= 1:
        raise InputError(f"decimate: a share of the faces must be in (0, 1], got {decimate!r}")
    return None if decimate == 1 else max(4, round(faces * float(decimate)))


def check_scheme(scheme):
    """Refuse an unknown scheme name (or a degree out of range) before any work."""
    scheme_of(scheme)


def scheme_average(average=None, link_distance=None):
    """The average a scheme uses: ``average``, or by default
    :func:`~reconstruct.linked_average` with ``link_distance`` (None:
    :data:`~reconstruct.average.LINK_DISTANCE`)."""
    if average is not None:
        return average
    distance = LINK_DISTANCE if link_distance is None else check_link_distance(link_distance)
    return functools.partial(linked_average, link_distance=distance)


def _average_name(average):
    return getattr(getattr(average, "func", average), "__name__", str(average))


def refine(stack, scheme="cubic", levels=3, *, degree=None, average=None, jobs=None):
    """Refine a stack by any scheme of :data:`reconstruct.schemes.SCHEMES`
    (``degree``: a spline degree instead; ``average`` as for
    :func:`reconstruct`)."""
    average = scheme_average(average)
    if degree is not None:
        return stack.refine(scheme, levels, degree=degree, average=average, jobs=jobs)
    return scheme_of(scheme).refine(stack, levels, name=scheme, average=average, jobs=jobs)


def resample(stack, z_step, *, average=linked_average):
    """The stack sampled every ``z_step`` within each run, by ``stack.at``.

    Every run keeps its first and last z, so the caps stay where they were.
    """
    z_step = float(z_step)
    if not (np.isfinite(z_step) and z_step > 0):
        raise InputError(f"z_step must be a positive number, got {z_step!r}")
    z_out, s_out = [], []
    runs = stack.runs()
    for r, (start, stop) in enumerate(runs):
        if r:  # keep the runs apart: an empty section between them
            z_out.append(0.5 * (z_out[-1] + stack.z[start]))
            s_out.append(stack.empty_section())
        lo, hi = stack.z[start], stack.z[stop - 1]
        n = max(int(np.ceil((hi - lo) / z_step - Z_STEP_SLACK)), 1) if hi > lo else 0
        for zq in np.linspace(lo, hi, n + 1):
            z_out.append(float(zq))
            s_out.append(stack.at(zq, average=average))
    return SliceStack(z_out, s_out)


def input_fidelity(stack, mesh, *, jobs=None):
    """Hausdorff distance between every input section and the mesh's
    cross-section at its z (an interpolating scheme gives about a pixel;
    an approximating one, e.g. Chaikin, keeps only the end sections).

    Returns
    -------
    Fidelity
        One :class:`~reconstruct.records.SectionError` per non-empty input
        section, their max and mean.
    """
    with Workers.of(jobs) as workers:
        return _start_fidelity(stack, mesh, workers)()


def _start_fidelity(stack, mesh, workers):
    """:func:`input_fidelity` started on ``workers``: returns a function of
    no arguments that waits for it and returns it."""
    from .mesh import cut_work, plane_pieces

    shown = [(z, s) for z, s in stack if not (s is None or s.is_empty)]
    planes = plane_pieces(mesh, [z for z, _ in shown])
    items = [(plane, s.mask, s.grid) for plane, (_, s) in zip(planes, shown)]
    errors = workers.start_batches(_fidelity_errors, items, cut_work(planes) + sum(m.size for _, m, _ in items))
    return lambda: Fidelity.of([SectionError(float(z), e) for (z, _), e in zip(shown, errors())])


def _fidelity_errors(items):
    """The Hausdorff distance between every input mask and the mesh's cut
    of its plane, ``(piece of plane_pieces, mask, grid)``."""
    from .average import hausdorff
    from .mesh import piece_section
    from .section import Section

    return [float(hausdorff(Section.from_geometry(piece_section(*plane), grid), Section(mask, grid)))
            for plane, mask, grid in items]


def _check_storage(stack, levels):
    """Refuse, before any work, a stack whose mesh 32-bit floats or the
    readers of mesh files cannot hold (:func:`reconstruct.grid.storage_problem`,
    in z at the refined sections' spacing); the written file is checked
    again as read back, so this only spares the wait."""
    if stack.grid is None:
        return
    gaps = np.diff(np.asarray(stack.z, dtype=np.float64))
    problem = storage_problem(stack.grid, stack.z, float(gaps.min()) / 2 ** levels if gaps.size else None)
    if problem:
        raise InputError(problem)
