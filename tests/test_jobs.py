"""Jobs: outputs planned, checked and written all or nothing; the report document."""

import json
import os
import re

import numpy as np
import pytest
import trimesh
from conftest import ROOT, SAMPLES

from reconstruct.errors import InputError, ReconstructError
from reconstruct.export import mesh_bytes
from reconstruct.jobs import (
    BYTES_BASE,
    BYTES_PER_FACE,
    BYTES_PER_SECTION_PIXEL,
    BYTES_PER_VOXEL,
    BYTES_PER_WORKER,
    FACES_PER_PIXEL,
    Output,
    check_outputs,
    evaluated_report,
    face_count,
    memory_need,
    mesh_job,
    read_within,
    reconstruct_all,
    reconstruct_each,
    report_paths,
    sample_document,
    write_outputs,
)
from reconstruct.records import JobSettings, ReportDocument


def _open_box():
    box = trimesh.creation.box()
    return trimesh.Trimesh(box.vertices, box.faces[1:], process=False)


@pytest.mark.parametrize("suffix", [".stl", ".ply", ".obj", ".glb"])
def test_a_mesh_file_that_reads_back_open_is_not_written(tmp_path, suffix):
    """The file as read back decides: an open mesh never takes its name, and no temporary file stays."""
    out = tmp_path / f"open{suffix}"
    with pytest.raises(InputError, match=str(out)):
        write_outputs({out: Output(mesh_bytes(_open_box(), suffix, name=out), mesh=True)}, [])
    assert list(tmp_path.iterdir()) == []


def test_outputs_are_refused_before_any_work(tmp_path):
    taken = tmp_path / "taken.stl"
    taken.write_text("keep")
    with pytest.raises(InputError, match="exists") as exc:
        check_outputs([taken], [])
    assert exc.value.hint == "overwrite"
    (tmp_path / "b").mkdir()
    with pytest.raises(InputError, match="named for two outputs"):
        check_outputs([tmp_path / "a.json", tmp_path / "b" / ".." / "a.json"], [], overwrite=True)
    with pytest.raises(InputError, match="the folder .*missing does not exist"):  # none is made
        check_outputs([tmp_path / "missing" / "a.json"], [])
    with pytest.raises(InputError, match="taken.stl is a file, not a folder"):
        check_outputs([taken / "a.json"], [])
    with pytest.raises(InputError, match="/dev is a system folder"):
        check_outputs(["/dev/full.stl"], [], overwrite=True)
    os.mkfifo(tmp_path / "pipe.stl")
    with pytest.raises(InputError, match="not a regular file"):
        check_outputs([tmp_path / "pipe.stl"], [], overwrite=True)
    with pytest.raises(InputError, match="inside the input folder"):
        check_outputs([SAMPLES / "masks" / "slices.json"], [SAMPLES / "masks"], overwrite=True)
    assert taken.read_text() == "keep"


def test_memory_need_counts_the_volume_the_faces_and_the_workers():
    from reconstruct import Grid
    from reconstruct.read import Outline

    grid = Grid((98, 98), (1.0, 1.0))
    need, refined = memory_need(grid, 5, levels=2)
    assert refined == 4 * 4 + 3 and need == (BYTES_BASE + BYTES_PER_VOXEL * refined * 100 * 100 + BYTES_PER_WORKER
                                             + BYTES_PER_SECTION_PIXEL * 100 * 100)
    outline = Outline(boundary=400.0, change=2000.0)
    with_faces, _ = memory_need(grid, 5, levels=2, outline=outline, workers=3)
    assert with_faces == (BYTES_BASE + BYTES_PER_VOXEL * refined * 100 * 100
                          + BYTES_PER_FACE * face_count(outline, 1.0, 2) + 3 * BYTES_PER_WORKER
                          + 4 * BYTES_PER_SECTION_PIXEL * 100 * 100)  # 3 workers and this one
    large = Grid((2998, 2998), (1.0, 1.0))
    assert memory_need(large, 5, levels=2, workers=3)[0] == (BYTES_BASE + BYTES_PER_VOXEL * refined * 3000 * 3000
                                                              + 3 * BYTES_PER_WORKER
                                                              + 4 * BYTES_PER_SECTION_PIXEL * 3000 * 3000)
    assert face_count(outline, 1.0, 2) == FACES_PER_PIXEL * (4 * 400 + 2000)
    assert face_count(outline, 0.5, 2) == FACES_PER_PIXEL * (4 * 400 * 2 + 2000 * 4)
    assert face_count(outline, 1e-300, 2) == float("inf")  # no overflow: a need over any limit
    assert memory_need(Grid((98, 98), (1e-300, 1e-300)), 5, levels=2, outline=outline)[0] == float("inf")
    with pytest.raises(InputError, match="pixel size .* would fit") as exc:
        read_within(SAMPLES / "shell.json", max_memory=6e8, pixel_size=0.001)
    assert exc.value.hint == "max_memory"


def test_a_mask_image_is_refused_by_its_faces_once_decoded():
    """Before decoding, the header gives the volume alone; after, the
    masks' outline adds the faces, and a limit between the two refuses."""
    from reconstruct.read import Outline, read_input
    from reconstruct.stack import default_levels

    stack = read_input(SAMPLES / "masks").stacks["mask"]
    levels, workers = default_levels(stack.z, max(stack.grid.spacing)), 2
    volume, _ = memory_need(stack.grid, len(stack), levels=levels, workers=workers)
    whole, _ = memory_need(stack.grid, len(stack), levels=levels, workers=workers, outline=Outline.of_stack(stack))
    assert whole > volume
    inp = read_within(SAMPLES / "masks", max_memory=whole, jobs=workers)
    assert inp.outlines == {"mask": Outline.of_stack(stack)}
    assert read_within(SAMPLES / "masks", max_memory=whole, meshing=False).outlines == {}
    with pytest.raises(InputError, match="masks: the grid .* over the memory limit") as exc:
        read_within(SAMPLES / "masks", max_memory=(volume + whole) / 2, jobs=workers)
    assert exc.value.hint == "max_memory"


@pytest.mark.parametrize("source, roi, pixel, levels", [
    ("shell.json", None, 0.02, 1), ("shell.json", None, 0.01, 3), ("plan", "Heart", 1.0, 1),
    ("plan", "Tumor Bed", 0.5, 2), ("plan", "Nodes", 1.0, 2)])
def test_the_face_count_bounds_the_mesh_within_twice(source, roi, pixel, levels):
    """What the memory model counts faces by: at least the mesh's faces,
    from polygons and from the pixels alike, and not far above them."""
    from reconstruct import reconstruct
    from reconstruct.read import Outline, read_input

    path = SAMPLES / source if source != "plan" else ROOT / "tests" / "data" / "rtss-anonymised-plan.dcm"
    inp = read_input(path, roi=[roi] if roi else None, pixel_size=pixel)
    (name, stack), = inp.stacks.items()
    faces = len(reconstruct(stack, levels=levels, jobs=1).mesh.faces)
    for outline in (inp.outlines[name], Outline.of_stack(stack)):
        assert faces <= face_count(outline, pixel, levels) <= 2 * faces, (outline, faces)


def test_the_report_document_is_typed_and_its_json_strict(tmp_path):
    doc, _, _ = sample_document("ball", spacing=0.25, pixel_size=0.04)
    src = tmp_path / "ball.json"
    src.write_text(json.dumps(doc))
    inp = read_within(src, max_memory=1e9, levels=1, pixel_size=0.04)
    results, stacks = reconstruct_all(inp, schemes=["chaikin", "sdf"], levels=1, jobs=1)
    report, json_bytes, html_bytes = evaluated_report(inp, results, settings=JobSettings("chaikin", 1),
                                                      stacks=stacks, comparison=True)
    assert isinstance(report, ReportDocument) and report.settings.truth == "ball"
    assert [r.scheme for r in report.comparison] == ["chaikin", "sdf"]
    parsed = json.loads(json_bytes, parse_constant=lambda c: pytest.fail(f"non-strict JSON constant {c}"))
    assert parsed == json.loads(json.dumps(report.to_json()))
    assert list(parsed["structures"]) == ["chaikin", "sdf"] and b"Schemes side by side" in html_bytes
    assert b"schemes <b>chaikin</b>, <b>sdf</b>" in html_bytes  # the page's head names every scheme compared
    assert report_paths(tmp_path / "r.json")[1] == tmp_path / "r.html"
    assert np.isfinite(parsed["structures"]["chaikin"]["truth"]["sections"]["max"])


def test_a_name_too_long_is_refused_before_any_work(tmp_path):
    with pytest.raises(InputError, match="longer than the 255 bytes"):
        check_outputs([tmp_path / ("n" * 300 + ".stl")], [])


def test_the_memory_guard_counts_a_z_step(tmp_path):
    """A tiny --z-step multiplies the sections: refused before any work, with a step that fits."""
    from reconstruct.jobs import resampled_count

    inp = read_within(SAMPLES / "shell.json", max_memory=5e8, levels=1, pixel_size=0.02, z_step=0.01)
    assert resampled_count(inp.stacks["shell"], 0.01) == 101
    with pytest.raises(InputError, match=r"z step 2e-05 gives about 50003 sections .* a z step of") as exc:
        read_within(SAMPLES / "shell.json", max_memory=5e8, levels=1, pixel_size=0.02, z_step=2e-5)
    assert exc.value.hint == "max_memory"


def test_structures_side_by_side_give_the_results_one_after_another_gives(tmp_path):
    """Several structures on two workers at once, within the memory limit, and one after another (each
    spreading its own work): the same meshes, in the input's order."""
    from conftest import make_rtstruct
    from shapely.geometry import Point

    rois = {name: [(z, [Point(x, 0).buffer(r - 0.1 * abs(z)).exterior]) for z in (-3.0, 0.0, 3.0)]
            for name, x, r in (("PTV", 0, 8), ("Bladder", 25, 5), ("Rectum", -25, 6))}
    inp = read_within(make_rtstruct(tmp_path / "rs.dcm", rois), max_memory=4e9, levels=1, pixel_size=0.5)
    apart, _ = reconstruct_all(inp, levels=1, jobs=2, max_memory=4e9, ends="flat")
    serial, _ = reconstruct_all(inp, levels=1, jobs=2, ends="flat")
    one_worker, _ = reconstruct_all(inp, levels=1, jobs=2, max_memory=1.0, ends="flat")  # nothing fits two
    assert list(apart) == list(serial) == list(one_worker) == ["PTV", "Bladder", "Rectum"]
    for name in serial:
        for other in (apart, one_worker):
            assert np.array_equal(other[name].mesh.vertices, serial[name].mesh.vertices)
            assert np.array_equal(other[name].mesh.faces, serial[name].mesh.faces)
    with pytest.raises(ReconstructError, match=r"rs.dcm: (PTV|Bladder|Rectum): ends must be one of"):
        reconstruct_all(inp, levels=1, jobs=2, max_memory=4e9, ends="nowhere")


def test_a_report_made_side_by_side_is_the_one_made_one_after_another(tmp_path):
    """With a report, each structure side by side is evaluated in its worker (leave-one-out and pictures
    beside the others' work): the same figures, pictures and meshes as when every structure is
    reconstructed and evaluated here, one after another."""
    from conftest import make_rtstruct
    from shapely.geometry import Point

    rois = {name: [(z, [Point(x, 0).buffer(r - 0.1 * abs(z)).exterior]) for z in (-6.0, -3.0, 0.0, 3.0, 6.0)]
            for name, x, r in (("PTV", 0, 8), ("Bladder", 25, 5), ("Rectum", -25, 6))}
    inp = read_within(make_rtstruct(tmp_path / "rs.dcm", rois), max_memory=4e9, levels=1, pixel_size=0.5)
    settings = JobSettings("cubic", 1, ends="flat")
    pages = {}
    for name, memory in (("beside", 4e9), ("after", None)):
        job = mesh_job(inp, tmp_path / f"{name}.stl", settings=settings, jobs=2, max_memory=memory,
                       report=tmp_path / f"{name}.json")
        pages[name] = (json.loads((tmp_path / f"{name}.json").read_text()),
                       (tmp_path / f"{name}.html").read_text(), job)

    def figures(doc):
        if isinstance(doc, dict):
            return {k: figures(v) for k, v in doc.items() if "seconds" not in k and k not in ("timings", "workers")}
        return [figures(v) for v in doc] if isinstance(doc, list) else doc

    (beside, beside_html, _), (after, after_html, _) = pages["beside"], pages["after"]
    assert list(beside["structures"]) == list(after["structures"]) == ["PTV", "Bladder", "Rectum"]
    assert figures(beside["structures"]) == figures(after["structures"])
    assert all(beside["structures"][k]["leave_one_out"]["per_section"] for k in beside["structures"])
    images = [re.findall(r'src="(data:image/png;base64,[^"]+)"', page) for page in (beside_html, after_html)]
    assert len(images[0]) == 12 and images[0] == images[1]  # error, overlay, render and leave-one-out, each
    for roi in ("PTV", "Bladder", "Rectum"):
        assert (tmp_path / f"beside-{roi}.stl").read_bytes() == (tmp_path / f"after-{roi}.stl").read_bytes()


def _refuse_to_evaluate(key, stack, result, jobs):
    raise InputError(f"{key}: too few sections to leave one out", hint="levels")


def test_an_evaluation_that_fails_in_a_worker_fails_as_it_would_here(tmp_path):
    """An evaluation's error comes back from a side-by-side worker as the
    named error it was raised as, its message and hint kept, as when the
    evaluation runs here."""
    from conftest import make_rtstruct
    from shapely.geometry import Point

    rois = {name: [(z, [Point(x, 0).buffer(r).exterior]) for z in (-3.0, 0.0, 3.0)]
            for name, x, r in (("PTV", 0, 8), ("Bladder", 25, 5))}
    inp = read_within(make_rtstruct(tmp_path / "rs.dcm", rois), max_memory=4e9, levels=1, pixel_size=0.5)
    for memory in (4e9, None):  # side by side, and one after another here
        with pytest.raises(InputError, match="too few sections to leave one out") as caught:
            list(reconstruct_each(inp, levels=1, ends="flat", jobs=2, max_memory=memory, report=True,
                                  evaluate=_refuse_to_evaluate))
        assert caught.value.hint == "levels"
