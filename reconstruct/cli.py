"""The ``reconstruct`` command line.

Exit codes: 0 success, 1 bad input (a one-line message naming the file and
the problem, no traceback, nothing written), 2 usage errors.
"""

import argparse
import json
import math
import os
import pathlib
import sys
import time
import warnings

from . import __version__
from .errors import MeshError, ReconstructError

SAMPLE_DATA = pathlib.Path(__file__).resolve().parents[1] / "sample_data"

#: Peak bytes per voxel of the meshed volume (refined sections x pixels),
#: measured by benchmarks/bench_mesh.py (about 40), with room to spare.
BYTES_PER_VOXEL = 48
DEFAULT_MAX_MEMORY = "4GiB"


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


def _human(nbytes):
    for unit, size in (("TiB", 2**40), ("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if nbytes >= size:
            return f"{nbytes / size:.1f} {unit}"
    return f"{nbytes:.0f} B"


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
        self.quiet = quiet
        self.console = None
        if not quiet:
            from rich.console import Console

            self.console = Console(stderr=True)

    def stage(self, text):
        if self.console is None:
            return _NoStatus()
        return self.console.status(text, spinner="dots")

    def note(self, text):
        if self.console is not None:
            self.console.print(text, markup=False, highlight=False, soft_wrap=True)


class _NoStatus:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


def _read(args, progress):
    from .read import read_input

    def check_grid(grid, n_sections):
        if args.z_step is None:
            refined = (n_sections - 1) * 2 ** args.levels + 3
        else:
            refined = n_sections * 2 ** args.levels + 3  # a bound: z_step is checked after reading
        need = BYTES_PER_VOXEL * refined * (grid.shape[0] + 2) * (grid.shape[1] + 2)
        if need > args.max_memory:
            px = max(grid.spacing)
            fit = px * math.sqrt(need / args.max_memory) * 1.05
            raise ReconstructError(
                f"{args.input}: the grid ({grid.shape[0]} x {grid.shape[1]} pixels of {px:g}, about {refined} "
                f"refined sections) needs about {_human(need)}, over the memory limit of {_human(args.max_memory)}; "
                f"pixel size {fit:.3g} would fit (or raise --max-memory)")

    with progress.stage(f"reading {args.input}"):
        inp = read_input(args.input, pixel_size=args.pixel_size, z_spacing=args.z_spacing,
                         pixel_spacing=args.pixel_spacing, label=args.label, roi=args.roi, repair=args.repair,
                         check_grid=check_grid)
    for stack in inp.stacks.values():
        check_grid(stack.grid, len(stack))
    if inp.pixel_size_default:
        progress.note(f"pixel size {inp.pixel_size:g} {inp.units} (derived from the data; set it with --pixel-size)")
    for note in inp.notes:
        progress.note(note)
    return inp


def _outputs_for(name, path, many):
    path = pathlib.Path(path)
    if not many:
        return path
    return path.with_name(f"{path.stem}-{name}{path.suffix}")


def _check_outputs(paths, inputs, force):
    for p in paths:
        p = pathlib.Path(p)
        if any(p.resolve() == pathlib.Path(i).resolve() for i in inputs):
            raise ReconstructError(f"{p}: the output would overwrite the input")
        if p.exists() and not force:
            raise ReconstructError(f"{p}: the file exists (use --force to overwrite it)")
        if p.exists() and p.is_dir():
            raise ReconstructError(f"{p}: is a folder, not a file")


def _cmd_mesh(args):
    from .export import MESH_FORMATS, mesh_bytes, write_bytes
    from .pipeline import reconstruct
    from .slicejson import stack_to_slice_json

    progress = _Progress(args.quiet)
    out = pathlib.Path(args.output)
    if out.suffix.lower() not in MESH_FORMATS:
        raise _Usage(f"-o: unknown mesh format {out.suffix!r}; use one of {', '.join(MESH_FORMATS)}")
    for opt in ("report", "sections_out"):
        value = getattr(args, opt)
        if value is not None and pathlib.Path(value).suffix.lower() != ".json":
            raise _Usage(f"--{opt.replace('_', '-')}: expected a .json file, got {value}")
    started = time.perf_counter()
    # Refuse existing outputs before any work (and again before writing).
    _check_outputs([p for p in (out, args.report, args.sections_out) if p], [args.input], args.force)
    inp = _read(args, progress)
    many = len(inp.stacks) > 1
    one_glb = many and out.suffix.lower() == ".glb"
    planned = {}
    results = {}
    for name, stack in inp.stacks.items():
        with progress.stage(f"refining and meshing {name} ({len(stack)} sections, {args.scheme}, "
                            f"{args.levels} levels)"):
            try:
                results[name] = reconstruct(stack, scheme=args.scheme, levels=args.levels, z_step=args.z_step,
                                            smooth=args.smooth, decimate=args.decimate)
            except MeshError as exc:
                raise ReconstructError(f"{args.input}: no usable mesh from {name}: {exc}") from None
    if one_glb:
        import trimesh

        scene = trimesh.Scene()
        for name, r in results.items():
            scene.add_geometry(r.mesh, node_name=name, geom_name=name)
        planned[out] = mesh_bytes(scene, ".glb")
    else:
        for name, r in results.items():
            for target in [out, *getattr(args, "also", [])]:
                target = pathlib.Path(target)
                planned[_outputs_for(name, target, many)] = mesh_bytes(r.mesh, target.suffix)
    report = {"version": __version__, "input": {"path": str(args.input), "kind": inp.kind, "units": inp.units,
                                                 "pixel_size": inp.pixel_size, "notes": inp.notes},
              "structures": {name: r.report for name, r in results.items()}}
    if args.report:
        planned[pathlib.Path(args.report)] = (json.dumps(report, indent=2) + "\n").encode()
    if args.sections_out:
        for name, r in results.items():
            doc = stack_to_slice_json(r.stack, units=inp.units, metadata={"refined_from": str(args.input),
                                                                          "scheme": args.scheme,
                                                                          "levels": args.levels})
            planned[_outputs_for(name, args.sections_out, many)] = (json.dumps(doc) + "\n").encode()
    _check_outputs(planned, [args.input], args.force)
    for path, data in planned.items():
        write_bytes(path, data, overwrite=args.force)
    elapsed = time.perf_counter() - started
    for name, r in results.items():
        m = r.report["mesh"]
        target = out if one_glb else _outputs_for(name, out, many)
        units = f" {inp.units}^3" if inp.units else ""
        print(f"{target}: {m['faces']} faces, watertight: {m['watertight']}, volume {m['volume']:.6g}{units}, "
              f"{m['components']} component(s), genus {', '.join(str(c['genus']) for c in m['per_component'])}")
    extra = [str(p) for p in planned if p != out]
    if extra:
        print("also wrote " + ", ".join(extra))
    print(f"done in {elapsed:.1f} s")
    return 0


def _cmd_info(args):
    from .read import read_input, summary

    args.levels, args.z_step = 0, None
    inp = read_input(args.input, pixel_size=args.pixel_size, z_spacing=args.z_spacing,
                     pixel_spacing=args.pixel_spacing, label=args.label, roi=args.roi, repair=args.repair)
    info = {"input": str(args.input), "kind": inp.kind, "units": inp.units, "pixel_size": inp.pixel_size,
            "structures_in_file": inp.names, "notes": inp.notes, "structures": summary(inp)}
    if args.json:
        print(json.dumps(info, indent=2))
        return 0
    print(f"{args.input}: {inp.kind}" + (f", units {inp.units}" if inp.units else ""))
    if inp.names:
        print(f"  structures in the file: {', '.join(inp.names)}")
    if inp.pixel_size is not None:
        print(f"  rasterised at pixel size {inp.pixel_size:g}" + (" (derived from the data)" if inp.pixel_size_default else ""))
    for note in inp.notes:
        print(f"  note: {note}")
    for s in info["structures"]:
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
    return 0


def _demo_input(progress):
    sample = SAMPLE_DATA / "shell.json"
    if sample.exists():
        return str(sample)
    # Installed without the checkout: make the same sample from the shape.
    import tempfile

    from .analytic import Shell
    from .slicejson import geometries_to_slice_json

    shell = Shell()
    z = [0.125 * k for k in range(9)]
    doc = geometries_to_slice_json([(v, shell.section(v)) for v in z], units="",
                                   metadata={"truth": {"shape": "shell"}})
    path = pathlib.Path(tempfile.mkdtemp()) / "shell.json"
    path.write_text(json.dumps(doc))
    progress.note(f"sample_data/ not found; wrote the shell sample to {path}")
    return str(path)


def _cmd_demo(args):
    progress = _Progress(args.quiet)
    out = pathlib.Path(args.output)
    inp = _demo_input(progress)
    progress.note(f"the survey's shell between two quarter spheres, 9 sections, Chaikin, 3 levels -> {out}/")
    base = argparse.Namespace(
        input=inp, scheme="chaikin", levels=3, pixel_size=0.005, z_step=None, smooth=None, decimate=None,
        report=str(out / "report.json"), sections_out=None, label=None, roi=None, z_spacing=None,
        pixel_spacing=None, repair=False, force=True, quiet=args.quiet, max_memory=_parse_memory(DEFAULT_MAX_MEMORY),
        output=str(out / "shell.stl"), also=[str(out / "shell.glb")])  # GLB for viewers (web, Blender)
    return _cmd_mesh(base)


EPILOG = """examples:
  reconstruct demo                                  the main job on the bundled sample
  reconstruct mesh sample_data/shell.json -o shell.stl --report out/report.json
  reconstruct info sample_data/masks
"""


def _input_options(p):
    p.add_argument("input", help="slice JSON, GeoJSON, a mask folder, a multi-page TIFF, .npy/.npz, or a DICOM RTSTRUCT")
    p.add_argument("--pixel-size", type=_positive(float), help="pixel size for polygon inputs (default: from the data)")
    p.add_argument("--z-spacing", type=_positive(float), help="section spacing for masks without a manifest")
    p.add_argument("--pixel-spacing", type=_positive(float), help="pixel size for masks without a manifest")
    p.add_argument("--label", type=int, help="pick one label of a label image")
    p.add_argument("--roi", help="pick one structure of an RTSTRUCT (list them with 'reconstruct info')")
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
    mesh.add_argument("-o", "--output", required=True, help="mesh file: .stl, .glb, .ply or .obj")
    mesh.add_argument("--scheme", default="chaikin", help="linear, chaikin (default) or bspline<m>, e.g. bspline3")
    mesh.add_argument("--levels", type=_levels, default=3, help="refinement levels (default 3)")
    mesh.add_argument("--z-step", type=_positive(float), help="mesh the refined object every DZ instead")
    mesh.add_argument("--smooth", choices=("taubin", "sinc"), help="smooth the mesh (volume kept within 1%%)")
    mesh.add_argument("--decimate", type=_positive(int), metavar="FACES", help="reduce to about this many faces")
    mesh.add_argument("--report", help="write a JSON report here")
    mesh.add_argument("--sections-out", help="write the refined sections as slice JSON here")
    mesh.add_argument("--force", action="store_true", help="overwrite existing output files")
    mesh.add_argument("--quiet", action="store_true", help="no progress on stderr")
    mesh.add_argument("--max-memory", type=_parse_memory, default=_parse_memory(DEFAULT_MAX_MEMORY),
                      help=f"refuse grids that would need more (default {DEFAULT_MAX_MEMORY})")
    mesh.set_defaults(run=_cmd_mesh)

    info = sub.add_parser(
        "info", help="describe what is in a slice file", formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Read slices and say what was read: sections, z, bounds, components and holes, ROIs or labels.",
        epilog="examples:\n  reconstruct info sample_data/shell.json\n  reconstruct info plan.dcm\n"
               "  reconstruct info sample_data/masks --json")
    _input_options(info)
    info.add_argument("--json", action="store_true", help="print JSON")
    info.set_defaults(run=_cmd_info)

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
        return args.run(args)
    except _Usage as exc:
        parser.error(str(exc))
    except (ReconstructError, OSError) as exc:
        print(f"reconstruct: error: {_one_line(exc)}", file=sys.stderr)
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
