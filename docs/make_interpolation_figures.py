"""The figures of Dyn, Levin and Muzaffar's paper, made by this project.

Usage: python3 docs/make_interpolation_figures.py
       (writes docs/img/dlm-examples.png and docs/img/dlm-rates.png, prints the tables)

* Figs. 1, 3, 8: the three examples and their interpolants, drawn as the
  paper draws them (vertical blue lines on the true graph in yellow), the
  second and third zoomed in on the left PCT.
* Fig. 2: Maximum Error / (log N / N) for F_A at N + 1 Chebyshev points.
* Figs. 4, 5: Maximum Error / Δ⁴ and left-PCT error / Δ⁴ for the C⁴ hole.
* Figs. 9, 10: log(Maximum Error) / log(Δ) and log(PCT error) / log(Δ) for
  the elliptic hole, k = 2, 3, 4, s = 3, r = 4.
"""

import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, ".."))

from reconstruct import analytic, hausdorff  # noqa: E402
from reconstruct.interpolation import interpolate_sections  # noqa: E402

OUT = os.path.join(HERE, "img")
YELLOW, BLUE = "#f2d33c", "#1f5fbf"


def chebyshev(n):
    return np.cos((2 * np.arange(n + 1) + 1) * np.pi / (2 * (n + 1)))[::-1]


def maximum_error(shape, F, count):
    return max(hausdorff(shape.at(v), F(v)) for v in np.linspace(*shape.domain, count))


def left_pct_error(shape, F):
    return float(np.hypot(*(F.pcts[0] - shape.pcts[0])))


def draw(ax, shape, F, window=None, lines=160):
    lo, hi = window[:2] if window else shape.domain
    for v in np.linspace(lo, hi, 600):
        s = shape.at(v)
        ax.vlines(np.full(len(s.intervals), v), s.intervals[:, 0], s.intervals[:, 1], color=YELLOW, lw=1.5)
    for v in np.linspace(lo, hi, lines):
        s = F(v)
        ax.vlines(np.full(len(s.intervals), v), s.intervals[:, 0], s.intervals[:, 1], color=BLUE, lw=0.6)
    if window:
        ax.set_xlim(window[0], window[1])
        ax.set_ylim(window[2], window[3])


def examples():
    fig, axes = plt.subplots(3, 4, figsize=(15, 9.5))
    three, c4, ellipse = (analytic.shape2d(n) for n in ("three-holes", "c4-hole", "elliptic-hole"))
    xa = c4.holes[0][1]
    rows = [
        (three, "metric-polynomial", [10, 20, 40], lambda n: chebyshev(n), None, "F_A, N + 1 Chebyshev points"),
        (c4, "spline", [10, 15, 20], lambda n: np.linspace(-1, 1, n), (-xa - 0.15, -xa + 0.1, -0.2, 0.5),
         "C⁴ hole, N equidistant points, near the left PCT"),
        (ellipse, "holder", [22, 32, 42], lambda n: np.linspace(-1, 1, n), (-0.62, -0.35, -0.5, 0.5),
         "elliptic hole (k = 4, r = 4), near the left PCT"),
    ]
    for axrow, (shape, method, counts, points, window, title) in zip(axes, rows):
        draw(axrow[0], shape, interpolate_sections(points(80), [shape.at(v) for v in points(80)], method,
                                                   domain=shape.domain), lines=0)
        if window:
            x0, x1, y0, y1 = window
            axrow[0].add_patch(plt.Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, color="red", lw=1.2))
        axrow[0].set_title(title, fontsize=9)
        for ax, n in zip(axrow[1:], counts):
            x = points(n)
            F = interpolate_sections(x, [shape.at(v) for v in x], method, domain=shape.domain)
            draw(ax, shape, F, window)
            if len(F.pcts):
                ax.plot(F.pcts[:, 0], F.pcts[:, 1], "o", color="#d62728", ms=3)
            ax.set_title(f"N = {n}", fontsize=9)
    fig.tight_layout()
    fig.savefig(os.path.join(OUT, "dlm-examples.png"), dpi=90)
    plt.close(fig)


def rates():
    fig, axes = plt.subplots(1, 4, figsize=(16, 3.8))
    three = analytic.shape2d("three-holes")
    ns = list(range(10, 81, 5))
    g = []
    for n in ns:
        x = chebyshev(n)
        F = interpolate_sections(x, [three.at(v) for v in x], "metric-polynomial", domain=three.domain)
        g.append(maximum_error(three, F, 2 * n) / (np.log(n) / n))
    axes[0].plot(ns, g, "o-")
    axes[0].set_title("Fig. 2: F_A, Maximum Error / (log N / N)", fontsize=9)
    axes[0].set_xlabel("N")
    axes[0].set_ylim(0, None)
    print("Fig. 2, F_A: N, Maximum Error / (log N / N)")
    print("  " + ", ".join(f"{n}: {v:.3f}" for n, v in zip(ns, g)))

    c4 = analytic.shape2d("c4-hole")
    counts = [10, 15, 20, 25, 30, 40, 50, 60, 80, 100, 120, 160]
    err, pct = [], []
    for n in counts:
        x = np.linspace(-1, 1, n)
        F = interpolate_sections(x, [c4.at(v) for v in x], "spline")
        d = 2 / (n - 1)
        err.append(maximum_error(c4, F, 400) / d**4)
        pct.append(left_pct_error(c4, F) / d**4)
    axes[1].plot(counts, err, "o-", label="Maximum Error / Δ⁴ (Fig. 4)")
    axes[1].plot(counts, pct, "s--", label="left PCT error / Δ⁴ (Fig. 5)")
    axes[1].set_title("Figs. 4, 5: the C⁴ hole, spline", fontsize=9)
    axes[1].set_xlabel("N")
    axes[1].legend(fontsize=8)
    print("Figs. 4, 5, C⁴ hole: N, Maximum Error / Δ⁴, PCT error / Δ⁴")
    print("  " + ", ".join(f"{n}: {a:.2f}, {b:.2f}" for n, a, b in zip(counts, err, pct)))

    ellipse = analytic.shape2d("elliptic-hole")
    counts = [22, 32, 42, 62, 82, 122, 162, 242]
    print("Figs. 9, 10, elliptic hole (s = 3, r = 4): N, log(Maximum Error) / log Δ, log(PCT error) / log Δ")
    for k, marker in ((2, "o-"), (3, "s-"), (4, "^-")):
        gk, ek = [], []
        for n in counts:
            x = np.linspace(-1, 1, n)
            F = interpolate_sections(x, [ellipse.at(v) for v in x], "holder", k=k, r=4)
            d = 2 / (n - 1)
            gk.append(np.log(maximum_error(ellipse, F, 400)) / np.log(d))
            ek.append(np.log(left_pct_error(ellipse, F)) / np.log(d))
        axes[2].plot(counts, gk, marker, label=f"k = {k}")
        axes[3].plot(counts, ek, marker, label=f"k = {k}")
        print(f"  k = {k}: " + ", ".join(f"{n}: {a:.2f}, {b:.2f}" for n, a, b in zip(counts, gk, ek)))
    axes[2].set_title("Fig. 9: elliptic hole, log(Maximum Error) / log Δ", fontsize=9)
    axes[3].set_title("Fig. 10: elliptic hole, log(PCT error) / log Δ", fontsize=9)
    for ax in axes[2:]:
        ax.set_xlabel("N")
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(os.path.join(OUT, "dlm-rates.png"), dpi=90)
    plt.close(fig)


if __name__ == "__main__":
    os.makedirs(OUT, exist_ok=True)
    examples()
    rates()
