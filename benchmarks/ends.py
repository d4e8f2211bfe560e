"""What the end models add: balls and ellipsoids cut by a few sections at
random offsets, reconstructed with the defaults, under every end model.

    python benchmarks/ends.py [--counts 2 3 4 6 10] [--seeds 4] [--pixel-cells 400] [--scheme chaikin]
    python benchmarks/ends.py --hollow [--pixel 0.005]
    python benchmarks/ends.py --inside [--pixel 0.005]
    python benchmarks/ends.py --surface [--pixel 0.005]

For every shape and count N the spacing is the shape's z extent over N and
the first section lies a uniform random fraction of a spacing above the
bottom, so the N sections are the whole input (as an RT structure's
contours are). The pixel is the CLI's default, 1/400 of the larger extent.
"ends" is the error of what a model adds beyond the flat caps against the
true volume beyond the first and last section, and "total" the error of
the mesh's volume, both in % of the true volume: the mean of the absolute
values over the seeds and, in brackets, the worst. ``--scheme`` picks the
scheme (the CLI's default unless told).

``--hollow``: the hollow ball (cavity 0.5) cut every 0.125 with the
cavity's poles midway between two sections; the maximal section error over
|z| <= 0.8, every refined section, for each scheme with flat and closed ends.

``--inside``: parts that end inside a run (docs/correspondence.md's
shapes, at the spacings of its table), reconstructed with flat and closed
ends: the maximal section error over the interior, "far" (the ghost test)
and the bodies of the mesh, as ``benchmarks/correspondence.py`` measures
them but through ``reconstruct``, which applies the end model.

``--surface``: the two-sided mesh-to-surface Hausdorff distance over the
whole object (ends included) and over its interior, for the ball and the
ellipsoids cut by 6 sections at offset 0.3 of a spacing, flat and closed ends.
"""

import argparse

import numpy as np

from reconstruct import reconstruct
from reconstruct.analytic import Ellipsoid
from reconstruct.ends import ENDS
from reconstruct.read import default_pixel_size

COUNTS = [2, 3, 4, 6, 10]
SHAPES = [("ball", (1.0, 1.0, 1.0)), ("ellipsoid 1:0.6:0.8", (1.0, 0.6, 0.8)),
          ("ellipsoid 0.7:0.7:1.4", (0.7, 0.7, 1.4)), ("ellipsoid 1:1:0.5", (1.0, 1.0, 0.5))]


def case(axes, n, u, cells):
    """The shape, its stack of n sections at offset u (a fraction of the spacing), and the truth."""
    shape = Ellipsoid(axes)
    c = axes[2]
    h = 2.0 * c / n
    z = -c + (u + np.arange(n)) * h
    pixel = default_pixel_size(shape.bounds, cells)
    stack = shape.stack_at(z, pixel)
    total = shape.volume_between(-c, c)
    between = shape.volume_between(z[0], z[-1])
    return stack, total, total - between


def hollow(pixel):
    from reconstruct.analytic import shape
    from reconstruct.average import hausdorff
    from reconstruct.section import Section

    truth = shape("hollow")
    stack = truth.stack_at(-1 + 0.0625 + np.arange(16) * 0.125, pixel)
    print(f"{'scheme':<10} {'flat':>8} {'close':>8}")
    for scheme in ("cubic", "chaikin", "linear", "sdf"):
        cells = []
        for ends in ("flat", "close"):
            result = reconstruct(stack, scheme=scheme, ends=ends)
            cells.append(max(float(hausdorff(F, Section.from_geometry(truth.section(z), stack.grid)))
                             for z, F in result.stack if -0.8 <= z <= 0.8 and not F.is_empty))
        print(f"{scheme:<10} {cells[0]:8.4f} {cells[1]:8.4f}", flush=True)


def inside(pixel):
    from correspondence import errors  # benchmarks/ is on the path when run as a script

    from reconstruct.analytic import shape

    print(f"{'shape':<9} {'h':>6} {'scheme':<8} " + " ".join(f"{e + ' max':>10} {e + ' far':>10} {'bodies':>6}"
                                                         for e in ("flat", "close")))
    for name, h in (("beside", 0.125), ("beside", 0.1), ("tube", 0.125), ("branch", 0.125), ("twoballs", 0.1),
                    ("shell", 0.125)):
        truth = shape(name)
        stack = truth.stack(h, pixel)
        for scheme in ("cubic", "chaikin", "linear", "sdf"):
            cells = []
            for ends in ("flat", "close"):
                result = reconstruct(stack, scheme=scheme, ends=ends)
                worst, far = errors(result.stack, truth, h)
                cells.append(f"{worst:10.4f} {far:10.4f} {result.report.mesh.components:>6}")
            print(f"{name:<9} {h:>6} {scheme:<8} " + " ".join(cells), flush=True)


def surface(pixel):
    from reconstruct.evaluate import mesh_to_truth

    print(f"{'shape':<24} {'flat whole':>11} {'close whole':>12} {'flat inside':>12} {'close inside':>13}")
    for label, axes in SHAPES:
        truth = Ellipsoid(axes)
        c = axes[2]
        h = 2 * c / 6
        stack = truth.stack_at(-c + (0.3 + np.arange(6)) * h, pixel)
        figures = {e: mesh_to_truth(reconstruct(stack, ends=e).mesh, truth, h) for e in ("flat", "close")}
        print(f"{label:<24} {figures['flat'].whole.hausdorff:11.4f} {figures['close'].whole.hausdorff:12.4f} "
              f"{figures['flat'].interior.hausdorff:12.4f} {figures['close'].interior.hausdorff:13.4f}", flush=True)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--counts", type=int, nargs="+", default=COUNTS)
    parser.add_argument("--seeds", type=int, default=4)
    parser.add_argument("--pixel-cells", type=int, default=400)
    parser.add_argument("--shapes", type=int, nargs="+", help="rows of SHAPES to run (0-based; default all)")
    parser.add_argument("--hollow", action="store_true")
    parser.add_argument("--inside", action="store_true")
    parser.add_argument("--surface", action="store_true")
    parser.add_argument("--pixel", type=float, default=0.005)
    parser.add_argument("--scheme", default="cubic")
    args = parser.parse_args()
    if args.hollow:
        return hollow(args.pixel)
    if args.inside:
        return inside(args.pixel)
    if args.surface:
        return surface(args.pixel)
    rng = np.random.default_rng(0)
    print(f"{'shape':<24} {'N':>3}  " + "  ".join(f"{m + ' ends':>16} {m + ' total':>16}" for m in ENDS))
    for k, (label, axes) in enumerate(SHAPES):
        # the same offsets whatever is run: one draw per shape and default count, in order
        draws = {n: rng.uniform(0.0, 1.0, args.seeds) for n in COUNTS}
        if args.shapes is not None and k not in args.shapes:
            continue
        for n in args.counts:
            offsets = draws[n] if n in draws else rng.uniform(0.0, 1.0, args.seeds)
            rows = {m: ([], []) for m in ENDS}
            for u in offsets:
                stack, total, beyond = case(axes, n, u, args.pixel_cells)
                volumes = {m: reconstruct(stack, scheme=args.scheme, ends=m).mesh.volume for m in ENDS}
                for m in ENDS:
                    rows[m][0].append(100.0 * (volumes[m] - volumes["flat"] - beyond) / total)
                    rows[m][1].append(100.0 * (volumes[m] - total) / total)
            cells = []
            for m in ENDS:
                for values in rows[m]:
                    a = np.abs(values)
                    cells.append(f"{a.mean():7.2f} ({a.max():5.2f})")
            print(f"{label:<24} {n:>3}  " + "  ".join(f"{c:>16}" for c in cells), flush=True)


if __name__ == "__main__":
    main()
