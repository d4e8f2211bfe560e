"""Reports: JSON a program can parse, one self-contained HTML page."""

import json
import re
import shutil
import subprocess

import pytest
from conftest import SAMPLES

from reconstruct.cli import main


@pytest.fixture(scope="module")
def masks_report(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    code = main(["mesh", str(SAMPLES / "masks"), "-o", str(out / "torus.stl"), "--report", str(out / "report.json"),
                 "--quiet"])
    assert code == 0
    return out


def test_report_json_and_html_beside_it(masks_report):
    doc = json.loads((masks_report / "report.json").read_text())  # strict JSON (no NaN, no Infinity)
    ev = doc["structures"]["mask"]
    assert ev["reconstruction"]["mesh"]["watertight"]
    assert len(ev["leave_one_out"]["per_section"]) == 8 and ev["leave_one_out"]["sampled"]
    assert ev["reconstruction"]["input_fidelity"]["per_section"]
    assert "truth" not in ev  # a mask folder has no ground truth
    html = (masks_report / "report.html").read_text()
    assert "Leave-one-out" in html and 'alt="leave-one-out error"' in html
    # self-contained: every image inline, nothing fetched
    assert not re.search(r'(src|href)="(?!data:)', html)
    assert len(re.findall(r'src="data:image/png;base64,', html)) == 4


def test_report_against_the_truth(tmp_path):
    assert main(["sample", "twoballs", "-o", str(tmp_path / "tb.json"), "--spacing", "0.1"]) == 0
    meta = json.loads((tmp_path / "tb.json").read_text())["metadata"]
    assert meta["truth"] == {"shape": "twoballs", "spacing": 0.1}
    assert main(["mesh", str(tmp_path / "tb.json"), "-o", str(tmp_path / "tb.stl"), "--pixel-size", "0.02",
                 "--levels", "2", "--report", str(tmp_path / "r.json"), "--quiet"]) == 0
    ev = json.loads((tmp_path / "r.json").read_text())["structures"]["tb"]
    assert ev["truth"]["shape"] == "twoballs"
    # the sections at z = +-0.6 are single points (empty): the mesh is cut flat
    # at +-0.5, a spacing short of the poles, and its caps count in the interior
    assert ev["truth"]["sections"]["max_interior"] < 0.05
    # the whole object, ends included: the caps close where the balls do, not a spacing short of the poles
    assert ev["truth"]["mesh"]["whole"]["hausdorff"] < 0.05
    assert len(ev["truth"]["sections"]["per_z"]) > 10


@pytest.mark.skipif(shutil.which("chromium") is None, reason="Debian's chromium is not installed")
def test_html_renders_in_headless_chromium(masks_report, tmp_path):
    page = (masks_report / "report.html").as_uri()
    flags = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
             "--disable-background-networking", "--disable-component-update", "--disable-sync",
             f"--user-data-dir={tmp_path / 'profile'}", "--virtual-time-budget=5000"]
    dom = subprocess.run(["chromium", *flags, "--enable-logging=stderr", "--v=0", "--dump-dom", page],
                         capture_output=True, text=True, timeout=120)
    loaded = re.search(r'data-images-loaded="(\d+)/(\d+)"', dom.stdout)
    assert loaded and loaded.group(1) == loaded.group(2) == "4"
    console = [line for line in dom.stderr.splitlines() if "CONSOLE" in line]
    assert not console, console
    shot = tmp_path / "report.png"
    subprocess.run(["chromium", *flags, "--window-size=1200,3000", f"--screenshot={shot}", page],
                   capture_output=True, timeout=120)
    assert shot.stat().st_size > 10_000


def test_compare_and_convergence_commands(tmp_path, capsys):
    (tmp_path / "cmp").mkdir()
    assert main(["sample", "ball", "-o", str(tmp_path / "ball.json"), "--spacing", "0.25"]) == 0
    assert main(["compare", str(tmp_path / "ball.json"), "--schemes", "chaikin,sdf", "--levels", "1",
                 "--pixel-size", "0.04", "--report", str(tmp_path / "cmp" / "report.json"), "--quiet"]) == 0
    out = capsys.readouterr().out
    assert re.search(r"^chaikin\s", out, re.M) and re.search(r"^sdf\s", out, re.M)
    doc = json.loads((tmp_path / "cmp" / "report.json").read_text())
    assert [r["scheme"] for r in doc["comparison"]] == ["chaikin", "sdf"]
    assert "Schemes side by side" in (tmp_path / "cmp" / "report.html").read_text()
    assert main(["convergence", "ball", "--spacings", "0.5,0.25", "--pixel-size", "0.04", "--levels", "1",
                 "-o", str(tmp_path / "conv.png"), "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "fitted order" in out and (tmp_path / "conv.png").stat().st_size > 5000
    # The cubic scheme's maxima are one pixel at both spacings: the output
    # says that the fit shows the pixel, not the scheme; linear's are not.
    assert "every max is at most one pixel (0.04)" in out
    assert main(["convergence", "ball", "--spacings", "0.5,0.25", "--pixel-size", "0.04", "--levels", "1",
                 "--scheme", "linear", "-o", str(tmp_path / "linear.png"), "--quiet", "--force"]) == 0
    assert "at most one pixel" not in capsys.readouterr().out


@pytest.mark.slow
def test_shell_compare_puts_the_metric_schemes_ahead_of_sdf(tmp_path, capsys):
    # The survey's setting: h = 0.125, three levels, pixel 0.005.
    (tmp_path / "cmp").mkdir()
    assert main(["sample", "shell", "-o", str(tmp_path / "shell.json"), "--spacing", "0.125"]) == 0
    assert main(["compare", str(tmp_path / "shell.json"), "--schemes", "chaikin,linear,sdf", "--pixel-size", "0.005",
                 "--report", str(tmp_path / "cmp" / "report.json"), "--quiet"]) == 0
    doc = json.loads((tmp_path / "cmp" / "report.json").read_text())
    rows = {r["scheme"]: r for r in doc["comparison"]}
    chaikin = doc["structures"]["chaikin"]["truth"]
    assert chaikin["sections"]["interior"] == [0.125, 0.8125]
    assert chaikin["mesh"]["interior"]["hausdorff"] <= 0.015
    assert chaikin["sections"]["reference_max"] <= 0.0122  # the survey's figure
    for scheme in ("chaikin", "linear"):
        assert rows[scheme]["truth_max_interior"] < 0.5 * rows["sdf"]["truth_max_interior"]


def test_the_page_says_how_many_specks_were_not_meshed():
    from reconstruct.report import _specks_note

    assert _specks_note(0) == ""
    assert "3 speck(s) were not meshed" in _specks_note(3)


def test_the_page_says_how_many_detached_bodies_were_not_meshed():
    from reconstruct.report import _detached_note

    assert _detached_note(0) == ""
    assert _detached_note(1).startswith(" 1 detached body was not meshed: no part of it overlaps")
    assert _detached_note(2).startswith(" 2 detached bodies were not meshed: no part of them overlaps")


def test_the_page_and_the_command_say_what_debris_was_cleared():
    from reconstruct._cli_print import _debris_note
    from reconstruct.records import Ends
    from reconstruct.report import _debris_html

    none = Ends("close", [], {})
    some = Ends("close", [], {}, debris_holes=2, debris_parts=3, debris_volume=-0.25)
    assert _debris_html(none) == "" and _debris_note(none, "") == ""
    assert "2 pixel-scale hole(s) were filled and 3 fragment(s) dropped" in _debris_html(some)
    assert "changing the volume by -0.25" in _debris_html(some)
    assert _debris_note(some, " mm^3") == ("; debris between sections: 2 pinhole(s) filled, 3 fragment(s) dropped, "
                                           "volume -0.25 mm^3")
