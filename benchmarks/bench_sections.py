"""One 2D metric average against one Euclidean feature transform, in one run.

Usage: python3 benchmarks/bench_sections.py [--size 1024] [--repeats 9]
                                            [--properties 1000]

The target (issue 21): one metric average on an N x N grid costs at most
one ``scipy.ndimage.distance_transform_edt(..., return_indices=True)`` on
the same grid (issue 3 asked 3x, issue 8 2.5x). The last column is the
compiled feature transform the averages use, on the first operand. The operands are the shell's two
half-annuli and two annuli filling the grid. ``--properties K`` also
measures, over K random pairs of smooth non-convex polygons with holes,
how often the metric property misses 2 pixels and how many artifact
pinholes appear (the same checks as tests/test_average2d.py, on more cases).
"""

import argparse
import os
import sys

import numpy as np
from scipy import ndimage as ndi

ROOT = os.path.join(os.path.dirname(__file__), "..")
sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.join(ROOT, "tests"))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from _shapes import annulus, disk, half_annulus  # noqa: E402
from _timing import best_of_each  # noqa: E402

from reconstruct import Grid, Section, metric_average  # noqa: E402
from reconstruct._distance import feature_transform  # noqa: E402


def cases():
    """The pairs, by name: shapely geometries inside the square [-1, 1]²."""
    from shapely.geometry import box
    from shapely.ops import unary_union

    return {
        "annuli (0.3, 0.85) and (0.45, 0.95)": (annulus(0.3, 0.85), annulus(0.45, 0.95)),
        "shell half-annuli x = 0.25 and 0.375": (
            half_annulus(np.sqrt(1 - 0.25**2) * 0.85, np.sqrt(1.2 - 0.25**2) * 0.85),
            half_annulus(np.sqrt(1 - 0.375**2) * 0.85, np.sqrt(1.2 - 0.375**2) * 0.85),
        ),
        "disc with an off-centre hole; disc and a separate rectangle": (
            disk(0.8).difference(disk(0.3, (0.25, 0.15))),
            unary_union([disk(0.5, (-0.35, 0.0)), box(0.35, -0.7, 0.75, 0.7)]),
        ),
        "disc with two holes; disc with one": (
            disk(0.85).difference(disk(0.2, (-0.4, 0.1))).difference(disk(0.25, (0.35, -0.2))),
            disk(0.8, (0.05, 0.0)).difference(disk(0.35, (0.1, 0.3))),
        ),
        "two discs; three discs": (
            unary_union([disk(0.4, (-0.5, 0.0)), disk(0.4, (0.5, 0.0))]),
            unary_union([disk(0.3, (-0.55, -0.4)), disk(0.3, (0.55, -0.4)), disk(0.3, (0.0, 0.55))]),
        ),
        "thin ring (0.78, 0.8) and a thin bar; disc": (
            unary_union([annulus(0.78, 0.8), box(-0.6, -0.01, 0.6, 0.01)]),
            disk(0.6),
        ),
        "disc inside an annulus's hole; disc": (
            unary_union([annulus(0.55, 0.9), disk(0.3)]),
            disk(0.7, (0.1, 0.0)),
        ),
        "a few pixels; big disc": (box(0.3, 0.2, 0.305, 0.205), disk(0.9)),
    }


def speed(n, repeats):
    h = 2.0 / n
    grid = Grid((n, n), (h, h), (-1 + h / 2, -1 + h / 2))
    print(f"| {n} x {n} grid | metric average s | EDT with indices s | ratio | the averages' transform s |")
    print("|---|---|---|---|---|")
    for name, (ga, gb) in cases().items():
        A, B = Section.from_geometry(ga, grid), Section.from_geometry(gb, grid)
        edt, avg, own = best_of_each([lambda A=A: ndi.distance_transform_edt(~A.mask, return_indices=True),
                                      lambda A=A, B=B: metric_average(A, B, 0.5),
                                      lambda A=A: feature_transform(A.mask, grid.spacing)], repeats)
        print(f"| {name} | {avg:.3f} | {edt:.3f} | {avg / edt:.2f} | {own:.3f} |", flush=True)


def properties(count):
    from test_average2d import WEIGHTS, H, hausdorff, pinholes, random_blob_with_holes, sec

    deviations, artifacts = [], 0
    for seed in range(count):
        rng = np.random.default_rng(seed)
        ga, gb = random_blob_with_holes(rng), random_blob_with_holes(rng)
        A, B = sec(ga), sec(gb)
        d = hausdorff(A, B)
        C = {t: metric_average(A, B, t) for t in WEIGHTS}
        deviations += [abs(hausdorff(C[t], C[s]) - abs(t - s) * d) / H
                       for t, s in ((0.25, 0.5), (0.25, 0.75), (0.5, 0.75))]
        artifacts += sum(len(pinholes(C[t], ga, gb, t)) for t in WEIGHTS)
    dev = np.array(deviations)
    print()
    print(f"random pairs: {count}, averages: {3 * count}, comparisons: {dev.size}")
    print(f"metric property |haus(C_t, C_s) - |t-s| haus(A, B)|: max {dev.max():.2f} px, "
          f"99th percentile {np.percentile(dev, 99):.2f} px, over 2 px: {(dev > 2).sum()}")
    print(f"artifact pinholes (holes under 4 px that a 4x finer average covers): {artifacts}")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=1024)
    parser.add_argument("--repeats", type=int, default=9)
    parser.add_argument("--properties", type=int, default=0)
    args = parser.parse_args(argv)
    speed(args.size, args.repeats)
    if args.properties:
        properties(args.properties)


if __name__ == "__main__":
    main()
