"""2D shapes from 1D sections: the JSON input, polygons, pictures and the shape2d command."""

import json
import re

import numpy as np
import pytest
from conftest import SAMPLES

from reconstruct import analytic
from reconstruct.cli import main
from reconstruct.interpolation import interpolate_sections
from reconstruct.shape2d import read_sections_json, shape_json, shape_polygons


def run(argv, capsys):
    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_polygons_have_the_exact_area():
    """The c4 hole: area 2(e - 1/e) less the hole's sin(2a)/2 + 2 sin(3a)/9."""
    shape = analytic.shape2d("c4-hole")
    x = np.linspace(-1, 1, 41)
    geometry = shape_polygons(interpolate_sections(x, [shape.at(v) for v in x]))
    a = shape.holes[0][1]
    exact = 2 * (np.e - 1 / np.e) - (np.sin(2 * a) / 2 + 2 * np.sin(3 * a) / 9)
    assert geometry.is_valid and geometry.geom_type == "Polygon"
    assert len(geometry.interiors) == 1
    assert abs(geometry.area - exact) < 1e-4


@pytest.mark.parametrize("name", ["three-holes", "c4-hole", "elliptic-hole"])
def test_bundled_samples_draw_and_export(name, tmp_path, capsys):
    for suffix in (".svg", ".png", ".json"):
        out = tmp_path / f"{name}{suffix}"
        code, stdout, err = run(["shape2d", SAMPLES / f"{name}.json", "-o", out], capsys)
        assert code == 0, err
        assert out.stat().st_size > 1000
    doc = json.loads((tmp_path / f"{name}.json").read_text())
    holes = {"three-holes": 3, "c4-hole": 1, "elliptic-hole": 1}[name]
    assert len(doc["holes"]) == holes and len(doc["pcts"]) == 2 * holes
    assert doc["geometry"]["type"] in ("Polygon", "MultiPolygon")
    assert (tmp_path / f"{name}.svg").read_text().lstrip().startswith("<?xml")


def test_samples_match_their_truth():
    for name in ("three-holes", "c4-hole", "elliptic-hole"):
        doc = read_sections_json(SAMPLES / f"{name}.json")
        shape = doc["truth"]
        for v, s in zip(doc["x"], doc["samples"]):
            assert s.equals(shape.at(v), tol=1e-12)


@pytest.mark.parametrize("content, match", [
    ("not json", "malformed JSON"),
    ('{"x": [0, 1]}', 'expected an object with "x" and "sections"'),
    ('{"x": [0, 1], "sections": [[[0, 1]]]}', "2 x values but"),
    ('{"x": [0, 1], "sections": [[[0, 1]], [[3, 2]]]}', "section 1 \\(x = 1\\): .*left > right"),
    ('{"x": [1, 0], "sections": [[[0, 1]], [[0, 2]]]}', "strictly increasing"),
    ('{"x": [0, 1], "sections": [[[0, 1]], [[0, 2]]], "method": "nearest"}', "unknown method 'nearest'"),
    ('{"x": [0, 1], "sections": [[[0, 1]], [[0, 2]]], "truth": "moon"}', "unknown truth 'moon'"),
])
def test_bad_input_is_one_line_naming_the_file(content, match, tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text(content)
    before = bad.read_bytes()
    code, _, err = run(["shape2d", bad, "-o", tmp_path / "out.svg"], capsys)
    assert code == 1
    assert len(err.strip().splitlines()) == 1 and str(bad) in err
    assert re.search(match, err), err
    assert not (tmp_path / "out.svg").exists()
    assert bad.read_bytes() == before


def test_unknown_output_type_and_existing_output(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_:  # a usage error
        run(["shape2d", SAMPLES / "c4-hole.json", "-o", tmp_path / "shape.pdf"], capsys)
    assert exit_.value.code == 2 and "shape.pdf': use one of .svg, .png, .json" in capsys.readouterr().err
    out = tmp_path / "shape.svg"
    out.write_text("keep")
    code, _, err = run(["shape2d", SAMPLES / "c4-hole.json", "-o", out], capsys)
    assert code == 1 and "exists" in err and out.read_text() == "keep"


def test_shape_json_round_trips(tmp_path):
    shape = analytic.shape2d("elliptic-hole")
    path = tmp_path / "e.json"
    path.write_text(json.dumps(shape_json(shape, np.linspace(-1, 1, 11), method="holder")))
    doc = read_sections_json(path)
    assert doc["method"] == "holder" and doc["truth"].name == "elliptic-hole" and len(doc["samples"]) == 11
