"""Jobs on input files: read within a memory limit, reconstruct every
structure, plan and write the output files, evaluate and compare.

This is what the command line runs; it parses options, calls these and
prints. Errors name the file and the structure, and carry a ``hint``
(the parameter that would get past them) for the front end to phrase.
"""

from __future__ import annotations

import contextlib
import functools
import json
import math
import os
import pathlib
import re
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

from ._tolerances import ROUND_UP_SLACK, SAMPLE_FINER
from .errors import InputError, MeshError, ReconstructError
from .records import ComparisonRow, InputDescription, ReportDocument

if TYPE_CHECKING:
    from collections.abc import Callable, Iterable, Iterator, Sequence
    from concurrent.futures import Executor

    from .analytic import Shape
    from .grid import Grid
    from .pipeline import Reconstruction
    from .read import Input, Outline
    from .records import JobSettings
    from .stack import SliceStack

__all__ = ["BYTES_PER_VOXEL", "face_count", "memory_need", "read_within", "check_convergence", "reconstruct_all",
           "reconstruct_each", "output_paths", "MeshJob", "mesh_job", "Interpolation", "interpolate_job",
           "compare_job", "check_job", "check_outputs", "write_outputs", "evaluated_report", "report_paths",
           "executor", "sample_document", "sample_input", "resampled_count"]

#: The memory model of a job that refines and meshes one structure: the
#: peak of its processes together is at most about
#:
#:     BYTES_BASE + BYTES_PER_VOXEL * voxels + BYTES_PER_FACE * faces
#:     + workers * BYTES_PER_WORKER + processes * BYTES_PER_SECTION_PIXEL * pixels
#:
#: for what the interpreter and the libraries of this process hold, the
#: refined volume's voxels (refined sections times padded pixels),
#: the mesh's faces (:func:`face_count`), every local worker's own pages
#: (its libraries, the pages it writes), and what each process that
#: averages, caps or meshes a section holds while it does (the section's
#: masks, parts and feature transforms, for one padded section of
#: ``pixels``): the workers and, beside them, this process. Measured by
#: benchmarks/memory.py (docs/benchmarks.md, "Memory"), with room to spare.
BYTES_BASE = 256 * 2**20
BYTES_PER_VOXEL = 4
BYTES_PER_FACE = 500
#: What the error report adds to a job, whatever its grid: the libraries
#: that draw its pictures (matplotlib, VTK's off-screen renderer) and the
#: leave-one-out workers' own pages.
BYTES_REPORT = 512 * 2**20
#: What one GLB of several structures holds of every mesh at once while it
#: is encoded (trimesh's scene, its buffers and the file's bytes), per face.
BYTES_PER_GLB_FACE = 100
BYTES_PER_WORKER = 64 * 2**20
BYTES_PER_SECTION_PIXEL = 64
#: Faces of the mesh per pixel of boundary in every refined layer, and per
#: pixel of area that changes between sections or caps the ends, at most
#: (docs/benchmarks.md, "Memory", has the meshes' own).
FACES_PER_PIXEL = 3
#: Peak bytes per pixel of every section while an input is read and
#: described (a decoded image, its masks, their parts and holes).
BYTES_READ_PER_VOXEL = 4


def face_count(outline: Outline, pixel: float, levels: int) -> int | float:
    """About how many faces the mesh of a structure has, at most.

    Parameters
    ----------
    outline : reconstruct.read.Outline
    pixel : float
    levels : int
        Refinement levels: every gap has ``2**levels`` refined layers.

    Returns
    -------
    int or inf
        ``FACES_PER_PIXEL`` faces per pixel of boundary in every layer,
        and per pixel of area that changes between sections or caps the
        ends (inf beyond the floats).

    Examples
    --------
    >>> from reconstruct.read import Outline
    >>> face_count(Outline(boundary=100.0, change=50.0), 1.0, 2)
    1350
    """
    faces = FACES_PER_PIXEL * (outline.boundary * 2 ** levels / pixel + outline.change / pixel / pixel)
    return math.ceil(faces) if math.isfinite(faces) else math.inf


def memory_need(grid: Grid, n_sections: int, *, levels: int, z_step: float | None = None,
                outline: Outline | None = None, workers: int = 1, report: bool = False) -> tuple[int, int]:
    """Peak bytes to refine and mesh ``n_sections`` on ``grid`` (see
    ``BYTES_PER_VOXEL``).

    Parameters
    ----------
    grid : Grid
    n_sections : int
    levels : int
        Refinement levels.
    z_step : float, optional
        With a resampling step the refined count is bounded as if every
        input section were refined (the step is checked after reading).
    outline : reconstruct.read.Outline, optional
        The sections' outline, which counts the faces; without it only the
        volume and the workers are counted (a mask image before it is
        decoded).
    workers : int, optional
        Local worker processes.
    report : bool, optional
        Count the error report too (``BYTES_REPORT``, and each process's
        sections while leave-one-out refines them).

    Returns
    -------
    need : int
        Bytes.
    refined : int
        The refined sections counted.

    Examples
    --------
    >>> from reconstruct import Grid
    >>> from reconstruct.read import Outline
    >>> memory_need(Grid((98, 98), (1.0, 1.0)), 3, levels=1, outline=Outline(400.0, 2000.0))
    (340664320, 7)
    """
    refined = (n_sections - (0 if z_step is not None else 1)) * 2 ** levels + 3
    pixels = (grid.shape[0] + 2) * (grid.shape[1] + 2)
    faces = 0 if outline is None else face_count(outline, grid.pixel_side, levels)
    need = BYTES_BASE + BYTES_PER_VOXEL * refined * pixels + BYTES_PER_FACE * faces + _workers_need(pixels, workers)
    if report:
        need += BYTES_REPORT + (max(workers, 1) + (workers > 1)) * BYTES_PER_SECTION_PIXEL * pixels
    return need, refined


def _workers_need(pixels, workers):
    """What the local workers and this process hold beyond the volume and
    the faces, at ``pixels`` a padded section (one worker's worth where
    the work stays in this process)."""
    processes = max(workers, 1) + (workers > 1)
    return max(workers, 1) * BYTES_PER_WORKER + processes * BYTES_PER_SECTION_PIXEL * pixels


def _local_workers(jobs):
    """How many local worker processes ``jobs`` runs (as
    :class:`~reconstruct._workers.Workers` counts them); none for an
    executor, whose workers are elsewhere."""
    from ._workers import Workers

    if isinstance(jobs, Workers):
        return jobs.count if jobs.local else 0
    if jobs is not None and not isinstance(jobs, int):
        return 0
    return Workers(jobs).count


def read_within(path: str | os.PathLike, *, max_memory: float, levels: int | None = None, z_step: float | None = None,
                meshing: bool = True, jobs: int | Executor | None = None, report: bool = False,
                **options: object) -> Input:
    """:func:`reconstruct.read.read_input` within a memory limit.

    A default pixel size is coarsened until each structure's job fits
    ``max_memory`` (:func:`memory_need`; each structure may use all of
    it: :func:`reconstruct_all` runs structures side by side only while
    they fit together); a pixel size the caller set that does not fit,
    and a mask input too large, are refused, a mask image before it is
    decoded by its volume alone and after by its outline too.

    Parameters
    ----------
    path : str or path-like
    max_memory : float
        Bytes.
    levels : int, optional
        As for :func:`memory_need`; by default each grid's
        (:func:`~reconstruct.stack.default_levels`).
    z_step : float, optional
        As for :func:`memory_need`.
    meshing : bool, optional
        False to count only what reading holds (``BYTES_READ_PER_VOXEL``
        per pixel of every section, for ``reconstruct info``), not the
        refined and meshed volume.
    jobs : int or concurrent.futures.Executor, optional
        Where the job will run: None for one local worker per core, a
        number of local workers, or an executor (no local workers).
    report : bool, optional
        Whether the job writes an error report (:func:`memory_need`).
    **options
        Passed to ``read_input`` (``pixel_size``, ``roi``, ...).

    Returns
    -------
    Input

    Raises
    ------
    InputError
        With ``hint="max_memory"`` for a grid over the limit (the message
        gives a pixel size that would fit), or if no structure of the
        input can be meshed.
    """
    from .read import Outline, read_input
    from .stack import default_levels

    _check_limit(max_memory)
    workers = _local_workers(jobs)

    def need_of(grid, z, outline):
        if not meshing:
            return BYTES_BASE + BYTES_READ_PER_VOXEL * len(z) * grid.shape[0] * grid.shape[1], len(z)
        lv = default_levels(z, max(grid.spacing)) if levels is None else levels
        return memory_need(grid, len(z), levels=lv, z_step=z_step, outline=outline, workers=workers, report=report)

    def check_grid(grid, z, name, given=False, outline=None):
        need, count = need_of(grid, z, outline)
        if need > max_memory:
            fit = None if given else _fitting_pixel(grid, lambda g: need_of(g, z, outline)[0], max_memory)
            advice = ("the image's pixels are its own: crop or downsample it" if given else
                      f"pixel size {fit:.3g} would fit" if fit is not None else
                      "no pixel size fits, the sections alone need more")
            sections = f"about {count} refined sections" if meshing else f"{count} section" + "s" * (count != 1)
            raise InputError(
                f"{path}: {name + ': ' if name else ''}the grid ({grid.shape[0]} x {grid.shape[1]} pixels "
                f"of {max(grid.spacing):g}, {sections}) needs about {_human(need)}, over the memory limit of "
                f"{_human(max_memory)}; {advice}", hint="max_memory")

    def fits(grid, z, outline):
        return need_of(grid, z, outline)[0] <= max_memory

    inp = read_input(path, check_grid=check_grid, fits=fits, **options)
    if meshing and not inp.stacks:
        raise InputError(f"{path}: no structure can be meshed (" + "; ".join(
            f"{r.name}: {r.reason}" for r in inp.rois) + ")")
    if meshing:
        for name, stack in inp.stacks.items():  # masks: measured on their pixels, once decoded
            if name not in inp.outlines:
                inp.outlines[name] = Outline.of_stack(stack)
    for name, stack in inp.stacks.items():  # masks, and default grids that no coarsening made fit
        check_grid(stack.grid, stack.z, name if len(inp.stacks) > 1 else None, given=inp.pixel_size is None,
                   outline=inp.outlines.get(name))
    if meshing and z_step is not None:
        for name, stack in inp.stacks.items():
            _check_resampling(path, name if len(inp.stacks) > 1 else None, stack, z_step, levels, max_memory,
                              inp.outlines[name], workers)
    return inp


def check_convergence(shape: Shape, spacings: Sequence[float], *, levels: int, pixel_size: float, max_memory: float,
                      jobs: int | Executor | None = None) -> None:
    """Refuse, before any work, a convergence study of ``shape`` that
    repeats a spacing, or whose stack at some spacing needs more than
    ``max_memory`` (:func:`memory_need`: its volume first, then with the
    faces its exact sections make).

    Parameters
    ----------
    shape : analytic shape
    spacings : sequence of float
    levels : int
        Refinement levels.
    pixel_size : float
    max_memory : float
        Bytes.
    jobs : int or concurrent.futures.Executor, optional
        Where the study will run (its local workers count).

    Raises
    ------
    InputError
        With ``hint="max_memory"`` for a spacing over the limit.
    """
    from .read import Outline

    repeated = sorted({h for h in spacings if list(spacings).count(h) > 1})
    if repeated:
        raise InputError(f"convergence: spacing {repeated[0]:g} is given twice; the order needs distinct spacings")
    grid = shape.grid(pixel_size)
    workers = _local_workers(jobs)
    for h in spacings:
        z = shape.z_samples(h)
        need = memory_need(grid, len(z), levels=levels, workers=workers)[0]
        if need <= max_memory:
            outline = Outline.of_geometries([shape.section(float(v)) for v in z])
            need = memory_need(grid, len(z), levels=levels, outline=outline, workers=workers)[0]
        if need > max_memory:
            raise InputError(f"convergence: {shape.name} at spacing {h:g} ({len(z)} sections of {grid.shape[0]} x "
                             f"{grid.shape[1]} pixels of {pixel_size:g}, {levels} levels) needs about "
                             f"{_human(need)}, over the memory limit of {_human(max_memory)}; use a coarser "
                             "spacing, pixel size or fewer levels", hint="max_memory")


def _fitting_pixel(grid, need_of, max_memory):
    """The pixel size, coarser than ``grid``'s by steps of 5 %, at which
    the grid over the same extent has ``need_of(grid) <= max_memory``,
    rounded up to 3 digits; None where even a grid of its margin only
    (the pixel twice the extent) does not fit."""
    from .grid import Grid

    (ny, nx), (dy, dx), (y0, x0) = grid.shape, grid.spacing, grid.origin
    x1, y1 = x0 + (nx - 1) * dx, y0 + (ny - 1) * dy
    inner = (x0 + 2 * dx, y0 + 2 * dy, max(x1 - 2 * dx, x0 + 2 * dx), max(y1 - 2 * dy, y0 + 2 * dy))
    px = max(dy, dx)
    last = 2.0 * max(x1 - x0, y1 - y0, px)
    while px <= last:
        px = _round_up(px * 1.05)
        if need_of(Grid.covering(inner, px)) <= max_memory:
            return px
    return None


def _round_up(x):
    """``x`` rounded up to 3 significant digits (a suggested size that fits
    once printed)."""
    scale = 10.0 ** (math.floor(math.log10(x)) - 2)
    return math.ceil(x / scale - ROUND_UP_SLACK) * scale


def resampled_count(stack: SliceStack, z_step: float) -> int:
    """How many sections resampling ``stack`` every ``z_step`` gives
    (:func:`reconstruct.pipeline.resample`: every run from its first to its
    last z, an empty section between runs).

    Parameters
    ----------
    stack : SliceStack
    z_step : float
        Positive.

    Returns
    -------
    int
    """
    runs = stack.runs()
    spans = [float(stack.z[b - 1] - stack.z[a]) for a, b in runs]
    return sum(math.ceil(span / z_step) + 1 if span > 0 else 1 for span in spans) + len(runs) - 1


def _check_resampling(path, name, stack, z_step, levels, max_memory, outline, workers):
    """Refuse a z step whose resampled stack, on top of the refinement,
    needs more than ``max_memory`` (:func:`memory_need`'s model, every
    resampled layer making the faces of a mean section's boundary).
    Sections closer than a pixel make a mesh of many faces per voxel."""
    from .read import Outline

    g = stack.grid
    pixels = (g.shape[0] + 2) * (g.shape[1] + 2)
    # Outline.boundary sums a length for each gap and each end; levels 0
    # count one layer.
    layer = BYTES_PER_VOXEL * pixels + BYTES_PER_FACE * face_count(
        Outline(outline.boundary / (len(stack) + 1), 0.0), g.pixel_side, 0)
    fixed = BYTES_BASE + BYTES_PER_FACE * face_count(Outline(0.0, outline.change), g.pixel_side, 0) \
        + _workers_need(pixels, workers)
    lv = stack.default_levels() if levels is None else levels
    count = max(resampled_count(stack, z_step), memory_need(g, len(stack), levels=lv)[1]) + 2
    if fixed + count * layer > max_memory:
        extent = float(stack.z[-1] - stack.z[0])
        fit = _round_up(1.05 * extent / max((max_memory - fixed) / layer - 2 - len(stack.runs()), 1))
        raise InputError(
            f"{path}: {name + ': ' if name else ''}z step {z_step:g} gives about {count} sections of "
            f"{g.shape[0]} x {g.shape[1]} pixels, about {_human(fixed + count * layer)}, over the memory limit "
            f"of {_human(max_memory)}; a z step of {fit:.3g} would fit", hint="max_memory")


def _human(nbytes):
    if nbytes >= 2**70:
        return "more than 1 ZiB"
    for unit, size in (("TiB", 2**40), ("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if nbytes >= size:
            return f"{nbytes / size:.1f} {unit}"
    return f"{nbytes:.0f} B"


def reconstruct_all(inp: Input, *, schemes: Sequence[str] = ("cubic",), stage: Callable | None = None,
                    max_memory: float | None = None, **settings: object) -> tuple[dict, dict]:
    """Reconstruct every structure of an Input with every scheme, and keep
    every result (:func:`reconstruct_each` holds one at a time).

    Parameters
    ----------
    inp : Input
    schemes : sequence of str
    stage : callable, optional
        ``stage(text)`` returns a context manager around each run (for
        progress); nothing by default.
    max_memory : float, optional
        Bytes. With it and local workers, several structures are
        reconstructed side by side, one per worker, as long as their
        needs (:func:`memory_need`) fit in it together; without it, one
        after another, each spreading its own work over the workers. The
        results are the same.
    **settings
        Passed to :func:`reconstruct.reconstruct` (``levels``, ``z_step``,
        ``smooth``, ``decimate``, ``jobs``).

    Returns
    -------
    results : dict of str -> Reconstruction
        Keyed by structure, or by ``"structure / scheme"`` (or the scheme
        alone for one structure) when there are several schemes, in the
        input's order.
    stacks : dict of str -> SliceStack
        The input stack of each result.
    """
    done = {key: (stack, r) for key, stack, r in reconstruct_each(inp, schemes=schemes, stage=stage,
                                                                  max_memory=max_memory, **settings)}
    keys = [key for key, *_ in _tasks(inp, schemes, settings.get("levels"))]
    return {k: done[k][1] for k in keys}, {k: done[k][0] for k in keys}


def reconstruct_each(inp: Input, *, schemes: Sequence[str] = ("cubic",), stage: Callable | None = None,
                     max_memory: float | None = None, report: bool = False, evaluate: Callable | None = None,
                     **settings: object) -> Iterator[tuple[str, SliceStack, Reconstruction]
                                                     | tuple[str, SliceStack, Reconstruction, object]]:
    """Reconstruct every structure of an Input with every scheme, as
    :func:`reconstruct_all` does, yielding each result when it is done:
    only the results of the structures that run side by side are held at
    once. With ``report``, each result is evaluated for a report as it
    comes (``BYTES_REPORT`` is kept free for it, beside each structure
    that runs side by side with others).

    Parameters
    ----------
    inp : Input
    schemes : sequence of str
    stage : callable, optional
        ``stage(text)`` returns a context manager around each stage (for
        progress); nothing by default.
    max_memory : float, optional
        As for :func:`reconstruct_all`.
    report : bool, optional
        Keep ``BYTES_REPORT`` free for the report's evaluation.
    evaluate : callable, optional
        ``evaluate(key, stack, result, jobs)``, run on each result where it was
        made: in a worker, with ``jobs`` 1, for the structures that run
        side by side, so that one structure's evaluation runs beside
        another's reconstruction; here, with the job's workers, for those
        that run alone. It must be picklable, and its value is yielded
        fourth.
    **settings
        As for :func:`reconstruct_all`.

    Yields
    ------
    key : str
        As :func:`reconstruct_all` keys its results (largest need first,
        where structures run side by side).
    stack : SliceStack
        The input stack.
    result : Reconstruction
    evaluated : object
        With ``evaluate`` only: its value.
    """
    from ._workers import Workers
    from .pipeline import check_scheme

    for scheme in schemes:
        check_scheme(scheme)
    _check_limit(max_memory)
    stage = stage or (lambda text: contextlib.nullcontext())
    tasks = _tasks(inp, schemes, settings.get("levels"))
    outlines = {t[0]: inp.outlines.get(t[5]) for t in tasks}
    settings = dict(settings)
    with Workers.of(settings.pop("jobs", None)) as workers:
        # An evaluation runs where its structure ran: in its worker, beside
        # the others, or here after it.
        base = BYTES_BASE + BYTES_REPORT * (report and evaluate is None)
        alone, beside, need = _side_by_side([t[:5] for t in tasks], workers, max_memory, settings.get("z_step"),
                                            outlines, base, report=evaluate is not None)
        # What an evaluation here loaded (the plotting and rendering
        # libraries, the workers' pages) stays while the others run.
        base += BYTES_REPORT * (evaluate is not None and bool(alone))
        for key, what, stack, scheme, levels in alone:
            with stage(f"reconstructing {what} ({len(stack)} sections, {scheme}, {levels} levels)"):
                result = _checked(inp, what, _reconstruct_one((stack, scheme), settings, workers))
            if evaluate is None:
                yield key, stack, result
                continue
            with stage(f"evaluating {what} for the report"):
                evaluated = evaluate(key, stack, result, workers)
            yield key, stack, result, evaluated
        if not beside:
            return
        done = workers.as_done(_reconstruct_then, [((t[2], t[3]), t[0]) for t in beside],
                               ({**settings, "jobs": 1}, evaluate),
                               fits=lambda ks: base + sum(need[id(beside[k])] for k in ks) <= max_memory)
        evaluated = " and evaluating" if evaluate is not None else ""
        with stage(f"reconstructing{evaluated} {len(beside)} structures side by side"):
            for k, out in done:
                key, what, stack, *_ = beside[k]
                if evaluate is None:
                    yield key, stack, _checked(inp, what, out)
                else:
                    yield key, stack, _checked(inp, what, out[0]), out[1]


def _tasks(inp, schemes, levels):
    """``(key, what, stack, scheme, levels, structure)`` of every run of a
    job, in the input's order."""
    tasks = []
    for name, stack in inp.stacks.items():
        for scheme in schemes:
            key = name if len(schemes) == 1 else (f"{name} / {scheme}" if len(inp.stacks) > 1 else scheme)
            what = name if len(schemes) == 1 else f"{name} with {scheme}"
            tasks.append((key, what, stack, scheme, stack.default_levels() if levels is None else levels, name))
    return tasks


def _check_limit(max_memory):
    if max_memory is not None and not (isinstance(max_memory, (int, float)) and math.isfinite(max_memory)
                                       and max_memory > 0):
        raise InputError(f"max_memory must be a positive, finite number of bytes, got {max_memory!r}")


def _reconstruct_one(task, settings, workers=None):
    """One structure's reconstruction, or the error it raised as
    ``(message, hint, mesh?)``: raised again, named, where it was asked."""
    from .pipeline import reconstruct

    stack, scheme = task
    options = settings if workers is None else {**settings, "jobs": workers}
    try:
        return reconstruct(stack, scheme=scheme, **options)
    except MeshError as exc:
        return (str(exc), exc.hint, True)
    except ReconstructError as exc:
        return (str(exc), exc.hint, False)


def _reconstruct_then(keyed, settings, evaluate):
    """:func:`_reconstruct_one` of ``(task, key)``, and with ``evaluate``,
    the result and its evaluation (None where the reconstruction
    failed). An evaluation's error is raised where the result is asked
    for, as it was raised (a pickled exception keeps its attributes)."""
    task, key = keyed
    out = _reconstruct_one(task, settings)
    if evaluate is None:
        return out
    return out, (None if isinstance(out, tuple) else evaluate(key, task[0], out, 1))


def _checked(inp, what, out):
    if isinstance(out, tuple):
        message, hint, mesh = out
        text = f"no usable mesh from {what}: {message}" if mesh else f"{what}: {message}"
        raise ReconstructError(f"{inp.source}: {text}", hint=hint)
    return out


def _side_by_side(tasks, workers, max_memory, z_step, outlines, base, *, report=False):
    """The tasks that run alone, spreading their own work over the
    workers, and those that run side by side, one per local worker
    (largest need first), as many at once as fit in ``max_memory``
    together (:func:`memory_need` with its structure's outline, by task
    key in ``outlines``, and with its report where ``report``; ``base``
    is what this process holds besides them), and each one's need by
    ``id``. Every task runs alone without a limit, on a cluster, or with
    one worker, and where it does not fit beside the smallest of the
    others."""
    from .read import Outline

    local = workers.count > 1 and workers.local
    if max_memory is None or not local or len(tasks) < 2:
        return list(tasks), [], {}
    need = {}
    for t in tasks:  # what each adds to this process's own, which they share
        key, what, stack, scheme, levels = t
        outline = outlines.get(key)
        outline = Outline.of_stack(stack) if outline is None else outline
        need[id(t)] = memory_need(stack.grid, len(stack), levels=levels, z_step=z_step, outline=outline,
                                  report=report)[0] - BYTES_BASE
    order = sorted(tasks, key=lambda t: -need[id(t)])
    smallest = need[id(order[-1])]
    alone = [t for t in order if base + need[id(t)] + smallest > max_memory]
    beside = [t for t in order if base + need[id(t)] + smallest <= max_memory]
    return (alone + beside, [], need) if len(beside) < 2 else (alone, beside, need)


def output_paths(names: Iterable[str], path: str | os.PathLike) -> dict[str, pathlib.Path]:
    """The file of each structure: ``path`` itself for one, else
    ``stem-NAME.suffix`` with the name made safe for a file name, and,
    where two names make the same file name, ``-2``, ``-3``, ... after the
    later ones (in order), so that every structure has a file of its own.

    Parameters
    ----------
    names : iterable of str
        The structures, in order.
    path : str or path-like
        The output as asked for.

    Returns
    -------
    dict of str -> pathlib.Path

    Examples
    --------
    >>> output_paths(["A/B", "A B", "Heart"], "plan.stl")
    {'A/B': PosixPath('plan-A_B.stl'), 'A B': PosixPath('plan-A_B-2.stl'), 'Heart': PosixPath('plan-Heart.stl')}
    >>> output_paths(["Heart", "Lung"], "labels.nii.gz")["Lung"]
    PosixPath('labels-Lung.nii.gz')
    """
    path = pathlib.Path(path)
    names = list(names)
    if len(names) == 1:
        return {names[0]: path}
    suffix = ".nii.gz" if path.name.lower().endswith(".nii.gz") else path.suffix
    base = path.name[:len(path.name) - len(suffix)]
    paths, taken = {}, set()
    for name in names:
        safe = re.sub(r"[^\w.+-]+", "_", name).strip("_") or "structure"  # ROI names hold spaces and slashes
        stem, k = f"{base}-{safe}", 1
        while (stem if k == 1 else f"{stem}-{k}").casefold() in taken:  # case-insensitive file systems too
            k += 1
        stem = stem if k == 1 else f"{stem}-{k}"
        taken.add(stem.casefold())
        paths[name] = path.with_name(stem + suffix)
    return paths


@dataclass
class Output:
    """One planned file: its bytes (or chunks), and whether it is a mesh
    (read back before it is kept)."""

    data: object
    mesh: bool = False


@dataclass
class MeshJob:
    """What :func:`mesh_job` wrote.

    Attributes
    ----------
    labels : dict of str -> str
        For each structure, where its mesh is (a file, or a GLB's node).
    reports : dict of str -> ReconstructionReport
        Each structure's report (its mesh figures, ends, fidelity).
    written : list of pathlib.Path
        Every file written.
    """

    labels: dict
    reports: dict
    written: list


def mesh_job(inp: Input, output: str | os.PathLike, *, settings: JobSettings, jobs: int | Executor | None = None,
             report: str | os.PathLike | None = None, sections_out: str | os.PathLike | None = None,
             labels_out: str | os.PathLike | None = None, also: Sequence[str | os.PathLike] = (),
             stage: Callable | None = None, max_memory: float | None = None, overwrite: bool = False,
             inputs: Sequence[str | os.PathLike] = ()) -> MeshJob:
    """Reconstruct every structure of an Input and write its files, all or
    nothing, holding only the results of the structures that run side by
    side at once.

    Each structure's mesh goes into a file of its own (:func:`output_paths`),
    or, for several structures and a GLB ``output``, into one GLB as a named
    node each; ``also`` names more files of each mesh (one structure, or
    formats other than a many-node GLB). Every mesh file is written as soon
    as its structure is done and read back as stored
    (:func:`reconstruct.export.mesh_check`); the refined sections
    (``sections_out``, slice JSON recording the levels) and the label
    volumes (``labels_out``, NIfTI, :mod:`reconstruct.labels_out`) likewise; the report
    (``report``, JSON and the HTML page beside it, :func:`report_paths`) is
    evaluated structure by structure. Every file takes its name at the end
    (:class:`reconstruct.export.Staging`).

    Parameters
    ----------
    inp : Input
    output : str or path-like
    settings : JobSettings
        The scheme and the options of :func:`reconstruct.reconstruct`.
    jobs : int or concurrent.futures.Executor, optional
    report : str or path-like, optional
        The JSON report (the HTML page beside it).
    sections_out : str or path-like, optional
        The refined sections, as slice JSON.
    labels_out : str or path-like, optional
        The NIfTI label volumes.
    also : sequence of path-like
        More mesh files, in other formats.
    stage : callable, optional
        ``stage(text)`` returns a context manager around each stage (for
        progress); nothing by default.
    max_memory : float, optional
        As for :func:`reconstruct_all`.
    overwrite : bool, optional
        Replace existing files.
    inputs : sequence of path-like
        The job's inputs, which no output may replace or lie in.

    Returns
    -------
    MeshJob
    """
    import numpy as np

    from .export import Staging, mesh_bytes, mesh_check
    from .read import TRACED_KINDS

    out = pathlib.Path(output)
    names = list(inp.stacks)
    scene = len(names) > 1 and out.suffix.lower() == ".glb"
    # A series' units go into its mesh files; the other inputs' files keep
    # the bytes they have always had.
    units = inp.units if inp.kind in TRACED_KINDS else None
    targets = [output_paths(names, target) for target in ([out] if scene else [out, *also])]
    sections = output_paths(names, sections_out) if sections_out else {}
    labels_paths = output_paths(names, labels_out) if labels_out else {}
    reports = report_paths(report) if report else []
    check_outputs([out] if scene else [p for paths in targets for p in paths.values()]
                  + list(sections.values()) + list(labels_paths.values()) + reports, inputs, overwrite=overwrite)
    if scene and max_memory is not None:
        _check_scene(inp, out, settings.levels, max_memory)
    evaluations = _Evaluations(inp, settings, stage) if report else None
    kept, figures, labels = {}, {}, {}
    options = dict(levels=settings.levels, z_step=settings.z_step, smooth=settings.smooth, decimate=settings.decimate,
                   link_distance=settings.link_distance, ends=settings.ends, jobs=jobs)
    with Staging(overwrite=overwrite) as staging:
        for key, stack, r, *evaluated in reconstruct_each(
                inp, schemes=[settings.scheme], stage=stage, max_memory=max_memory, report=bool(report),
                evaluate=evaluations.evaluate if evaluations is not None else None, **options):
            if scene:  # the arrays a GLB stores: 32-bit positions and indices
                kept[key] = (np.asarray(r.mesh.vertices, np.float32), np.asarray(r.mesh.faces, np.uint32))
                labels[key] = f"{out} [{key}]"
            else:
                for paths in targets:
                    staging.add(paths[key], mesh_bytes(r.mesh, paths[key].suffix, name=paths[key], units=units),
                                mesh_check(paths[key]))
                labels[key] = str(targets[0][key])
            if sections_out:
                staging.add(sections[key], _sections_json(inp, r, settings))
            if labels_out:
                staging.add(labels_paths[key], _labels_nifti(inp, stack, r))
            if evaluations is not None:
                evaluations.add(key, stack, r, *evaluated)
            figures[key] = r.report
            del r
        if scene:
            staging.add(out, _scene_bytes(kept, names, out, units), mesh_check(out))
        if evaluations is not None:
            _, json_bytes, html_bytes = evaluations.document(order=names)
            for path, data in zip(reports, (json_bytes, html_bytes)):
                staging.add(path, data)
        written = staging.publish()
    return MeshJob({k: labels[k] for k in names}, {k: figures[k] for k in names}, written)


def _check_scene(inp, out, levels, max_memory):
    """Refuse, before any work, a GLB of several structures whose meshes,
    held at once while it is encoded (``BYTES_PER_GLB_FACE``, the faces
    counted from each structure's outline), need more than
    ``max_memory``."""
    from .read import Outline

    faces = 0
    for name, stack in inp.stacks.items():
        outline = inp.outlines.get(name) or Outline.of_stack(stack)
        faces += face_count(outline, stack.grid.pixel_side, stack.default_levels() if levels is None else levels)
    need = BYTES_BASE + BYTES_PER_GLB_FACE * faces
    if need > max_memory:
        count = f"{faces:,}" if math.isfinite(faces) else "countless"
        raise InputError(f"{out}: one GLB of the {len(inp.stacks)} structures holds every mesh at once, about "
                         f"{count} faces that need about {_human(need)}, over the memory limit of "
                         f"{_human(max_memory)}; write a file each (STL, PLY or OBJ) or coarser meshes (--pixel-size)",
                         hint="max_memory")


@dataclass
class Interpolation:
    """What :func:`interpolate_job` added: by structure, the slices it
    drew contours on (z) and how many contours."""

    slices: dict
    contours: dict


def interpolate_job(inp: Input, output: str | os.PathLike, *, settings: JobSettings,
                    ct: str | os.PathLike | None = None, slice_spacing: float | None = None,
                    jobs: int | Executor | None = None, stage: Callable | None = None,
                    max_memory: float | None = None, overwrite: bool = False,
                    inputs: Sequence[str | os.PathLike] = ()) -> Interpolation:
    """An RTSTRUCT's ROIs reconstructed and their refined sections written
    back as contours on the plan's slices (:mod:`reconstruct.rtstruct_out`):
    the slices of the CT series in the folder ``ct``, else every multiple
    of ``slice_spacing`` (by default the contours' common spacing) from the
    plan's first contour to its last. Each ROI gets a contour on every
    slice between its own first and last contour where it has none; its
    own contours are kept as stored.

    Parameters
    ----------
    inp : Input
        Of an RTSTRUCT.
    output : str or path-like
        The new RTSTRUCT.
    settings : JobSettings
        The scheme, levels, link distance and ends.
    ct : str or path-like, optional
        The CT series' folder.
    slice_spacing : float, optional
        The slices' spacing without ``ct``.
    jobs : int or concurrent.futures.Executor, optional
        Where the work runs (:func:`reconstruct.reconstruct`).
    stage : callable, optional
        ``stage(text)`` returns a context manager around each stage (for
        progress); nothing by default.
    max_memory : float, optional
        Bytes, as for :func:`reconstruct_all`.
    overwrite : bool, optional
        Replace existing files.
    inputs : sequence of path-like
        The job's inputs, which no output may replace or lie in.

    Returns
    -------
    Interpolation
    """
    from .export import Staging
    from .read.rtstruct import rtstruct_structures
    from .rtstruct_out import image_slices, interpolated_rtstruct, plan_slices, slices_between

    if inp.kind != "RTSTRUCT":
        raise InputError(f"{inp.source}: contours go back into an RTSTRUCT; this is {inp.kind}")
    check_outputs([output], inputs, overwrite=overwrite)
    images = None
    if ct is not None:
        images, frame, series = image_slices(ct)
        _check_same_frame(inp.source, ct, frame)
        slices = list(images)
    else:
        planes = sorted({float(z) for r in inp.rois if r.meshable for z in _planes_of(inp, r)})
        slices = plan_slices(planes, slice_spacing)
    number = {r.structure: r.number for r in inp.rois}
    contours, added = {}, {}
    options = dict(levels=settings.levels, link_distance=settings.link_distance, ends=settings.ends, jobs=jobs)
    for key, stack, r in reconstruct_each(inp, schemes=[settings.scheme], stage=stage, max_memory=max_memory,
                                          **options):
        targets = slices_between(slices, stack.z)
        drawn = [(z, _rings(r.stack.at(z))) for z in targets]
        contours[number[key]] = drawn
        added[key] = [z for z, rings in drawn if rings]
        del r
    data = interpolated_rtstruct(inp.source, contours, images=images)
    with Staging(overwrite=overwrite) as staging:
        # read back as this program reads a plan: every ROI's contours, as areas
        staging.add(output, data, lambda tmp: rtstruct_structures(pathlib.Path(tmp), str(output), None))
        staging.publish()
    return Interpolation({k: added[k] for k in inp.stacks},
                         {k: sum(len(rings) for _, rings in contours[number[k]]) for k in inp.stacks})


def _planes_of(inp, roi):
    """The contour planes of an ROI of an RTSTRUCT's Input (its stack's z
    where it was read)."""
    stack = inp.stacks.get(roi.structure)
    return stack.z if stack is not None else roi.z_range or []


def _check_same_frame(source, ct, frame):
    import pydicom

    ds = pydicom.dcmread(str(source), stop_before_pixels=True, force=True)
    frames = {str(getattr(f, "FrameOfReferenceUID", "")) for f in getattr(ds, "ReferencedFrameOfReferenceSequence", [])}
    if frames and frame not in frames:
        raise InputError(f"{ct}: the images' frame of reference ({frame}) is not the structure set's "
                         f"({', '.join(sorted(frames))})")


def _rings(section):
    """A section's rings, every part's exterior and every hole's, as
    ``(N, 2)`` arrays without the closing point (empty: none)."""
    import numpy as np

    if section is None or section.is_empty:
        return []
    rings = []
    geometry = section.to_geometry()
    for polygon in getattr(geometry, "geoms", [geometry]):
        if polygon.is_empty:
            continue
        for ring in [polygon.exterior, *polygon.interiors]:
            rings.append(np.asarray(ring.coords, dtype=np.float64)[:-1, :2])
    return rings


def compare_job(inp: Input, report: str | os.PathLike, *, schemes: Sequence[str], settings: JobSettings,
                jobs: int | Executor | None = None, stage: Callable | None = None, max_memory: float | None = None,
                overwrite: bool = False, inputs: Sequence[str | os.PathLike] = ()) -> ReportDocument:
    """Reconstruct every structure of an Input with every scheme and write
    the comparison report (``report``, JSON and the HTML page beside it),
    evaluating one result at a time.

    Parameters
    ----------
    inp : Input
    report : str or path-like
        The JSON report (the HTML page beside it).
    schemes : sequence of str
    settings : JobSettings
        The options of every run (its scheme is ``schemes``').
    jobs : int or concurrent.futures.Executor, optional
        Where the work runs (:func:`reconstruct.reconstruct`).
    stage : callable, optional
        ``stage(text)`` returns a context manager around each stage (for
        progress); nothing by default.
    max_memory : float, optional
        Bytes, as for :func:`reconstruct_all`.
    overwrite : bool, optional
        Replace existing files.
    inputs : sequence of path-like
        The job's inputs, which no output may replace or lie in.

    Returns
    -------
    ReportDocument
    """
    from .export import Staging

    paths = report_paths(report)
    check_job(paths, inputs, schemes=schemes, overwrite=overwrite)
    evaluations = _Evaluations(inp, settings, stage)
    for key, stack, r, evaluated in reconstruct_each(inp, schemes=schemes, stage=stage, max_memory=max_memory,
                                                     report=True, evaluate=evaluations.evaluate,
                                                     levels=settings.levels, link_distance=settings.link_distance,
                                                     ends=settings.ends, jobs=jobs):
        evaluations.add(key, stack, r, evaluated)
        del r
    doc, *files = evaluations.document(comparison=True, order=[t[0] for t in _tasks(inp, schemes, settings.levels)])
    with Staging(overwrite=overwrite) as staging:
        for path, data in zip(paths, files):
            staging.add(path, data)
        staging.publish()
    return doc


def _scene_bytes(kept, names, out, units=None):
    """One GLB of the meshes ``kept`` (their arrays, by name, taken from it
    as they go in), a named node each in the order of ``names``."""
    import trimesh

    from .export import mesh_bytes

    glb = trimesh.Scene()
    for key in names:
        glb.add_geometry(trimesh.Trimesh(*kept.pop(key), process=False), node_name=key, geom_name=key)
    return mesh_bytes(glb, ".glb", name=out, units=units)


def _labels_nifti(inp, stack, r):
    """A result's refined stack as a NIfTI label volume's bytes, sampled at
    its refined sections' spacing (the input's finest gap over
    ``2**levels``)."""
    import numpy as np

    from .labels_out import label_volume, nifti_bytes

    gaps = np.diff(np.asarray(stack.z, dtype=np.float64))
    step = float(gaps.min()) / 2 ** r.report.settings.levels
    volume, z0 = label_volume(r.stack, step)
    return nifti_bytes(volume, r.stack.grid, z0, step, units=inp.units or "", patient_lps=inp.kind == "RTSTRUCT")


def _sections_json(inp, r, settings):
    """A result's refined sections as slice JSON bytes, recording where
    they come from and the levels its result used."""
    from .slicejson import stack_to_slice_json

    doc = stack_to_slice_json(r.stack, units=inp.units, metadata={
        "refined_from": str(inp.source), "scheme": settings.scheme, "levels": r.report.settings.levels})
    return (json.dumps(doc) + "\n").encode()


def check_job(paths: Iterable[str | os.PathLike], inputs: Iterable[str | os.PathLike], *, schemes: Iterable[str] = (),
              overwrite: bool = False) -> None:
    """Everything a job can refuse before any work: its outputs
    (:func:`check_outputs`) and its schemes.

    Parameters
    ----------
    paths : iterable of path-like
        The outputs.
    inputs : iterable of path-like
    schemes : iterable of str
    overwrite : bool
    """
    from .pipeline import check_scheme

    check_outputs(paths, inputs, overwrite=overwrite)
    for scheme in schemes:
        check_scheme(scheme)


def check_outputs(paths: Iterable[str | os.PathLike], inputs: Iterable[str | os.PathLike], *,
                  overwrite: bool = False) -> None:
    """Refuse outputs that would replace an input or a file inside an input
    folder (whatever ``overwrite`` says), that name one file twice, that
    are folders, or (without ``overwrite``) that exist.

    Parameters
    ----------
    paths : iterable of path-like
        The outputs.
    inputs : iterable of path-like
    overwrite : bool
    """
    seen = {}
    inputs = [pathlib.Path(i).resolve() for i in inputs]
    for p in paths:
        p = pathlib.Path(p)
        _check_folder(p)
        _check_name_length(p)
        real = p.resolve()
        _check_apart(p, real, inputs)
        if real in seen:
            raise InputError(f"{p}: named for two outputs (also as {seen[real]})")
        seen[real] = p
        if p.is_dir():
            raise InputError(f"{p}: is a folder, not a file")
        if p.exists() and not real.is_file():
            raise InputError(f"{p}: is not a regular file (a device, a pipe or a socket); name a file")
        if (p.exists() or p.is_symlink()) and not overwrite:  # a dangling link is a name taken too
            raise InputError(f"{p}: the file exists", hint="overwrite")


#: Folders of the system, where no output of a job belongs (and where root
#: could write one).
SYSTEM_FOLDERS = ("/bin", "/boot", "/dev", "/etc", "/lib", "/lib32", "/lib64", "/libx32", "/proc", "/run", "/sbin",
                  "/sys", "/usr")


def _check_folder(p):
    """Refuse an output whose folder does not exist (none is made), is a
    file, is a system folder, or cannot be written to."""
    folder = p.absolute().parent
    if not folder.exists():
        blocking = next((f for f in [folder, *folder.parents] if f.exists()), None)
        if blocking is not None and not blocking.is_dir():
            raise InputError(f"{p}: {blocking} is a file, not a folder")
        raise InputError(f"{p}: the folder {folder} does not exist (make it first)")
    if not folder.is_dir():
        raise InputError(f"{p}: {folder} is a file, not a folder")
    real = folder.resolve()
    system = next((s for s in SYSTEM_FOLDERS if real == pathlib.Path(s) or pathlib.Path(s) in real.parents), None)
    if system is not None:
        raise InputError(f"{p}: {system} is a system folder; write the outputs elsewhere")
    try:
        read_only = bool(os.statvfs(real).f_flag & os.ST_RDONLY)
    except (OSError, AttributeError):
        read_only = False
    if read_only:
        raise InputError(f"{p}: the folder {folder} is on a read-only file system")
    if not os.access(real, os.W_OK | os.X_OK):
        raise InputError(f"{p}: the folder {folder} is not writable")


def _check_name_length(p):
    """Refuse, before any work, a file name longer than its file system allows."""
    folder = p.parent.resolve()
    while not folder.exists():
        folder = folder.parent
    try:
        limit = os.pathconf(folder, "PC_NAME_MAX")
    except (OSError, ValueError, AttributeError):
        return
    if len(os.fsencode(p.name)) > limit:
        raise InputError(f"{p}: the file name is longer than the {limit} bytes its file system allows")


def _check_apart(p, real, inputs):
    """Refuse an output (``real`` resolved) that is an input, under any of
    its names (hard links too), or lies in an input folder."""
    for i in inputs:
        if real == i or (i.is_file() and real.is_file() and os.path.samefile(real, i)):
            also = "" if pathlib.Path(p).absolute() == i else f" {i}"
            raise InputError(f"{p}: the output would overwrite the input{also}")
        if i.is_dir() and i in real.parents:
            raise InputError(f"{p}: the output would be written inside the input folder {i}")


def write_outputs(planned: dict, inputs: Iterable[str | os.PathLike], *, overwrite: bool = False) -> list[pathlib.Path]:
    """Write planned files all or nothing (:func:`reconstruct.export.write_files`);
    a mesh file is read back as stored and must be closed before any file
    takes its name.

    Parameters
    ----------
    planned : dict of path-like -> bytes or Output
        Each file's bytes (or an ``Output``, which says whether it is a mesh).
    inputs : iterable of path-like
        The job's inputs, which no output may replace or lie in.
    overwrite : bool

    Returns
    -------
    list of pathlib.Path
        The files written.
    """
    from .export import mesh_check, write_files

    check_outputs(planned, inputs, overwrite=overwrite)
    items = [(path, item if isinstance(item, Output) else Output(item)) for path, item in planned.items()]
    write_files([(path, item.data, mesh_check(path) if item.mesh else None) for path, item in items],
                overwrite=overwrite)


def evaluated_report(inp: Input, results: dict | Iterable, *, settings: JobSettings, stacks: dict | None = None,
                     truth: str | None = None, comparison: bool = False, stage: Callable | None = None
                     ) -> tuple[ReportDocument, bytes, bytes]:
    """The error report of a job: leave-one-out (and the truth, where the
    input names one or ``truth`` does) for every result, as JSON and HTML.

    Parameters
    ----------
    inp : Input
    results : dict of str -> Reconstruction, or iterable of (key, stack, Reconstruction)
        Evaluated one at a time, as :func:`reconstruct_each` yields them.
    settings : JobSettings
        The job's settings, recorded in the report (its ``truth`` is
        filled in from the input's metadata where it names one).
    stacks : dict of str -> SliceStack, optional
        The input stack of each result given in a dict (default:
        ``inp.stacks``).
    truth : str, optional
        An analytic shape's name.
    comparison : bool
        Add a :class:`~reconstruct.records.ComparisonRow` per result.
    stage : callable, optional
        ``stage(text)`` returns a context manager around each stage (for
        progress); nothing by default.

    Returns
    -------
    doc : ReportDocument
    json_bytes, html_bytes : bytes
    """
    evaluations = _Evaluations(inp, settings, stage, truth=truth)
    order = None
    if isinstance(results, dict):
        stacks, order = stacks or inp.stacks, list(results)
        results = ((key, stacks[key], r) for key, r in results.items())
    for key, stack, r in results:
        evaluations.add(key, stack, r)
    return evaluations.document(comparison=comparison, order=order)


class _Evaluations:
    """A report's structures evaluated one at a time (the results are not
    kept, only their figures and pictures)."""

    def __init__(self, inp, settings, stage=None, truth=None):
        self.inp, self.settings = inp, settings
        self.stage = stage or (lambda text: contextlib.nullcontext())
        self.truth, self.spacing = _truth_of(inp, truth or settings.truth)
        self.structures, self.images = {}, {}
        self.names = {id(stack): name for name, stack in inp.stacks.items()}  # a result's structure, by its stack

    @property
    def evaluate(self):
        """What :func:`reconstruct_each` runs on each result for the
        report: ``(evaluation, pictures)``."""
        return functools.partial(_evaluated, truth=self.truth, spacing=self.spacing)

    def add(self, key, stack, r, evaluated=None):
        """Add a result, with its ``evaluated`` from :attr:`evaluate` if it
        was made where the result was, else evaluated here."""
        if evaluated is None:
            against = ", against the truth)" if self.truth else ")"
            with self.stage(f"evaluating {key} (leave-one-out{against}, and its pictures"):
                evaluated = self.evaluate(key, stack, r, None)
        ev, images = evaluated
        self.structures[key] = replace(ev, cavalieri_volume=self.inp.cavalieri.get(self.names.get(id(stack))))
        self.images[key] = images

    def document(self, *, comparison=False, order=None):
        """``(doc, json bytes, html bytes)``, the structures in ``order``
        (keys; by default as they were added)."""
        from . import __version__
        from .report import report_bytes

        inp, truth = self.inp, self.truth
        keys = [key for key in order if key in self.structures] if order else list(self.structures)
        structures = {key: self.structures[key] for key in keys}
        doc = ReportDocument(__version__, InputDescription(str(inp.source), inp.kind, inp.units, inp.pixel_size,
                                                              inp.notes, inp.pixel_sizes or None,
                                                              inp.pixel_size_default),
                             replace(self.settings, truth=truth.name if truth else None), structures,
                             [ComparisonRow.of(k, ev) for k, ev in structures.items()] if comparison else None)
        return (doc, *report_bytes(doc, {key: self.images[key] for key in keys}))


def _evaluated(key, stack, r, jobs, *, truth, spacing):
    """One result's report figures and pictures (without its Cavalieri
    volume, which the Input holds); its leave-one-out runs on ``jobs``."""
    from .report import evaluate_reconstruction, pictures

    ev = evaluate_reconstruction(stack, r, scheme=r.report.settings.scheme, levels=r.report.settings.levels,
                                 truth=truth, spacing=spacing, jobs=jobs)
    return ev, pictures(key, stack, ev, r.mesh, truth)


def report_paths(report: str | os.PathLike) -> list[pathlib.Path]:
    """The JSON report's path and the HTML page's beside it.

    Parameters
    ----------
    report : str or path-like

    Returns
    -------
    list of pathlib.Path

    Examples
    --------
    >>> [p.name for p in report_paths("out/report.json")]
    ['report.json', 'report.html']
    """
    report = pathlib.Path(report)
    return [report, report.with_suffix(".html")]


@contextlib.contextmanager
def executor(jobs: int | None = None, scheduler: str | None = None) -> Iterator:
    """Where the work of a job runs: ``jobs`` local processes (None: one
    per core), or the executor of the Dask cluster at ``scheduler``,
    closed on exit.

    Parameters
    ----------
    jobs : int, optional
    scheduler : str, optional
        The cluster's address (``tcp://host:8786``).

    Yields
    ------
    Workers or concurrent.futures.Executor
        What the jobs' ``jobs`` take.
    """
    if not scheduler:
        yield jobs
        return
    if jobs:
        raise InputError("give a job count or a scheduler, not both", hint="jobs_and_scheduler")
    try:
        from dask.distributed import Client
    except ImportError:
        raise ReconstructError("a scheduler needs dask.distributed: pip install 'reconstruct[dask]'") from None
    try:
        client = Client(scheduler, timeout=10)
    except (OSError, TimeoutError, ValueError) as exc:
        raise ReconstructError(f"scheduler {scheduler}: cannot connect ({exc})") from None
    try:
        yield client.get_executor()
    finally:
        client.close()


def sample_document(name: str, *, spacing: float | None = None, pixel_size: float = 0.005
                    ) -> tuple[dict, Shape, float]:
    """An analytic shape's exact sections as slice JSON, with the shape
    recorded in its metadata so that reports compare against the truth.

    Parameters
    ----------
    name : str
        The shape (:data:`reconstruct.analytic.SHAPES`).
    spacing : float, optional
        The slice spacing (default the shape's).
    pixel_size : float, optional
        The pixel size the sections are meant for (they are simplified far
        below it).

    Returns
    -------
    doc : dict
    shape : analytic shape
    spacing : float
    """
    from .analytic import shape
    from .slicejson import geometries_to_slice_json

    sh = shape(name)
    spacing = spacing or sh.spacing
    tolerance = pixel_size / SAMPLE_FINER
    items = [(float(v), sh.section(float(v)).simplify(tolerance)) for v in sh.z_samples(spacing)]
    doc = geometries_to_slice_json(items, metadata={
        "truth": {"shape": sh.name, "spacing": spacing},
        "pixel_size": pixel_size, "description": (sh.__doc__ or "").strip().splitlines()[0]})
    return doc, sh, spacing


def _truth_of(inp, name):
    """The analytic shape to compare with (``name``, else the one the
    input's metadata names, else None) and the spacing it was sampled at."""
    from .analytic import shape

    known = inp.metadata.get("truth") or {}
    if not isinstance(known, dict):
        raise InputError(f"{inp.source}: metadata 'truth' must be an object such as {{\"shape\": \"shell\"}}")
    name = name or known.get("shape")
    if not name:
        return None, None
    if not isinstance(name, str):
        raise InputError(f"{inp.source}: metadata 'truth': 'shape' must be a shape's name, got "
                         f"{json.dumps(name)[:40]}")
    spacing = known.get("spacing")
    if spacing is not None and not (isinstance(spacing, (int, float)) and not isinstance(spacing, bool)
                                    and math.isfinite(spacing) and spacing > 0):
        raise InputError(f"{inp.source}: metadata 'truth': 'spacing' must be a positive number, got "
                         f"{json.dumps(spacing)[:40]}")
    try:
        return shape(name), spacing
    except InputError as exc:
        raise InputError(f"{inp.source}: metadata 'truth': {exc}") from None


def sample_input(folder: str | os.PathLike) -> tuple[pathlib.Path, bool]:
    """The bundled shell sample's path, or, installed without the checkout,
    the same sample written into ``folder``.

    Parameters
    ----------
    folder : str or path-like

    Returns
    -------
    path : pathlib.Path
    written : bool
        Whether it was written into ``folder``.
    """
    sample = pathlib.Path(__file__).resolve().parents[1] / "sample_data" / "shell.json"
    if sample.exists():
        return sample, False
    from .analytic import Shell
    from .slicejson import geometries_to_slice_json

    shell = Shell()
    doc = geometries_to_slice_json([(v, shell.section(v)) for v in (0.125 * k for k in range(9))], units="",
                                   metadata={"truth": {"shape": "shell"}})
    path = pathlib.Path(folder) / "shell.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(doc))
    return path, True
