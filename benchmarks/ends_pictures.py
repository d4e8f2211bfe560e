"""Pictures of docs/ends.md: what each end model makes of a few sections.

    python benchmarks/ends_pictures.py [--out docs/img]

* ends-profiles.png: the mesh's cut by the plane y = 0 under every end
  model, over the true outline, for a ball cut by 4 sections, an ellipsoid
  by 3, a ball by 2 and a single section (a lens), and the survey's shell
  (whose ends are flat and stay flat).
* ends-laws.png: the area of a part against z at its end, the parabola
  through its last three sections and the tip where it reaches zero.
* ends-thinning.png: the sections of a non-convex part's cap, closing
  towards its skeleton inside its own footprint, and a convex one's,
  closing towards its centre.
"""

import argparse
import math
import pathlib

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import shapely  # noqa: E402
from shapely.geometry import Point, box  # noqa: E402

from reconstruct import Grid, Section, SliceStack, reconstruct  # noqa: E402
from reconstruct.analytic import Ellipsoid, shape  # noqa: E402
from reconstruct.ends import ENDS, cap_ends  # noqa: E402

COLOURS = {"close": "tab:blue", "half": "tab:orange", "flat": "tab:red"}


def _cut(mesh, y=0.0):
    """The mesh's cut by the plane y, as (x, z) polylines."""
    path = mesh.section(plane_origin=[0, y, 0], plane_normal=[0, 1, 0])
    if path is None:
        return []
    return [path.vertices[e.points][:, [0, 2]] for e in path.entities]


def _profiles(ax, title, stack, truth_xz, scheme="chaikin", y=0.0):
    for x, z in truth_xz:
        ax.plot(x, z, color="k", lw=2.5, alpha=0.25)
    for mode in ENDS:
        try:
            result = reconstruct(stack, scheme=scheme, ends=mode, jobs=1)
        except Exception:  # flat on one section: nothing to mesh
            continue
        for k, line in enumerate(_cut(result.mesh, y)):
            ax.plot(line[:, 0], line[:, 1], color=COLOURS[mode], lw=1.1, label=mode if k == 0 else None)
    for z in stack.z:
        ax.axhline(z, color="k", lw=0.5, ls=":")
    ax.set_title(title, fontsize=9)
    ax.set_aspect("equal")
    ax.set_xlabel("x")
    ax.set_ylabel("z")


def _ellipse_xz(a, c):
    t = np.linspace(0, 2 * np.pi, 400)
    return [(a * np.cos(t), c * np.sin(t))]


def profiles(out, pixel):
    fig, axes = plt.subplots(1, 5, figsize=(17, 4.2))
    ball = Ellipsoid((1.0, 1.0, 1.0))
    grid = Grid.covering(ball.bounds, pixel)
    z4 = -1.0 + (0.3 + np.arange(4)) * 0.5
    _profiles(axes[0], "ball, 4 sections", ball.stack_at(z4, grid=grid), _ellipse_xz(1, 1))
    ell = Ellipsoid((0.7, 0.7, 1.4))
    z3 = -1.4 + (0.7 + np.arange(3)) * 2.8 / 3
    _profiles(axes[1], "ellipsoid 0.7:0.7:1.4, 3 sections", ell.stack_at(z3, grid=Grid.covering(ell.bounds, pixel)),
              _ellipse_xz(0.7, 1.4))
    z2 = -1.0 + (0.2 + np.arange(2)) * 1.0
    _profiles(axes[2], "ball, 2 sections", ball.stack_at(z2, grid=grid), _ellipse_xz(1, 1))
    lone = SliceStack([0.0], [Section.from_geometry(Point(0, 0).buffer(0.6, quad_segs=64), grid)])
    _profiles(axes[3], "one section (radius 0.6)", lone, _ellipse_xz(0.6, 0.6))
    shell = shape("shell")
    t = np.linspace(0, 1, 200)
    outer, inner = np.sqrt(np.maximum(1.11 - t**2, 0)), np.sqrt(np.maximum(0.91 - t**2, 0))
    truth = [(side * np.concatenate([outer, inner[::-1], outer[:1]]), np.concatenate([t, t[::-1], t[:1]]))
             for side in (1, -1)]
    _profiles(axes[4], "survey's shell at y = −0.3 (flat ends)", shell.stack(0.125, pixel), truth, y=-0.3)
    axes[0].legend(fontsize=8, loc="lower left")
    fig.suptitle("The mesh cut by a plane y = const under each end model (grey: the truth; dotted: the input sections)")
    fig.tight_layout()
    fig.savefig(out / "ends-profiles.png", dpi=110)
    plt.close(fig)


def laws(out, pixel):
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    grid = Grid.covering((-1.05, -1.05, 1.05, 1.05), pixel)
    cases = [("ball (area π(1 − z²))", lambda v: math.sqrt(max(1 - v * v, 0)), -1.0 + (0.3 + np.arange(4)) * 0.5,
              1.0),
             ("paraboloid end (area ∝ 0.4 − z)", lambda v: math.sqrt(0.8 * (0.4 - v)),
              0.4 - (0.6 + np.arange(5)[::-1]) * 0.2,
              0.4)]
    for ax, (title, radius, z, tip) in zip(axes, cases):
        stack = SliceStack(z, [Section.from_geometry(Point(0, 0).buffer(radius(v), quad_segs=64), grid) for v in z])
        capped, report = cap_ends(stack, stack)
        areas = [s.area() for s in stack.sections]
        ax.plot(z, areas, "ko", label="input sections")
        cz = [v for v, s in zip(capped.z, capped.sections) if v > z[-1]]
        ca = [s.area() for v, s in zip(capped.z, capped.sections) if v > z[-1]]
        ax.plot([z[-1]] + cz, [areas[-1]] + ca, "-", color="tab:blue", marker=".", label="cap sections (close)")
        fine = np.linspace(z[-3], tip, 200)
        ax.plot(fine, [math.pi * radius(v) ** 2 for v in fine], color="k", alpha=0.25, lw=3, label="truth")
        last = report.caps[-1]
        ax.axvline(last.tip, color="tab:blue", ls="--", lw=1, label=f"estimated tip {last.tip:.3f}")
        ax.axvline(tip, color="k", ls=":", lw=1, label=f"true tip {tip:g}")
        ax.set_title(title, fontsize=9)
        ax.set_xlabel("z")
        ax.set_ylabel("area")
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "ends-laws.png", dpi=110)
    plt.close(fig)


def thinning(out, pixel):
    fig, axes = plt.subplots(1, 2, figsize=(9, 4.3))
    grid = Grid.covering((-1, -1, 1, 1), pixel)
    c_shape = Point(0, 0).buffer(0.8).difference(Point(0, 0).buffer(0.5)).difference(box(0.0, -0.2, 1.0, 0.2))
    ellipse = shapely.affinity.scale(Point(0, 0).buffer(0.8), 1.0, 0.55)
    for ax, (title, geom) in zip(axes, [("non-convex: towards its skeleton", c_shape),
                                        ("convex: towards its centre", ellipse)]):
        z = [0.0, 0.1, 0.2]
        stack = SliceStack(z, [Section.from_geometry(shapely.affinity.scale(geom, s, s, origin=(0, 0)), grid)
                               for s in (1.0, 0.8, 0.5)])
        capped, _ = cap_ends(stack, stack)
        beyond = [s for v, s in zip(capped.z, capped.sections) if v >= 0.2]
        cmap = plt.get_cmap("viridis")
        for k, s in enumerate(beyond):
            geom_k = s.to_geometry()
            for poly in getattr(geom_k, "geoms", [geom_k]):
                if not poly.is_empty:
                    ax.plot(*poly.exterior.xy, color=cmap(k / max(len(beyond) - 1, 1)), lw=1)
        ax.set_title(title + f" ({len(beyond) - 1} cap sections)", fontsize=9)
        ax.set_aspect("equal")
    fig.suptitle("The sections beyond the last one (yellow: the tip)")
    fig.tight_layout()
    fig.savefig(out / "ends-thinning.png", dpi=110)
    plt.close(fig)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default="docs/img")
    ap.add_argument("--pixel", type=float, default=0.01)
    args = ap.parse_args()
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    laws(out, args.pixel)
    thinning(out, args.pixel)
    profiles(out, args.pixel)


if __name__ == "__main__":
    main()
