"""The command line's arguments: every command, its options and their help.

:mod:`reconstruct.cli` runs the commands; this module only declares and
parses what they take.
"""

import argparse
import math

from . import __version__
from .schemes import SCHEMES, schemes_help

DEFAULT_MAX_MEMORY = "4GiB"

_MEMORY_UNITS = {"": 1, "b": 1, "k": 2**10, "kb": 10**3, "kib": 2**10, "m": 2**20, "mb": 10**6, "mib": 2**20,
                 "g": 2**30, "gb": 10**9, "gib": 2**30, "t": 2**40, "tb": 10**12, "tib": 2**40}


def _parse_memory(text):
    s = str(text).strip().lower().replace(" ", "")
    num = s.rstrip("abgiktm")
    try:
        value = float(num) * _MEMORY_UNITS[s[len(num):]]
    except (ValueError, KeyError):
        raise argparse.ArgumentTypeError(f"not a memory size: {text!r} (e.g. 4GiB, 500MB)") from None
    if not (value > 0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"memory size must be a positive, finite size: {text!r}")
    return value


def _finite(kind, accept, what):
    """A parser of finite numbers of ``kind`` that ``accept`` takes, else a usage error saying ``what``."""
    def parse(text):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
        if not (accept(value) and math.isfinite(value)):
            raise argparse.ArgumentTypeError(f"{what}: {text!r}")
        return value
    return parse


def _positive(kind):
    return _finite(kind, lambda v: v > 0, "must be positive")


_non_negative = _finite(float, lambda v: v >= 0, "must be zero or positive")


def _list_of(parse, what):
    """A comma-separated list, none of its items empty, each parsed by ``parse``."""
    def parse_list(text):
        items = [v.strip() for v in str(text).split(",")]
        if not all(items):
            raise argparse.ArgumentTypeError(f"expected comma-separated {what}, got {text!r}")
        return [parse(v) for v in items]
    return parse_list


def _levels(text):
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if not 0 <= value <= 8:
        raise argparse.ArgumentTypeError(f"levels must be between 0 and 8, got {value}")
    return value


def _decimate(text):
    """``P%`` -> P/100, else a face count of at least 4."""
    text = str(text).strip()
    try:
        if text.endswith("%"):
            share = float(text[:-1]) / 100
            if math.isfinite(share) and 0 < share <= 1:
                return share
        else:
            faces = int(text)
            if faces >= 4:
                return faces
    except ValueError:
        pass
    raise argparse.ArgumentTypeError(f"expected a face count of at least 4 or a share such as 25%, got {text!r}")


def _suffix(*allowed, what="file"):
    def parse(text):
        known = allowed or __import__("reconstruct.export", fromlist=["MESH_FORMATS"]).MESH_FORMATS
        if not any(text.lower().endswith(s) for s in known):
            raise argparse.ArgumentTypeError(f"{what} {text!r}: use one of {', '.join(known)}")
        return text
    return parse


SCHEMES_HELP = schemes_help()
INPUT_HELP = ("slice JSON, GeoJSON, a mask folder, a multi-page TIFF, .npy/.npz, a DICOM RTSTRUCT, a Reconstruct "
              "series (its folder or .ser file) or a PyReconstruct .jser")
SHAPES = "shell, ball, torus, twoballs, beside, tube, branch, hollow or ellipsoid"

EPILOG = """examples:
  reconstruct demo                                  the main job on the bundled sample
  reconstruct mesh sample_data/shell.json -o shell.stl --report report.json
  reconstruct info sample_data/masks
  reconstruct sample twoballs -o twoballs.json && reconstruct compare twoballs.json
  reconstruct mesh plan.dcm -o plan.glb             every structure of an RTSTRUCT, one node each
  reconstruct mesh series/ -o cells.glb             every traced object of a Reconstruct series, one node each
  reconstruct convergence ball --spacings 0.5,0.25,0.125
"""

#: Each command: its help, description, examples, function, and option groups.
COMMANDS = {
    "mesh": ("reconstruct a mesh from slices",
             "Refine a stack of sections by metric-average subdivision and write a watertight mesh.",
             ["mesh sample_data/shell.json -o shell.stl",
              "mesh sample_data/masks -o vessel.glb --scheme linear --report vessel.json",
              "mesh plan.dcm --roi PTV -o ptv.stl --pixel-size 0.5 --smooth taubin",
              "mesh labels.npz --pixel-spacing 0.1 --z-spacing 0.5 -o organs.glb",
              "mesh series/ --structure d001 --structure d002 -o dendrites.stl"]),
    "interpolate": ("interpolated contours back into an RTSTRUCT",
                    "Reconstruct every ROI of an RTSTRUCT and write a new structure set that keeps every contour "
                    "and adds the refined sections as contours on each slice between an ROI's first and last "
                    "contour where it has none: the slices of the CT series in --ct, else every --slice-spacing "
                    "(by default the contours' common spacing). Holes are inner contours (docs/slice-json.md).",
                    ["interpolate plan.dcm -o plan-interpolated.dcm",
                     "interpolate plan.dcm --ct CT/ --roi Heart -o heart.dcm"]),
    "info": ("describe what is in a slice file",
             "Read slices and say what was read: sections, z, bounds, components and holes, ROIs, traced objects "
             "or labels.",
             ["info sample_data/shell.json", "info plan.dcm", "info series/", "info sample_data/masks --json"]),
    "sample": ("write an analytic shape's sections as slice JSON",
               "Write the exact sections of an analytic shape, with the shape recorded in the file's metadata "
               f"so that reports compare against the truth. Shapes: {SHAPES}.",
               ["sample shell -o shell.json --spacing 0.125", "sample twoballs -o twoballs.json --spacing 0.1"]),
    "convergence": ("errors against the truth as the slice spacing halves",
                    "Reconstruct an analytic shape at each slice spacing, print the errors (Hausdorff distance "
                    "between refined and true sections over the shape's interior) with the observed order, and "
                    "write a log-log plot.",
                    ["convergence ball --spacings 0.5,0.25,0.125 --scheme chaikin",
                     "convergence shell --spacings 0.25,0.125,0.0625 -o shell-convergence.png"]),
    "compare": ("several schemes on one input, in one report",
                "Reconstruct one input with several schemes and write one report with the errors "
                "(leave-one-out, and against the truth where known) and times of each, side by side.",
                ["compare shell.json --schemes cubic,linear,sdf --report compare.json"]),
    "shape2d": ("a 2D shape from its 1D sections (Dyn, Levin and Muzaffar)",
                "Interpolate a 2D shape from parallel 1D sections (finite unions of intervals), locating the "
                "points where holes open and close, and draw it (.svg, .png) or export its polygons (.json). "
                "Input JSON: {\"x\": [...], \"sections\": [[[a, b], ...], ...]}, optionally \"method\", "
                "\"domain\" and \"truth\" (docs/interpolation.md).",
                ["shape2d sample_data/c4-hole.json -o c4-hole.svg",
                 "shape2d sample_data/elliptic-hole.json -o hole.json --method holder"]),
    "demo": ("run the main job on the bundled sample",
             "Reconstruct the survey's shell from sample_data/shell.json and write the mesh (STL and GLB) "
             "and the report.", ["demo", "demo -o /tmp/shell"]),
}


def _input_options(p):
    p.add_argument("input", help=INPUT_HELP)
    p.add_argument("--pixel-size", type=_positive(float), help="pixel size for polygon inputs (default: from the data)")
    p.add_argument("--z-spacing", type=_positive(float), help="section spacing for masks without a manifest")
    p.add_argument("--pixel-spacing", type=_positive(float), help="pixel size for masks without a manifest")
    p.add_argument("--label", type=int, help="pick one label of a label image")
    p.add_argument("--structure", "--roi", action="append", metavar="NAME", dest="roi",
                   help="one structure: an ROI of an RTSTRUCT or a traced object of a series; give it again for "
                        "more (default: every ROI with closed planar contours in two planes or more, every object "
                        "with closed traces on two sections or more; list them with 'reconstruct info')")
    p.add_argument("--repair", action="store_true", help="repair self-intersecting rings with shapely's make_valid")


def _job_options(p, *, scheme):
    """Workers, scheme, levels, memory: what every reconstructing command takes."""
    where = p.add_mutually_exclusive_group()
    where.add_argument("--jobs", type=_positive(int), help="local worker processes (default: one per core)")
    where.add_argument("--scheduler", metavar="ADDRESS",
                       help="run the averages and the mesh slabs on this Dask cluster (tcp://host:8786) instead")
    if scheme:
        p.add_argument("--scheme", default="cubic", help=f"the refinement scheme: {SCHEMES_HELP}")
    else:
        p.add_argument("--schemes", default="cubic,chaikin,linear,sdf", type=_list_of(str, "scheme names"),
                       help="comma-separated schemes, each one of: " + ", ".join(SCHEMES)
                            + " (default cubic,chaikin,linear,sdf; 'reconstruct mesh --help' says what each is)")
    p.add_argument("--levels", type=_levels,
                   help="refinement levels: each doubles the sections between two inputs (0 to 8; default: the "
                        "data's, which bring the refined spacing down to one to two pixels, at most 3)")
    p.add_argument("--link-distance", type=_non_negative, metavar="RADII",
                   help="a part that overlaps nothing in the next section continues in the nearest part there when "
                        "the gap is at most this many of its equivalent radii; else it ends between them (default 1.5; "
                        "0: only overlapping parts continue; docs/correspondence.md)")
    p.add_argument("--ends", choices=("close", "half", "flat"), default="close",
                   help="where each run of sections ends: every part closes at a tip estimated from its sections' "
                        "areas (close, the default), the end sections go on for half the spacing (half, the planning "
                        "systems' convention) or end flat at the section (flat); docs/ends.md")
    p.add_argument("--truth", help="compare with this analytic shape (default: the file's metadata)")
    p.add_argument("--max-memory", type=_parse_memory, default=_parse_memory(DEFAULT_MAX_MEMORY),
                   help=f"memory the job may use, its processes together (the program's own, about 250 MB, "
                        f"included; default {DEFAULT_MAX_MEMORY}): a default pixel size is coarsened until a "
                        "structure fits, a pixel size you set that does not fit is refused, and structures run side "
                        "by side only while they fit together")


def _output_options(p, what, quiet=True):
    p.add_argument("--force", action="store_true", help=f"overwrite {what}")
    if quiet:
        p.add_argument("--quiet", action="store_true", help="no progress on stderr")


def build_parser():
    parser = argparse.ArgumentParser(
        prog="reconstruct",
        description="Watertight 3D meshes from stacks of parallel cross-sections, by metric-average subdivision.",
        epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"reconstruct {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    cmd = {}
    for name, (short, description, examples) in COMMANDS.items():
        cmd[name] = sub.add_parser(name, help=short, description=description,
                                   formatter_class=argparse.RawDescriptionHelpFormatter,
                                   epilog="examples:\n" + "\n".join(f"  reconstruct {e}" for e in examples))

    mesh = cmd["mesh"]
    _input_options(mesh)
    _job_options(mesh, scheme=True)
    mesh.add_argument("-o", "--output", required=True, type=_suffix(what="mesh file"),
                      help="mesh file: .stl, .glb, .ply or .obj")
    mesh.add_argument("--z-step", type=_positive(float), help="mesh the refined object every DZ instead")
    mesh.add_argument("--smooth", choices=("taubin", "sinc"), help="smooth the mesh (volume kept within 1%%)")
    mesh.add_argument("--decimate", type=_decimate, metavar="FACES|P%",
                      help="reduce the mesh by quadric decimation to about FACES faces, or to P%% of its faces "
                           "(50%%: within 0.09 pixel of the full mesh on the plan's structures; docs/meshing.md)")
    mesh.add_argument("--report", type=_suffix(".json"),
                      help="write the error report here (JSON; report.html beside it)")
    mesh.add_argument("--sections-out", type=_suffix(".json"), help="write the refined sections as slice JSON here")
    mesh.add_argument("--labels-out", type=_suffix(".nii.gz", ".nii", what="label volume"),
                      help="write the refined sections as a NIfTI label volume here (a file per structure, "
                           "NAME-STRUCTURE.nii.gz), for 3D Slicer, ITK-SNAP and pyradiomics")
    _output_options(mesh, "existing output files")

    interp = cmd["interpolate"]
    _input_options(interp)
    _job_options(interp, scheme=True)
    interp.add_argument("-o", "--output", required=True, type=_suffix(".dcm", what="structure set"),
                        help="the new RTSTRUCT (.dcm)")
    where = interp.add_mutually_exclusive_group()
    where.add_argument("--ct", metavar="FOLDER",
                       help="the CT series' folder: its slices, and the image each new contour references")
    where.add_argument("--slice-spacing", type=_positive(float), metavar="MM",
                       help="the plan's slice spacing (default: the contours' common spacing)")
    _output_options(interp, "an existing file")

    _input_options(cmd["info"])
    cmd["info"].add_argument("--json", action="store_true", help="print JSON")
    cmd["info"].add_argument("--max-memory", type=_parse_memory, default=_parse_memory(DEFAULT_MAX_MEMORY),
                             help=f"memory for the sections read (default {DEFAULT_MAX_MEMORY}): a default pixel "
                                  "size is coarsened until they fit, a pixel size you set or an image that does "
                                  "not fit is refused")

    sample = cmd["sample"]
    sample.add_argument("name", help=SHAPES)
    sample.add_argument("-o", "--output", required=True, help="slice JSON file")
    sample.add_argument("--spacing", type=_positive(float),
                        help="slice spacing; it must divide the shape's z range into at most 10000 sections "
                             "(default: 0.125; 0.0625 for the torus; 0.1 for twoballs, tube and branch)")
    sample.add_argument("--pixel-size", type=_positive(float), default=0.005,
                        help="the pixel size the sections are meant for (polygons are kept 20 times finer)")
    _output_options(sample, "an existing file", quiet=False)

    conv = cmd["convergence"]
    conv.add_argument("name", help=SHAPES)
    conv.add_argument("--spacings", default="0.5,0.25,0.125", type=_list_of(_positive(float), "slice spacings"),
                      help="comma-separated slice spacings")
    conv.add_argument("--scheme", default="cubic", help=f"the refinement scheme: {SCHEMES_HELP}")
    conv.add_argument("--levels", type=_levels, default=3,
                      help="refinement levels: each doubles the sections between two inputs (0 to 8, default 3)")
    conv.add_argument("--pixel-size", type=_positive(float), default=0.005,
                      help="the pixel size the exact sections are rasterised at (default 0.005)")
    conv.add_argument("--max-memory", type=_parse_memory, default=_parse_memory(DEFAULT_MAX_MEMORY),
                      help=f"memory for the stack refined at each spacing (default {DEFAULT_MAX_MEMORY}): a spacing "
                           "whose stack does not fit is refused")
    conv.add_argument("-o", "--output", default="convergence.png", help="the plot (default convergence.png)")
    _output_options(conv, "an existing plot")

    compare = cmd["compare"]
    _input_options(compare)
    _job_options(compare, scheme=False)
    compare.add_argument("--report", type=_suffix(".json"),
                         help="JSON; the HTML page goes beside it (default NAME-compare.json, NAME the "
                              "input's file or folder name without its suffix)")
    _output_options(compare, "existing report files")

    shape = cmd["shape2d"]
    shape.add_argument("input", help="1D sections as JSON")
    shape.add_argument("-o", "--output", required=True, type=_suffix(".svg", ".png", ".json", what="output"),
                       help=".svg or .png (a picture) or .json (polygons)")
    shape.add_argument("--method", choices=("spline", "metric-polynomial", "holder"),
                       help="overrides the file's method (default spline)")
    _output_options(shape, "an existing file", quiet=False)

    cmd["demo"].add_argument("-o", "--output", default="demo-output", help="folder (default ./demo-output)")
    cmd["demo"].add_argument("--quiet", action="store_true", help="no progress on stderr")
    return parser
