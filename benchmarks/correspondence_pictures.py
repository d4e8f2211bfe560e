"""Pictures of docs/correspondence.md: the refined sections between two
input sections, by the plain metric average, the linked average and the
signed-distance blend, over the true sections.

    python benchmarks/correspondence_pictures.py [--out docs/img]
"""

import argparse
import pathlib

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import shapely  # noqa: E402

from reconstruct.analytic import shape  # noqa: E402
from reconstruct.average import linked_average, metric_average  # noqa: E402
from reconstruct.pipeline import refine  # noqa: E402

CASES = [("beside", 0.125, (0.125, 0.5)), ("tube", 0.125, (0.375, 0.625)), ("branch", 0.125, (0.375, 0.625)),
         ("twoballs", 0.1, (0.2, 0.4))]


def _outline(ax, geom, **kw):
    for poly in getattr(geom, "geoms", [geom]):
        if not poly.is_empty:
            ax.plot(*poly.exterior.xy, **kw)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default="docs/img")
    ap.add_argument("--pixel", type=float, default=0.005)
    args = ap.parse_args()
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for name, h, (z0, z1) in CASES:
        sh = shape(name)
        stack = sh.stack(h, args.pixel)
        rows = [("metric average (whole sections)", refine(stack, "linear", 2, average=metric_average)),
                ("linked average", refine(stack, "linear", 2, average=linked_average)),
                ("signed distance (sdf)", refine(stack, "sdf", 2))]
        zs = [z for z in rows[1][1].z if z0 - 1e-9 <= z <= z1 + 1e-9]
        fig, axes = plt.subplots(len(rows), len(zs), figsize=(2.2 * len(zs), 2.3 * len(rows)), squeeze=False)
        g = stack.grid
        extent = (g.bounds[0], g.bounds[2], g.bounds[1], g.bounds[3])
        seen = shapely.union_all([sh.section(float(z)) for z in zs]).bounds
        margin = 0.15 * max(seen[2] - seen[0], seen[3] - seen[1])
        view = (seen[0] - margin, seen[2] + margin, seen[1] - margin, seen[3] + margin)
        for r, (label, refined) in enumerate(rows):
            for c, z in enumerate(zs):
                ax = axes[r][c]
                F = refined.at(z)
                if F is not None and not F.is_empty:
                    ax.imshow(F.mask, origin="lower", extent=extent, cmap="Greys", vmin=0, vmax=1.6,
                              interpolation="nearest")
                _outline(ax, sh.section(float(z)), color="tab:red", lw=0.8)
                ax.set_xlim(view[0], view[1])
                ax.set_ylim(view[2], view[3])
                ax.set_xticks([])
                ax.set_yticks([])
                ax.set_aspect("equal")
                input_z = np.any(np.isclose(stack.z, z))
                ax.set_title(f"z = {z:.4g}" + (" (input)" if input_z else ""), fontsize=8)
                if c == 0:
                    ax.set_ylabel(label, fontsize=8)
        fig.suptitle(f"{name}, spacing {h:g}, pixel {args.pixel:g}: refined sections (grey), true sections (red)",
                     fontsize=9)
        fig.tight_layout()
        fig.savefig(out / f"correspondence-{name}.png", dpi=80)
        plt.close(fig)
        print(out / f"correspondence-{name}.png")


if __name__ == "__main__":
    main()
