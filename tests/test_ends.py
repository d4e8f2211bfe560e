"""The end models: tips, caps and the volumes they add."""

import math

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import Point, box

from reconstruct import Grid, Section, SliceStack, reconstruct
from reconstruct.analytic import Ellipsoid, shape
from reconstruct.ends import ENDS, cap_ends, check_ends
from reconstruct.errors import InputError, MeshError

GRID = Grid.covering((-1.05, -1.05, 1.05, 1.05), 0.01)


def _discs(z, radius, grid=GRID):
    return SliceStack(z, [Section.from_geometry(Point(0, 0).buffer(radius(v), quad_segs=64), grid) for v in z])


def _tips(stack):
    report = cap_ends(stack, stack)[1]
    return [c.tip for c in report.caps], report


@pytest.mark.parametrize("n", [3, 4, 6, 10])
@pytest.mark.parametrize("u", [0.1, 0.5, 0.85])
def test_tip_of_a_ball_within_a_quarter_spacing(n, u):
    h = 2.0 / n
    z = -1.0 + (u + np.arange(n)) * h
    (first, last), _ = _tips(_discs(z, lambda v: math.sqrt(1 - v * v)))
    assert abs(first + 1.0) <= 0.25 * h and abs(last - 1.0) <= 0.25 * h


@pytest.mark.parametrize("u", [0.1, 0.5, 0.85])
def test_tip_of_a_ball_from_two_sections(u):
    z = -1.0 + (u + np.arange(2)) * 1.0
    (first, last), report = _tips(_discs(z, lambda v: math.sqrt(1 - v * v)))
    assert abs(first + 1.0) <= 0.25 and abs(last - 1.0) <= 0.25
    assert report.caps[0].rule.startswith("two sections")


@pytest.mark.parametrize("h", [0.1, 0.25])
@pytest.mark.parametrize("offset", [0.05, 0.5, 0.95])
def test_tip_of_a_paraboloid_end(h, offset):
    """r² = 0.8 (tip - z): the area falls exactly like the distance to the tip."""
    tip = 0.4
    z = tip - (offset + np.arange(6)[::-1]) * h
    (_, last), report = _tips(_discs(z, lambda v: math.sqrt(0.8 * (tip - v))))
    assert abs(last - tip) <= 0.25 * h
    assert report.caps[1].rule.startswith("trend")


def test_an_end_that_does_not_shrink_stays_flat():
    """The survey's shell ends flat at x = 0 and x = 1 (every section has
    the same area), and so does a cylinder."""
    shell = shape("shell").stack(0.125, 0.01)
    (first, last), report = _tips(shell)
    assert (first, last) == (0.0, 1.0) and all(c.rule.startswith("flat") for c in report.caps)
    cylinder = _discs(np.linspace(0, 1, 6), lambda v: 0.5)
    assert _tips(cylinder)[0] == [0.0, 1.0]


def test_a_tip_beyond_the_next_section_is_brought_back_before_it():
    """The ball's sections say its pole is at z = 1, but the next section
    (empty) is at 0.9: the cap ends before it."""
    z = [0.0, 0.3, 0.6, 0.9]
    grid = GRID
    sections = [Section.from_geometry(Point(0, 0).buffer(math.sqrt(1 - v * v), quad_segs=64), grid)
                for v in z[:3]] + [Section(np.zeros(grid.shape, bool), grid)]
    stack = SliceStack(z, sections)
    capped, report = cap_ends(stack, stack)
    last = report.caps[1]
    assert 0.6 < last.tip < 0.9 and "brought back" in last.rule
    assert capped.z[capped.runs()[0][1] - 1] == pytest.approx(last.tip)


def test_what_the_ends_add_to_a_ball():
    """Within 1 % of the ball's volume for 3 and 4 sections, 4 % for 2 (issue 19)."""
    ball = Ellipsoid((1.0, 1.0, 1.0))
    grid = Grid.covering(ball.bounds, 0.02)
    for n, limit in ((2, 0.04), (3, 0.01), (4, 0.01)):
        h = 2.0 / n
        z = -1.0 + (0.3 + np.arange(n)) * h
        stack = ball.stack_at(z, grid=grid)
        beyond = ball.volume_between(-1, 1) - ball.volume_between(z[0], z[-1])
        volumes = {m: reconstruct(stack, scheme="linear", levels=1, ends=m, jobs=1).mesh.volume for m in ENDS}
        assert abs(volumes["close"] - volumes["flat"] - beyond) <= limit * ball.volume_between(-1, 1), (n, volumes)


def test_the_report_gives_every_model_side_by_side():
    stack = _discs(np.linspace(-0.75, 0.75, 4), lambda v: math.sqrt(1 - v * v), Grid.covering((-1, -1, 1, 1), 0.02))
    runs = {m: reconstruct(stack, scheme="linear", levels=1, ends=m, jobs=1) for m in ENDS}
    for mode, result in runs.items():
        ends = result.report.ends
        assert ends.mode == mode and ends.volume[mode] == pytest.approx(result.mesh.volume)
        assert set(ends.volume) == set(ENDS)
    # the estimates of the models not meshed are near their meshes
    for mode in ENDS:
        assert runs["close"].report.ends.volume[mode] == pytest.approx(runs[mode].mesh.volume, rel=0.01)
    assert runs["flat"].report.ends.added["half"] == pytest.approx(
        sum(c.area for c in runs["flat"].report.ends.caps) * 0.25, rel=1e-9)  # half of the spacing 0.5


def test_half_goes_on_for_half_the_spacing():
    stack = _discs([0.0, 0.2, 0.4], lambda v: 0.5)
    capped, _ = cap_ends(stack, stack, ends="half")
    assert capped.z.tolist() == pytest.approx([-0.1, 0.0, 0.2, 0.4, 0.5])
    assert capped.sections[0] == stack.sections[0] and capped.sections[-1] == stack.sections[-1]


def test_flat_changes_nothing():
    stack = _discs([0.0, 0.2, 0.4], lambda v: 0.5 - v)
    capped, _ = cap_ends(stack, stack, ends="flat")
    assert capped.z.tolist() == stack.z.tolist() and capped.sections == stack.sections


def test_a_single_section_is_a_lens():
    """One section of radius 0.3 and no other: a lens as high as it is wide
    (an ellipsoid of revolution) under close; nothing to mesh when flat."""
    stack = _discs([0.0], lambda v: 0.3, Grid.covering((-0.5, -0.5, 0.5, 0.5), 0.005))
    result = reconstruct(stack, scheme="linear", levels=0, jobs=1)
    assert result.report.mesh.watertight and result.report.mesh.components == 1
    assert result.mesh.volume == pytest.approx(4 / 3 * math.pi * 0.3 ** 3, rel=0.03)
    assert result.report.ends.caps[0].rule.startswith("one section")
    with pytest.raises(MeshError, match="single section"):
        reconstruct(stack, scheme="linear", levels=0, ends="flat", jobs=1)


def test_every_part_has_its_own_tip():
    """Two balls of radius 0.4 and 0.25 beside each other, cut by the same
    sections, the last at z = 0.15: the small one closes at its pole; the
    large one's trend puts its pole well beyond where the next section
    would be, so the stack cut it there (as a scan's end cuts a body), and
    it ends flat."""
    grid = Grid.covering((-1, -0.5, 1, 0.5), 0.01)
    z = np.array([-0.15, -0.05, 0.05, 0.15])

    def section(v):
        big = Point(-0.5, 0).buffer(math.sqrt(0.16 - v * v), quad_segs=64)
        small = Point(0.5, 0).buffer(math.sqrt(0.0625 - v * v), quad_segs=64)
        return Section.from_geometry(big.union(small), grid)

    stack = SliceStack(z, [section(v) for v in z])
    _, report = cap_ends(stack, stack)
    tips = {(c.side, c.part): c.tip for c in report.caps}
    assert tips[("last", 0)] == 0.15
    assert tips[("last", 1)] == pytest.approx(0.25, abs=0.025)
    assert tips[("first", 1)] == pytest.approx(-0.25, abs=0.025)


def test_runs_are_capped_apart():
    """Two runs with one empty section between: their caps stay on their side of it."""
    z = np.linspace(-1, 1, 9)
    grid = Grid.covering((-1.05, -1.05, 1.05, 1.05), 0.02)
    sections = [Section.from_geometry(Point(0, 0).buffer(math.sqrt(max(1 - v * v, 0.01))), grid) for v in z]
    sections[4] = Section(np.zeros(grid.shape, bool), grid)
    stack = SliceStack(z, sections)
    capped, report = cap_ends(stack, stack)
    (a0, b0), (a1, b1) = capped.runs()
    assert capped.z[b0 - 1] < 0.0 < capped.z[a1]
    assert len(report.caps) == 4


def test_a_non_convex_part_thins_inside_its_footprint():
    """A C shape closes towards its skeleton, never outside itself; a
    convex one towards its centre, by homotheties."""
    grid = Grid.covering((-1, -1, 1, 1), 0.01)
    c_shape = Point(0, 0).buffer(0.8).difference(Point(0, 0).buffer(0.5)).difference(box(0.0, -0.2, 1.0, 0.2))
    z = [0.0, 0.1, 0.2]
    scale = [1.0, 0.9, 0.7]
    stack = SliceStack(z, [Section.from_geometry(shapely.affinity.scale(c_shape, s, s, origin=(0, 0)), grid)
                           for s in scale])
    capped, _ = cap_ends(stack, stack)
    end = stack.sections[-1].mask
    beyond = [s.mask for zz, s in zip(capped.z, capped.sections) if zz > 0.2]
    assert beyond and all(not (m & ~end).any() for m in beyond)
    assert all(np.count_nonzero(b) <= np.count_nonzero(a) for a, b in zip(beyond, beyond[1:]))
    from scipy import ndimage as ndi

    assert ndi.distance_transform_edt(beyond[-1]).max() <= 1.5  # the tip: the skeleton, a thin arc


@settings(max_examples=25, deadline=None)
@given(st.lists(st.tuples(st.floats(0.1, 0.6), st.floats(0.1, 0.6)), min_size=1, max_size=3),
       st.floats(0.05, 0.3))
def test_caps_shrink_and_stay_inside(rects, shrink):
    """Whatever the end parts, every cap section lies inside the end
    section and inside the cap section before it."""
    grid = Grid.covering((-1, -1, 1, 1), 0.02)
    geoms = [box(-0.9 + 0.62 * i, -w / 2, -0.9 + 0.62 * i + h / 2, w / 2) for i, (w, h) in enumerate(rects)]
    z = [0.0, 0.1, 0.2]
    sections = [Section.from_geometry(shapely.union_all([shapely.affinity.scale(g, 1 - k * shrink, 1 - k * shrink)
                                                          for g in geoms]), grid) for k in range(3)]
    stack = SliceStack(z, sections)
    capped, _ = cap_ends(stack, stack)
    last = capped.runs()[0][1] - 1
    end = stack.sections[-1].mask
    masks = [s.mask for zz, s in zip(capped.z[:last + 1], capped.sections[:last + 1]) if zz > 0.2]
    assert all(not (m & ~end).any() for m in masks)
    assert all(not (b & ~a).any() for a, b in zip([end] + masks, masks))


def test_unknown_model_is_refused():
    with pytest.raises(InputError, match="ends must be one of"):
        check_ends("round")
    with pytest.raises(InputError, match="ends must be one of"):
        reconstruct(_discs([0.0, 0.5], lambda v: 0.5), ends="interpolate")


def _interior_error(result, truth, lo=-0.8, hi=0.8):
    from reconstruct.average import hausdorff

    return max(float(hausdorff(F, Section.from_geometry(truth.section(z), result.stack.grid)))
               for z, F in result.stack if lo <= z <= hi and not F.is_empty)


def test_a_cavity_closes_like_a_square_root():
    """A hollow ball whose cavity (radius 0.5) closes midway between two
    sections: the refined sections near its poles follow the square-root
    law, and the maximal interior section error is at most half that of
    signed-distance interpolation (issue 19; at pixel 0.005 in
    docs/ends.md, here at 0.01)."""
    hollow = shape("hollow")
    z = -1 + 0.0625 + np.arange(16) * 0.125
    stack = hollow.stack_at(z, 0.01)
    closed = reconstruct(stack, jobs=1)
    baseline = reconstruct(stack, scheme="sdf", ends="flat", jobs=1)
    assert _interior_error(closed, hollow) <= 0.5 * _interior_error(baseline, hollow)
    assert closed.report.mesh.components == 2  # the outer surface and the cavity's
    holes = [c for c in closed.report.ends.inside if c.side.startswith("hole")]
    assert sorted(h.side for h in holes) == ["hole closes", "hole opens"]
    assert sorted(h.tip for h in holes) == pytest.approx([-0.5, 0.5], abs=0.125 / 4)


def test_holes_stay_as_the_scheme_made_them_unless_close():
    hollow = shape("hollow")
    z = -1 + 0.0625 + np.arange(16) * 0.125
    stack = hollow.stack_at(z, 0.02)
    flat = reconstruct(stack, scheme="linear", levels=1, ends="flat", jobs=1)
    plain = SliceStack(flat.stack.z, flat.stack.sections)
    assert flat.report.ends.inside == []
    assert [s.holes().size for s in plain.sections] == [s.holes().size for s in
                                                       stack.refine("linear", 1).sections]


def test_a_part_that_ends_inside_a_run_closes_at_its_own_tip():
    """The small ball beside the big one starts at z = -0.08 and ends at
    0.28, between sections: under close it opens and closes there by its own
    sections' law, so no refined section shows it beyond its pole (issue
    18's ghost test: every refined section within a few pixels of the true
    one), where flat ends leave the links' closing at the midpoint."""
    from reconstruct.average import directed_hausdorff, hausdorff

    beside = shape("beside")
    stack = beside.stack(0.125, 0.01)
    for ends, limit in (("close", 0.04), ("flat", None)):
        result = reconstruct(stack, scheme="linear", levels=2, ends=ends, jobs=1)
        truths = [(F, Section.from_geometry(beside.section(z), stack.grid)) for z, F in result.stack
                  if -0.4 <= z <= 0.4 and not F.is_empty]
        far = max(float(directed_hausdorff(F, T)) for F, T in truths)
        if limit is None:
            assert far > 0.1  # the closing's remnant past the pole
        else:
            assert far <= limit
            # and both ways: the tip's own section keeps the part's core
            assert max(float(hausdorff(F, T)) for F, T in truths) <= limit
            parts = [c for c in result.report.ends.inside if c.side.startswith("part")]
            assert sorted(c.side for c in parts) == ["part closes", "part opens"]
            assert sorted(c.tip for c in parts) == pytest.approx([-0.08, 0.28], abs=0.125 / 4)


@pytest.mark.parametrize("scheme", ["chaikin", "linear"])
def test_a_hole_that_ends_flat_keeps_its_last_section(scheme):
    """A cylindrical cavity that stops at a section (its area does not
    shrink): under close the hole is there as drawn at its last section
    and gone beyond, so the mesh's fidelity there is no worse than the
    scheme's own (an approximating scheme has no refined section at an
    input z: one is put there)."""
    grid = Grid.covering((-1, -1, 1, 1), 0.02)
    ring = Point(0, 0).buffer(0.8).difference(Point(0.2, 0).buffer(0.35))
    disc = Point(0, 0).buffer(0.8)
    z = np.arange(6, dtype=float) * 0.2
    stack = SliceStack(z, [Section.from_geometry(g, grid) for g in [ring] * 3 + [disc] * 3])
    results = {e: reconstruct(stack, scheme=scheme, levels=2, ends=e, jobs=1) for e in ("flat", "close")}
    fidelity = {e: {r.z: r.hausdorff for r in res.report.input_fidelity.per_section} for e, res in results.items()}
    assert fidelity["close"][0.4] <= fidelity["flat"][0.4] + 0.02
    hole = [c for c in results["close"].report.ends.inside if c.side == "hole closes"]
    assert len(hole) == 1 and hole[0].tip == 0.4 and hole[0].rule.startswith("flat")
    # beyond the section the cavity is gone: no refined section above z = 0.4 has a hole
    assert all(s.holes().size == 0 for zz, s in results["close"].stack if zz > 0.4 + 1e-9)


def test_parts_that_end_inside_a_two_section_run_part_it():
    """Two sections whose only parts are far apart: each part ends inside
    the run, which leaves the refined run in two; both get their caps."""
    grid = Grid.covering((-0.5, -0.5, 3.5, 0.5), 0.05)
    stack = SliceStack([0.0, 0.7], [Section.from_geometry(Point(x, 0).buffer(0.4), grid) for x in (0.0, 3.0)])
    result = reconstruct(stack, scheme="chaikin", levels=1, jobs=1)
    assert result.report.mesh.watertight and result.report.mesh.components == 2
    assert sorted(c.side for c in result.report.ends.inside) == ["part closes", "part opens"]


def test_merges_and_splits_are_reported_with_their_saddle():
    """Two balls (radius 0.6 at x = ±0.5) joined from z = -0.3 to 0.3 and
    apart at ±0.4: the report has one merge and one split, each with the z
    where the refined sections part, within an eighth of the spacing of
    the truth's ±sqrt(0.11); they add no volume of their own."""
    stack = shape("twoballs").stack(0.1, 0.01)
    result = reconstruct(stack, scheme="linear", levels=3)
    saddles = [c for c in result.report.ends.inside if c.side in ("parts merge", "part splits")]
    assert [(c.side, round(c.z, 6)) for c in saddles] == [("parts merge", -0.3), ("part splits", 0.3)]
    for c, sign in zip(saddles, (-1, 1)):
        assert abs(c.tip - sign * np.sqrt(0.11)) <= 0.1 / 8 and c.volume is None
    assert not reconstruct(stack, scheme="linear", levels=3, ends="flat").report.ends.inside
