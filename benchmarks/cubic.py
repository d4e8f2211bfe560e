"""The cubic scheme beside the linear one: order, smoothness and cost.

    python benchmarks/cubic.py --order [--pixel 0.002]
    python benchmarks/cubic.py --smooth [--pixel 0.002]
    python benchmarks/cubic.py --cost [--repeats 3]

``--order``: the maximal section error over the interior (ball |z| <= 0.8,
shell [0.125, 0.8125]; and the ball over |z| <= 0.4 at spacings 0.4, 0.2
and 0.1 and at 0.2, 0.1 and 0.05, clear of the end gaps at every spacing) at three spacings, and
the order fitted to them. A
section's error is measured on its sub-pixel boundary (each boundary
pixel's centre moved out by its depth, exact for the polygons a section is
made from): the largest distance from those points to the true boundary,
and from the true boundary to them less 0.75 of a pixel (their spacing),
so that a pixel error does not hide an error of a hundredth of a pixel.
For the shell, "arcs" leaves out the boundary within 0.05 of the cut at
y = 0, where both schemes round its corners by about a pixel.

``--smooth``: the crease at every interior input section of the ball cut
every 0.25 (levels 3): the angle between the surface's normals just below
and just above, from the one-sided slopes of the refined sections'
equivalent radius sqrt(area / pi) (second-order one-sided differences over
three refined sections, so that the surface's own curvature does not count).

``--cost``: refine time of the cubic scheme and of Chaikin's over the linear one's, on the
shell (spacing 0.125, pixel 0.005, levels 3) and on a 101-section stack (the
ball every 0.02 at pixel 0.005, levels 2), interleaved, medians.
"""

import argparse
import math
import statistics
import time

import numpy as np
import shapely
from scipy.spatial import cKDTree

from reconstruct import analytic
from reconstruct.pipeline import refine
from reconstruct.section import boundary_points


def section_error(section, truth, keep=None):
    """The sub-pixel error of a section against the true geometry (see the
    module notes); ``keep(points)`` selects the boundary that counts."""
    points, _, _ = boundary_points(section)
    samples = shapely.get_coordinates(shapely.segmentize(truth.boundary, 0.2 * max(section.grid.spacing)))
    tree = cKDTree(points)
    if keep is not None:
        points, samples = points[keep(points)], samples[keep(samples)]
    out = float(shapely.distance(shapely.points(points), truth.boundary).max())
    missed = float(tree.query(samples)[0].max()) - 0.75 * max(section.grid.spacing)
    return max(out, missed)


def interior_error(shape, refined, keep=None, interior=None):
    lo, hi = interior or shape.interior(None)
    return max(section_error(F, shape.section(z), keep) for z, F in refined
               if lo - 1e-9 <= z <= hi + 1e-9 and not F.is_empty)


def order(pixel):
    arcs = lambda p: p[:, 1] < -0.05  # noqa: E731
    # The ball's last rows keep to |z| <= 0.4: at every spacing its gaps
    # then take both tangents from chains through interior sections, none
    # from an end section's closing. At 0.4 those chains reach z = ±0.8,
    # where the third derivative of the radius is 17 times that at ±0.4.
    cases = [("ball", [0.2, 0.1, 0.05], None, "all", None),
             ("shell", [0.125, 0.0625, 0.03125], None, "all", None),
             ("shell", [0.125, 0.0625, 0.03125], arcs, "arcs", None),
             ("ball", [0.4, 0.2, 0.1], None, "z<.4", (-0.4, 0.4)),
             ("ball", [0.2, 0.1, 0.05], None, "z<.4", (-0.4, 0.4))]
    print(f"pixel {pixel}; errors in pixels, fitted order of the max over the spacings")
    print(f"{'shape':<6} {'part':<5} {'scheme':<7} " + " ".join(f"{'h=' + str(h):>11}" for h in cases[1][1])
          + f" {'order':>6}")
    for name, spacings, keep, part, interior in cases:
        shape = analytic.shape(name)
        grid = shape.grid(pixel)
        for scheme in ("linear", "cubic"):
            errors = [interior_error(shape, refine(shape.stack(h, grid=grid), scheme, 2), keep, interior)
                      for h in spacings]
            fit = np.polyfit(np.log(spacings), np.log(errors), 1)[0]
            print(f"{name:<6} {part:<5} {scheme:<7} " + " ".join(f"{e / pixel:11.3f}" for e in errors)
                  + f" {fit:6.2f}", flush=True)
        print(f"{name:<6} {part:<5} {'h':<7} " + " ".join(f"{h:>11}" for h in spacings))


def smooth(pixel):
    shape = analytic.shape("ball")
    z_in = np.arange(-0.875, 0.876, 0.25)
    stack = shape.stack_at(z_in, grid=shape.grid(pixel))
    print(f"ball cut every 0.25 from -0.875, levels 3, pixel {pixel}: crease angle at the interior sections, degrees")
    print(f"{'scheme':<8} {'max':>7} {'mean':>7}")
    for scheme in ("linear", "cubic", "chaikin", "sdf"):
        refined = refine(stack, scheme, 3)
        z = np.asarray(refined.z)
        r = np.array([math.sqrt(S.area() / math.pi) for S in refined.sections])
        angles = []
        for z0 in z_in[1:-1]:
            k = int(np.argmin(np.abs(z - z0)))
            d = z[k + 1] - z[k]
            below = (3 * r[k] - 4 * r[k - 1] + r[k - 2]) / (2 * d)
            above = (-3 * r[k] + 4 * r[k + 1] - r[k + 2]) / (2 * d)
            angles.append(abs(math.degrees(math.atan(above) - math.atan(below))))
        print(f"{scheme:<8} {max(angles):7.2f} {np.mean(angles):7.2f}", flush=True)


def cost(repeats):
    shell = analytic.shape("shell")
    ball = analytic.shape("ball")
    cases = [("shell, 9 sections, levels 3", shell.stack(0.125, 0.005), 3),
             ("ball, 101 sections, levels 2", ball.stack(0.02, 0.005), 2)]
    schemes = ("linear", "cubic", "chaikin")
    print(f"{'stack':<30} " + " ".join(f"{s + ' s':>9}" for s in schemes) + f" {'cubic/linear':>13} "
          f"{'chaikin/linear':>15}")
    for label, stack, levels in cases:
        times = {s: [] for s in schemes}
        for _ in range(repeats):
            for scheme in times:
                t0 = time.perf_counter()
                refine(stack, scheme, levels)
                times[scheme].append(time.perf_counter() - t0)
        m = {s: statistics.median(t) for s, t in times.items()}
        print(f"{label:<30} " + " ".join(f"{m[s]:9.2f}" for s in schemes) +
              f" {m['cubic'] / m['linear']:13.2f} {m['chaikin'] / m['linear']:15.2f}", flush=True)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--order", action="store_true")
    parser.add_argument("--smooth", action="store_true")
    parser.add_argument("--cost", action="store_true")
    parser.add_argument("--pixel", type=float, default=0.002)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    if args.order:
        order(args.pixel)
    if args.smooth:
        smooth(args.pixel)
    if args.cost:
        cost(args.repeats)


if __name__ == "__main__":
    main()
