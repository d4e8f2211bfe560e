"""Real closed meshes that pyvista ships, cut into stacks, and the exact
distance to their surfaces (shared by the slow tests and benchmarks)."""

import pathlib

import numpy as np
import pyvista
import trimesh
from vtkmodules.util.numpy_support import numpy_to_vtk, vtk_to_numpy
from vtkmodules.vtkCommonCore import vtkDoubleArray
from vtkmodules.vtkFiltersCore import vtkImplicitPolyDataDistance

from reconstruct import Grid, Section, SliceStack
from reconstruct.mesh import mesh_sections


def bundled(name):
    """A mesh of pyvista's examples folder (``"nut.ply"``, ``"ant.ply"``)."""
    return trimesh.load(pathlib.Path(pyvista.__file__).parent / "examples" / name)


def sliced(mesh, planes, *, order=(0, 1, 2)):
    """``(turned, stack)``: the mesh with its axes in ``order`` (the planes
    are z = const of the result) and its sections at the centres of
    ``planes`` equal slabs, on a grid of 1/400 of the larger extent."""
    turned = trimesh.Trimesh(mesh.vertices[:, list(order)], mesh.faces)
    lo, hi = turned.bounds[:, 2]
    z = lo + (0.5 + np.arange(planes)) * (hi - lo) / planes
    (x0, y0, _), (x1, y1, _) = turned.bounds
    grid = Grid.covering((x0, y0, x1, y1), max(x1 - x0, y1 - y0) / 400)
    return turned, SliceStack(z, [Section.from_geometry(g, grid) for g in mesh_sections(turned, z)])


def exact_distance(mesh):
    """The signed distance to ``mesh``'s surface, as a function of (n, 3) points."""
    exact = vtkImplicitPolyDataDistance()
    exact.SetInput(pyvista.PolyData(mesh.vertices, np.hstack([np.full((len(mesh.faces), 1), 3),
                                                               mesh.faces]).ravel()))

    def sdf(points):
        values = vtkDoubleArray()
        exact.FunctionValue(numpy_to_vtk(np.asarray(points, float), deep=True), values)
        return vtk_to_numpy(values)

    return sdf


def padded_box(mesh, stack):
    """The mesh's bounds with two pixels of margin, where distances are sampled."""
    return mesh.bounds + np.array([[-1.0], [1.0]]) * 2 * stack.grid.spacing[0]
