"""Interpolated contours against a planner's own: every second contour
plane of each ROI of an RTSTRUCT dropped, the plan interpolated back
(``reconstruct interpolate``, by the default scheme and by ``sdf``), and
the contours written on the dropped planes compared with the dropped ones.

    python benchmarks/rt_interpolate.py [--plan PATH] [--roi NAME ...] [--schemes cubic,sdf]

For each ROI with three contour planes or more, the planes at odd
positions between its first and its last are dropped; the interpolated
plan then has a contour on each of them (the plan's slices: the original
contours' common spacing). The distance between a written contour and the
dropped one is measured both ways along their boundaries (a point every
0.1 mm of each boundary, its distance to the other area's boundary), in
mm: the mean over every point of every dropped plane of the ROI, and the
largest; "empty" counts the dropped planes on which the interpolation
drew nothing (the largest distance is then infinite). Prints a Markdown
table, one row per ROI.
"""

import argparse
import pathlib
import sys
import tempfile

import numpy as np
import shapely

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))

PLAN = ROOT / "tests" / "data" / "rtss-anonymised-plan.dcm"
#: mm between the boundary points measured.
STEP = 0.1


def reduced(plan, out):
    """The plan with every second contour plane of each ROI dropped;
    returns ``{ROI number: [dropped z]}``."""
    import pydicom

    ds = pydicom.dcmread(plan)
    dropped = {}
    for rc in ds.ROIContourSequence:
        contours = list(getattr(rc, "ContourSequence", None) or [])
        planes = sorted({round(float(c.ContourData[2]), 4) for c in contours
                         if str(getattr(c, "ContourGeometricType", "")) == "CLOSED_PLANAR"})
        if len(planes) < 3:
            continue
        last = len(planes) - 1 if (len(planes) - 1) % 2 == 0 else len(planes) - 2
        gone = {planes[k] for k in range(1, last, 2)}
        rc.ContourSequence = pydicom.sequence.Sequence(
            [c for c in contours if round(float(c.ContourData[2]), 4) not in gone])
        dropped[int(rc.ReferencedROINumber)] = sorted(gone)
    ds.save_as(out)
    return dropped


def areas(path):
    """``{ROI number: {z: geometry}}`` of an RTSTRUCT, read as this program
    reads it (even-odd, keyholes)."""
    from reconstruct.read.rtstruct import rtstruct_structures

    structures, _, _, _, _, catalogue = rtstruct_structures(pathlib.Path(path), str(path), None, True)
    number = {r.structure: r.number for r in catalogue}
    return {number[name]: {round(z, 4): g for z, g in items} for name, items in structures.items()}


def distances(a, b):
    """Every boundary point's distance to the other area's boundary, both ways."""
    out = []
    for one, other in ((a, b), (b, a)):
        boundary = one.boundary
        length = boundary.length
        if length == 0:
            continue
        points = shapely.line_interpolate_point(boundary, np.arange(0, length, STEP))
        out.append(shapely.distance(points, other.boundary))
    return np.concatenate(out) if out else np.zeros(0)


def main():
    from reconstruct.jobs import interpolate_job, read_within
    from reconstruct.records import JobSettings
    from reconstruct.rtstruct_out import plan_slices

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--plan", default=str(PLAN))
    ap.add_argument("--roi", action="append")
    ap.add_argument("--schemes", default="cubic,sdf")
    args = ap.parse_args()
    schemes = args.schemes.split(",")
    truth = areas(args.plan)
    spacing_source = sorted({z for planes in truth.values() for z in planes})
    slices = plan_slices(spacing_source)
    spacing = slices[1] - slices[0]
    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        src = tmp / "reduced.dcm"
        dropped = reduced(args.plan, src)
        inp = read_within(src, max_memory=8 * 2**30, roi=args.roi)
        names = {r.number: r.structure for r in inp.rois}
        for scheme in schemes:
            out = tmp / f"{scheme}.dcm"
            interpolate_job(inp, out, settings=JobSettings(scheme, None), slice_spacing=spacing,
                            max_memory=8 * 2**30, inputs=[src])
            written = areas(out)
            for number, planes in dropped.items():
                if names.get(number) not in inp.stacks:
                    continue
                found = [distances(written[number][z], truth[number][z]) for z in planes if z in written[number]]
                d = np.concatenate(found) if found else np.zeros(0)
                missing = len(planes) - len(found)  # a dropped plane the interpolation left empty
                rows.setdefault(names[number], {})[scheme] = (
                    len(planes), missing, float(d.mean()) if d.size else float("inf"),
                    float(d.max()) if d.size and not missing else float("inf"))
    head = " | ".join(f"{s} mean | {s} max | {s} empty" for s in schemes)
    print(f"| ROI | planes dropped | {head} |")
    print("|---|---|" + "---|---|---|" * len(schemes))
    for name, by in rows.items():
        count = by[schemes[0]][0]
        cells = " | ".join(f"{by[s][2]:.2f} | {by[s][3]:.2f} | {by[s][1]}" for s in schemes)
        print(f"| {name} | {count} | {cells} |")


if __name__ == "__main__":
    main()
