"""Analytic set-valued functions of z: exact sections, for validation.

Every shape here knows its exact section at any z (a shapely geometry in
the section plane) and its z range, so reconstructions can be compared
with the truth at every z they produce.
"""

import math

import numpy as np
import shapely
from shapely.geometry import Point, box

from .errors import InputError
from .grid import Grid
from .section import Section
from .stack import SliceStack

__all__ = ["Shell"]

_QUAD = 256  # circle segments per quarter: far below a pixel of any grid here


def _disk(r, centre=(0.0, 0.0)):
    return Point(*centre).buffer(r, quad_segs=_QUAD) if r > 0 else shapely.Polygon()


class Shell:
    """The survey's shell between two quarter spheres (Dyn and Farkhi, §6).

    ``F(x) = {(y, z) : z <= 0, r(x) <= y^2 + z^2 <= 0.2 + r(x)}`` with
    ``r(x) = 1 - x^2`` for ``x`` in [0, 1]. The paper's x is the stack's z
    and its (y, z) plane is the section plane (x, y) here: every section is
    the lower half of an annulus with radii sqrt(1 - x^2) and
    sqrt(1.2 - x^2). The inner radius has a square-root singularity at
    x = 1, where the hole closes.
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
        """The exact section at z as a shapely geometry."""
        lo, hi = self.z_range
        if not lo <= z <= hi:
            raise InputError(f"{self.name}: z = {z!r} is outside [{lo}, {hi}]")
        r, R = self.radii(z)
        half = box(-2.0, -2.0, 2.0, 0.0)
        return _disk(R).difference(_disk(r)).intersection(half)

    def grid(self, pixel_size):
        """A grid covering every section at ``pixel_size``."""
        return Grid.covering(self.bounds, pixel_size)

    def stack(self, spacing, pixel_size, grid=None):
        """Exact sections sampled every ``spacing`` in z, rasterised."""
        lo, hi = self.z_range
        n = int(round((hi - lo) / spacing))
        if n < 1 or not math.isclose(lo + n * spacing, hi, rel_tol=0, abs_tol=1e-9 * (hi - lo)):
            raise InputError(f"{self.name}: spacing {spacing!r} does not divide the range [{lo}, {hi}]")
        grid = grid or self.grid(pixel_size)
        z = lo + spacing * np.arange(n + 1)
        return SliceStack(z, [Section.from_geometry(self.section(v), grid) for v in z])
