"""The ``reconstruct`` command line.

Exit codes: 0 success, 1 bad input (a one-line message naming the file and
the problem, no traceback, nothing written), 2 usage errors.
"""

import argparse
import contextlib
import json
import math
import os
import pathlib
import sys
import time
import warnings

from . import __version__
from .errors import InputError, ReconstructError

DEFAULT_MAX_MEMORY = "4GiB"

#: How the command line says what would get past an error (its ``hint``).
HINTS = {"overwrite": "use --force to overwrite it", "spacing": "give --z-spacing and --pixel-spacing",
         "repair": "pass --repair", "max_memory": "or raise --max-memory"}


class _Usage(Exception):
    pass


def _parse_memory(text):
    units = {"": 1, "b": 1, "k": 2**10, "kb": 10**3, "kib": 2**10, "m": 2**20, "mb": 10**6, "mib": 2**20,
             "g": 2**30, "gb": 10**9, "gib": 2**30, "t": 2**40, "tb": 10**12, "tib": 2**40}
    s = str(text).strip().lower().replace(" ", "")
    num = s.rstrip("abgiktm")
    unit = s[len(num):]
    try:
        value = float(num) * units[unit]
    except (ValueError, KeyError):
        raise argparse.ArgumentTypeError(f"not a memory size: {text!r} (e.g. 4GiB, 500MB)") from None
    if not value > 0:
        raise argparse.ArgumentTypeError(f"memory size must be positive: {text!r}")
    return value


def _positive(kind):
    def parse(text):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
        if not (value > 0 and math.isfinite(value)):
            raise argparse.ArgumentTypeError(f"must be positive: {text!r}")
        return value
    return parse


def _levels(text):
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if not 0 <= value <= 8:
        raise argparse.ArgumentTypeError(f"levels must be between 0 and 8, got {value}")
    return value


class _Progress:
    """Progress on stderr (rich), one line per stage, silent with --quiet."""

    def __init__(self, quiet):
        self.console = None
        if not quiet:
            from rich.console import Console

            self.console = Console(stderr=True)

    def stage(self, text):
        if self.console is None:
            return contextlib.nullcontext()
        return self.console.status(text, spinner="dots")

    def note(self, text):
        if self.console is not None:
            self.console.print(text, markup=False, highlight=False, soft_wrap=True)


def _read(args, progress):
    from .jobs import read_within

    with progress.stage(f"reading {args.input}"):
        inp = read_within(args.input, max_memory=args.max_memory, levels=args.levels,
                          z_step=getattr(args, "z_step", None),
                          pixel_size=args.pixel_size, z_spacing=args.z_spacing, pixel_spacing=args.pixel_spacing,
                          label=args.label, roi=args.roi, repair=args.repair)
    if inp.pixel_size_default:
        progress.note(f"pixel size {_pixel_sizes(inp)} {inp.units}".rstrip() + " (chosen from the data and the "
                      "memory limit; set it with --pixel-size)")
    for note in inp.notes:
        progress.note(note)
    return inp


def _pixel_sizes(inp):
    """``"0.2"``, or ``"BODY 2, Heart 0.2"`` where structures differ."""
    if len(set(inp.pixel_sizes.values())) == 1:
        return f"{next(iter(inp.pixel_sizes.values())):g}"
    return ", ".join(f"{n} {v:g}" for n, v in inp.pixel_sizes.items())


def _settings(args):
    return {"scheme": args.scheme, "levels": args.levels, "z_step": args.z_step, "smooth": args.smooth,
            "decimate": args.decimate}


def _cmd_mesh(args):
    from .export import MESH_FORMATS
    from .jobs import check_outputs, evaluated_report, plan_meshes, plan_sections, reconstruct_all, write_outputs
    from .report import genus_counts

    progress = _Progress(args.quiet)
    out = pathlib.Path(args.output)
    if out.suffix.lower() not in MESH_FORMATS:
        raise _Usage(f"-o: unknown mesh format {out.suffix!r}; use one of {', '.join(MESH_FORMATS)}")
    for opt in ("report", "sections_out"):
        value = getattr(args, opt)
        if value is not None and pathlib.Path(value).suffix.lower() != ".json":
            raise _Usage(f"--{opt.replace('_', '-')}: expected a .json file, got {value}")
    started = time.perf_counter()
    reports = [pathlib.Path(args.report), pathlib.Path(args.report).with_suffix(".html")] if args.report else []
    # Refuse existing outputs before any work (and again before writing).
    check_outputs([p for p in (out, *reports, args.sections_out) if p], [args.input], overwrite=args.force)
    inp = _read(args, progress)
    results, _ = reconstruct_all(inp, schemes=[args.scheme], stage=progress.stage, levels=args.levels,
                                 z_step=args.z_step, smooth=args.smooth, decimate=args.decimate, jobs=args.workers)
    planned, labels = plan_meshes(results, out, also=getattr(args, "also", []))
    if args.report:
        planned[reports[0]], planned[reports[1]] = evaluated_report(
            inp, results, settings={**_settings(args), "truth": args.truth}, truth=args.truth,
            stage=progress.stage)
    if args.sections_out:
        planned.update(plan_sections(inp, results, args.sections_out, metadata={
            "refined_from": str(args.input), "scheme": args.scheme, "levels": args.levels}))
    write_outputs(planned, [args.input], overwrite=args.force)
    units = f" {inp.units}^3" if inp.units else ""
    for name, r in results.items():
        m = r.report["mesh"]
        print(f"{labels[name]}: {m['faces']} faces, watertight: {m['watertight']}, volume {m['volume']:.6g}{units}, "
              f"{m['components']} component(s): {genus_counts(m['per_component'])}")
    extra = [str(p) for p in planned if p != out]
    if extra:
        print("also wrote " + ", ".join(extra))
    print(f"done in {time.perf_counter() - started:.1f} s")
    return 0


def _cmd_info(args):
    from .read import read_input, summary

    inp = read_input(args.input, pixel_size=args.pixel_size, z_spacing=args.z_spacing,
                     pixel_spacing=args.pixel_spacing, label=args.label, roi=args.roi, repair=args.repair)
    info = {"input": str(args.input), "kind": inp.kind, "units": inp.units, "pixel_size": inp.pixel_size,
            "pixel_sizes": inp.pixel_sizes, "structures_in_file": inp.names, "rois": inp.rois, "notes": inp.notes,
            "structures": summary(inp)}
    if args.json:
        print(json.dumps(info, indent=2))
        return 0
    print(f"{args.input}: {inp.kind}" + (f", units {inp.units}" if inp.units else ""))
    _print_rois(inp)
    if inp.pixel_size is not None:
        print(f"  rasterised at pixel size {_pixel_sizes(inp)}"
              + (" (derived from the data)" if inp.pixel_size_default else ""))
    for note in inp.notes:
        print(f"  note: {note}")
    for s in info["structures"]:
        _print_structure(s)
    return 0


def _print_rois(inp):
    if not inp.rois:
        if inp.names:
            print(f"  structures in the file: {', '.join(inp.names)}")
        return
    print(f"  {len(inp.rois)} ROIs:")
    print(f"    {'number':>6}  {'name':<20} {'type':<12} {'contours':>8} {'planes':>6}  {'z range':<21} meshable")
    for r in inp.rois:
        z = "" if r["z_range"] is None else f"{r['z_range'][0]:g} to {r['z_range'][1]:g}"
        print(f"    {r['number']:>6}  {r['name']:<20} {r['type'] or '-':<12} {r['contours']:>8} "
              f"{r['sections']:>6}  {z:<21} " + ("yes" if r["meshable"] else f"no: {r['reason']}"))


def _print_structure(s):
    sp = s["z_spacing"]
    print(f"  {s['name']}: {s['sections']} sections ({s['empty_sections']} empty, {s['runs']} run(s)), "
          f"z from {s['z_range'][0]:g} to {s['z_range'][1]:g}"
          + (f", spacing {sp['min']:g} to {sp['max']:g}" if sp else ""))
    b = s["bounds"]
    print(f"    bounds x [{b[0]:g}, {b[2]:g}], y [{b[1]:g}, {b[3]:g}]; grid {s['grid']['shape'][0]} x "
          f"{s['grid']['shape'][1]} pixels of {max(s['grid']['spacing']):g}")
    for k, sec in enumerate(s["per_section"]):
        print(f"    section {k}: z = {sec['z']:g}, {sec['components']} component(s), {sec['holes']} hole(s), "
              f"area {sec['area']:.6g}")


def _cmd_demo(args):
    import tempfile

    from .jobs import sample_input

    progress = _Progress(args.quiet)
    out = pathlib.Path(args.output)
    sample, written = sample_input(tempfile.mkdtemp())
    if written:
        progress.note(f"sample_data/ not found; wrote the shell sample to {sample}")
    progress.note(f"the survey's shell between two quarter spheres, 9 sections, Chaikin, 3 levels -> {out}/")
    argv = ["mesh", str(sample), "-o", str(out / "shell.stl"), "--report", str(out / "report.json"),
            "--pixel-size", "0.005", "--force"] + (["--quiet"] if args.quiet else [])
    mesh = build_parser().parse_args(argv)
    mesh.also = [str(out / "shell.glb")]  # GLB for viewers (web, Blender)
    mesh.workers = None
    return _cmd_mesh(mesh)


def _cmd_sample(args):
    from .analytic import shape
    from .export import write_bytes
    from .jobs import check_outputs
    from .slicejson import geometries_to_slice_json

    sh = shape(args.name)
    lo, hi = sh.z_range
    args.spacing = args.spacing or sh.spacing
    z = sh.z_samples(args.spacing)
    tolerance = args.pixel_size / 20  # polygons far finer than the pixels they will be read at
    items = [(float(v), sh.section(float(v)).simplify(tolerance)) for v in z]
    doc = geometries_to_slice_json(items, metadata={
        "truth": {"shape": sh.name, "spacing": args.spacing},
        "pixel_size": args.pixel_size, "description": (sh.__doc__ or "").strip().splitlines()[0]})
    check_outputs([args.output], [], overwrite=args.force)
    write_bytes(args.output, (json.dumps(doc) + "\n").encode(), overwrite=args.force)
    print(f"{args.output}: {len(items)} sections of {sh.name}, z from {lo:g} to {hi:g} every {args.spacing:g}")
    return 0


def _cmd_shape2d(args):
    from .export import write_bytes
    from .jobs import check_outputs
    from .shape2d import draw_shape, interpolate_file, read_sections_json, shape_document

    out = pathlib.Path(args.output)
    suffix = out.suffix.lower()
    if suffix not in (".svg", ".png", ".json"):
        raise InputError(f"{out}: unknown output type {out.suffix!r}; use .svg, .png or .json")
    check_outputs([args.output], [args.input], overwrite=args.force)
    doc = read_sections_json(args.input)
    if args.method:
        doc["method"] = args.method
    try:
        F = interpolate_file(doc)
    except InputError as exc:
        raise InputError(f"{args.input}: {exc}") from None
    if suffix == ".json":
        payload = (json.dumps(shape_document(F)) + "\n").encode()
    else:
        payload = draw_shape(F, doc["samples"], truth=doc["truth"], fmt=suffix[1:])
    write_bytes(out, payload, overwrite=args.force)
    print(f"{out}: {F.method} interpolant of {len(F.x)} sections, {len(F.holes)} holes, "
          f"{len(F.pcts)} PCTs located")
    return 0


def _cmd_convergence(args):
    import base64

    from .analytic import shape
    from .evaluate import convergence
    from .export import write_bytes
    from .jobs import check_outputs
    from .report import convergence_plot

    progress = _Progress(args.quiet)
    sh = shape(args.name)
    spacings = [float(v) for v in args.spacings.split(",")]
    out = pathlib.Path(args.output)
    check_outputs([out], [], overwrite=args.force)
    with progress.stage(f"convergence of {args.scheme} on {sh.name} at spacings {args.spacings}"):
        study = convergence(sh, spacings, scheme=args.scheme, levels=args.levels, pixel_size=args.pixel_size)
    lo, hi = sh.interior(spacings[-1])
    print(f"{sh.name}, {args.scheme}, {args.levels} levels, pixel {args.pixel_size:g}: "
          f"Hausdorff distance to the truth over refined z in [{lo:g}, {hi:g}]")
    print(f"{'spacing':>10} {'max':>10} {'mean':>10} {'order':>7}")
    for r in study["rows"]:
        order = "" if r["order"] is None else f"{r['order']:.2f}"
        print(f"{r['spacing']:>10g} {r['max']:>10.4g} {r['mean']:>10.4g} {order:>7}")
    fit = "undefined" if study["fit_order"] is None else f"{study['fit_order']:.2f}"
    print(f"fitted order (log max error against log spacing): {fit}")
    write_bytes(out, base64.b64decode(convergence_plot(study).split(",", 1)[1]), overwrite=args.force)
    print(f"wrote {out}")
    return 0


def _cmd_compare(args):
    from .jobs import check_outputs, evaluated_report, reconstruct_all, write_outputs

    progress = _Progress(args.quiet)
    schemes = [s.strip() for s in args.schemes.split(",") if s.strip()]
    report = pathlib.Path(args.report)
    paths = [report, report.with_suffix(".html")]
    check_outputs(paths, [args.input], overwrite=args.force)
    inp = _read(args, progress)
    results, stacks = reconstruct_all(inp, schemes=schemes, stage=progress.stage, levels=args.levels,
                                      jobs=args.workers)
    settings = {"scheme": schemes[0], "levels": args.levels, "z_step": None, "smooth": None, "decimate": None,
                "truth": args.truth}
    json_bytes, html_bytes = evaluated_report(inp, results, settings=settings, stacks=stacks, truth=args.truth,
                                              comparison=True, stage=progress.stage)
    write_outputs(dict(zip(paths, (json_bytes, html_bytes))), [args.input], overwrite=args.force)
    print(f"{'scheme':<16} {'seconds':>8} {'LOO max':>9} {'LOO mean':>9} {'truth max':>10} {'reference':>10} "
          f"{'mesh haus':>10}")
    doc = json.loads(json_bytes)
    known = doc["settings"]["truth"] is not None
    for r in doc["comparison"]:
        cells = [r["loo_max"], r["loo_mean"]] + ([r["truth_max_interior"], r["truth_reference_max"],
                                                  r["mesh_hausdorff_interior"]] if known else ["-"] * 3)
        # null in the JSON is an infinite distance (an empty reconstruction); "-": no truth to compare with
        print(f"{r['scheme']:<16} {r['seconds']:>8.2f} " + " ".join(
            f"{'inf' if v is None else v if v == '-' else format(v, '.4g'):>{w}}"
            for v, w in zip(cells, (9, 9, 10, 10, 10))))
    print(f"wrote {report} and {report.with_suffix('.html')}")
    return 0


SCHEMES_HELP = ("linear, chaikin, bspline<m> (e.g. bspline3; metric-average subdivision), sdf (signed-distance "
                "blend, the usual baseline), spline-rows or holder-rows (1D interpolation row by row)")
LEVELS_HELP = "refinement levels: each doubles the sections between two inputs (0 to 8, default 3)"
MEMORY_HELP = (f"memory for one structure's volume (default {DEFAULT_MAX_MEMORY}): a default pixel size is "
               "coarsened to fit it, and a pixel size you set that does not fit is refused")

EPILOG = """examples:
  reconstruct demo                                  the main job on the bundled sample
  reconstruct mesh sample_data/shell.json -o shell.stl --report out/report.json
  reconstruct info sample_data/masks
  reconstruct sample twoballs -o twoballs.json && reconstruct compare twoballs.json
  reconstruct mesh plan.dcm -o plan.glb             every structure of an RTSTRUCT, one node each
  reconstruct convergence ball --spacings 0.5,0.25,0.125
"""


def _worker_options(p):
    p.add_argument("--jobs", type=_positive(int), help="local worker processes (default: one per core)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="run the averages and the mesh slabs on this Dask cluster (tcp://host:8786) instead")


@contextlib.contextmanager
def _workers(args):
    """``args.workers``: the job count, or the executor of a Dask cluster."""
    if not getattr(args, "scheduler", None):
        args.workers = getattr(args, "jobs", None)
        yield
        return
    if args.jobs:
        raise _Usage("--jobs and --scheduler: give one of them")
    try:
        from dask.distributed import Client
    except ImportError:
        raise ReconstructError("--scheduler needs dask.distributed: pip install 'reconstruct[dask]'") from None
    try:
        client = Client(args.scheduler, timeout=10)
    except (OSError, TimeoutError, ValueError) as exc:
        raise ReconstructError(f"--scheduler {args.scheduler}: cannot connect ({exc})") from None
    try:
        args.workers = client.get_executor()
        yield
    finally:
        client.close()


def _input_options(p):
    p.add_argument("input",
                   help="slice JSON, GeoJSON, a mask folder, a multi-page TIFF, .npy/.npz, or a DICOM RTSTRUCT")
    p.add_argument("--pixel-size", type=_positive(float), help="pixel size for polygon inputs (default: from the data)")
    p.add_argument("--z-spacing", type=_positive(float), help="section spacing for masks without a manifest")
    p.add_argument("--pixel-spacing", type=_positive(float), help="pixel size for masks without a manifest")
    p.add_argument("--label", type=int, help="pick one label of a label image")
    p.add_argument("--roi", action="append", metavar="NAME",
                   help="one structure of an RTSTRUCT; give it again for more (default: every ROI with closed "
                        "planar contours in two planes or more; list them with 'reconstruct info')")
    p.add_argument("--repair", action="store_true", help="repair self-intersecting rings with shapely's make_valid")


def build_parser():
    parser = argparse.ArgumentParser(
        prog="reconstruct",
        description="Watertight 3D meshes from stacks of parallel cross-sections, by metric-average subdivision.",
        epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"reconstruct {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    mesh = sub.add_parser(
        "mesh", help="reconstruct a mesh from slices", formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Refine a stack of sections by metric-average subdivision and write a watertight mesh.",
        epilog="examples:\n"
               "  reconstruct mesh sample_data/shell.json -o shell.stl\n"
               "  reconstruct mesh sample_data/masks -o vessel.glb --scheme linear --report out/report.json\n"
               "  reconstruct mesh plan.dcm --roi PTV -o ptv.stl --pixel-size 0.5 --smooth taubin\n"
               "  reconstruct mesh labels.npz --pixel-spacing 0.1 --z-spacing 0.5 -o organs.glb")
    _input_options(mesh)
    _worker_options(mesh)
    mesh.add_argument("-o", "--output", required=True, help="mesh file: .stl, .glb, .ply or .obj")
    mesh.add_argument("--scheme", default="chaikin", help=f"{SCHEMES_HELP} (default chaikin)")
    mesh.add_argument("--levels", type=_levels, default=3, help=LEVELS_HELP)
    mesh.add_argument("--z-step", type=_positive(float), help="mesh the refined object every DZ instead")
    mesh.add_argument("--smooth", choices=("taubin", "sinc"), help="smooth the mesh (volume kept within 1%%)")
    mesh.add_argument("--decimate", type=_positive(int), metavar="FACES", help="reduce to about this many faces")
    mesh.add_argument("--report", help="write the error report here (JSON; report.html beside it)")
    mesh.add_argument("--truth", help="compare with this analytic shape (default: the file's metadata)")
    mesh.add_argument("--sections-out", help="write the refined sections as slice JSON here")
    mesh.add_argument("--force", action="store_true", help="overwrite existing output files")
    mesh.add_argument("--quiet", action="store_true", help="no progress on stderr")
    mesh.add_argument("--max-memory", type=_parse_memory, default=_parse_memory(DEFAULT_MAX_MEMORY), help=MEMORY_HELP)
    mesh.set_defaults(run=_cmd_mesh)

    info = sub.add_parser(
        "info", help="describe what is in a slice file", formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Read slices and say what was read: sections, z, bounds, components and holes, ROIs or labels.",
        epilog="examples:\n  reconstruct info sample_data/shell.json\n  reconstruct info plan.dcm\n"
               "  reconstruct info sample_data/masks --json")
    _input_options(info)
    info.add_argument("--json", action="store_true", help="print JSON")
    info.set_defaults(run=_cmd_info)

    sample = sub.add_parser(
        "sample", help="write an analytic shape's sections as slice JSON",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Write the exact sections of an analytic shape, with the shape recorded in the file's metadata "
                    "so that reports compare against the truth. Shapes: shell, ball, torus, twoballs.",
        epilog="examples:\n  reconstruct sample shell -o shell.json --spacing 0.125\n"
               "  reconstruct sample twoballs -o twoballs.json --spacing 0.1")
    sample.add_argument("name", help="shell, ball, torus or twoballs")
    sample.add_argument("-o", "--output", required=True, help="slice JSON file")
    sample.add_argument("--spacing", type=_positive(float),
                        help="slice spacing; it must divide the shape's z range (default: 0.125, 0.0625 for the "
                             "torus, 0.1 for twoballs)")
    sample.add_argument("--pixel-size", type=_positive(float), default=0.005,
                        help="the pixel size the sections are meant for (polygons are kept 20 times finer)")
    sample.add_argument("--force", action="store_true", help="overwrite an existing file")
    sample.set_defaults(run=_cmd_sample)

    conv = sub.add_parser(
        "convergence", help="errors against the truth as the slice spacing halves",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Reconstruct an analytic shape at each slice spacing, print the errors (Hausdorff distance "
                    "between refined and true sections over the shape's interior) with the observed order, and "
                    "write a log-log plot.",
        epilog="examples:\n  reconstruct convergence ball --spacings 0.5,0.25,0.125 --scheme chaikin\n"
               "  reconstruct convergence shell --spacings 0.25,0.125,0.0625 -o shell-convergence.png")
    conv.add_argument("name", help="shell, ball, torus or twoballs")
    conv.add_argument("--spacings", default="0.5,0.25,0.125", help="comma-separated slice spacings")
    conv.add_argument("--scheme", default="chaikin", help=f"{SCHEMES_HELP} (default chaikin)")
    conv.add_argument("--levels", type=_levels, default=3, help=LEVELS_HELP)
    conv.add_argument("--pixel-size", type=_positive(float), default=0.005,
                      help="the pixel size the exact sections are rasterised at (default 0.005)")
    conv.add_argument("-o", "--output", default="convergence.png", help="the plot (default convergence.png)")
    conv.add_argument("--force", action="store_true", help="overwrite an existing plot")
    conv.add_argument("--quiet", action="store_true", help="no progress on stderr")
    conv.set_defaults(run=_cmd_convergence)

    compare = sub.add_parser(
        "compare", help="several schemes on one input, in one report",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Reconstruct one input with several schemes and write one report with the errors "
                    "(leave-one-out, and against the truth where known) and times of each, side by side.",
        epilog="examples:\n  reconstruct compare shell.json --schemes chaikin,linear,sdf --report out/compare.json")
    _input_options(compare)
    _worker_options(compare)
    compare.add_argument("--schemes", default="chaikin,linear,sdf",
                         help=f"comma-separated schemes, each one of: {SCHEMES_HELP} (default chaikin,linear,sdf)")
    compare.add_argument("--levels", type=_levels, default=3, help=LEVELS_HELP)
    compare.add_argument("--truth", help="compare with this analytic shape (default: the file's metadata)")
    compare.add_argument("--report", default="compare/report.json",
                         help="JSON; the HTML page goes beside it (default compare/report.json)")
    compare.add_argument("--force", action="store_true", help="overwrite existing report files")
    compare.add_argument("--quiet", action="store_true", help="no progress on stderr")
    compare.add_argument("--max-memory", type=_parse_memory, default=_parse_memory(DEFAULT_MAX_MEMORY),
                         help=MEMORY_HELP)
    compare.set_defaults(run=_cmd_compare)

    shape = sub.add_parser(
        "shape2d", help="a 2D shape from its 1D sections (Dyn, Levin and Muzaffar)",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Interpolate a 2D shape from parallel 1D sections (finite unions of intervals), locating the "
                    "points where holes open and close, and draw it (.svg, .png) or export its polygons (.json). "
                    "Input JSON: {\"x\": [...], \"sections\": [[[a, b], ...], ...]}, optionally \"method\", "
                    "\"domain\" and \"truth\" (docs/interpolation.md).",
        epilog="examples:\n  reconstruct shape2d sample_data/c4-hole.json -o c4-hole.svg\n"
               "  reconstruct shape2d sample_data/elliptic-hole.json -o hole.json --method holder")
    shape.add_argument("input", help="1D sections as JSON")
    shape.add_argument("-o", "--output", required=True, help=".svg or .png (a picture) or .json (polygons)")
    shape.add_argument("--method", choices=("spline", "metric-polynomial", "holder"),
                       help="overrides the file's method (default spline)")
    shape.add_argument("--force", action="store_true", help="overwrite an existing file")
    shape.set_defaults(run=_cmd_shape2d)

    demo = sub.add_parser(
        "demo", help="run the main job on the bundled sample", formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Reconstruct the survey's shell from sample_data/shell.json and write the mesh (STL and GLB) "
                    "and the report.",
        epilog="examples:\n  reconstruct demo\n  reconstruct demo -o /tmp/shell")
    demo.add_argument("-o", "--output", default="demo-output", help="folder (default ./demo-output)")
    demo.add_argument("--quiet", action="store_true", help="no progress on stderr")
    demo.set_defaults(run=_cmd_demo)
    return parser


def main(argv=None):
    """Run the command line; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not os.environ.get("RECONSTRUCT_DEBUG"):
        # Library warnings (numpy, trimesh) are not the user's business;
        # what matters reaches them as the one-line error or the summary.
        warnings.simplefilter("ignore")
    if getattr(args, "run", None) is None:
        parser.print_help()
        return 2
    try:
        with _workers(args):
            return args.run(args)
    except _Usage as exc:
        parser.error(str(exc))
    except (ReconstructError, OSError) as exc:
        hint = HINTS.get(getattr(exc, "hint", None))
        print(f"reconstruct: error: {_one_line(exc)}" + (f" ({hint})" if hint else ""), file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("reconstruct: interrupted", file=sys.stderr)
        return 1
    except Exception as exc:  # a bug: still one line, and nothing half-written
        if os.environ.get("RECONSTRUCT_DEBUG"):
            raise
        print(f"reconstruct: internal error ({type(exc).__name__}): {_one_line(exc)} "
              "(set RECONSTRUCT_DEBUG=1 for the traceback)", file=sys.stderr)
        return 1


def _one_line(exc):
    if isinstance(exc, OSError) and exc.filename:
        return f"{exc.filename}: {exc.strerror or exc}"
    return " ".join(str(exc).split())


if __name__ == "__main__":
    sys.exit(main())
