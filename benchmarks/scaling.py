"""Time and peak memory against pixels per section and against sections.

Usage: python3 benchmarks/scaling.py [--sides 256,362,512,724,1024,1448,2048]
                                     [--counts 25,50,100,200] [--jobs N]
                                     [--speedup 101] [--repeats 3]

The solid torus, reconstructed end to end (Chaikin, refine, mesh, STL
written) in a fresh process per case. First the pixels per section double
from row to row (9 sections, 3 levels), then the number of sections doubles
(512 x 512 grid, 2 levels). Every case runs ``--repeats`` times, all
cases in turn, and its row has the best time and the largest peak memory.
Every row gives the time ratio to the row above (target: at most 2.2 per
doubling), the last line the ratio per doubling fitted over all rows, and
the peak memory (all processes of
the job together, sampled) against the size of the float32 volume of the
refined stack, which is never held (target: at most 2x that plus 300 MB).
Last, the speed-up of all cores over one on the large stack (``--speedup``
sections of 1024 x 1024, Chaikin, 1 level; target: at least 1.6 on two
cores): one job held to one core (the serial reference), one job as it
comes (manifold3d's own threads then use the other cores in part of the
meshing), and all cores, in turn, ``--repeats`` times each, and the ratios
of the best times (on a shared machine the same 2-job run took 30 s and
46 s within ten minutes; the best is the least disturbed). These runs are
timed without the memory sampler. Every case runs with
``NUMPY_MADVISE_HUGEPAGE=0`` unless it is set, as the command runs.
"""

import argparse
import json
import os
import statistics
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.join(HERE, "..")
sys.path.insert(0, ROOT)
sys.path.insert(0, HERE)

from _timing import machine, measured, timing_done, timing_starts  # noqa: E402


def run_one(side, sections, levels, jobs, one_core=False):
    if one_core:  # before manifold3d sizes its thread pool by the CPUs it may use
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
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
    if len(rows) > 1:
        import numpy as np

        # Least squares of log2(seconds) on log2(size): the time ratio per doubling over all rows.
        slope = np.polyfit(np.log2([r[key] for r in rows]), np.log2([r["seconds"] for r in rows]), 1)[0]
        print(f"\nFitted over all rows: {2 ** slope:.2f} per doubling of the {key}")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sides", default="256,362,512,724,1024,1448,2048")
    parser.add_argument("--counts", default="25,50,100,200")
    parser.add_argument("--jobs", type=int, default=None)
    parser.add_argument("--speedup", type=int, default=101, help="sections of the speed-up stack (0: skip)")
    parser.add_argument("--repeats", type=int, default=3, help="runs of each case (the best time counts)")
    parser.add_argument("--json", help="also write the rows here")
    parser.add_argument("--run", nargs=3, type=int, metavar=("SIDE", "SECTIONS", "LEVELS"), help=argparse.SUPPRESS)
    parser.add_argument("--one-core", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.run:
        run_one(*args.run, args.jobs, args.one_core)
        return
    # The cases run as the command runs them (reconstruct.cli.run): without
    # numpy's huge pages, unless the caller has set it.
    os.environ.setdefault("NUMPY_MADVISE_HUGEPAGE", "0")
    extra = ["--jobs", str(args.jobs)] if args.jobs else []
    by_pixels, by_sections = [], []
    cases = [("pixels", f"grid {side}^2", [str(side), "9", "3"]) for side in args.sides.split(",") if side]
    cases += [("sections", f"{count} sections", ["512", count, "2"]) for count in args.counts.split(",") if count]
    runs = {}
    # Every case once per round, in turn, so that the machine's drift falls
    # on all alike; a row is the best time of its case (the least
    # disturbed run) with the largest peak memory of its runs.
    for repeat in range(args.repeats):
        for _, name, case in cases:
            print(f"{name}, run {repeat + 1} ...", file=sys.stderr, flush=True)
            runs.setdefault(name, []).append(measured([__file__, "--run", *case, *extra]))
    for key, name, _ in cases:
        r = dict(min(runs[name], key=lambda r: r["seconds"]), peak_mb=max(r["peak_mb"] for r in runs[name]))
        r["pixels"] = r["grid"][0] * r["grid"][1]
        (by_pixels if key == "pixels" else by_sections).append(r)
    speedup = []
    if args.speedup:
        cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
        # One core (the reference), one job (manifold3d's own threads may
        # still use the other cores), all cores: in turn, so that the
        # machine's drift falls on all three alike.
        kinds = [("1 core", 1, ["--one-core"]), ("1 job", 1, []), (f"{cores} jobs", cores, [])]
        for repeat in range(args.repeats):
            for kind, jobs, flags in kinds:
                print(f"speed-up stack, {kind}, run {repeat + 1} ...", file=sys.stderr, flush=True)
                speedup.append(measured([__file__, "--run", "1024", str(args.speedup), "1", "--jobs", str(jobs),
                                         *flags], memory=False))
                speedup[-1]["kind"] = kind
    print(f"Machine: {machine()}; jobs: {args.jobs or 'one per core'}")
    if by_pixels:
        table("Pixels per section (9 sections, Chaikin, 3 levels):", by_pixels, "pixels")
    if by_sections:
        table("Sections (512 x 512, Chaikin, 2 levels):", by_sections, "sections")
    if speedup:
        best = {kind: min((r for r in speedup if r["kind"] == kind), key=lambda r: r["seconds"]) for kind, *_ in kinds}
        one, every = best["1 core"], best[kinds[-1][0]]
        print(f"\nSpeed-up on {one['sections']} sections of {one['grid'][0]} x {one['grid'][1]} "
              f"(Chaikin, 1 level, {one['layers']} layers, {one['faces']:,} faces), runs in turn:\n")
        print("| run | seconds (refine + mesh) | speed-up over the best 1-core run |")
        print("|---|---|---|")
        for r in speedup:
            print(f"| {r['kind']} | {r['seconds']:.2f} ({r['refine_s']:.2f} + {r['mesh_s']:.2f}) | "
                  f"{one['seconds'] / r['seconds']:.2f} |")
        rounds = [speedup[k:k + len(kinds)] for k in range(0, len(speedup), len(kinds))]
        for base in ("1 core", "1 job"):
            ratios = sorted(next(r for r in rnd if r["kind"] == base)["seconds"] / rnd[-1]["seconds"] for rnd in rounds)
            print(f"\n{kinds[-1][0]} over {base}, round by round: {', '.join(f'{x:.2f}' for x in ratios)} "
                  f"(median {statistics.median(ratios):.2f})")
        print(f"\nBest of each: 1 core {one['seconds']:.2f} s, 1 job {best['1 job']['seconds']:.2f} s, "
              f"{kinds[-1][0]} {every['seconds']:.2f} s; speed-up over 1 core "
              f"{one['seconds'] / every['seconds']:.2f} (refine {one['refine_s'] / every['refine_s']:.2f}, "
              f"mesh {one['mesh_s'] / every['mesh_s']:.2f}), over 1 job "
              f"{best['1 job']['seconds'] / every['seconds']:.2f}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"machine": machine(), "pixels": by_pixels, "sections": by_sections, "speedup": speedup},
                      f, indent=1)


if __name__ == "__main__":
    main()
