"""Parts that move: the largest section error against the tilt of a
cylinder, the turn of an elliptic bar and the tilt of a Y-shaped vessel's
branches, for every scheme and ITK's morphological contour interpolation,
in one run.

    python benchmarks/tilt.py [--cases cylinder-1.2,bar-10,...] [--methods cubic,linear,sdf,itk]
        [--pixel 0.005] [--jobs N] [--json FILE]

The shapes, every section exact (shapely) and given as a mask at
``--pixel``:

- ``cylinder-S``: a circular cylinder of radius 0.25 whose axis moves S in
  x per unit z (tilted by atan S from the z axis), centred at z = 0.5, cut
  by 6 sections 0.2 apart from z = 0 to 1; its sections are ellipses of
  semi-axes 0.25 sqrt(1 + S^2) and 0.25 (``reconstruct.analytic.TiltedTube``
  at that radius and slope);
- ``bar-D``: a bar whose section, an ellipse of semi-axes 0.55 and 0.18
  about the z axis, turns D degrees from one section to the next (6
  sections 0.2 apart; the exact section at z is turned D z / 0.2 degrees);
- ``vessel-S``: a Y-shaped vessel, ``reconstruct.analytic.Branch`` with
  branches whose axes move S per unit z: a trunk of radius 0.08 up to
  z = 0.5 splits into two branches of radius 0.06, cut by 11 sections 0.1
  apart from z = 0 to 1.

Every method fills 7 sections between consecutive inputs (3 levels: steps
of 1/8 of the spacing): this project's schemes by ``reconstruct.pipeline.refine``
(no ends stage: nothing ends inside these runs), ITK's
MorphologicalContourInterpolator by ``compare_peers.itk_fill`` (skipped
with a message where it is not installed). A section's error is the
Hausdorff distance between the produced section and the exact one at its
z on the same grid, in pixels, at every step from the first input
section to the last. The first table gives the largest error of each case
and method over all steps; the second, per step t = k/8 of a gap, the
largest over the gaps, and the gap where the largest lies.
"""

import argparse
import json
import math
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, ".."))
sys.path.insert(0, HERE)

import numpy as np  # noqa: E402
import shapely.affinity  # noqa: E402
from shapely.geometry import Point  # noqa: E402

from reconstruct.analytic import Branch, TiltedTube  # noqa: E402

LEVELS = 3
METHODS = ("cubic", "linear", "sdf", "itk")
CASES = ("cylinder-0.3", "cylinder-0.6", "cylinder-0.9", "cylinder-1.2", "cylinder-2.0",
         "bar-5", "bar-10", "bar-20", "vessel-0.6", "vessel-1.0", "vessel-1.5")


class Cylinder(TiltedTube):
    """A circular cylinder of ``radius`` whose axis moves ``slope`` in x per
    unit z, through x = 0 at z = 0.5, for z in [0, 1]."""

    spacing = 0.2

    def __init__(self, slope, radius=0.25):
        self.slope, self.radius, self.start = float(slope), float(radius), -0.5 * float(slope)
        half = 0.5 * abs(self.slope) + self.radius * math.hypot(self.slope, 1.0)
        self.bounds = (-half, -self.radius, half, self.radius)
        self.name = f"cylinder-{slope:g}"


class TurningBar:
    """An elliptic section of semi-axes ``a`` and ``b`` about the z axis that
    turns ``degrees`` per ``spacing`` of z, for z in [0, 1]."""

    spacing = 0.2
    z_range = (0.0, 1.0)

    def __init__(self, degrees, a=0.55, b=0.18):
        self.degrees, self.a, self.b = float(degrees), float(a), float(b)
        self.bounds = (-self.a, -self.a, self.a, self.a)
        self.name = f"bar-{degrees:g}"

    def section(self, z):
        ellipse = shapely.affinity.scale(Point(0.0, 0.0).buffer(1.0, quad_segs=256), self.a, self.b, origin=(0, 0))
        return shapely.affinity.rotate(ellipse, self.degrees * z / self.spacing, origin=(0, 0))


class Vessel(Branch):
    """:class:`~reconstruct.analytic.Branch` with branches of ``slope``."""

    spacing = 0.1

    def __init__(self, slope):
        self.slope = float(slope)
        half = self.slope * (1.0 - self.fork) + self.branch * math.hypot(self.slope, 1.0)
        self.bounds = (-half, -self.trunk, half, self.trunk)
        self.name = f"vessel-{slope:g}"


def shape_of(case):
    kind, value = case.rsplit("-", 1)
    try:
        return {"cylinder": Cylinder, "bar": TurningBar, "vessel": Vessel}[kind](float(value))
    except (KeyError, ValueError):
        raise SystemExit(f"unknown case {case!r}: cylinder-S, bar-D or vessel-S") from None


def tilt_of(shape):
    """The case's tilt, as the table states it."""
    if isinstance(shape, TurningBar):
        return f"{shape.degrees:g}° a section"
    return f"{math.degrees(math.atan(shape.slope)):.1f}°"


def input_stack(shape, pixel):
    """The shape's sections every ``shape.spacing`` over [0, 1], as masks."""
    from reconstruct import Grid, Section, SliceStack

    n = int(round(1.0 / shape.spacing))
    z = np.linspace(0.0, 1.0, n + 1)
    grid = Grid.covering(shape.bounds, pixel)
    return SliceStack(z, [Section.from_geometry(shape.section(float(v)), grid) for v in z])


def errors(refined, shape, stack):
    """``(gaps, 2**LEVELS + 1)`` section errors in pixels: row i holds the
    steps t = k / 2**LEVELS from input section i to i + 1."""
    from reconstruct.average import hausdorff
    from reconstruct.section import Section

    k = 2 ** LEVELS
    z_in = np.asarray(stack.z)
    pixel = max(stack.grid.spacing)
    table = np.full((len(z_in) - 1, k + 1), np.nan)
    for z, F in refined:
        u = float(np.interp(z, z_in, np.arange(len(z_in))))
        i = min(int(u), len(z_in) - 2)
        step = int(round((u - i) * k))
        error = float(hausdorff(F, Section.from_geometry(shape.section(float(z)), stack.grid))) / pixel
        table[i, step] = error
        if step == k and i + 1 < len(table):  # an input section ends one gap and starts the next
            table[i + 1, 0] = error
        elif step == 0 and i > 0:
            table[i - 1, k] = error
    return table


def run(case, method, pixel, jobs):
    """One case and method: its errors (a dict)."""
    from reconstruct.pipeline import refine

    shape = shape_of(case)
    stack = input_stack(shape, pixel)
    t0 = time.perf_counter()
    if method == "itk":
        from compare_peers import itk_fill

        refined = itk_fill(stack, LEVELS)
    else:
        refined = refine(stack, method, LEVELS, jobs=jobs)
    seconds = time.perf_counter() - t0
    table = errors(refined, shape, stack)
    gap, step = np.unravel_index(np.nanargmax(table), table.shape)
    return {"case": case, "tilt": tilt_of(shape), "method": method, "max": float(np.nanmax(table)),
            "gap": int(gap), "step": int(step), "per_step": np.nanmax(table, axis=0).tolist(),
            "per_gap": np.nanmax(table, axis=1).tolist(), "table": table.tolist(), "seconds": seconds,
            "grid": list(stack.grid.shape), "sections": len(stack)}


def _have_itk():
    try:
        import itk

        return hasattr(itk, "MorphologicalContourInterpolator")
    except ImportError:
        return False


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", default=",".join(CASES))
    parser.add_argument("--methods", default=",".join(METHODS))
    parser.add_argument("--pixel", type=float, default=0.005)
    parser.add_argument("--jobs", type=int, default=None, help="worker processes for this project (default: all)")
    parser.add_argument("--json", help="also write the rows here")
    args = parser.parse_args(argv)
    methods = [m for m in args.methods.split(",") if m]
    if "itk" in methods and not _have_itk():
        print("ITK's MorphologicalContourInterpolator is not installed (pip install 'reconstruct[peers]'): "
              "skipping it", file=sys.stderr)
        methods.remove("itk")
    started = time.perf_counter()
    rows = []
    for case in args.cases.split(","):
        for method in methods:
            print(f"running {case} / {method} ...", file=sys.stderr, flush=True)
            rows.append(run(case, method, args.pixel, args.jobs))
    cases = list(dict.fromkeys(r["case"] for r in rows))
    by = {(r["case"], r["method"]): r for r in rows}
    print(f"pixel {args.pixel:g}; the largest section error in pixels, over every 1/8 step from the first "
          f"section to the last (at gap.step)\n")
    print("| case | tilt | grid | " + " | ".join(methods) + " |")
    print("|---|---|---|" + "---|" * len(methods))
    for case in cases:
        first = by[case, methods[0]]
        cells = [f"{by[case, m]['max']:.2f} ({by[case, m]['gap']}.{by[case, m]['step']})" for m in methods]
        print(f"| {case} | {first['tilt']} | {first['grid'][0]} x {first['grid'][1]} | " + " | ".join(cells) + " |")
    k = 2 ** LEVELS
    print("\nPer step t of a gap, the largest error over the gaps (pixels):\n")
    print("| case | method | " + " | ".join(f"{j}/{k}" for j in range(k + 1)) + " | s |")
    print("|---|---|" + "---|" * (k + 2))
    for r in rows:
        print(f"| {r['case']} | {r['method']} | " + " | ".join(f"{v:.2f}" for v in r["per_step"]) +
              f" | {r['seconds']:.2f} |")
    print(f"\n{time.perf_counter() - started:.0f} s in all")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=1)
    sys.stdout.flush()
    # ITK 5.4 with numpy 2.4 can abort in the interpreter's teardown
    # (malloc_consolidate), after the tables are printed: skip the teardown.
    os._exit(0)


if __name__ == "__main__":
    main()
