"""The ``reconstruct`` command line.

Exit codes: 0 success, 1 bad input (one line naming the file and the
problem, nothing written), 2 usage errors, 130 Ctrl-C and 143 SIGTERM (no
output, temporary file or worker left). The jobs are in
:mod:`reconstruct.jobs`; this module parses, calls them and prints.
"""

import contextlib
import gc
import json
import os
import pathlib
import signal
import sys
import threading
import time
import warnings

from ._cli_parser import build_parser
from .errors import ReconstructError, one_line

#: How the command line says what would get past an error (its ``hint``).
HINTS = {"overwrite": "use --force to overwrite it", "spacing": "give --z-spacing and --pixel-spacing",
         "z_spacing": "give --z-spacing", "pixel_spacing": "give --pixel-spacing",
         "repair": "pass --repair", "max_memory": "or raise --max-memory"}


class _Progress:
    """Progress on stderr, silent with --quiet: on a terminal a spinner per
    stage (rich); notes as plain lines."""

    def __init__(self, quiet):
        self.quiet = quiet
        self.console = None
        # rich's import is for the spinner alone; stderr is None where it was closed
        if not quiet and sys.stderr is not None and sys.stderr.isatty():
            from rich.console import Console

            self.console = Console(stderr=True)

    def stage(self, text):
        return contextlib.nullcontext() if self.console is None else self.console.status(text, spinner="dots")

    def note(self, text):
        text = _shown(text)
        if self.console is not None:
            self.console.print(text, markup=False, highlight=False, soft_wrap=True)
        elif not self.quiet and sys.stderr is not None:
            print(text, file=sys.stderr, flush=True)


def _shown(text):
    """``text`` as one printable line: control and format characters (a
    newline in an ROI name or a unit, a terminal escape) written as Python
    escapes, so that nothing read from a file can start a line of its own.

    Examples
    --------
    >>> _shown("mm\\nreconstruct: error: fake")
    'mm\\\\nreconstruct: error: fake'
    """
    return "".join(ch if ch.isprintable() or ch == " " else ch.encode("unicode_escape").decode("ascii")
                   for ch in str(text))


def _say(text, *, file=None, flush=False):
    """Print one line (escaped, :func:`_shown`)."""
    print(_shown(text), file=file, flush=flush)


def _read(args, progress, jobs=None, report=False):
    from .jobs import read_within

    with progress.stage(f"reading {args.input}"):
        inp = read_within(args.input, max_memory=args.max_memory, levels=args.levels, jobs=jobs, report=report,
                          z_step=getattr(args, "z_step", None), pixel_size=args.pixel_size, z_spacing=args.z_spacing,
                          pixel_spacing=args.pixel_spacing, label=args.label, roi=args.roi, repair=args.repair)
    if inp.pixel_size_default:
        progress.note(f"pixel size {_pixel_sizes(inp)} {inp.units}".rstrip() + " (chosen from the data and the "
                      "memory limit; set it with --pixel-size)")
    for note in inp.notes:
        progress.note(note)
    if args.levels is None and inp.stacks:
        from .stack import DEFAULT_LEVELS_RULE

        levels = _each({name: stack.default_levels() for name, stack in inp.stacks.items()})
        progress.note(f"levels {levels} (from the data: {DEFAULT_LEVELS_RULE}; set it with --levels)")
    return inp


def _pixel_sizes(inp):
    return _each(inp.pixel_sizes)


def _each(values):
    """``"0.2"``, or ``"BODY 2, Heart 0.2"`` where structures differ."""
    if len(set(values.values())) == 1:
        return f"{next(iter(values.values())):g}"
    return ", ".join(f"{n} {v:g}" for n, v in values.items())


def _cmd_mesh(args, workers, also=()):
    from .jobs import check_job, mesh_job, report_paths
    from .records import JobSettings

    progress = _Progress(args.quiet)
    started = time.perf_counter()
    settings = JobSettings(args.scheme, args.levels, args.z_step, args.smooth, args.decimate, args.truth,
                           args.link_distance, args.ends)
    # Refuse existing outputs before any work (and again before writing).
    reports = report_paths(args.report) if args.report else []
    check_job([p for p in (args.output, *reports, args.sections_out, args.labels_out) if p], [args.input],
              schemes=[args.scheme], overwrite=args.force)
    inp = _read(args, progress, workers, report=bool(args.report))
    job = mesh_job(inp, args.output, settings=settings, jobs=workers, report=args.report,
                   sections_out=args.sections_out, labels_out=args.labels_out, also=also, stage=progress.stage,
                   max_memory=args.max_memory, overwrite=args.force, inputs=[args.input])
    units = f" {inp.units}^3" if inp.units else ""
    for name, r in job.reports.items():
        cavalieri = inp.cavalieri.get(name)
        m, volumes = r.mesh, r.ends.volume
        others = ", ".join(f"{k} {_number(v, '-', '.6g')}" for k, v in volumes.items() if k != args.ends)
        specks, detached = r.ends.specks, r.ends.detached
        dropped = (f"; {specks} speck(s) not meshed (below the grid's resolution)" if specks else "") + (
            f"; {detached} detached bod{'y' if detached == 1 else 'ies'} not meshed (meeting no input section)"
            if detached else "")
        series = f", Cavalieri {cavalieri:.6g}" if cavalieri is not None else ""
        _say(f"{job.labels[name]}: {m.faces} faces, watertight: {m.watertight}, volume {m.volume:.6g}{units} "
             f"(ends {args.ends}; {others}{series}), {m.components} component(s): {m.genus_counts()}{dropped}")
    extra = [str(p) for p in job.written if str(p) not in (str(args.output), *job.labels.values())]
    if extra:
        _say("also wrote " + ", ".join(extra))
    _say(f"done in {time.perf_counter() - started:.1f} s")
    return 0


def _cmd_interpolate(args, workers):
    from .jobs import check_job, interpolate_job
    from .records import JobSettings

    progress = _Progress(args.quiet)
    started = time.perf_counter()
    check_job([args.output], [args.input], schemes=[args.scheme], overwrite=args.force)
    inp = _read(args, progress, workers)
    settings = JobSettings(args.scheme, args.levels, link_distance=args.link_distance, ends=args.ends)
    done = interpolate_job(inp, args.output, settings=settings, ct=args.ct, slice_spacing=args.slice_spacing,
                           jobs=workers, stage=progress.stage, max_memory=args.max_memory, overwrite=args.force,
                           inputs=[args.input])
    for name, slices in done.slices.items():
        where = f" from z {slices[0]:g} to {slices[-1]:g}" if slices else ""
        _say(f"ROI {name!r}: {done.contours[name]} contour(s) added on {len(slices)} slice(s){where}")
    _say(f"wrote {args.output}")
    _say(f"done in {time.perf_counter() - started:.1f} s")
    return 0


def _cmd_info(args, workers):
    from .jobs import read_within
    from .read import TRACED_KINDS, describe

    inp = read_within(args.input, max_memory=args.max_memory, meshing=False, pixel_size=args.pixel_size,
                      z_spacing=args.z_spacing, pixel_spacing=args.pixel_spacing, label=args.label, roi=args.roi,
                      repair=args.repair)
    info = describe(inp)
    if args.json:
        sys.stdout.write(json.dumps(info.to_json(), indent=2) + "\n")  # JSON escapes what it holds
        return 0
    _say(f"{args.input}: {inp.kind}" + (f", units {inp.units}" if inp.units else ""))
    if inp.rois and inp.kind in TRACED_KINDS:
        _print_objects(inp.rois)
    elif inp.rois:
        _print_rois(inp.rois)
    elif inp.names:
        _say(f"  structures in the file: {', '.join(inp.names)}")
    if inp.pixel_size is not None:
        _say(f"  rasterised at pixel size {_pixel_sizes(inp)}" + " (derived from the data)" * inp.pixel_size_default)
    for note in inp.notes:
        _say(f"  note: {note}")
    for s in info.structures:
        _print_structure(s)
    return 0


def _print_rois(rois):
    _say(f"  {len(rois)} ROIs:")
    _say(f"    {'number':>6}  {'name':<20} {'type':<12} {'contours':>8} {'planes':>6}  {'z range':<21} meshable")
    for r in rois:
        z = "" if r.z_range is None else f"{r.z_range[0]:g} to {r.z_range[1]:g}"
        _say(f"    {r.number:>6}  {r.structure:<20} {r.type or '-':<12} {r.contours:>8} {r.sections:>6}  {z:<21} "
              + ("yes" if r.meshable else f"no: {r.reason}"))


def _print_objects(objects):
    width = max(20, *(len(r.name) for r in objects))
    _say(f"  {len(objects)} traced objects:")
    _say(f"    {'name':<{width}} {'traces':>6} {'sections':>8}  {'z range':<21} meshable")
    for r in objects:
        z = "" if r.z_range is None else f"{r.z_range[0]:g} to {r.z_range[1]:g}"
        _say(f"    {r.name:<{width}} {r.contours:>6} {r.sections:>8}  {z:<21} "
              + ("yes" if r.meshable else f"no: {r.reason}"))


def _print_structure(s):
    sp = f", spacing {s.z_spacing.min:g} to {s.z_spacing.max:g}" if s.z_spacing else ""
    _say(f"  {s.name}: {s.sections} sections ({s.empty_sections} empty, {s.runs} run(s)), "
          f"z from {s.z_range[0]:g} to {s.z_range[1]:g}{sp}")
    b, g = s.bounds, s.grid
    _say(f"    bounds x [{b[0]:g}, {b[2]:g}], y [{b[1]:g}, {b[3]:g}]; grid {g.shape[0]} x {g.shape[1]} pixels of "
          f"{max(g.spacing):g}")
    for k, c in enumerate(s.per_section):
        _say(f"    section {k}: z = {c.z:g}, {c.components} component(s), {c.holes} hole(s), area {c.area:.6g}")


def _cmd_demo(args, workers):
    import tempfile

    from .jobs import sample_input

    progress = _Progress(args.quiet)
    out = pathlib.Path(args.output)
    if not out.parent.is_dir():
        raise ReconstructError(f"{out}: the folder {out.parent} does not exist (make it first)")
    out.mkdir(exist_ok=True)  # the demo's own folder
    sample, written = sample_input(tempfile.mkdtemp())
    if written:
        progress.note(f"sample_data/ not found; wrote the shell sample to {sample}")
    mesh = build_parser().parse_args(["mesh", str(sample), "-o", str(out / "shell.stl"), "--report",
                                      str(out / "report.json"), "--pixel-size", "0.005", "--force"]
                                     + ["--quiet"] * args.quiet)
    progress.note(f"the survey's shell between two quarter spheres, 9 sections, scheme {mesh.scheme} -> {out}/")
    return _cmd_mesh(mesh, workers, also=[out / "shell.glb"])  # GLB for viewers (web, Blender)


def _cmd_sample(args, workers):
    from .jobs import sample_document, write_outputs

    doc, sh, spacing = sample_document(args.name, spacing=args.spacing, pixel_size=args.pixel_size)
    write_outputs({args.output: (json.dumps(doc) + "\n").encode()}, [], overwrite=args.force)
    lo, hi = sh.z_range
    _say(f"{args.output}: {len(doc['slices'])} sections of {sh.name}, z from {lo:g} to {hi:g} every {spacing:g}")
    return 0


def _cmd_shape2d(args, workers):
    from .jobs import check_outputs, write_outputs
    from .shape2d import render_file

    check_outputs([args.output], [args.input], overwrite=args.force)
    payload, F = render_file(args.input, pathlib.Path(args.output).suffix.lower()[1:], method=args.method)
    write_outputs({args.output: payload}, [args.input], overwrite=args.force)
    _say(f"{args.output}: {F.method} interpolant of {len(F.x)} sections, {len(F.holes)} holes, "
          f"{len(F.pcts)} PCTs located")
    return 0


def _cmd_convergence(args, workers):
    from .analytic import shape
    from .evaluate import convergence
    from .jobs import check_convergence, check_outputs, write_outputs
    from .report import convergence_png

    sh, spacings = shape(args.name), args.spacings
    check_outputs([args.output], [], overwrite=args.force)
    check_convergence(sh, spacings, levels=args.levels, pixel_size=args.pixel_size, max_memory=args.max_memory)
    with _Progress(args.quiet).stage(f"convergence of {args.scheme} on {sh.name} at spacings "
                                     + ", ".join(f"{h:g}" for h in spacings)):
        study = convergence(sh, spacings, scheme=args.scheme, levels=args.levels, pixel_size=args.pixel_size)
    lo, hi = sh.interior(spacings[-1])
    _say(f"{sh.name}, {args.scheme}, {args.levels} levels, pixel {args.pixel_size:g}: "
          f"Hausdorff distance to the truth over refined z in [{lo:g}, {hi:g}]")
    _say(f"{'spacing':>10} {'max':>10} {'mean':>10} {'order':>7}")
    for r in study.rows:
        _say(f"{r.spacing:>10g} {r.max:>10.4g} {r.mean:>10.4g} {_number(r.order, '', '.2f'):>7}")
    _say(f"fitted order (log max error against log spacing): {_number(study.fit_order, 'undefined', '.2f')}")
    if study.within_a_pixel:
        _say(f"every max is at most one pixel ({args.pixel_size:g}), where a pixel Hausdorff distance stops "
              "falling: a finer --pixel-size shows the order")
    write_outputs({args.output: convergence_png(study)}, [], overwrite=args.force)
    _say(f"wrote {args.output}")
    return 0


def _number(v, none, spec=".4g"):
    return none if v is None else v if isinstance(v, str) else format(v, spec)


def _cmd_compare(args, workers):
    from .jobs import check_job, compare_job, report_paths
    from .records import JobSettings

    report = args.report or pathlib.Path(f"{pathlib.Path(args.input).stem}-compare.json")
    progress, schemes, paths = _Progress(args.quiet), args.schemes, report_paths(report)
    check_job(paths, [args.input], schemes=schemes, overwrite=args.force)
    inp = _read(args, progress, workers, report=True)
    settings = JobSettings(schemes[0], args.levels, truth=args.truth, link_distance=args.link_distance,
                           ends=args.ends)
    doc = compare_job(inp, report, schemes=schemes, settings=settings, jobs=workers, stage=progress.stage,
                      max_memory=args.max_memory, overwrite=args.force, inputs=[args.input])
    _say(f"{'scheme':<16} {'seconds':>8} {'LOO max':>9} {'LOO mean':>9} {'truth max':>10} {'reference':>10} "
          f"{'mesh haus':>10} {'with ends':>10}")
    known = doc.settings.truth is not None
    for r in doc.comparison:
        # inf: an empty reconstruction; "-": nothing to compare with (no truth, no reference sections)
        cells = [r.loo_max, r.loo_mean] + ([r.truth_max_interior, r.truth_reference_max, r.mesh_hausdorff_interior,
                                            r.mesh_hausdorff_whole] if known else ["-"] * 4)
        _say(f"{r.scheme:<16} {r.seconds:>8.2f} " + " ".join(f"{_number(v, '-'):>{w}}"
                                                              for v, w in zip(cells, (9, 9, 10, 10, 10, 10))))
    _say(f"wrote {paths[0]} and {paths[1]}")
    return 0


COMMANDS = {"mesh": _cmd_mesh, "interpolate": _cmd_interpolate, "info": _cmd_info, "sample": _cmd_sample,
            "convergence": _cmd_convergence, "compare": _cmd_compare, "shape2d": _cmd_shape2d, "demo": _cmd_demo}


def main(argv=None):
    """Run the command line; returns the exit code."""
    from .jobs import executor

    parser = build_parser()
    args = parser.parse_args(argv)
    if not os.environ.get("RECONSTRUCT_DEBUG"):  # library warnings are not the user's business
        warnings.simplefilter("ignore")
    if args.command is None:
        parser.print_help()
        return 2
    try:
        with _terminate_as_interrupt(), executor(getattr(args, "jobs", None),
                                                 getattr(args, "scheduler", None)) as workers:
            return COMMANDS[args.command](args, workers)
    except _Terminated:
        print("reconstruct: terminated", file=sys.stderr)
        return 143
    except KeyboardInterrupt:
        print("reconstruct: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader of our output stopped (| head): nothing to say, and nowhere to say it
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1
    except (ReconstructError, OSError) as exc:
        hint = HINTS.get(getattr(exc, "hint", None))
        _say(f"reconstruct: error: {_message(exc)}" + (f" ({hint})" if hint else ""), file=sys.stderr)
        return 1
    except Exception as exc:  # a bug: still one line, and nothing half-written
        if os.environ.get("RECONSTRUCT_DEBUG"):
            raise
        _say(f"reconstruct: internal error ({type(exc).__name__}): {one_line(exc)} "
              "(set RECONSTRUCT_DEBUG=1 for the traceback)", file=sys.stderr)
        return 1


def run():
    """The console entry point: :func:`main`, then exit with its code.

    After Ctrl-C or SIGTERM the workers have been stopped and every output
    cleaned up; the process then ends at once, without the interpreter's
    exit hooks, which join the process pool's threads and children and can
    wait on a queue that a stopped worker never drains."""
    # numpy asks the kernel for transparent huge pages for its large
    # arrays; the jobs here allocate and free them by the thousand, and
    # zeroing a fresh huge page at each costs more than the TLB saves (see
    # docs/benchmarks.md). The command's own processes only; the user's
    # setting stands.
    os.environ.setdefault("NUMPY_MADVISE_HUGEPAGE", "0")
    code = main()
    # The interpreter's last collections would walk every object of the
    # libraries (numba's most of all) only to free them at exit anyway.
    gc.freeze()
    if code in (130, 143):
        for stream in (sys.stdout, sys.stderr):
            with contextlib.suppress(Exception):
                stream.flush()
        os._exit(code)
    return code


class _Terminated(BaseException):
    """SIGTERM, raised where the program is, so that it cleans up as for Ctrl-C."""


@contextlib.contextmanager
def _terminate_as_interrupt():
    """SIGTERM handled like SIGINT while a command runs (in the main thread; elsewhere left as it is)."""
    def handler(signum, frame):
        raise _Terminated

    main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, handler) if main_thread else None
    try:
        yield
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _message(exc):
    if isinstance(exc, OSError) and exc.filename:
        return f"{exc.filename}: {exc.strerror or exc}"
    return one_line(exc)


if __name__ == "__main__":
    sys.exit(main())
