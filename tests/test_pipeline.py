"""The whole job and its report."""

import numpy as np
import pytest
import shapely
from hypothesis import example, given, settings
from hypothesis import strategies as st
from scipy import ndimage as ndi
from shapely.geometry import Point

from reconstruct import Grid, Section, SliceStack, reconstruct
from reconstruct.analytic import Ball
from reconstruct.specks import drop_specks


@pytest.fixture(scope="module")
def stack():
    return Ball().stack_at(np.linspace(-0.9, 0.9, 7), 0.04)


def test_report_figures(stack):
    r = reconstruct(stack, levels=2, smooth="taubin", decimate=3000)
    rep = r.report
    assert rep.settings.scheme == "cubic" and rep.settings.levels == 2
    assert rep.input.to_json() == {"sections": 7, "runs": 1, "z_range": [-0.9, 0.9]}
    m = rep.mesh
    assert m.watertight and m.components == 1 and m.per_component[0].genus == 0
    assert m.faces == len(r.mesh.faces) <= 3000
    assert abs(rep.postprocess.smooth.volume_change) < 0.01
    assert rep.postprocess.decimate.faces <= 3000
    assert set(rep.timings) == {"refine", "ends", "mesh", "smooth", "decimate", "fidelity"}
    assert len(rep.input_fidelity.per_section) == 7


def test_fidelity_at_the_input(stack):
    # The default (cubic) passes through every section; Chaikin keeps the
    # end sections exactly (about a pixel), not the others
    assert reconstruct(stack, levels=2).report.input_fidelity.max == 0.0
    fid = reconstruct(stack, scheme="chaikin", levels=2).report.input_fidelity
    assert fid.per_section[0].hausdorff <= 1.5 * 0.04 and fid.per_section[-1].hausdorff <= 1.5 * 0.04
    assert fid.max >= fid.mean > 0


def test_z_step_resamples_the_refined_object(stack):
    r = reconstruct(stack, levels=2, z_step=0.1, ends="flat")
    np.testing.assert_allclose(np.diff(r.stack.z), 0.1)
    assert r.mesh.bounds[0, 2] == pytest.approx(-0.9) and r.mesh.bounds[1, 2] == pytest.approx(0.9)
    closed = reconstruct(stack, levels=2, z_step=0.1)  # the caps go on beyond the resampled run
    inside = closed.stack.z[(closed.stack.z >= -0.9) & (closed.stack.z <= 0.9)]
    np.testing.assert_allclose(np.diff(inside), 0.1)
    assert closed.mesh.bounds[0, 2] < -0.9 and closed.mesh.bounds[1, 2] > 0.9


def test_bad_arguments(stack):
    with pytest.raises(ValueError, match="expected a SliceStack"):
        reconstruct([1, 2])
    with pytest.raises(ValueError, match="z_step must be a positive number"):
        reconstruct(stack, z_step=0)
    with pytest.raises(ValueError, match="levels must be a non-negative integer"):
        reconstruct(stack, levels=-1)


@pytest.mark.slow
def test_real_genus_1_mesh_cut_across_its_ring():
    """A real closed mesh of genus 1 (the hexagon nut that pyvista ships,
    1046 faces) cut by 20 planes across its ring, so that its sections are
    two parts that merge at both ends: every scheme keeps it one body of
    genus 1, and the cubic scheme's mean distance to the true surface is at
    most the linear scheme's."""
    from _meshes import bundled, exact_distance, padded_box, sliced

    from reconstruct.surface import surface_distance

    nut, stack = sliced(bundled("nut.ply"), 20, order=(1, 2, 0))  # the planes cut across the ring
    assert nut.is_watertight and nut.euler_number == 0
    assert {s.n_components() for s in stack.sections} >= {2}
    sdf, box = exact_distance(nut), padded_box(nut, stack)
    mean = {}
    for scheme in ("linear", "cubic"):
        result = reconstruct(stack, scheme=scheme)
        assert [c.genus for c in result.report.mesh.per_component] == [1]
        mean[scheme] = surface_distance(result.mesh, sdf, box, samples=20_000).mean
    assert mean["cubic"] <= mean["linear"]


@pytest.mark.slow
def test_real_multi_part_mesh_has_no_debris():
    """pyvista's ant (15 closed parts that overlap into 6 bodies; thin legs
    cut at a slant, feet whose tips the planes graze) cut by 40 planes
    across its legs: the default scheme makes no more bodies than
    signed-distance interpolation, whose mean distance to the true surface
    it keeps within 1.3 times (benchmarks/multipart.py has the figures)."""
    from _meshes import bundled, exact_distance, padded_box, sliced

    from reconstruct.surface import surface_distance

    ant, stack = sliced(bundled("ant.ply"), 40, order=(2, 0, 1))
    sdf, box = exact_distance(ant), padded_box(ant, stack)
    bodies, mean = {}, {}
    for scheme in ("default", "sdf"):
        result = reconstruct(stack) if scheme == "default" else reconstruct(stack, scheme=scheme)
        bodies[scheme] = result.report.mesh.components
        mean[scheme] = surface_distance(result.mesh, sdf, box, samples=20_000).mean
    assert bodies["default"] <= bodies["sdf"]
    assert mean["default"] <= 1.3 * mean["sdf"], mean


def bodies_meeting_no_input(refined, stack):
    """The bodies of a refined stack (its parts joined where consecutive
    sections overlap, as the mesh joins them) that meet no part of an input
    section: a body meets one where its layer at, or either side of, an
    input z overlaps that input section. By brute force, one 3D labelling."""
    z = np.asarray(refined.z, float)
    volume = np.stack([s.mask for s in refined.sections])
    label, count = ndi.label(volume, structure=ndi.generate_binary_structure(3, 1) | _in_plane())
    met = set()
    for zi, section in zip(stack.z, stack.sections):
        for k in {int(np.searchsorted(z, zi + 1e-9)) - 1, int(np.searchsorted(z, zi - 1e-9))}:
            if 0 <= k < len(z):
                met.update(np.unique(label[k][section.mask]).tolist())
    return sorted(set(range(1, count + 1)) - met)


def _in_plane():
    """Parts are 8-connected within a section; across sections only
    overlap joins."""
    s = np.zeros((3, 3, 3), bool)
    s[1] = True
    return s


_disc = st.tuples(st.floats(-1.4, 1.4), st.floats(-0.6, 0.6), st.floats(0.08, 0.3))


@settings(max_examples=8, deadline=None)
@given(st.lists(st.lists(_disc, min_size=1, max_size=4), min_size=3, max_size=5),
       st.sampled_from(["chaikin", "cubic", "linear", "bspline3"]))
# A part of the middle section that ends: the scheme's remnant of it,
# dragged towards the next section's disc, outlived the part's closing.
@example([[(0.0, 0.0, 0.25)], [(0.0, 0.0, 0.25), (-0.83984375, 0.375, 0.21875), (-0.453125, 0.53125, 0.203125)],
          [(0.03125, -0.4765625, 0.298828125)]], "bspline3")
# Every body a speck or detached: the end discs' bodies are specks, and the
# middle disc's remnant, dragged towards them, meets no input.
@example([[(0.0, 0.0, 0.125)], [(1.0, 0.0, 0.0859375)], [(0.0, 0.0, 0.125)]], "chaikin")
def test_every_body_meets_an_input_part(sections, scheme):
    """Random stacks of several discs per section, parts that end, start,
    merge and split: no body of the mesh lies between sections without
    meeting a part that an input section shows (a closing belongs to the
    part it closes)."""
    grid = Grid.covering((-1.8, -1.0, 1.8, 1.0), 0.04)
    stack = SliceStack(np.arange(len(sections)) * 0.15, [
        Section.from_geometry(shapely.union_all([Point(x, y).buffer(r) for x, y, r in discs]), grid)
        for discs in sections])
    result = reconstruct(stack, scheme=scheme, levels=2, jobs=1)
    assert bodies_meeting_no_input(result.stack, stack) == []
    assert result.report.mesh.components >= 1


def test_the_remnant_of_a_part_that_ends_is_not_meshed():
    """bspline3 drags its version of a part of the middle section that
    nothing continues towards the next section's disc, beyond the part's
    own closing: a body that no input section shows."""
    grid = Grid.covering((-1.8, -1.0, 1.8, 1.0), 0.04)
    discs = [[(0.0, 0.0, 0.25)], [(0.0, 0.0, 0.25), (-0.84, 0.375, 0.219), (-0.453, 0.531, 0.203)],
             [(0.031, -0.477, 0.299)]]
    stack = SliceStack(np.arange(3) * 0.15, [
        Section.from_geometry(shapely.union_all([Point(x, y).buffer(r) for x, y, r in d]), grid) for d in discs])
    result = reconstruct(stack, scheme="bspline3", levels=2, jobs=1)
    assert bodies_meeting_no_input(result.stack, stack) == []
    assert result.report.mesh.components == 2 and result.report.mesh.watertight


def test_the_check_finds_a_body_between_sections():
    grid = Grid.covering((-1, -1, 1, 1), 0.05)
    body = Section.from_geometry(Point(-0.4, 0).buffer(0.3), grid)
    ghost = Section.from_geometry(Point(-0.4, 0).buffer(0.3).union(Point(0.6, 0).buffer(0.2)), grid)
    stack = SliceStack([0.0, 1.0], [body, body])
    assert bodies_meeting_no_input(SliceStack([0.0, 0.5, 1.0], [body, ghost, body]), stack) == [2]
    assert bodies_meeting_no_input(SliceStack([0.0, 0.5, 1.0], [body, body, body]), stack) == []
    cleaned, specks, detached = drop_specks(SliceStack([0.0, 0.5, 1.0], [body, ghost, body]), stack)
    assert (specks, detached) == (0, 1) and bodies_meeting_no_input(cleaned, stack) == []
