"""Reconstruct XML series and PyReconstruct .jser files (reconstruct.read.series,
reconstruct.read.pyreconstruct), on series written by tests/_series.py."""

import re

import numpy as np
import pytest
import shapely
from _series import TRANSFORMS, circle, forward, section_xml, square, write_jser, write_series

from reconstruct.errors import InputError
from reconstruct.read import read_input
from reconstruct.read.pyreconstruct import jser_structures
from reconstruct.read.series import section_points, series_structures


def _objects(ser, roi=None):
    structures, units, metadata, notes, names, catalogue, volumes = series_structures(ser, str(ser), roi)
    return structures, units, notes, {r.name: r for r in catalogue}, volumes


def _shapes(k):
    """Section k's traces in section coordinates: a cell with a hole and a
    dendrite beside it, both moving with k."""
    return [("cell", circle(4 + 0.1 * k, 5, 3.0), True), ("cell", circle(4 + 0.1 * k, 5, 1.0, clockwise=True), True),
            ("dendrite", square(9, 1 + 0.2 * k, 2.0), True)]


@pytest.mark.parametrize("dim", range(1, 7))
def test_a_transformed_series_reads_as_the_same_traces_stored_untransformed(dim, tmp_path):
    xcoef, ycoef = TRANSFORMS[dim]
    plain = write_series(tmp_path / "plain", {k: ([(0, *TRANSFORMS[0], _shapes(k))], None) for k in range(1, 5)})
    moved = write_series(tmp_path / "moved", {k: ([(dim, xcoef, ycoef, _shapes(k))], None) for k in range(1, 5)})
    assert (tmp_path / "plain" / "cells.2").read_text() != (tmp_path / "moved" / "cells.2").read_text()
    a, _, _, _, va = _objects(plain)
    b, _, _, _, vb = _objects(moved)
    extent = 12.0  # the traces' extent in x
    assert a.keys() == b.keys() == {"cell", "dendrite"}
    for name in a:
        assert [z for z, _ in a[name]] == [z for z, _ in b[name]]
        for (_, g), (_, h) in zip(a[name], b[name]):
            assert not g.is_empty and shapely.hausdorff_distance(g, h) <= 1e-9 * extent
        assert vb[name] == pytest.approx(va[name], rel=1e-9)


@pytest.mark.parametrize("dim", range(0, 7))
def test_the_inverse_undoes_reconstructs_forward_map(dim):
    rng = np.random.default_rng(dim)
    pts = rng.uniform(-20, 20, size=(500, 2))
    xcoef, ycoef = TRANSFORMS[dim]
    back = section_points(dim, xcoef, ycoef, forward(dim, xcoef, ycoef, pts))
    assert np.abs(back - pts).max() <= 1e-12 * 40


def test_a_missing_dim_is_six_and_missing_coefficients_are_the_identitys(tmp_path):
    ser = write_series(tmp_path, {1: ([], None), 2: ([], None)})
    for k in (1, 2):
        (tmp_path / f"cells.{k}").write_text(
            f'<Section index="{k}" thickness="0.05"><Transform xcoef="2 1 0 0 0.01">'
            f'<Contour name="a" points="{" ".join(f"{x + 2 + 0.01 * x * x} {y}," for x, y in square(0, 0, 1))}"/>'
            "</Transform></Section>")
    structures, *_ = _objects(ser)
    assert shapely.hausdorff_distance(structures["a"][0][1], shapely.Polygon(square(0, 0, 1))) < 1e-12


def test_z_is_the_running_sum_of_the_thicknesses(tmp_path):
    sections = {k: ([(0, *TRANSFORMS[0], _shapes(k))], t) for k, t in ((1, None), (2, 0.1), (3, None), (5, 0.07))}
    sections[0] = ([(0, *TRANSFORMS[0], _shapes(0))], 0.3)  # section 0 is no part of an object
    ser = write_series(tmp_path, sections, thickness=0.05)
    structures, units, notes, catalogue, _ = _objects(ser)
    assert units == "µm"
    assert [z for z, _ in structures["cell"]] == pytest.approx([0.05, 0.15, 0.2, 0.27])
    assert any("section 0 is left out" in n for n in notes)
    assert any("no section file for section(s) 4" in n for n in notes)
    ser = write_series(tmp_path / "mid", sections, thickness=0.05, middle=True)
    structures, *_ = _objects(ser)
    assert [z for z, _ in structures["cell"]] == pytest.approx([0.025, 0.1, 0.175, 0.235])


def test_objects_that_skip_sections_and_sections_without_traces(tmp_path):
    plain = TRANSFORMS[0]
    spine = [("spine", square(0, 0, 1), True)]
    sections = {1: ([(0, *plain, spine + _shapes(1))], None), 2: ([(0, *plain, _shapes(2))], None),
                3: ([(0, *plain, spine + _shapes(3))], None), 4: ([], None), 5: ([(0, *plain, spine)], None)}
    ser = write_series(tmp_path, sections)
    structures, _, _, catalogue, _ = _objects(ser)
    z = [zk for zk, _ in structures["spine"]]
    # section 2 has other objects' traces: the spine is absent there; section 4 has none: nothing was traced
    assert z == pytest.approx([0.05, 0.1, 0.15, 0.25])
    assert [g.is_empty for _, g in structures["spine"]] == [False, True, False, False]
    assert catalogue["spine"].sections == 3 and catalogue["spine"].z_range == pytest.approx([0.05, 0.25])
    inp = read_input(ser, roi="spine", pixel_size=0.05)
    assert list(inp.stacks) == ["spine"] and len(inp.stacks["spine"].runs()) == 2


def test_several_objects_holes_and_the_cavalieri_volume(tmp_path):
    plain = TRANSFORMS[0]
    sections = {k: ([(0, *plain, [("a", square(0, 0, 4), True), ("a", square(1, 1, 2, clockwise=True), True),
                                  ("b", square(10, 0, 1), True), ("b", square(10.5, 0, 1), True)])], t)
                for k, t in ((1, 0.05), (2, 0.1), (3, 0.05))}
    ser = write_series(tmp_path, sections)
    structures, _, _, catalogue, volumes = _objects(ser)
    assert sorted(catalogue) == ["a", "b"] and all(r.meshable for r in catalogue.values())
    assert structures["a"][0][1].area == pytest.approx(12.0)  # the clockwise trace is a hole
    assert structures["b"][0][1].area == pytest.approx(1.5)  # two overlapping traces are their union
    # Reconstruct's sum: every trace's signed area times its section's thickness (overlaps counted twice)
    assert volumes["a"] == pytest.approx(12.0 * 0.2) and volumes["b"] == pytest.approx(2.0 * 0.2)
    inp = read_input(ser, pixel_size=0.1)
    assert inp.cavalieri == pytest.approx({"a": 2.4, "b": 0.4}) and inp.kind == "Reconstruct series"


def test_every_clockwise_trace_is_read_as_the_outline(tmp_path):
    ser = write_series(tmp_path, {k: ([(0, *TRANSFORMS[0], [("a", square(0, 0, 2, clockwise=True), True)])], None)
                                  for k in (1, 2)})
    structures, _, notes, _, volumes = _objects(ser)
    assert structures["a"][0][1].area == pytest.approx(4.0) and volumes["a"] == pytest.approx(0.4)
    assert any("every trace is clockwise" in n for n in notes)


def test_open_traces_short_traces_and_domains_are_skipped_with_a_note(tmp_path):
    plain = TRANSFORMS[0]
    traces = [("a", square(0, 0, 2), True), ("a", square(0, 0, 2), False), ("a", square(0, 0, 2)[:2], True),
              ("line", square(0, 0, 2), False)]
    ser = write_series(tmp_path, {k: ([(0, *plain, traces)], None) for k in (1, 2)})
    structures, _, notes, catalogue, _ = _objects(ser)
    assert list(structures) == ["a"]
    assert catalogue["a"].skipped == {"open": 2, "with fewer than 3 points": 2} and catalogue["a"].contours == 6
    assert not catalogue["line"].meshable and "open only" in catalogue["line"].reason
    assert any("image domain outline" in n for n in notes)
    assert any("'line' is not meshed" in n for n in notes)
    assert any("'a': skipped trace(s): 2 open, 2 with fewer than 3 points" in n for n in notes)


def test_objects_are_picked_by_name(tmp_path):
    ser = write_series(tmp_path, {k: ([(0, *TRANSFORMS[0], _shapes(k))], None) for k in (1, 2)})
    structures, *_ = _objects(ser, roi=["dendrite"])
    assert list(structures) == ["dendrite"]
    with pytest.raises(InputError, match=r"no object named 'axon' \(objects: cell, dendrite\)"):
        _objects(ser, roi="axon")


def test_a_folder_or_its_ser_file(tmp_path):
    ser = write_series(tmp_path / "s", {k: ([(0, *TRANSFORMS[0], _shapes(k))], None) for k in (1, 2)})
    a, b = read_input(tmp_path / "s", pixel_size=0.1), read_input(ser, pixel_size=0.1)
    assert a.kind == b.kind == "Reconstruct series" and list(a.stacks) == list(b.stacks) == ["cell", "dendrite"]
    write_series(tmp_path / "s", {1: ([], None)}, name="other")
    with pytest.raises(InputError, match="several series"):
        read_input(tmp_path / "s")


def _bad(tmp_path, text, k=2):
    ser = write_series(tmp_path, {j: ([(0, *TRANSFORMS[0], _shapes(j))], None) for j in (1, 2, 3)})
    (tmp_path / f"cells.{k}").write_text(text)
    return ser


BAD = {
    "bad XML": (lambda s: s.replace("</Section>", "</Sectio>"), r"cells\.2: not well-formed XML \(line \d+, column"),
    "empty": (lambda s: "", r"cells\.2: not well-formed XML"),
    "no section": (lambda s: s.replace("Section", "Series"), r"cells\.2: no <Section> element"),
    "not a number": (lambda s: s.replace(s[s.index('points="', s.index("cell")) + 8:].split(" ")[0], "1.2.3", 1),
                     r"cells\.2: transform 1, trace 0 \('cell'\), point 0: '1\.2\.3' is not a number"),
    "odd": (lambda s: s.replace(',\n\t"/>\n</Transform>\n\n</Section>', ' 7,\n\t"/>\n</Transform>\n\n</Section>'),
            r"cells\.2: transform 1, trace 2 \('dendrite'\): points hold 9 numbers"),
    "dim": (lambda s: s.replace('dim="0"', 'dim="7"'), r"cells\.2: transform 0: dim must be an integer from 0 to 6"),
    "coefficient": (lambda s: s.replace('xcoef=" 0.0', 'xcoef=" zero'), r"cells\.2: transform 1: xcoef: 'zero'"),
    "thickness": (lambda s: s.replace('thickness="0.05"', 'thickness="-1"'),
                  r"cells\.2: Section thickness must be a positive number"),
    "singular": (lambda s: s.replace('dim="0"\n xcoef=" 0.0 1.0', 'dim="3"\n xcoef=" 0.0 0.0', 1).replace(
        'dim="0"', 'dim="3"').replace(' ycoef=" 0.0 0.0 1.0', ' ycoef=" 0.0 0.0 0.0'),
        r"cells\.2: transform 1, trace 0 \('cell'\): the section's transform is singular"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_a_malformed_section_file_is_refused_naming_the_file_and_place(case, tmp_path):
    change, message = BAD[case]
    text = section_xml(2, [(0, *TRANSFORMS[0], _shapes(2))])
    changed = change(text)
    assert changed != text
    ser = _bad(tmp_path, changed)
    with pytest.raises(InputError) as err:
        read_input(ser, pixel_size=0.1)
    assert str(err.value).startswith(str(ser)) and "\n" not in str(err.value)
    assert re.search(message, str(err.value)), str(err.value)


def test_an_inverse_that_does_not_converge_is_refused(tmp_path):
    # X = x + x^2 never reaches -1: no section point is stored there
    xcoef, ycoef = [0, 1, 0, 0, 1, 0], [0, 0, 1, 0, 0, 0]
    text = (f'<Section index="2" thickness="0.05"><Transform dim="5" xcoef="{" ".join(map(str, xcoef))}" '
            f'ycoef="{" ".join(map(str, ycoef))}"><Contour name="cell" points="-1 0, -0.5 1, -0.9 1"/>'
            "</Transform></Section>")
    with pytest.raises(InputError, match=r"cells\.2: transform 0, trace 0 \('cell'\), point 0: the inverse of the "
                                         r"section's transform \(dim 5\) does not converge at \(-1, 0\)"):
        read_input(_bad(tmp_path, text), pixel_size=0.1)


def test_a_pyreconstruct_series_reads_as_the_same_objects(tmp_path):
    tforms = {"default": [0.9, -0.3, 1.0, 0.25, 1.1, 2.0], "other": [1, 0, 5, 0, 1, -5]}
    sections = {k: (0.05 if k != 2 else 0.1, tforms,
                    {"cell": [(circle(4, 5, 3.0), True, False), (circle(4, 5, 1.0), True, True)],
                     "dendrite": [(square(9, 1 + 0.2 * k, 2.0), True, False)]})
                for k in range(0, 4)}
    path = write_jser(tmp_path / "s.jser", sections, obj_attrs={"dendrite": {"alignment": "other"}})
    inp = read_input(path, pixel_size=0.1)
    assert inp.kind == "PyReconstruct series" and inp.units == "µm" and list(inp.stacks) == ["cell", "dendrite"]
    assert list(inp.stacks["cell"].z) == pytest.approx([0.05, 0.1, 0.2, 0.25])  # section 0 counts here
    ring = shapely.Polygon(circle(4, 5, 3.0)).area - shapely.Polygon(circle(4, 5, 1.0)).area
    assert inp.cavalieri["cell"] == pytest.approx(sum(ring * t for t, _, _ in sections.values()), rel=1e-9)
    assert inp.cavalieri["dendrite"] == pytest.approx(4 * 0.25)
    ser = write_series(tmp_path / "xml", {k + 1: ([(0, *TRANSFORMS[0], [
        ("cell", circle(4, 5, 3.0), True), ("cell", circle(4, 5, 1.0, clockwise=True), True),
        ("dendrite", square(9, 1 + 0.2 * k, 2.0), True)])], t) for k, (t, _, _) in sections.items()})
    xml, _, _, _, _ = _objects(ser)
    jser = jser_structures(path, str(path), None)[0]
    for name in ("cell", "dendrite"):
        assert [z for z, _ in jser[name]] == pytest.approx([z for z, _ in xml[name]], rel=1e-15)
        assert all(shapely.hausdorff_distance(g, h) < 1e-12 for (_, g), (_, h) in zip(jser[name], xml[name]))


def test_a_malformed_jser_is_refused(tmp_path):
    path = write_jser(tmp_path / "s.jser", {1: (0.05, {"default": [1, 0, 0, 0, 1, 0]},
                                                {"a": [(square(0, 0, 1), True, False)]})})
    text = path.read_text()
    path.write_text(text.replace("[0.0, 1.0", '[0.0, "x"', 1))
    with pytest.raises(InputError, match=r"s\.jser: section 1: contour 'a', trace 0, point \d: \"x\" is not a finite"):
        read_input(path)
    path.write_text(text[:-3])
    with pytest.raises(InputError, match=r"s\.jser: not valid JSON \(line 1, column"):
        read_input(path)
