"""Reading and the input-fidelity figures grow linearly with the sections:
the time per section at 100, 1000 and 5000 sections, in one run.

    python benchmarks/linear_costs.py [--counts 100 1000 5000 10000] [--big]

A slice JSON of n sections (a disc drifting along x, 0.01 apart in z) is
written, read at pixel 0.02, refined with 0 levels, meshed, and its input
fidelity measured; also one polygon of 10^6 points read at pixel 1.
``--big``: ``reconstruct info`` on a slice JSON of about 200 MB (10^4
sections of 1000-point polygons), in a fresh process, wall time.
"""

import argparse
import json
import pathlib
import subprocess
import sys
import tempfile
import time

import numpy as np

from reconstruct.mesh import mesh_stack
from reconstruct.pipeline import input_fidelity
from reconstruct.read import read_input
from reconstruct.slicejson import geometries_to_slice_json


def disc(x, r=0.3, n=64):
    from shapely.geometry import Point

    return Point(x, 0.0).buffer(r, quad_segs=n // 4)


def big(tmp):
    angles = np.linspace(0, 2 * np.pi, 1000, endpoint=False)
    path = pathlib.Path(tmp) / "info.json"
    with open(path, "w") as f:
        f.write('{"slices": [')
        for k in range(10_000):
            r = 50 + 10 * np.sin(k / 300)
            ring = np.round(np.c_[r * np.cos(angles), r * np.sin(angles)], 6).tolist()
            f.write(("," if k else "") + json.dumps({"z": 0.5 * k, "polygons": [{"exterior": ring}]}))
        f.write("]}")
    size = path.stat().st_size / 1e6
    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "reconstruct", "info", str(path)], capture_output=True, text=True)
    print(f"reconstruct info on {size:.0f} MB (10^4 sections of 1000 points): {time.perf_counter() - t0:.1f} s, "
          f"exit {done.returncode}")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--counts", type=int, nargs="+", default=[100, 1000, 5000])
    ap.add_argument("--big", action="store_true")
    args = ap.parse_args()
    if args.big:
        with tempfile.TemporaryDirectory() as tmp:
            return big(tmp)
    print(f"{'sections':>9} {'read s':>8} {'read ms/section':>16} {'fidelity s':>11} {'fidelity ms/section':>20}")
    with tempfile.TemporaryDirectory() as tmp:
        for n in args.counts:
            items = [(0.01 * k, disc(0.2 * np.sin(k / 50))) for k in range(n)]
            path = pathlib.Path(tmp) / f"s{n}.json"
            path.write_text(json.dumps(geometries_to_slice_json(items)))
            t0 = time.perf_counter()
            stack = read_input(path, pixel_size=0.02).stacks[path.stem]
            read = time.perf_counter() - t0
            mesh = mesh_stack(stack, jobs=1)
            t0 = time.perf_counter()
            input_fidelity(stack, mesh)
            fidelity = time.perf_counter() - t0
            print(f"{n:>9} {read:>8.2f} {1e3 * read / n:>16.2f} {fidelity:>11.2f} {1e3 * fidelity / n:>20.2f}",
                  flush=True)
        angles = np.linspace(0, 2 * np.pi, 10**6, endpoint=False)
        ring = np.c_[100 * np.cos(angles), 100 * np.sin(angles)].tolist()
        path = pathlib.Path(tmp) / "big.json"
        path.write_text(json.dumps({"slices": [{"z": z, "polygons": [{"exterior": ring}]} for z in (0.0, 1.0)]}))
        t0 = time.perf_counter()
        read_input(path, pixel_size=1.0)
        print(f"two polygons of 10^6 points each, read at pixel 1: {time.perf_counter() - t0:.2f} s")


if __name__ == "__main__":
    main()
