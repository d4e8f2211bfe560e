"""Figures for the docs, made by the project itself.

Usage: python3 docs/make_figures.py   (writes docs/img/*.png)
"""

import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from shapely.geometry import MultiPolygon, Point, box  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, ".."))

from reconstruct import Grid, Section, metric_average, minkowski_average  # noqa: E402

OUT = os.path.join(HERE, "img")


def operands(grid):
    # A: a thick "C" (an annulus with a bite out of it); B: two disks.
    ring = Point(0, 0).buffer(0.8, quad_segs=64).difference(Point(0, 0).buffer(0.45, quad_segs=64))
    a = ring.difference(box(0.2, -0.25, 1.0, 0.25))
    b = MultiPolygon([Point(-0.35, 0.1).buffer(0.3, quad_segs=64), Point(0.45, -0.2).buffer(0.25, quad_segs=64)])
    return Section.from_geometry(a, grid), Section.from_geometry(b, grid)


def draw(ax, S, title, others=()):
    g = S.grid
    extent = (g.bounds[0], g.bounds[2], g.bounds[1], g.bounds[3])
    ax.imshow(S.mask, origin="lower", extent=extent, cmap="Greens", vmin=0, vmax=1.4, interpolation="nearest")
    for other, colour in others:
        geom = other.to_geometry()
        for poly in getattr(geom, "geoms", [geom]):
            for ring in [poly.exterior, *poly.interiors]:
                x, y = ring.xy
                ax.plot(x, y, color=colour, lw=0.8)
    ax.set_title(title, fontsize=10)
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_aspect("equal")


def metric_average_figure():
    grid = Grid.covering((-1.0, -1.0, 1.0, 1.0), 0.005)
    A, B = operands(grid)
    fig, axes = plt.subplots(2, 5, figsize=(15, 6.4))
    for row, (average, name) in enumerate(((metric_average, "metric"), (minkowski_average, "Minkowski"))):
        draw(axes[row, 0], B, "B  (t = 0)")
        for col, t in enumerate((0.25, 0.5, 0.75), start=1):
            draw(axes[row, col], average(A, B, t), f"{name} average, t = {t}", [(A, "tab:red"), (B, "tab:blue")])
        draw(axes[row, 4], A, "A  (t = 1)")
    fig.suptitle("A ⊕_t B on a 400 x 400 grid: the metric average (top) keeps the non-convex shape; "
                 "the Minkowski average tA + (1-t)B (bottom) fills it in.\nOutlines: A red, B blue.", fontsize=11)
    fig.tight_layout()
    path = os.path.join(OUT, "metric-average-2d.png")
    fig.savefig(path, dpi=90)
    print("wrote", path)


if __name__ == "__main__":
    os.makedirs(OUT, exist_ok=True)
    metric_average_figure()
