"""Meshing cost against the number of voxels: seconds and peak memory.

Usage: python3 benchmarks/bench_mesh.py [--sizes 0.02,0.01]

For each pixel size, the unit ball is sampled by sections one pixel apart
in z (so the volume has about (2/pixel)^3 voxels) and meshed; every size
runs in a fresh process, so its peak memory (maximum resident set size,
minus the same process's size after imports) is its own. Prints a Markdown
table; time and memory per voxel should stay about constant.
"""

import argparse
import json
import os
import resource
import subprocess
import sys
import time

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")


def one(pixel):
    sys.path.insert(0, ROOT)
    import numpy as np

    from reconstruct.analytic import Ball
    from reconstruct.mesh import mesh_stack
    from reconstruct.volume import stack_volume

    base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    z = np.arange(-0.98, 0.98 + 1e-9, pixel)
    stack = Ball().stack_at(z, pixel)
    t0 = time.perf_counter()
    volume, _, _ = stack_volume(stack)
    t1 = time.perf_counter()
    mesh = mesh_stack(stack)
    t2 = time.perf_counter()
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    print(json.dumps({"pixel": pixel, "voxels": int(volume.size), "faces": int(len(mesh.faces)),
                      "volume_s": t1 - t0, "mesh_s": t2 - t1, "peak_mb": (peak - base) / 1024.0,
                      "watertight": bool(mesh.is_watertight)}))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="0.02,0.01")
    parser.add_argument("--one", type=float, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.one:
        one(args.one)
        return
    rows = []
    for pixel in (float(s) for s in args.sizes.split(",")):
        out = subprocess.run([sys.executable, __file__, "--one", str(pixel)], capture_output=True, text=True,
                             check=True)
        rows.append(json.loads(out.stdout.strip().splitlines()[-1]))
    print("| pixel | voxels | faces | whole mesh_stack s | us / voxel | peak MB | bytes / voxel | watertight |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['pixel']} | {r['voxels']:,} | {r['faces']:,} | {r['mesh_s']:.2f} | "
              f"{1e6 * r['mesh_s'] / r['voxels']:.3f} | {r['peak_mb']:.0f} | "
              f"{r['peak_mb'] * 2**20 / r['voxels']:.1f} | {r['watertight']} |")
    a, b = rows[0], rows[-1]
    print()
    print(f"voxels x{b['voxels'] / a['voxels']:.1f}: time x{b['mesh_s'] / a['mesh_s']:.1f}, "
          f"peak memory x{b['peak_mb'] / max(a['peak_mb'], 1e-9):.1f}")


if __name__ == "__main__":
    main()
