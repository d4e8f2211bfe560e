"""This project against the tools users would otherwise pick, in one run.

Usage: python3 benchmarks/compare_peers.py [--cases shell-0.005,...]
                                           [--methods chaikin,cubic,...] [--jobs N]
                                           [--plot PNG] [--json FILE]

On the same inputs and the same grid, every method runs in a fresh
process, with ``NUMPY_MADVISE_HUGEPAGE=0`` unless it is set, as the command
runs: this project's schemes (by default Chaikin and linear; ``cubic``
too on request; refine, mesh, write the STL), signed-distance
interpolation (``--scheme sdf``, the same meshing),
and ITK's MorphologicalContourInterpolator (``pip install
'reconstruct[peers]'``; skipped with a message when it is missing) filling
the same number of layers between the inputs. ITK's time is the
interpolation alone (no mesh), which favours it. Errors are the Hausdorff
distances between every produced section and the exact one at its z, over
the shape's interior range (infinite where a method leaves a layer empty
that is not: the last column counts those). Prints a Markdown table and
writes a plot.
"""

import argparse
import json
import os
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.join(HERE, "..")
sys.path.insert(0, ROOT)
sys.path.insert(0, HERE)

from _timing import machine, measured, timing_done, timing_starts  # noqa: E402

#: name: (shape, slice spacing, pixel size or grid pixels, levels)
CASES = {
    "shell-0.005": ("shell", 0.125, 0.005, 3),
    "shell-0.0025": ("shell", 0.125, 0.0025, 3),
    "twoballs-0.005": ("twoballs", 0.1, 0.005, 3),
    "beside-0.005": ("beside", 0.125, 0.005, 3),
    "tube-0.005": ("tube", 0.125, 0.005, 3),
    "branch-0.005": ("branch", 0.125, 0.005, 3),
    "torus-1024": ("torus", 0.005, 1024, 1),
}
METHODS = ("chaikin", "linear", "sdf", "itk")


def build(case):
    import numpy as np

    from reconstruct import Grid, analytic

    name, spacing, pixel, levels = CASES[case]
    shape = analytic.shape(name)
    if isinstance(pixel, int):  # a grid of that many pixels across
        (x0, y0, x1, y1) = shape.bounds
        grid = Grid.covering(shape.bounds, max(x1 - x0, y1 - y0) / (pixel - 8))
    else:
        grid = shape.grid(pixel)
    stack = shape.stack(spacing, grid=grid)
    assert np.all(np.diff(stack.z) > 0)
    return shape, spacing, stack, levels


def itk_fill(stack, levels):
    """ITK's morphological interpolation of the layers between the inputs
    (uniform spacing: 2**levels - 1 empty layers between inputs)."""
    import itk
    import numpy as np

    from reconstruct import Section, SliceStack

    k = 2 ** levels
    n = len(stack)
    volume = np.zeros(((n - 1) * k + 1,) + stack.grid.shape, np.uint8)
    for i, s in enumerate(stack.sections):
        volume[i * k] = s.mask
    image = itk.image_from_array(volume)
    interpolator = itk.MorphologicalContourInterpolator.New(image)
    interpolator.SetAxis(2)  # ITK's index order is (x, y, z): along the stack
    interpolator.Update()
    filled = itk.array_from_image(interpolator.GetOutput()).astype(bool)
    z = np.interp(np.arange(volume.shape[0]) / k, np.arange(n), stack.z)
    return SliceStack(z, [Section(m, stack.grid) for m in filled])


def run_one(case, method, jobs):
    """In the child: one method on one case; prints its figures as JSON."""
    import numpy as np

    from reconstruct._workers import Workers
    from reconstruct.evaluate import truth_sections
    from reconstruct.export import mesh_bytes, write_bytes
    from reconstruct.mesh import mesh_stack
    from reconstruct.pipeline import refine

    shape, spacing, stack, levels = build(case)
    faces = None
    with tempfile.TemporaryDirectory() as tmp:
        timing_starts()
        t0 = time.perf_counter()
        if method == "itk":
            refined = itk_fill(stack, levels)
        else:
            with Workers(jobs) as workers:  # one pool for the job, as reconstruct() has
                refined = refine(stack, method, levels, jobs=workers)
                mesh = mesh_stack(refined, jobs=workers)
            write_bytes(os.path.join(tmp, "mesh.stl"), mesh_bytes(mesh, ".stl"))
            faces = int(len(mesh.faces))
        seconds = time.perf_counter() - t0
        timing_done()
    truth = truth_sections(refined, shape, spacing)
    lo, hi = truth.interior
    inner = [r.hausdorff for r in truth.per_z if lo - 1e-12 <= r.z <= hi + 1e-12]
    empty = sum(1 for z, s in refined if lo - 1e-12 <= z <= hi + 1e-12 and s.is_empty)
    g = stack.grid
    print(json.dumps({"case": case, "method": method, "seconds": seconds, "faces": faces,
                      "layers": len(refined), "grid": list(g.shape), "pixel": max(g.spacing),
                      "sections": len(stack), "levels": levels,
                      "max_error": max(inner), "mean_error": float(np.mean(inner)),
                      "empty_layers": empty}))


def _have_itk():
    try:
        import itk  # noqa: F401

        return hasattr(itk, "MorphologicalContourInterpolator")
    except ImportError:
        return False


def plot(rows, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    cases = list(dict.fromkeys(r["case"] for r in rows))
    methods = list(dict.fromkeys(r["method"] for r in rows))
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    width = 0.8 / len(methods)
    for k, m in enumerate(methods):
        for ax, key in zip(axes, ("seconds", "max_error")):
            values = [next((r[key] for r in rows if r["case"] == c and r["method"] == m), np.nan) for c in cases]
            ax.bar(np.arange(len(cases)) + k * width, values, width, label=m)
    for ax, title in zip(axes, ("time (s, log)", "max section error on the interior (log)")):
        ax.set_xticks(np.arange(len(cases)) + 0.4 - width / 2, cases, rotation=15)
        ax.set_yscale("log")
        ax.set_title(title)
        ax.grid(axis="y", alpha=0.3)
    axes[0].legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", default=",".join(CASES))
    parser.add_argument("--methods", default=",".join(METHODS))
    parser.add_argument("--jobs", type=int, default=None, help="worker processes for this project (default: all)")
    parser.add_argument("--plot", help="write the plot here (default: docs/img/benchmarks.png, when every case "
                        "and method runs, so that a partial run leaves the docs' plot alone)")
    parser.add_argument("--json", help="also write the rows here")
    parser.add_argument("--run", nargs=2, metavar=("CASE", "METHOD"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.run:
        run_one(*args.run, args.jobs)
        sys.stdout.flush()
        # ITK 5.4 with numpy 2.4 can abort in the interpreter's teardown
        # (malloc_consolidate), after the row is printed: skip the teardown.
        os._exit(0)
    os.environ.setdefault("NUMPY_MADVISE_HUGEPAGE", "0")  # for every method's process alike
    methods = [m for m in args.methods.split(",") if m]
    if "itk" in methods and not _have_itk():
        print("ITK's MorphologicalContourInterpolator is not installed (pip install 'reconstruct[peers]'): "
              "skipping it", file=sys.stderr)
        methods.remove("itk")
    rows = []
    extra = ["--jobs", str(args.jobs)] if args.jobs else []
    for case in args.cases.split(","):
        for method in methods:
            print(f"running {case} / {method} ...", file=sys.stderr, flush=True)
            rows.append(measured([__file__, "--run", case, method, *extra]))
    print(f"Machine: {machine()}\n")
    print("| input | grid | sections -> layers | method | seconds | peak MB | max error | mean error | "
          "time / chaikin | max error / sdf | empty layers |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        ours = next(x for x in rows if x["case"] == r["case"] and x["method"] == "chaikin") \
            if any(x["case"] == r["case"] and x["method"] == "chaikin" for x in rows) else None
        sdf = next((x for x in rows if x["case"] == r["case"] and x["method"] == "sdf"), None)
        print(f"| {r['case']} | {r['grid'][0]} x {r['grid'][1]} | {r['sections']} -> {r['layers']} | {r['method']} | "
              f"{r['seconds']:.2f} | {r['peak_mb']:.0f} | {r['max_error']:.4f} | {r['mean_error']:.4f} | "
              f"{r['seconds'] / ours['seconds'] if ours else float('nan'):.2f} | "
              f"{r['max_error'] / sdf['max_error'] if sdf else float('nan'):.2f} | {r['empty_layers']} |")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"machine": machine(), "rows": rows}, f, indent=1)
    whole = args.cases == ",".join(CASES) and methods == list(METHODS)
    path = args.plot or (os.path.join(ROOT, "docs", "img", "benchmarks.png") if whole else None)
    if path:
        plot(rows, path)
        print(f"\nplot: {os.path.relpath(path, ROOT)}")


if __name__ == "__main__":
    main()
