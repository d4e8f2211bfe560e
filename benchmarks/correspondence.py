"""Parts that end, branch or do not overlap: the maximal section error over
the interior of each shape, and the bodies of the mesh, for every scheme
beside the signed-distance baseline, in one run.

    python benchmarks/correspondence.py [--pixel 0.005] [--levels 3] [--mesh]
    python benchmarks/correspondence.py --cost

``--cost`` times the refinement by the linked average against the plain
metric average of whole sections, on the shell and on a 101-section stack,
alternating, in one run: the ratio is the cost of the links.

The error is the Hausdorff distance between every refined section in the
shape's interior range and the true section there (inf: one side empty);
"far" is the largest one-sided distance from a component of a refined
section to the true section, the ghost test of docs/correspondence.md.
"""

import argparse
import time

import numpy as np

from reconstruct.analytic import shape
from reconstruct.average import directed_hausdorff, hausdorff, metric_average
from reconstruct.pipeline import refine
from reconstruct.section import Section

CASES = [("beside", 0.125), ("beside", 0.1), ("tube", 0.1), ("tube", 0.125), ("branch", 0.1), ("branch", 0.125),
         ("twoballs", 0.1), ("shell", 0.125)]
BODIES = {"beside": 2, "tube": 1, "branch": 1, "twoballs": 1, "shell": 1}


def errors(refined, sh, h):
    lo, hi = sh.interior(h)
    worst = far = 0.0
    for z, F in refined:
        if not lo <= z <= hi:
            continue
        T = Section.from_geometry(sh.section(float(z)), refined.grid)
        if (F is None or F.is_empty) != T.is_empty:
            return np.inf, np.inf
        if T.is_empty:
            continue
        worst = max(worst, float(hausdorff(F, T)))
        far = max(far, float(directed_hausdorff(F, T)))
    return worst, far


def cost(repeats=3):
    from reconstruct.average import linked_average, metric_average

    cases = [("shell h 0.125, pixel 0.005", shape("shell").stack(0.125, 0.005)),
             ("ball, 101 sections, pixel 0.01", shape("ball").stack(0.02, 0.01))]
    print(f"{'stack':<32} {'metric s':>9} {'linked s':>9} {'ratio':>6}")
    for label, stack in cases:
        best = {}
        for _ in range(repeats):
            for name, average in (("metric", metric_average), ("linked", linked_average)):
                t0 = time.perf_counter()
                stack.refine("chaikin", 3, average=average, jobs=1)
                best[name] = min(best.get(name, np.inf), time.perf_counter() - t0)
        print(f"{label:<32} {best['metric']:>9.2f} {best['linked']:>9.2f} {best['linked'] / best['metric']:>6.2f}")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--pixel", type=float, default=0.005)
    ap.add_argument("--levels", type=int, default=3)
    ap.add_argument("--schemes", default="chaikin,linear,sdf,chaikin-plain,linear-plain",
                    help="a name ending in -plain averages whole sections (no links)")
    ap.add_argument("--mesh", action="store_true", help="also mesh and count the bodies")
    ap.add_argument("--cost", action="store_true", help="time the links instead")
    args = ap.parse_args()
    if args.cost:
        return cost()
    print(f"pixel {args.pixel:g}, {args.levels} levels")
    print(f"{'shape':<9} {'h':>6} {'scheme':<14} {'max error':>10} {'far':>8} {'seconds':>8}" +
          (f" {'bodies':>7} {'truth':>6}" if args.mesh else ""))
    for name, h in CASES:
        sh = shape(name)
        stack = sh.stack(h, args.pixel)
        for scheme in args.schemes.split(","):
            t0 = time.perf_counter()
            plain = scheme.endswith("-plain")  # the metric average of whole sections, without links
            refined = refine(stack, scheme.removesuffix("-plain"), args.levels,
                             **({"average": metric_average} if plain else {}))
            seconds = time.perf_counter() - t0
            worst, far = errors(refined, sh, h)
            row = f"{name:<9} {h:>6g} {scheme:<14} {worst:>10.4g} {far:>8.4g} {seconds:>8.2f}"
            if args.mesh:
                from reconstruct.mesh import mesh_figures, mesh_stack

                bodies = sum(c.volume > 0 for c in mesh_figures(mesh_stack(refined)).per_component)
                row += f" {bodies:>7} {BODIES[name]:>6}"
            print(row, flush=True)


if __name__ == "__main__":
    main()
