"""Pictures of docs/cubic.md: the linear and the cubic scheme side by side.

    python benchmarks/cubic_pictures.py [--plan PATH] [--out docs/img]

* cubic-heart.png: the anonymised plan's Heart (33 contours, 3 mm apart)
  meshed by the linear scheme and by the cubic one with the defaults
  otherwise, lit from the side so that creases along the contours show.
* cubic-profile.png: the ball cut by 5 sections, the radius of every
  refined section against z for the linear, cubic and Chaikin schemes
  over the true radius: the chords' corners at the input sections, the
  curves through them, and Chaikin's cut corners.
"""

import argparse
import math
import pathlib

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from reconstruct import reconstruct  # noqa: E402
from reconstruct.analytic import shape  # noqa: E402
from reconstruct.pipeline import refine  # noqa: E402
from reconstruct.read import read_input  # noqa: E402


def heart(plan, out):
    import pyvista

    stack = read_input(plan, roi=["Heart"]).stacks["Heart"]
    plotter = pyvista.Plotter(off_screen=True, shape=(1, 2), window_size=(1600, 800), border=False)
    for col, scheme in enumerate(("linear", "cubic")):
        mesh = reconstruct(stack, scheme=scheme).mesh
        plotter.subplot(0, col)
        plotter.add_text(scheme, font_size=14)
        plotter.add_mesh(pyvista.wrap(mesh), color="#d9a38f", smooth_shading=True, specular=0.4)
        plotter.camera_position = [(1, -1, 0.25), (0, 0, 0), (0, 0, 1)]
        plotter.reset_camera()
        plotter.camera.zoom(1.3)
    plotter.screenshot(str(out / "cubic-heart.png"))
    plotter.close()


def profile(out):
    ball = shape("ball")
    z_in = np.array([-0.8, -0.4, 0.0, 0.4, 0.8])
    stack = ball.stack_at(z_in, grid=ball.grid(0.005))
    fig, ax = plt.subplots(figsize=(7, 4))
    zz = np.linspace(-0.9, 0.9, 400)
    ax.plot(zz, np.sqrt(1 - zz**2), color="k", lw=3, alpha=0.25, label="true radius")
    for scheme, colour in (("linear", "tab:red"), ("cubic", "tab:blue"), ("chaikin", "tab:green")):
        refined = refine(stack, scheme, 3)
        r = [math.sqrt(S.area() / math.pi) for S in refined.sections]
        ax.plot(refined.z, r, color=colour, lw=1.2, label=scheme)
    ax.plot(z_in, np.sqrt(1 - z_in**2), "ko", ms=4, label="input sections")
    ax.set_xlabel("z")
    ax.set_ylabel("equivalent radius of the section")
    ax.set_title("ball cut by 5 sections, levels 3")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "cubic-profile.png", dpi=120)
    plt.close(fig)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--plan", default="../shared/data/rtss-anonymised-plan.dcm")
    parser.add_argument("--out", default="docs/img")
    args = parser.parse_args()
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    profile(out)
    heart(args.plan, out)


if __name__ == "__main__":
    main()
