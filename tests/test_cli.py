"""The command line: entry points, samples, bad input, the README's Quick start."""

import copy
import hashlib
import io
import json
import pathlib
import re
import subprocess
import sys
import time

import numpy as np
import pytest
from _mutate import apply_edits, tree_paths
from conftest import ROOT, SAMPLES, make_rtstruct
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from reconstruct import __version__
from reconstruct.cli import main
from reconstruct.export import read_mesh


def run(argv, capsys):
    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def quick_start_lines():
    text = (ROOT / "README.md").read_text()
    block = re.search(r"## Quick start\s+```\n(.*?)```", text, re.S)
    return [line for line in block.group(1).splitlines() if line.strip()]


def test_quick_start_has_exactly_two_lines():
    install_and_run, install_and_test = quick_start_lines()
    assert "pip install" in install_and_run and "demo" in install_and_run
    assert "pip install" in install_and_test and "pytest" in install_and_test


def test_quick_start_lines_make_and_use_a_virtual_environment():
    """A distribution's own Python installs with pip only into a virtual
    environment (PEP 668): each line makes one and runs everything in it."""
    for line in quick_start_lines():
        first, *rest = [part.strip() for part in line.split("&&")]
        assert first == "python3 -m venv .venv"
        assert rest and all(part.startswith(".venv/bin/python -m ") for part in rest)


def test_ci_runs_the_readme_test_line():
    ci = (ROOT / ".ci" / "run").read_text()
    assert "README.md" in ci and "sed -n 2p" in ci
    # its own install goes where the line's does
    assert "python3 -m pip" not in ci and ".venv/bin/python -m pip install" in ci


def test_version(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["--version"])
    assert exit_.value.code == 0
    assert capsys.readouterr().out.strip() == f"reconstruct {__version__}"


def test_checkout_entry_point_runs_the_same_main():
    out = subprocess.run([sys.executable, str(ROOT / "cli.py"), "--help"], capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0
    assert "usage: reconstruct" in out.stdout


def test_a_closed_stderr_is_no_error(tmp_path):
    """With file descriptor 2 closed Python has no sys.stderr: the notes
    are not printed, and the job runs as it would."""
    import os

    out = tmp_path / "shell.stl"
    done = subprocess.run([sys.executable, "-m", "reconstruct", "mesh", str(SAMPLES / "shell.json"), "-o", str(out),
                           "--levels", "1", "--pixel-size", "0.02"], stdout=subprocess.PIPE, text=True, cwd=ROOT,
                          preexec_fn=lambda: os.close(2))
    assert done.returncode == 0 and out.exists()
    assert "watertight: True" in done.stdout and "pixel size" not in done.stdout


@pytest.mark.parametrize("command", ["mesh", "info", "demo"])
def test_every_subcommand_has_help_with_examples(command, capsys):
    with pytest.raises(SystemExit) as exit_:
        main([command, "--help"])
    assert exit_.value.code == 0
    assert "examples:" in capsys.readouterr().out


def test_usage_errors_exit_2(capsys, tmp_path):
    with pytest.raises(SystemExit) as exit_:
        main(["mesh", str(SAMPLES / "shell.json")])  # no -o
    assert exit_.value.code == 2
    with pytest.raises(SystemExit) as exit_:
        main(["mesh", str(SAMPLES / "shell.json"), "-o", str(tmp_path / "x.xyz")])
    assert exit_.value.code == 2
    assert not (tmp_path / "x.xyz").exists()


@pytest.mark.parametrize("sample, extra", [
    ("shell.json", ["--pixel-size", "0.02"]),
    ("masks", []),
    ("ball.geojson", ["--pixel-size", "0.02"]),
])
def test_command_on_every_sample(sample, extra, tmp_path, capsys):
    out = tmp_path / "mesh.stl"
    code, stdout, err = run(["mesh", SAMPLES / sample, "-o", out, "--quiet", "--levels", "2",
                             "--report", tmp_path / "r.json", "--sections-out", tmp_path / "s.json", *extra], capsys)
    assert code == 0, err
    assert "watertight: True" in stdout
    assert read_mesh(out).is_watertight
    report = json.loads((tmp_path / "r.json").read_text())
    assert all(s["reconstruction"]["mesh"]["watertight"] for s in report["structures"].values())
    assert all(s["leave_one_out"]["per_section"] for s in report["structures"].values())
    refined = json.loads((tmp_path / "s.json").read_text())
    assert len(refined["slices"]) > 3


def test_info(capsys):
    code, out, _ = run(["info", SAMPLES / "masks"], capsys)
    assert code == 0
    assert "13 sections" in out and "1 hole(s)" in out
    code, out, _ = run(["info", SAMPLES / "shell.json", "--json"], capsys)
    assert json.loads(out)["structures"][0]["sections"] == 9


def test_label_images_become_named_nodes_or_files(tmp_path, capsys):
    vol = np.zeros((4, 30, 30), np.uint8)
    vol[:, 5:12, 5:12] = 3
    vol[:, 15:25, 15:25] = 7
    np.save(tmp_path / "labels.npy", vol)
    code, _, err = run(["mesh", tmp_path / "labels.npy", "--z-spacing", "1", "--pixel-spacing", "1",
                        "-o", tmp_path / "organs.glb", "--quiet", "--levels", "1"], capsys)
    assert code == 0, err
    import trimesh

    scene = trimesh.load(tmp_path / "organs.glb")
    assert sorted(scene.geometry) == ["label-3", "label-7"]
    code, _, _ = run(["mesh", tmp_path / "labels.npy", "--z-spacing", "1", "--pixel-spacing", "1",
                      "-o", tmp_path / "organ.stl", "--quiet", "--levels", "1"], capsys)
    assert code == 0
    assert (tmp_path / "organ-label-3.stl").exists() and (tmp_path / "organ-label-7.stl").exists()


@pytest.mark.slow
def test_demo_leaves_the_promised_files(tmp_path, capsys):
    code, out, err = run(["demo", "-o", tmp_path / "demo", "--quiet"], capsys)
    assert code == 0, err
    for name in ("shell.stl", "shell.glb", "report.json"):
        assert (tmp_path / "demo" / name).exists()
    assert read_mesh(tmp_path / "demo" / "shell.stl").is_watertight


# --- bad input: a one-line error naming the file, exit 1, nothing written -------------

GOOD = {"units": "mm", "slices": [
    {"z": 0.0, "polygons": [{"exterior": [[0, 0], [1, 0], [1, 1], [0, 1]], "holes": []}]},
    {"z": 1.0, "polygons": [{"exterior": [[0, 0], [2, 0], [2, 2], [0, 2]]}]},
    {"z": 2.0, "polygons": [{"exterior": [[0, 0], [1, 0], [1, 1], [0, 1]]}]},
]}


def mutated(change):
    doc = copy.deepcopy(GOOD)
    change(doc)
    return doc


def _set(path, value):
    def change(doc):
        target = doc
        for key in path[:-1]:
            target = target[key]
        target[path[-1]] = value
    return change


BAD_JSON = {
    "polygon with 2 points": (_set(["slices", 1, "polygons", 0, "exterior"], [[0, 0], [1, 1]]),
                              r"slice 1 \(z = 1.0\), polygon 0, exterior: a ring needs at least 3 distinct points"),
    "NaN coordinate": (_set(["slices", 0, "polygons", 0, "exterior", 2], [float("nan"), 1.0]),
                       r"slice 0 \(z = 0.0\), polygon 0, exterior: point 2 is \[nan, 1.0\]; "
                       r"coordinates must be finite"),
    "infinite coordinate": (_set(["slices", 2, "polygons", 0, "exterior", 1], [1e400, 0.0]),
                            r"slice 2 \(z = 2.0\), polygon 0, exterior: point 1 is \[inf, 0.0\]"),
    "self-intersecting ring": (_set(["slices", 1, "polygons", 0, "exterior"], [[0, 0], [2, 2], [2, 0], [0, 2]]),
                               r"slice 1 \(z = 1.0\), polygon 0: invalid polygon \(Self-intersection\[1 1\]\); "
                               r"fix it or repair it \(pass --repair\)"),
    "z missing": (lambda d: d["slices"][1].pop("z"), r"slice 1 has no z"),
    "z not a number": (_set(["slices", 1, "z"], "one"), r'slice 1: z must be a number, got "one"'),
    "z duplicated": (_set(["slices", 2, "z"], 1.0), r"slice 2 \(z = 1.0\) repeats the z of slice 1"),
    "z unsorted": (_set(["slices", 2, "z"], 0.5),
                   r"slice 2 \(z = 0.5\) is below slice 1 \(z = 1.0\); slices must be sorted"),
    "every section empty": (lambda d: [s.update(polygons=[]) for s in d["slices"]], r"every section is empty"),
}


def check_refused(argv, message, out_path, capsys):
    code, stdout, err = run(argv, capsys)
    assert code == 1
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert re.search(message, err), err
    assert not out_path.exists()
    return err


@pytest.mark.parametrize("case", sorted(BAD_JSON))
def test_bad_slice_json(case, tmp_path, capsys):
    change, message = BAD_JSON[case]
    src = tmp_path / "bad.json"
    src.write_text(json.dumps(mutated(change)))
    before = hashlib.sha256(src.read_bytes()).hexdigest()
    err = check_refused(["mesh", src, "-o", tmp_path / "out.stl"], message, tmp_path / "out.stl", capsys)
    assert str(src) in err
    assert hashlib.sha256(src.read_bytes()).hexdigest() == before  # the input is never modified


def test_self_intersection_can_be_repaired(tmp_path, capsys):
    src = tmp_path / "bowtie.json"
    src.write_text(json.dumps(mutated(BAD_JSON["self-intersecting ring"][0])))
    code, _, err = run(["mesh", src, "-o", tmp_path / "out.stl", "--repair", "--pixel-size", "0.02"], capsys)
    assert code == 0
    assert "repaired an invalid polygon (Self-intersection" in err


def test_missing_unreadable_and_malformed_files(tmp_path, capsys):
    out = tmp_path / "out.stl"
    check_refused(["mesh", tmp_path / "none.json", "-o", out], r"none.json: no such file or folder", out, capsys)
    binary = tmp_path / "binary.json"
    binary.write_bytes(b"\xff\xfe\x00garbage")
    check_refused(["mesh", binary, "-o", out], r"binary.json: cannot read the file", out, capsys)
    broken = tmp_path / "broken.json"
    broken.write_text('{"slices": [ {"z": 0, ')
    check_refused(["mesh", broken, "-o", out], r"broken.json: malformed JSON: .* at line 1, column", out, capsys)


def test_bad_mask_folders(tmp_path, capsys):
    import imageio.v3 as iio

    out = tmp_path / "out.stl"
    folder = tmp_path / "masks"
    folder.mkdir()
    iio.imwrite(folder / "a1.png", np.zeros((10, 10), np.uint8))
    iio.imwrite(folder / "a2.png", np.full((12, 10), 255, np.uint8))
    check_refused(["mesh", folder, "-o", out, "--z-spacing", "1", "--pixel-spacing", "1"],
                  r"a2.png: image shape \(12, 10\) differs from a1.png's \(10, 10\)", out, capsys)
    check_refused(["mesh", folder, "-o", out],
                  r"masks: the section spacing and the pixel size are needed \(the folder has no slices.json "
                  r"manifest\) \(give --z-spacing and --pixel-spacing\)", out, capsys)
    photo = tmp_path / "photo"
    photo.mkdir()
    rgb = np.random.default_rng(0).integers(0, 255, (10, 10, 3), dtype=np.uint8)
    iio.imwrite(photo / "p1.png", rgb)
    check_refused(["mesh", photo, "-o", out, "--z-spacing", "1", "--pixel-spacing", "1"],
                  r"p1.png: a colour image is not a mask", out, capsys)
    grey = tmp_path / "grey.npy"
    np.save(grey, np.random.default_rng(1).random((3, 8, 8)))
    check_refused(["mesh", grey, "-o", out, "--z-spacing", "1", "--pixel-spacing", "1"],
                  r"grey.npy: a floating-point image with values other than 0 and one level is not a mask", out, capsys)


def test_rtstruct_without_the_roi(tmp_path, capsys):
    from shapely.geometry import box

    path = make_rtstruct(tmp_path / "rs.dcm", {"PTV": [(0.0, [box(0, 0, 10, 10).exterior])]})
    out = tmp_path / "out.stl"
    check_refused(["mesh", path, "--roi", "Heart", "-o", out], r"rs.dcm: no ROI named 'Heart' \(ROIs: PTV\)", out,
                  capsys)
    code, out_, _ = run(["info", path], capsys)
    assert code == 0 and "PTV" in out_


def test_grid_over_the_memory_limit(tmp_path, capsys):
    out = tmp_path / "out.stl"
    err = check_refused(["mesh", SAMPLES / "shell.json", "-o", out, "--pixel-size", "0.0005", "--max-memory", "1GiB"],
                        r"shell.json: the grid .* needs about .* over the memory limit of 1.0 GiB; "
                        r"pixel size \S+ would fit", out, capsys)
    fit = float(re.search(r"pixel size (\S+) would fit", err).group(1))
    assert 0.0005 < fit < 0.01


def test_existing_output_is_kept_without_force(tmp_path, capsys):
    out = tmp_path / "out.stl"
    out.write_bytes(b"precious")
    code, _, err = run(["mesh", SAMPLES / "shell.json", "-o", out, "--pixel-size", "0.05"], capsys)
    assert code == 1 and "the file exists (use --force to overwrite it)" in err
    assert out.read_bytes() == b"precious"
    code, _, _ = run(["mesh", SAMPLES / "shell.json", "-o", out, "--pixel-size", "0.05", "--force", "--quiet"], capsys)
    assert code == 0 and read_mesh(out).is_watertight


def test_z_too_far_for_a_float32_mesh_is_one_line(tmp_path, capsys):
    """A section far away (the mutation test found 3.5e11): the mesh cannot be stored, said in one line."""
    doc = copy.deepcopy(GOOD)
    doc["slices"][0]["z"] = -3.5e13  # vertices of the far cap merge (at 3.5e11 a few did, by chance)
    src = tmp_path / "far.json"
    src.write_text(json.dumps(doc))
    out = tmp_path / "out.stl"
    argv = ["mesh", src, "-o", out, "--pixel-size", "0.1", "--levels", "1", "--quiet"]
    code, _, err = run(argv, capsys)
    assert code == 1
    assert len(err.strip().splitlines()) == 1 and f"{src}: " in err and "32-bit floats" in err
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["far.json"]


# --- random mutations: success or a clean exit 1, never a traceback ----------------------

JUNK = st.one_of(st.none(), st.booleans(), st.integers(-10, 10), st.floats(allow_nan=True, allow_infinity=True),
                 st.text(max_size=5), st.lists(st.integers(0, 3), max_size=3), st.just({}), st.just([[0, 0]]))


@settings(max_examples=int(__import__("os").environ.get("MUTATIONS", 60)), deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_random_mutations_fail_cleanly(data, tmp_path_factory, capsys):
    doc = copy.deepcopy(GOOD)
    paths = list(tree_paths(doc))
    # Every draw is made up front, so that replays draw the same things.
    edits = data.draw(st.lists(st.tuples(st.sampled_from(paths), st.booleans(), JUNK), min_size=1, max_size=3))
    doc = apply_edits(doc, edits)
    folder = tmp_path_factory.mktemp("mut")
    src = folder / "m.json"
    src.write_text(json.dumps(doc))
    out = folder / "out.stl"
    code, _, err = run(["mesh", src, "-o", out, "--pixel-size", "0.1", "--levels", "1", "--quiet"], capsys)
    assert code in (0, 1)
    assert "Traceback" not in err and "internal error" not in err
    if code == 1:
        assert len(err.strip().splitlines()) == 1 and not out.exists()
    else:
        assert read_mesh(out).is_watertight


def test_worker_options(capsys, tmp_path):
    out = tmp_path / "s.stl"
    for bad in (["--jobs", "0"], ["--jobs", "2", "--scheduler", "tcp://127.0.0.1:1"]):
        with pytest.raises(SystemExit) as exit_:
            main(["mesh", str(SAMPLES / "shell.json"), "-o", str(out), "--quiet", *bad])
        assert exit_.value.code == 2
    assert not out.exists()
    code, stdout, _ = run(["mesh", SAMPLES / "shell.json", "-o", out, "--quiet", "--levels", "1", "--jobs", "2",
                           "--pixel-size", "0.02"], capsys)
    assert code == 0 and out.exists()


@pytest.mark.slow
def test_unreachable_scheduler_is_one_line(capsys, tmp_path):
    pytest.importorskip("distributed")
    out = tmp_path / "s.stl"
    code, _, err = run(["mesh", SAMPLES / "shell.json", "-o", out, "--quiet", "--scheduler", "tcp://127.0.0.1:9"],
                       capsys)
    assert code == 1 and not out.exists()
    assert len(err.strip().splitlines()) == 1
    assert re.match(r"reconstruct: error: scheduler tcp://127\.0\.0\.1:9: cannot connect", err)


# --- random multi-part stacks: tiny and far-apart parts at random pixel sizes -------------

_PART = st.tuples(st.floats(-6, 6), st.floats(-6, 6), st.floats(-2.5, 0.5), st.integers(3, 12))  # x, y, log10 r, sides


def _polygon_part(x, y, log_r, sides):
    r = 10.0 ** log_r
    return [[x + r * np.cos(2 * np.pi * k / sides), y + r * np.sin(2 * np.pi * k / sides)] for k in range(sides)]


@settings(max_examples=int(__import__("os").environ.get("MULTIPART", 100)), deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(sections=st.lists(st.lists(_PART, min_size=0, max_size=4), min_size=1, max_size=10),
       pixel=st.sampled_from([0.05, 0.1, 0.15, 0.17, 0.2, 0.25, 0.4]),
       scheme=st.sampled_from(["chaikin", "linear", "sdf", "cubic"]))
# A two-section run whose end parts are a pixel each: their caps would be
# 0.003 of a pixel high, slivers that 32-bit floats collapse.
@example(sections=[[(0.0, 0.0, 0.40625, 4)], [(0.0, 3.0, -1.0, 3), (2.0, 1.0, -1.0, 3)]], pixel=0.1,
         scheme="chaikin")
# Two small parts that end inside a run with tips 2e-8 apart: their sample
# sections must not both be added (slivers again).
@example(sections=[[(0.0, 0.0, 0.0, 3)], [(0.0, 0.0, 0.0, 3), (0.0, 1.0, -0.875, 6), (1.625, 0.0, -0.8125, 9)]],
         pixel=0.05, scheme="chaikin")
def test_random_multi_part_stacks_never_fail_internally(sections, pixel, scheme, tmp_path_factory, capsys):
    """Success or one clean line naming the file, whatever the parts: a stack that reads is never an internal error."""
    from shapely.geometry import Polygon

    slices = []
    for k, parts in enumerate(sections):
        polys = [Polygon(_polygon_part(*p)) for p in parts]
        kept = []  # the parts of one section must not overlap (a slice file's polygons are disjoint)
        for poly in polys:
            if all(poly.distance(q) > 0 for q in kept):
                kept.append(poly)
        slices.append({"z": 0.7 * k, "polygons": [{"exterior": [list(c) for c in q.exterior.coords]} for q in kept]})
    folder = tmp_path_factory.mktemp("parts")
    src = folder / "parts.json"
    src.write_text(json.dumps({"units": "mm", "slices": slices}))
    out = folder / "out.stl"
    code, stdout, err = run(["mesh", src, "-o", out, "--pixel-size", pixel, "--levels", "1", "--scheme", scheme,
                             "--quiet", "--jobs", "1"], capsys)
    assert code in (0, 1), err
    assert "Traceback" not in err and "internal error" not in err, err
    if code == 1:
        assert len(err.strip().splitlines()) == 1 and str(src) in err and not out.exists(), err
    else:
        assert "watertight: True" in stdout and read_mesh(out).is_watertight


# --- the README's examples, as written -----------------------------------------------------

def _readme_block(heading, language=""):
    text = (ROOT / "README.md").read_text()
    return re.search(rf"## {heading}.*?```{language}\n(.*?)```", text, re.S).group(1)


README_USE = [line for line in _readme_block("Use").splitlines() if line.strip()]


def _plan(path):
    """The RTSTRUCT the README calls plan.dcm: two closed ROIs and a point."""
    from shapely.geometry import Point

    ptv = [(z, [Point(0, 0).buffer(8 - abs(z)).exterior]) for z in (-3.0, 0.0, 3.0)]
    bladder = [(z, [Point(20, 0).buffer(5).exterior]) for z in (-2.0, 0.0, 2.0)]
    return make_rtstruct(path, {"PTV": ptv, "Bladder": bladder})


@pytest.mark.slow
@pytest.mark.parametrize("line", README_USE, ids=[" ".join(line.split()[:3]) for line in README_USE])
def test_readme_example_runs_as_written(line, tmp_path):
    import os

    (tmp_path / "sample_data").symlink_to(SAMPLES)
    _plan(tmp_path / "plan.dcm")
    _series(tmp_path / "series")
    env = dict(os.environ, PATH=f"{pathlib.Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}")
    done = subprocess.run(["bash", "-c", line], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    assert "internal error" not in done.stderr


def test_readme_python_snippet_runs_as_shown(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    exec(compile(_readme_block("Use", "python"), "README.md", "exec"), {})
    assert read_mesh(tmp_path / "object.stl").is_watertight


# --- RTSTRUCTs as users have them ------------------------------------------------------------

def test_info_lists_every_roi_of_real_files(capsys):
    from pydicom.data import get_testdata_file

    for path, rois in ((get_testdata_file("rtstruct.dcm"), ["patient", "Isocenter 1", "Isocenter 2"]),
                       (ROOT / "tests" / "data" / "rtss-anonymised-plan.dcm", ["BODY", "Areola", "Lt Lung"])):
        code, out, err = run(["info", path, "--pixel-size", "4"], capsys)
        assert code == 0, err
        assert all(name in out for name in rois)
    assert "no: no contours" in out  # Areola
    assert "file meta header" not in out  # the plan has one


def test_mesh_every_roi_of_a_plan(tmp_path, capsys):
    import trimesh

    plan = _plan(tmp_path / "plan.dcm")
    code, out, err = run(["mesh", plan, "-o", tmp_path / "plan.glb", "--levels", "1", "--max-memory", "420MiB"], capsys)
    assert code == 0, err
    assert "pixel size" in err and "chosen from the data" in err and "finest that fits" in err
    assert f"{tmp_path / 'plan.glb'} [PTV]: " in out and f"{tmp_path / 'plan.glb'} [Bladder]: " in out
    scene = trimesh.load(tmp_path / "plan.glb")
    assert sorted(scene.graph.nodes_geometry) == ["Bladder", "PTV"]
    assert all(g.is_watertight for g in scene.geometry.values())
    code, out, err = run(["mesh", plan, "-o", tmp_path / "each.stl", "--levels", "1", "--roi", "PTV",
                          "--roi", "Bladder", "--quiet", "--pixel-size", "0.2"], capsys)
    assert code == 0 and read_mesh(tmp_path / "each-PTV.stl").is_watertight
    assert read_mesh(tmp_path / "each-Bladder.stl").is_watertight


def test_a_default_pixel_size_fits_and_a_set_one_is_refused(tmp_path, capsys):
    plan = _plan(tmp_path / "plan.dcm")
    out = tmp_path / "ptv.stl"
    code, _, err = run(["mesh", plan, "--roi", "PTV", "-o", out, "--levels", "1", "--max-memory", "420MiB"], capsys)
    assert code == 0, err
    assert "PTV: pixel size" in err and "the finest that fits the memory limit" in err
    out.unlink()
    check_refused(["mesh", plan, "--roi", "PTV", "-o", out, "--levels", "1", "--max-memory", "420MiB",
                   "--pixel-size", "0.01"], r"plan.dcm: PTV: the grid .* over the memory limit", out, capsys)


def test_every_option_of_every_command_is_described():
    import argparse

    from reconstruct.cli import build_parser

    parser = build_parser()
    commands = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction)).choices
    for name, sub in commands.items():
        for action in sub._actions:
            if not isinstance(action, argparse._HelpAction):
                assert action.help, f"{name} {action.option_strings or action.dest} has no help"


def test_help_does_not_load_the_library():
    done = subprocess.run([sys.executable, "-c", "import sys, reconstruct.cli; "
                           "print(sorted(m for m in ('numpy', 'scipy', 'manifold3d', 'trimesh') if m in sys.modules))"],
                          capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "[]"


def test_outputs_never_replace_the_input_or_each_other(tmp_path, capsys):
    """An output inside an input folder (its manifest, say) or named twice is refused, even with --force."""
    import shutil

    masks = tmp_path / "masks"
    shutil.copytree(SAMPLES / "masks", masks)
    before = {p.name: p.read_bytes() for p in masks.iterdir()}
    out = tmp_path / "o.stl"
    for extra in (["--sections-out", masks / "slices.json"], ["--report", masks / "r.json"],
                  ["--report", tmp_path / "r.json", "--sections-out", tmp_path / "r.json"]):
        err = check_refused(["mesh", masks, "-o", out, "--force", "--levels", "1", *extra],
                            r"(inside the input folder|named for two outputs)", out, capsys)
        assert "reconstruct: error: " in err
    assert {p.name: p.read_bytes() for p in masks.iterdir()} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["masks"]


def test_an_input_file_is_never_an_output(tmp_path, capsys):
    """The input file itself, or another name for it (a symbolic or a hard
    link), as any output, with --force: refused, the input unchanged."""
    import os

    src = tmp_path / "s.json"
    src.write_bytes((SAMPLES / "shell.json").read_bytes())
    (tmp_path / "alias.json").symlink_to(src)
    os.link(src, tmp_path / "hard.json")
    before = _contents(tmp_path)
    for target in ("s.json", "alias.json", "hard.json"):
        for option in ("--sections-out", "--report"):
            argv = ["mesh", src, "-o", tmp_path / "o.stl", "--force", "--levels", "1", "--pixel-size", "0.02",
                    option, tmp_path / target]
            code, _, err = run(argv, capsys)
            assert code == 1 and len(err.strip().splitlines()) == 1 and "s.json" in err, (argv, err)
    assert _contents(tmp_path) == before


def test_the_longest_legal_output_name_is_written(tmp_path, capsys):
    out = tmp_path / ("x" * 251 + ".stl")  # 255 bytes, NAME_MAX
    code, _, err = run(["mesh", SAMPLES / "shell.json", "-o", out, "--pixel-size", "0.02", "--levels", "1",
                        "--quiet"], capsys)
    assert code == 0 and out.stat().st_size > 0 and sorted(tmp_path.iterdir()) == [out], err
    code, _, err = run(["mesh", SAMPLES / "shell.json", "-o", tmp_path / ("y" * 252 + ".stl"), "--quiet"], capsys)
    assert code == 1 and "longer than the 255 bytes" in err and len(err.strip().splitlines()) == 1, err


def test_a_folder_or_a_dangling_link_at_the_output_is_refused(tmp_path, capsys):
    folder = tmp_path / "out.stl"
    folder.mkdir()
    err = check_refused(["mesh", SAMPLES / "shell.json", "-o", folder, "--force", "--levels", "1"],
                        r"out.stl: is a folder, not a file$", tmp_path / "none", capsys)
    assert "--force" not in err
    link = tmp_path / "link.stl"
    link.symlink_to(tmp_path / "nowhere.stl")
    check_refused(["mesh", SAMPLES / "shell.json", "-o", link, "--levels", "1"],
                  r"link.stl: the file exists \(use --force to overwrite it\)", tmp_path / "nowhere.stl", capsys)
    assert link.is_symlink() and not (tmp_path / "nowhere.stl").exists()


# --- signals: clean up, stop the workers, say one line -------------------------------------


def _signalled(tmp_path, sig, *, group, delay=4.0, when_writing=False):
    """A mesh job with two workers, signalled after ``delay`` seconds (or, with
    ``when_writing``, as soon as its first temporary output file appears):
    its exit code, its stderr, whether any process of its group is left, and
    the files left in its output folder."""
    import os
    import time

    out = tmp_path / "out"
    out.mkdir()
    # Writing: a smaller job without a report, so that the write comes soon.
    options = ["--pixel-size", "0.005"] if when_writing else ["--pixel-size", "0.0025", "--report",
                                                               str(out / "r.json")]
    # A shell without job control starts a background command with SIGINT
    # ignored, and the job would inherit that: as from a terminal, it has
    # the default action.
    job = subprocess.Popen([sys.executable, "-m", "reconstruct", "mesh", str(SAMPLES / "shell.json"), *options,
                            "-o", str(out / "s.stl"), "--quiet", "--jobs", "2"], stdout=subprocess.PIPE,
                           preexec_fn=_default_interrupt,
                           stderr=subprocess.PIPE, text=True, start_new_session=True, cwd=ROOT)
    if when_writing:
        deadline = time.monotonic() + 120
        while not any(p.name.endswith(".part") for p in out.iterdir()) and time.monotonic() < deadline:
            time.sleep(0.01)
        assert job.poll() is None, "the job ended before it wrote"
    else:
        time.sleep(delay)
    (os.killpg if group else os.kill)(job.pid, sig)
    _, err = job.communicate(timeout=120)
    left = True
    for _ in range(50):
        try:
            os.killpg(job.pid, 0)
        except ProcessLookupError:
            left = False
            break
        if all(_zombie(pid) for pid in _group(job.pid)):
            left = False
            break
        time.sleep(0.1)
    return job.returncode, err, left, sorted(p.name for p in out.iterdir())


def _default_interrupt():
    import signal

    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _group(pgid):
    import os

    pids = []
    for d in pathlib.Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                if os.getpgid(int(d.name)) == pgid:
                    pids.append(int(d.name))
            except ProcessLookupError:
                pass
    return pids


def _zombie(pid):
    try:
        return (pathlib.Path("/proc") / str(pid) / "stat").read_text().split(")")[-1].split()[0] == "Z"
    except OSError:
        return True


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="process groups and /proc as on Linux")
@pytest.mark.parametrize("signame, code, word", [("SIGTERM", 143, "terminated"), ("SIGINT", 130, "interrupted")])
@pytest.mark.parametrize("group", [False, True], ids=["process", "group"])
@pytest.mark.parametrize("when_writing", [False, True], ids=["workers", "writing"])
def test_a_signal_cleans_up_and_stops_the_workers(tmp_path, signame, code, word, group, when_writing):
    import signal

    rc, err, left, files = _signalled(tmp_path, getattr(signal, signame), group=group, when_writing=when_writing)
    assert rc == code and err.strip() == f"reconstruct: {word}", err  # one line, no worker's traceback
    assert not left and files == []


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="process groups and /proc as on Linux")
def test_the_workers_die_with_their_parent(tmp_path):
    """The parent killed outright, while its two workers compute: they go
    too (what it was writing cannot be cleaned up, and is not asked for)."""
    import signal

    rc, _, left, _ = _signalled(tmp_path, signal.SIGKILL, group=False)
    assert rc == -signal.SIGKILL and not left


@pytest.mark.slow
def test_a_file_that_another_process_creates_meanwhile_is_kept(tmp_path):
    """Without --force, the output name checked free at the start is taken
    by another process while the job writes: the job refuses, in one line,
    and the other process's file is left as it wrote it."""
    import time

    out = tmp_path / "s.stl"
    job = subprocess.Popen([sys.executable, "-m", "reconstruct", "mesh", str(SAMPLES / "shell.json"), "-o", str(out),
                            "--pixel-size", "0.005", "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                           text=True, cwd=ROOT)
    deadline = time.monotonic() + 120
    while not any(p.name.endswith(".part") for p in tmp_path.iterdir()) and time.monotonic() < deadline:
        time.sleep(0.01)
    assert job.poll() is None, "the job ended before it wrote"
    subprocess.run([sys.executable, "-c", f"open({str(out)!r}, 'x').write('theirs')"], check=True)
    _, err = job.communicate(timeout=120)
    assert job.returncode == 1 and len(err.strip().splitlines()) == 1 and str(out) in err, err
    assert out.read_text() == "theirs" and sorted(p.name for p in tmp_path.iterdir()) == ["s.stl"]


# --- hostile inputs of issue 22: a named error, exit 1, nothing written -------------------


def _hostile(tmp_path, name):
    """Write one hostile input; return its path and the extra options."""
    good = copy.deepcopy(GOOD)
    src = tmp_path / name
    if name == "deep.json":
        src.write_text("[" * 100_000 + "]" * 100_000)
    elif name == "bigint_z.json":
        src.write_text(json.dumps(good).replace('"z": 0.0', '"z": 1' + "0" * 400, 1))
    elif name == "bigint_xy.json":
        src.write_text(json.dumps(good).replace("[1, 0]", "[1" + "0" * 400 + ", 0]", 1))
    elif name == "truth_string.json":
        good["metadata"] = {"truth": "shell"}
        src.write_text(json.dumps(good))
        return src, ["--report", str(tmp_path / "r.json")]
    elif name in ("properties_list.geojson", "geometry_string.geojson"):
        feature = {"type": "Feature", "properties": {"z": 0}, "geometry": {"type": "Polygon", "coordinates": [
            [[0, 0], [1, 0], [1, 1], [0, 0]]]}}
        if name.startswith("properties"):
            feature["properties"] = [1]
        else:
            feature["geometry"] = "Polygon"
        src.write_text(json.dumps({"type": "FeatureCollection", "features": [feature]}))
    elif name in ("string_z.npz", "object_z.npz"):
        z = np.array(["a", "b"]) if name.startswith("string") else np.array([{}, 1], dtype=object)
        np.savez(src, mask=np.ones((2, 4, 4), bool), z=z)
    elif name in ("manifest_z5", "manifest_file_list", "manifest_no_files"):
        import imageio.v3 as iio

        src.mkdir()
        for k in range(2):
            iio.imwrite(src / f"{k}.png", np.full((4, 4), 255, np.uint8))
        manifest = {"manifest_z5": {"pixel_spacing": 1, "z": 5},
                    "manifest_file_list": {"pixel_spacing": 1, "files": [{"file": ["0.png"], "z": 0}]},
                    "manifest_no_files": {"pixel_spacing": 1, "files": []}}[name]
        (src / "slices.json").write_text(json.dumps(manifest))
    elif name == "truncated.dcm":
        plan = (ROOT / "tests" / "data" / "rtss-anonymised-plan.dcm").read_bytes()
        src.write_bytes(plan[: len(plan) // 3])
    elif name == "no_pages.tif":  # tifffile also logs this on a line of its own
        src.write_bytes(b"II*\x00" + b"\x00" * 40)
        return src, ["--z-spacing", "1", "--pixel-spacing", "1"]
    elif name == "xy_1e300.json":
        src.write_text(json.dumps(good).replace("[1, 0]", "[1e300, 0]", 1))
    elif name in ("z_1e300_apart.json", "z_1e-12_apart.json"):
        good["slices"] = good["slices"][:2]
        good["slices"][1]["z"] = 1e300 if "1e300" in name else 1e-12
        src.write_text(json.dumps(good))
    elif name.startswith("rt_"):
        src.write_bytes(_broken_rtstruct(name))
    return src, []


def _broken_rtstruct(name):
    """The plan with one attribute broken as a file written elsewhere may
    have it (raw values bypass pydicom's checks)."""
    import io

    import pydicom

    ds = pydicom.dcmread(ROOT / "tests" / "data" / "rtss-anonymised-plan.dcm")
    contour = ds.ROIContourSequence[0].ContourSequence[0]
    if name == "rt_no_name.dcm":
        del ds.StructureSetROISequence[0].ROIName
    elif name == "rt_no_reference.dcm":
        del ds.ROIContourSequence[0].ReferencedROINumber
    else:
        contour["ContourData"]._value = {"rt_seven_values.dcm": b"1\\2\\3\\4\\5\\6\\7", "rt_no_values.dcm": b"",
                                         "rt_text_values.dcm": b"x\\y\\z"}[name]
    out = io.BytesIO()
    ds.save_as(out)
    return out.getvalue()


@pytest.mark.parametrize("name", ["deep.json", "bigint_z.json", "bigint_xy.json", "truth_string.json",
                                  "properties_list.geojson", "geometry_string.geojson", "string_z.npz",
                                  "object_z.npz", "manifest_z5", "manifest_file_list", "manifest_no_files",
                                  "truncated.dcm", "no_pages.tif", "xy_1e300.json", "z_1e300_apart.json",
                                  "z_1e-12_apart.json", "rt_no_name.dcm", "rt_no_reference.dcm"])
def test_hostile_inputs_are_named_errors(tmp_path, capsys, name):
    src, extra = _hostile(tmp_path, name)
    before = _contents(tmp_path)
    out = tmp_path / "out.stl"
    code, _, err = run(["mesh", src, "-o", out, "--pixel-size", "0.25", "--levels", "1", "--quiet", *extra], capsys)
    assert code == 1 and len(err.strip().splitlines()) == 1 and str(src) in err, err
    assert "internal error" not in err and "Traceback" not in err and "object has no attribute" not in err
    assert _contents(tmp_path) == before  # nothing written, nothing changed, byte for byte


def test_a_contour_without_points_is_skipped_with_a_note(tmp_path, capsys):
    src = tmp_path / "rt_no_values.dcm"
    src.write_bytes(_broken_rtstruct(src.name))
    code, out, _ = run(["info", src], capsys)
    assert code == 0 and "note: 1 contour(s) of fewer than 3 distinct points or of no area: skipped" in out, out


@pytest.mark.parametrize("name, message", [("rt_seven_values.dcm", "ContourData must be x, y, z triples"),
                                           ("rt_text_values.dcm", "ContourData must be x, y, z triples")])
def test_a_bad_contour_stops_its_roi_alone(tmp_path, capsys, name, message):
    """The ROI with the broken contour is named with its reason and not
    meshed; the others are; asked for by name, it is refused in one line."""
    import pydicom

    src = tmp_path / name
    src.write_bytes(_broken_rtstruct(name))
    ds = pydicom.dcmread(src)
    number = int(ds.ROIContourSequence[0].ReferencedROINumber)
    roi = next(str(r.ROIName) for r in ds.StructureSetROISequence if int(r.ROINumber) == number)
    code, out, err = run(["info", src], capsys)
    assert code == 0 and re.search(rf"{re.escape(roi)} .* no: .*{message}", out), out
    before = _contents(tmp_path)
    target = tmp_path / "out.glb"
    code, out, err = run(["mesh", src, "-o", target, "--pixel-size", "4", "--levels", "1"], capsys)
    assert code == 0 and f"ROI {roi!r} is not meshed" in err and f"[{roi}]" not in out
    assert out.count(f"{target} [") == sum(1 for r in ds.StructureSetROISequence) - 2  # and the ROI without contours
    assert len(_contents(tmp_path)) == len(before) + 1
    target.unlink()
    code, _, err = run(["mesh", src, "-o", target, "--roi", roi, "--quiet"], capsys)
    assert code == 1 and len(err.strip().splitlines()) == 1 and str(src) in err and "cannot be meshed" in err, err
    assert _contents(tmp_path) == before


def _contents(folder):
    return {p.relative_to(folder): p.read_bytes() if p.is_file() else None for p in sorted(folder.rglob("*"))}


def test_a_huge_pixel_size_is_a_named_error(tmp_path, capsys):
    code, _, err = run(["mesh", SAMPLES / "shell.json", "-o", tmp_path / "o.stl", "--pixel-size", "1e300", "--quiet"],
                       capsys)
    assert code == 1 and len(err.strip().splitlines()) == 1 and "shell.json" in err and "internal" not in err, err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("argv", [["convergence", "ball", "--spacings", "abc"],
                                  ["convergence", "ball", "--spacings", "0"],
                                  ["convergence", "ball", "--spacings", ","],
                                  ["compare", str(SAMPLES / "shell.json"), "--schemes", ","]])
def test_bad_lists_are_usage_errors(argv, tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_:
        main(argv + ["-o" if argv[0] == "convergence" else "--report", str(tmp_path / "x.png")])
    assert exit_.value.code == 2 and not list(tmp_path.iterdir())
    option = argv[-2]
    assert f"error: argument {option}: " in capsys.readouterr().err.strip().splitlines()[-1]


@pytest.mark.parametrize("argv, match", [
    (["mesh", str(SAMPLES / "shell.json"), "--scheme", "bspline99"], "bspline<m> takes a degree m from 1 to 9"),
    (["mesh", str(SAMPLES / "shell.json"), "--pixel-size", "1e-300"], "pixel"),
    (["sample", "shell", "--spacing", "1e-7"], "more than 10000 sections")])
def test_work_without_bound_is_refused_at_once(argv, match, tmp_path, capsys):
    import time

    t0 = time.perf_counter()
    code, _, err = run(argv + ["-o", tmp_path / ("x.json" if argv[0] == "sample" else "x.stl"), "--quiet"]
                       if argv[0] != "sample" else argv + ["-o", tmp_path / "x.json"], capsys)
    assert code == 1 and re.search(match, err) and len(err.strip().splitlines()) == 1, err
    assert time.perf_counter() - t0 < 5 and not list(tmp_path.iterdir())


@pytest.fixture
def small_disk(tmp_path):
    """A 512 KiB tmpfs, where root can mount one (skipped otherwise)."""
    import os

    folder = tmp_path / "disk"
    folder.mkdir()
    if os.geteuid() != 0 or subprocess.run(["mount", "-t", "tmpfs", "-o", "size=512k", "tmpfs", str(folder)],
                                           capture_output=True).returncode != 0:
        pytest.skip("cannot mount a tmpfs here")
    try:
        yield folder
    finally:
        subprocess.run(["umount", str(folder)], capture_output=True)


def test_a_full_disk_is_one_line_and_leaves_nothing(small_disk, capsys):
    out = small_disk / "shell.stl"  # about 2 MB of STL: the disk fills while it is written
    code, stdout, err = run(["mesh", SAMPLES / "shell.json", "-o", out, "--report", small_disk / "r.json",
                             "--pixel-size", "0.02", "--levels", "1", "--quiet"], capsys)
    assert code == 1 and len(err.strip().splitlines()) == 1 and "No space left on device" in err, err
    assert any(str(small_disk / name) in err for name in ("shell.stl", "r.json")) and "watertight" not in stdout, err
    assert list(small_disk.iterdir()) == []


def test_a_full_disk_at_the_third_output_leaves_none(tmp_path):
    """ENOSPC injected into the third of three outputs: the first two never take their names."""
    import errno

    from reconstruct.export import write_files

    def full():
        yield b"partial"
        raise OSError(errno.ENOSPC, "No space left on device")

    with pytest.raises(OSError, match="No space left"):
        write_files([(tmp_path / "a.stl", b"a", None), (tmp_path / "b.json", b"b", None), (tmp_path / "c.html", full(),
                                                                                           None)])
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="ru_maxrss in KiB as on Linux")
def test_the_guard_refuses_in_seconds_and_little_memory(tmp_path):
    """Inputs that would need unbounded work or memory are refused in under
    5 s and 500 MB, measured on a fresh process for each (its own children only)."""
    import zipfile

    import tifffile

    deep = tmp_path / "deep.json"
    deep.write_text("[" * 100_000 + "]" * 100_000)
    shell = str(SAMPLES / "shell.json")
    out = str(tmp_path / "o.stl")
    # Images whose headers declare far more than they hold (sparse files,
    # or an archive member with its header only), and 5000 labels in 1 MB.
    tifffile.imwrite(tmp_path / "big.tif", shape=(40000, 40000), dtype=np.uint8)
    np.lib.format.open_memmap(tmp_path / "big.npy", mode="w+", dtype=np.uint8, shape=(2, 30000, 30000)).flush()
    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(header, {"descr": "|b1", "fortran_order": False, "shape": (2, 30000, 30000)})
    with zipfile.ZipFile(tmp_path / "big.npz", "w") as z:
        z.writestr("mask.npy", header.getvalue())
    np.save(tmp_path / "labels.npy", np.random.default_rng(0).integers(0, 5001, (30, 100, 160)).astype(np.uint16))
    spacing = ["--z-spacing", "1", "--pixel-spacing", "1"]
    images = [[cmd, str(tmp_path / name), *spacing, *extra] for name in ("big.tif", "big.npy", "big.npz", "labels.npy")
              for cmd, extra in (("info", []), ("mesh", ["-o", out]))]
    # Two squares of 0.01 some 10 000 apart: meant for pixels of 0.01 (a
    # grid of 10^11 pixels), or at the default pixel far larger than them.
    for name, metadata in (("far.json", {"pixel_size": 0.01}), ("far-default.json", {})):
        squares = [{"exterior": [[x, x], [x + 0.01, x], [x + 0.01, x + 0.01], [x, x + 0.01]]} for x in (0, 7071)]
        (tmp_path / name).write_text(json.dumps({"slices": [{"z": z, "polygons": squares} for z in (0, 1)],
                                                 "metadata": metadata}))
    far = [["mesh", str(tmp_path / name), "-o", out] for name in ("far.json", "far-default.json")]
    cases = [["mesh", str(deep), "-o", out], ["mesh", shell, "-o", out, "--pixel-size", "1e-300"], *far,
             ["convergence", "ball", "--spacings", "0.001", "-o", str(tmp_path / "c.png")],
             ["mesh", shell, "-o", out, "--pixel-size", "0.02", "--levels", "1", "--z-step", "2e-5",
              "--max-memory", "500MB"], ["mesh", shell, "-o", out, "--max-memory", "1"],
             ["mesh", shell, "-o", out, "--scheme", "bspline99"], ["sample", "shell", "-o", str(tmp_path / "s.json"),
                                                                  "--spacing", "1e-7"], *images]
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir() if p.stat().st_blocks * 512 >= p.stat().st_size}
    probe = ("import resource, subprocess, sys, time; t = time.perf_counter(); "
             "r = subprocess.run([sys.executable, '-m', 'reconstruct', *sys.argv[1:]], capture_output=True); "
             "print(r.returncode, time.perf_counter() - t, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)")
    for argv in cases:
        got = subprocess.run([sys.executable, "-c", probe, *argv], capture_output=True, text=True, cwd=ROOT)
        code, seconds, kib = got.stdout.split()
        assert int(code) == 1 and float(seconds) < 5 and int(kib) < 500 * 1024, (argv, got.stdout)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["big.npy", "big.npz", "big.tif", "deep.json",
                                                          "far-default.json", "far.json", "labels.npy"]
    assert all((tmp_path / name).read_bytes() == data for name, data in before.items())


@pytest.mark.slow
@pytest.mark.parametrize("limit, option, value", [("500MB", "--pixel-size", "0.001"), ("420MB", "--pixel-size", "0.02"),
                                                   ("500MB", "--z-step", "2e-5")])
def test_what_the_guard_suggests_it_accepts(tmp_path, capsys, limit, option, value):
    """The size that the refusal names fits: the same command with it runs."""
    base = ["mesh", SAMPLES / "shell.json", "-o", tmp_path / "o.stl", "--levels", "1", "--max-memory", limit, "--quiet"]
    if option == "--z-step":
        base += ["--pixel-size", "0.02"]
    code, _, err = run([*base, option, value], capsys)
    assert code == 1 and len(err.strip().splitlines()) == 1, err
    suggested = re.search(r"(?:pixel size|z step of) ([0-9.e+-]+) would fit", err).group(1)
    code, _, err = run([*base, option, suggested], capsys)
    assert code == 0, err


def test_no_pixel_size_fits_a_limit_below_the_sections(tmp_path, capsys):
    for extra in ([], ["--pixel-size", "0.02"]):
        code, _, err = run(["mesh", SAMPLES / "shell.json", "-o", tmp_path / "o.stl", "--max-memory", "1", *extra],
                           capsys)
        assert code == 1 and "no pixel size fits" in err and len(err.strip().splitlines()) == 1, err
    assert list(tmp_path.iterdir()) == []


def test_decimate_takes_a_face_count_or_a_share_and_keeps_the_file_closed(tmp_path, capsys):
    out = tmp_path / "shell.stl"
    base = ["mesh", SAMPLES / "shell.json", "-o", out, "--quiet", "--levels", "2", "--pixel-size", "0.02"]
    code, stdout, err = run([*base, "--decimate", "25%"], capsys)
    assert code == 0, err
    full = run([*base, "-o", tmp_path / "full.stl"], capsys)[1]
    faces = int(re.search(r"(\d+) faces", stdout).group(1))
    assert 0.2 < faces / int(re.search(r"(\d+) faces", full).group(1)) < 0.3
    assert read_mesh(out).is_watertight
    for bad in ("0%", "150%", "3", "abc", "off"):
        with pytest.raises(SystemExit) as exc:
            main([str(a) for a in [*base, "-o", tmp_path / "bad.stl", "--decimate", bad]])
        assert exc.value.code == 2
        assert "--decimate" in capsys.readouterr().err


def test_compares_of_two_inputs_keep_apart_by_default(tmp_path, capsys, monkeypatch):
    """The default report is named after the input: two compares in one
    folder (as the README runs them) both write theirs."""
    monkeypatch.chdir(tmp_path)
    for name in ("shell.json", "ball.geojson"):
        code, _, err = run(["compare", SAMPLES / name, "--schemes", "linear", "--levels", "1", "--pixel-size", "0.04",
                            "--quiet"], capsys)
        assert code == 0, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ball-compare.html", "ball-compare.json",
                                                          "shell-compare.html", "shell-compare.json"]


# --- nothing lost silently, nothing printed that a file did not mean ------------------------


def _named_cubes(path, names, x=30):
    import pydicom
    from shapely.geometry import box

    make_rtstruct(path, {f"roi{k}": [(z, [box(k * x, 0, k * x + 10, 10).exterior]) for z in (0.0, 5.0)]
                         for k in range(len(names))})
    ds = pydicom.dcmread(path)
    for item, name in zip(ds.StructureSetROISequence, names):
        item.ROIName = name
    ds.save_as(path)
    return path


@pytest.mark.parametrize("suffix", [".stl", ".glb"])
def test_every_structure_has_its_own_mesh(tmp_path, capsys, suffix):
    """ROIs whose names make one file name, and ROIs of one name: a file
    (or a node) each, and every summary line names where its mesh is."""
    import trimesh

    plan = _named_cubes(tmp_path / "plan.dcm", ["A/B", "A B", "Lung", "Lung"])
    out = tmp_path / f"p{suffix}"
    code, stdout, err = run(["mesh", plan, "-o", out, "--pixel-size", "0.5", "--levels", "1", "--quiet"], capsys)
    assert code == 0, err
    lines = [line for line in stdout.splitlines() if " faces, " in line]
    where = [line.split(": ", 1)[0] for line in lines]
    assert len(set(where)) == 4, where
    if suffix == ".stl":
        assert sorted(p.name for p in tmp_path.glob("p-*")) == ["p-A_B-2.stl", "p-A_B.stl", "p-Lung_3.stl",
                                                                  "p-Lung_4.stl"]
        volumes = {round(float(trimesh.load(p).volume)) for p in tmp_path.glob("p-*")}
        assert len(volumes) == 1  # four cubes of one size, each meshed
    else:
        scene = trimesh.load(out)
        assert sorted(scene.graph.nodes_geometry) == ["A B", "A/B", "Lung #3", "Lung #4"]
        assert where == [f"{out} [{n}]" for n in ("A/B", "A B", "Lung #3", "Lung #4")]


def test_control_characters_are_escaped_when_printed(tmp_path, capsys):
    plan = _named_cubes(tmp_path / "plan.dcm", ["A\nreconstruct: error: forged", "B"])
    src = tmp_path / "units.json"
    doc = json.loads((SAMPLES / "shell.json").read_text())
    doc["units"] = "mm\r\nreconstruct: error: forged"
    src.write_text(json.dumps(doc))
    for argv in (["info", plan], ["mesh", plan, "-o", tmp_path / "p.glb", "--pixel-size", "0.5", "--levels", "1"],
                 ["mesh", src, "-o", tmp_path / "s.stl", "--pixel-size", "0.05", "--levels", "1"]):
        code, stdout, err = run(argv, capsys)
        assert code == 0, err
        lines = (stdout + err).splitlines()
        assert not any(line.startswith("reconstruct: error") for line in lines)
        assert any("\\nreconstruct: error: forged" in line for line in lines)


@pytest.mark.parametrize("argv, message", [
    (["convergence", "ball", "--spacings", "0.5,0.5", "-o", "{tmp}/c.png"], "spacing 0.5 is given twice"),
    (["mesh", str(SAMPLES / "shell.json"), "-o", "{tmp}/o.stl", "--scheme", "nope"],
     "unknown scheme 'nope': use one of cubic, linear, chaikin, bspline<m>, sdf, spline-rows, holder-rows"),
    (["mesh", str(SAMPLES / "shell.json"), "-o", "{tmp}/missing/o.stl"], "the folder .*missing does not exist"),
])
def test_refusals_name_the_real_cause(tmp_path, capsys, argv, message):
    code, stdout, err = run([a.format(tmp=tmp_path) for a in argv] + ["--quiet"], capsys)
    assert code == 1 and len(err.strip().splitlines()) == 1 and re.search(message, err), err
    assert "Warning" not in err and not stdout and list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("limit", ["inf", "1e400", "nan", "-1GB"])
def test_the_memory_limit_is_finite(tmp_path, capsys, limit):
    with pytest.raises(SystemExit) as exc:
        main(["mesh", str(SAMPLES / "shell.json"), "-o", str(tmp_path / "o.stl"), "--max-memory", limit])
    assert exc.value.code == 2 and "--max-memory" in capsys.readouterr().err


def test_decimation_leaves_stderr_quiet(tmp_path):
    """The libraries' own noise (nanobind's leak report at exit) is not the user's."""
    got = subprocess.run([sys.executable, "-m", "reconstruct", "mesh", str(SAMPLES / "shell.json"), "-o",
                          str(tmp_path / "s.stl"), "--pixel-size", "0.05", "--levels", "1", "--decimate", "50%",
                          "--quiet"], capture_output=True, text=True, cwd=ROOT)
    assert got.returncode == 0 and got.stderr == "", got.stderr


@pytest.mark.slow
def test_a_job_stays_within_its_memory_limit(tmp_path):
    """The process tree's peak (PSS: pages the forked workers share count
    once) within --max-memory, for many structures as one GLB and a file
    each, with a report, and for a sparse grid."""
    psutil = pytest.importorskip("psutil")
    from shapely.geometry import box

    many = make_rtstruct(tmp_path / "many.dcm", {
        f"R{k}": [(z, [box((k % 8) * 30, (k // 8) * 30, (k % 8) * 30 + 20, (k // 8) * 30 + 20).exterior])
                  for z in (0.0, 20.0)] for k in range(24)})
    sparse = tmp_path / "sparse.json"
    squares = [{"exterior": [[x, x], [x + 0.5, x], [x + 0.5, x + 0.5], [x, x + 0.5]]} for x in (0, 1000)]
    sparse.write_text(json.dumps({"slices": [{"z": z, "polygons": squares} for z in (0, 1)]}))
    jobs = [([many, "-o", tmp_path / "many.glb"], "1GiB"), ([many, "-o", tmp_path / "many.stl"], "600MiB"),
            ([SAMPLES / "shell.json", "-o", tmp_path / "s.stl", "--report", tmp_path / "r.json"], "1400MiB"),
            ([sparse, "-o", tmp_path / "sparse.stl", "--pixel-size", "0.5", "--levels", "1"], "1300MiB")]
    for argv, limit in jobs:
        child = subprocess.Popen([sys.executable, "-m", "reconstruct", "mesh", *map(str, argv), "--max-memory", limit,
                                  "--quiet", "--force"], cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        proc, top = psutil.Process(child.pid), 0
        while child.poll() is None:
            total = 0
            for p in [proc, *proc.children(recursive=True)]:
                try:
                    total += p.memory_full_info().pss
                except psutil.Error:
                    pass
            top = max(top, total)
            time.sleep(0.05)
        assert child.returncode == 0, child.stderr.read()
        from reconstruct._cli_parser import _parse_memory

        assert top <= _parse_memory(limit), (argv, top / 2**20)


def _series(folder):
    """A Reconstruct series of two objects over four sections, the second
    section thicker and under an affine transform, the third nonlinear."""
    from _series import TRANSFORMS, circle, write_series

    def traces(k):
        return [("cell", circle(2.0, 2.0, 1.5 - 0.1 * k), True), ("spine", circle(5.0, 2.0, 0.8), True)]

    dims = {1: 0, 2: 3, 3: 6, 4: 0}
    return write_series(folder, {k: ([(dims[k], *TRANSFORMS[dims[k]], traces(k))], 0.1 if k == 2 else None)
                                 for k in range(1, 5)})


def test_info_lists_a_series_objects(tmp_path, capsys):
    ser = _series(tmp_path / "series")
    code, out, err = run(["info", tmp_path / "series", "--pixel-size", "0.1"], capsys)
    assert code == 0, err
    assert "Reconstruct series, units µm" in out and "2 traced objects:" in out and "ROIs" not in out
    assert re.search(r"cell\s+4\s+4\s+0\.05 to 0\.25\s+yes", out), out
    assert "note: skipped 4 image domain outline(s)" in out
    code, out, _ = run(["info", ser, "--json", "--structure", "spine", "--pixel-size", "0.1"], capsys)
    info = json.loads(out)
    assert [s["name"] for s in info["structures"]] == ["spine"] and len(info["rois"]) == 2


def test_mesh_every_object_of_a_series(tmp_path, capsys):
    import trimesh

    _series(tmp_path / "series")
    glb = tmp_path / "cells.glb"
    code, out, err = run(["mesh", tmp_path / "series", "-o", glb, "--levels", "1", "--pixel-size", "0.05",
                          "--report", tmp_path / "report.json", "--quiet"], capsys)
    assert code == 0, err
    assert f"{glb} [cell]: " in out and f"{glb} [spine]: " in out and "µm^3" in out
    half, cavalieri = map(float, re.search(r"\[spine\].*half (\S+),.*Cavalieri (\S+)\)", out).groups())
    # the spine is a prism over four sections 0.25 thick in all; the half end model makes each a slab
    area = 48 / 2 * 0.8 ** 2 * np.sin(2 * np.pi / 48)
    assert cavalieri == pytest.approx(area * 0.25, rel=1e-5) and half == pytest.approx(cavalieri, rel=0.02)
    scene = trimesh.load(glb)
    assert sorted(scene.graph.nodes_geometry) == ["cell", "spine"]
    assert all(g.is_watertight for g in scene.geometry.values())
    assert scene.metadata.get("units") == "µm"
    report = json.loads((tmp_path / "report.json").read_text())
    assert report["structures"]["spine"]["cavalieri_volume"] == pytest.approx(cavalieri, rel=1e-5)
    assert "Volume against the series' own" in (tmp_path / "report.html").read_text()
    code, out, err = run(["mesh", tmp_path / "series" / "cells.ser", "--roi", "cell", "-o", tmp_path / "cell.stl",
                          "--levels", "1", "--pixel-size", "0.05", "--quiet"], capsys)
    assert code == 0, err
    assert (tmp_path / "cell.stl").read_bytes()[:10] == b"units: um\0"
    assert read_mesh(tmp_path / "cell.stl").is_watertight


@pytest.mark.parametrize("change, message", [
    (lambda s: s.replace("</Section>", "<Section>"), r"cells\.3: not well-formed XML \(line \d+, column \d+"),
    (lambda s: re.sub(r'(name="cell"[^/]*points=")', r"\1 0.5 abc, ", s),
     r"cells\.3: transform 1, trace 0 \('cell'\), point 0: 'abc' is not a number"),
    (lambda s: s.replace("Section", "Sections"), r"cells\.3: no <Section> element"),
])
def test_a_malformed_series_is_refused_and_nothing_written(change, message, tmp_path, capsys):
    _series(tmp_path / "series")
    f = tmp_path / "series" / "cells.3"
    f.write_text(change(f.read_text()))
    before = f.read_bytes()
    out = tmp_path / "cells.glb"
    check_refused(["mesh", tmp_path / "series", "-o", out, "--levels", "1"], message, out, capsys)
    assert f.read_bytes() == before


def _as_clinics_write(path):
    """An RTSTRUCT as planning systems export them: a keyhole contour (a
    hole reached by a cut of no width), a ring pinched at a vertex, a hole
    as an inner contour, two contours on one plane, reversed rings, and a
    ring that truly crosses itself."""
    from shapely.geometry import LinearRing, Point

    keyhole = LinearRing([(0, 0), (10, 0), (10, 10), (5, 10), (5, 7), (7, 7), (7, 3), (3, 3), (3, 7), (5, 7),
                          (5, 10), (0, 10)])
    pinched = LinearRing([(20, 0), (24, 0), (22, 2), (24, 4), (20, 4), (22, 2)])
    outer, inner = Point(40, 0).buffer(6).exterior, Point(40, 0).buffer(2).exterior
    two = [Point(60, 0).buffer(3).exterior, LinearRing(list(Point(70, 0).buffer(3).exterior.coords)[::-1])]
    bowtie = LinearRing([(80, 0), (84, 4), (84, 0), (80, 4)])
    return make_rtstruct(path, {
        "Keyhole": [(z, [keyhole]) for z in (0.0, 2.5, 5.0)],
        "Pinched": [(z, [pinched]) for z in (0.0, 2.5, 5.0)],
        "Ring": [(z, [outer, inner]) for z in (0.0, 2.5, 5.0)],
        "Two": [(z, two) for z in (0.0, 2.5, 5.0)],
        "Crossing": [(0.0, [bowtie]), (2.5, [Point(82, 2).buffer(2).exterior])]})


def test_a_plan_as_clinics_export_it_is_read_whole(tmp_path, capsys):
    """info lists every ROI; mesh writes each meshable one and names the one
    that is not, exit 0; --repair mends the crossing ring as well."""
    import trimesh

    plan = _as_clinics_write(tmp_path / "plan.dcm")
    code, out, err = run(["info", plan], capsys)
    assert code == 0, err
    for name in ("Keyhole", "Pinched", "Ring", "Two"):
        assert re.search(rf"\s{name}\s.*\syes$", out, re.M), out
    assert re.search(r"Crossing .* no: contour 0 .*crosses itself", out), out
    assert "touch themselves (keyholes or pinched rings)" in out
    code, out, err = run(["mesh", plan, "-o", tmp_path / "plan.glb", "--pixel-size", "0.2", "--levels", "1"], capsys)
    assert code == 0 and "ROI 'Crossing' is not meshed" in err, err
    scene = trimesh.load(tmp_path / "plan.glb")
    assert sorted(scene.geometry) == ["Keyhole", "Pinched", "Ring", "Two"]
    genus = {name: 1 - (g.euler_number // 2) for name, g in scene.geometry.items()}
    assert genus["Keyhole"] == 1 and genus["Ring"] == 1  # the keyhole's hole and the inner contour are holes
    assert scene.geometry["Two"].body_count == 2 and scene.geometry["Pinched"].body_count in (1, 2)
    code, out, err = run(["mesh", plan, "-o", tmp_path / "repaired.glb", "--pixel-size", "0.2", "--levels", "1",
                          "--repair"], capsys)
    assert code == 0, err
    assert "Crossing" in trimesh.load(tmp_path / "repaired.glb").geometry
