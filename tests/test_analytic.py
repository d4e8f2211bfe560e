"""Analytic shapes: sections and signed distances agree."""

import numpy as np
import pytest
import shapely

from reconstruct import Grid, Section
from reconstruct.analytic import SHAPES, Ball, Shell, TwoBalls, shape


@pytest.mark.parametrize("name", sorted(SHAPES))
def test_section_boundaries_are_on_the_surface(name):
    sh = shape(name)
    lo, hi = sh.z_range
    for z in np.linspace(lo, hi, 7)[1:-1]:
        geom = sh.section(float(z))
        pts = shapely.get_coordinates(geom.boundary)
        p3 = np.column_stack([pts, np.full(len(pts), z)])
        on_cut = (name == "shell") & (np.abs(pts[:, 1]) < 1e-12)  # the shell's flat cut y = 0 is a face too
        np.testing.assert_allclose(sh.sdf(p3[~on_cut]), 0.0, atol=1e-3)


def test_twoballs_change_topology():
    grid = Grid.covering(TwoBalls.bounds, 0.01)
    assert Section.from_geometry(TwoBalls().section(0.0), grid).n_components() == 1
    assert Section.from_geometry(TwoBalls().section(0.45), grid).n_components() == 2


def test_shell_geometry():
    r, R = Shell.radii(0.6)
    assert r == pytest.approx(0.8) and R == pytest.approx(np.sqrt(0.84))
    assert Shell().section(0.6).area == pytest.approx(np.pi / 2 * 0.2, rel=1e-3)
    assert Shell().interior(0.125) == (0.125, 0.8125)
    assert Shell().reference_z(0.125) == [0.0625, 0.3125, 0.5625, 0.8125]
    assert Ball.volume_between(-1, 1) == pytest.approx(4 / 3 * np.pi)
    with pytest.raises(ValueError, match="unknown shape 'cube'"):
        shape("cube")
    with pytest.raises(ValueError, match=r"shell: z = 1.5 is outside \[0.0, 1.0\]"):
        Shell().section(1.5)
