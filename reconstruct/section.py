"""2D cross-sections: compact sets sampled on a pixel grid.

A :class:`Section` is the set of pixel centres of a :class:`~reconstruct.Grid`
where its mask is true. Polygons come in by pixel-centre inclusion and go
out as the marching-squares contour at level 1/2, which separates inside
from outside centres; so the round trip polygon -> section -> polygon ->
section is exact, and the outgoing polygon keeps holes and islands.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import shapely
from skimage import measure

from . import _average2d, _kernels, _links
from ._average2d import Edge
from ._distance import compiled
from ._label import label
from ._tolerances import RASTER_RTOL, RING_SIMPLIFY
from .errors import InputError
from .grid import Grid

if TYPE_CHECKING:
    from collections.abc import Sequence

    from numpy.typing import ArrayLike, NDArray

__all__ = ["Section", "nest_rings", "valid_polygons"]

# Foreground is 4-connected and background 8-connected (``label``'s
# ``diagonal``), the pairing that makes components and holes of a pixel set
# well defined, and the one marching squares uses with
# ``fully_connected="low"``.


class Section:
    """A compact set in a plane, sampled at the pixel centres of a grid.

    Parameters
    ----------
    mask : (ny, nx) bool
        True at the pixel centres that belong to the set. Integer arrays of
        zeros and ones are accepted.
    grid : Grid
        The grid; ``mask.shape`` must equal ``grid.shape``.

    Notes
    -----
    Empty sections are legal values; the metric average refuses them.
    Sections are immutable (the mask is a read-only copy).

    Examples
    --------
    >>> from shapely.geometry import box
    >>> from reconstruct import Grid
    >>> grid = Grid.covering((0, 0, 1, 1), 0.25, margin=0)
    >>> section = Section.from_geometry(box(0, 0, 1, 1), grid)
    >>> int(section.mask.sum()), section.n_components()
    (25, 1)
    """

    # _edge: how far the boundary pixels' centres lie inside the true
    # boundary, when known (an _average2d.Edge), or None: what the pixels
    # lose of a polygon, kept so that repeated averages do not drift.
    # _polygon: the polygon a section was made from, until an average first
    # asks for its edge (most such sections are only ever compared).
    __slots__ = ("_mask", "_grid", "_edge", "_polygon")

    def __init__(self, mask: ArrayLike, grid: Grid) -> None:
        if not isinstance(grid, Grid):
            raise InputError(f"Section: grid must be a Grid, got {type(grid).__name__}")
        m = np.asarray(mask)
        if m.dtype != bool:
            if m.dtype.kind not in "iu" or (m.size and not np.isin(m, (0, 1)).all()):
                raise InputError(f"Section: mask must be boolean (or 0/1 integers), got dtype {m.dtype}")
            m = m.astype(bool)
        if m.shape != grid.shape:
            raise InputError(f"Section: mask shape {m.shape} does not match the grid shape {grid.shape}")
        m = m.copy()
        m.flags.writeable = False
        self._mask = m
        self._grid = grid
        self._edge = None
        self._polygon = None

    @classmethod
    def _wrap(cls, mask, grid, edge=None):
        """Take ownership of a freshly computed bool mask (and its Edge, if
        known), without checks."""
        obj = cls.__new__(cls)
        mask.flags.writeable = False
        obj._mask = mask
        obj._grid = grid
        obj._edge = edge
        obj._polygon = None
        return obj

    @classmethod
    def from_geometry(cls, geom: shapely.Geometry, grid: Grid) -> Section:
        """Rasterise a shapely polygon by pixel-centre inclusion.

        Parameters
        ----------
        geom : shapely Polygon, MultiPolygon or GeometryCollection of them
            In physical ``(x, y)``; holes and islands inside holes are kept
            and ring winding does not matter. Points on the boundary are in
            (sections are closed sets).
        grid : Grid

        Returns
        -------
        Section

        Raises
        ------
        ValueError
            If ``geom`` is not polygonal or not valid (the message gives
            shapely's reason, e.g. a self-intersection and where).
        """
        if not isinstance(geom, shapely.Geometry):
            raise InputError(f"Section.from_geometry: expected a shapely geometry, got {type(geom).__name__}")
        mask = np.zeros(grid.shape, dtype=bool)
        if geom.is_empty:
            return cls._wrap(mask, grid)
        polygonal = shapely.get_type_id(shapely.get_parts(geom))
        if not np.isin(polygonal, (3, 6)).all():
            raise InputError(f"Section.from_geometry: expected polygons, got a {geom.geom_type}")
        if not geom.is_valid:
            raise InputError(f"Section.from_geometry: invalid polygon: {shapely.is_valid_reason(geom)}")
        window = _window(grid, geom.bounds)
        if window is None:
            return cls._wrap(mask, grid)
        (rows, cols), (x, y) = window
        mask[rows, cols] = _covered(geom, x[0], y[:, 0])
        geom = _keep_small_parts(mask, geom, grid)
        out = cls._wrap(mask, grid)
        out._polygon = geom
        return out

    def _known_edge(self):
        """The section's Edge, or None; for a section made from a polygon,
        the exact depths of its boundary centres, measured on first use."""
        if self._edge is None and self._polygon is not None:
            self._set_edge(_polygon_edge(self._mask, self._polygon, self._grid))
        return self._edge

    def _set_edge(self, edge):
        self._edge = edge
        self._polygon = None

    @staticmethod
    def _measure_edges(sections, workers):
        """Measure the Edges of the sections from polygons that have none
        yet, as tasks on ``workers`` (a
        :class:`~reconstruct._workers.Workers`): each costs about an
        average, and in the calling process they would be serial."""
        pending = list({id(s): s for s in sections if s._edge is None and s._polygon is not None}.values())
        if not pending:
            return
        edges = workers.map_batches(_polygon_edges, [(s._mask, s._polygon, s._grid) for s in pending],
                                    sum(s._mask.size for s in pending))
        for s, edge in zip(pending, edges):
            s._set_edge(edge)

    @property
    def mask(self) -> NDArray[np.bool_]:
        """mask : (ny, nx) bool, read-only."""
        return self._mask

    @property
    def grid(self) -> Grid:
        """grid : Grid."""
        return self._grid

    @property
    def is_empty(self) -> bool:
        """bool, whether no pixel belongs to the set."""
        return not self._mask.any()

    def area(self) -> float:
        """Area in physical units: the number of pixels times the pixel area.

        Returns
        -------
        float
        """
        return float(np.count_nonzero(self._mask)) * self._grid.pixel_area

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(4,) tuple of float, ``(xmin, ymin, xmax, ymax)`` of the pixel squares.

        All NaN for an empty section, as shapely does.
        """
        rows = np.flatnonzero(self._mask.any(axis=1))
        if rows.size == 0:
            return (np.nan,) * 4
        cols = np.flatnonzero(self._mask.any(axis=0))
        (dy, dx), (y0, x0) = self._grid.spacing, self._grid.origin
        return (x0 + (cols[0] - 0.5) * dx, y0 + (rows[0] - 0.5) * dy,
                x0 + (cols[-1] + 0.5) * dx, y0 + (rows[-1] + 0.5) * dy)

    def n_components(self) -> int:
        """Number of connected components (4-connected pixels).

        Returns
        -------
        int
        """
        return label(self._mask, diagonal=False)[1]

    def holes(self) -> NDArray[np.int64]:
        """Components of the complement that do not touch the grid border.

        Returns
        -------
        sizes : (h,) int64
            Number of pixels in each hole (8-connected background).
        """
        _, inner, sizes = hole_labels(self._mask)
        return sizes[inner]

    def to_geometry(self) -> shapely.Polygon | shapely.MultiPolygon:
        """The section as polygons: the marching-squares contour at level 1/2.

        Returns
        -------
        shapely Polygon or MultiPolygon
            Valid, with holes and islands kept, in physical ``(x, y)``; an
            empty Polygon for an empty section. Its boundary passes halfway
            between inside and outside pixel centres, so
            ``Section.from_geometry(S.to_geometry(), S.grid) == S``.
        """
        if self.is_empty:
            return shapely.Polygon()
        padded = np.pad(self._mask, 1).astype(np.float32)
        contours = measure.find_contours(padded, 0.5, fully_connected="low")
        rings = []
        for c in contours:
            x, y = self._grid.to_xy(c[:, 0] - 1.0, c[:, 1] - 1.0)
            rings.append(shapely.linearrings(np.column_stack([x, y])))
        return nest_rings(rings, tolerance=RING_SIMPLIFY * min(self._grid.spacing))

    def __eq__(self, other):
        if not isinstance(other, Section):
            return NotImplemented
        return self._grid == other._grid and np.array_equal(self._mask, other._mask)

    def __hash__(self):
        return hash((self._grid, self._mask.tobytes()))

    def __repr__(self):
        n = np.count_nonzero(self._mask)
        return f"Section({n} of {self._mask.size} pixels, area={self.area():.6g}, grid={self._grid!r})"

    def _check_compatible(self, other, name):
        if self._grid != other._grid:
            raise InputError(f"{name}: sections are on different grids ({self._grid} and {other._grid})")


def topology(mask):
    """``(parts, holes)`` of a mask, as :meth:`Section.n_components` and
    :meth:`Section.holes` count them, on its bounding box with a border:
    outside the box all is background, joined to the grid's border."""
    rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    if rows.size == 0:
        return 0, 0
    box = np.pad(mask[rows[0]:rows[-1] + 1, cols[0]:cols[-1] + 1], 1)
    # The holes, 8-connected components of the background but the outside,
    # are the parts less the Euler number of the 4-connected set: one pass
    # over the box, with no labelling of the background.
    parts = label(box, diagonal=False)[1]
    return parts, parts - _euler_number_4(box)


@compiled("i8(b1[:, ::1])")
def _euler_number_4(box):
    # Gray's bit quads: (Q1 - Q3 + 2 QD) / 4 over the 2 x 2 windows, with
    # Q1, Q3 the windows of one and three pixels of the set and QD those of
    # two diagonal ones. Every window that meets the set lies in the box,
    # whose border is background.
    q1 = q3 = qd = 0
    for i in range(box.shape[0] - 1):
        for j in range(box.shape[1] - 1):
            a, b, c, d = box[i, j], box[i, j + 1], box[i + 1, j], box[i + 1, j + 1]
            n = int(a) + int(b) + int(c) + int(d)
            if n == 1:
                q1 += 1
            elif n == 3:
                q3 += 1
            elif n == 2 and a == d:
                qd += 1
    return (q1 - q3 + 2 * qd) // 4


def hole_labels(mask):
    """The holes of a bool mask: the components of its complement
    (8-connected) that do not touch the grid border.

    Returns
    -------
    labels : (ny, nx) int
        The complement's components, 1-based (0 on the mask).
    inner : (h,) int
        The labels of the holes.
    sizes : (n + 1,) int64
        Pixels of every label.
    """
    labels, n = label(~mask, diagonal=True)
    if n == 0:
        return labels, np.zeros(0, dtype=np.int64), np.zeros(1, dtype=np.int64)
    border = np.unique(np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]]))
    sizes = np.bincount(labels.ravel(), minlength=n + 1)
    return labels, np.setdiff1d(np.arange(1, n + 1), border), sizes


def from_geometry_near(geom, grid, mask, band):
    """``Section.from_geometry(geom, grid)`` for polygons known to sample
    like ``mask`` outside ``band`` (both bool masks on the grid): only the
    band's pixel centres are tested. For a contour moved by a few pixels,
    the band along it is a small part of the window the polygon spans.

    Parts of ``geom`` that cover no pixel centre are not given one, as
    :meth:`Section.from_geometry` gives them: the caller keeps what it
    needs from ``mask``.
    """
    if not geom.is_valid:
        raise InputError(f"from_geometry_near: invalid polygon: {shapely.is_valid_reason(geom)}")
    out = mask & ~band
    rows, cols = np.flatnonzero(band.any(axis=1)), np.flatnonzero(band.any(axis=0))
    if rows.size and not geom.is_empty:
        # By scanlines over the band's box: its rows and the contour's
        # crossings cost less than a point-in-polygon test at every centre.
        box = slice(rows[0], rows[-1] + 1), slice(cols[0], cols[-1] + 1)
        x, y = grid.to_xy(np.arange(box[0].start, box[0].stop), np.arange(box[1].start, box[1].stop))
        out[box] |= _covered(geom, x, y) & band[box]
    section = Section._wrap(out, grid)
    if not geom.is_empty:
        section._polygon = geom
    return section


def boundary_points(section):
    """The boundary of a Section to sub-pixel accuracy, one point per
    boundary pixel: exact for a section made from polygons (and averages
    of such sections), else estimated from the pixels.

    Returns
    -------
    points : (n, 2) float
        Physical ``(x, y)``.
    normals : (n, 2) float
        Outward unit normals, ``(x, y)``.
    pixels : (n, 2) int
        Row and column of the boundary pixel each point belongs to.
    """
    ei, ej, i, j, ny, nx = _average2d.boundary_points(section.mask, section._known_edge(), section.grid.spacing)
    x, y = section.grid.to_xy(i, j)
    return np.column_stack([x, y]), np.column_stack([nx, ny]), np.column_stack([ei, ej])


def valid_polygons(geom: shapely.Geometry) -> shapely.Geometry:
    """``geom`` made valid (shapely's ``make_valid``: a ring that touches or
    crosses itself encloses its area by the even-odd rule), its polygonal
    parts only, as one geometry (an empty polygon for none).

    Parameters
    ----------
    geom : shapely geometry

    Returns
    -------
    shapely Polygon or MultiPolygon
        ``geom`` itself where it is a valid polygon or multipolygon.

    Examples
    --------
    >>> bowtie = shapely.Polygon([(0, 0), (2, 2), (2, 0), (0, 2)])
    >>> valid_polygons(bowtie).area
    2.0
    """
    if geom.is_valid and geom.geom_type in ("Polygon", "MultiPolygon"):
        return geom
    parts = [g for g in shapely.get_parts(shapely.make_valid(geom)) if g.geom_type in ("Polygon", "MultiPolygon")]
    return shapely.union_all(parts) if parts else shapely.Polygon()


def nest_rings(rings: Sequence[shapely.LinearRing], tolerance: float | None
               ) -> shapely.Polygon | shapely.MultiPolygon:
    """Polygons from disjoint closed rings, by depth.

    A ring inside an even number of rings is a shell; inside an odd number,
    a hole of the smallest ring around it. Rings from marching squares
    never cross, so one vertex tells what contains a ring.

    Parameters
    ----------
    rings : sequence of shapely LinearRing
        At least one; disjoint.
    tolerance : float or None
        Simplifies the rings first (in their units); None: they stay as
        they are.

    Returns
    -------
    shapely Polygon or MultiPolygon
        The parts largest first.

    Examples
    --------
    >>> square = lambda r: shapely.LinearRing([(-r, -r), (r, -r), (r, r), (-r, r)])
    >>> ring = nest_rings([square(2), square(1)], None)
    >>> ring.geom_type, ring.area
    ('Polygon', 12.0)
    """
    rings = np.array(rings)
    if tolerance is not None:
        # Drop the collinear midpoints of straight runs; the tolerance is far
        # below the 0.35 pixel clearance between the contour and any centre.
        rings = shapely.simplify(rings, tolerance)
    polys = shapely.polygons(rings)
    inner, outer = shapely.STRtree(polys).query(shapely.get_point(rings, 0), predicate="within")
    depth = np.bincount(inner, minlength=len(polys))
    holes = {k: [] for k in np.flatnonzero(depth % 2 == 0)}
    for k, o in zip(inner, outer):
        if depth[k] % 2 == 1 and depth[o] == depth[k] - 1:
            holes[o].append(rings[k])
    parts = sorted((shapely.Polygon(rings[k], h) for k, h in holes.items()), key=lambda p: -p.area)
    return parts[0] if len(parts) == 1 else shapely.MultiPolygon(parts)


def _window(grid, bounds):
    """The pixels around ``bounds`` (xmin, ymin, xmax, ymax) on ``grid``:
    ``((rows, cols), (x, y))``, slices and their centres' coordinates, or
    None where the box misses the grid."""
    xmin, ymin, xmax, ymax = bounds
    i0, j0 = grid.to_index(xmin, ymin)
    i1, j1 = grid.to_index(xmax, ymax)
    rows = slice(max(0, int(np.floor(i0))), min(grid.shape[0], int(np.ceil(i1)) + 1))
    cols = slice(max(0, int(np.floor(j0))), min(grid.shape[1], int(np.ceil(j1)) + 1))
    if rows.start >= rows.stop or cols.start >= cols.stop:
        return None
    centres = grid.to_xy(np.arange(rows.start, rows.stop)[:, None], np.arange(cols.start, cols.stop)[None, :])
    return (rows, cols), centres


def _covered(geom, xc, yc):
    """``shapely.intersects_xy(geom, x, y)`` at every ``(xc[j], yc[i])``, a
    (len(yc), len(xc)) bool array, for a valid polygonal ``geom`` and
    increasing ``xc``, ``yc``: by scanlines, so the cost is the rows, the
    edges' crossings and the pixels, not pixels times edges.

    A row's crossings with every ring, sorted, pair up into the spans
    inside (the even-odd rule, with each edge holding its lower end and not
    its upper one, so that a vertex on the row counts once). Centres that
    may lie on the boundary, within ``tol`` of a crossing, of a vertex or
    of an edge as flat as ``tol``, are left to shapely's exact predicate.
    """
    coords, a, b = _ring_edges(geom)
    ny, nx = len(yc), len(xc)
    if not len(a) or not ny or not nx:
        return np.zeros((ny, nx), dtype=bool)
    tol = RASTER_RTOL * (1.0 + float(np.abs(coords).max()))
    lo, hi = np.minimum(a[:, 1], b[:, 1]), np.maximum(a[:, 1], b[:, 1])
    r0, r1 = np.searchsorted(yc, lo, "left"), np.searchsorted(yc, hi, "left")  # rows lo <= y < hi
    edge, row = _ranges(r0, r1)
    (xa, ya), (xb, yb) = a[edge].T, b[edge].T
    x = xa + (yc[row] - ya) * (xb - xa) / (yb - ya)
    order = np.lexsort((x, row))
    row, x = row[order], x[order]
    left, right, span_row = x[0::2], x[1::2], row[0::2]
    c0, c1 = np.searchsorted(xc, left, "right"), np.searchsorted(xc, right, "left")  # left < x < right
    full = c0 < c1
    out = np.zeros((ny, nx), dtype=bool)
    _fill_spans(out, *(np.ascontiguousarray(v[full], np.int64) for v in (span_row, c0, c1)))
    # The rule settles every centre off the boundary; those that may be on
    # it are beside a crossing (the float crossing may be off by rounding),
    # at a vertex (a top or bottom one makes no crossing on its row) or on
    # an edge as flat as the tolerance (none at all).
    crossing, col = _ranges(np.searchsorted(xc, x - tol, "left"), np.searchsorted(xc, x + tol, "right"))
    flat = np.abs(b[:, 1] - a[:, 1]) <= tol
    x0 = np.concatenate([coords[:, 0], np.minimum(a[flat, 0], b[flat, 0])]) - tol
    x1 = np.concatenate([coords[:, 0], np.maximum(a[flat, 0], b[flat, 0])]) + tol
    y0 = np.concatenate([coords[:, 1], lo[flat]]) - tol
    y1 = np.concatenate([coords[:, 1], hi[flat]]) + tol
    box, box_row = _ranges(np.searchsorted(yc, y0, "left"), np.searchsorted(yc, y1, "right"))
    pair, box_col = _ranges(np.searchsorted(xc, x0[box], "left"), np.searchsorted(xc, x1[box], "right"))
    near = np.unique(np.concatenate([row[crossing] * nx + col, box_row[pair] * nx + box_col]))
    if near.size:
        i, j = np.divmod(near, nx)
        shapely.prepare(geom)
        out[i, j] = shapely.intersects_xy(geom, xc[j], yc[i])
    return out


def _ring_edges(geom):
    """The vertices of every ring of a polygonal ``geom``, (n, 2), and its
    edges as their ``(starts, ends)``, each (e, 2) float64, C-ordered."""
    coords, ring = shapely.get_coordinates(shapely.get_rings(shapely.get_parts(geom)), return_index=True)
    same = ring[1:] == ring[:-1]
    return coords, np.ascontiguousarray(coords[:-1][same]), np.ascontiguousarray(coords[1:][same])


@compiled("void(b1[:, ::1], i8[::1], i8[::1], i8[::1])")
def _fill_spans(out, rows, starts, stops):
    # The spans of a row are disjoint (they pair sorted crossings), so
    # filling each is the even-odd rule.
    for k in range(rows.size):
        out[rows[k], starts[k]:stops[k]] = True


def _ranges(start, stop):
    """``(k, v)``: every ``v`` in ``range(start[k], stop[k])``, with its ``k``."""
    n = np.maximum(stop - start, 0)
    k = np.repeat(np.arange(len(start)), n)
    return k, np.repeat(start, n) + np.arange(int(n.sum())) - np.repeat(np.cumsum(n) - n, n)


def _keep_small_parts(mask, geom, grid):
    """Give every part of ``geom`` that covers no pixel centre its nearest
    pixel, in ``mask`` (in place), so that no part of a section vanishes
    at one pixel size and not at another. Returns the geometry the mask
    now samples: ``geom`` with those pixels' cells added, so that the
    boundary depths measured from it stay those of a polygon holding
    every pixel centre of the mask."""
    parts = shapely.get_parts(geom)
    if len(parts) == 1 and mask.any():
        return geom
    cells = []
    for part in parts:
        window = _window(grid, part.bounds)
        if window is not None and _covered(part, window[1][0][0], window[1][1][:, 0]).any():
            continue
        px, py = shapely.get_coordinates(part.point_on_surface())[0]
        i, j = grid.to_index(px, py)
        i = min(max(int(round(float(i))), 0), grid.shape[0] - 1)
        j = min(max(int(round(float(j))), 0), grid.shape[1] - 1)
        mask[i, j] = True
        cx, cy = grid.to_xy(i, j)
        hy, hx = grid.spacing[0] / 2, grid.spacing[1] / 2
        cells.append(shapely.box(float(cx) - hx, float(cy) - hy, float(cx) + hx, float(cy) + hy))
    return shapely.union_all([geom, *cells]) if cells else geom


def _polygon_edge(mask, polygon, grid):
    """The Edge of the section ``mask`` made from ``polygon``: the exact
    depths of its boundary centres."""
    _, starts, ends = _ring_edges(polygon)
    reach = float(max(grid.spacing))

    def depth(ei, ej, ny, nx):
        x, y = grid.to_xy(ei, ej)
        out = _edge_distances(np.ascontiguousarray(x), np.ascontiguousarray(y), starts, ends, reach)
        far = np.flatnonzero(np.isnan(out))
        if far.size:
            # Beyond the reach of the cells (a centre at the grid's border
            # of a polygon that goes on past it): through a tree of the edges.
            edges = shapely.STRtree(shapely.linestrings(np.stack([starts, ends], axis=1)))
            (which, _), d = edges.query_nearest(shapely.points(x[far], y[far]), return_distance=True,
                                                all_matches=False)
            out[far[which]] = d
        return out

    return Edge.of(mask, depth, grid.spacing)


@compiled("f8(f8, f8, f8, f8, f8, f8)", error_model="numpy")
def _point_to_segment(px, py, ax, ay, bx, by):
    # GEOS's Distance::pointToSegment, operation for operation, in IEEE
    # arithmetic as GEOS's: an edge too short for its squared length
    # (under 1e-154) divides by zero into an infinite r.
    if ax == bx and ay == by:
        return np.sqrt((px - ax) * (px - ax) + (py - ay) * (py - ay))
    len2 = (bx - ax) * (bx - ax) + (by - ay) * (by - ay)
    r = ((px - ax) * (bx - ax) + (py - ay) * (by - ay)) / len2
    if r <= 0.0:
        return np.sqrt((px - ax) * (px - ax) + (py - ay) * (py - ay))
    if r >= 1.0:
        return np.sqrt((px - bx) * (px - bx) + (py - by) * (py - by))
    s = ((ay - py) * (bx - ax) - (ax - px) * (by - ay)) / len2
    return abs(s) * np.sqrt(len2)


@compiled("void(f8[:, ::1], f8[:, ::1], f8, f8, i8, i8, f8, i8[::1], i8[::1], b1)")
def _list_edges(starts, ends, x0, y0, nx, ny, side, count, members, fill):
    # Every edge in the cells (of ``side``) its samples fall in, at most
    # ``side`` apart along its part within the cells: counted
    # (``count[cell + 1]``), or with ``fill``, listed in ``members`` from
    # the cells' starts in ``count``, which it moves on.
    x1, y1 = x0 + nx * side, y0 + ny * side
    for e in range(starts.shape[0]):
        ax, ay, bx, by = starts[e, 0], starts[e, 1], ends[e, 0], ends[e, 1]
        lo, hi = 0.0, 1.0  # the edge's part within the cells (Liang-Barsky)
        for a, d, low, high in ((ax, bx - ax, x0, x1), (ay, by - ay, y0, y1)):
            if d == 0.0:
                if a < low or a > high:
                    hi = -1.0
            else:
                t0, t1 = (low - a) / d, (high - a) / d
                lo, hi = max(lo, min(t0, t1)), min(hi, max(t0, t1))
        if lo > hi:
            continue
        steps = int(np.ceil(np.hypot(bx - ax, by - ay) * (hi - lo) / side))
        last = -1
        for k in range(steps + 1):
            f = lo + (hi - lo) * (k / steps if steps else 0.0)
            cx = int(np.floor((ax + f * (bx - ax) - x0) / side))
            cy = int(np.floor((ay + f * (by - ay) - y0) / side))
            if cx < 0 or cy < 0 or cx >= nx or cy >= ny or cy * nx + cx == last:
                continue
            last = cy * nx + cx
            if fill:
                members[count[last]] = e
                count[last] += 1
            else:
                count[last + 1] += 1


@compiled("f8[::1](f8[::1], f8[::1], f8[:, ::1], f8[:, ::1], f8)")
def _edge_distances(x, y, starts, ends, reach):
    # The distance from every point to its nearest edge, where that is at
    # most ``reach`` (NaN elsewhere), in GEOS's arithmetic, so that it is
    # what shapely measures bit for bit. The edges are listed in square
    # cells of side ``cell`` (``reach``, or more where the points are few
    # for their box, so that the cells number about four per point) by
    # samples at most ``cell`` apart. An edge within ``reach`` of a point
    # has a sample within 1.5 ``cell`` of it: in the 5 x 5 cells about the
    # point's.
    out = np.full(x.size, np.nan)
    if x.size == 0 or starts.shape[0] == 0:
        return out
    width, height = x.max() - x.min(), y.max() - y.min()
    cell = max(reach, np.sqrt(width * height / (4.0 * x.size)))
    x0, y0 = x.min() - 2.0 * cell, y.min() - 2.0 * cell
    nx = int((width + 4.0 * cell) / cell) + 1
    ny = int((height + 4.0 * cell) / cell) + 1
    start = np.zeros(ny * nx + 1, np.int64)
    _list_edges(starts, ends, x0, y0, nx, ny, cell, start, start[:0], False)
    for c in range(ny * nx):
        start[c + 1] += start[c]
    members = np.empty(start[ny * nx], np.int64)
    fill = start[:-1].copy()
    _list_edges(starts, ends, x0, y0, nx, ny, cell, fill, members, True)
    for p in range(x.size):
        px, py = x[p], y[p]
        cx, cy = int(np.floor((px - x0) / cell)), int(np.floor((py - y0) / cell))
        best = np.inf
        for gy in range(max(cy - 2, 0), min(cy + 3, ny)):
            for gx in range(max(cx - 2, 0), min(cx + 3, nx)):
                for m in range(start[gy * nx + gx], start[gy * nx + gx + 1]):
                    e = members[m]
                    best = min(best, _point_to_segment(px, py, starts[e, 0], starts[e, 1], ends[e, 0], ends[e, 1]))
        if best <= reach:
            out[p] = best
    return out


def _polygon_edges(items):
    """``[_polygon_edge(mask, polygon, grid) for mask, polygon, grid in items]``."""
    return [_polygon_edge(*item) for item in items]

# --- kernels: what reconstruct.average dispatches to for Sections ----------------


def _metric_average(A, B, t):
    mask, edge = _average2d.metric_average((A.mask, A._known_edge()), (B.mask, B._known_edge()), t,
                                           A.grid.spacing)
    return Section._wrap(mask, A.grid, edge)


def _linked_average(A, B, t, link_distance):
    a, b = (A.mask, A._known_edge()), (B.mask, B._known_edge())
    linked = _linked_pair(a, b, _links.parts_of(A.mask), _links.parts_of(B.mask), t, A.grid.spacing, link_distance)
    if linked is not None:
        return Section._wrap(linked, A.grid)
    mask, edge = _average2d.metric_average(a, b, t, A.grid.spacing)
    return Section._wrap(mask, A.grid, edge)


def _linked_pair(a, b, pa, pb, t, spacing, link_distance):
    """The average of two ``(mask, edge)`` sets part by part, or None
    where the plain metric average of the whole sets is the answer
    (:mod:`reconstruct._links`)."""
    if a[0] is b[0]:
        return None
    found = _links.groups(pa, pb, spacing, link_distance)
    if not _links.needs_links(pa, pb, found, spacing):
        return None
    return _links.linked_average(a[0], b[0], pa, pb, found, t, spacing)


def _minkowski_average(A, B, t):
    return Section._wrap(_average2d.minkowski_average(A.mask, B.mask, t), A.grid)


_kernels.compatible.register(Section, lambda A, B, name: A._check_compatible(B, name))
_kernels.metric.register(Section, _metric_average)
_kernels.linked.register(Section, _linked_average)
_kernels.minkowski.register(Section, _minkowski_average)
_kernels.hausdorff.register(Section, lambda A, B: _average2d.hausdorff(A.mask, B.mask, A.grid.spacing))
_kernels.directed.register(Section, lambda A, B: _average2d.directed_hausdorff(A.mask, B.mask, A.grid.spacing))


#: Output sets per task of a spline step (even, so that spans start at an
#: input set). A set at a cut has its boundary model built in both tasks;
#: a span this long keeps that to a few per cent of the builds and still
#: gives workers enough tasks to share.
_SPAN = 16


def _metric_spline_step(sets, m, workers=None, link_distance=None):
    """One step of the degree-m spline scheme on Sections by metric
    averages: the linear refinement ``F_0, F_0 ⊕ F_1, F_1, ...`` and then
    m − 1 rounds of averaging consecutive pairs, all with weight 1/2
    (:mod:`reconstruct.subdivision`); the 2n − m sets that come out. With
    a ``link_distance`` the averages are linked ones (part by part, see
    :mod:`reconstruct._links`); with None, plain metric averages.

    The step runs as tasks on ``workers`` (a
    :class:`~reconstruct._workers.Workers`), each task every round for one
    span of ``_SPAN`` output sets, from the input sets that span needs: the
    sets between the rounds stay in the task, neither sent back nor waited
    for. Every set's boundary model is built on the box of its neighbours
    in the span (in the first round, the input sets beside the span too),
    and ties between equidistant nearest points can fall the other way on
    another box; so for the rounds after the first the spans are the same
    however many workers there are, and the result is too. A linear step
    has no later round, and its spans share the pairs evenly among the
    workers. Spans start at an input set, so for Chaikin no average is
    computed in two tasks. A set paired with itself is its own average,
    and an input set that comes out is the same object.
    """
    first = sets[0]
    for s in sets[1:]:
        _kernels.check_same_kind(first, s, "metric_average")
    n = len(sets)
    count = 2 * n - m
    if count <= 0:
        return []
    # Identity classes: one number for one set object repeated.
    ids = []
    for i, s in enumerate(sets):
        ids.append(ids[-1] if i and s is sets[i - 1] else i)
    # Spans of a fixed length, wherever and on however many workers they
    # run, but for a linear step (see above).
    work = n * first.grid.shape[0] * first.grid.shape[1]
    if m == 1 and n > 1:
        # A linear step is one round, whose models see the input sets
        # beside their task: its result does not depend on the cuts, which
        # then share the pairs evenly among the workers.
        pieces = [(0, n - 1)] if workers is None else workers.split(n - 1, work, most=_SPAN // 2)
        cuts = [2 * a for a, _ in pieces] + [count]
    else:
        cuts = list(range(0, count, _SPAN)) + [count]
    if workers is not None:
        Section._measure_edges(sets, workers)
    tasks = []
    for p, q in zip(cuts, cuts[1:]):
        lo, hi = p // 2, (q + m - 1) // 2 + 1  # the input sets of output positions [p, q)
        beside = [sets[k].mask if 0 <= k < n else None for k in (lo - 1, hi)]
        tasks.append(([(s.mask, s._known_edge()) for s in sets[lo:hi]], p - 2 * lo, q - p, ids[lo:hi], *beside))
    parallel = workers is not None and len(workers.split(len(tasks), work)) > 1
    run = workers.map if parallel else lambda fn, ts, *a: [fn(x, *a) for x in ts]
    results = run(_metric_spline_span, tasks, m, first.grid.spacing, link_distance)
    out = []
    for outputs in results:
        made = {}
        for key, value in outputs:
            if key[0] == "in":
                out.append(sets[key[1]])
            else:
                if key not in made:
                    made[key] = Section._wrap(value[0], first.grid, value[1])
                out.append(made[key])
    return out


def _metric_spline_span(task, m, spacing, link_distance):
    """Every round of one spline step for output positions ``[start,
    start + length)`` of the task's input sets (see
    :func:`_metric_spline_step`), as ``(key, (mask, edge) or None)``."""
    items, start, length, ids, before, after = task
    values = {("in", i): item for i, item in zip(ids, items)}
    keys = [("in", i) for i in ids]
    parts = {}
    halves = _metric_round(values, keys, ("h",), spacing, link_distance, parts, (before, after))
    keys = [k for pair in zip(keys, halves) for k in pair] + keys[-1:]
    keys = keys[start:start + length + m - 1]
    for r in range(1, m):
        keys = _metric_round(values, keys, ("r", r), spacing, link_distance, parts)
        values = {k: values[k] for k in set(keys)}  # the sets of earlier rounds go
        parts = {k: parts[k] for k in set(keys).intersection(parts)}
    return [(k, None if k[0] == "in" else values[k]) for k in keys]


def _linked_into(values, keys, out, j, spacing, link_distance, parts):
    """Whether pair ``j`` of a round was averaged part by part (then its
    average is in ``values``); False for a pair the plain metric average
    takes, and for every pair without ``link_distance``."""
    if link_distance is None:
        return False
    a, b = keys[j], keys[j + 1]
    for name in (a, b):
        if name not in parts:
            parts[name] = _links.parts_of(values[name][0])
    linked = _linked_pair(values[a], values[b], parts[a], parts[b], 0.5, spacing, link_distance)
    if linked is not None:
        values[out[j]] = (linked, None)
    return linked is not None


def _metric_round(values, keys, tag, spacing, link_distance, parts, beside=(None, None)):
    """Averages of consecutive sets named by ``keys`` (a name repeated is
    one set, its own average), added to ``values``; their names. A pair
    whose parts need links is averaged part by part; runs of the other
    consecutive pairs go to the kernel together, which builds every set's
    boundary model once for both of its pairs (on the box of the set and
    its neighbours in ``keys``, and ``beside``, the masks of the sets
    beyond its ends, or None). ``parts`` caches each set's connected parts
    by name."""
    out = [k if k == keys[j + 1] else tag + (keys[j], keys[j + 1]) for j, k in enumerate(keys[:-1])]
    todo = [j for j, k in enumerate(out) if k not in values and not _linked_into(values, keys, out, j, spacing,
                                                                                 link_distance, parts)]
    runs = []
    for j in todo:
        if runs and runs[-1][-1] == j - 1:
            runs[-1].append(j)
        else:
            runs.append([j])
    for run in runs:
        before = values[keys[run[0] - 1]][0] if run[0] > 0 else beside[0]
        after = values[keys[run[-1] + 2]][0] if run[-1] + 2 < len(keys) else beside[1]
        averages = _average2d.metric_average_pairs([values[keys[j]] for j in run + [run[-1] + 1]], 0.5, spacing,
                                                   before=before, after=after)
        for j, value in zip(run, averages):
            values[out[j]] = value
    return out


_kernels.metric_spline_steps[Section] = _metric_spline_step
