"""A real closed multi-part mesh sliced by parallel planes: the bodies of
every scheme's mesh and its mean distance to the true surface, beside the
signed-distance baseline, in one run.

    python benchmarks/multipart.py [--planes 40 120] [--axes 0 1 2]

The mesh is pyvista's bundled ``ant.ply``: 15 closed parts that overlap
into 6 bodies (its union voxelised at 0.1 has 6 components), with legs
that the planes cut at a slant and feet whose tips they graze. Each stack
is cut at the centres of ``planes`` equal slabs along one axis and
rasterised at 1/400 of its larger extent; every scheme runs with its
defaults. "specks" counts the bodies below the grid's resolution that are
not meshed (``reconstruct.ends.drop_specks``); "mean" is the mean
distance from the mesh to the true surface and back, over 20 000 samples.
"""

import argparse
import os
import sys
import time

ROOT = os.path.join(os.path.dirname(__file__), "..")
sys.path.insert(0, os.path.join(ROOT, "tests"))

from _meshes import bundled, exact_distance, padded_box, sliced  # noqa: E402

from reconstruct import reconstruct  # noqa: E402
from reconstruct.surface import surface_distance  # noqa: E402

SCHEMES = ("chaikin", "linear", "cubic", "sdf")
#: The axis the planes are normal to, as the order of the turned mesh's axes.
AXES = {0: (1, 2, 0), 1: (2, 0, 1), 2: (0, 1, 2)}


def measure(turned, stack, scheme, *, samples=20_000):
    """``(bodies, specks, detached, mean surface distance, seconds)`` of one scheme."""
    t0 = time.perf_counter()
    result = reconstruct(stack, scheme=scheme)
    seconds = time.perf_counter() - t0
    distance = surface_distance(result.mesh, exact_distance(turned), padded_box(turned, stack), samples=samples)
    ends = result.report.ends
    return result.report.mesh.components, ends.specks, ends.detached, distance.mean, seconds


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--planes", type=int, nargs="+", default=[40, 120])
    parser.add_argument("--axes", type=int, nargs="+", default=[0, 1, 2])
    args = parser.parse_args(argv)
    print("| axis | planes | scheme | bodies (truth 6) | specks not meshed | detached | mean distance | s |")
    print("|---|---|---|---|---|---|---|---|")
    mesh = bundled("ant.ply")
    for planes in args.planes:
        for axis in args.axes:
            turned, stack = sliced(mesh, planes, order=AXES[axis])
            for scheme in SCHEMES:
                bodies, specks, detached, mean, seconds = measure(turned, stack, scheme)
                print(f"| {axis} | {planes} | {scheme} | {bodies} | {specks} | {detached} | {mean:.4f} "
                      f"| {seconds:.1f} |", flush=True)


if __name__ == "__main__":
    main()
