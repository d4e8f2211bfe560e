"""Spline subdivision with binary averages: numbers, points, sets, the shell."""

import numpy as np
import pytest
from _shapes import annulus, random_blob_with_holes
from scipy.interpolate import BSpline

from reconstruct import Grid, Section, SliceStack, hausdorff, minkowski_average
from reconstruct.analytic import Shell
from reconstruct.subdivision import scheme_degree


@pytest.mark.parametrize("m", [1, 2, 3, 4])
def test_points_reproduce_the_classic_spline_schemes(m):
    # The plain scheme on 2D control points converges to the uniform
    # B-spline of degree m with those control points; the z carried through
    # the averages is each control point's parameter (Greville abscissa).
    rng = np.random.default_rng(m)
    n = 12
    P = rng.normal(size=(n, 2))
    knots = np.arange(n + m + 1) - (m + 1) / 2
    curve = BSpline(knots, P, m)
    lo, hi = knots[m] + 0.5, knots[n] - 0.5  # away from the ends
    errors = []
    for k in range(4, 11):
        stack = SliceStack(np.arange(n, dtype=float), list(P)).refine(degree=m, levels=k, shrink=True)
        u = stack.z
        inner = (u >= lo) & (u <= hi)
        pts = np.array(stack.sections)[inner]
        errors.append(np.max(np.linalg.norm(pts - curve(u[inner]), axis=1)))
    errors = np.array(errors)
    if m == 1:
        assert errors.max() < 1e-12  # the linear scheme interpolates
    else:
        assert np.all(errors[:-1] / errors[1:] >= 3.5)


def test_chaikin_by_name_is_the_corner_cutting_rule():
    # eqs. (6)-(7): P_{2i} = 1/4 P_i + 3/4 P_{i-1}, P_{2i+1} = 3/4 P_i + 1/4 P_{i-1}
    s = SliceStack([0.0, 1.0, 2.0], [0.0, 4.0, 0.0]).refine("chaikin", 1, shrink=True)
    np.testing.assert_allclose(s.sections, [1.0, 3.0, 3.0, 1.0])
    np.testing.assert_allclose(s.z, [0.25, 0.75, 1.25, 1.75])


def test_endpoint_interpolating_variant_keeps_the_ends():
    for m in (1, 2, 3, 5):
        s = SliceStack([0.0, 1.0, 3.0, 3.5], [1.0, 5.0, -2.0, 7.0]).refine(degree=m, levels=4)
        assert s.z[0] == 0.0 and s.z[-1] == 3.5
        assert s.sections[0] == 1.0 and s.sections[-1] == 7.0
        assert np.all(np.diff(s.z) > 0)
    # the plain scheme loses range at both ends
    shrunk = SliceStack([0.0, 1.0, 2.0, 3.0], [0.0, 1.0, 0.0, 1.0]).refine("bspline3", 2, shrink=True)
    assert shrunk.z[0] > 0.0 and shrunk.z[-1] < 3.0


def test_scheme_names():
    assert scheme_degree("linear") == 1
    assert scheme_degree("chaikin") == 2
    assert scheme_degree("bspline5") == 5
    assert scheme_degree("chaikin", degree=4) == 4
    with pytest.raises(ValueError, match="unknown scheme 'cubic'"):
        scheme_degree("cubic")
    with pytest.raises(ValueError, match="degree must be an integer from 1 to 9"):
        scheme_degree(degree=0)
    with pytest.raises(ValueError, match="degree must be an integer from 1 to 9, got 10"):
        scheme_degree("bspline10")


# --- the survey's shell ---------------------------------------------------------

SHELL = Shell()
H = 0.125          # slice spacing of the survey
PIXEL = 0.005      # "pixel size at most 0.005"


@pytest.fixture(scope="module")
def shell():
    stack = SHELL.stack(H, PIXEL)
    return stack, stack.refine("chaikin", 3)


def true_section(z, grid):
    return Section.from_geometry(SHELL.section(z), grid)


def test_shell_subdivision_converges(shell):
    stack, _ = shell
    d = [np.nanmax(stack.refine("chaikin", k).distances()) for k in range(4)]
    for dk, dk1 in zip(d, d[1:]):
        assert dk1 <= dk / 2 + 2 * PIXEL


@pytest.mark.slow
def test_shell_reproduces_the_survey_figure(shell):
    # Measured 0.0050, 0.0050, 0.0071, 0.0112. At x = 0.8125 Chaikin itself
    # (numbers, exactly) is 0.0102 short on the inner radius and the pixel
    # floor is 0.0112: the discrete averages must stay pixel-exact through
    # seven successive averages, which the sub-pixel depths they carry do.
    stack, refined = shell
    errors = [hausdorff(refined.at(H / 2 + 0.25 * i), true_section(H / 2 + 0.25 * i, stack.grid)) for i in range(4)]
    assert max(errors) <= 0.0122


@pytest.mark.slow
def test_shell_error_is_small_inside_and_large_at_the_singularity(shell):
    stack, refined = shell
    errors = {z: hausdorff(F, true_section(z, stack.grid)) for z, F in refined}
    interior = max(e for z, e in errors.items() if H <= z <= 1 - 1.5 * H)
    # The survey's four sections, evaluated with the metric interpolant.
    four = [hausdorff(refined.at(H / 2 + 0.25 * i), true_section(H / 2 + 0.25 * i, stack.grid)) for i in range(4)]
    assert max(four) <= 0.0122
    assert interior <= 0.0122
    # Near x = 1 the inner radius sqrt(1 - x^2) has infinite slope: the hole
    # closes faster than any spline of the samples can follow.
    assert max(errors.values()) > 0.1
    assert max(errors, key=errors.get) > 1 - H


@pytest.mark.slow
def test_minkowski_averages_convexify_the_shell_and_metric_ones_do_not(shell):
    stack, _ = shell
    sub = SliceStack(stack.z[2:5], stack.sections[2:5])  # x = 0.25 .. 0.5

    def concavity(s):  # mean area of co(F) \ F over a level
        hulls = [Section.from_geometry(F.to_geometry().convex_hull, s.grid) for F in s.sections]
        return np.mean([np.count_nonzero(h.mask & ~F.mask) for h, F in zip(hulls, s.sections)])

    start = concavity(sub)
    mink = [concavity(sub.refine("chaikin", k, average=minkowski_average)) for k in (1, 2, 3)]
    metric = [concavity(sub.refine("chaikin", k)) for k in (1, 2, 3)]
    assert start > mink[0] > mink[1] > mink[2]
    assert mink[2] < 0.6 * start
    assert all(abs(c - start) < 0.03 * start for c in metric)


def test_uneven_spacing_reproduces_a_linear_family_with_the_linear_scheme():
    # Concentric annuli whose radii are linear in z, sampled at random z.
    grid = Grid.covering((-1, -1, 1, 1), 0.01)
    radii = lambda z: (0.2 + 0.3 * z, 0.5 + 0.4 * z)  # noqa: E731
    z = np.sort(np.random.default_rng(3).uniform(0, 1, 7))
    stack = SliceStack(z, [Section.from_geometry(annulus(*radii(v)), grid) for v in z])
    refined = stack.refine("linear", 3)
    assert refined.z[0] == z[0] and refined.z[-1] == z[-1]
    for zr, F in refined:
        assert hausdorff(F, Section.from_geometry(annulus(*radii(zr)), grid)) <= 2 * 0.01
    for zq in np.random.default_rng(4).uniform(z[0], z[-1], 5):
        assert hausdorff(stack.at(zq), Section.from_geometry(annulus(*radii(zq)), grid)) <= 2 * 0.01


@pytest.mark.slow
def test_random_polygon_stacks_converge():
    grid = Grid.covering((-1, -1, 1, 1), 0.01)
    rng = np.random.default_rng(11)
    z = np.cumsum(rng.uniform(0.5, 1.5, 5))
    stack = SliceStack(z, [Section.from_geometry(random_blob_with_holes(rng), grid) for _ in z])
    d = [np.nanmax(stack.refine("chaikin", k).distances()) for k in range(4)]
    for dk, dk1 in zip(d, d[1:]):
        assert dk1 <= dk / 2 + 2 * 0.01


@pytest.mark.slow
def test_the_bundled_shell_is_one_body_of_genus_0_at_a_finer_pixel():
    # Where the C-shaped sections close into a half-disc (x 0.875 to 1),
    # the pulls go towards the centre of the inner arc and the seams meet
    # the flat cut: slits and pinholes there became cavities and debris
    # (3 bodies, one of genus 6, at 0.0025).
    from pathlib import Path

    from reconstruct import reconstruct
    from reconstruct.read import read_input
    from reconstruct.section import topology

    path = Path(__file__).resolve().parents[1] / "sample_data" / "shell.json"
    stack = next(iter(read_input(path, pixel_size=0.0025).stacks.values()))
    result = reconstruct(stack)
    assert [c.genus for c in result.report.mesh.per_component] == [0]
    assert all(topology(s.mask)[1] == 0 for s in result.stack.sections)
