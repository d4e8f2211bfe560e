"""Distances between a mesh and an exact surface given by a signed distance."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pyvista as pv
import trimesh

from ._tolerances import GRADIENT_FLOOR, SURFACE_BAND
from .errors import InputError
from .records import Distances, SurfaceDistance

if TYPE_CHECKING:
    from collections.abc import Callable

    from numpy.typing import ArrayLike, NDArray

__all__ = ["project_to_surface", "surface_distance", "sampled_distances", "SampledDistances"]


def _gradient(sdf, p, eps):
    g = np.empty_like(p)
    for axis in range(3):
        step = np.zeros(3)
        step[axis] = eps
        g[:, axis] = (sdf(p + step) - sdf(p - step)) / (2 * eps)
    return g


def project_to_surface(sdf: Callable, points: ArrayLike, *, eps: float = 1e-6, iterations: int = 30,
                       tol: float = 1e-9) -> NDArray[np.float64]:
    """Move points onto the zero set of ``sdf`` (Newton steps along its gradient).

    Parameters
    ----------
    sdf : callable
        ``sdf((N, 3) float) -> (N,) float``, negative inside.
    points : (N, 3) float
    eps : float, optional
        The step of the central differences that give the gradient.
    iterations : int, optional
        Newton steps at most.
    tol : float, optional
        In the units of ``sdf``: a point this close to the zero set is on it.

    Returns
    -------
    (N, 3) float64
        Points with ``|sdf| <= tol`` (those that do not converge are NaN).
    """
    p = np.array(points, dtype=np.float64)
    for _ in range(iterations):
        f = sdf(p)
        if np.all(np.abs(f) <= tol):
            break
        g = _gradient(sdf, p, eps)
        gg = np.maximum(np.einsum("ij,ij->i", g, g), GRADIENT_FLOOR)
        p = p - (f / gg)[:, None] * g
    p[np.abs(sdf(p)) > 1e3 * tol] = np.nan
    return p


def surface_distance(mesh: trimesh.Trimesh, sdf: Callable, bounds: ArrayLike, *, samples: int = 200_000,
                     keep: Callable | None = None, seed: int = 0) -> SurfaceDistance:
    """Two-sided distance between a mesh and the exact surface sdf = 0.

    Both sides are sampled densely: points on the mesh (area-uniform) are
    projected onto the exact surface; points on the exact surface (random
    points near it, projected onto it) are measured against the mesh with
    VTK's exact point-to-triangle distance.

    Parameters
    ----------
    mesh : trimesh.Trimesh
    sdf : callable
        The exact surface's signed distance (or any function with the same
        zero set and a gradient there), ``(N, 3) -> (N,)``.
    bounds : (2, 3) array_like
        A box around the surface, for sampling it.
    samples : int, optional
        Points per side.
    keep : callable, optional
        ``keep((N, 3)) -> (N,) bool``: measure only points kept (e.g. a z range).
    seed : int, optional
        Of the random samples (the result is the same for the same seed).

    Returns
    -------
    SurfaceDistance
        ``hausdorff`` (the larger directed distance), ``mean`` (of both
        sides), ``mesh_to_surface`` and ``surface_to_mesh`` (max, mean and
        the number of points measured on each side).
    """
    return sampled_distances(mesh, sdf, bounds, samples=samples, seed=seed).within(keep)


class SampledDistances:
    """The points of both sides of :func:`surface_distance` and their
    distances, from which any part is measured: ``on_mesh`` (n, 3) and
    ``d_mesh`` (n,), ``on_surface`` (m, 3) and ``d_surface`` (m,)."""

    def __init__(self, on_mesh, d_mesh, on_surface, d_surface):
        self.on_mesh, self.d_mesh, self.on_surface, self.d_surface = on_mesh, d_mesh, on_surface, d_surface

    def within(self, keep: Callable | None = None) -> SurfaceDistance:
        """The :class:`~reconstruct.records.SurfaceDistance` of the points
        that ``keep`` keeps (None: all)."""
        d_mesh, d_surface = self.d_mesh, self.d_surface
        if keep is not None:
            d_mesh, d_surface = d_mesh[keep(self.on_mesh)], d_surface[keep(self.on_surface)]
        if len(d_surface) == 0 or len(d_mesh) == 0:
            raise InputError("surface_distance: no points to measure (check bounds and keep)")
        return SurfaceDistance(float(max(d_mesh.max(), d_surface.max())),
                               float(np.concatenate([d_mesh, d_surface]).mean()),
                               Distances(float(d_mesh.max()), float(d_mesh.mean()), int(len(d_mesh))),
                               Distances(float(d_surface.max()), float(d_surface.mean()), int(len(d_surface))))


def sampled_distances(mesh: trimesh.Trimesh, sdf: Callable, bounds: ArrayLike, *, samples: int = 200_000,
                      seed: int = 0) -> SampledDistances:
    """The sampling of :func:`surface_distance`, kept so that several parts
    of one mesh are measured on the same points with one projection and one
    search.

    Parameters
    ----------
    mesh : trimesh.Trimesh
    sdf : callable
        As for :func:`surface_distance`.
    bounds : (2, 3) array_like
        A box around the surface, for sampling it.
    samples : int, optional
        Points per side.
    seed : int, optional
        Of the random samples.

    Returns
    -------
    SampledDistances
        Its ``within(keep)`` is :func:`surface_distance` with ``keep``.

    Examples
    --------
    >>> import numpy as np, trimesh
    >>> mesh = trimesh.creation.icosphere(subdivisions=4)
    >>> measured = sampled_distances(mesh, lambda p: np.linalg.norm(p, axis=1) - 1.0, [[-1.2] * 3, [1.2] * 3],
    ...                              samples=5000)
    >>> whole, top = measured.within(), measured.within(lambda p: p[:, 2] > 0.5)
    >>> bool(whole.hausdorff < 0.01), top.mesh_to_surface.points < whole.mesh_to_surface.points
    (True, True)
    """
    rng = np.random.default_rng(seed)
    bounds = np.asarray(bounds, dtype=np.float64)
    on_mesh, _ = trimesh.sample.sample_surface(mesh, samples, seed=int(rng.integers(2**31)))
    d_mesh = np.linalg.norm(on_mesh - project_to_surface(sdf, on_mesh), axis=1)
    finite = np.isfinite(d_mesh)
    on_mesh, d_mesh = on_mesh[finite], d_mesh[finite]

    # Points near the exact surface: rejection-sample a thin shell around it.
    band = SURFACE_BAND * float(np.max(bounds[1] - bounds[0]))
    near = []
    tries = 0
    while sum(len(n) for n in near) < samples and tries < 200:
        p = rng.uniform(bounds[0], bounds[1], size=(samples, 3))
        near.append(p[np.abs(sdf(p)) < band])
        tries += 1
    on_surface = project_to_surface(sdf, np.concatenate(near)[:samples])
    on_surface = on_surface[np.all(np.isfinite(on_surface), axis=1)]
    d_surface = np.zeros(0)
    if len(on_surface):
        cloud = pv.PolyData(on_surface)
        d_surface = np.abs(cloud.compute_implicit_distance(pv.wrap(mesh))["implicit_distance"])
    return SampledDistances(on_mesh, d_mesh, on_surface, d_surface)
