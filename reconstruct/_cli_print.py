"""What the command line prints: progress and notes on stderr, and the
records that the jobs return, as lines and tables on stdout.

Every line goes through :func:`say`, which escapes what was read from a
file (:func:`shown`), so that no ROI name or unit can start a line of its
own. :mod:`reconstruct.cli` runs the commands and calls these; nothing
here computes a figure.
"""

from __future__ import annotations

import contextlib
import sys
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import os
    from typing import TextIO

    from .analytic import Shape
    from .jobs import MeshJob
    from .read import Input
    from .records import Convergence, InputInfo, ReportDocument

__all__ = ["Progress", "shown", "say", "each", "number", "print_meshes", "print_info", "print_convergence",
           "print_comparison"]


class Progress:
    """Progress on stderr, silent with --quiet: on a terminal a spinner per
    stage (rich); notes as plain lines.

    Parameters
    ----------
    quiet : bool
        Print nothing.
    """

    def __init__(self, quiet: bool) -> None:
        self.quiet = quiet
        self.console = None
        # rich's import is for the spinner alone; stderr is None where it was closed
        if not quiet and sys.stderr is not None and sys.stderr.isatty():
            from rich.console import Console

            self.console = Console(stderr=True)

    def stage(self, text):
        """A context manager showing ``text`` while a stage runs (a spinner on a terminal)."""
        return contextlib.nullcontext() if self.console is None else self.console.status(text, spinner="dots")

    def note(self, text):
        """Print one note (escaped, :func:`shown`), unless quiet."""
        text = shown(text)
        if self.console is not None:
            self.console.print(text, markup=False, highlight=False, soft_wrap=True)
        elif not self.quiet and sys.stderr is not None:
            print(text, file=sys.stderr, flush=True)


def shown(text: object) -> str:
    """``text`` as one printable line: control and format characters (a
    newline in an ROI name or a unit, a terminal escape) written as Python
    escapes, so that nothing read from a file can start a line of its own.

    Parameters
    ----------
    text : object
        Printed as ``str(text)``.

    Returns
    -------
    line : str

    Examples
    --------
    >>> shown("mm\\nreconstruct: error: fake")
    'mm\\\\nreconstruct: error: fake'
    """
    return "".join(ch if ch.isprintable() or ch == " " else ch.encode("unicode_escape").decode("ascii")
                   for ch in str(text))


def say(text: object, *, file: TextIO | None = None, flush: bool = False) -> None:
    """Print one line (escaped, :func:`shown`).

    Parameters
    ----------
    text : object
    file : file object, optional
        Where to print (default: stdout).
    flush : bool
    """
    print(shown(text), file=file, flush=flush)


def each(values: dict) -> str:
    """``"0.2"``, or ``"BODY 2, Heart 0.2"`` where structures differ.

    Parameters
    ----------
    values : dict of str to float
        A value by structure name.

    Returns
    -------
    text : str

    Examples
    --------
    >>> each({"BODY": 2.0, "Heart": 0.2}), each({"BODY": 0.2, "Heart": 0.2})
    ('BODY 2, Heart 0.2', '0.2')
    """
    if len(set(values.values())) == 1:
        return f"{next(iter(values.values())):g}"
    return ", ".join(f"{n} {v:g}" for n, v in values.items())


def number(v: float | str | None, none: str, spec: str = ".4g") -> str:
    """A figure as printed: ``none`` for None, a string as it is, else ``format(v, spec)``.

    Parameters
    ----------
    v : float, str or None
    none : str
        What None prints as.
    spec : str
        The format of a number.

    Returns
    -------
    text : str
    """
    return none if v is None else v if isinstance(v, str) else format(v, spec)


def print_meshes(job: MeshJob, inp: Input, *, ends: str) -> None:
    """One line per structure meshed: faces, watertightness, the volume
    under each end model (and Cavalieri's, for a series), components and
    what was not meshed.

    Parameters
    ----------
    job : reconstruct.jobs.MeshJob
    inp : reconstruct.read.Input
        The input the job read.
    ends : str
        The end model of the meshes (the others' volumes follow it).
    """
    units = f" {inp.units}^3" if inp.units else ""
    for name, r in job.reports.items():
        cavalieri = inp.cavalieri.get(name)
        m, volumes = r.mesh, r.ends.volume
        others = ", ".join(f"{k} {number(v, '-', '.6g')}" for k, v in volumes.items() if k != ends)
        specks, detached = r.ends.specks, r.ends.detached
        dropped = (f"; {specks} speck(s) not meshed (below the grid's resolution)" if specks else "") + (
            f"; {detached} detached bod{'y' if detached == 1 else 'ies'} not meshed (meeting no input section)"
            if detached else "") + _debris_note(r.ends, units)
        series = f", Cavalieri {cavalieri:.6g}" if cavalieri is not None else ""
        say(f"{job.labels[name]}: {m.faces} faces, watertight: {m.watertight}, volume {m.volume:.6g}{units} "
            f"(ends {ends}; {others}{series}), {m.components} component(s): {m.genus_counts()}{dropped}")


def _debris_note(ends, units):
    holes, parts = ends.debris_holes, ends.debris_parts
    if not (holes or parts):
        return ""
    return (f"; debris between sections: {holes} pinhole(s) filled, {parts} fragment(s) dropped, "
            f"volume {ends.debris_volume:+.3g}{units}")


def print_info(source: str | os.PathLike, inp: Input, info: InputInfo) -> None:
    """What ``reconstruct info`` prints of an input: its kind and units,
    its ROIs or traced objects, and every structure's sections.

    Parameters
    ----------
    source : str or path
        The input as named on the command line.
    inp : reconstruct.read.Input
    info : reconstruct.records.InputInfo
        ``describe(inp)``.
    """
    from .read import TRACED_KINDS

    say(f"{source}: {inp.kind}" + (f", units {inp.units}" if inp.units else ""))
    if inp.rois and inp.kind in TRACED_KINDS:
        _print_objects(inp.rois)
    elif inp.rois:
        _print_rois(inp.rois)
    elif inp.names:
        say(f"  structures in the file: {', '.join(inp.names)}")
    if inp.pixel_size is not None:
        say(f"  rasterised at pixel size {each(inp.pixel_sizes)}" + " (derived from the data)" * inp.pixel_size_default)
    for note in inp.notes:
        say(f"  note: {note}")
    for s in info.structures:
        _print_structure(s)


def _print_rois(rois):
    say(f"  {len(rois)} ROIs:")
    say(f"    {'number':>6}  {'name':<20} {'type':<12} {'contours':>8} {'planes':>6}  {'z range':<21} meshable")
    for r in rois:
        z = "" if r.z_range is None else f"{r.z_range[0]:g} to {r.z_range[1]:g}"
        say(f"    {r.number:>6}  {r.structure:<20} {r.type or '-':<12} {r.contours:>8} {r.sections:>6}  {z:<21} "
            + ("yes" if r.meshable else f"no: {r.reason}"))


def _print_objects(objects):
    width = max(20, *(len(r.name) for r in objects))
    say(f"  {len(objects)} traced objects:")
    say(f"    {'name':<{width}} {'traces':>6} {'sections':>8}  {'z range':<21} meshable")
    for r in objects:
        z = "" if r.z_range is None else f"{r.z_range[0]:g} to {r.z_range[1]:g}"
        say(f"    {r.name:<{width}} {r.contours:>6} {r.sections:>8}  {z:<21} "
            + ("yes" if r.meshable else f"no: {r.reason}"))


def _print_structure(s):
    sp = f", spacing {s.z_spacing.min:g} to {s.z_spacing.max:g}" if s.z_spacing else ""
    say(f"  {s.name}: {s.sections} sections ({s.empty_sections} empty, {s.runs} run(s)), "
        f"z from {s.z_range[0]:g} to {s.z_range[1]:g}{sp}")
    b, g = s.bounds, s.grid
    say(f"    bounds x [{b[0]:g}, {b[2]:g}], y [{b[1]:g}, {b[3]:g}]; grid {g.shape[0]} x {g.shape[1]} pixels of "
        f"{max(g.spacing):g}")
    for k, c in enumerate(s.per_section):
        say(f"    section {k}: z = {c.z:g}, {c.components} component(s), {c.holes} hole(s), area {c.area:.6g}")


def print_convergence(study: Convergence, shape: Shape, *, spacings: list[float], scheme: str, levels: int,
                      pixel_size: float) -> None:
    """The table of a convergence study: the errors and orders by spacing, and the fitted order.

    Parameters
    ----------
    study : reconstruct.records.Convergence
    shape : reconstruct.analytic.Shape
        The analytic shape studied.
    spacings : list of float
        The spacings studied, the finest last.
    scheme : str
    levels : int
    pixel_size : float
    """
    lo, hi = shape.interior(spacings[-1])
    say(f"{shape.name}, {scheme}, {levels} levels, pixel {pixel_size:g}: "
        f"Hausdorff distance to the truth over refined z in [{lo:g}, {hi:g}]")
    say(f"{'spacing':>10} {'max':>10} {'mean':>10} {'order':>7}")
    for r in study.rows:
        say(f"{r.spacing:>10g} {r.max:>10.4g} {r.mean:>10.4g} {number(r.order, '', '.2f'):>7}")
    say(f"fitted order (log max error against log spacing): {number(study.fit_order, 'undefined', '.2f')}")
    if study.within_a_pixel:
        say(f"every max is at most one pixel ({pixel_size:g}), where a pixel Hausdorff distance stops "
            "falling: a finer --pixel-size shows the order")


def print_comparison(doc: ReportDocument) -> None:
    """The table of a scheme comparison: each scheme's time, leave-one-out
    and, with a truth, its errors against it.

    Parameters
    ----------
    doc : reconstruct.records.ReportDocument
        What ``compare_job`` returns.
    """
    say(f"{'scheme':<16} {'seconds':>8} {'LOO max':>9} {'LOO mean':>9} {'truth max':>10} {'reference':>10} "
        f"{'mesh haus':>10} {'with ends':>10}")
    known = doc.settings.truth is not None
    for r in doc.comparison:
        # inf: an empty reconstruction; "-": nothing to compare with (no truth, no reference sections)
        cells = [r.loo_max, r.loo_mean] + ([r.truth_max_interior, r.truth_reference_max, r.mesh_hausdorff_interior,
                                            r.mesh_hausdorff_whole] if known else ["-"] * 4)
        say(f"{r.scheme:<16} {r.seconds:>8.2f} " + " ".join(f"{number(v, '-'):>{w}}"
                                                             for v, w in zip(cells, (9, 9, 10, 10, 10, 10))))
