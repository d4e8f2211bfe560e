"""Analytic set-valued functions of z: exact sections and surfaces.

Every shape knows its exact section at any z (a shapely geometry in the
section plane), its z range and its signed distance in 3D (negative
inside; for the shell a function with the exact zero set), so a
reconstruction can be compared with the truth everywhere.
"""

from __future__ import annotations

import math

import numpy as np
import shapely
import shapely.affinity
from shapely.geometry import Point, box

from ._tolerances import SPACING_DIVIDES_RTOL
from .errors import InputError
from .grid import Grid
from .section import Section
from .stack import SliceStack

__all__ = ["Shape", "Shell", "Ball", "FlatTorus", "TwoBalls", "BallBeside", "TiltedTube", "Branch", "HollowBall",
           "Ellipsoid", "SHAPES", "shape", "Shape2D",
           "SHAPES_2D", "shape2d"]

_QUAD = 256  # circle segments per quarter: far below a pixel of any grid here

#: The most sections a shape is sampled at (``z_samples``).
MAX_SECTIONS = 10_000


def _disk(r):
    return Point(0.0, 0.0).buffer(r, quad_segs=_QUAD) if r > 0 else shapely.Polygon()


def _annulus(r, R):
    return _disk(R).difference(_disk(r)) if r > 0 else _disk(R)


class Shape:
    """An analytic solid: its exact sections by z and its signed distance.

    Each shape names itself (``name``), its z range, the bounds of every
    section and the spacing its samples take by default; the stack of its
    sections at a spacing is what the tests and ``reconstruct sample``
    reconstruct, and ``sdf`` is the truth they are measured against.
    """

    name = ""
    z_range = (0.0, 1.0)
    bounds = (-1.0, -1.0, 1.0, 1.0)  # (xmin, ymin, xmax, ymax) of every section
    spacing = 0.125  # the slice spacing of ``reconstruct sample`` unless told

    def section(self, z):
        """The exact section at z as a shapely geometry (empty outside the range)."""
        raise NotImplementedError

    def sdf(self, points):
        """Signed distance at ``points`` ((N, 3): x, y, z), negative inside."""
        raise NotImplementedError

    def grid(self, pixel_size):
        """A grid covering every section at ``pixel_size``."""
        return Grid.covering(self.bounds, pixel_size)

    def box3d(self, margin=0.05):
        """(2, 3) bounds of the solid, with a margin."""
        (xmin, ymin, xmax, ymax), (z0, z1) = self.bounds, self.z_range
        return np.array([[xmin - margin, ymin - margin, z0 - margin], [xmax + margin, ymax + margin, z1 + margin]])

    def stack_at(self, z, pixel_size=None, *, grid=None):
        """Exact sections at the given z, rasterised."""
        grid = grid or self.grid(pixel_size)
        return SliceStack(z, [Section.from_geometry(self.section(float(v)), grid) for v in z])

    def z_samples(self, spacing):
        """The z every ``spacing`` over the whole range, both ends included."""
        lo, hi = self.z_range
        if not (isinstance(spacing, (int, float)) and math.isfinite(spacing) and spacing > 0):
            raise InputError(f"{self.name}: the spacing must be a positive number, got {spacing!r}")
        if (hi - lo) / spacing > MAX_SECTIONS:
            raise InputError(f"{self.name}: spacing {spacing!r} gives more than {MAX_SECTIONS} sections over "
                             f"[{lo}, {hi}]; use a spacing of {(hi - lo) / MAX_SECTIONS:g} or more")
        n = int(round((hi - lo) / spacing))
        if n < 1 or not math.isclose(lo + n * spacing, hi, rel_tol=0, abs_tol=SPACING_DIVIDES_RTOL * (hi - lo)):
            raise InputError(f"{self.name}: spacing {spacing!r} does not divide the range [{lo}, {hi}] "
                             f"(e.g. {self.spacing!r} does)")
        return np.linspace(lo, hi, n + 1)

    def stack(self, spacing, pixel_size=None, *, grid=None):
        """Exact sections every ``spacing`` over the whole z range."""
        return self.stack_at(self.z_samples(spacing), pixel_size, grid=grid)

    def interior(self, spacing):
        """The z range where errors are judged (the whole range by default)."""
        return self.z_range

    def reference_z(self, spacing):
        """Heights at which a published figure compares sections (none here)."""
        return []

    def _check(self, z):
        lo, hi = self.z_range
        if not lo <= z <= hi:
            raise InputError(f"{self.name}: z = {z!r} is outside [{lo}, {hi}]")


class Shell(Shape):
    """The survey's shell between two quarter spheres (Dyn and Farkhi, §6).

    ``F(x) = {(y, z) : z <= 0, r(x) <= y^2 + z^2 <= 0.2 + r(x)}``,
    ``r(x) = 1 - x^2``, x in [0, 1]. The paper's x is the stack's z and its
    (y, z) plane the section plane (x, y) here: every section is the lower
    half of an annulus of radii sqrt(1 - x^2) and sqrt(1.2 - x^2). In 3D it
    is {1 <= |p|^2 <= 1.2, y <= 0, 0 <= z <= 1}. The inner radius has a
    square-root singularity at x = 1, where the hole closes.
    """

    name = "shell"
    z_range = (0.0, 1.0)
    bounds = (-math.sqrt(1.2), -math.sqrt(1.2), math.sqrt(1.2), 0.0)

    @staticmethod
    def radii(z):
        """Inner and outer radius of the section at z."""
        z = float(z)
        return math.sqrt(max(1.0 - z * z, 0.0)), math.sqrt(1.2 - z * z)

    def section(self, z):
        self._check(z)
        r, R = self.radii(z)
        return _annulus(r, R).intersection(box(-2.0, -2.0, 2.0, 0.0))

    def sdf(self, points):
        p = np.asarray(points, dtype=np.float64)
        rho = np.linalg.norm(p, axis=1)
        shell = np.maximum(rho - math.sqrt(1.2), 1.0 - rho)
        return np.maximum.reduce([shell, p[:, 1], -p[:, 2], p[:, 2] - 1.0])

    @staticmethod
    def volume_between(z0, z1):
        """Exact volume of the part with z in [z0, z1]: R^2 - r^2 = 0.2 always."""
        return 0.1 * math.pi * (z1 - z0)

    def interior(self, spacing):
        """[0.125, 0.8125]: [h, 1 - 1.5h] for the survey's h = 0.125, up to
        its last section and clear of the singularity at x = 1 (fixed, so
        that errors at different spacings are over the same part)."""
        return (0.125, 0.8125)

    def reference_z(self, spacing):
        """The survey's four sections, x = h/2 + 0.25 i (its figure: 0.0122)."""
        return [spacing / 2 + 0.25 * i for i in range(4)]


class Ball(Shape):
    """The unit ball: sections are disks of radius sqrt(1 - z^2)."""

    name = "ball"
    z_range = (-1.0, 1.0)
    bounds = (-1.0, -1.0, 1.0, 1.0)

    def section(self, z):
        self._check(z)
        return _disk(math.sqrt(max(1.0 - z * z, 0.0)))

    def sdf(self, points):
        return np.linalg.norm(np.asarray(points, dtype=np.float64), axis=1) - 1.0

    @staticmethod
    def volume_between(z0, z1):
        """Exact volume of the ball between two heights."""
        f = lambda z: z - z**3 / 3.0  # noqa: E731
        return math.pi * (f(z1) - f(z0))

    def interior(self, spacing):
        """|z| <= 0.8: the poles, where the radius has infinite slope, aside."""
        return (-0.8, 0.8)


class FlatTorus(Shape):
    """A solid torus lying flat: major radius 0.6, minor radius 0.25.

    Sections are annuli of radii 0.6 -+ sqrt(0.25^2 - z^2) that thin to a
    circle at the top and bottom; genus 1.
    """

    name = "torus"
    major, minor = 0.6, 0.25
    z_range = (-0.25, 0.25)
    bounds = (-0.85, -0.85, 0.85, 0.85)
    spacing = 0.0625

    def section(self, z):
        self._check(z)
        w = math.sqrt(max(self.minor**2 - z * z, 0.0))
        if w == 0.0:
            return shapely.Polygon()
        return _annulus(self.major - w, self.major + w)

    def sdf(self, points):
        p = np.asarray(points, dtype=np.float64)
        q = np.hypot(p[:, 0], p[:, 1]) - self.major
        return np.hypot(q, p[:, 2]) - self.minor


class TwoBalls(Shape):
    """Two overlapping balls of radius 0.6 centred at x = -0.5 and x = 0.5.

    A change of topology along z: sections are two disks for |z| > 0.33
    (sqrt(0.36 - 0.25)) and one merged, waisted section in between.
    """

    name = "twoballs"
    radius, offset = 0.6, 0.5
    z_range = (-0.6, 0.6)
    bounds = (-1.1, -0.6, 1.1, 0.6)
    spacing = 0.1

    def section(self, z):
        self._check(z)
        r = math.sqrt(max(self.radius**2 - z * z, 0.0))
        if r == 0.0:
            return shapely.Polygon()
        return shapely.union_all([Point(-self.offset, 0.0).buffer(r, quad_segs=_QUAD),
                                  Point(self.offset, 0.0).buffer(r, quad_segs=_QUAD)])

    def sdf(self, points):
        p = np.asarray(points, dtype=np.float64)
        a = np.linalg.norm(p - [-self.offset, 0.0, 0.0], axis=1)
        b = np.linalg.norm(p - [self.offset, 0.0, 0.0], axis=1)
        return np.minimum(a, b) - self.radius

    def interior(self, spacing):
        return (-0.5, 0.5)


def _ellipse(cx, cy, ax, ay):
    unit = Point(0.0, 0.0).buffer(1.0, quad_segs=_QUAD)
    return shapely.affinity.translate(shapely.affinity.scale(unit, ax, ay, origin=(0, 0)), cx, cy)


def _capped_cylinder(points, base, slope, radius, z0, z1):
    """A signed distance (exact zero set) of the cylinder of ``radius``
    about the line through ``base`` = (x, y) at z0 with dx/dz = ``slope``,
    cut by the planes z0 and z1."""
    p = np.asarray(points, dtype=np.float64)
    axis = np.array([slope, 0.0, 1.0]) / math.hypot(slope, 1.0)
    rel = p - [base[0], base[1], z0]
    along = rel @ axis
    radial = np.linalg.norm(rel - along[:, None] * axis, axis=1) - radius
    return np.maximum(radial, np.maximum(z0 - p[:, 2], p[:, 2] - z1))


class BallBeside(Shape):
    """A ball of radius 0.5 at x = -0.35 and, beside it, a small ball of
    radius 0.18 at (0.5, 0, 0.1) that ends between sections: a part with
    no counterpart in the next section (a lymph node beside an organ)."""

    name = "beside"
    big, small = (-0.35, 0.0, 0.0, 0.5), (0.5, 0.0, 0.1, 0.18)  # x, y, z, radius
    z_range = (-0.5, 0.5)
    bounds = (-0.9, -0.55, 0.75, 0.55)

    def section(self, z):
        self._check(z)
        parts = []
        for x, y, zc, r in (self.big, self.small):
            w = math.sqrt(max(r * r - (z - zc) ** 2, 0.0))
            if w > 0:
                parts.append(Point(x, y).buffer(w, quad_segs=_QUAD))
        return shapely.union_all(parts) if parts else shapely.Polygon()

    def sdf(self, points):
        p = np.asarray(points, dtype=np.float64)
        return np.minimum(*(np.linalg.norm(p - [x, y, zc], axis=1) - r for x, y, zc, r in (self.big, self.small)))

    def interior(self, spacing):
        return (-0.4, 0.4)


class TiltedTube(Shape):
    """A thin tube of radius 0.04 tilted by atan(1.5) from the z axis, from
    x = -0.75 at z = 0 to x = 0.75 at z = 1: its sections (ellipses) at a
    spacing of 0.1 or more do not overlap (a vessel or a nerve)."""

    name = "tube"
    radius, slope, start = 0.04, 1.5, -0.75
    z_range = (0.0, 1.0)
    bounds = (-0.9, -0.1, 0.9, 0.1)
    spacing = 0.1

    def section(self, z):
        self._check(z)
        stretch = math.hypot(self.slope, 1.0)  # 1 / cos of the tilt
        return _ellipse(self.start + self.slope * z, 0.0, self.radius * stretch, self.radius)

    def sdf(self, points):
        return _capped_cylinder(points, (self.start, 0.0), self.slope, self.radius, *self.z_range)


class Branch(Shape):
    """A vessel that branches: a vertical trunk of radius 0.08 up to z = 0.5
    splits into two branches of radius 0.06 tilted by atan(0.6) to either
    side, up to z = 1."""

    name = "branch"
    trunk, branch, slope, fork = 0.08, 0.06, 0.6, 0.5
    z_range = (0.0, 1.0)
    bounds = (-0.45, -0.15, 0.45, 0.15)
    spacing = 0.1

    def section(self, z):
        self._check(z)
        if z < self.fork:
            return _disk(self.trunk)
        stretch = math.hypot(self.slope, 1.0)
        parts = [_ellipse(side * self.slope * (z - self.fork), 0.0, self.branch * stretch, self.branch)
                 for side in (-1.0, 1.0)]
        if z == self.fork:
            parts.append(_disk(self.trunk))
        return shapely.union_all(parts)

    def sdf(self, points):
        trunk = _capped_cylinder(points, (0.0, 0.0), 0.0, self.trunk, 0.0, self.fork)
        arms = [_capped_cylinder(points, (0.0, 0.0), side * self.slope, self.branch, self.fork, 1.0)
                for side in (-1.0, 1.0)]
        return np.minimum(trunk, np.minimum(*arms))

    def interior(self, spacing):
        return (spacing, 1.0 - spacing)


class HollowBall(Shape):
    """The unit ball with a ball-shaped cavity of radius 0.5 at its centre:
    sections are annuli for |z| < 0.5 and disks beyond, and the cavity
    closes like a square root at z = ±0.5, between sections."""

    name = "hollow"
    cavity = 0.5
    z_range = (-1.0, 1.0)
    bounds = (-1.0, -1.0, 1.0, 1.0)

    def section(self, z):
        self._check(z)
        outer = math.sqrt(max(1.0 - z * z, 0.0))
        inner = math.sqrt(max(self.cavity ** 2 - z * z, 0.0))
        return _annulus(inner, outer) if outer > 0 else shapely.Polygon()

    def sdf(self, points):
        rho = np.linalg.norm(np.asarray(points, dtype=np.float64), axis=1)
        return np.maximum(rho - 1.0, self.cavity - rho)

    def reference_z(self, spacing):
        """Sections placed so that the cavity's poles lie midway between two."""
        return []

    def interior(self, spacing):
        return (-0.8, 0.8)


class Ellipsoid(Shape):
    """The solid ellipsoid (x/a)² + (y/b)² + (z/c)² <= 1, semi-axes ``axes``
    = (a, b, c) (default (1, 0.6, 0.8)): sections are ellipses whose area
    falls like the distance to either pole near it."""

    name = "ellipsoid"
    spacing = 0.2

    def __init__(self, axes=(1.0, 0.6, 0.8)):
        a, b, c = (float(v) for v in axes)
        if not all(math.isfinite(v) and v > 0 for v in (a, b, c)):
            raise InputError(f"ellipsoid: the semi-axes must be positive numbers, got {axes!r}")
        self.axes = (a, b, c)
        self.z_range = (-c, c)
        self.bounds = (-a, -b, a, b)

    def section(self, z):
        self._check(z)
        a, b, c = self.axes
        s = math.sqrt(max(1.0 - (z / c) ** 2, 0.0))
        return _ellipse(0.0, 0.0, a * s, b * s) if s > 0 else shapely.Polygon()

    def sdf(self, points):
        """Zero exactly on the surface (the distance along rays from the
        centre, scaled by the shortest semi-axis)."""
        p = np.asarray(points, dtype=np.float64)
        return (np.linalg.norm(p / self.axes, axis=1) - 1.0) * min(self.axes)

    def volume_between(self, z0, z1):
        """Exact volume of the part with z in [z0, z1]."""
        a, b, c = self.axes
        f = lambda z: z - z**3 / (3.0 * c * c)  # noqa: E731
        lo, hi = max(z0, -c), min(z1, c)
        return math.pi * a * b * (f(hi) - f(lo)) if hi > lo else 0.0

    def interior(self, spacing):
        c = self.axes[2]
        return (-0.8 * c, 0.8 * c)


SHAPES = {cls.name: cls for cls in (Shell, Ball, FlatTorus, TwoBalls, BallBeside, TiltedTube, Branch, HollowBall,
                                     Ellipsoid)}


def shape(name: str) -> Shape:
    """The analytic shape called ``name`` (see :data:`SHAPES`).

    Parameters
    ----------
    name : str
        A key of :data:`SHAPES`, such as ``"shell"`` or ``"ball"``.

    Returns
    -------
    shape
        A new instance of that shape.

    Examples
    --------
    >>> shape("ball").name
    'ball'
    """
    try:
        return SHAPES[name]()
    except KeyError:
        raise InputError(f"unknown shape {name!r}; known: {', '.join(sorted(SHAPES))}") from None


# -- 2D shapes given by their 1D sections (Dyn, Levin and Muzaffar) ----------


class Shape2D:
    """A set-valued function ``F : [a, b] -> finite unions of intervals``, exactly.

    Given by its boundary functions (the paper's §2.1.1): the lower and upper
    boundary of the graph and, per hole, its interval ``(c, d)`` and lower
    and upper boundaries. ``pcts`` are the exact points of change of
    topology, ``(c, g(c))`` and ``(d, g(d))`` per hole.
    """

    name = ""
    domain = (-1.0, 1.0)

    def bounds(self, x):
        """(lower, upper) of the graph at x."""
        raise NotImplementedError

    #: per hole: (c, d, lower(x), upper(x))
    holes = ()

    def at(self, x):
        """The exact section ``F(x)`` as an IntervalSet."""
        from .interpolation import section_from_boundaries

        x = float(x)
        lo, hi = self.domain
        if not lo <= x <= hi:
            raise InputError(f"{self.name}: x = {x!r} is outside [{lo!r}, {hi!r}]")
        return section_from_boundaries(*self.bounds(x), [(g(x), h(x)) for c, d, g, h in self.holes if c < x < d])

    @property
    def pcts(self):
        """(P, 2) float: the exact PCTs, by hole, left before right."""
        return np.array([(e, g(e)) for c, d, g, h in self.holes for e in (c, d)], dtype=np.float64)


def _sech(t):
    return 1.0 / np.cosh(t)


class ThreeHoles(Shape2D):
    """The paper's F_A (§3.4): three Lipschitz holes with tanh and cosh boundaries.

    The paper's printed formulas name the two boundaries of each hole the
    other way round; these are the boundaries of its Figure 1.
    """

    name = "three-holes"
    _c12 = 0.5 * (-math.acosh(1.5) - 1)
    _d12 = 0.5 * (math.acosh(1.5) - 1)
    _c3 = 0.5 * (1 - math.acosh(1.25))
    _d3 = 0.5 * (1 + math.acosh(1.25))
    holes = (
        (_c12, _d12, lambda x: -_sech(2 * x + 1), lambda x: _sech(2 * x + 1) - 4 / 3),
        (_c12, _d12, lambda x: 4 / 3 - _sech(2 * x + 1), lambda x: _sech(2 * x + 1)),
        (_c3, _d3, lambda x: 4 / 5 - _sech(2 * x - 1), lambda x: _sech(2 * x - 1) - 4 / 5),
    )

    def bounds(self, x):
        return math.tanh(x) - 1, 1 - math.tanh(x)


class SmoothHole(Shape2D):
    """The paper's C⁴ example (§4.4): ``[-e^x, e^x]`` with the hole between ``-cos(3x)/3`` and ``cos(2x)/2``."""

    name = "c4-hole"

    def __init__(self):
        from scipy.optimize import brentq

        # x_a: the root of cos(2x)/2 + cos(3x)/3 in (0.6, 0.7), to rounding
        xa = brentq(lambda x: math.cos(2 * x) / 2 + math.cos(3 * x) / 3, 0.6, 0.7, xtol=1e-15, rtol=1e-15)
        self.holes = ((-xa, xa, lambda x: -np.cos(3 * x) / 3, lambda x: np.cos(2 * x) / 2),)

    def bounds(self, x):
        return -math.exp(x), math.exp(x)


class EllipticHole(Shape2D):
    """The paper's Hölder example (§5.4): ``[-3/2, 3/2]`` with the hole ``|y| < sqrt(1 - 4x²)``."""

    name = "elliptic-hole"
    holes = ((-0.5, 0.5, lambda x: -np.sqrt(np.clip(1 - 4 * x * x, 0, None)),
              lambda x: np.sqrt(np.clip(1 - 4 * x * x, 0, None))),)

    def bounds(self, x):
        return -1.5, 1.5


SHAPES_2D = {cls.name: cls for cls in (ThreeHoles, SmoothHole, EllipticHole)}


def shape2d(name: str) -> Shape2D:
    """The 2D shape called ``name`` (see :data:`SHAPES_2D`).

    Parameters
    ----------
    name : str
        A key of :data:`SHAPES_2D`.

    Returns
    -------
    Shape2D
        A new instance of that shape.
    """
    try:
        return SHAPES_2D[name]()
    except KeyError:
        raise InputError(f"unknown 2D shape {name!r}; known: {', '.join(sorted(SHAPES_2D))}") from None
