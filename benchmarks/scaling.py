"""Time and peak memory against pixels per section and against sections.

Usage: python3 benchmarks/scaling.py [--sides 256,362,512,724,1024,1448,2048]
                                     [--counts 25,50,100,200] [--jobs N]
                                     [--speedup 101]

The solid torus, reconstructed end to end (Chaikin, refine, mesh, STL
written) in a fresh process per case. First the pixels per section double
from row to row (9 sections, 3 levels), then the number of sections doubles
(512 x 512 grid, 2 levels). Every row gives the time ratio to the row above
(target: at most 2.2 per doubling) and the peak memory (all processes of
the job together, sampled) against the size of the float32 volume of the
refined stack, which is never held (target: at most 2x that plus 300 MB).
Last, the speed-up of all cores over one on the large stack (``--speedup``
sections of 1024 x 1024, Chaikin, 1 level; target: at least 1.6 on two
cores): one job and all cores in turn, ``--repeats`` times each, and the
ratio of the best times (on a shared machine the same 2-job run took 30 s
and 46 s within ten minutes; the best is the least disturbed).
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


def run_one(side, sections, levels, jobs):
    import numpy as np

    from reconstruct import Grid, analytic
    from reconstruct.export import mesh_bytes, write_bytes
    from reconstruct.mesh import mesh_stack

    torus = analytic.shape("torus")
    grid = Grid.covering(torus.bounds, 1.7 / (side - 8))
    lo, hi = torus.z_range
    stack = torus.stack_at(np.linspace(lo, hi, sections + 2)[1:-1], grid=grid)  # the empty ends left out
    with tempfile.TemporaryDirectory() as tmp:
        timing_starts()
        t0 = time.perf_counter()
        refined = stack.refine("chaikin", levels, jobs=jobs)
        t1 = time.perf_counter()
        mesh = mesh_stack(refined, jobs=jobs)
        write_bytes(os.path.join(tmp, "mesh.stl"), mesh_bytes(mesh, ".stl"))
        t2 = time.perf_counter()
        timing_done()
    volume_mb = len(refined) * (grid.shape[0] + 2) * (grid.shape[1] + 2) * 4 / 2**20
    print(json.dumps({"grid": list(grid.shape), "sections": sections, "levels": levels, "layers": len(refined),
                      "refine_s": t1 - t0, "mesh_s": t2 - t1, "seconds": t2 - t0, "faces": int(len(mesh.faces)),
                      "volume_mb": volume_mb}))


def table(title, rows, key):
    print(f"\n{title}\n")
    print("| grid | sections -> layers | seconds (refine + mesh) | time ratio | "
          "peak MB | float32 volume MB | peak / (2 volume + 300 MB) | faces |")
    print("|---|---|---|---|---|---|---|---|")
    previous = None
    for r in rows:
        ratio = f"{r['seconds'] / previous['seconds']:.2f} (x{r[key] / previous[key]:.2f} {key})" if previous else ""
        bound = 2 * r["volume_mb"] + 300
        print(f"| {r['grid'][0]} x {r['grid'][1]} | {r['sections']} -> {r['layers']} | "
              f"{r['seconds']:.2f} ({r['refine_s']:.2f} + {r['mesh_s']:.2f}) | {ratio} | {r['peak_mb']:.0f} | "
              f"{r['volume_mb']:.0f} | {r['peak_mb'] / bound:.2f} | {r['faces']:,} |")
        previous = r


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sides", default="256,362,512,724,1024,1448,2048")
    parser.add_argument("--counts", default="25,50,100,200")
    parser.add_argument("--jobs", type=int, default=None)
    parser.add_argument("--speedup", type=int, default=101, help="sections of the speed-up stack (0: skip)")
    parser.add_argument("--repeats", type=int, default=3, help="runs of each speed-up case (best counts)")
    parser.add_argument("--json", help="also write the rows here")
    parser.add_argument("--run", nargs=3, type=int, metavar=("SIDE", "SECTIONS", "LEVELS"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.run:
        run_one(*args.run, args.jobs)
        return
    extra = ["--jobs", str(args.jobs)] if args.jobs else []
    by_pixels, by_sections = [], []
    for side in (int(s) for s in args.sides.split(",") if s):
        print(f"grid {side}^2 ...", file=sys.stderr, flush=True)
        r = measured([__file__, "--run", str(side), "9", "3", *extra])
        r["pixels"] = r["grid"][0] * r["grid"][1]
        by_pixels.append(r)
    for count in (int(s) for s in args.counts.split(",") if s):
        print(f"{count} sections ...", file=sys.stderr, flush=True)
        by_sections.append(measured([__file__, "--run", "512", str(count), "2", *extra]))
    speedup = []
    if args.speedup:
        cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
        for repeat in range(args.repeats):
            for jobs in (1, cores):
                print(f"speed-up stack, {jobs} job(s), run {repeat + 1} ...", file=sys.stderr, flush=True)
                speedup.append(measured([__file__, "--run", "1024", str(args.speedup), "1", "--jobs", str(jobs)]))
                speedup[-1]["jobs"] = jobs
    print(f"Machine: {machine()}; jobs: {args.jobs or 'one per core'}")
    if by_pixels:
        table("Pixels per section (9 sections, Chaikin, 3 levels):", by_pixels, "pixels")
    if by_sections:
        table("Sections (512 x 512, Chaikin, 2 levels):", by_sections, "sections")
    if speedup:
        one = min((r for r in speedup if r["jobs"] == 1), key=lambda r: r["seconds"])
        print(f"\nSpeed-up on {one['sections']} sections of {one['grid'][0]} x {one['grid'][1]} "
              f"(Chaikin, 1 level, {one['layers']} layers, {one['faces']:,} faces), runs in turn:\n")
        print("| jobs | seconds (refine + mesh) | peak MB | speed-up over the best 1-job run |")
        print("|---|---|---|---|")
        for r in speedup:
            print(f"| {r['jobs']} | {r['seconds']:.2f} ({r['refine_s']:.2f} + {r['mesh_s']:.2f}) | "
                  f"{r['peak_mb']:.0f} | {one['seconds'] / r['seconds']:.2f} |")
        best = min((r for r in speedup if r["jobs"] != 1), key=lambda r: r["seconds"])
        print(f"\nBest of each: {one['seconds']:.2f} s and {best['seconds']:.2f} s, speed-up "
              f"{one['seconds'] / best['seconds']:.2f} (refine {one['refine_s'] / best['refine_s']:.2f}, "
              f"mesh {one['mesh_s'] / best['mesh_s']:.2f})")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"machine": machine(), "pixels": by_pixels, "sections": by_sections, "speedup": speedup},
                      f, indent=1)


if __name__ == "__main__":
    main()
