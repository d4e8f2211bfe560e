"""Analytic and random test shapes shared by the tests (not a test module)."""

import numpy as np
import shapely
from shapely.geometry import Point, Polygon, box

QUAD = 256  # segments per quarter circle: far below a pixel from the true circle


def disk(r, centre=(0.0, 0.0)):
    return Point(*centre).buffer(r, quad_segs=QUAD)


def annulus(r, R, centre=(0.0, 0.0)):
    outer = disk(R, centre)
    return outer.difference(disk(r, centre)) if r > 0 else outer


def half_annulus(r, R):
    """The survey's shell section shape: the lower half (y <= 0) of an annulus."""
    return annulus(r, R).intersection(box(-2 * R, -2 * R, 2 * R, 0.0))


def annulus_perimeter(r, R):
    return 2 * np.pi * (r + R)


def blob(rng, centre, r0, amplitude, modes=6, n=180):
    """A smooth non-convex star-shaped polygon (a randomly perturbed circle)."""
    theta = np.linspace(0, 2 * np.pi, n, endpoint=False)
    r = np.full(n, r0)
    for m in range(1, modes + 1):
        r += amplitude * rng.normal() / m * np.cos(m * theta + rng.uniform(0, 2 * np.pi))
    r = np.maximum(r, 0.2 * r0)
    return Polygon(np.column_stack([centre[0] + r * np.cos(theta), centre[1] + r * np.sin(theta)])).buffer(0)


def _rings(g):
    parts = getattr(g, "geoms", [g])
    return len(parts), sum(len(p.interiors) for p in parts)


def random_blob_with_holes(rng, feature=0.02, radius=1.0):
    """A smooth non-convex polygon with up to two holes, inside the disk of
    ``radius`` and resolved at ``feature``: opening or closing it by that
    much changes none of its parts or holes (no wall, neck or gap thinner
    than twice ``feature``, four pixels at the tests' pixel size)."""
    while True:
        c = rng.uniform(-0.2, 0.2, 2)
        s = blob(rng, c, rng.uniform(0.45, 0.7), 0.2)
        for _ in range(rng.integers(0, 3)):
            s = s.difference(blob(rng, c + rng.uniform(-0.3, 0.3, 2), rng.uniform(0.06, 0.15), 0.04))
        s = shapely.make_valid(s).buffer(-feature).buffer(2 * feature).buffer(-feature)
        inside = s.within(Point(0, 0).buffer(radius))
        opened = s.buffer(-feature).buffer(feature)
        closed = s.buffer(feature).buffer(-feature)
        if inside and s.geom_type == "Polygon" and _rings(opened) == _rings(s) == _rings(closed):
            return s


def random_star(rng, n_holes=2):
    """A sharp non-convex star polygon with star-shaped holes."""
    def star(c, rmin, rmax, n):
        ang = np.sort(rng.uniform(0, 2 * np.pi, n))
        rad = rng.uniform(rmin, rmax, n)
        return Polygon(np.column_stack([c[0] + rad * np.cos(ang), c[1] + rad * np.sin(ang)])).buffer(0)

    c = rng.uniform(-0.3, 0.3, 2)
    s = star(c, 0.3, 0.9, rng.integers(5, 14))
    for _ in range(rng.integers(0, n_holes + 1)):
        s = s.difference(star(c + rng.uniform(-0.35, 0.35, 2), 0.05, 0.2, rng.integers(3, 8)))
    return shapely.make_valid(s)
