"""How far the default decimation moves the surface: every ROI of the
shared RT plan (and the survey's shell) meshed with the defaults, then
reduced to each share of its faces; the distance between the full and the
reduced surface, both ways, in pixels.

    python benchmarks/decimation.py [--shares 0.5 0.25 0.125] [--roi NAME ...]

The distance is VTK's (vtkImplicitPolyDataDistance, through pyvista) from
every vertex of one surface to the other; the table gives its maximum, its
99th percentile and its mean, the volume change and the seconds the
reduction took.
"""

import argparse
import pathlib
import sys
import time

import numpy as np
import pyvista as pv

sys.path.insert(0, str(pathlib.Path(__file__).parent))

from _timing import machine  # noqa: E402

from reconstruct import reconstruct  # noqa: E402
from reconstruct.mesh import decimate_mesh, mesh_figures  # noqa: E402
from reconstruct.read import read_input  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]
PLAN = ROOT / "tests" / "data" / "rtss-anonymised-plan.dcm"


def deviation(a, b):
    """Distances from the vertices of each of two trimesh meshes to the other's surface."""
    pa, pb = pv.wrap(a), pv.wrap(b)
    d1 = np.abs(pa.compute_implicit_distance(pb)["implicit_distance"])
    d2 = np.abs(pb.compute_implicit_distance(pa)["implicit_distance"])
    return np.concatenate([d1, d2])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--shares", type=float, nargs="+", default=[0.5, 0.25, 0.125])
    ap.add_argument("--roi", action="append")
    args = ap.parse_args()
    print(machine())
    inp = read_input(PLAN, roi=args.roi)
    shell = read_input(ROOT / "sample_data" / "shell.json")
    stacks = {**inp.stacks, "shell (sample)": shell.stacks["shell"] if "shell" in shell.stacks
              else next(iter(shell.stacks.values()))}
    sizes = {**inp.pixel_sizes, "shell (sample)": shell.pixel_size}
    print(f"{'structure':<16} {'pixel':>6} {'faces':>9} {'share':>6} {'faces':>8} {'s':>5} {'max px':>7} "
          f"{'p99 px':>7} {'mean px':>8} {'volume %':>9} {'genus same':>10}")
    for name, stack in stacks.items():
        full = reconstruct(stack, decimate=None).mesh
        before = mesh_figures(full)
        px = sizes[name]
        for share in args.shares:
            t0 = time.perf_counter()
            small = decimate_mesh(full, max(4, round(len(full.faces) * share)))
            seconds = time.perf_counter() - t0
            d = deviation(full, small) / px
            after = mesh_figures(small)
            same = after.genus_counts() == before.genus_counts()
            print(f"{name:<16} {px:>6g} {len(full.faces):>9} {share:>6g} {len(small.faces):>8} {seconds:>5.1f} "
                  f"{d.max():>7.3f} {np.percentile(d, 99):>7.3f} {d.mean():>8.4f} "
                  f"{100 * (small.volume / full.volume - 1):>9.4f} {str(same):>10}", flush=True)


if __name__ == "__main__":
    main()
