"""The ``reconstruct`` command line.

Exit codes: 0 success, 1 bad input (one line naming the file and the
problem, nothing written), 2 usage errors, 130 Ctrl-C and 143 SIGTERM (no
output, temporary file or worker left). The jobs are in
:mod:`reconstruct.jobs`; this module parses the arguments
(:mod:`reconstruct._cli_parser`), calls the jobs and prints what they return
(:mod:`reconstruct._cli_print`).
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
from ._cli_print import Progress, each, print_comparison, print_convergence, print_info, print_meshes, say
from .errors import ReconstructError, one_line

#: How the command line says what would get past an error (its ``hint``).
HINTS = {"overwrite": "use --force to overwrite it", "spacing": "give --z-spacing and --pixel-spacing",
         "z_spacing": "give --z-spacing", "pixel_spacing": "give --pixel-spacing",
         "repair": "pass --repair", "max_memory": "or raise --max-memory"}


def _read(args, progress, jobs=None, report=False):
    from .jobs import read_within

    with progress.stage(f"reading {args.input}"):
        inp = read_within(args.input, max_memory=args.max_memory, levels=args.levels, jobs=jobs, report=report,
                          z_step=getattr(args, "z_step", None), pixel_size=args.pixel_size, z_spacing=args.z_spacing,
                          pixel_spacing=args.pixel_spacing, label=args.label, roi=args.roi, repair=args.repair)
    if inp.pixel_size_default:
        progress.note(f"pixel size {each(inp.pixel_sizes)} {inp.units}".rstrip() + " (chosen from the data and the "
                      "memory limit; set it with --pixel-size)")
    for note in inp.notes:
        progress.note(note)
    if args.levels is None and inp.stacks:
        from .stack import DEFAULT_LEVELS_RULE

        levels = each({name: stack.default_levels() for name, stack in inp.stacks.items()})
        progress.note(f"levels {levels} (from the data: {DEFAULT_LEVELS_RULE}; set it with --levels)")
    return inp


def _cmd_mesh(args, workers, also=()):
    from .jobs import check_job, mesh_job, report_paths
    from .records import JobSettings

    progress = Progress(args.quiet)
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
    print_meshes(job, inp, ends=args.ends)
    extra = [str(p) for p in job.written if str(p) not in (str(args.output), *job.labels.values())]
    if extra:
        say("also wrote " + ", ".join(extra))
    say(f"done in {time.perf_counter() - started:.1f} s")
    return 0


def _cmd_interpolate(args, workers):
    from .jobs import check_job, interpolate_job
    from .records import JobSettings

    progress = Progress(args.quiet)
    started = time.perf_counter()
    check_job([args.output], [args.input], schemes=[args.scheme], overwrite=args.force)
    inp = _read(args, progress, workers)
    settings = JobSettings(args.scheme, args.levels, link_distance=args.link_distance, ends=args.ends)
    done = interpolate_job(inp, args.output, settings=settings, ct=args.ct, slice_spacing=args.slice_spacing,
                           jobs=workers, stage=progress.stage, max_memory=args.max_memory, overwrite=args.force,
                           inputs=[args.input])
    for name, slices in done.slices.items():
        where = f" from z {slices[0]:g} to {slices[-1]:g}" if slices else ""
        say(f"ROI {name!r}: {done.contours[name]} contour(s) added on {len(slices)} slice(s){where}")
    say(f"wrote {args.output}")
    say(f"done in {time.perf_counter() - started:.1f} s")
    return 0


def _cmd_info(args, workers):
    from .jobs import read_within
    from .read import describe

    inp = read_within(args.input, max_memory=args.max_memory, meshing=False, pixel_size=args.pixel_size,
                      z_spacing=args.z_spacing, pixel_spacing=args.pixel_spacing, label=args.label, roi=args.roi,
                      repair=args.repair)
    info = describe(inp)
    if args.json:
        sys.stdout.write(json.dumps(info.to_json(), indent=2) + "\n")  # JSON escapes what it holds
        return 0
    print_info(args.input, inp, info)
    return 0


def _cmd_demo(args, workers):
    import tempfile

    from .jobs import sample_input

    progress = Progress(args.quiet)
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
    say(f"{args.output}: {len(doc['slices'])} sections of {sh.name}, z from {lo:g} to {hi:g} every {spacing:g}")
    return 0


def _cmd_shape2d(args, workers):
    from .jobs import check_outputs, write_outputs
    from .shape2d import render_file

    check_outputs([args.output], [args.input], overwrite=args.force)
    payload, F = render_file(args.input, pathlib.Path(args.output).suffix.lower()[1:], method=args.method)
    write_outputs({args.output: payload}, [args.input], overwrite=args.force)
    say(f"{args.output}: {F.method} interpolant of {len(F.x)} sections, {len(F.holes)} holes, "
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
    with Progress(args.quiet).stage(f"convergence of {args.scheme} on {sh.name} at spacings "
                                     + ", ".join(f"{h:g}" for h in spacings)):
        study = convergence(sh, spacings, scheme=args.scheme, levels=args.levels, pixel_size=args.pixel_size)
    print_convergence(study, sh, spacings=spacings, scheme=args.scheme, levels=args.levels,
                      pixel_size=args.pixel_size)
    write_outputs({args.output: convergence_png(study)}, [], overwrite=args.force)
    say(f"wrote {args.output}")
    return 0


def _cmd_compare(args, workers):
    from .jobs import check_job, compare_job, report_paths
    from .records import JobSettings

    report = args.report or pathlib.Path(f"{pathlib.Path(args.input).stem}-compare.json")
    progress, schemes, paths = Progress(args.quiet), args.schemes, report_paths(report)
    check_job(paths, [args.input], schemes=schemes, overwrite=args.force)
    inp = _read(args, progress, workers, report=True)
    settings = JobSettings(schemes[0], args.levels, truth=args.truth, link_distance=args.link_distance,
                           ends=args.ends)
    doc = compare_job(inp, report, schemes=schemes, settings=settings, jobs=workers, stage=progress.stage,
                      max_memory=args.max_memory, overwrite=args.force, inputs=[args.input])
    print_comparison(doc)
    say(f"wrote {paths[0]} and {paths[1]}")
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
        say(f"reconstruct: error: {_message(exc)}" + (f" ({hint})" if hint else ""), file=sys.stderr)
        return 1
    except Exception as exc:  # a bug: still one line, and nothing half-written
        if os.environ.get("RECONSTRUCT_DEBUG"):
            raise
        say(f"reconstruct: internal error ({type(exc).__name__}): {one_line(exc)} "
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
