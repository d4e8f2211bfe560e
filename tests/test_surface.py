"""Mesh-to-surface distances against a known answer."""

import numpy as np
import pytest
import trimesh

from reconstruct.surface import project_to_surface, surface_distance


def ball(p):
    return np.linalg.norm(p, axis=1) - 1.0


def test_projection_lands_on_the_surface():
    p = np.random.default_rng(0).normal(size=(500, 3))
    q = project_to_surface(ball, p)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-8)


def test_distance_of_a_scaled_sphere():
    # a sphere of radius 1.02 against the unit sphere: 0.02 everywhere
    mesh = trimesh.creation.icosphere(subdivisions=5, radius=1.02)
    d = surface_distance(mesh, ball, [[-1.2] * 3, [1.2] * 3], samples=20_000)
    assert d.hausdorff == pytest.approx(0.02, abs=2e-3)
    assert d.mean == pytest.approx(0.02, abs=2e-3)
    # and a part of it only
    top = surface_distance(mesh, ball, [[-1.2] * 3, [1.2] * 3], samples=20_000, keep=lambda p: p[:, 2] > 0.5)
    assert top.mesh_to_surface.points < 0.5 * 20_000
