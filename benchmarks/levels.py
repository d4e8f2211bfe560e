"""Whether sections finer than the pixels add accuracy: the analytic
shapes, sliced so that their spacing is a given number of pixels, meshed
with the default scheme at each number of levels, and measured against the
exact surface.

    python benchmarks/levels.py [--shapes ball,torus,...] [--ratios 1.8,3,7]

For each shape and ratio (slice spacing over pixel size) the table gives,
for every number of levels, the faces, the time relative to the default
levels' (``SliceStack.default_levels``: the refined spacing one to two
pixels), and the mesh's two-sided Hausdorff and mean distance to the exact
surface (``evaluate.mesh_to_truth``), in pixels. Each shape is sliced at
its sample's spacing (``shape.spacing``), so the pixel is that over the
ratio.
"""

import argparse
import pathlib
import sys
import time

sys.path.insert(0, str(pathlib.Path(__file__).parent))

from _timing import machine  # noqa: E402

from reconstruct import analytic, reconstruct  # noqa: E402
from reconstruct.evaluate import mesh_to_truth  # noqa: E402
from reconstruct.stack import default_levels  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--shapes", default="ball,torus,shell,twoballs,branch,tube,hollow")
    ap.add_argument("--ratios", default="1.8,3,7", help="slice spacing over pixel size, comma-separated")
    ap.add_argument("--levels", default="0,1,2,3")
    args = ap.parse_args()
    print(machine())
    print("| shape | spacing / pixel | levels | faces | time / default | max px | mean px |")
    print("|---|---|---|---|---|---|---|")
    for ratio in map(float, args.ratios.split(",")):
        for name in args.shapes.split(","):
            shape = analytic.shape(name)
            spacing = shape.spacing  # its sample's (``reconstruct sample``'s default)
            pixel = spacing / ratio
            stack = shape.stack(spacing, grid=shape.grid(pixel))
            chosen = default_levels(stack.z, pixel)
            rows = []
            for levels in map(int, args.levels.split(",")):
                start = time.perf_counter()
                result = reconstruct(stack, levels=levels, jobs=1)
                seconds = time.perf_counter() - start
                whole = mesh_to_truth(result.mesh, shape, spacing).whole
                rows.append((levels, len(result.mesh.faces), seconds, whole.hausdorff / pixel, whole.mean / pixel))
            base = next((r[2] for r in rows if r[0] == chosen), float("nan"))
            for levels, faces, seconds, most, mean in rows:
                mark = " (default)" if levels == chosen else ""
                print(f"| {name} | {ratio:g} | {levels}{mark} | {faces} | {seconds / base:.2f} | {most:.2f} | "
                      f"{mean:.3f} |", flush=True)


if __name__ == "__main__":
    main()
